"""Audit items for Lemmas 1-5, (12), the model (1)-(8) and Assumptions 1-3: verdicts and key numbers.

The key numbers are recomputed here independently of the audit code (different
optimiser, brute-force sampling, closed forms).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from kkv_analysis.audit import assumptions as A
from kkv_analysis.audit import lemmas as L
from kkv_analysis.audit.items import FAILS, HOLDS, REGION, UNCHECKABLE, VERDICTS, AuditItem
from kkv_analysis.scenario import Scenario
from kkv_analysis.studies.proof_audit.study import draw_plot


def _kappa_star_independent() -> float:
    res = minimize_scalar(lambda s: -(s - s * math.tanh(s)), bounds=(0.0, 3.0), method="bounded",
                          options={"xatol": 1e-12})
    return -res.fun


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return Scenario()


# ----------------------------------------------------------------------------- Lemma 1


def test_lemma1_holds_with_slack():
    item = L.lemma1()
    k = _kappa_star_independent()
    assert item.id == "lemma1" and item.verdict == HOLDS
    assert item.evidence["kappa_star"] == pytest.approx(0.2784645427610738, abs=1e-13)
    assert item.evidence["kappa_star"] == pytest.approx(k, abs=1e-12)
    assert item.evidence["slack_kappa_minus_kappa_star"] == pytest.approx(0.2785 - k, abs=1e-12)
    assert 3.5e-5 < item.evidence["slack_kappa_minus_kappa_star"] < 3.6e-5
    assert item.evidence["maximiser_s_star"] == pytest.approx(0.6392322713805, abs=1e-10)
    assert item.evidence["lower_bound_min_value"] >= 0.0
    assert item.evidence["grid_max_ratio_over_all_eps"] <= item.evidence["kappa_star"] + 1e-15


@pytest.mark.parametrize("kappa, verdict", [(0.27, FAILS), (0.2784, FAILS), (0.27846, FAILS), (0.27847, HOLDS)])
def test_lemma1_constant_at_and_next_to_kappa_star(kappa, verdict):
    item = L.lemma1(kappa=kappa)
    assert item.verdict == verdict
    if verdict == FAILS:
        ce = item.evidence["counterexample"]
        assert ce["value"] > kappa


# ----------------------------------------------------------------------------- (12), Lemma 2


def test_eq12_fails_on_sign_magnitude_holds():
    item = L.eq12()
    assert item.id == "eq12" and item.verdict == FAILS
    ev = item.evidence
    assert not ev["vs_printed_minus_1_over_cos"]["equal"]
    assert ev["vs_plus_1_over_cos"]["equal"] and ev["magnitude_1_over_abs_cos"]["equal"]
    assert ev["ratio_numeric_over_printed_min"] == pytest.approx(-1.0, abs=1e-9)
    assert ev["ratio_numeric_over_printed_max"] == pytest.approx(-1.0, abs=1e-9)
    # independent: G of (4) typed in from the paper, one attitude
    th, gm = 0.4, 1.1
    G = np.array([[math.cos(gm), math.sin(gm), 0.0],
                  [-math.sin(gm) / math.cos(th), math.cos(gm) / math.cos(th), 0.0],
                  [math.tan(th) * math.sin(gm), -math.tan(th) * math.cos(gm), 1.0]])
    assert np.linalg.det(G) == pytest.approx(1.0 / math.cos(th), rel=1e-12)


def test_lemma2_region_conditioning_and_sign():
    item = L.lemma2()
    assert item.id == "lemma2" and item.verdict == REGION
    ev = item.evidence
    assert ev["singular_theta_deg_rootfind"] == pytest.approx([-90.0, 90.0], abs=1e-9)
    assert ev["det_min_on_samples"] >= 1.0 - 1e-12  # det G = 1/cos >= 1 > 0: the proof's "det G < 0" is false
    for d in (80, 85, 89):
        t = math.radians(d)
        assert ev["cond_G"][f"{d} deg"]["cond"] == pytest.approx((1 + math.sin(t)) / math.cos(t), rel=1e-8)
    assert ev["cond_G"]["89 deg"]["cond"] == pytest.approx(114.59, abs=0.01)
    assert ev["cond_formula_check"]["equal"]
    assert ev["G_times_inverse_is_identity"]["equal"]
    assert all(v < 0 for v in ev["det_at_theta_gt_90deg"].values())
    assert item.plot is not None and draw_plot(item.plot).axes


# ----------------------------------------------------------------------------- Lemma 3


def test_lemma3_holds_with_min_slack():
    item = L.lemma3()
    assert item.id == "lemma3" and item.verdict == HOLDS
    # independent: brute-force minimum of r^2/sqrt(r^2+1) + 1 - r over a fine grid (eps = 1)
    r = np.linspace(0.0, 20.0, 2_000_001)
    g = r**2 / np.sqrt(r**2 + 1) + 1 - r
    assert item.evidence["min_slack_over_eps"] == pytest.approx(g.min(), abs=1e-10)
    assert item.evidence["minimiser_x_star_rootfind"] == pytest.approx(r[np.argmin(g)], abs=1e-5)
    assert item.evidence["min_slack_over_eps"] == pytest.approx(0.6997171, abs=1e-6)
    assert item.evidence["slack_at_r_1e12_eps_over_eps"] == pytest.approx(1.0, abs=1e-11)
    assert item.evidence["direct_vectors"]["holds"] and item.evidence["eq14_identity"]["equal"]


# ----------------------------------------------------------------------------- Lemma 4


def test_lemma4_stated_constant_is_just_below_the_boundary():
    item = L.lemma4()
    assert item.id == "lemma4" and item.verdict == REGION
    ev = item.evidence
    b = float(np.arctanh(0.25))
    assert ev["exact_boundary_over_eps_rootfind"] == pytest.approx(b, abs=1e-14)
    assert b == pytest.approx(0.2554128118829954, abs=1e-15)
    assert ev["gap_exact_minus_stated"] == pytest.approx(b - 0.2554, abs=1e-14)
    viol = 1.0 - 16.0 * np.tanh(0.2554) ** 2
    assert viol > 0 and ev["violation_at_threshold_1_minus_16tanh2"] == pytest.approx(viol, rel=1e-12)
    assert 9e-5 < viol < 1e-4
    assert not ev["claimed_region_samples"]["holds"] and ev["exact_region_samples"]["holds"]
    # vector form (R^3): the worst direction is an axis, so the boundary is the scalar one
    vec = ev["vector_form"]
    assert vec["at_threshold"]["min_16_sum_tanh2"] < 1.0 < vec["just_above_exact"]["min_16_sum_tanh2"]
    assert vec["at_threshold"]["min_16_sum_tanh2"] == pytest.approx(16 * np.tanh(0.2554) ** 2, abs=1e-10)
    assert ev["vector_boundary_over_eps"] == pytest.approx(b, abs=1e-14)
    assert max(vec["at_0.3"]["argmin_direction"]) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("threshold, verdict", [(0.25, FAILS), (0.2, FAILS), (0.2554, REGION), (0.25542, HOLDS),
                                                (0.3, HOLDS)])
def test_lemma4_threshold_variants(threshold, verdict):
    assert L.lemma4(threshold=threshold).verdict == verdict


def test_lemma5_uncheckable_with_reason():
    item = L.lemma5()
    assert item.id == "lemma5" and item.verdict == UNCHECKABLE
    assert "limit" in item.evidence["reason"]
    assert "lim e0" in item.evidence["gap"]
    assert item.evidence["counterexample_to_step"]["max_abs_e1_on_t_gt_1000pi"] == pytest.approx(1.0)


# ----------------------------------------------------------------------------- model (1)-(8), actuator


def test_model_items(scenario):
    assert A.eq1_4_kinematics().verdict == HOLDS
    e5 = A.eq5_gyroscopic()
    assert e5.id == "eq5" and e5.verdict == FAILS
    assert e5.evidence["f5_vs_plus_w_cross_Jw"]["equal"] and e5.evidence["eq1_vs_minus_w_cross_Jw"]["equal"]
    assert e5.evidence["plant_gyroscopic_euler_vs_minus_w_cross_Jw"]["equal"]
    assert A.eq6_8_plant().verdict == HOLDS
    act = A.sec4_actuator(scenario)
    assert act.id == "sec4-actuator" and act.verdict == FAILS
    assert act.evidence["dg_du_at_0"] == 0.0 and abs(act.evidence["zero_of_dg_du_rootfind"]) < 1e-12
    assert act.evidence["scenario_actuator"]["controllable"]  # the default map u + 0.5 tanh u
    mc = A.model_consistency(scenario)
    assert mc.id == "eq1-8" and mc.verdict == FAILS
    assert mc.evidence["eq5"]["verdict"] == FAILS and mc.evidence["eq1-4"]["verdict"] == HOLDS


# ----------------------------------------------------------------------------- Assumptions 1-3


def test_assumption1_dbar_sec4(scenario):
    item = A.assumption1(scenario)
    assert item.id == "assumption1" and item.verdict == HOLDS
    # independent brute force on the printed d0 of Sec. 4
    t = np.linspace(0.0, 5.0, 500_001)
    s = np.sin(6.28 * t / 5)
    d0 = np.stack([0.02 + 0.04 * s, 0.03 + 0.03 * s, 0.04 + 0.02 * s])
    sup0 = np.linalg.norm(d0, axis=0).max()
    sup = np.linalg.norm(d0 / np.array([[1.0], [0.5], [0.2]]), axis=0).max()
    assert sup0 == pytest.approx(0.06 * math.sqrt(3), abs=1e-9)
    assert item.evidence["paper_sec4_d0_torque"]["sup_norm"] == pytest.approx(sup0, abs=1e-9)
    assert item.evidence["paper_sec4_d_accel_J^-1_d0"]["sup_norm"] == pytest.approx(sup, abs=1e-9)
    assert item.evidence["d_bar"] == pytest.approx(math.sqrt(0.108), abs=1e-9)


def test_assumption1_unequal_phases(scenario):
    plant = dataclasses.replace(scenario.plant, disturbance_phase=(0.0, 2.0, 4.0), disturbance_scale=2.0)
    item = A.assumption1(dataclasses.replace(scenario, plant=plant))
    th = np.linspace(0.0, 2 * np.pi, 2_000_001)
    b, a, ph = np.array([0.02, 0.03, 0.04]), np.array([0.04, 0.03, 0.02]), np.array([0.0, 2.0, 4.0])
    n = np.linalg.norm(2.0 * (b[:, None] + a[:, None] * np.sin(th[None] + ph[:, None])), axis=0).max()
    ev = item.evidence["scenario_d0_torque"]
    assert ev["sup_norm"] == pytest.approx(n, abs=1e-10)
    assert ev["sup_norm"] < ev["per_axis_bound"]


def test_assumption2(scenario):
    assert A.assumption2(scenario).verdict == HOLDS
    plant = dataclasses.replace(scenario.plant, delta_G=((0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)))
    item = A.assumption2(dataclasses.replace(scenario, plant=plant))
    assert item.verdict == HOLDS and item.evidence["d_delta_G_dt"] == 0.0
    assert item.evidence["frobenius_norm"] == pytest.approx(0.1 * math.sqrt(3))


def test_assumption3_region(scenario):
    item = A.assumption3(scenario)
    assert item.id == "assumption3" and item.verdict == REGION
    assert item.evidence["eq9"]["holds"]
    ev = item.evidence["eq10"]
    # gamma1 = a = 3, gamma2 = 0: c^2 <= 6 rho; worst direction c = 3^-1.5 r^3 -> R = (6 * 27)^(1/4)
    R = (6.0 * 27.0) ** 0.25
    assert ev["region"]["joint_ball_radius"] == pytest.approx(R, rel=1e-12)
    # independent counterexample just outside: xi = 1.01 R (1,1,1)/sqrt3, omega = 0, eta maximising
    xi = 1.01 * R * np.ones(3) / math.sqrt(3)
    c = xi.prod()
    eta = c / (2 * (3.0 - 1.5))
    lhs = eta * (-3.0 * eta + c)
    rhs = -1.5 * eta**2 + xi @ xi
    assert lhs > rhs
    assert ev["counterexample"]["slack"] == pytest.approx(rhs - lhs, rel=1e-9)
    assert ev["samples_inside_ball"]["holds"] and ev["just_inside_worst_direction"]["holds"]
    assert all(o["slack"] < 0 for o in ev["just_outside_worst_direction"])
    assert ev["simulation_box"]["inside_region"] and ev["initial_state"]["worst_slack_over_directions"] > 0
    assert item.plot is not None and draw_plot(item.plot).axes


def test_assumption3_invalid_rate_fails(scenario):
    assert A.assumption3(scenario, gamma1=7.0).verdict == FAILS  # gamma1 >= 2 a_eta
    assert A.assumption3(scenario, gamma1=1.0, gamma2=0.5).verdict == REGION


# ----------------------------------------------------------------------------- all items


def test_all_items_are_records_and_jsonable(scenario):
    # their speed is measured by benchmarks/bench_proof_audit.py (per group of items), not asserted here
    items = L.lemma_items() + A.assumption_items(scenario) + [A.model_consistency(scenario)]
    ids = [i.id for i in items]
    assert len(set(ids)) == len(ids)
    for it in items:
        assert isinstance(it, AuditItem) and it.verdict in VERDICTS and it.summary and it.claim and it.method
        json.dumps(it.to_dict())


def test_check_lists_callable_the_way_the_study_calls_them(scenario):
    import inspect

    for fn in L.LEMMA_CHECKS:
        assert not inspect.signature(fn).parameters  # called fn(), so kappa/threshold keep the paper's values
    assert [fn.__name__ for fn in L.LEMMA_CHECKS] == ["lemma1", "lemma2", "eq12", "lemma3", "lemma4", "lemma5"]
    for fn in A.ASSUMPTION_CHECKS:
        got = fn(scenario) if inspect.signature(fn).parameters else fn()
        assert isinstance(got, AuditItem)


# ----------------------------------------------------------------------------- grades and their arguments


def test_lemma1_kappa_star_enclosure_and_certificate():
    # kappa* from mpmath at 50 digits (independent of the arb code): inside the recorded enclosure
    import mpmath

    item = L.lemma1()
    assert item.grade == "proven"
    rec = next(r for r in item.evidence["rigorous"] if "kappa_star" in r)["kappa_star"]
    with mpmath.workdps(50):
        s = mpmath.findroot(lambda x: 1 - mpmath.tanh(x) - x / mpmath.cosh(x) ** 2, 0.64)
        k = s * (1 - mpmath.tanh(s))
    assert rec["lo"] <= float(k) <= rec["hi"] and rec["hi"] - rec["lo"] < 1e-14
    cert = next(r for r in item.evidence["rigorous"] if r["what"].startswith("F(s) <= kappa"))
    assert cert["certificate"]["status"] == "proven" and cert["certificate"]["region"] == {"s": [0.0, 40.0]}


@pytest.mark.parametrize("kappa, verdict, grade", [(0.2784, FAILS, "counterexample"),
                                                   (0.27846, FAILS, "counterexample"),
                                                   (0.27847, HOLDS, "proven")])
def test_lemma1_grade_just_below_and_just_above_kappa_star(kappa, verdict, grade):
    item = L.lemma1(kappa=kappa)
    assert (item.verdict, item.grade) == (verdict, grade)
    cert = next(r for r in item.evidence["rigorous"] if r["what"].startswith("F(s) <= kappa"))["certificate"]
    if grade == "counterexample":
        s = cert["point"]["s"]
        assert s - s * math.tanh(s) > kappa  # the point re-checked in floats: the margin (>= 4e-7) dwarfs round-off


def test_lemma4_boundary_enclosed_and_threshold_refuted():
    import mpmath

    item = L.lemma4()
    assert item.grade == "proven"
    recs = item.evidence["rigorous"]
    enc = recs[0]["enclosure"]
    assert enc["existence_and_uniqueness_proven"]
    with mpmath.workdps(50):
        assert enc["lo"] <= float(mpmath.atanh(mpmath.mpf(1) / 4)) <= enc["hi"]
    assert any(r["grade"] == "counterexample" and "0.2554" in r["what"] for r in recs)
    vec = next(r for r in recs if "vector form" in r["what"])
    assert vec["certificate"]["status"] == "proven"
    # a threshold above the boundary holds, proven on the stated region; one far below fails by a counterexample
    assert L.lemma4(threshold=0.26).grade == "proven"
    assert L.lemma4(threshold=0.25).grade == "counterexample"


def test_model_and_assumption_grades(scenario):
    got = {it.id: it.grade for it in A.assumption_items(scenario)}
    assert got == {"eq1-4": "proven", "eq5": "counterexample", "eq6-8": "sampled", "sec4-actuator": "counterexample",
                   "assumption1": "proven", "assumption2": "proven", "assumption3": "proven"}
    assert A.model_consistency(scenario).grade == "counterexample"
    # Assumption 3 just outside its rate threshold (gamma1 = 2 a_eta) fails on its sampled check
    assert A.assumption3(scenario, gamma1=2 * scenario.plant.eta_decay).grade == "sampled"


def test_assumption3_bound_on_c_rests_on_checked_identities(scenario):
    recs = A.assumption3(scenario).evidence["rigorous"]
    ball = next(r for r in recs if "on the ball" in r["what"])
    assert ball["grade"] == "proven"
    assert ball["am_gm"]["status"] == "identical" and ball["cubes"]["status"] == "identical"
    # the bound it proves, |bx x1 x2 x3 + bw w1 w2 w3| <= max(|bx|, |bw|) 3^(-3/2) r^3, on samples, and tight at
    # xi = r (1, 1, 1)/sqrt 3, omega = 0 (AM-GM's equality case)
    rng = np.random.default_rng(11)
    bx, bw = 0.7, -1.3
    for _ in range(2000):
        xi, om = rng.normal(size=3) * rng.uniform(0, 2), rng.normal(size=3) * rng.uniform(0, 2)
        r = math.sqrt(xi @ xi + om @ om)
        assert abs(bx * np.prod(xi) + bw * np.prod(om)) <= 1.3 * 3 ** -1.5 * r ** 3 * (1 + 1e-12)
    xi = np.ones(3) / math.sqrt(3)
    assert abs(bw * np.prod(xi)) == pytest.approx(1.3 * 3 ** -1.5, rel=1e-12)
