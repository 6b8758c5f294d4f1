"""Study: retune the observer and controller gains until the margins hold, under tracking and band constraints.

The margins study finds the paper's gains short of its thresholds at the
nominal point and across the envelope; this study searches the gains
(``[[gains]]``: any real scalar scenario parameters, typically the observer's
``k_d``, ``k_p1``, ``k_p2``, ``sign_smoothing`` (eps_s) and the controller's
``k_xi``, ``k_omega``, ``k_3``, each with bounds and a linear or log scale)
for designs that

* maximise the simultaneous input-output disk margin alpha, taken as its
  least over the nominal point and every point of the margins study's pitch x
  roll envelope map (objective 1), and
* minimise the largest post-transient tracking error over the paper study's
  working conditions C1-C3 (objective 2),

subject to three constraints, kept as constraints (pymoo's ``g <= 0``), never
folded into the objectives:

* **margins**: every thresholded margin criterion of the margins study
  (:func:`kkv_analysis.linear.criteria.criteria_of`: gain, phase, delay and
  disk margins at the plant input and output, and the input-output disk
  margin; 11 per point with the shipped thresholds) met at the nominal point
  and at every envelope point; the violation is the sum over points and
  criteria of ``max(0, 1 - value / threshold)`` (1 per criterion at a point
  that is not stable);
* **band**: every condition completes inside the band;
* **tracking**: on each condition, the post-transient error is at most
  ``tracking_factor`` (1.5) times that of the paper's gains.

Search: NSGA-II (:func:`kkv_analysis.montecarlo.design.nsga2`, pymoo), seeded,
its initial population a Latin hypercube with the paper's gains as its first
member. Each design is scored from its *units* (one simulation per condition,
one margin analysis per operating point), each a dask task's worth on the
Monte Carlo study's cluster (local by default; ``--scheduler`` or
``DASK_SCHEDULER_ADDRESS`` for a running one) and a row of
``<output>/retune.sqlite`` keyed by the design's gains: a rerun, or an
interrupted run restarted, reuses them.

The result lists every design scored, the Pareto front of the disk margin
against the error (among the designs that keep the band and the tracking
constraint), whether any design meets every threshold, the best compromise
(every constraint met and the largest disk margin if any design does; else,
of those that keep the band and the tracking constraint, the one meeting the
most criteria, then with the least violation) and which criteria bind (each
criterion's best value over the designs against its threshold).

With ``[study.rerun].enabled``, the best compromise's gains are then given,
as the base, to the other studies (the paper study, the comparison with the
DOBC baseline, the Monte Carlo study, the worst-case study and the proof
audit's recomputed certificate of (68)); each is run with the paper's gains
and with the retuned ones (their ``--quick`` versions unless
``[study.rerun].quick = false``), and their headline numbers are tabulated
side by side.

Study file keys (``studies/retune.toml``): ``[study]`` (the fields of
:class:`~.config.RetuneSettings`; ``[study.search]`` the budget,
``[study.rerun]`` the re-runs) and ``[[gains]]`` (``parameter``, ``lo``,
``hi``, ``scale``).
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
from ...linear.criteria import THRESHOLD_OF, criteria_of
from ...linear.operating_point import WORST_KEYS
from ...montecarlo.design import DesignEvaluator, DesignSpace, Gain, UnitSpec, dask_unit_submitter, gain_meta, nsga2
from ...montecarlo.margins import FREQUENCY_RANGE, MarginPlan
from ...montecarlo.sampling import domain_of
from ...montecarlo.search import EvaluationStore, store_fingerprint
from ...parameters import from_mapping, shown
from ...report import fmt, provenance
from ...report.jsonio import to_jsonable
from ..cluster_study import ClusterStudy, note, store_file, store_files
from ..common import read_toml, shortened
from ..margins.study import ATTITUDE_PARAMETERS, MarginsConfig
from ..margins.study import load as load_margins
from ..paper_reproduction.study import PaperStudyConfig
from ..paper_reproduction.study import load as load_paper
from ..protocol import StudyHooks
from .config import GainEntry, RetuneSettings
from .result import (
    ConditionOutcome,
    CriterionBinding,
    Design,
    GainInfo,
    PointMargins,
    Provenance,
    RerunRow,
    RetuneResult,
    RunInfo,
    StudyInfo,
)

__all__ = ["RESULT_TYPE", "RetuneConfig", "RetuneResult", "RetuneSettings", "load", "render", "run", "score_design",
           "store_names", "summary_lines"]

_TOP_KEYS = {"study", "gains"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(RetuneSettings)}

#: The typed result of this study (:func:`kkv_analysis.studies.load_result` decodes ``retune.json`` with it).
RESULT_TYPE = RetuneResult

#: The constraint value of a condition whose post-transient error does not exist (stopped before the transient).
NO_ERROR_VIOLATION = 10.0

#: Units of the reduced margins (for the report).
MARGIN_UNITS = {"gain_margin_db": "dB", "phase_margin_deg": "deg", "delay_margin_s": "s", "disk_alpha": ""}


@dataclass(frozen=True)
class RetuneConfig:
    """Validated content of a retune study file, with the margins and paper study files it reads."""

    settings: RetuneSettings
    gains: tuple[GainEntry, ...]
    margins: MarginsConfig
    paper: PaperStudyConfig
    envelope: tuple[tuple[float, float, float], ...]
    quick_envelope: tuple[tuple[float, float, float], ...]
    paper_gains: dict[str, float]
    source: str
    directory: str = "studies"
    raw: bytes = b""

    def space(self) -> DesignSpace:
        """The decision variables."""
        return DesignSpace(tuple(Gain(g.parameter, g.lo, g.hi, g.scale == "log", gain_meta(g.parameter)["unit"])
                                 for g in self.gains))


def _read_study(folder: Path, name: str, kind: str, key: str, source: str) -> tuple[dict, bytes, str]:
    where = f"{source}: {key} = {shown(name)}"
    try:
        path = folder / name
        mapping = read_toml(path, what=f"{key} file")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{where}: no such file {folder / name} (a path relative to this study file)") from None
    except (ValueError, OSError) as exc:
        raise ConfigError(f"{where}: not a readable file name ({exc})") from None
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    study = mapping.get("study")
    got = study.get("kind") if isinstance(study, Mapping) else None
    if got != kind:
        raise ConfigError(f"{where} must be a {kind} study file; its study.kind is {shown(got)}")
    return mapping, raw, path.name


def _gain_entries(entries: Any, source: str) -> tuple[GainEntry, ...]:
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{source}: 'gains' must be a non-empty array of tables ([[gains]]: parameter, lo, hi, "
                          f"scale); got {shown(entries)}")
    out = []
    for k, e in enumerate(entries):
        where = f"gains[{k}]"
        if not isinstance(e, Mapping):
            raise ConfigError(f"{source}: {where} must be a table (parameter, lo, hi, scale); got {shown(e)}")
        g = from_mapping(GainEntry, e, source=source, prefix=where)
        try:
            meta = gain_meta(g.parameter)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {where}.parameter = {g.parameter!r}: {exc}") from None
        lo, hi, open_lo = domain_of(meta)
        unit = f" [{meta['unit']}]" if meta.get("unit") else ""
        for name, v in (("lo", g.lo), ("hi", g.hi)):
            if v < lo or v > hi or (open_lo and v == lo):
                dom = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
                raise ParameterError(f"{source}: {where}.{name} must lie in the domain of {g.parameter}, {dom}{unit}; "
                                     f"got {v!r}")
        out.append(g)
    paths = [g.parameter for g in out]
    dup = sorted({p for p in paths if paths.count(p) > 1})
    if dup:
        raise ConfigError(f"{source}: gains[].parameter must be distinct; {dup[0]!r} is given twice")
    return tuple(out)


def _value_at(scenario, path: str) -> float:
    obj: Any = scenario
    for part in path.split("."):
        obj = getattr(obj, part)
    return float(obj)


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"", directory: str | Path | None = None
         ) -> RetuneConfig:
    """Validate a parsed study file and the margins and paper study files it names (relative to ``directory``).

    Raises
    ------
    ConfigError
        An unknown or missing key, a gain that is not a real scalar scenario parameter, an envelope map that is
        missing or does not sweep the trim attitude, or a named file that is missing or of another kind.
    ParameterError
        A value outside its domain (file, key, value and domain), or a paper gain outside its bounds.
    """
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{source}: a study file must be a table; got {shown(mapping)}")
    unknown = sorted(set(mapping) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown key '{unknown[0]}'; expected one of: {', '.join(sorted(_TOP_KEYS))}")
    if "study" not in mapping:
        raise ConfigError(f"{source}: missing required table 'study'")
    if "gains" not in mapping:
        raise ConfigError(f"{source}: missing required array of tables 'gains' ([[gains]])")
    settings = from_mapping(RetuneSettings, mapping["study"], source=source, prefix="study")
    gains = _gain_entries(mapping["gains"], source)
    folder = Path(directory) if directory is not None else Path("studies")
    m_map, m_raw, m_name = _read_study(folder, settings.margins, "margins", "study.margins", source)
    p_map, p_raw, p_name = _read_study(folder, settings.paper, "paper_reproduction", "study.paper", source)
    try:
        margins = load_margins(m_map, m_name, m_raw)
    except (ConfigError, ParameterError) as exc:
        raise type(exc)(f"{source}: study.margins = {settings.margins!r}: {exc}") from None
    try:
        paper = load_paper(p_map, p_name, p_raw)
    except (ConfigError, ParameterError) as exc:
        raise type(exc)(f"{source}: study.paper = {settings.paper!r}: {exc}") from None
    lo, hi, _, _ = margins.frequency
    if (lo, hi) != FREQUENCY_RANGE or margins.trim_tol != 1e-9 or not margins.refine:
        raise ConfigError(f"{source}: study.margins = {settings.margins!r}: the design margins use the grid "
                          f"{FREQUENCY_RANGE[0]:g}..{FREQUENCY_RANGE[1]:g} rad/s, trim_tol 1e-9 and refine = true "
                          f"(the Monte Carlo margin plan); the file sets {lo:g}..{hi:g} rad/s, trim_tol "
                          f"{margins.trim_tol:g}, refine {margins.refine}")
    emap = next((m for m in margins.maps if m.name == settings.envelope_map), None)
    if emap is None:
        raise ConfigError(f"{source}: study.envelope_map = {settings.envelope_map!r}: {m_name} has no such "
                          f"[[maps]] entry; it has {[m.name for m in margins.maps]}")
    if emap.x_parameter not in ATTITUDE_PARAMETERS or emap.y_parameter not in ATTITUDE_PARAMETERS:
        raise ConfigError(f"{source}: study.envelope_map = {settings.envelope_map!r} sweeps {emap.x_parameter} x "
                          f"{emap.y_parameter}; the envelope must sweep the trim attitude (two of "
                          f"{sorted(ATTITUDE_PARAMETERS)})")
    envelope = tuple(emap.point(i, j)[1] for i, j in emap.selected(False))
    quick_envelope = tuple(emap.point(i, j)[1] for i, j in emap.selected(True))
    paper_gains = {}
    for k, g in enumerate(gains):
        v = _value_at(paper.base, g.parameter)
        if not g.lo <= v <= g.hi:
            raise ParameterError(f"{source}: gains[{k}] ({g.parameter}): the paper's value {v:g} (the [base] of "
                                 f"{p_name}) must lie in [lo, hi] = [{g.lo:g}, {g.hi:g}], so that the search starts "
                                 "from it")
        paper_gains[g.parameter] = v
    for key in ("method_comparison", "monte_carlo", "worst_case", "proof_audit"):
        name = getattr(settings.rerun, key)
        if name and settings.rerun.enabled and not (folder / name).is_file():
            raise ConfigError(f"{source}: study.rerun.{key} = {name!r}: no such file {folder / name} (a path "
                              "relative to this study file; '' skips it)")
    return RetuneConfig(settings=settings, gains=gains, margins=margins, paper=paper, envelope=envelope,
                        quick_envelope=quick_envelope, paper_gains=paper_gains, source=source,
                        directory=str(folder), raw=raw)


# ---------------------------------------------------------------------------
# units and scoring


def _label(ref: tuple[float, float, float]) -> str:
    return "[" + ", ".join(f"{x:g}" for x in ref) + "] deg"


def units(config: RetuneConfig, *, quick: bool = False) -> list[UnitSpec]:
    """Every unit of a design: one simulation per condition, one margin analysis per operating point."""
    s, p, m = config.settings, config.paper, config.margins
    out = []
    for spec in p.runs:
        if spec.group != "condition":
            continue
        base = shortened(spec.scenario, p.quick_t_final) if quick else spec.scenario
        out.append(UnitSpec("sim", spec.name, base, engine=s.engine, transient_s=p.transient_s))
    _, _, n, nq = m.frequency
    points = [tuple(m.nominal_deg)] + [r for r in (config.quick_envelope if quick else config.envelope)
                                       if tuple(r) != tuple(m.nominal_deg)]
    for ref in points:
        plan = MarginPlan(reference_deg=tuple(ref), disturbance=m.disturbance, frequency_points=nq if quick else n,
                          every=1)
        out.append(UnitSpec("margins", _label(ref), m.base, plan=plan))
    return out


def _num(v: Any) -> float | None:
    if v is None:
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def point_margins(unit: UnitSpec, rec: Mapping[str, Any], thresholds: Mapping[str, float]) -> PointMargins:
    """A design's margins at one point, from its unit record."""
    total = sum(1 for k in WORST_KEYS if THRESHOLD_OF[k] in thresholds)
    m = rec.get("margins")
    if m is None:
        return PointMargins(unit.name, tuple(unit.plan.reference_deg), rec.get("outcome", "error"),
                            (rec.get("message") or "").splitlines()[0] if rec.get("message") else "", 0, total,
                            {k: None for k in WORST_KEYS})
    worst = {k: _num(m.get(k)) for k in WORST_KEYS}
    crit = criteria_of(worst, thresholds) if m["status"] == "stable" else None
    met = sum(crit.values()) if crit else 0
    return PointMargins(unit.name, tuple(unit.plan.reference_deg), m["status"],
                        (m.get("diagnosis") or "").splitlines()[0] if m.get("diagnosis") else "", int(met), total,
                        worst)


def _shortfall(p: PointMargins, thresholds: Mapping[str, float]) -> float:
    if p.status != "stable" or any(p.worst[k] is None for k in WORST_KEYS):
        return float(p.criteria_total)
    out = 0.0
    for k in WORST_KEYS:
        th = thresholds.get(THRESHOLD_OF[k])
        if th is not None:
            out += max(0.0, 1.0 - float(p.worst[k]) / th)
    return out


def score_design(config: RetuneConfig, unit_specs: list[UnitSpec], records: Mapping[str, Mapping[str, Any]],
                 reference: Mapping[str, float | None] | None, *, index: int, generation: int,
                 gains: Mapping[str, float]) -> tuple[Design, list[PointMargins], np.ndarray, np.ndarray]:
    """A design's summary, its points, objectives ``F`` (minimised) and constraints ``G`` (``<= 0``: met).

    ``reference`` maps each condition to the paper gains' post-transient error (None: score the paper design
    itself, whose tracking constraint is met by definition).
    """
    th = config.margins.thresholds
    factor = config.settings.tracking_factor
    points, conds = [], []
    for u in unit_specs:
        rec = records[u.name]
        if u.kind == "margins":
            points.append(point_margins(u, rec, th))
            continue
        kept = rec["outcome"] == "completed" and not bool(rec.get("band_violation"))
        err = _num(rec.get("max_error_after_transient_deg"))
        err = err if err is not None and math.isfinite(err) else None
        ref = None if reference is None else reference.get(u.name)
        limit = None if ref is None else factor * ref
        conds.append(ConditionOutcome(u.name, rec["outcome"], kept, err, _num(rec.get("band_distance_deg")), limit))
    alphas = [(p.worst["disk_alpha_input_output"] if p.status == "stable" and p.worst["disk_alpha_input_output"]
               is not None else 0.0) for p in points]
    alpha_worst = float(min(alphas)) if alphas else 0.0
    alpha_nominal = float(alphas[0]) if alphas else 0.0
    shortfall = float(sum(_shortfall(p, th) for p in points))
    met, total = sum(p.criteria_met for p in points), sum(p.criteria_total for p in points)
    reduced: dict[str, float | None] = {}
    for k in WORST_KEYS:
        vals = [p.worst[k] for p in points]
        reduced[k] = None if any(v is None for v in vals) else float(min(vals))
    unstable = sum(1 for p in points if p.status != "stable")
    g_band = 0.0
    for c, u in zip(conds, [u for u in unit_specs if u.kind == "sim"]):
        if not c.band_kept:
            rec = records[u.name]
            t_end = _num(rec.get("t_end_s")) or 0.0
            g_band += 1.0 + max(0.0, 1.0 - t_end / u.base.t_final)
    g_track = -1.0
    for c in conds:
        if c.max_error_after_transient_deg is None:
            g_track = max(g_track, NO_ERROR_VIOLATION)
        elif c.limit_deg is not None and c.limit_deg > 0:
            g_track = max(g_track, c.max_error_after_transient_deg / c.limit_deg - 1.0)
    if reference is None:
        g_track = -1.0 if all(c.max_error_after_transient_deg is not None for c in conds) else NO_ERROR_VIOLATION
    errors = [c.max_error_after_transient_deg for c in conds]
    e_max = None if any(e is None for e in errors) or not errors else float(max(errors))
    F = np.array([-alpha_worst, e_max if e_max is not None else NO_ERROR_VIOLATION])
    G = np.array([shortfall, g_band, g_track])
    band_kept, tracking_ok, margins_met = g_band <= 0.0, g_track <= 0.0, shortfall <= 0.0
    design = Design(index=index, generation=generation, gains={k: float(v) for k, v in gains.items()},
                    criteria_met=int(met), criteria_total=int(total), margin_shortfall=shortfall,
                    disk_alpha_io_nominal=alpha_nominal, disk_alpha_io_worst=alpha_worst, reduced_margins=reduced,
                    unstable_points=unstable, conditions=tuple(conds), max_error_after_transient_deg=e_max,
                    band_kept=bool(band_kept), tracking_ok=bool(tracking_ok), margins_met=bool(margins_met),
                    feasible=bool(band_kept and tracking_ok and margins_met), on_front=False)
    return design, points, F, G


def pareto_front(designs: list[Design]) -> list[int]:
    """Indices of the non-dominated designs on (max alpha_worst, min error) among those that keep the band and
    the tracking constraint (a repeated design counts once, its first index)."""
    cand = [d for d in designs if d.band_kept and d.tracking_ok and d.max_error_after_transient_deg is not None]
    front, seen = [], set()
    for d in cand:
        a, e = d.disk_alpha_io_worst, d.max_error_after_transient_deg
        if (a, e) in seen:
            continue
        dominated = any((o.disk_alpha_io_worst >= a and o.max_error_after_transient_deg <= e)
                        and (o.disk_alpha_io_worst > a or o.max_error_after_transient_deg < e) for o in cand)
        if not dominated:
            front.append(d.index)
            seen.add((a, e))
    return sorted(front, key=lambda i: designs[i].disk_alpha_io_worst)


def best_compromise(designs: list[Design]) -> int | None:
    """The feasible design with the largest disk margin; without one, of the designs keeping the band and the
    tracking constraint, the one meeting the most criteria (then: least violation, largest alpha); else the one
    with the least total violation of the band and tracking constraints."""
    feasible = [d for d in designs if d.feasible]
    if feasible:
        return max(feasible, key=lambda d: (d.disk_alpha_io_worst, -d.index)).index
    ok = [d for d in designs if d.band_kept and d.tracking_ok]
    if ok:
        return max(ok, key=lambda d: (d.criteria_met, -d.margin_shortfall, d.disk_alpha_io_worst, -d.index)).index
    return None if not designs else designs[0].index


def bindings(config: RetuneConfig, designs: list[Design], paper: Design, best: Design | None,
             best_points: list[PointMargins]) -> list[CriterionBinding]:
    """Each criterion across the search (:class:`~.result.CriterionBinding`)."""
    th = config.margins.thresholds
    out = []
    for k in WORST_KEYS:
        name = THRESHOLD_OF[k]
        if name not in th:
            continue
        vals = [d.reduced_margins[k] for d in designs if d.reduced_margins[k] is not None]
        meeting = sum(1 for d in designs if d.reduced_margins[k] is not None and d.reduced_margins[k] >= th[name])
        failing = 0 if best is None else sum(1 for p in best_points if p.worst[k] is None or p.worst[k] < th[name])
        out.append(CriterionBinding(key=k, threshold=float(th[name]), unit=MARGIN_UNITS[name],
                                    paper_value=paper.reduced_margins[k],
                                    compromise_value=None if best is None else best.reduced_margins[k],
                                    best_value=max(vals) if vals else None, designs_meeting=int(meeting),
                                    compromise_failing_points=int(failing)))
    return out


# ---------------------------------------------------------------------------
# run


def store_path(config: RetuneConfig, output_dir: str | Path, *, quick: bool = False) -> Path:
    """``<output_dir>/<study>[-quick].sqlite``: the evaluation store."""
    return store_file(config.source, output_dir, quick=quick)


def store_names(config: RetuneConfig) -> list[str]:
    """The store files this study keeps in the output directory (full and --quick)."""
    return store_files(config.source)


def _unit_cpu(rec: Mapping[str, Any]) -> float:
    m = rec.get("margins")
    if m is not None:
        return float(_num(m.get("elapsed_s")) or 0.0)
    return float(_num(rec.get("wall_s")) or 0.0)


def run(
    config: RetuneConfig,
    *,
    quick: bool = False,
    progress: Any = None,
    scheduler: str | None = None,
    output_dir: str | Path | None = None,
    client: Any = None,
    processes: bool = True,
) -> RetuneResult:
    """Score the paper's gains, run the search, pick the front and the best compromise, and re-run the studies.

    Parameters
    ----------
    config : RetuneConfig
    quick : bool
        The ``quick_`` budget, horizon, frequency grid and envelope corners (a smoke version).
    progress : object, optional
        The CLI's progress (its ``note`` method gets one line per generation).
    scheduler : str, optional
        Address of a running dask scheduler; default: DASK_SCHEDULER_ADDRESS, else a local cluster of
        ``study.workers`` processes.
    output_dir : path-like, optional
        Directory of the store (resumable); a temporary store, discarded afterwards, when omitted.
    client : distributed.Client, optional
        Use this client instead of creating one.
    processes : bool
        Local cluster of processes (default) or of threads (tests).
    """
    if not isinstance(config, RetuneConfig):
        raise SimulationTypeError(f"retune.run: config must be a RetuneConfig (from load or load_study); got "
                                  f"{shown(config)} of type {type(config).__name__}")
    t0 = time.perf_counter()
    s = config.settings
    space = config.space()
    unit_specs = units(config, quick=quick)
    population, generations = s.search.budget(quick)
    paper_q = space.unit_point(config.paper_gains)
    assert paper_q is not None  # checked by load
    designs: list[Design] = []
    points_of: dict[int, list[PointMargins]] = {}
    cpu: list[float] = []
    unit_cpu: dict[str, list[float]] = {"sim": [], "margins": []}
    with ClusterStudy(output_dir=output_dir, temp_prefix="kkv-retune-", scheduler=scheduler, client=client,
                      workers=s.workers, processes=processes, host=s.local_host) as session:
        spath = session.path(config.source, quick=quick)
        store = session.open(spath, lambda p: EvaluationStore(p, store_fingerprint(
            {"study": "retune", "units": [u.identity() for u in unit_specs]})))
        stored_before = len(store)
        session.warm_up(s.engine, unit_specs[0].base)
        where = session.where
        with session.client() as c:
            evaluator = DesignEvaluator(unit_specs, store, dask_unit_submitter(c, retries=s.retries),
                                        chunk_size=s.chunk_size)
            paper_records = evaluator.evaluate([config.paper_gains])[0]
            ref_design, _, _, _ = score_design(config, unit_specs, paper_records, None, index=0, generation=0,
                                               gains=config.paper_gains)
            reference = {cond.name: cond.max_error_after_transient_deg for cond in ref_design.conditions}
            generation = [0]

            def score(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                batch = [dict(config.paper_gains) if np.array_equal(q, paper_q) else space.values(q) for q in Q]
                records = evaluator.evaluate(batch)
                F, G = [], []
                for values, recs in zip(batch, records):
                    d, pts, f, g = score_design(config, unit_specs, recs, reference, index=len(designs),
                                                generation=generation[0], gains=values)
                    designs.append(d)
                    points_of[d.index] = pts
                    per = [_unit_cpu(r) for r in recs.values()]
                    cpu.append(float(sum(per)))
                    for u in unit_specs:
                        unit_cpu[u.kind].append(_unit_cpu(recs[u.name]))
                    F.append(f)
                    G.append(g)
                feasible = sum(d.feasible for d in designs)
                best_alpha = max(d.disk_alpha_io_worst for d in designs)
                note(progress, f"kkv: generation {generation[0]}: {len(designs)} designs scored, {feasible} meet "
                                f"every constraint; best worst-case alpha {fmt(best_alpha, 3)}")
                generation[0] += 1
                return np.asarray(F), np.asarray(G)

            nsga2(score, space.dimension, n_obj=2, n_constr=3, population=population, generations=generations,
                  seed=s.seed, start_points=[paper_q])
            new_units = evaluator.new
            front = pareto_front(designs)
            best = best_compromise(designs)
            designs = [dataclasses.replace(d, on_front=d.index in front) for d in designs]
            paper_design = designs[0]
            best_design = designs[best] if best is not None else None
            best_points = points_of[best] if best is not None else []
            binding = bindings(config, designs, paper_design, best_design, best_points)
            rerun_rows: tuple[RerunRow, ...] = ()
            rerun_gains: dict[str, float] = {}
            t_rerun = time.perf_counter()
            if s.rerun.enabled and best_design is not None:
                from .rerun import rerun_studies

                # the other studies run on this study's cluster (no second cluster is started)
                rerun_gains = dict(best_design.gains)
                rerun_rows = tuple(rerun_studies(config, rerun_gains, quick=quick or s.rerun.quick, progress=progress,
                                                 client=c, quick_short=quick))
    t_rerun = time.perf_counter() - t_rerun
    m = config.margins
    _, _, n, nq = m.frequency
    info = StudyInfo(
        title=s.title, source=config.source, margins_source=m.source, paper_source=config.paper.source, quick=quick,
        seed=s.seed, engine=s.engine, t_final=float(unit_specs[0].base.t_final),
        transient_s=config.paper.transient_s, tracking_factor=s.tracking_factor, thresholds=dict(m.thresholds),
        nominal_deg=tuple(m.nominal_deg), envelope_map=s.envelope_map,
        envelope_deg=tuple(tuple(r) for r in (config.quick_envelope if quick else config.envelope)),
        frequency_points=nq if quick else n, population=population, generations=generations, store=spath.name,
        settings=to_jsonable(s.to_dict()))
    gains = tuple(GainInfo(parameter=g.parameter, unit=gain_meta(g.parameter)["unit"], lo=g.lo, hi=g.hi,
                           scale=g.scale, paper=config.paper_gains[g.parameter]) for g in config.gains)
    prov = provenance(config.raw)
    prov["packages"] = {**prov["packages"], "pymoo": _version("pymoo")}
    return RetuneResult(
        study=info, provenance=Provenance.of(prov, engine=info.engine), gains=gains, designs=tuple(designs),
        paper=0, front=tuple(front), best=best, all_met=any(d.feasible for d in designs), binding=tuple(binding),
        paper_points=tuple(points_of[0]), best_points=tuple(best_points), rerun=rerun_rows, rerun_gains=rerun_gains,
        run_info=RunInfo(new_units=new_units, stored_units=stored_before, elapsed_s=time.perf_counter() - t0,
                         design_cpu_s_mean=float(np.mean(cpu)) if cpu else 0.0,
                         unit_cpu_s={k: float(np.mean(v)) if v else 0.0 for k, v in unit_cpu.items()},
                         rerun_s=t_rerun, scheduler=where))


def _version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "not installed"


def summary_lines(result: RetuneResult) -> list[str]:
    """The console's lines after a run: designs, feasibility, the best compromise, timings."""
    lines = [f"  {len(result.designs)} designs scored; {sum(d.feasible for d in result.designs)} meet every "
             f"constraint; Pareto front of {len(result.front)}"]
    p = result.design(result.paper)
    lines.append(f"  paper gains: {p.criteria_met}/{p.criteria_total} criteria, worst alpha_io "
                 f"{fmt(p.disk_alpha_io_worst, 3)}, error {fmt(p.max_error_after_transient_deg, 3)} deg")
    if result.best is not None:
        b = result.design(result.best)
        lines.append(f"  best compromise (design {b.index}): {b.criteria_met}/{b.criteria_total} criteria, worst "
                     f"alpha_io {fmt(b.disk_alpha_io_worst, 3)}, error {fmt(b.max_error_after_transient_deg, 3)} deg, "
                     + ", ".join(f"{k} = {fmt(v, 4)}" for k, v in b.gains.items()))
    info = result.run_info
    if info is not None:
        lines.append(f"  one design evaluation: {fmt(info.design_cpu_s_mean, 3)} s of worker time on average "
                     f"(simulation {fmt(info.unit_cpu_s.get('sim', 0.0), 3)} s, margin point "
                     f"{fmt(info.unit_cpu_s.get('margins', 0.0), 3)} s each)")
        lines.append(f"  {info.new_units} new units ({info.stored_units} were in the store); {info.elapsed_s:.1f} s "
                     f"in all (re-runs {info.rerun_s:.1f} s) on {info.scheduler}")
    return lines


def render(result: RetuneResult, path: str | Path) -> Path:
    """Write the study's PDF report to ``path`` (atomically): :func:`.report.render`."""
    from .report import render as render_report

    return render_report(result, path)


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(load_takes_directory=True, run_takes_output_dir=True, run_takes_scheduler=True,
                   store_names=store_names, summary_lines=summary_lines)
