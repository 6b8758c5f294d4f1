"""Study: the paper's comparison (Sec. 4, Figs 8-10), proposed law against DOBC and the law without adaptation.

Every method runs on every scenario with the same plant, disturbance,
reference, band, integrator and tolerances: a run is ``[base]`` + the
scenario's overrides + the method's overrides. The report shows, in the
manner of Figs 8-10, each axis of each method with the reference and the
band; the tracking errors on a shared axis; a metrics table per method and
axis; and a verdict, with the numbers, on each claim the paper's simulation
section makes about the comparison.

Study file keys (``studies/method_comparison.toml``):

* ``[study]``: ``kind = "method_comparison"``, ``title``, ``quick_t_final``
  (s), ``transient_s`` (s; "after the transient" starts there),
  ``settling_tolerance_deg`` (a step has settled when ``|xi - xi_d| <= tol``
  for the rest of its window, ``xi_d`` the reference the loop is asked to
  follow: the prefiltered square wave, or the raw one without a prefilter;
  the windows open at the jumps of the commanded square wave),
  ``precision_margin`` (relative difference below which two methods count
  as equally precise), ``gain_rule`` (``"matched"``: a method with a
  matching rule, ``ControlMethod.matched``, takes its gains from the proposed
  law's, e.g. the DOBC's by :func:`kkv_analysis.methods.dobc.matched`;
  ``"explicit"``: its sections' values in the file),
  ``engine`` (``"compiled"``, the default, or ``"interconnect"``: every
  registered method has a compiled kernel, and the two engines' runs agree
  to round-off, see ``tests/test_engine.py``).
* ``[base]``: one scenario (:class:`kkv_analysis.scenario.Scenario`).
* ``[[scenarios]]`` and ``[[methods]]``: ``name``, ``description``,
  ``overrides`` (a partial scenario). The method named ``reference_method``
  (default: the first) is the proposed law the claims are about.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...blocks.reference import command
from ...errors import ConfigError, ParameterError, ResultFileError
from ...methods import method_of
from ...metrics import band_violations, control_effort, iae, ise, max_abs, settling_times
from ...parameters import shown
from ...report import provenance
from ...report.jsonio import to_jsonable
from ...scenario import Scenario, apply_overrides, scenario_from_mapping
from ...parameters import from_mapping
from ...simulation import SimulationResult
from .config import DEFAULT_ENGINE, GAIN_RULES, ComparisonSettings  # noqa: F401 (DEFAULT_ENGINE, GAIN_RULES re-exported)
from ..common import (
    check_file_names,
    check_run_settings,
    check_keys,
    read_csv_signals,
    save_csv,
    simulate_runs,
    slug,
    tracking_signals,
)
from .result import (
    ComparisonResult,
    ComparisonRun,
    Entry,
    ErrorDynamics,
    Provenance,
    RunDiagnosis,
    RunMetrics,
    StudySettings,
    num,
    nums,
)
from .verdicts import claim_verdicts, disturbance_verdict
from ..protocol import StudyHooks

__all__ = [
    "RESULT_TYPE", "ComparisonConfig", "Run", "error_dynamics_poles", "load", "read_signals", "render", "run",
    "summary_lines", "write_signals",
]

_TOP_KEYS = {"study", "base", "scenarios", "methods"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(ComparisonSettings)}
_ENTRY_KEYS = {"name", "description", "overrides"}


@dataclass(frozen=True)
class Run:
    """One (scenario, method) run."""

    scenario_name: str
    method_name: str
    scenario: Scenario
    overrides: Mapping[str, Any]

    @property
    def name(self) -> str:
        return f"{self.scenario_name} / {self.method_name}"


@dataclass(frozen=True)
class ComparisonConfig:
    """Validated content of a method-comparison study file."""

    title: str
    quick_t_final: float
    transient_s: float
    settling_tolerance_deg: float
    precision_margin: float
    gain_rule: str
    scenarios: tuple[tuple[str, str], ...]  # (name, description)
    methods: tuple[tuple[str, str], ...]
    runs: tuple[Run, ...]
    source: str
    raw: bytes = b""
    engine: str = DEFAULT_ENGINE


def _entries(mapping: Mapping[str, Any], key: str, source: str) -> list[Mapping[str, Any]]:
    entries = mapping.get(key)
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{source}: '{key}' must be a non-empty array of tables ([[{key}]])")
    names = set()
    for i, e in enumerate(entries):
        check_keys(e, _ENTRY_KEYS, f"{key}[{i}]", source)
        if "name" not in e:
            raise ConfigError(f"{source}: missing required key '{key}[{i}].name'")
        if not isinstance(e["name"], str) or not e["name"].strip():
            raise ParameterError(f"{source}: {key}[{i}].name must be a non-empty string; got {shown(e['name'])}")
        if e["name"] in names:
            raise ConfigError(f"{source}: '{key}[{i}].name' = {e['name']!r} is used twice")
        names.add(e["name"])
    return entries


def apply_gain_rule(s: Scenario, rule: str, where: str, overrides: Mapping[str, Any], source: str) -> Scenario:
    """The gains of ``s``'s method by ``rule`` (\"matched\": its record's matching rule, ``ControlMethod.matched``,
    from the proposed law's; \"explicit\": as given). A matched rule with the method's own sections overridden is an
    error; a method without a matching rule keeps its gains."""
    method = method_of(s)
    if method.matched is None or rule == "explicit":
        return s
    for section in (method.controller_section, method.observer_section):
        if section in overrides:
            raise ConfigError(
                f"{source}: {where}.{section} is set, but study.gain_rule = 'matched' derives the gains of "
                f"method {method.name!r} from the proposed law's; remove it or set study.gain_rule = 'explicit'"
            )
    return method.matched(s)


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"") -> ComparisonConfig:
    """Validate a parsed study file (strict keys; errors name the file, the key, the value and the domain)."""
    check_keys(mapping, _TOP_KEYS, "<top level>", source)
    check_keys(mapping["study"], _STUDY_KEYS, "study", source)  # a renamed key is named with its new name
    st = from_mapping(ComparisonSettings, mapping["study"], source=source, prefix="study")
    base_map = mapping.get("base")
    if not isinstance(base_map, Mapping):
        raise ConfigError(f"{source}: missing required table 'base'")
    scenario_from_mapping(base_map, source=source, prefix="base")
    rule = st.gain_rule
    scen = _entries(mapping, "scenarios", source)
    meth = _entries(mapping, "methods", source)
    runs = []
    for i, sc in enumerate(scen):
        for j, me in enumerate(meth):
            ov_s, ov_m = sc.get("overrides", {}), me.get("overrides", {})
            if not isinstance(ov_s, Mapping) or not isinstance(ov_m, Mapping):
                raise ConfigError(f"{source}: 'overrides' of scenarios[{i}] / methods[{j}] must be tables")
            merged = apply_overrides(apply_overrides(base_map, ov_s), ov_m)
            merged["name"] = f"{sc['name']} / {me['name']}"
            where = f"scenarios[{i}]+methods[{j}].overrides"
            s = scenario_from_mapping(merged, source=source, prefix=where)
            s = apply_gain_rule(s, rule, f"methods[{j}].overrides", ov_m, source)
            runs.append(Run(sc["name"], me["name"], s, {"scenario": ov_s, "method": ov_m}))
    check_file_names([r.name for r in runs], "run (scenario / method)", source)
    config = ComparisonConfig(
        title=st.title,
        quick_t_final=st.quick_t_final,
        transient_s=st.transient_s,
        settling_tolerance_deg=st.settling_tolerance_deg,
        precision_margin=st.precision_margin,
        gain_rule=rule,
        scenarios=tuple((e["name"], str(e.get("description", ""))) for e in scen),
        methods=tuple((e["name"], str(e.get("description", ""))) for e in meth),
        runs=tuple(runs),
        source=source,
        raw=raw,
        engine=st.engine,
    )
    check_run_settings([(r.scenario_name + " / " + r.method_name, r.scenario) for r in runs], source=source,
                       quick_t_final=config.quick_t_final, transient_s=config.transient_s, engine=config.engine)
    return config


# ---------------------------------------------------------------------------
# metrics of one run


def command_steps(scenario: Scenario, t_end: float) -> list[list[float]]:
    """Per axis: 0 and every time in (0, t_end) where that axis's command c(t) jumps."""
    ref = scenario.reference
    out = []
    for a in range(3):
        times = [0.0]
        for b in ref.breakpoints(t_end):
            before = command(float(np.nextafter(b, -np.inf)), ref)[a]
            if command(b, ref)[a] != before:
                times.append(b)
        out.append(times)
    return out


def comparison_metrics(res: SimulationResult, scenario: Scenario, *, transient_s: float,
                       settle_tol_deg: float) -> RunMetrics:
    """Per-axis metrics of one run, in degrees (see the report's metric definitions)."""
    t = res.t
    xi = np.degrees(res.signal("xi"))
    xi_d = np.degrees(res.signal("xi_d"))  # what the loop is asked to follow (the prefilter's output)
    e = xi - xi_d
    late = t >= transient_s
    c = np.degrees(np.array([command(tk, scenario.reference) for tk in t])).reshape(len(t), 3)
    steps = command_steps(scenario, float(t[-1]) if len(t) else 0.0)
    settle = []
    # a command jump exactly at the last sample (t = 30 s is a step of the 10 s and 15 s square waves) opens a
    # window the run does not cover: the last window then ends at the sample before it, not at the new level
    ends = [float(t[-2]) if len(t) > 1 and c[-1, a] != np.degrees(command(float(np.nextafter(t[-1], -np.inf)),
                                                                          scenario.reference))[a] else None
            for a in range(3)]
    for a in range(3):
        st = (settling_times(t, xi[:, a], xi_d[:, a], steps[a], tol=settle_tol_deg, t_end=ends[a]) if len(t) > 1
              else np.full(1, np.nan))
        settle.append(tuple(None if not np.isfinite(v) else float(v) for v in np.atleast_1d(st)))
    bv = band_violations(t, xi, np.degrees(res.signal("y_up")), np.degrees(res.signal("y_low")))
    effort = control_effort(t, res.signal("u"))
    d = res.diagnosis
    return RunMetrics(
        max_error_deg=nums(max_abs(e)),
        max_error_after_transient_deg=nums(max_abs(e[late])),
        iae_deg_s=nums(iae(t, e)),
        ise_deg2_s=nums(ise(t, e)),
        settling_s=tuple(settle),
        step_times_s=tuple(tuple(float(x) for x in s) for s in steps),
        band_violation_count=tuple(int(x) for x in np.atleast_1d(bv["count"])),
        band_violation_time_s=nums(bv["time_s"]),
        band_violation_worst_deg=nums(bv["worst"]),
        # the proposed law stops at the band edge (Xi undefined): a violation, not measurable beyond
        stopped_at_band_edge=d is not None and d.code == "band_left",
        u_norm_peak=num(effort["peak"]),
        u_norm_integral=num(effort["integral"]),
        v_peak=nums(max_abs(res.signal("v"))),  # peak |v| per axis
        t_end=num(res.t_end),
        late_samples=int(np.count_nonzero(late)),
    )


def violated(m: RunMetrics) -> bool:
    """The run left the band (measured excursions, or stopped at the band edge)."""
    return m.left_band


# ---------------------------------------------------------------------------
# linearised error dynamics (the gain rule's evidence)


def error_dynamics_poles(s: Scenario) -> ErrorDynamics:
    """Poles of the linearised per-axis error dynamics (e0, e1, e2) at the band centre.

    Assumes exact cancellation (observer and network exact, Delta G = 0,
    e3 = 0), constant band and Xi_y = 1/b (band centre), and neglects the
    rho-dependent phi_rho term and G'. Proposed, in the mapped coordinates:
    ``e1' = Xi e2 - k_xi e1 - k_xi0 e0``, ``e2' = -(k_omega + 3/4) e2 - Xi e1``
    (from (25), (45)); DOBC, in angles: ``e1' = e2 - k_xi e1 - k_xi0 e0``,
    ``e2' = -k_omega e2 - e1``. Both have the outer polynomial
    ``s^2 + k_xi s + k_xi0`` when e2 = 0; the coupling differs (Xi against 1).
    """
    k, k0, k2, k3, coupling = method_of(s).error_gains(s)
    A = np.array([[0.0, 1.0, 0.0], [-k0, -k, coupling], [0.0, -coupling, -k2]])
    poles = np.linalg.eigvals(A)
    poles = poles[np.argsort(-poles.real)]
    return ErrorDynamics(float(k), float(k0), float(k2), float(k3), float(coupling),
                         tuple((float(p.real), float(p.imag)) for p in poles))


# ---------------------------------------------------------------------------
# run

#: The sampled signals kept per run (one CSV per run in ``<study>-signals/``), vector ones with 3 columns.
SIGNAL_NAMES = ("t", "xi_deg", "xi_d_deg", "y_up_deg", "y_low_deg", "u", "u_norm", "v", "d_hat")


def run(
    config: ComparisonConfig,
    *,
    quick: bool = False,
    progress: Callable[[str, int, int, float, float], None] | None = None,
) -> ComparisonResult:
    """Run every method on every scenario; return the typed result (signals in its ``signals`` field)."""
    records = []
    signals = {}
    specs = {spec.name: spec for spec in config.runs}
    for name, s, res in simulate_runs(
        [(spec.name, spec.scenario) for spec in config.runs], source=config.source,
        quick_t_final=config.quick_t_final if quick else None, progress=progress, engine=config.engine,
    ):
        spec = specs[name]
        d = res.diagnosis
        records.append(ComparisonRun(
            name=spec.name, scenario_name=spec.scenario_name, method_name=spec.method_name, method=s.method,
            outcome=res.outcome, success=res.success,
            diagnosis=None if d is None else RunDiagnosis(d.code, num(d.time), d.message),
            metrics=comparison_metrics(res, s, transient_s=config.transient_s,
                                       settle_tol_deg=config.settling_tolerance_deg),
            error_dynamics=error_dynamics_poles(s), n_rhs=int(res.n_rhs), n_steps=int(res.n_steps),
            t_final=float(s.t_final), overrides=to_jsonable(spec.overrides), scenario=to_jsonable(s.to_dict()),
        ))
        signals[spec.name] = {
            **tracking_signals(res),
            "u": res.signal("u"),
            "u_norm": np.linalg.norm(res.signal("u"), axis=1),
            "v": res.signal("v"),
            "d_hat": res.signal("d_hat"),
        }
    study = StudySettings(
        title=config.title, source=config.source, quick=quick, transient_s=config.transient_s,
        settling_tolerance_deg=config.settling_tolerance_deg, precision_margin=config.precision_margin,
        gain_rule=config.gain_rule, scenarios=tuple(Entry(a, b) for a, b in config.scenarios),
        methods=tuple(Entry(a, b) for a, b in config.methods),
    )
    runs = tuple(records)
    return ComparisonResult(
        study=study, provenance=Provenance.of(provenance(config.raw), engine=config.engine), runs=runs,
        verdicts=claim_verdicts(study, runs), disturbance=disturbance_verdict(study, runs), signals=signals,
    )


def verdicts(study: StudySettings, runs) -> tuple:
    """The comparison claims judged on the runs (:func:`~kkv_analysis.studies.method_comparison.verdicts.claim_verdicts`)."""
    return claim_verdicts(study, tuple(runs))


# ---------------------------------------------------------------------------
# signals beside the JSON


def write_signals(result: ComparisonResult, directory: Path) -> list[Path]:
    """One CSV of sampled signals per run (open format, beside the JSON); :func:`read_signals` reads them back."""
    paths = []
    for name, sig in result.signals.items():
        p = directory / f"{slug(name)}.csv"
        save_csv(p, sig, exact=True)
        paths.append(p)
    return paths


def read_signals(result: ComparisonResult, json_path: str | Path) -> ComparisonResult:
    """The result with its ``signals`` refilled from the ``<stem>-signals/`` CSVs beside ``json_path``.

    Raises
    ------
    ReportError
        The folder or a run's CSV is missing, or a CSV lacks a column the report draws.
    """
    json_path = Path(json_path)
    folder = json_path.with_name(json_path.stem + "-signals")
    signals = {}
    for r in result.runs:
        path = folder / f"{slug(r.name)}.csv"
        if not path.is_file():
            raise ResultFileError(f"{json_path.name}: the signals of run {r.name!r} are missing: expected {path}")
        found = read_csv_signals(path)
        missing = [key for key in SIGNAL_NAMES if key not in found]
        if missing:
            raise ResultFileError(f"{path}: no column {missing[0]!r} (got {sorted(found)})")
        signals[r.name] = {key: found[key] for key in SIGNAL_NAMES}
    return dataclasses.replace(result, signals=signals)


def summary_lines(result: ComparisonResult) -> list[str]:
    """What the CLI prints at the end: each run's outcome, then each verdict."""
    lines = [f"  {r.name}: {r.outcome}" for r in result.runs]
    for v in result.verdicts:
        lines.append(f"  {v.claim_id}: {v.verdict}" + (f" ({v.scope})" if v.scope else ""))
    d = result.disturbance
    lines.append(f"  sim.disturbance: {d.verdict}" + (f" ({d.scope})" if d.scope else ""))
    return lines


def render(result: ComparisonResult, path: str | Path) -> Path:
    """Write the study's PDF report to ``path`` (atomically); see :mod:`.report`."""
    from .report import render as render_report

    return render_report(result, path)


RESULT_TYPE = ComparisonResult


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(write_signals=write_signals, read_signals=read_signals, summary_lines=summary_lines)
