"""Attitude kinematics and rigid-body terms of the KKV, eqs (1), (3)-(5).

Vector ordering follows the paper: ``xi = [theta (pitch), psi (yaw), gamma
(roll)]``, ``omega = [omega_z, omega_y, omega_x]``, ``J = diag(Jz, Jy, Jx)``.

Two versions of the gyroscopic term are provided because the paper's two
statements of it disagree:

* :func:`gyroscopic_euler` integrates the Euler equations of (1), e.g.
  ``Jx wx' + (Jz - Jy) wy wz = Mx``, i.e. ``J w' = f_euler(w) + M`` with
  ``f_euler = [(Jx - Jy) wx wy, (Jz - Jx) wz wx, (Jy - Jz) wy wz]``
  (this is also ``-w x (J w)``, the physical rigid body);
* :func:`gyroscopic_paper` is ``f`` exactly as printed in (5),
  ``[(Jy - Jx) wx wy, (Jx - Jz) wz wx, (Jz - Jy) wy wz]``, which is the
  negative of the above.

The plant always uses the physical form; the controller and observer use the
model selected by their ``model`` parameter (default: as printed).

Every function here is a *kernel*: plain numpy on arrays and floats, marked
with ``kernel`` (numba's ``register_jitable``, see :mod:`.kernel`), compiled
inline into its callers: the fused engine (:mod:`kkv_analysis.engine`) and
the blocks' compiled array forms (:func:`~.kernel.compiled`); called from
Python it runs as ordinary Python. Each formula is written once:
:func:`kinematics_into` (G and its inverse), :func:`gyroscopic_euler_axis`
(the Euler term) and :func:`nominal_h_axis` (h); the array forms call them.
"""

from __future__ import annotations

import numpy as np

from .kernel import inline_kernel, kernel

__all__ = [
    "kinematic_matrix",
    "kinematic_matrix_inverse",
    "kinematic_determinant",
    "gyroscopic_euler",
    "gyroscopic_euler_axis",
    "gyroscopic_paper",
    "gyroscopic",
    "gyroscopic_signed",
    "nominal_h",
    "kinematics_into",
    "MODEL_SIGN",
]

# sign of f in h = J^-1 f for each nominal model: the paper's (5) is -(1)
MODEL_SIGN = {"paper": -1.0, "euler": 1.0}


@inline_kernel
def kinematics_into(x: np.ndarray, i_xi: int, out: np.ndarray, i_G: int, i_Gi: int) -> None:
    """G(xi) of (4) and its closed-form inverse, for ``xi = x[i_xi:i_xi + 3]``, written row-major into
    ``out[i_G:i_G + 9]`` (G) and ``out[i_Gi:i_Gi + 9]`` (G^-1) from one evaluation of the trigonometric
    functions: the one place both matrices are written (the compiled engine's form;
    :func:`kinematic_matrix` and :func:`kinematic_matrix_inverse` call it).

    G maps body rates [wz, wy, wx] to [theta', psi', gamma']. Derivation of
    the inverse (defined for cos(theta) != 0): the first two rows of G act on
    [wz, wy] only and form ``[[c, s], [-s/ct, c/ct]]`` with inverse
    ``[[c, -s ct], [s, c ct]]``; the third row then gives ``wx = gamma' - tt
    (s wz - c wy)``. Composing, ``G^-1 = [[c, -s ct, 0], [s, c ct, 0], [0,
    st, 1]]`` with ``st = sin(theta)`` (check: row 3 of G times G^-1 column 2
    is ``tt s (-s ct) - tt c (c ct) + st = -st + st = 0``).

    Like every ``_into`` kernel, it takes whole arrays and integer offsets
    into them, no slices: inlined into the engine's right-hand side, a slice
    would be a new array view with its own reference count.
    """
    th, gm = x[i_xi], x[i_xi + 2]
    c, s = np.cos(gm), np.sin(gm)
    ct, tt, st = np.cos(th), np.tan(th), np.sin(th)
    out[i_G], out[i_G + 1], out[i_G + 2] = c, s, 0.0
    out[i_G + 3], out[i_G + 4], out[i_G + 5] = -s / ct, c / ct, 0.0
    out[i_G + 6], out[i_G + 7], out[i_G + 8] = tt * s, -tt * c, 1.0
    out[i_Gi], out[i_Gi + 1], out[i_Gi + 2] = c, -s * ct, 0.0
    out[i_Gi + 3], out[i_Gi + 4], out[i_Gi + 5] = s, c * ct, 0.0
    out[i_Gi + 6], out[i_Gi + 7], out[i_Gi + 8] = 0.0, st, 1.0


@kernel
def kinematic_matrix(xi: np.ndarray) -> np.ndarray:
    """G(xi) of (4), mapping body rates [wz, wy, wx] to [theta', psi', gamma'] (:func:`kinematics_into`).

    Parameters
    ----------
    xi : ndarray, shape (3,)
        [theta, psi, gamma] in rad.
    """
    out = np.empty(18)
    kinematics_into(xi, 0, out, 0, 9)
    return out[:9].reshape((3, 3))


@kernel
def kinematic_matrix_inverse(xi: np.ndarray) -> np.ndarray:
    """Closed-form inverse of G(xi) (4); defined for cos(theta) != 0 (:func:`kinematics_into`)."""
    out = np.empty(18)
    kinematics_into(xi, 0, out, 0, 9)
    return out[9:].reshape((3, 3))


@kernel
def kinematic_determinant(xi: np.ndarray) -> float:
    """det G(xi) = +1 / cos(theta) (expansion along the third column of (4)).

    The paper's (12) prints ``-1/cos(theta)``; the sign is audited elsewhere.
    """
    return 1.0 / np.cos(xi[0])


@kernel
def gyroscopic_euler_axis(i: int, wz: float, wy: float, wx: float, inertia) -> float:
    """Element ``i`` (order [z, y, x]) of the physical gyroscopic torque f_euler of (1) at omega = [wz, wy, wx].

    The one place the Euler term is written: :func:`gyroscopic_euler`,
    :func:`nominal_h_axis` and the plant's kernel call it per axis.
    """
    jz, jy, jx = inertia[0], inertia[1], inertia[2]
    if i == 0:
        return (jx - jy) * wx * wy
    if i == 1:
        return (jz - jx) * wz * wx
    return (jy - jz) * wy * wz


@kernel
def gyroscopic_euler(omega: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Physical gyroscopic torque of (1), ordered [z, y, x]; ``J w' = f + M``."""
    f = np.empty(3)
    for i in range(3):
        f[i] = gyroscopic_euler_axis(i, omega[0], omega[1], omega[2], inertia)
    return f


@kernel
def gyroscopic_paper(omega: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """The term f(xi, omega) exactly as printed in (5) (the negative of (1))."""
    return -gyroscopic_euler(omega, inertia)


@kernel
def gyroscopic_signed(omega: np.ndarray, inertia: np.ndarray, sign: float) -> np.ndarray:
    """``sign * f_euler``: f of (1) for ``sign = +1``, of (5) for ``sign = -1`` (see :data:`MODEL_SIGN`)."""
    return sign * gyroscopic_euler(omega, inertia)


@kernel
def nominal_h_axis(i: int, wz: float, wy: float, wx: float, inertia: np.ndarray, sign: float) -> float:
    """Element ``i`` (order [z, y, x]) of h = J^-1 f of (5) (``sign = -1``) or of (1) (``sign = +1``) at
    omega = [wz, wy, wx].

    The one place the formula is written: :func:`nominal_h` and the compiled
    engine's allocation-free observer, NDO and DOBC kernels call it per axis
    (with the rates as floats, so that the compiled kernels pass no array).
    """
    j_i = inertia[0] if i == 0 else (inertia[1] if i == 1 else inertia[2])  # no run-time index into a tuple
    return sign * gyroscopic_euler_axis(i, wz, wy, wx, inertia) / j_i


@kernel
def nominal_h(omega: np.ndarray, inertia: np.ndarray, sign: float) -> np.ndarray:
    """h = J^-1 f of (5) (``sign = -1``) or of (1) (``sign = +1``), as a vector ([z, y, x])."""
    h = np.empty(3)
    for i in range(3):
        h[i] = nominal_h_axis(i, omega[0], omega[1], omega[2], inertia, sign)
    return h


def gyroscopic(omega: np.ndarray, inertia: np.ndarray, model: str) -> np.ndarray:
    """f for ``model`` = ``"paper"`` (5) or ``"euler"`` (1)."""
    return gyroscopic_signed(omega, inertia, MODEL_SIGN[model])
