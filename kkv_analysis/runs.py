"""What both simulation engines share to run a scenario: the result type, the output grid and the segments.

Both the interconnect path (:func:`kkv_analysis.simulation.simulate`) and
the compiled engine (:mod:`kkv_analysis.engine`) import this module and
:mod:`kkv_analysis.stops`; neither imports the other's driver.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import control as ct
import numpy as np

from .closed_loop import ClosedLoop
from .scenario import Scenario
from .stops import Diagnosis

__all__ = ["SimulationResult", "output_grid", "segments", "sample_grid", "append_stop_sample"]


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

    def to_timeresponse(self) -> ct.TimeResponseData:
        """The run as python-control's ``TimeResponseData``, every signal and state named.

        Outputs and states keep this result's names (the interconnect's ``output_labels`` and
        ``state_labels``), so ``.to_pandas()`` gives one column per signal and ``.plot()`` one panel per
        output; ``success`` and ``message`` carry the diagnosis (``message`` is ``None`` on success). The
        closed loop has no inputs.
        """
        return ct.TimeResponseData(
            self.t.copy(), self.outputs.T.copy(), states=self.states.T.copy(), inputs=np.zeros((0, self.t.size)),
            output_labels=list(self.output_names), state_labels=list(self.state_names), input_labels=[],
            title=f"kkv-analysis: {self.scenario.name} ({self.outcome})", sysname=self.scenario.name,
            success=self.success, message=None if self.success else str(self.diagnosis), plot_inputs=False,
            issiso=False,
        )

    @property
    def outcome(self) -> str:
        """One line: 'completed 30 s' or the diagnosis."""
        if self.success:
            return f"completed {self.scenario.t_final:g} s"
        return str(self.diagnosis)


def output_grid(scenario: Scenario) -> np.ndarray:
    """Sample times 0, dt, 2 dt, ... up to t_final (the last one clipped to t_final)."""
    sv = scenario.solver
    t_out = np.arange(0.0, scenario.t_final + 0.5 * sv.output_dt, sv.output_dt)
    t_out[-1] = min(t_out[-1], scenario.t_final)
    return t_out


def segments(scenario: Scenario, extra=()) -> list[tuple[float, float, float]]:
    """Integration segments ``(t_a, t_end, t_b)`` between the reference breakpoints (and ``extra`` ones in (0, t_final)).

    Each segment but the last ends one ulp before its breakpoint ``t_b``
    (``t_end``): the raw reference takes its new value at exactly ``t_b``,
    which belongs to the next segment. ``extra``: e.g. the jumps of a run's
    external input series.
    """
    t_final = scenario.t_final
    inner = sorted({*scenario.reference.breakpoints(t_final), *(float(b) for b in extra if 0.0 < b < t_final)})
    bounds = [0.0, *inner, t_final]
    out = []
    for seg in range(len(bounds) - 1):
        t_a, t_b = bounds[seg], bounds[seg + 1]
        if t_b <= t_a:
            continue
        t_end = t_b if seg == len(bounds) - 2 else float(np.nextafter(t_b, t_a))
        out.append((t_a, t_end, t_b))
    return out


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
