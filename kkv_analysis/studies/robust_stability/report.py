"""The robust-stability study's PDF report: the bottom line and the bounds per point on page 1, then the family
and its coverage, the mu bounds against frequency, the destabilising member and its nonlinear time response,
the worst-case disk margins, the evidence for each bound, the method and the provenance.

Reads only the typed :class:`~.result.RobustStabilityResult`, so ``kkv render
robust_stability.json`` writes the same PDF again.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ...errors import SimulationTypeError
from ...evidence import GRADE_MEANINGS
from ...report import Document, figure_svg, fmt
from ...report.typst_doc import Math, mnum, rich
from ..common import engine_row, unit_text
from ..monte_carlo.report import PARAMETER_SYMBOLS, param_symbol
from .result import BoundRecord, PointResult, RobustStabilityResult

__all__ = ["bottom_line", "error_words", "mu_figure", "param_math", "render", "response_figure"]


def _pct(k: float) -> str:
    """A box scale as a percentage of the box (text)."""
    if k is None or (isinstance(k, float) and math.isnan(k)):
        return "none"
    if math.isinf(k):
        return "none found"
    return f"{fmt(100.0 * k, 3)} %"


def _grade(g: str) -> str:
    return g.replace("_", " ") if g else "–"


_SIZE_LIMIT = re.compile(r"(\d+) states and (\d+) uncertainty channels; the documented limit is \w+ = (\d+) "
                         r"states and \w+ = (\d+) channels")
_TIME_LIMIT = re.compile(r"time limit of ([0-9.e+-]+) s")


def error_words(error: str) -> str:
    """Why an analysis gave no bound, in words for a reader (the exact error text stays in the JSON): the LFT's
    size against the documented limit of the proof (:func:`kkv_analysis.linear.robust.robust_stability`), or its
    time limit, or, for any other error, that it stopped with one."""
    m = _SIZE_LIMIT.search(error)
    if m:
        states, channels, max_states, max_channels = map(int, m.groups())
        over = []
        if channels > max_channels:
            over.append(f"{channels} uncertainty channels, beyond the {max_channels} the proof handles")
        if states > max_states:
            over.append(f"{states} states, beyond the {max_states} the proof handles")
        if not over:
            over.append(f"{states} states and {channels} uncertainty channels, too many for the proof")
        return f"its family has {' and '.join(over)}, so no bound was attempted for it"
    m = _TIME_LIMIT.search(error)
    if m:
        return f"it did not finish within its time limit of {fmt(float(m.group(1)), 3)} s, so no bound was obtained"
    return "it stopped with an error (its text is kept in the result's JSON), so no bound was obtained"


#: Why a point was not analysed, in a table cell's words.
_SHORT_STATUS = {"trim_failed": "no trim found", "nominal_unstable": "nominal loop unstable"}


def status_words(p: PointResult) -> Any:
    """Why an operating point was not analysed, in words (its diagnosis text stays in the JSON)."""
    if p.status == "trim_failed":
        return "no trim was found there (the solver's message is kept in the result's JSON)"
    if p.status == "nominal_unstable":
        pole = p.family.nominal_max_real_pole if p.family is not None else math.nan
        return rich("the nominal linearised loop is unstable there (a pole with real part ",
                    Math(f"{mnum(pole, 4)} \"1/s\""), "), so there is no stability margin to bound")
    return p.status.replace("_", " ")


def _indexed(key: str) -> tuple[str, str]:
    """A box entry's study-file key split into its parameter path and its indices (``"[1][2]"``)."""
    i = key.find("[")
    return (key, "") if i < 0 else (key[:i], key[i:])


def param_math(key: str) -> Any:
    """A box entry (``plant.inertia_scale[1]``) as the paper's symbol, typeset (``s_(J y)``)."""
    sym = param_symbol(key)
    return sym if isinstance(sym, Math) else Math(f'"{key}"')


def param_unit(key: str, unit: str) -> str:
    """The unit of a box entry as a reader writes it (``"rad/s^2"`` → ``"rad/s²"``; dimensionless: ``"–"``)."""
    return unit_text("" if unit in ("", "-") else unit)


def param_meaning(key: str) -> Any:
    """What a box entry is, in words (the Monte Carlo report's meanings of its sampled parameters)."""
    path, _ = _indexed(key)
    return PARAMETER_SYMBOLS[path][2] if path in PARAMETER_SYMBOLS else path.rsplit(".", 1)[-1].replace("_", " ")


def _symbol_list(keys: list[str]) -> list[Any]:
    """Box entries as their symbols, joined with commas (rich text)."""
    parts: list[Any] = []
    for k, key in enumerate(keys):
        parts += ([", "] if k else []) + [param_math(key)]
    return parts


def _named_list(keys: list[str]) -> list[Any]:
    """Box entries as their symbols, each with its meaning in brackets, joined with semicolons (rich text)."""
    parts: list[Any] = []
    for k, key in enumerate(keys):
        meaning = param_meaning(key)
        parts += ([", "] if k else []) + [param_math(key), " ("]
        parts += list(meaning) if isinstance(meaning, list) else [meaning]
        parts.append(")")
    return parts


def _left_out_reason(key: str, why: str) -> Any:
    """Why an entry of the box does not reach the linearisation, in words with its symbols typeset."""
    path, _ = _indexed(key)
    if path.startswith("initial."):
        return ("the trim starts at rest at the reference and replaces the initial state, so neither the "
                "operating point nor its Jacobian depends on it")
    if path == "plant.chi_xi_gain":
        return rich("the trim sets ", Math("c_xi = 0"), " (the time-varying term ", Math("c_xi xi sin(omega_chi t)"),
                    " of ", Math("chi"), ")")
    if path == "plant.disturbance_phase":
        return rich("the trim sets the sine amplitude of ", Math("d_0"), " to zero, so its phase has no effect")
    return why.replace("trim_scenario", "the trim").replace("_", " ")


def _domain_words(diagnosis: str) -> str:
    """``"not a member: apply_values: p must be finite and > 0 [1/s]; got -1.5e-07"`` as ``"p = -1.5e-07 is
    outside its domain (finite and > 0 [1/s])"`` (the words of :func:`~kkv_analysis.linear.kkv_members.verify_member`)."""
    m = re.search(r"(\S+) must be (.*?); got (\S+)$", diagnosis)
    if not m:
        return diagnosis.removeprefix("not a member: ")
    try:
        got = fmt(float(m.group(3)), 2)
    except ValueError:
        got = m.group(3)
    return f"{m.group(1)} = {got} is outside its domain ({m.group(2)})"


def bottom_line(result: RobustStabilityResult) -> list[Any]:
    """Page 1: what is proven, what is refuted, at which point, with which grade."""
    v = result.verdict
    nom = result.nominal
    out: list[Any] = []
    pts = [p for p in result.all_points() if p.status == "analysed"]
    if not pts:
        why = status_words(nom)
        return rich("No operating point could be analysed: at the nominal point, ",
                    *(why if isinstance(why, list) else [why]), ".")
    lows = [p.lower for p in pts if math.isfinite(p.lower)]
    low = min(lows) if lows else math.nan
    exact_lows = [p.exact.lower for p in pts if p.exact is not None and math.isfinite(p.exact.lower)]
    worst = min(pts, key=lambda p: p.upper)
    if math.isfinite(low):
        out += rich(f"Every member of {_pct(low)} of the box (the Monte Carlo study's box scaled about its nominal, "
                    f"all {len(nom.family.parameters) if nom.family else 0} parameters the linearisation depends on) "
                    f"is proven stable at every analysed point (grade: {_grade(pts[0].grades.get('lower', ''))}: "
                    + ("every parameter is a real scalar of the family, in input-scaled coordinates; its "
                       "remainder, of the size of the linearisation's own differencing error, is bounded on "
                       "sampled members). " if _scaled(nom) else
                       "the trim-coupled parameters' deviation is bounded on sampled members). "))
    else:
        whys = [f"for the {'whole box' if b.family == 'box' else 'exact sub-box'}, {error_words(b.error)}"
                for p in pts[:1] for b in (p.box, p.exact) if b is not None and b.error]
        out.append("No proven lower bound on the stability margin was obtained" + (f" ({'; '.join(whys)})"
                                                                                   if whys else "")
                   + ": the statement that every member up to a scale is stable is not established by this run. ")
    f = nom.family
    if f is not None and f.block_rows and math.isfinite(f.block_scale_limit) and _scaled(nom):
        out += rich("The remainder block (norm ", Math(mnum(f.block_bound, 3)), f" on {f.block_rows} × "
                    f"{f.block_cols} entries) is ", Math(mnum(f.block_scale_limit, 3)), " times smaller than what "
                    "the nominal loop tolerates on its support, so the bound is set by the quadratic certificate's "
                    "constant scalings, not by the enclosure. ")
    elif f is not None and f.block_rows and math.isfinite(f.block_scale_limit):
        out += rich("The complex block that encloses the trim-coupled parameters' deviation (norm ",
                    Math(mnum(f.block_bound, 3)), f" on {f.block_rows} × {f.block_cols} entries of the law's and "
                    "the plant's rows) can prove at most ", Math(mnum(100 * f.block_scale_limit, 2)), " %",
                    " of the box at the nominal point (small gain on a frequency grid: a perturbation of norm ",
                    Math(mnum(f.block_tolerance, 3)), " at ", Math(f"{mnum(f.block_tolerance_frequency, 3)} "
                                                                   "\"rad/s\""),
                    " destabilises the nominal loop): this, not the LMI alone, limits the whole box's lower bound. ")
    if exact_lows:
        ex = nom.exact
        km = ex.verification.get("kkv_member", {}) if ex is not None and isinstance(ex.verification, dict) else {}
        outside = str(km.get("diagnosis", "")).startswith("not a member")
        ex_gap = (f" (the family's destabilising member at {_pct(ex.upper)}, the gap "
                  f"{fmt(100 * (ex.upper / ex.lower - 1), 3)} %"
                  + ("; that member is no vehicle: " + _domain_words(str(km["diagnosis"])) if outside else "") + ")"
                  if ex is not None and ex.lower > 0 and math.isfinite(ex.upper) else "")
        out += rich("With the trim-coupled parameters (inertia, disturbance scale, the ", Math("B_h"),
                    " entries that move the trim) at nominal, every member of "
                    f"{_pct(min(exact_lows))} of the exact sub-box is proven stable at "
                    + ("every analysed point, " if len(exact_lows) == len(pts) else
                       f"{len(exact_lows)} of the {len(pts)} analysed points (the others: not obtained), ")
                    + f"{_pct(ex.lower) if ex is not None else '-'} at the nominal point{ex_gap} "
                    "(grade: bounded: one quadratic-stability certificate for every frequency, checked in exact "
                    "rationals, on the finite-difference linearisation). ")
    if worst.member is not None:
        m = worst.member
        top = sorted(m.sensitivity, key=lambda k: -abs(m.sensitivity[k]))[:3]
        out += rich(f"A member at {_pct(worst.upper)} of the box is unstable at {worst.label}: its own nonlinear loop, "
                    "re-trimmed and re-linearised, has a pole at ", Math(f"{mnum(m.max_real_pole, 3)} plus.minus "
                                                                         f"j {mnum(m.frequency, 4)} \"1/s\""),
                    " (the observer's lightly damped pair), moved most by ", *_named_list(top), ". ")
    else:
        out.append(f"No destabilising member was found up to the search's largest scale. ")
    gap = nom.gap
    if math.isfinite(gap):
        out += rich("At the nominal point the gap ", Math("\"upper\" / \"lower\" - 1"),
                    f" is {fmt(100 * gap, 3)} % (the target is 5 %). ")
    else:
        out.append("At the nominal point there is no gap to state: the lower bound is missing. ")
    resp = [r for r in result.responses if r.label != "nominal"]
    if resp:
        r = resp[-1]  # the farthest member simulated along the destabilising direction
        grows = len(r.peak_observer_error) > 10 and r.peak_observer_error[-1] > r.peak_observer_error[5]
        what = ("grows" if grows else "does not grow as its linearisation predicts: it decays to "
                f"{fmt(r.peak_observer_error[-1], 2)} rad/s")
        out += rich(f"At the nominal point, the nonlinear loop of the member at {_pct(r.scale)} of the box along the "
                    "destabilising direction (linearised pole real part ", Math(f"{mnum(r.max_real_pole, 3)} \"1/s\""),
                    f"): its observer error {what} over {fmt(r.t[-1], 3)} s (the super-twisting term, whose "
                    "derivative at ", Math("e = 0"), " is zero, adds damping at any finite amplitude). ")
    out.append(f"Verdict on the robustness claim: {v.verdict}{' in ' + v.scope if v.scope else ''} "
               f"(grade: {_grade(v.grade)}). ")
    if result.study.quick:
        out.append("This is a quick smoke run (the nominal point only, a small deviation design). ")
    return out


def _bounds_table(doc: Document, result: RobustStabilityResult) -> None:
    rows = []
    for p in result.all_points():
        if p.status != "analysed":
            rows.append([p.label, ", ".join(f"{a:g}" for a in p.reference_deg), "not analysed", "", "", "", "",
                         _SHORT_STATUS.get(p.status, p.status.replace("_", " "))])
            continue
        rows.append([p.label, ", ".join(f"{a:g}" for a in p.reference_deg), _pct(p.lower), _pct(p.exact.lower),
                     _pct(p.upper), _pct(p.gap) if math.isfinite(p.gap) else "none",
                     Math(f"{mnum(p.member.frequency, 4)} \"rad/s\"") if p.member else "none",
                     # a zero-width space lets the narrow column break the long word
                     f"{_grade(p.grades['lower'])} / {_grade(p.grades['upper'])}".replace("counterexample",
                                                                                         "counter\u200bexample")])
    doc.table(["point", "pitch, yaw, roll [deg]", "lower (box)", "lower (exact sub-box)", "upper (member)", "gap",
               "critical frequency", "grades (lower / upper)"], rows,
              caption="Bounds per operating point, as a percentage of the box scaled about its nominal. Look at "
                      "the least upper bound (a verified unstable member) and the lower bounds beside it: the box "
                      "is stable up to the lower bound and not beyond the upper.", keep_together=False)
    for p in result.all_points():
        if p.status != "analysed":
            why = status_words(p)
            doc.paragraph(rich(f"Not analysed at {p.label}: ", *(why if isinstance(why, list) else [why]), "."))


def mu_figure(bound: BoundRecord, other: BoundRecord | None = None) -> Figure:
    """The mu upper bound over each frequency interval (steps), or the frequency-free one of a quadratic certificate
    (a horizontal line at ``1 / lower``: a family stable over the box scaled by any k < ``lower`` has mu < 1/k at
    every frequency), and the mu lower bound's points."""
    fig = Figure(figsize=(6.4, 2.8))
    ax = fig.add_subplot(1, 1, 1)
    for b, color in ((bound, "C0"), (other, "C2")):
        if b is None:
            continue
        ver = b.verification if isinstance(b.verification, dict) else {}
        if not b.mu_intervals and ver.get("lower_route") == "quadratic" and math.isfinite(b.lower) and b.lower > 0:
            ax.axhline(1.0 / b.lower, color=color, lw=1.6, ls=":",
                       label=f"{_family_words(b.family)}: $\\mu \\leq 1/k_{{lo}}$ at every $\\omega$ "
                             f"(quadratic certificate, {_grade(b.grade)})")
        first = True
        for lo, hi, beta in b.mu_intervals:
            lo_p = max(lo, 1e-3)
            hi_p = hi if math.isfinite(hi) else 1e4
            ax.plot([lo_p, hi_p], [beta, beta], color=color, lw=1.6,
                    label=f"{_family_words(b.family)}: proven upper bound on $\\mu$" if first else None)
            first = False
        if b.mu_lower_points:
            w, mu = zip(*b.mu_lower_points)
            ax.plot(np.maximum(w, 1e-3), mu, ls="none", marker=".", color=color, ms=4, alpha=0.6,
                    label=f"{_family_words(b.family)}: $\\mu$ lower bound (search)")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="$\\mu = 1$: the box itself")
    ax.set_xscale("log")
    ax.set_xlabel(r"$\omega$ [rad/s]", fontsize=9)
    ax.set_ylabel(r"$\mu$ (1 / scale)", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.02), frameon=False)  # above the axes, off the data
    fig.tight_layout()
    return fig


def response_figure(result: RobustStabilityResult) -> Figure:
    """The peak observer error per window against time for each simulated member (log scale), with the growth
    ``exp(Re(lambda) t)`` its linearisation predicts."""
    fig = Figure(figsize=(6.4, 3.4))
    ax = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax)
    for k, r in enumerate(result.responses):
        t = np.asarray(r.t)
        e = np.maximum(np.asarray(r.peak_observer_error), 1e-16)
        ax.semilogy(t, e, color=f"C{k}", lw=1.2,
                    label=f"{r.label}: linearised $\\mathrm{{Re}}\\,\\lambda$ = {r.max_real_pole:.3g} 1/s")
        if r.max_real_pole > 0 and t.size > 12:
            i0 = 10
            ax.semilogy(t[i0:], e[i0] * np.exp(r.max_real_pole * (t[i0:] - t[i0])), color=f"C{k}", lw=0.8, ls=":")
        ax2.semilogy(t, np.maximum(np.asarray(r.peak_attitude_error_deg), 1e-12), color=f"C{k}", lw=1.0)
    ax.set_ylabel(r"peak $|\hat\omega-\omega|$ [rad/s]", fontsize=8)
    ax2.set_ylabel(r"peak $|\xi-\xi_d|$ [deg]", fontsize=8)
    ax2.set_xlabel("t [s]", fontsize=9)
    for a in (ax, ax2):
        a.tick_params(labelsize=8)
        a.grid(True, alpha=0.3)
    # the legend above the axes, off the data
    ax.legend(fontsize=6.5, loc="lower left", bbox_to_anchor=(0.0, 1.02), ncol=1, frameon=False)
    fig.tight_layout()
    return fig


def _scaled(p: PointResult) -> bool:
    """Whether the point's whole-box family is the input-scaled one (every parameter real)."""
    return p.family is not None and p.family.box_route == "input_scaled"


def _trim_coupled_words(f) -> list[Any]:
    """How the whole box's family covers the trim-coupled parameters, in words (the route it was built by)."""
    if f.box_route == "input_scaled":
        return rich(
            f"), and {len(f.trim_coupled)} act through the trim (the actuator's operating point ", Math("u^*"),
            ", hence the law's ", Math("(partial g \\/ partial u)^(-1)"), " and the plant's ",
            Math("(partial g \\/ partial u) \\/ s_J"), "). In the coordinates ", Math("tilde(x) = T x"), ", ",
            Math("T = \"diag\"(1, ..., g'(u_k^*) \\/ g'(u_(0,k)^*), ...)"), " on the law's command states ",
            Math("u_k"), " (a similarity for each member: the same eigenvalues), the law's division by ",
            Math("g'(u^*)"), " and the plant's multiplication by it cancel, and the trim-coupled parameters "
            "enter affinely: ", Math("B_h"), " as themselves, the inertia scales as their reciprocals ",
            Math("1 \\/ s_J"), " (the disturbance scale drops out). So every one of the "
            f"{len(f.parameters)} parameters is a real scalar of the LFT ({f.box_channels[0]} × "
            f"{f.box_channels[1]} channels), each term the secant of two re-trimmed members. What is left, ",
            Math("tilde(A)(p) - \"affine\""), f", was measured on {f.remainder_samples} re-trimmed members of the "
            f"whole box ({f.remainder_vertices} random vertices, the rest interior, every parameter moved; "
            "largest entry ", Math(mnum(f.remainder_max, 3)), ", the size of the finite-difference Jacobian's own "
            f"error) and enclosed by one complex block on its support ({f.block_rows} rows, {f.block_cols} "
            "columns, ", Math(f"norm(Delta)_2 <= {mnum(f.block_bound, 3)}"), ": four times the measured bound, "
            "since that error does not shrink with the box; a bound below 1 is checked against the remainder "
            "measured on its own scaled box). That bound is measured, not proven: a member between the samples "
            f"could exceed it; hence the grade '{_grade(f.coverage_grade)}' of every statement about the whole "
            "box. The nominal loop tolerates a complex perturbation on that support of norm up to ",
            Math(mnum(f.block_tolerance, 3)), " (small gain, on a frequency grid, at ",
            Math(f"{mnum(f.block_tolerance_frequency, 3)} \"rad/s\""), "): ", Math(mnum(f.block_scale_limit, 3)),
            " times the block. ")
    return rich(
        f"), and {len(f.trim_coupled)} act through the trim (the "
        "actuator's operating point ", Math("u^*"), ", hence the law's ", Math("(d g / d u)^(-1)"), "). Their whole "
        f"deviation from the nominal Jacobian was measured on {f.remainder_samples} re-trimmed members "
        f"({f.remainder_vertices} vertices of their sub-box, the rest interior; largest entry ",
        Math(mnum(f.coupled_max, 3)), f") and enclosed by one complex block on its support ({f.block_rows} rows, "
        f"{f.block_cols} columns, ", Math(f"norm(Delta)_2 <= {mnum(f.block_bound, 4)}"),
        "). That bound is measured, not proven: a member between the samples could exceed it; hence the grade "
        f"'{_grade(f.coverage_grade)}' of every statement about the whole box. And it limits what can be proven: the "
        "nominal loop tolerates a complex perturbation on that support of norm up to only ",
        Math(mnum(f.block_tolerance, 3)), " (small gain, supremum over a frequency grid, reached at ",
        Math(f"{mnum(f.block_tolerance_frequency, 3)} \"rad/s\""), "), so this enclosure can prove at most ",
        Math(mnum(100 * f.block_scale_limit, 2)), " %", " of the box, whatever the LMI: the law's rows that divide "
        "by ", Math("partial g \\/ partial u"), " are far more sensitive than the deviation is small. ")


def _family(doc: Document, p: PointResult) -> None:
    f = p.family
    doc.heading("The family and its coverage")
    doc.paragraph(rich(
        "The loop is trimmed at the point (constant reference, ", Math("d_0"), " frozen at its bias, the sine "
        "terms off) and linearised there; every member below is its own scenario re-trimmed and re-linearised. "
        f"Of the box's entries, {len(f.left_out)} do not reach the linearisation (table below, with the reason); of "
        f"the {len(f.parameters)} that do, {len(f.exact)} enter the Jacobian affinely and exactly ",
        Math("A(p) = A_0 + sum_i (p_i - p_(0,i)) A_i"),
        " (the plant's equations with the trim fixed at ", Math("xi = xi_d, omega = 0"), ": ", Math("Delta G"),
        ", ", Math("A_h"), ", ", Math("B_h"), " where ", Math("sin xi_d = 0"), ", ", Math("a_eta, c_eta"),
        " where the trim's ", Math("eta = 0"), "; "
        + ("each term checked here against the secant of two re-trimmed members, largest defect "
           f"{fmt(f.affinity_defect, 2)}" if math.isfinite(f.affinity_defect) else
           "each term the plant block's own secant at the nominal trim, which the test suite checks against the "
           "whole loop's re-trimmed members and against the equations"),
        *_trim_coupled_words(f),
        f"The LFT of the whole box keeps {f.lft_states} of the {f.states} states: those the uncertainty neither "
        "reaches nor sees (the reference prefilter, the adaptive ", Math("hat(Delta G)"), " and ", Math("r"),
        " at this trim) form a fixed, Hurwitz block triangular to the rest, whose eigenvalues every member shares."))
    rows = [[param_math(q.name), param_meaning(q.name), param_unit(q.name, q.unit), fmt(q.nominal, 4),
             fmt(q.lo, 4), fmt(q.hi, 4), q.kind.replace("_", "-")] for q in f.parameters]
    # the long parameter table may continue on the next page (between rows, its header repeated), so it starts
    # right below the text that introduces it
    doc.markup("#show figure.where(kind: table): set block(breakable: true)")
    doc.table(["symbol", "meaning", "unit", "nominal", "lower", "upper", "how the Jacobian depends on it"], rows,
              caption="The parameters of the family (physical values; indices count from 1, axes z, y, x as in the "
                      "paper). Look at the last column: 'exact' ones are real scalars of the LFT; 'trim-coupled' "
                      "ones are real scalars too in the input-scaled coordinates (the whole box), or covered by a "
                      "sampled complex block where the loop has none.",
              keep_together=False)
    doc.markup("#show figure.where(kind: table): set block(breakable: false)")
    groups: dict[str, list[str]] = {}
    for k, v in f.left_out.items():
        groups.setdefault(v, []).append(k)
    doc.table(["left out", "why"],
              [[rich(*_symbol_list(ks)), _left_out_reason(ks[0], v)] for v, ks in groups.items()],
              caption="Entries of the box the linearisation does not depend on", keep_together=False)


def _method_words(route: str) -> str:
    """How :func:`kkv_analysis.linear.robust.robust_stability` obtained its bounds, in words (its own method
    text, which names its code, stays in the JSON); ``route`` is its verification's ``"kyp"`` or ``"sweep"``, or
    ``"quadratic"`` when the quadratic certificate alone gave the bound."""
    how = {"kyp": "one generalised-KYP LMI on each frequency interval",
           "sweep": "pointwise LMIs on a frequency grid joined by a rigorous Lipschitz bound"}.get(route, "")
    if route == "quadratic":
        return ("Lower bound: one certificate of quadratic stability with constant D scalings (frequency-free: "
                "every frequency covered), checked in exact rational arithmetic. Upper bound: a search over the "
                "real parameters' directions (vertices, then Nelder-Mead), the member found proven unstable by an "
                "exact Routh array.")
    return ("Lower bound: a mixed-μ upper bound with D-G scalings covering every frequency"
            + (f" ({how})" if how else "") + ", each certificate re-checked in exact rational arithmetic. Upper "
            "bound: a search over the real parameters' directions (vertices, then Nelder-Mead), the member found "
            "proven unstable by an exact Routh array.")


def _family_words(family: str) -> str:
    """The family an analysis covered, in words."""
    return {"box": "whole box's family", "exact": "exact sub-box's family"}.get(family, f"{family} family")


def _lower(doc: Document, p: PointResult) -> None:
    doc.heading("Lower bounds: μ over every frequency")
    for b in (p.box, p.exact):
        if b is None:
            continue
        if b.error:
            doc.paragraph(f"The {_family_words(b.family)} was not analysed: {error_words(b.error)}.")
            continue
        ver = b.verification if isinstance(b.verification, dict) else {}
        cov = ver.get("kkv_coverage_at_lower")
        extra = ""
        if cov:
            extra = (f" Coverage at that scale: the {'remainder' if _scaled(p) else 'trim-coupled deviation'} "
                     f"measured on the box scaled by "
                     f"{fmt(cov['scale'], 4)} has norm {fmt(cov['deviation_norm'], 4)} against the block's "
                     f"{fmt(cov['block_bound_at_scale'], 4)} there: {'covered' if cov['holds'] else 'not covered'}.")
        route = "quadratic" if ver.get("lower_route") == "quadratic" else ver.get("method", "")
        doc.paragraph(f"The {_family_words(b.family)}: lower bound {_pct(b.lower)}, upper bound (an LFT member) "
                      f"{_pct(b.upper)}, status {b.status.replace('_', ' ')}. {_method_words(route)}{extra}")
    if not any(b is not None and (b.mu_intervals or b.mu_lower_points) for b in (p.box, p.exact)):
        doc.paragraph("No bound on μ against frequency to draw: neither analysis finished.")
        return
    doc.figure(figure_svg(mu_figure(p.box, p.exact)),
               caption="Upper bounds on μ — over frequency intervals (steps), or at every frequency at once from a "
                       "quadratic certificate (dotted) — and the μ lower bound's points, for the whole box's and the "
                       "exact sub-box's families. Look at the highest upper bound: its reciprocal is the lower bound on "
                       "the scale; a point above the dashed line (the box itself) is a member inside the box that "
                       "makes the linearised loop unstable.")


def _member(doc: Document, p: PointResult, result: RobustStabilityResult) -> None:
    doc.heading("The destabilising member")
    m, s = p.member, p.stable_below
    if m is None:
        doc.paragraph("No member with a pole in the right half plane was found up to the search's largest scale.")
        return
    doc.paragraph(rich(
        f"The search (vertex directions renewed by the critical eigenvalue's sensitivity, the scale bisected "
        f"between verified members; {p.search_evaluations} re-trimmed members) found the member at "
        f"{_pct(m.scale)} of the box with the pole ", Math(f"{mnum(m.max_real_pole, 3)} plus.minus j "
                                                           f"{mnum(m.frequency, 4)} \"1/s\""),
        " in its own re-linearised loop", *(["; the member at ", _pct(s.scale), " along the same direction is "
                                            "stable (pole real part ", Math(f"{mnum(s.max_real_pole, 3)} \"1/s\""),
                                            ")."] if s else ["."])))
    units = {q.name: q.unit for q in p.family.parameters} if p.family is not None else {}
    rows = [[param_math(k), param_meaning(k), param_unit(k, units.get(k, "")), fmt(m.values.get(k, math.nan), 4),
             fmt(m.deltas.get(k, 0.0), 3), fmt(v, 3)]
            for k, v in sorted(m.sensitivity.items(), key=lambda kv: -abs(kv[1]))]
    doc.table(["symbol", "meaning", "unit", "value", Math("delta"),
               rich(Math("partial \"Re\" lambda \\/ partial delta"), " [1/s]")], rows,
              caption=rich("The parameters that move the critical pole most at the destabilising member, largest "
                           "first (sensitivity of its real part to each parameter normalised to the box, ",
                           Math("delta = plus.minus 1"), " at the box's faces). Look at the first rows: they set the "
                           "instability."))
    doc.figure(figure_svg(response_figure(result)),
               caption="Nonlinear time responses (the engine of the provenance table, the member's trim scenario "
                       "started 0.5 deg off in "
                       "pitch): peak observer error and attitude error per 1 s window. Dotted: the growth its "
                       "linearisation predicts. Look at whether the solid line follows the dotted one.")


def _disk(doc: Document, result: RobustStabilityResult) -> None:
    doc.heading("Worst-case disk margins")
    rows, errors = [], []
    for p in result.all_points():
        for d in p.disk:
            rows.append([p.label, d.loop, fmt(d.nominal_alpha, 3), fmt(d.lower, 3), fmt(d.worst_alpha, 3),
                         fmt(d.member_alpha, 3), Math(f"{mnum(d.critical_frequency, 4)} \"rad/s\"")
                         if math.isfinite(d.critical_frequency) else "none", _grade(d.grade)])
            if d.error:
                errors.append(f"at the plant {d.loop} of {p.label}, {error_words(d.error)}")
    if not rows:
        doc.paragraph("Not computed (the study file turns the disk margins off).")
        return
    doc.table(["point", "loop", rich("nominal ", Math("alpha")), "proven lower bound over the box", "worst LFT member",
               "that member re-trimmed", "critical frequency", "grade"], rows,
              caption="Balanced multi-loop disk margins at the plant input and output over the box. Look at the "
                      "lower bound against the nominal: how much of the margin the box can take.")
    if errors:
        doc.paragraph(f"The proven bounds were not obtained ({len(errors)} analyses): " + "; ".join(errors) + ".")


def _evidence(doc: Document, result: RobustStabilityResult) -> None:
    doc.heading("The evidence for each bound")
    doc.bullets([
        rich("Lower bound, for the LFT family (families of more than 24 states, as the KKV loop's 46): one "
             "certificate of quadratic stability with constant D scalings, ", Math("N(P, S, k) prec 0"),
             ": a Lyapunov matrix ", Math("P"), " from the bounded-real Riccati equation and one scale per "
             "parameter, taken as exact rationals and ", Math("-N"), " proven positive definite in rational "
             "arithmetic. For every member ", Math("A(Delta)"), " with ", Math("|delta_i| <= k"),
             " and eigenvector ", Math("x"), ", ", Math("N"), " on ", Math("[x; w]"), " gives ",
             Math("2 \"Re\"(lambda) x^* P x < 0"), ": no frequency is sampled, every one is covered. "
             "Conservative (constant scalings), never unsound. Smaller families: besides it, a mixed-μ upper "
             "bound with D-G scalings on frequency intervals that cover ", Math("[0, infinity]"),
             " (generalised KYP lemma), each certificate re-checked in exact rationals; the larger bound counts."),
        ("Lower bound, for the KKV loop: the family holds every member's linearisation exactly for the exact "
         "parameters (the plant's equations; checked against re-trimmed members) and, for the trim-coupled ones, "
         "affinely in the input-scaled coordinates up to a remainder bounded on sampled members (of the size of "
         "the finite-difference Jacobian's own error): grade 'sampled' for the whole box, 'bounded' for the exact "
         "sub-box (a proof resting on the finite-difference Jacobian of the linearisation). Not done: an "
         "enclosure of that remainder (interval arithmetic through the trim), which would make the whole box's "
         "bound 'bounded'." if _scaled(result.nominal) else
         "Lower bound, for the KKV loop: the family holds every member's linearisation exactly for the exact "
         "parameters (the plant's equations; checked against re-trimmed members) and, for the trim-coupled ones, "
         "only as far as the sampled deviation bound reaches: grade 'sampled' for the whole box, 'bounded' for the "
         "exact sub-box (a proof resting on the finite-difference Jacobian of the linearisation). The complex "
         "block enclosing the trim-coupled deviation is far larger than what the nominal loop tolerates on its "
         "support, so the whole box has no proven bound."),
        "Upper bound: a member whose own nonlinear loop was re-trimmed and re-linearised, its pole in the right "
        "half plane: grade 'counterexample' (to stability of the linearised member; its nonlinear response is "
        "shown above).",
        *[f"{g}: {GRADE_MEANINGS[g]}" for g in ("proven", "counterexample", "bounded", "sampled")],
    ])


def _provenance(doc: Document, result: RobustStabilityResult) -> None:
    st, prov = result.study, result.provenance
    doc.heading("Configuration and provenance")
    sha = prov.config_sha256
    pairs: list[tuple[Any, Any]] = [
        ("study file", st.source), ("box", st.monte_carlo_source), ("points", st.margins_source),
        ("disturbance at trim", st.disturbance), ("deviation design", f"{st.vertices} vertices + {st.interior} "
                                                                       f"interior, seed {st.seed}"),
        ("member search", f"{st.search_iterations} directions, {st.search_bisections} bisections"),
        ("store", st.store), engine_row(prov), ("project version", prov.project_version),
        ("git commit", prov.git_commit),
        ("python", prov.python), ("study file sha256", f"{sha[:32]}\n{sha[32:]}")]
    pairs += [(k, v) for k, v in sorted(prov.packages.items())]
    doc.key_values(pairs, caption="Configuration and provenance")


def render(result: RobustStabilityResult, path: str | Path) -> Path:
    """Write the robust-stability report (PDF) to ``path``."""
    if not isinstance(result, RobustStabilityResult):
        raise SimulationTypeError(f"robust_stability.render: result must be a RobustStabilityResult (from run or "
                                  f"load_result); got {type(result).__name__}")
    st = result.study
    doc = Document(st.title, subtitle="kkv-analysis robust-stability study" + (" (quick smoke run)" if st.quick else ""))
    doc.markup("#show figure.where(kind: table): set block(breakable: false)")
    doc.callout(bottom_line(result))
    _bounds_table(doc, result)
    doc.page_break()
    nom = result.nominal
    if nom.status == "analysed":
        _family(doc, nom)
        _lower(doc, nom)
        _member(doc, nom, result)
    _disk(doc, result)
    _evidence(doc, result)
    _provenance(doc, result)
    return doc.write_pdf(path)
