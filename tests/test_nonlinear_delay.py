"""The nonlinear delay margin (``kkv_analysis.linear.nonlinear_delay``) against a loop whose linear one is known.

The loop: the toolkit's own plant made a double integrator on each axis -- no inertia error (J_true = J),
no chi, no eta coupling, no d0, the linear actuator g(u) = u, small angles (G(xi) = I + O(xi), gyroscopic
terms O(omega^2)), so xi'' = u to first order -- under a user controller that is PD through a first-order
filter of time constant eps, whose state is the command u (so that the input delay applies to it):

    eps u' = -kp xi - kd omega - u,       L(s) = (kp + kd s) / (s^2 (1 + eps s)).

Its delay margin, derived here: the crossover |L(j w)| = 1 is |kp + j kd w|^2 = w^4 |1 + j eps w|^2, i.e.
with x = w^2 the cubic eps^2 x^3 + x^2 - kd^2 x - kp^2 = 0 (one positive root); the phase of L(j w) is
-pi + atan(kd w / kp) - atan(eps w), so the phase margin is PM = atan(kd w_c / kp) - atan(eps w_c) and the
delay margin tau_m = PM / w_c (Skogestad and Postlethwaite, Multivariable Feedback Control, 2nd ed., sec. 2.4.3:
a delay tau adds the phase -w tau). With kp = kd = 4, eps = 0.02: w_c = 4.1033 rad/s, tau_m = 0.30460 s.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.errors import ParameterError
from kkv_analysis.linear.nonlinear_delay import (
    bisect_threshold, evaluations_needed, loop_holds, nonlinear_delay_margin, with_delay,
)
from kkv_analysis.scenario import scenario_from_mapping
from kkv_analysis.simulation import simulate

KP, KD, EPS = 4.0, 4.0, 0.02


def _analytic_margin() -> tuple[float, float]:
    """(w_c [rad/s], tau_m [s]) of the module docstring."""
    roots = np.roots([EPS**2, 1.0, -KD**2, -KP**2])
    x = max(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    w = math.sqrt(x)
    return w, (math.atan(KD * w / KP) - math.atan(EPS * w)) / w


def _pd_controller():
    def update(t, x, u, params):
        return (-KP * u[0:3] - KD * u[3:6] - x) / EPS

    return ct.nlsys(update, lambda t, x, u, params: x,
                    inputs=[f"xi[{i}]" for i in range(3)] + [f"omega[{i}]" for i in range(3)],
                    outputs=[f"u[{i}]" for i in range(3)], states=[f"u[{i}]" for i in range(3)], name="controller")


def _double_integrator(t_final: float, rtol: float):
    s = scenario_from_mapping({
        "t_final": t_final,
        "plant": {"inertia_scale": [1.0, 1.0, 1.0], "chi_xi_gain": 0.0, "chi_eta_gain": 0.0, "eta_xi_gain": 0.0,
                  "eta_omega_gain": 0.0, "disturbance_scale": 0.0},
        "actuator": {"kind": "linear", "b": 1.0},
        "reference": {"amplitude_deg": [0.0, 0.0, 0.0], "offset_deg": [0.0, 0.0, 0.0], "band_deg": [45.0, 45.0, 45.0]},
        "initial": {"xi_deg": [0.05, 0.05, 0.05], "omega": [0.0, 0.0, 0.0]},
        "solver": {"rtol": rtol, "atol": 1e-12, "output_dt": 0.01},
    })
    return s, build_closed_loop(s, controller=_pd_controller())


def test_analytic_margin_is_the_crossover_phase():
    w, tau = _analytic_margin()
    L = (KP + KD * 1j * w) / ((1j * w) ** 2 * (1 + EPS * 1j * w))
    assert abs(abs(L) - 1.0) < 1e-12  # w is the crossover
    # the delay tau_m turns L(j w_c) into -1 (the Nyquist point): the margin's definition
    assert abs(L * np.exp(-1j * w * tau) + 1.0) < 1e-12
    assert round(w, 4) == 4.1033 and round(tau, 5) == 0.30460


def test_delay_just_inside_and_just_outside_the_analytic_margin():
    """The smoke version of the bisection: 3 % below the margin the loop holds, 3 % above it does not."""
    _, tau = _analytic_margin()
    s, loop = _double_integrator(15.0, 1e-7)
    inside = loop_holds(simulate(with_delay(s, 0.97 * tau), loop=loop, engine="interconnect"), 4.0)
    outside = loop_holds(simulate(with_delay(s, 1.03 * tau), loop=loop, engine="interconnect"), 4.0)
    assert inside == (True, "")
    assert outside[0] is False and outside[1].startswith("not stable: the attitude error's peak")


@pytest.mark.slow
def test_bisection_finds_the_analytic_delay_margin():
    _, tau = _analytic_margin()
    s, loop = _double_integrator(30.0, 1e-9)
    tol = 2e-3
    found = nonlinear_delay_margin(s, upper_s=0.6, tolerance_s=tol, window_s=5.0, engine="interconnect", loop=loop)
    assert found.found and found.fails_at - found.holds_at <= tol
    assert found.holds_at <= tau <= found.fails_at  # the analytic margin is inside the bracket
    assert abs(found.value - tau) <= tol / 2
    assert found.evaluations == evaluations_needed(0.0, 0.6, tol)


def test_bisect_threshold_brackets_a_step_to_its_tolerance():
    calls: list[float] = []

    def holds(v):
        calls.append(v)
        return (v < 0.3137, "" if v < 0.3137 else f"fails at {v}")

    th = bisect_threshold(holds, 0.0, 1.0, 1e-3, name="x", unit="s", max_evaluations=12)
    assert th.holds_at < 0.3137 <= th.fails_at and th.fails_at - th.holds_at <= 1e-3
    assert th.evaluations == len(calls) == evaluations_needed(0.0, 1.0, 1e-3) == 12  # 2 + ceil(log2(1000))
    assert th.failure == f"fails at {th.fails_at}" and abs(th.value - 0.3137) <= 5e-4
    # a loop that holds at the upper end: not found, said so
    never = bisect_threshold(lambda v: (True, ""), 0.0, 1.0, 0.1)
    assert not never.found and never.value == math.inf and never.evaluations == 2


def test_bisect_threshold_refuses_what_cannot_succeed():
    with pytest.raises(ParameterError, match=r"max_evaluations must be >= 12 .*got 11"):
        bisect_threshold(lambda v: (True, ""), 0.0, 1.0, 1e-3, max_evaluations=11)
    with pytest.raises(ParameterError, match=r"must hold at the lower end x = 0 s; it fails there: broken"):
        bisect_threshold(lambda v: (False, "broken"), 0.0, 1.0, 0.1, name="x", unit="s")
    with pytest.raises(ParameterError, match=r"lower must be < upper; got lower = 1, upper = 1"):
        bisect_threshold(lambda v: (True, ""), 1.0, 1.0, 0.1)
    with pytest.raises(ParameterError, match=r"tolerance must be > 0 s; got 0"):
        bisect_threshold(lambda v: (True, ""), 0.0, 1.0, 0.0, unit="s")
    with pytest.raises(ParameterError, match=r"upper must be a finite number \[s\]; got nan"):
        bisect_threshold(lambda v: (True, ""), 0.0, float("nan"), 0.1, unit="s")


def _th(lo, hi):
    from kkv_analysis.linear.nonlinear_delay import Threshold

    return Threshold("input delay", "s", lo, hi, hi - lo, 0.05, 9, "band_left")


def test_verdict_threshold_just_inside_and_just_outside():
    from kkv_analysis.linear.nonlinear_delay import DESCRIBES_WITHIN, delay_margin_verdict

    lin = 0.01
    inside = delay_margin_verdict(lin, _th(0.0079, 0.00801))  # fails_at 19.9 % below the linear margin
    outside = delay_margin_verdict(lin, _th(0.0079, 0.00799))  # 20.1 % below
    assert DESCRIBES_WITHIN == 0.2
    assert inside[0] is True and "describes the loop" in inside[1]
    assert outside[0] is False and "20 % from the linear delay margin of 10 ms" in outside[1]
    assert "overstates" in outside[1]
    assert delay_margin_verdict(lin, _th(0.0121, 0.013))[0] is False  # holds 21 % beyond it: understates
    assert "understates" in delay_margin_verdict(lin, _th(0.0121, 0.013))[1]
    assert delay_margin_verdict(lin, _th(0.0095, 0.0105))[0] is True  # the bracket holds the linear margin


def test_kkv_nominal_trim_bracket_holds_on_both_engines():
    """At the margins study's nominal trim ([10, 10, 0] deg, d0 frozen at its bias) the bisection's bracket is
    what both engines see: the interconnect holds at the lower end and fails at the upper."""
    from kkv_analysis.linear.nonlinear_delay import perturbed_trim_scenario
    from kkv_analysis.scenario import Scenario

    s = perturbed_trim_scenario(Scenario(), [10.0, 10.0, 0.0], disturbance="constant", offset_deg=0.5, t_final=6.0)
    found = nonlinear_delay_margin(s, upper_s=0.05, tolerance_s=5e-4, window_s=1.5, engine="compiled")
    assert found.found and found.fails_at - found.holds_at <= 5e-4
    assert found.evaluations == evaluations_needed(0.0, 0.05, 5e-4)
    assert loop_holds(simulate(with_delay(s, found.holds_at), engine="interconnect"), 1.5) == (True, "")
    assert loop_holds(simulate(with_delay(s, found.fails_at), engine="interconnect"), 1.5)[0] is False


# --- the largest sample period (hardware.sample_period_s) of the same loop, sampled
#
# Sampled with period T, the flight computer advances the filter by forward Euler, u_{k+1} = u_k + (T / eps)
# (-kp xi_k - kd omega_k - u_k), and holds u_k over [t_k, t_{k+1}); the double integrator under a held input is
# exactly xi_{k+1} = xi_k + T omega_k + T^2 / 2 u_k, omega_{k+1} = omega_k + T u_k. Per axis the sampled loop is
# z_{k+1} = A(T) z_k with z = (xi, omega, u) and A(T) below; it is stable while the spectral radius of A(T) is
# below 1, and the largest sample period T* is where it reaches 1 (found here by brentq on the eigenvalues,
# independently of the simulation).


def _sampled_matrix(T: float) -> np.ndarray:
    return np.array([[1.0, T, T * T / 2], [0.0, 1.0, T], [-T / EPS * KP, -T / EPS * KD, 1.0 - T / EPS]])


def _analytic_sample_period() -> float:
    from scipy.optimize import brentq

    return brentq(lambda T: max(abs(np.linalg.eigvals(_sampled_matrix(T)))) - 1.0, 0.04, 0.05, xtol=1e-12)


def test_sample_period_just_inside_and_just_outside_the_analytic_limit():
    """The smoke version of the sample period's bisection: 3 % below T* the sampled loop holds, 3 % above not."""
    from kkv_analysis.linear.nonlinear_delay import with_sample_period

    T = _analytic_sample_period()
    assert 0.04 < T < 0.05 and abs(max(abs(np.linalg.eigvals(_sampled_matrix(T)))) - 1.0) < 1e-9
    s, loop = _double_integrator(6.0, 1e-7)
    inside = loop_holds(simulate(with_sample_period(s, 0.97 * T), loop=loop, engine="interconnect"), 2.0)
    outside = loop_holds(simulate(with_sample_period(s, 1.03 * T), loop=loop, engine="interconnect"), 2.0)
    assert inside == (True, "")
    assert outside[0] is False


@pytest.mark.slow
def test_bisection_finds_the_analytic_sample_period():
    from kkv_analysis.linear.nonlinear_delay import largest_sample_period

    T = _analytic_sample_period()
    s, loop = _double_integrator(30.0, 1e-9)
    tol = 2e-4
    found = largest_sample_period(s, upper_s=0.1, tolerance_s=tol, window_s=10.0, engine="interconnect", loop=loop)
    assert found.found and found.holds_at <= T <= found.fails_at and found.fails_at - found.holds_at <= tol


def test_sample_period_verdict_against_twice_the_delay_margin():
    from kkv_analysis.linear.nonlinear_delay import (
        DESCRIBES_WITHIN, Threshold, sample_period_estimate, sample_period_verdict,
    )

    def th(lo, hi):
        return Threshold("sample period", "s", lo, hi, 1e-4, 0.1, 12, "x")

    tau = 0.01
    assert sample_period_estimate(tau) == 0.02  # a ZOH's mean delay T / 2 equal to tau_m
    assert DESCRIBES_WITHIN == 0.2
    inside = sample_period_verdict(tau, th(0.0159, 0.01602))  # fails_at 19.9 % below 2 tau_m = 20 ms
    outside = sample_period_verdict(tau, th(0.0159, 0.01598))  # 20.1 % below
    assert inside[0] is True and "the linear estimate describes the loop" in inside[1]
    assert outside[0] is False and "the linear estimate overstates what the loop tolerates" in outside[1]
    assert "twice the linear delay margin, of 20 ms" in inside[1]
    assert sample_period_verdict(float("nan"), th(0.01, 0.02))[0] is False


def test_a_user_controller_with_feedthrough_is_refused_a_sample_period():
    from kkv_analysis.linear.nonlinear_delay import with_sample_period

    other = ct.nlsys(lambda t, x, u, params: -x, lambda t, x, u, params: -KP * u[0:3],
                     inputs=[f"xi[{i}]" for i in range(3)], outputs=[f"u[{i}]" for i in range(3)],
                     states=[f"z[{i}]" for i in range(3)], name="controller")
    s, _ = _double_integrator(1.0, 1e-7)
    loop = build_closed_loop(s, controller=other)
    with pytest.raises(ParameterError, match=r"hardware.sample_period_s = 0.01 s needs a controller whose output u is "
                                             r"its state u\[0..2\].*'z\[0\]'"):
        simulate(with_sample_period(s, 0.01), loop=loop, engine="interconnect")
