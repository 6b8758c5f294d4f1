"""The report of ``kkv compare``: what changed between saved paper-study runs, drawn from a :class:`RunComparison`.

Page 1: the bottom line (the settings that differ, how many metrics and verdicts moved, the largest change)
and the verdict table (each claim of Sec. 4 of Ning et al. (2023) in every input, changed rows marked). Then
every run's outcome, the settings that differ, the metrics table (every run × axis, each input's value and
its change from the reference), the overlay figures of the attitude against its band and of the control
norm, and where each input was read. The result's ``_repr_html_`` shows the bottom line, the verdicts and the changed metrics in Jupyter.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...report import Document, figure_svg
from ...report.typst_doc import Math, rich
from .result import RunComparison, bottom_line, has_signals, overlay_figure, percent, unit_text, verdict_rows

__all__ = ["bottom_line", "metric_rows", "render"]

#: typst math of the three angles
_TM = {"θ": "theta", "ψ": "psi", "γ": "gamma"}


def metric_rows(result: RunComparison) -> list[list[Any]]:
    """One row per run × metric × axis: each input's value, then each other input's change and relative change."""
    rows = []
    last_run = None
    n = len(result.inputs)
    for m in result.metrics:
        head = m.run if m.run != last_run else ""
        last_run = m.run
        name = rich(m.words, " (", Math(_TM[m.axis]), ")") if m.axis else m.words
        rows.append([head, name, unit_text(m.unit)] + list(m.values)
                    + [x for i in range(1, n) for x in (m.change(i), percent(m.relative(i)))])
    return rows


def render(result: RunComparison, path: str | Path) -> Path:
    """Write the comparison's PDF report to ``path`` (atomically)."""
    # the inputs' labels as column titles may break after "_" and "-" (a zero-width space): a study name has no
    # space to break at and would run into the next column
    labs = tuple(lab.replace("_", "_\u200b").replace("-", "-\u200b") for lab in result.labels)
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
    drawn = [run for run in result.runs if has_signals(result, run)]
    for run in drawn:
        doc.figure(figure_svg(overlay_figure(result, run)), rich(
            f"{run}: the tracking errors ", Math("e_i = xi_i - xi_(d,i)"), " of the three angles in every input (one "
            f"colour and dash each) inside the band of {labs[0]} (grey, drawn about its reference; the axis is zoomed to "
            "the errors, so the band may reach past it), and the control norm ",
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
