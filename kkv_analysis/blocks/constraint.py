"""Output-constraint mapping Xi of (20)-(23) and its Jacobian Xi_y.

Xi is defined through its inverse (21):
``y = (y_up - y_low)/2 tanh(eta_bar) + (y_up + y_low)/2``, so
``eta_bar = Xi(y) = atanh(s)`` with ``s = (2 y - y_up - y_low)/(y_up - y_low)``,
defined for ``y_low < y < y_up``, and
``Xi_y = dXi/dy = 2 / ((y_up - y_low)(1 - s^2))`` (diagonal, elementwise).

The functions are kernels (numba ``register_jitable``), shared by the
python-control blocks and the compiled engine; see ``kinematics``. The
per-axis functions (:func:`band_position`, :func:`xi_axis`,
:func:`xi_jacobian_axis`, :func:`xi_error_axis`) are the one place each
formula is written; the array forms (1-D arrays, one entry per axis) and the
compiled law loop over them (the loops avoid the temporary arrays of
``np.where``, which dominate the compiled cost at this size).
"""

from __future__ import annotations

import math

import numpy as np

from .kernel import kernel

__all__ = ["band_position", "xi_axis", "xi_jacobian_axis", "xi_error_axis", "normalised_position", "xi_error", "xi_map", "xi_map_inverse", "xi_map_jacobian", "BAND_EDGE_MARGIN"]

# A run stops with ``band_left`` when the distance to the band edge, 1 - max|s|
# (s the normalised position, see normalised_position), falls to this value.
# Not 0: Xi_y = 2 / ((y_up - y_low)(1 - s^2)) is unbounded at the edge, so an
# adaptive integrator that approaches it smoothly shrinks its step without end
# and never takes a step across (the edge is an asymptote of the law, not a
# crossing). At 1 - |s| = 1e-6, Xi = atanh(s) is about 7.25 and Xi_y about
# 5e5 / (y_up - y_low): the law is still defined, the output is 1e-6 of the
# half-band from the edge (7e-8 deg for the paper's +-2 deg), and the exit is a
# located event (a sign change of 1 - max|s| - BAND_EDGE_MARGIN on an accepted
# step) instead of an integrator failure.
BAND_EDGE_MARGIN = 1e-6


@kernel
def band_position(y: float, y_up: float, y_low: float) -> float:
    """s = (2 y - y_up - y_low) / (y_up - y_low) of one axis: in (-1, 1) inside the band (the one place s is
    written; every function here calls it)."""
    return (2.0 * y - y_up - y_low) / (y_up - y_low)


@kernel
def xi_axis(s: float) -> float:
    """Xi = atanh(s) (20) of one axis at its :func:`band_position` ``s``; NaN outside the band."""
    return math.atanh(s) if abs(s) < 1.0 else np.nan


@kernel
def xi_jacobian_axis(s: float, y_up: float, y_low: float) -> float:
    """Xi_y = 2 / ((y_up - y_low)(1 - s^2)) (24) of one axis at its :func:`band_position` ``s``; NaN outside."""
    return 2.0 / ((y_up - y_low) * (1.0 - s * s)) if abs(s) < 1.0 else np.nan


@kernel
def xi_error_axis(y: float, y_d: float, y_up: float, y_low: float) -> float:
    """e1 = Xi(y) - Xi(y_d) (22) of one axis, both through the same band; NaN where either is outside it."""
    s, s_d = band_position(y, y_up, y_low), band_position(y_d, y_up, y_low)
    return math.atanh(s) - math.atanh(s_d) if abs(s) < 1.0 and abs(s_d) < 1.0 else np.nan


@kernel
def normalised_position(y: np.ndarray, y_up: np.ndarray, y_low: np.ndarray) -> np.ndarray:
    """s in (-1, 1) inside the band; |s| >= 1 means the band is left (:func:`band_position` per axis)."""
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = band_position(y[i], y_up[i], y_low[i])
    return out


@kernel
def xi_map(y: np.ndarray, y_up: np.ndarray, y_low: np.ndarray) -> np.ndarray:
    """eta_bar = Xi(y, y_up, y_low) (20) of 1-D arrays; NaN outside the band."""
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = xi_axis(band_position(y[i], y_up[i], y_low[i]))
    return out


@kernel
def xi_error(y: np.ndarray, y_d: np.ndarray, y_up: np.ndarray, y_low: np.ndarray) -> np.ndarray:
    """e1 = Xi(y) - Xi(y_d) of (22), both through the same band; NaN where either is outside it."""
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = xi_error_axis(y[i], y_d[i], y_up[i], y_low[i])
    return out


@kernel
def xi_map_inverse(eta_bar: np.ndarray, y_up: np.ndarray, y_low: np.ndarray) -> np.ndarray:
    """y = Xi^-1(eta_bar, y_up, y_low) (21)."""
    return 0.5 * (y_up - y_low) * np.tanh(eta_bar) + 0.5 * (y_up + y_low)


@kernel
def xi_map_jacobian(y: np.ndarray, y_up: np.ndarray, y_low: np.ndarray) -> np.ndarray:
    """Diagonal of Xi_y = dXi/dy (24) of 1-D arrays; NaN outside the band."""
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = xi_jacobian_axis(band_position(y[i], y_up[i], y_low[i]), y_up[i], y_low[i])
    return out
