"""Tracking metrics against values computed by hand on synthetic signals.

Integrals use the trapezoidal rule, which is exact for piecewise-linear
signals whose kinks are sample points; for e(t) = t the ISE integrand t^2 has
constant second derivative 2, so the trapezoid error is known exactly:
each panel of width h over-estimates by h^3 f''/12 = h^3/6, n panels by
n h^3/6 = h^2/6 on [0, 1] (n h = 1). That gives exact references, so the
tolerances below only cover floating-point rounding.
"""

from __future__ import annotations

import numpy as np
import pytest

from kkv_analysis.metrics import AXES, band_distance, iae, ise, max_abs, tracking_metrics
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
