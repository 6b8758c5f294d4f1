"""The disk margins' worst-frequency refinement cannot stall or pick the wrong peak (issue 31).

A grid built from several systems that share poles holds each resonance's neighbours once per system, a few
ulps apart, and their values differ by round-off alone. Before the candidates were merged, round-off between
such twins decided which local maxima the refinement visited: three spurious maxima of one peak could crowd
out a higher one, and a maximum at the wrong twin bracketed the interval beside the peak. Each case here is
built so (the data of those grids), and checked against an independent dense evaluation of the function or
its known top. The refinement before issue 31 fails the first two and the needle (checked by running these
tests against it); the KKV study's outer-loop gain 40 point is the real case (its loop-at-a-time input
margin was 0.17013, the dense evaluation gives 0.16942).
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from kkv_analysis.linear import disk
from kkv_analysis.linear import margins as mg


def lorentz(w0: float, height: float, width: float):
    """A peak ``height / (1 + ((log10 w - log10 w0) / width)^2)`` (its maximum is ``height`` at ``w0``)."""
    return lambda w: height / (1.0 + ((np.log10(w) - math.log10(w0)) / width) ** 2)


def twins(w: np.ndarray, rel: float = 1e-14) -> np.ndarray:
    """Each frequency and its twin ``rel`` above it (what two systems with the same pole add to a grid)."""
    return np.sort(np.concatenate([w, w * (1.0 + rel)]))


def jitter_first_twin(w: np.ndarray, vals: np.ndarray, at: np.ndarray, amount: float) -> np.ndarray:
    """``vals`` with the lower twin of each frequency in ``at`` raised by ``amount`` (relative), the upper one
    lowered by it: round-off at the 1e-12 level, larger than the true difference over 1e-14 in w."""
    out = vals.copy()
    for a in at:
        i = int(np.argmin(np.abs(w - a)))
        out[i] *= 1.0 + amount
        out[i + 1] *= 1.0 - amount
    return out


def test_twins_of_one_peak_do_not_crowd_out_a_higher_one():
    # peak A (height 1) sits on a grid point with three twin pairs on its rising flank; peak B (height 1.001,
    # at 10^0.5) falls between two coarse points, so its grid value is below A's flank. Round-off makes each
    # lower twin a local maximum: four maxima at A, and the old rule (the three largest local maxima) never
    # looked at B.
    f = lambda w: np.maximum(lorentz(1.0, 1.0, 0.01)(w), lorentz(10**0.5, 1.001, 0.01)(w))  # noqa: E731
    base = np.r_[np.logspace(-0.06, 0.0, 7), [10**0.44, 10**0.56]]
    w = twins(base)
    vals = jitter_first_twin(w, f(w), base[3:6], 1e-12)
    assert vals[np.argmin(np.abs(w - 10**0.44))] < vals[np.argmin(np.abs(w - base[3]))]  # B's grid value is lower
    best, w_best, grid_best, w_grid, located = disk._worst_frequency(f, w, vals, True)
    # independent: the dense maximum of f (B's peak, 1.001 at 10^0.5)
    dense = np.logspace(-0.1, 0.6, 700_001)
    assert grid_best == pytest.approx(1.0, rel=1e-9) and w_grid == pytest.approx(1.0, rel=1e-9)
    assert best == pytest.approx(f(dense).max(), rel=1e-9) and best == pytest.approx(1.001, rel=1e-9)
    assert w_best == pytest.approx(10**0.5, rel=1e-5) and located


def test_a_bracket_between_twins_still_reaches_the_peak_beside_them():
    # the grid's largest value is at a twin pair 1 % above the peak; round-off makes the upper twin the
    # larger, so the old bracket (its two neighbours: the lower twin and the next point up) excluded the
    # peak, 1 % below, and the refinement returned the grid value. Merged, the twins' bracket reaches from
    # the point below them to the point above.
    f = lorentz(1.0, 1.0, 0.01)
    base = np.array([0.9, 1.01, 1.1, 1.3])
    w = twins(base)
    vals = f(w)
    i = int(np.argmin(np.abs(w - 1.01)))
    vals[i] *= 1.0 - 1e-12
    vals[i + 1] *= 1.0 + 1e-12
    best, w_best, grid_best, w_grid, located = disk._worst_frequency(f, w, vals, True)
    assert w_grid == w[i + 1] and grid_best < 0.9  # the grid alone is far below the peak
    assert best == pytest.approx(1.0, rel=1e-10) and w_best == pytest.approx(1.0, rel=1e-5) and located


def test_twins_merge_just_inside_the_tolerance_and_not_just_outside():
    # two points closer than CANDIDATE_MERGE_RTOL are one: their values' round-off makes no extra maximum
    r = disk.CANDIDATE_MERGE_RTOL
    f = lorentz(1.0, 1.0, 0.01)
    for rel, merged in ((0.5 * r, True), (2.0 * r, False)):
        w = np.array([0.95, 0.98, 0.98 * (1.0 + rel), 1.0, 1.05])
        vals = f(w)
        vals[1] *= 1.0 + 1e-5  # the lower twin above the upper one (the true difference is ~5e-7 at 2 r)
        _, _, brackets = disk._grid_candidates(w, vals, True, 5)
        assert len(brackets) == (1 if merged else 2)
        assert any(lo < 1.0 < hi for lo, hi, _, _ in brackets)


def test_values_tie_just_inside_the_tolerance_and_not_just_outside():
    # a flat top sampled at three points whose values differ by round-off: one candidate spanning them
    # (inside CANDIDATE_TIE_RTOL), else a local maximum of its own (outside)
    t = disk.CANDIDATE_TIE_RTOL
    w = np.array([0.5, 0.9, 1.0, 1.1, 2.0])
    for rel, n in ((0.5 * t, 1), (2.0 * t, 2)):
        vals = np.array([0.1, 1.0, 1.0 - rel, 1.0, 0.1])
        _, _, brackets = disk._grid_candidates(w, vals, True, 5)
        assert len(brackets) == n
        if n == 1:
            assert brackets[0][:2] == (0.5, 2.0)  # the run of tied maxima and its outer neighbours


def test_the_evaluations_are_bounded_and_an_unconverged_refinement_is_not_located(monkeypatch):
    calls = []
    f = lorentz(10**0.123, 1.0, 0.3)
    w = np.logspace(-1, 2, 13)
    counted = lambda x: calls.append(x) or f(x)  # noqa: E731
    _, _, _, _, located = disk._worst_frequency(counted, w, f(w), True)
    assert located and 0 < len(calls) <= 3 * disk.REFINE_MAX_EVALS
    monkeypatch.setattr(disk, "REFINE_MAX_EVALS", 3)
    calls.clear()
    best, _, grid_best, _, located = disk._worst_frequency(counted, w, f(w), True)
    assert len(calls) <= 3 * 3 and not located and best >= grid_best


def _mu_2x2(M: np.ndarray) -> np.ndarray:
    """mu of a batch of 2 x 2 matrices for two complex scalar blocks, in closed form (independent of the
    code under test). Two blocks: mu = min_d sigma_max(D M D^-1) (Packard and Doyle 1993). With
    ``det(D M D^-1) = det M`` fixed, sigma_max^2 = (F + sqrt(F^2 - 4 |det M|^2)) / 2 grows with the Frobenius
    norm squared F = |m11|^2 + |m22|^2 + |m12|^2 d^2 + |m21|^2 / d^2, least at d^2 = |m21| / |m12|:
    F = |m11|^2 + |m22|^2 + 2 |m12 m21|."""
    F = np.abs(M[:, 0, 0]) ** 2 + np.abs(M[:, 1, 1]) ** 2 + 2.0 * np.abs(M[:, 0, 1] * M[:, 1, 0])
    det = np.abs(M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0])
    return np.sqrt((F + np.sqrt(np.maximum(F * F - 4.0 * det * det, 0.0))) / 2.0)


@pytest.mark.parametrize("sigma", [0.0, 1.0, -1.0])
def test_simultaneous_margin_of_a_loop_whose_sensitivities_share_poles(sigma):
    # SISO plant and controller: S_i = S_o = 1 / (1 + K P), so the grid gets the lightly damped closed-loop
    # pair (zeta ~ 0.004, at sqrt(1.5) rad/s) from two systems, each with its own round-off. The margin is
    # 1 / sup mu(M), M = [[S + c, -K S], [S P, S + c]], c = (sigma - 1)/2; reference: the closed-form 2 x 2 mu
    # (above) on a dense grid around the pair, from the transfer functions evaluated here.
    zeta, k = 0.005, 0.5
    P = control.ss(control.tf([1.0], [1.0, 2.0 * zeta, 1.0]))
    K = control.ss(control.tf([k], [1.0]))
    d = mg.simultaneous_disk_margin(P, K, sigma=sigma, omega=np.logspace(-2, 2, 61))
    w = np.concatenate([np.logspace(-2, 2, 20_001), np.linspace(1.2, 1.25, 200_001)])
    s = 1j * w
    Pj = 1.0 / (s * s + 2.0 * zeta * s + 1.0)
    S = 1.0 / (1.0 + k * Pj)
    c = (sigma - 1.0) / 2.0
    M = np.stack([np.stack([S + c, -k * S], -1), np.stack([S * Pj, S + c], -1)], 1)
    mu = _mu_2x2(M)
    alpha_dense = 1.0 / mu.max()
    # the refinement stops at REFINE_XATOL = 1e-6 in log10 w, |dw| / w <= 2.3e-6: on a peak of relative
    # half-width zeta the value is then within (2.3e-6 / zeta)^2 ~ 3e-7 of the top
    assert d.exact and d.alpha == pytest.approx(alpha_dense, rel=3e-7)
    assert d.frequency == pytest.approx(w[np.argmax(mu)], rel=1e-4)


def test_exact_means_the_located_peak_not_the_grid_point():
    # SISO: alpha is exact at whatever frequency it is evaluated, but without refinement the grid's peak is
    # not the loop's: exact is False there and True once the refinement has located the peak
    L = control.ss(control.tf([25.0], [1.0, 10.0, 10.0, 10.0]))
    coarse = np.logspace(-1, 2, 13)
    assert not mg.disk_margin(L, omega=coarse, refine=False).exact
    assert mg.disk_margin(L, omega=coarse).exact
    assert not mg.disk_margin(L, omega=coarse, loop="uniform", refine=False).exact


def test_uniform_disk_margin_curve_and_gain_margin_per_frequency():
    # L = diag(L1, L2): M = S + (sigma - 1)/2 I is diagonal, its spectral radius the larger |S_k + c|, so the
    # uniform curve is the smaller of the two channels' SISO curves at each frequency (S_k = 1 / (1 + L_k),
    # evaluated here); its minimum over a fine grid is disk_margin(loop="uniform") from above
    s = control.tf("s")
    L1, L2 = 25 / (s**3 + 10 * s**2 + 10 * s + 10), 2 / (s + 1) ** 3
    L = control.append(control.ss(L1), control.ss(L2))
    w = np.logspace(-2, 2, 4001)
    c = mg.disk_margin_curve(L, w, loop="uniform")
    S1 = 1 / (1 + L1(1j * w))
    S2 = 1 / (1 + L2(1j * w))
    expected = 1 / np.maximum(np.abs(S1 - 0.5), np.abs(S2 - 0.5))
    assert c.loop == "uniform"
    np.testing.assert_allclose(c.alpha, expected, rtol=1e-10)
    d = mg.disk_margin(L, loop="uniform")
    assert c.alpha.min() >= d.alpha * (1 - 1e-12) and c.alpha.min() == pytest.approx(d.alpha, rel=1e-4)
    # the gain margin per frequency: the balanced disk (sigma = 0) is f = (1 + delta/2) / (1 - delta/2), |delta|
    # <= a; its real-axis ends, delta = -a and +a, are the gains (2 - a)/(2 + a) and (2 + a)/(2 - a) (a < 2),
    # the same distance from 0 dB either way
    a = c.alpha
    inside = a < 2
    np.testing.assert_allclose(c.gain_margin_db[inside], 20 * np.log10((2 + a[inside]) / (2 - a[inside])), rtol=1e-9)
    with pytest.raises(mg.ParameterError, match="loop"):
        mg.disk_margin_curve(L, w, loop="both")


def test_a_peak_narrower_than_the_refinement_tolerance_is_still_located():
    # a needle of half-width 1e-7 in log10 w (a pole pair of damping ~2e-7, as the STDO's at eps_s = 1e-5)
    # centred 3e-8 from a grid point: Brent's REFINE_XATOL = 1e-6 steps over it and ends below the grid value;
    # the second search near the grid point reaches the top (1 at 10^(0.3 + 3e-8))
    x0 = 0.3 + 3e-8
    f = lambda w: 1.0 / (1.0 + ((np.log10(w) - x0) / 1e-7) ** 2)  # noqa: E731
    w = np.r_[10**np.linspace(-1.0, 0.2, 7), 10**0.3, 10**np.linspace(0.4, 1.0, 4)]
    best, w_best, grid_best, _, located = disk._worst_frequency(f, w, f(w), True)
    assert grid_best == pytest.approx(1 / (1 + 0.3**2), rel=1e-9)  # the grid point, 3e-8 = 0.3 half-widths off
    # the second search stops at REFINE_FINE_HALF_WIDTH * REFINE_FINE_XATOL = 1e-9 in log10 w: within 1e-9 of
    # x0, the needle is within (1e-9 / 1e-7)^2 = 1e-4 of its top
    assert best == pytest.approx(1.0, rel=1e-4) and best > grid_best
    assert math.log10(w_best) == pytest.approx(x0, abs=1e-9) and located
