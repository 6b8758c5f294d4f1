"""The paper-reproduction study's typed result, and its verdicts and findings on the claims of Sec. 4.

:class:`PaperResult` is what :func:`kkv_analysis.studies.paper_reproduction.study.run`
returns, what :mod:`kkv_analysis.studies.paper_reproduction.report` renders and what
``<study>.json`` holds. :func:`verdicts` judges the runs;
:meth:`PaperResult.findings` (:func:`paper_findings`) answers the paper's claims
of :mod:`kkv_analysis.studies.claims` from them. Kept apart from the study
module so that the report never imports the study; every name stays
importable from :mod:`kkv_analysis.studies.paper_reproduction.study`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Literal

import numpy as np

from ...report import figure_svg, fmt
from ...report.html import fragment, table_html
from ...report.typed import Evidence, Finding, Provenance, RunDiagnosis, StudyResult, no_json
from ..common import decides_manoeuvre, diagnosis_words
from ..figure_scales import ANGLE_TEX

__all__ = ["AXIS_SYMBOLS", "ClaimVerdict", "Diagnosis", "PaperResult", "RunEvidence", "RunRecord", "SignalPeaks",
           "StudyInfo", "TrackingMetrics", "paper_findings", "verdicts"]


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

    ``omega_rad_s``: max ``|ω_i|`` [rad/s] over the three axes; ``dG_norm``: max ‖ΔĜ‖_F [–] (ΔĜ multiplies
    ω in ξ̇ of (4)); ``theta_norm``: max ‖Θ̂‖_F [rad/s²] (Θ̂ᵀΦ is an acceleration, Φ dimensionless);
    ``u_norm``: max ‖u‖₂ [rad/s²]; all finite when the run completes.
    """

    omega_rad_s: float
    dG_norm: float
    theta_norm: float
    u_norm: float


@dataclass(frozen=True)
class StepSpecs:
    """The step-response specifications of one axis at the reference's first complete jump
    (:func:`kkv_analysis.studies.paper_reproduction.study.first_jump_specs`, :func:`kkv_analysis.metrics.step_info`).

    ``axis`` 0, 1, 2 (θ, ψ, γ); the jump at ``jump_s`` [s] of ``step_deg`` [deg], measured from the attitude
    at the jump to the filtered reference at the window's end (half a period later); ``rise_s`` (10 % to 90 %),
    ``settling_s`` (2 %; NaN: not settled in the window), ``overshoot_pct`` [%] and ``peak_s`` [s] from the jump.
    """

    axis: int
    jump_s: float
    step_deg: float
    rise_s: float
    settling_s: float
    overshoot_pct: float
    peak_s: float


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
    #: step-response specifications at each axis's first complete reference jump (none: no jump in the run)
    steps: tuple[StepSpecs, ...] = ()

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
    #: 2: every claim's verdict is judged on every run (the variants as printed included), not the conditions only
    schema_version: ClassVar[int] = 2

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

    def to_pandas(self):
        """One row per run × axis (θ, ψ, γ): the run's name, group and outcome, the per-axis metrics and the
        run's own (the peak and integral of ‖u‖, the signal peaks, repeated on its three rows), the unit in
        every metric's column name."""
        import pandas as pd

        rows = []
        for r in self.runs:
            m, p = r.metrics, r.peaks
            for a, sym in enumerate(AXIS_SYMBOLS):
                rows.append({"run": r.name, "group": r.group, "outcome": r.outcome, "success": r.success, "axis": sym,
                             "max_error [deg]": m.max_error_deg[a],
                             "max_error_after_transient [deg]": m.max_error_after_transient_deg[a],
                             "iae [deg s]": m.iae_deg_s[a], "band_distance [deg]": m.band_distance_deg[a],
                             "band_left": m.band_left, "u_norm_peak [rad/s^2]": m.u_norm_peak,
                             "u_norm_integral [rad/s]": m.u_norm_integral, "t_end [s]": m.t_end,
                             "omega_peak [rad/s]": p.omega_rad_s, "dG_norm_peak [-]": p.dG_norm,
                             "theta_norm_peak [rad/s^2]": p.theta_norm})
        return pd.DataFrame(rows)

    def _repr_html_(self) -> str:
        """Jupyter's view: the verdicts, every run's outcome and the attitude of the working conditions."""
        return paper_html(self)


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


def _run_outcome(r: RunRecord) -> str:
    """``"completed 30 s"`` or ``"stopped at t = 5 s: reached the band edge"`` (the diagnosis in words)."""
    if r.success or r.diagnosis is None:
        return r.outcome if not r.success else f"completed {fmt(r.t_final, 3)} s"
    return _short_stop(r)


def _stopped(r: RunRecord) -> str:
    """``"; the run stopped at t = 5 s: reached the band edge"`` (the diagnosis in words), ``""`` if it completed."""
    if r.success:
        return ""
    return "; the run " + (_short_stop(r) if r.diagnosis is not None else f"stopped: {r.outcome}")


def verdicts(study: StudyInfo, runs: tuple[RunRecord, ...] | list[RunRecord]) -> list[ClaimVerdict]:
    """Our verdicts on the claims of Sec. 4, each judged on every run: the working conditions and the
    variants of the configuration as printed (a claim the paper makes about its own configuration must hold
    there too), with whether it holds in each run and the numbers.

    Thresholds: the 2° claim holds in a run when the largest ``|error|`` on every axis is below 2°
    (strictly); "disturbances well suppressed" when the largest ``|error|`` after ``transient_s`` is below
    ``steady_error_fraction`` × the band half-width on every axis (our threshold: the paper gives none). A run
    that stopped before its horizon holds none of them. ``as_printed`` judges the variants alone: does the
    configuration as printed run to its horizon inside the band?
    """
    runs = list(runs)
    frac = study.steady_error_fraction
    out = [
        _claim_verdict("constraint", "The output satisfies the output constraint all the time (Sec. 4, Figs. 2–4).",
                       runs, lambda r: r.success and not r.metrics.band_left,
                       lambda r: f"least distance to the band edge {fmt(min(r.metrics.band_distance_deg), 3)}°"
                       + _stopped(r)),
        _claim_verdict("error_2deg", "The tracking errors of the attitude angles are limited within 2° (Sec. 4).",
                       runs, lambda r: r.success and max(r.metrics.max_error_deg) < 2.0,
                       lambda r: "max |e|: " + _axes_text(r.metrics.max_error_deg) + _stopped(r)),
        _claim_verdict("disturbance", "The disturbances are well suppressed (Sec. 4).", runs,
                       lambda r: r.success and max(r.metrics.max_error_after_transient_deg) < frac * min(r.band_deg),
                       lambda r: f"max |e| after {fmt(study.transient_s, 3)} s: "
                       + _axes_text(r.metrics.max_error_after_transient_deg)
                       + f" (threshold {fmt(frac * min(r.band_deg), 3)}°)" + _stopped(r)),
        _claim_verdict("tracking", "The states track the desired signals under different working conditions "
                       "(Sec. 4).", runs, lambda r: r.success, _run_outcome),
    ]
    variants = [r for r in runs if r.group == "variant"]
    if variants:
        out.append(_claim_verdict(
            "as_printed", "The design works with the configuration exactly as printed (g(u) = u tanh u, raw "
            "square-wave references, band ξ_d ± 2°).", variants,
            lambda r: r.success and not r.metrics.band_left, _run_outcome))
    return out


#: The paper's symbols of the three attitude angles, in the project's order (θ pitch, ψ yaw, γ roll).
AXIS_SYMBOLS = ("θ", "ψ", "γ")


#: What every verdict of this study rests on besides the runs (the overview states it beside the verdict).
RESTS_ON = ("working conditions of our own (the paper's Table 1 of uncertainty values is lost) and, in the "
            "conditions, a prefiltered reference and an invertible actuator map; the variants run the paper's "
            "configuration as printed")


def _short_stop(r: RunRecord) -> str:
    """Why a run that stopped fails a claim, in words (``"stopped at t = 5 s: reached the band edge"``)."""
    d = r.diagnosis
    if d is None:
        return ""
    words = diagnosis_words(d.code)
    return f"stopped at t = {fmt(d.time, 3)} s: {words}"


def paper_findings(result: PaperResult) -> list[Finding]:
    """The paper's claims this study answers (:mod:`kkv_analysis.studies.claims`), from the verdicts.

    Every run is weighed, the working conditions and the variants of the configuration as printed alike:
    a claim is ``supported`` when it holds in every run, ``supported only in`` the runs where it holds when
    some (the others named in ``fails_in``), else ``not supported``. Boundedness (``sim.bounded_signals``)
    holds in a run that completes its horizon with finite peaks of ω, ‖ΔĜ‖_F, ‖Θ̂‖_F and ‖u‖. Theorem 1's
    convergence of the error to zero cannot be decided by a finite-horizon run: the study gives it ``not
    checkable``, with the error left at the end of the horizon as evidence. Runs that end before the first
    reference jump (the ``--quick`` run) decide nothing: every finding is then ``not checkable``
    (:func:`~kkv_analysis.studies.common.decides_manoeuvre`). Grade: ``simulated`` (read off the runs).
    """
    conds = result.conditions
    runs = list(result.runs)
    # a horizon that ends before the first reference jump (the --quick run) has seen only the start-up transient
    quick = bool(conds) and not all(decides_manoeuvre(r.t_final, r.scenario) for r in conds)
    by_name = {r.name: r for r in runs}

    def judged(claim_id: str, held: list[str], ev: tuple[Evidence, ...], number: str, what: str) -> Finding:
        n = len(ev)
        if quick:
            return Finding(claim_id, "not checkable", f"The runs end at {fmt(_horizon(result), 3)} s, before the "
                           "first reference jump: too short to decide.", ev, grade="not_checkable")
        fails_in = tuple(e.item for e in ev if e.item not in held)
        why = "; ".join(f"{e.item} ({_short_stop(by_name[e.item]) or e.text.removeprefix('fails: ')})"
                        for e in ev if e.item not in held)
        common = dict(rests_on=RESTS_ON, grade="simulated")
        if len(held) == n:
            return Finding(claim_id, "supported", f"{what} in all {n} runs{number}.", ev, **common)
        if held:
            return Finding(claim_id, "supported only in", f"{what} in {len(held)} of {n} runs{number}; not in "
                           f"{why}.", ev, scope=", ".join(held), fails_in=fails_in, **common)
        return Finding(claim_id, "not supported", f"{what} in none of the {n} runs{number}.", ev,
                       fails_in=fails_in, **common)

    def from_verdict(claim_id: str, vid: str, what: str) -> Finding | None:
        v = result.verdict(vid)
        if v is None:
            return None
        ev = tuple(Evidence("paper_reproduction", f"{e.run}", ("holds: " if e.holds else "fails: ") + e.numbers)
                   for e in v.evidence)
        return judged(claim_id, list(v.supported_in), ev, _deciding_number(vid, runs), what)

    out = [f for f in (from_verdict("sim.tracking", "tracking", "Runs to its horizon"),
                       from_verdict("sim.band", "constraint", "Stays inside the band"),
                       from_verdict("sim.two_degrees", "error_2deg", "Errors stay below 2°"),
                       from_verdict("sim.disturbance", "disturbance", "Error after the transient below the "
                                                                      "threshold")) if f is not None]
    bounded = [(r, r.success and all(np.isfinite(x) for x in (r.peaks.omega_rad_s, r.peaks.dG_norm,
                                                                r.peaks.theta_norm, r.peaks.u_norm)))
               for r in runs]
    ev = tuple(Evidence("paper_reproduction", r.name,
                        ("holds: " if b else "fails: ")
                        + f"max |ω| {fmt(r.peaks.omega_rad_s, 3)} rad/s, max ‖ΔĜ‖ {fmt(r.peaks.dG_norm, 3)}, "
                        f"max ‖Θ̂‖ {fmt(r.peaks.theta_norm, 3)} rad/s², max ‖u‖ {fmt(r.peaks.u_norm, 3)} rad/s²"
                        + _stopped(r)) for r, b in bounded)
    out.append(judged("sim.bounded_signals", [r.name for r, b in bounded if b], ev, "",
                      "Every signal of Figs. 5–7 stays finite over the horizon"))
    tail = tuple(Evidence("paper_reproduction", r.name,
                          f"largest |e| left after {fmt(result.study.transient_s, 3)} s, worst axis "
                          f"{fmt(max(r.metrics.max_error_after_transient_deg), 3)}° (not zero within the "
                          f"{fmt(r.metrics.t_end, 3)} s run)") for r in conds if r.success)
    out.append(Finding("proof.theorem1", "not checkable", "A finite-horizon simulation cannot show convergence "
                       "to zero; the error left at the end of each completed condition is given as evidence.", tail,
                       grade="not_checkable"))
    return out


def _deciding_number(vid: str, runs: list[RunRecord]) -> str:
    """The number that decides claim ``vid`` over the completed runs, as a clause (``""`` when none): the worst
    value, since each claim is about the worst case."""
    done = [r for r in runs if r.success]
    if not done:
        return ""
    if vid == "constraint":
        return (f"; least distance to the band edge over the completed runs "
                f"{fmt(min(min(r.metrics.band_distance_deg) for r in done), 3)}°")
    if vid == "error_2deg":
        return f"; largest tracking error {fmt(max(max(r.metrics.max_error_deg) for r in done), 3)}° (bound 2°)"
    if vid == "disturbance":
        worst = max(max(r.metrics.max_error_after_transient_deg) for r in done)
        return f"; largest error after the transient {fmt(worst, 3)}°"
    return ""


def _horizon(result: PaperResult) -> float:
    return max((r.t_final for r in result.conditions), default=0.0)


# ------------------------------------------------------------------ the result's Jupyter view
# Kept with the result (not in the report) because Jupyter asks the result itself for its view; matplotlib is
# imported only when a figure is drawn.


def attitude_figure(result: Any, runs: list[Any]) -> Figure:
    """One panel per run: the three angles ξ (solid) against their references ξ_d (dashed) and the band edges
    (thin), in degrees; a run whose signals the result does not hold is left out."""
    runs = [r for r in runs if r.name in result.signals]
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 1.3 * max(len(runs), 1) + 0.6))
    axes = fig.subplots(max(len(runs), 1), 1, sharex=True, squeeze=False)[:, 0]
    for ax, r in zip(axes, runs):
        s = result.signals[r.name]
        for a in range(3):
            ax.plot(s["t"], s["xi_deg"][:, a], f"C{a}", lw=1.1, label=rf"${ANGLE_TEX[a]}$")
            ax.plot(s["t"], s["xi_d_deg"][:, a], f"C{a}", lw=0.8, ls="--")
            ax.plot(s["t"], s["y_up_deg"][:, a], f"C{a}", lw=0.4, alpha=0.6)
            ax.plot(s["t"], s["y_low_deg"][:, a], f"C{a}", lw=0.4, alpha=0.6)
        ax.set_title(f"{r.name}: {r.outcome}", fontsize=8, loc="left")
        ax.set_ylabel("angle [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel(r"$t$ [s]")
    fig.tight_layout()
    return fig


def paper_html(result: Any) -> str:
    """The result as HTML: the verdict on each claim with the runs where it holds, each run's outcome and
    largest errors, and the attitude figure of the working conditions (inline SVG)."""
    verdicts = [[v.claim, v.verdict, ", ".join(v.supported_in) or "none"] for v in result.verdicts]
    runs = [[r.name, r.group, r.outcome, fmt(max(r.metrics.max_error_deg), 4), fmt(min(r.metrics.band_distance_deg), 4),
             fmt(r.metrics.u_norm_peak, 4)] for r in result.runs]
    tables = [table_html(["claim of Sec. 4", "verdict", "holds in"], verdicts, "Verdicts on the claims of Sec. 4"),
              table_html(["run", "group", "outcome", "max |e| [deg]", "least distance to the band edge [deg]",
                          "peak ||u|| [rad/s^2]"], runs, "Every run (result.to_pandas() has every metric per axis)")]
    figs = [figure_svg(attitude_figure(result, result.conditions))] if result.signals else []
    return fragment(result.study.title + (" (quick)" if result.study.quick else ""), "", tables, figs)
