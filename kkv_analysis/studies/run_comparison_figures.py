"""The overlay figure of ``kkv compare``: one run of every compared input on the same axes.

Kept apart from the result and the report so that both draw it (the PDF and the result's Jupyter view) and
neither imports the other; it reads the comparison's ``labels`` and ``signals`` only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

__all__ = ["overlay_figure", "has_signals"]

#: mathtext of the three angles, in the project's order θ, ψ, γ
_MT = (r"\theta", r"\psi", r"\gamma")


def overlay_figure(result: Any, run: str) -> Figure:
    """Run ``run`` of ``result`` (a :class:`~kkv_analysis.studies.run_comparison_result.RunComparison`) in every
    input overlaid: one panel per angle with the tracking error
    :math:`e_i = \\xi_i - \\xi_{d,i}` of each input in its colour inside the band of the first (shaded, drawn
    relative to its reference), and one panel of the control norm ‖u‖₂ (log scale)."""
    fig = Figure(figsize=(7.0, 6.2))
    axes = fig.subplots(4, 1, sharex=True, squeeze=False)[:, 0]
    present = [(lab, result.signals.get(lab, {}).get(run)) for lab in result.labels]
    present = [(lab, s) for lab, s in present if s is not None]
    dashes = ("-", "-.", ":", (0, (5, 1)))
    for a in range(3):
        ax = axes[a]
        lab0, s0 = present[0]
        lo, hi = s0["y_low_deg"][:, a] - s0["xi_d_deg"][:, a], s0["y_up_deg"][:, a] - s0["xi_d_deg"][:, a]
        ax.fill_between(s0["t"], lo, hi, color="0.9", lw=0, label=f"band ({lab0})")
        peak = 0.0
        for k, (lab, s) in enumerate(present):
            e = s["xi_deg"][:, a] - s["xi_d_deg"][:, a]
            peak = max(peak, float(np.nanmax(np.abs(e))) if e.size else 0.0)
            ax.plot(s["t"], e, f"C{k}", lw=1.1, ls=dashes[k % 4], label=rf"$e_{_MT[a]}$ {lab}")
        ax.axhline(0.0, color="k", lw=0.5)
        if 0.0 < peak < 0.9 * float(np.nanmax(hi)):  # zoomed to the errors: the band may reach past the axis
            ax.set_ylim(-1.15 * peak, 1.15 * peak)
        ax.set_ylabel(rf"$e_{_MT[a]}$ [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=len(present) + 1)
    ax = axes[3]
    for k, (lab, s) in enumerate(present):
        ax.plot(s["t"], s["u_norm"], f"C{k}", lw=1.0, ls=dashes[k % 4], label=lab)
    ax.set_yscale("log")
    ax.set_ylabel(r"$\|u\|_2$ [rad/s$^2$]")
    ax.legend(loc="upper right", fontsize=7, ncol=len(present))
    ax.grid(alpha=0.3)
    axes[-1].set_xlabel(r"$t$ [s]")
    axes[0].set_title(run, fontsize=9, loc="left")
    fig.tight_layout()
    return fig


def has_signals(result: Any, run: str) -> bool:
    """Whether any input of ``result`` has the sampled signals of ``run``."""
    return any(run in result.signals.get(lab, {}) for lab in result.labels)
