"""The frequency-free lower bound (kkv_analysis.linear.robust_quadratic): closed forms from both sides.

Quadratic stability against norm-bounded structured uncertainty with constant D
scalings is feasible exactly when ``k * min_D ||D M D^-1||_inf < 1`` (the bounded
real lemma; Boyd, El Ghaoui, Feron and Balakrishnan 1994, section 5.1). Each
case below has that number in closed form, derived in the test, and the real
parametric margin as well, so that the bound is checked just inside (proven up
to within 1 % of it), never outside (no proof past it), and against members.
"""

from __future__ import annotations

import itertools
import math

import control as ct
import numpy as np
import pytest

from kkv_analysis.errors import ParameterError, SimulationTypeError
from kkv_analysis.linear import UncertainSystem, UReal, from_parametric, robust_stability
from kkv_analysis.linear.robust_quadratic import _Channels, quadratic_bound, quadratic_certificate_holds


def _family(A0, terms):
    """``x' = (A0 + sum_i delta_i A_i) x`` with each ``delta_i`` in [-1, 1] as an uncertain system."""
    n = A0.shape[0]
    nominal = ct.ss(A0, np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1)))
    z = (np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1)))
    return from_parametric(nominal, {k: (Ai, *z) for k, Ai in terms.items()},
                           {k: UReal(k, 0.0, -1.0, 1.0) for k in terms})


def _oscillator(zeta):
    """x'' + 2 zeta x' + (1 + delta) x = 0: M(s) = -1 / (s^2 + 2 zeta s + 1)."""
    A0 = np.array([[0.0, 1.0], [-1.0, -2.0 * zeta]])
    return _family(A0, {"d": np.array([[0.0, 0.0], [-1.0, 0.0]])})


def _max_real_pole(A):
    return float(np.max(np.linalg.eigvals(A).real))


def test_one_parameter_is_the_small_gain_number_below_the_real_margin():
    # |M(jw)|^2 = 1 / ((1 - w^2)^2 + 4 zeta^2 w^2) peaks at w^2 = 1 - 2 zeta^2 (zeta < 1/sqrt 2) with value
    # 1 / (4 zeta^2 (1 - zeta^2)): one block, so the quadratic margin is 2 zeta sqrt(1 - zeta^2) = 0.198997 for
    # zeta = 0.1. The real margin is 1 (the stiffness 1 + delta reaches 0): the bound is sound and conservative.
    zeta = 0.1
    k_q = 2 * zeta * math.sqrt(1 - zeta ** 2)
    qb = quadratic_bound(_oscillator(zeta))
    assert k_q / 1.01 <= qb.lower <= k_q
    assert qb.verification["lower"]["holds"] is True
    # just outside: no certificate at 1 % past the closed form, in exact arithmetic
    sys = _Channels.of(_oscillator(zeta))
    from kkv_analysis.linear.robust_quadratic import _riccati
    P = _riccati(sys, np.array(qb.scales), qb.lower, 1e-11)
    assert P is not None
    assert quadratic_certificate_holds(sys, P, np.array(qb.scales), qb.lower)["holds"]
    assert not quadratic_certificate_holds(sys, P, np.array(qb.scales), 1.01 * k_q)["holds"]


def test_the_scales_matter_and_reach_the_real_margin():
    # x1' = -x1 + 4 delta1 x2, x2' = -x2 + delta2 x1: M = [[0, 4/(s+1)], [1/(s+1), 0]] (w1 -> x1 -> z2, ...), and
    # ||D M D^-1|| = max(4 d1/d2, d2/d1) / |s + 1| is least at d2/d1 = 2: 2, so the quadratic margin is 1/2, while
    # unscaled small gain gives 1/4. The members' eigenvalues -1 +- sqrt(4 delta1 delta2) reach 0 at
    # delta1 delta2 = 1/4: the real margin over the box is 1/2 too (delta1 = delta2 = 1/2).
    # The realisation keeps the imbalance in its channels (w1 enters x1 with gain 4, z1 = x2, w2 enters x2, z2 = x1).
    M = ct.ss(-np.eye(2), np.array([[4.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]]),
              np.zeros((3, 3)))
    usys = UncertainSystem(M, ((UReal("d1", 0.0, -1.0, 1.0), 1), (UReal("d2", 0.0, -1.0, 1.0), 1)), ("v",), ("y",))
    qb = quadratic_bound(usys)
    assert 0.5 / 1.01 <= qb.lower <= 0.5
    # the scale s_j = d_j^2 of the block whose z channel carries the gain 4 (z2 = x1, fed by 4 w1), relative to
    # the other: ||D M D^-1|| has entries (d1/d2) * 1 and (d2/d1) * 4, least at d2/d1 = 1/2, s2/s1 = 1/4
    s = np.array(qb.scales)
    assert s[1] / s[0] == pytest.approx(0.25, rel=0.05)
    # from the other side: every vertex and a grid of the box scaled by lower is stable, the corner at 0.5 is not
    worst = max(_max_real_pole(np.array([[-1.0, 4 * a], [b, -1.0]]))
                for a, b in itertools.product(np.linspace(-qb.lower, qb.lower, 21), repeat=2))
    assert worst < 0
    assert _max_real_pole(np.array([[-1.0, 4 * 0.5], [0.5, -1.0]])) >= 0
    r = robust_stability(usys, method="quadratic")
    # robust_stability aims at upper / (1 + gap) (gap 0.02) and stops there
    assert r.lower == pytest.approx(0.5 / 1.02, rel=1e-6)
    assert r.upper == pytest.approx(0.5, rel=1e-6)
    assert r.verification["lower_route"] == "quadratic"


def test_a_tampered_certificate_is_refused():
    usys = _oscillator(0.1)
    qb = quadratic_bound(usys)
    sys = _Channels.of(usys)
    from kkv_analysis.linear.robust_quadratic import _riccati
    P = _riccati(sys, np.array(qb.scales), qb.lower, 1e-11)
    assert not quadratic_certificate_holds(sys, -P, np.array(qb.scales), qb.lower)["holds"]


def test_nominal_unstable_gives_no_bound():
    qb = quadratic_bound(_family(np.array([[0.5]]), {"d": np.array([[1.0]])}))
    assert qb.lower == 0.0
    assert "not Hurwitz" in qb.verification["lower"]


def test_bad_input_is_named():
    with pytest.raises(SimulationTypeError, match="usys"):
        quadratic_bound(np.eye(2))
    with pytest.raises(ParameterError, match="k_max.*-1"):
        quadratic_bound(_oscillator(0.1), k_max=-1.0)
    with pytest.raises(ParameterError, match="grid_points"):
        quadratic_bound(_oscillator(0.1), grid_points=1)
    with pytest.raises(ParameterError, match="method.*'lmi'"):
        robust_stability(_oscillator(0.1), method="lmi")


@pytest.mark.slow
def test_kkv_exact_sub_box_bound_holds_for_re_trimmed_members():
    """The KKV loop's exact sub-box at the nominal trim: the quadratic route proves a bound, and from the other
    side every sampled vertex of the box scaled by it, re-trimmed and re-linearised as its own scenario (not
    the LFT), is stable; the LFT's destabilising member is unstable as its own scenario too."""
    import tomllib

    from conftest import REPO
    from kkv_analysis.linear.kkv_members import verify_member
    from kkv_analysis.linear.kkv_uncertain import closed_loop_family, parametric_model
    from kkv_analysis.studies.monte_carlo import load as load_mc
    from kkv_analysis.studies.robust_stability import box_parameters

    raw = (REPO / "studies" / "monte_carlo.toml").read_bytes()
    mc = load_mc(tomllib.loads(raw.decode()), "monte_carlo.toml", raw)
    model = parametric_model(mc.base, box_parameters(mc.distributions), reference_deg=(10.0, 10.0, 0.0),
                             vertices=4, interior=2, seed=1)
    usys, _ = closed_loop_family(model, coupled=False)
    r = robust_stability(usys)
    assert r.verification["lower_route"] == "quadratic"
    assert r.lower > 1.0 and r.status == "stable_over_box"  # measured 1.129
    by = {p.name: p for p in model.parameters}
    exact = model.exact
    rng = np.random.default_rng(29)
    signs = [np.ones(len(exact)), -np.ones(len(exact))] + [rng.choice([-1.0, 1.0], len(exact)) for _ in range(10)]
    checked = 0
    for sg in signs:
        m = verify_member(model, mc.base, {n: s * r.lower for n, s in zip(exact, sg)},
                          value_of=lambda p, d: p.ureal.value(d))
        if math.isfinite(m.max_real_pole):
            checked += 1
            assert m.max_real_pole < 0, (m.max_real_pole, m.diagnosis)
    assert checked >= 10
    if math.isfinite(r.upper):
        m = verify_member(model, mc.base, {k: by[k].ureal.delta(v) for k, v in r.destabilising.items()},
                          value_of=lambda p, d: p.ureal.value(d))
        # measured: the LFT's member at 1.5 has a_eta = -1.5e-7 1/s (the pole -a_eta through the origin), no
        # vehicle's parameter: unstable as a member of the family, outside the domain as a scenario
        assert m.max_real_pole > 0 or m.diagnosis.startswith("not a member")
        assert r.upper >= r.lower
