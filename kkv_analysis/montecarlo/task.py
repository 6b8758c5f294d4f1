"""One Monte Carlo sample, and a chunk of them: the work a dask task does.

:func:`run_chunk` is a top-level function of plain, picklable arguments (a
:class:`SampleTask` of a few kilobytes and a list of sample indices), so a
task ships light and runs on any worker that can import this package. Every
sample ends with a record, whatever happens:

==========================  ============================================
``outcome``                 meaning
==========================  ============================================
``completed``               the run reached the horizon
a code of ``DIAGNOSES``     the run stopped with that diagnosis (e.g.
                            ``band_left``) at ``diagnosis_time_s``
``invalid_scenario``        the sampled values make an invalid scenario
                            (the message names parameter, value, domain)
``error``                   a Python exception (type, message, traceback)
==========================  ============================================

When the task has a :class:`~.margins.MarginPlan` and selects the sample
(``index % every == 0``), the record's ``margins`` entry holds the stability
margins of the sample's scenario at the plan's trim attitude
(:func:`~.margins.sample_margins`), computed whenever the scenario is valid,
whatever the simulation's outcome; a Python exception in that analysis is
recorded as margin status ``"error"`` and leaves the simulation's part of the
record as it was. Every other record has ``margins = None``.

Metrics (:func:`kkv_analysis.metrics.tracking_metrics`) are computed over
the simulated interval, so a run stopped early has metrics up to its stop.
A run stops when the output reaches the band edge (Xi of (20) is undefined
beyond it), so the time spent outside the band cannot be measured; the
record gives whether the band was left (``band_violation``) and when
(``band_exit_time_s``).
"""

from __future__ import annotations

import threading
import traceback
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..closed_loop import build_closed_loop, structure_of
from ..errors import ConfigError, ParameterError
from ..metrics import TRACKING_SIGNALS, tracking_metrics
from ..scenario import Scenario
from ..simulation import DIAGNOSES, simulate
from .margins import MarginPlan, sample_margins
from .sampling import (
    ParameterDistribution,
    flatten_values,
    sample_values,
    sample_values_many,
    scenario_for_sample,
)

__all__ = ["METRIC_COLUMNS", "OUTCOMES", "RECORD_KEYS", "SIMULATED_OUTCOMES", "SampleTask", "run_chunk", "run_sample", "run_values"]

#: Outcomes of a sample that was simulated (it has metrics).
SIMULATED_OUTCOMES = ("completed",) + tuple(DIAGNOSES)
#: Every outcome a record can have.
OUTCOMES = SIMULATED_OUTCOMES + ("invalid_scenario", "error")

#: Metric fields of a record, in table order (None when not simulated).
METRIC_COLUMNS = (
    "t_end_s",
    "diagnosis_time_s",
    "max_error_deg",
    "max_error_deg[0]",
    "max_error_deg[1]",
    "max_error_deg[2]",
    "max_error_after_transient_deg",
    "iae_deg_s",
    "band_distance_deg",
    "band_violation",
    "band_exit_time_s",
    "u_norm_peak",
    "u_norm_integral",
    "n_rhs",
    "n_steps",
)

#: Keys of every sample record (:func:`run_sample`); a stored record without one is damaged.
RECORD_KEYS = ("index", "outcome", "message", "wall_s", "params", "margins", *METRIC_COLUMNS)


@dataclass(frozen=True)
class SampleTask:
    """What every sample of a study shares: sent with each chunk.

    Attributes
    ----------
    base : Scenario
        The validated base scenario (already shortened for ``--quick``).
    distributions : tuple of ParameterDistribution
    seed : int
    engine : str
        ``simulate(..., engine=engine)``: ``"compiled"`` or ``"interconnect"``.
    transient_s : float
        Start of "after the transient" in the metrics [s].
    margins : MarginPlan or None
        Per-sample stability margins (which samples, at which trim); ``None``:
        no margins.
    """

    base: Scenario
    distributions: tuple[ParameterDistribution, ...]
    seed: int
    engine: str
    transient_s: float
    margins: MarginPlan | None = None

    def identity(self) -> dict[str, Any]:
        """The content that fixes every sample's record (hashed to identify a store)."""
        return {
            "base": self.base.to_dict(),
            "distributions": [d.describe() for d in self.distributions],
            "seed": self.seed,
            "engine": self.engine,
            "transient_s": self.transient_s,
            "margins": None if self.margins is None else self.margins.identity(),
        }


_local = threading.local()
# build_closed_loop changes the process-wide warning filters (warnings.catch_warnings),
# which is not thread-safe: builds by the threads of one worker are serialised.
_build_lock = threading.Lock()


def _loop_for(scenario: Scenario):
    """A closed loop of the scenario's structure, built once per worker thread.

    The interconnect engine updates the loop's parameters in place, so a loop
    is never shared between threads.
    """
    cache = getattr(_local, "loops", None)
    if cache is None:
        cache = _local.loops = {}
    key = structure_of(scenario)
    if key not in cache:
        with _build_lock:
            cache[key] = build_closed_loop(scenario)
    return cache[key]


def _empty_record(index: int) -> dict[str, Any]:
    rec: dict[str, Any] = {"index": int(index), "outcome": "error", "message": "", "wall_s": 0.0}
    rec.update({k: None for k in METRIC_COLUMNS})
    rec["params"] = {}
    rec["margins"] = None
    return rec


def _metrics(res, transient_s: float) -> dict[str, Any]:
    m = tracking_metrics(res, transient_s=transient_s)
    d = res.diagnosis
    band_exit = float(d.time) if d is not None and d.code == "band_left" else None
    err = [float(x) for x in m["max_error_deg"]]
    return {
        "t_end_s": float(m["t_end"]),
        "diagnosis_time_s": None if d is None else float(d.time),
        "max_error_deg": float(np.max(err)),
        "max_error_deg[0]": err[0],
        "max_error_deg[1]": err[1],
        "max_error_deg[2]": err[2],
        "max_error_after_transient_deg": float(np.max(m["max_error_after_transient_deg"])),
        "iae_deg_s": float(np.sum(m["iae_deg_s"])),
        "band_distance_deg": float(np.min(m["band_distance_deg"])),
        "band_violation": bool(m["band_left"]),
        "band_exit_time_s": band_exit,
        "u_norm_peak": float(m["u_norm_peak"]),
        "u_norm_integral": float(m["u_norm_integral"]),
        "n_rhs": int(res.n_rhs),
        "n_steps": int(res.n_steps),
    }


def run_sample(task: SampleTask, index: int) -> dict[str, Any]:
    """Sample, build, simulate and score sample ``index`` (and its margins); never raises for a bad sample.

    Returns
    -------
    dict
        ``index``, ``outcome`` (see the module notes), ``message`` (the
        diagnosis or the error), the fields of :data:`METRIC_COLUMNS`,
        ``params`` (``{element name: sampled value}``), ``margins`` (the
        entry of :func:`~.margins.sample_margins`, or ``None``) and ``wall_s``.
    """
    return run_values(task, lambda: sample_values(task.distributions, task.seed, index), index)


def run_values(task: SampleTask, values: Any, index: int, *, label: str | None = None,
               margins: bool | None = None) -> dict[str, Any]:
    """The record of the scenario ``[base]`` + ``values``, exactly as :func:`run_sample` makes one.

    Parameters
    ----------
    task : SampleTask
    values : mapping or callable
        ``{path: value}`` of the uncertain parameters (as
        :func:`~.sampling.sample_values` returns), or a callable returning it
        (called inside the error guard).
    index : int
        The record's ``index``.
    label : str, optional
        Name of the scenario and start of its messages (default ``"sample <index>"``).
    margins : bool, optional
        Compute the margin entry (needs ``task.margins``); default: when the
        task's plan selects ``index``.
    """
    return _run_many(task, [(values, index, label, margins)])[0]


class _Pending:
    """One sample on its way through :func:`_run_many`: its record, its scenario and the time spent on it."""

    __slots__ = ("rec", "scenario", "index", "label", "margins", "wall")

    def __init__(self, index: int, label: str | None, margins: bool | None):
        self.rec = _empty_record(index)
        self.scenario: Scenario | None = None
        self.index, self.label, self.margins = index, label, margins
        self.wall = 0.0


def _record_error(rec: dict[str, Any], exc: BaseException) -> None:
    tb = "".join(traceback.format_exception(exc)[-6:])
    rec.update(outcome="error", message=f"{type(exc).__name__}: {exc}\n{tb}".strip())


def _run_many(task: SampleTask, items: list[tuple[Any, int, str | None, bool | None]]) -> list[dict[str, Any]]:
    """The records of several samples ``(values, index, label, margins)`` (as :func:`run_values` takes them).

    Each sample is sampled and built, then every valid scenario is simulated
    (on the compiled engine in one :func:`~kkv_analysis.engine.simulate_batch`
    call that keeps only the outputs the metrics read), then each is scored
    and, when selected, analysed for margins. A sample's record and its
    error handling are those of one sample run alone: a failing sample is
    recorded (``invalid_scenario`` or ``error``), never fatal.
    """
    import time

    base_mapping = task.base.to_dict()
    pending = []
    for values, index, label, margins in items:
        t0 = time.perf_counter()
        p = _Pending(index, label, margins)
        try:
            vals = values() if callable(values) else values
            p.rec["params"] = flatten_values(vals)
            try:
                p.scenario = scenario_for_sample(base_mapping, vals, index, label=label, base=task.base)
            except (ParameterError, ConfigError) as exc:
                p.rec.update(outcome="invalid_scenario", message=str(exc))
        except Exception as exc:  # noqa: BLE001 -- a failing sample is recorded, never fatal
            _record_error(p.rec, exc)
        p.wall = time.perf_counter() - t0
        pending.append(p)
    runs = [p for p in pending if p.scenario is not None]
    for p, res in zip(runs, _simulate_all(task, [p.scenario for p in runs])):
        t0 = time.perf_counter()
        if isinstance(res, ParameterError):  # e.g. no consistent u(0) for this sample
            p.rec.update(outcome="invalid_scenario", message=f"{p.label or f'sample {p.index}'}: {res}")
        elif isinstance(res, Exception):
            _record_error(p.rec, res)
        else:
            try:
                p.rec.update(_metrics(res, task.transient_s))
                p.rec["outcome"] = "completed" if res.diagnosis is None else res.diagnosis.code
                p.rec["message"] = "" if res.diagnosis is None else str(res.diagnosis)
            except Exception as exc:  # noqa: BLE001 -- a failing sample is recorded, never fatal
                _record_error(p.rec, exc)
            p.wall += res.wall_s
        p.wall += time.perf_counter() - t0
    for p in pending:
        t0 = time.perf_counter()
        wanted = task.margins is not None and (task.margins.selects(p.index) if p.margins is None else p.margins)
        if p.scenario is not None and wanted:
            p.rec["margins"] = sample_margins(p.scenario, task.margins, loop_for=_loop_for)
        p.rec["wall_s"] = p.wall + time.perf_counter() - t0
    return [p.rec for p in pending]


def _simulate_all(task: SampleTask, scenarios: list[Scenario]) -> list[Any]:
    """Each scenario's run (a result keeping the outputs the metrics read) or the exception it raised."""
    if task.engine == "compiled":
        from ..engine import simulate_batch

        return simulate_batch(scenarios, signals=TRACKING_SIGNALS)
    out: list[Any] = []
    for scenario in scenarios:
        try:
            out.append(simulate(scenario, loop=_loop_for(scenario), engine=task.engine))
        except Exception as exc:  # noqa: BLE001 -- one sample's failure is its record
            out.append(exc)
    return out


def run_chunk(task: SampleTask, indices: list[int]) -> list[dict[str, Any]]:
    """Run several samples in one task (cuts scheduler overhead); one record each, as :func:`run_sample`'s.

    The chunk's scenarios are simulated in one batch (see :func:`_run_many`).
    """
    def draw(index: int):
        return lambda: sample_values(task.distributions, task.seed, index)

    try:  # every distribution mapped once for the chunk (the same values as sample by sample)
        drawn: list[Any] = sample_values_many(task.distributions, task.seed, list(indices))
    except Exception:  # noqa: BLE001 -- then each sample draws alone, and records its own failure
        drawn = [draw(i) for i in indices]
    return _run_many(task, [(values, i, None, None) for values, i in zip(drawn, indices)])
