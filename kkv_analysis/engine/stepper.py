"""Compiled integration of one segment: scipy's RK45 step by step, and fixed-step RK4.

:func:`rk45_segment` is scipy's ``RK45`` (``scipy.integrate._ivp.rk``)
re-expressed in numba, decision for decision: the initial step of
``select_initial_step``, the step-size clamp to ``[10 ulp(t), max_step]``,
the RMS error norm with ``scale = atol + rtol max(|y|, |y_new|)``, the
factors ``SAFETY = 0.9``, ``MIN_FACTOR = 0.2``, ``MAX_FACTOR = 10`` with the
"no growth after a rejection" rule, the clip of the last step to the bound,
and the dense output ``RkDenseOutput``. The Butcher tableau (A, B, C, E, P)
is read from ``scipy.integrate.RK45`` itself. Written by hand because no
library offers a compiled adaptive integrator that calls a numba
right-hand side without a Python round trip per evaluation; matching scipy
exactly makes the compiled trajectories agree with the reference path to
round-off (see ``tests/test_engine.py``).

:func:`rk4_segment` is the fixed-step classical RK4 of
:class:`kkv_analysis.integrators.FixedStepRK4`, with the same kernels.

Both functions run at most ``step_budget`` steps, then return so that the
Python driver can check the wall clock, report progress and resume (the
solver state lives in the arrays passed in). After each accepted step they
sample the dense output on the output grid and evaluate the stop
conditions; on a stop they return without sampling that step, leaving the
step's data (``y_old``, ``K`` or ``f``) for the driver to locate the event.

Arrays are copied element by element, never by slice assignment
(``a[:] = b``): numba compiles the shape-mismatch error of a slice
assignment (the formatting of its message) into each function that has one,
seconds of a cold compile for a copy that cannot mismatch here.

State array ``st`` (float64): ``[t, h_abs, t_old, n_rhs, n_steps, k_out,
n_samples, monitor_code, h_prev, k_fixed]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..blocks.input_delay import history_append
from ..integrators import fixed_step_end, hermite_eval_into, rk_dense_eval
from .fused import WS_SIZE, closed_loop_rhs_into, monitor_code_into, monitored_slopes

__all__ = [
    "rk45_segment",
    "rk4_segment",
    "rk4_start",
    "rk45_start",
    "rk45_dense",
    "RUNNING",
    "FINISHED",
    "FAILED",
    "EVENT",
    "T", "H_ABS", "T_OLD", "N_RHS", "N_STEPS", "K_OUT", "N_SAMPLES", "CODE", "H_PREV", "K_FIXED",
    "ST_SIZE",
]

RUNNING, FINISHED, FAILED, EVENT = 0, 1, 2, 3
T, H_ABS, T_OLD, N_RHS, N_STEPS, K_OUT, N_SAMPLES, CODE, H_PREV, K_FIXED = range(10)
ST_SIZE = 10

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0


@njit(cache=True)
def _rms(v):
    return np.sqrt(np.sum(v * v) / v.size)


@njit(cache=True)
def rk45_initial_step(t0, y0, f0, t_bound, max_step, rtol, atol, P, st):
    """scipy's ``select_initial_step`` for an order-4 error estimator (one RHS call)."""
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    scale = atol + np.abs(y0) * rtol
    d0 = _rms(y0 / scale)
    d1 = _rms(f0 / scale)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    if not h0 > 0.0:
        # f0 so large (or not finite) that the step underflowed: scipy would divide by zero below. The
        # smallest step is taken instead; the segment then fails (non-finite f) or runs into its budgets,
        # each a named diagnosis (simulation.preflight stops such runs at t = 0 before they start)
        return 0.0
    y1 = y0 + h0 * f0
    f1 = np.empty(y0.size)
    closed_loop_rhs_into(t0 + h0, y1, P, np.empty(WS_SIZE), f1)
    st[N_RHS] += 1
    d2 = _rms((f1 - f0) / scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 5.0)
    return min(100.0 * h0, h1, interval, max_step)


@njit(cache=True)
def rk45_start(t0, y, f, t_bound, max_step, rtol, atol, P, st):
    """Start a segment as scipy's RK45 constructor does: f = fun(t0, y), initial step."""
    closed_loop_rhs_into(t0, y, P, np.empty(WS_SIZE), f)
    st[N_RHS] += 1
    st[T] = t0
    st[H_ABS] = rk45_initial_step(t0, y, f, t_bound, max_step, rtol, atol, P, st)


@njit(cache=True)
def rk4_start(t0, y, f, P, st):
    """Start a fixed-step segment as FixedStepRK4 does: f = fun(t0, y), step counter 0."""
    closed_loop_rhs_into(t0, y, P, np.empty(WS_SIZE), f)
    st[N_RHS] += 1
    st[T] = t0
    st[K_FIXED] = 0


@njit(cache=True)
def rk45_dense(t, t_old, h, y_old, K, Pd):
    """Dense output of the last step (scipy ``RK45.dense_output``): Q = K^T P."""
    return rk_dense_eval(t, t_old, h, y_old, K.T @ Pd)


@njit(cache=True)
def _sample(t_out, out_t, out_x, st, t_old, t_new, y_new, dense_kind, h, y_old, K, Pd, f_old, f_new, w):
    """Store the dense output at every output time in [t_old, t_new] not yet passed (``w``: scratch of
    ``K.shape[0]``)."""
    k = int(st[K_OUT])
    ns = int(st[N_SAMPLES])
    n_st = K.shape[0]
    while k < t_out.size and t_out[k] <= t_new:
        tk = t_out[k]
        if tk >= t_old:
            out_t[ns] = tk
            if tk >= t_new:
                for i in range(y_new.size):
                    out_x[ns, i] = y_new[i]
            elif dense_kind == 0:
                # rk_dense_eval without temporaries: y_old + h K^T (P [x, x^2, ...])
                x = (tk - t_old) / h
                for s_ in range(n_st):
                    acc, xp = 0.0, 1.0
                    for j in range(Pd.shape[1]):
                        xp *= x
                        acc += Pd[s_, j] * xp
                    w[s_] = acc
                for i in range(y_old.size):
                    acc = 0.0
                    for s_ in range(n_st):
                        acc += w[s_] * K[s_, i]
                    out_x[ns, i] = y_old[i] + h * acc
            else:
                hermite_eval_into(out_x[ns], tk, t_old, h, y_old, f_old, y_new, f_new)
            ns += 1
        k += 1
    st[K_OUT] = k
    st[N_SAMPLES] = ns


@njit(cache=True)
def _accepted(t, t_new, h, t_bound, y, P, ws, st, prev_slope, theta_max, slope_min,
              t_out, out_t, out_x, dense_kind, y_old, K, Pd, f_old, f_new, w):
    """Bookkeeping after an accepted step from t to t_new (y already holds the new state).

    Records the step (and, with an input delay, appends the new point to the pack's history: the driver
    reserved room for a chunk of steps), evaluates the stop conditions (EVENT, without sampling
    the step: the driver locates the event on its dense output), else samples
    the output grid, updates the reference slope signs and returns FINISHED
    at the bound or RUNNING.
    """
    st[T_OLD] = t
    st[T] = t_new
    st[H_PREV] = h
    if P.in_delay > 0.0:  # the input delay's history: u and u' at the accepted point (blocks.input_delay)
        history_append(P.hist_t, P.hist_y, P.hist_n, t_new, y, P.u_lo, f_new, P.u_hi - P.u_lo)
    code = monitor_code_into(t_new, y, P, ws, prev_slope, theta_max, slope_min)
    if code != 0:
        st[CODE] = code
        return EVENT
    _sample(t_out, out_t, out_x, st, t, t_new, y, dense_kind, h, y_old, K, Pd, f_old, f_new, w)
    monitored_slopes(P, ws, prev_slope)  # dg/du at y, as monitor_code_into left it
    if t_new >= t_bound:
        return FINISHED
    return RUNNING


@njit(cache=True, nogil=True)
def rk45_segment(
    y, f, y_old, K, t_bound, max_step, rtol, atol, A, B, C, E, Pd, P, st, step_budget,
    t_out, out_t, out_x, prev_slope, theta_max, slope_min,
):
    """Advance scipy's RK45 towards ``t_bound`` for at most ``step_budget`` steps.

    Returns RUNNING (budget spent), FINISHED (at ``t_bound``), FAILED (step
    size underflow, as scipy's "Required step size is less than spacing
    between numbers.") or EVENT (a stop condition, code in ``st[CODE]``,
    after the accepted step from ``st[T_OLD]`` to ``st[T]``).
    """
    n_stages = B.size
    n = y.size
    ys = np.empty(n)  # stage argument
    y_new = np.empty(n)
    ws = np.empty(WS_SIZE)  # the fused right-hand side's scratch
    w = np.empty(K.shape[0])  # the dense output's scratch
    for _ in range(step_budget):
        t = st[T]
        if t == t_bound:
            return FINISHED
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = st[H_ABS]
        if h_abs > max_step:
            h_abs = max_step
        elif h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        st[N_STEPS] += 1
        while not accepted:
            if h_abs < min_step:
                return FAILED
            h = h_abs
            t_new = t + h
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            for i in range(n):  # K[0] = f
                K[0, i] = f[i]
            for s in range(1, n_stages):
                for i in range(n):
                    acc = 0.0
                    for j in range(s):
                        acc += A[s, j] * K[j, i]
                    ys[i] = y[i] + acc * h
                closed_loop_rhs_into(t + C[s] * h, ys, P, ws, K[s])
            for i in range(n):
                acc = 0.0
                for j in range(n_stages):
                    acc += B[j] * K[j, i]
                y_new[i] = y[i] + h * acc
            closed_loop_rhs_into(t + h, y_new, P, ws, K[n_stages])
            st[N_RHS] += n_stages
            err2 = 0.0
            for i in range(n):
                acc = 0.0
                for j in range(n_stages + 1):
                    acc += E[j] * K[j, i]
                scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                q = acc * h / scale
                err2 += q * q
            error_norm = np.sqrt(err2 / n)
            if error_norm < 1.0:
                if error_norm == 0.0:
                    factor = MAX_FACTOR
                else:
                    factor = SAFETY * error_norm ** (-0.2)
                    if not factor < MAX_FACTOR:
                        factor = MAX_FACTOR
                if rejected and factor > 1.0:
                    factor = 1.0
                h_abs *= factor
                accepted = True
            else:
                factor = SAFETY * error_norm ** (-0.2)
                if not factor > MIN_FACTOR:  # also catches a NaN error norm, as Python's max(0.2, nan)
                    factor = MIN_FACTOR
                h_abs *= factor
                rejected = True
        for i in range(n):
            y_old[i] = y[i]
            y[i] = y_new[i]
            f[i] = K[n_stages, i]
        st[H_ABS] = h_abs
        status = _accepted(t, t_new, h, t_bound, y, P, ws, st, prev_slope, theta_max, slope_min,
                           t_out, out_t, out_x, 0, y_old, K, Pd, f, f, w)
        if status != RUNNING:
            return status
    return RUNNING


@njit(cache=True, nogil=True)
def rk4_segment(
    y, f, y_old, f_old, t_start, h_fixed, t_bound, P, st, step_budget, t_out, out_t, out_x, prev_slope, theta_max,
    slope_min,
):
    """Advance fixed-step RK4 (steps ending at ``t_start + k h``) towards ``t_bound``.

    Same returns as :func:`rk45_segment` (never FAILED). ``st[K_FIXED]`` is
    the index of the last step taken in this segment.
    """
    no_stages = np.empty((0, 0))  # the Hermite dense output needs no RK stages
    no_w = np.empty(0)
    n = y.size
    ws = np.empty(WS_SIZE)  # the fused right-hand side's scratch
    ys = np.empty(n)  # stage argument
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    for _ in range(step_budget):
        t = st[T]
        if t == t_bound:
            return FINISHED
        st[K_FIXED] += 1
        st[N_STEPS] += 1
        t_new = fixed_step_end(t_start, int(st[K_FIXED]), h_fixed, t_bound)
        h = t_new - t
        # the stages of rk4_single_step (FixedStepRK4), element by element with no temporary array
        for i in range(n):
            ys[i] = y[i] + 0.5 * h * f[i]
        closed_loop_rhs_into(t + 0.5 * h, ys, P, ws, k2)
        for i in range(n):
            ys[i] = y[i] + 0.5 * h * k2[i]
        closed_loop_rhs_into(t + 0.5 * h, ys, P, ws, k3)
        for i in range(n):
            ys[i] = y[i] + h * k3[i]
        closed_loop_rhs_into(t + h, ys, P, ws, k4)
        h6 = h / 6.0  # rk4_combine: y + h/6 (k1 + 2 k2 + 2 k3 + k4)
        for i in range(n):
            y_old[i] = y[i]
            f_old[i] = f[i]
            y[i] = y[i] + h6 * (f[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        closed_loop_rhs_into(t_new, y, P, ws, f)
        st[N_RHS] += 4
        status = _accepted(t, t_new, h, t_bound, y, P, ws, st, prev_slope, theta_max, slope_min,
                           t_out, out_t, out_x, 1, y_old, no_stages, no_stages, f_old, f, no_w)
        if status != RUNNING:
            return status
    return RUNNING
