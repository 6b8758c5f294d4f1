"""Tracking metrics against values computed by hand on synthetic signals.

Integrals use the trapezoidal rule, which is exact for piecewise-linear
signals whose kinks are sample points; for e(t) = t the ISE integrand t^2 has
constant second derivative 2, so the trapezoid error is known exactly:
each panel of width h over-estimates by h^3 f''/12 = h^3/6, n panels by
n h^3/6 = h^2/6 on [0, 1] (n h = 1). That gives exact references, so the
tolerances below only cover floating-point rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kkv_analysis.metrics import (
    AXES,
    band_distance,
    band_violations,
    control_effort,
    iae,
    ise,
    max_abs,
    settling_times,
    tracking_metrics,
)
from kkv_analysis.scenario import Scenario
from kkv_analysis.simulation import Diagnosis, SimulationResult

EPS = np.finfo(float).eps


# --------------------------------------------------------------------------
# max_abs, iae, ise
# --------------------------------------------------------------------------

N = 1001
T01 = np.arange(N) / (N - 1)  # [0, 1], h = 1e-3, nodes exact multiples of h
H = 1.0 / (N - 1)


def test_max_abs_of_ramp():
    assert max_abs(T01) == 1.0
    assert max_abs(-T01) == 1.0
    e = np.column_stack([T01, -2 * T01, np.zeros(N)])
    np.testing.assert_array_equal(max_abs(e), [1.0, 2.0, 0.0])


def test_max_abs_empty_is_nan():
    out = max_abs(np.zeros((0, 3)))
    assert out.shape == (3,) and np.all(np.isnan(out))


def test_iae_of_ramp_is_one_half():
    # |t| is linear: trapezoid exact; IAE = int_0^1 t dt = 1/2 (rounding ~ N eps)
    assert iae(T01, T01) == pytest.approx(0.5, rel=0, abs=N * EPS)
    assert iae(T01, -T01) == pytest.approx(0.5, rel=0, abs=N * EPS)


def test_iae_with_sign_change_at_a_sample():
    # e = t - 1/2 with t = 1/2 sampled: |e| piecewise linear with its kink on a node.
    # IAE = 2 * (1/2 * 1/2 * 1/2) = 1/4. Column 2: e = -2 t -> IAE = 1.
    e = np.column_stack([T01 - 0.5, -2 * T01])
    np.testing.assert_allclose(iae(T01, e), [0.25, 1.0], rtol=0, atol=N * EPS)


def test_ise_of_ramp_is_one_third_plus_known_trapezoid_error():
    # exact integral 1/3; trapezoid value 1/3 + h^2/6 (derivation in module docstring)
    got = ise(T01, T01)
    assert got == pytest.approx(1.0 / 3.0 + H * H / 6.0, rel=0, abs=N * EPS)
    assert abs(got - 1.0 / 3.0) <= H * H / 6.0 + N * EPS  # "sampled finely": within 1.7e-7
    # ISE of a constant c over [0, 2] = 2 c^2 exactly
    t = np.arange(201) / 100.0
    assert ise(t, np.full(201, 0.5)) == pytest.approx(0.5, rel=0, abs=201 * EPS)


def test_integrals_of_single_sample_are_zero():
    np.testing.assert_array_equal(iae(np.array([0.0]), np.ones((1, 3))), np.zeros(3))
    np.testing.assert_array_equal(ise(np.array([0.0]), np.ones((1, 3))), np.zeros(3))


# --------------------------------------------------------------------------
# band_distance
# --------------------------------------------------------------------------


def test_band_distance_inside():
    y = np.array([0.0, 0.5, -0.25])
    # band [-1, 1]: distances min(1 - y, y + 1) = [1, 0.5, 0.75] -> min 0.5
    assert band_distance(y, np.ones(3), -np.ones(3)) == 0.5


def test_band_distance_touching_edge_is_zero():
    y = np.array([0.0, 0.5, 1.0, 0.5])
    assert band_distance(y, np.ones(4), -np.ones(4)) == 0.0


def test_band_distance_crossing_is_negative():
    # y reaches 1.5 above an upper edge of 1 (column 0) and -1.25 below a lower edge of -1 (column 1)
    y = np.array([[0.0, 0.0], [1.5, -1.25], [0.2, 0.0]])
    np.testing.assert_allclose(band_distance(y, np.ones((3, 2)), -np.ones((3, 2))), [-0.5, -0.25], rtol=0, atol=EPS)


def test_band_distance_moving_band():
    t = np.arange(11) / 10.0
    y_up, y_low = t + 1.0, t - 1.0
    y = 0.5 * t  # distance to lower edge: 0.5 t - t + 1 = 1 - 0.5 t, least 0.5 at t = 1
    assert band_distance(y, y_up, y_low) == pytest.approx(0.5, rel=0, abs=4 * EPS)


# --------------------------------------------------------------------------
# tracking_metrics on a hand-built SimulationResult
# --------------------------------------------------------------------------

NAMES = [f"{base}[{i}]" for base in ("xi", "xi_d", "y_up", "y_low", "u") for i in range(3)]


def _result(e_deg, xi_d_deg, u, t, *, band_deg=2.0, diagnosis=None):
    xi_d = np.radians(xi_d_deg)
    xi = np.radians(xi_d_deg + e_deg)
    b = np.radians(band_deg)
    outputs = np.hstack([xi, xi_d, xi_d + b, xi_d - b, u])
    return SimulationResult(
        scenario=Scenario(),
        t=t,
        states=np.zeros((len(t), 0)),
        outputs=outputs,
        state_names=[],
        output_names=NAMES,
        diagnosis=diagnosis,
        n_rhs=0,
        n_steps=0,
        wall_s=0.0,
        t_end=float(t[-1]),
    )


T02 = np.arange(201) / 100.0  # [0, 2] s, h = 0.01, t = 1 s is a sample


def _hand_built():
    t = T02
    # tracking errors in degrees, piecewise linear with kinks on samples:
    #   pitch  e = 1 - t/2        (1 -> 0)
    #   yaw    e = -1/2           (constant)
    #   roll   e = 0.3 (t - 1)    (sign change at the sample t = 1)
    e = np.column_stack([1.0 - 0.5 * t, np.full_like(t, -0.5), 0.3 * (t - 1.0)])
    xi_d = np.column_stack([np.full_like(t, 10.0), -5.0 + t, np.zeros_like(t)])  # deg
    u = np.column_stack([3.0 * t, 4.0 * t, np.zeros_like(t)])  # |u| = 5 t
    return t, e, xi_d, u


def test_tracking_metrics_hand_values():
    t, e, xi_d, u = _hand_built()
    m = tracking_metrics(_result(e, xi_d, u, t))
    # degrees <-> radians round trip: ~ 4 eps of a 10 deg signal
    tol = 64 * EPS * 10
    # max |e|: pitch 1 (t = 0), yaw 0.5, roll 0.3 (t = 0 and t = 2)
    np.testing.assert_allclose(m["max_error_deg"], [1.0, 0.5, 0.3], rtol=0, atol=tol)
    # after t >= 1 s: pitch 1 - 1/2 = 0.5 (t = 1), yaw 0.5, roll 0.3 (t = 2)
    np.testing.assert_allclose(m["max_error_after_transient_deg"], [0.5, 0.5, 0.3], rtol=0, atol=tol)
    assert m["transient_s"] == 1.0
    # IAE: pitch int_0^2 (1 - t/2) dt = 2 - 1 = 1; yaw 0.5 * 2 = 1;
    # roll two triangles of base 1 and height 0.3: 0.3
    np.testing.assert_allclose(m["iae_deg_s"], [1.0, 1.0, 0.3], rtol=0, atol=201 * tol)
    # band +-2 deg around xi_d: least distance 2 - max(e) for e >= 0, 2 + min(e) for e <= 0:
    #   pitch 2 - 1 = 1; yaw 2 - 0.5 = 1.5; roll 2 - 0.3 = 1.7
    np.testing.assert_allclose(m["band_distance_deg"], [1.0, 1.5, 1.7], rtol=0, atol=tol)
    assert m["band_left"] is False
    # |u| = 5 t: peak 10 at t = 2, integral int_0^2 5 t dt = 10 (linear: trapezoid exact)
    assert m["u_norm_peak"] == pytest.approx(10.0, rel=4 * EPS)
    assert m["u_norm_integral"] == pytest.approx(10.0, rel=0, abs=201 * 16 * EPS * 10)
    assert m["t_end"] == 2.0
    assert len(AXES) == 3 and all(len(m[k]) == 3 for k in ("max_error_deg", "iae_deg_s", "band_distance_deg"))


def test_tracking_metrics_custom_transient():
    t, e, xi_d, u = _hand_built()
    m = tracking_metrics(_result(e, xi_d, u, t), transient_s=1.5)
    # t >= 1.5: pitch max 1 - 0.75 = 0.25, yaw 0.5, roll 0.3 (t = 2)
    np.testing.assert_allclose(m["max_error_after_transient_deg"], [0.25, 0.5, 0.3], rtol=0, atol=64 * EPS * 10)
    assert m["transient_s"] == 1.5


def test_tracking_metrics_band_left_by_distance():
    t, e, xi_d, u = _hand_built()
    e = e.copy()
    e[150, 1] = -2.5  # yaw leaves the band by 0.5 deg at one sample
    m = tracking_metrics(_result(e, xi_d, u, t))
    assert m["band_left"] is True
    assert m["band_distance_deg"][1] == pytest.approx(-0.5, rel=0, abs=64 * EPS * 10)
    assert m["max_error_deg"][1] == pytest.approx(2.5, rel=0, abs=64 * EPS * 10)


def test_tracking_metrics_band_left_by_diagnosis():
    t, e, xi_d, u = _hand_built()
    diag = Diagnosis("band_left", 2.0, "xi[0] reached y_up")
    m = tracking_metrics(_result(e, xi_d, u, t, diagnosis=diag))
    assert m["band_left"] is True
    # another diagnosis, with the signal inside the band, is not a band violation
    other = Diagnosis("wall_clock_budget", 2.0, "too slow")
    assert tracking_metrics(_result(e, xi_d, u, t, diagnosis=other))["band_left"] is False


def test_tracking_metrics_effort_is_control_effort():
    # tracking_metrics takes its u_norm_* from control_effort: the same numbers, bit for bit
    t, e, xi_d, u = _hand_built()
    res = _result(e, xi_d, u, t)
    m, ce = tracking_metrics(res), control_effort(res.t, res.signal("u"))
    assert (m["u_norm_peak"], m["u_norm_integral"]) == (ce["peak"], ce["integral"])


# --------------------------------------------------------------------------
# settling_times
# --------------------------------------------------------------------------

T04 = np.arange(401) / 100.0  # [0, 4] s, h = 0.01; t[150] = 1.5, t[200] = 2.0 exactly
H4 = 0.01


def test_settling_first_order_step():
    # e(t) = exp(-t/tau) after a step at t = 0 (y = 1 - e, y_ref = 1). Continuous settling time
    # T* = tau ln(1/tol) = 0.5 ln 20 = 1.49787 s. e is decreasing, so e > tol exactly at t < T*:
    # the last sample outside is 1.49 (e = exp(-2.98) = 0.0508), the next is 1.50 (exp(-3) = 0.0498),
    # i.e. the sample-based T is the first sample at or after T*, T* <= T < T* + h.
    tau, tol = 0.5, 0.05
    y = 1.0 - np.exp(-T04 / tau)
    got = settling_times(T04, y, 1.0, [0.0], tol=tol)
    t_star = tau * np.log(1.0 / tol)
    assert got.shape == (1,)
    assert got[0] == T04[150] == 1.5
    assert t_star <= got[0] < t_star + H4


def _two_steps():
    # square-wave reference: +1 on [0, 2), -1 on [2, 4]; y approaches each value first-order:
    #   window 1 [0, 2):  e = y - y_ref = exp(-t/0.5)             -> T1 = 1.50 (as above)
    #   window 2 [2, 4]:  e = 2 exp(-(t - 2)/0.25), T* = 0.25 ln 40 = 0.92222 s after the step:
    #                     t = 2.92 -> e = 2 exp(-3.68) = 0.0504 > tol, t = 2.93 -> 2 exp(-3.72) = 0.0485
    #                     -> T2 = t[293] - 2 = 0.93 (up to the rounding of 2.93 - 2)
    t = T04
    first = t < 2.0
    y_ref = np.where(first, 1.0, -1.0)
    e = np.where(first, np.exp(-t / 0.5), 2.0 * np.exp(-(t - 2.0) / 0.25))
    return t, y_ref + e, y_ref


def test_settling_two_steps_have_separate_windows():
    t, y, y_ref = _two_steps()
    got = settling_times(t, y, y_ref, [0.0, 2.0], tol=0.05)
    # window 1 ends at t = 1.99 (e = exp(-3.98) = 0.019, inside): the jump of the error to 2 at t = 2
    # belongs to window 2 and does not un-settle step 1
    assert got.shape == (2,)
    assert got[0] == 1.5
    assert got[1] == t[293] - 2.0
    assert got[1] == pytest.approx(0.93, rel=0, abs=4 * EPS)
    assert 0.25 * np.log(40.0) <= got[1] < 0.25 * np.log(40.0) + H4


def test_settling_t_end_closes_the_last_window():
    t, y, y_ref = _two_steps()
    # last window [2, 2.5]: e(2.5) = 2 exp(-2) = 0.27 > tol -> not settled by its end -> NaN
    got = settling_times(t, y, y_ref, [0.0, 2.0], tol=0.05, t_end=2.5)
    assert got[0] == 1.5 and np.isnan(got[1])
    # t_end = 3.5 (a sample, included): settled at 2.93 as with the default t_end = t[-1]
    assert settling_times(t, y, y_ref, [0.0, 2.0], tol=0.05, t_end=3.5)[1] == t[293] - 2.0


def test_settling_never_settles_is_nan():
    # constant error 0.5 > tol: outside at the end of every window
    got = settling_times(T04, np.full(401, 0.5), 0.0, [0.0, 2.0], tol=0.1)
    assert np.all(np.isnan(got))
    # oscillation 0.2 cos(2 pi t): at t[-1] = 4, e = 0.2 > tol = 0.1 -> NaN
    assert np.isnan(settling_times(T04, 0.2 * np.cos(2 * np.pi * T04), 0.0, [0.0], tol=0.1)[0])


def test_settling_empty_window_is_nan():
    y = np.zeros(401)  # always inside, so every window with samples gives 0
    # steps 1.004 and 1.006 fall between the samples 1.00 and 1.01: window [1.004, 1.006) is empty;
    # window [1.006, 4] starts with the sample 1.01 -> T = 0; a step at 4.5 > t[-1] has no samples
    got = settling_times(T04, y, 0.0, [1.004, 1.006, 4.5], tol=0.0)
    assert np.isnan(got[0]) and got[1] == 0.0 and np.isnan(got[2])


def test_settling_step_between_samples():
    # t = 0, 1, 2, 3; step at s = 0.5 -> window samples 1, 2, 3 with e = 5, 0, 0 (tol 1):
    # last outside at t = 1, next sample 2 -> T = 2 - 0.5 = 1.5 (measured from the step, not the sample)
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert settling_times(t, [5.0, 5.0, 0.0, 0.0], 0.0, [0.5], tol=1.0)[0] == 1.5
    # all window samples inside: T = 0, although the first window sample is 0.5 s after the step
    assert settling_times(t, [5.0, 0.0, 0.0, 0.0], 0.0, [0.5], tol=1.0)[0] == 0.0


def test_settling_after_the_last_exit():
    # e = exp(-t/0.5) enters tol = 0.05 at t = 1.50, then leaves it again on the samples 3.00..3.10
    # (e = 0.08 + exp(-6) = 0.0825) and comes back at 3.11 (e = exp(-6.22) = 0.002):
    # the settling time is after the last exit, T = t[311] = 3.11
    e = np.exp(-T04 / 0.5)
    e[300:311] += 0.08
    e[350] = 0.05  # exactly on the tolerance: counts as within (|e| <= tol)
    got = settling_times(T04, e, 0.0, [0.0], tol=0.05)[0]
    assert got == T04[311]
    assert got == pytest.approx(3.11, rel=0, abs=4 * EPS)
    # an error within tol only from the negative side is handled by |.|: -e settles at the same time
    assert settling_times(T04, -e, 0.0, [0.0], tol=0.05)[0] == T04[311]


def test_settling_multi_column():
    # columns: the two-step signal [1.5, 0.93]; a constant error 0.5 [NaN, NaN]; zero error [0, 0]
    t, y0, r0 = _two_steps()
    y = np.column_stack([y0, r0 + 0.5, r0])
    y_ref = np.column_stack([r0, r0, r0])
    got = settling_times(t, y, y_ref, [0.0, 2.0], tol=0.05)
    assert got.shape == (2, 3)
    np.testing.assert_array_equal(got, [[1.5, np.nan, 0.0], [t[293] - 2.0, np.nan, 0.0]])
    # no steps: empty result, one row per step and one column per axis
    assert settling_times(t, y, y_ref, [], tol=0.05).shape == (0, 3)
    assert settling_times(t, y0, r0, np.array([]), tol=0.05).shape == (0,)


# --------------------------------------------------------------------------
# band_violations
# --------------------------------------------------------------------------

T10 = np.arange(11) / 10.0  # [0, 1], h = 0.1
T20 = np.arange(21) / 10.0  # [0, 2], h = 0.1


def _pulses(t):
    # piecewise-linear, kinks on samples: triangle 0 -> 2 -> 0 on [0, 1], triangle 0 -> 1.5 -> 0 on [1, 2]
    return np.interp(t, [0.0, 0.5, 1.0, 1.5, 2.0], [0.0, 2.0, 0.0, 1.5, 0.0])


def test_band_violations_triangle_pulse():
    # y = 2 - 4 |t - 0.5| crosses y_up = 1 at t = 0.25 and 0.75 (exactly: linear between the samples
    # 0.2 (y = 0.8) and 0.3 (y = 1.2), and 0.7 and 0.8, so interpolation recovers them);
    # time outside 0.5; worst excess y(0.5) - 1 = 1
    out = band_violations(T10, _pulses(T10), 1.0, -1.0)
    assert out["count"] == 1
    np.testing.assert_allclose(out["intervals"], [(0.25, 0.75)], rtol=0, atol=4 * EPS)
    assert out["time_s"] == pytest.approx(0.5, rel=0, abs=8 * EPS)
    assert out["worst"] == pytest.approx(1.0, rel=0, abs=4 * EPS)


def test_band_violations_two_excursions():
    # second triangle 0 -> 1.5 -> 0 on [1, 2] crosses 1 at t = 1 + 0.5 / 1.5 = 4/3 and at 5/3
    # (between 1.3 (y = 0.9) and 1.4 (y = 1.2): fraction 0.1 / 0.3 = 1/3)
    # count 2, time 0.5 + 1/3 = 5/6, worst max(1, 0.5) = 1
    out = band_violations(T20, _pulses(T20), 1.0, -1.0)
    assert out["count"] == 2
    np.testing.assert_allclose(out["intervals"], [(0.25, 0.75), (4 / 3, 5 / 3)], rtol=0, atol=8 * EPS)
    assert out["time_s"] == pytest.approx(5 / 6, rel=0, abs=16 * EPS)
    assert out["worst"] == pytest.approx(1.0, rel=0, abs=4 * EPS)


def test_band_violations_below_lower_edge():
    # mirror image: -y leaves through y_low = -1 at the same instants, same time and worst excess
    out = band_violations(T20, -_pulses(T20), 1.0, -1.0)
    assert out["count"] == 2
    np.testing.assert_allclose(out["intervals"], [(0.25, 0.75), (4 / 3, 5 / 3)], rtol=0, atol=8 * EPS)
    assert out["time_s"] == pytest.approx(5 / 6, rel=0, abs=16 * EPS)
    assert out["worst"] == pytest.approx(1.0, rel=0, abs=4 * EPS)
    # one excursion above, one below: still 2; worst is the larger excess, 1 (above) vs 0.5 (below)
    y = _pulses(T20) * np.where(T20 <= 1.0, 1.0, -1.0)
    out = band_violations(T20, y, 1.0, -1.0)
    assert out["count"] == 2 and out["worst"] == pytest.approx(1.0, rel=0, abs=4 * EPS)


def test_band_violations_cut_at_the_first_and_last_sample():
    # y = 1.5 - t above y_up = 1 from t[0] (cut: t_in = 0) to the sample t = 0.5 where y = 1.0 exactly
    # (on the edge is inside; the exit interpolates to g = 0 there): interval (0, 0.5), worst 0.5 at t = 0
    out = band_violations(T10, 1.5 - T10, 1.0, -1.0)
    assert out["count"] == 1
    np.testing.assert_allclose(out["intervals"], [(0.0, 0.5)], rtol=0, atol=4 * EPS)
    assert out["time_s"] == pytest.approx(0.5, rel=0, abs=4 * EPS)
    assert out["worst"] == 0.5
    # y = 0.5 + t: on the edge at t = 0.5, outside after, still outside at t[-1] = 1 (cut there)
    out = band_violations(T10, 0.5 + T10, 1.0, -1.0)
    np.testing.assert_allclose(out["intervals"], [(0.5, 1.0)], rtol=0, atol=4 * EPS)
    assert out["count"] == 1 and out["worst"] == 0.5


def test_band_violations_never_outside():
    # |y| <= 0.5 < 1, plus one sample exactly on the edge (y = y_up is not outside)
    y = 0.5 * np.sin(2 * np.pi * T20)
    y[7] = 1.0
    out = band_violations(T20, y, 1.0, -1.0)
    assert out["count"] == 0 and out["time_s"] == 0.0 and out["worst"] == 0.0 and out["intervals"] == []


def test_band_violations_moving_band():
    # y = 0.5 against y_up = 1 - t: equal at t = 0.5 (a sample), outside after, cut at t = 1;
    # worst excess 0.5 - (1 - 1) = 0.5 at t = 1
    out = band_violations(T10, np.full(11, 0.5), 1.0 - T10, np.full(11, -1.0))
    np.testing.assert_allclose(out["intervals"], [(0.5, 1.0)], rtol=0, atol=4 * EPS)
    assert out["worst"] == pytest.approx(0.5, rel=0, abs=4 * EPS)


def test_band_violations_entry_is_the_crossing_of_the_edge_left():
    # t = 0, 1, 2; y = -0.5, 2, -0.5 in the band [-1, 1]. The inside samples are nearer the lower edge
    # (max-excess -0.5 from y_low - y); the entry is where y (-0.5 -> 2) meets y_up = 1:
    # fraction 1.5 / 2.5 = 0.6 -> t_in = 0.6, symmetrically t_out = 1.4, time 0.8, worst 1
    out = band_violations([0.0, 1.0, 2.0], [-0.5, 2.0, -0.5], 1.0, -1.0)
    np.testing.assert_allclose(out["intervals"], [(0.6, 1.4)], rtol=0, atol=4 * EPS)
    assert out["time_s"] == pytest.approx(0.8, rel=0, abs=4 * EPS)
    # two outside samples in a row, above then below the band, are one excursion
    out = band_violations([0.0, 1.0, 2.0, 3.0], [0.0, 2.0, -2.0, 0.0], 1.0, -1.0)
    assert out["count"] == 1
    np.testing.assert_allclose(out["intervals"], [(0.5, 2.5)], rtol=0, atol=4 * EPS)


def test_band_violations_multi_column():
    # columns: two pulses above; the same below; inside
    y = np.column_stack([_pulses(T20), -_pulses(T20), 0.25 * _pulses(T20)])
    out = band_violations(T20, y, np.ones((21, 3)), -np.ones((21, 3)))
    assert out["count"].shape == out["time_s"].shape == out["worst"].shape == (3,)
    np.testing.assert_array_equal(out["count"], [2, 2, 0])
    np.testing.assert_allclose(out["time_s"], [5 / 6, 5 / 6, 0.0], rtol=0, atol=16 * EPS)
    np.testing.assert_allclose(out["worst"], [1.0, 1.0, 0.0], rtol=0, atol=4 * EPS)
    assert len(out["intervals"]) == 3 and out["intervals"][2] == []
    np.testing.assert_allclose(out["intervals"][1], [(0.25, 0.75), (4 / 3, 5 / 3)], rtol=0, atol=8 * EPS)


# --------------------------------------------------------------------------
# control_effort
# --------------------------------------------------------------------------


def test_control_effort_hand_values():
    # u = (3t, 4t, 0) on [0, 2]: ||u|| = 5t, peak 10 at t = 2, integral int_0^2 5t dt = 10 (linear: exact)
    u = np.column_stack([3.0 * T02, 4.0 * T02, np.zeros(201)])
    out = control_effort(T02, u)
    assert out["peak"] == pytest.approx(10.0, rel=4 * EPS)
    assert out["integral"] == pytest.approx(10.0, rel=0, abs=201 * 16 * EPS * 10)
    # 1-D u = -t on [0, 1]: ||u|| = |u| = t -> peak 1, integral 1/2
    out = control_effort(T01, -T01)
    assert out["peak"] == 1.0 and out["integral"] == pytest.approx(0.5, rel=0, abs=N * EPS)


def test_control_effort_few_samples():
    out = control_effort(np.zeros(0), np.zeros((0, 3)))
    assert np.isnan(out["peak"]) and out["integral"] == 0.0
    out = control_effort([0.0], [[3.0, 4.0, 0.0]])
    assert out == {"peak": 5.0, "integral": 0.0}


# --------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------


def test_settling_bad_input():
    t, y = T10, np.zeros(11)
    with pytest.raises(ValueError, match=r"t must be strictly increasing; got t\[2\] = 0\.1 <= t\[1\] = 0\.1"):
        settling_times([0.0, 0.1, 0.1], [0.0, 0.0, 0.0], 0.0, [0.0], tol=0.1)
    with pytest.raises(ValueError, match=r"t must be a 1-D array of sample times, shape \(N,\); got shape \(11, 1\)"):
        settling_times(t[:, None], y, 0.0, [0.0], tol=0.1)
    with pytest.raises(ValueError, match=r"t must be finite; got t\[3\] = nan"):
        settling_times(np.where(t == t[3], np.nan, t), y, 0.0, [0.0], tol=0.1)
    with pytest.raises(ValueError, match=r"y must have shape \(N,\) or \(N, k\) with N = len\(t\) = 11; got shape \(10,\)"):
        settling_times(t, y[:10], 0.0, [0.0], tol=0.1)
    with pytest.raises(ValueError, match=r"y_ref must be a scalar or have the shape of y \(11, 3\); got shape \(11,\)"):
        settling_times(t, np.zeros((11, 3)), y, [0.0], tol=0.1)
    with pytest.raises(ValueError, match=r"tol must be a finite number >= 0 \(in the unit of y\); got -0\.1"):
        settling_times(t, y, 0.0, [0.0], tol=-0.1)
    with pytest.raises(ValueError, match=r"tol must be a finite number >= 0 \(in the unit of y\); got nan"):
        settling_times(t, y, 0.0, [0.0], tol=float("nan"))
    with pytest.raises(ValueError, match=r"step_times must be strictly increasing; got step_times\[1\] = 0\.5 <= "):
        settling_times(t, y, 0.0, [0.5, 0.5], tol=0.1)
    with pytest.raises(ValueError, match=r"step_times must be a 1-D array of step times, shape \(K,\); got shape \(\)"):
        settling_times(t, y, 0.0, 0.5, tol=0.1)
    with pytest.raises(ValueError, match=r"t_end must be a finite number \[s\] \(or None for t\[-1\]\); got inf"):
        settling_times(t, y, 0.0, [0.0], tol=0.1, t_end=float("inf"))


def test_band_violations_bad_input():
    t, y = T10, np.zeros(11)
    with pytest.raises(ValueError, match=r"t must be strictly increasing; got t\[1\] = 0\.0 <= t\[0\] = 1\.0"):
        band_violations([1.0, 0.0], [0.0, 0.0], 1.0, -1.0)
    with pytest.raises(ValueError, match=r"y must have shape \(N,\) or \(N, k\) with N = len\(t\) = 11; got shape \(11, 3, 1\)"):
        band_violations(t, np.zeros((11, 3, 1)), 1.0, -1.0)
    with pytest.raises(ValueError, match=r"y_up must be a scalar or have the shape of y \(11,\); got shape \(10,\)"):
        band_violations(t, y, np.ones(10), -1.0)
    with pytest.raises(ValueError, match=r"y_low must be a scalar or have the shape of y \(11,\); got shape \(11, 1\)"):
        band_violations(t, y, 1.0, -np.ones((11, 1)))
    with pytest.raises(ValueError, match=r"y_up must be >= y_low at every sample; got y_up = -1\.0 < y_low = 1\.0 at index 0"):
        band_violations(t, y, -1.0, 1.0)
    y_bad = y.copy()
    y_bad[4] = np.nan
    with pytest.raises(ValueError, match=r"y must be finite .*; got y\[4\] = nan"):
        band_violations(t, y_bad, 1.0, -1.0)


def test_control_effort_bad_input():
    with pytest.raises(ValueError, match=r"u must have shape \(N,\) or \(N, k\) with N = len\(t\) = 11; got shape \(3, 11\)"):
        control_effort(T10, np.zeros((3, 11)))
    with pytest.raises(ValueError, match=r"t must be strictly increasing"):
        control_effort([0.0, 0.0], [1.0, 1.0])


# --------------------------------------------------------------------------
# step_info: python-control's definitions, and the second-order closed forms
# --------------------------------------------------------------------------


def test_step_info_is_python_controls_on_a_linear_system():
    import control

    from kkv_analysis.metrics import step_info

    zeta, wn = 0.3, 2.0
    G = control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2])
    T = np.linspace(0.0, 20.0, 20_001)
    y = control.step_response(G, T).outputs
    ref = control.step_info(G, T=T)
    got = step_info(T, y, 1.0)  # DC gain 1: the steady value python-control uses
    for ours, theirs in (("rise_time", "RiseTime"), ("settling_time", "SettlingTime"), ("overshoot", "Overshoot"),
                         ("undershoot", "Undershoot"), ("peak", "Peak"), ("peak_time", "PeakTime")):
        assert got[ours] == pytest.approx(ref[theirs], rel=1e-9, abs=1e-12), ours
    # closed forms of the underdamped second-order step (Ogata, Modern Control Engineering, Sec. 5-3):
    # overshoot 100 exp(-pi zeta / sqrt(1 - zeta^2)) = 37.23 %, at t_p = pi / (wn sqrt(1 - zeta^2)), to the
    # sample spacing 1 ms
    wd = wn * math.sqrt(1 - zeta**2)
    assert got["overshoot"] == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-5)
    assert abs(got["peak_time"] - math.pi / wd) <= 1e-3


def test_step_info_measures_from_the_initial_value_and_its_thresholds():
    from kkv_analysis.metrics import step_info

    # a step from 2 to 4 is the step from 0 to 1 scaled by 2 and shifted: the same times and percentages
    t = np.linspace(0.0, 1.0, 6)
    x = np.array([0.0, 0.5, 1.1, 0.99, 1.0, 1.0])
    a, b = step_info(t, x, 1.0), step_info(t, 2.0 + 2.0 * x, 4.0, y_initial=2.0)
    assert b.pop("peak") == pytest.approx(2.0 * a.pop("peak"))  # the peak is in the unit of y
    assert a == pytest.approx(b) and a["overshoot"] == pytest.approx(10.0)
    assert a["rise_time"] == pytest.approx(0.2)  # 0.1 reached at t = 0.2 (x = 0.5), 0.9 at t = 0.4 (x = 1.1)
    # settling threshold 2 %: just inside (|x - 1| = 0.0199) the sample counts as settled, just outside not
    for dev, settled_at in ((0.0199, 0.4), (0.0201, 0.6)):
        y = np.array([0.0, 0.5, 1.0 + dev, 1.0, 1.0, 1.0])
        assert step_info(t, y, 1.0)["settling_time"] == pytest.approx(settled_at)
    assert math.isnan(step_info(t, np.array([0.0, 0.5, 1.0, 1.0, 1.0, 1.5]), 1.0)["settling_time"])  # not settled
    with pytest.raises(ValueError, match="step"):
        step_info(t, x, 0.0)
    with pytest.raises(ValueError, match="settling_threshold"):
        step_info(t, x, 1.0, settling_threshold=1.0)
    with pytest.raises(ValueError, match="rise_limits"):
        step_info(t, x, 1.0, rise_limits=(0.9, 0.1))
