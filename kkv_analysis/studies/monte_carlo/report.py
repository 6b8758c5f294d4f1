"""The PDF report of the Monte Carlo study: bottom line and verdicts first, then results, method, configuration.

Every sentence with a number is built from the typed result
(:class:`~.result.MonteCarloResult`); nothing is typed in by hand.
The figures are in :mod:`.figures`; the symbols of the sampled
parameters (the paper's, where it has one) in :data:`PARAMETER_SYMBOLS`.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from ...errors import SimulationTypeError
from ...parameters import describe, from_mapping
from ...report import Document, figure_svg, fmt
from ...report.typst_doc import Math, mnum, rich
from ...scenario import scenario_from_mapping
from . import figures as figs
from ..claims import claim
from ..margins.report import CRITERIA_TEXT
from .config import MARGINS_NOTE, MonteCarloSettings
from .result import (
    TWO_DEGREES,
    MonteCarloResult,
    first_reference_jump_s,
)
from ..common import engine_row, parameter_rows, parameter_words, rich_symbols

__all__ = ["METRIC_TEXT", "PARAMETER_SYMBOLS", "param_symbol", "render"]

_DELTA_H = rich(Math("Delta h = A_h omega + B_h sin xi"), " (8)")

#: Sampled parameters: (symbol of the element as typst math given its indices, unit as typst math, words).
PARAMETER_SYMBOLS: dict[str, tuple[Any, str, str]] = {
    "initial.xi_deg": (lambda i: ("theta", "psi", "gamma")[i[0]] + "(0)", " degree", "initial attitude"),
    "initial.omega": (lambda i: f"omega_{'zyx'[i[0]]} (0)", ' "rad/s"', "initial angular rate"),
    "plant.inertia_scale": (lambda i: f"s_(J {'zyx'[i[0]]})", "", "true inertia / nominal inertia"),
    "plant.delta_G": (lambda i: f"Delta G_({i[0] + 1} {i[1] + 1})", "", "kinematic uncertainty (8)"),
    "plant.delta_h_omega": (lambda i: f"A_(h, {i[0] + 1} {i[1] + 1})", ' "1/s"', _DELTA_H),
    "plant.delta_h_xi": (lambda i: f"B_(h, {i[0] + 1} {i[1] + 1})", ' "rad/s²"', _DELTA_H),
    "plant.disturbance_scale": (lambda i: "s_d", "", "amplitude factor of the disturbance d₀ (Sec. 4)"),
    "plant.disturbance_phase": (lambda i: f"phi_(d {'zyx'[i[0]]})", ' "rad"', "phase of each sine of d₀"),
    "plant.chi_xi_gain": (lambda i: "c_xi", ' "1/s²"', "unmodelled dynamics χ (Sec. 4)"),
    "plant.chi_eta_gain": (lambda i: "c_eta", ' "1/s"', "unmodelled dynamics χ (Sec. 4)"),
    "plant.eta_decay": (lambda i: "a_eta", ' "1/s"', "decay of the unmodelled state η (Sec. 4)"),
}

#: Metrics whose worst case is their least value (the claim they test is about the worst case).
WORST_IS_LEAST = ("band_distance_deg",)

#: Metrics: (symbol as typst math, unit as typst math, header unit, words).
METRIC_TEXT = {
    "max_error_deg": ("max_t |xi - xi_d|", " degree", "[deg]", "largest tracking error, any axis"),
    "max_error_after_transient_deg": ("max_(t > t_s) |xi - xi_d|", " degree", "[deg]",
                                      "largest tracking error after the transient"),
    "iae_deg_s": ("integral |xi - xi_d| dif t", ' "deg s"', "[deg s]", "integral of the absolute error, sum of axes"),
    "band_distance_deg": ("min_t d_\"band\"", " degree", "[deg]", "least distance to the band edge"),
    "u_norm_peak": ("max_t ||u||", ' "rad/s²"', "[rad/s²]", "peak control effort"),
    "u_norm_integral": ("integral ||u|| dif t", ' "rad/s"', "[rad/s]", "integral of the control effort"),
}

_OUTCOME_TEXT = {
    "completed": "completed the horizon",
    "band_left": "left the band (Ξ of (20) undefined)",
    "kinematic_singularity": "kinematic singularity near |θ| = 90°",
    "actuator_not_invertible": "actuator map not invertible",
    "non_finite_state": "non-finite state",
    "integrator_failure": "integrator failure",
    "wall_clock_budget": "wall-time budget exceeded",
    "invalid_scenario": "invalid drawn values (not simulated)",
    "error": "Python error (not simulated)",
}

def _short_outcome(outcome: str) -> str:
    """An outcome in one or two words, for narrow table columns."""
    return {"completed": "completed", "band_left": "left the band", "invalid_scenario": "invalid"}.get(
        outcome, _OUTCOME_TEXT.get(outcome, outcome))


_STATUS_TEXT = {"stable": "stable", "marginal": "marginal (pole on the axis)", "unstable": "unstable",
                "trim_failed": "no trim found", "error": "analysis failed"}

_ELEMENT = re.compile(r"^(?P<path>[^\[]+)(?P<idx>(\[\d+\])*)$")


def _split(name: str) -> tuple[str, tuple[int, ...]]:
    m = _ELEMENT.match(name)
    idx = tuple(int(x) for x in re.findall(r"\[(\d+)\]", m.group("idx"))) if m else ()
    return (m.group("path") if m else name), idx


def param_symbol(name: str) -> Any:
    """A sampled element (``plant.delta_G[1][2]``) as the paper's symbol (``Delta G_(2 3)``), or its name."""
    path, idx = _split(name)
    if path in PARAMETER_SYMBOLS:
        try:
            return Math(PARAMETER_SYMBOLS[path][0](idx or (0,)))
        except IndexError:
            pass
    return name


def _param_header(name: str) -> Any:
    path, _ = _split(name)
    sym = param_symbol(name)
    unit = PARAMETER_SYMBOLS.get(path, (None, "", ""))[1]
    return rich(sym, f" [{_unit_text(unit)}]") if unit else sym


def _unit_text(unit_math: str) -> str:
    return {" degree": "deg", ' "rad/s"': "rad/s", ' "1/s"': "1/s", ' "rad/s²"': "rad/s²", ' "rad"': "rad",
            ' "1/s²"': "1/s²"}.get(unit_math, unit_math.strip().strip('"'))


def _nominal(result: MonteCarloResult, name: str) -> float | None:
    path, idx = _split(name)
    for d in result.distributions:
        if d.path == path:
            flat = 0
            for k, i in enumerate(idx):
                flat = flat * d.shape[k] + i
            return d.nominal[flat] if flat < len(d.nominal) else None
    return None


def _metric(name: str) -> Math:
    return Math(METRIC_TEXT[name][0])


def _metric_header(name: str) -> list[Any]:
    return rich(_metric(name), " " + METRIC_TEXT[name][2])


def _q(name: str, v: Any, digits: int = 3) -> Math:
    sym, unit, _, _ = METRIC_TEXT[name]
    return Math(f"{sym} = {mnum(v, digits)}{unit}")


def _pct(k: int, n: int) -> str:
    return f"{fmt(100 * k / n, 3)} %" if n else "—"


def _ci(ci: Any) -> Any:
    return "—" if ci is None else Math(f"[{mnum(ci[0], 3)}, {mnum(ci[1], 3)}]")


def _margin_sym(key: str) -> Math:
    if key == "uniform_gain_lower":
        return Math("k_\"low\"")
    return Math(CRITERIA_TEXT[key][1])


def _margin_unit(key: str) -> str:
    if key == "uniform_gain_lower":
        return ""
    return {"dB": "dB", "ms": "ms", "degree": "deg", "": ""}[CRITERIA_TEXT[key][2]]


def _margin_header(key: str) -> list[Any]:
    u = _margin_unit(key)
    return rich(_margin_sym(key), f" [{u}]" if u else "")


def _margin_display(key: str, v: float | None) -> float | None:
    if v is None:
        return None
    return 1e3 * v if key.startswith("delay") else v


def _threshold_math(result: MonteCarloResult) -> list[Any]:
    th = result.margins.settings.thresholds if result.margins else {}
    parts: list[Any] = []
    names = {"gain_margin_db": ('"GM"', ' "dB"', 1.0), "phase_margin_deg": ('"PM"', " degree", 1.0),
             "delay_margin_s": ('"DM"', ' "ms"', 1e3), "disk_alpha": ("alpha", "", 1.0)}
    for k, v in sorted(th.items()):
        if k in names:
            sym, unit, scale = names[k]
            parts += [Math(f"{sym} gt.eq {mnum(scale * v, 3)}{unit}"), ", "]
    return parts[:-1]


# --------------------------------------------------------------------------- page 1


def bottom_line(result: MonteCarloResult) -> list[Any]:
    """Two or three sentences: what the samples did, the margins, and (quick) what the horizon cannot decide."""
    st = result.study
    n = st.samples
    sim = result.simulated
    bv = result.band_violation
    out: list[Any] = []
    if not sim:
        out.append(f"Not one of the {len(result.samples)} stored samples was simulated (see the outcomes table). ")
    else:
        late = result.metric_stats("max_error_after_transient_deg")
        err = result.metric_stats("max_error_deg")
        dist = result.metric_stats("band_distance_deg")
        completed = result.counts.get("completed", 0)
        kept = bv.simulated - bv.violations
        runs = (f"all {n} runs completed and kept the output band" if completed == n == kept else
                f"{completed} of {n} runs completed and {kept} of {bv.simulated} simulated runs kept the output band")
        out += rich(f"{n} sampled plants and initial states (our uncertainty set) over ",
                    Math(f"t_f = {mnum(st.t_final, 3)} \"s\""), f": {runs} (least distance to its edge ",
                    Math(f"{mnum(dist.min, 3)} degree"), "); the largest tracking error was ",
                    _q("max_error_deg", err.max))
        if late.n:
            out += rich(", and after the transient ", _q("max_error_after_transient_deg", late.max))
        within = sum(s.max_error_deg <= TWO_DEGREES for s in sim)
        out.append(f", within the paper's {TWO_DEGREES:g}° in {within} of {len(sim)}. ")
    mr = result.margins
    if mr is not None and mr.every_threshold.n:
        disk = mr.stats("disk_alpha_input_output")
        out.append(f"Of the {mr.every_threshold.n} sampled plants analysed at the trim, {mr.count('stable')} have a "
                   f"stable linearised loop and {mr.every_threshold.meeting} meet every margin threshold")
        if disk.n:
            out += rich("; the disk margin for input and output at once spans ",
                        Math(f"alpha_(i o) = {mnum(disk.min, 3)}") if disk.min == disk.max else
                        Math(f"alpha_(i o) in [{mnum(disk.min, 3)}, {mnum(disk.max, 3)}]"),
                        f" against the threshold {fmt(mr.settings.thresholds.get('disk_alpha'), 3)}")
        out.append(". ")
    elif mr is None:
        out.append("Stability margins were not computed in this run. ")
    if not result.horizon_decides:
        out += rich("This horizon ends before the reference's first jump at ",
                    Math(f"{mnum(first_reference_jump_s(result.base_scenario), 3)} \"s\""),
                    ", so it cannot decide the paper's claims about the manoeuvre (they read \"not checkable\" below).")
    if result.missing:
        out.append(f" INCOMPLETE: {len(result.missing)} of {n} samples are missing; the numbers cover the stored ones.")
    return out


def _verdict_table(doc: Document, result: MonteCarloResult) -> None:
    rows = []
    for f in result.findings():
        c = claim(f.claim_id)
        verdict = f.verdict + (f" {f.scope}" if f.scope else "")
        rows.append([f"“{c.words}” ({c.source})", verdict, f.summary])
    doc.table(["the paper's claim", "verdict", "what decides it"], rows,
              caption="The paper's claims this study answers, with the deciding numbers",
              align=["left", "left", "left"])


def _headline_table(doc: Document, result: MonteCarloResult) -> None:
    bv = result.band_violation
    n_st = len(result.samples)
    rows: list[list[Any]] = [["samples stored / planned", f"{n_st} / {result.study.samples}"]]
    for k, v in result.outcome_counts():
        rows.append([f"outcome: {_OUTCOME_TEXT.get(k, k)}", f"{v} ({_pct(v, n_st)})"])
    if bv.simulated:
        rows.append(["left the band (simulated samples)",
                     rich(f"{bv.violations} / {bv.simulated}, exact 95 % interval of the rate ", _ci(bv.ci95))])
    for name in ("max_error_deg", "max_error_after_transient_deg", "band_distance_deg", "u_norm_peak"):
        m = result.metric_stats(name)
        if m.n:
            unit = METRIC_TEXT[name][1]
            # the worst case of a least distance is its smallest value: the low tail, not the high one
            tail = (f"\"5 %\" {mnum(m.p05, 3)}, \"least\" {mnum(m.min, 3)}" if name in WORST_IS_LEAST
                    else f"\"95 %\" {mnum(m.p95, 3)}, \"max\" {mnum(m.max, 3)}")
            rows.append([rich(METRIC_TEXT[name][3] + " ", _metric(name)),
                         Math(f"\"median\" {mnum(m.median, 3)}, {tail}{unit}")])
    doc.table(["quantity", "value"], rows, caption="Headline numbers: the median and the worst tail of each metric "
              "(the high tail of an error, the low tail of the least distance to the band edge)", align=["left", "left"])


# --------------------------------------------------------------------------- results


def _outcomes(doc: Document, result: MonteCarloResult) -> None:
    doc.heading("Outcomes")
    n = len(result.samples)
    fail = {f.outcome: f for f in result.failures}
    rows = []
    for k, v in result.outcome_counts():
        f = fail.get(k)
        stop = ("—" if f is None or f.time_min_s is None else
                Math(f"{mnum(f.time_min_s, 3)} \\/ {mnum(f.time_median_s, 3)}"))
        rows.append([_OUTCOME_TEXT.get(k, k), v, _pct(v, n), ", ".join(map(str, f.indices)) if f else "—", stop])
    doc.table(["outcome", "samples", "share", "first samples", "first / median stop [s]"], rows,
              caption="Samples by outcome (a stopped run ends with a named diagnosis and its time)",
              align=["left", "right", "right", "left", "right"])
    examples = [f for f in result.failures if f.example]
    for f in examples[:4]:
        doc.paragraph(f"Example, {_OUTCOME_TEXT.get(f.outcome, f.outcome)}: {f.example}")
    times = [s.band_exit_time_s for s in result.samples if s.band_exit_time_s is not None]
    if times:
        doc.figure(figure_svg(figs.band_exit_times(times, result.study.t_final)),
                   rich("When the samples that left the band left it, over the horizon ",
                        Math(f"[0, {mnum(result.study.t_final, 3)}] \"s\""),
                        ". Look for clusters: exits that bunch at the reference's jumps point at the manoeuvre, "
                        "exits spread in time at the disturbance."), width="80%")
    else:
        doc.paragraph("No simulated sample left the band, so there are no band exit times to show.")


def _tracking(doc: Document, result: MonteCarloResult) -> None:
    doc.heading("Tracking error, band distance and control effort")
    doc.paragraph(rich(
        "Over the simulated samples (a run stopped by a diagnosis counts up to its stop). The error is ",
        Math("xi - xi_d"), " in degrees, the largest of the three axes; ", Math("d_\"band\""),
        " is the distance from the output to the nearer edge of the band; after the transient means ",
        Math(f"t > t_s = {mnum(result.study.transient_s, 3)} \"s\""), ". The command ", Math("u"),
        " is counted in the unit of the actuator map ", Math("g(u)"), ", which acts at acceleration level (rad/s²; the "
        "torque is ", Math("J g(u)"), "); the paper gives ", Math("u"), " no unit."))
    rows = []
    for m in result.metrics:
        cells = [m.mean, m.std, m.min, m.p05, m.median, m.p95, m.max] if m.n else ["—"] * 7
        rows.append([_metric_header(m.metric), m.n, *cells])
    doc.table(["metric", "n", "mean", "std", "min", "5 %", "median", "95 %", "max"], rows,
              caption="Statistics of the metrics over the simulated samples (n: samples with a value)",
              align=["left"] + ["right"] * 8)
    sim = result.simulated
    if sim:
        doc.figure(figure_svg(figs.metric_ecdfs(sim, TWO_DEGREES)),
                   rich("Empirical distribution of each metric over the simulated samples: the step is the fraction "
                        "of samples at or below a value, each tick under it one sample (red: a run stopped by a "
                        f"diagnosis). Look at the right end of each step: the worst samples. Dashed: the paper's "
                        f"{TWO_DEGREES:g}° bound on the error; the band edge is ", Math("d_\"band\" = 0"), "."))


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)


def _top_parameters(result: MonteCarloResult, correlations, metric: str, k: int) -> list[str]:
    return [c.parameter for c in correlations if c.rho.get(metric) is not None][:k]


def _drawn_values_table(doc: Document, result: MonteCarloResult, indices: list[int], params: list[str],
                        caption: str) -> None:
    """The drawn values of the named parameters for the given samples, with the deviation from nominal."""
    if not params:
        return
    rows: list[list[Any]] = [["nominal", *(_nominal(result, p) for p in params)]]
    for i in indices:
        s = result.sample(i)
        cells = []
        for p in params:
            v, nom = s.params.get(p), _nominal(result, p)
            if v is None:
                cells.append("—")
            elif nom is None:
                cells.append(Math(mnum(v, 3)))
            else:
                d = v - nom
                cells.append(Math(f"{mnum(v, 3)} space ({'+' if d >= 0 else ''}{mnum(d, 2)})"))
        rows.append([i, *cells])
    doc.table(["sample", *(_param_header(p) for p in params)], rows, caption=caption,
              align=["left"] + ["right"] * len(params))


def _worst(doc: Document, result: MonteCarloResult, csv_name: str) -> None:
    doc.heading("Worst samples")
    if not result.worst:
        doc.paragraph("No sample was simulated.")
        return
    metric = result.ranking_metric
    why = (" (the largest error over the whole run is set by the initial attitude error and says little about the "
           "controller)." if metric != "max_error_deg" else
           " (the horizon is shorter than the transient, so there is no error after the transient).")
    doc.paragraph(rich("Ranked by ", _metric(metric), why))
    keys = tuple(k for k in ("max_error_after_transient_deg", "max_error_deg", "band_distance_deg", "u_norm_peak")
                 if any(_finite(result.sample(i).metric(k)) for i in result.worst))  # no empty column
    rows = []
    for i in result.worst:
        s = result.sample(i)
        rows.append([i, _short_outcome(s.outcome), *(s.metric(k) if s.metric(k) is not None else "—"
                                                                    for k in keys),
                     "—" if s.diagnosis_time_s is None else s.diagnosis_time_s])
    doc.table(["sample", "outcome", *(_metric_header(k) for k in keys), "stopped at [s]"], rows,
              caption=rich(f"The {len(result.worst)} samples with the largest ", _metric(metric)),
              align=["right", "left"] + ["right"] * (len(keys) + 1))
    k = int(result.study.settings.get("top_parameters", 4))
    top = _top_parameters(result, result.sensitivity, metric, k)
    _drawn_values_table(doc, result, list(result.worst), top, rich(
        "Drawn values of the worst samples for the ", str(len(top)), " parameters most correlated with ",
        _metric(metric), " (in brackets: the deviation from the nominal value)"))
    doc.paragraph(f"Every drawn value of every sample is in {csv_name}.")


def _correlation_table(doc: Document, rows, metrics: list[str], header, caption: Any, limit: int) -> None:
    def cell(c, m):
        v, p = c.rho.get(m), c.p.get(m)
        if v is None:
            return "—"
        # the usual convention: a p-value below 0.001 is given as a bound (its digits say nothing more)
        return Math(f"{mnum(v, 2)} space ({'< 0.001' if p < 1e-3 else mnum(p, 2)})")

    body = [[param_symbol(c.parameter), *(cell(c, m) for m in metrics)] for c in rows[:limit]]
    doc.table(["parameter", *(header(m) for m in metrics)], body, caption=caption,
              align=["left"] + ["right"] * len(metrics))


def _sensitivity(doc: Document, result: MonteCarloResult) -> None:
    doc.heading("Influence of the sampled parameters")
    sens = result.sensitivity
    if not sens:
        doc.paragraph("No sample was simulated, so no influence can be measured.")
        return
    metric = result.ranking_metric
    n_sim = len(result.simulated)
    metrics = [m for m in ("max_error_after_transient_deg", "max_error_deg", "band_distance_deg", "u_norm_peak",
                           "u_norm_integral") if any(c.rho.get(m) is not None for c in sens)]
    doc.paragraph(rich(
        "Spearman's rank correlation ", Math("rho"), " of each sampled element with each metric over the ", str(n_sim),
        " simulated samples, with its p-value in brackets, ordered by ", Math("|rho|"), " with ", _metric(metric),
        ". " + ("With few samples the correlations are noisy: read the p-values. " if n_sim < 30 else
                "A small p-value says a correlation is not chance, not that it matters: read the size of rho. ")
        + "The symbols are explained in the distributions table of the configuration section."))
    _correlation_table(doc, sens, metrics, _metric_header,
                       rich("Rank correlation ", Math("rho"), " (p-value) of parameter and metric, the ",
                            str(min(10, len(sens))), " strongest"), 10)
    top = _top_parameters(result, sens, metric, int(result.study.settings.get("top_parameters", 4)))
    if top:
        doc.figure(figure_svg(figs.scatter(result.simulated, top, metric, _figure_label)),
                   rich(_metric(metric), " of each simulated sample against the ", str(len(top)), " most influential "
                        "parameters, those most correlated with it (red: a run stopped by a diagnosis). Look for a trend: a monotone cloud is what ",
                        Math("rho"), " measures."))


def _figure_label(name: str) -> str:
    """A sampled element as a matplotlib mathtext axis label with its unit."""
    return figs.mathtext_param(name)


def _margins(doc: Document, result: MonteCarloResult, csv_name: str) -> None:
    doc.heading("Stability margins of the sampled plants")
    mr = result.margins
    if mr is None:
        doc.paragraph(MARGINS_NOTE)
        return
    st = mr.settings
    doc.paragraph(rich(
        f"One sample in {st.every} ({mr.selected} of the {mr.selected_expected} selected samples stored) is trimmed at "
        "the constant attitude ", Math("(theta, psi, gamma) = (" + ", ".join(mnum(x, 3) for x in st.reference_deg)
                                       + ") degree"),
        ", linearised and broken at the plant input and output (method section). Thresholds: ",
        *_threshold_math(result), "; a margin meets its threshold when it is at least the threshold."))
    if mr.without_scenario:
        doc.paragraph(f"{len(mr.without_scenario)} selected samples have no margins because their drawn values make "
                      "an invalid scenario: " + ", ".join(map(str, mr.without_scenario[:12])) + ".")
    if not mr.statuses:
        doc.paragraph("No sample was analysed.")
        return
    doc.table(["status at the trim", "samples", "share", "first samples", "example"],
              [[_STATUS_TEXT.get(r.status, r.status), r.count, f"{fmt(100 * r.fraction, 3)} %",
                ", ".join(map(str, r.indices)), r.example or "—"] for r in mr.statuses],
              caption=f"Margin analyses by status ({mr.analysed} samples analysed)",
              align=["left", "right", "right", "left", "left"])
    rows = []
    for m in mr.statistics:
        label = rich(_margin_header(m.key), " ", CRITERIA_TEXT[m.key][0] if m.key in CRITERIA_TEXT else
                     "least uniform gain on the three plant inputs")
        cells = [_margin_display(m.key, getattr(m, q)) for q in ("min", "p05", "median", "p95", "max")] \
            if m.n else ["—"] * 5
        rows.append([label, m.n, m.n_infinite, *cells])
    doc.table(["reduced margin", "n", "∞", "min", "5 %", "median", "95 %", "max"], rows,
              caption="Reduced margins over the stable samples (∞: no crossover)",
              align=["left"] + ["right"] * 7)
    trows = []
    for t in mr.thresholds:
        label = "every threshold at once" if t.key == "all" else _margin_header(t.key)
        limit = "—" if t.threshold is None else Math(f"gt.eq {mnum(_margin_display(t.key, t.threshold), 3)}")
        trows.append([label, limit, f"{t.meeting} / {t.n}", "—" if t.fraction is None else t.fraction, _ci(t.ci95)])
    doc.table(["reduced margin", "threshold", "meeting", "share", "exact 95 % interval"], trows,
              caption=("Samples meeting each margin threshold, of the analyses that finished (a sample without "
                       "margins meets none)"), align=["left", "right", "right", "right", "left"])
    stable = [s for s in result.samples if s.margins is not None and s.margins.status == "stable"]
    if stable:
        th = st.thresholds
        doc.figure(figure_svg(figs.margin_strips(stable, th)),
                   rich("Empirical CDFs of the balanced disk margins (left) and the loop-at-a-time gain, phase and "
                        "delay margins (right three, least over the channels of each side) of the stable samples. "
                        "Look at where each step lies against the dashed threshold: a step left of it is a sample "
                        "that fails; infinite margins (no crossover) are counted in the legend, not drawn."))
    if mr.worst:
        keys = ("disk_alpha_input_output", "disk_alpha_multi_input", "disk_alpha_multi_output", "gain_margin_db_input",
                "phase_margin_deg_input", "delay_margin_s_input")
        doc.table(["sample", "outcome", *(_margin_header(k) for k in keys)],
                  [[i, _short_outcome(result.sample(i).outcome),
                    *(_margin_display(k, result.sample(i).margins.value(k)) for k in keys)] for i in mr.worst],
                  caption=rich(f"The {len(mr.worst)} stable samples with the least disk margin (input and output), ",
                               Math("alpha_(i o)")),
                  align=["right", "left"] + ["right"] * len(keys))
        top = _top_parameters(result, mr.sensitivity, "disk_alpha_input_output",
                              int(result.study.settings.get("top_parameters", 4)))
        ranked = bool(top)
        if not top:  # too few stable samples to rank: the parameters that enter the linearised loop most directly
            top = [p for p in sorted(result.samples[0].params) if p.startswith(("plant.inertia_scale", "plant.disturbance_scale"))][:4]
        _drawn_values_table(doc, result, list(mr.worst), top, rich(
            "Drawn values of these samples for the parameters ",
            "most correlated with the disk margin" if ranked else "that scale the plant",
            " (in brackets: the deviation from the nominal value)"))
        doc.paragraph(f"Every drawn value and margin of every sample is in {csv_name}.")
    sens = [c for c in mr.sensitivity if any(v is not None for v in c.rho.values())]
    if sens:
        metrics = ["disk_alpha_input_output", "disk_alpha_multi_input", "disk_alpha_multi_output",
                   "gain_margin_db_input", "phase_margin_deg_input"]
        doc.paragraph(rich(
            "Spearman's ", Math("rho"), f" of each sampled element with the margins over the {sens[0].n} stable "
            "samples, ordered by ", Math("|rho|"), " with ", Math("alpha_(i o)"), " (negative: the larger the "
            "parameter, the smaller the margin). The trim freezes the time-varying terms and starts at rest at the "
            "reference, so the initial state, the disturbance phases and ", Math("c_xi"), " do not enter the "
            "linearised loop: their correlations show the noise level of this table."))
        _correlation_table(doc, sens, metrics, _margin_header,
                           rich("Rank correlation ", Math("rho"), " (p-value) of parameter and margin, stable samples"),
                           10)
    else:
        doc.paragraph("No rank correlation of the parameters with the margins: it needs at least 3 stable samples.")


# --------------------------------------------------------------------------- method, configuration, provenance


def _method(doc: Document, result: MonteCarloResult) -> None:
    st = result.study
    doc.heading("Method")
    doc.paragraph(rich(
        f"Each of the {st.samples} samples draws the uncertain quantities of the configuration section, runs the closed "
        "loop of Ning et al. (2023) over ", Math(f"t_f = {mnum(st.t_final, 3)} \"s\""),
        f" with the {st.engine} simulation engine and scores it. Every sample either completes the horizon or stops "
        "with a named diagnosis and its time; a sample whose drawn values make an invalid scenario is recorded with "
        "the reason and not simulated. Each parameter of a sample is drawn by inverse-transform sampling from its own "
        "random generator, seeded by the study seed ", Math(str(st.seed)), ", the sample index and a hash of the "
        "parameter's name, so sample ", Math("i"), " is the same whatever the number of workers, the order of "
        "execution and the other parameters sampled. Samples run in parallel and are stored as they finish, so an "
        "interrupted study resumes where it stopped."))
    doc.paragraph(rich(
        "A run stops at the band edge (", Math("Xi"), " of (20) is undefined beyond it), so the time spent outside the "
        "band cannot be measured: a band violation is counted with the time it happened. The interval of a rate ",
        Math("k slash n"), " is the exact (Clopper–Pearson) binomial 95 % interval. The influence of a parameter is "
        "Spearman's rank correlation: monotone, insensitive to scale and robust to the heavy tails of failing runs; "
        "elements held constant are left out."))
    mr = result.margins
    if mr is not None:
        s = mr.settings
        doc.paragraph(rich(
            "Margins: the sample's own scenario (the drawn values of its simulation) is trimmed at the constant "
            "reference attitude with the time-varying terms frozen (disturbance '", s.disturbance, "'), linearised and "
            "broken at the plant input and output as in the margins study, with the balanced skew ", Math("sigma = 0"),
            " and ", Math(str(s.frequency_points)), " log-spaced frequencies from ",
            Math(f"{mnum(s.frequency_range[0], 2)}"), " to ", Math(f"{mnum(s.frequency_range[1], 2)} \"rad/s\""),
            " (plus ", Math("omega = 0"), " and ", Math("omega = oo"), ", each worst frequency refined). The reduced "
            "margins are the margins study's: the least gain change (dB) and ", Math("|\"PM\"|"),
            " change (deg) of one loop with the others closed, the least delay, the loop-at-a-time and multi-loop "
            "disk margins at each side, and the disk margin for simultaneous input-and-output perturbations. A share "
            "meeting a threshold is taken over the samples whose analysis finished (stable, unstable, no trim); a "
            "sample without margins meets none. Margins describe the linearised loop at this one trim, not the "
            "simulated square-wave manoeuvre: a completed simulation shows the loop coped with its run, the margins how "
            "far the linearised loop is from instability under gain, phase and delay changes the simulation did not "
            "apply."))


def _breakable(key: str, longer_than: int = 22) -> str:
    """A long dotted key with a break opportunity (zero-width space) after each dot, so it wraps in its column."""
    return key.replace(".", ".\u200b") if len(key) > longer_than else key


#: The horizon's meaning in the base-scenario table: the paper's text gives no horizon.
_HORIZON = "horizon of every sample's run (ours: the paper's text gives none)"


def _meaning(text: str) -> str:
    """A parameter's doc for the reader: without the pointer to the project's limits table."""
    from ... import limits

    text = re.sub(r"\s*\(limits\.[A-Z_]+\)", "", text)
    text = re.sub(r"limits\.([A-Z_]+)", lambda m: f"{getattr(limits, m.group(1), m.group(1)):,}", text)
    return text.replace("+-", "±").replace(">=", "≥").replace("<=", "≤")


def _unit(u: str) -> str:
    return (u or "—").replace("^2", "²").replace("^3", "³").replace("^-1", "⁻¹")


def _yes_no(text: str) -> str:
    return {"True": "yes", "False": "no", "None": "—", "nan": "—", "inf": "∞"}.get(text, text)


def _configuration(doc: Document, result: MonteCarloResult) -> None:
    doc.markup("#show figure.where(kind: table): set block(breakable: true)")
    doc.heading("Configuration")
    doc.paragraph("The parameters are those of the study file (its study, base and distributions tables; the command "
                  "kkv describe lists each key); 'nominal' is the base scenario's value, which every sample starts "
                  "from.")
    doc.heading("Sampled parameters", level=2)
    rows = []
    for d in result.distributions:
        sym = PARAMETER_SYMBOLS.get(d.path)
        shape = "×".join(map(str, d.shape)) or "scalar"
        symbol = param_symbol(d.path + "".join("[0]" for _ in d.shape)) if sym else "—"
        rows.append([symbol, sym[2] if sym else rich_symbols(parameter_words(d.path)), _unit(d.unit), shape, d.text])
    doc.table(["symbol", "meaning", "unit", "shape", "distribution"], rows,
              caption="Distributions of the study (symbol: the first element; indices count from 1 in the symbols)",
              align=["left"] * 5)
    doc.page_break()  # the two long tables start on a page of their own, with their captions
    doc.heading("Study settings and base scenario", level=2)
    settings = from_mapping(MonteCarloSettings, result.study.settings, source=result.study.source, prefix="study")
    doc.table(["setting", "value", "unit"], [[w, _yes_no(v), u] for w, v, u in parameter_rows(settings)],
              caption="Study settings (the study file's study table; each key is listed by the command kkv describe)",
              align=["left"] * 3, widths=["1fr", "auto", "auto"])
    base = scenario_from_mapping(result.base_scenario, source="result")
    doc.table(["parameter", "value", "unit"],
              [[_HORIZON if k == "t_final" else w, _yes_no(v), u]
               for (k, *_), (w, v, u) in zip(describe(base), parameter_rows(base))],
              caption="Base scenario (the nominal values of every sample)", align=["left"] * 3,
              widths=["1fr", "auto", "auto"])


def _deviations(doc: Document, result: MonteCarloResult) -> None:
    base = result.base_scenario
    act = base.get("actuator", {})
    ref = base.get("reference", {})
    doc.heading("Reconstructions and deviations from the paper")
    items: list[Any] = [
        ("Table 1 of the paper, which held its uncertainty values, is lost: the ranges of the distributions are ours, "
         "spanning and exceeding our working conditions C2 and C3 of the paper-reproduction study."),
        ("The disturbance observer (46) is lost; it is reconstructed as a super-twisting observer (the observer entry "
         "of the base scenario)."),
    ]
    if act.get("kind") == "linear_plus_tanh":
        items.append(rich("The actuator map is ", Math(f"g(u) = u + {mnum(act.get('a', 0.5), 3)} tanh(u)"),
                          " (ours; the paper prints ", Math("g(u) = u tanh(u)"), ", whose slope vanishes at ",
                          Math("u = 0"), ")."))
    if ref.get("prefilter", "none") != "none":
        items.append(rich("The square-wave references pass through a ", ref.get("prefilter", "").replace("_", "-"),
                          " prefilter (ours; the paper applies the square waves raw), and the band of ",
                          Math(f"plus.minus {mnum(max(ref.get('band_deg', [2.0])), 3)} degree"), " moves with it."))
    items.append(rich("Horizon ", Math(f"t_f = {mnum(result.study.t_final, 3)} \"s\""),
                      " (ours: the paper's text gives none); the metrics after the transient start at ",
                      Math(f"t_s = {mnum(result.study.transient_s, 3)} \"s\""), "."))
    items.append(rich("The estimates start at ", Math("hat(omega)(0) = omega(0)"), ", ", Math("p_2(0) = 0"), ", ",
                      Math("Delta hat(G)(0) = 0"), " and ", Math("hat(Theta)(0) = 0"), " (the paper gives none)"
                      + ("; the actuator starts consistent with the law, " if base.get("initial", {}).get("u_mode")
                         == "consistent" else "."),
                      *((Math("u(0) = g^(-1)(beta_2 (0))"), " so that ", Math("e_3 (0) = 0"), " (ours).")
                        if base.get("initial", {}).get("u_mode") == "consistent" else ())))
    if result.margins is not None:
        items.append("The margins are those of the loop linearised at one constant attitude with the reference and "
                     "the disturbance frozen: the paper states no margin.")
    doc.bullets(items)


def _provenance(doc: Document, result: MonteCarloResult) -> None:
    st, prov = result.study, result.provenance
    doc.heading("Provenance")
    sha = prov.config_sha256
    pairs: list[tuple[Any, Any]] = [
        ("project version", prov.project_version), ("git commit", prov.git_commit), ("python", prov.python),
        ("study file", st.source), ("study file sha256 (config sha256)", f"{sha[:32]}\n{sha[32:]}"),
        ("sample store", st.store), ("study fingerprint", f"{st.fingerprint[:32]}\n{st.fingerprint[32:]}"),
        engine_row(prov)]
    pairs += [(k, v) for k, v in sorted(prov.packages.items())]
    pairs.append(("right-hand-side evaluations / steps, all samples",
                  f"{sum(s.n_rhs or 0 for s in result.samples)} / {sum(s.n_steps or 0 for s in result.samples)}"))
    doc.key_values(pairs, caption="Provenance")


# --------------------------------------------------------------------------- render


def render(result: MonteCarloResult, path: str | Path) -> Path:
    """Write the Monte Carlo report (PDF) to ``path``.

    Raises
    ------
    SimulationTypeError
        ``result`` is not a :class:`~.result.MonteCarloResult`.
    """
    if not isinstance(result, MonteCarloResult):
        raise SimulationTypeError(f"monte_carlo.render: result must be a MonteCarloResult (from run or load_result); "
                                  f"got {type(result).__name__}")
    st = result.study
    # the CLI's name for the table beside the report (whatever the PDF is called on a re-render)
    csv_name = f"{Path(st.source).stem}{'-quick' if st.quick else ''}-samples.csv"
    doc = Document(st.title, subtitle="kkv-analysis Monte Carlo robustness study"
                   + (" (quick smoke run)" if st.quick else ""))
    # a results table is kept whole with its caption (none is longer than a page); the configuration's may break
    doc.markup("#show figure.where(kind: table): set block(breakable: false)")
    doc.callout(bottom_line(result))
    _verdict_table(doc, result)
    _headline_table(doc, result)
    doc.page_break()
    doc.markup("#context if counter(page).final().first() > 10 { outline(title: [Contents], depth: 1); pagebreak() }")
    _outcomes(doc, result)
    _tracking(doc, result)
    _worst(doc, result, csv_name)
    _sensitivity(doc, result)
    _margins(doc, result, csv_name)
    _method(doc, result)
    _configuration(doc, result)
    _deviations(doc, result)
    _provenance(doc, result)
    return doc.write_pdf(path)
