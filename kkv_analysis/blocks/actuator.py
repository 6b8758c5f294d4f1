"""Non-affine actuator maps g(u) of (2), (6) and Section 4.

The paper sets ``g[u] = diag(tanh u1, tanh u2, tanh u3) u``, i.e.
``g_i(u_i) = u_i tanh(u_i)``, acting at acceleration level in (6)/(8) (the
torque is ``J g(u)``). That map is even and non-negative, with
``dg/du = tanh u + u sech^2 u`` vanishing at ``u = 0``: it can produce no
negative acceleration and the law (61), which divides by ``dg/du``, is
singular at ``u = 0``. The toolkit reproduces it as printed (``"u_tanh_u"``)
and offers maps that satisfy the standard non-affine controllability
assumption ``0 < g_min <= dg/du <= g_max``:

* ``"linear_plus_tanh"``: ``g(u) = u + a tanh(u)``, slope
  ``1 + a sech^2 u`` in ``[min(1, 1+a), max(1, 1+a)]``, needs ``a > -1``;
* ``"linear"``: ``g(u) = b u`` (for linear analysis), ``b > 0``.

:func:`g_pair` writes the maps once, for one command (numba
``register_jitable``, see ``kinematics``); the engine's :func:`actuator_into`
and the array forms :func:`g_map`, :func:`g_slope` call it, and the blocks'
:func:`actuator_map`, :func:`actuator_slope` run the array forms compiled.
The kind enters them as its integer :data:`KIND_CODE`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..parameters import Validated, param
from .kernel import compiled, inline_kernel, kernel

__all__ = [
    "ActuatorParams",
    "actuator_map",
    "actuator_slope",
    "actuator_inverse",
    "slope_bounds",
    "g_pair",
    "g_map",
    "g_slope",
    "g_scalar",
    "g_slope_scalar",
    "actuator_into",
    "KIND_CODE",
]

KINDS = ("u_tanh_u", "linear_plus_tanh", "linear")
# integer code of each kind, as the compiled kernels take it
KIND_CODE = {kind: i for i, kind in enumerate(KINDS)}


@dataclass(frozen=True)
class ActuatorParams(Validated):
    """Actuator map g(u), the same on the three axes."""

    section = "actuator"
    kind: str = param(
        "linear_plus_tanh",
        domain="choice",
        choices=KINDS,
        doc="map: 'u_tanh_u' (paper, Sec. 4), 'linear_plus_tanh' (u + a tanh u), 'linear' (b u)",
    )
    a: float = param(0.5, domain="open_range", lo=-1.0, doc="tanh weight of 'linear_plus_tanh'")
    b: float = param(1.0, domain="positive", doc="slope of 'linear'")

    @property
    def code(self) -> int:
        """Integer code of ``kind`` for the kernels :func:`g_map`, :func:`g_slope`."""
        return KIND_CODE[self.kind]


@kernel
def g_pair(u: float, code: int, a: float, b: float) -> tuple[float, float]:
    """``(g(u), dg/du)`` of one command, one ``tanh``: the one place the maps are written.

    ``code`` is :data:`KIND_CODE` of the kind. Every other form calls it:
    :func:`g_scalar`, :func:`g_slope_scalar`, the compiled engine's
    :func:`actuator_into` and the array forms :func:`g_map`, :func:`g_slope`.
    """
    if code == 0:
        t = np.tanh(u)
        return u * t, t + u * (1.0 - t * t)
    if code == 1:
        t = np.tanh(u)
        return u + a * t, 1.0 + a * (1.0 - t * t)
    return b * u, b * 1.0


@kernel
def g_scalar(u: float, code: int, a: float, b: float) -> float:
    """g(u) of one command (:func:`g_pair`)."""
    return g_pair(u, code, a, b)[0]


@kernel
def g_slope_scalar(u: float, code: int, a: float, b: float) -> float:
    """dg/du of one command (:func:`g_pair`)."""
    return g_pair(u, code, a, b)[1]


@kernel
def _g_elementwise(u: np.ndarray, code: int, a: float, b: float, which: int) -> np.ndarray:
    """Entry ``which`` of :func:`g_pair` (0: g, 1: dg/du) of every element of ``u`` (the shape of ``u``)."""
    flat = u.reshape(u.size)
    out = np.empty(flat.size)
    for i in range(flat.size):
        out[i] = g_pair(flat[i], code, a, b)[which]
    return out.reshape(u.shape)


@kernel
def g_map(u: np.ndarray, code: int, a: float, b: float) -> np.ndarray:
    """g(u) elementwise of an array of commands (:func:`g_pair` per element; the shape of ``u``)."""
    return _g_elementwise(u, code, a, b, 0)


@kernel
def g_slope(u: np.ndarray, code: int, a: float, b: float) -> np.ndarray:
    """dg/du elementwise of an array of commands (:func:`g_pair` per element; the shape of ``u``)."""
    return _g_elementwise(u, code, a, b, 1)


@inline_kernel
def actuator_into(x: np.ndarray, i_u: int, n: int, code: int, a: float, b: float, out: np.ndarray, i_g: int,
                  i_dg: int) -> None:
    """:func:`g_pair` of each ``u = x[i_u:i_u + n]`` written into ``out[i_g:i_g + n]`` (g) and
    ``out[i_dg:i_dg + n]`` (dg/du) (the compiled engine's form, on whole arrays and offsets)."""
    for i in range(n):
        g, dg = g_pair(x[i_u + i], code, a, b)
        out[i_g + i] = g
        out[i_dg + i] = dg


_g_map_compiled = compiled(g_map)
_g_slope_compiled = compiled(g_slope)


def actuator_map(u: np.ndarray, p: ActuatorParams) -> np.ndarray:
    """g(u) elementwise [rad/s^2] for commands ``u`` (the compiled :func:`g_map`)."""
    return _g_map_compiled(np.asarray(u, dtype=float, order="C"), p.code, float(p.a), float(p.b))


def actuator_slope(u: np.ndarray, p: ActuatorParams) -> np.ndarray:
    """dg/du elementwise (the diagonal of the Jacobian used in (60), (61); the compiled :func:`g_slope`)."""
    return _g_slope_compiled(np.asarray(u, dtype=float, order="C"), p.code, float(p.a), float(p.b))


def slope_bounds(p: ActuatorParams) -> tuple[float, float]:
    """(inf, sup) of dg/du over the real line (analytic, per kind).

    ``u tanh u``: slope 0 at u = 0, tending to +-1 at +-infinity, with an
    interior maximum of about 1.1997 (where ``tanh u + u sech^2 u`` peaks)
    and minimum -1.1997; the infimum is therefore negative: not monotone.
    """
    if p.kind == "u_tanh_u":
        # extremum of s(u) = tanh u + u sech^2 u: s'(u) = 2 sech^2 u (1 - u tanh u) = 0
        # at u tanh u = 1, u* = 1.19967864..., s(u*) = tanh u* + u* (1 - tanh^2 u*)
        u_star = 1.1996786402577337
        t = np.tanh(u_star)
        peak = float(t + u_star * (1 - t * t))
        return (-peak, peak)
    if p.kind == "linear_plus_tanh":
        return (min(1.0, 1.0 + p.a), max(1.0, 1.0 + p.a))
    return (p.b, p.b)


def actuator_inverse(target: np.ndarray, p: ActuatorParams) -> np.ndarray:
    """u with g(u) = target, for the invertible maps (Newton, monotone g).

    For ``"u_tanh_u"`` the non-negative branch is returned where
    ``target >= 0``; a negative target has no preimage and gives NaN.
    """
    target = np.asarray(target, dtype=float)
    if p.kind == "linear":
        return target / p.b
    if p.kind == "u_tanh_u":
        u = np.where(target >= 0, np.sqrt(np.maximum(target, 0.0)) + 0.5, np.nan)
    else:
        u = target / (1.0 + max(p.a, 0.0))
    for _ in range(60):
        step = (actuator_map(u, p) - target) / np.maximum(actuator_slope(u, p), 1e-12)
        u = u - step
        if np.all(~np.isfinite(step) | (np.abs(step) < 1e-14 * (1 + np.abs(u)))):
            break
    return u
