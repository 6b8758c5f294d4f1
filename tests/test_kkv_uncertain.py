"""The KKV loop's linearisation over the Monte Carlo box as an affine family (kkv_analysis.linear.kkv_uncertain)
and the verified destabilising members (kkv_analysis.linear.kkv_members).

Expected values are derived here from the plant's equations (1), (8) of Ning, Liu, Wang and Luo (2023) as the
plant block implements them (``xi' = (G(xi) + Delta G) omega``, ``omega' = (J g(u) + d0) / J_true + A_h omega
+ B_h sin(xi) + c_eta eta (xi + omega)``, ``eta' = -a_eta eta + b_xi theta psi gamma + ...``), never by calling
the code under test for them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize as so

from kkv_analysis.errors import ParameterError
from kkv_analysis.linear.kkv_members import destabilising_member, verify_member
from kkv_analysis.linear.kkv_uncertain import (
    NO_EFFECT, ParameterRange, apply_values, classify, closed_loop_family, kept_states, member_linearisation,
    parametric_model, scaled_value,
)
from kkv_analysis.studies.robust_stability.study import box_parameters


REF = (10.0, 10.0, 0.0)


@pytest.fixture(scope="module")
def params(mc):
    return box_parameters(mc.distributions)


@pytest.fixture(scope="module")
def model(mc, params):
    # a small remainder design: the structure, not the bound's size, is under test here
    return parametric_model(mc.base, params, reference_deg=REF, vertices=4, interior=2, seed=1, check_affinity=True)


def _idx(model, name):
    return model.state_names.index(name)


# --------------------------------------------------------------------------- ParameterRange and apply_values


def test_parameter_range_validates_its_range_just_inside_and_outside():
    ParameterRange("plant.eta_decay", 3.0, 1.0, 5.0)
    ParameterRange("plant.eta_decay", 1.0, 1.0, 5.0)  # nominal at an end: inside the closed range
    with pytest.raises(ParameterError, match=r"plant.eta_decay: nominal = 0.999 lies outside its range \[1, 5\]"):
        ParameterRange("plant.eta_decay", 0.999, 1.0, 5.0)
    with pytest.raises(ParameterError, match=r"empty or inverted"):
        ParameterRange("plant.eta_decay", 1.0, 1.0, 1.0)
    with pytest.raises(ParameterError, match=r"empty or inverted"):
        ParameterRange("plant.eta_decay", 1.0, 2.0, 0.5)
    with pytest.raises(ParameterError, match=r"lo must be a finite number; got nan"):
        ParameterRange("plant.eta_decay", 1.0, math.nan, 2.0)
    with pytest.raises(ParameterError, match=r"dotted scenario path"):
        ParameterRange("3x", 1.0, 0.0, 2.0)


def test_apply_values_sets_elements_and_names_a_parameter_the_scenario_lacks(mc):
    sc = apply_values(mc.base, {"plant.delta_G[0][1]": 0.03, "plant.eta_decay": 2.5})
    assert sc.plant.delta_G[0][1] == 0.03 and sc.plant.delta_G[1][0] == 0.0 and sc.plant.eta_decay == 2.5
    with pytest.raises(ParameterError, match=r"the scenario has no parameter 'plant.no_such' \(no field 'no_such'"):
        apply_values(mc.base, {"plant.no_such": 1.0})
    with pytest.raises(ParameterError, match=r"'plant.delta_G\[3\]\[0\]' is no element of 'plant.delta_G' \(shape \(3, 3\)\)"):
        apply_values(mc.base, {"plant.delta_G[3][0]": 1.0})
    with pytest.raises(ParameterError, match=r"plant.eta_decay"):
        apply_values(mc.base, {"plant.eta_decay": -1.0})  # outside the parameter's domain (positive)


def test_parametric_model_names_a_parameter_the_scenario_does_not_have(mc):
    with pytest.raises(ParameterError, match=r"no parameter 'plant.inertia_skew'"):
        parametric_model(mc.base, [ParameterRange("plant.inertia_skew", 1.0, 0.5, 2.0)], reference_deg=REF)
    with pytest.raises(ParameterError, match=r"nominal = 2 is not the scenario's value 3"):
        parametric_model(mc.base, [ParameterRange("plant.eta_decay", 2.0, 1.0, 5.0)], reference_deg=REF)


# --------------------------------------------------------------------------- classification


def test_classification_follows_the_structure_of_the_trim():
    # sin(xi_d[2]) = 0 at roll 0: B_h's third column never reaches the trim; at roll 30 deg it does
    assert classify("plant.delta_h_xi[1][2]", (10, 10, 0)) == "exact"
    assert classify("plant.delta_h_xi[1][2]", (10, 10, 30)) == "trim_coupled"
    assert classify("plant.delta_h_xi[1][0]", (10, 10, 0)) == "trim_coupled"
    # eta* = b_xi theta psi gamma / a_eta is 0 when one angle is 0
    assert classify("plant.eta_decay", (10, 10, 0)) == "exact"
    assert classify("plant.chi_eta_gain", (10, 10, 1e-3)) == "trim_coupled"
    assert classify("plant.delta_G[2][1]", (40, -20, 60)) == "exact"
    assert classify("initial.omega[0]", REF) == "no_effect"
    assert classify("plant.disturbance_phase[1]", REF) == "no_effect"
    assert classify("plant.inertia_scale[0]", REF) == "trim_coupled"
    assert classify("controller.k_xi", REF) == "trim_coupled"  # unknown to the rules: measured, never assumed


def test_left_out_entries_do_not_change_the_linearisation(mc, params, model):
    left = [p for p in params if p.name in model.left_out]
    assert {p.name.split("[")[0] for p in left} == {"initial.omega", "initial.xi_deg", "plant.disturbance_phase",
                                                     "plant.chi_xi_gain"}
    assert all(any(p.name.startswith(k) for k in NO_EFFECT) for p in left)
    moved = member_linearisation(mc.base, {p.name: p.hi for p in left}, reference_deg=REF, loops=False)
    assert np.array_equal(moved.A, model.A0)  # bit for bit: the trim scenario does not read them


# --------------------------------------------------------------------------- exact terms, from the equations


def test_exact_terms_are_the_derivatives_of_the_plant_equations(model):
    i = {n: _idx(model, n) for n in model.state_names}
    xi_d = np.radians(REF)
    expected = {}
    for a in range(3):
        for b in range(3):
            E = np.zeros_like(model.A0)
            E[i[f"plant_xi[{a}]"], i[f"plant_omega[{b}]"]] = 1.0  # d xi_a' / d omega_b = (G + Delta G)_ab
            expected[f"plant.delta_G[{a}][{b}]"] = E
            E = np.zeros_like(model.A0)
            E[i[f"plant_omega[{a}]"], i[f"plant_omega[{b}]"]] = 1.0  # d omega_a' / d omega_b = A_h + ...
            expected[f"plant.delta_h_omega[{a}][{b}]"] = E
        E = np.zeros_like(model.A0)
        E[i[f"plant_omega[{a}]"], i["plant_xi[2]"]] = math.cos(xi_d[2])  # d omega_a'/d gamma = B_h[a][2] cos(gamma)
        expected[f"plant.delta_h_xi[{a}][2]"] = E
    E = np.zeros_like(model.A0)
    E[i["plant_eta"], i["plant_eta"]] = -1.0  # d eta'/d eta = -a_eta
    expected["plant.eta_decay"] = E
    E = np.zeros_like(model.A0)
    for a in range(3):
        E[i[f"plant_omega[{a}]"], i["plant_eta"]] = xi_d[a]  # d omega_a'/d eta = c_eta (xi_a + omega_a), omega = 0
    expected["plant.chi_eta_gain"] = E
    assert set(expected) == set(model.exact)
    for name, E in expected.items():
        # the secant of two re-trimmed, re-linearised members: exact up to the Jacobian's differencing error
        assert np.max(np.abs(model.A_terms[name] - E)) < 1e-6, name
    assert model.affinity_defect < 1e-6


def test_inertia_enters_the_control_effectiveness_as_its_reciprocal(mc):
    # d omega_0'/d u_0 = (J / J_true) g'(u*) = g'(u*) / s; with B_h = 0 the trim's g(u*) = -s_d bias_0 / J_0
    # does not depend on s, so u* solves u + a tanh(u) = -0.02 / 1.0 (actuator linear_plus_tanh, a = 0.5)
    a, target = 0.5, -0.02 / 1.0
    u_star = so.brentq(lambda u: u + a * math.tanh(u) - target, -1.0, 1.0, xtol=1e-15)
    slope = 1.0 + a / math.cosh(u_star) ** 2
    for s in (0.8, 1.2):
        mem = member_linearisation(mc.base, {"plant.inertia_scale[0]": s}, reference_deg=REF)
        names = mem.trim.state_names
        assert abs(mem.trim.u[0] - u_star) < 1e-9
        P_B = np.asarray(mem.P.B)
        assert P_B[names.index("plant_omega[0]"), 0] == pytest.approx(slope / s, rel=1e-7)


# --------------------------------------------------------------------------- remainder and deviation


def test_remainder_does_not_depend_on_the_exact_parameters(mc, model):
    coupled = {"plant.disturbance_scale": 2.7, "plant.delta_h_xi[2][0]": -0.4, "plant.inertia_scale[1]": 0.85}
    exact = {"plant.delta_G[0][1]": 0.04, "plant.delta_h_omega[2][2]": -0.15, "plant.eta_decay": 4.0}
    A1 = member_linearisation(mc.base, coupled, reference_deg=REF, loops=False).A
    A2 = member_linearisation(mc.base, {**coupled, **exact}, reference_deg=REF, loops=False).A
    r1 = A1 - model.affine_A(coupled)
    r2 = A2 - model.affine_A({**coupled, **exact})
    assert np.max(np.abs(r1 - r2)) <= 1e-6 * max(1.0, np.max(np.abs(r1)))


def test_deviation_bounds_hold_at_the_members_they_were_measured_on(mc, model):
    assert model.remainder_samples == model.remainder_vertices + 2 == 6
    # a vertex of the trim-coupled sub-box is one of the design's members (all 10 coordinates at an end)
    coupled = [p for p in model.parameters if model.kinds[p.name] == "trim_coupled"]
    assert len(coupled) == 10
    assert np.all(model.A_coupled >= model.A_remainder * 0)  # entrywise bounds are >= 0
    for name in model.exact:  # exact parameters neither move the trim-coupled deviation nor leave a remainder
        assert name not in [p.name for p in coupled]
    assert model.coverage_grade == "sampled"
    assert model.restricted(model.exact).coverage_grade == "bounded"
    assert np.max(model.restricted(model.exact).A_remainder) == 0.0


def test_lft_family_drops_the_states_the_uncertainty_neither_reaches_nor_sees(model):
    # from the law at the trim (e1 = 0, omega = 0, Theta-hat = 0): the prefilter is autonomous, Delta G-hat's
    # linearisation is -eta_G sigma_G Delta G-hat alone and it enters beta_1 through omega = 0, and r enters
    # only the RBF network, weighted by Theta-hat = 0
    keep = kept_states(model, coupled=False)
    dropped = sorted(set(range(len(model.state_names))) - set(keep.tolist()))
    expected = ([f"controller_dG[{i},{j}]" for i in range(3) for j in range(3)] + ["controller_r"]
                + [f"reference_xr[{k}]" for k in range(3)] + [f"reference_xr_dot[{k}]" for k in range(3)])
    assert sorted(model.state_names[i] for i in dropped) == sorted(expected)
    fam, support = closed_loop_family(model, coupled=False)
    assert support is None and fam.nstates == 62 - 16
    values = {p.name: p.hi for p in model.parameters if model.kinds[p.name] == "exact"}
    A = np.asarray(fam.at(values).A)
    assert np.max(np.abs(A - model.affine_A(values)[np.ix_(keep, keep)])) < 1e-9
    # the eigenvalues of a member are those of the kept block and of the fixed dropped block
    full = np.sort_complex(np.linalg.eigvals(model.affine_A(values)))
    parts = np.sort_complex(np.concatenate([np.linalg.eigvals(A), np.linalg.eigvals(model.A0[np.ix_(dropped, dropped)])]))
    assert np.max(np.abs(full - parts)) < 1e-6 * np.max(np.abs(full))
    fam_box, support = closed_loop_family(model, coupled=True)
    kb = kept_states(model, coupled=True)
    assert support["rows"] > 0
    assert support["bound"] >= np.linalg.norm(model.A_coupled[np.ix_(kb, kb)], 2) * 0.999


# --------------------------------------------------------------------------- members


def test_scaled_value_is_the_lft_normalisation():
    p = ParameterRange("plant.disturbance_scale", 1.0, 0.0, 3.0)
    # bilinear map p0 + a d / (1 + b d), a = 2 u l / (u + l) = 4/3, b = (l - u) / (l + u) = -1/3
    for d in (-1.0, -0.5, 0.0, 0.5, 1.0):
        assert scaled_value(p, d) == pytest.approx(1.0 + (4 / 3) * d / (1 - d / 3), abs=1e-15)
    assert scaled_value(p, -1.0) == pytest.approx(0.0, abs=1e-15) and scaled_value(p, 1.0) == pytest.approx(3.0)


def test_verify_member_names_an_unknown_parameter_and_reports_a_domain_violation(mc, model):
    with pytest.raises(ParameterError, match=r"'plant.nope' is not one of the family's"):
        verify_member(model, mc.base, {"plant.nope": 0.5})
    out = verify_member(model, mc.base, {"plant.disturbance_scale": -1.5})  # the value -0.6 is below 0
    assert math.isnan(out.max_real_pole) and out.diagnosis.startswith("not a member")
    nominal = verify_member(model, mc.base, {})
    assert nominal.stable and nominal.max_real_pole == pytest.approx(model.nominal_max_real_pole, abs=1e-12)


def test_destabilising_member_brackets_the_crossing_from_both_sides(mc, model):
    out = destabilising_member(model, mc.base, max_scale=2.0, iterations=3, bisections=10)
    m, s = out.member, out.stable_below
    assert m is not None and s is not None
    assert m.unstable and s.stable  # just outside: a pole in the right half plane; just inside: none
    assert s.scale < m.scale <= 1.0
    # the bisection's last step halves a bracket that started at most at max_scale
    assert m.scale - s.scale <= 2.0 * 2.0 ** -10 * (1 + 1e-12)
    assert 9.0 < m.frequency < 11.0  # the observer's lightly damped pair (k_d = 0.1), about 10 rad/s
    with pytest.raises(ParameterError, match="iterations must be an integer >= 1"):
        destabilising_member(model, mc.base, iterations=0)


def test_destabilising_member_linearises_each_member_once_and_agrees_with_verify_member(mc, model, monkeypatch):
    import kkv_analysis.linear.kkv_members as km

    calls = []
    plain = km.member_linearisation

    def counted(base, values, **kw):
        calls.append(tuple(sorted(values.items())))
        return plain(base, values, **kw)

    monkeypatch.setattr(km, "member_linearisation", counted)
    out = destabilising_member(model, mc.base, max_scale=2.0, iterations=2, bisections=4)
    # the sensitivities at a bisection's end reuse its linearisation: no member is trimmed twice
    assert len(calls) == len(set(calls)) and len(calls) < out.evaluations
    # the plain check (a fresh trim and linearisation) of the members reported gives the same poles
    for m in (out.member, out.stable_below):
        again = verify_member(model, mc.base, m.deltas)
        assert (again.max_real_pole, again.frequency) == (m.max_real_pole, m.frequency)


def test_exact_terms_from_the_plant_block_equal_the_whole_loop_secants(mc, params, model):
    fast = parametric_model(mc.base, params, reference_deg=REF, vertices=0, interior=0)
    for name in model.exact:
        assert np.max(np.abs(fast.A_terms[name] - model.A_terms[name])) < 1e-6, name
        for a, b in zip(fast.P_terms[name], model.P_terms[name]):
            assert np.max(np.abs(a - b), initial=0.0) < 1e-6, name
    assert fast.evaluations == 1 + 2 * len(fast.trim_coupled)  # the exact ones cost no whole-loop member


def test_small_gain_tolerance_of_a_first_order_loop_is_its_pole():
    from kkv_analysis.linear.kkv_uncertain import small_gain_tolerance

    # x' = -a x + delta x is stable exactly for delta < a; G(jw) = 1 / (jw + a) peaks at w = 0 with 1/a
    a = 2.5
    tol, w = small_gain_tolerance(np.array([[-a]]), np.array([0]), np.array([0]), np.array([0.0, 1.0, 10.0]))
    assert tol == pytest.approx(a, rel=1e-15) and w == 0.0
    # a lightly damped pair: |G| peaks near its natural frequency, 1 / (2 zeta wn^2 ...) for x1'' + 2 z wn x1' + wn^2 x1
    z, wn = 0.01, 10.0
    A = np.array([[0.0, 1.0], [-wn ** 2, -2 * z * wn]])
    tol, w = small_gain_tolerance(A, np.array([1]), np.array([1]), np.linspace(9.0, 11.0, 2001))
    # G = s / (s^2 + 2 z wn s + wn^2): at s = j wn it is 1 / (2 z wn), its maximum
    assert tol == pytest.approx(2 * z * wn, rel=1e-6) and w == pytest.approx(wn, abs=1e-3)


def test_coupled_deviation_at_a_scale_vanishes_at_the_nominal_and_lies_on_the_blocks_support(mc, model):
    from kkv_analysis.studies.robust_stability.study import coupled_deviation_norm

    _, support = closed_loop_family(model, coupled=True)
    assert coupled_deviation_norm(model, mc.base, 0.0, support, samples=1, seed=3) == 0.0  # every member nominal
    half = coupled_deviation_norm(model, mc.base, 0.5, support, samples=2, seed=3)
    # measured on the box scaled by 0.5: on the block's support (else inf) and nonzero
    assert 0.0 < half < math.inf
