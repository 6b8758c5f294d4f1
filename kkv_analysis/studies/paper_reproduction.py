"""Study: the paper's simulation section (Sec. 4, Figs 2-7) reproduced.

Three working conditions of our own (Table 1 is lost) run the proposed
controller over 30 s; variants run the configuration exactly as printed and
each of its departures from ours on its own. The report shows figures in the
manner of Figs 2-7, a metrics table, every run's outcome, a verdict on the
claims of Sec. 4 and every reconstruction made where the paper is silent.

Study file keys (``studies/paper_reproduction.toml``):

* ``[study]``: ``kind = "paper_reproduction"``, ``title``, ``engine``
  (``"compiled"``, the default, or ``"interconnect"``, the reference model), ``quick_t_final``
  (horizon of ``--quick`` runs, s), ``transient_s`` (metrics "after the
  transient" start there, s), ``steady_error_fraction`` (the "disturbances
  well suppressed" claim is counted as supported when the error after the
  transient stays below this fraction of the band half-width).
* ``[base]``: one scenario (:class:`kkv_analysis.scenario.Scenario`).
* ``[[conditions]]`` and ``[[variants]]``: ``name``, ``description``,
  ``overrides`` (a partial scenario merged into ``[base]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ClassVar, Literal, Mapping

import numpy as np

from ..errors import ConfigError, ParameterError
from ..metrics import tracking_metrics
from ..report import fmt, provenance
from ..report.typed import Evidence, Finding, Provenance, RunDiagnosis, StudyResult, no_json
from ..scenario import Scenario, apply_overrides, scenario_from_mapping
from ..simulation import ENGINES, SimulationResult
from .reconstructions import RECONSTRUCTIONS  # noqa: F401 (re-exported: the comparison report lists them too)
from .common import (as_saved, decides_manoeuvre, check_file_names, check_keys, choice, positive, read_csv_signals, simulate_runs, slug,
                     tracking_signals, write_signals)  # noqa: F401 (write_signals: study API)

__all__ = ["RunSpec", "PaperStudyConfig", "PaperResult", "RESULT_TYPE", "load", "run", "render", "build_scenarios",
           "verdicts", "read_signals", "write_signals"]

#: The default engine: the compiled one, the fastest that gives the same answer (the full study's six runs
#: agree with the interconnect engine to 3.6e-11 deg in every metric, with the same diagnoses at the same
#: times, measured 2026-12-15; ``tests/test_engine.py`` keeps the two in agreement).
DEFAULT_ENGINE = "compiled"

_TOP_KEYS = {"study", "base", "conditions", "variants"}
_STUDY_KEYS = {"kind", "title", "quick_t_final", "transient_s", "steady_error_fraction", "engine"}
_RUN_KEYS = {"name", "description", "overrides"}


@dataclass(frozen=True)
class RunSpec:
    """One run of the study: a named scenario, a condition or a variant."""

    name: str
    description: str
    group: str  # "condition" or "variant"
    scenario: Scenario
    overrides: Mapping[str, Any]


@dataclass(frozen=True)
class PaperStudyConfig:
    """Validated content of a paper-reproduction study file."""

    title: str
    quick_t_final: float
    transient_s: float
    steady_error_fraction: float
    runs: tuple[RunSpec, ...]
    base: Scenario
    source: str
    raw: bytes = b""
    engine: str = "compiled"


def build_scenarios(mapping: Mapping[str, Any], source: str) -> tuple[Scenario, tuple[RunSpec, ...]]:
    """The base scenario and one :class:`RunSpec` per condition and variant."""
    base_map = mapping.get("base")
    if not isinstance(base_map, Mapping):
        raise ConfigError(f"{source}: missing required table 'base'")
    base = scenario_from_mapping(base_map, source=source, prefix="base")
    runs: list[RunSpec] = []
    for group, key in (("condition", "conditions"), ("variant", "variants")):
        entries = mapping.get(key, [])
        if not isinstance(entries, list):
            raise ConfigError(f"{source}: '{key}' must be an array of tables ([[{key}]])")
        for i, entry in enumerate(entries):
            where = f"{key}[{i}]"
            check_keys(entry, _RUN_KEYS, where, source)
            if "name" not in entry:
                raise ConfigError(f"{source}: missing required key '{where}.name'")
            overrides = entry.get("overrides", {})
            merged = apply_overrides(base_map, overrides)
            merged["name"] = entry["name"]
            scenario = scenario_from_mapping(merged, source=source, prefix=f"{where}.overrides")
            runs.append(RunSpec(entry["name"], str(entry.get("description", "")), group, scenario, overrides))
    if not any(r.group == "condition" for r in runs):
        raise ConfigError(f"{source}: at least one [[conditions]] entry is required")
    names = [r.name for r in runs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ConfigError(f"{source}: run names must be unique; repeated: {sorted(dup)}")
    check_file_names(names, "run", source)
    return base, tuple(runs)


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"") -> PaperStudyConfig:
    """Validate a parsed study file (strict keys; errors name file and key)."""
    check_keys(mapping, _TOP_KEYS, "<top level>", source)
    study = mapping["study"]
    check_keys(study, _STUDY_KEYS, "study", source)
    base, runs = build_scenarios(mapping, source)
    frac = study.get("steady_error_fraction", 0.1)
    if isinstance(frac, bool) or not isinstance(frac, (int, float)) or not 0 < frac <= 1:
        raise ParameterError(f"{source}: study.steady_error_fraction must be in (0, 1]; got {frac!r}")
    return PaperStudyConfig(
        title=str(study.get("title", "Paper reproduction")),
        quick_t_final=positive(study.get("quick_t_final", 2.0), "study.quick_t_final", source),
        transient_s=positive(study.get("transient_s", 1.0), "study.transient_s", source),
        steady_error_fraction=float(frac),
        runs=runs,
        base=base,
        source=source,
        raw=raw,
        engine=choice(study.get("engine", DEFAULT_ENGINE), "study.engine", source, ENGINES),
    )


# ---------------------------------------------------------------------------
# typed result

#: Why a run stopped (the shared record of every typed result).
Diagnosis = RunDiagnosis


@dataclass(frozen=True)
class TrackingMetrics:
    """Per-axis tracking metrics of a run (order θ, ψ, γ; :func:`kkv_analysis.metrics.tracking_metrics`).

    Angles in degrees, ``iae_deg_s`` in deg·s; ``u_norm_peak`` is the peak of ‖u‖₂ and ``u_norm_integral``
    its time integral. The paper gives u no unit; it is counted in the unit of the actuator map g(u), an
    angular acceleration (rad/s², the torque being J g(u)): the peak in rad/s², the integral in rad/s.
    """

    max_error_deg: tuple[float, ...]
    max_error_after_transient_deg: tuple[float, ...]
    transient_s: float
    iae_deg_s: tuple[float, ...]
    band_distance_deg: tuple[float, ...]
    band_left: bool
    u_norm_peak: float
    u_norm_integral: float
    t_end: float


@dataclass(frozen=True)
class SignalPeaks:
    """The largest value each signal of Figs. 5–7 reached over the run (boundedness evidence).

    ``omega_rad_s``: max |ω_i| [rad/s] over the three axes; ``dG_norm``: max ‖ΔĜ‖_F [–] (ΔĜ multiplies
    ω in ξ̇ of (4)); ``theta_norm``: max ‖Θ̂‖_F [rad/s²] (Θ̂ᵀΦ is an acceleration, Φ dimensionless);
    ``u_norm``: max ‖u‖₂ [rad/s²]; all finite when the run completes.
    """

    omega_rad_s: float
    dG_norm: float
    theta_norm: float
    u_norm: float


@dataclass(frozen=True)
class RunRecord:
    """One condition or variant: its outcome, diagnosis, metrics, solver counts and scenario."""

    name: str
    group: Literal["condition", "variant"]
    description: str
    outcome: str
    success: bool
    diagnosis: Diagnosis | None
    metrics: TrackingMetrics
    peaks: SignalPeaks
    n_rhs: int
    n_steps: int
    t_final: float
    overrides: dict[str, Any]
    scenario: dict[str, Any]

    @property
    def band_deg(self) -> tuple[float, ...]:
        """The band half-width per axis [deg] (``reference.band_deg`` of the run's scenario)."""
        return tuple(float(b) for b in self.scenario["reference"]["band_deg"])


@dataclass(frozen=True)
class RunEvidence:
    """Whether a claim holds in one run, and the deciding number in words (with its unit)."""

    run: str
    holds: bool
    numbers: str


@dataclass(frozen=True)
class ClaimVerdict:
    """Our verdict on one claim of Sec. 4, with the evidence per run."""

    id: str
    claim: str
    verdict: str
    evidence: tuple[RunEvidence, ...]

    @property
    def supported_in(self) -> tuple[str, ...]:
        return tuple(e.run for e in self.evidence if e.holds)


@dataclass(frozen=True)
class StudyInfo:
    """The study's settings that the report states."""

    title: str
    source: str
    quick: bool
    transient_s: float
    steady_error_fraction: float
    engine: str


@dataclass(frozen=True)
class PaperResult(StudyResult):
    """Result of the paper-reproduction study (saved as ``<study>.json``; signals as ``<study>-signals/*.csv``)."""

    kind: ClassVar[str] = "paper_reproduction"
    schema_version: ClassVar[int] = 1

    study: StudyInfo
    provenance: Provenance
    runs: tuple[RunRecord, ...]
    verdicts: tuple[ClaimVerdict, ...]
    signals: dict[str, dict[str, np.ndarray]] = no_json(default_factory=dict)

    @property
    def conditions(self) -> list[RunRecord]:
        return [r for r in self.runs if r.group == "condition"]

    @property
    def variants(self) -> list[RunRecord]:
        return [r for r in self.runs if r.group == "variant"]

    def verdict(self, vid: str) -> ClaimVerdict | None:
        return next((v for v in self.verdicts if v.id == vid), None)

    def findings(self) -> list[Finding]:
        return paper_findings(self)


RESULT_TYPE = PaperResult


def run(
    config: PaperStudyConfig,
    *,
    quick: bool = False,
    progress: Callable[[str, int, int, float, float], None] | None = None,
) -> PaperResult:
    """Run every condition and variant.

    Parameters
    ----------
    config : PaperStudyConfig
    quick : bool
        Shorten every run to ``quick_t_final`` (a smoke version).
    progress : callable, optional
        ``progress(run_name, index, count, t, t_final)``.

    Returns
    -------
    PaperResult
        The runs (outcome, diagnosis, metrics, signal peaks, solver counts),
        the verdicts on the claims of Sec. 4 and the sampled signals (rounded
        as their CSV stores them, so the report drawn now and one drawn again
        from the files are identical).
    """
    runs_out = []
    signals = {}
    specs = {spec.name: spec for spec in config.runs}
    for name, scenario, res in simulate_runs(
        [(spec.name, spec.scenario) for spec in config.runs], source=config.source,
        quick_t_final=config.quick_t_final if quick else None, progress=progress, engine=config.engine,
    ):
        spec = specs[name]
        sig = as_saved(_signals(res))
        runs_out.append(_run_record(spec, scenario, res, config, sig))
        signals[spec.name] = sig
    study = StudyInfo(title=config.title, source=config.source, quick=quick, transient_s=config.transient_s,
                      steady_error_fraction=config.steady_error_fraction, engine=config.engine)
    runs_t = tuple(runs_out)
    return PaperResult(study=study, provenance=Provenance.of(provenance(config.raw)), runs=runs_t,
                       verdicts=tuple(verdicts(study, runs_t)), signals=signals)


def _peak(a: np.ndarray) -> float:
    a = np.abs(np.asarray(a, dtype=float))
    return float(np.max(a)) if a.size else float("nan")


def _run_record(spec: RunSpec, scenario: Scenario, res: SimulationResult, config: PaperStudyConfig,
                sig: Mapping[str, np.ndarray]) -> RunRecord:
    d = res.diagnosis
    m = tracking_metrics(res, transient_s=config.transient_s)
    metrics = TrackingMetrics(**{k: tuple(v) if isinstance(v, list) else v for k, v in m.items()})
    return RunRecord(
        name=spec.name, group=spec.group, description=spec.description, outcome=res.outcome, success=res.success,
        diagnosis=None if d is None else Diagnosis(d.code, float(d.time), d.message),
        metrics=metrics,
        peaks=SignalPeaks(omega_rad_s=_peak(sig["omega"]), dG_norm=_peak(sig["dG_norm"]),
                          theta_norm=_peak(sig["theta_norm"]), u_norm=_peak(sig["u_norm"])),
        n_rhs=int(res.n_rhs), n_steps=int(res.n_steps), t_final=float(scenario.t_final),
        overrides=dict(spec.overrides), scenario=scenario.to_dict(),
    )


def _signals(res: SimulationResult) -> dict[str, np.ndarray]:
    return {
        **tracking_signals(res),
        "omega": res.signal("omega"),
        "u": res.signal("u"),
        "u_norm": np.linalg.norm(res.signal("u"), axis=1),
        "dG_norm": res.signal("dG_norm"),
        "theta_norm": res.signal("theta_norm"),
        "d_hat": res.signal("d_hat"),
    }


def read_signals(result: PaperResult, json_path: str | Path) -> PaperResult:
    """``result`` with its sampled signals read back from ``<stem>-signals/*.csv`` beside ``json_path``."""
    import dataclasses

    folder = Path(json_path).with_name(Path(json_path).stem + "-signals")
    signals = {r.name: read_csv_signals(folder / f"{slug(r.name)}.csv") for r in result.runs}
    return dataclasses.replace(result, signals=signals)


# ---------------------------------------------------------------------------
# verdicts

def _claim_verdict(cid: str, claim: str, runs: list[RunRecord], holds: Callable[[RunRecord], bool],
                   numbers: Callable[[RunRecord], str]) -> ClaimVerdict:
    ev = tuple(RunEvidence(r.name, bool(holds(r)), numbers(r)) for r in runs)
    held = [e.run for e in ev if e.holds]
    if len(held) == len(ev):
        text = "supported"
    elif held:
        text = "supported only in: " + ", ".join(held)
    else:
        text = "not supported"
    return ClaimVerdict(cid, claim, text, ev)


def _axes_text(values: tuple[float, ...], unit: str = "°") -> str:
    return ", ".join(f"{AXIS_SYMBOLS[a]} {fmt(v, 3)}{unit}" for a, v in enumerate(values))


def _stopped(r: RunRecord) -> str:
    return "" if r.success else f"; the run stopped: {r.outcome}"


def verdicts(study: StudyInfo, runs: tuple[RunRecord, ...] | list[RunRecord]) -> list[ClaimVerdict]:
    """Our verdicts on the claims of Sec. 4, each with whether it holds in each condition and the numbers.

    Thresholds: the 2° claim holds in a run when the largest |error| on every axis is below 2°
    (strictly); "disturbances well suppressed" when the largest |error| after ``transient_s`` is below
    ``steady_error_fraction`` × the band half-width on every axis (our threshold: the paper gives none).
    """
    conds = [r for r in runs if r.group == "condition"]
    frac = study.steady_error_fraction
    out = [
        _claim_verdict("constraint", "The output satisfies the output constraint all the time (Sec. 4, Figs. 2–4).",
                       conds, lambda r: r.success and not r.metrics.band_left,
                       lambda r: f"least distance to the band edge {fmt(min(r.metrics.band_distance_deg), 3)}°"
                       + _stopped(r)),
        _claim_verdict("error_2deg", "The tracking errors of the attitude angles are limited within 2° (Sec. 4).",
                       conds, lambda r: r.success and max(r.metrics.max_error_deg) < 2.0,
                       lambda r: "max |e|: " + _axes_text(r.metrics.max_error_deg) + _stopped(r)),
        _claim_verdict("disturbance", "The disturbances are well suppressed (Sec. 4).", conds,
                       lambda r: r.success and max(r.metrics.max_error_after_transient_deg) < frac * min(r.band_deg),
                       lambda r: f"max |e| after {fmt(study.transient_s, 3)} s: "
                       + _axes_text(r.metrics.max_error_after_transient_deg)
                       + f" (threshold {fmt(frac * min(r.band_deg), 3)}°)" + _stopped(r)),
        _claim_verdict("tracking", "The states track the desired signals under different working conditions "
                       "(Sec. 4).", conds, lambda r: r.success, lambda r: r.outcome),
    ]
    variants = [r for r in runs if r.group == "variant"]
    if variants:
        out.append(_claim_verdict(
            "as_printed", "The design works with the configuration exactly as printed (g(u) = u tanh u, raw "
            "square-wave references, band ξ_d ± 2°).", variants,
            lambda r: r.success and not r.metrics.band_left, lambda r: r.outcome))
    return out


#: The paper's symbols of the three attitude angles, in the project's order (θ pitch, ψ yaw, γ roll).
AXIS_SYMBOLS = ("θ", "ψ", "γ")


def paper_findings(result: PaperResult) -> list[Finding]:
    """The paper's claims this study answers (:mod:`kkv_analysis.studies.claims`), from the verdicts.

    Rules: a claim tested per condition is ``supported`` when it holds in every condition,
    ``supported only in`` the conditions where it holds when some, else ``not supported``. Boundedness
    (``sim.bounded_signals``) is supported when every condition completes its horizon with finite peaks of
    ω, ‖ΔĜ‖_F, ‖Θ̂‖_F and ‖u‖. Theorem 1's convergence of the error to zero cannot be decided by a
    finite-horizon run: the study gives it ``not checkable``, with the error after the transient as
    evidence. Runs that end before the first reference jump (the ``--quick`` run) decide nothing: every
    finding is then ``not checkable`` (:func:`~kkv_analysis.studies.common.decides_manoeuvre`).
    """
    conds = result.conditions
    # a horizon that ends before the first reference jump (the --quick run) has seen only the start-up transient
    quick = bool(conds) and not all(decides_manoeuvre(r.t_final, r.scenario) for r in conds)

    def from_verdict(claim_id: str, vid: str) -> Finding | None:
        v = result.verdict(vid)
        if v is None:
            return None
        ev = tuple(Evidence("paper_reproduction", f"{e.run}", ("holds: " if e.holds else "fails: ") + e.numbers)
                   for e in v.evidence)
        held = v.supported_in
        if quick:
            return Finding(claim_id, "not checkable", f"The runs end at {fmt(_horizon(result), 3)} s, before the "
                           "first reference jump: too short to decide.", ev)
        number = _deciding_number(vid, conds)
        if len(held) == len(v.evidence):
            return Finding(claim_id, "supported", f"Holds in all {len(held)} working conditions{number}.", ev)
        if held:
            scope = ", ".join(held)
            return Finding(claim_id, "supported only in", f"Holds in {len(held)} of {len(v.evidence)} working "
                           f"conditions{number}.", ev, scope=scope)
        return Finding(claim_id, "not supported", f"Holds in none of the {len(v.evidence)} working "
                       f"conditions{number}.", ev)

    out = [f for f in (from_verdict("sim.tracking", "tracking"), from_verdict("sim.band", "constraint"),
                       from_verdict("sim.two_degrees", "error_2deg"), from_verdict("sim.disturbance", "disturbance"),
                       from_verdict("design.mapping", "constraint")) if f is not None]
    bounded = [(r, r.success and all(np.isfinite(x) for x in (r.peaks.omega_rad_s, r.peaks.dG_norm,
                                                                r.peaks.theta_norm, r.peaks.u_norm)))
               for r in conds]
    ev = tuple(Evidence("paper_reproduction", r.name,
                        f"max |ω| {fmt(r.peaks.omega_rad_s, 3)} rad/s, max ‖ΔĜ‖ {fmt(r.peaks.dG_norm, 3)}, "
                        f"max ‖Θ̂‖ {fmt(r.peaks.theta_norm, 3)} rad/s², max ‖u‖ {fmt(r.peaks.u_norm, 3)} rad/s²"
                        + _stopped(r)) for r in conds)
    ok = [r.name for r, b in bounded if b]
    if quick:
        out.append(Finding("sim.bounded_signals", "not checkable", "The runs end before the first reference jump: "
                           "too short to decide.", ev))
    elif len(ok) == len(bounded):
        out.append(Finding("sim.bounded_signals", "supported", f"Every signal stays finite in all {len(ok)} "
                           "conditions over the horizon.", ev))
    elif ok:
        out.append(Finding("sim.bounded_signals", "supported only in", f"Bounded in {len(ok)} of {len(bounded)} "
                           "conditions.", ev, scope=", ".join(ok)))
    else:
        out.append(Finding("sim.bounded_signals", "not supported", "No condition completes with finite signals.",
                           ev))
    tail = tuple(Evidence("paper_reproduction", r.name,
                          f"max |e| after {fmt(result.study.transient_s, 3)} s: "
                          + _axes_text(r.metrics.max_error_after_transient_deg)) for r in conds)
    out.append(Finding("proof.theorem1", "not checkable", "A finite-horizon simulation cannot show convergence "
                       "to zero; the error after the transient is given as evidence.", tail))
    return out


def _deciding_number(vid: str, conds: list[RunRecord]) -> str:
    """The number that decides claim ``vid`` over the completed conditions, as a clause (``""`` when none)."""
    done = [r for r in conds if r.success]
    if not done:
        return ""
    if vid == "constraint":
        return f"; least distance to the band edge {fmt(min(min(r.metrics.band_distance_deg) for r in done), 3)}°"
    if vid == "error_2deg":
        return f"; largest tracking error {fmt(max(max(r.metrics.max_error_deg) for r in done), 3)}° (bound 2°)"
    if vid == "disturbance":
        worst = max(max(r.metrics.max_error_after_transient_deg) for r in done)
        return f"; largest error after the transient {fmt(worst, 3)}°"
    return ""


def _horizon(result: PaperResult) -> float:
    return max((r.t_final for r in result.conditions), default=0.0)


# ---------------------------------------------------------------------------
# report (kkv_analysis.studies.paper_report)

def bottom_line(result: PaperResult):
    """The study in two or three sentences (see :func:`kkv_analysis.studies.paper_report.bottom_line`)."""
    from .paper_report import bottom_line as _bottom_line

    return _bottom_line(result)


def render(result: PaperResult, path: str | Path) -> Path:
    """Write the study's PDF report to ``path`` (atomically); see :mod:`kkv_analysis.studies.paper_report`."""
    from .paper_report import render as _render

    return _render(result, path)


def summary_lines(result: PaperResult) -> list[str]:
    """What the CLI prints at the end: each run's outcome."""
    return [f"  {r.name}: {r.outcome}" for r in result.runs]
