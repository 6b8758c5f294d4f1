"""Run a scenario on the closed loop; end with success or a named diagnosis.

The driver steps a ``scipy.integrate`` solver (``RK45`` by default) on the
right-hand side of the python-control interconnect, one accepted step at a
time, so that after every step it can check what makes a run meaningless and
stop with a diagnosis and the time it happened:

=========================  =====================================================
code                       meaning
=========================  =====================================================
``band_left``              an output reached the band edge (within
                           ``BAND_EDGE_MARGIN`` = 1e-6 of the half-band, see
                           ``blocks.constraint``): beyond it Xi of (20) is
                           undefined and the constraint is violated (method
                           'proposed' only: the DOBC law is defined outside
                           the band, so its runs go on and the report
                           measures the violations)
``kinematic_singularity``  ``|theta|`` within ``solver.singularity_margin_deg``
                           of 90 deg: G of (4) is singular (Lemma 2)
``actuator_not_invertible``  ``|dg/du|`` below ``solver.actuator_slope_min`` on
                           an axis (or changed sign): (61) divides by it
``non_finite_state``       a state became NaN or infinite
``integrator_failure``     the solver gave up (step size underflow) or the step
                           budget ``solver.max_steps`` ran out
``wall_clock_budget``      the run exceeded ``solver.wall_clock_s``
=========================  =====================================================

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
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.integrate as si

from .blocks.actuator import actuator_slope
from .blocks.constraint import BAND_EDGE_MARGIN, normalised_position
from .blocks.reference import REFERENCE_OUTPUT_LAYOUT
from .errors import ParameterError, SimulationTypeError
from .parameters import shown
from .preflight import first_step_check
from .integrators import FixedStepRK4, rk4_single_step
from .closed_loop import ClosedLoop, build_closed_loop, initial_state
from .scenario import Scenario

__all__ = ["Diagnosis", "SimulationResult", "simulate", "check_arguments", "DIAGNOSES", "ENGINES"]

ENGINES = ("interconnect", "compiled")

DIAGNOSES = (
    "band_left",
    "kinematic_singularity",
    "actuator_not_invertible",
    "non_finite_state",
    "integrator_failure",
    "wall_clock_budget",
)

_UP, _LOW = REFERENCE_OUTPUT_LAYOUT.slice("y_up"), REFERENCE_OUTPUT_LAYOUT.slice("y_low")

_SOLVERS = {
    "RK45": si.RK45,
    "DOP853": si.DOP853,
    "RK23": si.RK23,
    "LSODA": si.LSODA,
    "Radau": si.Radau,
    "BDF": si.BDF,
    "RK4": FixedStepRK4,
}


@dataclass(frozen=True)
class Diagnosis:
    """Why a run stopped early: a code of :data:`DIAGNOSES`, the time, details."""

    code: str
    time: float
    message: str

    def __str__(self) -> str:
        return f"{self.code} at t = {self.time:.6g} s: {self.message}"


@dataclass
class SimulationResult:
    """Sampled trajectory of one run with named access to every signal.

    ``result.signal("xi")`` returns an (N, 3) array, ``result.signal("xi[0]")``
    an (N,) array; ``result.state("controller_u[0]")`` reads a state.
    """

    scenario: Scenario
    t: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    state_names: list[str]
    output_names: list[str]
    diagnosis: Diagnosis | None
    n_rhs: int
    n_steps: int
    wall_s: float
    t_end: float = field(default=0.0)

    @property
    def success(self) -> bool:
        return self.diagnosis is None

    def signal(self, name: str) -> np.ndarray:
        """A closed-loop output by name (``"xi[1]"``) or vector base name (``"xi"``)."""
        if name in self.output_names:
            return self.outputs[:, self.output_names.index(name)]
        idx = [i for i, n in enumerate(self.output_names) if n.startswith(name + "[")]
        if not idx:
            raise KeyError(f"no signal named {name!r}; signals: {sorted({n.split('[')[0] for n in self.output_names})}")
        return self.outputs[:, idx]

    def state(self, name: str) -> np.ndarray:
        """A closed-loop state by name (``"plant_eta"``) or base name (``"plant_xi"``)."""
        if name in self.state_names:
            return self.states[:, self.state_names.index(name)]
        idx = [i for i, n in enumerate(self.state_names) if n.startswith(name + "[")]
        if not idx:
            raise KeyError(f"no state named {name!r}")
        return self.states[:, idx]

    @classmethod
    def of_run(cls, scenario: Scenario, loop: ClosedLoop, t: np.ndarray, states: np.ndarray, outputs: np.ndarray,
               diagnosis: Diagnosis | None, n_rhs: int, n_steps: int, wall0: float) -> SimulationResult:
        """The result of a finished run (either engine): names from ``loop``, wall time since ``wall0``."""
        return cls(
            scenario=scenario, t=t, states=states, outputs=outputs, state_names=loop.state_names,
            output_names=loop.output_names, diagnosis=diagnosis, n_rhs=int(n_rhs), n_steps=int(n_steps),
            wall_s=time.perf_counter() - wall0,
            t_end=float(diagnosis.time) if diagnosis is not None else scenario.t_final,
        )

    @property
    def outcome(self) -> str:
        """One line: 'completed 30 s' or the diagnosis."""
        if self.success:
            return f"completed {self.scenario.t_final:g} s"
        return str(self.diagnosis)


class _Stop(Exception):
    def __init__(self, diagnosis: Diagnosis):
        super().__init__(str(diagnosis))
        self.diagnosis = diagnosis


class _Monitor:
    """Evaluates the stop conditions on a closed-loop state (cheap, no outputs)."""

    def __init__(self, loop: ClosedLoop, scenario: Scenario):
        self.loop = loop
        self.scenario = scenario
        lay = loop.layout
        self.i_xi = np.arange(lay.slice("plant", "xi").start, lay.slice("plant", "xi").stop)
        self.i_u = np.arange(lay.slice("controller", "u").start, lay.slice("controller", "u").stop)
        self.theta_max = np.pi / 2 - np.radians(scenario.solver.singularity_margin_deg)
        self.slope_min = scenario.solver.actuator_slope_min
        # the proposed law is undefined outside the band (Xi of (20)); the DOBC law
        # does not use the band, so its runs continue and violations are measured
        self.stop_at_band = scenario.method == "proposed"

    def band_margin(self, t: float, x: np.ndarray) -> float:
        """1 - max|s|: > 0 strictly inside the band, <= 0 outside (the run stops at ``BAND_EDGE_MARGIN``)."""
        ref = self.loop.reference_signals(t, x, self.scenario)
        s = normalised_position(x[self.i_xi], ref[_UP], ref[_LOW])
        return float(1.0 - np.max(np.abs(s)))

    def singular_margin(self, x: np.ndarray) -> float:
        return float(self.theta_max - abs(x[self.i_xi[0]]))

    def slope(self, x: np.ndarray) -> np.ndarray:
        return actuator_slope(x[self.i_u], self.scenario.actuator)

    def check(self, t: float, x: np.ndarray, prev_slope: np.ndarray | None) -> tuple[str, str] | None:
        """First violated condition at (t, x) as (code, message), or None."""
        if not np.all(np.isfinite(x)):
            bad = [self.loop.state_names[i] for i in np.flatnonzero(~np.isfinite(x))[:3]]
            return "non_finite_state", f"non-finite state {', '.join(bad)}"
        if self.stop_at_band and self.band_margin(t, x) <= BAND_EDGE_MARGIN:
            ref = self.loop.reference_signals(t, x, self.scenario)
            xi = x[self.i_xi]
            ax = int(np.argmax(np.abs(normalised_position(xi, ref[_UP], ref[_LOW]))))
            where = "left the band" if self.band_margin(t, x) <= 0.0 else "reached the edge of the band"
            return "band_left", (
                f"output xi[{ax}] = {np.degrees(xi[ax]):.4g} deg {where} "
                f"[{np.degrees(ref[_LOW][ax]):.4g}, {np.degrees(ref[_UP][ax]):.4g}] deg "
                f"(1 - |s| = {self.band_margin(t, x):.2e} <= {BAND_EDGE_MARGIN:g}); Xi (20) is undefined beyond it"
            )
        if self.singular_margin(x) <= 0.0:
            return "kinematic_singularity", (
                f"|theta| = {np.degrees(abs(x[self.i_xi[0]])):.4g} deg is within "
                f"{self.scenario.solver.singularity_margin_deg:g} deg of 90 deg: G (4) is singular (Lemma 2)"
            )
        sl = self.slope(x)
        low = np.abs(sl) < self.slope_min
        flipped = np.zeros(3, bool) if prev_slope is None else (np.sign(sl) != np.sign(prev_slope))
        if np.any(low | flipped):
            ax = int(np.flatnonzero(low | flipped)[0])
            return "actuator_not_invertible", (
                f"dg/du[{ax}] = {sl[ax]:.3g} at u[{ax}] = {x[self.i_u[ax]]:.4g} "
                f"({'crossed zero' if flipped[ax] else f'below {self.slope_min:g}'}): "
                f"the law (61) divides by dg/du; actuator map '{self.scenario.actuator.kind}'"
            )
        return None

    def scalar(self, code: str, t: float, x: np.ndarray, ref_sign: np.ndarray | None) -> float:
        """A continuous function that is > 0 before the event ``code`` and <= 0 at it."""
        if code == "band_left":
            return self.band_margin(t, x) - BAND_EDGE_MARGIN
        if code == "kinematic_singularity":
            return self.singular_margin(x)
        if code == "actuator_not_invertible":
            sl = self.slope(x)
            signed = sl * (ref_sign if ref_sign is not None else np.sign(sl))
            return float(np.min(signed) - self.slope_min)
        return 1.0 if np.all(np.isfinite(x)) else -1.0


def step_budget_diagnosis(t: float, sv) -> Diagnosis:
    """``integrator_failure``: the step budget ``solver.max_steps`` ran out at ``t`` (both engines)."""
    return Diagnosis("integrator_failure", float(t), f"step budget of {sv.max_steps} steps exhausted")


def wall_clock_diagnosis(t: float, sv) -> Diagnosis:
    """``wall_clock_budget``: the run exceeded ``solver.wall_clock_s`` at ``t`` (both engines)."""
    return Diagnosis("wall_clock_budget", float(t), f"run exceeded the wall-clock budget of {sv.wall_clock_s:g} s")


def _bracket(fun: Callable[[float], float], t0: float, t1: float, iters: int = 60) -> tuple[float, float]:
    """Bisection: (a, b) with fun(a) > 0 >= fun(b), b - a <= 1e-12 max(1, |b|) (fun(t0) > 0 >= fun(t1))."""
    a, b = t0, t1
    for _ in range(iters):
        m = 0.5 * (a + b)
        if fun(m) > 0:
            a = m
        else:
            b = m
        if b - a <= 1e-12 * max(1.0, abs(b)):
            break
    return a, b


def _locate(fun: Callable[[float], float], t0: float, t1: float, iters: int = 60) -> float:
    """Bisection for the first time in (t0, t1] where fun <= 0 (fun(t0) > 0)."""
    return _bracket(fun, t0, t1, iters)[1]


SINGLE_STEPS = {"RK4": rk4_single_step}


def locate_band_exit(
    mon: _Monitor, method: str, fun: Callable[[float, np.ndarray], np.ndarray], t0: float, y0: np.ndarray,
    f0: np.ndarray, h: float,
) -> tuple[Diagnosis, Callable[[float], np.ndarray], tuple[float, np.ndarray]] | None:
    """Locate a smooth exit from the band inside a step whose stages became non-finite.

    The law (20)-(62) is undefined outside the band (Xi of (20)), so a fixed
    step (``method`` ``"RK4"``) whose stages cross the band edge has NaN in
    its result and, without this, is reported as ``non_finite_state``. (An
    adaptive RK45 step is rejected and shrunk instead; its exit is the
    ``BAND_EDGE_MARGIN`` event of :class:`_Monitor` on an accepted step.)
    The exit is located by bisection on the length ``tau`` of one step of
    the same scheme from the last good state ``(t0, y0)`` (``f0 = fun(t0,
    y0)``): the first ``tau`` in ``(0, h]`` whose result is non-finite or
    within ``BAND_EDGE_MARGIN`` of the edge (the stop condition of
    :class:`_Monitor`), i.e. where the scheme can no longer advance inside
    the band. It is diagnosed as a band exit when the step's result there
    is finite and within the margin (the result itself crosses), or when
    both

    * the cause is the band: the first non-finite evaluation of that step is
      at a stage state whose attitude is finite and at or beyond the stop
      margin ``BAND_EDGE_MARGIN`` of the edge; and
    * the output is heading out, not grazing: the distance to that margin
      (``1 - max|s| - BAND_EDGE_MARGIN``), falling at its mean rate from
      ``t0`` to the last reachable state, reaches 0 within one more step of
      the same length.

    Otherwise the non-finite state has another cause and None is returned.

    Returns
    -------
    (Diagnosis, dense, (t, x)) or None
        ``band_left`` at the located time; ``dense(t)`` is the state one
        step of length ``t - t0`` gives (finite inside the band), for the
        output samples up to the stop; ``(t, x)`` the last reachable state.
    """
    if not mon.stop_at_band or not (h > 0):
        return None
    single = SINGLE_STEPS[method]

    def dense(t: float) -> np.ndarray:
        return single(fun, t0, y0, f0, t - t0)

    def margin(t: float) -> float:
        with np.errstate(invalid="ignore", over="ignore"):
            y = dense(t)
        return mon.band_margin(t, y) - BAND_EDGE_MARGIN if np.all(np.isfinite(y)) else -1.0

    def stage_left_band(t: float) -> bool:
        first: list[bool] = []

        def watched(ts, xs):
            dx = fun(ts, xs)
            if not first and not np.all(np.isfinite(dx)):
                xi_ok = np.all(np.isfinite(xs[mon.i_xi]))
                first.append(bool(xi_ok and mon.band_margin(ts, xs) <= BAND_EDGE_MARGIN))
            return dx

        with np.errstate(invalid="ignore", over="ignore"):
            single(watched, t0, y0, f0, t - t0)
        return bool(first and first[0])

    m0 = mon.band_margin(t0, y0) - BAND_EDGE_MARGIN
    if not m0 > 0 or margin(t0 + h) > 0:
        return None
    a, b = _bracket(margin, t0, t0 + h)
    x_a = dense(a)
    edge = mon.band_margin(a, x_a)
    gap = edge - BAND_EDGE_MARGIN
    heading_out = a > t0 and gap <= (m0 - gap) / (a - t0) * (b - t0)
    with np.errstate(invalid="ignore", over="ignore"):
        x_b = dense(b)
    result_crosses = bool(np.all(np.isfinite(x_b)) and mon.band_margin(b, x_b) <= BAND_EDGE_MARGIN)
    if not (result_crosses or (heading_out and stage_left_band(b))):
        return None
    ref = mon.loop.reference_signals(a, x_a, mon.scenario)
    xi = x_a[mon.i_xi]
    ax = int(np.argmax(np.abs(normalised_position(xi, ref[_UP], ref[_LOW]))))
    message = (
        f"output xi[{ax}] = {np.degrees(xi[ax]):.4g} deg is leaving the band "
        f"[{np.degrees(ref[_LOW][ax]):.4g}, {np.degrees(ref[_UP][ax]):.4g}] deg (1 - |s| = {edge:.2e} at the last state "
        f"a {method} step reaches; its stages beyond need Xi (20) outside the band, where it is undefined)"
    )
    return Diagnosis("band_left", b, message), dense, (a, x_a)


def output_grid(scenario: Scenario) -> np.ndarray:
    """Sample times 0, dt, 2 dt, ... up to t_final (the last one clipped to t_final)."""
    sv = scenario.solver
    t_out = np.arange(0.0, scenario.t_final + 0.5 * sv.output_dt, sv.output_dt)
    t_out[-1] = min(t_out[-1], scenario.t_final)
    return t_out


def segments(scenario: Scenario) -> list[tuple[float, float, float]]:
    """Integration segments ``(t_a, t_end, t_b)`` between the reference breakpoints.

    Each segment but the last ends one ulp before its breakpoint ``t_b``
    (``t_end``): the raw reference takes its new value at exactly ``t_b``,
    which belongs to the next segment.
    """
    t_final = scenario.t_final
    bounds = [0.0, *scenario.reference.breakpoints(t_final), t_final]
    out = []
    for seg in range(len(bounds) - 1):
        t_a, t_b = bounds[seg], bounds[seg + 1]
        if t_b <= t_a:
            continue
        t_end = t_b if seg == len(bounds) - 2 else float(np.nextafter(t_b, t_a))
        out.append((t_a, t_end, t_b))
    return out


def jump_check(mon: _Monitor, t_b: float, x: np.ndarray, prev_slope: np.ndarray, t_final: float) -> Diagnosis | None:
    """At a breakpoint a raw reference jumps: check the band as it is just after the jump."""
    found = mon.check(t_b, x, prev_slope)
    if found is not None and t_b < t_final:
        return Diagnosis(found[0], t_b, found[1] + " (the band jumped with the reference)")
    return None


def event_diagnosis(
    mon: _Monitor,
    found: tuple[str, str],
    t_old: float | None,
    t_new: float,
    dense: Callable[[float], np.ndarray],
    prev_slope: np.ndarray,
) -> tuple[Diagnosis, tuple[float, np.ndarray] | None]:
    """The diagnosis for a stop condition ``found`` after the step (t_old, t_new].

    Crossings (band edge, singularity margin, actuator slope) are located by
    bisection on the step's dense output and the state there is returned as
    the stop sample; a non-finite state is dated at the step's end.
    """
    code = found[0]
    if code in ("band_left", "kinematic_singularity", "actuator_not_invertible") and t_old is not None:
        ref_sign = np.sign(prev_slope)
        t_stop = _locate(lambda s: mon.scalar(code, s, dense(s), ref_sign), t_old, t_new)
        x_at = dense(t_stop)
        detail = mon.check(t_stop, x_at, prev_slope) or found
        return Diagnosis(code, t_stop, detail[1]), (t_stop, x_at)
    return Diagnosis(code, t_new, found[1]), None


def fixed_step_exit(
    mon: _Monitor, found: tuple[str, str], fun: Callable[[float, np.ndarray], np.ndarray], t_old: float,
    y_old: np.ndarray, f_old: np.ndarray, t_new: float,
) -> tuple[Diagnosis, Callable[[float], np.ndarray], tuple[float, np.ndarray]] | None:
    """A fixed RK4 step from ``t_old`` to ``t_new`` ended non-finite: a band exit (located), or None.

    With a fixed step every stage is used, so a step whose stages cross the
    band edge ends in NaN; :func:`locate_band_exit` tells a band exit from
    any other non-finite state and locates it.
    """
    if found[0] != "non_finite_state":
        return None
    return locate_band_exit(mon, "RK4", fun, t_old, y_old, f_old, t_new - t_old)


def sample_grid(
    t_out: np.ndarray,
    k_out: int,
    t_lo: float,
    t_stop: float,
    t_new: float,
    x_new: np.ndarray,
    dense: Callable[[float], np.ndarray],
    samples_t: list[float],
    samples_x: list[np.ndarray],
) -> int:
    """Append the output-grid samples of a step up to ``t_stop``; returns the next grid index."""
    while k_out < len(t_out) and t_out[k_out] <= t_stop:
        tk = t_out[k_out]
        if tk >= t_lo:
            samples_t.append(tk)
            samples_x.append(dense(tk) if tk < t_new else x_new.copy())
        k_out += 1
    return k_out


def append_stop_sample(
    stop_sample: tuple[float, np.ndarray] | None, samples_t: list[float], samples_x: list[np.ndarray]
) -> None:
    """Keep the state where a run stopped as a last (off-grid) sample."""
    if stop_sample is not None and stop_sample[0] > samples_t[-1]:
        samples_t.append(stop_sample[0])
        samples_x.append(stop_sample[1])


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
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ParameterError(f"simulate: engine must be one of {ENGINES}; got {shown(engine)}")


def simulate(
    scenario: Scenario,
    *,
    loop: ClosedLoop | None = None,
    progress: Callable[[float, float], None] | None = None,
    engine: str = "interconnect",
) -> SimulationResult:
    """Simulate ``scenario`` on the interconnected closed loop.

    Parameters
    ----------
    scenario : Scenario
        What to run (blocks, initial condition, horizon, solver).
    loop : ClosedLoop, optional
        A loop built earlier with the same structure; built when omitted.
    progress : callable, optional
        ``progress(t, t_final)``, called about 200 times over the horizon.
    engine : {"interconnect", "compiled"}
        ``"interconnect"`` (the reference model) steps the python-control
        interconnect; ``"compiled"`` runs the fused, numba-compiled engine
        of :mod:`kkv_analysis.engine` on the same block functions.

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
    wall0 = time.perf_counter()
    if engine == "compiled":
        from .engine import simulate_compiled
        from .engine.driver import loop_for

        degenerate = _degenerate_start(scenario, loop or loop_for(scenario), wall0)
        if degenerate is not None:
            return degenerate
        return simulate_compiled(scenario, loop=loop, progress=progress)
    loop = loop or build_closed_loop(scenario)
    degenerate = _degenerate_start(scenario, loop, wall0)
    if degenerate is not None:
        return degenerate
    sysm = loop.system
    sysm._update_params(loop.params_for(scenario))
    sv = scenario.solver
    mon = _Monitor(loop, scenario)
    x0 = initial_state(loop, scenario)
    t_final = scenario.t_final
    t_out = output_grid(scenario)
    samples_t: list[float] = []
    samples_x: list[np.ndarray] = []
    n_rhs = 0
    n_steps = 0
    wall0 = time.perf_counter()
    deadline = wall0 + sv.wall_clock_s
    no_input = np.zeros(0)
    current_t = [0.0]

    def raw_rhs(t, x):
        try:
            return sysm._rhs(t, x, no_input)
        except RuntimeError as exc:
            # python-control cannot settle the interconnect when a block output is
            # NaN (the law outside the band). Returning NaN makes the solver
            # reject the trial step; a real violation is then diagnosed.
            if "algebraic loop" in str(exc):
                return np.full(sysm.nstates, np.nan)
            raise

    def rhs(t, x):
        nonlocal n_rhs
        n_rhs += 1
        if (n_rhs & 63) == 0 and time.perf_counter() > deadline:
            raise _Stop(wall_clock_diagnosis(current_t[0], sv))
        return raw_rhs(t, x)

    diagnosis: Diagnosis | None = None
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
        solver_options = {"rtol": sv.rtol, "atol": sv.atol, "max_step": sv.max_step}
    next_report = 0.0
    try:
        for t_a, t_end, t_b in segments(scenario):
            if diagnosis is not None:
                break
            solver = _SOLVERS[sv.method](rhs, t_a, x, t_end, **solver_options)
            while solver.status == "running":
                msg = solver.step()
                n_steps += 1
                current_t[0] = solver.t
                if solver.status == "failed":
                    diagnosis = _post_mortem(mon, solver.t, solver.y, msg, prev_slope)
                    break
                t_new, x_new = solver.t, solver.y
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
                if n_steps >= sv.max_steps:
                    diagnosis = step_budget_diagnosis(t_new, sv)
                    break
                if time.perf_counter() > deadline:
                    diagnosis = wall_clock_diagnosis(t_new, sv)
                    break
                if progress is not None and t_new >= next_report:
                    progress(t_new, t_final)
                    next_report = t_new + t_final / 200.0
            if diagnosis is not None:
                break
            x = solver.y.copy()
            diagnosis = jump_check(mon, t_b, x, prev_slope, t_final)
    except _Stop as stop:
        diagnosis = stop.diagnosis
    if progress is not None:
        progress(samples_t[-1] if samples_t else 0.0, t_final)
    ts = np.asarray(samples_t)
    xs = np.asarray(samples_x).reshape(len(samples_t), sysm.nstates)
    ys = np.array([loop.outputs(tk, xk) for tk, xk in zip(ts, xs)]).reshape(len(ts), sysm.noutputs)
    return SimulationResult.of_run(scenario, loop, ts, xs, ys, diagnosis, n_rhs, n_steps, wall0)


def _degenerate_start(scenario: Scenario, loop: ClosedLoop, wall0: float) -> SimulationResult | None:
    """The run ended at t = 0 with ``integrator_failure`` when :func:`~.preflight.first_step_check` finds it degenerate."""
    loop.params_for(scenario)  # a loop of another structure is a ParameterError first
    x0 = initial_state(loop, scenario)
    found = first_step_check(scenario, loop, x0)
    if found is None:
        return None
    xs = x0[None, :].copy()
    ys = np.asarray(loop.outputs(0.0, x0)).reshape(1, -1)
    return SimulationResult.of_run(scenario, loop, np.zeros(1), xs, ys, Diagnosis(found[0], 0.0, found[1]), 1, 0, wall0)


def _post_mortem(mon: _Monitor, t: float, x: np.ndarray, msg: str | None, prev_slope: np.ndarray) -> Diagnosis:
    """Name the cause of a solver failure from the state where it gave up.

    The solver fails (step size underflow) when the right-hand side blows up;
    the usual causes are checked with looser thresholds than the in-run ones,
    because the solver stops short of the exact singular point.
    """
    found = mon.check(t, x, prev_slope)
    if found is not None:
        return Diagnosis(found[0], t, found[1] + f" (integrator: {msg})")
    sl = mon.slope(x)
    if np.min(np.abs(sl)) < 1e-2:
        ax = int(np.argmin(np.abs(sl)))
        return Diagnosis(
            "actuator_not_invertible", t,
            f"integrator gave up ({msg}) with dg/du[{ax}] = {sl[ax]:.3g} near zero at u[{ax}] = {x[mon.i_u[ax]]:.4g}: "
            f"(61) divides by dg/du; actuator map '{mon.scenario.actuator.kind}'",
        )
    if mon.stop_at_band and mon.band_margin(t, x) < 1e-3:
        return Diagnosis("band_left", t, f"integrator gave up ({msg}) at the band edge (1 - |s| = {mon.band_margin(t, x):.2e})")
    if mon.singular_margin(x) < np.radians(1.0):
        return Diagnosis("kinematic_singularity", t, f"integrator gave up ({msg}) near |theta| = 90 deg")
    return Diagnosis("integrator_failure", t, f"integrator gave up: {msg}")
