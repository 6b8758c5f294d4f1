"""The H-infinity norm of a stable LTI system, computed as a norm (SLICOT AB13DD).

``||G||_inf = sup_w sigma_max(G(jw))`` (``G(exp(j w dt))`` in discrete time) by the two-step Hamiltonian
method of Bruinsma and Steinbuch (1990), which refines the Boyd-Balakrishnan bisection (1990) with a
quadratically convergent level-set iteration and returns the peak frequency with the norm: SLICOT AB13DD
through python-control's :func:`control.linfnorm` (slycot is a dependency of the project already). Used by
the gang of four (:mod:`.gang_of_four`) and the classical stability margin ``min |1 + L| = 1 / ||S||_inf``
(:mod:`.classical`).
"""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np

from kkv_analysis.errors import ParameterError

from .lti import _as_ss, _dt

__all__ = ["HINF_RTOL", "hinf_norm"]

#: Relative accuracy of the H-infinity norms (AB13DD's ``tol``).
HINF_RTOL = 1e-10


def hinf_norm(G: Any, tol: float = HINF_RTOL) -> tuple[float, float]:
    """``(||G||_inf, peak frequency [rad/s])`` of a stable system (``(inf, NaN)`` when it is not stable).

    SLICOT AB13DD through :func:`control.linfnorm` (module docstring). A static system's norm is
    ``sigma_max(D)`` at every frequency, reported at 0.
    """
    G = _as_ss(G, "G")
    if not (isinstance(tol, (int, float)) and 0.0 < tol < 1e-2):
        raise ParameterError(f"tol: must be a relative accuracy in (0, 0.01); got {tol!r}")
    if G.nstates == 0:
        return float(np.linalg.norm(np.asarray(G.D, dtype=float), 2)), 0.0
    poles = np.linalg.eigvals(np.asarray(G.A, dtype=float))
    unstable = np.any(np.abs(poles) >= 1.0) if _dt(G) > 0 else np.any(poles.real >= 0.0)
    if unstable:
        return math.inf, math.nan
    gpeak, fpeak = control.linfnorm(G, tol)
    return float(gpeak), float(fpeak)
