"""The gang of four at plant input and output, and their H-infinity norms computed as norms.

For the loop ``u = -K y`` (negative feedback, ``K`` as :func:`.disk.simultaneous_disk_margin` takes it;
the KKV loop's :func:`.loops.plant_and_controller` returns ``+K``, so pass ``-K``), the closed-loop maps
(Astrom and Murray, *Feedback Systems*, 2nd ed., Sec. 12.1, written for MIMO loops):

* ``S_o = (I + P K)^-1`` and ``T_o = P K S_o = I - S_o`` at the plant output (output disturbance to output;
  reference and sensor noise to output);
* ``S_i = (I + K P)^-1`` and ``T_i = K P S_i = I - S_i`` at the plant input (input disturbance to the
  plant's input; the loop broken there);
* ``PS = P S_i = S_o P`` (load disturbance at the plant input to the output) and ``KS = K S_o = S_i K``
  (sensor noise to the control): the same map at either end (push-through), so listed once each.

Their H-infinity norms, ``||G||_inf = sup_w sigma_max(G(jw))``, are computed as norms, not read off a grid:
SLICOT AB13DD (through python-control's :func:`control.linfnorm`, slycot being a dependency of the
project already), the two-step Hamiltonian method of Bruinsma and Steinbuch (1990), which refines the
Boyd-Balakrishnan bisection (1990) with a quadratically convergent level-set iteration and returns the peak
frequency with the norm. ``||S||_inf`` is the inverse of the S-based (skew +1) disk margin's ``alpha`` for
a SISO loop, ``1 / ||S_o||_inf`` the distance of a SISO ``L(jw)`` to -1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from kkv_analysis.errors import ParameterError

from .disk import _check_pk, _sensitivity
from .hinf import HINF_RTOL, hinf_norm
from .lti import _derived, _dt, _freqresp, _static, stability
from .margin_results import _Result

__all__ = ["GANG_NAMES", "HINF_RTOL", "ClosedLoopNorm", "GangOfFour", "gang_of_four", "gang_of_four_norms",
           "hinf_norm", "sigma_max_curves"]

#: The six closed-loop maps, in the order they are reported, with what each transmits.
GANG_NAMES = {
    "S_i": "sensitivity at the plant input, (I + K P)^-1",
    "T_i": "complementary sensitivity at the plant input, K P (I + K P)^-1",
    "S_o": "sensitivity at the plant output, (I + P K)^-1",
    "T_o": "complementary sensitivity at the plant output, P K (I + P K)^-1",
    "PS": "load disturbance at the plant input to the output, P (I + K P)^-1",
    "KS": "sensor noise to the control, K (I + P K)^-1",
}


@dataclass(frozen=True)
class ClosedLoopNorm(_Result):
    """The H-infinity norm of one closed-loop map.

    Attributes
    ----------
    name : str
        One of :data:`GANG_NAMES`.
    norm : float
        ``sup_w sigma_max(G(jw))`` (a gain factor; ``inf`` for an unstable map).
    norm_db : float
        The same in dB.
    peak_frequency : float
        Where it is reached [rad/s] (0 for a static peak, ``inf`` at high frequency; NaN when unstable).
    """

    name: str
    norm: float
    norm_db: float
    peak_frequency: float


@dataclass(frozen=True)
class GangOfFour(_Result):
    """The H-infinity norms of the gang of four at plant input and output (:func:`gang_of_four_norms`).

    Attributes
    ----------
    status : str
        Nominal stability of the loop (no norms unless stable).
    norms : tuple of ClosedLoopNorm
        ``S_i, T_i, S_o, T_o, PS, KS`` in that order (empty unless stable).
    tol : float
        Relative accuracy of each norm.
    dt : float
        Sampling period [s] (0 for continuous time).
    method : str
        How the norms were computed.
    """

    status: str
    norms: tuple[ClosedLoopNorm, ...] = ()
    tol: float = HINF_RTOL
    dt: float = 0.0
    method: str = ""

    def norm(self, name: str) -> ClosedLoopNorm:
        """The norm of the map ``name`` (one of :data:`GANG_NAMES`)."""
        for n in self.norms:
            if n.name == name:
                return n
        raise ParameterError(f"name: must be one of {sorted(GANG_NAMES)} (of a stable loop); got {name!r}")


def gang_of_four(P: Any, K: Any) -> dict[str, control.StateSpace]:
    """The six closed-loop maps of :data:`GANG_NAMES` of the loop ``u = -K y`` (module docstring).

    The sensitivities and the two cross maps are the ones the disk margins build (memoised by content,
    :func:`.lti._derived`), so nothing is formed twice at an operating point.
    """
    P, K = _check_pk(P, K)
    nu, ny = P.ninputs, P.noutputs
    KP = _derived("series", lambda: K * P, K, P)
    PK = _derived("series", lambda: P * K, P, K)
    S_i, S_o = _sensitivity(KP), _sensitivity(PK)
    T_i = _derived("complementary", lambda: control.feedback(KP, _static(np.eye(nu), KP), sign=-1), KP)
    T_o = _derived("complementary", lambda: control.feedback(PK, _static(np.eye(ny), PK), sign=-1), PK)
    PS = _derived("feedback", lambda: control.feedback(P, K, sign=-1), P, K)
    KS = _derived("feedback", lambda: control.feedback(K, P, sign=-1), K, P)
    return {"S_i": S_i, "T_i": T_i, "S_o": S_o, "T_o": T_o, "PS": PS, "KS": KS}


def gang_of_four_norms(P: Any, K: Any, tol: float = HINF_RTOL) -> GangOfFour:
    """The H-infinity norms and peak frequencies of :func:`gang_of_four` (``u = -K y``).

    Returns
    -------
    GangOfFour
        With no norms unless the nominal loop is stable (an unstable loop's maps have no finite norm; a
        marginal one's are infinite).
    """
    P, K = _check_pk(P, K)
    status = stability(_derived("series", lambda: K * P, K, P))[0]
    method = ("H-infinity norm by SLICOT AB13DD (Bruinsma and Steinbuch 1990, via control.linfnorm), "
              f"relative accuracy {tol:g}")
    if status != "stable":
        return GangOfFour(status=status, tol=tol, dt=_dt(P), method=method)
    norms = []
    for name, G in gang_of_four(P, K).items():
        value, w = hinf_norm(G, tol)
        db = 20.0 * math.log10(value) if value > 0 else -math.inf
        norms.append(ClosedLoopNorm(name=name, norm=value, norm_db=db, peak_frequency=w))
    return GangOfFour(status=status, norms=tuple(norms), tol=tol, dt=_dt(P), method=method)


def sigma_max_curves(P: Any, K: Any, omega: np.ndarray) -> dict[str, np.ndarray]:
    """``sigma_max(G(jw))`` of each map of :func:`gang_of_four` over ``omega`` [rad/s] (for the figure)."""
    out = {}
    for name, G in gang_of_four(P, K).items():
        r = _freqresp(G, np.asarray(omega, dtype=float))
        out[name] = np.linalg.svd(r, compute_uv=False)[:, 0]
    return out
