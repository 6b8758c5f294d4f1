"""The nonlinear loop's delay margin: the smallest input delay at which the simulated loop fails, by bisection.

The linear delay margin (:mod:`.classical`) is a property of the loop
linearised at a trim, broken one channel at a time. The nonlinear delay
margin is measured on the loop itself: the scenario is run with a true
transport delay ``tau`` on the control input of every axis at once
(``hardware.input_delay_s``, :mod:`kkv_analysis.blocks.input_delay`), and
``tau`` is bisected between a delay at which the loop holds and one at which
it fails. The loop *fails* at ``tau`` when the run stops (the band left, a
kinematic singularity, a non-finite state: any :class:`~kkv_analysis.stops.Diagnosis`),
when an output leaves the band (a method whose law is defined outside it
runs on and is measured), or when it loses stability: the attitude error's
peak over the last ``window`` of the horizon is not below its peak over the
window before it (a growing or undamped mode; :func:`loop_holds`).

:func:`bisect_threshold` is the bisection itself, on any ``holds(value)``
predicate: it checks the bracket's ends, halves it until it is no wider than
the tolerance, and needs a number of evaluations known in advance
(:func:`evaluations_needed`), so a search cannot run on. It is the same
search for any other threshold a run decides: :func:`largest_sample_period`
bisects the sample period of a sampled controller
(``hardware.sample_period_s``, :mod:`kkv_analysis.blocks.hardware`) with the
same criterion, and :func:`sample_period_verdict` sets it beside the linear
estimate ``T_max ~ 2 tau_m`` (a zero-order hold delays the command by half a
period on average, so the loop keeps its phase until ``T / 2`` reaches the
linear delay margin ``tau_m``: an approximation, which leaves out the hold's
gain roll-off and the forward-Euler step's own phase lag).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import ParameterError
from ..parameters import shown
from ..runs import SimulationResult
from ..scenario import Scenario
from ..simulation import simulate

__all__ = ["Threshold", "bisect_threshold", "evaluations_needed", "loop_holds", "nonlinear_delay_margin",
           "largest_sample_period", "with_sample_period", "sample_period_estimate", "sample_period_verdict",
           "ERROR_FLOOR_RAD"]

#: an attitude error whose peak over the last window is below this [rad] has decayed (the ratio of two peaks at
#: round-off level says nothing about stability)
ERROR_FLOOR_RAD = 1e-9


@dataclass(frozen=True)
class Threshold:
    """A threshold found by :func:`bisect_threshold`: the loop holds at ``holds_at`` and fails at ``fails_at``.

    Attributes
    ----------
    name, unit : str
        What was searched (``"input delay"``) and its unit (``"s"``).
    holds_at, fails_at : float
        The bracket's ends after the search: the largest value at which the
        loop was seen to hold and the smallest at which it was seen to fail.
        ``fails_at`` is ``math.inf`` when the loop held at the search's upper
        end (no failure up to ``upper``).
    tolerance : float
        The bracket width the search stopped at (``fails_at - holds_at <= tolerance``).
    upper : float
        The upper end of the search.
    evaluations : int
        Runs made.
    failure : str
        Why the loop failed at ``fails_at`` (the diagnosis or the criterion), "" when it never failed.
    """

    name: str
    unit: str
    holds_at: float
    fails_at: float
    tolerance: float
    upper: float
    evaluations: int
    failure: str

    @property
    def found(self) -> bool:
        """Whether the loop failed within the search (``fails_at`` finite)."""
        return math.isfinite(self.fails_at)

    @property
    def value(self) -> float:
        """The threshold's estimate, the bracket's midpoint (within ``tolerance / 2`` of the true one); inf when not
        found."""
        return 0.5 * (self.holds_at + self.fails_at) if self.found else math.inf


def evaluations_needed(lower: float, upper: float, tolerance: float) -> int:
    """Runs :func:`bisect_threshold` makes at most: both ends, then ``ceil(log2((upper - lower) / tolerance))`` halvings."""
    return 2 + max(0, math.ceil(math.log2((upper - lower) / tolerance)))


def bisect_threshold(holds: Callable[[float], tuple[bool, str]], lower: float, upper: float, tolerance: float, *,
                     name: str = "threshold", unit: str = "", max_evaluations: int = 64) -> Threshold:
    """The value at which ``holds`` turns from True to False, bracketed to ``tolerance``.

    Parameters
    ----------
    holds : callable
        ``holds(value) -> (ok, reason)``: whether the loop holds at ``value`` and, when not, why.
    lower, upper : float
        The bracket: ``holds(lower)`` must be True; when ``holds(upper)`` is
        True as well, the result says so (``fails_at = inf``).
    tolerance : float
        The bracket width to stop at (> 0).
    name, unit : str
        For the result and the messages.
    max_evaluations : int
        The most runs allowed; the search needs :func:`evaluations_needed`, and
        asking for more than allowed is refused before any run.

    Raises
    ------
    ParameterError
        ``lower >= upper``, a tolerance not > 0, too few evaluations allowed, or a loop that fails at ``lower``
        (the bracket holds no threshold).
    """
    for label, v in (("lower", lower), ("upper", upper), ("tolerance", tolerance)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ParameterError(f"bisect_threshold: {label} must be a finite number [{unit}]; got {shown(v)}")
    if not lower < upper:
        raise ParameterError(f"bisect_threshold: lower must be < upper; got lower = {lower:g}, upper = {upper:g} {unit}")
    if not tolerance > 0.0:
        raise ParameterError(f"bisect_threshold: tolerance must be > 0 {unit}; got {tolerance:g}")
    need = evaluations_needed(lower, upper, tolerance)
    if need > max_evaluations:
        raise ParameterError(
            f"bisect_threshold: max_evaluations must be >= {need} (both ends and log2((upper - lower) / tolerance) "
            f"halvings of [{lower:g}, {upper:g}] {unit} to {tolerance:g} {unit}); got {max_evaluations}")
    ok, why = holds(lower)
    if not ok:
        raise ParameterError(
            f"bisect_threshold: the loop must hold at the lower end {name} = {lower:g} {unit}; it fails there: {why}")
    ok, why = holds(upper)
    n = 2
    if ok:
        return Threshold(name, unit, float(upper), math.inf, float(tolerance), float(upper), n, "")
    lo, hi, failure = float(lower), float(upper), why
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        ok, why = holds(mid)
        n += 1
        if ok:
            lo = mid
        else:
            hi, failure = mid, why
    return Threshold(name, unit, lo, hi, float(tolerance), float(upper), n, failure)


def _series(res: SimulationResult, name: str) -> np.ndarray:
    cols = [i for i, n in enumerate(res.output_names) if n.startswith(name + "[")]
    return res.outputs[:, cols]


def loop_holds(res: SimulationResult, window_s: float) -> tuple[bool, str]:
    """Whether a run kept the loop: no stop, every attitude inside its band, and the attitude error not growing.

    The error ``xi - xi_d`` must have a smaller peak over the last ``window_s``
    of the run than over the ``window_s`` before it, or have decayed below
    :data:`ERROR_FLOOR_RAD` (module docstring).
    """
    if res.diagnosis is not None:
        return False, f"{res.diagnosis.code} at t = {res.diagnosis.time:.6g} s"
    xi, up, low = _series(res, "xi"), _series(res, "y_up"), _series(res, "y_low")
    outside = (xi >= up) | (xi <= low)
    if np.any(outside):
        k, axis = np.argwhere(outside)[0]
        return False, f"xi[{axis}] outside its band at t = {res.t[k]:.6g} s"
    err = np.max(np.abs(xi - _series(res, "xi_d")), axis=1)
    t_end = res.t[-1]
    last = err[res.t > t_end - window_s]
    before = err[(res.t > t_end - 2 * window_s) & (res.t <= t_end - window_s)]
    if last.size == 0 or before.size == 0:
        raise ParameterError(f"loop_holds: window_s = {window_s:g} s leaves no samples in the last two windows of a "
                             f"{t_end:g} s run sampled every {res.scenario.solver.output_dt:g} s")
    peak_last, peak_before = float(np.max(last)), float(np.max(before))
    if peak_last < ERROR_FLOOR_RAD or peak_last < peak_before:
        return True, ""
    return False, (f"not stable: the attitude error's peak {peak_last:.3g} rad over the last {window_s:g} s is not "
                   f"below its {peak_before:.3g} rad over the {window_s:g} s before")


def with_delay(scenario: Scenario, delay_s: float) -> Scenario:
    """``scenario`` with the input delay ``delay_s`` [s] (an RK4 step longer than the delay is shortened to it)."""
    s = dataclasses.replace(scenario, hardware=dataclasses.replace(scenario.hardware, input_delay_s=float(delay_s)))
    if s.solver.method == "RK4" and delay_s > 0.0 and s.solver.fixed_step > delay_s:
        s = dataclasses.replace(s, solver=dataclasses.replace(s.solver, fixed_step=float(delay_s)))
    return s


def nonlinear_delay_margin(scenario: Scenario, *, upper_s: float, tolerance_s: float, window_s: float,
                           max_evaluations: int = 40, engine: str = "auto", loop=None) -> Threshold:
    """The smallest transport delay on the control input at which ``scenario``'s loop fails (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The run (its own ``hardware.input_delay_s`` is replaced by the delays tried).
    upper_s : float
        The largest delay tried [s].
    tolerance_s : float
        The bracket width to stop at [s]: the margin is ``Threshold.value`` to within ``tolerance_s / 2``.
    window_s : float
        The stability criterion's window [s] (:func:`loop_holds`).
    max_evaluations : int
        The most runs (refused before any run when the search needs more).
    engine : str
        ``simulate``'s engine.
    loop : ClosedLoop, optional
        A loop with the user's own blocks (the interconnect engine).
    """
    return _bisect_option("nonlinear_delay_margin", "input delay", with_delay, scenario, upper_s, tolerance_s,
                          window_s, max_evaluations, engine, loop)


def _bisect_option(caller: str, name: str, with_value, scenario: Scenario, upper_s: float, tolerance_s: float,
                   window_s: float, max_evaluations: int, engine: str, loop) -> Threshold:
    """:func:`bisect_threshold` on one hardware option of ``scenario`` (``with_value(scenario, value)`` sets it),
    each value judged by :func:`loop_holds` on its simulated run; ``caller`` names the public function in the
    error for a bad ``window_s``."""
    if not (isinstance(window_s, (int, float)) and 0.0 < window_s <= scenario.t_final / 2):
        raise ParameterError(f"{caller}: window_s must be in (0, t_final / 2 = {scenario.t_final / 2:g}] "
                             f"s; got {shown(window_s)}")

    def holds(value: float) -> tuple[bool, str]:
        return loop_holds(simulate(with_value(scenario, value), engine=engine, loop=loop), window_s)

    return bisect_threshold(holds, 0.0, upper_s, tolerance_s, name=name, unit="s", max_evaluations=max_evaluations)


def with_sample_period(scenario: Scenario, period_s: float) -> Scenario:
    """``scenario`` with the controller sampled at ``period_s`` [s] (0: continuous)."""
    return dataclasses.replace(scenario, hardware=dataclasses.replace(scenario.hardware,
                                                                       sample_period_s=float(period_s)))


def largest_sample_period(scenario: Scenario, *, upper_s: float, tolerance_s: float, window_s: float,
                          max_evaluations: int = 40, engine: str = "auto", loop=None) -> Threshold:
    """The shortest sample period of the observer and the law at which ``scenario``'s loop fails: the largest
    period it tolerates is ``Threshold.holds_at`` (module docstring; :func:`nonlinear_delay_margin`'s search and
    criterion, on ``hardware.sample_period_s`` instead of the delay).

    Parameters
    ----------
    scenario : Scenario
        The run (its own ``hardware.sample_period_s`` is replaced by the periods tried; the lower end, 0, is the
        continuous controller).
    upper_s, tolerance_s : float
        The longest period tried and the bracket width to stop at [s].
    window_s : float
        The stability criterion's window [s] (:func:`loop_holds`).
    max_evaluations, engine, loop
        As :func:`nonlinear_delay_margin`.
    """
    return _bisect_option("largest_sample_period", "sample period", with_sample_period, scenario, upper_s,
                          tolerance_s, window_s, max_evaluations, engine, loop)


def sample_period_estimate(linear_delay_s: float) -> float:
    """The linear estimate of the largest sample period [s]: ``2 tau_m``, the period whose zero-order hold's mean
    delay ``T / 2`` equals the linear delay margin ``tau_m`` (an approximation: module docstring)."""
    return 2.0 * float(linear_delay_s)


def perturbed_trim_scenario(scenario: Scenario, reference_deg, *, disturbance: str, offset_deg: float,
                            t_final: float) -> Scenario:
    """The loop at the trim of ``reference_deg`` (:func:`~.trim.trim_scenario`), started ``offset_deg`` off it on
    every axis, over ``t_final`` [s]: the small-signal run whose delay margin the linear one predicts."""
    from .trim import trim_scenario

    s = trim_scenario(scenario, reference_deg=reference_deg, disturbance=disturbance)
    xi = tuple(float(v) + float(offset_deg) for v in s.initial.xi_deg)
    return dataclasses.replace(s, t_final=float(t_final), initial=dataclasses.replace(s.initial, xi_deg=xi))


#: the linear delay margin *describes* the nonlinear loop when the two differ by at most this fraction of the linear
DESCRIBES_WITHIN = 0.2


def delay_margin_verdict(linear_s: float, nonlinear: Threshold) -> tuple[bool, str]:
    """Whether the linear delay margin ``linear_s`` [s] describes the nonlinear loop's, and a sentence saying so.

    It does when the nonlinear margin's bracket comes within :data:`DESCRIBES_WITHIN` of ``linear_s`` (relative):
    ``|tau_nl - tau_lin| <= DESCRIBES_WITHIN tau_lin`` for some ``tau_nl`` in ``[holds_at, fails_at]``.
    """
    return _verdict(linear_s, nonlinear, "linear delay margin", "margin", "delay", "an input delay")


def sample_period_verdict(linear_delay_s: float, nonlinear: Threshold) -> tuple[bool, str]:
    """Whether the linear estimate ``2 tau_m`` (:func:`sample_period_estimate`) of the largest sample period
    describes the nonlinear loop's, and a sentence saying so (:func:`delay_margin_verdict`'s rule, on the
    estimate)."""
    if not (math.isfinite(linear_delay_s) and linear_delay_s > 0.0):
        return False, (f"the linear delay margin is {linear_delay_s:g} s, so it predicts no largest sample period "
                       f"the nonlinear loop can be held to")
    return _verdict(sample_period_estimate(linear_delay_s), nonlinear,
                    "linear estimate, twice the linear delay margin,", "estimate",
                    "sample period", "a sample period")


def _verdict(linear_s: float, nonlinear: Threshold, name: str, short: str, what: str,
             with_one: str) -> tuple[bool, str]:
    """:func:`delay_margin_verdict`'s rule and sentence for the prediction ``linear_s`` (called ``name``, and
    ``linear {short}`` in the conclusion) of a threshold on ``what``."""
    if not (math.isfinite(linear_s) and linear_s > 0.0):
        return False, (f"the {name} is {linear_s:g} s, so it predicts nothing the nonlinear loop "
                       f"can be held to")
    ms = 1e3
    if not nonlinear.found:
        return False, (f"the nonlinear loop held with every {what} up to {nonlinear.upper * ms:.4g} ms, beyond the "
                       f"{name} of {linear_s * ms:.4g} ms: the linear {short} understates it")
    gap = max(nonlinear.holds_at - linear_s, linear_s - nonlinear.fails_at, 0.0)
    rel = gap / linear_s
    bracket = (f"holds with {with_one} of {nonlinear.holds_at * ms:.4g} ms and is lost at "
               f"{nonlinear.fails_at * ms:.4g} ms")
    if rel <= DESCRIBES_WITHIN:
        return True, (f"the nonlinear loop {bracket}, within {100 * DESCRIBES_WITHIN:.0f} % of the {name} "
                      f"of {linear_s * ms:.4g} ms: the linear {short} describes the loop")
    side = "overstates" if nonlinear.fails_at < linear_s else "understates"
    return False, (f"the nonlinear loop {bracket}, {100 * rel:.0f} % from the {name} of "
                   f"{linear_s * ms:.4g} ms: the linear {short} {side} what the loop tolerates")

