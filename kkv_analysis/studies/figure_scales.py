"""Scales of the studies' time-series figures: what the axis limits and the time unit are, so the subject shows.

Three choices shared by the paper-reproduction and method-comparison reports:

* :func:`time_unit` -- a run shorter than 0.1 s (a run that stops after a fraction of a millisecond) is drawn
  on a time axis in ms, a longer one in s; one unit per axis.
* :func:`stop_time_text` -- the stop time of a run in the same unit rule, so a table, a sentence and a
  panel title state the same number the same way.
* :func:`spike_clip` -- the y-limit of a signal whose start-up peak (the first instants, e.g. the
  control-effort norm at t = 0) would flatten the rest: the limit covers every value after the first instants
  with a little headroom, and the clipped peak is returned so the figure can state it.
* :func:`log_floor` -- the bottom of a log axis of an error magnitude, a decade under its small values.

These are pure functions of the sampled signals; they hold no matplotlib state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..report import fmt

__all__ = ["ANGLE_TEX", "MS_BELOW_S", "SpikeClip", "log_floor", "spike_clip", "stop_time_text", "time_unit"]

#: mathtext of the three angles, in the project's axis order (pitch θ, yaw ψ, roll γ)
ANGLE_TEX = (r"\theta", r"\psi", r"\gamma")

#: Runs (and stop times) shorter than this [s] are shown in ms.
MS_BELOW_S = 0.1


def time_unit(span_s: float) -> tuple[float, str]:
    """The factor and unit of a time axis spanning ``span_s`` seconds: ``(1e3, "ms")`` below
    :data:`MS_BELOW_S`, else ``(1.0, "s")``."""
    span_s = float(span_s)
    if not math.isfinite(span_s) or span_s < 0:
        raise ValueError(f"time_unit: span_s = {span_s!r}, expected a finite time >= 0 s")
    return (1e3, "ms") if span_s < MS_BELOW_S else (1.0, "s")


def stop_time_text(time_s: float, digits: int = 3) -> str:
    """A stop time as ``"0.607 ms"`` (below :data:`MS_BELOW_S`) or ``"5.02 s"``, with ``digits`` significant
    digits: the one format of a stop time in tables, sentences and panel titles."""
    scale, unit = time_unit(time_s)
    return f"{fmt(scale * float(time_s), digits)} {unit}"


@dataclass(frozen=True)
class SpikeClip:
    """A y-axis cut under a start-up peak.

    Attributes
    ----------
    top : float
        The upper y-limit: ``headroom`` times the largest value after the first instants.
    peak : float
        The clipped peak (the largest value in the first instants), above ``top``.
    t_peak : float
        The time of the peak [s].
    after_s : float
        The end of the first instants [s]: ``top`` covers every sample at ``t >= after_s``.
    """

    top: float
    peak: float
    t_peak: float
    after_s: float


def spike_clip(t: np.ndarray, y: np.ndarray, after_s: float, *, headroom: float = 1.15,
               ratio: float = 2.0) -> SpikeClip | None:
    """The y-limit that keeps a start-up peak from flattening the rest of a signal, or None if none is needed.

    Parameters
    ----------
    t, y : numpy.ndarray
        Sample times [s] (increasing) and the values (one series).
    after_s : float
        End of the first instants [s]; the limit covers every value from ``after_s`` on.
    headroom : float, optional
        The limit is ``headroom`` times the largest value after ``after_s`` (default 1.15, > 1).
    ratio : float, optional
        A cut is made only if the peak of the first instants exceeds ``ratio`` times that largest value
        (default 2: a peak less than twice the rest does not flatten it).

    Returns
    -------
    SpikeClip or None
        None when the peak is below ``ratio`` times the rest, or when no sample lies after ``after_s``, or no
        positive value does (nothing to zoom on).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"spike_clip: t and y must be 1-D of one length, got shapes {t.shape} and {y.shape}")
    for name, v, ok, domain in (("after_s", after_s, math.isfinite(after_s) and after_s > 0, "a time > 0 s"),
                                ("headroom", headroom, headroom > 1, "a factor > 1"),
                                ("ratio", ratio, ratio >= headroom, f"a factor >= headroom = {headroom}")):
        if not ok:
            raise ValueError(f"spike_clip: {name} = {v!r}, expected {domain}")
    late = (t >= after_s) & np.isfinite(y)
    early = (t < after_s) & np.isfinite(y)
    if not np.any(late) or not np.any(early):
        return None
    rest = float(np.max(y[late]))
    k = int(np.argmax(np.where(early, y, -np.inf)))
    peak = float(y[k])
    if rest <= 0 or peak <= ratio * rest:
        return None
    return SpikeClip(top=headroom * rest, peak=peak, t_peak=float(t[k]), after_s=float(after_s))


def log_floor(values: list[np.ndarray]) -> float:
    """Bottom of a log |e| axis: a decade below the smallest 5th percentile of the positive errors (1e-4 if
    there are none, never below 1e-5)."""
    lows = [np.percentile(v[v > 0], 5) for v in values if np.any(v > 0)]
    if not lows:
        return 1e-4
    return max(1e-5, 10.0 ** math.floor(math.log10(min(lows))))
