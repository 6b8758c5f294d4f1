"""The paper-reproduction study's PDF report, drawn from its typed result (:class:`PaperResult`).

Page 1: the bottom line and the verdict matrix (claim × working condition, with the deciding number in each
cell). Then the results under the three conditions (metrics and Figs. 2–7 redrawn), the configuration as
printed with each departure on its own, the method, the configuration, the reconstructions and deviations,
and the provenance. Every number is computed from the result; the report can be drawn again from the
saved JSON and signal CSVs (``kkv render``).
"""

from __future__ import annotations

import textwrap

import numpy as np
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from ...metrics import AXES
from ...report import Document, fmt
from ...report.figures import figures_svg, page_points
from ...report.typst_doc import Math, mnum, rich
from ...scenario import scenario_from_mapping
from ..common import diagnosis_words, engine_row, flatten, overrides_text, parameter_rows, short_places, symbols
from ..figure_scales import ANGLE_TEX, log_floor, spike_clip, stop_time_text, time_unit
from .result import PaperResult, RunRecord
from ..reconstructions import RECONSTRUCTIONS

__all__ = ["render", "bottom_line", "RECONSTRUCTIONS", "verdict_rows"]

_TM = ("theta", "psi", "gamma")


def _pieces(text: Any) -> list[Any]:
    """Rich text as a list of pieces (a plain string as one)."""
    return list(text) if isinstance(text, list) else [text]


def _horizon(runs: list[RunRecord]) -> float:
    return max((r.t_final for r in runs), default=0.0)


def _partial_name(claim: str) -> str:
    return claim.split(" (")[0].rstrip(".")


def bottom_line(result: PaperResult) -> list[Any]:
    """The study in two or three sentences, from its verdicts and outcomes (nothing typed in). Every claim is
    judged on every run, the variants of the configuration as printed included."""
    conds, variants = result.conditions, result.variants
    ours = [v for v in result.verdicts if v.id != "as_printed"]
    supported = [v for v in ours if v.verdict == "supported"]
    done = sum(r.success for r in conds)
    horizon = _horizon(conds)
    text: list[Any] = []
    if result.study.quick:
        text.append(f"Quick smoke run: every run is cut to {fmt(horizon, 3)} s, so these verdicts speak for that "
                    "horizon only (the full study runs 30 s, past the reference jumps). ")
    text.append(f"Under our {len(conds)} working conditions ({', '.join(r.name for r in conds)}), {done} of "
                f"{len(conds)} runs complete over {fmt(horizon, 3)} s. Judged on every run"
                + (f", the {len(variants)} variant{'s' if len(variants) != 1 else ''} of the configuration as "
                   "printed included" if variants else "")
                + f", {len(supported)} of the {len(ours)} claims of Sec. 4 we test hold in every run")
    partial = [v for v in ours if v.verdict != "supported"]
    text.append("." if not partial else "; not in every run: " + "; ".join(
        f"{_partial_name(v.claim)} ({short_places(v.verdict)})" for v in partial) + ".")
    if result.verdict("constraint") is not None and conds:
        least = min(min(r.metrics.band_distance_deg) for r in conds)
        worst = max(max(r.metrics.max_error_deg) for r in conds)
        text += [" In the working conditions the output stays at least ", Math(f"{mnum(least, 3)} degree"),
                 " inside the band edge, and the largest tracking error is ", Math(f"{mnum(worst, 3)} degree"), "."]
    if variants:
        def short(r: RunRecord) -> str:
            d = r.diagnosis
            return "completes" if d is None else f"stops at t = {stop_time_text(d.time)} ({diagnosis_words(d.code)})"

        text.append(" The configuration as printed (each departure on its own): "
                    + "; ".join(f"{r.name} {short(r)}" for r in variants) + " (the variants table gives each diagnosis).")
    return rich(*text)


def _cell(vid: str, r: RunRecord, result: PaperResult) -> Any:
    """The deciding number of claim ``vid`` in run ``r``, for the verdict matrix."""
    v = result.verdict(vid)
    holds = next((e.holds for e in v.evidence if e.run == r.name), False) if v else False
    mark = "✓ " if holds else "✗ "
    m = r.metrics
    if not r.success and vid != "tracking":
        return mark + (f"stopped at t = {stop_time_text(r.diagnosis.time)}" if r.diagnosis else r.outcome)
    if vid == "constraint":
        return rich(mark, Math(f"{mnum(min(m.band_distance_deg), 3)} degree"), " from the edge")
    if vid == "error_2deg":
        a = max(range(3), key=lambda k: m.max_error_deg[k])
        return rich(mark, Math(f"max |e_{_TM[a]}| = {mnum(m.max_error_deg[a], 3)} degree"))
    if vid == "disturbance":
        a = max(range(3), key=lambda k: m.max_error_after_transient_deg[k])
        thr = result.study.steady_error_fraction * min(r.band_deg)
        return rich(mark, Math(f"{mnum(m.max_error_after_transient_deg[a], 3)} degree"), " vs ",
                    Math(f"{mnum(thr, 3)} degree"))
    return mark + ("completed" if r.success else (f"stopped at t = {stop_time_text(r.diagnosis.time)}" if r.diagnosis
                                                  else r.outcome))


def verdict_rows(result: PaperResult) -> list[list[Any]]:
    """The verdict matrix: one row per claim of Sec. 4 we test, one column per run (the working conditions,
    then the variants of the configuration as printed: every run weighs on every claim)."""
    rows = []
    for v in result.verdicts:
        if v.id == "as_printed":
            continue
        rows.append([v.claim, short_places(v.verdict)] + [_cell(v.id, r, result) for r in result.runs])
    return rows


def _signals(result: PaperResult, r: RunRecord) -> dict:
    return result.signals[r.name]


def _axis_figure(result: PaperResult, axis: int, runs: list[RunRecord]) -> Figure:
    fig = Figure(figsize=(7.0, 1.15 * len(runs) + 0.6))
    axes = fig.subplots(len(runs), 1, sharex=True, squeeze=False)
    for ax, r in zip(axes[:, 0], runs):
        s = _signals(result, r)
        t, low, up, ref, out = page_points(s["t"], s["y_low_deg"][:, axis], s["y_up_deg"][:, axis],
                                           s["xi_d_deg"][:, axis], s["xi_deg"][:, axis])
        ax.fill_between(t, low, up, color="0.85", lw=0, label=r"band $y_{low}$ … $y_{up}$")
        ax.plot(t, ref, "k--", lw=1.0, label=rf"${ANGLE_TEX[axis]}_d$")
        ax.plot(t, out, "C0", lw=1.2, label=rf"${ANGLE_TEX[axis]}$")
        ax.set_ylabel(rf"${ANGLE_TEX[axis]}$ [deg]")
        ax.set_title(r.name, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1, 0].set_xlabel(r"$t$ [s]")
    fig.tight_layout()
    return fig


#: Fig. 7's start-up instants [s]: its y-axis covers every value of ||u|| from then on (the start-up peak is
#: stated on the panel, not drawn to scale).
U_START_S = 0.5


def _multi_figure(result: PaperResult, runs: list[RunRecord], series: list[tuple[str, str, Any]],
                  ylabel: str, clip_after: float | None = None, peak_unit: str = "") -> Figure:
    """One panel per run with the given series; with ``clip_after`` [s], a panel whose first instants peak far
    above the rest is cut under that peak (:func:`~..figure_scales.spike_clip`) and the peak is written on it
    (followed by ``peak_unit``, mathtext with its leading space)."""
    fig = Figure(figsize=(7.0, 1.05 * len(runs) + 0.6))
    axes = fig.subplots(len(runs), 1, sharex=True, squeeze=False)
    for ax, r in zip(axes[:, 0], runs):
        s = _signals(result, r)
        t, *values = page_points(s["t"], *(get(s) for _, _, get in series))
        for (label, style, _), y in zip(series, values):
            ax.plot(t, y, style, lw=1.1, label=label)
        if clip_after is not None:
            cut = panel_clip(s, series, clip_after)
            if cut is not None:
                ax.set_ylim(0.0, cut.top)
                ax.annotate(f"start-up peak {fmt(cut.peak, 3)}{peak_unit} at t = {fmt(cut.t_peak, 3)} s, off scale",
                            xy=(cut.t_peak, cut.top), xytext=(0.30, 0.14), textcoords="axes fraction",
                            fontsize=7.5, arrowprops={"arrowstyle": "->", "lw": 0.7},
                            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.6", "lw": 0.5})
        ax.set_ylabel(ylabel)
        ax.set_title(r.name, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    if len(series) > 1:  # one series is named by the y-label; several by a legend above the panels, off the data
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper center", ncol=len(series), fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel(r"$t$ [s]")
    fig.tight_layout(rect=(0, 0, 1, 1 - (0.3 if len(series) > 1 else 0.0) / fig.get_figheight()))
    return fig


def panel_clip(signals: dict, series: list[tuple[str, str, Any]], after_s: float):
    """The y-axis cut of one panel of :func:`_multi_figure` (None if no start-up peak flattens it): the
    largest of the series' cuts, so every series stays on scale after ``after_s``."""
    t = signals["t"]
    cuts = [spike_clip(t, np.asarray(get(signals), dtype=float), min(after_s, 0.5 * float(t[-1])))
            for _, _, get in series] if len(t) > 1 else []
    cuts = [c for c in cuts if c is not None]
    return max(cuts, key=lambda c: c.top) if cuts and len(cuts) == len(series) else None


#: Line styles that tell the conditions apart besides their colour.
_DASHES = ("-", "--", "-.", (0, (1, 1)))  # the band half-width is the black dotted line


def _error_figure(result: PaperResult, runs: list[RunRecord]) -> Figure:
    """|ξ − ξ_d| of every condition on log axes (small steady errors visible next to the start-up transient),
    with the band half-width; conditions by colour and dash, the legend above the panels."""
    fig = Figure(figsize=(7.0, 4.3))
    axes = fig.subplots(3, 1, sharex=True)
    span = _horizon(runs) or 1.0
    ts = result.study.transient_s
    for a in range(3):
        ax = axes[a]
        if ts < span:
            ax.axvspan(0.0, ts, color="0.93", lw=0, zorder=0, label="transient")
        errs = []
        for k, r in enumerate(runs):
            s = _signals(result, r)
            e = np.abs(s["xi_deg"][:, a] - s["xi_d_deg"][:, a])
            errs.append(e[s["t"] >= min(ts, span / 2)])
            ax.semilogy(*page_points(s["t"], np.maximum(e, 1e-12)), color=f"C{k}", ls=_DASHES[k % len(_DASHES)], lw=1.0,
                        label=r.name)
        b = runs[-1].band_deg[a]
        ax.axhline(b, color="k", lw=0.8, ls=":", label="band half-width")
        top = max([b] + [float(np.max(e)) for e in errs if len(e)])
        ax.set_ylim(log_floor(errs), 2.0 * top)
        ax.set_ylabel(rf"$|{ANGLE_TEX[a]} - {ANGLE_TEX[a]}_d|$" + "\n[deg]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3, which="both", lw=0.4)
        ax.set_xlim(0.0, span)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=3, fontsize=7, frameon=False)
    axes[-1].set_xlabel(r"$t$ [s]", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.90), h_pad=0.3)
    return fig


def _variant_figure(result: PaperResult, runs: list[RunRecord]) -> Figure:
    """The variants' errors, each on the time axis of its own run (a run that stops at 0.6 ms is drawn to
    0.6 ms in ms, not on an empty 0–2 s axis), its stop marked by a vertical line and a cross on each trace."""
    fig = Figure(figsize=(7.0, 1.3 * len(runs) + 0.7))
    axes = fig.subplots(len(runs), 1, squeeze=False)
    for ax, r in zip(axes[:, 0], runs):
        s = _signals(result, r)
        t = s["t"]
        scale, unit = time_unit(float(t[-1]) if len(t) else 0.0)
        d = r.diagnosis
        for a in range(3):
            e = s["xi_deg"][:, a] - s["xi_d_deg"][:, a]
            ax.plot(t * scale, e, f"C{a}", lw=1.1, label=rf"${ANGLE_TEX[a]} - {ANGLE_TEX[a]}_d$",
                    marker="." if len(t) < 20 else None)
            if d is not None and len(t):
                ax.plot(t[-1] * scale, e[-1], "x", color=f"C{a}", ms=6, mew=1.4, zorder=5)
        if d is not None:
            ax.axvline(d.time * scale, color="C3", lw=1.0, ls="--", label="stop")
            ax.set_xlim(0.0, 1.08 * d.time * scale if d.time > 0 else 1.0)
        ax.set_ylabel("[deg]")
        stop = "" if d is None else f": stopped at t = {stop_time_text(d.time)}, {diagnosis_words(d.code)}"
        ax.set_title("\n".join(textwrap.wrap(r.name + stop, 95)), fontsize=8.5, loc="left")
        ax.set_xlabel(rf"$t$ [{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))
    return fig


def _metrics_rows(result: PaperResult) -> list[list[Any]]:
    rows = []
    for r in result.conditions:
        m = r.metrics
        for a in range(3):
            rows.append([r.name if a == 0 else "", Math(_TM[a]), m.max_error_deg[a], m.max_error_after_transient_deg[a],
                         m.iae_deg_s[a], m.band_distance_deg[a], m.u_norm_peak if a == 0 else "",
                         m.u_norm_integral if a == 0 else ""])
    return rows


def _step_rows(result: PaperResult) -> list[list[Any]]:
    """One row per condition and axis with a reference jump in the run (:class:`~.result.StepSpecs`)."""
    rows = []
    for r in result.conditions:
        for k, st in enumerate(r.steps):
            rows.append([r.name if k == 0 else "", Math(_TM[st.axis]), st.jump_s, st.step_deg, st.rise_s,
                         "not settled" if st.settling_s != st.settling_s else st.settling_s, st.overshoot_pct,
                         st.peak_s])
    return rows


def _outcome(r: RunRecord) -> str:
    return ("completed" if r.diagnosis is None
            else f"{diagnosis_words(r.diagnosis.code)} at t = {stop_time_text(r.diagnosis.time)}")


def render(result: PaperResult, path: str | Path) -> Path:
    """Write the study's PDF report to ``path`` (atomically)."""
    conds, variants, study = result.conditions, result.variants, result.study
    rates = [(r"$\omega_z$", "C0", lambda s: s["omega"][:, 0]), (r"$\omega_y$", "C1", lambda s: s["omega"][:, 1]),
             (r"$\omega_x$", "C2", lambda s: s["omega"][:, 2])]
    norms = [(r"$\|\Delta\hat G\|_F$ [–]", "C0", lambda s: s["dG_norm"]),
             (r"$\|\hat\Theta\|_F$ [rad/s$^2$]", "C3", lambda s: s["theta_norm"])]
    u_series = [(r"$\|u\|_2$", "C0", lambda s: s["u_norm"])]
    # every figure drawn at once (in parallel where there are CPUs to spare), then placed in the text in turn
    svgs = iter(figures_svg(
        [lambda a=a: _axis_figure(result, a, conds) for a in range(3)]
        + [lambda: _error_figure(result, conds),
           lambda: _multi_figure(result, conds, rates, r"$\omega$ [rad/s]"),
           lambda: _multi_figure(result, conds, norms, "norm"),
           lambda: _multi_figure(result, conds, u_series, r"$\|u\|_2$ [rad/s$^2$]", clip_after=U_START_S,
                                 peak_unit=r" rad/s$^2$")]
        + ([lambda: _variant_figure(result, variants)] if variants else [])))
    doc = Document(study.title, subtitle="kkv-analysis paper-reproduction study of Ning et al. (2023), Sec. 4"
                   + (" (quick smoke run)" if study.quick else ""))
    doc.callout(bottom_line(result))
    doc.table(["claim of Sec. 4", "verdict"] + [short_places(r.name) for r in result.runs], verdict_rows(result),
              caption=rich("Verdict on the claims of Sec. 4, judged on every run (",
                           "; ".join(r.name for r in result.runs),
                           "): ✓ holds, ✗ fails in that run, with the deciding "
                           "number (the disturbance claim compares the largest error after ",
                           Math(f"{mnum(study.transient_s, 3)} s"), " with ",
                           Math(f"{mnum(study.steady_error_fraction, 3)}"), " × the band half-width, our "
                           "threshold; a stopped run's diagnosis is in the variants table). The robustness claim is "
                           "answered by the margins and Monte Carlo studies."),
              align="left", widths=["9em", "5.5em"] + ["1fr"] * len(result.runs), keep_together=False)
    doc.outline()

    doc.heading("Results under the three working conditions")
    doc.paragraph(rich(
        f"Every condition runs the proposed law over {fmt(_horizon(conds), 3)} s. The band is ",
        Math("xi_d plus.minus 2 degree"), " on each angle; the metrics are the largest error ",
        Math("max_t |xi_i - xi_(d,i)|"), ", the same after the transient, the integral of absolute error (IAE), "
        "the least distance to the band edge, and the peak and integral of ", Math("norm(u)_2"),
        ". The paper gives u no unit; u is counted in the unit of the actuator map ", Math("g(u)"),
        ", which acts at acceleration level (rad/s²; the torque is ", Math("J g(u)"), ")."))
    doc.table(
        ["condition", "axis", rich(Math("max |e|"), " [°]"), rich(Math("max |e|"), f" after {fmt(study.transient_s)} s [°]"),
         "IAE [°·s]", "distance to band edge [°]", rich("peak ", Math("norm(u)_2"), " [rad/s²]"),
         rich(Math("integral norm(u)_2 dif t"), " [rad/s]")],
        _metrics_rows(result), caption="Tracking and effort metrics per condition and axis: the errors stay well "
        "inside the 2° half-width; compare the distance to the edge across conditions.")
    steps = _step_rows(result)
    if steps:
        doc.table(["condition", "axis", "jump at [s]", "step [°]", "rise 10–90 % [s]", "settling 2 % [s]",
                   "overshoot [%]", "peak at [s]"], steps,
                  caption="Step-response specifications at each axis's first complete reference jump (python-control's "
                  "step_info definitions, measured from the attitude at the jump to the filtered reference half a "
                  "period later; times from the jump): compare the overshoot and settling across conditions.")
    for a, fig_no in ((0, 2), (1, 3), (2, 4)):
        doc.figure(next(svgs), rich(
            f"{AXES[a].capitalize()} angle ", Math(_TM[a]), " (blue) against the reference ", Math(f"{_TM[a]}_d"),
            f" (dashed) and the band (grey) under the three conditions (cf. Fig. {fig_no}): the output stays inside "
            "the band; look at the transients after each reference jump."))
    doc.figure(next(svgs), rich(
        "Tracking error magnitudes ", Math("|xi_i - xi_(d,i)|"), " of the three conditions on a log scale (one "
        "colour and dash per condition; the first ", Math(f"{mnum(study.transient_s, 3)} s"), " shaded as the "
        "transient): the 2° claim holds where every curve stays under the band half-width (dotted); after the "
        "transient, compare the error levels of the conditions."))
    doc.figure(next(svgs), rich("Angular rates ", Math("omega"),
                                " (cf. Fig. 5): bounded, with spikes at the reference jumps."))
    doc.figure(next(svgs), rich("Norms of the adaptive parameters ", Math("norm(Delta hat(G))_F"), " and ",
                                Math("norm(hat(Theta))_F"),
                                " (cf. Fig. 6): they stay bounded; the σ-modification keeps them from drifting."))
    clipped = any(panel_clip(_signals(result, r), u_series, U_START_S) is not None for r in conds)
    doc.figure(next(svgs),
               rich("Norm of the control signal ", Math("norm(u)_2"), " (cf. Fig. 7): look at the effort after the "
                    "start-up and its peaks at the reference jumps",
                    *(["; the start-up peak at ", Math("t = 0"), " is off scale (its value is written on each "
                       "panel): the axis covers every value from ", Math(f"t = {mnum(U_START_S, 3)} s"), " on."]
                      if clipped else ["."])))

    if variants:
        doc.heading("The configuration as printed, and each departure on its own")
        doc.paragraph(rich(
            "The paper's actuator map ", Math("g(u) = u tanh u"), " is even and non-negative: it cannot produce a "
            "negative acceleration, and its slope ", Math("partial g \\/ partial u"), " vanishes at ",
            Math("u = 0"), ", where the law (61) divides by it. The raw square waves jump by twice their "
            "amplitude while the band half-width is 2°, so a continuous output is left outside a band that moves "
            "with the jump. Each variant below isolates one cause."))
        doc.table(["variant", "description", "outcome"],
                  [[r.name, r.description, _outcome(r)] for r in variants],
                  caption="Variants and their named outcome (the full diagnosis is in the JSON and on the console)",
                  align="left")
        early = [r for r in variants if r.diagnosis is not None and time_unit(r.diagnosis.time)[1] == "ms"]
        doc.figure(next(svgs), rich(
            "Tracking errors of the variants, each drawn on its own time axis until the run stopped (dashed line; "
            "the panel title gives the stop time and the diagnosis)",
            *([": ", " and ".join(r.name.split(" ")[0] for r in early),
               " stop within the first millisecond, drawn in ms, before the errors can move from their initial "
               "values; look at where each stops"] if early else []), "."))

    doc.heading("Method")
    doc.paragraph(rich(
        "The closed loop is built from python-control NonlinearIOSystem blocks (plant, super-twisting observer, "
        "controller, reference) interconnected by signal name. Simulation engine: ",
        engine_row(result.provenance)[1], "; the other engine (the python-control interconnect stepped as it is, or "
        "the same block functions fused and compiled) agrees with it to round-off. A claim holds in a run only if "
        "the run completes its horizon; a run stops early with a named diagnosis (e.g. the output leaving the band, "
        "or ", Math("partial g \\/ partial u"), " vanishing where (61) divides by it)."))

    doc.heading("Configuration")
    base = result.runs[0].scenario
    doc.paragraph("Every parameter of the first run, with its unit and the paper's equation; the other runs differ "
                  "only by the overrides listed after the table (each parameter's key in the study file is listed "
                  "by the command kkv describe).")
    rows = parameter_rows(scenario_from_mapping(base, source="result"))
    doc.table(["parameter", "value", "unit"], rows, caption=f"Scenario of {result.runs[0].name}",
              align=["left", "left", "left"], widths=["1fr", "auto", "auto"])
    for r in result.runs:
        ov = sorted(flatten(r.overrides))  # sorted: the order the saved JSON keeps
        doc.paragraph(rich(f"{r.name} ({'working condition' if r.group == 'condition' else 'variant'}): "
                           f"{symbols(r.description)} Changed: ", *_pieces(overrides_text(ov)), "."))

    doc.heading("Reconstructions and deviations from the paper")
    doc.bullets(RECONSTRUCTIONS)

    doc.heading("Provenance")
    prov = result.provenance
    pairs = [("project version", prov.project_version), ("git commit", prov.git_commit),
             ("python", prov.python), ("study file", study.source), ("config sha256", prov.config_sha256),
             engine_row(prov)]
    pairs += [(k, v) for k, v in sorted(prov.packages.items())]
    pairs += [(f"{r.name}: right-hand-side evaluations / steps", f"{r.n_rhs} / {r.n_steps}") for r in result.runs]
    doc.key_values(pairs, caption="Provenance")
    return doc.write_pdf(path)
