"""The transport delay on the control input (``hardware.input_delay_s``, ``kkv_analysis.blocks.input_delay``).

Expected values are written here from their definitions: the cubic Hermite interpolant reproduces a cubic
exactly (its error term is u''''/4! (s - t0)^2 (s - t1)^2 = 0), a piecewise-linear history with a kink held
as two one-sided entries is read right-continuously, and before the first entry the actuator holds u(0).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kkv_analysis.blocks.hardware import HardwareParams
from kkv_analysis.blocks.input_delay import InputHistory, delayed_input
from kkv_analysis.errors import ParameterError
from kkv_analysis.scenario import Scenario, scenario_from_mapping
from kkv_analysis.simulation import simulate


def _cubic(t):
    """u(t) = [t^3 - 2t, 0.5 t^2 + 1, -t^3] and its derivative (written out)."""
    t = np.asarray(t, dtype=float)
    return np.stack([t**3 - 2 * t, 0.5 * t**2 + 1.0, -t**3], axis=-1), np.stack(
        [3 * t**2 - 2.0, t, -3 * t**2], axis=-1)


def _history(times, values, rates, delay=0.1):
    h = InputHistory(delay, 3, capacity=2)
    for t, u, du in zip(times, values, rates):
        h.record(t, u, 0, du)
    return h


def test_hermite_lookup_reproduces_a_cubic():
    times = np.array([0.0, 0.13, 0.4, 0.41, 1.0])
    u, du = _cubic(times)
    h = _history(times, u, du)
    assert h.count == 5 and h.t.size >= 5  # grew from capacity 2
    for s in (0.05, 0.13, 0.2, 0.405, 0.77, 0.999):
        got = h.value(s + h.delay, np.full(3, np.nan))  # value(t) is u(t - tau)
        np.testing.assert_allclose(got, _cubic(s)[0], rtol=0, atol=1e-13)


def test_kink_held_as_two_entries_is_right_continuous():
    # a tent: u = t on [0, 1], u = 2 - t on [1, 2]; the kink at t = 1 has both one-sided slopes
    h = _history([0.0, 1.0, 1.0, 2.0], [[0.0] * 3, [1.0] * 3, [1.0] * 3, [0.0] * 3],
                 [[1.0] * 3, [1.0] * 3, [-1.0] * 3, [-1.0] * 3], delay=0.5)
    for s, want in ((0.25, 0.25), (0.999, 0.999), (1.0, 1.0), (1.25, 0.75), (1.75, 0.25)):
        np.testing.assert_allclose(h.value(s + 0.5, np.zeros(3)), want, atol=1e-14)


def test_before_the_first_entry_the_actuator_holds_u0():
    u0 = np.array([0.3, -0.2, 0.1])
    h = _history([0.0, 0.01], [u0, u0 + 1], [np.ones(3), np.ones(3)], delay=0.02)
    np.testing.assert_array_equal(h.value(0.005, np.full(3, 9.0)), u0)  # s = -0.015 < 0
    np.testing.assert_array_equal(h.value(0.02, np.full(3, 9.0)), u0)  # s = 0, the first entry
    empty = InputHistory(0.02, 3)
    np.testing.assert_array_equal(empty.value(0.0, u0), u0)  # no entry yet: the state's u, which is u(0)
    # past the last entry (a step of exactly tau, by round-off): the last entry
    np.testing.assert_array_equal(delayed_input(0.02 + 1e-17, u0, 0, 3, h.t, h.y, h.count), u0 + 1)


def test_forget_keeps_every_value_a_later_stage_can_read():
    times = np.linspace(0.0, 1.0, 41)
    u, du = _cubic(times)
    h = _history(times, u, du, delay=0.1)
    t_now = 0.62
    later = np.linspace(t_now, t_now + 0.3, 13)
    before = np.array([h.value(t, np.zeros(3)) for t in later])
    h.forget(t_now)
    assert h.t[0] <= t_now - 0.1 < h.t[1]  # the last entry at or before t_now - tau is the first one kept
    assert h.count == 41 - int(np.searchsorted(times, t_now - 0.1, side="right")) + 1
    np.testing.assert_array_equal(np.array([h.value(t, np.zeros(3)) for t in later]), before)


def test_history_refuses_a_delay_that_is_not_positive():
    with pytest.raises(ValueError, match="delay must be > 0 s; got 0.0"):
        InputHistory(0.0, 3)


def test_scenario_key_domain_and_the_rk4_step_limit():
    with pytest.raises(ParameterError, match=r"hardware.input_delay_s must be finite and >= 0 \[s\]; got -0.001"):
        scenario_from_mapping({"hardware": {"input_delay_s": -0.001}})
    assert Scenario().hardware.input_delay_s == 0.0 and not Scenario().hardware.delayed
    ok = scenario_from_mapping({"hardware": {"input_delay_s": 0.002}, "solver": {"method": "RK4", "fixed_step": 0.002}})
    assert ok.solver.fixed_step == ok.hardware.input_delay_s  # just inside: a step of exactly tau
    with pytest.raises(ParameterError, match=r"solver.fixed_step .*must be <= hardware.input_delay_s = 0.002 s.*"
                                             r"got 0.0021 s"):
        scenario_from_mapping({"hardware": {"input_delay_s": 0.002}, "solver": {"method": "RK4", "fixed_step": 0.0021}})
    # the adaptive step is limited to tau (just below and above the solver's own limit of 0.05 s)
    assert scenario_from_mapping({"hardware": {"input_delay_s": 0.0499}}).step_limit == 0.0499
    assert scenario_from_mapping({"hardware": {"input_delay_s": 0.0501}}).step_limit == 0.05
    assert Scenario().step_limit == 0.05


def _short(delay: float, **solver) -> Scenario:
    s = Scenario(t_final=0.3)
    return dataclasses.replace(s, hardware=HardwareParams(input_delay_s=delay),
                               solver=dataclasses.replace(s.solver, output_dt=0.01, **solver))


@pytest.mark.parametrize("solver", [{}, {"method": "RK4", "fixed_step": 0.001}], ids=["RK45", "RK4"])
def test_both_engines_give_the_same_delayed_run(solver):
    delayed = _short(0.005, **solver)
    a = simulate(delayed, engine="interconnect")
    b = simulate(delayed, engine="compiled")
    assert a.diagnosis is None and b.diagnosis is None
    assert a.n_steps == b.n_steps and np.array_equal(a.t, b.t)
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)
    # the delay changes the run (its effect on the attitude is far above the engines' round-off)
    plain = simulate(_short(0.0, **solver), engine="compiled")
    xi = slice(0, 3)
    assert np.max(np.abs(plain.outputs[:, xi] - b.outputs[:, xi])) > 1e-5


def test_adaptive_steps_never_exceed_the_delay():
    tau = 0.004
    r = simulate(_short(tau), engine="compiled")
    plain = simulate(_short(0.0), engine="compiled")
    assert r.n_steps >= np.ceil(0.3 / tau) > plain.n_steps


def test_dobc_baseline_and_the_batch_run_the_delay_too():
    from kkv_analysis.engine import simulate_batch

    dobc = dataclasses.replace(_short(0.005), method="dobc")
    a = simulate(dobc, engine="interconnect")
    b = simulate(dobc, engine="compiled")
    assert np.array_equal(a.t, b.t) and a.n_steps == b.n_steps
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)
    delayed = _short(0.005)
    (batch,) = simulate_batch([delayed])
    single = simulate(delayed, engine="compiled")
    np.testing.assert_array_equal(batch.states, single.states)  # a batch runs each scenario as simulate does


def test_a_user_controller_without_a_state_u_is_refused_a_delay():
    import control as ct

    from kkv_analysis.closed_loop import build_closed_loop

    other = ct.nlsys(lambda t, x, u, params: -x, lambda t, x, u, params: x, inputs=["xi[0]"],
                     outputs=[f"u[{i}]" for i in range(3)], states=[f"z[{i}]" for i in range(3)], name="controller")
    s = _short(0.005)
    loop = build_closed_loop(s, controller=other)
    with pytest.raises(ParameterError, match=r"hardware.input_delay_s = 0.005 s needs a controller whose output u is "
                                             r"its state u\[0..2\].*'z\[0\]'"):
        simulate(s, loop=loop, engine="interconnect")
    assert simulate(_short(0.0), loop=loop, engine="interconnect").diagnosis is None  # without a delay it runs
