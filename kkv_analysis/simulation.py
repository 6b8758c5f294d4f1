"""Run a scenario on the closed loop; end with success or a named diagnosis.

The driver steps a ``scipy.integrate`` solver (``RK45`` by default) on the
right-hand side of the python-control interconnect, one accepted step at a
time, so that after every step it can check what makes a run meaningless and
stop with a diagnosis and the time it happened:

===========================  =====================================================
code                         meaning
===========================  =====================================================
``band_left``                an output reached the band edge (within
                             ``BAND_EDGE_MARGIN`` = 1e-6 of the half-band, see
                             ``blocks.constraint``): beyond it Xi of (20) is
                             undefined and the constraint is violated (method
                             'proposed' only: the DOBC law is defined outside
                             the band, so its runs go on and the report
                             measures the violations)
``kinematic_singularity``    ``|theta|`` within ``solver.singularity_margin_deg``
                             of 90 deg: G of (4) is singular (Lemma 2)
``actuator_not_invertible``  ``|dg/du|`` below ``solver.actuator_slope_min`` on
                             an axis (or changed sign): (61) divides by it
``non_finite_state``         a state became NaN or infinite
``integrator_failure``       the solver gave up (step size underflow) or the step
                             budget ``solver.max_steps`` ran out
``wall_clock_budget``        the run exceeded ``solver.wall_clock_s``
===========================  =====================================================

Crossings of the band edge, of the singularity margin and of the actuator
slope threshold are located within the step by bisection on the solver's
dense output. A fixed RK4 step whose stages cross the band edge ends in NaN
(the law is undefined there); that exit is told from other non-finite
states and located by bisection on the length of one RK4 step
(:func:`locate_band_exit`), so it is ``band_left``, not
``non_finite_state``. The square-wave breakpoints of the reference are integration
boundaries (the solver restarts there), and after a raw jump the band is
checked at once: a band that jumps away from a continuous output is
diagnosed at the jump.

Why a hand-written loop rather than ``control.input_output_response``: the
latter calls ``solve_ivp`` to completion, so a run that grinds (the paper's
``u tanh u`` map near ``u = 0``) cannot be stopped on a wall-clock budget,
and a failed run returns no diagnosis. The loop here uses the same solvers
and the interconnect's own right-hand side.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import scipy.integrate as si

from .blocks.external import ExternalInputs
from .blocks.input_delay import HISTORY_KEY, InputHistory
from .closed_loop import CONTROLLER_REQUIRED_OUTPUTS, ClosedLoop, build_closed_loop, initial_state
from .errors import ParameterError, SimulationTypeError
from .integrators import FixedStepRK4
from .methods import method_of
from .parameters import shown
from .preflight import first_step_check
from .runs import SampledStates, SimulationResult, append_stop_sample, output_grid, sample_grid, segments
from .scenario import Scenario

# the stop conditions and diagnoses live in .stops (shared with the compiled engine); the names are
# re-exported here, where they were defined before
from .stops import (  # noqa: F401
    DIAGNOSES,
    SINGLE_STEPS,
    Diagnosis,
    Monitor,
    _bracket,
    _locate,
    event_diagnosis,
    fixed_step_exit,
    jump_check,
    locate_band_exit,
    post_mortem,
    step_budget_diagnosis,
    wall_clock_diagnosis,
    RunClock,
)

__all__ = ["Diagnosis", "SimulationResult", "simulate", "check_arguments", "resolve_engine", "DIAGNOSES", "ENGINES",
           "DEFAULT_ENGINE"]

ENGINES = ("interconnect", "compiled")
#: :func:`simulate`'s default: the compiled engine wherever it runs the scenario (it gives the interconnect's
#: answer to round-off, ``tests/test_engine.py`` and ``tests/test_simulation.py``), else the interconnect
#: (:func:`resolve_engine`).
DEFAULT_ENGINE = "auto"

_Monitor = Monitor  # the former private names
_post_mortem = post_mortem

_SOLVERS = {
    "RK45": si.RK45,
    "DOP853": si.DOP853,
    "RK23": si.RK23,
    "LSODA": si.LSODA,
    "Radau": si.Radau,
    "BDF": si.BDF,
    "RK4": FixedStepRK4,
}


class _Stop(Exception):
    def __init__(self, diagnosis: Diagnosis):
        super().__init__(str(diagnosis))
        self.diagnosis = diagnosis


def check_arguments(scenario: object, loop: object, progress: object, engine: object) -> None:
    """The arguments of :func:`simulate` are of the types it takes (a ``TypeError``/``ParameterError`` naming the one that is not)."""
    if not isinstance(scenario, Scenario):
        raise SimulationTypeError(
            f"simulate: scenario must be a kkv_analysis.scenario.Scenario (e.g. Scenario(t_final=5.0)); "
            f"got {shown(scenario)} of type {type(scenario).__name__}"
        )
    if loop is not None and not isinstance(loop, ClosedLoop):
        raise SimulationTypeError(
            f"simulate: loop must be a ClosedLoop from kkv_analysis.closed_loop.build_closed_loop, or None; "
            f"got {shown(loop)} of type {type(loop).__name__}"
        )
    if progress is not None and not callable(progress):
        raise SimulationTypeError(
            f"simulate: progress must be a callable progress(t, t_final), or None; got {shown(progress)} "
            f"of type {type(progress).__name__}"
        )
    if not isinstance(engine, str) or engine not in (DEFAULT_ENGINE, *ENGINES):
        raise ParameterError(f"simulate: engine must be one of {(DEFAULT_ENGINE, *ENGINES)}; got {shown(engine)}")


def resolve_engine(scenario: Scenario, loop: ClosedLoop | None = None, external: object = None) -> str:
    """The engine ``engine="auto"`` runs: ``"compiled"`` when it can run ``scenario`` (every block has a
    registered kernel -- no user block in ``loop`` --, no external input series, ``solver.method`` one of the
    compiled integrators), else ``"interconnect"``."""
    from .engine.driver import check_compiled

    if external is not None:
        return "interconnect"
    try:
        check_compiled(scenario, loop)
    except ParameterError:
        return "interconnect"
    return "compiled"


def simulate(
    scenario: Scenario,
    *,
    loop: ClosedLoop | None = None,
    progress: Callable[[float, float], None] | None = None,
    engine: str = DEFAULT_ENGINE,
    disturbance=None,
    reference=None,
) -> SimulationResult:
    """Simulate ``scenario`` on the closed loop, compiled where that gives the same answer.

    Parameters
    ----------
    scenario : Scenario
        What to run (blocks, initial condition, horizon, solver).
    loop : ClosedLoop, optional
        A loop built earlier with the same structure; built when omitted.
        A loop with the user's own blocks
        (``build_closed_loop(scenario, controller=..., observer=...)``)
        runs on the interconnect engine only.
    progress : callable, optional
        ``progress(t, t_final)``, called about 200 times over the horizon.
    engine : {"auto", "interconnect", "compiled"}
        ``"interconnect"`` (the reference model) steps the python-control
        interconnect; ``"compiled"`` runs the fused, numba-compiled engine
        of :mod:`kkv_analysis.engine` on the same block functions (the
        registered methods' kernels: no user blocks, no external inputs,
        the RK45 or RK4 integrator); ``"auto"`` (the default) runs the
        compiled engine wherever it can and the interconnect otherwise
        (:func:`resolve_engine`): the two give the same trajectories to
        round-off. ``SimulationResult.engine`` says which one ran.
    disturbance : (t, d), optional
        An external disturbance torque [N m], ``d`` of shape (N, 3)
        ordered [z, y, x], added to the plant's own ``d0(t)``; linearly
        interpolated, held outside the samples (see
        :mod:`kkv_analysis.blocks.external`).
    reference : (t, c) or (t, c, c_dot), optional
        The attitude command [rad], shape (N, 3), in place of the square
        wave: the prefilter's input when ``reference.prefilter`` is
        ``"second_order"``; else ``xi_d = c`` and ``xi_d' = c_dot``, or the
        slope of the linear interpolant when ``c_dot`` is not given.

    Returns
    -------
    SimulationResult
        Samples every ``solver.output_dt`` up to the end or the stop (a run
        stopped at a located event also keeps the state at the stop time as
        a last, off-grid sample), and ``diagnosis`` = None on
        success. A run never ends silently wrong: every early stop carries a
        :class:`Diagnosis`.
    """
    check_arguments(scenario, loop, progress, engine)
    external = ExternalInputs.of(disturbance=disturbance, reference=reference)
    if engine == DEFAULT_ENGINE:
        engine = resolve_engine(scenario, loop, external)
    res = _simulate(scenario, loop, progress, engine, external)
    res.engine = engine
    return res


def _simulate(scenario: Scenario, loop: ClosedLoop | None, progress, engine: str, external) -> SimulationResult:
    """:func:`simulate` on the named engine (``"interconnect"`` or ``"compiled"``)."""
    wall0 = time.perf_counter()
    if engine == "compiled":
        from .engine.driver import refuse_user_blocks

        refuse_user_blocks(loop)
        if external is not None:
            raise ParameterError(
                "simulate: external inputs (disturbance=, reference=) run on engine 'interconnect' only; the compiled "
                "kernels generate d0(t) and the square wave themselves: use engine='interconnect' (or the default, 'auto')"
            )
        from .engine import COMPILE_NOTICE, simulate_compiled
        from .engine.driver import loop_for, preflight_verdict
        from .engine.packing import pack_scenario

        def verdict(scenario, loop, x0):  # on the compiled right-hand side first: no block compiled for it
            kernels = method_of(scenario).kernel is not None
            return preflight_verdict(scenario, loop, x0, pack_scenario(scenario) if kernels else None)

        with COMPILE_NOTICE.collect():  # a first-use compilation is one notice on stderr, with its time
            degenerate = _degenerate_start(scenario, loop or loop_for(scenario), wall0, verdict=verdict)
            if degenerate is not None:
                return degenerate
            return simulate_compiled(scenario, loop=loop, progress=progress)
    loop = loop or build_closed_loop(scenario)
    degenerate = _degenerate_start(scenario, loop, wall0, external)
    if degenerate is not None:
        return degenerate
    sysm = loop.system
    history = input_history(scenario, loop)
    sysm._update_params({**loop.params_for(scenario, external), HISTORY_KEY: history})
    sv = scenario.solver
    mon = Monitor(loop, scenario, external)
    x0 = initial_state(loop, scenario) if external is None else initial_state(loop, scenario, external)
    t_final = scenario.t_final
    t_out = output_grid(scenario)
    samples_t: list[float] = []
    samples_x: list[np.ndarray] = []
    n_rhs = 0
    n_steps = 0
    wall0 = time.perf_counter()
    clock = RunClock(sv.wall_clock_s)  # the budget starts with the integration (RunClock)
    no_input = np.zeros(0)
    current_t = [0.0]

    if scenario.hardware.sampled:
        require_state_u(loop, "hardware.sample_period_s", scenario.hardware.sample_period_s,
                        "the hold keeps the states constant between the instants, so an output fed through from the "
                        "plant would not be held")
    sampled = SampledStates.of(scenario, loop.layout.blocks.bounds,
                               external.breakpoints(t_final) if external is not None else ())

    def loop_rhs(t, x):
        try:
            return sysm._rhs(t, x, no_input)
        except RuntimeError as exc:
            # python-control cannot settle the interconnect when a block output is
            # NaN (the law outside the band). Returning NaN makes the solver
            # reject the trial step; a real violation is then diagnosed.
            if "algebraic loop" in str(exc):
                return np.full(sysm.nstates, np.nan)
            raise

    def raw_rhs(t, x):
        """The loop's flow: with a sampled controller its states held between the instants (SampledStates)."""
        return loop_rhs(t, x) if sampled is None else sampled.hold(loop_rhs(t, x))

    def rhs(t, x):
        nonlocal n_rhs
        n_rhs += 1
        if (n_rhs & 63) == 0 and clock.exceeded():
            raise _Stop(wall_clock_diagnosis(current_t[0], sv))
        return raw_rhs(t, x)

    diagnosis: Diagnosis | None = None
    u_lo = loop.layout.slice("controller", "u").start if history is not None else 0
    x = x0.copy()
    prev_slope = mon.slope(x)
    first = mon.check(0.0, x, None)
    if first is not None:
        diagnosis = Diagnosis(first[0], 0.0, first[1])
    samples_t.append(0.0)
    samples_x.append(x0.copy())
    k_out = 1
    if sv.method == "RK4":
        solver_options = {"step": sv.fixed_step}
    else:
        solver_options = {"rtol": sv.rtol, "atol": sv.atol, "max_step": scenario.step_limit}
    next_report = 0.0
    try:
        for t_a, t_end, t_b in segments(scenario, external.breakpoints(t_final) if external is not None else ()):
            if diagnosis is not None:
                break
            if sampled is not None:  # at a sample instant the flight computer reads the loop and computes its step
                sampled.sample(t_a, x, loop_rhs)
            solver = _SOLVERS[sv.method](rhs, t_a, x, t_end, **solver_options)
            if history is not None:  # the segment's first entry: u and its one-sided derivative at t_a
                history.record(t_a, x, u_lo, _derivative(solver, raw_rhs))
            while solver.status == "running":
                msg = solver.step()
                n_steps += 1
                current_t[0] = solver.t
                if solver.status == "failed":
                    diagnosis = post_mortem(mon, solver.t, solver.y, msg, prev_slope)
                    break
                t_new, x_new = solver.t, solver.y
                if history is not None:
                    history.record(t_new, x_new, u_lo, _derivative(solver, raw_rhs))
                found = mon.check(t_new, x_new, prev_slope)
                dense = solver.dense_output()
                t_lo = solver.t_old if solver.t_old is not None else t_a
                t_stop, stop_sample = t_new, None
                if found is not None:
                    located = None
                    if sv.method == "RK4":
                        t_0, y_0, f_0 = solver.step_start
                        located = fixed_step_exit(mon, found, raw_rhs, t_0, y_0, f_0, t_new)
                    if located is not None:
                        diagnosis, dense, stop_sample = located
                    else:
                        diagnosis, stop_sample = event_diagnosis(mon, found, solver.t_old, t_new, dense, prev_slope)
                    t_stop = diagnosis.time
                k_out = sample_grid(t_out, k_out, t_lo, t_stop, t_new, x_new, dense, samples_t, samples_x)
                if diagnosis is not None:
                    append_stop_sample(stop_sample, samples_t, samples_x)
                    break
                prev_slope = mon.slope(x_new)
                if t_new >= t_final:
                    continue  # the run reached its horizon: complete, whatever it cost (the solver finishes)
                if n_steps >= sv.max_steps:
                    diagnosis = step_budget_diagnosis(t_new, sv)
                    break
                if clock.exceeded():
                    diagnosis = wall_clock_diagnosis(t_new, sv)
                    break
                if progress is not None and t_new >= next_report:
                    progress(t_new, t_final)
                    next_report = t_new + t_final / 200.0
            if diagnosis is not None:
                break
            x = solver.y.copy()
            if sampled is None:
                diagnosis = jump_check(mon, t_b, x, prev_slope, t_final)
            else:
                sampled.jump(t_b, x, t_final)
                diagnosis = jump_check(mon, t_b, x, prev_slope, t_final, sampled.cause(t_b))
    except _Stop as stop:
        diagnosis = stop.diagnosis
    if progress is not None:
        progress(samples_t[-1] if samples_t else 0.0, t_final)
    ts = np.asarray(samples_t)
    xs = np.asarray(samples_x).reshape(len(samples_t), sysm.nstates)
    ys = np.array([loop.outputs(tk, xk) for tk, xk in zip(ts, xs)]).reshape(len(ts), sysm.noutputs)
    return SimulationResult.of_run(scenario, loop, ts, xs, ys, diagnosis, n_rhs, n_steps, wall0)


def input_history(scenario: Scenario, loop: ClosedLoop) -> InputHistory | None:
    """The history a run with ``hardware.input_delay_s > 0`` reads ``u(t - tau)`` from (None without a delay).

    Raises
    ------
    ParameterError
        A delay on a loop with the user's own controller that has no states
        ``u[0..2]`` (the delay interpolates the history of the state ``u``
        and its derivative; a user controller whose output ``u`` is its state
        ``u`` is delayed like the method's).
    """
    if not scenario.hardware.delayed:
        return None
    require_state_u(loop, "hardware.input_delay_s", scenario.hardware.input_delay_s,
                    "the delay interpolates that state's history")
    return InputHistory(scenario.hardware.input_delay_s, loop.layout.block("controller").field("u").size)


def require_state_u(loop: ClosedLoop, key: str, value: float, why: str) -> None:
    """A ``ParameterError`` naming ``key`` when ``loop``'s controller has no states ``u[0..2]`` (a hardware option
    that acts on the command as a state: the input delay's history, the sampled controller's hold)."""
    block = loop.layout.block("controller")
    if "u" not in block.names or block.field("u").size != len(CONTROLLER_REQUIRED_OUTPUTS):
        raise ParameterError(
            f"{key} = {value:g} s needs a controller whose output u is its state u[0..2] ({why}); this loop's "
            f"controller has the states {block.labels()}: give it states u[0..2] or set {key} = 0"
        )


def _derivative(solver, raw_rhs) -> np.ndarray:
    """The derivative at the solver's current point: its own (RK45, RK4 keep ``f``) or one evaluation."""
    f = getattr(solver, "f", None)
    return f if f is not None else raw_rhs(solver.t, solver.y)


def _degenerate_start(
    scenario: Scenario, loop: ClosedLoop, wall0: float, external: ExternalInputs | None = None,
    verdict=first_step_check,
) -> SimulationResult | None:
    """The run ended at t = 0 with ``integrator_failure`` when ``verdict`` (default
    :func:`~.preflight.first_step_check`; the compiled engine's :func:`~.engine.driver.preflight_verdict`, which
    agrees with it) finds it degenerate."""
    loop.params_for(scenario, external)  # a loop of another structure is a ParameterError first
    x0 = initial_state(loop, scenario) if external is None else initial_state(loop, scenario, external)
    found = verdict(scenario, loop, x0)
    if found is None:
        return None
    xs = x0[None, :].copy()
    ys = np.asarray(loop.outputs(0.0, x0)).reshape(1, -1)
    return SimulationResult.of_run(scenario, loop, np.zeros(1), xs, ys, Diagnosis(found[0], 0.0, found[1]), 1, 0, wall0)
