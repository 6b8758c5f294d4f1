"""The PDF report of the margins study: findings computed from the result, the nominal point, sweeps, maps, envelope.

Every sentence with a number is built from the study's result
(:func:`kkv_analysis.studies.margins.study.run`); nothing here is typed in by
hand. The figures are in :mod:`.figures`.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from ...linear.operating_point import (
    INPUT_CHANNELS,
    OUTPUT_CHANNELS,
    WORST_KEYS,
    sigma_key,
)
from ...report import Document, figure_svg, fmt
from ...report.typst_doc import Math, mnum, rich
from . import figures as figs
from ..claims import CLAIMS
from ..reconstructions import RECONSTRUCTIONS
from .result import (
    AMPLITUDE_PARAMETER,
    FrequencyCheck,
    LoopMargins,
    MarginsResult,
    NominalModels,
    PointRecord,
    SweepResult,
    Thresholds,
    display_value,
    point_entries,
)
from ..common import engine_row, parameter_rows, parameter_words, rich_symbols

__all__ = ["render"]


def _classical_rows(rec: LoopMargins) -> list[list[Any]]:
    rows = []
    for ch, c in zip(rec.channels, rec.classical):
        rows.append([
            _channel(ch), _db_text(c.gain_margin_upper), c.gain_margin_upper_frequency, _db_text(c.gain_margin_lower),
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
            rows.append([f"{sigma:g}", _channel(ch), m.alpha, m.gain_margin_min_db, m.gain_margin_max_db,
                         m.phase_margin_deg, m.frequency])
        m = d.multi_loop
        rows.append([f"{sigma:g}", "all channels at once (multi-loop)", m.alpha, m.gain_margin_min_db,
                     m.gain_margin_max_db, m.phase_margin_deg, m.frequency])
    return rows


#: The loop channels as math, in the order of the linear layer's INPUT_CHANNELS and OUTPUT_CHANNELS.
_CHANNEL_MATH = dict(zip(INPUT_CHANNELS, (rich(Math("u_1"), " (pitch axis)"), rich(Math("u_2"), " (yaw axis)"),
                                          rich(Math("u_3"), " (roll axis)")))) | dict(zip(OUTPUT_CHANNELS, (
    rich(Math("xi_1 = theta"), " (pitch)"), rich(Math("xi_2 = psi"), " (yaw)"), rich(Math("xi_3 = gamma"), " (roll)"),
    Math("omega_z"), Math("omega_y"), Math("omega_x"))))


def _channel(label: str) -> Any:
    return _CHANNEL_MATH.get(label, label)


#: Closed-loop state names (block prefix and signal) as the paper's symbols; the index is the component.
_STATE_MATH = {
    "plant_xi": "xi", "plant_omega": "omega", "plant_eta": "eta", "observer_omega_hat": "hat(omega)",
    "observer_p2": "p_2", "controller_dG": "Delta hat(G)", "controller_theta": "hat(Theta)",
    "controller_beta1_f": "beta_(1,f)", "controller_beta2_f": "beta_(2,f)", "controller_e0": "e_0",
    "controller_r": "r", "controller_u": "u", "reference_xr": "x_r", "reference_xr_dot": "dot(x)_r",
}
_AXES = {"omega": ("z", "y", "x"), "hat(omega)": ("z", "y", "x")}


def _state(name: str) -> Any:
    """A state name (``observer_omega_hat[0]``, ``controller_dG[0,1]``) as math (``hat(omega)_z``), else as it is."""
    import re

    m = re.fullmatch(r"([A-Za-z0-9_]+)\[([0-9, ]+)\]", name)
    base, idx = (m.group(1), [int(i) for i in m.group(2).split(",")]) if m else (name, [])
    sym = _STATE_MATH.get(base)
    if sym is None:
        return name
    if not idx:
        return Math(sym)
    if len(idx) == 1 and sym in _AXES and idx[0] < 3:
        sub = _AXES[sym][idx[0]]
    else:
        sub = ",".join(str(i + 1) for i in idx)
    if "_" in sym:  # p_2[0] -> p_(2,1): the component joins the symbol's own subscript
        head, tail = sym.split("_", 1)
        return Math(f"{head}_({tail.strip('()')},{sub})")
    return Math(f"{sym}_({sub})")


#: How a point was trimmed, in words (the linear layer's method names).
_TRIM_METHOD = {"find_operating_point": "root finding from the reference",
                "simulate+refine": "simulated to steady state, then root finding (fallback)"}


def _trim_method(method: str) -> str:
    return _TRIM_METHOD.get(method, method)


def _status(status: str) -> str:
    """A point's status in words (``trim_failed`` -> ``trim failed``)."""
    return status.replace("_", " ")


#: Swept parameters as the paper's symbols (a key not listed is shown as it is written in the study file).
PARAMETER_MATH = {
    "reference.pitch_deg": ("theta", " degree"), "reference.yaw_deg": ("psi", " degree"),
    "reference.roll_deg": ("gamma", " degree"), "controller.k_xi": ("k_xi", ""), "controller.k_omega": ("k_omega", ""),
    "controller.k_3": ("k_3", ""), "observer.k_d": ("k_d", ""), "actuator.a": ("a", ""),
    AMPLITUDE_PARAMETER: ("A", ' "rad/s"'), "observer.sign_smoothing": ("epsilon_s", ' "rad/s"'),
}


def _param(key: str) -> Any:
    """A swept parameter as math (``k_d``), or its key as plain text."""
    return Math(PARAMETER_MATH[key][0]) if key in PARAMETER_MATH else rich_symbols(parameter_words(key))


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
        out.append(f"Nominal point {list(nom.reference_deg)} deg: {_status(nom.status)}: {nom.diagnosis}")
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
        Math(f"||f||_oo = {mnum(nom.trim.residual_inf, 3)}"), f" ({_trim_method(nom.trim.method)}); stable, largest pole "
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
        blocks: list[Any] = []
        for b, v in wm.ranked_blocks()[:3]:
            blocks += [f"{b} ", Math(f"{mnum(100 * v, 3)} %"), ", "]
        states: list[Any] = []
        for name in wm.ranked_states()[:3]:
            states += [_state(name), ", "]
        out.append(rich(
            "The input-output disk margin is set at ", Math(f"omega = {mnum(wm.frequency, 4)} \"rad/s\""),
            ", next to the closed-loop pole pair ", Math(f"{mnum(wm.pole_real, 4)} plus.minus {mnum(wm.pole_imag, 4)} j"),
            " (damping ratio ", Math(f"zeta = {mnum(wm.damping, 3)}"), "); its participation factors lie in ",
            *blocks[:-1], " (states ", *states[:-1], ")."))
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
            out.append(f"Alternative '{alt.name}' at the nominal point: {_status(r.status)}: {r.diagnosis}")
            continue
        wa = r.worst
        out.append(rich(
            f"Alternative '{alt.name}' at the nominal point: ",
            _quantity("gain_margin_db_input", wa.gain_margin_db_input), f" (base {fmt(w.gain_margin_db_input, 3)}), ",
            _quantity("phase_margin_deg_input", wa.phase_margin_deg_input),
            f" (base {fmt(w.phase_margin_deg_input, 3)}), ", _alpha(wa.disk_alpha_multi_input, "i,m"),
            f" (base {fmt(w.disk_alpha_multi_input, 3)}), ", _alpha(wa.disk_alpha_input_output, "i o"),
            f" (base {fmt(w.disk_alpha_input_output, 3)}); fails {len(r.failing)} of {len(r.criteria)} criteria"
            + ":", *_symbols(list(r.failing)), ".",
            *(rich(f" {len(r.frozen_states)} controller states do not move in this law (constants, e.g. ",
                   _state(r.frozen_states[0]), ") and were removed from its linearisation.") if r.frozen_states else [])))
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
            text += [f"{len(bad)} point(s) without margins ({', '.join(sorted({_status(p.status) for p in bad}))}); "]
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
_UNIT_HEADER = {"dB": " [dB]", "ms": " [ms]", "degree": " [deg]", "rad/s": " [rad/s]", "": ""}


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
        return rich("At the nominal attitude ", where, f" the linearised loop is {_status(nom.status)}: {nom.diagnosis}")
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
    out = out + ["."] + _slowest(result) + _qualification(result)
    nl = _nonlinear_delay_text(result)
    return out + ([" "] + nl if nl else [])


def _slowest(result: MarginsResult) -> list[Any]:
    """The slowest closed-loop pole at the nominal point as a time constant, read against the run's horizon."""
    nom = result.nominal
    if nom.max_real_pole is None or not nom.max_real_pole < 0:
        return []
    tau = -1.0 / nom.max_real_pole
    horizon = result.base_scenario.get("t_final") if result.base_scenario else None
    text = rich(" The loop's slowest closed-loop pole has real part ", Math(f"{mnum(nom.max_real_pole, 3)} \"1/s\""),
                ": a time constant of ", Math(f"{mnum(tau, 3)} \"s\""))
    if isinstance(horizon, (int, float)) and horizon > 0:
        left = math.exp(-horizon / tau)
        text += rich(f", {'longer' if tau > horizon else 'shorter'} than the {fmt(horizon, 3)} s horizon of the "
                     f"paper's runs (that mode keeps {fmt(100 * left, 2)} % of its size at the end)")
    return text + ["."]


def _qualification(result: MarginsResult) -> list[Any]:
    """What the verdict rests on, and how it moves with the observer choices (the observer sweeps)."""
    from .result import OBSERVER_SWEEPS, rests_on

    text: list[Any] = [" These margins rest on " + rests_on(result) + "."]
    n_crit = len(result.nominal.criteria or ())
    for sw in result.sweeps:
        if sw.parameter not in OBSERVER_SWEEPS or not sw.points:
            continue
        name, unit = OBSERVER_SWEEPS[sw.parameter]
        met = [p.n_met if p.stable else 0 for p in sw.points]
        text += rich(f" With {name} from ", Math(mnum(sw.points[0].value, 2)), " to ",
                     Math(mnum(sw.points[-1].value, 2)), f"{unit}, the criteria met at the nominal attitude range from "
                     f"{min(met)} to {max(met)} of {n_crit}.")
    return rich(*text)


def _verdict_rows(result: MarginsResult) -> list[list[Any]]:
    nom, th = result.nominal, result.thresholds
    rows = []
    crit = {c.margin: c.holds for c in nom.criteria or ()}
    for key in WORST_KEYS:
        text, _, _ = CRITERIA_TEXT[key]
        value = nom.worst[key]
        verdict = "no margins" if value is None else ("meets" if crit.get(key) else "fails") if key in crit else "—"
        rows.append([text, "—" if value is None else _quantity(key, value), _threshold(key, th), verdict])
    nl = result.nonlinear_delay
    if nl is not None:
        t = th.of("delay_margin_s_input")
        verdict = "—" if t is None else "meets" if nl.holds_at_s >= t else "fails"
        rows.append(["delay margin of the nonlinear loop, every input delayed at once (simulated)",
                     _nonlinear_delay_bracket(nl), _threshold("delay_margin_s_input", th), verdict])
    sp = result.largest_sample_period
    if sp is not None:  # no threshold of its own: set beside the linear estimate 2 tau_m
        rows.append(["largest sample period of the observer and the law (simulated)",
                     _nonlinear_delay_bracket(sp, "T_max"),
                     rich("linear estimate ", Math(f"2 tau_m = {mnum(1e3 * sp.linear_s, 3)} \"ms\"")),
                     "estimate within 20 %" if sp.describes else "estimate off by > 20 %"])
    return rows


def _nonlinear_delay_bracket(nl, symbol: str = "DM_nl") -> Math:
    """``DM_nl in [a, b] ms`` (or ``> a ms`` when the loop held up to the search's end); ``symbol``: the name."""
    name = "_".join(f"\"{part}\"" for part in symbol.split("_"))
    if nl.fails_at_s is None:
        return Math(f"{name} > {mnum(1e3 * nl.holds_at_s, 3)} \"ms\"")
    return Math(f"{name} in [{mnum(1e3 * nl.holds_at_s, 3)}, {mnum(1e3 * nl.fails_at_s, 3)}] \"ms\"")


def _nonlinear_delay_text(result: MarginsResult) -> list[Any]:
    """The nonlinear delay margin against the linear one, with how it was measured (rich text)."""
    nl = result.nonlinear_delay
    if nl is None:
        return []
    return rich(
        "With a true transport delay on all three control inputs at once, started ", Math(f"{mnum(nl.offset_deg, 2)} degree"),
        f" off the nominal trim on every axis and run for {fmt(nl.horizon_s, 3)} s, {nl.sentence} (bisection of ",
        Math(f"[0, {mnum(1e3 * nl.upper_s, 3)}] \"ms\""), " to ", Math(f"{mnum(1e3 * nl.tolerance_s, 2)} \"ms\""),
        f" in {nl.evaluations} runs; at the bracket's upper end {_lower_first(nl.failure) or 'nothing failed'}; the "
        "linear margin is the worst single channel broken at the plant input). ")


def _sample_period_text(result: MarginsResult) -> list[Any]:
    """The largest sample period of the observer and the law against its linear estimate ``2 tau_m`` (rich text)."""
    sp = result.largest_sample_period
    if sp is None:
        return []
    return rich(
        "With the observer and the law run on a flight computer's clock instead of the delay (advanced by forward "
        "Euler at every sample instant, the command held in between, the plant continuous), from the same start ",
        Math(f"{mnum(sp.offset_deg, 2)} degree"), f" off the nominal trim over {fmt(sp.horizon_s, 3)} s, ",
        sp.sentence, " (bisection of ", Math(f"[0, {mnum(1e3 * sp.upper_s, 3)}] \"ms\""), " to ",
        Math(f"{mnum(1e3 * sp.tolerance_s, 2)} \"ms\""), f" in {sp.evaluations} runs; at the bracket's upper end "
        f"{_lower_first(sp.failure) or 'nothing failed'}). The estimate ", Math("T_max approx 2 tau_m"),
        " is an approximation: a hold delays the command by half a period on average, and the forward-Euler step "
        "adds a lag of its own.")


def _lower_first(text: str) -> str:
    return text[:1].lower() + text[1:] if text else text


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
        Math(mnum(min(xs), 4)), " to ", Math(mnum(max(xs), 4)), "; every reduced margin varies by at most ",
        Math(f"{mnum(100 * spread, 3)} %"), " (relative). When the controller's model of ", Math("g"), " is the plant's, law (61) "
        "divides by the same slope, so it cancels in the linearised loop; a slope that differs from the model's is a "
        "gain at the plant input, bounded by the input gain margins above.")


def _most_failing(points: tuple[PointRecord, ...], top: int = 3) -> str:
    """The criteria failed by most points, with their counts, e.g. ``"GM input [dB] (12), ..."``."""
    fails = Counter(k for p in points for k in p.failing)
    return rich(*[x for k, n in fails.most_common(top) for x in (Math(CRITERIA_TEXT[k][1]), f" ({n}), ")][:-1],
                f" ({fails.most_common(top)[-1][1]})") if fails else "—"


def render(result: MarginsResult, path: str | Path) -> Path:
    """Write the margins report (PDF) to ``path``: from the result alone (the nominal figures from its
    :class:`~.result.NominalModels`), so a result loaded from its JSON renders to the same bytes."""
    study, settings, th = result.study, result.settings, result.thresholds
    doc = Document(study.title, subtitle="kkv-analysis margins study" + (" (quick smoke run)" if study.quick else ""))
    doc.callout(_headline(result))
    doc.table(["criterion at the nominal point", "measured", "threshold", "verdict"], _verdict_rows(result),
              caption=rich("The nominal point against the study's thresholds (balanced disk margins, ", Math("sigma = 0"),
                           "); a verdict of \"fails\" means the margin is below its threshold"),
              align=["left", "right", "right", "left"])
    (finding,) = result.findings()
    claim = next(c for c in CLAIMS if c.id == finding.claim_id)
    doc.paragraph(f"The paper's claim \u201c{claim.words}\u201d ({claim.source}): "
                  f"{finding.verdict}{(' ' + finding.scope) if finding.scope else ''} (the rule is in the Method "
                  f"section). {finding.summary}")
    if result.largest_sample_period is not None:
        doc.paragraph(_sample_period_text(result))
    if result.frequency_check is not None:
        doc.paragraph(_frequency_check_text(result.frequency_check))
    doc.page_break()
    doc.outline()
    doc.page_break()
    doc.heading("Findings")
    doc.bullets(_findings(result))
    if result.nominal.stable and result.nominal_models is not None:
        _render_nominal(doc, result, result.nominal_models)
        if result.frequency_check is not None:
            _render_frequency_check(doc, result.frequency_check, result.nominal_models)
    else:
        doc.heading("Nominal operating point")
        doc.paragraph(f"{_status(result.nominal.status)}: {result.nominal.diagnosis}")
    _render_sweeps(doc, result)
    for m in result.maps:
        doc.page_break()
        doc.heading(f"Map: {m.name}")
        if m.description:
            doc.paragraph(m.description)
        doc.figure(figure_svg(figs.envelope_map(m, th)), _map_caption(m, th))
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
    doc.heading("Method")
    doc.paragraph(rich(
        "Each operating point is a constant reference attitude with the time-varying terms frozen (reference "
        "amplitude 0, disturbance '" + settings.disturbance + "', ", Math("c_xi = 0"), "). The trim solves ",
        Math("f(x) = 0"), " for the whole interconnect with python-control's operating-point solver (fallback: simulate to "
        "steady state, then refine); a residual not below ", Math(mnum(settings.trim_tol, 2)), " is an error, not a "
        "result. python-control's linearisation with forward steps ", Math(f"h = {mnum(settings.eps, 2)}"), " and ", Math("4 h"),
        ", extrapolated in ", Math("sqrt(h)"), " so that the observer's square-root term ",
        Math("k_(p 1) |e|^(1 slash 2) tanh(e slash epsilon_s)"), " gets its exact derivative 0 at ", Math("e = 0"),
        " (it behaves as ", Math("|e|^(1 slash 2) e slash epsilon_s"), " there; the root ", Math("|e|^(1 slash 2)"),
        " alone has no finite derivative at 0), gives the plant ", Math("P: u -> (xi, omega)"), " and the "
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
    doc.paragraph(rich(
        "The verdict on the paper's claim (page 1) follows from the nominal point and the envelope, each criterion "
        "being ", Math("\"margin\" gt.eq \"threshold\""), ": not checkable when the nominal point does not trim or "
        "is marginally stable (its linearisation cannot decide); refuted when its linearisation is unstable; not "
        "supported when it is stable but fails a criterion; supported when every criterion holds at the nominal point "
        "and at every operating point of the sweeps and maps; supported only in the envelope when every criterion "
        "holds at the nominal point but not at every other point."))
    _render_configuration(doc, result)
    doc.heading("Reconstructions and deviations from the paper")
    doc.paragraph("The paper has no linear analysis; what this study adds to the simulation model, and the "
                  "reconstructions it shares with the simulation studies:")
    doc.bullets(LINEAR_DEVIATIONS + RECONSTRUCTIONS)
    doc.heading("Provenance")
    prov = result.provenance
    pairs = [("project version", prov.project_version), ("git commit", prov.git_commit), ("python", prov.python),
             ("study file", study.source), ("config sha256", prov.config_sha256),
             ("operating points", study.n_points), engine_row(prov)]
    pairs.append(("packages", ", ".join(f"{k} {v}" for k, v in sorted(prov.packages.items()))))
    doc.key_values(pairs, caption="Provenance")
    return doc.write_pdf(path)


#: What the linear analysis decides where the paper says nothing (the margins study's own deviations).
LINEAR_DEVIATIONS: list[Any] = [
    rich("The paper gives no margins and no thresholds: the thresholds (gain 6 dB, phase 45°, delay 5 ms, disk ",
         Math("alpha = 0.5"), ") are the conventional ones of flight-control practice, ours."),
    rich("An operating point freezes the time-varying terms: a constant reference attitude, the disturbance at its "
         "bias (or zero), ", Math("c_xi = 0"), "; the margins hold for small perturbations about that point only."),
    rich("The observer's ", Math("|e|^(1 slash 2)"), " term has no derivative at ", Math("e = 0"), "; the "
         "linearisation takes its limit 0 (forward steps extrapolated in ", Math("sqrt(h)"), "), and the "
         "observer-amplitude sweep replaces it by its describing function to show margins at finite amplitudes."),
    "The loop is broken at the plant input (the three control channels) and at the plant output (the six "
    "measured states), in negative feedback.",
]


def _render_configuration(doc: Document, result: MarginsResult) -> None:
    """The study's settings and the base scenario of every operating point."""
    from ...parameters import describe
    from ...scenario import scenario_from_mapping

    st = result.settings
    doc.heading("Configuration")
    doc.key_values([
        ("nominal attitude [pitch, yaw, roll]", rich(Math(", ".join(mnum(x, 4) for x in st.nominal_deg)), " °")),
        ("disturbance at trim", st.disturbance),
        ("trim tolerance", Math(mnum(st.trim_tol, 2))),
        ("disk-margin skews", Math(", ".join(mnum(x, 3) for x in st.sigmas))),
        ("frequency grid", rich(Math(str(st.frequency.points)), " points from ", Math(mnum(st.frequency.min, 2)),
                                " to ", Math(mnum(st.frequency.max, 2)), " rad/s")),
        ("linearisation step", Math(mnum(st.eps, 2))),
        ("worst frequencies refined", "yes" if st.refine else "no"),
    ], caption="How every operating point was analysed")
    if result.base_scenario:
        rows = parameter_rows(scenario_from_mapping(result.base_scenario, source="result"))
        doc.paragraph("The base scenario of every operating point (the sweeps and maps change one or two of its "
                      "parameters), with units and the paper's equations (each parameter's key in the study file is "
                      "listed by the command kkv describe):")
        doc.table(["parameter", "value", "unit"], rows, caption="Base scenario", align="left",
                  widths=["1fr", "auto", "auto"])


def _render_nominal(doc: Document, result: MarginsResult, models: NominalModels) -> None:
    nom = result.nominal
    sigmas = result.settings.sigmas
    omega = result.settings.frequency.omega
    doc.heading("Nominal operating point")
    t = nom.trim
    pt = nom.plant_trim
    pc = nom.pole_check
    def vec(v: tuple[float, ...]) -> Math:
        return Math("(" + ", ".join(mnum(x, 5) for x in v) + ")")

    ref = nom.reference_deg
    pairs: list[tuple[Any, Any]] = [
        (rich("reference attitude ", Math("(theta, psi, gamma)")),
         Math(f"({mnum(ref[0], 4)}, {mnum(ref[1], 4)}, {mnum(ref[2], 4)}) degree")),
        (rich("plant alone at rest: residual ", Math("||f||_oo"), ", ", Math("u")),
         rich(Math(mnum(pt.residual_inf, 3)), ", ", vec(pt.u))
         if pt is not None and pt.status == "trimmed" else (pt.diagnosis if pt is not None else "—")),
        ("trim method", _trim_method(t.method)), (rich("trim residual ", Math("||f||_oo")), Math(mnum(t.residual_inf, 3))),
        ("tolerance", Math(mnum(t.tol, 3))),
        (rich(Math("u"), " at trim"), vec(t.u)),
        (rich(Math("partial g slash partial u"), " at trim"), vec(t.dg_du)),
        ("closed-loop poles", nom.n_poles), ("largest real part [1/s]", Math(mnum(nom.max_real_pole, 4))),
        ("pole check, plant input: largest relative error (clustered poles)",
         rich(Math(mnum(pc.input.max_error, 2)), " (", Math(mnum(pc.input.max_cluster_error, 2)), ")")),
        ("pole check, plant output: largest relative error (clustered poles)",
         rich(Math(mnum(pc.output.max_error, 2)), " (", Math(mnum(pc.output.max_cluster_error, 2)), ")")),
    ]
    if t.method != "find_operating_point":
        pairs.insert(5, ("trim notes", "; ".join(t.notes) or "—"))
    doc.key_values(pairs, caption="Trim and linearisation at the nominal point")
    doc.figure(figure_svg(figs.pole_map(models.poles())), "Closed-loop poles at the nominal point (right: near the imaginary axis).")
    at = rich("at ", Math("omega"))
    heads = ["channel", "GM up [dB]", at, "GM down [dB]", at, "PM [deg]", at, "DM [ms]", at, "crossovers"]
    signed = rich("; ", Math("omega"), " in rad/s. PM is signed: ", Math("180 degree + angle L(j omega_c)"),
                  " at the gain crossover ", Math("omega_c"), " where ", Math("|\"PM\"|"), " is least (a stable loop "
                  "can have a negative one, stable through its encirclements); the text and Table 1 give ",
                  Math("|\"PM\"|"), ". Cross-overs: the number of gain crossovers")
    doc.table(heads, _classical_rows(nom.input),
              caption=rich("Loop-at-a-time classical margins at the plant input", *signed))
    doc.table(heads, _classical_rows(nom.output),
              caption="Loop-at-a-time classical margins at the plant output (columns as in the table above)")
    rows = []
    for side, rec in (("input", nom.input), ("output", nom.output)):
        u = rec.uniform_gain
        rows.append([f"plant {side}", u.k_lower, u.k_lower_db, u.k_upper, u.k_upper_db, Math(mnum(u.searched_to, 3))])
    doc.table(["one gain on every channel", rich(Math("k"), " lower"), "[dB]", rich(Math("k"), " upper"), "[dB]",
               rich("searched to ", Math("k"))], rows,
              caption=rich("Gain range of ", Math("k L"), " (all channels scaled together; stable for ", Math("k"),
                           " between the limits)"))
    dheads = [Math("sigma"), "loop", Math("alpha"), "gain min [dB]", "gain max [dB]", "phase [deg]", "at [rad/s]"]
    doc.table(dheads, _disk_rows(nom.input, sigmas), caption="Disk margins at the plant input")
    doc.table(dheads, _disk_rows(nom.output, sigmas), caption="Disk margins at the plant output")
    rows = []
    for sigma in sigmas:
        m = nom.input_output[sigma_key(sigma)]
        rows.append([f"{sigma:g}", m.alpha, m.alpha_upper, m.gain_margin_min_db, m.gain_margin_max_db,
                     m.phase_margin_deg, m.frequency])
    doc.table([Math("sigma"), rich(Math("alpha"), " (lower bound)"), rich(Math("alpha"), " upper bound"),
               "gain min [dB]", "gain max [dB]", "phase [deg]", "at [rad/s]"], rows, caption="Disk margins for simultaneous perturbations at plant input and output")
    L_i, L_o = models.loops()
    doc.figure(figure_svg(figs.bode(L_i, INPUT_CHANNELS, omega, "plant input")),
               "Bode plots of the loop-at-a-time loops at the plant input (others closed).")
    doc.figure(figure_svg(figs.bode(L_o, OUTPUT_CHANNELS, omega, "plant output")),
               "Bode plots of the loop-at-a-time loops at the plant output (others closed).")
    alpha_th = result.thresholds.disk_alpha
    doc.figure(figure_svg(figs.nyquist(L_i, L_o, omega, alpha_th)),
               rich("Nyquist plots of the loop-at-a-time loops near ", Math("-1"), " (dotted: negative frequencies)."
                    + (" The shaded disk is the region a loop must avoid for a balanced disk margin of the threshold "
                       if alpha_th else ""), *([Math(f"alpha = {mnum(alpha_th, 3)}"), "."] if alpha_th else [])))
    doc.figure(figure_svg(figs.sigma_plots(L_i, L_o, omega)),
               rich("Singular values of ", Math("S"), " and ", Math("T"), " at the plant input and output. Look at "
                    "the peaks of ", Math("sigma_max (S)"), ": ", *_peak(nom.input, "plant input"), "; ",
                    *_peak(nom.output, "plant output"), " (a large ", Math("M_S"), " is a loop close to ",
                    Math("-1"), ")."))
    if models.norms is not None and models.norms.norms:
        _render_gang_of_four(doc, models, omega)
    doc.figure(figure_svg(figs.disk_margin_curves(models, nom, omega, alpha_th)),
               rich("Balanced disk margin at each frequency (", Math("1 slash mu"), " of the perturbed channels' "
                    "matrix). Look at the dip: the frequency where it is deepest is where the loop is weakest, and the "
                    "dots are the refined margins of the tables above; below the dashed threshold line the loop fails "
                    "the disk criterion."))


#: The gang of four's maps in typst math (name, definition, what it carries): the table's rows.
_GANG_ROWS = (
    ("S_i", "S_i = (I + K P)^(-1)", "disturbance at the plant input to the plant input"),
    ("T_i", "T_i = K P S_i", "the loop broken at the plant input, closed"),
    ("S_o", "S_o = (I + P K)^(-1)", "output disturbance to the output"),
    ("T_o", "T_o = P K S_o", "reference and sensor noise to the output"),
    ("PS", "P S_i = S_o P", "load disturbance at the plant input to the output"),
    ("KS", "K S_o = S_i K", "sensor noise to the control"),
)


def _render_gang_of_four(doc: Document, models: NominalModels, omega: np.ndarray) -> None:
    """The gang of four's H-infinity norms (computed as norms) and their singular-value curves."""
    g = models.norms
    rows = []
    for name, tex, meaning in _GANG_ROWS:
        n = g.norm(name)
        rows.append([Math(tex), meaning, Math(mnum(n.norm, 4)), Math(mnum(n.norm_db, 4)),
                     Math(mnum(n.peak_frequency, 5))])
    doc.table(["map", "carries", Math("||dot||_oo"), "[dB]", "peak at [rad/s]"], rows,
              caption=rich("The gang of four at the nominal point (", Math("u = -K y"), "): the ", Math("H_oo"),
                           " norms ", Math("sup_omega sigma_max"), " (gain factors and dB) computed as norms (SLICOT "
                           "AB13DD, relative accuracy ", Math(mnum(g.tol, 2)), "), not read off the grid"))
    worst = max(g.norms, key=lambda n: n.norm)
    name = next(tex.split(" = ")[0] for nm, tex, _ in _GANG_ROWS if nm == worst.name)
    doc.figure(figure_svg(figs.gang_of_four(models.plant(), -models.controller(), g, omega)),
               rich("Largest singular value of each map of the gang of four; the dots are the norms of the table "
                    "at their peak frequencies (a curve touching its dot: the norm and the curve agree). Look at "
                    "the largest, ", Math(f"||{name}||_oo = {mnum(worst.norm_db, 3)} \"dB\""),
                    " at ", Math(f"omega = {mnum(worst.peak_frequency, 3)} \"rad/s\""), "."))


def _sweep_caption(sw: SweepResult, slope_axis: bool) -> list[Any]:
    """What the sweep figure shows and what to look at; only the marks that are drawn are mentioned."""
    inside = sum(p.in_envelope for p in sw.points)
    bad = sum(not p.stable for p in sw.points)
    text = rich("The reduced margins against ", _param(sw.parameter) if not slope_axis else
                Math("partial g slash partial u"), ", with each threshold dashed. Look for where a line crosses its "
                "threshold")
    text += [": the shaded spans meet every threshold" if inside else
             f"; no point of the {len(sw.points)} meets every threshold (nothing shaded)"]
    if bad:
        text += [f"; x marks the {bad} point(s) without margins (trim failed, unstable or marginal)"]
    return text + ["."]


def _map_caption(m: Any, th: Thresholds) -> list[Any]:
    """What the map shows; the threshold contour, circles and crosses are mentioned only where they are drawn."""
    from .figures import _MAP_PANELS

    text = rich("The reduced margins over ", _param(m.x_parameter), " × ", _param(m.y_parameter),
                " (one cell per operating point, its value written in it; blue cells meet the threshold, red ones "
                "fail it, and the colour bar is marked at the threshold). ")
    crossed, below, above = [], [], []
    for key, _, th_key, _ in _MAP_PANELS:
        t = getattr(th, th_key)
        vals = [p.worst[key] for p in m.points if p.stable]
        if t is None or not vals:
            continue
        sym = Math(CRITERIA_TEXT[key][1])
        if min(vals) < t < max(vals) and len(m.x_values) > 1 and len(m.y_values) > 1:
            crossed.append(sym)
        elif max(vals) < t:
            below.append(sym)
        elif min(vals) >= t:
            above.append(sym)

    def names(syms: list[Any]) -> list[Any]:
        out: list[Any] = []
        for k, sym in enumerate(syms):
            out += ([", "] if 0 < k < len(syms) - 1 else [" and "] if k else []) + [sym]
        return out

    if crossed:
        text += ["The red contour is the threshold (panels of ", *names(crossed), "): the cells on its blue side meet it. "]
    if below:
        text += ["Every cell is below its threshold for ", *names(below), ". "]
    if above:
        text += ["Every cell meets its threshold for ", *names(above), ". "]
    inside = sum(p.in_envelope for p in m.points)
    bad = sum(not p.stable for p in m.points)
    text += [f"Circles mark the {inside} point(s) inside the envelope. " if inside else
             "No point is inside the envelope. "]
    if bad:
        text += [f"Crosses mark the {bad} point(s) without margins (trim failed, unstable or marginal)."]
    return text


def _peak(rec: LoopMargins, where: str) -> list[Any]:
    """``M_S = 35.2 dB at omega = 41 rad/s at the plant output`` (measured)."""
    db = 20.0 * math.log10(rec.peak_sigma_S) if rec.peak_sigma_S > 0 else -math.inf
    return rich(Math(f"M_S = {mnum(db, 3)} \"dB\""), " at ", Math(f"omega = {mnum(rec.peak_sigma_S_frequency, 3)} \"rad/s\""),
                f" at the {where}")


def _render_sweeps(doc: Document, result: MarginsResult) -> None:
    th = result.thresholds
    for sw in result.sweeps:
        doc.page_break()  # one sweep a page: its figure and table together, the heading never orphaned
        doc.heading(f"Sweep: {sw.name}")
        if sw.description:
            doc.paragraph(sw.description)
        slope_axis = sw.abscissa != "value"
        xlabel = figs.axis_label(sw.parameter) if not slope_axis else r"$\partial g / \partial u$ at trim (least over the axes)"
        doc.figure(figure_svg(figs.sweep_margins(sw, th, xlabel)), _sweep_caption(sw, slope_axis))
        slope = sw.abscissa != "value"
        keys = ("gain_margin_db_input", "gain_margin_db_output", "phase_margin_deg_input", "delay_margin_s_input",
                "disk_alpha_multi_input", "disk_alpha_multi_output", "disk_alpha_input_output")
        rows = []
        for p in sw.points:
            w = p.worst
            rows.append([Math(mnum(p.value, 4))] + ([Math(mnum(p.x, 4))] if slope else []) + [_status(p.status)]
                        + [display_value(k, w[k]) for k in keys] + ["yes" if p.in_envelope else "no"])
        first = (rich(Math(PARAMETER_MATH[sw.parameter][0]), _UNIT_HEADER.get(PARAMETER_MATH[sw.parameter][1].strip(
            ' "'), "")) if sw.parameter in PARAMETER_MATH else sw.parameter)
        doc.table([first] + ([rich(Math("partial g slash partial u"), " at trim")] if slope else []) + ["status"] + [_label(k) for k in keys]
                  + ["envelope"], rows, caption=f"Sweep '{sw.name}': reduced margins (the JSON holds every channel)",
                  align=["right"] * (2 if slope else 1) + ["left"] + ["right"] * len(keys) + ["left"])
        bad = [p for p in sw.points if not p.stable]
        for p in bad[:3]:
            doc.paragraph(rich(_param_value(sw.parameter, p.value), f": {_status(p.status)}: {p.diagnosis}"))
        fallback = [p for p in sw.points if p.trim is not None and p.trim.method != "find_operating_point"]
        for p in fallback[:3]:
            doc.paragraph(rich(_param_value(sw.parameter, p.value), f": {_trim_method(p.trim.method)}: "
                               + "; ".join(p.trim.notes)))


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

    rows = [["status"] + [_status(r.status) for _, r in recs]]
    rows += [[_label(k)] + [display_value(k, r.worst[k]) for _, r in recs] for k in WORST_KEYS]
    rows.append(["criteria met"] + [f"{r.n_met} of {len(r.criteria)}" if r.criteria else "-" for _, r in recs])
    rows.append(["mode at the worst frequency"] + [mode(r) for _, r in recs])
    rows.append(["frozen states removed"] + [len(r.frozen_states) for _, r in recs])
    doc.table(["reduced margin"] + [n for n, _ in recs], rows,
              caption="Each controller at the nominal attitude (base: the study's [base] scenario)")


# --------------------------------------------------------------------------- the frequency-response check

_POINT_WORDS = {"input": "the plant input", "output": "the measured attitude"}
_AXES = ("pitch", "yaw", "roll")


def _percent(v: float) -> Math:
    return Math(f"{mnum(100.0 * v, 3)} %")


def _frequency_check_text(fc: FrequencyCheck) -> list[Any]:
    """Page 1: the largest discrepancy of the simulated loop from the linear one, and whether the margins hold."""
    out = rich(
        "Frequency-response check at the nominal trim (sine runs of the nonlinear loop): with ",
        Math(f"{mnum(fc.input_amplitude, 2)}"), " on ", Math("u"), " and ",
        Math(f"{mnum(math.degrees(fc.output_amplitude_rad), 2)} degree"), " on the measured attitude, the loops at a "
        "time differ from the linearisation's by up to ",
        _percent(fc.max_relative_error), f" (at {_POINT_WORDS[fc.worst_point]}, {_AXES[fc.worst_channel]} axis, ",
        Math(f"omega = {mnum(fc.worst_omega, 3)} \"rad/s\""), "). ")
    if fc.describes:
        return out + rich("Within ", _percent(fc.describes_within), " everywhere: the linear margins describe the "
                          "loop at these frequencies.")
    parts = []
    for point in ("input", "output"):
        w = fc.worst_at(point)
        if w is None:
            continue
        ok = w[0] <= fc.describes_within
        parts += rich(f"at {_POINT_WORDS[point]} the largest is ", _percent(w[0]),
                      " (" + ("within" if ok else "beyond") + " ", _percent(fc.describes_within), "); ")
    return out + rich("The linear margins do not describe the loop everywhere: ", *parts,
                      "beyond it the response depends on the amplitude, so the linear margins hold there only for "
                      "smaller signals (section Frequency response of the nonlinear loop).")


def _render_frequency_check(doc: Document, fc: FrequencyCheck, models: NominalModels) -> None:
    """The frequency-response check: how it is measured, the figure, and the largest discrepancy per loop."""
    doc.heading("Frequency response of the nonlinear loop", level=2)
    doc.paragraph(rich(
        "The margins above are those of the loop linearised at the trim. To see whether they describe the loop "
        "itself, the nonlinear closed loop is simulated from the trim with a sine ", Math("w = a sin(omega t)"),
        " added on one channel at a time, either to the command on its way to the plant (", Math("u_p = u + w"),
        "; the observer still reads ", Math("u"), ") or to the attitude the controller measures (",
        Math("xi_m = xi + w"), "), one run per frequency (not a multisine, whose lines would mix in a nonlinear "
        "loop). After ", Math(f"{fc.settle_periods}"), " periods of transient the two signals on either side of "
        "the injection are fitted at the sine's frequency over ", Math(f"{fc.fit_periods}"), " whole periods, "
        "and the loop of that channel with the others closed is their ratio, ", Math("l_j = -U_j slash U_(p,j)"),
        " (or ", Math("-Xi_j slash Xi_(m,j)"), "). Each run starts on the linearised loop's periodic orbit, so "
        "only the nonlinear loop's difference from it has to settle. On linear plants this estimate equals the Bode "
        "data to ", Math("10^(-6)"), " (the project's tests)."))
    L_i, L_o = models.loops()
    doc.figure(figure_svg(figs.frequency_check(fc, L_i, L_o)),
               rich("Loops at a time of the nonlinear loop at the nominal trim, estimated from the sine runs (circles), "
                    "on the linearised loop's curves. Look at the circles that leave their curve: there the linear "
                    "loop, and the margins read off it, do not describe the loop at this amplitude (",
                    Math(f"a = {mnum(fc.input_amplitude, 2)}"), " at the plant input, ",
                    Math(f"{mnum(math.degrees(fc.output_amplitude_rad), 2)} degree"), " on the attitude)."))
    rows = []
    for lp in fc.loops:
        err = lp.relative_error()
        k = int(np.argmax(err))
        ratio = lp.estimate() / lp.linear()
        rows.append([_POINT_WORDS[lp.point], _AXES[lp.channel], _percent(float(err[k])),
                     Math(mnum(fc.omega[k], 3)),
                     Math(mnum(float(np.max(np.abs(20.0 * np.log10(np.abs(ratio))))), 2)),
                     Math(mnum(float(np.max(np.abs(np.degrees(np.angle(ratio))))), 2))])
    doc.table(["sine at", "axis", Math("max |l_\"est\" - l| slash |l|"), "at [rad/s]", "max gain error [dB]",
               "max phase error [deg]"], rows,
              caption=rich("The largest discrepancy of each estimated loop from the linearised one over the checked "
                           "frequencies (", Math(", ".join(mnum(w, 3) for w in fc.omega) + " \"rad/s\""), "); within ",
                           _percent(fc.describes_within), " (", Math("0.83 \"dB\""), ", ", Math("5.7 degree"),
                           ") the linear loop describes the nonlinear one"),
              align=["left", "left", "right", "right", "right", "right"])
    doc.paragraph(rich(
        "Why the plant input and the attitude differ: a sine at the plant input is a disturbance torque the "
        "observer must estimate, so it excites the observer's error ", Math("e"), ", and the observer's term ",
        Math("k_(p 1) |e|^(1 slash 2) tanh(e slash epsilon_s)"), " of (46) has slope 0 at ", Math("e = 0"),
        " (the linearisation's gain) but a describing-function gain that grows like ", Math("a^(1 slash 2)"),
        " with the amplitude; the project's tests measure the discrepancy shrinking by ", Math("sqrt(10)"),
        " per decade of amplitude at the plant input and by 100 per decade (a smooth nonlinearity) at the attitude, "
        "which the observer does not read."))
