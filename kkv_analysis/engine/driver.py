"""``simulate(..., engine="compiled")``: the fused engine behind the public simulate API.

The driver follows the reference path of :func:`kkv_analysis.simulation.simulate`
step for step, with the inner loop compiled:

* the same segments between reference breakpoints, the same output grid,
  the same consistent initial state (:func:`~kkv_analysis.closed_loop.initial_state`);
* each segment is integrated by :mod:`.stepper` (scipy's RK45 re-expressed in
  numba, or fixed-step RK4) in chunks of at most ``CHUNK_STEPS`` steps;
  between chunks the driver checks the wall-clock budget and the step
  budget and reports progress, so a run that cannot succeed still ends in
  bounded time with a named diagnosis;
* a stop condition flagged inside a step is handed to the shared helpers of
  :mod:`kkv_analysis.stops` (``Monitor``, ``event_diagnosis``,
  ``post_mortem``), which locate it by bisection on the step's dense output
  and word the diagnosis, so both engines report the same codes with the
  same messages.

Outputs are evaluated at the samples by the compiled
:func:`~kkv_analysis.engine.fused.closed_loop_outputs`, in the interconnect's
output order, and the result is the same :class:`SimulationResult`.
"""

from __future__ import annotations

import time
from typing import Callable, NamedTuple

import numpy as np
import scipy.integrate as si

from ..blocks.input_delay import InputHistory
from ..closed_loop import LOOP_OUTPUT_LAYOUT, ClosedLoop, build_closed_loop, initial_state, loop_layout, structure_of
from ..errors import ParameterError
from ..integrators import hermite_eval, rk_dense_eval
from ..methods import METHODS, method_of
from ..preflight import MIN_STEP_FRACTION, first_step_check, first_step_estimate
from ..runs import SampledStates, SimulationResult, append_stop_sample, output_grid, sample_grid, segments
from ..scenario import Scenario
from ..stops import (
    STOP_BY_NUMBER,
    Diagnosis,
    Monitor,
    event_diagnosis,
    fixed_step_exit,
    jump_check,
    RunClock,
    post_mortem,
    step_budget_diagnosis,
    wall_clock_diagnosis,
)
from . import stepper as sp
from .notice import install as _compile_notice
from .fused import actuator_slopes, closed_loop_outputs, closed_loop_rhs, monitor_code
from .packing import delay_fields, pack_scenario

__all__ = ["simulate_compiled", "integrate", "Trajectory", "check_compiled", "COMPILED_METHODS", "CHUNK_STEPS",
           "loop_for", "preflight_verdict", "PREFLIGHT_FACTOR"]

COMPILED_METHODS = ("RK45", "RK4")
CHUNK_STEPS = 256

#: a first step at least this many times the degenerate bound (MIN_STEP_FRACTION t_final) on the compiled
#: right-hand side is far from the bound on the interconnect's too (the two agree to round-off)
PREFLIGHT_FACTOR = 1e3

_TOO_SMALL = "Required step size is less than spacing between numbers."
_LOOPS: dict[tuple, ClosedLoop] = {}


def loop_for(scenario: Scenario) -> ClosedLoop:
    """A python-control loop of ``scenario``'s structure, built once per structure.

    The compiled engine never calls its right-hand side; it uses the loop for
    the signal and state names, the block layout, the initial state and the
    reference path's monitor.
    """
    key = structure_of(scenario)
    if key not in _LOOPS:
        _LOOPS[key] = build_closed_loop(scenario)
    return _LOOPS[key]


def refuse_user_blocks(loop: ClosedLoop | None) -> None:
    """A ``ParameterError`` for a loop with the user's own blocks: they have no compiled kernel."""
    if loop is not None and loop.user is not None:
        raise ParameterError(
            f"simulate: engine 'compiled' needs a registered kernel for every block, and this loop has the user's "
            f"own {' and '.join(loop.user.roles)} block(s), which have none: use engine='interconnect' (or the default, 'auto') "
            f"for a user loop"
        )


def _check_layout(loop: ClosedLoop, scenario: Scenario) -> None:
    """The compiled kernels' offsets come from the declared layouts: they must name the interconnect's
    states and outputs, in order."""
    states = loop_layout(scenario).state_labels()
    outputs = LOOP_OUTPUT_LAYOUT.labels()
    if loop.state_names != states or loop.output_names != outputs:
        bad = next((f"state {i}: declared {a!r}, interconnect {b!r}" for i, (a, b) in
                    enumerate(zip(states + [None], loop.state_names + [None])) if a != b), None)
        bad = bad or next((f"output {i}: declared {a!r}, interconnect {b!r}" for i, (a, b) in
                           enumerate(zip(outputs + [None], loop.output_names + [None])) if a != b), "")
        raise RuntimeError(f"compiled engine layout does not match the interconnect ({bad})")


def _event(mon, st, y, y_old, K, Pd, f_old, f, adaptive, prev_slope, t_out, out_t, out_x, extra_t, extra_x, P):
    """Diagnose the stop flagged in the last compiled step, with the reference path's helpers.

    Builds the step's dense output (RK45: scipy's polynomial from the stages;
    RK4: cubic Hermite), locates the crossing, samples the grid up to the
    stop and keeps the stop state as a last sample (in ``extra_t/extra_x``).
    """
    t_old, t_new, h = float(st[sp.T_OLD]), float(st[sp.T]), float(st[sp.H_PREV])
    x_new = y.copy()
    found = mon.check(t_new, x_new, prev_slope)
    flagged = STOP_BY_NUMBER[int(st[sp.CODE])].code
    if found is None or found[0] != flagged:  # the compiled and Python monitors evaluate the same conditions
        raise RuntimeError(
            f"compiled monitor flagged {flagged!r} at t = {t_new!r}; the reference monitor found "
            f"{found[0] if found else 'nothing'!r}"
        )
    y0, f0, f1 = y_old.copy(), f_old.copy(), f.copy()
    if adaptive:
        Q = K.T @ Pd

        def dense(s):
            return rk_dense_eval(s, t_old, h, y0, Q)
    else:

        def dense(s):
            return hermite_eval(s, t_old, h, y0, f0, x_new, f1)

    located = None if adaptive else fixed_step_exit(
        mon, found, lambda t, x: closed_loop_rhs(t, x, P), t_old, y0, f0, t_new
    )
    if located is not None:
        diagnosis, dense, stop_sample = located
    else:
        diagnosis, stop_sample = event_diagnosis(mon, found, t_old, t_new, dense, prev_slope)
    ns = int(st[sp.N_SAMPLES])
    tail_t, tail_x = [float(out_t[ns - 1])], [out_x[ns - 1]]
    st[sp.K_OUT] = sample_grid(t_out, int(st[sp.K_OUT]), t_old, diagnosis.time, t_new, x_new, dense, tail_t, tail_x)
    append_stop_sample(stop_sample, tail_t, tail_x)
    extra_t.extend(tail_t[1:])
    extra_x.extend(tail_x[1:])
    return diagnosis


def _input_history(scenario: Scenario, P) -> InputHistory | None:
    """The history of ``u`` a run with ``hardware.input_delay_s > 0`` reads ``u(t - tau)`` from (None without)."""
    if not scenario.hardware.delayed:
        return None
    return InputHistory(scenario.hardware.input_delay_s, P.u_hi - P.u_lo)


def preflight_verdict(scenario: Scenario, loop: ClosedLoop, x0: np.ndarray, P) -> tuple[str, str] | None:
    """:func:`~kkv_analysis.preflight.first_step_check`'s verdict, made on the compiled right-hand side when it is
    far from the bound.

    A run whose first step on the compiled right-hand side is at least :data:`PREFLIGHT_FACTOR` times the
    degenerate bound is not degenerate on either path (they agree to round-off); only a run nearer the bound,
    or with a non-finite derivative, is decided by one evaluation of the python-control interconnect. So a
    compiled run neither evaluates nor compiles the interconnect's blocks before it starts.

    Parameters
    ----------
    scenario : Scenario
    loop : ClosedLoop
        Built for ``scenario``'s structure.
    x0 : ndarray
        The initial closed-loop state.
    P : pack or None
        The scenario's pack (:func:`~.packing.pack_scenario`); None, a method without kernels: the interconnect
        decides.
    """
    if P is None:
        return first_step_check(scenario, loop, x0)
    with np.errstate(all="ignore"):
        f0 = closed_loop_rhs(0.0, x0, P)
        if np.all(np.isfinite(x0)) and np.all(np.isfinite(f0)):
            if first_step_estimate(scenario, x0, f0)[0] >= PREFLIGHT_FACTOR * MIN_STEP_FRACTION * scenario.t_final:
                return None
    return first_step_check(scenario, loop, x0)


def check_compiled(scenario: Scenario, loop: ClosedLoop | None) -> None:
    """A ``ParameterError`` when ``scenario`` (on ``loop``) cannot run on the compiled engine: a user block,
    a method without a compiled kernel, or a solver other than :data:`COMPILED_METHODS`."""
    refuse_user_blocks(loop)
    method = method_of(scenario)
    if method.kernel is None:
        compiled = sorted(name for name, m in METHODS.items() if m.kernel is not None)
        raise ParameterError(
            f"method {scenario.method!r} has no compiled kernel (the compiled engine needs a registered kernel: "
            f"methods with one are {compiled}); use engine 'interconnect'"
        )
    if scenario.solver.method not in COMPILED_METHODS:
        raise ParameterError(
            f"solver.method must be one of {COMPILED_METHODS} for engine 'compiled'; got {scenario.solver.method!r} "
            "(use engine 'interconnect' for the other scipy solvers)"
        )


def simulate_compiled(
    scenario: Scenario,
    *,
    loop: ClosedLoop | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> SimulationResult:
    """Simulate ``scenario`` with the fused, compiled engine (same contract as ``simulate``).

    Raises
    ------
    ParameterError
        ``solver.method`` is not one of :data:`COMPILED_METHODS`.
    """
    check_compiled(scenario, loop)
    wall0 = time.perf_counter()
    if loop is None:
        loop = loop_for(scenario)
    else:
        loop.params_for(scenario)  # raises if the structure differs
    _check_layout(loop, scenario)
    P = pack_scenario(scenario)
    run = integrate(scenario, loop, P, initial_state(loop, scenario), wall0, progress)
    ys = closed_loop_outputs(np.ascontiguousarray(run.t), np.ascontiguousarray(run.states), P)
    return SimulationResult.of_run(scenario, loop, run.t, run.states, ys, run.diagnosis, run.n_rhs, run.n_steps,
                                   wall0)


class Trajectory(NamedTuple):
    """What :func:`integrate` returns: the sampled states of a run, its end and its effort."""

    t: np.ndarray
    states: np.ndarray
    diagnosis: Diagnosis | None
    n_rhs: int
    n_steps: int


def integrate(
    scenario: Scenario,
    loop: ClosedLoop,
    P,
    x0: np.ndarray,
    wall0: float,
    progress: Callable[[float, float], None] | None = None,
) -> Trajectory:
    """Integrate ``scenario`` from ``x0`` (its consistent initial state) on the compiled kernels.

    The body of :func:`simulate_compiled` without the checks and the outputs:
    ``loop`` is of the scenario's structure and matches the declared layouts,
    ``P`` is ``pack_scenario(scenario)``, ``wall0`` the start of the run (its ``wall_s``). The wall-clock
    budget starts here, when the integration starts, and leaves out the compilation of the kernels
    (:class:`~kkv_analysis.stops.RunClock`); a run that reached ``t_final`` is never a budget stop.
    """
    sv = scenario.solver
    mon = Monitor(loop, scenario)
    clock = RunClock(sv.wall_clock_s, _compile_notice().compile_clock)
    t_final = scenario.t_final
    t_out = output_grid(scenario)
    n = loop.system.nstates
    out_x = np.empty((t_out.size, n))
    out_t = np.empty(t_out.size)
    out_x[0] = x0
    out_t[0] = 0.0
    st = np.zeros(sp.ST_SIZE)
    st[sp.K_OUT] = 1
    st[sp.N_SAMPLES] = 1
    extra_t: list[float] = []  # samples appended in Python (event steps), kept in time order
    extra_x: list[np.ndarray] = []

    diagnosis: Diagnosis | None = None
    y = x0.copy()
    prev_slope = actuator_slopes(y, P)
    first = mon.check(0.0, y, None)
    if first is not None:
        diagnosis = Diagnosis(first[0], 0.0, first[1])

    adaptive = sv.method == "RK45"
    tab = si.RK45
    A, B, C, E, Pd = (np.ascontiguousarray(a, dtype=float) for a in (tab.A, tab.B, tab.C, tab.E, tab.P))
    K = np.empty((tab.n_stages + 1, n))
    f = np.empty(n)
    y_old = np.empty(n)
    f_old = np.empty(n)
    theta_max = mon.theta_max
    next_report = 0.0
    max_step = scenario.step_limit  # at most the input delay (the method of steps, blocks.input_delay)
    history = _input_history(scenario, P)
    if history is not None:
        P = P._replace(**delay_fields(scenario, history))

    sampled = SampledStates.of(scenario, loop.layout.blocks.bounds)
    free = [None, None]  # (the pack, the pack with sample_period = 0: the unheld flow for the Euler step)

    def unheld_rhs(t, x):
        if free[0] is not P:  # built once (again only when a delay's history replaced the pack)
            free[0], free[1] = P, P._replace(sample_period=0.0)
        return closed_loop_rhs(t, x, free[1])

    for t_a, t_end, t_b in segments(scenario):
        if diagnosis is not None:
            break
        if sampled is not None:  # at a sample instant the flight computer reads the loop and computes its step
            sampled.sample(t_a, y, unheld_rhs)
        if adaptive:
            sp.rk45_start(t_a, y, f, t_end, max_step, sv.rtol, sv.atol, P, st)
        else:
            sp.rk4_start(t_a, y, f, P, st)
        if history is not None:  # the segment's first entry: u and its one-sided derivative at t_a
            history.record(t_a, y, P.u_lo, f)
        while diagnosis is None:
            budget = int(min(CHUNK_STEPS, sv.max_steps - st[sp.N_STEPS]))
            if history is not None:  # room for the chunk's entries; the entries no look-up can reach are dropped
                history.forget(float(st[sp.T]))
                if history.reserve(budget + 1) or P.hist_t is not history.t:
                    P = P._replace(**delay_fields(scenario, history))
            if adaptive:
                status = sp.rk45_segment(
                    y, f, y_old, K, t_end, max_step, sv.rtol, sv.atol, A, B, C, E, Pd, P, st, budget,
                    t_out, out_t, out_x, prev_slope, theta_max, sv.actuator_slope_min,
                )
            else:
                status = sp.rk4_segment(
                    y, f, y_old, f_old, t_a, sv.fixed_step, t_end, P, st, budget,
                    t_out, out_t, out_x, prev_slope, theta_max, sv.actuator_slope_min,
                )
            t_now = float(st[sp.T])
            if status == sp.FAILED:
                diagnosis = post_mortem(mon, t_now, y.copy(), _TOO_SMALL, prev_slope)
                break
            if status == sp.EVENT:
                diagnosis = _event(mon, st, y, y_old, K, Pd, f_old, f, adaptive, prev_slope, t_out, out_t, out_x,
                                   extra_t, extra_x, P)
                break
            if status == sp.FINISHED:
                break
            if st[sp.N_STEPS] >= sv.max_steps:
                diagnosis = step_budget_diagnosis(t_now, sv)
                break
            if clock.exceeded():
                diagnosis = wall_clock_diagnosis(t_now, sv)
                break
            if progress is not None and t_now >= next_report:
                progress(t_now, t_final)
                next_report = t_now + t_final / 200.0
        if diagnosis is not None:
            break
        # as the reference path: the budgets are checked after every step, the last of a segment included,
        # except the last step of the run: a run that reached t_final is complete, whatever it cost
        if t_end >= t_final:
            break
        if st[sp.N_STEPS] >= sv.max_steps:
            diagnosis = step_budget_diagnosis(st[sp.T], sv)
            break
        if clock.exceeded():
            diagnosis = wall_clock_diagnosis(st[sp.T], sv)
            break
        # at a breakpoint a raw reference jumps: the compiled monitor checks the state against the band after
        # the jump; only a flagged condition goes to the reference path's helper, which words it (and has the
        # last word: it returns None when it finds no stop)
        if sampled is not None:
            sampled.jump(t_b, y, t_final)
        if t_b < t_final and monitor_code(t_b, y, P, prev_slope, theta_max, sv.actuator_slope_min) != 0:
            diagnosis = jump_check(mon, t_b, y, prev_slope, t_final,
                                   *(() if sampled is None else (sampled.cause(t_b),)))

    ns = int(st[sp.N_SAMPLES])
    ts = out_t[:ns]
    xs = out_x[:ns]
    if extra_t:
        ts = np.concatenate([ts, np.asarray(extra_t)])
        xs = np.vstack([xs, np.asarray(extra_x)])
    if progress is not None:
        progress(float(ts[-1]) if ts.size else 0.0, t_final)
    return Trajectory(ts, xs, diagnosis, int(st[sp.N_RHS]), int(st[sp.N_STEPS]))
