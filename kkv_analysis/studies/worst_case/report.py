"""The worst-case study's PDF report: the bottom line and the search-against-sampling table on page 1, then
each objective's worst case, its convergence, the scale search, the method, the configuration and the provenance.

Reads only the typed :class:`~.result.WorstCaseResult` (never its JSON by string keys), so
``kkv render worst_case.json`` writes the same PDF again.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ...errors import SimulationTypeError
from ...report import Document, figure_svg, fmt
from ...report.typst_doc import Math, mnum, rich
from .result import ObjectiveResult, WorstCaseResult
from ..common import engine_row

__all__ = ["bottom_line", "convergence_figure", "render", "scale_figure"]

#: Each objective's symbol (typst math) and axis label (mathtext).
_SYMBOL = {
    "band_distance": ("min_t d_\"band\"", r"$\min_t\,d_{\mathrm{band}}$ [deg]"),
    "tracking_error": ("max_(t > t_s) |xi - xi_d|", r"$\max_{t>t_s}|\xi-\xi_d|$ [deg]"),
    "disk_margin": ("alpha_(i o)", r"$\alpha_{io}$"),
}
_UNIT_MATH = {"deg": " degree", "": ""}


def _q(o: ObjectiveResult, value: float | None, digits: int = 4) -> Any:
    """A value of objective ``o`` as math with its unit."""
    if value is None:
        return "none"
    return Math(f"{mnum(value, digits)}{_UNIT_MATH.get(o.unit, ' ' + o.unit)}")


def _sym(o: ObjectiveResult) -> Math:
    return Math(_SYMBOL.get(o.name, (o.name,))[0])


def bottom_line(result: WorstCaseResult) -> list[Any]:
    """What the searches found against sampling, and the scale at which the box fails."""
    st = result.study
    out: list[Any] = rich(f"Searching our uncertainty set (the Monte Carlo study's {len(result.box)}-coordinate box) "
                          "by differential evolution over ", Math(f"t_f = {mnum(st.t_final, 3)} \"s\""), ": ")
    parts = []
    for o in result.objectives:
        what = {"min": "least", "max": "largest"}[o.sense]
        piece = rich(f"the {what} ", _sym(o), " found is ", _q(o, o.worst_value, 3), f" ({o.evaluations} evaluations)")
        if o.monte_carlo_worst_value is not None and o.worse_by is not None:
            verdict = "worse than" if o.worse_by > 0 else ("as bad as" if o.worse_by == 0 else "less bad than")
            piece += rich(f", {verdict} the worst of {o.monte_carlo_samples} Monte Carlo samples (",
                          _q(o, o.monte_carlo_worst_value, 3), ") by ", _q(o, abs(o.worse_by), 3))
        parts.append(piece)
    for k, p in enumerate(parts):
        out += p + [("; " if k < len(parts) - 1 else ". ")]
    for o in result.objectives:
        if o.worst_value is None or o.value_with_nominal_initial is None:
            continue
        if o.name == "disk_margin" and "unstable" in o.worst_outcome:
            out.append(f"The disk-margin search found a member whose linearised loop at the trim is not stable "
                       f"(α = 0 by convention): {o.worst_message}. ")
        elif o.name != "disk_margin":
            from_start = (o.monte_carlo_worst_value is not None
                          and _worse(o, o.monte_carlo_worst_value, o.value_with_nominal_initial))
            out += rich("Started from the nominal initial state, the plant of that worst case gives ", _sym(o),
                        " = ", _q(o, o.value_with_nominal_initial, 3),
                        (": this worst case is set by where the run starts (the initial-state box), not by the "
                         "plant. " if from_start else ". "))
    sc = result.scale
    if sc is not None:
        if sc.smallest_failing_scale is None:
            out.append(f"No member that leaves the band or is stopped was found in the box scaled up to "
                       f"{fmt(sc.max_scale, 3)} times about the nominal ({sc.evaluations} evaluations): the band holds "
                       "with that much room, as far as the search can tell (a search is evidence, not proof). ")
        else:
            lower = (f" (none found at {fmt(sc.largest_passing_scale, 4)})" if sc.largest_passing_scale is not None
                     else "")
            out.append(f"Scaled about the nominal, the box first holds a member that leaves the band or is stopped "
                       f"at scale {fmt(sc.smallest_failing_scale, 4)}{lower}. ")
    bad = [o.name for o in result.objectives if o.at_least_as_bad is False]
    if bad:
        out.append(f"On {', '.join(bad)} the search did not reach the worst sample: its budget was too small. ")
    if st.quick:
        out.append("This is a --quick smoke run: short horizon and small budgets; its numbers do not answer the "
                   "question. ")
    return out


def _worse(o: ObjectiveResult, a: float, b: float) -> bool:
    """Whether value ``a`` of objective ``o`` is worse than ``b``."""
    return a < b if o.sense == "min" else a > b


def _verdict_table(doc: Document, result: WorstCaseResult) -> None:
    rows = []
    for o in result.objectives:
        verdict = ("not compared" if o.at_least_as_bad is None else
                   "search at least as bad" if o.at_least_as_bad else "sampling worse")
        rows.append([rich(o.label + " ", _sym(o)), _q(o, o.worst_value), _q(o, o.monte_carlo_worst_value),
                     _q(o, o.worse_by) if o.worse_by is not None else "none", verdict, str(o.evaluations)])
    doc.table(["objective", "worst found by the search", "worst Monte Carlo sample", "search worse by", "verdict",
               "evaluations"], rows,
              caption="Search against sampling: each objective's worst case found by the search (re-simulated from "
                      "its parameters) and the worst of the comparison samples. Look at the verdict column: the "
                      "search must be at least as bad as sampling.", keep_together=False)


def convergence_figure(result: WorstCaseResult) -> Figure:
    """The worst value found against the number of evaluations, one panel per objective (the Monte Carlo
    worst as a dashed line)."""
    n = len(result.objectives)
    fig = Figure(figsize=(6.6, 2.2 * n))
    for k, o in enumerate(result.objectives):
        ax = fig.add_subplot(n, 1, k + 1)
        y = np.asarray(o.convergence, dtype=float)
        ax.step(np.arange(1, len(y) + 1), y, where="post", color="C0", label="search: worst so far")
        if o.monte_carlo_worst_value is not None:
            ax.axhline(o.monte_carlo_worst_value, color="C3", ls="--",
                       label=f"worst of {o.monte_carlo_samples} Monte Carlo samples")
        ax.set_ylabel(_SYMBOL.get(o.name, ("", o.name))[1], fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        if k == n - 1:
            ax.set_xlabel("evaluations", fontsize=9)
    fig.tight_layout()
    return fig


def scale_figure(result: WorstCaseResult) -> Figure:
    """The least band distance each scale's search found against the scale (failing scales marked)."""
    sc = result.scale
    fig = Figure(figsize=(6.0, 2.6))
    ax = fig.add_subplot(1, 1, 1)
    steps = sorted(sc.steps, key=lambda s: s.scale)
    xs = [s.scale for s in steps]
    ys = [s.least_band_distance_deg if s.least_band_distance_deg is not None else math.nan for s in steps]
    ax.plot(xs, ys, color="C0", marker="o", ms=3, lw=1)
    fail = [(s.scale, y) for s, y in zip(steps, ys) if s.failed]
    if fail:
        ax.plot(*zip(*fail), ls="none", marker="x", color="C3", ms=7, label="a failing member found")
        ax.legend(fontsize=7)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("scale of the box about the nominal", fontsize=9)
    ax.set_ylabel(r"$\min_t\,d_{\mathrm{band}}$ [deg]", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def _worst_cases(doc: Document, result: WorstCaseResult) -> None:
    doc.heading("The worst cases")
    doc.paragraph("Each worst case was re-simulated (and, for the disk margin, trimmed, linearised and analysed "
                  "again) from its parameters; the value reported is the re-simulation's. Its agreement with the "
                  "search's own evaluation checks that the stored evaluation belongs to these parameters.")
    for o in result.objectives:
        doc.heading(o.label, level=2)
        pairs: list[tuple[Any, Any]] = [
            ("worst value (re-simulated)", _q(o, o.worst_value)),
            ("value in the search", _q(o, o.searched_value)),
            ("re-simulation agrees (to 1e-9)", "yes" if o.resimulation_agrees else "NO"),
            ("the same plant from the nominal initial state", _q(o, o.value_with_nominal_initial)),
            ("outcome", o.worst_outcome), ("worst Monte Carlo sample",
                                           rich(_q(o, o.monte_carlo_worst_value),
                                                f" (sample {o.monte_carlo_worst_index} of {o.monte_carlo_samples})")),
            ("evaluations (of which not members of the set)", f"{o.evaluations} ({o.not_members})")]
        if o.worst_message:
            pairs.append(("message", o.worst_message))
        doc.key_values(pairs, caption=f"Worst case of the {o.label}")
        rows = _parameter_rows(result, o)
        doc.table(["parameter", "value", "draw", "draw lower bound", "draw upper bound", "at a bound"], rows,
                  caption=f"Parameters of the worst {o.label} (the value of each uncertain element; its box bounds "
                          "are on the draw, value = nominal + draw for the additive entries). Look at which "
                          "parameters sit at a bound: they drive the worst case.")


def _parameter_rows(result: WorstCaseResult, o: ObjectiveResult) -> list[list[Any]]:
    coords = {c.name: c for c in result.box}
    rows = []
    for name, value in o.parameters.items():
        c = coords.get(name) or next((b for b in result.box if b.elements > 1 and name.startswith(b.path + "[")), None)
        if c is None:
            continue  # an element held fixed (lo = hi)
        draw = o.draws.get(name, math.nan)
        width = c.hi - c.lo
        at = ("lower" if abs(draw - c.lo) <= 0.01 * width else "upper" if abs(draw - c.hi) <= 0.01 * width else "")
        rows.append([name + (f" [{c.unit}]" if c.unit else ""), fmt(value, 4), fmt(draw, 4), fmt(c.lo, 4),
                     fmt(c.hi, 4), at])
    return rows


def _convergence(doc: Document, result: WorstCaseResult) -> None:
    doc.heading("Convergence")
    doc.figure(figure_svg(convergence_figure(result)),
               caption="Worst value found against the number of evaluations, per objective; the dashed line is the "
                       "worst Monte Carlo sample. Look at where the search crosses the dashed line, and whether it is "
                       "still improving at the end (a larger budget would then find worse).")


def _scale(doc: Document, result: WorstCaseResult) -> None:
    sc = result.scale
    doc.heading("Scale of the box at which the band fails")
    if sc is None:
        doc.paragraph("The scale search was not run ([study.scale].enabled = false).")
        return
    doc.paragraph(rich("The box is scaled about the nominal draw ", Math("x_0"), ": ",
                       Math("[x_0 + s (l - x_0), x_0 + s (h - x_0)]"), " for each coordinate with bounds ",
                       Math("[l, h]"), "; scale ", Math("s = 1"), " is the box, ", Math("s = 0"),
                       " the nominal plant. "
                       + ("Only the plant's entries are scaled; the initial state keeps its box (its attitude box "
                          "reaches the band edge by construction at a small scale). " if sc.entries == "plant" else
                          "Every entry is scaled, the initial state's too. ")
                       + "A scaled bound beyond a parameter's domain is clipped to it (a positive parameter to 1 % "
                       "of its nominal value). At each scale a band-distance search, started from the worst "
                       "members of the scales before that lie in its box, runs until it meets a member that "
                       "leaves the band or is stopped by a diagnosis; the scale is bracketed (1, 2, 4, ... up to the "
                       "maximum) and then bisected."))
    rows = [[fmt(st.scale, 4), "yes" if st.failed else "no", str(st.evaluations),
             Math(f"{mnum(st.least_band_distance_deg, 3)} degree") if st.least_band_distance_deg is not None
             else "none",
             st.outcome] for st in sc.steps]
    doc.table(["scale s", "failing member found", "evaluations", "least band distance", "outcome"], rows,
              caption="Scale search, in the order run. Look at the first 'yes': the smallest failing scale; the "
                      "largest 'no' below it is the largest scale at which the search found none.")
    if len(sc.steps) > 1:
        doc.figure(figure_svg(scale_figure(result)),
                   caption="Least distance to the band edge found at each scale (crosses: a failing member found). "
                           "Look at where the curve reaches zero.")


def _method(doc: Document, result: WorstCaseResult) -> None:
    st = result.study
    doc.heading("Method")
    doc.bullets([
        rich("The box: each element of an entry of the Monte Carlo study's [distributions] is a coordinate; a "
             "uniform entry spans its ", Math("[l, h]"), "; a normal entry spans its truncation bounds where "
             "given, else ", Math(f"mu plus.minus {mnum(st.normal_k, 3)} sigma"), ", their intersection where both "
             "(the initial attitude: truncated at ", Math("plus.minus 0.8 degree"), ")."),
        "Objectives: (a) the least distance of the output to the band edge over the run (a run stopped early by a "
        "diagnosis at t_stop scores its least distance minus (1 - t_stop/t_f) deg, so an earlier stop ranks worse); "
        "(b) the largest tracking error after the transient; (c) the input-output disk margin at the trim of the "
        "Monte Carlo study (balanced skew; an unstable loop scores 0). A member whose scenario is invalid scores as "
        "'not a member'.",
        rich("Optimiser: scipy's differential evolution, seeded (seed ", str(st.seed), "), starting from a Latin "
             "hypercube of the population size, no polishing; each generation's members are evaluated as a batch on "
             "dask and stored, keyed by their parameters, so a rerun reuses them. "
             + ("The worst comparison sample on each objective is a member of that search's initial population: the "
                "search starts where sampling ended, and 'worse by' is what the search adds to sampling."
                if st.start_from_comparison else
                "The initial population does not contain the comparison samples: search and sampling are "
                "independent.")),
        f"Comparison: {st.comparison_samples} samples drawn as the Monte Carlo study draws them (seed "
        f"{st.monte_carlo_seed}, the same distributions, horizon and engine as the search), one in "
        f"{st.comparison_margin_every} with margins; its worst sample on each objective is compared with the "
        "search's worst case.",
    ])


def _configuration(doc: Document, result: WorstCaseResult) -> None:
    st = result.study
    doc.heading("Configuration")
    doc.key_values([("study file", st.source), ("Monte Carlo study file", st.monte_carlo_source),
                    ("horizon", Math(f"{mnum(st.t_final, 3)} \"s\"")),
                    ("transient", Math(f"{mnum(st.transient_s, 3)} \"s\"")),
                    ("trim attitude [pitch, yaw, roll]", f"{[float(x) for x in st.reference_deg]} deg"),
                    ("disturbance at trim", st.disturbance), ("frequency grid", f"{st.frequency_points} points, "
                                                              "1e-3 to 1e3 rad/s"),
                    ("engine", st.engine), ("normal entries span", f"mean -/+ {fmt(st.normal_k, 3)} std"),
                    ("quick run", "yes" if st.quick else "no")],
                   caption="Configuration")
    rows = [[c.name + (f" [{c.unit}]" if c.unit else ""), fmt(c.lo, 4), fmt(c.hi, 4), fmt(c.nominal, 4)]
            for c in result.box]
    doc.table(["coordinate (draw)", "lower", "upper", "nominal draw"], rows,
              caption="The box: bounds of each coordinate's draw (value = draw, nominal + draw or nominal x draw, "
                      "as the entry's mode says)")


def _deviations(doc: Document, result: WorstCaseResult) -> None:
    doc.heading("Reconstructions and deviations")
    doc.bullets([
        "The uncertainty set is ours (Table 1 of the paper is lost), as in the Monte Carlo study.",
        "A search that finds no worse member than sampling is evidence about its budget, not about the set: the "
        "worst cases are lower bounds on how bad the set is.",
    ])


def _provenance(doc: Document, result: WorstCaseResult) -> None:
    st, prov = result.study, result.provenance
    doc.heading("Provenance")
    sha = prov.config_sha256
    pairs: list[tuple[Any, Any]] = [("project version", prov.project_version), ("git commit", prov.git_commit),
                                    ("python", prov.python), ("study file", st.source),
                                    ("study file sha256", f"{sha[:32]}\n{sha[32:]}"),
                                    ("evaluation store", st.store), ("comparison store", st.comparison_store),
                                    engine_row(prov)]
    pairs += [(k, v) for k, v in sorted(prov.packages.items())]
    doc.key_values(pairs, caption="Provenance")


def render(result: WorstCaseResult, path: str | Path) -> Path:
    """Write the worst-case report (PDF) to ``path``.

    Raises
    ------
    SimulationTypeError
        ``result`` is not a :class:`~.result.WorstCaseResult`.
    """
    if not isinstance(result, WorstCaseResult):
        raise SimulationTypeError(f"worst_case.render: result must be a WorstCaseResult (from run or load_result); "
                                  f"got {type(result).__name__}")
    st = result.study
    doc = Document(st.title, subtitle="kkv-analysis worst-case study" + (" (quick smoke run)" if st.quick else ""))
    doc.markup("#show figure.where(kind: table): set block(breakable: false)")
    doc.callout(bottom_line(result))
    _verdict_table(doc, result)
    doc.page_break()
    _worst_cases(doc, result)
    _convergence(doc, result)
    _scale(doc, result)
    _method(doc, result)
    _configuration(doc, result)
    _deviations(doc, result)
    _provenance(doc, result)
    return doc.write_pdf(path)
