"""Tracking and effort metrics of a run, per axis.

All functions take plain arrays (time ``t`` of shape (N,) and signals of
shape (N,) or (N, k)), so they can be checked against hand-computed values
on synthetic signals. Integrals use the trapezoidal rule
(``scipy.integrate.trapezoid``) on the sampled signal.

Metrics of the method-comparison study: :func:`settling_times` (settling
after each reference step), :func:`band_violations` (excursions out of the
band: count, time outside, worst excess) and :func:`control_effort` (peak and
integral of ``||u||_2``). The peak ``|v|`` of a signal is :func:`max_abs`; rise time, settling, overshoot
and peak of one step response: :func:`step_info`.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import trapezoid

from .simulation import SimulationResult

__all__ = [
    "TRACKING_SIGNALS",
    "AXES",
    "band_distance",
    "band_violations",
    "control_effort",
    "iae",
    "ise",
    "max_abs",
    "settling_times",
    "step_info",
    "tracking_metrics",
]

AXES = ("pitch", "yaw", "roll")


def max_abs(e: np.ndarray) -> np.ndarray:
    """``max_t |e(t)|`` per column (NaN for an empty signal)."""
    e = np.asarray(e, dtype=float)
    if e.shape[0] == 0:
        return np.full(e.shape[1:], np.nan)
    return np.max(np.abs(e), axis=0)


def iae(t: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Integral of ``|e| dt`` per column."""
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


# --------------------------------------------------------------------------
# input checks (ValueError naming the parameter, what was received and what was expected)
# --------------------------------------------------------------------------


def _time(t, name: str = "t", what: str = "sample times, shape (N,)") -> np.ndarray:
    """``t`` as a finite, strictly increasing 1-D float array."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of {what}; got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"{name} must be finite; got {name}[{bad[0]}] = {float(t[bad[0]])!r}")
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        i = int(step[0]) + 1
        raise ValueError(
            f"{name} must be strictly increasing; got {name}[{i}] = {float(t[i])!r} <= {name}[{i - 1}] = {float(t[i - 1])!r}"
        )
    return t


def _signal(name: str, y, n: int) -> np.ndarray:
    """``y`` as a float array of shape (n,) or (n, k)."""
    y = np.asarray(y, dtype=float)
    if y.ndim not in (1, 2) or y.shape[0] != n:
        raise ValueError(f"{name} must have shape (N,) or (N, k) with N = len(t) = {n}; got shape {y.shape}")
    return y


def _like(name: str, v, y: np.ndarray, y_name: str = "y") -> np.ndarray:
    """``v`` (a scalar or an array of the shape of ``y``) broadcast to ``y.shape``."""
    v = np.asarray(v, dtype=float)
    if v.ndim != 0 and v.shape != y.shape:
        raise ValueError(f"{name} must be a scalar or have the shape of {y_name} {y.shape}; got shape {v.shape}")
    return np.broadcast_to(v, y.shape)


def _columns(y: np.ndarray) -> np.ndarray:
    """(N,) -> (N, 1); (N, k) unchanged."""
    return y[:, None] if y.ndim == 1 else y


# --------------------------------------------------------------------------
# settling after reference steps
# --------------------------------------------------------------------------


def settling_times(t, y, y_ref, step_times, *, tol: float, t_end: float | None = None) -> np.ndarray:
    """Settling time after each reference step, per column, from the samples.

    With steps ``s_1 < ... < s_K`` (``step_times``) the window of step k is
    the set of sample times ``W_k = {t_i : s_k <= t_i < s_{k+1}, t_i <= t_end}``
    with ``s_{K+1} = +inf`` (so the last window is ``[s_K, t_end]``, its end
    included; ``t_end`` defaults to ``t[-1]``). With ``e_i = |y_i - y_ref_i|``
    the settling time of step k is the smallest ``T >= 0`` such that
    ``e_i <= tol`` at every sample ``t_i`` of ``W_k`` with ``t_i >= s_k + T``,
    where ``s_k + T`` is ``s_k`` itself or a sample time:

    * ``T_k = 0`` if every sample of ``W_k`` is within ``tol``;
    * otherwise ``T_k = t_{j+1} - s_k``, where ``t_j`` is the last sample of
      ``W_k`` with ``e_j > tol`` and ``t_{j+1}`` the sample after it;
    * ``T_k = NaN`` if the last sample of ``W_k`` is outside ``tol`` (never
      settled within the window) or ``W_k`` holds no samples.

    Only the sample times are used (no interpolation): ``T_k`` is the first
    sample time from which the error stays within ``tol`` to the window's
    end, a conservative and reproducible value; the settling time of the
    underlying continuous signal lies in ``(t_j - s_k, t_{j+1} - s_k]``,
    i.e. at most one sample spacing earlier. ``e_i = tol`` counts as within;
    a non-finite ``e_i`` counts as outside.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, finite and strictly increasing [s].
    y : array_like, shape (N,) or (N, k)
        Signal, one column per axis.
    y_ref : float or array_like of the shape of ``y``
        Reference (the steady value after each step).
    step_times : array_like, shape (K,)
        Step times ``s_k``, finite and strictly increasing; may be empty.
    tol : float
        Settling tolerance on ``|y - y_ref|``, finite and >= 0, in the unit of ``y``.
    t_end : float, optional
        End of the last window (included); default ``t[-1]``.

    Returns
    -------
    numpy.ndarray
        ``T_k`` [s], shape (K,) for a 1-D ``y`` and (K, k) for an (N, k) one.

    Raises
    ------
    ValueError
        Mismatched shapes, a ``t`` or ``step_times`` that is not finite and
        strictly increasing, a negative or non-finite ``tol`` or ``t_end``.
    """
    t = _time(t)
    y = _signal("y", y, len(t))
    ref = _like("y_ref", y_ref, y)
    steps = _time(step_times, "step_times", "step times, shape (K,)")
    tol_f = float(tol)
    if not np.isfinite(tol_f) or tol_f < 0:
        raise ValueError(f"tol must be a finite number >= 0 (in the unit of y); got {tol_f!r}")
    if t_end is None:
        last = t[-1] if len(t) else -np.inf
    else:
        last = float(t_end)
        if not np.isfinite(last):
            raise ValueError(f"t_end must be a finite number [s] (or None for t[-1]); got {last!r}")
    with np.errstate(invalid="ignore"):
        inside = _columns(np.abs(y - ref)) <= tol_f  # NaN -> False (outside)
    out = np.full((len(steps), inside.shape[1]), np.nan)
    hi_end = int(np.searchsorted(t, last, side="right"))  # samples t_i <= t_end
    for k, s in enumerate(steps):
        lo = int(np.searchsorted(t, s, side="left"))  # first t_i >= s_k
        hi = hi_end if k + 1 == len(steps) else min(hi_end, int(np.searchsorted(t, steps[k + 1], side="left")))
        if hi <= lo:
            continue  # no samples in the window
        for c in range(inside.shape[1]):
            w = inside[lo:hi, c]
            if not w[-1]:
                continue  # outside at the end of the window: never settled
            outside = np.flatnonzero(~w)
            out[k, c] = 0.0 if outside.size == 0 else t[lo + outside[-1] + 1] - s
    return out[:, 0] if y.ndim == 1 else out


# --------------------------------------------------------------------------
# step-response specifications
# --------------------------------------------------------------------------


def step_info(t, y, y_final: float, *, y_initial: float = 0.0, settling_threshold: float = 0.02,
              rise_limits: tuple[float, float] = (0.1, 0.9)) -> dict[str, float]:
    """Time-domain specifications of one sampled step response, as python-control's ``step_info`` defines them.

    With the step ``D = y_final - y_initial`` and ``x = (y - y_initial) / D`` (the response as a fraction of
    the step, rising from 0 to 1), on the samples (no interpolation), times from ``t[0]``:

    * ``rise_time``: from the first sample with ``x >= rise_limits[0]`` to the first with
      ``x >= rise_limits[1]`` [s];
    * ``settling_time``: the first sample after the last one with ``|x - 1| >= settling_threshold``
      (``t[0]`` when there is none; NaN when the last sample is outside: not settled) [s];
    * ``overshoot``: ``100 max(0, max x - 1)`` [%]; ``undershoot``: ``100 max(0, -min x)`` [%];
    * ``peak``, ``peak_time``: the largest ``|y - y_initial|`` and when [unit of y, s].

    With ``y_initial = 0`` these are python-control's ``RiseTime``, ``SettlingTime``, ``Overshoot``,
    ``Undershoot``, ``Peak`` and ``PeakTime`` for a response starting at ``t[0] = 0`` (the test compares
    them on a linear system). ``y_final`` is the steady value the response is measured against -- for a run,
    the filtered reference's final value, so the reference filter's own lag is not counted as the loop's.

    Raises
    ------
    ValueError
        A ``t`` that is not finite and strictly increasing, a ``y`` of another length, a zero or non-finite
        step, a threshold outside (0, 1), rise limits not ``0 <= lo < hi <= 1``.
    """
    t = _time(t)
    y = np.asarray(y, dtype=float)
    if y.shape != t.shape:
        raise ValueError(f"y must have the shape of t {t.shape}; got shape {y.shape}")
    step = float(y_final) - float(y_initial)
    if not np.isfinite(step) or step == 0.0:
        raise ValueError(f"y_final - y_initial must be a finite, non-zero step; got {y_final!r} - {y_initial!r}")
    if not (0.0 < float(settling_threshold) < 1.0):
        raise ValueError(f"settling_threshold must be in (0, 1) (a fraction of the step); got {settling_threshold!r}")
    lo, hi = (float(v) for v in rise_limits)
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"rise_limits must be (lo, hi) with 0 <= lo < hi <= 1; got {rise_limits!r}")
    x = (y - float(y_initial)) / step
    first = [np.flatnonzero(x >= lim) for lim in (lo, hi)]
    rise = float(t[first[1][0]] - t[first[0][0]]) if first[0].size and first[1].size else np.nan
    outside = np.flatnonzero(np.abs(x - 1.0) >= settling_threshold)
    settled = 0 if outside.size == 0 else int(outside[-1]) + 1
    settling = float(t[settled] - t[0]) if settled < t.size else np.nan
    k = int(np.argmax(np.abs(y - float(y_initial))))
    return {
        "rise_time": rise,
        "settling_time": settling,
        "overshoot": float(100.0 * max(0.0, float(x.max()) - 1.0)),
        "undershoot": float(100.0 * max(0.0, -float(x.min()))),
        "peak": float(abs(y[k] - float(y_initial))),
        "peak_time": float(t[k] - t[0]),
    }


# --------------------------------------------------------------------------
# band violations
# --------------------------------------------------------------------------


def band_violations(t, y, y_up, y_low) -> dict:
    """Excursions of ``y`` out of the band ``[y_low, y_up]``, per column.

    The excess at a sample is ``x_i = max(y_i - y_up_i, y_low_i - y_i)``:
    positive outside the band, <= 0 inside or on an edge. An *excursion* is
    a maximal run of consecutive samples ``a..b`` strictly outside
    (``y > y_up`` or ``y < y_low``, i.e. ``x > 0``).

    * ``count`` — the number of excursions. Two outside samples in a row are
      one excursion even if one is above and the other below the band.
    * ``intervals`` — ``(t_in, t_out)`` of each excursion. Entry and exit are
      where the edge exceeded crosses zero, linearly interpolated between the
      bracketing samples: with ``g = y - y_up`` if ``y_a > y_up_a`` and
      ``g = y_low - y`` otherwise (the signed excess over the edge left),
      ``t_in = t_{a-1} + (t_a - t_{a-1}) (0 - g_{a-1}) / (g_a - g_{a-1})``,
      and likewise ``t_out`` between ``t_b`` and ``t_{b+1}`` with the edge
      exceeded at ``b``. This is the instant the linearly interpolated
      ``y`` meets the linearly interpolated edge; it equals the zero of the
      interpolated ``x`` whenever the inside sample is nearer that edge than
      the other one (the usual case: y moves less than half the band width
      per sample). An excursion that starts at the first sample has
      ``t_in = t[0]``; one that ends at the last has ``t_out = t[-1]``
      (cut there).
    * ``time_s`` — total time outside, ``sum(t_out - t_in)`` [s].
    * ``worst`` — ``max(0, max_i x_i)``: the largest excess beyond the
      nearest edge at a sample, 0 if never outside (no interpolation).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, finite and strictly increasing [s].
    y : array_like, shape (N,) or (N, k)
        Signal, one column per axis; finite.
    y_up, y_low : float or array_like of the shape of ``y``
        Upper and lower band edges, finite, ``y_up >= y_low`` at every sample.

    Returns
    -------
    dict
        ``count`` (int), ``time_s`` (float), ``worst`` (float) — numpy
        arrays of shape (k,) for an (N, k) ``y``, 0-d for a 1-D one — and
        ``intervals``: a list of ``(t_in, t_out)`` tuples for a 1-D ``y``,
        a list of k such lists for an (N, k) one.

    Raises
    ------
    ValueError
        Mismatched shapes, a ``t`` that is not finite and strictly
        increasing, non-finite values, or ``y_up < y_low`` somewhere.
    """
    t = _time(t)
    y = _signal("y", y, len(t))
    up = _like("y_up", y_up, y)
    low = _like("y_low", y_low, y)
    for name, v in (("y", y), ("y_up", up), ("y_low", low)):
        bad = np.argwhere(~np.isfinite(v))
        if bad.size:
            raise ValueError(
                f"{name} must be finite (truncate the run at its last finite sample); "
                f"got {name}[{', '.join(map(str, bad[0]))}] = {float(v[tuple(bad[0])])!r}"
            )
    crossed = np.argwhere(up < low)
    if crossed.size:
        i = tuple(crossed[0])
        raise ValueError(
            f"y_up must be >= y_low at every sample; got y_up = {float(up[i])!r} < y_low = {float(low[i])!r} "
            f"at index {', '.join(map(str, i))} (t = {float(t[i[0]])!r})"
        )
    g_up, g_low = _columns(y - up), _columns(low - y)
    excess = np.maximum(g_up, g_low)
    n_col = excess.shape[1]
    count = np.zeros(n_col, dtype=int)
    time_s = np.zeros(n_col)
    worst = np.zeros(n_col)
    intervals: list[list[tuple[float, float]]] = []
    for c in range(n_col):
        x = excess[:, c]
        flags = np.concatenate([[0], (x > 0).astype(np.int8), [0]])
        edges = np.diff(flags)
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
        runs = []
        for a, b in zip(starts, ends):
            if a == 0:
                t_in = t[0]
            else:
                g = g_up[:, c] if g_up[a, c] > 0 else g_low[:, c]
                frac = -g[a - 1] / (g[a] - g[a - 1])  # g[a-1] <= 0 < g[a]: in [0, 1)
                t_in = t[a - 1] + (t[a] - t[a - 1]) * min(max(frac, 0.0), 1.0)
            if b == len(t) - 1:
                t_out = t[-1]
            else:
                g = g_up[:, c] if g_up[b, c] > 0 else g_low[:, c]
                frac = g[b] / (g[b] - g[b + 1])  # g[b+1] <= 0 < g[b]: in (0, 1]
                t_out = t[b] + (t[b + 1] - t[b]) * min(max(frac, 0.0), 1.0)
            runs.append((float(t_in), float(t_out)))
        intervals.append(runs)
        count[c] = len(runs)
        time_s[c] = sum(t_out - t_in for t_in, t_out in runs)
        worst[c] = max(0.0, float(np.max(x))) if len(x) else 0.0
    if y.ndim == 1:
        return {"count": count[0], "time_s": time_s[0], "worst": worst[0], "intervals": intervals[0]}
    return {"count": count, "time_s": time_s, "worst": worst, "intervals": intervals}


# --------------------------------------------------------------------------
# control effort
# --------------------------------------------------------------------------


def control_effort(t, u) -> dict:
    """Peak and integral of the Euclidean norm of the control.

    With ``n(t) = ||u(t)||_2`` (the norm over the columns of ``u``; ``|u|``
    for a 1-D ``u``):

    * ``peak = max_i n(t_i)`` (NaN without samples);
    * ``integral = trapezoid(n, t) = sum_i (t_{i+1} - t_i) (n_i + n_{i+1}) / 2``
      (0 with fewer than two samples).

    Non-finite values of ``u`` propagate (NaN results).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, finite and strictly increasing [s].
    u : array_like, shape (N,) or (N, k)
        Control vector, one column per component.

    Returns
    -------
    dict
        ``peak`` and ``integral`` (floats; ``integral`` in the unit of ``u`` times s).
    """
    t = _time(t)
    u = _signal("u", u, len(t))
    u_norm = np.linalg.norm(_columns(u), axis=1)
    return {
        "peak": float(np.max(u_norm)) if len(t) else float("nan"),
        "integral": float(trapezoid(u_norm, t)) if len(t) > 1 else 0.0,
    }


#: the output signals :func:`tracking_metrics` reads (a run that keeps only these can be scored)
TRACKING_SIGNALS = ("xi", "xi_d", "u", "y_up", "y_low")


def tracking_metrics(res: SimulationResult, *, transient_s: float = 1.0) -> dict:
    """Per-axis metrics of a run, in degrees, plus control-effort metrics.

    Reads the signals :data:`TRACKING_SIGNALS` of ``res`` (and its times and diagnosis).

    Returns
    -------
    dict
        ``max_error_deg``, ``max_error_after_transient_deg`` (after
        ``transient_s``), ``iae_deg_s``, ``band_distance_deg`` (3 each),
        ``band_left`` (bool), ``u_norm_peak``, ``u_norm_integral``
        (:func:`control_effort` of ``u``), ``t_end`` and ``transient_s``.
    """
    t = res.t
    xi = np.degrees(res.signal("xi"))
    e = xi - np.degrees(res.signal("xi_d"))
    effort = control_effort(t, res.signal("u"))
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
        "u_norm_peak": effort["peak"],
        "u_norm_integral": effort["integral"],
        "t_end": float(res.t_end),
    }
