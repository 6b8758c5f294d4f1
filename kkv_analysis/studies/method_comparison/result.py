"""The method-comparison study's typed result: runs, their metrics, the verdict matrices, the claim verdicts,
and the findings the overview collects from them (:func:`findings`, which :meth:`ComparisonResult.findings`
calls: in this module, so that the result never imports the verdicts module that builds its parts).

:class:`ComparisonResult` is what :func:`kkv_analysis.studies.method_comparison.study.run`
returns, what the report renders and what ``<study>.json`` holds
(:func:`kkv_analysis.report.typed.result_to_json`); the sampled signals are a
``no_json`` field, saved as one CSV per run in ``<study>-signals/`` and read
back by :func:`kkv_analysis.studies.method_comparison.study.read_signals`.

Every non-finite number is stored as the one ``math.nan`` object (or
``±math.inf``), so that a result read back from its JSON compares equal to
the one that was written (tuples compare NaN members by identity first).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from ...methods import METHODS
from ...metrics import AXES
from ...report.typed import Evidence, Finding, Provenance, RunDiagnosis, StudyResult, no_json
from ..common import DIAGNOSIS_WORDS, decides_manoeuvre, first_reference_jump_s

__all__ = [
    "AXIS_OUTCOMES",
    "DIAGNOSIS_WORDS",
    "AxisRatio",
    "ClaimVerdict",
    "ComparisonResult",
    "ComparisonRun",
    "DisturbanceVerdict",
    "Entry",
    "ErrorDynamics",
    "PairJudgement",
    "Provenance",
    "RunDiagnosis",
    "RunMetrics",
    "StudySettings",
    "SuppressionCheck",
    "num",
    "nums",
    "band_words",
    "comparator_range_text",
    "findings",
    "stop_words",
]

#: The study's name in the evidence of its findings.
STUDY = "method_comparison"

#: How one axis of one (scenario, comparator) pair compares, by the ratio comparator / proposed.
AXIS_OUTCOMES = ("proposed better", "equal", "comparator better", "not comparable")




def stop_words(r: ComparisonRun) -> str:
    """``"stopped at t = 5 s: pitch reached the band edge"`` (or ``"completed 30 s"``)."""
    if r.diagnosis is None:
        return f"completed {r.t_final:.4g} s"
    d = r.diagnosis
    m = re.search(r"xi\[(\d)\]", d.message)
    who = f"{AXES[int(m.group(1))]} " if (m and d.code == "band_left" and int(m.group(1)) < 3) else ""
    return f"stopped at t = {d.time:.4g} s: {who}{DIAGNOSIS_WORDS.get(d.code, d.code.replace('_', ' '))}"


def num(x: Any) -> float:
    """``float(x)`` with every NaN as the one ``math.nan`` object (see the module docstring)."""
    v = float(x)
    return math.nan if math.isnan(v) else v


def nums(values: Any) -> tuple[float, ...]:
    """A tuple of :func:`num` values (e.g. one per axis)."""
    return tuple(num(v) for v in np.atleast_1d(np.asarray(values, dtype=float)))


@dataclass(frozen=True)
class Entry:
    """A scenario or a method of the study file: its name and description."""

    name: str
    description: str = ""


@dataclass(frozen=True)
class StudySettings:
    """The ``[study]`` table as run, and whether it was the ``--quick`` smoke version."""

    title: str
    source: str
    quick: bool
    transient_s: float
    settling_tolerance_deg: float
    precision_margin: float
    gain_rule: str
    scenarios: tuple[Entry, ...]
    methods: tuple[Entry, ...]

    @property
    def reference_method(self) -> str:
        """The proposed law (the first method): the one the paper's claims are about."""
        return self.methods[0].name

    @property
    def comparators(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.methods[1:])


@dataclass(frozen=True)
class RunMetrics:
    """Per-axis metrics of one run (tuples ordered pitch, yaw, roll), in degrees and seconds.

    ``band_violation_*`` are measured on the samples (an excursion is a run of
    samples strictly outside the band); ``stopped_at_band_edge`` is the
    simulation's continuous check (an event during integration) that the
    output reached the band edge, where the proposed law's mapping is
    undefined, so the run stops there and no sample lies outside.
    ``late_samples`` is the number of samples at or after the transient
    (0: the run stopped before it, and the post-transient metrics are NaN).
    """

    max_error_deg: tuple[float, ...]
    max_error_after_transient_deg: tuple[float, ...]
    iae_deg_s: tuple[float, ...]
    ise_deg2_s: tuple[float, ...]
    settling_s: tuple[tuple[float | None, ...], ...]
    step_times_s: tuple[tuple[float, ...], ...]
    band_violation_count: tuple[int, ...]
    band_violation_time_s: tuple[float, ...]
    band_violation_worst_deg: tuple[float, ...]
    stopped_at_band_edge: bool
    u_norm_peak: float
    u_norm_integral: float
    v_peak: tuple[float, ...]
    t_end: float
    late_samples: int

    @property
    def sampled_excursions(self) -> int:
        return int(sum(self.band_violation_count))

    @property
    def left_band(self) -> bool:
        """The run left the band: a sampled excursion, or the continuous check stopped it at the edge."""
        return self.stopped_at_band_edge or self.sampled_excursions > 0


@dataclass(frozen=True)
class ErrorDynamics:
    """Linearised per-axis error dynamics (e0, e1, e2) at the band centre (the gain rule's evidence)."""

    k_xi: float
    k_xi0: float
    k_inner: float
    k_3: float
    coupling: float
    poles: tuple[tuple[float, float], ...]  # (real, imaginary) [1/s], slowest first


@dataclass(frozen=True)
class ComparisonRun:
    """One (scenario, method) run: outcome, metrics, error dynamics and the scenario as run."""

    name: str
    scenario_name: str
    method_name: str
    method: str
    outcome: str
    success: bool
    diagnosis: RunDiagnosis | None
    metrics: RunMetrics
    error_dynamics: ErrorDynamics
    n_rhs: int
    n_steps: int
    t_final: float
    overrides: dict[str, Any]
    scenario: dict[str, Any]


@dataclass(frozen=True)
class AxisRatio:
    """One cell of a verdict matrix: an axis of one (scenario, comparator) pair.

    ``ratio`` is the comparator's value over the proposed law's (> 1: the
    proposed law is better), NaN when not comparable (a run that stopped, or
    no samples after the transient); ``outcome`` is one of :data:`AXIS_OUTCOMES`.
    """

    axis: str
    proposed: float
    comparator: float
    ratio: float
    outcome: str


@dataclass(frozen=True)
class PairJudgement:
    """One claim judged on one (scenario, comparator) pair.

    ``status``: ``"holds"`` (on every axis), ``"mixed"`` (on some axes only),
    ``"fails"``; ``note`` says why in words where the axes do not (a run that
    stopped, a band left); ``late`` and ``iae`` are the per-axis matrices of
    the post-transient max error and of the IAE, ``band`` the pair's band
    record (empty for the precision claims).
    """

    scenario_name: str
    comparator: str
    status: Literal["holds", "mixed", "fails"]
    note: str
    late: tuple[AxisRatio, ...] = ()
    iae: tuple[AxisRatio, ...] = ()

    @property
    def holds(self) -> bool:
        return self.status == "holds"

    @property
    def label(self) -> str:
        return f"{self.scenario_name}, {self.comparator}"


@dataclass(frozen=True)
class ClaimVerdict:
    """A comparison claim of the paper judged on every (scenario, comparator) pair."""

    id: str
    claim_id: str
    title: str
    rule: str
    verdict: str
    scope: str
    pairs: tuple[PairJudgement, ...]


@dataclass(frozen=True)
class SuppressionCheck:
    """The proposed law alone in one scenario: is its post-transient error within the settling tolerance?

    ``status``: ``"holds"`` (every axis within), ``"mixed"`` (some axes),
    ``"fails"`` (none, or the run stopped: ``note`` says so).
    """

    scenario_name: str
    status: Literal["holds", "mixed", "fails"]
    note: str
    late_deg: tuple[float, ...]
    tolerance_deg: float


@dataclass(frozen=True)
class DisturbanceVerdict:
    """Sec. 4's "the disturbances are well suppressed", judged per scenario on the proposed law's runs."""

    verdict: str
    scope: str
    checks: tuple[SuppressionCheck, ...]


@dataclass(frozen=True)
class ComparisonResult(StudyResult):
    """The method-comparison study's result (``kind = "method_comparison"``)."""

    kind: ClassVar[str] = "method_comparison"
    #: 2: the claim about the law without adaptation is judged on that law's pairs only (not the DOBC's);
    #: 3: the study setting ``dobc_gain_rule`` is ``gain_rule`` (method-neutral)
    schema_version: ClassVar[int] = 3

    study: StudySettings
    provenance: Provenance
    runs: tuple[ComparisonRun, ...]
    verdicts: tuple[ClaimVerdict, ...]
    disturbance: DisturbanceVerdict
    signals: dict[str, dict[str, np.ndarray]] = no_json(default_factory=dict)  # noqa: RUF009 (a field() spec)

    def run_of(self, scenario_name: str, method_name: str) -> ComparisonRun:
        for r in self.runs:
            if r.scenario_name == scenario_name and r.method_name == method_name:
                return r
        raise KeyError(f"no run {scenario_name!r} / {method_name!r}")

    def verdict(self, vid: str) -> ClaimVerdict:
        for v in self.verdicts:
            if v.id == vid:
                return v
        raise KeyError(f"no verdict {vid!r}; the verdicts are {[v.id for v in self.verdicts]}")

    def findings(self) -> list[Finding]:
        """The comparison claims (cmp.*) and the disturbance claim (sim.disturbance), from the verdicts."""
        return findings(self)

    def to_pandas(self):
        """One row per run × axis (pitch, yaw, roll): the run's scenario, method and outcome, its per-axis
        metrics and its own (peak and integral of ‖u‖, end time, repeated on its three rows), the unit in every
        metric's column name; the settling times after each reference step stay in the JSON."""
        import pandas as pd

        rows = []
        for r in self.runs:
            m = r.metrics
            for a, axis in enumerate(AXES):
                rows.append({"run": r.name, "scenario": r.scenario_name, "method": r.method_name,
                             "outcome": r.outcome, "success": r.success, "axis": axis,
                             "max_error [deg]": m.max_error_deg[a],
                             "max_error_after_transient [deg]": m.max_error_after_transient_deg[a],
                             "iae [deg s]": m.iae_deg_s[a], "ise [deg^2 s]": m.ise_deg2_s[a],
                             "band_violation_count": m.band_violation_count[a],
                             "band_violation_time [s]": m.band_violation_time_s[a],
                             "band_violation_worst [deg]": m.band_violation_worst_deg[a],
                             "v_peak [1/s]": m.v_peak[a], "u_norm_peak [rad/s^2]": m.u_norm_peak,
                             "u_norm_integral [rad/s]": m.u_norm_integral, "t_end [s]": m.t_end})
        return pd.DataFrame(rows)


# ---------------------------------------------------------------------------
# findings (what the overview collects; ComparisonResult.findings)


def _g(x: float, digits: int = 3) -> str:
    if math.isnan(x):
        return "not measured"
    if math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}"


def _ratios_text(cells: Sequence[AxisRatio]) -> str:
    return ", ".join(f"{a.axis} {_g(a.ratio)}" for a in cells)


def _pair_evidence(v: ClaimVerdict, result: ComparisonResult) -> list[Evidence]:
    out = []
    ts = _g(result.study.transient_s)
    for p in v.pairs:
        if v.id == "constraint_only_proposed":
            ours = result.run_of(p.scenario_name, result.study.reference_method)
            other = result.run_of(p.scenario_name, p.comparator)
            text = f"{p.status}: {band_words(ours)}; {band_words(other)}"
        elif all(a.outcome == "not comparable" for a in p.late):
            measure = "max |e| after the transient and IAE" if v.id == "precision" else "max |e| after the transient"
            text = f"{p.status}: {measure} not comparable ({p.note or 'no sample after the transient'})"
        else:
            text = f"{p.status}: max |e| after {ts} s, {p.comparator} / proposed: {_ratios_text(p.late)}"
            if p.iae:
                text += f"; IAE ratio: {_ratios_text(p.iae)}"
            if p.note:
                text += f" ({p.note})"
        out.append(Evidence(STUDY, p.label, text))
    return out


def comparator_range_text(pairs: Sequence[PairJudgement], comparator: str) -> str:
    """``"DOBC / proposed from 0.839 to 3.18"``, or ``"without adaptive laws within 2.6 % of the proposed law
    (ratio 0.9997 to 1.026)"`` when every comparable axis is equal within the margin."""
    cells = [a for p in pairs if p.comparator == comparator for a in p.late if math.isfinite(a.ratio)]
    if not cells:
        return f"{comparator}: not comparable"
    lo, hi = min(a.ratio for a in cells), max(a.ratio for a in cells)
    if all(a.outcome == "equal" for a in cells):
        dev = max(abs(a.ratio - 1.0) for a in cells)
        return f"{comparator} within {_g(100 * dev, 2)} % of the proposed law (ratio {_g(lo, 4)} to {_g(hi, 4)})"
    return f"{comparator} / proposed from {_g(lo)} to {_g(hi)}"


def band_words(r: ComparisonRun) -> str:
    """How a run met the band, in words: kept it, sampled excursions, or stopped at the edge (continuous check)."""
    m = r.metrics
    parts = []
    if m.stopped_at_band_edge:
        parts.append(f"reached the band edge at t = {_g(r.diagnosis.time)} s and stopped there (continuous check)")
    if m.sampled_excursions:
        parts.append(f"{m.sampled_excursions} sampled excursion{'s' if m.sampled_excursions != 1 else ''} outside "
                     f"the band, {_g(sum(m.band_violation_time_s))} s outside, worst "
                     f"{_g(max(m.band_violation_worst_deg))} deg beyond the edge")
    if not parts:
        parts.append("kept the band" + ("" if r.success else f" until it stopped at t = {_g(r.diagnosis.time)} s "
                                         f"({r.diagnosis.code})"))
    return f"{r.method_name} " + " and ".join(parts)


def _summary(v: ClaimVerdict, result: ComparisonResult) -> str:
    n, k = len(v.pairs), sum(p.holds for p in v.pairs)
    ts = _g(result.study.transient_s)
    if v.id == "constraint_only_proposed":
        left = [p for p in v.pairs if result.run_of(p.scenario_name, p.comparator).metrics.left_band]
        return (f"Holds in {k} of {n} (scenario, comparator) pairs: a comparator left the band in {len(left)} pairs"
                + (" (" + "; ".join(p.label for p in left) + ")" if left else "")
                + f", and the proposed law completed inside the band in "
                f"{sum(1 for s in result.study.scenarios if not result.run_of(s.name, result.study.reference_method).metrics.left_band and result.run_of(s.name, result.study.reference_method).success)}"
                f" of {len(result.study.scenarios)} scenarios.")
    parts = [comparator_range_text(v.pairs, c) for c in result.study.comparators if any(p.comparator == c
                                                                                       for p in v.pairs)]
    return (f"Holds on every axis in {k} of {n} (scenario, comparator) pairs (margin "
            f"{_g(100 * result.study.precision_margin)} %); max |e| after {ts} s: " + "; ".join(parts) + ".")


def findings(result: ComparisonResult) -> list[Finding]:
    """One :class:`Finding` per claim this study answers (cmp.efficiency, cmp.band_others,
    cmp.without_adaptation, sim.disturbance), every number from the result. Runs that end before the first
    reference jump (the ``--quick`` study) decide none of them: every finding is then ``not checkable``
    (:func:`~kkv_analysis.studies.common.decides_manoeuvre`, the rule every study uses)."""
    horizon = max(r.t_final for r in result.runs) if result.runs else math.inf  # no run: nothing to cut short
    if not all(decides_manoeuvre(horizon, r.scenario) for r in result.runs):
        # the runs end before the first reference jump: only the start-up transient was seen (the --quick run)
        jump = min(first_reference_jump_s(r.scenario) for r in result.runs)
        why = (f"The runs end at {_g(horizon)} s, before the first reference jump at {_g(jump)} s: too short to "
               "decide.")
        ids = [v.claim_id for v in result.verdicts] + ["sim.disturbance"]
        ev = (Evidence(STUDY, "horizon", f"every run ends by {_g(horizon)} s; the first reference jump is at "
                                         f"{_g(jump)} s"),)
        return [Finding(cid, "not checkable", why, ev, grade="not_checkable") for cid in ids]
    out = []
    for v in result.verdicts:
        if v.verdict == "not checkable":  # no run of the law the claim names
            out.append(Finding(v.claim_id, "not checkable", "The study ran no method the claim is about.",
                               grade="not_checkable"))
            continue
        fails_in = tuple(f"{p.scenario_name} against {p.comparator}" for p in v.pairs if not p.holds)
        out.append(Finding(v.claim_id, v.verdict, _summary(v, result), tuple(_pair_evidence(v, result)), v.scope,
                           fails_in=fails_in, rests_on=rests_on(result), grade="simulated"))
    d = result.disturbance
    tol = _g(result.study.settling_tolerance_deg)
    ts = _g(result.study.transient_s)
    worst = [max(c.late_deg) for c in d.checks if c.status != "fails" or not c.note]
    summary = (f"The proposed law's max |e| after {ts} s is within the settling tolerance {tol} deg on every axis in "
               f"{sum(c.status == 'holds' for c in d.checks)} of {len(d.checks)} scenarios"
               + (f" (largest {_g(max(worst))} deg)" if worst else "") + ".")
    ev = tuple(Evidence(STUDY, f"{c.scenario_name} (proposed)",
                        f"{c.status}: max |e| after {ts} s " + ", ".join(f"{a} {_g(x)} deg" for a, x in zip(AXES, c.late_deg))
                        + f", tolerance {tol} deg" + (f" ({c.note})" if c.note else "")) for c in d.checks)
    fails_in = tuple(c.scenario_name for c in d.checks if c.status != "holds")
    out.append(Finding("sim.disturbance", d.verdict, summary, ev, d.scope, fails_in=fails_in, rests_on=rests_on(result),
                       grade="simulated"))
    return out


def rests_on(result: ComparisonResult) -> str:
    """What this study's verdicts rest on besides the runs (the overview states it beside the verdict)."""
    names = {r.method for r in result.runs}
    gains = "".join(f"{m.prose.rests_on(result.study.gain_rule)} and " for m in METHODS.values()
                    if m.name in names and m.prose.rests_on is not None)
    return (f"scenarios of our own (the paper's Table 1 is lost), {gains}a precision margin of "
            f"{_g(100 * result.study.precision_margin)} %")
