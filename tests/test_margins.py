"""Tests of kkv_analysis.linear.margins.

Every reference value carries its source beside it: a closed-form derivation
(given in the comment), a published value (python-control's own test suite,
``control/tests/margin_test.py`` of python-control 0.10.x, whose SISO example
``L = 25/(s^3 + 10 s^2 + 10 s + 10)`` and spinning-satellite MIMO example are
taken from the MathWorks ``diskmargin`` documentation), or an independent
brute-force computation done here (a dense frequency sweep, a Pade-delay
closed loop, a destabilising perturbation built and checked by its
determinant).
"""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from kkv_analysis.errors import ParameterError
from kkv_analysis.linear import margins as mg
from kkv_analysis.linear import mu

s = control.tf("s")


def ss(g):
    return control.ss(g)


def resp(sys, w):
    """(N, p, m) frequency response, independent of the module's helper."""
    H = np.asarray(sys.horner(1j * np.atleast_1d(w)))
    return np.moveaxis(H, -1, 0)


# ---------------------------------------------------------------------------
# nominal stability
# ---------------------------------------------------------------------------
def test_nominal_stability_poles_match_feedback():
    L = ss(2 / (s + 1) ** 3)
    ok, poles = mg.nominally_stable(L)
    ref = control.feedback(L, 1).poles()
    assert ok
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(ref), atol=1e-10)
    # K = 8 puts the closed loop on the stability boundary (GM = 8, below)
    assert not mg.nominally_stable(ss(8 / (s + 1) ** 3))[0]
    # static loops: 1 + D invertible -> stable; D = -1 -> ill posed
    assert mg.nominally_stable(control.ss([], [], [], 0.5))[0]
    assert not mg.nominally_stable(control.ss([], [], [], -1.0))[0]


# ---------------------------------------------------------------------------
# classical margins against closed forms
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("K", [1.0, 4.0])
def test_k_over_s_s_plus_1(K):
    # L = K/(s(s+1)): |L(jw)| = K/(w sqrt(1+w^2)) = 1  <=>  w^4 + w^2 - K^2 = 0,
    # w_c^2 = (sqrt(1+4K^2) - 1)/2; phase = -90 - atan(w_c) deg, so
    # PM = 90 - atan(w_c) deg, DM = (pi/2 - atan w_c)/w_c; the phase never
    # reaches -180: GM = inf.
    wc = math.sqrt((math.sqrt(1 + 4 * K**2) - 1) / 2)
    pm = 90 - math.degrees(math.atan(wc))
    dm = (math.pi / 2 - math.atan(wc)) / wc
    r = mg.classical_margins(ss(K / (s * (s + 1))))
    assert r.stable
    assert r.phase_margin_frequency == pytest.approx(wc, rel=1e-9)
    assert r.phase_margin_deg == pytest.approx(pm, rel=1e-9)
    assert r.delay_margin_s == pytest.approx(dm, rel=1e-9)
    assert math.isinf(r.gain_margin) and r.phase_crossovers == ()
    # cross-check with python-control
    _, pm_pc, _, _, wp_pc, _ = control.stability_margins(ss(K / (s * (s + 1))))
    assert r.phase_margin_deg == pytest.approx(pm_pc, rel=1e-7)
    assert r.phase_margin_frequency == pytest.approx(wp_pc, rel=1e-7)


def test_third_order_lag():
    # L = K/(s+1)^3: phase -180 at 3 atan(w) = pi -> w = tan(60 deg) = sqrt(3);
    # |L(j sqrt 3)| = K / 4^(3/2) = K/8 -> GM = 8/K. |L| = 1 at
    # w = sqrt(K^(2/3) - 1), PM = 180 - 3 atan(w) deg.
    K = 2.0
    r = mg.classical_margins(ss(K / (s + 1) ** 3))
    assert r.gain_margin == pytest.approx(8 / K, rel=1e-9)
    assert r.gain_margin_db == pytest.approx(20 * math.log10(8 / K), rel=1e-9)
    assert r.gain_margin_frequency == pytest.approx(math.sqrt(3), rel=1e-9)
    assert r.gain_margin_lower == 0.0
    wg = math.sqrt(K ** (2 / 3) - 1)
    assert r.phase_margin_frequency == pytest.approx(wg, rel=1e-9)
    assert r.phase_margin_deg == pytest.approx(180 - 3 * math.degrees(math.atan(wg)), rel=1e-9)
    gm_pc, pm_pc, *_ = control.stability_margins(ss(K / (s + 1) ** 3))
    assert r.gain_margin == pytest.approx(gm_pc, rel=1e-7)
    assert r.phase_margin_deg == pytest.approx(pm_pc, rel=1e-7)


def test_pure_integrator_delay_margin():
    # L = w0/s: |L| = 1 at w0, phase -90 -> PM = 90 deg, DM = (pi/2)/w0.
    w0 = 2.0
    r = mg.classical_margins(ss(w0 / s))
    assert r.phase_margin_deg == pytest.approx(90.0, abs=1e-9)
    assert r.phase_margin_frequency == pytest.approx(w0, rel=1e-10)
    assert r.delay_margin_s == pytest.approx(math.pi / (2 * w0), rel=1e-10)
    assert math.isinf(r.gain_margin)


def test_conditionally_stable_lower_gain_margin():
    # L = K (s+1)^2 / s^3: 1 + k L = 0 <=> s^3 + kK s^2 + 2kK s + kK = 0;
    # Routh: stable iff (kK)(2kK) > kK, i.e. kK > 1/2. For K = 2 the gain may
    # fall to k = 1/4 (-12.04 dB) and rise without bound; at kK = 1/2 the
    # polynomial is (s^2 + 1)(s + 1/2): the phase crossover is w = 1.
    r = mg.classical_margins(ss(2 * (s + 1) ** 2 / s**3))
    assert r.stable
    assert r.gain_margin_lower == pytest.approx(0.25, rel=1e-9)
    assert r.gain_margin_lower_frequency == pytest.approx(1.0, rel=1e-9)
    assert math.isinf(r.gain_margin_upper)
    assert r.gain_margin == pytest.approx(0.25, rel=1e-9)  # the one nearer 0 dB
    assert r.gain_margin_db == pytest.approx(-20 * math.log10(4), rel=1e-9)


def _pade_closed_loop_stable(L, tau, order=8):
    num, den = control.pade(tau, order)
    return bool(np.all(control.feedback(L * control.tf(num, den), 1).poles().real < 0))


def test_delay_margin_takes_min_over_all_gain_crossovers():
    # Three gain crossovers (~0.297, ~30.2, ~144 rad/s). The least phase margin
    # (the one python-control reports) is at the lowest crossover, but a delay
    # first destabilises at the highest: DM = min_k PM_k^+ / w_k.
    G = 0.3 / (s * (s + 1)) * ((s / 2 + 1) / (s / 100 + 1)) ** 3
    L = ss(G)
    r = mg.classical_margins(L)
    assert len(r.gain_crossovers) == 3
    taus = [math.radians(pm % 360) / w for pm, w in zip(r.phase_margins_deg, r.gain_crossovers)]
    assert r.delay_margin_s == pytest.approx(min(taus), rel=1e-12)
    assert r.delay_margin_frequency == pytest.approx(r.gain_crossovers[2], rel=1e-12)
    _, pm_pc, _, _, wp_pc, _ = control.stability_margins(L)
    assert wp_pc == pytest.approx(r.gain_crossovers[0], rel=1e-6)  # python-control: lowest only
    assert math.radians(pm_pc) / wp_pc > 100 * r.delay_margin_s  # would overstate the DM
    # a grid too coarse to bracket them: python-control's crossovers are merged
    r5 = mg.classical_margins(L, omega=np.logspace(-1, 3, 5))
    assert r5.gain_crossovers == pytest.approx(r.gain_crossovers, rel=1e-8)
    assert r5.delay_margin_s == pytest.approx(r.delay_margin_s, rel=1e-8)
    # independent check: closed loop with an 8th-order Pade delay
    tau = r.delay_margin_s
    assert _pade_closed_loop_stable(L, 0.5 * tau)
    assert _pade_closed_loop_stable(L, 0.98 * tau)
    assert not _pade_closed_loop_stable(L, 1.02 * tau)


def test_unstable_loop_reports_unstable_not_numbers():
    # K = 10 > 8 = the gain margin of 1/(s+1)^3 (above): closed loop unstable
    L = ss(10 / (s + 1) ** 3)
    r = mg.classical_margins(L)
    assert r.status == "unstable" and not r.stable
    assert r.max_real_pole > 0
    for f in ("gain_margin", "gain_margin_db", "phase_margin_deg", "delay_margin_s",
              "gain_margin_upper", "gain_margin_lower", "phase_margin_frequency"):
        assert math.isnan(getattr(r, f))  # undefined numbers are NaN, never None
    d = mg.disk_margin(L)
    assert d.status == "unstable" and math.isnan(d.alpha) and math.isnan(d.phase_margin_deg)
    assert math.isnan(mg.disk_margin(L, sigma=1.0).alpha)
    assert r.to_dict()["gain_margin"] == "nan"
    json.dumps(r.to_dict(), allow_nan=False)
    json.dumps(d.to_dict(), allow_nan=False)


# ---------------------------------------------------------------------------
# disk margins, SISO
# ---------------------------------------------------------------------------
def test_disk_gain_phase_conversion():
    # sigma = 0: gmax = (1 + a/2)/(1 - a/2) = 1/gmin, and the disk phase
    # margin is 2 atan(a/2) (Seiler et al. 2020). Published conversion
    # (MathWorks gm2dm doc example): +-6 dB <-> alpha = 0.6646.
    for a in (0.1, 0.4581, 1.0, 1.9):
        gmin, gmax, pm = mg.disk_gain_phase(a, 0.0)
        assert gmax == pytest.approx((1 + a / 2) / (1 - a / 2))
        assert gmin * gmax == pytest.approx(1.0)
        assert pm == pytest.approx(math.degrees(2 * math.atan(a / 2)))
    gmin, gmax, _ = mg.disk_gain_phase(0.6646, 0.0)
    assert 20 * math.log10(gmax) == pytest.approx(6.0, abs=2e-3)
    # python-control's own conversion (disk_margins returns min(1/gmin, gmax))
    for a, sig in ((0.4, 0.5), (0.3, -0.5), (0.8, 1.0)):
        gmin, gmax, pm = mg.disk_gain_phase(a, sig)
        g_lo = (1 - 0.5 * a * (1 - sig)) / (1 + 0.5 * a * (1 + sig))
        g_hi = (1 + 0.5 * a * (1 - sig)) / (1 - 0.5 * a * (1 + sig))
        assert (gmin, gmax) == pytest.approx((g_lo, g_hi))
        assert pm == pytest.approx(math.degrees(math.acos((1 + g_lo * g_hi) / (g_lo + g_hi))))


def test_disk_margin_of_integrator():
    # L = k/s: S = s/(s+k), T = k/(s+k).
    # balanced: S - 1/2 = (s-k)/(2(s+k)), |.| = 1/2 for all w -> alpha = 2,
    #   disk [0, inf], PM 90 deg;
    # S-based: ||S||_inf = 1 (w -> inf) -> alpha = 1, gmin = 1/2, gmax = inf,
    #   cos PM = gmin -> 60 deg;
    # T-based: ||T||_inf = 1 (w = 0) -> alpha = 1, disk [0, 2], cos PM = 1/2.
    L = ss(3 / s)
    d0 = mg.disk_margin(L)
    assert d0.alpha == pytest.approx(2.0, rel=1e-9)
    assert d0.gain_margin_min == 0.0 and math.isinf(d0.gain_margin_max)
    assert d0.phase_margin_deg == pytest.approx(90.0, abs=1e-6)
    d1 = mg.disk_margin(L, sigma=1.0)
    assert d1.alpha == pytest.approx(1.0, rel=1e-9)
    assert d1.gain_margin_min == pytest.approx(0.5) and math.isinf(d1.gain_margin_max)
    assert d1.phase_margin_deg == pytest.approx(60.0)
    d2 = mg.disk_margin(L, sigma=-1.0)
    assert d2.alpha == pytest.approx(1.0, rel=1e-9) and d2.frequency == 0.0
    assert d2.gain_margin_min == 0.0 and d2.gain_margin_max == pytest.approx(2.0)
    assert d2.phase_margin_deg == pytest.approx(60.0)
    out = d1.to_dict()
    assert out["gain_margin_max"] == "inf"
    json.dumps(out, allow_nan=False)


L25 = ss(control.tf(25, [1, 10, 10, 10]))


def L25_jw(w):
    """25/(s^3 + 10 s^2 + 10 s + 10) at s = jw, plain numpy (brute force)."""
    jw = 1j * w
    return 25 / (jw**3 + 10 * jw**2 + 10 * jw + 10)


def test_disk_margin_published_siso_example():
    # python-control 0.10 control/tests/margin_test.py::test_siso_disk_margin and
    # ::test_siso_disk_margin_return_all (example from the MathWorks diskmargin
    # doc): L = 25/(s^3+10s^2+10s+10), balanced: DM 0.46, DGM 4.05 dB,
    # DPM 25.8 deg, peak at 1.94 rad/s (on a 1001-point grid 0.1..100).
    d = mg.disk_margin(L25)
    assert d.alpha == pytest.approx(0.46, abs=0.005)
    assert d.gain_margin_max_db == pytest.approx(4.05, abs=0.01)
    assert d.gain_margin_min_db == pytest.approx(-4.05, abs=0.01)
    assert d.phase_margin_deg == pytest.approx(25.8, abs=0.05)
    assert d.frequency == pytest.approx(1.94, abs=0.02)
    # independent brute force: 1 / max |S - 1/2| on 400k log points
    w = np.logspace(-2, 2, 400_001)
    Lj = L25_jw(w)
    m = np.abs(1 / (1 + Lj) - 0.5)
    assert d.alpha == pytest.approx(1 / m.max(), rel=1e-8)
    assert d.frequency == pytest.approx(w[m.argmax()], rel=1e-3)
    # python-control on the same grid, and refinement beats the grid
    omega = np.logspace(-1, 2, 1001)
    dm_pc, dgm_pc, dpm_pc = control.disk_margins(L25, omega, skew=0.0)
    assert d.alpha <= dm_pc + 1e-12 and d.alpha == pytest.approx(dm_pc, rel=1e-3)
    assert d.gain_margin_max_db == pytest.approx(dgm_pc, rel=1e-3)
    assert d.phase_margin_deg == pytest.approx(dpm_pc, rel=1e-3)


def test_s_based_disk_margin_equals_stability_margin():
    # python-control margin_test.py::test_siso_disk_margin: the S-based disk
    # margin equals the stability margin (min distance of L(jw) to -1) of
    # stability_margins, here to 1e-8 (both are exact, not grid values).
    _, _, sm, *_ = control.stability_margins(L25)
    d = mg.disk_margin(L25, sigma=1.0)
    assert d.alpha == pytest.approx(sm, rel=1e-8)
    # T-based: 1/||T||_inf, brute force
    w = np.logspace(-2, 2, 400_001)
    Lj = L25_jw(w)
    assert mg.disk_margin(L25, sigma=-1.0).alpha == pytest.approx(1 / np.abs(Lj / (1 + Lj)).max(), rel=1e-8)


def test_refinement_beyond_a_coarse_grid():
    coarse = np.logspace(-1, 2, 13)
    d = mg.disk_margin(L25, omega=coarse)
    d_noref = mg.disk_margin(L25, omega=coarse, refine=False)
    exact = mg.disk_margin(L25).alpha
    assert d.alpha == pytest.approx(exact, rel=1e-8)
    assert d_noref.alpha >= exact * (1 - 1e-12)  # a grid maximum of |S| can only under-estimate the peak
    assert d.grid_alpha == pytest.approx(d_noref.alpha)
    # the refinement itself: a peak of known location between two grid points (log-Lorentzian at 10^0.123)
    f = lambda w: 1.0 / (1.0 + (np.log10(w) - 0.123) ** 2)  # noqa: E731
    best, w_best, grid_best, _, located = mg._worst_frequency(f, coarse, f(coarse), True)
    assert grid_best < 0.99
    assert best == pytest.approx(1.0, rel=1e-12) and w_best == pytest.approx(10**0.123, rel=1e-6) and located


# ---------------------------------------------------------------------------
# loop at a time, multi-loop
# ---------------------------------------------------------------------------
L_B = ss(2 / (s + 1) ** 3)


def _diag(a, b):
    return control.append(a, b)


def test_loop_at_a_time_diagonal_equals_siso():
    L = _diag(L25, L_B)
    w = np.logspace(-2, 2, 50)
    for i, Li in enumerate((L25, L_B)):
        Le = mg.loop_at_a_time(L, i)
        np.testing.assert_allclose(resp(Le, w)[:, 0, 0], resp(Li, w)[:, 0, 0], rtol=1e-9)
        a, b = mg.classical_margins(Le), mg.classical_margins(Li)
        assert a.gain_margin == pytest.approx(b.gain_margin, rel=1e-8)
        assert a.phase_margin_deg == pytest.approx(b.phase_margin_deg, rel=1e-8)
        assert a.delay_margin_s == pytest.approx(b.delay_margin_s, rel=1e-8)
    per = mg.loop_at_a_time_margins(L)
    assert per[1].gain_margin == pytest.approx(4.0, rel=1e-8)  # 8/K, K = 2 (above)
    # multi-loop of a diagonal loop = worst SISO: mu(diag) = max |m_ii|
    dm = mg.disk_margin(L, loop="mimo")
    siso = [mg.disk_margin(L25).alpha, mg.disk_margin(L_B).alpha]
    assert dm.alpha == pytest.approx(min(siso), rel=1e-6)
    lat = mg.disk_margin(L, loop="siso")
    assert lat.alpha == pytest.approx(min(siso), rel=1e-9)
    assert [c.alpha for c in lat.per_channel] == pytest.approx(siso, rel=1e-9)


def _coupled_loop():
    P = ss(control.tf([[[1], [0.5]], [[0.3], [2]]], [[[1, 1], [1, 2]], [[1, 3], [1, 1, 1]]]))
    K = control.ss([], [], [], [[2.0, 0.0], [0.0, 1.5]])
    return P, K


def test_loop_at_a_time_with_coupling_matches_direct_closed_loop():
    P, K = _coupled_loop()
    L = P * K
    assert mg.nominally_stable(L)[0]
    w = np.logspace(-2, 2, 40)
    Lj = resp(L, w)
    for i in range(2):
        r = 1 - i
        # direct: L_ii - L_ir (1 + L_rr)^-1 L_ri, evaluated pointwise
        direct = Lj[:, i, i] - Lj[:, i, r] * Lj[:, r, i] / (1 + Lj[:, r, r])
        Le = mg.loop_at_a_time(L, i)
        np.testing.assert_allclose(resp(Le, w)[:, 0, 0], direct, rtol=1e-8)
        # closing the last loop gives the poles of feedback(L, I)
        ok, p = mg.nominally_stable(Le)
        ref = control.feedback(L, np.eye(2)).poles()
        assert ok
        np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(ref), atol=1e-8)
    # property: multi-loop margin <= every loop-at-a-time margin
    mm = mg.disk_margin(L, loop="mimo")
    lat = mg.disk_margin(L, loop="siso")
    assert mm.alpha <= min(c.alpha for c in lat.per_channel) + 1e-9
    assert mm.alpha <= mm.alpha_upper + 1e-12


def _satellite():
    # MathWorks "MIMO Stability Margins for Spinning Satellite"; python-control
    # margin_test.py::test_mimo_disk_margin
    P = control.ss([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]], 0)
    K = control.ss([], [], [], [[1, -2], [0, 1]])
    return P, K


def test_multiloop_disk_margin_published_mimo_example():
    # python-control margin_test.py::test_mimo_disk_margin: balanced multi-loop
    # disk margin 0.3754, 3.3 dB, 21.26 deg at plant output and input (their
    # tolerance: atol 0.1). Ours includes w = 0, where the peak is
    # (python-control's grid starts at 0.1 rad/s: 0.37699).
    P, K = _satellite()
    for L in (P * K, K * P):
        d = mg.disk_margin(L, loop="mimo")
        assert d.alpha == pytest.approx(0.3754, abs=0.002)
        assert d.gain_margin_max_db == pytest.approx(3.3, abs=0.02)
        assert d.phase_margin_deg == pytest.approx(21.26, abs=0.1)
        assert d.exact and d.alpha_upper == pytest.approx(d.alpha, rel=1e-6)
        dm_pc = control.disk_margins(L, np.logspace(-1, 3, 1001))[0]
        assert d.alpha <= dm_pc + 1e-9 and d.alpha == pytest.approx(dm_pc, rel=3e-3)
        # loop-at-a-time margins are far larger (the point of the example)
        lat = mg.disk_margin(L, loop="siso")
        assert min(c.alpha for c in lat.per_channel) > 4 * d.alpha

    # independent check at the worst frequency (w = 0): the exact mu by a phase
    # scan (mu = max_theta rho(diag(1, e^{j theta}) M) for 2 scalar blocks),
    # and the destabilising perturbation Delta = Q / lambda: the factors
    # f_i = 1 + delta_i / (1 - delta_i/2) make det(I + L(0) F) vanish.
    L = P * K
    d = mg.disk_margin(L, loop="mimo")
    assert d.frequency == 0.0
    L0 = resp(L, 0.0)[0]
    M = np.linalg.inv(np.eye(2) + L0) - 0.5 * np.eye(2)
    best = (0.0, None, None)
    for th in np.linspace(-np.pi, np.pi, 7201):
        Q = np.diag([1.0, np.exp(1j * th)])
        lam = np.linalg.eigvals(Q @ M)
        k = int(np.argmax(np.abs(lam)))
        if abs(lam[k]) > best[0]:
            best = (abs(lam[k]), Q, lam[k])
    mu, Q, lam = best
    assert 1 / mu == pytest.approx(d.alpha, rel=1e-6)
    delta = np.diag(Q) / lam
    F = np.diag(1 + delta / (1 - delta / 2))
    assert abs(np.linalg.det(np.eye(2) + L0 @ F)) < 1e-6


def test_simultaneous_siso_matches_split_brute_force():
    # SISO, factors f_i (input) and f_o (output) both in D(alpha, 0): the loop
    # is f_o L f_i, destabilised when f_i f_o = -1/L(jw). Both factors equal
    # sqrt(-1/L) is the cheapest split (the log of the balanced disk is convex
    # and symmetric), so alpha_io = min_w |delta(sqrt(-1/L))|,
    # delta(f) = 2 (f - 1)/(f + 1). Brute force on 400k frequencies.
    d = mg.simultaneous_disk_margin(L25, control.ss([], [], [], 1.0))
    w = np.logspace(-2, 2, 400_001)
    f = np.sqrt(-1 / L25_jw(w) + 0j)
    f = np.where(f.real < 0, -f, f)
    dl = np.abs(2 * (f - 1) / (f + 1))
    assert d.alpha == pytest.approx(dl.min(), rel=1e-7)
    assert d.exact  # two scalar blocks: the mu bound is tight
    # perturbing both ends tolerates less than either end alone
    assert d.alpha < mg.disk_margin(L25).alpha


def test_simultaneous_mimo_is_a_labelled_bound_and_destabilises():
    P, K = _satellite()
    d = mg.simultaneous_disk_margin(P, K)
    assert d.loop == "input-output" and "mu_upper" in d.method
    assert d.alpha <= d.alpha_upper * (1 + 1e-9)
    # four scalar blocks: ``exact`` says whether the two bounds met, not how many channels there are
    assert d.exact == (d.alpha_upper <= d.alpha * (1 + mg.EXACT_RTOL))
    a_i = mg.disk_margin(K * P, loop="mimo").alpha
    a_o = mg.disk_margin(P * K, loop="mimo").alpha
    assert d.alpha <= min(a_i, a_o) + 1e-9
    # independent check of the interconnection: at the worst frequency build
    # M from P(jw), K(jw) with numpy, find the mu-maximising phases, and check
    # that the resulting factors at plant input and output make
    # det(I + K F_o P F_i) vanish, with max |delta| = 1/mu in [alpha, alpha_upper].
    w0 = d.frequency
    Pj, Kj = resp(P, w0)[0], resp(K, w0)[0]
    Si = np.linalg.inv(np.eye(2) + Kj @ Pj)
    So = np.linalg.inv(np.eye(2) + Pj @ Kj)
    M = np.block([[Si - 0.5 * np.eye(2), -Kj @ So], [So @ Pj, So - 0.5 * np.eye(2)]])
    rng = np.random.default_rng(1)

    def rho(th):
        Q = np.diag(np.exp(1j * np.concatenate([[0.0], th])))
        lam = np.linalg.eigvals(Q @ M)
        k = int(np.argmax(np.abs(lam)))
        return abs(lam[k]), Q, lam[k]

    from scipy.optimize import minimize

    best = rho(np.zeros(3))
    for _ in range(20):
        res = minimize(lambda t: -rho(t)[0], rng.uniform(-np.pi, np.pi, 3), method="Nelder-Mead",
                       options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 4000})
        cand = rho(res.x)
        if cand[0] > best[0]:
            best = cand
    mu, Q, lam = best
    assert d.alpha * (1 - 1e-6) <= 1 / mu <= d.alpha_upper * (1 + 1e-6)
    delta = np.diag(Q) / lam
    f = 1 + delta / (1 - delta / 2)
    Fi, Fo = np.diag(f[:2]), np.diag(f[2:])
    assert abs(np.linalg.det(np.eye(2) + Kj @ Fo @ Pj @ Fi)) < 1e-6


def test_a_dc_zero_moved_by_round_off_is_not_a_phase_crossover():
    # L = 2 s / ((s + 1)(s + 3)) has no phase crossover (its phase stays in (-90, 90) deg): GM = inf.
    # Round-off that moves the zero to s = 1e-13 makes L(0) = -6.7e-14, real and negative, whose
    # "critical gain" 1.5e13 is an artefact; both realisations must give the same (infinite) margin.
    exact = mg.classical_margins(ss(2 * s / ((s + 1) * (s + 3))))
    moved = mg.classical_margins(ss(2 * (s - 1e-13) / ((s + 1) * (s + 3))))
    for c in (exact, moved):
        assert c.gain_margin_upper == math.inf and c.phase_crossovers == ()


def test_uniform_gain_margin_of_identical_channels_is_the_siso_margin():
    # diag(L25, L25) scaled by one k is two copies of k L25: the range is the SISO gain range.
    # L25 = 25/(s^3 + 10 s^2 + 10 s + 10): 1 + k L25 = 0 on the axis at w^2 = 10 (phase -180),
    # where |L25| = 25/90, so k_upper = 90/25 = 3.6 exactly (Routh: 10*10 = 10 + 25 k).
    L = control.append(L25, L25)
    u = mg.uniform_gain_margin(L)
    assert isinstance(u, mg.UniformGainMargin)
    assert u.k_upper == pytest.approx(3.6, rel=1e-8)
    assert u.k_lower == 0.0 and u.k_lower_db == -math.inf
    assert u.to_dict()["k_lower_db"] == "-inf"
    unstable = mg.uniform_gain_margin(-1 * L)
    assert unstable.status == "unstable" and math.isnan(unstable.k_upper)
    with pytest.raises(ParameterError, match="k_max"):
        mg.uniform_gain_margin(L, k_max=0.5)


@pytest.mark.parametrize("n, seed", [(6, 5), (9, 7)])
def test_d_scaling_bound_is_the_lmi_optimum(n, seed):
    # min_D sigma_max(D M D^-1) <= beta  <=>  exists X = D^2 > 0 diagonal with M^H X M - beta^2 X <= 0
    # (Packard and Doyle 1993, the LMI form of the D-scaling bound): a convex problem solved here by
    # cvxpy/Clarabel, independently of the BFGS search. The BFGS value must sit on the LMI's boundary.
    import cvxpy as cp

    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    v, logd = mu.mu_upper_scaled(M, mu.osborne_log_scaling(M[None])[0])

    def status(beta: float) -> str:
        x = cp.Variable(n, pos=True)
        X = cp.diag(x)
        prob = cp.Problem(cp.Minimize(0), [(M.conj().T @ X @ M - beta**2 * X) << 0, cp.sum(x) == 1])
        prob.solve(solver="CLARABEL")
        return prob.status

    # Clarabel decides feasibility reliably to about 1e-4 relative here (at 1 + 1e-4 it reports
    # optimal_inaccurate on the 9 x 9 case), so the boundary is bracketed at +-1e-3 ...
    assert status(v * (1 + 1e-3)) == "optimal"
    assert status(v * (1 - 1e-3)) == "infeasible"
    # ... and, finer: a long derivative-free search started where BFGS stopped cannot go lower by more than
    # 1e-6 relative (the bound is convex in log d, so a local minimum is the global one)
    from scipy import optimize

    def smax(logd):
        d = np.exp(np.concatenate([[0.0], logd]))
        return np.linalg.svd((d[:, None] * M) / d[None, :], compute_uv=False)[0]

    ref = optimize.minimize(smax, logd[1:], method="Nelder-Mead",
                            options={"maxiter": 40_000, "xatol": 1e-11, "fatol": 1e-13})
    assert ref.fun >= v * (1 - 1e-6) and smax(logd[1:]) == pytest.approx(v, rel=1e-12)


def test_pruned_mu_grid_has_the_same_sup_as_tightening_every_point():
    # _mu_upper_grid tightens (BFGS) only the points whose cheap Osborne bound
    # exceeds the best tightened value. Reference: tighten every point of the
    # same grid independently, from the same Osborne start, and take the sup.
    rng = np.random.default_rng(3)
    n, N = 6, 60
    A = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    B = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    t = np.linspace(0, 1, N)[:, None, None]
    Mg = A[None] * np.exp(-((t - 0.4) ** 2) / 0.02) + 0.3 * B[None] * t  # a peak at t = 0.4
    vals, _ = mu.mu_upper_grid(Mg)
    full = []
    for Mk in Mg:
        start = mu.osborne_log_scaling(Mk[None])[0]
        cheap = float(min(mu.scaled_sigma(Mk[None], start[None])[0], np.linalg.norm(Mk, 2)))
        full.append(min(cheap, mu.mu_upper_scaled(Mk, start)[0]))
    assert vals.max() == pytest.approx(max(full), rel=1e-12)
    # every reported value is a valid upper bound: not below the mu lower bound at its point
    for Mk, v in zip(Mg[::7], vals[::7]):
        assert mu.mu_lower(Mk) <= v * (1 + 1e-9)
    # with the aligned start the lower bound meets the upper one at the peak (a simple top singular value)
    k = int(np.argmax(vals))
    assert mu.mu_lower(Mg[k], n_starts=1) == pytest.approx(vals[k], rel=1e-6)


# ---------------------------------------------------------------------------
# report data
# ---------------------------------------------------------------------------
def test_sigma_plot_data_and_loop_response():
    w = np.logspace(-2, 2, 801)
    sd = mg.sigma_plot_data(L25, w)
    Lj = resp(L25, w)[:, 0, 0]
    np.testing.assert_allclose(sd.sigma_S[:, 0], np.abs(1 / (1 + Lj)), rtol=1e-10)
    np.testing.assert_allclose(sd.sigma_T[:, 0], np.abs(Lj / (1 + Lj)), rtol=1e-10)
    # ||S||_inf = 1 / (S-based disk margin)
    s_inf = 1 / mg.disk_margin(L25, sigma=1.0).alpha
    assert sd.peak_S <= s_inf * (1 + 1e-12) and sd.peak_S == pytest.approx(s_inf, rel=1e-3)
    P, K = _coupled_loop()
    for L in (P * K, K * P):  # both loop points
        sd = mg.sigma_plot_data(L, w)
        assert sd.sigma_S.shape == (w.size, 2) and np.all(np.diff(sd.sigma_S, axis=1) <= 1e-12)
        json.dumps(sd.to_dict(), allow_nan=False)
    lr = mg.loop_response(L25, w)
    np.testing.assert_allclose(lr.magnitude_db, 20 * np.log10(np.abs(Lj)), rtol=1e-10)
    np.testing.assert_allclose(lr.real + 1j * lr.imag, Lj, rtol=1e-10)
    assert lr.phase_deg[0] == pytest.approx(0.0, abs=1) and lr.phase_deg[-1] == pytest.approx(-270, abs=10)


def test_bad_inputs():
    from kkv_analysis.errors import ParameterError

    P, _ = _coupled_loop()
    with pytest.raises(ParameterError):
        mg.classical_margins(P)  # not SISO
    with pytest.raises(ParameterError):
        mg.loop_at_a_time(P, 2)
    with pytest.raises(ParameterError):
        mg.disk_margin(L25, loop="both")
    with pytest.raises(ParameterError):
        mg.disk_margin(control.ss(control.tf([1], [1, 1]) * np.ones((2, 1))))


# --------------------------------------------------------------------------- classical margins: single crossings


def test_one_gain_crossover_is_listed_once():
    """L = 2/(s + 1): |L(jw)| = 1 at w = sqrt(3) only (4 = 1 + w^2); the grid and python-control's
    polynomial crossovers both find it, and it is listed once, with PM = 180 - atan(sqrt 3) deg = 120 deg."""
    r = mg.classical_margins(ss(2 / (s + 1)))
    assert len(r.gain_crossovers) == 1
    assert r.gain_crossovers[0] == pytest.approx(math.sqrt(3), rel=1e-9)
    assert r.phase_margin_deg == pytest.approx(120.0, abs=1e-7)


def test_phase_crossover_at_zero_frequency():
    """L = -0.5/(s + 1): L(0) = -0.5 is real and negative, so w = 0 is a phase crossover with critical gain
    k = -1/L(0) = 2 (1 + k L(0) = 0); the closed loop s + 0.5 is stable and |L| < 1 (no gain crossover)."""
    r = mg.classical_margins(ss(-0.5 / (s + 1)))
    assert r.status == "stable"
    assert r.phase_crossovers[0] == 0.0 and r.critical_gains[0] == pytest.approx(2.0, rel=1e-12)
    assert r.gain_margin == pytest.approx(2.0, rel=1e-12) and r.gain_margin_frequency == 0.0
    assert r.gain_margin_db == pytest.approx(20 * math.log10(2.0), rel=1e-12)


def test_discrete_phase_crossover_at_nyquist_with_gain_above_one():
    """L(z) = -1/(z + 1.5), dt = 1: open-loop pole -1.5 (unstable), closed-loop pole z = -0.5 (stable).
    At Nyquist (z = -1) L = -2: a phase crossover with critical gain 1/2; at w = 0 (z = 1) L = -0.4, critical
    gain 2.5. The margin nearer 0 dB is the lower one, 0.5 (-6.02 dB) at w = pi / dt."""
    r = mg.classical_margins(control.ss(control.tf([-1.0], [1.0, 1.5], dt=1.0)))
    assert r.status == "stable"
    assert r.gain_margin_lower == pytest.approx(0.5, rel=1e-9)
    assert r.gain_margin_lower_frequency == pytest.approx(math.pi, rel=1e-12)
    assert r.gain_margin_upper == pytest.approx(2.5, rel=1e-9)
    assert r.gain_margin == pytest.approx(0.5, rel=1e-9)


def test_sign_change_roots_in_the_last_grid_interval():
    """f(x) = x - 0.95 on the grid (0, 0.5, 1): its one root lies in the last interval."""
    from kkv_analysis.linear.classical import _sign_change_roots

    def f(x):
        return x - 0.95

    w = np.array([0.0, 0.5, 1.0])
    assert _sign_change_roots(f, w, f(w)) == [pytest.approx(0.95, abs=1e-12)]


@pytest.mark.parametrize("outputs, inputs", [(1, 2), (2, 1), (2, 2)])
def test_classical_margins_of_a_non_siso_loop_is_a_named_error(outputs, inputs):
    L = control.ss(-np.eye(1), np.ones((1, inputs)), np.ones((outputs, 1)), np.zeros((outputs, inputs)))
    with pytest.raises(ParameterError, match=f"L: expected a SISO loop, got {outputs}x{inputs}"):
        mg.classical_margins(L)


# --------------------------------------------------------------------------- a caller's frequency grid


def test_caller_grid_gets_no_points_for_a_root_it_resolves():
    """omega = (1, 2, 4): largest relative step 1. A real pole at -3 (zeta = 1) shapes |L| over a relative
    width of about 2 zeta = 2 > 1: the grid resolves it and is returned unchanged."""
    from kkv_analysis.linear.lti import frequency_grid

    sys = control.ss([[-3.0]], [[1.0]], [[1.0]], [[0.0]])
    np.testing.assert_array_equal(frequency_grid([1.0, 2.0, 4.0], sys), [1.0, 2.0, 4.0])


def test_caller_grid_gets_points_around_a_lightly_damped_pair():
    """Poles -0.01 +- 3j (zeta = 0.01 / |z| ~ 0.0033, 2 zeta << step 1): neighbours within 1 % of 3 rad/s
    (the module's factors 0.99 .. 1.01 of |Im z| = 3 and |z|) are added to (1, 2, 4)."""
    from kkv_analysis.linear.lti import frequency_grid

    sys = control.ss([[-0.01, 3.0], [-3.0, -0.01]], [[1.0], [0.0]], [[1.0, 0.0]], [[0.0]])
    w = frequency_grid([1.0, 2.0, 4.0], sys)
    assert np.any((w > 2.96) & (w < 3.0)) and np.any((w > 3.0) & (w < 3.04))
    assert {1.0, 2.0, 4.0} <= set(w)


@pytest.mark.parametrize("pole, added", [(16.0, True), (16.0 * (1 + 1e-9), False)])
def test_caller_grid_root_at_its_upper_end_just_inside_and_outside(pole, added):
    """omega = (1, 4, 16), step 3; a real pole at -p (zeta = 1, 2 zeta = 2 < 3, not resolved). A root
    frequency inside [min, max] of the grid (p = 16, the end itself) gets the neighbours p * (0.9 .. 1.1);
    just beyond the end it gets none."""
    from kkv_analysis.linear.lti import frequency_grid

    sys = control.ss([[-pole]], [[1.0]], [[1.0]], [[0.0]])
    w = frequency_grid([1.0, 4.0, 16.0], sys)
    if added:
        factors = [0.9, 0.97, 0.99, 0.997, 1.0, 1.003, 1.01, 1.03, 1.1]
        np.testing.assert_allclose(w, sorted({1.0, 4.0} | {16.0 * f for f in factors}), rtol=1e-15)
    else:
        np.testing.assert_array_equal(w, [1.0, 4.0, 16.0])


@pytest.mark.parametrize("a, b", [(4.0, 1.0), (1.0, 9.0), (2.0 - 2.0j, 0.5j)])
def test_osborne_scaling_balances_a_two_by_two_exactly(a, b):
    """M = [[0, a], [b, 0]]: D M D^-1 has off-diagonals a d0/d1 and b d1/d0, whose squared sum is least
    where |a| d0/d1 = |b| d1/d0, i.e. log d1 - log d0 = (1/2) log(|a|/|b|) (Osborne 1960). The scaled
    matrix then has equal off-diagonal moduli sqrt(|a||b|), its largest singular value (= mu for two
    complex scalar blocks: rho of [[0, a], [b, 0]] is sqrt(|ab|))."""
    M = np.array([[0.0, a], [b, 0.0]], dtype=complex)
    logd = mu.osborne_log_scaling(M[None])[0]
    np.testing.assert_allclose(logd, [0.0, 0.5 * np.log(abs(a) / abs(b))], rtol=0, atol=1e-12)
    assert mu.scaled_sigma(M[None], logd[None])[0] == pytest.approx(np.sqrt(abs(a) * abs(b)), rel=1e-12)


@pytest.mark.parametrize("alpha, sigma, gmin, gmax, pm", [
    # the outside of a circle whose excluded interval lies below 1: sigma = 1, f = 1/(1 - d), alpha = 1.5:
    # intercepts f(-1.5) = 0.4 and f(1.5) = -2; the positive gains in the disk are g > 0.4; the unit circle
    # e^{j phi} is in it iff |1 - e^{-j phi}| = 2 |sin(phi/2)| < 1.5: PM = 2 asin(0.75) = acos(-0.125)
    (1.5, 1.0, 0.4, math.inf, math.degrees(2 * math.asin(0.75))),
    # ... above 1: sigma = -3, f = (1 + 2d)/(1 + d), alpha = 1.5: f(-1.5) = 4, f(1.5) = 1.6; the positive gains
    # around 1 are g < 1.6; the whole unit circle lies outside the excluded disk through 1.6 and 4: PM 180
    (1.5, -3.0, 0.0, 1.6, 180.0),
    # the inside of a circle that contains the unit circle: sigma = -1, f = 1 + d, alpha = 2.5: the disk
    # |g - 1| < 2.5 holds every |g| = 1 (their distance from 1 is at most 2): gains (0, 3.5], PM 180
    (2.5, -1.0, 0.0, 3.5, 180.0),
])
def test_disk_gain_phase_of_disks_beyond_the_unit_circle(alpha, sigma, gmin, gmax, pm):
    got = mg.disk_gain_phase(alpha, sigma)
    assert got == pytest.approx((gmin, gmax, pm), abs=1e-12)


@pytest.mark.parametrize("k_shape", [(2, 1), (1, 2), (2, 3), (3, 2)])
def test_simultaneous_disk_margin_refuses_a_controller_of_the_wrong_size(k_shape):
    """K must be m x p for a p x m plant (here 2 x 2); one input or output fewer or more is an error."""
    P = control.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))
    n_out, n_in = k_shape
    K = control.ss([], [], [], np.ones(k_shape))
    with pytest.raises(ParameterError, match=rf"K: must be 2x2 for a 2x2 plant, got {n_out}x{n_in}"):
        mg.simultaneous_disk_margin(P, K)
