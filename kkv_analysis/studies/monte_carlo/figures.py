"""Figures of the Monte Carlo report (matplotlib ``Figure`` objects; labels in mathtext with the paper's symbols).

Distributions are drawn as empirical CDFs with one tick per sample under the
step (a rug): readable for 8 samples and for 1000, where a histogram of few
samples is a row of full bars.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from .result import Sample

__all__ = ["METRIC_LABELS", "band_exit_times", "margin_strips", "mathtext_param", "metric_ecdfs", "scatter"]

_FS = 9  # axis-label size [pt] at 100 % width (the page's text is 10.5 pt)
_TICK = 8

#: Metric axis labels (mathtext, with units).
METRIC_LABELS = {
    "max_error_deg": r"$\max_t\,|\xi-\xi_d|$ [deg]",
    "max_error_after_transient_deg": r"$\max_{t>t_s}|\xi-\xi_d|$ [deg]",
    "iae_deg_s": r"$\int|\xi-\xi_d|\,dt$ [deg s]",
    "band_distance_deg": r"$\min_t\,d_{\mathrm{band}}$ [deg]",
    "u_norm_peak": r"$\max_t\,\|u\|$ [rad/s$^2$]",
    "u_norm_integral": r"$\int\|u\|\,dt$ [rad/s]",
}

_PARAM_TEXT = {
    "initial.xi_deg": (lambda i: [r"\theta", r"\psi", r"\gamma"][i[0]] + "(0)", "deg"),
    "initial.omega": (lambda i: r"\omega_" + "zyx"[i[0]] + "(0)", "rad/s"),
    "plant.inertia_scale": (lambda i: r"s_{J" + "zyx"[i[0]] + "}", ""),
    "plant.delta_G": (lambda i: rf"\Delta G_{{{i[0] + 1}{i[1] + 1}}}", ""),
    "plant.delta_h_omega": (lambda i: rf"A_{{h,{i[0] + 1}{i[1] + 1}}}", "1/s"),
    "plant.delta_h_xi": (lambda i: rf"B_{{h,{i[0] + 1}{i[1] + 1}}}", r"rad/s$^2$"),
    "plant.disturbance_scale": (lambda i: "s_d", ""),
    "plant.disturbance_phase": (lambda i: r"\phi_{d" + "zyx"[i[0]] + "}", "rad"),
    "plant.chi_xi_gain": (lambda i: r"c_\xi", r"1/s$^2$"),
    "plant.chi_eta_gain": (lambda i: r"c_\eta", "1/s"),
    "plant.eta_decay": (lambda i: r"a_\eta", "1/s"),
}


def mathtext_param(name: str) -> str:
    """A sampled element (``plant.delta_h_xi[2][0]``) as a mathtext label with its unit (``$B_{h,31}$ [rad/s$^2$]``)."""
    m = re.match(r"^([^\[]+)((\[\d+\])*)$", name)
    path = m.group(1) if m else name
    idx = tuple(int(x) for x in re.findall(r"\[(\d+)\]", m.group(2))) if m else ()
    if path not in _PARAM_TEXT:
        return name.replace("_", r"\_")
    sym, unit = _PARAM_TEXT[path]
    return f"${sym(idx or (0,))}$" + (f" [{unit}]" if unit else "")


def _style(ax) -> None:
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=_TICK)


def _ecdf(ax, v: np.ndarray, color: str = "C0", label: str | None = None) -> None:
    """A step ECDF (fraction of samples <= x) of finite values, from 0 to 1."""
    v = np.sort(v)
    n = v.size
    if not n:
        return
    x = np.concatenate([[v[0]], v])
    y = np.concatenate([[0.0], np.arange(1, n + 1) / n])
    ax.step(x, y, where="post", color=color, lw=1.3, label=label)


def _rug(ax, v: np.ndarray, color: str) -> None:
    if v.size:  # many samples: thin, translucent ticks, so that their density still shows
        thin = v.size > 60
        ax.plot(v, np.full(v.size, -0.06), "|", color=color, ms=7, mew=0.4 if thin else 1.0,
                alpha=0.35 if thin else 1.0, clip_on=False)


def metric_ecdfs(samples: Sequence[Sample], two_degrees: float) -> Figure:
    """ECDF + rug of each metric (2 x 3 panels); ticks of stopped runs red; the 2 deg bound and the band edge dashed."""
    names = ("max_error_deg", "max_error_after_transient_deg", "band_distance_deg", "iae_deg_s", "u_norm_peak",
             "u_norm_integral")
    fig = Figure(figsize=(7.0, 5.6))
    axes = fig.subplots(2, 3)
    for ax, name in zip(axes.ravel(), names):
        vals = [(s.metric(name), s.outcome == "completed") for s in samples if s.metric(name) is not None]
        v = np.array([x for x, _ in vals], dtype=float)
        ok = np.isfinite(v)
        done = np.array([c for _, c in vals], dtype=bool)
        if ok.any():
            _ecdf(ax, v[ok])
            _rug(ax, v[ok & done], "C0")
            _rug(ax, v[ok & ~done], "C3")
        else:
            ax.text(0.5, 0.5, "no value\n(horizon shorter\nthan the transient)" if "after" in name else "no value",
                    ha="center", va="center", transform=ax.transAxes, fontsize=_TICK)
            ax.set_xticks([])
        if name == "max_error_deg":
            ax.axvline(two_degrees, color="k", ls="--", lw=1)
            ax.set_xlim(0, max(two_degrees * 1.1, float(np.max(v[ok])) * 1.05 if ok.any() else two_degrees * 1.1))
        if name == "band_distance_deg":
            ax.axvline(0.0, color="k", ls="--", lw=1)
            ax.set_xlim(left=min(-0.05, float(np.min(v[ok])) if ok.any() else 0.0))
        ax.set_ylim(-0.1, 1.03)
        ax.set_xlabel(METRIC_LABELS[name], fontsize=_FS)
        _style(ax)
    for ax in axes[:, 0]:
        ax.set_ylabel("fraction of samples", fontsize=_FS)
    fig.tight_layout()
    return fig


def band_exit_times(times: Sequence[float], t_final: float) -> Figure:
    """Band exit times as an ECDF with a rug, over the horizon."""
    fig = Figure(figsize=(5.6, 2.4))
    ax = fig.subplots()
    v = np.asarray(times, dtype=float)
    _ecdf(ax, v, color="C3")
    _rug(ax, v, "C3")
    ax.set_xlim(0, t_final)
    ax.set_ylim(-0.1, 1.03)
    ax.set_xlabel(r"band exit time $t$ [s]", fontsize=_FS)
    ax.set_ylabel("fraction of exits", fontsize=_FS)
    _style(ax)
    fig.tight_layout()
    return fig


def scatter(samples: Sequence[Sample], params: Sequence[str], metric: str, label: Callable[[str], str]) -> Figure:
    """The ranking metric against each named parameter (blue: completed, red: stopped)."""
    k = len(params)
    cols = 2 if k > 1 else 1
    rows = (k + cols - 1) // cols
    fig = Figure(figsize=(7.0 if cols == 2 else 3.6, 2.3 * rows + 0.2))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, name in zip(axes.ravel(), params):
        for color, lab, pick in (("C0", "completed", lambda s: s.outcome == "completed"),
                                 ("C3", "stopped", lambda s: s.outcome != "completed")):
            pts = [(s.params[name], s.metric(metric)) for s in samples if pick(s) and name in s.params
                   and s.metric(metric) is not None]
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, s=12, color=color, label=lab, alpha=0.8)
        ax.set_xlabel(label(name), fontsize=_FS)
        ax.set_ylabel(METRIC_LABELS[metric], fontsize=_FS)
        _style(ax)
    for ax in axes.ravel()[k:]:
        ax.set_visible(False)
    if any(s.outcome != "completed" for s in samples):
        axes[0, 0].legend(fontsize=_TICK)
    fig.tight_layout()
    return fig


_DISK = (("disk_alpha_lat_input", r"$\alpha_i$"), ("disk_alpha_lat_output", r"$\alpha_o$"),
         ("disk_alpha_multi_input", r"$\alpha_{i,m}$"), ("disk_alpha_multi_output", r"$\alpha_{o,m}$"),
         ("disk_alpha_input_output", r"$\alpha_{io}$"))
_CLASSICAL = (
    (r"gain margin GM [dB]", ("gain_margin_db_input", "gain_margin_db_output"), "gain_margin_db", 1.0),
    (r"phase margin $|$PM$|$ [deg]", ("phase_margin_deg_input", "phase_margin_deg_output"), "phase_margin_deg", 1.0),
    (r"delay margin DM [ms]", ("delay_margin_s_input", "delay_margin_s_output"), "delay_margin_s", 1e3),
)


def _values(samples: Sequence[Sample], key: str, scale: float = 1.0) -> tuple[np.ndarray, int]:
    v = np.array([s.margins.value(key) for s in samples if s.margins.value(key) is not None], dtype=float)
    return scale * v[np.isfinite(v)], int(np.sum(np.isinf(v)))


def _log_axis(ax, values: list[np.ndarray], threshold: float | None) -> None:
    """A log x axis when every value is > 0 and they span more than a decade (major ticks at powers of 10 only)."""
    allv = np.concatenate([v for v in values if v.size] or [np.zeros(0)])
    if threshold is not None:
        allv = np.append(allv, threshold)
    if allv.size and np.min(allv) > 0 and np.max(allv) / np.min(allv) > 10:
        ax.set_xscale("log")
        decades = float(np.log10(np.max(allv) / np.min(allv)))
        ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0,) if decades > 1.7 else (1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())


def margin_strips(samples: Sequence[Sample], thresholds: Mapping[str, float]) -> Figure:
    """Disk margins (left) and GM, PM, DM (right) as ECDFs over the stable samples, threshold dashed."""
    fig = Figure(figsize=(7.0, 2.7))
    axes = fig.subplots(1, 4, gridspec_kw={"width_ratios": [1.4, 1, 1, 1]})
    ax = axes[0]
    drawn = []
    for k, (key, lab) in enumerate(_DISK):
        v, n_inf = _values(samples, key)
        _ecdf(ax, v, color=f"C{k}", label=lab + (f" ({n_inf} ∞)" if n_inf else ""))
        drawn.append(v)
    th = thresholds.get("disk_alpha")
    if th is not None:
        ax.axvline(th, color="k", ls="--", lw=1, label="threshold")
    _log_axis(ax, drawn, th)
    ax.set_xlabel(r"disk margin $\alpha$ ($\sigma=0$)", fontsize=_FS)
    ax.set_ylabel("fraction of stable samples", fontsize=_FS)
    ax.legend(fontsize=7, loc="lower right")
    for ax, (xlabel, keys, th_name, scale) in zip(axes[1:], _CLASSICAL):
        drawn = []
        for k, key in enumerate(keys):
            v, n_inf = _values(samples, key, scale)
            side = "input" if key.endswith("input") else "output"
            _ecdf(ax, v, color=f"C{k}", label=side + (f" ({n_inf} ∞)" if n_inf else ""))
            drawn.append(v)
        th = thresholds.get(th_name)
        if th is not None:
            ax.axvline(scale * th, color="k", ls="--", lw=1)
        _log_axis(ax, drawn, None if th is None else scale * th)
        ax.set_xlabel(xlabel, fontsize=_FS)
        ax.legend(fontsize=7, loc="lower right")
    for ax in axes:
        ax.set_ylim(0, 1.03)
        _style(ax)
    fig.tight_layout()
    return fig
