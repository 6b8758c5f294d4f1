"""Stop conditions and diagnoses, shared by both simulation engines.

A run that cannot go on meaningfully stops with a :class:`Diagnosis`
(codes :data:`DIAGNOSES`). The state-dependent stops are
:class:`StopCondition` objects (:data:`STOPS`: code, compiled code number,
test, continuous scalar, message), evaluated by :class:`Monitor` on the
interconnect path and by the compiled monitor of
:mod:`kkv_analysis.engine.fused` (which returns the same numbers, in the
same order; the compiled engine then words the stop with :class:`Monitor`
and fails loudly if the two disagree). The helpers that locate a stop
within a step (bisection on the step's dense output, the fixed-step band
exit) and name a solver failure (:func:`post_mortem`) are here too, so the
two engines' diagnoses cannot drift apart.

This module imports neither :mod:`kkv_analysis.simulation` nor the engine.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .blocks.actuator import actuator_slope
from .blocks.constraint import BAND_EDGE_MARGIN, band_position, normalised_position
from .blocks.kernel import kernel
from .blocks.reference import REFERENCE_OUTPUT_LAYOUT
from .closed_loop import ClosedLoop
from .integrators import rk4_single_step
from .methods import method_of
from .scenario import Scenario

__all__ = [
    "Diagnosis", "DIAGNOSES", "StopCondition", "STOPS", "STOP_BY_CODE", "STOP_BY_NUMBER", "Monitor",
    "step_budget_diagnosis", "wall_clock_diagnosis", "locate_band_exit", "jump_check", "event_diagnosis",
    "fixed_step_exit", "post_mortem", "SINGLE_STEPS", "RunClock", "band_margin_of", "band_left_at",
    "singular_margin_of", "singular_at", "slope_bad_at",
]

_UP, _LOW = REFERENCE_OUTPUT_LAYOUT.slice("y_up"), REFERENCE_OUTPUT_LAYOUT.slice("y_low")

DIAGNOSES = (
    "band_left",
    "kinematic_singularity",
    "actuator_not_invertible",
    "non_finite_state",
    "integrator_failure",
    "wall_clock_budget",
)


# --- the state-dependent checks, written once: numba kernels that the Monitor (Python) and the compiled
# monitor (kkv_analysis.engine.fused.monitor_code_into) both call


@kernel
def band_margin_of(x: np.ndarray, i_xi: int, n: int, ref: np.ndarray, i_up: int, i_low: int) -> float:
    """1 - max|s| over the ``n`` outputs ``x[i_xi:i_xi + n]`` in the band ``ref[i_up:]``, ``ref[i_low:]``.

    ``s`` is :func:`~kkv_analysis.blocks.constraint.band_position`; a NaN
    ``s`` makes the margin NaN (as ``np.max`` propagates it).
    """
    s_max = 0.0
    for i in range(n):
        a = abs(band_position(x[i_xi + i], ref[i_up + i], ref[i_low + i]))
        if np.isnan(a):
            s_max = a
            break
        if i == 0 or a > s_max:
            s_max = a
    return 1.0 - s_max


@kernel
def band_left_at(margin: float) -> bool:
    """The band stop: 1 - max|s| at or below :data:`BAND_EDGE_MARGIN`."""
    return margin <= BAND_EDGE_MARGIN


@kernel
def singular_margin_of(theta_max: float, theta: float) -> float:
    """theta_max - |theta|: > 0 away from the singularity of G (4)."""
    return theta_max - abs(theta)


@kernel
def singular_at(margin: float) -> bool:
    """The singularity stop: :func:`singular_margin_of` at or below 0."""
    return margin <= 0.0


@kernel
def slope_bad_at(slope: float, prev_slope: float, slope_min: float) -> bool:
    """The actuator stop on one axis: |dg/du| below ``slope_min``, or its sign changed from ``prev_slope``."""
    return abs(slope) < slope_min or np.sign(slope) != np.sign(prev_slope)


@dataclass(frozen=True)
class Diagnosis:
    """Why a run stopped early: a code of :data:`DIAGNOSES`, the time, details."""

    code: str
    time: float
    message: str

    def __str__(self) -> str:
        return f"{self.code} at t = {self.time:.6g} s: {self.message}"


@dataclass(frozen=True)
class StopCondition:
    """One stop condition, evaluated by both engines.

    ``code`` is the public diagnosis code, ``number`` the compiled monitor's
    code for it (:func:`kkv_analysis.engine.fused.monitor_code` returns it),
    ``violated`` tests a state, ``scalar`` is a continuous function > 0
    before the event and <= 0 at it (the bisection that locates a crossing
    uses it), ``message`` words the diagnosis, ``applies`` says whether the
    condition is checked for a run (the band stop only for the methods whose
    law is undefined outside the band), ``located`` whether a crossing is
    located within the step (a non-finite state is dated at the step's end).
    """

    code: str
    number: int
    doc: str
    violated: Callable[[Monitor, float, np.ndarray, np.ndarray | None], bool]
    scalar: Callable[[Monitor, float, np.ndarray, np.ndarray | None], float]
    message: Callable[[Monitor, float, np.ndarray, np.ndarray | None], str]
    applies: Callable[[Monitor], bool] = lambda mon: True
    located: bool = True


def _non_finite_message(mon: Monitor, t: float, x: np.ndarray, prev_slope) -> str:
    bad = [mon.loop.state_names[i] for i in np.flatnonzero(~np.isfinite(x))[:3]]
    return f"non-finite state {', '.join(bad)}"


def _band_message(mon: Monitor, t: float, x: np.ndarray, prev_slope) -> str:
    ref = mon.reference(t, x)
    xi = x[mon.i_xi]
    ax = int(np.argmax(np.abs(normalised_position(xi, ref[_UP], ref[_LOW]))))
    margin = mon.band_margin(t, x)
    where = "left the band" if margin <= 0.0 else "reached the edge of the band"
    return (
        f"output xi[{ax}] = {np.degrees(xi[ax]):.4g} deg {where} "
        f"[{np.degrees(ref[_LOW][ax]):.4g}, {np.degrees(ref[_UP][ax]):.4g}] deg "
        f"(1 - |s| = {margin:.2e} <= {BAND_EDGE_MARGIN:g}); Xi (20) is undefined beyond it"
    )


def _singular_message(mon: Monitor, t: float, x: np.ndarray, prev_slope) -> str:
    return (
        f"|theta| = {np.degrees(abs(x[mon.i_xi[0]])):.4g} deg is within "
        f"{mon.scenario.solver.singularity_margin_deg:g} deg of 90 deg: G (4) is singular (Lemma 2)"
    )


def _slope_flags(mon: Monitor, x: np.ndarray, prev_slope) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sl = mon.slope(x)
    low = np.abs(sl) < mon.slope_min
    flipped = np.zeros(sl.shape, bool) if prev_slope is None else (np.sign(sl) != np.sign(prev_slope))
    return sl, low, flipped


def _slope_violated(mon: Monitor, t: float, x: np.ndarray, prev_slope) -> bool:
    sl = mon.slope(x)
    # without a previous slope (the first sample) only the magnitude is tested: its own sign never changes
    prev = sl if prev_slope is None else prev_slope
    return any(slope_bad_at(float(sl[i]), float(prev[i]), mon.slope_min) for i in range(sl.shape[0]))


def _slope_message(mon: Monitor, t: float, x: np.ndarray, prev_slope) -> str:
    sl, low, flipped = _slope_flags(mon, x, prev_slope)
    ax = int(np.flatnonzero(low | flipped)[0])
    return (
        f"dg/du[{ax}] = {sl[ax]:.3g} at u[{ax}] = {x[mon.i_u[ax]]:.4g} "
        f"({'crossed zero' if flipped[ax] else f'below {mon.slope_min:g}'}): "
        f"the law (61) divides by dg/du; actuator map '{mon.scenario.actuator.kind}'"
    )


def _slope_scalar(mon: Monitor, t: float, x: np.ndarray, ref_sign) -> float:
    sl = mon.slope(x)
    signed = sl * (ref_sign if ref_sign is not None else np.sign(sl))
    return float(np.min(signed) - mon.slope_min)


NON_FINITE = StopCondition(
    "non_finite_state", 1, "a state became NaN or infinite",
    violated=lambda mon, t, x, ps: not np.all(np.isfinite(x)),
    scalar=lambda mon, t, x, rs: 1.0 if np.all(np.isfinite(x)) else -1.0,
    message=_non_finite_message, located=False,
)
BAND_LEFT = StopCondition(
    "band_left", 2, f"an output reached the band edge (1 - max|s| <= BAND_EDGE_MARGIN = {BAND_EDGE_MARGIN:g})",
    violated=lambda mon, t, x, ps: band_left_at(mon.band_margin(t, x)),
    scalar=lambda mon, t, x, rs: mon.band_margin(t, x) - BAND_EDGE_MARGIN,
    message=_band_message, applies=lambda mon: mon.stop_at_band,
)
SINGULAR = StopCondition(
    "kinematic_singularity", 3, "|theta| within solver.singularity_margin_deg of 90 deg",
    violated=lambda mon, t, x, ps: singular_at(mon.singular_margin(x)),
    scalar=lambda mon, t, x, rs: mon.singular_margin(x),
    message=_singular_message,
)
SLOPE = StopCondition(
    "actuator_not_invertible", 4, "|dg/du| below solver.actuator_slope_min on an axis, or of changed sign",
    violated=_slope_violated, scalar=_slope_scalar, message=_slope_message,
    applies=lambda mon: mon.checks_slope,
)
#: the stop conditions, in the order both engines test them
STOPS = (NON_FINITE, BAND_LEFT, SINGULAR, SLOPE)
STOP_BY_CODE = {c.code: c for c in STOPS}
STOP_BY_NUMBER = {c.number: c for c in STOPS}
assert [c.number for c in STOPS] == list(range(1, len(STOPS) + 1))


class Monitor:
    """Evaluates the stop conditions :data:`STOPS` on a closed-loop state (cheap, no outputs).

    Both engines use it: the interconnect path after every step, the
    compiled engine to word (and locate) a stop its compiled monitor
    flagged, with the same code (``StopCondition.number``).
    """

    def __init__(self, loop: ClosedLoop, scenario: Scenario, external=None):
        self.loop = loop
        self.scenario = scenario
        self.external = external  # the run's ExternalInputs (kkv_analysis.blocks.external), or None
        lay = loop.layout
        self.i_xi = np.arange(lay.slice("plant", "xi").start, lay.slice("plant", "xi").stop)
        # the registered laws divide by dg/du (61) and hold u as a state; a user's law need not do either
        self.checks_slope = loop.checks_actuator_slope
        if self.checks_slope:
            self.i_u = np.arange(lay.slice("controller", "u").start, lay.slice("controller", "u").stop)
        else:
            self.i_u = None
        self.theta_max = np.pi / 2 - np.radians(scenario.solver.singularity_margin_deg)
        self.slope_min = scenario.solver.actuator_slope_min
        # the proposed law is undefined outside the band (Xi of (20)); the DOBC law (and a user's)
        # does not use the band, so its runs continue and violations are measured
        self.stop_at_band = loop.stops_at_band and method_of(scenario).stops_at_band

    def reference(self, t: float, x: np.ndarray) -> np.ndarray:
        """[xi_d, xi_d_dot, y_up, y_low] at (t, x) of this run (on its external reference, if any)."""
        return self.loop.reference_signals(t, x, self.scenario, self.external)

    def band_margin(self, t: float, x: np.ndarray) -> float:
        """1 - max|s|: > 0 strictly inside the band, <= 0 outside (the run stops at ``BAND_EDGE_MARGIN``)."""
        ref = self.reference(t, x)
        return float(band_margin_of(x, int(self.i_xi[0]), self.i_xi.size, ref, _UP.start, _LOW.start))

    def singular_margin(self, x: np.ndarray) -> float:
        return float(singular_margin_of(self.theta_max, x[self.i_xi[0]]))

    def slope(self, x: np.ndarray) -> np.ndarray:
        """dg/du at the controller's state u; ones when the slope is not checked (a user's law)."""
        if self.i_u is None:
            return np.ones(3)
        return actuator_slope(x[self.i_u], self.scenario.actuator)

    def active(self) -> tuple[StopCondition, ...]:
        """The stop conditions that apply to this run, in the order they are tested."""
        return tuple(c for c in STOPS if c.applies(self))

    def check(self, t: float, x: np.ndarray, prev_slope: np.ndarray | None) -> tuple[str, str] | None:
        """First violated condition at (t, x) as (code, message), or None."""
        for c in STOPS:
            if c.applies(self) and c.violated(self, t, x, prev_slope):
                return c.code, c.message(self, t, x, prev_slope)
        return None

    def scalar(self, code: str, t: float, x: np.ndarray, ref_sign: np.ndarray | None) -> float:
        """A continuous function that is > 0 before the event ``code`` and <= 0 at it."""
        return STOP_BY_CODE[code].scalar(self, t, x, ref_sign)


def step_budget_diagnosis(t: float, sv) -> Diagnosis:
    """``integrator_failure``: the step budget ``solver.max_steps`` ran out at ``t`` (both engines)."""
    return Diagnosis("integrator_failure", float(t), f"step budget of {sv.max_steps} steps exhausted")


class RunClock:
    """The wall-clock budget of one run (``solver.wall_clock_s``), on both engines.

    The budget measures the integration, nothing else: the clock starts when the integration starts (after
    the loop is built, the scenario packed and the pre-flight check made), and the seconds spent compiling
    in between are left out (``compile_clock``, the running total of this thread's compilations: the
    compiled engine passes :meth:`kkv_analysis.engine.notice.CompileNotice.compile_clock`). On a clean
    clone the first compiled run compiles the engine for about a minute; counted, that minute would turn a
    run that reaches its horizon into a ``wall_clock_budget`` stop and change a study's verdicts. The
    engines also never ask the clock about a run that reached ``t_final``: such a run is complete.

    Parameters
    ----------
    wall_clock_s : float
        The budget [s].
    compile_clock : callable, optional
        ``compile_clock() -> float``: seconds spent compiling so far (default: none ever).
    """

    def __init__(self, wall_clock_s: float, compile_clock: Callable[[], float] | None = None) -> None:
        self.limit = float(wall_clock_s)
        self._compiled = compile_clock if compile_clock is not None else (lambda: 0.0)
        self._t0 = time.perf_counter()
        self._c0 = self._compiled()

    def elapsed(self) -> float:
        """Seconds of the run so far, compilations left out [s]."""
        return time.perf_counter() - self._t0 - (self._compiled() - self._c0)

    def exceeded(self) -> bool:
        """Whether the run has spent its budget."""
        return self.elapsed() > self.limit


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
    mon: Monitor, method: str, fun: Callable[[float, np.ndarray], np.ndarray], t0: float, y0: np.ndarray,
    f0: np.ndarray, h: float,
) -> tuple[Diagnosis, Callable[[float], np.ndarray], tuple[float, np.ndarray]] | None:
    """Locate a smooth exit from the band inside a step whose stages became non-finite.

    The law (20)-(62) is undefined outside the band (Xi of (20)), so a fixed
    step (``method`` ``"RK4"``) whose stages cross the band edge has NaN in
    its result and, without this, is reported as ``non_finite_state``. (An
    adaptive RK45 step is rejected and shrunk instead; its exit is the
    ``BAND_EDGE_MARGIN`` event of :class:`Monitor` on an accepted step.)
    The exit is located by bisection on the length ``tau`` of one step of
    the same scheme from the last good state ``(t0, y0)`` (``f0 = fun(t0,
    y0)``): the first ``tau`` in ``(0, h]`` whose result is non-finite or
    within ``BAND_EDGE_MARGIN`` of the edge (the stop condition of
    :class:`Monitor`), i.e. where the scheme can no longer advance inside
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
    ref = mon.reference(a, x_a)
    xi = x_a[mon.i_xi]
    ax = int(np.argmax(np.abs(normalised_position(xi, ref[_UP], ref[_LOW]))))
    message = (
        f"output xi[{ax}] = {np.degrees(xi[ax]):.4g} deg is leaving the band "
        f"[{np.degrees(ref[_LOW][ax]):.4g}, {np.degrees(ref[_UP][ax]):.4g}] deg (1 - |s| = {edge:.2e} at the last state "
        f"a {method} step reaches; its stages beyond need Xi (20) outside the band, where it is undefined)"
    )
    return Diagnosis("band_left", b, message), dense, (a, x_a)


def jump_check(mon: Monitor, t_b: float, x: np.ndarray, prev_slope: np.ndarray, t_final: float,
               cause: str = "the band jumped with the reference") -> Diagnosis | None:
    """At a breakpoint a raw reference jumps (or a sampled controller's states do, ``cause``): check the stop
    conditions as they are just after the jump."""
    found = mon.check(t_b, x, prev_slope)
    if found is not None and t_b < t_final:
        return Diagnosis(found[0], t_b, f"{found[1]} ({cause})")
    return None


def event_diagnosis(
    mon: Monitor,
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
    if STOP_BY_CODE[code].located and t_old is not None:
        ref_sign = np.sign(prev_slope)
        t_stop = _locate(lambda s: mon.scalar(code, s, dense(s), ref_sign), t_old, t_new)
        x_at = dense(t_stop)
        detail = mon.check(t_stop, x_at, prev_slope) or found
        return Diagnosis(code, t_stop, detail[1]), (t_stop, x_at)
    return Diagnosis(code, t_new, found[1]), None


def fixed_step_exit(
    mon: Monitor, found: tuple[str, str], fun: Callable[[float, np.ndarray], np.ndarray], t_old: float,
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


def post_mortem(mon: Monitor, t: float, x: np.ndarray, msg: str | None, prev_slope: np.ndarray) -> Diagnosis:
    """Name the cause of a solver failure from the state where it gave up.

    The solver fails (step size underflow) when the right-hand side blows up;
    the usual causes are checked with looser thresholds than the in-run ones,
    because the solver stops short of the exact singular point.
    """
    found = mon.check(t, x, prev_slope)
    if found is not None:
        return Diagnosis(found[0], t, found[1] + f" (integrator: {msg})")
    sl = mon.slope(x)
    if mon.checks_slope and np.min(np.abs(sl)) < 1e-2:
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
