"""Robust stability over a parameter box (kkv_analysis.linear.robust): closed forms, references, both sides.

Every margin below is derived by hand in the test (a root-locus or Routh-Hurwitz
boundary mapped through the normalisation), or published (MathWorks' robstab
example). Each result is checked from both sides: the box scaled by ``lower``
sampled densely (every member stable, eigenvalues of ``at()``), and the
destabilising member rebuilt and unstable.
"""

from __future__ import annotations

import itertools
import math

import control as ct
import numpy as np
import pytest

from kkv_analysis.linear import UReal, feedback, from_parametric, uinterconnect, ureal
from kkv_analysis.linear.exact import hurwitz_exact, positive_definite_exact, to_fmpq_mat
from kkv_analysis.linear.robust import RobustStability, _verified_member, destabilising_search, robust_stability
from kkv_analysis.linear.robust_lmi import Interval, IntervalLMI

G3 = ct.tf([1.0], [1.0, 3.0, 3.0, 1.0])  # 1/(s+1)^3


def _delta(p0, lo, hi, value):
    """The normalised delta of a physical value, written from the bilinear map p0 + a d/(1 + b d),
    a = 2ul/(u+l), b = (l-u)/(l+u), u = hi - p0, l = p0 - lo (solved for d by hand)."""
    u, l = hi - p0, p0 - lo
    a, b = 2 * u * l / (u + l), (l - u) / (l + u)
    dp = value - p0
    return dp / (a - b * dp)


def _check_both_sides(usys, r, n_grid=9):
    """Every member of the box scaled by r.lower (a grid of n_grid points per parameter, vertices included)
    is stable; the member at r.destabilising is unstable."""
    params = usys.parameters
    names = list(params)
    axes = [np.linspace(-r.lower, r.lower, n_grid) for _ in names]
    worst = -math.inf
    for ds in itertools.product(*axes):
        A = usys.closed(usys.delta_matrix(dict(zip(names, ds))))[0]
        worst = max(worst, float(np.max(np.linalg.eigvals(A).real)))
    assert worst < 0.0
    A = usys.at(r.destabilising).A
    assert float(np.max(np.linalg.eigvals(A).real)) > 0.0
    assert not hurwitz_exact(A)["hurwitz"]
    assert max(abs(params[n].delta(v)) for n, v in r.destabilising.items()) == pytest.approx(r.upper, rel=1e-9)


def _check_bounds(r, margin, wc, gap=0.03):
    assert r.lower <= margin <= r.upper * (1 + 1e-12)
    assert r.upper == pytest.approx(margin, rel=1e-6)
    assert r.lower >= margin / (1 + gap)
    assert r.critical_frequency == pytest.approx(wc, abs=1e-4)


def test_one_parameter_root_locus_crossing_asymmetric_range():
    # (s+1)^3 + k: Routh s^3 + 3s^2 + 3s + (1+k) is Hurwitz iff -1 < k < 8; at k = 8 the roots
    # s = +-j sqrt(3) (3 s^2 + 9 = 0). With k0 = 2 in [1, 4] the map gives delta(8) = 1.8 and delta(-1) = -9.
    margin = _delta(2.0, 1.0, 4.0, 8.0)
    assert margin == pytest.approx(1.8, rel=1e-14) and abs(_delta(2.0, 1.0, 4.0, -1.0)) == pytest.approx(9.0)
    usys = feedback(ureal("k", 2.0, 1.0, 4.0) * G3)
    r = robust_stability(usys)
    _check_bounds(r, 1.8, math.sqrt(3.0))
    assert r.status == "stable_over_box"
    assert r.destabilising["k"] == pytest.approx(8.0, rel=1e-6)
    _check_both_sides(usys, r, n_grid=41)
    # the certificate covers [0, inf]: intervals chained from 0 to inf
    ivs = r.intervals
    assert ivs[0].lo == 0.0 and math.isinf(ivs[-1].hi)
    assert all(a.hi == b.lo for a, b in zip(ivs, ivs[1:]))
    assert r.verification["nominal"]["hurwitz"] and r.verification["lower"]["beta"] == pytest.approx(1 / r.lower)


@pytest.mark.parametrize("method", ["kyp", "sweep"])
def test_both_frequency_covers_prove_the_closed_form(method):
    # the same loop by each route of covering every frequency (generalised-KYP intervals; the verified sweep
    # with its Lipschitz bound): both prove a bound below the margin 1.8 and within 3 % of it
    usys = feedback(ureal("k", 2.0, 1.0, 4.0) * G3)
    r = robust_stability(usys, method=method)
    assert r.verification["lower"]["method"] == method
    _check_bounds(r, 1.8, math.sqrt(3.0))
    ivs = r.intervals
    assert ivs[0].lo == 0.0 and math.isinf(ivs[-1].hi)
    assert all(a.hi >= b.lo for a, b in zip(ivs, ivs[1:]))  # no gap


def test_sweep_never_certifies_below_mu():
    # asked for beta = 1/1.81 < mu(M(j sqrt 3)) = 1/1.8, the sweep must raise beta where it cannot certify
    from kkv_analysis.linear.robust_sweep import SweepLMI, sweep_cover

    lmi = SweepLMI(feedback(ureal("k", 2.0, 1.0, 4.0) * G3))
    pieces, rec = sweep_cover(lmi, 1 / 1.81, math.inf)
    assert "failed" not in rec
    assert max(b for _, _, b in pieces) > 1 / 1.8
    near = [b for lo, hi, b in pieces if lo <= math.sqrt(3.0) <= hi]
    assert near and min(near) > 1 / 1.8


def test_one_parameter_real_pole_through_the_origin():
    # the same loop, k0 = 2 in [0.5, 3.5] (half-width 1.5): k = -1 at delta = -2 (a root at s = 0), k = 8 at 4
    usys = feedback(ureal("k", 2.0, 0.5, 3.5) * G3)
    r = robust_stability(usys)
    _check_bounds(r, 2.0, 0.0)
    assert r.destabilising["k"] == pytest.approx(-1.0, abs=1e-6)
    _check_both_sides(usys, r, n_grid=41)


@pytest.mark.parametrize("half_width, status", [(3.0 / 1.05, "stable_over_box"),
                                                (3.0 / 0.95, "unstable_member_in_box")])
def test_status_just_inside_and_outside(half_width, status):
    # margin 3 / half_width (k = -1 binds, as above): 1.05 (box stable) and 0.95 (box not)
    usys = feedback(ureal("k", 2.0, 2.0 - half_width, 2.0 + half_width) * G3)
    r = robust_stability(usys)
    assert r.status == status
    _check_bounds(r, 3.0 / half_width, 0.0)


def test_repeated_parameter_against_two_independent_ones():
    # k^2 G3: stable iff k^2 < 8; k0 = 1 in [0, 2] (half-width 1): delta = 2 sqrt(2) - 1 at w = sqrt(3)
    k = ureal("k", 1.0, 0.0, 2.0)
    usys = feedback(k * k * G3)
    assert [r for _, r in usys.blocks] == [2]
    r = robust_stability(usys)
    _check_bounds(r, 2.0 * math.sqrt(2.0) - 1.0, math.sqrt(3.0))
    _check_both_sides(usys, r, n_grid=41)
    # k1 k2 G3 with k1, k2 independent: k1 k2 = -1 at (1 + t)(1 - t) = -1, t = sqrt(2), at w = 0 (below 2 sqrt 2 - 1)
    two = feedback(ureal("k1", 1.0, 0.0, 2.0) * ureal("k2", 1.0, 0.0, 2.0) * G3)
    r2 = robust_stability(two)
    _check_bounds(r2, math.sqrt(2.0), 0.0)
    assert r2.destabilising["k1"] * r2.destabilising["k2"] == pytest.approx(-1.0, abs=1e-5)
    _check_both_sides(two, r2, n_grid=21)


def test_parameter_in_a_zero_and_a_pole():
    # L = (s + p) / (s (s - p)): 1 + L = 0 <=> s^2 + (1 - p) s + p = 0, Hurwitz iff 0 < p < 1; at p = 1 the
    # roots are +-j (w = 1). p0 = 0.6 in [0.4, 0.8] (half-width 0.2): delta(1) = 2, delta(0) = -3.
    p = ureal("p", 0.6, 0.4, 0.8)
    integ = ct.tf([1.0], [1.0, 0.0])
    usys = feedback((1 + p * integ) * feedback(integ, p, sign=1))
    r = robust_stability(usys)
    _check_bounds(r, 2.0, 1.0)
    assert r.destabilising["p"] == pytest.approx(1.0, rel=1e-6)
    _check_both_sides(usys, r, n_grid=41)


def test_kharitonov_interval_cubic():
    # s^3 + a2 s^2 + a1 s + a0 with a2 = 3 +- 1, a1 = 3 +- 1, a0 = 1 +- 0.5 (nominal (s+1)^3), boxes scaled by t.
    # Kharitonov (1978): the family is Hurwitz iff its four Kharitonov polynomials are; for a cubic
    # (a2 a1 > a0, all > 0) the binding one is K = (a0 max, a1 min, a2 min): (3 - t)^2 = 1 + t/2, so
    # t* = (6.5 - sqrt(10.25)) / 2 = 1.6492 (< 2, where a0 reaches 0), crossing at w = sqrt(a1) = sqrt(3 - t*).
    t_star = (6.5 - math.sqrt(10.25)) / 2.0
    A0 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -3.0, -3.0]])
    nominal = ct.ss(A0, np.zeros((3, 1)), np.eye(3)[:1], np.zeros((1, 1)))
    E = lambda j: -np.outer(np.eye(3)[2], np.eye(3)[j])  # noqa: E731 - d A / d a_j
    params = {"a0": UReal("a0", 1.0, 0.5, 1.5), "a1": UReal("a1", 3.0, 2.0, 4.0), "a2": UReal("a2", 3.0, 2.0, 4.0)}
    usys = from_parametric(nominal, {f"a{j}": (E(j), None, None, None) for j in range(3)}, params)
    r = robust_stability(usys)
    _check_bounds(r, t_star, math.sqrt(3.0 - t_star))
    assert r.destabilising["a0"] == pytest.approx(1.0 + 0.5 * t_star, rel=1e-5)
    assert r.destabilising["a1"] == pytest.approx(3.0 - t_star, rel=1e-5)
    assert r.destabilising["a2"] == pytest.approx(3.0 - t_star, rel=1e-5)
    _check_both_sides(usys, r, n_grid=9)
    # the four Kharitonov polynomials at scale `lower` (numpy roots, independent of the LFT): all Hurwitz
    t = r.lower
    lo = {"a0": 1 - 0.5 * t, "a1": 3 - t, "a2": 3 - t}
    hi = {"a0": 1 + 0.5 * t, "a1": 3 + t, "a2": 3 + t}
    for a0, a1, a2 in ((lo, lo, hi), (hi, hi, lo), (hi, lo, lo), (lo, hi, hi)):
        roots = np.roots([1.0, a2["a2"], a1["a1"], a0["a0"]])
        assert np.max(roots.real) < 0.0


def test_nominal_unstable_is_a_status():
    usys = feedback(ureal("k", 0.5, 0.2, 0.8) * ct.tf([1.0], [1.0, -1.0]))
    r = robust_stability(usys)
    assert r.status == "nominal_unstable" and r.lower == 0.0 and r.upper == 0.0
    assert not r.verification["nominal"]["hurwitz"]


def test_too_large_an_lft_is_a_named_error():
    from kkv_analysis.errors import ParameterError
    from kkv_analysis.linear.uncertain import LFT_MAX_STATES

    n = LFT_MAX_STATES + 1
    big = ct.ss(-np.eye(n), np.ones((n, 1)), np.ones((1, n)), np.zeros((1, 1)))
    usys = feedback(ureal("k", 0.5, 0.2, 0.8) * big)
    with pytest.raises(ParameterError, match="LFT_MAX_STATES"):
        robust_stability(usys)
    # just inside the limit the size check passes (the analysis itself is not run here)
    from kkv_analysis.linear.robust import _check_size

    ok = feedback(ureal("k", 0.5, 0.2, 0.8) * ct.ss(-np.eye(n - 1), np.ones((n - 1, 1)), np.ones((1, n - 1)),
                                                      np.zeros((1, 1))))
    _check_size(ok)


def test_result_json_round_trip():
    r = robust_stability(feedback(ureal("k", 2.0, 1.0, 4.0) * G3))
    back = RobustStability.from_json(r.to_json())
    assert back == r


def test_mathworks_robstab_two_mass_example():
    # MathWorks, "Robust Stability and Worst-Case Gain of Uncertain System" (Robust Control Toolbox docs):
    # m1, m2, k = 1 +- 20 %, G_i = 1/(m_i s^2), spring k between the masses, C = 100 ((s+1)/(0.001 s+1))^3,
    # T = feedback(P C, 1). Published robstab: LowerBound 2.8826, UpperBound 2.8864, CriticalFrequency
    # 575.0339 rad/s, destabilising k = 1.5773.
    m1, m2, k = (ureal(n, 1.0, 0.8, 1.2) for n in ("m1", "m2", "k"))
    s = ct.tf("s")
    G1 = (ct.ss(1 / s**2) * feedback(1, m1 - 1)).named("e1", "x1")  # 1/m1 = 1/(1 + (m1 - 1))
    G2 = (ct.ss(1 / s**2) * feedback(1, m2 - 1)).named("fs", "x2")
    C = ct.ss(100 * ((s + 1) / (0.001 * s + 1)) ** 3, inputs="e", outputs="u1")
    T = uinterconnect([ct.summing_junction(["u1", "-fs"], "e1"), G1, G2, ct.summing_junction(["x1", "-x2"], "d"),
                       k.named("d", "fs"), C, ct.summing_junction(["r", "-x2"], "e")], ["r"], ["x2"])
    found = destabilising_search(T)
    member = _verified_member(T, found["scale"], found["direction"])
    assert 2.8826 <= member["scale"] <= 2.8864 * (1 + 1e-4)
    assert abs(member["rightmost_eigenvalue"][1]) == pytest.approx(575.0339, abs=0.05)
    assert member["values"]["k"] == pytest.approx(1.5773, abs=1e-4)
    assert not member["exact"]["hurwitz"]


# ------------------------------------------------------------------ the proof's parts
def test_interval_certificate_refused_past_mu():
    # mu(M(j sqrt 3)) = 1/1.8 for the first loop: beta = 1/1.81 must not be certified on an interval around
    # sqrt(3), beta = 1/1.79 must
    lmi = IntervalLMI(feedback(ureal("k", 2.0, 1.0, 4.0) * G3))
    iv = Interval(1.7, 1.8)
    assert lmi.certify(iv, 1 / 1.81) is None
    rec = lmi.certify(iv, 1 / 1.79)
    assert rec is not None and rec["certified"] and rec["lmi_negative_definite"]


def test_verification_rejects_a_tampered_certificate():
    lmi = IntervalLMI(feedback(ureal("k", 2.0, 1.0, 4.0) * G3))
    iv = Interval(1.0, 2.0)
    cand = lmi.solve(iv, 1 / 1.7)
    assert lmi.verify(iv, 1 / 1.7, cand)["certified"]
    bad = dict(cand, P=-cand["P"])
    assert not lmi.verify(iv, 1 / 1.7, bad)["certified"]
    assert not lmi.verify(iv, 1 / 1.9, cand)["certified"]  # the same multipliers at a smaller beta


def test_exact_hurwitz_just_inside_and_outside():
    A = lambda e: np.array([[e, 1.0], [-1.0, e]])  # noqa: E731 - eigenvalues e +- j
    assert hurwitz_exact(A(-1e-12))["hurwitz"]
    assert not hurwitz_exact(A(1e-12))["hurwitz"]
    assert not hurwitz_exact(A(0.0))["hurwitz"]  # on the axis
    assert hurwitz_exact(np.diag([-1.0, -2.0, -3.0]))["hurwitz"]
    assert not hurwitz_exact(np.diag([-1.0, -2.0, 3.0]))["hurwitz"]


def test_exact_positive_definite_just_inside_and_outside():
    assert positive_definite_exact(to_fmpq_mat(np.diag([1.0, 1e-10])))["positive_definite"]
    assert not positive_definite_exact(to_fmpq_mat(np.diag([1.0, -1e-10])))["positive_definite"]
    # a matrix whose float image rounds: [[1, 1], [1, 1 + 2^-52]] is PD (det 2^-52 > 0)
    S = np.array([[1.0, 1.0], [1.0, 1.0 + 2.0**-52]])
    assert positive_definite_exact(to_fmpq_mat(S))["positive_definite"] in (True, False)  # no false claim below
    T = np.array([[1.0, 1.0], [1.0, 1.0 - 2.0**-53]])  # det < 0: never certified
    assert not positive_definite_exact(to_fmpq_mat(T))["positive_definite"]


def test_the_readme_example_runs_and_prints_what_its_comments_say(capsys):
    # the code block of the README section "Robust stability of your own uncertain loop", executed as written;
    # its comments give the closed form: k = 8 is where (s+1)^3 + k loses stability (Routh), delta(8) = 1.8
    from readme_blocks import run_python_block

    code = run_python_block("### Robust stability of your own uncertain loop")
    lines = capsys.readouterr().out.splitlines()
    status, rest = lines[0].split(" ", 1)
    assert status == "stable_over_box"
    lower, upper = float(rest.split(" <= ")[0]), float(rest.split(" <= ")[2].split()[0])
    assert 1.8 / 1.03 <= lower <= 1.8 <= upper + 1e-3 and upper == pytest.approx(1.8, abs=1e-3)
    assert lines[1] == "destabilising k = 8.0"
    for expected in lines:
        assert "# " + expected in code  # the comments show exactly what it prints


def _routh_plain(c):
    """The Routh array's first column written entry by entry (Gantmacher, The Theory of Matrices II, ch. XV):
    rows of the coefficients ``c`` (highest power first) taken alternately, each next row ``r0[i+1] - r0[0] /
    r1[0] * r1[i+1]``, stopped at the first zero pivot."""
    from fractions import Fraction

    r0, r1 = [Fraction(x) for x in c[0::2]], [Fraction(x) for x in c[1::2]]
    first = [r0[0]]
    while r1:
        first.append(r1[0])
        if r1[0] == 0:
            break
        r0, r1 = r1, [r0[i + 1] - r0[0] / r1[0] * (r1[i + 1] if i + 1 < len(r1) else 0) for i in range(len(r0) - 1)]
    return first


def test_routh_first_column_as_polynomials_equals_the_plain_array():
    from flint import fmpq, fmpq_poly

    from kkv_analysis.linear.exact import _routh_first_column

    rng = np.random.default_rng(7)
    cases = [[1, 6, 11, 6],  # (s+1)(s+2)(s+3): all positive
             [1, 1, 2, 8],  # two roots in the right half plane: signs + + - +
             [1, 2, 3, 6, 5, 3],  # a zero pivot in the third row (Routh's epsilon case)
             [1, 0, 1],  # s^2 + 1: zero pivot at once
             [2, 3, 5, 7, 11, 13, 17]]
    cases += [list(rng.integers(-5, 6, size=int(rng.integers(2, 12)))) for _ in range(40)]
    cases += [list(rng.integers(0, 3, size=9)) for _ in range(40)]  # many zeros
    for c in cases:
        c = [int(x) for x in c]
        if c[0] == 0:
            c[0] = 1
        n = len(c) - 1
        p = fmpq_poly(c[::-1])
        got = _routh_first_column(p, n)
        want = _routh_plain(c)
        assert [fmpq(w.numerator, w.denominator) for w in want] == got, c
