"""Margins against published references and closed forms, case by case.

Every case names its source beside its value:

* **pc** -- python-control's own tests, ``control/tests/margin_test.py`` (the
  ``tsys`` fixture, the ``tsys_zmore`` "tricky systems" of Bavafi-Toosi,
  "A note on the gain and phase margin concepts", J. Control Syst. Eng.
  3(1), 2015, the discrete-time cases gh-465 and gh-523, and the Nyquist-
  frequency crossovers);
* **mw** -- MathWorks documentation: ``allmargin`` ("Stability Margins of a
  Transfer Function") and ``diskmargin`` ("Disk Margins of MIMO Feedback
  Loop", both plants; "Sensitivity of Disk-Based Margins" for the skews);
* **csj** -- ControlSystems.jl, ``lib/ControlSystemsBase/test/test_margin_phase.jl``
  (phase-margin branches, delay margins checked by the argument principle);
* **roc** -- RobustAndOptimalControl.jl, ``test/test_diskmargin.jl``
  (disk margins of the Seiler-Packard-Gahinet paper, the spinning
  satellite, a discrete 3x3 loop and its structured singular values);
* **cf** -- a closed form derived in the comment.

Where a peer's reference carries a tolerance, the same tolerance is used;
where our value is a bound (multi-loop mu), the published lower and upper
bounds bracket it. Delay margins are also checked independently of every
library by the argument principle (:func:`n_unstable_delayed`, written here
from the textbook statement): the delayed loop is stable at 0.995 DM and
unstable at 1.005 DM.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from slycot import ab13md

from kkv_analysis.linear import margins as mg
from kkv_analysis.linear import mu

s = control.tf("s")


# ---------------------------------------------------------------------------
# an independent reference: roots of 1 + L(s) exp(-s tau) right of Re s = sigma0
# ---------------------------------------------------------------------------
def _poly_tf(L: control.TransferFunction):
    num = np.asarray(L.num[0][0], dtype=float)
    den = np.asarray(L.den[0][0], dtype=float)
    return num, den


def n_unstable_delayed(L: control.TransferFunction, tau: float, sigma0: float = 1e-7, wmax: float = 1e7) -> int:
    """Number of roots of ``den(s) + num(s) exp(-s tau) = 0`` with ``Re s > sigma0`` (argument principle).

    For a strictly proper rational ``L = num/den``, the roots of ``1 + L e^{-s tau}`` right of the line are
    ``P - (winding number of f(sigma0 + j w) around 0) `` with ``P`` the open-loop poles right of the line
    and ``f = 1 + L e^{-s tau}`` traversed from ``w = -inf`` to ``+inf``; the large semicircle adds nothing
    because ``f -> 1``. The phase increments are summed on a grid refined until each step turns by less
    than 0.2 rad (as ControlSystems.jl's test does).
    """
    num, den = _poly_tf(L)
    P = int(np.sum(np.roots(den).real > sigma0))

    def f(w: float) -> complex:
        z = sigma0 + 1j * w
        return 1.0 + np.polyval(num, z) / np.polyval(den, z) * np.exp(-z * tau)

    w = np.logspace(-10, math.log10(wmax), 2000)
    w = np.concatenate([-w[::-1], [0.0], w])
    total = 0.0
    stack = [(w[i], w[i + 1], f(w[i]), f(w[i + 1])) for i in range(len(w) - 2, -1, -1)]
    while stack:
        a, b, fa, fb = stack.pop()
        d = np.angle(fb / fa)
        if abs(d) > 0.2 and b - a > 1e-14 * max(abs(a), abs(b), 1.0):
            m = 0.5 * (a + b)
            fm = f(m)
            stack.append((m, b, fm, fb))
            stack.append((a, m, fa, fm))
        else:
            total += d
    return int(round(P - total / (2 * math.pi)))


def assert_delay_margin_is_the_boundary(L, dm):
    assert n_unstable_delayed(L, 0.995 * dm) == 0
    assert n_unstable_delayed(L, 1.005 * dm) > 0


# ---------------------------------------------------------------------------
# classical margins, continuous time
# ---------------------------------------------------------------------------
EX21 = 0.002 * (s + 0.02) * (s + 0.05) * (s + 5) * (s + 10) / (
    (s - 0.0005) * (s + 0.0001) * (s + 0.01) * (s + 0.2) * (s + 1) * (s + 100) ** 2)

# (id, L, gm, wp, pm, wg, atol): gm = the gain margin nearer 0 dB (a factor), pm = the phase margin of least
# magnitude [deg]; inf / nan as the source gives them
CLASSICAL = [
    # pc tsys: (s+2)/(s^2+2s+3) -- no crossovers
    ("pc-tf1", (s + 2) / (s**2 + 2 * s + 3), math.inf, math.nan, math.inf, math.nan, 1.5e-3),
    # pc tsys: 1/(s^3+2s^2+3s+4) -- GM 2 at sqrt(3) (cf: phase -180 where 3 w = w^3, |L| = 1/|4 - 2 w^2| = 1/2)
    ("pc-tf2", 1 / (s**3 + 2 * s**2 + 3 * s + 4), 2.0, 1.7321, math.inf, math.nan, 1.5e-3),
    # pc tsys: the 8.75 (4s^2+0.4s+1)/... loop with three gain crossovers
    ("pc-tf4", (8.75 * (4 * s**2 + 0.4 * s + 1)) / ((100 * s + 1) * (s**2 + 0.22 * s + 1))
     / (s**2 / 10.0**2 + 2 * 0.04 * s / 10.0 + 1), 2.2716, 10.0053, 97.5941, 0.0850, 1.5e-3),
    # pc tsys: 1/(1+s) and 3(10+s)/(2+s) -- no crossovers
    ("pc-tf5", 1 / (1 + s), math.inf, math.nan, math.inf, math.nan, 1.5e-3),
    ("pc-tf6", 3 * (10 + s) / (2 + s), math.inf, math.nan, math.inf, math.nan, 1.5e-3),
    # pc tsys: 0.01 (10-s)/((2+s)(1+s)) -- GM 300 at 4 sqrt(2) (cf: phase -180 where w^2 = 32)
    ("pc-tf7", 0.01 * (10 - s) / (2 + s) / (1 + s), 300.0, 5.6569, math.inf, math.nan, 1.5e-3),
    # pc zmore: typem1 K = 2, type0 K = 0.8 and 2, type1, type2, type3, example21 K = 1000, 5000
    ("pc-typem1", 2 * s / (s + 1), math.inf, math.nan, -120.0007, 0.5774, 1.5e-3),
    ("pc-type0-0.8", 0.8 / (s + 1) ** 3, 10.0014, 1.7322, math.inf, math.nan, 1.5e-3),
    ("pc-type0-2", 2.0 / (s + 1) ** 3, 4.000, 1.7322, 67.6058, 0.7663, 1e-2),
    ("pc-type1", (s + 0.1) / s / (s + 1), math.inf, math.nan, 144.9032, 0.3162, 1e-4),
    ("pc-type2", (s + 0.1) / s**2 / (s + 1), math.inf, math.nan, 44.4594, 0.7907, 1e-4),
    ("pc-type3", (s + 0.1) * (s + 0.1) / s**3 / (s + 1), 0.0626, 0.1119, 37.1748, 0.7951, 1.5e-3),
    ("pc-ex21-1000", EX21 * 1000.0, 0.1793, 0.0243, 22.5215, 0.0630, 1e-2),
    ("pc-ex21-5000", EX21 * 5000.0, 4.5596, 0.4385, 21.2101, 0.1868, 1.5e-3),
    # mw allmargin: L = 25/(s^3+10s^2+10s+10): GM 3.6 at sqrt(10) (cf: Routh 10*10 = 10 + 25 k/... ), PM 29.1104
    ("mw-allmargin", 25 / (s**3 + 10 * s**2 + 10 * s + 10), 3.6, 3.1623, 29.1104, 1.7844, 1e-4),
    # csj: 0.5/(s^2+0.2s+1) + 20/(s^2+2s+100), its least phase margin at 1.16742 rad/s; its negative: -9.37304
    ("csj-sum-neg", -(0.5 / (s**2 + 0.2 * s + 1) + 20 / (s**2 + 2 * s + 100)), math.nan, math.nan, -9.37304,
     0.62356, 0.02),
]


@pytest.mark.parametrize("case", CLASSICAL, ids=[c[0] for c in CLASSICAL])
def test_classical_margins_match_the_published_values(case):
    _, L, gm, wp, pm, wg, atol = case
    r = mg.classical_margins(L)
    assert r.status == "stable"
    if not math.isnan(gm):
        assert r.gain_margin == pytest.approx(gm, abs=atol) if math.isfinite(gm) else r.gain_margin == math.inf
    if math.isfinite(wp):
        assert r.gain_margin_frequency == pytest.approx(wp, abs=atol)
    assert r.phase_margin_deg == pytest.approx(pm, abs=atol) if math.isfinite(pm) else r.phase_margin_deg == math.inf
    if math.isfinite(wg):
        assert r.phase_margin_frequency == pytest.approx(wg, rel=1e-3, abs=atol)


def test_every_phase_margin_of_the_three_crossover_loop():
    # pc tsys (returnall, atol 1.5e-2 as there): PMs [97.5941, -157.7844, 134.7359] at [0.0850, 0.9373, 1.0919]
    L = CLASSICAL[2][1]
    r = mg.classical_margins(L)
    np.testing.assert_allclose(r.gain_crossovers, [0.0850, 0.9373, 1.0919], atol=1.5e-3)
    np.testing.assert_allclose(r.phase_margins_deg, [97.5941, -157.7844, 134.7359], atol=1.5e-2)
    # and exactly: each crossover recomputed from the polynomials (|L| = 1 by Brent, the phase there)
    from scipy.optimize import brentq

    num, den = _poly_tf(L)

    def h(w):
        return np.polyval(num, 1j * w) / np.polyval(den, 1j * w)

    for wk, pmk in zip(r.gain_crossovers, r.phase_margins_deg):
        w0 = brentq(lambda w: abs(h(w)) - 1.0, wk * 0.99, wk * 1.01, xtol=1e-15)
        pm = (math.degrees(math.atan2(h(w0).imag, h(w0).real)) + 360.0) % 360.0 - 180.0
        assert wk == pytest.approx(w0, rel=1e-9) and pmk == pytest.approx(pm, abs=1e-7)


def test_least_phase_margin_is_exact_at_its_crossover():
    # csj-sum-neg: the peer's -9.37304 at 0.62356 is given to atol 0.02; recomputed here from the polynomials:
    # |L(j w)| = 1 by bisection, then the phase there
    L = CLASSICAL[-1][1]
    r = mg.classical_margins(L)
    num, den = _poly_tf(L)
    from scipy.optimize import brentq

    def g(w):
        return abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) - 1.0

    w0 = brentq(g, 0.5, 0.7, xtol=1e-15)
    h = np.polyval(num, 1j * w0) / np.polyval(den, 1j * w0)
    pm = math.degrees(math.atan2(h.imag, h.real)) + 180.0
    pm = (pm + 180.0) % 360.0 - 180.0
    assert r.phase_margin_frequency == pytest.approx(w0, rel=1e-9)
    assert r.phase_margin_deg == pytest.approx(pm, abs=1e-7)


def test_conditionally_stable_type3_has_a_lower_gain_margin():
    # pc zmore type3: the margin nearer 0 dB is the lower one, 0.0626 (the loop is unstable for k < 0.0626):
    # checked here on the closed loop itself, just inside and just outside
    L = CLASSICAL[11][1]
    r = mg.classical_margins(L)
    k = r.gain_margin_lower
    assert k == pytest.approx(0.0626, abs=1.5e-3) and r.gain_margin_upper == math.inf
    assert mg.stability(1.001 * k * L)[0] == "stable"
    assert mg.stability(0.999 * k * L)[0] == "unstable"


def test_unstable_closed_loops_have_no_margins():
    # pc zmore example21 with K = 1 (csj: "unstable closed loops without additional delay do not have a
    # delay margin": 27/(s+1)^3, 0.999/(s(s^2+0.002s+1)), 2(s^2+0.01s+1.0201)/(s(s^2+0.01s+1)(s+1)))
    for L in (EX21, 27 / (s + 1) ** 3, 0.999 / (s * (s**2 + 0.002 * s + 1)),
              2 * (s**2 + 0.01 * s + 1.0201) / (s * (s**2 + 0.01 * s + 1) * (s + 1))):
        r = mg.classical_margins(L)
        assert r.status == "unstable" and math.isnan(r.delay_margin_s) and math.isnan(r.gain_margin)
        assert n_unstable_delayed(L, 0.0) > 0  # independent: the undelayed closed loop has RHP roots
    # pc tsys's state-space case (A = [[1, 4], [3, 2]], B = [1; -4], C = [1 0]): python-control reports PM 147.07
    # deg at 2.5483 rad/s, but its closed loop A - B C = [[0, 4], [7, 2]] has poles 1 -+ sqrt(29) = -4.385 and
    # +6.385 (cf: trace 2, det -28): the
    # margins of an unstable loop are not distances to instability, and are NaN here by design
    L = control.ss([[1.0, 4.0], [3.0, 2.0]], [[1.0], [-4.0]], [[1.0, 0.0]], [[0.0]])
    r = mg.classical_margins(L)
    np.testing.assert_allclose(np.sort(mg.closed_loop_poles(L).real), [1 - 29**0.5, 1 + 29**0.5],
                               rtol=1e-9)
    assert r.status == "unstable" and math.isnan(r.phase_margin_deg)


# ---------------------------------------------------------------------------
# delay margins (csj, and the argument principle)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("eps", [0.0, 1e-6, 1e-4])
def test_double_integrator_branch_phase_and_delay_margin(eps):
    # csj: L = 2.7 (s+1)^2 / ((s-eps)^2 (s+eps)); |L(j3)| = 27/27 = 1 (cf, eps = 0), so
    # PM = 2 atan(w) - pi/2 - atan(eps/w) at the crossover and DM = (2 atan 3 - pi/2 - atan(eps/3)) / 3
    L = 2.7 * (s + 1) ** 2 / ((s - eps) ** 2 * (s + eps))
    r = mg.classical_margins(L)
    assert r.status == "stable"
    w = r.phase_margin_frequency
    assert r.phase_margin_deg == pytest.approx(math.degrees(2 * math.atan(w) - math.pi / 2 - math.atan(eps / w)),
                                               abs=1e-7)
    dm = (2 * math.atan(3) - math.pi / 2 - math.atan(eps / 3)) / 3
    assert r.delay_margin_s == pytest.approx(dm, rel=1e-8)
    assert_delay_margin_is_the_boundary(L, r.delay_margin_s)


@pytest.mark.parametrize("L, dm", [
    # csj: open-loop unstable, and widely separated time scales
    (4 * (s + 1) ** 2 / ((s - 1) ** 2 * (0.1 * s + 1)), 0.04442),
    (1e7 / ((s + 1e-4) * (s + 1e4)), 0.0014789),
    # mw allmargin: DM 0.2847 s
    (25 / (s**3 + 10 * s**2 + 10 * s + 10), 0.2847),
], ids=["csj-rhp", "csj-stiff", "mw-allmargin"])
def test_delay_margin_published_and_by_the_argument_principle(L, dm):
    r = mg.classical_margins(L)
    assert r.delay_margin_s == pytest.approx(dm, rel=1e-3)
    assert_delay_margin_is_the_boundary(L, r.delay_margin_s)


def test_least_delay_margin_is_at_another_crossover_than_the_least_phase_margin():
    # csj: 0.5/(s^2+0.2s+1) + 20/(s^2+2s+100): four gain crossovers; least PM at 1.16742 rad/s
    L = 0.5 / (s**2 + 0.2 * s + 1) + 20 / (s**2 + 2 * s + 100)
    r = mg.classical_margins(L)
    assert len(r.gain_crossovers) == 4
    assert r.phase_margin_frequency == pytest.approx(1.16742, rel=1e-3)
    assert_delay_margin_is_the_boundary(L, r.delay_margin_s)


@pytest.mark.parametrize("L, expected", [(0.1 / (s + 1), math.inf), (1 / (s + 1), math.inf)],
                         ids=["csj-0.1", "csj-1"])
def test_no_delay_destabilises_a_loop_whose_gain_stays_below_one(L, expected):
    # csj: delaymargin(tf(0.1, [1, 1])) == Inf; delaymargin(tf(1, [1, 1])) == Inf
    assert mg.classical_margins(L).delay_margin_s == expected
    assert n_unstable_delayed(L, 10.0) == 0 and n_unstable_delayed(L, 1000.0) == 0


def test_a_closed_loop_pole_at_the_origin_has_delay_margin_zero():
    # csj: delaymargin(tf(-1, [1, 1])) == 0: 1 - 1/(s+1) = s/(s+1), a pole at s = 0 that no delay moves.
    # The loop is marginal (cf), with 0 dB gain margin: k L is stable for k < 1, unstable for k > 1.
    L = -1 / (s + 1)
    r = mg.classical_margins(L)
    assert r.status == "marginal"
    assert r.delay_margin_s == 0.0
    assert r.gain_margin_upper == pytest.approx(1.0) and r.gain_margin_db == pytest.approx(0.0, abs=1e-9)
    assert mg.stability(0.99 * L)[0] == "stable" and mg.stability(1.01 * L)[0] == "unstable"


@pytest.mark.parametrize("L, tau_probe", [((2 * s + 1) / (s + 3), 0.1), (2 * s / (s + 1), 0.05),
                                          (3 * (10 + s) / (2 + s), 0.01)],
                         ids=["class1-issue", "class1-typem1", "pc-tf6"])
def test_class1_loops_with_high_frequency_gain_one_or_more_have_delay_margin_zero(L, tau_probe):
    # Class 1 (the toolkit reported 2.3985 s and 7.255 s for the first two): with |L(j inf)| = |D| >= 1 the
    # delayed loop is of neutral type. cf: for large |s|, 1 + L e^{-s tau} ~ 1 + D e^{-s tau} = 0 at
    # e^{-s tau} = -1/D, i.e. s_k = (ln|D| + j (2k+1) pi) / tau (D > 0), Re s_k = ln|D| / tau > 0 for |D| > 1.
    # csj: delaymargin((2s+1)/(s+3)) == 0.
    r = mg.classical_margins(L)
    assert r.status == "stable"
    assert r.delay_margin_s == 0.0 and r.delay_margin_frequency == math.inf
    assert "|L(j inf)|" in r.delay_margin_note and r.high_frequency_gain >= 1.0
    # an RHP root at the probe delay, found by Newton from the asymptotic guess (independent of the package)
    num, den = _poly_tf(control.tf(L))
    D = num[0] / den[0]
    z = (math.log(abs(D)) + 1j * 7 * math.pi) / tau_probe
    for _ in range(60):
        F = np.polyval(den, z) + np.polyval(num, z) * np.exp(-z * tau_probe)
        dF = (np.polyval(np.polyder(den), z) + np.polyval(np.polyder(num), z) * np.exp(-z * tau_probe)
              - tau_probe * np.polyval(num, z) * np.exp(-z * tau_probe))
        z = z - F / dF
    assert abs(np.polyval(den, z) + np.polyval(num, z) * np.exp(-z * tau_probe)) < 1e-6 * abs(z) ** 2
    assert z.real > 0
    if L == (2 * s + 1) / (s + 3):
        # the root at tau = 0.1: 6.93 + 220 j (cf: Re = ln 2 / 0.1 = 6.93)
        assert z.real == pytest.approx(10 * math.log(2), rel=0.02) and z.imag == pytest.approx(220, rel=0.01)


def test_strictly_below_one_at_high_frequency_keeps_the_formula():
    # just inside class 1: |D| = 0.999 < 1 keeps the formula. L = 0.999 (s + 0.5)/(s + 1): |L| rises from 0.4995
    # at w = 0 to 0.999 at w = inf, so |L| < 1 everywhere, no gain crossover and no delay destabilises it (DM = inf;
    # cf: |L e^{-s tau}| < 1 on the imaginary axis, small-gain theorem)
    L = 0.999 * (s + 0.5) / (s + 1)
    r = mg.classical_margins(L)
    assert r.high_frequency_gain == pytest.approx(0.999) and r.delay_margin_s == math.inf
    assert r.delay_margin_note == "" and r.gain_crossovers == ()


# ---------------------------------------------------------------------------
# classes 4 and 5: split integrators, barely stable loops
# ---------------------------------------------------------------------------
def test_class4_split_double_integrator_gives_no_spurious_phase_crossover():
    # (s+0.1)/(s^2(s+1)) as a state-space realisation: the double pole at 0 is split by round-off to +-1.6e-8 j
    # and the toolkit reported crossovers at 1.7e-8 rad/s with GM -303 dB. cf: s^3 + s^2 + k s + 0.1 k has
    # every root in the LHP for every k > 0 (Routh: 1 * k > 0.1 k), so there is no gain margin either way
    L = control.ss((s + 0.1) / (s**2 * (s + 1)))
    r = mg.classical_margins(L)
    assert all(1e-10 < k < 1e10 for k in r.critical_gains)
    assert r.gain_margin_upper == math.inf and r.gain_margin_lower == 0.0
    assert r.phase_margin_deg == pytest.approx(44.4594, abs=1e-4)  # pc zmore type2


def test_class5_barely_stable_loop_is_marginal_and_keeps_its_margins():
    # (s+1e-9)/(s^2(s+1)): closed-loop pole at about -1e-9 (stable, within the tolerance): csj 51.8273 deg
    L = (s + 1e-9) / (s**2 * (s + 1))
    status, poles, tol = mg.stability(L)
    assert status == "marginal" and np.max(poles.real) >= -tol
    r = mg.classical_margins(L)
    assert r.status == "marginal" and r.stability_tolerance == tol
    assert r.phase_margin_deg == pytest.approx(51.8273, abs=1e-2)
    d = mg.disk_margin(L)
    assert d.status == "marginal" and d.alpha > 0


def test_stability_tolerance_just_inside_and_just_outside():
    # a pole at -p: stable when p > tol, marginal when |p| <= tol, unstable when -p > tol
    for p, expected in ((1e-7, "stable"), (1e-10, "marginal"), (-1e-10, "marginal"), (-1e-7, "unstable")):
        L = control.ss([[1.0 - p]], [[1.0]], [[1.0]], 0.0)  # A_cl = A - B C = 1 - p - 1 = -p
        status, _, tol = mg.stability(L)
        assert tol == pytest.approx(mg.STABILITY_RTOL)  # ||A_cl|| < 1
        assert status == expected, (p, status)


# ---------------------------------------------------------------------------
# discrete time
# ---------------------------------------------------------------------------
DISCRETE = [
    # pc gh-465: 2/(s(s+1)(s+2)) sampled at 0.01 s; (GM, PM, w_pc, w_gc) to rtol 1e-5
    ("pc-gh465", control.tf([2], [1, 3, 2, 0]).sample(1e-2), (2.955761, 32.398492, 1.403725, 0.749367), 1e-5),
    ("pc-2/(s+1)^3", control.tf([2], [1, 3, 3, 1]).sample(0.1), (3.4927, 65.4212, 1.6283, 0.76625), 1e-4),
    ("pc-gh523a", control.tf([1.1 * 4 * np.pi**2], [1, 2 * 0.2 * 2 * np.pi, 4 * np.pi**2]).sample(0.05),
     (2.3842, 18.161, 11.712, 8.7478), 1e-4),
    ("pc-gh523b", control.tf([5e4], [1.0, 101.0, 10101.0, 10100.0, 10000.0]).sample(1e-3),
     (18.8766, 26.3564, 9.76358, 2.32933), 1e-5),
]


@pytest.mark.parametrize("case", DISCRETE, ids=[c[0] for c in DISCRETE])
def test_discrete_time_classical_margins(case):
    _, L, (gm, pm, wpc, wgc), rtol = case
    r = mg.classical_margins(L)
    assert r.status == "stable" and r.dt == L.dt
    got = (r.gain_margin, r.phase_margin_deg, r.gain_margin_frequency, r.phase_margin_frequency)
    np.testing.assert_allclose(got, (gm, pm, wpc, wgc), rtol=rtol)


@pytest.mark.parametrize("num, den, gm, status", [([1.0], [1.0, -1.0], 2.0, "stable"),
                                                   ([1.5], [1.0, -0.5], 1.0, "marginal"),
                                                   ([0.4], [1.0, 0.2], 2.0, "stable")])
def test_discrete_phase_crossover_at_the_nyquist_frequency(num, den, gm, status):
    # pc: L(-1) real and negative -> a phase crossover at w = pi/dt with GM -1/L(-1). cf for 1.5/(z-0.5):
    # closed loop z + 1 = 0, a pole on the unit circle: marginal, GM 1 (0 dB)
    L = control.tf(num, den, 1.0)
    r = mg.classical_margins(L)
    assert r.status == status
    assert r.gain_margin == pytest.approx(gm, rel=1e-6) and r.gain_margin_frequency == pytest.approx(math.pi)


def test_discrete_phase_margin_near_an_integrator_and_delay_margin_in_samples():
    # csj: 0.01/(z - (1 - 1e-9)), dt 0.01: PM 89.7135 deg
    r = mg.classical_margins(control.tf([0.01], [1, -(1 - 1e-9)], 0.01))
    assert r.phase_margin_deg == pytest.approx(89.7135, abs=1e-2)
    # csj: 0.5/(z-1), Ts 0.2: crossover w = 2 asin(0.25)/Ts; DM = (pi/2 - w Ts/2)/(w Ts) samples (cf:
    # |0.5/(e^{jwT} - 1)| = 0.25/|sin(wT/2)| = 1; angle L = -(pi/2 + wT/2), so PM = pi/2 - wT/2)
    Ts = 0.2
    r = mg.classical_margins(control.tf([0.5], [1, -1], Ts))
    w = 2 * math.asin(0.25) / Ts
    samples = (math.pi / 2 - w * Ts / 2) / (w * Ts)
    assert r.delay_margin_s == pytest.approx(samples * Ts, rel=1e-8)
    assert "sampling periods" in r.delay_margin_note


def test_discrete_disk_margin_equals_a_dense_sweep_of_the_sensitivity():
    # cf: SISO alpha = 1 / max_w |S(e^{jw dt}) - 1/2|; the sweep is done here with numpy on the polynomials
    Ld = control.tf([2], [1, 3, 3, 1]).sample(0.1)
    d = mg.disk_margin(Ld)
    num, den = _poly_tf(Ld)
    w = np.linspace(0.0, math.pi / 0.1, 200001)
    z = np.exp(1j * w * 0.1)
    S = np.polyval(den, z) / (np.polyval(den, z) + np.polyval(num, z))
    assert d.alpha == pytest.approx(1.0 / np.max(np.abs(S - 0.5)), rel=1e-6)
    assert d.dt == 0.1 and d.frequency <= math.pi / 0.1


def test_discrete_grid_above_nyquist_is_refused():
    Ld = control.tf([2], [1, 3, 3, 1]).sample(0.1)
    with pytest.raises(mg.ParameterError, match="Nyquist"):
        mg.classical_margins(Ld, omega=np.logspace(-2, 3, 50))


# ---------------------------------------------------------------------------
# disk margins, SISO
# ---------------------------------------------------------------------------
L25 = 25 / (s**3 + 10 * s**2 + 10 * s + 10)


def test_disk_margin_of_the_paper_example():
    # roc: w0 1.94, gamma_min 0.63, gamma_max 1.59, alpha 0.46 (atol 0.02); pc: DGM 4.05 dB, DPM 25.8 deg (0.1);
    # mw: balanced GainMargin [0.6273 1.5942], T-based (sigma = -1) [0.5136 1.4864]
    d = mg.disk_margin(L25)
    assert d.alpha == pytest.approx(0.46, abs=0.02) and d.frequency == pytest.approx(1.94, abs=0.02)
    assert d.gain_margin_min == pytest.approx(0.6273, abs=1e-4) and d.gain_margin_max == pytest.approx(1.5942, abs=1e-4)
    assert d.gain_margin_db == pytest.approx(4.05, abs=0.1) and d.phase_margin_deg == pytest.approx(25.8, abs=0.1)
    t = mg.disk_margin(L25, sigma=-1.0)
    assert t.gain_margin_min == pytest.approx(0.5136, abs=1e-4) and t.gain_margin_max == pytest.approx(1.4864, abs=1e-4)


def test_s_based_disk_margin_is_the_least_distance_to_minus_one():
    # pc: for SISO the sigma = 1 disk margin equals stability_margins' sm; recomputed here on a dense grid
    d = mg.disk_margin(L25, sigma=1.0)
    w = np.logspace(-2, 3, 400001)
    num, den = _poly_tf(L25)
    dist = np.min(np.abs(1 + np.polyval(num, 1j * w) / np.polyval(den, 1j * w)))
    assert d.alpha == pytest.approx(dist, rel=1e-6)


@pytest.mark.parametrize("alpha, sigma, pm", [
    # class 2 (the toolkit gave 120 and 66.4 deg). cf: alpha = 6, sigma = 0: intercepts f(-6) = -2/4 = -1/2,
    # f(6) = 4/-2 = -2; cos PM = (1 + 1)/(-2.5) = -0.8, PM = 143.130 deg
    (6.0, 0.0, math.degrees(math.acos(-0.8))),
    # cf: alpha = 1.5, sigma = 1: f = 1/(1 - d); f(-1.5) = 0.4, f(1.5) = -2; cos PM = (1 - 0.8)/(-1.6) = -0.125
    (1.5, 1.0, math.degrees(math.acos(-0.125))),
    # cf, just inside (the inside of a circle): alpha = 1.9, sigma = 0: f(-1.9) = 0.05/1.95, f(1.9) = 1.95/0.05;
    # cos PM = 2/(0.05/1.95 + 39)
    (1.9, 0.0, math.degrees(math.acos(2 / (0.05 / 1.95 + 39.0)))),
    # cf, the half plane: alpha = 2, sigma = 0: f(-2) = 0, cos PM = 0, PM = 90
    (2.0, 0.0, 90.0),
    # cf, just outside: alpha = 2.1: f(-2.1) = -0.05/2.05, f(2.1) = -2.05/0.05; cos PM = 2/(-(0.05/2.05 + 41))
    (2.1, 0.0, math.degrees(math.acos(-2 / (0.05 / 2.05 + 41.0)))),
])
def test_class2_disk_phase_margin_with_the_signed_intercepts(alpha, sigma, pm):
    gmin, gmax, got = mg.disk_gain_phase(alpha, sigma)
    assert got == pytest.approx(pm, abs=1e-9)
    if alpha >= 2.0 and sigma == 0.0:
        assert gmin == 0.0 and gmax == math.inf


def test_class2_end_to_end_disk_margin_beyond_two():
    # cf: L = 2(s+1)/(s+2): S = (s+2)/(3s+4), S - 1/2 = -s/(2(3s+4)), sup |.| = 1/6 at w = inf: alpha = 6, PM 143.13
    d = mg.disk_margin(2 * (s + 1) / (s + 2))
    assert d.alpha == pytest.approx(6.0, rel=1e-9)
    assert d.phase_margin_deg == pytest.approx(math.degrees(math.acos(-0.8)), abs=1e-7)
    assert d.gain_margin_min == 0.0 and d.gain_margin_max == math.inf


def test_disk_margin_curve_beyond_two_at_high_frequency():
    # roc: 6.25 (s+3)(s+5)/(s (s+1)^2 (s^2+0.18s+100)) at w = 200: alpha > 2, gamma_min ~ 0 (1e-6), PM ~ 90 (1e-4)
    L = 6.25 * (s + 3) * (s + 5) / (s * (s + 1) ** 2 * (s**2 + 0.18 * s + 100))
    c = mg.disk_margin_curve(L, [150.0, 200.0, 250.0])
    i = 1
    assert c.alpha[i] > 2.0 and c.gain_margin_min[i] == pytest.approx(0.0, abs=1e-6)
    assert c.phase_margin_deg[i] == pytest.approx(90.0, abs=1e-4)
    # and its minimum over a fine grid is the disk margin
    w = np.logspace(-2, 3, 4001)
    assert np.min(mg.disk_margin_curve(L, w).alpha) == pytest.approx(mg.disk_margin(L).alpha, rel=1e-4)


# ---------------------------------------------------------------------------
# disk margins, MIMO
# ---------------------------------------------------------------------------
def _satellite(c=((1.0, 10.0), (-10.0, 1.0))):
    return control.ss([[0, 10], [-10, 0]], np.eye(2), np.array(c), np.zeros((2, 2)))


def test_spinning_satellite_loop_at_a_time_and_multi_loop_in_one_call():
    # roc: loop_diskmargin(K P)[1].alpha = 2, gamma_max > 1e10, phi_m = 90; diskmargin(K P).alpha = 0.0998
    # (atol 0.002, Seiler et al. 2020); sim_diskmargin(P, K).alpha = 0.0499 (atol 0.002)
    P = _satellite()
    K = control.ss([], [], [], np.eye(2))
    d = mg.disk_margin(K * P)
    assert d.loop == "mimo" and d.alpha == pytest.approx(0.0998, abs=0.002)
    assert len(d.loop_at_a_time) == 2
    for c in d.loop_at_a_time:
        assert c.alpha == pytest.approx(2.0, rel=1e-9) and c.gain_margin_max > 1e10
        assert c.phase_margin_deg == pytest.approx(90.0, abs=1e-6)
    assert d.alpha_loop_at_a_time == pytest.approx(2.0, rel=1e-9)
    assert mg.simultaneous_disk_margin(P, K).alpha == pytest.approx(0.0499, abs=0.002)


@pytest.mark.parametrize("c, lb, ub, gm, pm, freq", [
    # mw "Disk Margins of MIMO Feedback Loop", c = [1 10; -10 1], C = [1 -2; 0 1], plant output:
    # DiskMargin (lower bound) 0.3754, UpperBound 0.3762, GainMargin [0.6839 1.4621], PM 21.2607, Frequency 0
    (((1.0, 10.0), (-10.0, 1.0)), 0.3754, 0.3762, (0.6839, 1.4621), 21.2607, 0.0),
    # mw, c = [1 8; -10 1]: 0.4890 / 0.4899, GainMargin [0.6071 1.6472], PM 27.4762, Frequency 0.2250
    (((1.0, 8.0), (-10.0, 1.0)), 0.4890, 0.4899, (0.6071, 1.6472), 27.4762, 0.2250),
], ids=["mw-c10", "mw-c8"])
def test_mathworks_mimo_disk_margin_is_within_the_published_bounds(c, lb, ub, gm, pm, freq):
    P = _satellite(c)
    C = control.ss([], [], [], [[1.0, -2.0], [0.0, 1.0]])
    d = mg.disk_margin(P * C)
    assert lb - 1e-4 <= d.alpha <= ub + 1e-4
    assert d.alpha <= d.alpha_upper <= ub + 1e-4
    # the disk's margins follow from alpha; compared at the published precision of alpha (1e-3 relative)
    assert d.gain_margin_min == pytest.approx(gm[0], rel=2e-3) and d.gain_margin_max == pytest.approx(gm[1], rel=2e-3)
    assert d.phase_margin_deg == pytest.approx(pm, rel=3e-3)
    assert d.frequency == pytest.approx(freq, abs=0.02)
    assert all(x.alpha == pytest.approx(2.0, rel=1e-6) for x in d.loop_at_a_time)  # mw DMo(1), DMo(2)


@pytest.mark.parametrize("n", [3, 4])
def test_class3_one_way_coupled_loops(n):
    # class 3 (LinAlgError before): L = C/s with C upper triangular, positive diagonal. cf: S = s (sI + C)^-1 is
    # upper triangular with S_ii = s/(s + c_ii); mu of a triangular matrix (diagonal scalar blocks) is the
    # largest |diagonal entry| (det(I - M Delta) = prod(1 - m_ii delta_i)), and |S_ii - 1/2| = 1/2 at every w:
    # alpha = 2 exactly, multi-loop and loop at a time
    Cm = np.triu(np.arange(1.0, n * n + 1).reshape(n, n))
    L = control.ss(np.zeros((n, n)), np.eye(n), Cm, np.zeros((n, n)))
    d = mg.disk_margin(L)
    assert d.alpha == pytest.approx(2.0, rel=1e-9) and d.exact
    M = np.triu(np.ones((n, n)) * (1 + 2j)) + np.diag(np.arange(1.0, n + 1))
    assert mu.mu_upper(M) == pytest.approx(np.max(np.abs(np.diag(M))), rel=1e-9)
    assert mu.mu_lower(M) == pytest.approx(np.max(np.abs(np.diag(M))), rel=1e-9)
    assert len(mu.irreducible_blocks(M)) == n


def test_discrete_3x3_loop_at_a_time_margin_at_one_frequency():
    # roc: loop_diskmargin(L3, 0, 4.05)[1].alpha = 0.794418036911981 (rtol 1e-3), L3 discrete with Ts = 0.01
    c = mg.disk_margin_curve(_L3(), [4.05], loop="siso", channel=0)
    assert c.alpha[0] == pytest.approx(0.794418036911981, rel=1e-3)


def _L3():
    A = np.array([[1.0, 0.0, 9.84, 0.0, 0.0], [0.0, 1.0, 0.01, 2.14634e-6, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0, -1.73983959887], [0.0, 0.0, 0.0, 0.0, 0.56597684805]])
    B = np.array([[0.0, 4.901416e-5, 0.00019883877999999998], [0.0, 0.0, 0.0], [0.0, 0.0, 4.0414389999999996e-5],
                  [0.0, -0.02004649371, 0.0], [0.0, -0.00490141631, 0.0]])
    C = np.array([[0.0, -0.83516488404, 0.0, 0.0, 0.0], [186.74725411661, 0.0, 0.0, 0.0, 0.0],
                  [-7.44299057498, 0.0, 7035.08410814126, 0.0, 0.0]])
    D = np.array([[0.0, 0.0, 0.0], [34875.36444283988, 0.0, 0.0], [48304.01940122544, 0.0, 0.0]])
    return control.ss(A, B, C, D, 0.01)


def test_structured_singular_value_of_a_discrete_frequency_response():
    # roc: mu of L3(e^{j w Ts}) at w = [0.01, 0.1, 1, 10, 100] (rtol 1e-6): the second of each published pair
    ref = 1e5 * np.array([2.961017564832289, 0.029880921297303, 0.000452684368322, 0.000033712186847,
                          0.000003488286208])
    w = np.array([0.01, 0.1, 1.0, 10.0, 100.0])
    z = np.exp(1j * w * 0.01)
    L3 = _L3()
    H = [np.asarray(L3.C @ np.linalg.solve(zk * np.eye(5) - L3.A, L3.B) + L3.D) for zk in z]  # numpy, not the package
    np.testing.assert_allclose([mu.mu_upper(h) for h in H], ref, rtol=1e-6)
    # roc: mu of feedback(L3, I) over exp10(-2..2, 300): ~1 at 0.01 (1e-3), max 2.503148529400597 (1e-3)
    T = control.feedback(L3, control.ss([], [], [], np.eye(3), 0.01))
    w = np.logspace(-2, 2, 300)
    vals = [mu.mu_upper(h) for h in mg._freqresp(T, w)]
    assert vals[0] == pytest.approx(1.0, rel=1e-3) and max(vals) == pytest.approx(2.503148529400597, rel=1e-3)


def test_uniform_disk_margin_of_identical_channels_is_the_siso_margin():
    # cf: one factor f on both channels of diag(L25, L25) is f on each copy of L25: the SISO disk margin
    L = control.append(control.ss(L25), control.ss(L25))
    u = mg.disk_margin(L, loop="uniform")
    assert u.alpha == pytest.approx(mg.disk_margin(L25).alpha, rel=1e-9) and u.exact
    # and never below the multi-loop margin (a repeated scalar is a special case of independent scalars)
    assert u.alpha >= mg.disk_margin(L, loop="mimo").alpha * (1 - 1e-9)


# ---------------------------------------------------------------------------
# mu with other block structures
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n, seed", [(3, 1), (4, 2)])
def test_mu_block_structures_closed_forms_and_ab13md(n, seed):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    # cf: one repeated complex scalar block delta I: det(I - delta M) = 0 first at |delta| = 1/rho(M)
    lo, up = mu.mu_bounds_blocks(M, [("scalar", n)])
    rho = np.max(np.abs(np.linalg.eigvals(M)))
    assert lo == pytest.approx(rho, rel=1e-7) and up == pytest.approx(rho, rel=1e-6)
    # cf: one full complex block: mu = sigma_max(M)
    lo, up = mu.mu_bounds_blocks(M, [("full", n)])
    smax = np.linalg.svd(M, compute_uv=False)[0]
    assert lo == pytest.approx(smax, rel=1e-7) and up == pytest.approx(smax, rel=1e-9)
    # AB13MD (SLICOT) takes full complex blocks: a 2x2 full block and scalars
    ref = ab13md(M, np.array([2] + [1] * (n - 2)), 2 * np.ones(n - 1, dtype=int))[0]
    lo, up = mu.mu_bounds_blocks(M, [("full", 2)] + [("scalar", 1)] * (n - 2))
    assert lo <= ref * (1 + 1e-6) and up == pytest.approx(ref, rel=1e-6)
    # the scalar structure agrees with the multi-loop bound
    lo, up = mu.mu_bounds_blocks(M, [("scalar", 1)] * n)
    assert up == pytest.approx(mu.mu_upper(M), rel=1e-6)


def test_mu_blocks_reject_a_wrong_structure():
    M = np.eye(3, dtype=complex)
    with pytest.raises(ValueError, match="add up"):
        mu.mu_bounds_blocks(M, [("scalar", 2)])
    with pytest.raises(ValueError, match="kind"):
        mu.mu_bounds_blocks(M, [("real", 3)])


def test_disk_margin_curve_names_the_loop_it_is_of():
    """A SISO loop gives a 'siso' curve; a 2x2 loop a 'mimo' one, or 'siso' when taken loop-at-a-time."""
    s = control.tf("s")
    g = control.ss(2 / (s + 1))
    assert mg.disk_margin_curve(g, [1.0]).loop == "siso"
    L2 = control.append(g, g)
    assert mg.disk_margin_curve(L2, [1.0]).loop == "mimo"
    assert mg.disk_margin_curve(L2, [1.0], loop="siso", channel=0).loop == "siso"


def test_stability_margin_and_delay_margin_in_samples():
    # min_w |1 + L(jw)| against python-control's stability_margins (its own computation from the polynomials:
    # the stationary points of |1 + L|^2), here L = 25/(s^3 + 10 s^2 + 10 s + 10)
    s = control.tf("s")
    L = 25 / (s**3 + 10 * s**2 + 10 * s + 10)
    _, _, sm, _, _, wsm = control.stability_margins(L)
    r = mg.classical_margins(L)
    assert r.stability_margin == pytest.approx(sm, rel=1e-9)
    assert r.stability_margin_frequency == pytest.approx(wsm, rel=1e-6)
    assert math.isnan(r.delay_margin_samples)  # continuous time
    # 0.5/(z - 1), Ts 0.2: |1 + L|^2 = |z - 0.5|^2 / |z - 1|^2 = (1.25 - c)/(2 - 2c), c = cos(w Ts), increasing in c,
    # least at c = -1 (the Nyquist frequency pi/Ts): 1.5/2 = 0.75. Delay margin in samples: as in the test above
    Ts = 0.2
    r = mg.classical_margins(control.tf([0.5], [1, -1], Ts))
    assert r.stability_margin == pytest.approx(0.75, rel=1e-9)
    assert r.stability_margin_frequency == pytest.approx(math.pi / Ts, rel=1e-9)
    w = 2 * math.asin(0.25) / Ts
    assert r.delay_margin_samples == pytest.approx((math.pi / 2 - w * Ts / 2) / (w * Ts), rel=1e-8)
    # 1.5/(z - 0.5): closed-loop pole at z = -1 on the unit circle (marginal): L touches -1, margin 0
    r = mg.classical_margins(control.tf([1.5], [1, -0.5], 1.0))
    assert r.status == "marginal" and r.stability_margin == 0.0
