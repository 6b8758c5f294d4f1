"""The sampled controller (``hardware.sample_period_s``, ``kkv_analysis.blocks.hardware``).

Expected behaviour, written from the definitions here:

* zero-order hold: between two sample instants ``t_k = k T`` the command ``u`` the plant receives is constant,
  and it changes at the instants;
* forward Euler: the flight computer advances its states by ``T`` times their derivative at the instant, and for
  the command that derivative is the law's ``v`` (``u' = v``, (62)), so ``u(t_{k+1}) - u(t_k) = T v(t_k)``;
* convergence: the ZOH (an effective delay of ``T / 2``) and the Euler step are both first-order errors, so the
  sampled loop's attitude differs from the continuous loop's by ``C T + O(T^2)``: halving ``T`` halves the
  difference, an observed order ``log2(e(2T) / e(T))`` near 1.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from kkv_analysis.blocks.hardware import HardwareParams, SampleClock
from kkv_analysis.errors import ParameterError
from kkv_analysis.limits import MAX_BREAKPOINTS
from kkv_analysis.runs import segments
from kkv_analysis.scenario import Scenario, scenario_from_mapping
from kkv_analysis.simulation import simulate


def _short(period: float, t_final: float = 0.3, output_dt: float = 0.01, **solver) -> Scenario:
    s = Scenario(t_final=t_final)
    return dataclasses.replace(s, hardware=HardwareParams(sample_period_s=period),
                               solver=dataclasses.replace(s.solver, output_dt=output_dt, **solver))


def _cols(res, name):
    return [i for i, n in enumerate(res.output_names) if n.startswith(name + "[")]


def test_the_key_its_domain_and_its_size_limit():
    assert Scenario().hardware.sample_period_s == 0.0 and not Scenario().hardware.sampled
    with pytest.raises(ParameterError, match=r"hardware.sample_period_s must be finite and >= 0 \[s\]; got -0.001"):
        scenario_from_mapping({"hardware": {"sample_period_s": -0.001}})
    with pytest.raises(ParameterError, match=r"hardware.sample_period_s must be finite and >= 0 \[s\]; got nan"):
        scenario_from_mapping({"hardware": {"sample_period_s": float("nan")}})
    # the instants t_final / T are bounded like the reference's breakpoints (each restarts the integrator):
    # t_final = 30 s, so the edge is T = 30 s / MAX_BREAKPOINTS: a period 1 % longer is inside, 1 % shorter outside
    edge = 30.0 / MAX_BREAKPOINTS
    assert scenario_from_mapping({"hardware": {"sample_period_s": edge * 1.01}}).hardware.sampled
    with pytest.raises(ParameterError, match=r"hardware.sample_period_s: the sample instants t_final / "
                                             r"sample_period_s = 101010.1 exceeds the limit of 100,000.*got "
                                             r"hardware.sample_period_s = 0.000297 s, t_final = 30 s"):
        scenario_from_mapping({"hardware": {"sample_period_s": edge * 0.99}})


def test_sample_clock_instants_and_their_merge_with_breakpoints():
    clock = SampleClock(0.25)
    assert clock.instants(1.0) == [0.25, 0.5, 0.75]  # (0, t_final): t = 1.0 is the horizon, not an instant
    assert clock.instants(1.1) == [0.25, 0.5, 0.75, 1.0]
    # a reference breakpoint within 1e-9 T of an instant is that instant (no sliver segment); 2e-9 T away it is not
    assert clock.instants(1.0, [0.5 + 0.9e-9 * 0.25]) == [0.25, 0.75]
    assert clock.instants(1.0, [0.5 + 2e-9 * 0.25]) == [0.25, 0.5, 0.75]
    assert clock.is_instant(0.0) and clock.is_instant(3 * 0.25) and clock.is_instant(0.5 + 0.9e-9 * 0.25)
    assert not clock.is_instant(0.5 + 2e-9 * 0.25) and not clock.is_instant(0.3)
    with pytest.raises(ValueError, match=r"period must be a finite number > 0 s; got 0.0"):
        SampleClock(0.0)


def test_every_instant_is_a_segment_boundary():
    # the default reference jumps at 5 s (x: period 10 s; z: amplitude 0) and 7.5 s (y: period 15 s); T = 0.5 s
    s = dataclasses.replace(Scenario(t_final=10.0), hardware=HardwareParams(sample_period_s=0.5))
    starts = [t_a for t_a, _, _ in segments(s)]
    want = sorted({0.5 * k for k in range(20)} | {7.5})  # 7.5 s is an instant too: listed once
    np.testing.assert_allclose(starts, want, rtol=0, atol=1e-12)
    assert len(starts) == 20


def test_the_command_is_held_between_instants_and_advanced_by_forward_euler():
    T = 0.002
    r = simulate(_short(T, t_final=0.05, output_dt=T / 4), engine="compiled")
    assert r.diagnosis is None
    u, v = r.outputs[:, _cols(r, "u")], r.outputs[:, _cols(r, "v")]
    k = np.round(r.t / T, 9)
    period = np.floor(k).astype(int)  # the sample period each output time lies in, [t_k, t_{k+1})
    for p in range(int(period.max())):
        inside = period == p
        assert inside.sum() == 4
        np.testing.assert_array_equal(u[inside], np.broadcast_to(u[inside][0], u[inside].shape))  # held
    at = np.flatnonzero(k == np.floor(k))  # the output times that are instants t_k, the horizon 0.05 s included
    assert at.size == 26
    du = np.diff(u[at], axis=0)
    assert np.all(np.abs(du[:-1]) > 1e-6)  # it jumps at every instant in (0, t_final)
    np.testing.assert_array_equal(du[-1], 0.0)  # and not at the horizon, where the run ends
    np.testing.assert_allclose(du[:-1], T * v[at[:-2]], rtol=1e-12, atol=1e-12)  # u_{k+1} = u_k + T v_k


@pytest.mark.parametrize("method", ["proposed", "dobc"])
def test_both_engines_give_the_same_sampled_run(method):
    s = dataclasses.replace(_short(0.004, t_final=0.2), method=method)
    a = simulate(s, engine="interconnect")
    b = simulate(s, engine="compiled")
    assert a.diagnosis is None and b.diagnosis is None
    assert a.n_steps == b.n_steps and np.array_equal(a.t, b.t)
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)
    plain = simulate(_short(0.0, t_final=0.2), engine="compiled") if method == "proposed" else None
    if plain is not None:  # the sampling changes the run far above the engines' round-off
        xi = _cols(b, "xi")
        assert np.max(np.abs(plain.outputs[:, xi] - b.outputs[:, xi])) > 1e-5


def test_the_batch_runs_a_sampled_scenario_as_simulate_does():
    from kkv_analysis.engine import simulate_batch

    s = _short(0.004, t_final=0.2)
    (batch,) = simulate_batch([s])
    np.testing.assert_array_equal(batch.states, simulate(s, engine="compiled").states)


def test_rk4_runs_the_sampled_controller_on_both_engines():
    s = _short(0.004, t_final=0.1, method="RK4", fixed_step=0.001)
    a = simulate(s, engine="interconnect")
    b = simulate(s, engine="compiled")
    assert a.diagnosis is None and b.diagnosis is None
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)


def test_the_sampled_loop_converges_to_the_continuous_one_at_first_order():
    # a tight solver, so the integration error (< 1e-9 rad) is far below the sampling's (> 1e-4 rad)
    tight = dict(rtol=1e-10, atol=1e-12)
    cont = simulate(_short(0.0, t_final=1.0, **tight), engine="compiled")
    xi = _cols(cont, "xi")
    err = []
    for T in (0.002, 0.001, 0.0005):
        r = simulate(_short(T, t_final=1.0, **tight), engine="compiled")
        assert r.diagnosis is None
        err.append(float(np.max(np.abs(r.outputs[:, xi] - cont.outputs[:, xi]))))
    orders = [math.log2(err[i] / err[i + 1]) for i in range(2)]
    assert all(abs(p - 1.0) < 0.15 for p in orders), (err, orders)
    assert err[-1] < 1e-3  # at T = 0.5 ms the attitude is within a milliradian of the continuous loop's


def test_sampled_states_step_jump_and_cause():
    from kkv_analysis.runs import SampledStates

    held = SampledStates(SampleClock(0.1), 2, 4, jumps=[0.25])
    rhs = lambda t, x: np.array([1.0, 2.0, 3.0 + t, 4.0, 5.0])  # noqa: E731
    x = np.zeros(5)
    held.sample(0.0, x, rhs)  # an instant: the Euler increment T f of the held states x[2:4]
    np.testing.assert_array_equal(held.increment, [0.1 * 3.0, 0.1 * 4.0])
    held.sample(0.25, x, rhs)  # a reference breakpoint, not an instant: the increment is kept
    np.testing.assert_array_equal(held.increment, [0.1 * 3.0, 0.1 * 4.0])
    held.jump(0.25, x, 1.0)  # not an instant: no jump
    np.testing.assert_array_equal(x, 0.0)
    held.jump(0.1, x, 1.0)
    np.testing.assert_array_equal(x, [0.0, 0.0, 0.1 * 3.0, 0.1 * 4.0, 0.0])  # only the held states move
    held.jump(1.0, x, 1.0)  # the horizon: the run ends, nothing jumps
    np.testing.assert_array_equal(x, [0.0, 0.0, 0.1 * 3.0, 0.1 * 4.0, 0.0])
    np.testing.assert_array_equal(held.hold(np.arange(5.0)), [0.0, 1.0, 0.0, 0.0, 4.0])
    assert held.cause(0.25) == "the band jumped with the reference"
    assert held.cause(0.3) == "the sampled controller's states jumped at its sample instant t = 0.3 s"


@pytest.mark.parametrize("solver", [{}, {"method": "RK4", "fixed_step": 0.001}], ids=["RK45", "RK4"])
def test_a_sampled_controller_behind_an_input_delay_on_both_engines(solver):
    # the delay's history records the held command and its zero derivative between the instants, and both
    # one-sided values at each jump (a segment boundary), so the plant reads the held command tau later
    s0 = _short(0.0, t_final=0.2, **solver)
    s = dataclasses.replace(s0, hardware=HardwareParams(sample_period_s=0.004, input_delay_s=0.003))
    a = simulate(s, engine="interconnect")
    b = simulate(s, engine="compiled")
    assert a.diagnosis is None and b.diagnosis is None and a.n_steps == b.n_steps
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)
    only_sampled = simulate(dataclasses.replace(s0, hardware=HardwareParams(sample_period_s=0.004)), engine="compiled")
    xi = _cols(b, "xi")
    assert np.max(np.abs(only_sampled.outputs[:, xi] - b.outputs[:, xi])) > 1e-6  # the delay acts on top
