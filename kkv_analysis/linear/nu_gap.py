"""The Vinnicombe nu-gap between two LTI plants of the same size and time base.

Vinnicombe (1993; *Uncertainty and Feedback*, 2001, Def. 3.1) defines, with ``P~(jw) = P(jw)^H``,
``Psi(P1, P2) = (I + P2 P2~)^(-1/2) (P2 - P1) (I + P1~ P1)^(-1/2)`` and

    delta_nu(P1, P2) = sup_w sigma_max(Psi(P1, P2)(jw))   if det(I + P2~ P1)(jw) != 0 for every w
                                                           and its winding condition holds,
                     = 1                                   otherwise.

The winding condition, as it is evaluated here: ``f(w) = det(I + P2(jw)^H P1(jw))`` traversed for ``w`` from
``-inf`` to ``+inf`` (the unit circle for a discrete plant) winds counterclockwise about 0 exactly
``eta(P1) - eta(P2)`` times, ``eta`` the number of poles in the open right half plane (outside the unit
circle). ``f(-w)`` is the conjugate of ``f(w)`` and ``f`` is real at 0 and at infinity (the Nyquist
frequency), so the winding is the change of ``arg f`` over ``[0, inf)`` divided by ``pi``. This orientation is
the one MathWorks' published ``gapmetric`` example needs (``1/(s - 0.001)`` and ``1/(s + 0.001)``: nu-gap
0.0020, tests/test_nu_gap.py). Plants with poles on the imaginary axis (the unit circle) are refused: the
indented contour they need is not implemented.

For SISO plants ``sigma_max(Psi) = |P1 - P2| / sqrt((1 + |P1|^2)(1 + |P2|^2))``, the chordal distance of
the two Nyquist points on the Riemann sphere. The sup is taken on the default frequency grid of both plants
(:func:`.lti.frequency_grid`) and at infinity, refined between grid points (:func:`.disk._worst_frequency`).
Written here because python-control has no nu-gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from kkv_analysis.errors import ParameterError

from .disk import _worst_frequency
from .lti import _as_ss, _dt, _freqresp, frequency_grid
from .margin_results import _Result

__all__ = ["NuGap", "nu_gap"]

#: ``|det(I + P2~ P1)|`` at or below this counts as zero (the determinant is 1 where both plants vanish).
DET_ATOL = 1e-12
#: The winding is counted on a grid refined until ``arg f`` moves less than this between neighbours [rad]
#: (at most ``WINDING_REFINEMENTS`` halvings).
WINDING_STEP = math.pi / 8
WINDING_REFINEMENTS = 12


@dataclass(frozen=True)
class NuGap(_Result):
    """The nu-gap between two plants (:func:`nu_gap`).

    Attributes
    ----------
    value : float
        ``delta_nu`` in [0, 1].
    frequency : float
        Where ``sigma_max(Psi)`` peaks [rad/s] (``inf`` at high frequency); NaN when the condition fails.
    condition_met : bool
        Whether ``det(I + P2~ P1)`` stays away from 0 and winds ``eta(P1) - eta(P2)`` times.
    winding : int
        Counterclockwise windings of ``det(I + P2~ P1)`` about 0 over the whole axis (0 when it vanishes).
    eta1, eta2 : int
        Open right-half-plane (outside the unit circle) poles of ``P1`` and ``P2``.
    """

    value: float
    frequency: float
    condition_met: bool
    winding: int
    eta1: int
    eta2: int


def _poles_outside(P, name: str) -> int:
    poles = np.linalg.eigvals(np.asarray(P.A, dtype=float)) if P.nstates else np.zeros(0)
    dt = _dt(P)
    r = np.abs(poles) - 1.0 if dt > 0 else poles.real
    scale = max(1.0, float(np.max(np.abs(poles)))) if poles.size else 1.0
    if np.any(np.abs(r) <= 1e-10 * scale):
        where = "unit circle" if dt > 0 else "imaginary axis"
        k = int(np.argmin(np.abs(r)))
        raise ParameterError(f"{name}: a pole on the {where} ({complex(poles[k]):.6g}); the nu-gap is computed "
                             "here for plants without such poles (the indented contour they need is not implemented)")
    return int(np.sum(r > 0))


def _inv_sqrt(H: np.ndarray) -> np.ndarray:
    """``H^(-1/2)`` of a batch of Hermitian positive definite matrices (eigendecomposition)."""
    lam, V = np.linalg.eigh(H)
    return (V / np.sqrt(lam)[:, None, :]) @ np.conj(np.swapaxes(V, 1, 2))


def _psi_norm(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
    """``sigma_max(Psi)`` for responses ``R1``, ``R2`` of shape (N, p, m)."""
    p, m = R1.shape[1:]
    R2h = np.conj(np.swapaxes(R2, 1, 2))
    R1h = np.conj(np.swapaxes(R1, 1, 2))
    left = _inv_sqrt(np.eye(p)[None] + R2 @ R2h)
    right = _inv_sqrt(np.eye(m)[None] + R1h @ R1)
    return np.linalg.svd(left @ (R2 - R1) @ right, compute_uv=False)[:, 0]


def nu_gap(P1: Any, P2: Any, *, omega: Any = None) -> NuGap:
    """The Vinnicombe nu-gap ``delta_nu(P1, P2)`` (module docstring).

    Parameters
    ----------
    P1, P2 : control.StateSpace or control.TransferFunction
        Plants of the same size and time base, without poles on the imaginary axis (unit circle).
    omega : array_like, optional
        Frequency grid [rad/s] for the sup (augmented with both plants' resonances); default the dense grid
        of :func:`.lti.frequency_grid`.

    Returns
    -------
    NuGap
    """
    P1, P2 = _as_ss(P1, "P1"), _as_ss(P2, "P2")
    if (P1.noutputs, P1.ninputs) != (P2.noutputs, P2.ninputs):
        raise ParameterError(f"P2: must have P1's size {P1.noutputs}x{P1.ninputs}; got {P2.noutputs}x{P2.ninputs}")
    if _dt(P1) != _dt(P2):
        raise ParameterError(f"P2: must share P1's time base (dt = {_dt(P1):g} s); got dt = {_dt(P2):g} s")
    eta1, eta2 = _poles_outside(P1, "P1"), _poles_outside(P2, "P2")
    dt = _dt(P1)
    w = frequency_grid(omega, P1, P2)
    w = np.unique(np.concatenate([[0.0], w]))
    continuous = dt == 0

    def f_det(x: np.ndarray) -> np.ndarray:
        R1, R2 = _freqresp(P1, x), _freqresp(P2, x)
        return np.linalg.det(np.eye(P1.ninputs)[None] + np.conj(np.swapaxes(R2, 1, 2)) @ R1)

    # the winding of det(I + P2~ P1) over [0, inf): refine where arg moves by more than WINDING_STEP
    f = f_det(w)
    if continuous:
        D1, D2 = np.asarray(P1.D, dtype=float), np.asarray(P2.D, dtype=float)
        f_inf = float(np.linalg.det(np.eye(P1.ninputs) + D2.T @ D1))
    for _ in range(WINDING_REFINEMENTS):
        jump = np.abs(np.angle(f[1:] / np.where(f[:-1] == 0, 1.0, f[:-1]))) > WINDING_STEP
        if not np.any(jump):
            break
        mid = np.sqrt(w[:-1][jump] * w[1:][jump]) if w[0] > 0 else 0.5 * (w[:-1][jump] + w[1:][jump])
        w = np.unique(np.concatenate([w, mid]))
        f = f_det(w)
    vanishes = bool(np.min(np.abs(f)) <= DET_ATOL or (continuous and abs(f_inf) <= DET_ATOL))
    winding = 0
    if not vanishes:
        phase = np.unwrap(np.angle(f))
        if continuous:
            phase = np.append(phase, phase[-1] + np.angle(f_inf / f[-1]))
        winding = int(round((phase[-1] - phase[0]) / math.pi))
    met = (not vanishes) and winding == eta1 - eta2
    if not met:
        return NuGap(value=1.0, frequency=math.nan, condition_met=False, winding=winding, eta1=eta1, eta2=eta2)

    def psi(x) -> float | np.ndarray:
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        v = _psi_norm(_freqresp(P1, xs), _freqresp(P2, xs))
        return v if np.ndim(x) else float(v[0])

    best, w_best, _, _, _ = _worst_frequency(psi, w, psi(w), True)
    if continuous:
        D1 = np.asarray(P1.D, dtype=complex)[None]
        D2 = np.asarray(P2.D, dtype=complex)[None]
        at_inf = float(_psi_norm(D1, D2)[0])
        if at_inf > best:
            best, w_best = at_inf, math.inf
    return NuGap(value=min(float(best), 1.0), frequency=float(w_best), condition_met=True, winding=winding,
                 eta1=eta1, eta2=eta2)
