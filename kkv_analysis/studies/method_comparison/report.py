"""The method-comparison report (PDF), rendered from a :class:`~.result.ComparisonResult`.

Page 1: the bottom line, the verdict on each claim and the verdict matrix
(ratio comparator / proposed per scenario, comparator and axis). Then the
results (what the numbers say, the band with its two measures, the
disturbance check, each scenario's figures and tables), the method (the
baselines, their gains, the metrics), the configuration, the reconstructions
and deviations, and the provenance. Every number in the prose is computed
from the result.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ...report import Document, figure_svg, fmt
from ...methods import METHODS
from ...report.typst_doc import Math, mnum, rich
from ...scenario import scenario_from_mapping
from ..claims import claim
from ..common import engine_row, flatten, overrides_text, parameter_rows, symbols
from .figures import (
    attitude_figure,
    error_figure,
    variants_of_proposed,
)
from .result import (
    AxisRatio,
    ClaimVerdict,
    ComparisonResult,
    ComparisonRun,
    PairJudgement,
    comparator_range_text,
    stop_words,
)

__all__ = ["bottom_line", "comparator_sentences", "gain_rule_text", "metric_definitions", "render", "short_names"]

#: typst math of the three angles (pitch, yaw, roll).
ANGLE_MATH = ("theta", "psi", "gamma")

def text(parts: Any) -> Any:
    """A cell or paragraph: rich text as it is, a list of plain strings joined (a list without math is not rich)."""
    if isinstance(parts, list) and not any(isinstance(p, (Math, list, tuple)) for p in parts):
        return "".join(str(p) for p in parts)
    return parts


def _g(x: float, digits: int = 3) -> str:
    return fmt(x, digits)


def short_names(result: ComparisonResult) -> dict[str, str]:
    """Scenario name -> its short label (the first word, "C1", when that is unique; else the full name)."""
    names = [s.name for s in result.study.scenarios]
    firsts = [n.split()[0] for n in names]
    return {n: (f if firsts.count(f) == 1 else n) for n, f in zip(names, firsts)}


def _join(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _comparable(p: PairJudgement) -> bool:
    return bool(p.late) and all(a.outcome != "not comparable" for a in p.late)


def _cells_math(cells: list[AxisRatio]) -> list[Any]:
    """``"pitch (0.943) and yaw (0.839)"``: the axes with their ratios."""
    return [_join([f"{a.axis} ({_g(a.ratio)})" for a in cells])]


def comparator_sentences(result: ComparisonResult) -> list[list[Any]]:
    """What the verdict matrix says about each comparator, in words (rich text), every number computed.

    A comparator within the margin on every comparable axis is "within X %" (X the largest ``|ratio - 1|``);
    otherwise the scenarios where the proposed law is better on every axis give a ratio range, and each
    scenario where the comparator is better on some axis is named with those axes and their ratios.
    """
    prec = result.verdict("precision")
    short = short_names(result)
    ts = _g(result.study.transient_s)
    m = result.study.precision_margin
    out = []
    for c in result.study.comparators:
        pairs = [p for p in prec.pairs if p.comparator == c and _comparable(p)]
        if not pairs:
            continue
        cells = [a for p in pairs for a in p.late]
        scen = _join([short[p.scenario_name] for p in pairs])
        if all(a.outcome == "equal" for a in cells):
            dev = max(abs(a.ratio - 1.0) for a in cells)
            iae = [a for p in pairs for a in p.iae if math.isfinite(a.ratio)]
            s = rich(f"The law '{c}' is within {_g(100 * dev, 2)} % of the proposed law after the transient on every "
                     f"axis of {scen} (ratio of the max |e| after {ts} s from ", Math(mnum(min(a.ratio for a in cells), 4)),
                     " to ", Math(mnum(max(a.ratio for a in cells), 4)), ")")
            if iae:
                s += rich(f", and within {_g(100 * max(abs(a.ratio - 1.0) for a in iae), 2)} % in IAE")
            s += [(f": the difference is below the {_g(100 * m)} % margin, so the claimed advantage over it is not "
                   "measurable in these runs.")]
            out.append(s)
            continue
        wins = [p for p in pairs if all(a.outcome == "proposed better" for a in p.late)]
        s: list[Any] = []
        if wins:
            w = [a.ratio for p in wins for a in p.late]
            s += rich(f"The {run_name(c)} run's max |e| after {ts} s is ", Math(mnum(min(w), 3)), " to ",
                      Math(mnum(max(w), 3)),
                      f" times the proposed law's in {_join([short[p.scenario_name] for p in wins])}")
        for p in pairs:
            if p in wins:
                continue
            better = [a for a in p.late if a.outcome == "comparator better"]
            ours = [a for a in p.late if a.outcome == "proposed better"]
            equal = [a for a in p.late if a.outcome == "equal"]
            part = rich(("; but " if s else "") + f"in {short[p.scenario_name]} ")
            if better:
                part += rich(f"the {run_name(c)} run is better on ", *_cells_math(better))
                part += rich(", and the proposed law only on ", *_cells_math(ours)) if ours else [""]
                part += rich(", equal on ", *_cells_math(equal)) if equal else [""]
                part += [" — a mixed result, not a win"]
            else:
                part += rich("the two are equal within the margin on ", *_cells_math(equal))
                part += rich(" and the proposed law is better on ", *_cells_math(ours)) if ours else [""]
            s += part
        out.append(s + ["."])
    return out


def run_name(name: str) -> str:
    """A method's name in prose: quoted when it is more than one word ("the 'without adaptive laws' run")."""
    return f"'{name}'" if " " in name.strip() else name


def iae_sentences(result: ComparisonResult) -> list[str]:
    """The IAE (whole run, transients included) per comparator: its range over the comparable pairs, and where
    the comparator is better on some axis."""
    prec = result.verdict("precision")
    short = short_names(result)
    out = []
    for c in result.study.comparators:
        pairs = [p for p in prec.pairs if p.comparator == c and _comparable(p)]
        vals = [a.ratio for p in pairs for a in p.iae if math.isfinite(a.ratio)]
        if not vals or all(a.outcome == "equal" for p in pairs for a in p.late):
            continue  # a comparator within the margin after the transient is described with its IAE already
        better = [f"{short[p.scenario_name]} ({', '.join(a.axis for a in p.iae if a.outcome == 'comparator better')})"
                  for p in pairs if any(a.outcome == "comparator better" for a in p.iae)]
        text_ = (f"Over the whole run (IAE, transients included) the {run_name(c)} run's error is {_g(min(vals))} to "
                 f"{_g(max(vals))} times the proposed law's in {_join([short[p.scenario_name] for p in pairs])}")
        text_ += (f"; it is better in {_join(better)}." if better else
                  ("; the proposed law is better in IAE on every axis of these scenarios."
                   if all(a.outcome == "proposed better" for p in pairs for a in p.iae) else "."))
        out.append(text_)
    return out


def band_detail_sentences(result: ComparisonResult) -> list[str]:
    """Per scenario where a run left the band: how far and how long (sampled), or where it stopped (continuous)."""
    short = short_names(result)
    ours = result.study.reference_method
    out = []
    for s in result.study.scenarios:
        runs = [r for r in result.runs if r.scenario_name == s.name and r.metrics.left_band]
        stops: dict[str, list[str]] = {}
        for r in runs:
            m = r.metrics
            if m.sampled_excursions:
                out.append(f"In {short[s.name]} the {run_name(r.method_name)} run is outside the band "
                           f"{m.sampled_excursions} times, {_g(sum(m.band_violation_time_s))} s in all, at worst "
                           f"{_g(max(m.band_violation_worst_deg))}° beyond the edge (its law does not use the band).")
            if m.stopped_at_band_edge:
                stops.setdefault(stop_words(r), []).append(
                    "the proposed law" if r.method_name == ours else f"the {run_name(r.method_name)} run")
        for how, who in stops.items():
            out.append(f"In {short[s.name]} {_join(who)} {how}: the continuous check stops {'it' if len(who) == 1 else 'them'} "
                       "there, where the output mapping is undefined, so no sample lies outside the band "
                       "(0 sampled excursions) although the band was left.")
    return out


def _band_sentence(result: ComparisonResult) -> list[Any]:
    """Where every method kept the band, and, per other scenario, who stopped at the edge and who left it."""
    short = short_names(result)
    ours = result.study.reference_method
    kept = [s.name for s in result.study.scenarios
            if all(r.success and not r.metrics.left_band for r in result.runs if r.scenario_name == s.name)]
    out: list[Any] = []
    if kept:
        out.append(f"In {_join([short[n] for n in kept])} every method completes inside the band. ")
    for s in result.study.scenarios:
        if s.name in kept:
            continue
        runs = [r for r in result.runs if r.scenario_name == s.name]
        stops: dict[str, list[str]] = {}
        for r in runs:
            if not r.success:
                stops.setdefault(stop_words(r), []).append("the proposed law" if r.method_name == ours
                                                           else f"the {run_name(r.method_name)} run")
        words = [f"{_join(who)} {how}" for how, who in stops.items()]
        for r in runs:
            if r.success and r.metrics.sampled_excursions:
                words.append(f"the {run_name(r.method_name)} run leaves it {r.metrics.sampled_excursions} times "
                             f"({_g(sum(r.metrics.band_violation_time_s))} s outside)")
            elif r.success and r.method_name == ours:
                words.append("the proposed law keeps it")
        out.append(f"In {short[s.name]} {'; '.join(words)}. ")
    return out


def bottom_line(result: ComparisonResult) -> list[Any]:
    """The bottom line (rich text): the band, then what the matrix says per comparator; a quick run says its horizon."""
    out: list[Any] = []
    if result.study.quick:
        horizon = max(r.t_final for r in result.runs)
        steps = [t for r in result.runs for axis in r.metrics.step_times_s for t in axis if t > 0]
        out.append(f"Quick smoke run: every run is cut to {_g(horizon)} s"
                   + ("" if steps else ", before the first step of the square-wave references")
                   + f", so the post-transient window is only {_g(max(horizon - result.study.transient_s, 0.0))} s "
                   "and these verdicts speak for that horizon only. ")
    out += _band_sentence(result)
    for s in comparator_sentences(result):
        out += s + [" "]
    return out


# ---------------------------------------------------------------------------
# page 1 tables


def _scope_text(result: ComparisonResult, v: ClaimVerdict) -> str:
    short = short_names(result)
    return "; ".join(f"{short[p.scenario_name]} vs {p.comparator}" for p in v.pairs if p.holds)


def _verdict_cell(verdict: str, scope: str) -> str:
    return f"{verdict}: {scope}" if verdict == "supported only in" else verdict


def _ratio_ranges(result: ComparisonResult, v: ClaimVerdict) -> list[Any]:
    return ["; ".join(comparator_range_text(v.pairs, c) for c in result.study.comparators)]


def _verdict_rows(result: ComparisonResult) -> list[list[Any]]:
    rows = []
    for v in result.verdicts:
        c = claim(v.claim_id)
        n, k = len(v.pairs), sum(p.holds for p in v.pairs)
        if v.id == "constraint_only_proposed":
            left = sum(result.run_of(p.scenario_name, p.comparator).metrics.left_band for p in v.pairs)
            numbers: list[Any] = [f"{k} of {n} pairs hold; a comparator left the band in {left} of {n}"]
        else:
            numbers = rich(f"{k} of {n} pairs hold; max |e| after {_g(result.study.transient_s)} s: ",
                           *_ratio_ranges(result, v))
        rows.append([f"“{c.words}” ({c.source})", _verdict_cell(v.verdict, _scope_text(result, v)), text(numbers)])
    d = result.disturbance
    c = claim("sim.disturbance")
    short = short_names(result)
    done = [ch for ch in d.checks if not ch.note]
    worst = max((max(ch.late_deg) for ch in done), default=math.nan)
    rows.append([f"“{c.words}” ({c.source})",
                 _verdict_cell(d.verdict, ", ".join(short[n] for n in d.scope.split(", ")) if d.scope else ""),
                 rich(f"proposed law's largest max |e| after {_g(result.study.transient_s)} s: ",
                      Math(f"{mnum(worst, 3)} degree"), " (tolerance ",
                      Math(f"{mnum(result.study.settling_tolerance_deg, 3)} degree"), f") in {len(done)} completed "
                      "scenarios")])
    return rows


def _ratio_cell(a: AxisRatio) -> Any:
    if a.outcome == "not comparable":
        return "—"
    if a.outcome == "comparator better":
        return Math(f"bold({mnum(a.ratio, 3)})")
    return Math(mnum(a.ratio, 3))


def _reading(p: PairJudgement) -> str:
    if not _comparable(p):
        return f"not comparable: {p.note.split(':')[0]}" if p.note else "not comparable"
    groups = {o: [a.axis for a in p.late if a.outcome == o] for o in ("proposed better", "comparator better", "equal")}
    if len(groups["proposed better"]) == 3:
        return "proposed better, all axes"
    if len(groups["equal"]) == 3:
        return "equal within the margin"
    if len(groups["comparator better"]) == 3:
        return f"{p.comparator} better, all axes"
    parts = []
    if groups["comparator better"]:
        parts.append(f"{p.comparator} better on {', '.join(groups['comparator better'])}")
    if groups["proposed better"]:
        parts.append(f"proposed better on {', '.join(groups['proposed better'])}")
    if groups["equal"]:
        parts.append(f"equal on {', '.join(groups['equal'])}")
    return "; ".join(parts)


def _matrix_rows(result: ComparisonResult) -> list[list[Any]]:
    short = short_names(result)
    rows = []
    for p in result.verdict("precision").pairs:
        if not _comparable(p):
            continue  # named in the caption (a run that stopped: no ratio is comparable)
        rows.append([short[p.scenario_name], p.comparator, *[_ratio_cell(a) for a in p.late],
                     *[_ratio_cell(a) for a in p.iae], _reading(p)])
    return rows


def _incomparable_note(result: ComparisonResult) -> str:
    """``"; no row for S0 vs DOBC: the proposed run stopped at t = 5 s"`` for the pairs left out of the matrix."""
    short = short_names(result)
    left = {}
    for p in result.verdict("precision").pairs:
        if not _comparable(p):
            left.setdefault(p.note.split(":")[0] or "no sample after the transient", []).append(
                f"{short[p.scenario_name]} vs {p.comparator}")
    return "".join(f"; no row for {_join(pairs)}: {why}" for why, pairs in left.items())


def _matrix_headers() -> list[Any]:
    return (["scenario", "comparator"] + [Math(f"|e_{a}|_max") for a in ANGLE_MATH]
            + [Math(f"\"IAE\"_{a}") for a in ANGLE_MATH] + ["reading"])


# ---------------------------------------------------------------------------
# results


def _band_rows(result: ComparisonResult) -> list[list[Any]]:
    short = short_names(result)
    rows = []
    for r in result.runs:
        m = r.metrics
        edge = (f"edge reached at t = {_g(r.diagnosis.time, 4)} s" if m.stopped_at_band_edge else "not reached")
        outcome = stop_words(r).split(":")[0] if m.stopped_at_band_edge else stop_words(r)
        rows.append([short[r.scenario_name], r.method_name, outcome, m.sampled_excursions,
                     _g(sum(m.band_violation_time_s), 3), _g(max(m.band_violation_worst_deg), 3), edge])
    return rows


def _disturbance_rows(result: ComparisonResult) -> list[list[Any]]:
    short = short_names(result)
    return [[short[c.scenario_name], *[Math(mnum(x, 3)) for x in c.late_deg],
             Math(mnum(c.tolerance_deg, 3)), c.status + (f" ({c.note})" if c.note else "")]
            for c in result.disturbance.checks]


def _metrics_rows(runs: list[ComparisonRun]) -> list[list[Any]]:
    rows = []
    for r in runs:
        m = r.metrics
        for a in range(3):
            settle = ", ".join("—" if v is None else fmt(v, 3) for v in m.settling_s[a])
            rows.append([r.method_name if a == 0 else "", Math(ANGLE_MATH[a]), Math(mnum(m.max_error_deg[a], 3)),
                         Math(mnum(m.max_error_after_transient_deg[a], 3)), Math(mnum(m.iae_deg_s[a], 3)),
                         Math(mnum(m.ise_deg2_s[a], 3)), settle])
    return rows


def _effort_rows(runs: list[ComparisonRun]) -> list[list[Any]]:
    return [[r.method_name, Math(mnum(r.metrics.u_norm_peak, 4)), Math(mnum(r.metrics.u_norm_integral, 4)),
             rich(*[x for a in range(3) for x in ((", " if a else ""), Math(mnum(r.metrics.v_peak[a], 3)))]),
             stop_words(r).split(":")[0]] for r in runs]


def _stop_note(result: ComparisonResult, stopped: list[ComparisonRun]) -> str:
    """`` The proposed run and the 'without adaptive laws' run stopped at t = 5 s: ... (crosses mark ...).``"""
    groups: dict[str, list[str]] = {}
    for r in stopped:
        groups.setdefault(stop_words(r), []).append(f"the {run_name(r.method_name)} run")
    parts = []
    for how, who in groups.items():
        mark = "the cross marks its last sample" if len(who) == 1 else "the crosses mark their last samples"
        sentence = f"{_join(who)} {how} ({mark})."
        parts.append(sentence[0].upper() + sentence[1:])
    return "".join(" " + p for p in parts)


def _scenario_figures(doc: Document, result: ComparisonResult, sname: str, desc: str) -> None:
    runs = [r for r in result.runs if r.scenario_name == sname]
    short = short_names(result)[sname]
    doc.heading(sname, level=2)
    if desc:
        doc.paragraph(desc)
    band = [float(b) for b in runs[0].scenario["reference"]["band_deg"]]
    stopped = [r for r in runs if r.diagnosis is not None]
    stop_note = _stop_note(result, stopped)
    variants = variants_of_proposed(result, runs)
    var_note = ("" if not variants else
                f" The proposed law is the thin blue line drawn over the wide pale one of "
                f"{_join([repr(v.method_name) for v in variants])}: where only the pale band shows, the two coincide.")
    doc.figure(figure_svg(attitude_figure(result, runs)), width="94%", caption=
               rich(f"{short}: ", Math("theta, psi, gamma"), " of each method against the reference (dotted) and the "
                    f"band (grey, ± {_g(band[0]) if len(set(band)) == 1 else '/'.join(_g(b) for b in band)}°) over "
                    f"{_g(max(r.metrics.t_end for r in runs), 4)} s, "
                    "as in Figs 8–10. Look for lines leaving the grey band." + var_note + stop_note))
    doc.figure(figure_svg(error_figure(result, runs, band)), width="94%", caption=
               rich(f"{short}: tracking errors ", Math("|theta - theta_d|, |psi - psi_d|, |gamma - gamma_d|"),
                    " on log axes scaled to them, against the band half-width (dotted) and the settling tolerance "
                    f"{_g(result.study.settling_tolerance_deg)}° (dash-dot); grey: the transient, before "
                    f"t = {_g(result.study.transient_s)} s. Look at the levels after the transient: they decide the "
                    "precision verdicts."
                    + (" The bottom panel is the difference of the errors of "
                       + _join([repr(v.method_name) for v in variants]) + " from the proposed law's, in millidegrees, "
                       "on an axis scaled to its values after the transient."
                       if variants else "") + stop_note))


def _scenario_tables(doc: Document, result: ComparisonResult, sname: str) -> None:
    runs = [r for r in result.runs if r.scenario_name == sname]
    short = short_names(result)[sname]
    _short_table(doc, ["method", "axis", Math("max |e|"), rich(Math("max |e|"), f" after {_g(result.study.transient_s)} s"),
               "IAE", "ISE", "settling after each step [s]"],
              _metrics_rows(runs),
              caption=rich(f"{short}: tracking metrics per method and axis; errors in degrees, IAE in ",
                           Math("degree dot s"), ", ISE in ", Math("degree^2 dot s"), "; settling to within ",
                           Math(f"{mnum(result.study.settling_tolerance_deg, 3)} degree"),
                           " of the reference ", Math("xi_d"), " the loop follows, — = never settled in its window"),
              align=["left", "center", "right", "right", "right", "right", "left"])


def _effort_table(doc: Document, result: ComparisonResult) -> None:
    short = short_names(result)
    rows = [[short[r.scenario_name], *row] for r, row in zip(result.runs, _effort_rows(list(result.runs)))]
    _short_table(doc, ["scenario", "method", rich("peak ", Math("||u||"), " [rad/s²]"),
                       rich(Math("integral ||u|| dif t"), " [rad/s]"), rich("peak ", Math("|v|"), " per axis [rad/s³]"),
                       "outcome"], rows,
                 caption=rich("Control effort per run. ", Math("u"), " is the actuator command of (6), in the unit of "
                              "the acceleration ", Math("g(u)"), " it produces; ", Math("v = dot(u)"), " (61)"),
                 align=["left", "left", "right", "right", "left", "left"])


# ---------------------------------------------------------------------------
# method


def _present_methods(result: ComparisonResult) -> list[Any]:
    """The records of the methods the study runs, in the registry's order."""
    names = {r.method for r in result.runs}
    return [m for m in METHODS.values() if m.name in names]


def _baselines(result: ComparisonResult) -> list[Any]:
    """What each method of the study says of itself as a comparator, then of its variants (its records' prose)."""
    present = _present_methods(result)
    return [p for m in present for p in m.prose.baseline] + [p for m in present for p in m.prose.variants]


def gain_rule_text(result: ComparisonResult) -> list[Any]:
    """The gain rule in words, from the prose of each method of the study that has one (on the first scenario's
    runs)."""
    first = result.study.scenarios[0].name
    scenarios: dict[str, list] = {}
    for r in result.runs:
        if r.scenario_name == first:
            scenarios.setdefault(r.method, []).append(r.scenario)
    text: list[Any] = []
    for m in _present_methods(result):
        if m.prose.gain_rule is not None:
            text += m.prose.gain_rule(result.study.gain_rule, scenarios)
    return text


def _pole_text(poles) -> Any:
    parts: list[Any] = []
    for i, (re_, im) in enumerate(poles):
        expr = mnum(re_, 3) if im == 0 else f"{mnum(re_, 3)} {'+' if im > 0 else '-'} {mnum(abs(im), 3)} j"
        parts += [", " if i else "", Math(expr)]
    return rich(*parts)


def metric_definitions(result: ComparisonResult) -> list[Any]:
    dts = sorted({float(r.scenario["solver"]["output_dt"]) for r in result.runs})
    samples = " / ".join(f"{fmt(1000.0 * dt)} ms" for dt in dts) if dts else "output"
    ts = _g(result.study.transient_s)
    return [
        rich("Errors ", Math("e = xi - xi_d"), " (the band-centre reference, prefiltered where the scenario says so), "
             "in degrees. Max |e| over the run and after the transient (", Math(f"t gt.eq {ts} \"s\""),
             "); ", Math("\"IAE\" = integral |e| dif t"), " and ", Math("\"ISE\" = integral e^2 dif t"),
             f" by the trapezoidal rule on the {samples} samples."),
        rich("Settling time after each step of the commanded square wave ", Math("c(t)"), " (and after ",
             Math("t = 0"), "): the smallest ", Math("T"), " such that ",
             Math(f"|xi - xi_d| lt.eq {mnum(result.study.settling_tolerance_deg, 3)} degree"), " on every sample from "
             "the step plus T to the next step (sample-based, so at most one sample late), against the reference ",
             Math("xi_d"), " the loop is asked to follow (the prefiltered square wave where the scenario prefilters "
             "it), so that it measures the loop, not the prefilter's own delay."),
        rich("The band, two measures. Sampled excursions: runs of consecutive samples strictly outside ",
             Math("[y_\"low\", y_\"up\"]"), ", their number, the total time outside (entry and exit interpolated between "
             "samples) and the worst excess beyond the edge. Continuous check: the simulation watches the distance to "
             "the band edge during integration (an event of the integrator) and stops the proposed law where the "
             "distance reaches 0, because its output mapping is undefined at the edge; such a run has no sample "
             "outside (0 excursions) but has reached the band edge, and counts as a run that left the band."),
        rich("Control effort: peak and integral of ", Math("||u||_2"), " and peak ", Math("|v|"), " per axis (",
             Math("v = dot(u)"), ", (61)). ", Math("u"), " is in the unit of the acceleration ", Math("g(u)"),
             " of (6), ", Math("\"rad/s\"^2"), "."),
        rich("Precision margin ", Math(f"m = {mnum(result.study.precision_margin, 3)}"), ": an axis counts for the "
             "proposed law when the ratio comparator / proposed exceeds ", Math("1 slash (1 - m)"), ", for the "
             "comparator when it is below ", Math("1 - m"), ", and as equal in between."),
    ]


def judging_rules(result: ComparisonResult) -> list[Any]:
    """One bullet per claim: the rule that decides a pair, then how the pairs make the verdict."""
    out: list[Any] = [f"{v.title} (claim of Sec. 4): a pair holds when {v.rule}." for v in result.verdicts]
    out.append(rich("The disturbances are well suppressed (Sec. 4): a scenario holds when the proposed law completes "
                    f"and its max |e| after {_g(result.study.transient_s)} s is at most the settling tolerance ",
                    Math(f"{mnum(result.study.settling_tolerance_deg, 3)} degree"), " on every axis."))
    out.append("A pair that holds on some axes only is mixed and does not count for the claim. The verdict is "
               "supported when every pair (or scenario) holds, supported only in the ones that hold when some do, "
               "refuted when none does and the comparator is equal or better on every axis of every pair, and not "
               "supported otherwise.")
    return out


# ---------------------------------------------------------------------------
# configuration, deviations, provenance

RECONSTRUCTIONS = [
    rich("Table 1 (uncertainty values of the three working conditions) is lost: the conditions C1–C3 are ours, listed "
         "with their overrides in the configuration section."),
    rich("Eq. (46), the super-twisting disturbance observer, is lost: reconstructed as ",
         Math("e = omega - hat(omega)"), ", ", Math("dot(hat(omega)) = h + g(u) + k_d e + p_1"), ", ",
         Math("p_1 = k_(p 1) |e|^(1 slash 2) \"sign\"(e) + p_2"), ", ", Math("dot(p)_2 = k_(p 2) \"sign\"(e)"), ", ",
         Math("hat(d) = k_d e + p_1"), ", with ", Math("\"sign\"(e)"), " smoothed as ",
         Math("tanh(e slash epsilon_s)"), "."),
    rich("The estimates start at ", Math("hat(omega)(0) = omega(0)"), ", ", Math("p_2(0) = 0"), " (so ",
         Math("hat(d)(0) = 0"), "), ", Math("Delta hat(G)(0) = 0"), ", ", Math("hat(Theta)(0) = 0"), ", ",
         Math("e_0(0) = 0"), "; the DOBC's observer at ", Math("z(0) = -L omega(0)"), " (so ", Math("hat(d)(0) = 0"),
         "); the filters start on their inputs (not given in the paper)."),
    rich("The filters that give ", Math("dot(beta)_1, dot(beta)_2"), " (formula lost) are ",
         Math("tau dot(beta)_f = beta - beta_f"), " with ", Math("dot(beta) approx (beta - beta_f) slash tau"),
         "; the value of ", Math("tau"), " is ours."),
    rich("RBF centres and widths of (18) are not given: centres on the diagonal of ", Math("z = [xi, omega, r]"),
         ", one common width (ours)."),
    rich("The square-wave references pass through a second-order prefilter and the band moves with the filtered "
         "reference; the paper's raw references are run as scenario S0."),
    rich(Math("u(0)"), " of (62) is not given: ", Math("u(0) = g^(-1)(beta_2(0))"), ", so that ", Math("e_3(0) = 0"),
         "."),
    rich("The actuator map is ", Math("g(u) = u + a tanh(u)"), ", which satisfies ",
         Math("0 < g_min lt.eq partial g slash partial u lt.eq g_max"), "; the paper's ", Math("u tanh(u)"),
         " cannot produce a negative acceleration and is run in the paper study, not here."),
    rich("The band half-width ", Math("b"), " is read as degrees (the paper prints ", Math("2"), " without a unit); "
         "the horizon of 30 s is ours (the paper's text gives none)."),
    rich("The DOBC and the law without adaptation are not specified in the paper beyond their names; they are built "
         "as described under the baselines, with the gain rule stated there."),
    rich("The claim that \"the high efficiency of the proposed method can be seen clearly\" is read as control "
         "precision (max |e| after the transient and IAE); \"the states miss the desired signals\" without the "
         "designed approach is judged against every comparator; \"the disturbances are well suppressed\" as the "
         "proposed law's max |e| after the transient within the settling tolerance."),
]


def _short_table(doc: Document, *args: Any, **kwargs: Any) -> None:
    """:meth:`Document.table` inside an unbreakable block: a short table stays on one page with its caption."""
    doc.markup("#block(breakable: false)[")
    doc.table(*args, **kwargs)
    doc.markup("]")


def _sha(text: str) -> str:
    """A long hash in groups of 16 characters, so that it wraps inside the table."""
    return " ".join(text[i:i + 16] for i in range(0, len(text), 16))


def render(result: ComparisonResult, path: str | Path) -> Path:
    """Write the method-comparison report (PDF) to ``path`` (atomically)."""
    study = result.study
    doc = Document(study.title, subtitle="kkv-analysis method-comparison study"
                   + (" (quick smoke run)" if study.quick else ""))
    doc.callout(text(bottom_line(result)))
    doc.table(["the paper's claim", "verdict", "deciding numbers"], _verdict_rows(result),
              caption="The paper's comparison claims and our verdicts (a pair is one scenario and one comparator)",
              align=["left", "left", "left"])
    doc.table(_matrix_headers(), _matrix_rows(result),
              caption=rich("Verdict matrix: comparator / proposed, per scenario, comparator and axis, of the max |e| "
                           f"after {_g(study.transient_s)} s and of the IAE; above 1 the proposed law is better, ",
                           Math("bold(\"bold\")"), " marks an axis where the comparator is better by more than the "
                           f"{_g(100 * study.precision_margin)} % margin", _incomparable_note(result)),
              align=["left", "left"] + ["right"] * 6 + ["left"])
    doc.page_break()
    doc.outline()

    doc.heading("Results")
    doc.heading("What the numbers say", level=2)
    doc.bullets(band_detail_sentences(result)
                + [text(s) for s in comparator_sentences(result)] + iae_sentences(result))
    doc.heading("The band", level=2)
    doc.paragraph("Two measures, which answer different questions: the sampled excursions count the runs of samples "
                  "outside the band; the continuous check is the simulation's event at the band edge, which stops "
                  "the proposed law there (so it shows 0 sampled excursions although it reached the edge). A run has "
                  "left the band when either says so.")
    doc.table(["scenario", "method", "outcome", "excursions", "time outside [s]", "worst beyond edge [°]",
               "continuous check"], _band_rows(result),
              caption="The band per run: sampled excursions and the continuous check",
              align=["left", "left", "left", "right", "right", "right", "left"])
    doc.heading("Disturbance suppression by the proposed law", level=2)
    _short_table(doc, ["scenario", *[rich(Math(f"max |e_{a}|"), " [°]") for a in ANGLE_MATH], "tolerance [°]", "within it"],
              _disturbance_rows(result),
              caption=rich(f"The proposed law's max |e| after {_g(study.transient_s)} s against the settling "
                           "tolerance: \"the disturbances are well suppressed\" (Sec. 4) holds where every axis is "
                           "within it"),
              align=["left", "right", "right", "right", "right", "left"])
    doc.heading("Tracking metrics and control effort", level=2)
    for s in study.scenarios:
        _scenario_tables(doc, result, s.name)
    _effort_table(doc, result)
    for s in study.scenarios:
        doc.page_break()  # each scenario's two figures share a page
        _scenario_figures(doc, result, s.name, s.description)

    doc.page_break()
    doc.heading("Method")
    doc.paragraph(rich("Every run is simulated with the same engine: ", engine_row(result.provenance)[1],
                       " (the other engine agrees with it to round-off)."))
    doc.heading("Baselines and their gains", level=2)
    doc.bullets(_baselines(result))
    rule_text = gain_rule_text(result)
    if rule_text:
        doc.paragraph(rule_text)
    first = [r for r in result.runs if r.scenario_name == study.scenarios[0].name]
    _short_table(doc, ["method", Math("k_xi"), Math("k_(xi 0)"), "inner gain", Math("k_3"), rich(Math("e_1"), "–", Math("e_2"),
               " coupling"), rich("poles of ", Math("(e_0, e_1, e_2)"), " [1/s]")],
              [[r.method_name, Math(mnum(r.error_dynamics.k_xi)), Math(mnum(r.error_dynamics.k_xi0)),
                Math(mnum(r.error_dynamics.k_inner)), Math(mnum(r.error_dynamics.k_3)),
                Math(mnum(r.error_dynamics.coupling, 3)), _pole_text(r.error_dynamics.poles)] for r in first],
              caption=rich("Linearised per-axis error dynamics at the band centre (exact cancellation, ",
                           Math("phi_rho"), " and ", Math("dot(G)"), " neglected; the proposed law's coupling is ",
                           Math("Xi_y = 1 slash b"), ", b in rad)"),
              align=["left"] + ["right"] * 5 + ["left"])
    doc.heading("Metrics", level=2)
    doc.bullets(metric_definitions(result))
    doc.heading("How the claims are judged", level=2)
    doc.bullets(judging_rules(result))

    doc.heading("Configuration")
    runs = result.runs
    solvers = sorted({str(r.scenario["solver"]["method"]) for r in runs})
    doc.paragraph("Every method runs on every scenario with the same plant, disturbance, reference, band, integrator "
                  f"({' / '.join(solvers)} on the python-control interconnect) and tolerances: a run is the base "
                  "scenario plus the scenario's overrides plus the method's. The table gives every parameter of the "
                  f"first run ({runs[0].name}); the other runs differ only by the overrides listed after it (the "
                  "DOBC gains follow the gain rule; each parameter's key in the study file is listed by the command "
                  "kkv describe).")
    rows = parameter_rows(scenario_from_mapping(runs[0].scenario, source="result"))
    # no caption: a long table's caption can be left alone at the foot of a page; the paragraph above names it
    doc.table(["parameter", "value", "unit"], rows, align=["left", "left", "left"], widths=["1fr", "auto", "auto"])
    items = []
    for kind, entries in (("scenario", study.scenarios), ("method", study.methods)):
        for e in entries:
            r = next(x for x in runs if (x.scenario_name if kind == "scenario" else x.method_name) == e.name)
            ov = sorted(flatten(r.overrides[kind]))  # sorted: the saved JSON keeps keys sorted
            items.append(rich(f"{e.name} ({kind}): {symbols(e.description)} Changed: ",
                              *(lambda t: t if isinstance(t, list) else [t])(overrides_text(ov)), "."))
    doc.bullets(items)
    doc.heading("Reconstructions and deviations from the paper")
    doc.bullets([text(x) for x in RECONSTRUCTIONS])
    doc.heading("Provenance")
    prov = result.provenance
    pairs = [("project version", prov.project_version), ("git commit", prov.git_commit), ("python", prov.python),
             ("study file", study.source), ("study file SHA-256", _sha(prov.config_sha256)), engine_row(prov)]
    pairs += sorted(prov.packages.items())
    doc.markup("#block(breakable: false)[")
    doc.key_values(pairs, caption="Code, environment and configuration")
    doc.markup("]")
    doc.table(["run", "right-hand-side evaluations", "integrator steps"],
              [[r.name, r.n_rhs, r.n_steps] for r in runs], caption="Integration work per run",
              align=["left", "right", "right"])
    return doc.write_pdf(path)
