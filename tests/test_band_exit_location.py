"""Locating a band exit inside one fixed RK4 step (``stops.locate_band_exit``), on constructed problems.

The law (20)-(62) is undefined outside the band, so a fixed step whose stages cross the edge ends in NaN.
Here the "closed loop" is a toy with the same property and a known answer: the attitude s = x[0] moves
along a polynomial path, the band is |s| < 1 (centre 0, half-width 1: the normalised position is s itself),
and the right-hand side is NaN as soon as a stage state has |s| >= 1. The step starts at t0 = 2 s (not 0:
the located times are offsets from t0, and an expression that confuses t with t - t0 must show).
"""

from __future__ import annotations

import numpy as np
import pytest

from kkv_analysis.blocks.constraint import BAND_EDGE_MARGIN as EDGE
from kkv_analysis.stops import locate_band_exit

T0 = 2.0


class _Monitor:
    """The part of ``stops.Monitor`` the location reads: the band [-1, 1] on every axis, attitude x[0:3]."""

    stop_at_band = True
    i_xi = np.arange(3)

    @staticmethod
    def reference(t, x):
        # [xi_d, xi_d_dot, y_up, y_low]
        return np.concatenate([np.zeros(6), np.ones(3), -np.ones(3)])

    @staticmethod
    def band_margin(t, x):
        return float(1.0 - np.max(np.abs(x[0:3])))


def _toy(jerk: float = 0.0):
    """x = [s, 0, 0, v, w]: s' = v, v' = w, w' = jerk; NaN once |s| >= 1 (the law outside the band)."""
    def fun(t, x):
        if not abs(x[0]) < 1.0:
            return np.full(5, np.nan)
        return np.array([x[3], 0.0, 0.0, x[4], jerk])
    return fun


def _locate(fun, y0, h):
    y0 = np.asarray(y0, dtype=float)
    return locate_band_exit(_Monitor(), "RK4", fun, T0, y0, fun(T0, y0), h)


def test_a_step_whose_stages_cross_is_located_where_the_result_meets_the_stop_margin():
    """Constant speed 1 from s = 0.9: RK4 is exact, the result of a step of length tau is 0.9 + tau, its
    stages reach 0.9 + tau too; the step of 0.2 s ends in NaN. The run stops where 1 - |s| = EDGE:
    tau = 0.1 - EDGE."""
    found = _locate(_toy(), [0.9, 0, 0, 1.0, 0.0], 0.2)
    assert found is not None
    diag, dense, (t_a, x_a) = found
    assert diag.code == "band_left"
    assert diag.time - T0 == pytest.approx(0.1 - EDGE, abs=1e-11)
    assert 1.0 - x_a[0] == pytest.approx(EDGE, abs=1e-11) and t_a <= diag.time
    np.testing.assert_allclose(dense(T0 + 0.05), [0.95, 0, 0, 1.0, 0.0], atol=1e-15)  # inside: the step itself


@pytest.mark.parametrize("short, found", [(EDGE / 2, True), (2 * EDGE, False)])
def test_a_finite_result_beyond_the_stop_margin_is_an_exit_too(short, found):
    """A step of 0.1 - short from s = 0.9 at speed 1 ends, finite, at 1 - short: within the stop margin
    EDGE of the edge when short < EDGE (located at 0.1 - EDGE), still outside it when short > EDGE."""
    res = _locate(_toy(), [0.9, 0, 0, 1.0, 0.0], 0.1 - short)
    if found:
        assert res is not None and res[0].time - T0 == pytest.approx(0.1 - EDGE, abs=1e-11)
    else:
        assert res is None


def test_a_stage_beyond_the_band_with_the_result_inside_is_located_at_that_stage():
    """With a jerk j, RK4's last stage overshoots the result: from s = 0.9, v = 0.5, w = 0 and j = 600,
    the result is 0.9 + 0.5 tau + 100 tau^3 (exact: a cubic) but the last stage is at
    0.9 + 0.5 tau + 150 tau^3 (s0 + tau k3, k3 = v0 + (tau/2)(j tau/2)). The stage leaves the band first,
    at the root of 0.5 tau + 150 tau^3 = 0.1, while the result is still inside: the step there is the
    last one that can be taken, and the output is heading out."""
    tau_stage = min(r.real for r in np.roots([150.0, 0.0, 0.5, -0.1]) if abs(r.imag) < 1e-12 and r.real > 0)
    res = _locate(_toy(jerk=600.0), [0.9, 0, 0, 0.5, 0.0], 0.2)
    assert res is not None
    diag, dense, (t_a, x_a) = res
    assert diag.code == "band_left"
    assert diag.time - T0 == pytest.approx(tau_stage, abs=1e-10)
    tau = t_a - T0
    assert x_a[0] == pytest.approx(0.9 + 0.5 * tau + 100.0 * tau**3, abs=1e-12)  # the result, inside
    assert x_a[0] < 1.0 - EDGE


# the grazing rule: a stage beyond the band with the result far from the edge, just either side of "heading out"
# (derivation): from s0 = 0.9, v0 = 0, w0 = W, jerk j, one RK4 step of length tau has its last stage at
# q = 0.9 + W tau^2/2 + j tau^3/4 and its result (exact: a cubic) at r = 0.9 + W tau^2/2 + j tau^3/6. With
# W = 0.8 - j/4 the stage meets the edge (q = 1) at tau = 0.5, where the result has moved by
# dr = 0.1 - j tau^3/12 = 0.1 - j/96. The margin there is gap = D - dr (D = 0.1 - EDGE the start margin);
# falling at its mean rate dr/tau it reaches 0 within one more step iff gap <= dr, i.e. dr >= D/2, i.e.
# j <= J_TURN = 96 (0.1 - D/2). Below J_TURN the output is heading out (a band exit at the stage's time);
# above it, it is grazing: the stage's overshoot is the scheme's, not the output's, and no exit is located.
J_TURN = 96.0 * (0.1 - (0.1 - EDGE) / 2.0)


@pytest.mark.parametrize("jerk, exit_", [(J_TURN * (1 - 1e-3), True), (J_TURN * (1 + 1e-3), False),
                                         (7.2, False)])
def test_a_stage_beyond_the_band_is_an_exit_only_when_the_output_heads_out(jerk, exit_):
    res = _locate(_toy(jerk=jerk), [0.9, 0, 0, 0.0, 0.8 - jerk / 4.0], 0.8)
    if exit_:
        assert res is not None and res[0].code == "band_left"
        assert res[0].time - T0 == pytest.approx(0.5, abs=1e-10)
    else:
        assert res is None


def test_the_bisection_stops_as_soon_as_the_bracket_is_within_its_relative_tolerance():
    """``stops._bracket`` halves [t0, t1] until b - a <= 1e-12 max(1, |b|): at t ~ 10.3 s that is reached
    with b - a in (tol/2, tol] (one more halving would be below tol/2), and the root stays bracketed."""
    from kkv_analysis.stops import _bracket

    root = 10.3
    a, b = _bracket(lambda t: root - t, 10.0, 11.0)
    tol = 1e-12 * abs(b)
    assert a < root <= b
    assert tol / 2 < b - a <= tol


def test_a_step_that_stays_inside_is_no_exit():
    assert _locate(_toy(), [0.9, 0, 0, 1.0, 0.0], 0.05) is None


def test_nan_of_another_cause_far_from_the_edge_is_no_band_exit():
    """The right-hand side fails 0.01 s into the step for a reason unrelated to the band (|s| <= 0.03):
    not a band exit, whatever the extrapolation."""
    def fun(t, x):
        if t > T0 + 0.01:
            return np.full(5, np.nan)
        return np.array([x[3], 0.0, 0.0, 0.0, 0.0])

    assert _locate(fun, [0.0, 0, 0, 1.0, 0.0], 0.2) is None


def test_a_start_at_or_beyond_the_stop_margin_or_an_empty_step_is_not_located():
    assert _locate(_toy(), [1.0 - EDGE / 2, 0, 0, 1.0, 0.0], 0.2) is None  # m0 < 0: already within the margin
    assert _locate(_toy(), [0.9, 0, 0, 1.0, 0.0], 0.0) is None


# ---------------------------------------------------------------- naming a solver failure (stops.post_mortem)

from types import SimpleNamespace  # noqa: E402

from kkv_analysis.stops import post_mortem  # noqa: E402

JUST = 1e-6


def _failed_at(slope: float, band_margin: float = 0.5, singular_margin: float = 1.0, checks_slope: bool = True):
    """post_mortem on a monitor whose in-run checks pass, with the given |dg/du| (all axes), distance to the
    band edge and to the kinematic singularity [rad]."""
    mon = SimpleNamespace(
        check=lambda t, x, prev: None, checks_slope=checks_slope, slope=lambda x: np.full(3, slope),
        i_u=np.arange(3), scenario=SimpleNamespace(actuator=SimpleNamespace(kind="u_tanh_u")), stop_at_band=True,
        band_margin=lambda t, x: band_margin, singular_margin=lambda x: singular_margin,
    )
    return post_mortem(mon, 1.5, np.zeros(5), "step size too small", np.ones(3)).code


@pytest.mark.parametrize("slope, code", [(1e-2 * (1 - JUST), "actuator_not_invertible"),
                                         (1e-2 * (1 + JUST), "integrator_failure")])
def test_post_mortem_slope_threshold(slope, code):
    """The solver gave up with |dg/du| below 1e-2 (looser than the in-run stop): the actuator map is blamed."""
    assert _failed_at(slope) == code
    assert _failed_at(slope, checks_slope=False) == "integrator_failure"  # a user law: the slope is not checked


@pytest.mark.parametrize("margin, code", [(1e-3 * (1 - JUST), "band_left"), (1e-3 * (1 + JUST), "integrator_failure")])
def test_post_mortem_band_threshold(margin, code):
    assert _failed_at(1.0, band_margin=margin) == code


@pytest.mark.parametrize("margin, code", [(np.radians(1.0) * (1 - JUST), "kinematic_singularity"),
                                          (np.radians(1.0) * (1 + JUST), "integrator_failure")])
def test_post_mortem_singularity_threshold(margin, code):
    assert _failed_at(1.0, singular_margin=margin) == code
