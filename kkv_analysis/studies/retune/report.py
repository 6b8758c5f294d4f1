"""The retune study's PDF report: the bottom line, the verdict table and the paper-against-retuned table on page 1,
then the Pareto front, which criteria bind, the best compromise at each operating point, the front's designs, the
other studies re-run with the retuned gains, the method, the configuration and the provenance.

Reads only the typed :class:`~.result.RetuneResult` (never its JSON by string keys), so
``kkv render retune.json`` writes the same PDF again.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from ...errors import SimulationTypeError
from ...report import Document, figure_svg, fmt
from ...report.typst_doc import Math, mnum, rich
from .result import Design, RerunRow, RetuneResult
from ..common import engine_row

__all__ = ["bottom_line", "pareto_figure", "render"]

#: Typst symbol and unit (math) of each gain parameter and reduced margin.
_GAIN_SYMBOL = {
    "observer.k_d": ("k_d", "\"1/s\""), "observer.k_p1": ("k_(p 1)", ""), "observer.k_p2": ("k_(p 2)", "\"rad/s³\""),
    "observer.sign_smoothing": ("epsilon_s", "\"rad/s\""), "controller.k_xi": ("k_xi", ""),
    "controller.k_xi0": ("k_(xi 0)", ""), "controller.k_omega": ("k_omega", ""), "controller.k_3": ("k_3", ""),
    "controller.gamma_0": ("gamma_0", "\"1/s\""), "controller.eta_G": ("eta_G", ""),
    "controller.eta_Theta": ("eta_Theta", ""),
}
_MARGIN_LABEL = {
    "gain_margin_db_input": "gain margin, input", "gain_margin_db_output": "gain margin, output",
    "phase_margin_deg_input": "phase margin, input", "phase_margin_deg_output": "phase margin, output",
    "delay_margin_s_input": "delay margin, input", "delay_margin_s_output": "delay margin, output",
    "disk_alpha_lat_input": "disk margin loop-at-a-time, input",
    "disk_alpha_lat_output": "disk margin loop-at-a-time, output",
    "disk_alpha_multi_input": "disk margin multi-loop, input",
    "disk_alpha_multi_output": "disk margin multi-loop, output",
    "disk_alpha_input_output": "disk margin input and output at once",
}
_UNIT_MATH = {"dB": " \"dB\"", "deg": " degree", "s": " \"s\"", "": "", "1/s": " \"1/s\""}


def _gsym(parameter: str) -> Math:
    return Math(_GAIN_SYMBOL.get(parameter, (parameter.split(".")[-1].replace("_", "\\_"), ""))[0])


def _gheader(parameter: str) -> Any:
    """A gain's symbol with its unit in brackets (a table header)."""
    unit = _GAIN_SYMBOL.get(parameter, ("", ""))[1]
    return rich(_gsym(parameter), " [", Math(unit), "]") if unit else _gsym(parameter)


def _gval(parameter: str, value: float | None, digits: int = 4) -> Any:
    if value is None:
        return "—"
    unit = _GAIN_SYMBOL.get(parameter, ("", ""))[1]
    return Math(f"{mnum(value, digits)}" + (f" {unit}" if unit else ""))


def _q(value: float | None, unit: str, digits: int = 3) -> Any:
    """A number with its unit as math (— when there is none)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if unit == "s" and value is not None and math.isfinite(value) and abs(value) < 1.0:
        return Math(f"{mnum(1000.0 * value, digits)} \"ms\"")
    if unit == "" and value is not None:
        return Math(mnum(value, digits))
    return Math(f"{mnum(value, digits)}{_UNIT_MATH.get(unit, ' ' + unit)}")


def _deg(value: float | None, digits: int = 3) -> Any:
    return _q(value, "deg", digits)


def _alpha(value: float | None, digits: int = 3) -> Any:
    return "—" if value is None else Math(f"alpha = {mnum(value, digits)}")


def _constraints(d: Design) -> str:
    return (f"margins {'met' if d.margins_met else 'not met'}, band {'kept' if d.band_kept else 'LEFT'}, "
            f"tracking {'within' if d.tracking_ok else 'beyond'} the limit")


def bottom_line(result: RetuneResult) -> list[Any]:
    """Whether any design meets every threshold, the best compromise against the paper's gains, what binds."""
    st = result.study
    p = result.design(result.paper)
    n = len(result.designs)
    n_points = len(st.envelope_deg) + 1
    out: list[Any] = rich(f"Searching {len(result.gains)} observer and controller gains by NSGA-II ({n} designs "
                          f"scored, each at the nominal attitude and {n_points - 1} envelope points and on the "
                          f"{len(p.conditions)} working conditions): ")
    if result.all_met:
        k = sum(d.feasible for d in result.designs)
        out.append(f"{k} design{'s' if k != 1 else ''} meet every margin threshold at every point while keeping the "
                   "band and the tracking limit. ")
    else:
        out.append("no design meets every margin threshold at every point while keeping the band and the tracking "
                   "limit. ")
    out += rich("The paper's gains meet ", f"{p.criteria_met} of {p.criteria_total}", " criteria, with a worst-case ",
                Math(f"alpha_(i o) = {mnum(p.disk_alpha_io_worst, 3)}"), " and a largest post-transient error of ",
                _deg(p.max_error_after_transient_deg), ". ")
    if result.best is not None:
        b = result.design(result.best)
        word = "The best design" if b.feasible else "The best compromise"
        out += rich(f"{word} (design {b.index}) meets {b.criteria_met} of {b.criteria_total}, with ",
                    Math(f"alpha_(i o) = {mnum(b.disk_alpha_io_worst, 3)}"), " and an error of ",
                    _deg(b.max_error_after_transient_deg), f" ({_constraints(b)}). ")
    binding = [c for c in result.binding if c.designs_meeting == 0]
    if binding and not result.all_met:
        names = ", ".join(_MARGIN_LABEL[c.key] for c in binding)
        out.append(f"Binding (no design meets it at every point): {names}. ")
    if st.quick:
        out.append("This is a --quick smoke run (short horizon, a few designs, the envelope's corners only): its "
                   "numbers do not answer the question. ")
    return out


def _verdict_table(doc: Document, result: RetuneResult) -> None:
    p = result.design(result.paper)
    b = result.design(result.best) if result.best is not None else None
    rows = []
    items = [("every margin threshold at the nominal point and the envelope",
              lambda d: f"{'met' if d.margins_met else 'not met'} ({d.criteria_met} of {d.criteria_total} criteria)"),
             ("the band kept on every condition", lambda d: "kept" if d.band_kept else "left"),
             (rich("post-transient error at most ", Math(f"{mnum(result.study.tracking_factor, 3)} times"),
                   " the paper gains' on each condition"), lambda d: "within" if d.tracking_ok else "beyond")]
    for what, fn in items:
        rows.append([what, fn(p), fn(b) if b is not None else "—"])
    doc.table(["constraint", "paper's gains", f"best compromise (design {result.best})"], rows,
              caption="Constraints of the search, for the paper's gains and the best compromise. Look at the "
                      "first row: it says whether the margins can be met at all within the searched bounds.",
              keep_together=False)


def _side_by_side(doc: Document, result: RetuneResult) -> None:
    p = result.design(result.paper)
    b = result.design(result.best) if result.best is not None else None
    rows: list[list[Any]] = []
    for g in result.gains:
        rows.append([rich(_gsym(g.parameter), f" ({g.parameter})"), _gval(g.parameter, p.gains[g.parameter]),
                     _gval(g.parameter, b.gains[g.parameter]) if b else "—"])
    rows.append(["criteria met (nominal and envelope)", f"{p.criteria_met} of {p.criteria_total}",
                 f"{b.criteria_met} of {b.criteria_total}" if b else "—"])
    rows.append([rich(Math("alpha_(i o)"), " at the nominal point"), _alpha(p.disk_alpha_io_nominal),
                 _alpha(b.disk_alpha_io_nominal) if b else "—"])
    rows.append([rich(Math("alpha_(i o)"), ", least over the points"), _alpha(p.disk_alpha_io_worst),
                 _alpha(b.disk_alpha_io_worst) if b else "—"])
    for key in ("gain_margin_db_input", "phase_margin_deg_input", "delay_margin_s_input", "disk_alpha_multi_input"):
        c = next((x for x in result.binding if x.key == key), None)
        unit = c.unit if c is not None else ""
        rows.append([f"{_MARGIN_LABEL[key]}, least over the points", _q(p.reduced_margins.get(key), unit),
                     _q(b.reduced_margins.get(key), unit) if b else "—"])
    for cp, cb in zip(p.conditions, b.conditions if b else p.conditions):
        rows.append([f"{cp.name}: largest error after the transient", _deg(cp.max_error_after_transient_deg),
                     _deg(cb.max_error_after_transient_deg) if b else "—"])
    for cp, cb in zip(p.conditions, b.conditions if b else p.conditions):
        rows.append([f"{cp.name}: least distance to the band edge", _deg(cp.band_distance_deg),
                     _deg(cb.band_distance_deg) if b else "—"])
    doc.table(["", "paper's gains (Sec. 4)", f"retuned (design {result.best})"], rows,
              caption="The paper's gains and the retuned gains side by side: the gains, then the margins over the "
                      "nominal point and the envelope and the tracking on each working condition. Look at the "
                      "criteria count and the least disk margin, and at whether the errors stayed small.",
              keep_together=False)


def pareto_figure(result: RetuneResult) -> Figure:
    """Every design's least input-output disk margin against its largest post-transient error, the Pareto front
    joined, the paper's gains and the best compromise marked, the threshold alpha = 0.5 dashed."""
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    ok = [d for d in result.designs if d.band_kept and d.tracking_ok and d.max_error_after_transient_deg is not None]
    bad = [d for d in result.designs if d not in ok and d.max_error_after_transient_deg is not None]
    if bad:
        ax.scatter([d.max_error_after_transient_deg for d in bad], [d.disk_alpha_io_worst for d in bad], s=12,
                   marker="x", color="0.6", label="band or tracking constraint not met")
    if ok:
        ax.scatter([d.max_error_after_transient_deg for d in ok], [d.disk_alpha_io_worst for d in ok], s=14,
                   color="C0", alpha=0.6, label="band and tracking constraints met")
    front = sorted((result.design(i) for i in result.front), key=lambda d: d.max_error_after_transient_deg)
    if front:
        ax.plot([d.max_error_after_transient_deg for d in front], [d.disk_alpha_io_worst for d in front], "-o",
                color="C1", ms=5, lw=1.2, label="Pareto front")
    p = result.design(result.paper)
    if p.max_error_after_transient_deg is not None:
        ax.plot([p.max_error_after_transient_deg], [p.disk_alpha_io_worst], "s", color="C3", ms=8, mfc="none",
                mew=1.5, label="paper's gains")
    if result.best is not None:
        b = result.design(result.best)
        if b.max_error_after_transient_deg is not None:
            ax.plot([b.max_error_after_transient_deg], [b.disk_alpha_io_worst], "*", color="C2", ms=12,
                    label="best compromise")
    th = result.study.thresholds.get("disk_alpha")
    if th is not None:
        ax.axhline(th, color="k", ls="--", lw=0.8, label=rf"threshold $\alpha = {th:g}$")
    ax.set_xscale("log")
    ax.set_xlabel(r"largest error after the transient over C1–C3, $\max_{c,\,t>t_s}|\xi-\xi_d|$ [deg]", fontsize=9)
    ax.set_ylabel(r"least $\alpha_{io}$ over the points", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def _front(doc: Document, result: RetuneResult) -> None:
    doc.heading("The Pareto front")
    doc.figure(figure_svg(pareto_figure(result)),
               caption="Least simultaneous input-output disk margin over the nominal point and the envelope against "
                       "the largest post-transient error over the working conditions, for every design scored. Look "
                       "at how far the front stays below the dashed threshold, and at the price in tracking error "
                       "of each step up in margin.")
    rows = []
    for i in result.front:
        d = result.design(i)
        rows.append([str(d.index), str(d.generation), _alpha(d.disk_alpha_io_worst),
                     _deg(d.max_error_after_transient_deg), f"{d.criteria_met} of {d.criteria_total}",
                     *[fmt(d.gains[g.parameter], 3) for g in result.gains]])
    doc.table(["design", "gen.", Math("alpha_(i o)"), "error", "criteria",
               *[_gheader(g.parameter) for g in result.gains]], rows,
              caption="The designs of the front (those that keep the band and the tracking constraint and that no "
                      "other such design beats on both objectives), by increasing disk margin. Look at which gains "
                      "move along the front.", keep_together=False)


def _binding(doc: Document, result: RetuneResult) -> None:
    doc.heading("Which criteria bind")
    doc.paragraph("For each margin criterion: its threshold, its least value over the operating points for the "
                  "paper's gains and for the best compromise, the best least value any design reached, and how many "
                  "designs meet it at every point. A criterion no design meets binds the search: no design within "
                  "the searched bounds met it at every point. The best compromise is chosen by the criteria it "
                  "meets (then the least violation), so it need not lie on the front of the figure above.")
    rows = []
    for c in sorted(result.binding, key=lambda c: (c.designs_meeting > 0, c.key)):
        rows.append([_MARGIN_LABEL[c.key], _q(c.threshold, c.unit), _q(c.paper_value, c.unit),
                     _q(c.compromise_value, c.unit), _q(c.best_value, c.unit),
                     f"{c.designs_meeting} of {len(result.designs)}", str(c.compromise_failing_points)])
    doc.table(["criterion", "threshold", "paper", "best compromise", "best of any design", "designs meeting it",
               "points where the compromise fails it"], rows,
              caption="Criteria across the search, those no design meets first. Look at the gap between the best of "
                      "any design and the threshold: it measures how far the bounds are from meeting it.",
              keep_together=False, widths=["2.4fr", "1fr", "1fr", "1.3fr", "1.3fr", "1.2fr", "1.2fr"])


def _points(doc: Document, result: RetuneResult) -> None:
    if not result.best_points:
        return
    doc.heading("The best compromise at each operating point")
    paper = {p.label: p for p in result.paper_points}
    rows = []
    for p in result.best_points:
        q = paper.get(p.label)
        rows.append([p.label, p.status, f"{p.criteria_met} of {p.criteria_total}",
                     _alpha(p.worst.get("disk_alpha_input_output")),
                     _q(p.worst.get("phase_margin_deg_input"), "deg"), _q(p.worst.get("delay_margin_s_input"), "s"),
                     f"{q.criteria_met} of {q.criteria_total}" if q else "—",
                     _alpha(q.worst.get("disk_alpha_input_output")) if q else "—"])
    doc.table(["trim [pitch, yaw, roll]", "status", "criteria", Math("alpha_(i o)"), "PM input", "DM input",
               "paper: criteria", rich("paper: ", Math("alpha_(i o)"))], rows,
              caption="The best compromise at the nominal attitude (first row) and at each envelope point, beside "
                      "the paper's gains. Look at where the criteria are lost: the corners of the envelope, or "
                      "everywhere.", keep_together=False)


def _rerun(doc: Document, result: RetuneResult) -> None:
    doc.heading("The other studies with the retuned gains")
    if not result.rerun:
        doc.paragraph("The other studies were not re-run ([study.rerun].enabled = false, or no design kept the band "
                      "and the tracking constraint).")
        return
    doc.paragraph(rich("Each study was run twice from its own file: as it is (the paper's gains) and with the "
                       "retuned gains merged into its [base] (the Monte Carlo study's for the worst-case study). ",
                       _rerun_lengths(result),
                       ". In the comparison the DOBC baseline's gains follow the proposed law's (the matched gain "
                       "rule of that study), so its row moves with the retuning too."))
    studies = list(dict.fromkeys(r.study for r in result.rerun))
    for k, study in enumerate(studies):
        rows = [[r.quantity, _q(r.paper, r.unit, 4), _q(r.retuned, r.unit, 4), _better(r), r.note]
                for r in result.rerun if r.study == study]
        caption = f"{study[0].upper() + study[1:]}: the paper's gains and the retuned gains."
        if k == 0:
            caption += (" Look at the 'better' column: where the retuning pays (margins, the certificate's rate) and "
                        "where it costs.")
        doc.table(["quantity", "paper's gains", "retuned gains", "better", "note"], rows, caption=caption,
                  widths=["3fr", "1fr", "1fr", "auto", "1.4fr"])


def _rerun_lengths(result: RetuneResult) -> str:
    """Which versions the re-runs were: the paper study and the comparison run in full unless this study ran
    --quick; the Monte Carlo and worst-case studies follow [study.rerun].quick (``retune_rerun.rerun_studies``)."""
    if result.study.quick:
        return "These re-runs used the --quick versions of the studies (this is a --quick run)"
    if result.study.settings.get("rerun", {}).get("quick", True):
        return ("The paper study and the comparison were re-run in full (30 s runs); the Monte Carlo and worst-case "
                "studies in their --quick versions ([study.rerun].quick = true), so their rows compare small samples "
                "and budgets")
    return "These re-runs used the full studies"


def _better(r: RerunRow) -> str:
    if r.paper is None or r.retuned is None or not (math.isfinite(r.paper) and math.isfinite(r.retuned)):
        return "—"
    if r.paper == r.retuned:
        return "same"
    up = r.retuned > r.paper
    return "retuned" if (up == (r.better == "higher")) else "paper"


def _method(doc: Document, result: RetuneResult) -> None:
    st = result.study
    doc.heading("Method")
    doc.bullets([
        rich("Decision variables: the gains of the table in the configuration, each searched between its bounds ",
             Math("[l, h]"), ", uniformly in ", Math("log x"), " (log scale) or in ", Math("x"), "."),
        rich("Objective 1, maximised: ", Math("alpha_(i o)^min = min_(p in cal(P)) alpha_(i o)(p)"),
             ", the balanced simultaneous input-output disk margin ", Math("(sigma = 0)"), " at every point ",
             Math("p"), " of ", Math("cal(P)"), f", the nominal attitude and the {len(st.envelope_deg)} points of "
             f"the margins study's map '{st.envelope_map}' ({st.frequency_points} frequencies from ",
             Math("10^(-3)"), " to ", Math("10^3 \"rad/s\""), "); a point that does not trim or is not stable "
             "counts ", Math("alpha = 0"), "."),
        rich("Objective 2, minimised: ", Math("e^max = max_c max_(t > t_s) |xi - xi_d|"), " over the working "
             "conditions ", Math("c"), " of the paper study (", Math(f"t_s = {mnum(st.transient_s, 3)} \"s\""),
             ", horizon ", Math(f"{mnum(st.t_final, 3)} \"s\""), ")."),
        rich("Constraints ", Math("g <= 0"), ", kept apart from the objectives: margins ",
             Math("g_1 = sum_(p, k) max(0, 1 - m_k (p) slash m_k^*) <= 0"), " over the points ", Math("p"),
             " and the criteria ", Math("k"), " with threshold ", Math("m_k^*"), " (", Math("1"), " per criterion "
             "at a point that is not stable): every criterion met everywhere; band ", Math("g_2 <= 0"), ": every "
             "condition completes inside the band; tracking ",
             Math(f"g_3 = max_c e_c slash ({mnum(st.tracking_factor, 3)} e_c^\"paper\") - 1 <= 0"), "."),
        (f"Optimiser: NSGA-II (pymoo), seed {st.seed}, population {st.population}, {st.generations} "
             "generations after the initial one; the initial population is a Latin hypercube with the paper's "
             "gains as its first member. A feasible design ranks above any infeasible one, infeasible ones by "
             "their total violation. Each generation's units (one simulation per condition, one margin analysis "
             "per point) run as one batch on dask and are stored keyed by the design's gains."),
        "The Pareto front is taken over the designs that keep the band and the tracking constraint (whether or not "
        "they meet the margins), so that it exists even when no design meets every threshold. The best compromise: "
        "the feasible design with the largest disk margin if there is one; else, of the designs keeping the band "
        "and the tracking constraint, the one meeting the most criteria, then the one with the least margin "
        "violation.",
    ])


def _configuration(doc: Document, result: RetuneResult) -> None:
    st = result.study
    doc.heading("Configuration")
    rows = [[rich(_gsym(g.parameter), f" ({g.parameter})"), _gval(g.parameter, g.lo), _gval(g.parameter, g.hi),
             g.scale, _gval(g.parameter, g.paper)] for g in result.gains]
    doc.table(["gain", "lower bound", "upper bound", "scale", "paper's value"], rows,
              caption="The decision variables: their bounds and the paper's values (Sec. 4).")
    th = st.thresholds
    doc.key_values([("study file", st.source), ("margins study file (thresholds, trim, envelope)", st.margins_source),
                    ("paper study file (conditions, paper's gains)", st.paper_source),
                    ("thresholds", rich(Math(f"\"GM\" >= {mnum(th.get('gain_margin_db'), 3)} \"dB\""), ", ",
                                        Math(f"\"PM\" >= {mnum(th.get('phase_margin_deg'), 3)} degree"), ", ",
                                        Math(f"alpha >= {mnum(th.get('disk_alpha'), 3)}"),
                                        *([", ", Math(f"\"DM\" >= {mnum(1000 * th['delay_margin_s'], 3)} \"ms\"")]
                                          if th.get("delay_margin_s") is not None else []))),
                    ("nominal trim [pitch, yaw, roll]", f"{[float(x) for x in st.nominal_deg]} deg"),
                    ("envelope points", f"{len(st.envelope_deg)} ({st.envelope_map})"),
                    ("horizon of the conditions", Math(f"{mnum(st.t_final, 3)} \"s\"")),
                    ("tracking factor", Math(mnum(st.tracking_factor, 3))),
                    ("engine", st.engine), ("quick run", "yes" if st.quick else "no")],
                   caption="Configuration")


def _deviations(doc: Document, result: RetuneResult) -> None:
    doc.heading("Reconstructions and deviations")
    doc.bullets([
        "The observer (46) is our reconstruction (a super-twisting observer); its gains, searched here, are "
        "those of the reconstruction. The working conditions are ours (Table 1 of the paper is lost).",
        "The margins are those of the linearisation at each trim (the margins study's analysis at the balanced "
        "skew); a design that meets them is robust to small perturbations about the trims, not a proof for the "
        "nonlinear loop.",
        "A search that finds no design meeting every threshold is evidence about these bounds and this budget, not "
        "a proof that none exists.",
    ])


def _provenance(doc: Document, result: RetuneResult) -> None:
    st, prov = result.study, result.provenance
    doc.heading("Provenance")
    sha = prov.config_sha256
    pairs: list[tuple[Any, Any]] = [("project version", prov.project_version), ("git commit", prov.git_commit),
                                    ("python", prov.python), ("study file", st.source),
                                    ("study file sha256", f"{sha[:32]}\n{sha[32:]}"), ("evaluation store", st.store),
                                    engine_row(prov)]
    pairs += [(k, v) for k, v in sorted(prov.packages.items())]
    doc.key_values(pairs, caption="Provenance")


def render(result: RetuneResult, path: str | Path) -> Path:
    """Write the retune report (PDF) to ``path``.

    Raises
    ------
    SimulationTypeError
        ``result`` is not a :class:`~.result.RetuneResult`.
    """
    if not isinstance(result, RetuneResult):
        raise SimulationTypeError(f"retune.render: result must be a RetuneResult (from run or load_result); got "
                                  f"{type(result).__name__}")
    st = result.study
    doc = Document(st.title, subtitle="kkv-analysis retune study" + (" (quick smoke run)" if st.quick else ""))
    doc.markup("#show figure.where(kind: table): set block(breakable: false)")
    doc.callout(bottom_line(result))
    _verdict_table(doc, result)
    _side_by_side(doc, result)
    doc.page_break()
    _front(doc, result)
    _binding(doc, result)
    _points(doc, result)
    _rerun(doc, result)
    _method(doc, result)
    _configuration(doc, result)
    _deviations(doc, result)
    _provenance(doc, result)
    return doc.write_pdf(path)
