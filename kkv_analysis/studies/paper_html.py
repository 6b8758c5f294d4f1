"""Jupyter's view of a paper-study result: its verdicts, its metrics and the attitude of each run in its band.

:meth:`kkv_analysis.studies.paper_result.PaperResult._repr_html_` calls :func:`paper_html`; the module reads
the result's fields only (it imports neither the result module nor the report), so that the result can offer
it without an import cycle.
"""

from __future__ import annotations

from typing import Any

from matplotlib.figure import Figure

from ..report import figure_svg, fmt
from ..report.html import fragment, table_html

__all__ = ["attitude_figure", "paper_html"]

_MT = (r"\theta", r"\psi", r"\gamma")


def attitude_figure(result: Any, runs: list[Any]) -> Figure:
    """One panel per run: the three angles ξ (solid) against their references ξ_d (dashed) and the band edges
    (thin), in degrees; a run whose signals the result does not hold is left out."""
    runs = [r for r in runs if r.name in result.signals]
    fig = Figure(figsize=(7.0, 1.3 * max(len(runs), 1) + 0.6))
    axes = fig.subplots(max(len(runs), 1), 1, sharex=True, squeeze=False)[:, 0]
    for ax, r in zip(axes, runs):
        s = result.signals[r.name]
        for a in range(3):
            ax.plot(s["t"], s["xi_deg"][:, a], f"C{a}", lw=1.1, label=rf"${_MT[a]}$")
            ax.plot(s["t"], s["xi_d_deg"][:, a], f"C{a}", lw=0.8, ls="--")
            ax.plot(s["t"], s["y_up_deg"][:, a], f"C{a}", lw=0.4, alpha=0.6)
            ax.plot(s["t"], s["y_low_deg"][:, a], f"C{a}", lw=0.4, alpha=0.6)
        ax.set_title(f"{r.name}: {r.outcome}", fontsize=8, loc="left")
        ax.set_ylabel("angle [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel(r"$t$ [s]")
    fig.tight_layout()
    return fig


def paper_html(result: Any) -> str:
    """The result as HTML: the verdict on each claim with the runs where it holds, each run's outcome and
    largest errors, and the attitude figure of the working conditions (inline SVG)."""
    verdicts = [[v.claim, v.verdict, ", ".join(v.supported_in) or "none"] for v in result.verdicts]
    runs = [[r.name, r.group, r.outcome, fmt(max(r.metrics.max_error_deg), 4), fmt(min(r.metrics.band_distance_deg), 4),
             fmt(r.metrics.u_norm_peak, 4)] for r in result.runs]
    tables = [table_html(["claim of Sec. 4", "verdict", "holds in"], verdicts, "Verdicts on the claims of Sec. 4"),
              table_html(["run", "group", "outcome", "max |e| [deg]", "least distance to the band edge [deg]",
                          "peak ||u|| [rad/s^2]"], runs, "Every run (result.to_pandas() has every metric per axis)")]
    figs = [figure_svg(attitude_figure(result, result.conditions))] if result.signals else []
    return fragment(result.study.title + (" (quick)" if result.study.quick else ""), "", tables, figs)
