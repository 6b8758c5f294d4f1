"""Describing functions of the super-twisting observer: its linear equivalent at a finite error amplitude.

The linearisation at the trim (:mod:`.trim`) is exact only for infinitesimal
perturbations, and the STDO (46) is strongly nonlinear near its equilibrium
``e = 0``: its error enters through

* the square-root path ``f1(e) = k_p1 |e|^(1/2) tanh(e / eps_s)``, in parallel
  with the linear gain ``k_d e``; its derivative at ``e = 0`` is 0, so the
  linearisation drops it entirely, but at an amplitude ``A`` it acts as a gain
  that grows like ``sqrt(A)``;
* the integral path ``p2' = k_p2 tanh(e / eps_s)``: gain ``k_p2 / eps_s`` at
  ``e = 0``, less once ``A`` approaches ``eps_s`` (tanh saturates).

For a sinusoidal error ``e = A sin(theta)`` the describing function of an odd
static nonlinearity ``f`` is the first Fourier coefficient over ``A``:

    ``N(A) = (1 / (pi A)) integral_0^{2 pi} f(A sin theta) sin theta d theta``

(Gelb and Vander Velde, *Multiple-input describing functions and nonlinear
system design*, 1968, ch. 2), computed here by adaptive quadrature
(:func:`scipy.integrate.quad`). For ``A << eps_s``, ``tanh(e/eps_s) ~ e/eps_s``
and ``f1(e) ~ (k_p1/eps_s) |e|^(1/2) e``, whose describing function is in
closed form: ``N1(A) = (k_p1/eps_s) sqrt(A) (4/pi) integral_0^{pi/2}
sin^{5/2} = (k_p1/eps_s) sqrt(A) (4/pi) (sqrt(pi)/2) Gamma(7/4)/Gamma(9/4)
= 0.91531... (k_p1/eps_s) sqrt(A)`` -- the reference value of the tests.

:func:`stdo_equivalent` replaces the two nonlinear paths by their describing
functions: an observer with ``k_d + N1(A)`` and with an integral gain whose
linearisation is ``k_p2 N_tanh(A)``. The margins of the loop with that
observer are the quasi-linear (describing-function) margins at error
amplitude ``A``: an approximation (one harmonic, one channel's amplitude at a
time) that says how far the infinitesimal margins are from those at a finite
amplitude, not a proof of either.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from scipy import integrate, optimize, special

from ..blocks.observer import ObserverParams
from ..errors import ParameterError

__all__ = [
    "describing_gain",
    "sqrt_path_gain",
    "integral_path_gain",
    "SMALL_AMPLITUDE_COEFFICIENT",
    "stdo_equivalent",
    "amplitude_for_linear_gain",
]

#: ``(4/pi) (sqrt(pi)/2) Gamma(7/4) / Gamma(9/4)``: the describing function of ``|e|^(1/2) e`` is this times ``sqrt(A)``.
SMALL_AMPLITUDE_COEFFICIENT = (4.0 / math.pi) * (math.sqrt(math.pi) / 2.0) * special.gamma(7 / 4) / special.gamma(9 / 4)


def describing_gain(f: Callable[[float], float], A: float) -> float:
    """First-harmonic gain ``N(A)`` of an odd static nonlinearity ``f`` for the input ``A sin(theta)``.

    By symmetry of an odd ``f``, ``N(A) = (4 / (pi A)) integral_0^{pi/2} f(A sin t) sin t dt``.
    """
    if not (isinstance(A, (int, float)) and math.isfinite(A) and A > 0):
        raise ParameterError(f"A: the amplitude must be finite and > 0; got {A!r}")
    val, _ = integrate.quad(lambda t: f(A * math.sin(t)) * math.sin(t), 0.0, math.pi / 2, epsabs=0.0,
                            epsrel=1e-12, limit=200)
    return 4.0 * val / (math.pi * A)


def _eps(p: ObserverParams) -> float:
    if p.sign_smoothing <= 0.0:
        raise ParameterError(
            "observer.sign_smoothing: the describing functions need the smoothed sign (eps_s > 0); got "
            f"{p.sign_smoothing!r}")
    return float(p.sign_smoothing)


def sqrt_path_gain(p: ObserverParams, A: float) -> float:
    """``N1(A)`` of ``k_p1 |e|^(1/2) tanh(e / eps_s)`` (module docstring)."""
    eps = _eps(p)
    return p.k_p1 * describing_gain(lambda e: math.sqrt(abs(e)) * math.tanh(e / eps), A)


def integral_path_gain(p: ObserverParams, A: float) -> float:
    """``k_p2 N_tanh(A)``: the describing function of the integral path ``k_p2 tanh(e / eps_s)``."""
    eps = _eps(p)
    return p.k_p2 * describing_gain(lambda e: math.tanh(e / eps), A)


def stdo_equivalent(p: ObserverParams, A: float) -> ObserverParams:
    """The observer whose linearisation at ``e = 0`` is the describing-function equivalent at amplitude ``A``.

    ``k_d -> k_d + N1(A)`` (the square-root path, which the linearisation
    drops, becomes a linear gain in parallel) and ``k_p2 -> k_p2 N_tanh(A)
    eps_s`` (so that the linearised integral gain ``k_p2' / eps_s`` equals
    ``k_p2 N_tanh(A)``). ``k_p1`` is kept: its linearisation at ``e = 0`` is 0.
    """
    eps = _eps(p)
    return dataclasses.replace(p, k_d=p.k_d + sqrt_path_gain(p, A), k_p2=integral_path_gain(p, A) * eps)


def amplitude_for_linear_gain(p: ObserverParams, k_d_equivalent: float) -> float:
    """The smallest error amplitude ``A`` at which ``k_d + N1(A) = k_d_equivalent``.

    ``N1`` rises like ``sqrt(A)`` while ``A << eps_s`` and falls like
    ``A^(-1/2)`` once tanh saturates (``f1 ~ k_p1 sqrt|e| sign e``), with one
    maximum in between; the root is sought on the rising branch, below the
    maximum (located on a log grid and refined).

    Raises
    ------
    ParameterError
        If ``k_d_equivalent <= k_d`` (the square-root path only adds gain) or
        above ``k_d + max_A N1(A)``.
    """
    extra = float(k_d_equivalent) - p.k_d
    if not extra > 0:
        raise ParameterError(
            f"k_d_equivalent: must exceed observer.k_d = {p.k_d:g} (the |e|^(1/2) path only adds gain); got "
            f"{k_d_equivalent!r}")
    eps = _eps(p)
    logs = np.linspace(math.log(eps) - 40.0, math.log(eps) + 10.0, 201)
    gains = np.array([sqrt_path_gain(p, math.exp(a)) for a in logs])
    k = int(np.argmax(gains))
    res = optimize.minimize_scalar(lambda a: -sqrt_path_gain(p, math.exp(a)),
                                   bounds=(logs[max(k - 1, 0)], logs[min(k + 1, len(logs) - 1)]), method="bounded")
    a_peak, n_peak = float(res.x), -float(res.fun)
    if n_peak < extra:
        raise ParameterError(
            f"k_d_equivalent = {k_d_equivalent:g}: the |e|^(1/2) path adds at most {n_peak:.4g} (at A = "
            f"{math.exp(a_peak):.3g}), so no amplitude reaches k_d + {extra:.4g}")
    return float(math.exp(optimize.brentq(lambda a: sqrt_path_gain(p, math.exp(a)) - extra, logs[0], a_peak,
                                          xtol=1e-12, rtol=1e-12)))
