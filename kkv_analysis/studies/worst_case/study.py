"""Study: the worst case of the uncertainty set, searched instead of sampled.

The Monte Carlo study samples its uncertainty set; this study searches the
same set, read as a box (:mod:`kkv_analysis.montecarlo.search`: uniform
entries span ``[lo, hi]``; a normal entry spans its truncation bounds where
given, else ``mean -/+ normal_k std``, the intersection where both), for the
member that is worst on each objective:

(a) the least distance of the output to the band edge over the run (minimised),
(b) the largest tracking error after the transient (maximised),
(c) the simultaneous input-output disk margin at the trim (minimised), and
(d) the smallest scale of the box about the nominal at which some member
    leaves the band or is stopped by a diagnosis (bisection on the scale,
    each scale a band-distance search that stops at the first failing member).

Each search is :func:`scipy.optimize.differential_evolution`, seeded, with
each generation's members evaluated on dask (a local cluster by default, an
existing scheduler with ``--scheduler ADDR`` or ``DASK_SCHEDULER_ADDRESS``,
as in the Monte Carlo study) and every evaluation committed to
``<output>/worst_case.sqlite`` (``worst_case-quick.sqlite``), keyed by the
member's parameters: a rerun (or an interrupted run restarted) finds the
members it asks for in the store instead of simulating them again.

Comparison with sampling: the study draws ``comparison_samples`` Monte Carlo
samples itself, exactly as the Monte Carlo study draws them (its seed, its
distributions, :func:`kkv_analysis.montecarlo.task.run_sample`; one sample in
``comparison_margin_every`` with margins), stored in
``<output>/worst_case-mc.sqlite`` the same resumable way. Drawing them here,
rather than reading a saved ``monte_carlo.json``, keeps the comparison on
the same horizon and engine as the search, also for ``--quick``; with the
same seed the samples are the Monte Carlo study's first samples. Each worst
case is re-simulated (and re-analysed) from its parameters in this process,
and compared with the worst comparison sample on the same objective: the
result says whether the search is at least as bad and by how much. With
``start_from_comparison`` (the default) that worst sample is a member of the
search's initial population, so the search starts where sampling ended and
the difference is what the search adds; without it the two are independent.

The scale search (d) scales the plant's entries by default
(``[study.scale].entries = "plant"``): the initial attitude's box reaches the
band edge by construction at a small scale (the roll starts at
``1 + 0.8 s`` deg against a band of 2 deg about 0), which says nothing about
the plant; ``entries = "all"`` scales every entry.

Study file keys (``studies/worst_case.toml``): ``[study]`` (the fields of
:class:`WorstCaseSettings`: ``monte_carlo`` names the Monte Carlo study file
whose ``[base]``, ``[distributions]``, seed, ``transient_s`` and
``[study.margins]`` trim (``reference_deg``, ``disturbance``,
``frequency_points``) are used; ``[study.search]``, ``[study.margin_search]``
and ``[study.scale]`` set the budgets).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError, ParameterError, SimulationTypeError
from ...montecarlo.margins import MarginPlan
from ...montecarlo.runner import run_pending
from ...montecarlo.sampling import flatten_values
from ...montecarlo.search import (
    NOT_A_MEMBER,
    OBJECTIVES,
    Box,
    EvaluationStore,
    Evaluator,
    Objective,
    dask_submitter,
    search,
    store_fingerprint,
)
from ...montecarlo.store import SampleStore, fingerprint
from ...montecarlo.task import RECORD_KEYS, SampleTask, run_values
from ...parameters import from_mapping, shown
from ...report import fmt, provenance
from ...report.jsonio import to_jsonable
from ..cluster_study import ClusterStudy, discard_damaged, note, store_file, store_files
from ..common import read_toml, shortened
from ..monte_carlo.study import MonteCarloConfig, pending_indices
from ..monte_carlo.study import load as load_monte_carlo
from ..protocol import StudyHooks
from .config import WorstCaseSettings
from .result import (
    BoxCoordinate,
    ObjectiveResult,
    Provenance,
    RunInfo,
    ScaleResult,
    ScaleStep,
    StudyInfo,
    WorstCaseResult,
)

__all__ = ["RESULT_TYPE", "WorstCaseConfig", "WorstCaseResult", "WorstCaseSettings", "load", "render", "run",
           "store_names", "summary_lines"]

_TOP_KEYS = {"study"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(WorstCaseSettings)}

#: The typed result of this study (:func:`kkv_analysis.studies.load_result` decodes ``worst_case.json`` with it).
RESULT_TYPE = WorstCaseResult

#: Agreement asked of a re-simulated worst case with the search's own evaluation (same code, same inputs).
RESIMULATION_TOL = 1e-9


@dataclass(frozen=True)
class WorstCaseConfig:
    """Validated content of a worst-case study file, with the Monte Carlo study it reads its set from."""

    settings: WorstCaseSettings
    monte_carlo: MonteCarloConfig
    source: str
    raw: bytes = b""


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"", directory: str | Path | None = None
         ) -> WorstCaseConfig:
    """Validate a parsed study file and the Monte Carlo study file it names (relative to ``directory``).

    Raises
    ------
    ConfigError
        An unknown or missing key, or a Monte Carlo file that is missing or invalid (the message names both files).
    ParameterError
        A value outside its domain (file, key, value and domain).
    """
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{source}: a study file must be a table; got {shown(mapping)}")
    unknown = sorted(set(mapping) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown key '{unknown[0]}'; expected one of: {', '.join(sorted(_TOP_KEYS))}")
    if "study" not in mapping:
        raise ConfigError(f"{source}: missing required table 'study'")
    settings = from_mapping(WorstCaseSettings, mapping["study"], source=source, prefix="study")
    folder = Path(directory) if directory is not None else Path("studies")
    where = f"{source}: study.monte_carlo = {shown(settings.monte_carlo)}"
    try:
        mc_path = folder / settings.monte_carlo
        mc_mapping = read_toml(mc_path, what="study.monte_carlo file")
        raw_mc = mc_path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{where}: no such file {folder / settings.monte_carlo} (a path relative to this study "
                          "file)") from None
    except (ValueError, OSError) as exc:  # an embedded NUL, a name too long for the file system
        raise ConfigError(f"{where}: not a readable file name ({exc})") from None
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    study = mc_mapping.get("study")
    kind = study.get("kind") if isinstance(study, Mapping) else None
    if kind != "monte_carlo":
        raise ConfigError(f"{where} must be a monte_carlo study file; its study.kind is {shown(kind)}")
    try:
        mc = load_monte_carlo(mc_mapping, mc_path.name, raw_mc)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return WorstCaseConfig(settings=settings, monte_carlo=mc, source=source, raw=raw)


# ---------------------------------------------------------------------------
# run


def _plan(config: WorstCaseConfig, every: int = 1) -> MarginPlan:
    m = config.monte_carlo.settings.margins
    return MarginPlan(reference_deg=tuple(m.reference_deg), disturbance=m.disturbance,
                      frequency_points=m.frequency_points, every=every)


def search_task(config: WorstCaseConfig, *, quick: bool = False) -> SampleTask:
    """The :class:`SampleTask` of every search evaluation (margins at the Monte Carlo study's trim)."""
    s, mc = config.settings, config.monte_carlo
    base = shortened(mc.base, s.quick_t_final) if quick else mc.base
    return SampleTask(base=base, distributions=mc.distributions, seed=mc.settings.seed, engine=s.engine,
                      transient_s=mc.settings.transient_s, margins=_plan(config))


def comparison_task(config: WorstCaseConfig, *, quick: bool = False) -> SampleTask:
    """The :class:`SampleTask` of the comparison sample (the Monte Carlo study's samples, on this horizon)."""
    s = config.settings
    every = s.quick_comparison_margin_every if quick else s.comparison_margin_every
    return dataclasses.replace(search_task(config, quick=quick), margins=_plan(config, every))


def _identity(task: SampleTask) -> dict[str, Any]:
    """What fixes an evaluation's record (not the seeds, budgets or box: the key is the member itself)."""
    ident = task.identity()
    ident.pop("seed")
    ident["margins"] = {k: v for k, v in ident["margins"].items() if k != "every"}
    return ident


def store_path(config: WorstCaseConfig, output_dir: str | Path, *, quick: bool = False, comparison: bool = False
               ) -> Path:
    """``<output_dir>/<study>[-quick][-mc].sqlite``: the evaluation store, or the comparison sample's store."""
    return store_file(config.source, output_dir, quick=quick, suffix="-mc" if comparison else "")


def store_names(config: WorstCaseConfig) -> list[str]:
    """The store files this study keeps in the output directory (full and --quick; evaluations and comparison)."""
    return store_files(config.source, ("", "-mc"))


def _reporter(progress: Any, label: str, total: int):
    """``after_batch`` of an evaluator: the CLI's progress line (``progress.items``), or nothing."""
    items = getattr(progress, "items", None) if progress is not None else None
    if not callable(items):
        return None
    return lambda ev: items(f"{label} (worst {fmt(ev.convergence()[-1], 4)})", min(len(ev.history), total), total)


def _worst_sample(objective: Objective, records: list[dict]) -> tuple[float | None, int | None, int]:
    """The worst comparison sample on ``objective``: (value, index, how many samples have a value)."""
    worst, index, n = None, None, 0
    for r in records:
        v = objective.value(r)
        if v is None or not math.isfinite(v):
            continue
        n += 1
        if worst is None or objective.worse(v, worst):
            worst, index = v, r["index"]
    return worst, index, n


def _outcome_text(objective: Objective, rec: dict) -> tuple[str, str]:
    outcome, message = rec["outcome"], (rec["message"] or "").splitlines()[0] if rec["message"] else ""
    if objective.margins and rec.get("margins") is not None:
        m = rec["margins"]
        outcome = f"{outcome}; margins {m['status']}"
        if m["diagnosis"]:
            message = (message + "; " if message else "") + m["diagnosis"].splitlines()[0]
    return outcome, message


def _objective_result(objective: Objective, box: Box, task: SampleTask, out, records: list[dict]) -> ObjectiveResult:
    draws = box.draws(out.best_q)
    values = box.values(draws)
    again = run_values(task, values, 0, label=f"worst case {objective.name}", margins=objective.margins)
    value = objective.value(again)
    searched = objective.value(out.record) if out.best_cost < NOT_A_MEMBER else None
    agrees = (value is None and searched is None) or (
        value is not None and searched is not None and abs(value - searched) <= RESIMULATION_TOL * max(1.0, abs(value)))
    # what sets the worst case: the same member with the initial state at its nominal value
    nominal_initial = dict(values)
    for d in box.distributions:
        if d.path.startswith("initial."):
            nominal_initial[d.path] = np.asarray(d.nominal, dtype=float).reshape(d.shape)
    if any(d.path.startswith("initial.") for d in box.distributions):
        plant_only = objective.value(run_values(task, nominal_initial, 0, label=f"worst case {objective.name}, "
                                                "nominal initial state", margins=objective.margins))
    else:
        plant_only = value
    mc_worst, mc_index, n = _worst_sample(objective, records)
    if value is not None and mc_worst is not None:
        by = objective.badness(value, mc_worst)
        at_least = by >= 0.0
    else:
        by, at_least = None, None
    outcome, message = _outcome_text(objective, again)
    return ObjectiveResult(
        name=objective.name, label=objective.label, unit=objective.unit, sense=objective.sense, worst_value=value,
        searched_value=searched, resimulation_agrees=bool(agrees), value_with_nominal_initial=plant_only,
        worst_outcome=outcome, worst_message=message,
        parameters=flatten_values(values),
        draws=flatten_values({d.path: np.asarray(draws[d.path]).reshape(d.shape) for d in box.distributions}),
        evaluations=out.evaluations, not_members=out.not_members,
        monte_carlo_worst_value=mc_worst, monte_carlo_worst_index=mc_index, monte_carlo_samples=n,
        at_least_as_bad=at_least, worse_by=by, convergence=tuple(out.convergence))


def _scale_search(config: WorstCaseConfig, box: Box, task: SampleTask, store: EvaluationStore, submit, *,
                  quick: bool, progress: Any) -> tuple[ScaleResult, int]:
    """(d): bracket, then bisect, the least scale at which a search finds a failing member.

    Each scale's search starts from the worst members found at the scales before it that lie in its box, so
    that a larger box is found at least as bad as a smaller one.
    """
    s = config.settings
    sc = s.scale
    population, generations = sc.budget(quick)
    objective = OBJECTIVES["band_distance"]
    steps: list[ScaleStep] = []
    new = 0

    def trial(scale: float) -> bool:
        nonlocal new
        ev = Evaluator(box.scaled(scale, sc.prefixes()), objective, task, store, submit, chunk_size=s.chunk_size)
        if ev.box.dimension == 0:  # scale 0 of every entry: the nominal member alone
            ev.evaluate([np.zeros(0)])
        else:
            # the worst members of the scales tried so far that lie in this box start the search: a larger box
            # is then at least as bad as a smaller one
            start = [q for q in (ev.box.unit_point(st.parameters) for st in steps) if q is not None]
            search(ev, population=population, generations=generations, seed=s.seed,
                   mutation=(s.search.mutation_lo, s.search.mutation_hi), recombination=s.search.recombination,
                   stop=lambda e: e.failure is not None, start_points=start[:population])
        new += ev.new
        failed = ev.failure is not None
        rec = ev.failure if failed else ev.best[2]
        steps.append(ScaleStep(scale=float(scale), failed=failed, evaluations=len(ev.history),
                               least_band_distance_deg=objective.value(rec), outcome=rec["outcome"],
                               parameters=dict(rec["params"])))
        note(progress, f"kkv: scale {scale:g}: {'a member fails' if failed else 'no failing member found'} "
                        f"({len(ev.history)} evaluations)")
        return failed

    lo, hi = 0.0, None
    if trial(0.0):
        hi = 0.0
    elif trial(1.0):
        hi = 1.0
    else:
        lo, scale = 1.0, 2.0
        while hi is None and scale < sc.max:
            if trial(scale):
                hi = scale
            else:
                lo, scale = scale, scale * 2.0
        if hi is None:
            if trial(sc.max):
                hi = sc.max
            else:
                lo = sc.max
    if hi is not None and hi > 0.0:
        for _ in range(sc.quick_steps if quick else sc.steps):
            mid = 0.5 * (lo + hi)
            if trial(mid):
                hi = mid
            else:
                lo = mid
    passing = [st.scale for st in steps if not st.failed and (hi is None or st.scale < hi)]
    return ScaleResult(entries=sc.entries, steps=tuple(steps), smallest_failing_scale=hi,
                       largest_passing_scale=max(passing) if passing else None, max_scale=sc.max,
                       evaluations=sum(st.evaluations for st in steps)), new


def run(
    config: WorstCaseConfig,
    *,
    quick: bool = False,
    progress: Any = None,
    scheduler: str | None = None,
    output_dir: str | Path | None = None,
    client: Any = None,
    processes: bool = True,
) -> WorstCaseResult:
    """Run the searches (a)-(d) and the comparison sample; evaluations found in the stores are reused.

    Parameters
    ----------
    config : WorstCaseConfig
    quick : bool
        The ``quick_`` budgets and horizon (a smoke version).
    progress : object, optional
        The CLI's progress (its ``note`` method gets one line per search).
    scheduler : str, optional
        Address of a running dask scheduler; default: DASK_SCHEDULER_ADDRESS, else a local cluster of
        ``study.workers`` processes.
    output_dir : path-like, optional
        Directory of the stores (resumable); temporary stores, discarded afterwards, when omitted.
    client : distributed.Client, optional
        Use this client instead of creating one.
    processes : bool
        Local cluster of processes (default) or of threads (tests).
    """
    if not isinstance(config, WorstCaseConfig):
        raise SimulationTypeError(f"worst_case.run: config must be a WorstCaseConfig (from load or load_study); "
                                  f"got {shown(config)} of type {type(config).__name__}")
    t0 = time.perf_counter()
    s, mc = config.settings, config.monte_carlo
    task = search_task(config, quick=quick)
    ctask = comparison_task(config, quick=quick)
    box = Box(mc.distributions, s.normal_k)
    n_cmp = s.quick_comparison_samples if quick else s.comparison_samples
    with ClusterStudy(output_dir=output_dir, temp_prefix="kkv-wc-", scheduler=scheduler, client=client,
                      workers=s.workers, processes=processes, host=s.local_host) as session:
        spath = session.path(config.source, quick=quick)
        cpath = session.path(config.source, quick=quick, suffix="-mc")
        store = session.open(spath, lambda p: EvaluationStore(p, store_fingerprint(_identity(task))))
        stored_before = len(store)
        cstore = session.open(cpath, lambda p: SampleStore(p, fingerprint(ctask.identity()), study=config.source,
                                                           required=RECORD_KEYS))
        session.warm_up(s.engine, task.base)
        where = session.where
        with session.client() as c:
            submit = dask_submitter(c, retries=s.retries)
            # the comparison sample: the Monte Carlo study's samples 0..n-1, resumable
            stored = cstore.records(limit=n_cmp)
            discard_damaged(cstore, "comparison sample")
            done = {r["index"] for r in stored}
            pending = pending_indices(n_cmp, done)
            cmp_new = 0
            if pending:
                samples = getattr(progress, "samples", None) if progress is not None else None
                stats = run_pending(c, ctask, pending, cstore, chunk_size=s.chunk_size, retries=s.retries,
                                    worker_wait_s=s.worker_wait_s, progress=samples if callable(samples) else None,
                                    total=n_cmp, done_before=len(done))
                cmp_new = stats.written
            records = cstore.records(limit=n_cmp)
            note(progress, f"kkv: comparison sample: {len(records)} Monte Carlo samples ({cmp_new} new)")
            new = 0
            objectives = []
            for objective in OBJECTIVES.values():
                budget = s.margin_search if objective.margins else s.search
                population, generations = budget.budget(quick)
                ev = Evaluator(box, objective, task, store, submit, chunk_size=s.chunk_size,
                               after_batch=_reporter(progress, objective.name, budget.evaluations(quick)))
                start = []
                if s.start_from_comparison:
                    _, worst_index, _ = _worst_sample(objective, records)
                    worst = next((r for r in records if r["index"] == worst_index), None)
                    q = box.unit_point(worst["params"]) if worst is not None else None
                    start = [q] if q is not None else []
                out = search(ev, population=population, generations=generations, seed=s.seed,
                             mutation=(budget.mutation_lo, budget.mutation_hi), recombination=budget.recombination,
                             start_points=start)
                new += ev.new
                result = _objective_result(objective, box, task, out, records)
                objectives.append(result)
                note(progress, f"kkv: {objective.name}: worst {fmt(result.worst_value, 4)} {objective.unit} after "
                                f"{out.evaluations} evaluations ({ev.new} new); Monte Carlo worst "
                                f"{fmt(result.monte_carlo_worst_value, 4)}")
            scale = None
            if s.scale.enabled:
                scale, n_scale = _scale_search(config, box, task, store, submit, quick=quick, progress=progress)
                new += n_scale
    prov = provenance(config.raw)
    m = mc.settings.margins
    info = StudyInfo(
        title=s.title, source=config.source, monte_carlo_source=mc.source, quick=quick, seed=s.seed,
        monte_carlo_seed=mc.settings.seed, engine=s.engine, t_final=task.base.t_final,
        transient_s=mc.settings.transient_s, normal_k=s.normal_k, reference_deg=tuple(m.reference_deg),
        disturbance=m.disturbance, frequency_points=m.frequency_points, comparison_samples=n_cmp,
        comparison_margin_every=ctask.margins.every, start_from_comparison=s.start_from_comparison,
        store=spath.name, comparison_store=cpath.name,
        settings=to_jsonable(s.to_dict()))
    return WorstCaseResult(
        study=info, provenance=Provenance.of(prov, engine=s.engine),
        box=tuple(BoxCoordinate(**c) for c in box.describe()),
        objectives=tuple(objectives), scale=scale,
        run_info=RunInfo(new_evaluations=new, stored_evaluations=stored_before, comparison_new=cmp_new,
                         comparison_resumed=len(done), elapsed_s=time.perf_counter() - t0, scheduler=where))


def summary_lines(result: WorstCaseResult) -> list[str]:
    """The console's lines after a run: each objective's worst value against the Monte Carlo worst."""
    lines = []
    for o in result.objectives:
        unit = f" {o.unit}" if o.unit else ""
        verdict = ("not compared" if o.at_least_as_bad is None else
                   ("at least as bad as sampling" if o.at_least_as_bad else "LESS BAD than sampling"))
        lines.append(f"  {o.name}: worst {fmt(o.worst_value, 4)}{unit} ({o.evaluations} evaluations), Monte Carlo "
                     f"worst {fmt(o.monte_carlo_worst_value, 4)}{unit} of {o.monte_carlo_samples}: {verdict}"
                     + (f" by {fmt(o.worse_by, 3)}{unit}" if o.worse_by is not None else ""))
    if result.scale is not None:
        sc = result.scale
        text = (f"smallest failing scale {fmt(sc.smallest_failing_scale, 4)}" if sc.smallest_failing_scale is not None
                else f"no failing member found up to scale {fmt(sc.max_scale, 3)}")
        lines.append(f"  scale of the box: {text} ({sc.evaluations} evaluations)")
    info = result.run_info
    if info is not None:
        lines.append(f"  {info.new_evaluations} new evaluations ({info.stored_evaluations} were in the store), "
                     f"{info.comparison_new} new comparison samples; {info.elapsed_s:.1f} s on {info.scheduler}")
    return lines


def render(result: WorstCaseResult, path: str | Path) -> Path:
    """Write the study's PDF report to ``path`` (atomically): :func:`.report.render`."""
    from .report import render as render_report

    return render_report(result, path)


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(load_takes_directory=True, run_takes_output_dir=True, run_takes_scheduler=True,
                   store_names=store_names, summary_lines=summary_lines)
