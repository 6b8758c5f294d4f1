"""Tracking and effort metrics of a run, per axis.

All functions take plain arrays (time ``t`` of shape (N,) and signals of
shape (N,) or (N, k)), so they can be checked against hand-computed values
on synthetic signals. Integrals use the trapezoidal rule
(``scipy.integrate.trapezoid``) on the sampled signal.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import trapezoid

from .simulation import SimulationResult

__all__ = ["max_abs", "iae", "ise", "band_distance", "tracking_metrics", "AXES"]

AXES = ("pitch", "yaw", "roll")


def max_abs(e: np.ndarray) -> np.ndarray:
    """max_t |e(t)| per column (NaN for an empty signal)."""
    e = np.asarray(e, dtype=float)
    if e.shape[0] == 0:
        return np.full(e.shape[1:], np.nan)
    return np.max(np.abs(e), axis=0)


def iae(t: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Integral of |e| dt per column."""
    return trapezoid(np.abs(e), t, axis=0) if len(t) > 1 else np.zeros(np.shape(e)[1:])


def ise(t: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Integral of e^2 dt per column."""
    return trapezoid(np.asarray(e) ** 2, t, axis=0) if len(t) > 1 else np.zeros(np.shape(e)[1:])


def band_distance(y: np.ndarray, y_up: np.ndarray, y_low: np.ndarray) -> np.ndarray:
    """Least distance to the band edge over time, per column: min_t min(y_up - y, y - y_low).

    Negative means the band was left.
    """
    d = np.minimum(np.asarray(y_up) - y, y - np.asarray(y_low))
    return np.min(d, axis=0) if d.shape[0] else np.full(d.shape[1:], np.nan)


def tracking_metrics(res: SimulationResult, *, transient_s: float = 1.0) -> dict:
    """Per-axis metrics of a run, in degrees, plus control-effort metrics.

    Returns
    -------
    dict
        ``max_error_deg``, ``max_error_after_transient_deg`` (after
        ``transient_s``), ``iae_deg_s``, ``band_distance_deg`` (3 each),
        ``band_left`` (bool), ``u_norm_peak``, ``u_norm_integral``,
        ``t_end`` and ``transient_s``.
    """
    t = res.t
    xi = np.degrees(res.signal("xi"))
    e = xi - np.degrees(res.signal("xi_d"))
    u_norm = np.linalg.norm(res.signal("u"), axis=1)
    dist = band_distance(xi, np.degrees(res.signal("y_up")), np.degrees(res.signal("y_low")))
    late = t >= transient_s
    left = (res.diagnosis is not None and res.diagnosis.code == "band_left") or bool(np.any(dist <= 0))
    return {
        "max_error_deg": max_abs(e).tolist(),
        "max_error_after_transient_deg": max_abs(e[late]).tolist(),
        "transient_s": transient_s,
        "iae_deg_s": iae(t, e).tolist(),
        "band_distance_deg": dist.tolist(),
        "band_left": left,
        "u_norm_peak": float(np.max(u_norm)) if len(t) else float("nan"),
        "u_norm_integral": float(trapezoid(u_norm, t)) if len(t) > 1 else 0.0,
        "t_end": float(res.t_end),
    }
