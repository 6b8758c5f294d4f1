"""The typed result of ``kkv compare``: two or more saved paper-study runs side by side.

The commonest question on a second day is "I changed a gain: what did it do?". :func:`compare_results`
answers it from saved results alone (nothing is re-run): the settings that differ between the inputs, every
metric of every run and axis with its change from the first input (the reference), each claim's verdict and
every run's outcome in each input. :class:`RunComparison` is a frozen dataclass with one JSON round trip
(:func:`~kkv_analysis.report.typed.result_to_json` / :func:`~kkv_analysis.report.typed.result_from_json`), like
a study's result; its report is :mod:`kkv_analysis.studies.run_comparison.report`.

Runs are matched by name. A run that one input lacks has no values there (NaN, shown as —), never a value of
another run. The metrics are those of :class:`~kkv_analysis.studies.paper_reproduction.result.TrackingMetrics` and
:class:`~kkv_analysis.studies.paper_reproduction.result.SignalPeaks` (the tracking metrics of
:func:`kkv_analysis.metrics.tracking_metrics`, Sec. 4 of Ning et al. (2023)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ...errors import ParameterError
from ...parameters import shown
from ...report.typed import Provenance, StudyResult, no_json
from ...report import fmt
from ...report.typst_doc import rich
from ..common import flatten, short_places
from ..figure_scales import ANGLE_TEX
from ..paper_reproduction.result import AXIS_SYMBOLS, PaperResult, RunRecord

__all__ = ["bottom_line", "verdict_rows", "AXIS_METRICS", "RUN_METRICS", "ComparedInput", "MetricChange", "RunComparison", "RunOutcomes",
           "SettingChange", "VerdictChange", "compare_results", "RELATIVE_CHANGE_FLOOR"]

#: Per-axis metrics: (field of TrackingMetrics, words, unit).
AXIS_METRICS = (
    ("max_error_deg", "max |e|", "deg"),
    ("max_error_after_transient_deg", "max |e| after the transient", "deg"),
    ("iae_deg_s", "IAE", "deg s"),
    ("band_distance_deg", "least distance to the band edge", "deg"),
)

#: Per-run metrics: (source, field, words, unit); source "metrics" (TrackingMetrics) or "peaks" (SignalPeaks).
RUN_METRICS = (
    ("metrics", "u_norm_peak", "peak of the control norm", "rad/s^2"),
    ("metrics", "u_norm_integral", "integral of the control norm", "rad/s"),
    ("metrics", "t_end", "end of the run", "s"),
    ("peaks", "omega_rad_s", "max |omega|", "rad/s"),
    ("peaks", "dG_norm", "max norm of Delta G hat", "-"),
    ("peaks", "theta_norm", "max norm of Theta hat", "rad/s^2"),
)

#: A change smaller than this fraction of the reference value (or, for a zero reference, in absolute value) is
#: "unchanged" in the counts of the bottom line: the inputs' metrics are read from JSON written with 17
#: significant digits, so equal runs give exactly equal values; 1e-9 leaves room for a different machine's
#: round-off (the engines agree to about 1e-10 in these metrics) while a changed gain moves them by far more.
RELATIVE_CHANGE_FLOOR = 1e-9


@dataclass(frozen=True)
class ComparedInput:
    """One compared result file: its label, where it was read, and the run records and verdicts it holds."""

    label: str
    path: str
    kind: str
    title: str
    quick: bool
    engine: str
    git_commit: str
    config_sha256: str
    runs: tuple[RunRecord, ...]
    verdicts: tuple[tuple[str, str], ...]  # (claim id, verdict)


@dataclass(frozen=True)
class SettingChange:
    """A scenario setting (dotted key of :class:`~kkv_analysis.scenario.Scenario`) whose value differs between
    the inputs, in a run every input has; ``run`` is ``"every run"`` when it differs the same way in every
    run. Values as text (``"—"``: the key is absent in that input's scenario)."""

    run: str
    key: str
    values: tuple[str, ...]


@dataclass(frozen=True)
class MetricChange:
    """One metric of one run (and axis, ``""`` for a per-run metric) in every input, in ``unit``."""

    run: str
    axis: str
    metric: str
    words: str
    unit: str
    values: tuple[float, ...]

    def change(self, i: int) -> float:
        """Input ``i``'s value minus the reference's (input 0), in ``unit`` (NaN where either is missing)."""
        return float(self.values[i] - self.values[0])

    def relative(self, i: int) -> float:
        """The change of input ``i`` as a fraction of the reference value (NaN when it is zero or missing)."""
        ref = self.values[0]
        return float(self.change(i) / abs(ref)) if math.isfinite(ref) and ref != 0 else float("nan")

    def changed(self, i: int) -> bool:
        """Whether input ``i`` differs from the reference by more than :data:`RELATIVE_CHANGE_FLOOR`."""
        a, b = self.values[0], self.values[i]
        if not (math.isfinite(a) and math.isfinite(b)):
            return not (a == b or (math.isnan(a) and math.isnan(b)))
        return abs(b - a) > RELATIVE_CHANGE_FLOOR * max(abs(a), 1.0 if a == 0 else 0.0)


@dataclass(frozen=True)
class VerdictChange:
    """One claim of Sec. 4: its verdict in each input, and whether it holds in each run of each input
    (``None``: the run is absent there)."""

    id: str
    claim: str
    verdicts: tuple[str, ...]
    runs: tuple[str, ...]
    holds: tuple[tuple[bool | None, ...], ...]  # holds[run][input]

    @property
    def changed(self) -> bool:
        """Whether the verdict or a run's holds differs between any two inputs (:meth:`changed_from`)."""
        return any(self.changed_from(i) for i in range(1, len(self.verdicts)))

    def changed_from(self, i: int) -> bool:
        """Whether input ``i`` differs from the reference: its verdict, or whether the claim holds in a run that
        both have (a run absent from one of them changes nothing here; the outcomes say it is absent)."""
        return self.verdicts[i] != self.verdicts[0] or any(
            h[0] is not None and h[i] is not None and h[0] != h[i] for h in self.holds)


@dataclass(frozen=True)
class RunOutcomes:
    """A run's outcome in each input (``"completed 30 s"`` or the diagnosis; ``"absent"``)."""

    run: str
    outcomes: tuple[str, ...]


@dataclass(frozen=True)
class RunComparison(StudyResult):
    """Two or more saved paper-study results compared (``kkv compare A.json B.json ...``).

    Input 0 is the reference: every change is that of another input relative to it. ``signals`` (kept out of
    the JSON: the inputs' own signal CSVs hold them) maps each input's label to its runs' sampled signals, for
    the overlay figures.
    """

    kind: ClassVar[str] = "run_comparison"
    schema_version: ClassVar[int] = 1

    inputs: tuple[ComparedInput, ...]
    settings: tuple[SettingChange, ...]
    metrics: tuple[MetricChange, ...]
    verdicts: tuple[VerdictChange, ...]
    outcomes: tuple[RunOutcomes, ...]
    provenance: Provenance
    signals: dict[str, dict[str, dict[str, np.ndarray]]] = no_json(default_factory=dict)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(i.label for i in self.inputs)

    @property
    def runs(self) -> tuple[str, ...]:
        """The run names of every input, in the order first met."""
        return tuple(o.run for o in self.outcomes)

    def changed_metrics(self, i: int = 1) -> list[MetricChange]:
        """The metrics input ``i`` changes (beyond :data:`RELATIVE_CHANGE_FLOOR`), largest relative change first."""
        out = [m for m in self.metrics if m.changed(i)]
        return sorted(out, key=lambda m: -abs(m.relative(i)) if math.isfinite(m.relative(i)) else -math.inf)

    def to_pandas(self):
        """One row per input × run × axis, one column per metric (its unit in the column name; a per-run metric
        such as the peak of ‖u‖ repeated on its run's three rows), plus the input's label, the run's outcome
        and the change of each metric from the reference input (``<metric> change [unit]``)."""
        import pandas as pd

        outcome = {(o.run, lab): o.outcomes[k] for o in self.outcomes for k, lab in enumerate(self.labels)}
        rows: dict[tuple[str, str, str], dict[str, Any]] = {}
        for m in self.metrics:
            for k, lab in enumerate(self.labels):
                for axis in ((m.axis,) if m.axis else AXIS_SYMBOLS):
                    row = rows.setdefault((lab, m.run, axis), {"input": lab, "run": m.run, "axis": axis,
                                                               "outcome": outcome[(m.run, lab)]})
                    row[f"{m.metric} [{m.unit}]"] = m.values[k]
                    row[f"{m.metric} change [{m.unit}]"] = m.change(k)
        return pd.DataFrame(list(rows.values()))

    def _repr_html_(self, figures: int = 1) -> str:
        """Jupyter's view: the bottom line, the verdict table, the metrics that change and the overlay figure
        of the first ``figures`` runs (inline SVG)."""
        from ...report import figure_svg
        from ...report.html import fragment, table_html

        labs = list(self.labels)
        n = len(labs)
        changed = [m for m in self.metrics if any(m.changed(i) for i in range(1, n))]
        rows = [[m.run, metric_name(m), unit_text(m.unit)] + list(m.values) + [percent(m.relative(i))
                                                                               for i in range(1, n)] for m in changed]
        tables = [table_html(["claim"] + labs + ["", "holds per run"], verdict_rows(self), "Verdicts on the claims "
                             "of Sec. 4 in each input"),
                  table_html(["run", "metric", "unit"] + labs + [f"relative, {x}" for x in labs[1:]], rows,
                             f"{len(changed)} of {len(self.metrics)} metrics change")]
        figs = [figure_svg(overlay_figure(self, r)) for r in [r for r in self.runs if has_signals(self, r)][:figures]]
        return fragment(f"Comparison {' vs '.join(labs)}", bottom_line(self), tables, figs)


# ---------------------------------------------------------------------------- the comparison in words
# (the report and the Jupyter view share them)

def unit_text(unit: str) -> str:
    return {"deg": "°", "deg s": "°·s", "rad/s^2": "rad/s²", "rad/s": "rad/s", "s": "s", "-": "–"}.get(unit, unit)


def percent(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x * 100:+.3g} %"


def metric_name(m: MetricChange) -> str:
    return f"{m.words} ({m.axis})" if m.axis else m.words


def _claim_numbers(numbers: list[int]) -> str:
    """``claim 2`` / ``claims 2 and 5`` / ``claims 1, 2 and 5``: the rows of the verdict table, in words (a
    reader sees the table's rows, not the claims' identifiers)."""
    if len(numbers) == 1:
        return f"claim {numbers[0]}"
    return "claims " + ", ".join(map(str, numbers[:-1])) + f" and {numbers[-1]}"


def bottom_line(result: RunComparison) -> list[Any]:
    """The comparison in two or three sentences, computed from it: what differs, how many metrics and
    verdicts change, and the largest change (of the second input against the reference)."""
    labs = result.labels
    ref = labs[0]
    text: list[Any] = []
    if result.settings:
        shown_settings = result.settings[:4]
        text.append(f"{' and '.join(labs[1:])} against {ref}: the inputs differ in {len(result.settings)} "
                    f"setting{'s' if len(result.settings) != 1 else ''} ("
                    + "; ".join(f"{s.key} {' → '.join(s.values)}" + ("" if s.run == "every run" else f" in {s.run}")
                                for s in shown_settings)
                    + ("; …" if len(result.settings) > 4 else "") + "). ")
    else:
        text.append(f"{' and '.join(labs[1:])} against {ref}: the inputs run the same scenarios (no setting "
                    "differs). ")
    for i in range(1, len(labs)):
        changed = result.changed_metrics(i)
        moved = [v for v in result.verdicts if v.changed_from(i)]
        text.append(f"{labs[i]} changes {len(changed)} of {len(result.metrics)} metrics "
                    f"(runs × axes) and {len(moved)} of {len(result.verdicts)} verdicts on the claims of Sec. 4"
                    + (" (" + _claim_numbers([result.verdicts.index(v) + 1 for v in moved]) + " of Table 1)"
                       if moved else "") + ".")
        finite = [m for m in changed if math.isfinite(m.relative(i)) and m.metric != "t_end"]  # not the horizon
        if finite:
            m = finite[0]
            u = unit_text(m.unit)
            text.append(f" Largest relative change: {metric_name(m)} in {m.run}, from {fmt(m.values[0], 4)} {u} "
                        f"to {fmt(m.values[i], 4)} {u} ({percent(m.relative(i))}).")
        text.append(" ")
    outcome_changes = [o for o in result.outcomes if len(set(o.outcomes)) > 1 and "absent" not in o.outcomes]
    absent = {lab: [o.run for o in result.outcomes if o.outcomes[k] == "absent"] for k, lab in enumerate(labs)}
    for lab, runs in absent.items():
        if runs:
            text.append(f"Runs absent from {lab}: {', '.join(runs)}. ")
    if outcome_changes:
        text.append("Outcomes that differ: " + "; ".join(f"{o.run}: " + " vs ".join(_short_outcome(x) for x in o.outcomes)
                                                        for o in outcome_changes) + ".")
    elif any(absent.values()):
        text.append("The runs every input has end the same way in each.")
    else:
        text.append(f"Every run ends the same way in every input ({result.outcomes[0].outcomes[0]}"
                    + (" and the others alike" if len(result.outcomes) > 1 else "") + ").")
    return rich(*text)


def _short_outcome(outcome: str) -> str:
    """``"completed 30 s"``, or a diagnosis cut before its details (``"band_left at t = 5 s"``)."""
    return outcome.split(":", 1)[0]


def holds_mark(h: bool | None) -> str:
    return "—" if h is None else ("✓" if h else "✗")


def verdict_rows(result: RunComparison) -> list[list[Any]]:
    """One row per claim: the verdict in each input, whether it changed, and per run the holds marks."""
    rows = []
    for v in result.verdicts:
        per_run = "; ".join(f"{run}: {' '.join(holds_mark(h) for h in hs)}" for run, hs in zip(v.runs, v.holds))
        rows.append([v.claim] + [short_places(x) for x in v.verdicts] + ["changed" if v.changed else "same", per_run])
    return rows


# ---------------------------------------------------------------------------- building the comparison

def _value_text(v: Any) -> str:
    return "—" if v is None else (str(v) if not isinstance(v, float) else repr(v))


def _settings(inputs: list[ComparedInput], runs: list[str]) -> list[SettingChange]:
    per_run: list[tuple[str, str, tuple[str, ...]]] = []
    for run in runs:
        flat = []
        for inp in inputs:
            rec = next((r for r in inp.runs if r.name == run), None)
            flat.append(dict(flatten(rec.scenario)) if rec is not None else None)
        if any(f is None for f in flat):  # a run some input lacks: its outcome says "absent", not every key
            continue
        keys = sorted({k for f in flat if f is not None for k in f if k != "name"})
        for key in keys:
            vals = tuple("—" if f is None else _value_text(f.get(key)) for f in flat)
            if len(set(vals)) > 1:
                per_run.append((run, key, vals))
    out: list[SettingChange] = []
    every = {}
    for run, key, vals in per_run:
        every.setdefault((key, vals), []).append(run)
    done = set()
    for run, key, vals in per_run:
        if len(every[(key, vals)]) == len(runs):
            if (key, vals) not in done:
                out.append(SettingChange("every run", key, vals))
                done.add((key, vals))
        else:
            out.append(SettingChange(run, key, vals))
    return out


def _metric_rows(inputs: list[ComparedInput], runs: list[str]) -> list[MetricChange]:
    out = []
    nan = float("nan")
    for run in runs:
        recs = [next((r for r in inp.runs if r.name == run), None) for inp in inputs]
        for field, words, unit in AXIS_METRICS:
            for a, sym in enumerate(AXIS_SYMBOLS):
                vals = tuple(nan if r is None else float(getattr(r.metrics, field)[a]) for r in recs)
                out.append(MetricChange(run, sym, field, words, unit, vals))
        for source, field, words, unit in RUN_METRICS:
            vals = tuple(nan if r is None else float(getattr(getattr(r, source), field)) for r in recs)
            out.append(MetricChange(run, "", field, words, unit, vals))
    return out


def _verdict_rows(results: list[PaperResult], runs: list[str]) -> list[VerdictChange]:
    ids = list(dict.fromkeys(v.id for res in results for v in res.verdicts))
    out = []
    for vid in ids:
        vs = [res.verdict(vid) for res in results]
        claim = next(v.claim for v in vs if v is not None)
        holds = tuple(tuple(None if v is None else next((e.holds for e in v.evidence if e.run == run), None)
                            for v in vs) for run in runs)
        out.append(VerdictChange(vid, claim, tuple("—" if v is None else v.verdict for v in vs), tuple(runs), holds))
    return out


def compare_results(results: list[PaperResult] | tuple[PaperResult, ...], labels: list[str] | tuple[str, ...],
                    paths: list[str] | tuple[str, ...] | None = None, provenance: Provenance | None = None
                    ) -> RunComparison:
    """Compare paper-study results (``results[0]`` is the reference) under their ``labels``.

    Parameters
    ----------
    results : sequence of PaperResult
        At least two, each with its signals when the overlay figures are wanted
        (:func:`kkv_analysis.studies.load_result` reads them back from the CSVs).
    labels : sequence of str
        One short, distinct, non-empty name per result (a legend entry and a table column).
    paths : sequence of str, optional
        Where each result was read (recorded in the comparison).
    provenance : Provenance, optional
        The code that made the comparison (default: this checkout's, hashing nothing).

    Raises
    ------
    ParameterError
        Fewer than two results, a result that is not a paper-reproduction result, or labels that are not one
        distinct, non-empty, printable name per result.
    """
    results = list(results)
    labels = list(labels)
    if len(results) < 2:
        raise ParameterError(f"compare: results must hold at least two results to compare; got {len(results)}")
    for k, res in enumerate(results):
        if not isinstance(res, PaperResult):
            kind = getattr(res, "kind", type(res).__name__)
            raise ParameterError(f"compare: results[{k}] must be a paper_reproduction result (kkv run "
                                 f"studies/paper_reproduction.toml); got a {shown(kind)} result")
    if len(labels) != len(results):
        raise ParameterError(f"compare: labels must give one name per result ({len(results)}); got {len(labels)}: "
                             f"{shown(labels)}")
    for lab in labels:
        if not isinstance(lab, str) or not lab.strip() or not lab.isprintable() or len(lab) > 40:
            raise ParameterError(f"compare: every label must be a printable name of 1 to 40 characters; got "
                                 f"{shown(lab)}")
    if len(set(labels)) != len(labels):
        raise ParameterError(f"compare: labels must be distinct; got {shown(labels)}")
    paths = list(paths) if paths is not None else ["" for _ in results]
    runs = list(dict.fromkeys(r.name for res in results for r in res.runs))
    inputs = [ComparedInput(label=lab, path=str(p), kind=res.kind, title=res.study.title, quick=res.study.quick,
                            engine=res.provenance.engine, git_commit=res.provenance.git_commit,
                            config_sha256=res.provenance.config_sha256, runs=tuple(res.runs),
                            verdicts=tuple((v.id, v.verdict) for v in res.verdicts))
              for lab, p, res in zip(labels, paths, results)]
    outcomes = [RunOutcomes(run, tuple(next((r.outcome for r in res.runs if r.name == run), "absent")
                                       for res in results)) for run in runs]
    if provenance is None:
        from ...report import provenance as _provenance

        provenance = Provenance.of(_provenance(b""))
    return RunComparison(inputs=tuple(inputs), settings=tuple(_settings(inputs, runs)),
                         metrics=tuple(_metric_rows(inputs, runs)), verdicts=tuple(_verdict_rows(results, runs)),
                         outcomes=tuple(outcomes), provenance=provenance,
                         signals={lab: dict(res.signals) for lab, res in zip(labels, results)})


# ------------------------------------------------------------------ the overlay figure
# Kept with the result so that both the PDF report and the result's Jupyter view draw it (a result may not import
# a figures module); matplotlib is imported only when the figure is drawn.


def overlay_figure(result: Any, run: str) -> Figure:
    """Run ``run`` of ``result`` (a :class:`~kkv_analysis.studies.run_comparison.result.RunComparison`) in every
    input overlaid: one panel per angle with the tracking error
    :math:`e_i = \\xi_i - \\xi_{d,i}` of each input in its colour inside the band of the first (shaded, drawn
    relative to its reference), and one panel of the control norm ‖u‖₂ (log scale)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 6.2))
    axes = fig.subplots(4, 1, sharex=True, squeeze=False)[:, 0]
    present = [(lab, result.signals.get(lab, {}).get(run)) for lab in result.labels]
    present = [(lab, s) for lab, s in present if s is not None]
    dashes = ("-", "-.", ":", (0, (5, 1)))
    for a in range(3):
        ax = axes[a]
        lab0, s0 = present[0]
        lo, hi = s0["y_low_deg"][:, a] - s0["xi_d_deg"][:, a], s0["y_up_deg"][:, a] - s0["xi_d_deg"][:, a]
        ax.fill_between(s0["t"], lo, hi, color="0.9", lw=0, label=f"band ({lab0})")
        peak = 0.0
        for k, (lab, s) in enumerate(present):
            e = s["xi_deg"][:, a] - s["xi_d_deg"][:, a]
            peak = max(peak, float(np.nanmax(np.abs(e))) if e.size else 0.0)
            ax.plot(s["t"], e, f"C{k}", lw=1.1, ls=dashes[k % 4], label=rf"$e_{ANGLE_TEX[a]}$ {lab}")
        ax.axhline(0.0, color="k", lw=0.5)
        if 0.0 < peak < 0.9 * float(np.nanmax(hi)):  # zoomed to the errors: the band may reach past the axis
            ax.set_ylim(-1.15 * peak, 1.15 * peak)
        ax.set_ylabel(rf"$e_{ANGLE_TEX[a]}$ [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=len(present) + 1)
    ax = axes[3]
    for k, (lab, s) in enumerate(present):
        ax.plot(s["t"], s["u_norm"], f"C{k}", lw=1.0, ls=dashes[k % 4], label=lab)
    ax.set_yscale("log")
    ax.set_ylabel(r"$\|u\|_2$ [rad/s$^2$]")
    ax.legend(loc="upper right", fontsize=7, ncol=len(present))
    ax.grid(alpha=0.3)
    axes[-1].set_xlabel(r"$t$ [s]")
    axes[0].set_title(run, fontsize=9, loc="left")
    fig.tight_layout()
    return fig


def has_signals(result: Any, run: str) -> bool:
    """Whether any input of ``result`` has the sampled signals of ``run``."""
    return any(run in result.signals.get(lab, {}) for lab in result.labels)
