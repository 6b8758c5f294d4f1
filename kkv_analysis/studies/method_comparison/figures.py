"""Figures of the method-comparison report: attitude with the band, and the tracking errors on log axes.

Both are drawn per scenario from the result's sampled signals. The proposed
law is drawn last, as a thin dark line over a wide pale band for each
variant of it (the law without adaptation), so that two nearly equal runs
both stay visible; the error figure adds the difference of each variant from
the proposed law on an axis scaled to it. A run that stopped early ends in a
cross at its last sample, and the time axis spans the longest run.
"""

from __future__ import annotations

import numpy as np

from .result import ComparisonResult, ComparisonRun
from ..figure_scales import ANGLE_TEX, log_floor, stop_time_text

__all__ = ["attitude_figure", "error_figure", "time_span", "variants_of_proposed"]



def _label(text: str) -> str:
    """A user-given name as plain matplotlib text (a ``$`` would start mathtext)."""
    return text.replace("$", r"\$")


def variants_of_proposed(result: ComparisonResult, runs: list[ComparisonRun]) -> list[ComparisonRun]:
    """The comparators that run the proposed law's structure with other parameters (same ``method``)."""
    ours = runs[0]
    return [r for r in runs[1:] if r.method == ours.method]


def _style(k: int, r: ComparisonRun, variant: bool) -> dict:
    if k == 0:
        return {"color": "C0", "lw": 1.0, "zorder": 5}
    if variant:  # a wide pale band under the proposed law's thin line: both visible where they coincide
        return {"color": f"C{k}", "lw": 3.2, "alpha": 0.45, "zorder": 3, "solid_capstyle": "butt"}
    return {"color": f"C{k}", "lw": 1.0, "ls": (0, (4, 1.5)), "zorder": 4}


def _legend_name(r: ComparisonRun) -> str:
    name = _label(r.method_name)
    if r.diagnosis is not None:
        name += f" (stopped at {stop_time_text(r.diagnosis.time)})"
    return name


def time_span(result: ComparisonResult, runs: list[ComparisonRun]) -> float:
    """The time axis of a scenario's figures: the longest run's last sample [s]."""
    ends = [float(result.signals[r.name]["t"][-1]) for r in runs if len(result.signals[r.name]["t"])]
    return max(ends) if ends and max(ends) > 0 else 1.0


def _draw_order(runs: list[ComparisonRun]) -> list[tuple[int, ComparisonRun]]:
    """Comparators first, the proposed law (index 0) last, on top."""
    return [(k, r) for k, r in enumerate(runs) if k > 0] + [(0, runs[0])]


def attitude_figure(result: ComparisonResult, runs: list[ComparisonRun]):
    """Pitch, yaw and roll of each method with the reference and the band (cf. Figs 8-10)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 3.5))
    axes = fig.subplots(3, 1, sharex=True)
    variants = {r.name for r in variants_of_proposed(result, runs)}
    longest = max((result.signals[r.name] for r in runs), key=lambda s: s["t"][-1] if len(s["t"]) else -1.0)
    span = time_span(result, runs)
    for a, ax in enumerate(axes):
        ax.fill_between(longest["t"], longest["y_low_deg"][:, a], longest["y_up_deg"][:, a], color="0.86", lw=0,
                        label="band")
        ax.plot(longest["t"], longest["xi_d_deg"][:, a], color="k", ls=":", lw=0.9, label="reference", zorder=6)
        for k, r in _draw_order(runs):
            sig = result.signals[r.name]
            ax.plot(sig["t"], sig["xi_deg"][:, a], label=_legend_name(r), **_style(k, r, r.name in variants))
            if r.diagnosis is not None and len(sig["t"]):
                ax.plot(sig["t"][-1], sig["xi_deg"][-1, a], "x", color=f"C{k}", ms=7, mew=1.6, zorder=7)
        ax.set_ylabel(rf"${ANGLE_TEX[a]}$ [deg]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.set_xlim(0.0, span)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=7, frameon=False)
    axes[-1].set_xlabel(r"$t$ [s]", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.94), h_pad=0.3)
    return fig


def error_figure(result: ComparisonResult, runs: list[ComparisonRun], band_half_width_deg: list[float]):
    """|e| per axis on log axes for every method, and each variant's difference from the proposed law."""
    from matplotlib.figure import Figure

    variants = variants_of_proposed(result, runs)
    rows = 3 + (1 if variants else 0)
    fig = Figure(figsize=(7.0, 4.1 if variants else 3.4))
    axes = fig.subplots(rows, 1, sharex=True, gridspec_kw={"height_ratios": [1, 1, 1] + ([1.15] if variants else [])})
    span = time_span(result, runs)
    ts = result.study.transient_s
    tol = result.study.settling_tolerance_deg
    names = {r.name for r in variants}
    for a in range(3):
        ax = axes[a]
        if ts < span:
            ax.axvspan(0.0, ts, color="0.93", lw=0, zorder=0, label="transient")
        errs = []
        for k, r in _draw_order(runs):
            sig = result.signals[r.name]
            e = np.abs(sig["xi_deg"][:, a] - sig["xi_d_deg"][:, a])
            errs.append(e[sig["t"] >= min(ts, span / 2)])
            ax.semilogy(sig["t"], np.maximum(e, 1e-12), label=_legend_name(r), **_style(k, r, r.name in names))
            if r.diagnosis is not None and len(sig["t"]):
                ax.plot(sig["t"][-1], max(e[-1], 1e-12), "x", color=f"C{k}", ms=7, mew=1.6, zorder=7)
        ax.axhline(band_half_width_deg[a], color="k", lw=0.8, ls=":", label="band half-width")
        ax.axhline(tol, color="0.35", lw=0.8, ls="-.", label="settling tolerance")
        top = max([band_half_width_deg[a]] + [float(np.max(e)) for e in errs if len(e)])
        ax.set_ylim(log_floor(errs), 2.0 * top)
        ax.set_ylabel(rf"$|{ANGLE_TEX[a]} - {ANGLE_TEX[a]}_d|$" + "\n[deg]", fontsize=8)  # two lines: no overlap
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3, which="both", lw=0.4)
        ax.set_xlim(0.0, span)
    if variants:
        ax = axes[3]
        ours = result.signals[runs[0].name]
        late_peak = 0.0
        for j, r in enumerate(variants):
            sig = result.signals[r.name]
            n = min(len(sig["t"]), len(ours["t"]))
            if n == 0 or not np.allclose(sig["t"][:n], ours["t"][:n]):
                continue
            diff = (sig["xi_deg"][:n] - sig["xi_d_deg"][:n]) - (ours["xi_deg"][:n] - ours["xi_d_deg"][:n])
            late = ours["t"][:n] >= ts
            if np.any(late):
                late_peak = max(late_peak, float(np.max(np.abs(1000.0 * diff[late]))))
            for a in range(3):
                ax.plot(ours["t"][:n], 1000.0 * diff[:, a], color=f"C{a + 3}", lw=0.9,
                        ls="-" if j == 0 else "--", label=rf"${ANGLE_TEX[a]}$")
        if late_peak > 0:  # scaled to what the verdicts judge: the values after the transient
            ax.set_ylim(-1.25 * late_peak, 1.25 * late_peak)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(r"$e_{\mathrm{variant}} - e_{\mathrm{proposed}}$" + "\n[mdeg]", fontsize=8)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)  # off the data
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.set_xlim(0.0, span)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 4), fontsize=7, frameon=False)
    axes[-1].set_xlabel(r"$t$ [s]", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.92), h_pad=0.3)
    return fig
