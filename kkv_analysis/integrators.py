"""Integrator pieces shared by the reference path and the compiled engine.

* :class:`FixedStepRK4`: the classical fourth-order Runge-Kutta method with a
  fixed step, as a ``scipy.integrate.OdeSolver`` so that the reference
  simulation drives it exactly like scipy's adaptive solvers (``step()``,
  ``dense_output()``, ``status``). scipy offers no fixed-step method; this
  class exists so that both engines can run the same fixed-step scheme.
* Kernels (numba ``register_jitable``: plain Python from Python, inlined in
  the compiled engine): :func:`rk4_combine`, :func:`hermite_eval` (the cubic
  Hermite dense output of a fixed step) and :func:`rk_dense_eval` (scipy's
  ``RkDenseOutput`` polynomial for the Dormand-Prince pair of ``RK45``).

The fixed step grid is anchored at the solver's start time: step ``k`` ends
at ``t0 + k h`` (computed, not accumulated, so no drift), and the last step
is shortened to end exactly at ``t_bound``.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable
from scipy.integrate import DenseOutput, OdeSolver

__all__ = [
    "FixedStepRK4", "rk4_combine", "hermite_eval", "hermite_eval_into", "rk_dense_eval", "fixed_step_end",
    "rk4_single_step",
]


@register_jitable
def rk4_combine(y: np.ndarray, h: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray):
    """y + h/6 (k1 + 2 k2 + 2 k3 + k4)."""
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@register_jitable
def fixed_step_end(t0: float, k: int, h: float, t_bound: float) -> float:
    """End of fixed step number ``k`` (1-based) from ``t0``, clipped to ``t_bound``.

    A remainder shorter than 1e-9 h is absorbed into the last step, so the
    grid never produces a sliver step at the bound.
    """
    t_new = t0 + k * h
    if t_new > t_bound or t_bound - t_new <= 1e-9 * h:
        return t_bound
    return t_new


@register_jitable
def hermite_eval(t: float, t_old: float, h: float, y0: np.ndarray, f0: np.ndarray, y1: np.ndarray, f1: np.ndarray):
    """Cubic Hermite interpolant of a step from (y0, f0) at t_old to (y1, f1) at t_old + h."""
    s = (t - t_old) / h
    s2 = s * s
    s3 = s2 * s
    return (
        (2.0 * s3 - 3.0 * s2 + 1.0) * y0
        + (s3 - 2.0 * s2 + s) * h * f0
        + (-2.0 * s3 + 3.0 * s2) * y1
        + (s3 - s2) * h * f1
    )


@register_jitable
def hermite_eval_into(
    out: np.ndarray, t: float, t_old: float, h: float, y0: np.ndarray, f0: np.ndarray, y1: np.ndarray, f1: np.ndarray
) -> None:
    """:func:`hermite_eval` written into ``out``, element by element with no temporary array (the same
    operations in the same order: the compiled engine's sampling)."""
    s = (t - t_old) / h
    s2 = s * s
    s3 = s2 * s
    a0, b0 = 2.0 * s3 - 3.0 * s2 + 1.0, (s3 - 2.0 * s2 + s) * h
    a1, b1 = -2.0 * s3 + 3.0 * s2, (s3 - s2) * h
    for i in range(out.shape[0]):
        out[i] = a0 * y0[i] + b0 * f0[i] + a1 * y1[i] + b1 * f1[i]


@register_jitable
def rk_dense_eval(t: float, t_old: float, h: float, y_old: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """scipy's ``RkDenseOutput``: ``y_old + h Q [x, x^2, ..., x^order]``, ``x = (t - t_old)/h``."""
    x = (t - t_old) / h
    order = Q.shape[1]
    p = np.empty(order)
    acc = 1.0
    for j in range(order):
        acc *= x
        p[j] = acc
    return y_old + h * (Q @ p)


def rk4_single_step(fun, t: float, y: np.ndarray, f: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of size ``h`` from ``(t, y)`` with ``f = fun(t, y)`` (the step of :class:`FixedStepRK4`)."""
    k2 = fun(t + 0.5 * h, y + 0.5 * h * f)
    k3 = fun(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = fun(t + h, y + h * k3)
    return rk4_combine(y, h, f, k2, k3, k4)


class _HermiteDense(DenseOutput):
    def __init__(self, t_old, t, y0, f0, y1, f1):
        super().__init__(t_old, t)
        self.y0, self.f0, self.y1, self.f1 = y0, f0, y1, f1

    def _call_impl(self, t):
        if np.ndim(t) == 0:
            return hermite_eval(float(t), self.t_old, self.t - self.t_old, self.y0, self.f0, self.y1, self.f1)
        return np.stack([self._call_impl(float(tk)) for tk in t], axis=1)


class FixedStepRK4(OdeSolver):
    """Classical RK4 with a fixed step ``step`` (s), dense output by cubic Hermite.

    Parameters
    ----------
    fun, t0, y0, t_bound
        As for any ``scipy.integrate.OdeSolver``.
    step : float
        The fixed step; must be finite and > 0.
    **extraneous
        Tolerances and ``max_step`` of the adaptive solvers are accepted and
        ignored (a fixed-step method has none).
    """

    def __init__(self, fun, t0, y0, t_bound, step: float = 1e-3, **extraneous):
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"FixedStepRK4: step must be finite and > 0 [s]; got {step!r}")
        super().__init__(fun, t0, y0, t_bound, vectorized=False)
        self.h = float(step)
        self.t_start = float(t0)
        self.k = 0
        self.f = self.fun(self.t, self.y)
        self._last = None

    def _step_impl(self):
        t, y, f, h = self.t, self.y, self.f, self.h
        self.k += 1
        t_new = fixed_step_end(self.t_start, self.k, h, self.t_bound)
        y_new = rk4_single_step(self.fun, t, y, f, t_new - t)
        f_new = self.fun(t_new, y_new)
        self._last = (t, y, f, y_new, f_new)
        self.t, self.y, self.f = t_new, y_new, f_new
        return True, None  # a non-finite y_new is diagnosed by the simulation monitor

    @property
    def step_start(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(t, y, f) at the start of the last step (to locate an event inside it)."""
        t, y, f = self._last[0:3]
        return t, y, f

    def _dense_output_impl(self):
        t_old, y0, f0, y1, f1 = self._last
        return _HermiteDense(t_old, self.t, y0, f0, y1, f1)
