"""Loop breaking at the trim: plant P, controller side K, and the loop transfers L_i, L_o.

The closed loop is broken at the plant input u and at the plant output
y = [xi, omega] (the measured signals). Linearised at a trim
(:mod:`kkv_analysis.linear.trim`), each side is a ``control.StateSpace``:

* ``P``: ``control.linearize`` of the plant block, input ``u`` (3), outputs
  ``[xi, omega]`` (6), states ``[xi, omega, eta]``;
* ``K``: ``control.linearize`` of the sub-interconnect observer + controller
  + reference (``control.interconnect`` by name, as in the closed loop),
  inputs ``[xi, omega]`` (6), output ``u`` (3); the observer's ``u`` input is
  the controller's ``u`` output, inside K. The reference states are in K
  (autonomous, uncontrollable from y and unobservable at u) so that P and K
  together hold every closed-loop state.

Sign convention
---------------
The true interconnection has no minus sign: ``u = K y`` and ``y = P u``
(the controller computes u from the measurements; the "error" is formed
inside K). With the usual negative-feedback convention, in which the closed
loop is ``feedback(L, I)`` and the sensitivity is ``S = (I + L)^-1``, the
loop transfers are therefore

* at the plant input:  ``L_i = -K P`` (3 x 3, :func:`input_loop`),
* at the plant output: ``L_o = -P K`` (6 x 6, :func:`output_loop`).

Indeed, breaking at u: an injection ``u = w - L_i u`` gives ``u = (I +
L_i)^-1 w``, and the loop equation ``u = K P u`` is ``(I + L_i) u = 0``; so
the closed-loop poles are the poles of ``feedback(L_i, I)`` (equivalently,
the zeros of ``det(I + L_i)``), and the same holds for ``L_o``. The margin
studies assume exactly this: closed loop = ``feedback(L, I)``.

Consistency check (:func:`check_loop_poles`): the eigenvalues of the
linearised closed loop (:func:`~kkv_analysis.linear.trim.linearize_closed_loop`)
equal the poles of ``feedback(L_i, I)`` and of ``feedback(L_o, I)``. The
matrices are built from different forward differences (whole loop vs each
side), so they agree to the differencing error, not to round-off. Poles are
matched one to one (assignment on ``|a - b|``) and each pair is accepted when
``|a - b| <= rtol * max(|a|, 1)``, with ``rtol = 1e-6`` for well-conditioned
poles. A cluster of poles (another pole within ``cluster_rtol = 1e-4`` relative) is
ill-conditioned: a perturbation delta of the matrix moves a defective
eigenvalue of multiplicity m by about ``delta^(1/m)`` (the critically damped
prefilter has double poles at ``-wn``, Jordan blocks); pairs in clusters are
accepted with the looser ``cluster_tol`` (default 1e-3) and are reported
separately.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..closed_loop import ClosedLoop, build_closed_loop
from ..errors import ParameterError
from ..scenario import Scenario
from .jacobian import BlockMemo
from .trim import LINEARIZE_EPS, Trim, linearize, linearize_closed_loop

__all__ = [
    "U_NAMES",
    "Y_NAMES",
    "controller_side_system",
    "plant_and_controller",
    "input_loop",
    "output_loop",
    "closed_loop_poles_from_loop",
    "PoleComparison",
    "compare_poles",
    "check_loop_poles",
]

U_NAMES = [f"u[{i}]" for i in range(3)]
Y_NAMES = [f"xi[{i}]" for i in range(3)] + [f"omega[{i}]" for i in range(3)]


def _block(loop: ClosedLoop, name: str):
    return next(s for s in loop.system.syslist if s.name == name)


def controller_side_system(loop: ClosedLoop) -> ct.InterconnectedSystem:
    """Observer + controller + reference of ``loop``, inputs ``[xi, omega]``, output ``u`` (nonlinear)."""
    blocks = [_block(loop, n) for n in ("observer", "controller", "reference")]
    with warnings.catch_warnings():
        # the controller's diagnostic outputs (e1, ..., r) are deliberately left unused
        warnings.simplefilter("ignore", UserWarning)
        return ct.interconnect(
            blocks, inplist=Y_NAMES, inputs=Y_NAMES, outlist=U_NAMES, outputs=U_NAMES,
            name="controller_side", check_unused=False,
        )


def plant_and_controller(
    scenario: Scenario, trim: Trim, *, eps: float = LINEARIZE_EPS, loop: ClosedLoop | None = None,
    memo: BlockMemo | None = None,
) -> tuple[ct.StateSpace, ct.StateSpace]:
    """(P, K) linearised at ``trim`` (:func:`~.trim.linearize`: ``control.linearize``, steps ``eps`` and ``4 eps``, extrapolated).

    ``P``: u -> [xi, omega] (3 in, 6 out, 7 states); ``K``: [xi, omega] -> u
    (6 in, 3 out; observer, controller and reference states), each at the
    trim's sub-state and at the trim's values of its inputs. ``memo``: a
    :class:`~.jacobian.BlockMemo` shared with the closed loop's linearisation
    (:func:`~.trim.linearize_closed_loop`) of the same loop, whose block
    evaluations then serve both (the same numbers, computed once).
    """
    loop = loop or build_closed_loop(scenario)
    if list(trim.state_names) != loop.state_names:
        raise ParameterError("plant_and_controller: the trim's states do not match this loop's states")
    prm = loop.params_for(scenario)
    names = loop.state_names
    plant = _block(loop, "plant")
    xp = trim.block_state("plant")
    P = linearize(
        plant, xp, trim.u, params=prm, eps=eps, memo=memo, name="P", inputs=U_NAMES, outputs=Y_NAMES,
        states=[names[i] for i in range(*loop.block_slices["plant"].indices(len(names)))],
    )
    ksys = controller_side_system(loop)
    idx = [names.index(n) for n in ksys.state_labels]
    K = linearize(
        ksys, trim.state[idx], trim.measured, params=prm, eps=eps, memo=memo, name="K", inputs=Y_NAMES, outputs=U_NAMES,
        states=list(ksys.state_labels),
    )
    return P, K


def input_loop(P: ct.StateSpace, K: ct.StateSpace) -> ct.StateSpace:
    """Loop transfer broken at the plant input: ``L_i = -K P`` (3 x 3; closed loop = feedback(L_i, I))."""
    L = -(K * P)
    return ct.ss(L.A, L.B, L.C, L.D, name="L_i", inputs=U_NAMES, outputs=U_NAMES)


def output_loop(P: ct.StateSpace, K: ct.StateSpace) -> ct.StateSpace:
    """Loop transfer broken at the plant output: ``L_o = -P K`` (6 x 6; closed loop = feedback(L_o, I))."""
    L = -(P * K)
    return ct.ss(L.A, L.B, L.C, L.D, name="L_o", inputs=Y_NAMES, outputs=Y_NAMES)


def closed_loop_poles_from_loop(L: ct.StateSpace) -> np.ndarray:
    """Poles of ``feedback(L, I)`` (the closed loop under the negative-feedback convention)."""
    n = L.ninputs
    if L.noutputs != n:
        raise ParameterError(f"closed_loop_poles_from_loop: L must be square; got {L.noutputs} x {n}")
    return np.asarray(ct.feedback(L, np.eye(n)).poles())


@dataclass
class PoleComparison:
    """One-to-one match of two pole sets and the verdict."""

    reference: np.ndarray  # poles a (e.g. eig(A) of the linearised closed loop), matched order
    other: np.ndarray  # poles b, matched to reference
    error: np.ndarray  # |a - b| / max(|a|, 1)
    clustered: np.ndarray  # bool: a lies in a cluster (ill-conditioned)
    rtol: float
    cluster_tol: float
    passed: bool

    @property
    def max_error(self) -> float:
        """Largest scaled error over the well-separated poles."""
        e = self.error[~self.clustered]
        return float(e.max()) if e.size else 0.0

    @property
    def max_cluster_error(self) -> float:
        e = self.error[self.clustered]
        return float(e.max()) if e.size else 0.0

    def summary(self) -> dict:
        return {
            "n": int(self.reference.size),
            "n_clustered": int(self.clustered.sum()),
            "max_error": self.max_error,
            "max_cluster_error": self.max_cluster_error,
            "rtol": self.rtol,
            "cluster_tol": self.cluster_tol,
            "passed": self.passed,
        }


def compare_poles(
    a: np.ndarray, b: np.ndarray, *, rtol: float = 1e-6, cluster_rtol: float = 1e-4, cluster_tol: float = 1e-3
) -> PoleComparison:
    """Match pole sets ``a`` and ``b`` one to one and check ``|a - b| <= tol * max(|a|, 1)``.

    ``tol`` is ``rtol`` for a well-separated pole and ``cluster_tol`` for a
    pole of ``a`` that has another pole of ``a`` within ``cluster_rtol *
    max(|a|, 1)`` (multiple or near-defective eigenvalues, see the module
    docstring). Sets of different sizes fail.
    """
    a = np.asarray(a, dtype=complex).ravel()
    b = np.asarray(b, dtype=complex).ravel()
    if a.size != b.size:
        return PoleComparison(a, b, np.array([np.inf]), np.array([False]), rtol, cluster_tol, False)
    cost = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(cost)
    a, b = a[r], b[c]
    scale = np.maximum(np.abs(a), 1.0)
    err = np.abs(a - b) / scale
    gap = np.abs(a[:, None] - a[None, :]) / scale[:, None]
    np.fill_diagonal(gap, np.inf)
    clustered = gap.min(axis=1) <= cluster_rtol if a.size > 1 else np.zeros(a.size, bool)
    ok = np.where(clustered, err <= cluster_tol, err <= rtol)
    return PoleComparison(a, b, err, clustered, rtol, cluster_tol, bool(np.all(ok)))


def check_loop_poles(
    scenario: Scenario, trim: Trim, *, eps: float = LINEARIZE_EPS, rtol: float = 1e-6, cluster_tol: float = 1e-3,
    loop: ClosedLoop | None = None,
) -> dict[str, PoleComparison]:
    """The issue's consistency check: eig(A) of the linearised closed loop vs the poles from L_i and L_o.

    Returns ``{"input": ..., "output": ...}`` comparisons (``.passed``,
    ``.max_error``, ``.max_cluster_error``).
    """
    loop = loop or build_closed_loop(scenario)
    lin = linearize_closed_loop(scenario, trim, eps=eps, loop=loop)
    eig = np.linalg.eigvals(lin.A)
    P, K = plant_and_controller(scenario, trim, eps=eps, loop=loop)
    return {
        "input": compare_poles(eig, closed_loop_poles_from_loop(input_loop(P, K)), rtol=rtol, cluster_tol=cluster_tol),
        "output": compare_poles(eig, closed_loop_poles_from_loop(output_loop(P, K)), rtol=rtol, cluster_tol=cluster_tol),
    }
