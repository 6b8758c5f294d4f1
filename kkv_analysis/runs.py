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

from .blocks.hardware import SampleClock
from .closed_loop import LOOP_OUTPUT_LAYOUT, ClosedLoop
from .scenario import Scenario
from .stops import Diagnosis

__all__ = ["SimulationResult", "output_grid", "segments", "sample_grid", "append_stop_sample", "signal_unit",
           "DEFAULT_PLOT_SIGNALS"]

#: Units of the loop's outputs where their layout leaves the unit empty: the command u is counted in the unit of
#: the actuator map g(u), an angular acceleration (the torque is J g(u); the paper gives u no unit), and so is
#: Θ̂ᵀΦ (Φ dimensionless); the mapped error e1 of (21), ‖ΔĜ‖_F and r of (36) are dimensionless ("1").
_UNIT_OVERRIDES = {"u": "rad/s^2", "theta_norm": "rad/s^2"}

#: What :meth:`SimulationResult.plot` draws by default: the attitude, its reference and the band, in degrees.
DEFAULT_PLOT_SIGNALS = (("xi_deg", "xi_d_deg", "y_up_deg", "y_low_deg"),)


def signal_unit(name: str) -> str:
    """The unit of a signal of a run, by the name :meth:`SimulationResult.signal` and the signal CSVs use.

    ``"t"`` is in s; a loop output (``"xi"``, ``"omega[1]"``, ``"u"``, ...) has the unit of its block's
    layout (:mod:`kkv_analysis.blocks.layout`; ``"1"`` for a dimensionless one); ``"<angle>_deg"`` is an angle
    output in degrees and ``"<vector>_norm"`` the Euclidean norm of a vector output, in its unit.

    Raises
    ------
    KeyError
        No signal of that name (the message lists the known base names).
    """
    base = name.split("[", 1)[0]
    if base == "t":
        return "s"
    fields = {f.name: f for f in LOOP_OUTPUT_LAYOUT.fields}
    if base in fields:
        return _UNIT_OVERRIDES.get(base) or fields[base].unit or "1"
    if base.endswith("_deg") and base[:-4] in fields and fields[base[:-4]].unit == "rad":
        return "deg"
    if base.endswith("_norm") and base[:-5] in fields and fields[base[:-5]].shape != ():
        return signal_unit(base[:-5])
    raise KeyError(f"no signal named {name!r}; signals: t, {', '.join(sorted(fields))}, an angle as <name>_deg "
                   "(xi_deg, xi_d_deg, y_up_deg, y_low_deg) and a vector's norm as <name>_norm (u_norm)")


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
    #: the engine that ran it, ``"compiled"`` or ``"interconnect"`` (set by :func:`kkv_analysis.simulation.simulate`)
    engine: str = field(default="")

    @property
    def success(self) -> bool:
        return self.diagnosis is None

    def signal(self, name: str) -> np.ndarray:
        """A closed-loop output by name (``"xi[1]"``) or vector base name (``"xi"``), by the names of the
        signal CSVs the studies write.

        Besides the loop's outputs: ``"t"`` (the sample times [s]), an angle in degrees as ``"<name>_deg"``
        (``"xi_deg"``, ``"xi_d_deg[0]"``, ``"y_up_deg"``, ``"y_low_deg"``) and the Euclidean norm of a vector
        output as ``"<name>_norm"`` (``"u_norm"``); :func:`signal_unit` gives each one's unit.
        """
        if name in self.output_names:
            return self.outputs[:, self.output_names.index(name)]
        idx = [i for i, n in enumerate(self.output_names) if n.startswith(name + "[")]
        if idx:
            return self.outputs[:, idx]
        base, _, index = name.partition("[")
        if base == "t" and not index:
            return self.t
        if base.endswith("_deg") and _is_angle(base[:-4]) and self._has(base[:-4]):
            return np.degrees(self.signal(base[:-4] + ("[" + index if index else "")))
        if base.endswith("_norm") and not index and self._has(base[:-5]) and self.signal(base[:-5]).ndim == 2:
            return np.linalg.norm(self.signal(base[:-5]), axis=1)
        raise KeyError(f"no signal named {name!r}; signals: {sorted({n.split('[')[0] for n in self.output_names})}, "
                       "t, an angle in degrees as <name>_deg (xi_deg, ...) and a vector's norm as <name>_norm (u_norm)")

    def _has(self, base: str) -> bool:
        return base in self.output_names or any(n.startswith(base + "[") for n in self.output_names)

    def plot(self, signals=DEFAULT_PLOT_SIGNALS, *, figsize: tuple[float, float] | None = None):
        """Draw the named signals against time, one panel per entry of ``signals``.

        Parameters
        ----------
        signals : sequence
            Each entry a signal name as :meth:`signal` takes it (``"xi_deg"``, ``"omega[0]"``, ``"u_norm"``:
            every component of a vector in one panel) or a tuple of names drawn in one panel. Default: the
            attitude with its reference and band edges, in degrees.
        figsize : (width, height) in inches, optional
            Default: 7 wide and 2 per panel.

        Returns
        -------
        matplotlib.figure.Figure
            A pyplot figure (a notebook shows it; a script saves it with ``fig.savefig``), one axis per panel
            labelled with the signals' units (:func:`signal_unit`).

        Raises
        ------
        KeyError
            A name that is no signal of this run.
        """
        import matplotlib.pyplot as plt

        if isinstance(signals, str):
            signals = (signals,)
        panels = [(entry,) if isinstance(entry, str) else tuple(entry) for entry in signals]
        if not panels or any(not p for p in panels):
            raise ValueError(f"plot: signals must name at least one signal per panel; got {signals!r}")
        data = [[(name, np.asarray(self.signal(name))) for name in panel] for panel in panels]
        fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                                 figsize=figsize or (7.0, 2.0 * len(panels) + 0.6))
        for ax, panel in zip(axes[:, 0], data):
            for k, (name, y) in enumerate(panel):
                cols = y.reshape(len(self.t), -1)
                for j in range(cols.shape[1]):
                    label = name if cols.shape[1] == 1 else f"{name}[{j}]"
                    ax.plot(self.t, cols[:, j], color=f"C{j}", ls=("-", "--", ":", "-.")[k % 4], lw=1.0, label=label)
            units = sorted({signal_unit(name) for name, _ in panel})
            ax.set_ylabel(f"[{', '.join(units)}]")
            ax.grid(alpha=0.3)
            ax.legend(loc="upper right", fontsize=7, ncol=3)
        axes[0, 0].set_title(f"{self.scenario.name}: {self.outcome}", fontsize=9, loc="left")
        axes[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        return fig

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

    def to_timeresponse(self, signals=None) -> ct.TimeResponseData:
        """The run as python-control's ``TimeResponseData``, every signal and state named.

        Outputs and states keep this result's names (the interconnect's ``output_labels`` and
        ``state_labels``), so ``.to_pandas()`` gives one column per signal and ``.plot()`` one panel per
        output; ``success`` and ``message`` carry the diagnosis (``message`` is ``None`` on success). The
        closed loop has no inputs.

        Parameters
        ----------
        signals : sequence of str, optional
            The outputs to keep, by name or base name as :meth:`signal` takes them (``["xi", "xi_d"]``: six
            outputs, so ``.plot()`` draws six panels); default every output.
        """
        outputs, names = self.outputs, list(self.output_names)
        if signals is not None:
            if isinstance(signals, str):
                signals = [signals]
            cols = []
            for name in signals:
                hit = [i for i, n in enumerate(self.output_names) if n == name or n.startswith(name + "[")]
                if not hit:
                    raise KeyError(f"to_timeresponse: no output named {name!r}; outputs: "
                                   f"{sorted({n.split('[')[0] for n in self.output_names})}")
                cols.extend(i for i in hit if i not in cols)
            outputs, names = self.outputs[:, cols], [self.output_names[i] for i in cols]
        return ct.TimeResponseData(
            self.t.copy(), outputs.T.copy(), states=self.states.T.copy(), inputs=np.zeros((0, self.t.size)),
            output_labels=names, state_labels=list(self.state_names), input_labels=[],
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


def _is_angle(base: str) -> bool:
    """Whether loop output ``base`` is an angle in radians (it then has a ``<base>_deg`` form)."""
    return any(f.name == base and f.unit == "rad" for f in LOOP_OUTPUT_LAYOUT.fields)


def output_grid(scenario: Scenario) -> np.ndarray:
    """Sample times 0, dt, 2 dt, ... up to t_final (the last one clipped to t_final)."""
    sv = scenario.solver
    t_out = np.arange(0.0, scenario.t_final + 0.5 * sv.output_dt, sv.output_dt)
    t_out[-1] = min(t_out[-1], scenario.t_final)
    return t_out


def sample_clock(scenario: Scenario) -> SampleClock | None:
    """The sample instants of ``scenario``'s controller (None: a continuous controller, ``sample_period_s = 0``)."""
    hw = scenario.hardware
    return SampleClock(hw.sample_period_s) if hw.sampled else None


class SampledStates:
    """The sampled controller's states in a run: held between the instants, advanced by forward Euler at them.

    Both engines use it the same way (:mod:`kkv_analysis.blocks.hardware`):
    at the start of every segment that is a sample instant :meth:`sample`
    stores ``T f_c(t_k, x)`` from the loop's unheld right-hand side; at the
    end of every segment whose boundary is one, :meth:`jump` adds it to the
    states (before the stop conditions are checked there). The held states
    are the observer's and the controller's, contiguous in the loop's state
    (``BLOCK_ORDER``): ``x[lo:hi]``.
    """

    def __init__(self, clock: SampleClock, lo: int, hi: int, jumps=()):
        self.clock, self.lo, self.hi = clock, int(lo), int(hi)
        self.jumps = frozenset(float(b) for b in jumps)
        self.increment: np.ndarray | None = None

    @classmethod
    def of(cls, scenario: Scenario, bounds, extra=()) -> SampledStates | None:
        """For ``scenario``'s run (None with a continuous controller); ``bounds(block)`` gives a block's state
        bounds in the loop, ``extra`` the run's other breakpoints (as :func:`segments`)."""
        clock = sample_clock(scenario)
        if clock is None:
            return None
        jumps = [*scenario.reference.breakpoints(scenario.t_final), *extra]
        return cls(clock, bounds("observer")[0], bounds("controller")[1], jumps)

    def cause(self, t_b: float) -> str:
        """What changed at the boundary ``t_b``, for a stop found just after it (:func:`~kkv_analysis.stops.jump_check`)."""
        if t_b in self.jumps:
            return "the band jumped with the reference"
        return f"the sampled controller's states jumped at its sample instant t = {t_b:.9g} s"

    def sample(self, t: float, x: np.ndarray, loop_rhs: Callable[[float, np.ndarray], np.ndarray]) -> None:
        """At a segment start ``t``: when it is a sample instant, the Euler increment of the held states."""
        if self.clock.is_instant(t):
            self.increment = self.clock.period * np.array(loop_rhs(t, x)[self.lo:self.hi], dtype=float)

    def jump(self, t_b: float, x: np.ndarray, t_final: float) -> None:
        """At a segment's end ``t_b`` (< ``t_final``): when it is a sample instant, the held states jump (in place)."""
        if t_b < t_final and self.increment is not None and self.clock.is_instant(t_b):
            x[self.lo:self.hi] += self.increment

    def hold(self, dx: np.ndarray) -> np.ndarray:
        """``dx`` with the held states' derivatives zero (a copy): their flow between the instants."""
        dx = np.array(dx, dtype=float)
        dx[self.lo:self.hi] = 0.0
        return dx


def segments(scenario: Scenario, extra=()) -> list[tuple[float, float, float]]:
    """Integration segments ``(t_a, t_end, t_b)`` between the reference breakpoints (and ``extra`` ones in (0, t_final)).

    Each segment but the last ends one ulp before its breakpoint ``t_b``
    (``t_end``): the raw reference takes its new value at exactly ``t_b``,
    which belongs to the next segment. ``extra``: e.g. the jumps of a run's
    external input series. With a sampled controller
    (``hardware.sample_period_s > 0``) every sample instant is a boundary as
    well, where the observer's and the law's states jump (:func:`sample_clock`).
    """
    t_final = scenario.t_final
    jumps = {*scenario.reference.breakpoints(t_final), *(float(b) for b in extra if 0.0 < b < t_final)}
    clock = sample_clock(scenario)
    if clock is not None:  # the sampled controller's instants are boundaries too (blocks.hardware)
        jumps.update(clock.instants(t_final, jumps))
    inner = sorted(jumps)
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
