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

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ...errors import ConfigError
from ...metrics import step_info, tracking_metrics
from ...report import provenance
from ...report.typed import Provenance
from ...scenario import Scenario, apply_overrides, scenario_from_mapping
from ...parameters import from_mapping
from ...simulation import SimulationResult
from .config import PaperSettings
from .result import StepSpecs
from .result import (  # noqa: F401 (re-exported: the result types, verdicts and findings are in paper_result)
    AXIS_SYMBOLS,
    ClaimVerdict,
    Diagnosis,
    PaperResult,
    RunEvidence,
    RunRecord,
    SignalPeaks,
    StudyInfo,
    TrackingMetrics,
    paper_findings,
    verdicts,
)
from ..reconstructions import RECONSTRUCTIONS  # noqa: F401 (re-exported: the comparison report lists them too)
from ..common import (as_saved, check_file_names, check_run_settings, check_keys, read_csv_signals, simulate_runs, slug,
                     tracking_signals, write_signals)  # noqa: F401 (write_signals: study API)
from ..protocol import StudyHooks

__all__ = ["RunSpec", "PaperStudyConfig", "PaperResult", "RESULT_TYPE", "load", "run", "render", "build_scenarios",
           "verdicts", "read_signals", "write_signals"]

_TOP_KEYS = {"study", "base", "conditions", "variants"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(PaperSettings)}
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
    check_keys(mapping["study"], _STUDY_KEYS, "study", source)  # a renamed key is named with its new name
    s = from_mapping(PaperSettings, mapping["study"], source=source, prefix="study")
    base, runs = build_scenarios(mapping, source)
    config = PaperStudyConfig(
        title=s.title, quick_t_final=s.quick_t_final, transient_s=s.transient_s,
        steady_error_fraction=s.steady_error_fraction, runs=runs, base=base, source=source, raw=raw, engine=s.engine,
    )
    check_run_settings([(r.name, r.scenario) for r in runs], source=source, quick_t_final=config.quick_t_final,
                       transient_s=config.transient_s, engine=config.engine)
    return config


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
    return PaperResult(study=study, provenance=Provenance.of(provenance(config.raw), engine=config.engine), runs=runs_t,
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
        steps=first_jump_specs(res.t, np.degrees(res.signal("xi")), np.degrees(res.signal("xi_d")),
                               scenario.reference.period_s, scenario.reference.amplitude_deg),
    )


def first_jump_specs(t, xi_deg, xi_d_deg, periods_s, amplitudes_deg) -> tuple[StepSpecs, ...]:
    """``step_info`` of each axis at the square wave's first complete jump, ``t = P / 2`` (Sec. 4's references
    start at ``+A`` and jump to ``-A`` at half a period), over the half period that follows.

    The response is measured from the attitude at the jump to the filtered reference ``xi_d`` at the window's
    last sample, so the prefilter's own lag is the reference's, not the loop's. An axis with amplitude 0 or a
    run that ends before the window does has no entry.
    """
    t = np.asarray(t, dtype=float)
    out = []
    for i, (period, amp) in enumerate(zip(periods_s, amplitudes_deg)):
        t0, t1 = 0.5 * float(period), float(period)
        if float(amp) == 0.0 or t.size == 0 or t[-1] < t1:
            continue
        k = (t >= t0) & (t <= t1)
        if np.count_nonzero(k) < 3:
            continue
        y, y0, y1 = xi_deg[k, i], float(xi_deg[k, i][0]), float(xi_d_deg[k, i][-1])
        if y1 == y0:
            continue
        info = step_info(t[k], y, y1, y_initial=y0)
        out.append(StepSpecs(axis=i, jump_s=float(t[k][0]), step_deg=y1 - y0, rise_s=info["rise_time"],
                             settling_s=info["settling_time"], overshoot_pct=info["overshoot"],
                             peak_s=info["peak_time"]))
    return tuple(out)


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
# report (kkv_analysis.studies.paper_reproduction.report)

def bottom_line(result: PaperResult):
    """The study in two or three sentences (see :func:`kkv_analysis.studies.paper_reproduction.report.bottom_line`)."""
    from .report import bottom_line as _bottom_line

    return _bottom_line(result)


def render(result: PaperResult, path: str | Path) -> Path:
    """Write the study's PDF report to ``path`` (atomically); see :mod:`kkv_analysis.studies.paper_reproduction.report`."""
    from .report import render as _render

    return _render(result, path)


def summary_lines(result: PaperResult) -> list[str]:
    """What the CLI prints at the end: each run's outcome."""
    return [f"  {r.name}: {r.outcome}" for r in result.runs]


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(write_signals=write_signals, read_signals=read_signals, summary_lines=summary_lines)
