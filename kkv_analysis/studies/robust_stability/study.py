"""Study: robust stability of the KKV loop over the Monte Carlo uncertainty box, with proven and verified bounds.

At each operating point (the margins study's nominal attitude and points of its envelope map) the loop of
Ning, Liu, Wang and Luo (2023) is trimmed and linearised, and its dependence on the Monte Carlo study's
box is built as an LFT family (:mod:`kkv_analysis.linear.kkv_uncertain`): the parameters the Jacobian
depends on affinely and exactly are real scalars; so are the trim-coupled ones in the input-scaled coordinates
(:func:`~kkv_analysis.linear.kkv_uncertain.whole_box_family`), with the remainder one complex block bounded on
sampled members (where that block allows no bound, the trim-coupled deviation as one complex block instead:
:func:`_box_family`). Then

* ``lower``: :func:`kkv_analysis.linear.robust_stability` of that family (a mixed-mu upper bound over every
  frequency, verified independently): every member of the LFT family with ``|delta_i| <= lower`` is stable.
  It is checked to cover the KKV loop at that scale (the remainder, or the trim-coupled deviation, measured on
  the box scaled by ``lower`` must lie inside the block scaled by it). The exact sub-box (the trim-coupled parameters
  nominal) is analysed too: its bound rests on the linearisation only;
* ``upper``: the smallest scale of a member whose own nonlinear loop, re-trimmed and re-linearised, has a
  pole in the right half plane (:func:`kkv_analysis.linear.kkv_members.destabilising_member`); the LFT's
  own destabilising member of the exact sub-box is re-verified the same way;
* the worst-case disk margins at the plant input and output (:func:`kkv_analysis.linear.worst_case_disk_margin`);
* at the nominal point, the destabilising member's nonlinear time response (compiled engine).

Points run on dask as the margins study's do (:mod:`..cluster_study`: a local cluster of ``[study].workers``
processes by default, ``kkv run ... --scheduler ADDR``), the nominal point in this process; with an output
directory each point's result is committed to ``<study>.sqlite`` (``<study>-quick.sqlite``) as it arrives,
keyed by its reference attitude and settings, so an interrupted run resumes. ``--quick``: the nominal
point only, a small deviation design.

Study file keys (``studies/robust_stability.toml``): ``[study]``, the fields of
:class:`~.config.RobustStabilitySettings`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError, ParameterError, SimulationError, SimulationTypeError
from ...evidence import weakest
from ...linear.kkv_members import MemberCheck, destabilising_member, eigenvalue_sensitivity, verify_member
from ...linear.kkv_uncertain import (
    ParameterRange, ParametricModel, block_tolerance, closed_loop_family, kept_states, loop_families,
    RECIPROCAL, member_linearisation, member_scenario, parametric_model, physical_values, scaled_value,
    whole_box_coverage, whole_box_family,
)
from ...linear.trim import TrimError
from ...montecarlo.search import Box
from ...parameters import from_mapping, shown
from ...report import provenance
from ...report.jsonio import dumps, to_jsonable
from ...report.typed import Evidence, from_jsonable
from ...scenario import Scenario
from ..common import read_toml
from ..cluster_study import PointStore, run_nominal_and_points, store_file, store_files
from ..protocol import StudyHooks
from .config import RobustStabilitySettings
from ..time_limit import call_with_time_limit
from .result import (
    BoundRecord, DiskRecord, FamilyRecord, MemberRecord, ParameterRecord, PointResult, Provenance,
    RobustnessVerdict, RobustStabilityResult, RunInfo, StudyInfo, TimeResponse,
)

__all__ = ["RESULT_TYPE", "RobustStabilityConfig", "RobustStabilityResult", "analyse_point", "load", "render", "run",
           "store_names", "summary_lines", "box_parameters"]

RESULT_TYPE = RobustStabilityResult
#: The simulation engine of the members' nonlinear time responses (recorded in the result's provenance).
RESPONSE_ENGINE = "compiled"
_TOP_KEYS = {"study"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(RobustStabilitySettings)}
_ATTITUDE = {"reference.pitch_deg": 0, "reference.yaw_deg": 1, "reference.roll_deg": 2}


@dataclass(frozen=True)
class RobustStabilityConfig:
    """Validated content of a robust-stability study file, with the box and the points it reads."""

    settings: RobustStabilitySettings
    base: Scenario
    parameters: tuple[ParameterRange, ...]
    points: tuple[tuple[str, tuple[float, float, float]], ...]
    source: str
    monte_carlo_source: str
    margins_source: str
    raw: bytes = b""

    @property
    def title(self) -> str:
        return self.settings.title


def box_parameters(distributions, normal_k: float = 3.0) -> tuple[ParameterRange, ...]:
    """The Monte Carlo box (:class:`~kkv_analysis.montecarlo.search.Box`) as physical parameter ranges.

    Raises
    ------
    ConfigError
        A ``shared = true`` entry (one draw for several elements is not one scalar of the scenario).
    """
    box = Box(tuple(distributions), normal_k)
    by = {d.path: d for d in distributions}
    out = []
    for c in box.coordinates:
        d = by[c.path]
        if len(c.elements) != 1:
            raise ConfigError(f"distributions.{c.path}: a shared entry is one draw for {len(c.elements)} elements; "
                              "the robust-stability study needs one scalar per element (shared = false)")
        k = c.elements[0]
        nominal = float(np.asarray(d.nominal, dtype=float).ravel()[k])

        def value(x: float) -> float:
            return nominal + x if d.mode == "add" else nominal * x if d.mode == "scale" else x

        lo, hi = sorted((value(c.lo[0]), value(c.hi[0])))
        out.append(ParameterRange(c.name, value(c.nominal[0]), lo, hi, c.unit))
    return tuple(out)


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"", directory: str | Path | None = None
         ) -> RobustStabilityConfig:
    """Validate a parsed study file and read the Monte Carlo and margins study files it names."""
    from ..margins.study import load as load_margins
    from ..monte_carlo.study import load as load_monte_carlo

    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{source}: a study file is a table; got {shown(mapping)}")
    unknown = sorted(set(mapping) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown key '{unknown[0]}'; expected one of: {', '.join(sorted(_TOP_KEYS))}")
    settings = from_mapping(RobustStabilitySettings, mapping.get("study", {}), source=source, prefix="study")
    here = Path(directory) if directory is not None else Path(".")
    mc_path, mg_path = here / settings.monte_carlo, here / settings.margins
    for key, p in (("study.monte_carlo", mc_path), ("study.margins", mg_path)):
        if not p.is_file():
            raise ConfigError(f"{source}: {key} = {str(p)!r} is not a file (paths are relative to the study file)")
    mc = load_monte_carlo(read_toml(mc_path), mc_path.name, mc_path.read_bytes())
    mg = load_margins(read_toml(mg_path), mg_path.name, mg_path.read_bytes())
    points = [("nominal", tuple(float(a) for a in mg.nominal_deg))]
    if settings.envelope_points != "none":
        emap = next((m for m in mg.maps if m.name == settings.envelope_map), None)
        if emap is None:
            raise ConfigError(f"{source}: study.envelope_map = {settings.envelope_map!r} is not a [[maps]] entry of "
                              f"{mg_path.name}; its maps are {[m.name for m in mg.maps]}")
        if emap.x_parameter not in _ATTITUDE or emap.y_parameter not in _ATTITUDE:
            raise ConfigError(f"{source}: the map {emap.name!r} of {mg_path.name} varies {emap.x_parameter} and "
                              f"{emap.y_parameter}; the robust-stability study needs attitude parameters "
                              f"({sorted(_ATTITUDE)})")
        nx, ny = len(emap.x_values), len(emap.y_values)
        cells = ([(i, j) for i in (0, nx - 1) for j in (0, ny - 1)] if settings.envelope_points == "corners"
                 else [(i, j) for i in range(nx) for j in range(ny)])
        for i, j in cells:
            ref = list(points[0][1])
            ref[_ATTITUDE[emap.x_parameter]] = float(emap.x_values[i])
            ref[_ATTITUDE[emap.y_parameter]] = float(emap.y_values[j])
            points.append((f"{emap.name} ({emap.x_values[i]:g}, {emap.y_values[j]:g})", tuple(ref)))
    params = box_parameters(mc.distributions, settings.normal_k)
    return RobustStabilityConfig(settings, mc.base, params, tuple(points), source, mc_path.name, mg_path.name, raw)


# --------------------------------------------------------------------------- one point


@dataclass(frozen=True)
class PointOptions:
    """How one point is analysed (from the settings, ``--quick`` applied)."""

    disturbance: str
    vertices: int
    interior: int
    seed: int
    iterations: int
    bisections: int
    max_scale: float
    disk: bool
    lmi_time_limit_s: float

    @classmethod
    def of(cls, s: RobustStabilitySettings, quick: bool) -> PointOptions:
        return cls(s.disturbance, s.quick_vertices if quick else s.vertices, s.quick_interior if quick else s.interior,
                   s.seed, s.search_iterations, s.search_bisections, s.max_scale, s.disk,
                   s.quick_lmi_time_limit_s if quick else s.lmi_time_limit_s)


def _member_record(m: MemberCheck | None, sensitivity: Mapping[str, float] | None = None) -> MemberRecord | None:
    if m is None:
        return None
    sens = dict(sorted((sensitivity or {}).items(), key=lambda kv: -abs(kv[1]))[:6])
    return MemberRecord(float(m.scale), dict(m.values), dict(m.deltas), float(m.max_real_pole), float(m.frequency),
                        m.diagnosis, sens)


def _family_record(model: ParametricModel, support: dict | None, route: str = "complex_block",
                   channels: tuple[int, int] = (0, 0)) -> FamilyRecord:
    ev = model.evidence()
    scaled = route == "input_scaled"
    if support and scaled:
        bt = block_tolerance(model, deviation=support["remainder"], keep=support["keep"])
    else:
        bt = block_tolerance(model) if support else {"tolerance": math.nan, "frequency": math.nan, "scale": math.nan}
    rem_max = float(support["remainder_max"]) if scaled else float(ev["remainder_max"])
    growth = float(model.S_remainder_growth) if scaled else float(model.remainder_growth)
    return FamilyRecord(
        states=int(model.A0.shape[0]),
        lft_states=int(support["lft_states"]) if scaled else int(kept_states(model, bool(support)).size),
        parameters=tuple(ParameterRecord(p.name, p.unit, p.nominal, p.lo, p.hi, model.kinds[p.name])
                         for p in model.parameters),
        left_out=dict(model.left_out), affinity_defect=float(model.affinity_defect),
        remainder_samples=int(model.S_samples[0] if scaled else model.remainder_samples),
        remainder_vertices=int(model.S_samples[1] if scaled else model.remainder_vertices),
        remainder_growth=growth, remainder_max=rem_max,
        coupled_max=float(np.max(model.A_coupled)) if model.A_coupled.size else 0.0,
        block_rows=int(support["rows"]) if support else 0, block_cols=int(support["cols"]) if support else 0,
        block_bound=float(support["bound"]) if support else 0.0, block_tolerance=float(bt["tolerance"]),
        block_tolerance_frequency=float(bt["frequency"]), block_scale_limit=float(bt["scale"]),
        coverage_grade=model.coverage_grade,
        nominal_max_real_pole=float(model.nominal_max_real_pole), evaluations=int(model.evaluations),
        box_route=route, box_channels=(int(channels[0]), int(channels[1])),
        reciprocal=tuple(p.name for p in model.parameters if scaled and model.kinds[p.name] == "trim_coupled"
                         and p.name.startswith(RECIPROCAL)),
    )


def _bound_record(rs: Any, family: str, grade: str) -> BoundRecord:
    return BoundRecord(
        family=family, lower=float(rs.lower), upper=float(rs.upper), critical_frequency=float(rs.critical_frequency),
        status=str(rs.status), method=str(rs.method), destabilising={k: float(v) for k, v in rs.destabilising.items()},
        verification=to_jsonable(rs.verification),
        mu_intervals=tuple((float(iv.lo), float(iv.hi), float(iv.beta)) for iv in getattr(rs, "intervals", ())),
        mu_lower_points=tuple((float(w), float(m)) for w, m in getattr(rs, "mu_lower_points", ())), grade=grade)


def _failed_bound(family: str, exc: BaseException) -> BoundRecord:
    return BoundRecord(family, math.nan, math.nan, math.nan, "not_analysed", "", {}, {}, (), (), "not_checkable",
                       error=f"{type(exc).__name__}: {exc}")


def coupled_deviation_norm(model: ParametricModel, base: Scenario, scale: float, support: dict, *,
                           samples: int, seed: int) -> float:
    """``||R_sub(scale)||_2``: the trim-coupled deviation measured on the box scaled by ``scale`` (vertices and
    interior points of the trim-coupled sub-box, seeded) on the complex block's support, the coverage check
    of a lower bound below 1 (module docstring)."""
    from ...linear.kkv_uncertain import SUPPORT_RTOL

    coupled = [p for p in model.parameters if model.kinds[p.name] == "trim_coupled"]
    rng = np.random.default_rng(seed)
    R = np.zeros_like(model.A0)
    design = np.vstack([rng.choice([-1.0, 1.0], size=(samples, len(coupled))),
                        rng.uniform(-1.0, 1.0, size=(samples, len(coupled)))]) * scale
    for row in design:
        mem = member_linearisation(base, {p.name: scaled_value(p, float(d)) for p, d in zip(coupled, row)},
                                   reference_deg=model.reference_deg, disturbance=model.disturbance, loops=False)
        R = np.maximum(R, np.abs(mem.A - model.A0))
    k = kept_states(model, True)  # the LFT's states (closed_loop_family): the block's support is in them
    A0, C, R = (M[np.ix_(k, k)] for M in (model.A0, model.A_coupled, R))
    keep = C > SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0)
    rows, cols = np.flatnonzero(keep.any(axis=1)), np.flatnonzero(keep.any(axis=0))
    outside = R.copy()
    outside[np.ix_(rows, cols)] = 0.0
    if np.any(outside > SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0)):
        return math.inf  # a deviation off the block's support: the block does not cover it
    return float(np.linalg.norm(R[np.ix_(rows, cols)], 2))


def member_disk_alpha(model: ParametricModel, base: Scenario, values: Mapping[str, float], loop: str) -> float:
    """The balanced multi-loop disk margin of a member's own re-trimmed, re-linearised loop at ``loop``."""
    from ...linear.disk import disk_margins_mimo
    from ...linear.loops import input_loop, output_loop

    mem = member_linearisation(base, values, reference_deg=model.reference_deg, disturbance=model.disturbance)
    L = input_loop(mem.P, mem.K) if loop == "input" else output_loop(mem.P, mem.K)
    return float(disk_margins_mimo(L, [0.0])[0].alpha)


def _disk(model: ParametricModel, base: Scenario, opts: PointOptions, label: str) -> tuple[DiskRecord, ...]:
    """Worst-case disk margins at the plant input and output (:func:`kkv_analysis.linear.worst_case_disk_margin`
    of :func:`~kkv_analysis.linear.kkv_uncertain.loop_families`, under the study's time limit), the worst member
    re-trimmed and re-linearised."""
    from ...linear import worst_case_disk_margin

    out = []
    fams = loop_families(model, coupled=True)
    grade = weakest(["proven", model.coverage_grade])
    for loop in ("input", "output"):
        nominal_alpha = member_disk_alpha(model, base, {}, loop)
        try:
            fam = fams[loop]
            wc = call_with_time_limit(lambda: worst_case_disk_margin(fam, sigma=0.0,
                                                                     time_limit_s=_INNER * opts.lmi_time_limit_s),
                                      opts.lmi_time_limit_s, f"worst_case_disk_margin at the plant {loop} at {label}")
        except (ParameterError, SimulationError, ValueError, TrimError) as exc:
            out.append(DiskRecord(loop, "box", math.nan, math.nan, math.nan, nominal_alpha, math.nan, {},
                                  "not_analysed", "", "not_checkable", error=f"{type(exc).__name__}: {exc}"))
            continue
        worst = {k: float(v) for k, v in wc.worst_member.items()}
        try:
            member_alpha = member_disk_alpha(model, base, worst, loop)
        except (TrimError, ParameterError):
            member_alpha = math.nan
        out.append(DiskRecord(
            loop=loop, family="box", lower=float(wc.lower), worst_alpha=float(wc.worst_alpha),
            member_alpha=member_alpha, nominal_alpha=nominal_alpha, critical_frequency=float(wc.critical_frequency),
            worst_member=worst, status=str(wc.status), method=str(wc.method), grade=grade))
    return tuple(out)


#: The analyses' internal time limit, as a multiple of the study's kill limit: beyond it, so that the kill
#: (a named "not obtained") and never the internal clock (a load-dependent partial result) ends an overrun.
_INNER = 10.0


def bounded_robust_stability(usys: Any, family: str, grade: str, limit_s: float, label: str) -> BoundRecord:
    """:func:`kkv_analysis.linear.robust_stability` of ``usys`` within ``limit_s`` seconds of wall time
    (:func:`~..time_limit.call_with_time_limit`: a child process, killed when it overruns); a failure or an
    overrun is a :class:`BoundRecord` with its named error, never a hang.

    The wall clock never decides a number: the analysis runs to its own deterministic budget (LMI solves and
    interval halvings; its internal clock is set :data:`_INNER` times past the kill, so it never cuts a
    refinement short), and an overrun is recorded only as "not obtained within the limit". So a result is
    the same run to run and under any load, unless an analysis finishes within a hair of the limit."""
    from ...linear import robust_stability

    try:
        rs = call_with_time_limit(lambda: robust_stability(usys, time_limit_s=_INNER * limit_s), limit_s,
                                  f"robust_stability of the {family} family at {label}")
        return _bound_record(rs, family, grade)
    except (ParameterError, SimulationError, ValueError) as exc:
        return _failed_bound(family, exc)


#: BLAS threads of one point's analysis: a point is the unit of work of one core (a dask worker per core, or
#: this process), and its matrices are small (46 states): a threaded BLAS only synchronises threads there, which
#: on a loaded machine made a 47 x 47 SVD about ten times slower than on one thread.
POINT_BLAS_THREADS = 1


def analyse_point(job: tuple) -> PointResult:
    """One operating point (top level, so that a dask worker can run it; module docstring), with BLAS limited
    to :data:`POINT_BLAS_THREADS` threads (threadpoolctl) while it runs."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=POINT_BLAS_THREADS, user_api="blas"):
        return _analyse_point(job)


def _box_family(model: ParametricModel) -> tuple[Any, dict | None, str]:
    """The whole box's LFT: the input-scaled one (:func:`~kkv_analysis.linear.kkv_uncertain.whole_box_family`)
    when its remainder block can allow a bound at all, else the trim-coupled deviation as one complex block.

    The remainder block covers the remainder only from the scale ``min_scale`` up (its bound is the measured
    one over ``min_scale``), and the nominal loop tolerates the block only up to the scale ``tolerance /
    bound`` (small gain on a frequency grid, which over-estimates the supremum's reciprocal: the true limit is
    at most this). When that limit is below ``min_scale`` no bound can be proven from it, and the certificate
    (tens of CPU seconds for a family of 56 states) is not attempted: at the envelope's rolled points the
    unmodelled state's trim ``eta* = b theta psi gamma / a_eta`` couples ``a_eta`` and ``c_eta`` as a product,
    which the input scaling does not remove. Returns ``(family, support, route)``."""
    try:
        usys, support = whole_box_family(model)
    except ParameterError:
        usys, support = closed_loop_family(model, coupled=True)
        return usys, support, "complex_block"
    if support["rows"]:
        limit = block_tolerance(model, deviation=support["remainder"], keep=support["keep"])["scale"]
        if not limit >= support["min_scale"]:
            usys, support = closed_loop_family(model, coupled=True)
            return usys, support, "complex_block"
    return usys, support, "input_scaled"


def _analyse_point(job: tuple) -> PointResult:
    base, params, label, ref, opts = job
    t0 = time.perf_counter()
    empty = dict(family=None, box=None, exact=None, member=None, stable_below=None, disk=(), lower=math.nan,
                 upper=math.nan, grades={}, search_evaluations=0)
    try:
        model = parametric_model(base, params, reference_deg=ref, disturbance=opts.disturbance,
                                 vertices=opts.vertices, interior=opts.interior, seed=opts.seed)
    except TrimError as exc:
        return PointResult(label, tuple(ref), "trim_failed", str(exc), **empty)
    if not model.nominal_max_real_pole < 0.0:
        fam = _family_record(model, None)
        return PointResult(label, tuple(ref), "nominal_unstable",
                           f"the nominal linearised loop has a pole with real part {model.nominal_max_real_pole:.4g} "
                           "1/s >= 0: no stability margin", **{**empty, "family": fam})
    usys_box, support, route = _box_family(model)
    usys_exact, _ = closed_loop_family(model, coupled=False)
    fam = _family_record(model, support, route, usys_box.nchannels)
    grade_box = weakest(["proven", model.coverage_grade])
    grade_exact = weakest(["proven", model.restricted(model.exact).coverage_grade])
    box = bounded_robust_stability(usys_box, "box", grade_box, opts.lmi_time_limit_s, label)
    if support and math.isfinite(box.lower) and 0 < box.lower < 1:
        samples = max(opts.vertices // 2, 2)
        if route == "input_scaled":
            check = whole_box_coverage(model, base, box.lower, support, samples=samples, seed=opts.seed + 1)
        else:
            dev = coupled_deviation_norm(model, base, box.lower, support, samples=samples, seed=opts.seed + 1)
            check = {"scale": box.lower, "deviation_norm": dev, "block_bound_at_scale": box.lower * support["bound"],
                     "holds": bool(dev <= box.lower * support["bound"])}
        ver = dict(box.verification) if isinstance(box.verification, dict) else {"lft": box.verification}
        ver["kkv_coverage_at_lower"] = check
        box = dataclasses.replace(box, verification=to_jsonable(ver))
    exact = bounded_robust_stability(usys_exact, "exact", grade_exact, opts.lmi_time_limit_s, label)
    search = destabilising_member(model, base, max_scale=opts.max_scale, iterations=opts.iterations,
                                  bisections=opts.bisections)
    member, sens = search.member, None
    if member is not None:
        mem = member_linearisation(base, member.values, reference_deg=ref, disturbance=opts.disturbance, loops=False)
        sens = eigenvalue_sensitivity(model, mem.A, member.deltas, scaled_value)
    if exact.destabilising and math.isfinite(exact.upper):
        by = {p.name: p for p in model.parameters}
        lft_member = verify_member(model, base, {k: by[k].ureal.delta(v) for k, v in exact.destabilising.items()
                                                 if k in by})
        ver = dict(exact.verification) if isinstance(exact.verification, dict) else {"lft": exact.verification}
        ver["kkv_member"] = {"scale": lft_member.scale, "max_real_pole": lft_member.max_real_pole,
                             "frequency": lft_member.frequency, "unstable": lft_member.unstable,
                             "diagnosis": lft_member.diagnosis}
        # kept in its JSON form (NaN as "nan"), as every verification record, so the result equals its round trip
        exact = dataclasses.replace(exact, verification=to_jsonable(ver))
        if lft_member.unstable and (member is None or lft_member.scale < member.scale):
            member = lft_member
    if route == "input_scaled" and box.destabilising and math.isfinite(box.upper):
        by = {p.name: p for p in model.parameters}
        phys = physical_values(model, box.destabilising)
        box_member = verify_member(model, base, {k: by[k].ureal.delta(v) for k, v in phys.items() if k in by})
        ver = dict(box.verification) if isinstance(box.verification, dict) else {"lft": box.verification}
        ver["kkv_member"] = {"scale": box_member.scale, "max_real_pole": box_member.max_real_pole,
                             "frequency": box_member.frequency, "unstable": box_member.unstable,
                             "diagnosis": box_member.diagnosis}
        box = dataclasses.replace(box, verification=to_jsonable(ver))
        if box_member.unstable and (member is None or box_member.scale < member.scale):
            member = box_member
    disk = _disk(model, base, opts, label) if opts.disk else ()
    upper = float(member.scale) if member is not None else math.inf
    grades = {"lower": box.grade, "lower_exact": exact.grade,
              "upper": "counterexample" if member is not None else "searched"}
    return PointResult(label, tuple(ref), "analysed", "", fam, box, exact, _member_record(member, sens),
                       _member_record(search.stable_below), disk,
                       float(box.lower) if math.isfinite(box.lower) else math.nan, upper, grades,
                       int(search.evaluations))


# --------------------------------------------------------------------------- time responses


def member_response(base: Scenario, values: Mapping[str, float], ref, label: str, scale: float, *,
                    disturbance: str, t_final: float, window_s: float) -> TimeResponse:
    """The member's nonlinear loop (its trim scenario, started 0.5 deg off in pitch) on the compiled engine, as
    peak envelopes per window (:class:`~.result.TimeResponse`)."""
    from ...simulation import simulate

    mem = member_linearisation(base, values, reference_deg=ref, disturbance=disturbance, loops=False)
    pole = complex(np.linalg.eigvals(mem.A)[np.argmax(np.linalg.eigvals(mem.A).real)])
    sc = member_scenario(base, values, reference_deg=ref, disturbance=disturbance)
    start = (ref[0] + 0.5, ref[1], ref[2])
    sc = dataclasses.replace(sc, t_final=float(t_final), initial=dataclasses.replace(sc.initial, xi_deg=start))
    res = simulate(sc, engine=RESPONSE_ENGINE)
    t = np.asarray(res.t)
    err = np.max(np.abs(np.stack([res.state(f"observer_omega_hat[{i}]") - res.state(f"plant_omega[{i}]")
                                  for i in range(3)])), axis=0)
    att = np.degrees(np.max(np.abs(np.stack([res.state(f"plant_xi[{i}]") - math.radians(ref[i])
                                             for i in range(3)])), axis=0))
    edges = np.arange(window_s, t[-1] + 1e-9, window_s)
    ts, pe, pa = [], [], []
    for e in edges:
        sel = (t > e - window_s) & (t <= e)
        if np.any(sel):
            ts.append(float(e))
            pe.append(float(err[sel].max()))
            pa.append(float(att[sel].max()))
    return TimeResponse(label, float(scale), float(pole.real), float(abs(pole.imag)), float(window_s), tuple(ts),
                        tuple(pe), tuple(pa), res.outcome)


def _responses(config: RobustStabilityConfig, nominal: PointResult, quick: bool) -> tuple[TimeResponse, ...]:
    s = config.settings
    ref = nominal.reference_deg
    t_final = min(s.response_t_final, 30.0) if quick else s.response_t_final
    kw = dict(disturbance=s.disturbance, t_final=t_final, window_s=s.response_window_s)
    out = [member_response(config.base, {}, ref, "nominal", 0.0, **kw)]
    m = nominal.member
    if m is not None and m.scale > 0:
        out.append(member_response(config.base, m.values, ref, f"destabilising member (scale {m.scale:.3g})",
                                   m.scale, **kw))
        if m.scale < 1.0:
            by = {p.name: p for p in config.parameters}
            at_one = {n: scaled_value(by[n], d / m.scale) for n, d in m.deltas.items()}
            try:
                out.append(member_response(config.base, at_one, ref, "the same direction at scale 1", 1.0, **kw))
            except (TrimError, ParameterError):
                pass  # not a member (a value beyond its domain) or no trim at scale 1: no response to show
    return tuple(out)


# --------------------------------------------------------------------------- the verdict


def verdict_of(points: list[PointResult]) -> RobustnessVerdict:
    """The answer to the robustness claim from every point (the deciding point: the least upper bound)."""
    from ...report import fmt

    analysed = [p for p in points if p.status == "analysed"]
    bad = [p for p in points if p.status == "nominal_unstable"]
    ev = tuple(Evidence("robust_stability", p.label,
                        f"lower bound {fmt(100 * p.lower, 3)} % ({p.grades.get('lower', '')}), destabilising member at "
                        f"{fmt(100 * p.upper, 3)} % of the box ({p.grades.get('upper', '')})")
               for p in analysed)
    if bad:
        return RobustnessVerdict("refuted", "", "counterexample",
                                 f"The nominal linearised loop is unstable at {bad[0].label}: {bad[0].diagnosis}.", ev)
    if not analysed:
        return RobustnessVerdict("not checkable", "", "not_checkable", "No operating point could be analysed.", ev)
    worst = min(analysed, key=lambda p: p.upper)
    lows = [p.lower for p in analysed if math.isfinite(p.lower)]
    low = min(lows) if lows else math.nan
    exact_lows = [p.exact.lower for p in analysed if p.exact is not None and math.isfinite(p.exact.lower)
                  and p.exact.lower > 0]
    sub = (f"; with the trim-coupled parameters at nominal, every member of {fmt(100 * min(exact_lows), 3)} % of the "
           f"exact sub-box is proven stable at every analysed point ({analysed[0].grades.get('lower_exact', '')}: a "
           "quadratic-stability certificate checked in exact rationals, on the finite-difference linearisation)"
           if exact_lows and len(exact_lows) == len(analysed) else "")
    if worst.upper <= 1.0:
        low_grade = weakest([p.grades["lower"] for p in analysed if "lower" in p.grades] or ["not_checkable"])
        proven = (f"every member within {fmt(100 * low, 3)} % is proven stable for the linearised family "
                  f"(grade {low_grade})"
                  if math.isfinite(low) else "no proven lower bound was obtained for the whole box" + sub)
        return RobustnessVerdict(
            "not supported", "", "counterexample",
            f"A member of the box at {fmt(100 * worst.upper, 3)} % of its size about the nominal is unstable at "
            f"{worst.label} (its own re-trimmed linearisation has a pole at {fmt(worst.member.max_real_pole, 3)} 1/s, "
            f"{fmt(worst.member.frequency, 4)} rad/s); {proven}.", ev)
    if math.isfinite(low) and low >= 1.0:
        grade = weakest([p.grades["lower"] for p in analysed])
        return RobustnessVerdict("supported", "", grade,
                                 f"Every member of the box is stable at every analysed point (least lower bound "
                                 f"{fmt(100 * low, 3)} % of the box).", ev)
    grade = weakest([p.grades["lower"] for p in analysed if "lower" in p.grades] or ["not_checkable"])
    return RobustnessVerdict("supported only in", f"{fmt(100 * low, 3)} % of the box", grade,
                             f"Stability is proven over {fmt(100 * low, 3)} % of the box; no unstable member was found "
                             f"up to {fmt(100 * worst.upper, 3)} %.", ev)


# --------------------------------------------------------------------------- run


def store_path(config: RobustStabilityConfig, output_dir: str | Path, *, quick: bool = False) -> Path:
    """``<output_dir>/<study>.sqlite`` (``-quick`` for ``--quick``): the resumable store."""
    return store_file(config.source, output_dir, quick=quick)


def store_names(config: RobustStabilityConfig) -> list[str]:
    """The store files this study keeps in the output directory (full and --quick)."""
    return store_files(config.source)


def point_key(config: RobustStabilityConfig, ref, opts: PointOptions) -> str:
    """SHA-256 of what fixes a point's result: the scenario, the box, the attitude and the options."""
    text = dumps({"scenario": config.base.to_dict(), "box": [dataclasses.asdict(p) for p in config.parameters],
                  "reference_deg": [float(v) for v in ref], "options": dataclasses.asdict(opts)})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _encode(index: int, key: str, p: PointResult) -> dict[str, Any]:
    return {"index": int(index), "outcome": p.status, "key": key, "point": json.dumps(to_jsonable(p), allow_nan=False)}


def _decode(record: Mapping[str, Any]) -> PointResult:
    return from_jsonable(PointResult, json.loads(record["point"]), "$.point")


def run(config: RobustStabilityConfig, *, quick: bool = False, progress: Any = None, scheduler: str | None = None,
        output_dir: str | Path | None = None) -> RobustStabilityResult:
    """Every point (module docstring), the nominal one in this process with its time responses."""
    if not isinstance(config, RobustStabilityConfig):
        raise SimulationTypeError(f"robust_stability.run: config must be a RobustStabilityConfig (from load); "
                                  f"got {type(config).__name__}")
    t0 = time.perf_counter()
    s = config.settings
    opts = PointOptions.of(s, quick)
    points = config.points[:1] if quick else config.points
    jobs = [(config.base, config.parameters, label, ref, opts) for label, ref in points]
    labels = [label for label, _ in points]
    keys = [point_key(config, ref, opts) for _, ref in points]
    store = None if output_dir is None else PointStore(
        path=store_path(config, output_dir, quick=quick), identity={"study": "robust_stability", "points": keys},
        source=config.source, required=("key", "point"), keys=keys, encode=_encode, decode=_decode)
    done = run_nominal_and_points(analyse_point, jobs, labels, workers=s.workers, progress=progress,
                                  scheduler=scheduler, store=store)  # the scheduler address is checked first
    nominal, rest, resumed, t_nominal = done.nominal, done.rest, done.resumed, done.nominal_s
    responses = _responses(config, nominal, quick)
    all_points = [nominal, *rest]
    info = StudyInfo(title=s.title, source=config.source, monte_carlo_source=config.monte_carlo_source,
                     margins_source=config.margins_source, quick=quick, disturbance=s.disturbance,
                     normal_k=s.normal_k, vertices=opts.vertices, interior=opts.interior, seed=s.seed,
                     search_iterations=s.search_iterations, search_bisections=s.search_bisections,
                     response_t_final=responses[0].t[-1] if responses and responses[0].t else 0.0,
                     store=store_path(config, ".", quick=quick).name)
    return RobustStabilityResult(
        study=info, provenance=Provenance.of(provenance(config.raw), engine=RESPONSE_ENGINE if responses else ""),
        nominal=nominal, points=tuple(rest),
        responses=responses, verdict=verdict_of(all_points),
        run_info=RunInfo(resumed=resumed, analysed=len(all_points) - resumed, elapsed_s=time.perf_counter() - t0,
                         nominal_s=t_nominal))


def summary_lines(result: RobustStabilityResult) -> list[str]:
    """The console's lines after a run."""
    from ...report import fmt

    out = [f"robust stability: {result.verdict.verdict} ({result.verdict.grade}): {result.verdict.summary}"]
    for p in result.all_points():
        out.append(f"  {p.label}: {p.status}; lower {fmt(p.lower, 4)} ({p.grades.get('lower', '-')}), upper "
                   f"{fmt(p.upper, 4)} ({p.grades.get('upper', '-')}), exact sub-box lower "
                   f"{fmt(p.exact.lower, 4) if p.exact else '-'}")
    if result.run_info is not None:
        ri = result.run_info
        out.append(f"  {ri.analysed} points analysed, {ri.resumed} resumed, {ri.elapsed_s:.1f} s (nominal point "
                   f"{ri.nominal_s:.1f} s)")
    return out


def render(result: RobustStabilityResult, path: str | Path) -> Path:
    """Write the report (PDF) to ``path`` (:func:`kkv_analysis.studies.robust_stability.report.render`)."""
    from .report import render as render_report

    return render_report(result, path)


HOOKS = StudyHooks(load_takes_directory=True, run_takes_scheduler=True, run_takes_output_dir=True,
                   store_names=store_names, summary_lines=summary_lines)
