"""Study: Monte Carlo robustness of the proposed controller over an uncertainty set.

Every sample draws the uncertain quantities of the plant (inertia error,
Delta G, Delta h, disturbance amplitude and phase, unmodelled dynamics) and
the initial attitude and rate from the distributions of the study file, runs
the closed loop with :func:`kkv_analysis.simulation.simulate` and records
the outcome (completed, or the diagnosis and its time), tracking and effort
metrics and the sampled values. Samples run on dask.distributed (a local
cluster by default, an existing scheduler with ``--scheduler ADDR`` or
``DASK_SCHEDULER_ADDRESS``), several per task, and each chunk's records are
committed to an SQLite store in the output directory as it arrives, so an
interrupted study resumes where it stopped (see :mod:`kkv_analysis.montecarlo`).

Study file keys (``studies/monte_carlo.toml``):

* ``[study]``: the fields of :class:`MonteCarloSettings` (``kind =
  "monte_carlo"``, ``seed``, ``samples``, ``engine``, ``workers``,
  ``chunk_size``, ...).
* ``[base]``: the nominal scenario (:class:`kkv_analysis.scenario.Scenario`).
* ``[study.margins]``: per-sample stability margins
  (:class:`kkv_analysis.montecarlo.margins.MonteCarloMargins`): ``enabled``,
  ``reference_deg`` (the trim attitude), ``disturbance``,
  ``frequency_points``, ``every`` / ``quick_every`` (samples whose index is a
  multiple get margins) and ``[study.margins.thresholds]``
  (``gain_margin_db``, ``phase_margin_deg``, ``disk_alpha``, optional
  ``delay_margin_s``; as in ``studies/margins.toml``).
* ``[base]``: the nominal scenario (:class:`kkv_analysis.scenario.Scenario`).
* ``[distributions]``: one entry per sampled parameter, by dotted path
  (:mod:`kkv_analysis.montecarlo.sampling` gives the keys).

Outputs: the PDF and JSON (via the CLI), ``<study>-samples.csv`` (one row per
sample; with margins enabled, also the sample's margin status and reduced
margins) and the store ``<study>.sqlite`` (``<study>-quick.sqlite`` for
``--quick``). The JSON and the CSV do not contain wall times (neither the
sample's nor its margin analysis's), so the same configuration gives the same
bytes whatever the number of workers and however often the study was
interrupted.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError, SimulationTypeError
from ...linear.operating_point import WORST_KEYS
from ...montecarlo import analysis
from ...montecarlo.margins import FREQUENCY_RANGE
from ...montecarlo.runner import run_pending
from ...montecarlo.sampling import ParameterDistribution, parse_distributions
from ...montecarlo.store import SampleStore, fingerprint
from ...montecarlo.task import (
    METRIC_COLUMNS,
    RECORD_KEYS,
    SampleTask,
)
from ...parameters import from_mapping, shown
from ...report import atomic_write_text, fmt, provenance
from ...report.jsonio import to_jsonable
from ...scenario import Scenario, scenario_from_mapping
from ..cluster_study import ClusterStudy, discard_damaged, store_file, store_files
from ..common import check_run_settings, csv_cell, shortened
from .config import MARGINS_NOTE, MonteCarloSettings
from .result import (
    BandViolation,
    Correlation,
    DistributionInfo,
    FailureRow,
    MarginSettingsInfo,
    MarginsSummary,
    MarginStats,
    MetricStats,
    MissingSample,
    MonteCarloResult,
    Provenance,
    RunInfo,
    Sample,
    StatusRow,
    StudyInfo,
    ThresholdRow,
)
from ..protocol import StudyHooks

__all__ = [
    "RESULT_TYPE", "MonteCarloConfig", "MonteCarloResult", "MonteCarloSettings", "load", "pending_indices", "render", "run", "store_names", "summary_lines",
    "table_names", "write_tables",
]

_TOP_KEYS = {"study", "base", "distributions"}

#: The typed result of this study (:func:`kkv_analysis.studies.load_result` decodes ``monte_carlo.json`` with it).
RESULT_TYPE = MonteCarloResult

@dataclass(frozen=True)
class MonteCarloConfig:
    """Validated content of a Monte Carlo study file."""

    settings: MonteCarloSettings
    base: Scenario
    distributions: tuple[ParameterDistribution, ...]
    source: str
    raw: bytes = b""


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"") -> MonteCarloConfig:
    """Validate a parsed study file (strict keys; errors name the file, the key, the value and the domain)."""
    unknown = sorted(set(mapping) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown key '{unknown[0]}'; expected one of: {', '.join(sorted(_TOP_KEYS))}")
    settings = from_mapping(MonteCarloSettings, mapping["study"], source=source, prefix="study")
    base = scenario_from_mapping(mapping.get("base", {}), source=source, prefix="base")
    if "distributions" not in mapping:
        raise ConfigError(f"{source}: missing required table 'distributions'")
    distributions = parse_distributions(mapping["distributions"], base, source)
    check_run_settings([("base", base)], source=source, quick_t_final=settings.quick_t_final,
                       transient_s=None, engine=settings.engine)
    return MonteCarloConfig(settings=settings, base=base, distributions=distributions, source=source, raw=raw)


def _quick_base(base: Scenario, t_final: float) -> Scenario:
    """The ``--quick`` base: short horizon, and the quick wall-clock cap of :func:`~..common.shortened`."""
    return shortened(base, t_final)


def sample_task(config: MonteCarloConfig, *, quick: bool = False) -> SampleTask:
    """The :class:`SampleTask` shared by every sample of the study (``quick``: short horizon)."""
    s = config.settings
    base = _quick_base(config.base, s.quick_t_final) if quick else config.base
    return SampleTask(base=base, distributions=config.distributions, seed=s.seed, engine=s.engine, transient_s=s.transient_s,
                      margins=s.margins.plan(quick=quick))


def store_path(config: MonteCarloConfig, output_dir: str | Path, *, quick: bool = False) -> Path:
    """``<output_dir>/<study>.sqlite`` (``<study>-quick.sqlite`` for ``--quick``)."""
    return store_file(config.source, output_dir, quick=quick)


def pending_indices(n: int, done: set[int] | frozenset[int]) -> list[int]:
    """The sample indices of ``range(n)`` not in ``done``, in order: any subset may be stored, not only a prefix."""
    return [i for i in range(n) if i not in done]


def _call_progress(progress: Any) -> Callable[[int, int, int, float], None] | None:
    if progress is None:
        return None
    return getattr(progress, "samples", progress)


def run(
    config: MonteCarloConfig,
    *,
    quick: bool = False,
    progress: Any = None,
    scheduler: str | None = None,
    output_dir: str | Path | None = None,
    client: Any = None,
    processes: bool = True,
    stop_after_chunks: int | None = None,
) -> MonteCarloResult:
    """Run the samples not yet in the store, then summarise every stored sample.

    Parameters
    ----------
    config : MonteCarloConfig
    quick : bool
        ``quick_samples`` samples over ``quick_t_final`` (a smoke version).
    progress : callable or object, optional
        ``progress(done, total, failed, rate)`` after each chunk, or an object
        with such a ``samples`` method (the CLI's progress line).
    scheduler : str, optional
        Address of a running dask scheduler; default: DASK_SCHEDULER_ADDRESS,
        else a LocalCluster of ``study.workers`` processes.
    output_dir : path-like, optional
        Directory of the sample store (resumable); a temporary store,
        discarded afterwards, when omitted.
    client : distributed.Client, optional
        Use this client (and its cluster) instead of creating one.
    processes : bool
        Local cluster of processes (default) or of threads (tests).
    stop_after_chunks : int, optional
        Stop after this many chunks (an interruption on purpose; the
        result then covers the stored samples only).

    Returns
    -------
    MonteCarloResult
        The summary (:func:`summarise`) of every stored sample, with the
        samples themselves (without wall times); ``run_info`` holds what this
        call did (resumed samples, new samples, rate, scheduler, mean
        margin-analysis time), kept out of the JSON and the report.

    Raises
    ------
    ConfigError
        The store in ``output_dir`` belongs to another configuration.
    """
    if not isinstance(config, MonteCarloConfig):
        raise SimulationTypeError(f"monte_carlo.run: config must be a MonteCarloConfig (from load or load_study); "
                                  f"got {shown(config)} of type {type(config).__name__}")
    if progress is not None and not callable(getattr(progress, "samples", progress)):
        raise SimulationTypeError(f"monte_carlo.run: progress must be a callable progress(done, total, failed, rate) "
                                  f"or an object with such a 'samples' method; got {shown(progress)}")
    s = config.settings
    n = s.quick_samples if quick else s.samples
    chunk = s.quick_chunk_size if quick else s.chunk_size
    task = sample_task(config, quick=quick)
    fp = fingerprint(task.identity())
    with ClusterStudy(output_dir=output_dir, temp_prefix="kkv-mc-", scheduler=scheduler, client=client,
                      workers=s.workers, processes=processes, host=s.local_host) as session:
        path = session.path(config.source, quick=quick)
        store = session.open(path, lambda p: SampleStore(p, fp, study=config.source, required=RECORD_KEYS))
        stored = store.records(limit=n)
        damaged = discard_damaged(store, "sample")
        done = {r["index"] for r in stored}
        pending = pending_indices(n, done)
        info: dict[str, Any] = {"resumed": len(done), "new": 0, "elapsed_s": 0.0, "rate": None, "lost": [],
                                "stopped_early": False, "scheduler": None, "store": str(path), "damaged": damaged}
        if pending:
            session.warm_up(task.engine, task.base)
            info["scheduler"] = session.where
            with session.client() as c:
                stats = run_pending(
                    c, task, pending, store, chunk_size=chunk, retries=s.retries,
                    progress=_call_progress(progress), total=n, done_before=len(done),
                    failed_before=sum(r["outcome"] != "completed" for r in stored),
                    stop_after_chunks=stop_after_chunks, worker_wait_s=s.worker_wait_s,
                )
            info.update(new=stats.written, elapsed_s=stats.elapsed_s, lost=stats.lost, stopped_early=stats.stopped_early,
                        rate=stats.written / stats.elapsed_s if stats.elapsed_s > 0 else None)
        records = store.records(limit=n)
        walls = [r["wall_s"] for r in records]
        info["mean_wall_s"] = float(np.mean(walls)) if walls else None
        margin_walls = [r["margins"]["elapsed_s"] for r in records if r.get("margins")]
        info["mean_margin_s"] = float(np.mean(margin_walls)) if margin_walls else None
    result = summarise(config, records, n=n, quick=quick, fingerprint_hex=fp, store_name=path.name, lost=info["lost"])
    return dataclasses.replace(result, run_info=RunInfo(**info))


def summarise(
    config: MonteCarloConfig, records: list[dict], *, n: int, quick: bool, fingerprint_hex: str, store_name: str,
    lost: list[dict] | None = None,
) -> MonteCarloResult:
    """The study's typed result from the stored records (the analysis of :mod:`kkv_analysis.montecarlo.analysis`)."""
    s = config.settings
    task = sample_task(config, quick=quick)
    have = {r["index"] for r in records}
    reasons = {i: item["error"] for item in (lost or []) for i in item["indices"]}
    missing = tuple(MissingSample(i, reasons.get(i, "not run (study interrupted)")) for i in range(n) if i not in have)
    samples = tuple(Sample.from_record(r) for r in records)
    metric_names = ["max_error_deg", "max_error_after_transient_deg", "iae_deg_s", "band_distance_deg",
                    "u_norm_peak", "u_norm_integral"]
    bv = analysis.band_violation(records)
    ex = bv["exit_times_s"]
    prov = provenance(config.raw)
    return MonteCarloResult(
        study=StudyInfo(
            title=s.title, source=config.source, quick=quick, samples=n, seed=s.seed, engine=s.engine,
            t_final=task.base.t_final, transient_s=s.transient_s, chunk_size=s.quick_chunk_size if quick else s.chunk_size,
            workers=s.workers, retries=s.retries, store=store_name, fingerprint=fingerprint_hex,
            settings=to_jsonable(s.to_dict())),
        provenance=Provenance.of(prov, engine=s.engine),
        distributions=tuple(DistributionInfo(
            path=d.path, unit=d.unit, text=d.text(), dist=d.dist, mode=d.mode, shared=d.shared, shape=tuple(d.shape),
            nominal=tuple(map(float, d.nominal)), lo=_floats(d.lo), hi=_floats(d.hi), mean=_floats(d.mean),
            std=_floats(d.std)) for d in config.distributions),
        counts=analysis.outcome_counts(records),
        failures=tuple(FailureRow(outcome=f["outcome"], count=f["count"], fraction=f["fraction"],
                                  indices=tuple(f["indices"]), example=f["example"], time_min_s=f["time_min_s"],
                                  time_median_s=f["time_median_s"]) for f in analysis.failures_by_outcome(records)),
        metrics=tuple(MetricStats(**analysis.metric_summary(records, m)) for m in metric_names),
        band_violation=BandViolation(
            simulated=bv["simulated"], violations=bv["violations"], rate=bv.get("rate"),
            ci95=tuple(bv["ci95"]) if "ci95" in bv else None, exits=ex["n"], exit_min_s=ex.get("min"),
            exit_median_s=ex.get("median"), exit_max_s=ex.get("max")),
        ranking_metric=analysis.ranking_metric(records),
        worst=tuple(r["index"] for r in analysis.worst_samples(records, s.worst_count)),
        sensitivity=_correlations(analysis.sensitivity(records)),
        missing=missing,
        margins=_margins_result(config, records, n=n, quick=quick),
        base_scenario=to_jsonable(task.base.to_dict()),
        samples=samples,
    )


def _floats(v: tuple[float, ...] | None) -> tuple[float, ...] | None:
    return None if v is None else tuple(float(x) for x in v)


def _correlations(rows: list[dict]) -> tuple[Correlation, ...]:
    return tuple(Correlation(parameter=r["parameter"], n=r["n"], rho=dict(r["rho"]), p=dict(r["p"])) for r in rows)


def _margins_result(config: MonteCarloConfig, records: list[dict], *, n: int, quick: bool) -> MarginsSummary | None:
    """The margin part of the result: settings, statuses, statistics, threshold fractions, worst, ranking."""
    m = config.settings.margins
    if not m.enabled:
        return None
    plan = m.plan(quick=quick)
    thresholds = m.thresholds.as_dict()
    selected = [r for r in records if plan.selects(r["index"])]
    analysed = analysis.margin_records(records, status=None)
    worst = analysis.worst_margin_samples(records, config.settings.worst_count)
    return MarginsSummary(
        settings=MarginSettingsInfo(reference_deg=tuple(map(float, plan.reference_deg)), disturbance=plan.disturbance,
                                    frequency_points=plan.frequency_points, frequency_range=tuple(FREQUENCY_RANGE),
                                    every=plan.every, sigmas=(0.0,), thresholds=dict(thresholds)),
        selected=len(selected),
        selected_expected=len(range(0, n, plan.every)),
        analysed=len(analysed),
        outcomes=analysis.outcome_counts(analysed),
        without_scenario=tuple(r["index"] for r in selected if r.get("margins") is None),
        statuses=tuple(StatusRow(status=r["status"], count=r["count"], fraction=r["fraction"],
                                 indices=tuple(r["indices"]), example=r["example"])
                       for r in analysis.margin_status_counts(records)),
        statistics=tuple(MarginStats(**_inf(analysis.margin_summary(records, k)))
                         for k in (*WORST_KEYS, "uniform_gain_lower")),
        thresholds=tuple(ThresholdRow(key=t["key"], threshold_name=t["threshold_name"], threshold=t["threshold"],
                                      meeting=t["meeting"], n=t["n"], fraction=t.get("fraction"),
                                      ci95=tuple(t["ci95"]) if "ci95" in t else None)
                         for t in analysis.margin_thresholds(records, thresholds)),
        worst=tuple(r["index"] for r in worst),
        sensitivity=_correlations(analysis.margin_sensitivity(records)),
    )


def _inf(d: dict) -> dict:
    """Stored margins keep ``inf`` as the string ``"inf"``: numbers here."""
    return {k: float(v) if isinstance(v, str) and k != "key" else v for k, v in d.items()}


def summary_lines(result: MonteCarloResult) -> list[str]:
    """A few lines for the terminal: outcome counts and what this run did."""
    n = result.study.samples
    lines = ["  outcomes: " + ", ".join(f"{k} {v}" for k, v in result.outcome_counts()) + f" (of {n} samples)"]
    bv = result.band_violation
    if bv.simulated:
        lines.append(f"  band violated in {bv.violations} of {bv.simulated} simulated samples")
    mr = result.margins
    if mr is not None:
        statuses = ", ".join(f"{s.status} {s.count}" for s in mr.statuses) or "none"
        line = f"  margins: {mr.analysed} samples analysed (every {mr.settings.every}): {statuses}"
        stat = mr.stats("disk_alpha_input_output")
        if stat.n:
            line += f"; disk margin in+out median {fmt(stat.median, 3)} [{fmt(stat.min, 3)}, {fmt(stat.max, 3)}]"
        every = mr.every_threshold
        if every.n:
            line += f"; {every.meeting} of {every.n} meet every threshold"
        lines.append(line)
    info = result.run_info
    if info is not None:
        rate = f", {info.rate:.2f} samples/s" if info.rate else ""
        lines.append(f"  {info.resumed} samples resumed from the store, {info.new} new{rate}")
        if info.damaged:
            shown_idx = ", ".join(str(d["index"]) for d in info.damaged[:10])
            lines.append(f"  {len(info.damaged)} damaged records in the store were discarded and recomputed "
                         f"(samples {shown_idx}{', ...' if len(info.damaged) > 10 else ''})")
        if info.mean_margin_s is not None:
            lines.append(f"  margin analysis: {fmt(info.mean_margin_s, 3)} s per analysed sample on average")
    if result.missing:
        lines.append(f"  INCOMPLETE: {len(result.missing)} samples missing; run the same command again to retry them")
    return lines


# ---------------------------------------------------------------------------
# tables

#: Margin columns of the samples CSV (with margins enabled): ``margin_status``, the reduced margins, the uniform gain.
MARGIN_COLUMNS = ("margin_status", *WORST_KEYS, "uniform_gain_lower")


def _margin_cells(r: dict) -> list[str]:
    m = r.get("margins")
    if m is None:
        return [""] * (len(MARGIN_COLUMNS) + 1)
    diag = m["diagnosis"].splitlines()[0] if m["diagnosis"] else ""
    return [m["status"], *(csv_cell(m[k]) for k in MARGIN_COLUMNS[1:]), diag]


def table_names(stem: str) -> list[str]:
    """The files :func:`write_tables` writes (checked by the CLI before any work)."""
    return [f"{stem}-samples.csv"]


def store_names(config: MonteCarloConfig) -> list[str]:
    """The sample store files this study keeps in the output directory (full and --quick)."""
    return store_files(config.source)


def write_tables(result: MonteCarloResult, out_dir: str | Path, stem: str) -> list[Path]:
    """``<stem>-samples.csv``: one row per sample (outcome, metrics, margins, sampled values, message).

    With margins enabled, the columns of :data:`MARGIN_COLUMNS` and
    ``margin_diagnosis`` follow the metrics (empty for a sample without
    margins; an infinite margin is ``inf``).
    """
    samples = [s.to_record() for s in result.samples]
    with_margins = result.margins is not None
    names: list[str] = []
    for r in samples:
        names.extend(k for k in r["params"] if k not in names)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    margin_head = [*MARGIN_COLUMNS, "margin_diagnosis"] if with_margins else []
    w.writerow(["index", "outcome", *METRIC_COLUMNS, *margin_head, *names, "message"])
    for r in samples:
        msg = r["message"].splitlines()[0] if r["message"] else ""
        w.writerow([r["index"], r["outcome"], *(csv_cell(r[k]) for k in METRIC_COLUMNS),
                    *(_margin_cells(r) if with_margins else []), *(csv_cell(r["params"].get(k)) for k in names), msg])
    path = Path(out_dir) / f"{stem}-samples.csv"
    atomic_write_text(path, buf.getvalue())
    return [path]


def render(result: MonteCarloResult, path: str | Path) -> Path:
    """Write the study's PDF report to ``path`` (atomically): :func:`.report.render`."""
    from .report import render as render_report

    return render_report(result, path)


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(run_takes_output_dir=True, run_takes_scheduler=True, table_names=table_names,
                   write_tables=write_tables, store_names=store_names, summary_lines=summary_lines)
