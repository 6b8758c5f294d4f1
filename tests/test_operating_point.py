"""The margin set at one operating point (kkv_analysis.linear.operating_point).

References are independent of the margin code: a gain margin is checked by
scaling the channel and looking at the closed-loop poles of the scaled loop
(stable just inside the margin, unstable just outside), a delay margin by a
high-order Pade delay in the channel, and the orderings of the disk margins
by their definitions (more simultaneous perturbations cannot be tolerated
better than fewer).
"""

from __future__ import annotations

import dataclasses
import json
import math

import control as ct
import numpy as np
import pytest

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.errors import ParameterError
from kkv_analysis.linear import margins as mg
from kkv_analysis.linear.operating_point import (
    WORST_KEYS,
    MarginSettings,
    analyse_operating_point,
    without_frozen_states,
    worst_margins,
)
from kkv_analysis.scenario import Scenario

W = np.logspace(-3, 3, 121)


@pytest.fixture(scope="module")
def nominal():
    return analyse_operating_point(Scenario(), reference_deg=(10.0, 10.0, 0.0),
                                   settings=MarginSettings(omega=W, sigmas=(0.0, 1.0)))


def _max_real_closed(L: ct.StateSpace, scale: np.ndarray) -> float:
    """Largest real part of the poles of feedback(L diag(scale), I), computed from the realisation."""
    m = L.ninputs
    D = np.asarray(L.D) @ np.diag(scale)
    B = np.asarray(L.B) @ np.diag(scale)
    Acl = L.A - B @ np.linalg.solve(np.eye(m) + D, L.C)
    return float(np.max(np.linalg.eigvals(Acl).real))


def test_nominal_point_is_complete_and_json_able(nominal):
    p = nominal
    assert p.status == "stable" and p.trim["residual_inf"] < 1e-9
    # the closed loop rests at the reference with the u that trims the plant alone (trim module docstring)
    assert p.plant_trim["status"] == "trimmed" and p.plant_trim["residual_inf"] < 1e-9
    np.testing.assert_allclose(p.trim["u"], p.plant_trim["u"], rtol=1e-7, atol=1e-9)
    assert p.pole_check["input"]["passed"] and p.pole_check["output"]["passed"]
    assert len(p.input["classical"]) == 3 and len(p.output["classical"]) == 6
    assert set(p.input["disk"]) == {"sigma=0", "sigma=1"}
    w = worst_margins(p)
    assert list(w) == list(WORST_KEYS) and all(math.isfinite(v) and v > 0 for v in w.values())
    text = json.dumps(p.to_dict(), allow_nan=False)  # the study's JSON record: no NaN/inf literals
    rec = json.loads(text)
    assert rec["status"] == "stable" and rec["trim"]["residual_inf"] < 1e-9
    for c in rec["input"]["classical"]:
        assert "gain_margin_upper_frequency" in c and "delay_margin_frequency" in c


def test_worst_frequency_is_the_linearised_observer_pair(nominal):
    # Linearised at e = 0 (the |e|^(1/2) term has derivative 0 there, the sign smoothed by tanh(e/eps_s)),
    # the STDO error obeys e'' + k_d e' + (k_p2/eps_s) e = 0 (docs/design.md, (46)): poles
    # -k_d/2 +- j sqrt(k_p2/eps_s - k_d^2/4). The simultaneous disk margin is set beside that pair.
    o = Scenario().observer
    wn2 = o.k_p2 / o.sign_smoothing
    m = nominal.worst_mode
    assert m["pole_real"] == pytest.approx(-o.k_d / 2, rel=1e-6)
    assert m["pole_imag"] == pytest.approx(math.sqrt(wn2 - o.k_d**2 / 4), rel=1e-6)
    assert m["blocks"]["observer"] > 0.9 and list(m["states"])[0].startswith("observer_")
    assert m["frequency"] == pytest.approx(m["pole_imag"], rel=1e-3)


def test_gain_margins_are_the_stability_boundary(nominal):
    # scale one plant-input channel of L_i (the others closed, unscaled): just inside the margin the
    # closed loop is stable, just outside it is not
    L = nominal.L_i
    for i, c in enumerate(nominal.input["classical"]):
        for k in (float(c["gain_margin_upper"]), float(c["gain_margin_lower"])):
            if not (math.isfinite(k) and k > 0):
                continue
            inside = 1.0 + (k - 1.0) * (1 - 1e-4)
            outside = 1.0 + (k - 1.0) * (1 + 1e-4)
            sc = np.ones(3)
            sc[i] = inside
            assert _max_real_closed(L, sc) < 0, (i, k)
            sc[i] = outside
            assert _max_real_closed(L, sc) > 0, (i, k)


def test_uniform_gain_range_is_the_stability_boundary(nominal):
    # one gain on all three plant inputs (a plant actuator slope k times the model's on every axis)
    u = nominal.input["uniform_gain"]
    for k in (float(u["k_lower"]), float(u["k_upper"])):
        if not (math.isfinite(k) and k > 0):
            continue
        assert _max_real_closed(nominal.L_i, np.full(3, 1.0 + (k - 1.0) * (1 - 1e-4))) < 0
        assert _max_real_closed(nominal.L_i, np.full(3, 1.0 + (k - 1.0) * (1 + 1e-4))) > 0
    assert float(u["k_lower"]) > 0  # a weaker actuator destabilises: there is a finite lower limit


def test_delay_margin_against_a_pade_delay(nominal):
    # a delay of 0.98 DM in the worst input channel keeps the loop stable, 1.02 DM does not
    # (10th-order Pade: its phase error is below 1e-6 rad up to w tau ~ 3, where the crossover is)
    L = nominal.L_i
    dms = [float(c["delay_margin_s"]) for c in nominal.input["classical"]]
    i = int(np.argmin(dms))
    tau = dms[i]
    for factor, stable in ((0.98, True), (1.02, False)):
        num, den = ct.pade(factor * tau, 10)
        delay = ct.ss(ct.tf(num, den))
        blocks = [delay if j == i else ct.ss([], [], [], 1.0) for j in range(3)]
        Dl = ct.append(*blocks)
        cl = ct.feedback(L * Dl, np.eye(3))
        assert bool(np.all(cl.poles().real < 0)) is stable, (factor, tau)


def test_disk_margins_order_as_their_definitions_say(nominal):
    w = worst_margins(nominal)
    tol = 1 + 1e-6
    assert w["disk_alpha_multi_input"] <= w["disk_alpha_lat_input"] * tol
    assert w["disk_alpha_multi_output"] <= w["disk_alpha_lat_output"] * tol
    assert w["disk_alpha_input_output"] <= min(w["disk_alpha_multi_input"], w["disk_alpha_multi_output"]) * tol
    # a balanced disk's gain range is contained in the classical gain range of the same channel
    for c, d in zip(nominal.input["classical"], nominal.input["disk"]["sigma=0"]["loop_at_a_time"]):
        assert float(d["gain_margin_max"]) <= float(c["gain_margin_upper"]) * tol
        assert float(d["gain_margin_min"]) >= float(c["gain_margin_lower"]) / tol


def test_undamped_observer_is_reported_marginal_not_as_numbers():
    # with k_d = 0 the linearised STDO (exact derivative of the |e|^(1/2) term at e = 0 is 0) is an
    # undamped oscillator, s^2 + k_p2/eps_s = 0: poles on the imaginary axis. The loop is marginally stable
    # (within the stated tolerance of the axis), not asymptotically, and no margin of the study is a number
    s = Scenario()
    s = dataclasses.replace(s, observer=dataclasses.replace(s.observer, k_d=0.0))
    p = analyse_operating_point(s, reference_deg=(10.0, 10.0, 0.0), settings=MarginSettings(omega=W))
    assert p.status == "marginal" and "marginally stable" in p.diagnosis and "tolerance" in p.diagnosis
    tol = mg.stability(p.L_i)[2]
    assert abs(p.max_real_pole) <= tol
    # just inside: a little damping (k_d = 1e-3, poles at -5e-4 +- 10j, far beyond the 1e-7 tolerance) is stable
    sk = dataclasses.replace(s, observer=dataclasses.replace(s.observer, k_d=1e-3))
    q = analyse_operating_point(sk, reference_deg=(10.0, 10.0, 0.0), settings=MarginSettings(omega=W))
    assert q.status == "stable" and q.max_real_pole < -tol
    assert all(v is None for v in worst_margins(p).values())
    assert p.input == {} and p.output == {} and p.input_output == {}
    rec = p.to_dict()
    assert rec["worst"]["disk_alpha_input_output"] is None


def test_frozen_states_are_removed_not_counted_as_unstable():
    # a constructed K with one state whose rows of A and B are zero: x' = 0, a constant
    K = ct.ss(np.array([[-1.0, 2.0], [0.0, 0.0]]), np.array([[1.0], [0.0]]), np.array([[1.0, 3.0]]), 0.0,
              states=["a", "frozen"])
    red, frozen = without_frozen_states(K)
    assert frozen == ["frozen"] and red.nstates == 1 and list(red.state_labels) == ["a"]
    w = np.array([0.3, 3.0])
    np.testing.assert_allclose(red.frequency_response(w).complex, K.frequency_response(w).complex, rtol=1e-12)
    # the law without adaptation: the adaptive estimates (dG, Theta) do not move; they are constants
    s = Scenario()
    s = dataclasses.replace(s, controller=dataclasses.replace(s.controller, eta_G=0.0, eta_Theta=0.0))
    p = analyse_operating_point(s, reference_deg=(10.0, 10.0, 0.0), settings=MarginSettings(omega=W))
    assert p.status == "stable" and p.pole_check["input"]["passed"]
    n_dG, n_theta = 9, s.controller.rbf.n_nodes * 3
    assert len(p.frozen_states) == n_dG + n_theta
    assert all(n.startswith(("controller_dG", "controller_theta")) for n in p.frozen_states)
    assert analyse_operating_point(Scenario(), reference_deg=(10.0, 10.0, 0.0),
                                   settings=MarginSettings(omega=W)).frozen_states == []


def test_no_operating_point_is_a_named_diagnosis():
    s = dataclasses.replace(Scenario(), actuator=ActuatorParams(kind="u_tanh_u"))
    p = analyse_operating_point(s, reference_deg=(10.0, 10.0, 0.0), settings=MarginSettings(omega=W))
    assert p.status == "trim_failed" and "closed-loop trim failed" in p.diagnosis
    assert p.plant_trim["status"] == "trim_failed" and "cannot produce" in p.plant_trim["diagnosis"]
    assert all(v is None for v in worst_margins(p).values())


@pytest.mark.parametrize("kwargs, match", [
    ({"omega": [1.0, 2.0]}, "omega: need at least 3"),
    ({"omega": [-1.0, 1.0, 2.0, 3.0]}, "omega"),
    ({"omega": W, "sigmas": (5.0,)}, r"sigmas: .*\[-2, 2\].*5\.0"),
    ({"omega": W, "disturbance": "sine"}, "disturbance: must be one of"),
    ({"omega": W, "trim_tol": 0.0}, "trim_tol: must be in"),
])
def test_bad_settings_name_the_parameter(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        MarginSettings(**kwargs)


def test_balanced_skew_is_always_first():
    st = MarginSettings(omega=W, sigmas=(1.0, 0.0, -1.0))
    assert st.sigmas == (0.0, 1.0, -1.0)
    assert mg.STABILITY_RTOL > 0


def test_disk_margin_curves_figure_agrees_with_the_tables(nominal):
    # the figure's alpha(w) is 1/mu at each plotted frequency: never below the refined margin of the table
    # (that is the minimum over all w), and its dip, on a grid that includes the closed-loop poles'
    # neighbours, comes within 5 % of it -- the plot shows the number the table gives
    from kkv_analysis.studies.margins import figures as figs
    from kkv_analysis.studies.margins.result import (
        NominalModels,
        PointRecord,
        Thresholds,
    )

    # the figure draws from the study's typed record of the point (its linear models and margin records)
    fig = figs.disk_margin_curves(NominalModels.of(nominal), PointRecord.from_point(nominal, Thresholds()), W, 0.5)
    lines = [ln for ln in fig.axes[0].lines if ln.get_label() in (
        "multi-loop, plant input", "multi-loop, plant output", "input and output at once")]
    recs = (nominal.input["disk"]["sigma=0"]["multi_loop"], nominal.output["disk"]["sigma=0"]["multi_loop"],
            nominal.input_output["sigma=0"])
    assert len(lines) == 3
    for ln, rec in zip(lines, recs):
        y = np.asarray(ln.get_ydata(), dtype=float)
        alpha = float(rec["alpha"])
        assert np.nanmin(y) >= alpha * (1 - 1e-6)
        assert np.nanmin(y) <= alpha * 1.05
