"""The report of ``kkv compare``: what changed between saved paper-study runs, drawn from a :class:`RunComparison`.

Page 1: the bottom line (the settings that differ, how many metrics and verdicts moved, the largest change)
and the verdict table (each claim of Sec. 4 of Ning et al. (2023) in every input, changed rows marked). Then
every run's outcome, the settings that differ, the metrics table (every run × axis, each input's value and
its change from the reference), the overlay figures of the attitude against its band and of the control
norm, and where each input was read. The same tables, as HTML, are the result's ``_repr_html_`` in Jupyter.
"""

from __future__ import annotations

import html as _html
import math
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from ..report import Document, figure_svg, fmt
from ..report.typst_doc import Math, rich
from .common import short_places
from .run_comparison_result import MetricChange, RunComparison

__all__ = ["bottom_line", "html", "overlay_figure", "render"]

_MT = (r"\theta", r"\psi", r"\gamma")
_TM = {"θ": "theta", "ψ": "psi", "γ": "gamma"}

def _unit_text(unit: str) -> str:
    return {"deg": "°", "deg s": "°·s", "rad/s^2": "rad/s²", "rad/s": "rad/s", "s": "s", "-": "–"}.get(unit, unit)


def _pct(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x * 100:+.3g} %"


def _metric_name(m: MetricChange) -> str:
    return f"{m.words} ({m.axis})" if m.axis else m.words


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
        moved = [v for v in result.verdicts if len({v.verdicts[0], v.verdicts[i]}) > 1
                 or any(len({h[0], h[i]}) > 1 for h in v.holds)]
        text.append(f"{labs[i]} changes {len(changed)} of {len(result.metrics)} metrics "
                    f"(runs × axes) and {len(moved)} of {len(result.verdicts)} verdicts on the claims of Sec. 4"
                    + (" (" + ", ".join(v.id for v in moved) + ")" if moved else "") + ".")
        finite = [m for m in changed if math.isfinite(m.relative(i))]
        if finite:
            m = finite[0]
            u = _unit_text(m.unit)
            text.append(f" Largest relative change: {_metric_name(m)} in {m.run}, from {fmt(m.values[0], 4)} {u} "
                        f"to {fmt(m.values[i], 4)} {u} ({_pct(m.relative(i))}).")
        text.append(" ")
    outcome_changes = [o for o in result.outcomes if len(set(o.outcomes)) > 1]
    if outcome_changes:
        text.append("Outcomes that differ: " + "; ".join(f"{o.run}: " + " vs ".join(o.outcomes)
                                                        for o in outcome_changes) + ".")
    else:
        text.append(f"Every run ends the same way in every input ({result.outcomes[0].outcomes[0]}"
                    + (" and the others alike" if len(result.outcomes) > 1 else "") + ").")
    return rich(*text)


def _holds_mark(h: bool | None) -> str:
    return "—" if h is None else ("✓" if h else "✗")


def verdict_rows(result: RunComparison) -> list[list[Any]]:
    """One row per claim: the verdict in each input, whether it changed, and per run the holds marks."""
    rows = []
    for v in result.verdicts:
        per_run = "; ".join(f"{run}: {' '.join(_holds_mark(h) for h in hs)}" for run, hs in zip(v.runs, v.holds))
        rows.append([v.claim] + [short_places(x) for x in v.verdicts] + ["changed" if v.changed else "same", per_run])
    return rows


def metric_rows(result: RunComparison) -> list[list[Any]]:
    """One row per run × metric × axis: each input's value, then each other input's change and relative change."""
    rows = []
    last_run = None
    n = len(result.inputs)
    for m in result.metrics:
        head = m.run if m.run != last_run else ""
        last_run = m.run
        name = rich(m.words, " (", Math(_TM[m.axis]), ")") if m.axis else m.words
        rows.append([head, name, _unit_text(m.unit)] + list(m.values)
                    + [x for i in range(1, n) for x in (m.change(i), _pct(m.relative(i)))])
    return rows


def overlay_figure(result: RunComparison, run: str) -> Figure:
    """Run ``run`` in every input overlaid: one panel per angle with the tracking error
    :math:`e_i = \\xi_i - \\xi_{d,i}` of each input in its colour inside the band of the first (shaded, drawn
    relative to its reference), and one panel of the control norm ‖u‖₂ (log scale)."""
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
        for k, (lab, s) in enumerate(present):
            ax.plot(s["t"], s["xi_deg"][:, a] - s["xi_d_deg"][:, a], f"C{k}", lw=1.1, ls=dashes[k % 4],
                    label=rf"$e_{_MT[a]}$ {lab}")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(rf"$e_{_MT[a]}$ [deg]")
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


def _has_signals(result: RunComparison, run: str) -> bool:
    return any(run in result.signals.get(lab, {}) for lab in result.labels)


def render(result: RunComparison, path: str | Path) -> Path:
    """Write the comparison's PDF report to ``path`` (atomically)."""
    labs = result.labels
    n = len(labs)
    doc = Document("Comparison of paper-study runs", subtitle=f"kkv-analysis: {' vs '.join(labs)} (reference "
                   f"{labs[0]}), Ning et al. (2023), Sec. 4")
    doc.callout(bottom_line(result))
    doc.table(["claim of Sec. 4"] + [f"verdict, {lab}" for lab in labs] + ["", "holds per run (" + " ".join(labs) + ")"],
              verdict_rows(result),
              caption="The verdict on each claim of Sec. 4 in every input (as each study judged it), whether it "
              "changed, and per run whether the claim holds (✓), fails (✗) or the run is absent (—), in the order "
              "of the inputs: look at the rows marked changed.",
              align="left", widths=["10em"] + ["1fr"] * n + ["4em", "2fr"], keep_together=False)
    doc.outline()

    doc.heading("Outcomes")
    doc.table(["run"] + list(labs), [[o.run] + list(o.outcomes) for o in result.outcomes],
              caption="How each run ended in each input (completed, or the named diagnosis and its time): a "
              "changed outcome changes every metric of that run.", align="left")

    doc.heading("Settings that differ")
    if result.settings:
        doc.table(["run", "key"] + list(labs), [[s.run, s.key] + list(s.values) for s in result.settings],
                  caption="Every scenario key whose value differs between the inputs (units: see kkv keys "
                  "paper_reproduction); 'every run' when it differs the same way in all of them.", align="left")
    else:
        doc.paragraph("No scenario setting differs between the inputs: they ran the same scenarios (a difference "
                      "in the metrics then comes from the code or the engine, see the inputs table).")

    doc.heading("Metrics")
    changes = [x for i in range(1, n) for x in (f"change {labs[i]} − {labs[0]}", f"relative, {labs[i]}")]
    doc.table(["run", "metric", "unit"] + list(labs) + changes, metric_rows(result),
              caption=rich("Every metric of every run and axis in each input, and each input's change from the "
                           f"reference {labs[0]} (in the metric's unit, and relative to the reference's value; — "
                           "where a run is absent or the reference is zero). ", Math("|e|"),
                           " is the tracking error, IAE its time integral; compare the columns of the inputs."),
              align=["left", "left", "left"] + ["right"] * (n + 2 * (n - 1)), keep_together=False)

    doc.heading("Signals overlaid")
    drawn = [run for run in result.runs if _has_signals(result, run)]
    for run in drawn:
        doc.figure(figure_svg(overlay_figure(result, run)), rich(
            f"{run}: the tracking errors ", Math("e_i = xi_i - xi_(d,i)"), " of the three angles in every input (one "
            f"colour and dash each) inside the band of {labs[0]} (grey, drawn about its reference), and the control "
            "norm ",
            Math("norm(u)_2"), " (log scale): look where the curves part."))
    if not drawn:
        doc.paragraph("The inputs' sampled signals were not available, so no signal is drawn.")

    doc.heading("Inputs")
    doc.table(["label", "file", "study title", "run", "engine", "git commit", "study file SHA-256"],
              [[i.label, Path(i.path).name or "—", i.title, "quick" if i.quick else "full", i.engine or "—",
                i.git_commit[:12], i.config_sha256[:16]] for i in result.inputs],
              caption="The compared result files (the first is the reference), each as its study recorded it.",
              align="left")
    prov = result.provenance
    doc.key_values([("project version", prov.project_version), ("git commit", prov.git_commit),
                    ("python", prov.python), ("inputs SHA-256", prov.config_sha256)],
                   caption="Provenance of the comparison (the SHA-256 of the compared files' bytes, in order)")
    return doc.write_pdf(path)


# ---------------------------------------------------------------------------- Jupyter

def _table_html(headers: list[str], rows: list[list[Any]]) -> str:
    def cell(x: Any) -> str:
        if isinstance(x, list):
            x = "".join(str(p) for p in x)
        return _html.escape(fmt(x) if not isinstance(x, str) else x)

    head = "".join(f"<th>{_html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{cell(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def html(result: RunComparison, figures: int = 1) -> str:
    """The comparison as HTML for Jupyter: the bottom line, the verdict table, the changed metrics and the
    overlay figure of the first ``figures`` runs (inline SVG)."""
    labs = list(result.labels)
    line = "".join(str(p) for p in bottom_line(result))
    parts = [f"<h4>Comparison {' vs '.join(_html.escape(x) for x in labs)}</h4>", f"<p>{_html.escape(line)}</p>",
             _table_html(["claim"] + labs + ["", "holds per run"], verdict_rows(result))]
    n = len(labs)
    changed = [m for m in result.metrics if any(m.changed(i) for i in range(1, n))]
    rows = [[m.run, _metric_name(m), _unit_text(m.unit)] + list(m.values)
            + [_pct(m.relative(i)) for i in range(1, n)] for m in changed]
    parts.append(f"<p>{len(changed)} of {len(result.metrics)} metrics change:</p>")
    parts.append(_table_html(["run", "metric", "unit"] + labs + [f"relative, {x}" for x in labs[1:]], rows))
    for run in [r for r in result.runs if _has_signals(result, r)][:figures]:
        parts.append(figure_svg(overlay_figure(result, run)).decode("utf-8"))
    return "\n".join(parts)

