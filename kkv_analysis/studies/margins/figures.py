"""Figures of the margins study: poles, Bode, Nyquist, singular values, margins against a swept parameter.

Every function returns a matplotlib Figure (the report turns it into SVG with
:func:`kkv_analysis.report.figure_svg`). The frequency data come from the
same helpers as the margins (:func:`kkv_analysis.linear.margins.loop_response`,
:func:`~kkv_analysis.linear.margins.sigma_plot_data`), so a plot and a number
in the report cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ...linear import margins as mg
from ...linear.operating_point import WORST_KEYS, sigma_key

if TYPE_CHECKING:  # the figures read the study's typed result (annotations only: no import cycle)
    from .result import (
        MapResult,
        NominalModels,
        PointRecord,
        SweepResult,
        Thresholds,
    )

__all__ = [
    "bode",
    "disk_margin_curves",
    "disk_region",
    "envelope_map",
    "frequency_check",
    "gang_of_four",
    "nyquist",
    "plot_grid",
    "pole_map",
    "sigma_plots",
    "sweep_margins",
]

PLOT_POINTS = 600

#: Axis labels of swept parameters in matplotlib mathtext (the paper's symbols); other keys are shown as written.
PARAMETER_TEX = {
    "reference.pitch_deg": r"pitch $\theta$ [deg]", "reference.yaw_deg": r"yaw $\psi$ [deg]",
    "reference.roll_deg": r"roll $\gamma$ [deg]", "controller.k_xi": r"$k_\xi$", "controller.k_omega": r"$k_\omega$",
    "controller.k_3": r"$k_3$", "observer.k_d": r"observer gain $k_d$", "actuator.a": r"actuator parameter $a$",
    "observer.error_amplitude": r"observer error amplitude $A$ [rad/s]",
    "observer.sign_smoothing": r"observer sign smoothing $\varepsilon_s$ [rad/s]",
}


#: The loop channels in mathtext: the plant input u (one torque command per body axis) and the output y = [xi, omega]
#: (:data:`~kkv_analysis.linear.operating_point.INPUT_CHANNELS`, ``OUTPUT_CHANNELS``; the same order).
INPUT_TEX = (r"$u_1$ (pitch axis)", r"$u_2$ (yaw axis)", r"$u_3$ (roll axis)")
OUTPUT_TEX = (r"$\xi_1 = \theta$ (pitch)", r"$\xi_2 = \psi$ (yaw)", r"$\xi_3 = \gamma$ (roll)", r"$\omega_z$",
              r"$\omega_y$", r"$\omega_x$")

#: Font sizes [pt] at the figure's own size (7 in wide, set at about 6.3 in: 0.9 of these in the PDF).
TICK_PT, LEGEND_PT, TITLE_PT = 9, 8, 9.5


def channel_tex(label: str) -> str:
    """A channel label of the linear layer (``"u[0] (u on the pitch axis)"``, ``"omega[0] (wz)"``) in mathtext."""
    from ...linear.operating_point import INPUT_CHANNELS, OUTPUT_CHANNELS

    table = dict(zip(INPUT_CHANNELS, INPUT_TEX)) | dict(zip(OUTPUT_CHANNELS, OUTPUT_TEX))
    return table.get(label, label)


def _style(fig: Figure) -> Figure:
    """Tick labels of every axes at TICK_PT (readable once the figure is scaled to the page)."""
    for ax in fig.axes:
        ax.tick_params(labelsize=TICK_PT)
    return fig


def axis_label(key: str) -> str:
    """The axis label of a swept parameter (mathtext), or the key itself."""
    return PARAMETER_TEX.get(key, key)


def plot_grid(omega: np.ndarray, *systems) -> np.ndarray:
    """A smooth plotting grid over the range of ``omega``: PLOT_POINTS log-spaced points plus the
    neighbours of every pole/zero frequency of ``systems`` (:func:`~kkv_analysis.linear.margins.frequency_grid`),
    so a resonance is drawn, not cut."""
    w = np.asarray(omega, dtype=float)
    w = w[w > 0]
    return mg.frequency_grid(np.logspace(math.log10(w.min()), math.log10(w.max()), PLOT_POINTS), *systems)


def pole_map(poles: np.ndarray) -> Figure:
    """Closed-loop poles: all of them, and a zoom on the ones nearest the imaginary axis."""
    p = np.asarray(poles, dtype=complex)
    fig = Figure(figsize=(7.0, 3.0), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for ax in (ax1, ax2):
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.plot(p.real, p.imag, "x", color="C0", ms=5)
        ax.set_xlabel("Re [1/s]")
        ax.grid(alpha=0.3)
    ax1.set_ylabel("Im [rad/s]")
    near = p[p.real > -2.0]
    if near.size:
        span = max(1.0, float(np.max(np.abs(near.imag))) * 1.1)
        ax2.set_xlim(-2.0, 0.2)
        ax2.set_ylim(-span, span)
    ax2.set_title("Re > -2 1/s", fontsize=TITLE_PT)
    ax1.set_title("all closed-loop poles", fontsize=TITLE_PT)
    return _style(fig)


def bode(L, channels: Sequence[str], omega: np.ndarray, where: str) -> Figure:
    """Magnitude and phase of every loop-at-a-time loop of ``L`` (the other channels closed)."""
    fig = Figure(figsize=(7.0, 5.2), layout="constrained")
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    omega = plot_grid(omega, L)
    for i, ch in enumerate(channels):
        r = mg.loop_response(mg.loop_at_a_time(L, i), omega)
        ax_m.semilogx(r.omega, r.magnitude_db, lw=1.0, label=channel_tex(ch))
        ax_p.semilogx(r.omega, r.phase_deg, lw=1.0)
    ax_m.axhline(0.0, color="k", lw=0.7)
    for k in range(-5, 6):
        ax_p.axhline(-180.0 + 360.0 * k, color="k", lw=0.5, ls=":")
    lo, hi = ax_p.get_ylim()
    ax_p.set_ylim(max(lo, -900.0), min(hi, 900.0))
    ax_m.set_ylabel(r"$|L(j\omega)|$ [dB]")
    ax_p.set_ylabel(r"$\angle L(j\omega)$ [deg]")
    ax_p.set_xlabel(r"frequency $\omega$ [rad/s]")
    ax_m.set_title(f"loop at a time, {where}", fontsize=TITLE_PT)
    ax_m.legend(fontsize=LEGEND_PT, ncol=2)
    for ax in (ax_m, ax_p):
        ax.grid(alpha=0.3, which="both")
    return _style(fig)


def disk_region(alpha: float, sigma: float = 0.0) -> tuple[float, float] | None:
    """Centre and radius of the set ``{-1/f : f in D(alpha, sigma)}`` a SISO loop must avoid (real-axis disk).

    The boundary of ``D`` meets the real axis at ``gmin`` and ``gmax``
    (:func:`kkv_analysis.linear.margins.disk_gain_phase`); a Moebius map
    keeps circles symmetric about the real axis, so the excluded set is the
    disk through ``-1/gmin`` and ``-1/gmax``. None when it is unbounded.
    """
    gmin, gmax, _ = mg.disk_gain_phase(alpha, sigma)
    if gmin <= 0.0 or math.isinf(gmax):
        return None
    a, b = -1.0 / gmin, -1.0 / gmax
    return 0.5 * (a + b), 0.5 * abs(a - b)


def nyquist(L_i, L_o, omega: np.ndarray, alpha: float | None) -> Figure:
    """Nyquist plots (positive and negative frequencies) of each loop-at-a-time loop, near -1."""
    from ...linear.operating_point import INPUT_CHANNELS, OUTPUT_CHANNELS

    fig = Figure(figsize=(7.0, 3.9), layout="constrained")
    axes = fig.subplots(1, 2)
    t = np.linspace(0.0, 2.0 * np.pi, 361)
    for ax, L, title, names in ((axes[0], L_i, "plant input", INPUT_CHANNELS),
                                (axes[1], L_o, "plant output", OUTPUT_CHANNELS)):
        w_plot = plot_grid(omega, L)
        if alpha is not None and (reg := disk_region(alpha)) is not None:
            c, r = reg
            ax.fill(c + r * np.cos(t), r * np.sin(t), color="C3", alpha=0.15, lw=0)
        ax.plot(np.cos(t), np.sin(t), color="0.6", lw=0.6, ls="--")
        for i in range(L.ninputs):
            r = mg.loop_response(mg.loop_at_a_time(L, i), w_plot)
            line, = ax.plot(r.real, r.imag, lw=0.9, label=channel_tex(names[i]) if i < len(names) else str(i + 1))
            ax.plot(r.real, -r.imag, lw=0.6, ls=":", color=line.get_color())
        ax.plot([-1.0], [0.0], "k+", ms=9)
        ax.set_xlim(-3.0, 1.5)
        ax.set_ylim(-2.25, 2.25)
        ax.set_aspect("equal")
        ax.set_title(f"loop at a time, {title}", fontsize=TITLE_PT)
        ax.set_xlabel(r"$\mathrm{Re}\, L(j\omega)$")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=LEGEND_PT - 1, loc="upper right", handlelength=1.2, labelspacing=0.25)
    axes[0].set_ylabel(r"$\mathrm{Im}\, L(j\omega)$")
    return _style(fig)


def sigma_plots(L_i, L_o, omega: np.ndarray) -> Figure:
    """Singular values of S and T at the plant input and output."""
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for col, (L, where) in enumerate(((L_i, "input"), (L_o, "output"))):
        d = mg.sigma_plot_data(L, plot_grid(omega, L))
        for row, (sv, name) in enumerate(((d.sigma_S, "S"), (d.sigma_T, "T"))):
            ax = axes[row, col]
            with np.errstate(divide="ignore"):
                ax.semilogx(d.omega, 20.0 * np.log10(sv), lw=0.9)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_title(f"singular values of {name}, plant {where}", fontsize=TITLE_PT)
            ax.grid(alpha=0.3, which="both")
            ax.set_ylim(max(ax.get_ylim()[0], -80.0), ax.get_ylim()[1])
            if col == 0:
                ax.set_ylabel("[dB]")
            if row == 1:
                ax.set_xlabel(r"frequency $\omega$ [rad/s]")
    return _style(fig)


#: The gang of four's maps in mathtext, in the order of :data:`~kkv_analysis.linear.gang_of_four.GANG_NAMES`.
GANG_TEX = {"S_i": r"$S_i$", "T_i": r"$T_i$", "S_o": r"$S_o$", "T_o": r"$T_o$", "PS": r"$P S_i$", "KS": r"$K S_o$"}


def gang_of_four(P, K, norms, omega: np.ndarray) -> Figure:
    """``sigma_max`` of the gang of four (``u = -K y``) over frequency, each H-infinity norm marked at its peak.

    ``norms`` is the :class:`~kkv_analysis.linear.gang_of_four.GangOfFour` of the same loop: the marks are the
    computed norms (not the curves' maxima), so a curve touching its mark shows the two agree.
    """
    from ...linear.gang_of_four import sigma_max_curves

    fig = Figure(figsize=(7.0, 3.4), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    w = plot_grid(omega, P, K)
    w = np.unique(np.concatenate([w, [n.peak_frequency for n in norms.norms
                                      if math.isfinite(n.peak_frequency) and n.peak_frequency > 0]]))
    curves = sigma_max_curves(P, K, w)
    groups = (("sensitivities", ("S_i", "T_i", "S_o", "T_o")), ("disturbance and noise maps", ("PS", "KS")))
    for ax, (title, names) in zip(axes, groups):
        for name in names:
            with np.errstate(divide="ignore"):
                line, = ax.semilogx(w, 20.0 * np.log10(curves[name]), lw=0.9, label=GANG_TEX[name])
            n = norms.norm(name)
            if math.isfinite(n.peak_frequency) and n.peak_frequency > 0:
                ax.plot([n.peak_frequency], [n.norm_db], "o", ms=4, color=line.get_color())
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(title, fontsize=TITLE_PT)
        ax.grid(alpha=0.3, which="both")
        ax.set_xlabel(r"frequency $\omega$ [rad/s]")
        ax.legend(fontsize=LEGEND_PT, loc="lower left")
    axes[0].set_ylabel(r"$\sigma_{\max}$ [dB]")
    with np.errstate(divide="ignore"):
        lo = min(float(np.min(20.0 * np.log10(c))) for c in curves.values())
    axes[0].set_ylim(max(lo, -80.0), None)
    return _style(fig)


_PANELS = (
    ("gain margin [dB]", ("gain_margin_db_input", "gain_margin_db_output"), "gain_margin_db", 1.0),
    ("|phase margin| [deg]", ("phase_margin_deg_input", "phase_margin_deg_output"), "phase_margin_deg", 1.0),
    ("delay margin [ms]", ("delay_margin_s_input", "delay_margin_s_output"), "delay_margin_s", 1e3),
    (r"balanced disk margin $\alpha$", ("disk_alpha_lat_input", "disk_alpha_lat_output", "disk_alpha_multi_input",
                                    "disk_alpha_multi_output", "disk_alpha_input_output"), "disk_alpha", 1.0),
)
assert {k for _, keys, _, _ in _PANELS for k in keys} == set(WORST_KEYS)

_NAMES = {
    "gain_margin_db_input": "input", "gain_margin_db_output": "output",
    "phase_margin_deg_input": "input", "phase_margin_deg_output": "output",
    "delay_margin_s_input": "input", "delay_margin_s_output": "output",
    "disk_alpha_lat_input": "loop at a time, input", "disk_alpha_lat_output": "loop at a time, output",
    "disk_alpha_multi_input": "multi-loop, input", "disk_alpha_multi_output": "multi-loop, output",
    "disk_alpha_input_output": "input and output at once",
}


def _inside_spans(x: np.ndarray, inside: np.ndarray) -> list[tuple[float, float]]:
    """Each in-envelope point's share of the axis: from the midpoint to its left neighbour to the one on its right."""
    ok = np.isfinite(x)
    xs, ins = x[ok], inside[ok]
    order = np.argsort(xs)
    xs, ins = xs[order], ins[order]
    if xs.size == 0:
        return []
    half = 0.5 * (np.diff(xs).min() if xs.size > 1 else 1.0)
    mids = np.concatenate([[xs[0] - half], 0.5 * (xs[1:] + xs[:-1]), [xs[-1] + half]])
    return [(float(mids[k]), float(mids[k + 1])) for k in range(xs.size) if ins[k]]


CURVE_POINTS = 200


def disk_margin_curves(models: NominalModels, record: PointRecord, omega: np.ndarray,
                       alpha_threshold: float | None) -> Figure:
    """The balanced disk margin at each frequency, ``alpha(w) = 1 / mu(M(jw))``
    (:func:`~kkv_analysis.linear.margins.disk_margin_curve`): multi-loop at the plant input, at the plant
    output, and input and output at once, with the threshold and each margin's refined worst frequency.

    The grid is CURVE_POINTS log-spaced points over ``omega`` plus the neighbours of every closed-loop pole
    (the poles of the sensitivities), so a lightly damped closed-loop pair -- where the margin is set --
    is drawn, not stepped over.
    """
    w = np.asarray(omega, dtype=float)
    w = w[w > 0]
    L_i, L_o = models.loops()
    P, K = models.plant(), models.controller()
    Si, So = mg._sensitivity(L_i), mg._sensitivity(L_o)
    grid = mg.frequency_grid(np.logspace(math.log10(w.min()), math.log10(w.max()), CURVE_POINTS), Si, So)
    fig = Figure(figsize=(7.0, 3.2), layout="constrained")
    ax = fig.subplots()
    curves = (
        ("multi-loop, plant input", mg.disk_margin_curve(L_i, grid), record.input.balanced().multi_loop),
        ("multi-loop, plant output", mg.disk_margin_curve(L_o, grid), record.output.balanced().multi_loop),
        ("input and output at once", mg.disk_margin_curve(P, grid, K=-K), record.input_output[sigma_key(0.0)]),
    )
    top = 0.0
    for k, (label, c, rec) in enumerate(curves):
        a = np.where(np.isfinite(c.alpha), c.alpha, np.nan)
        ax.semilogx(c.omega, a, lw=1.0, color=f"C{k}", label=label)
        wf, af = float(rec.frequency), float(rec.alpha)
        if math.isfinite(wf) and wf > 0:
            ax.plot([wf], [af], "o", color=f"C{k}", ms=4)
        top = max(top, float(np.nanpercentile(a, 95)) if np.isfinite(a).any() else 0.0)
    if alpha_threshold is not None:
        ax.axhline(alpha_threshold, color="C3", ls="--", lw=1.0, label=rf"threshold $\alpha = {alpha_threshold:g}$")
    ax.set_ylim(0.0, max(1.2 * top, 1.2 * (alpha_threshold or 0.0), 0.1))
    ax.set_xlabel(r"frequency $\omega$ [rad/s]")
    ax.set_ylabel(r"disk margin $\alpha(\omega)$")
    ax.set_title(r"balanced ($\sigma = 0$) disk margin per frequency; dots: each margin's worst frequency",
                 fontsize=TITLE_PT)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=LEGEND_PT)
    return _style(fig)


def sweep_margins(sweep: SweepResult, thresholds: Thresholds, xlabel: str) -> Figure:
    """The reduced margins of one sweep against its abscissa, with thresholds and the envelope shaded."""
    pts = sweep.points
    x = np.array([math.nan if p.x is None else float(p.x) for p in pts])
    order = np.argsort(x)
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    inside = np.array([p.in_envelope for p in pts])
    for ax, (title, keys, th_key, scale) in zip(axes, _PANELS):
        for k in keys:
            y = np.array([math.nan if p.worst[k] is None else scale * float(p.worst[k]) for p in pts])
            ax.plot(x[order], y[order], "o-", ms=3, lw=1.0, label=_NAMES[k])
        th = getattr(thresholds, th_key)
        if th is not None:
            ax.axhline(scale * th, color="C3", ls="--", lw=1.0)
        bad = np.array([not p.stable for p in pts])
        if bad.any():
            lo = ax.get_ylim()[0]
            ax.plot(x[bad], np.full(int(bad.sum()), lo), "x", color="C3", ms=7)
        for a, b in _inside_spans(x, inside):
            ax.axvspan(a, b, color="C2", alpha=0.15, lw=0)
        ax.set_title(title, fontsize=TITLE_PT)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=LEGEND_PT - 1, handlelength=1.2, labelspacing=0.25)
    fin = x[np.isfinite(x)]
    if fin.size > 1 and fin.min() > 0 and fin.max() / fin.min() >= 100.0:
        for ax in axes:
            ax.set_xscale("log")  # values spanning decades (an amplitude sweep)
    for ax in axes[2:]:
        ax.set_xlabel(xlabel)
    return _style(fig)


#: (reduced margin, panel title, threshold name, unit after the threshold)
_MAP_PANELS = (
    ("gain_margin_db_input", "gain margin, plant input [dB]", "gain_margin_db", " dB"),
    ("phase_margin_deg_input", "|phase margin|, plant input [deg]", "phase_margin_deg", "°"),
    ("disk_alpha_multi_input", r"multi-loop disk margin $\alpha$, plant input", "disk_alpha", ""),
    ("disk_alpha_input_output", r"disk margin $\alpha$, input and output at once", "disk_alpha", ""),
)


def _threshold_norm(finite: np.ndarray, th: float | None):
    """A colour scale centred on the threshold (red below: fails, blue above: passes), spanning the values and
    the threshold, so that a cell's colour says pass or fail before its value is read."""
    from matplotlib.colors import Normalize, TwoSlopeNorm

    lo, hi = float(finite.min()), float(finite.max())
    if th is None:
        return Normalize(lo, hi if hi > lo else lo + 1.0), "viridis"
    span = max(abs(th - lo), abs(hi - th), 1e-12 * max(1.0, abs(th)))
    return TwoSlopeNorm(vcenter=th, vmin=min(lo, th - span), vmax=max(hi, th + span)), "RdBu"


def envelope_map(emap: MapResult, thresholds: Thresholds) -> Figure:
    """Four reduced margins over a 2-D grid of operating points: each cell coloured about the threshold (red
    fails, blue passes, the colour bar marked at the threshold) with its value written in it."""
    xs, ys = list(emap.x_values), list(emap.y_values)
    fig = Figure(figsize=(7.0, 5.8), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
    grid = {(p.x, p.y): p for p in emap.points}
    for ax, (key, title, th_key, unit) in zip(axes, _MAP_PANELS):
        Z = np.full((len(ys), len(xs)), np.nan)
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                p = grid.get((x, y))
                if p is not None and p.worst[key] is not None:
                    Z[j, i] = float(p.worst[key])
        if np.all(np.isnan(Z)):
            ax.set_title(title + " (none)", fontsize=TITLE_PT - 0.5)
            continue
        # cells on the index grid, labelled with the values: uneven (e.g. logarithmic) spacing stays readable
        ix, iy = np.arange(len(xs)), np.arange(len(ys))
        th = getattr(thresholds, th_key)
        finite = Z[np.isfinite(Z)]
        norm, cmap = _threshold_norm(finite, th)
        mesh = ax.pcolormesh(ix, iy, Z, shading="nearest", cmap=cmap, norm=norm)
        bar = fig.colorbar(mesh, ax=ax, shrink=0.9)
        bar.ax.tick_params(labelsize=TICK_PT - 1)
        if th is not None:
            bar.ax.axhline(th, color="k", lw=1.2)
            bar.ax.text(1.08, 1.0, "pass", transform=bar.ax.transAxes, fontsize=TICK_PT - 2, va="bottom")
            bar.ax.text(1.08, 0.0, "fail", transform=bar.ax.transAxes, fontsize=TICK_PT - 2, va="top")
        for j in range(len(ys)):
            for i in range(len(xs)):
                if np.isfinite(Z[j, i]):
                    dark = abs(norm(Z[j, i]) - 0.5) > 0.3
                    ax.text(i, j, f"{Z[j, i]:.2g}", ha="center", va="center", fontsize=TICK_PT - 3,
                            color="white" if dark else "black")
        if th is not None and len(xs) > 1 and len(ys) > 1 and finite.min() < th < finite.max():
            ax.contour(ix, iy, Z, levels=[th], colors="C3", linewidths=1.2)
        for (x, y), p in grid.items():
            if p.in_envelope:
                ax.plot(xs.index(x), ys.index(y), "o", mfc="none", mec="w", ms=6)
            elif not p.stable:
                ax.plot(xs.index(x), ys.index(y), "x", color="C3", ms=7)
        ax.set_title(title + (f"\nthreshold {th:g}{unit}" if th is not None else ""), fontsize=TITLE_PT - 0.5)
        ax.set_xticks(ix, [f"{v:g}" for v in xs], fontsize=TICK_PT)
        ax.set_yticks(iy, [f"{v:g}" for v in ys], fontsize=TICK_PT)
    for ax in axes[2:]:
        ax.set_xlabel(axis_label(emap.x_parameter))
    for ax in axes[::2]:
        ax.set_ylabel(axis_label(emap.y_parameter))
    return _style(fig)


def frequency_check(check, L_i, L_o) -> Figure:
    """The nonlinear loop's estimated loop-at-a-time responses (dots) on the linearised loop's (curves).

    One column per injection point (plant input, measured attitude), magnitude above phase; ``check`` is the
    study's :class:`~.result.FrequencyCheck`, ``L_i`` and ``L_o`` the nominal loops the curves are drawn from
    (the same :func:`~kkv_analysis.linear.margins.loop_at_a_time` the margins use).
    """
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    from matplotlib.ticker import NullFormatter

    w_check = np.asarray(check.omega, dtype=float)
    span = np.array([w_check.min() / 2.0, w_check.max() * 2.0])
    for col, (point, L, tex, title) in enumerate((("input", L_i, INPUT_TEX, "sine at the plant input $u$"),
                                                  ("output", L_o, OUTPUT_TEX, r"sine on the measured $\xi$"))):
        ax_m, ax_p = axes[0, col], axes[1, col]
        for lp in (x for x in check.loops if x.point == point):
            l_lin = mg.loop_at_a_time(L, lp.channel)
            r = mg.loop_response(l_lin, np.unique(np.concatenate([plot_grid(span, l_lin), w_check])))
            line, = ax_m.semilogx(r.omega, r.magnitude_db, lw=0.9, label=tex[lp.channel])
            est = lp.estimate()
            ax_m.plot(w_check, 20.0 * np.log10(np.abs(est)), "o", ms=4, mfc="none", color=line.get_color())
            # the estimate's phase drawn on the branch of the curve's unwrapped phase at the same frequency
            lin_phase = np.interp(w_check, r.omega, r.phase_deg)
            d = np.degrees(np.angle(est / lp.linear()))
            ax_p.semilogx(r.omega, r.phase_deg, lw=0.9, color=line.get_color())
            ax_p.plot(w_check, lin_phase + d, "o", ms=4, mfc="none", color=line.get_color())
        ax_m.axhline(0.0, color="k", lw=0.6)
        ax_m.set_title(title, fontsize=TITLE_PT)
        ax_m.legend(fontsize=LEGEND_PT, loc="lower left")
        ax_p.set_xlabel(r"frequency $\omega$ [rad/s]")
        for ax in (ax_m, ax_p):
            ax.grid(alpha=0.3, which="both")
            ax.xaxis.set_minor_formatter(NullFormatter())  # a span under two decades: no crowded minor labels
    axes[0, 0].set_ylabel(r"$|l_j(j\omega)|$ [dB]")
    axes[1, 0].set_ylabel(r"$\angle l_j(j\omega)$ [deg]")
    return _style(fig)
