"""The PDF report of the margins study: findings computed from the result, the nominal point, sweeps, maps, envelope.

Every sentence with a number is built from the study's result
(:func:`kkv_analysis.studies.margins.run`); nothing here is typed in by
hand. The figures are in :mod:`.margins_figures`.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from ..linear.operating_point import INPUT_CHANNELS, OUTPUT_CHANNELS, WORST_KEYS, sigma_key
from ..report import Document, figure_svg, fmt
from ..report.typst_doc import Math, mnum, rich
from . import margins_figures as figs
from .margins import AMPLITUDE_PARAMETER, display_value, point_entries
from .margins_result import LoopMargins, MarginsResult, NominalModels, PointRecord, SweepResult, Thresholds

__all__ = ["render"]


def _classical_rows(rec: LoopMargins) -> list[list[Any]]:
    rows = []
    for ch, c in zip(rec.channels, rec.classical):
        rows.append([
            ch, _db_text(c.gain_margin_upper), c.gain_margin_upper_frequency, _db_text(c.gain_margin_lower),
            c.gain_margin_lower_frequency, c.phase_margin_deg, c.phase_margin_frequency,
            _ms(c.delay_margin_s), c.delay_margin_frequency, len(c.gain_crossovers),
        ])
    return rows


def _db_text(k: Any) -> float:
    k = float(k)
    if k <= 0.0:
        return -math.inf
    if math.isinf(k):
        return math.inf
    return 20.0 * math.log10(k)


def _ms(v: Any) -> float:
    return float(v) * 1e3


def _disk_rows(rec: LoopMargins, sigmas: tuple[float, ...]) -> list[list[Any]]:
    rows = []
    for sigma in sigmas:
        d = rec.disk[sigma_key(sigma)]
        for ch, m in zip(rec.channels, d.loop_at_a_time):
            rows.append([f"{sigma:g}", ch, m.alpha, m.gain_margin_min_db, m.gain_margin_max_db,
                         m.phase_margin_deg, m.frequency])
        m = d.multi_loop
        rows.append([f"{sigma:g}", "all channels at once (multi-loop)", m.alpha, m.gain_margin_min_db,
                     m.gain_margin_max_db, m.phase_margin_deg, m.frequency])
    return rows


#: Swept parameters as the paper's symbols (a key not listed is shown as it is written in the study file).
PARAMETER_MATH = {
    "reference.pitch_deg": ("theta", " degree"), "reference.yaw_deg": ("psi", " degree"),
    "reference.roll_deg": ("gamma", " degree"), "controller.k_xi": ("k_xi", ""), "controller.k_omega": ("k_omega", ""),
    "controller.k_3": ("k_3", ""), "observer.k_d": ("k_d", ""), "actuator.a": ("a", ""),
    AMPLITUDE_PARAMETER: ("A", ' "rad/s"'),
}


def _param(key: str) -> Any:
    """A swept parameter as math (``k_d``), or its key as plain text."""
    return Math(PARAMETER_MATH[key][0]) if key in PARAMETER_MATH else key


def _param_value(key: str, value: Any) -> Any:
    """``symbol = value unit`` as math, or ``key = value`` in plain text."""
    if key in PARAMETER_MATH and not isinstance(value, str):
        sym, unit = PARAMETER_MATH[key]
        return Math(f"{sym} = {mnum(value, 4)}{unit}")
    return f"{key} = {value if isinstance(value, str) else fmt(value, 4)}"


def _thresholds_text(th: Thresholds) -> list[Any]:
    """The thresholds as math: ``"GM" >= 6 "dB"``, ..."""
    names = {"gain_margin_db": ('"GM"', ' "dB"', 1.0), "phase_margin_deg": ('"PM"', " degree", 1.0),
             "delay_margin_s": ('"DM"', ' "ms"', 1e3), "disk_alpha": ("alpha", "", 1.0)}
    parts: list[Any] = []
    for k, v in sorted(th.given().items()):
        if k in names:
            sym, unit, scale = names[k]
            parts += [Math(f"{sym} gt.eq {mnum(scale * float(v), 3)}{unit}"), ", "]
    return parts[:-1]


def _label(key: str) -> list[Any]:
    """A table header for a reduced margin: its symbol and unit, e.g. ``"GM"_i`` [dB]."""
    _, sym, unit = CRITERIA_TEXT[key]
    return rich(Math(sym), _UNIT_HEADER[unit])


def _symbols(keys: list[str]) -> list[Any]:
    """Reduced margins named by their symbols (``"GM"_i, alpha_(i o), ...``), or "nothing"."""
    if not keys:
        return [" nothing"]
    return [" ", Math(", ".join(CRITERIA_TEXT[k][1] for k in keys))]


def _alpha(v: Any, sub: str = "") -> Math:
    return Math(f"alpha{('_(' + sub + ')') if sub else ''} = {mnum(v, 3)}")


def _findings(result: MarginsResult) -> list[Any]:
    """Statements from the measured numbers, as rich text (no number here is typed in by hand)."""
    th = result.thresholds
    nom = result.nominal
    out: list[Any] = []
    if not nom.stable:
        out.append(f"Nominal point {list(nom.reference_deg)} deg: {nom.status}: {nom.diagnosis}")
        return out
    w = nom.worst
    failing = nom.failing
    out.append(_bottom_line(result))
    pc = nom.pole_check
    ok = pc.input.passed and pc.output.passed
    ref = nom.reference_deg
    out.append(rich(
        "Nominal point ", Math(f"(theta, psi, gamma) = ({mnum(ref[0], 4)}, {mnum(ref[1], 4)}, {mnum(ref[2], 4)}) degree"),
        f", disturbance frozen at its '{result.settings.disturbance}' value: trim residual ",
        Math(f"||f||_oo = {mnum(nom.trim.residual_inf, 3)}"), f" ({nom.trim.method}); stable, largest pole "
        "real part ", Math(f"{mnum(nom.max_real_pole, 4)} \"1/s\""), "; the poles rebuilt from the broken loops match "
        "the closed loop's eigenvalues to a relative ",
        Math(mnum(max(pc.input.max_error, pc.output.max_error), 2)),
        " (" + ("passed" if ok else "FAILED") + ")."))
    out.append(rich(
        "One loop at a time, the others closed. Plant input: ", _quantity("gain_margin_db_input", w.gain_margin_db_input),
        ", ", _quantity("phase_margin_deg_input", w.phase_margin_deg_input), ", ",
        _quantity("delay_margin_s_input", w.delay_margin_s_input), ". Plant output: ",
        _quantity("gain_margin_db_output", w.gain_margin_db_output), ", ",
        _quantity("phase_margin_deg_output", w.phase_margin_deg_output), ", ",
        _quantity("delay_margin_s_output", w.delay_margin_s_output),
        ". (The phase margin is the least |PM| over every gain crossover: turning the phase either way by it "
        "destabilises the loop.)"))
    out.append(rich(
        "Balanced disk margins (", Math("sigma = 0"), "): loop at a time ", _alpha(w.disk_alpha_lat_input, "i"), " and ",
        _alpha(w.disk_alpha_lat_output, "o"), "; all channels at once ", _alpha(w.disk_alpha_multi_input, "i,m"),
        " and ", _alpha(w.disk_alpha_multi_output, "o,m"), "; plant input and output at once ",
        _alpha(w.disk_alpha_input_output, "i o"), "."))
    if failing:
        out.append(rich("Against the thresholds ", *_thresholds_text(th),
                        f", the nominal point fails {len(failing)} of {len(nom.criteria)} criteria (Table 1)."))
    else:
        out.append("The nominal point meets every threshold.")
    wm = nom.worst_mode
    if wm is not None and wm.note:
        out.append(rich("The input-output disk margin is set at ", Math(f"omega = {mnum(wm.frequency, 4)} \"rad/s\""),
                        f": {wm.note}."))
    elif wm is not None:
        blocks = ", ".join(f"{b} {fmt(100 * v, 3)} %" for b, v in wm.ranked_blocks()[:3])
        states = ", ".join(wm.ranked_states()[:3])
        out.append(rich(
            "The input-output disk margin is set at ", Math(f"omega = {mnum(wm.frequency, 4)} \"rad/s\""),
            ", next to the closed-loop pole pair ", Math(f"{mnum(wm.pole_real, 4)} plus.minus {mnum(wm.pole_imag, 4)} j"),
            " (damping ratio ", Math(f"zeta = {mnum(wm.damping, 3)}"), f"); its participation factors lie in {blocks} "
            f"(states {states})."))
    ug = nom.input.uniform_gain
    unbounded = math.isinf(ug.k_upper)
    out.append(rich(
        "One gain ", Math("k"), " on all three plant inputs at once (a plant actuator slope ", Math("k"), " times the "
        "model's on every axis) keeps the loop stable for ",
        Math(f"{mnum(ug.k_lower, 4)} < k < {mnum(ug.k_upper, 4)}"),
        (rich(" (searched up to ", Math(f"k = {mnum(ug.searched_to, 2)}"), ")") if unbounded else ""),
        ": an actuator weaker than modelled by the lower limit destabilises the linearised loop."))
    for sw in result.sweeps:
        if sw.abscissa == "dg_du":
            out.append(_slope_finding(sw))
        if sw.parameter == AMPLITUDE_PARAMETER:
            out.append(_amplitude_finding(sw))
    for alt in result.alternatives:
        r = alt.record
        if not r.stable:
            out.append(f"Alternative '{alt.name}' at the nominal point: {r.status}: {r.diagnosis}")
            continue
        wa = r.worst
        out.append(rich(
            f"Alternative '{alt.name}' (method {alt.method}) at the nominal point: ",
            _quantity("gain_margin_db_input", wa.gain_margin_db_input), f" (base {fmt(w.gain_margin_db_input, 3)}), ",
            _quantity("phase_margin_deg_input", wa.phase_margin_deg_input),
            f" (base {fmt(w.phase_margin_deg_input, 3)}), ", _alpha(wa.disk_alpha_multi_input, "i,m"),
            f" (base {fmt(w.disk_alpha_multi_input, 3)}), ", _alpha(wa.disk_alpha_input_output, "i o"),
            f" (base {fmt(w.disk_alpha_input_output, 3)}); fails {len(r.failing)} of {len(r.criteria)} criteria"
            + ":", *_symbols(list(r.failing)), "."
            + (f" {len(r.frozen_states)} controller states do not move in this law (constants, e.g. "
               f"{r.frozen_states[0]}) and were removed from its linearisation." if r.frozen_states else "")))
    for m in result.maps:
        stable = [p for p in m.points if p.stable]
        text = rich(f"Map '{m.name}' (", _param(m.x_parameter), " × ", _param(m.y_parameter),
                    f", {len(m.points)} points): {m.inside} inside the envelope, "
                    f"{len(m.points) - len(stable)} without margins")
        if stable:
            a = [p.worst.disk_alpha_input_output for p in stable]
            text += rich("; input-output disk margin from ", Math(mnum(min(a), 3)), " to ", Math(mnum(max(a), 3)))
        out.append(text + ["."])
    for sw in result.sweeps:
        pts = sw.points
        stable = [p for p in pts if p.stable]
        bad = [p for p in pts if not p.stable]
        text = rich(f"Sweep '{sw.name}' (", _param(sw.parameter), f", {len(pts)} points): ")
        if stable:
            a = [p.worst.disk_alpha_multi_input for p in stable]
            b = [p.worst.disk_alpha_input_output for p in stable]
            text += rich("multi-loop input disk margin from ", Math(mnum(min(a), 3)), " to ", Math(mnum(max(a), 3)),
                         ", input-output from ", Math(mnum(min(b), 3)), " to ", Math(mnum(max(b), 3)), "; ")
        if bad:
            text += [f"{len(bad)} point(s) without margins ({', '.join(sorted({p.status for p in bad}))}); "]
        if sw.envelope:
            text += ["envelope "] + [Math(", ".join(f"[{mnum(a, 4)}, {mnum(b, 4)}]" for a, b in sw.envelope)), "."]
        else:
            text += ["no point meets every threshold."]
        out.append(text)
    return out


#: What each reduced margin is, in words, with its symbol and unit (the verdict table on page 1).
CRITERIA_TEXT = {
    "gain_margin_db_input": ("gain margin, plant input, one loop at a time", '"GM"_i', "dB"),
    "gain_margin_db_output": ("gain margin, plant output, one loop at a time", '"GM"_o', "dB"),
    "phase_margin_deg_input": ("phase margin, plant input, one loop at a time", '"PM"_i', "degree"),
    "phase_margin_deg_output": ("phase margin, plant output, one loop at a time", '"PM"_o', "degree"),
    "delay_margin_s_input": ("delay margin, plant input, one loop at a time", '"DM"_i', "ms"),
    "delay_margin_s_output": ("delay margin, plant output, one loop at a time", '"DM"_o', "ms"),
    "disk_alpha_lat_input": ("disk margin, plant input, one loop at a time", "alpha_i", ""),
    "disk_alpha_lat_output": ("disk margin, plant output, one loop at a time", "alpha_o", ""),
    "disk_alpha_multi_input": ("disk margin, plant input, all channels at once", "alpha_(i,m)", ""),
    "disk_alpha_multi_output": ("disk margin, plant output, all channels at once", "alpha_(o,m)", ""),
    "disk_alpha_input_output": ("disk margin, plant input and output at once", "alpha_(i o)", ""),
}
assert set(CRITERIA_TEXT) == set(WORST_KEYS)


#: The units of CRITERIA_TEXT as typst math (after the number) and as a table header suffix.
_UNIT_MATH = {"dB": ' "dB"', "ms": ' "ms"', "degree": " degree", "": ""}
_UNIT_HEADER = {"dB": " [dB]", "ms": " [ms]", "degree": " [deg]", "": ""}


def _quantity(key: str, value: Any, digits: int = 3) -> Math:
    """``symbol = value unit`` as math, e.g. ``GM_i = 2.15 dB`` (delay margins in ms, degrees with the symbol)."""
    _, sym, unit = CRITERIA_TEXT[key]
    v = display_value(key, None if value is None else float(value))
    return Math(f"{sym} = {mnum(v, digits)}{_UNIT_MATH[unit]}")


def _threshold(key: str, th: Thresholds) -> Math | str:
    t = th.of(key)
    if t is None:
        return "none"
    unit = CRITERIA_TEXT[key][2]
    return Math(f"gt.eq {mnum(display_value(key, float(t)), 3)}{_UNIT_MATH[unit]}")


def _headline(result: MarginsResult) -> list[Any]:
    """The bottom line in two or three sentences (rich text), every number from the result."""
    nom, th = result.nominal, result.thresholds
    ref = nom.reference_deg
    where = Math(f"(theta, psi, gamma) = ({mnum(ref[0], 4)} degree, {mnum(ref[1], 4)} degree, {mnum(ref[2], 4)} degree)")
    if not nom.stable:
        return rich("At the nominal attitude ", where, f" the linearised loop is {nom.status}: {nom.diagnosis}")
    w = nom.worst
    out = rich(
        "At the nominal attitude ", where, " the linearised closed loop is stable, but its margins are small: ",
        _quantity("gain_margin_db_input", w.gain_margin_db_input), ", ",
        _quantity("phase_margin_deg_input", w.phase_margin_deg_input), " and ",
        _quantity("disk_alpha_input_output", w.disk_alpha_input_output),
        f" for perturbations at plant input and output at once (threshold {fmt(th.disk_alpha, 3)}). ",
    )
    wm = nom.worst_mode
    if wm is not None and not wm.note:
        top_block, share = wm.ranked_blocks()[0]
        out += rich("They are set by the lightly damped closed-loop pair ",
                    Math(f"{mnum(wm.pole_real, 3)} plus.minus {mnum(wm.pole_imag, 3)} j \"rad/s\""), " (",
                    Math(f"zeta = {mnum(wm.damping, 2)}"), f"), {fmt(100 * share, 2)} % of it in the {top_block}. ")
    out += [_envelope_count(result)]
    alts = [a for a in result.alternatives if a.record.stable]
    if alts:
        out += rich("; the other controllers at the nominal point meet: " + ", ".join(
            f"{a.name} {a.record.n_met} of {len(a.record.criteria)} criteria" for a in alts))
    return out + ["."]


def _verdict_rows(result: MarginsResult) -> list[list[Any]]:
    nom, th = result.nominal, result.thresholds
    rows = []
    crit = {c.margin: c.holds for c in nom.criteria or ()}
    for key in WORST_KEYS:
        text, _, _ = CRITERIA_TEXT[key]
        value = nom.worst[key]
        verdict = "no margins" if value is None else ("meets" if crit.get(key) else "fails") if key in crit else "—"
        rows.append([text, "—" if value is None else _quantity(key, value), _threshold(key, th), verdict])
    return rows


def _envelope_count(result: MarginsResult) -> str:
    """``"k of the n operating points of the base controller meet every threshold"`` (no full stop)."""
    pts = result.base_points()
    inside = sum(p.in_envelope for p in pts)
    return f"{inside} of the {len(pts)} operating points of the base controller meet every threshold"


def _bottom_line(result: MarginsResult) -> list[Any]:
    """Envelope count over every point, and where the simultaneous disk margin is largest (measured)."""
    pts = [(parameter, name, value, r) for name, parameter, value, _, r in point_entries(result, alternatives=False)]
    stable = [t for t in pts if t[3].stable]
    text = rich(_envelope_count(result) + ".")
    if stable:
        parameter, name, v, p = max(stable, key=lambda t: t[3].worst.disk_alpha_input_output)
        keys = parameter.split(" x ") if isinstance(parameter, str) else []
        if v is None:
            where: Any = "at the nominal point"
        elif len(keys) == 1 and not isinstance(v, (list, tuple, str)):
            where = rich(f"in '{name}' at ", _param_value(parameter, v))
        elif len(keys) == 2 and isinstance(v, str) and all(k in PARAMETER_MATH for k in keys):
            # a map point: its value is written "(x, y)"
            where = rich(f"in '{name}' at ", Math(f"({PARAMETER_MATH[keys[0]][0]}, {PARAMETER_MATH[keys[1]][0]}) = {v}"))
        else:
            where = f"in '{name}' at {v if isinstance(v, str) else fmt(v, 4)}"
        text += rich(" The largest input-output disk margin, ", _alpha(p.worst.disk_alpha_input_output, "i o"),
                     " (nominal ", Math(mnum(result.nominal.worst.disk_alpha_input_output, 3)), "), is ",
                     *(where if isinstance(where, list) else [where]),
                     "; there it still fails ", *_symbols(list(p.failing)), ".")
    return text


def _amplitude_finding(sw: SweepResult) -> list[Any]:
    """What the describing-function sweep says about the validity of the infinitesimal margins (measured)."""
    pts = sorted((p for p in sw.points if p.stable), key=lambda p: p.value)
    if len(pts) < 2:
        return [f"Sweep '{sw.name}': fewer than two stable points."]

    def show(p: PointRecord) -> list[Any]:
        w = p.worst
        return rich("at ", Math(f"A = {mnum(p.value, 3)} \"rad/s\""), " ", _alpha(w.disk_alpha_multi_input, "i,m"), ", ",
                    _alpha(w.disk_alpha_input_output, "i o"), ", ",
                    _quantity("gain_margin_db_input", w.gain_margin_db_input))
    return rich(
        "Validity of the linearisation: the margins above hold for infinitesimal perturbations. The observer's ",
        Math("|e|^(1 slash 2)"), " path has zero slope at ", Math("e = 0"), " but acts, at an error amplitude ",
        Math("A"), ", as a gain ", Math("approx 0.915 k_(p 1) sqrt(A) slash epsilon_s"), " in parallel with ", Math("k_d"),
        f" (its describing function). Sweep '{sw.name}': ", *show(pts[0]), "; ", *show(pts[-1]),
        ". These quasi-linear margins are an approximation (one harmonic), not a guarantee.")


def _slope_finding(sw: SweepResult) -> list[Any]:
    """How much the reduced margins move over a sweep plotted against the slope at trim (measured)."""
    pts = [p for p in sw.points if p.stable]
    if len(pts) < 2:
        return [f"Sweep '{sw.name}': fewer than two stable points, no slope comparison."]
    xs = [p.x for p in pts]
    spread = 0.0
    for k in WORST_KEYS:
        v = np.array([float(p.worst[k]) for p in pts])
        if np.all(np.isfinite(v)) and np.max(np.abs(v)) > 0:
            spread = max(spread, float((v.max() - v.min()) / np.max(np.abs(v))))
    return rich(
        f"Sweep '{sw.name}': the actuator slope at trim ", Math("partial g slash partial u"), " from ",
        Math(mnum(min(xs), 4)), " to ", Math(mnum(max(xs), 4)), f"; every reduced margin varies by at most "
        f"{fmt(100 * spread, 3)} % (relative). When the controller's model of ", Math("g"), " is the plant's, law (61) "
        "divides by the same slope, so it cancels in the linearised loop; a slope that differs from the model's is a "
        "gain at the plant input, bounded by the input gain margins above.")


def _most_failing(points: tuple[PointRecord, ...], top: int = 3) -> str:
    """The criteria failed by most points, with their counts, e.g. ``"GM input [dB] (12), ..."``."""
    fails = Counter(k for p in points for k in p.failing)
    return rich(*[x for k, n in fails.most_common(top) for x in (Math(CRITERIA_TEXT[k][1]), f" ({n}), ")][:-1],
                f" ({fails.most_common(top)[-1][1]})") if fails else "—"


def render(result: MarginsResult, path: str | Path) -> Path:
    """Write the margins report (PDF) to ``path``: from the result alone (the nominal figures from its
    :class:`~.margins_result.NominalModels`), so a result loaded from its JSON renders to the same bytes."""
    study, settings, th = result.study, result.settings, result.thresholds
    doc = Document(study.title, subtitle="kkv-analysis margins study" + (" (quick smoke run)" if study.quick else ""))
    doc.callout(_headline(result))
    doc.table(["criterion at the nominal point", "measured", "threshold", "verdict"], _verdict_rows(result),
              caption=rich("The nominal point against the study's thresholds (balanced disk margins, ", Math("sigma = 0"),
                           "); a verdict of \"fails\" means the margin is below its threshold"),
              align=["left", "right", "right", "left"])
    doc.page_break()
    doc.outline()
    doc.page_break()
    doc.heading("Findings")
    doc.bullets(_findings(result))
    doc.heading("Method")
    doc.paragraph(rich(
        "Each operating point is a constant reference attitude with the time-varying terms frozen (reference "
        "amplitude 0, disturbance '" + settings.disturbance + "', ", Math("c_xi = 0"), "). The trim solves ",
        Math("f(x) = 0"), " for the whole interconnect with control.find_operating_point (fallback: simulate to steady "
        "state, then refine); a residual not below ", Math(mnum(settings.trim_tol, 2)), " is an error, not a result. "
        "control.linearize with forward steps ", Math(f"h = {mnum(settings.eps, 2)}"), " and ", Math("4 h"),
        ", extrapolated in ", Math("sqrt(h)"), " so that the observer's ", Math("|e|^(1 slash 2)"), " term gets its "
        "exact derivative 0 at ", Math("e = 0"), ", gives the plant ", Math("P: u -> (xi, omega)"), " and the "
        "controller side ", Math("K: (xi, omega) -> u"), " (observer, law and reference, ", Math("u = K y"),
        "). In negative feedback the loop transfers are ", Math("L_i = -K P"), " at the plant input and ",
        Math("L_o = -P K"), " at the plant output; the closed loop's eigenvalues are checked against the poles of ",
        Math("(I + L_i)^(-1)"), " and ", Math("(I + L_o)^(-1)"), "."))
    doc.paragraph(rich(
        "Margins are computed only for a stable loop (a pole within ", Math("10^(-9) max(1, ||A_\"cl\"||)"),
        " of the imaginary axis is marginal, with no margins). One loop at a time: one channel broken, the others "
        "closed. Gain margin: the least gain change up or down, in dB; phase margin: the least ", Math("|\"PM\"|"),
        " over every gain crossover; delay margin: ", Math("min_k \"PM\"_k slash omega_k"), " (0 when ",
        Math("|L(j oo)| gt.eq 1"), "). Disk margins (Seiler, Packard and Gahinet 2020) for the skews ",
        Math("sigma in {" + ", ".join(f"{sg:g}" for sg in settings.sigmas) + "}"),
        ": one loop at a time, all channels at once (an independent disk factor in every channel, ",
        Math("alpha = 1 slash sup_omega mu(S + (sigma - 1) / 2 I)"), ", from an upper bound on ", Math("mu"),
        ", so a lower bound on the margin, with the upper bound beside it in the JSON), and plant input and output at "
        "once (3 + 6 factors). Frequency grid: ", Math(str(settings.frequency.points)), " points from ",
        Math(mnum(settings.frequency.min, 2)), " to ", Math(f"{mnum(settings.frequency.max, 2)} \"rad/s\""),
        " plus ", Math("omega = 0"), " and ", Math("omega = oo"), " and the neighbours of every lightly damped pole; "
        "each worst frequency is refined beyond the grid."))
    if result.nominal.stable and result.nominal_models is not None:
        _render_nominal(doc, result, result.nominal_models)
    else:
        doc.heading("Nominal operating point")
        doc.paragraph(f"{result.nominal.status}: {result.nominal.diagnosis}")
    _render_sweeps(doc, result)
    for m in result.maps:
        doc.page_break()
        doc.heading(f"Map: {m.name}")
        if m.description:
            doc.paragraph(m.description)
        doc.figure(figure_svg(figs.envelope_map(m, th)),
                   rich("The reduced margins over ", _param(m.x_parameter), " × ", _param(m.y_parameter),
                        ". Look for the red contour, the threshold: the cells on its bright side meet it; o marks a "
                        "point inside the envelope, x one without margins (trim failed, unstable or marginal)."))
    if result.alternatives:
        _render_alternatives(doc, result)
    doc.heading("Envelope")
    doc.paragraph(rich("A point is in the envelope when it trims, is nominally stable and meets every threshold: ",
                       *_thresholds_text(th), "."))
    rows = []
    for sw in result.sweeps:
        pts = sw.points
        env = "; ".join(f"[{fmt(a, 4)}, {fmt(b, 4)}]" for a, b in sw.envelope) or "none"
        rows.append([sw.name, len(pts), sum(p.in_envelope for p in pts), env, _most_failing(pts)])
    for m in result.maps:
        inside = [f"({fmt(p.x, 4)}, {fmt(p.y, 4)})" for p in m.points if p.in_envelope]
        rows.append([m.name, len(m.points), m.inside, "; ".join(inside[:8]) or "none", _most_failing(m.points)])
    doc.table(["sweep", "points", "inside", "envelope", "most often failing (points)"], rows,
              caption="The envelope per sweep", align=["left", "right", "right", "left", "left"])
    doc.heading("Provenance")
    prov = result.provenance
    pairs = [("project version", prov.project_version), ("git commit", prov.git_commit), ("python", prov.python),
             ("study file", study.source), ("config sha256", prov.config_sha256),
             ("operating points", study.n_points)]
    pairs += [(k, v) for k, v in sorted(prov.packages.items())]
    doc.key_values(pairs, caption="Provenance")
    return doc.write_pdf(path)


def _render_nominal(doc: Document, result: MarginsResult, models: NominalModels) -> None:
    nom = result.nominal
    sigmas = result.settings.sigmas
    omega = result.settings.frequency.omega
    doc.heading("Nominal operating point")
    t = nom.trim
    pt = nom.plant_trim
    pc = nom.pole_check
    doc.key_values([
        ("reference [pitch, yaw, roll] [deg]", str(list(nom.reference_deg))),
        ("plant alone at rest: residual, u",
         f"{fmt(pt.residual_inf, 3)}, [" + ", ".join(fmt(v, 5) for v in pt.u) + "]"
         if pt is not None and pt.status == "trimmed" else (pt.diagnosis if pt is not None else "-")),
        ("trim method", t.method), ("trim residual ||f||_inf", t.residual_inf), ("tolerance", t.tol),
        ("trim notes", "; ".join(t.notes) or "-"),
        ("u at trim", "[" + ", ".join(fmt(v, 5) for v in t.u) + "]"),
        ("dg/du at trim", "[" + ", ".join(fmt(v, 5) for v in t.dg_du) + "]"),
        ("closed-loop poles", nom.n_poles), ("largest real part [1/s]", nom.max_real_pole),
        ("pole check input (max rel. error, clustered)",
         f"{fmt(pc.input.max_error, 2)}, {fmt(pc.input.max_cluster_error, 2)}"),
        ("pole check output (max rel. error, clustered)",
         f"{fmt(pc.output.max_error, 2)}, {fmt(pc.output.max_cluster_error, 2)}"),
    ], caption="Trim and linearisation at the nominal point")
    doc.figure(figure_svg(figs.pole_map(models.poles())), "Closed-loop poles at the nominal point (right: near the imaginary axis).")
    heads = ["channel", "GM up [dB]", "at [rad/s]", "GM down [dB]", "at [rad/s]", "PM [deg]", "at [rad/s]",
             "DM [ms]", "at [rad/s]", "crossovers"]
    doc.table(heads, _classical_rows(nom.input), caption="Loop-at-a-time classical margins at the plant input")
    doc.table(heads, _classical_rows(nom.output), caption="Loop-at-a-time classical margins at the plant output")
    rows = []
    for side, rec in (("input", nom.input), ("output", nom.output)):
        u = rec.uniform_gain
        rows.append([f"plant {side}", u.k_lower, u.k_lower_db, u.k_upper, u.k_upper_db, u.searched_to])
    doc.table(["one gain on every channel", "k lower", "[dB]", "k upper", "[dB]", "searched to"], rows,
              caption="Gain range of k L (all channels scaled together; stable for k between the limits)")
    dheads = ["sigma", "loop", "alpha", "gain min [dB]", "gain max [dB]", "phase [deg]", "at [rad/s]"]
    doc.table(dheads, _disk_rows(nom.input, sigmas), caption="Disk margins at the plant input")
    doc.table(dheads, _disk_rows(nom.output, sigmas), caption="Disk margins at the plant output")
    rows = []
    for sigma in sigmas:
        m = nom.input_output[sigma_key(sigma)]
        rows.append([f"{sigma:g}", m.alpha, m.alpha_upper, m.gain_margin_min_db, m.gain_margin_max_db,
                     m.phase_margin_deg, m.frequency])
    doc.table(["sigma", "alpha (lower bound)", "alpha upper bound", "gain min [dB]", "gain max [dB]", "phase [deg]",
               "at [rad/s]"], rows, caption="Disk margins for simultaneous perturbations at plant input and output")
    L_i, L_o = models.loops()
    doc.figure(figure_svg(figs.bode(L_i, INPUT_CHANNELS, omega, "plant input")),
               "Bode plots of the loop-at-a-time loops at the plant input (others closed).")
    doc.figure(figure_svg(figs.bode(L_o, OUTPUT_CHANNELS, omega, "plant output")),
               "Bode plots of the loop-at-a-time loops at the plant output (others closed).")
    alpha_th = result.thresholds.disk_alpha
    doc.figure(figure_svg(figs.nyquist(L_i, L_o, omega, alpha_th)),
               "Nyquist plots of the loop-at-a-time loops near -1. The shaded disk is the region a loop must avoid "
               "for a balanced disk margin of the threshold alpha" + (f" = {alpha_th:g}" if alpha_th else "") + ".")
    doc.figure(figure_svg(figs.sigma_plots(L_i, L_o, omega)),
               "Singular values of S and T at the plant input and output.")
    doc.figure(figure_svg(figs.disk_margin_curves(models, nom, omega, alpha_th)),
               "Balanced disk margin at each frequency (1/mu of the perturbed channels' matrix). Look at the dip: "
               "the frequency where it is deepest is where the loop is weakest, and the dots are the refined margins "
               "of the tables above; below the dashed threshold line the loop fails the disk criterion.")


def _render_sweeps(doc: Document, result: MarginsResult) -> None:
    th = result.thresholds
    for sw in result.sweeps:
        doc.page_break()
        doc.heading(f"Sweep: {sw.name}")
        if sw.description:
            doc.paragraph(sw.description)
        slope_axis = sw.abscissa != "value"
        xlabel = figs.axis_label(sw.parameter) if not slope_axis else r"$\partial g / \partial u$ at trim (least over the axes)"
        doc.figure(figure_svg(figs.sweep_margins(sw, th, xlabel)),
                   rich("The reduced margins against ", _param(sw.parameter) if not slope_axis else
                        Math("partial g slash partial u"),
                        ". Look for where a line crosses its dashed threshold: the shaded spans meet every threshold, "
                        "x marks a point without margins (trim failed, unstable or marginal)."))
        slope = sw.abscissa != "value"
        keys = ("gain_margin_db_input", "gain_margin_db_output", "phase_margin_deg_input", "delay_margin_s_input",
                "disk_alpha_multi_input", "disk_alpha_multi_output", "disk_alpha_input_output")
        rows = []
        for p in sw.points:
            w = p.worst
            rows.append([fmt(p.value, 4)] + ([fmt(p.x, 4)] if slope else []) + [p.status]
                        + [display_value(k, w[k]) for k in keys] + ["yes" if p.in_envelope else "no"])
        doc.table([sw.name] + (["dg/du at trim"] if slope else []) + ["status"] + [_label(k) for k in keys]
                  + ["envelope"], rows, caption=f"Sweep {sw.name}: reduced margins (the JSON holds every channel)")
        bad = [p for p in sw.points if not p.stable]
        for p in bad[:3]:
            doc.paragraph(f"{sw.parameter} = {fmt(p.value, 4)}: {p.status}: {p.diagnosis}")
        fallback = [p for p in sw.points if p.trim is not None and p.trim.method != "find_operating_point"]
        for p in fallback[:3]:
            doc.paragraph(f"{sw.parameter} = {fmt(p.value, 4)}: trimmed by the fallback "
                          f"({p.trim.method}): " + "; ".join(p.trim.notes))


def _render_alternatives(doc: Document, result: MarginsResult) -> None:
    """The base controller and each alternative at the nominal attitude, side by side (one column each)."""
    doc.page_break()
    doc.heading("Other controllers at the nominal point")
    for a in result.alternatives:
        if a.description:
            doc.paragraph(f"{a.name}: {a.description}")
    recs = [("base", result.nominal)] + [(a.name, a.record) for a in result.alternatives]

    def mode(rec: PointRecord) -> Any:
        wm = rec.worst_mode
        if wm is not None and wm.blocks:
            return rich(Math(f"{mnum(wm.pole_real, 3)} plus.minus {mnum(wm.pole_imag, 3)} j"),
                        f" ({wm.ranked_blocks()[0][0]})")
        return "no single mode" if wm is not None else "-"

    rows = [["status"] + [r.status for _, r in recs]]
    rows += [[_label(k)] + [display_value(k, r.worst[k]) for _, r in recs] for k in WORST_KEYS]
    rows.append(["criteria met"] + [f"{r.n_met} of {len(r.criteria)}" if r.criteria else "-" for _, r in recs])
    rows.append(["mode at the worst frequency"] + [mode(r) for _, r in recs])
    rows.append(["frozen states removed"] + [len(r.frozen_states) for _, r in recs])
    doc.table(["reduced margin"] + [n for n, _ in recs], rows,
              caption="Each controller at the nominal attitude (base: the study's [base] scenario)")
