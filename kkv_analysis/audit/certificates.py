"""The LMI certificates of the audit checked rigorously: exact rational arithmetic and interval matrices.

The SDP solver (:mod:`.lmi`) finds the certificates; this module decides whether they are certificates:

* :func:`sym_q_records` -- ``Q`` of (30): ``sym(Q) = (Q + Q^T)/2`` in exact rationals, decided by
  :func:`~kkv_analysis.audit.certifiers.check_positive_definite`; when it is not positive definite, the exact
  rational vector ``v`` with ``v^T sym(Q) v <= 0`` refutes (30) and, through the Rayleigh quotient
  ``lambda_min <= v^T S v / v^T v``, the rate ``gamma`` of (68);
* :func:`rate_records` -- a rate certificate ``P`` for matrices ``A_i``: ``P > 0`` and
  ``-(A_i^T P + P A_i + 2 alpha P) > 0`` decided exactly in rationals (every float taken exactly), at the
  largest of a few rates just below the solver's for which all pass;
* :func:`region_records` -- the same certificate between the grid points: the operating region (band slope
  ``Xi_y``, pitch, roll) split into cells, the LMI matrix enclosed over each cell by ``arb`` ball arithmetic
  (entries of ``G`` of (4) as enclosures of sin, cos, tan over the cell) and decided by an interval
  LDL^T: if every pivot of the ball factorisation is > 0, every matrix in the cell is positive definite.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from flint import arb, ctx, fmpq

from ..linear.exact import to_fmpq
from .certifiers import check_positive_definite, iv
from .exact import record

__all__ = ["sym_q_records", "rate_records", "region_records", "RATE_BACKOFF"]

#: The rates tried below the solver's: alpha * factor, the first for which every exact check passes is kept.
RATE_BACKOFF = (1.0, 1 - 1e-7, 1 - 1e-5, 1 - 1e-3, 1 - 1e-2, 0.9, 0.5)


def _q(x: Any) -> fmpq:
    return to_fmpq(x)


def _sym_exact(M: np.ndarray) -> list[list[fmpq]]:
    n = M.shape[0]
    half = fmpq(1, 2)
    return [[(_q(M[i, j]) + _q(M[j, i])) * half for j in range(n)] for i in range(n)]


def sym_q_records(k_xi: float, k_xi0: float) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """(30): is sym(Q) > 0 for Q = [[0, -I], [k_xi0 I, k_xi I]]? Exactly, with a witness vector when not."""
    eye = np.eye(3)
    Q = np.block([[np.zeros((3, 3)), -eye], [k_xi0 * eye, k_xi * eye]])
    S = _sym_exact(Q)
    res = check_positive_definite(S, name="sym(Q) of (30)")
    info: dict[str, Any] = {"pd": res.to_dict(), "positive_definite": res.positive_definite}
    if res.positive_definite:
        return [record("sym(Q) of (30) is positive definite", f"k_xi = {k_xi!r}, k_xi0 = {k_xi0!r} (exact)",
                       res.method, "proven", pd=res.to_dict())], info
    rayleigh = to_fmpq(res.witness_rayleigh) if "(" not in res.witness_rayleigh else None
    info["rayleigh_bound"] = res.witness_rayleigh if rayleigh is None else float(arb(rayleigh).mid())
    info["rayleigh_bound_exact"] = res.witness_rayleigh
    quad = res.witness_value
    return [record("sym(Q) of (30) is not positive definite: the exact vector v gives v^T sym(Q) v <= 0, so "
                   "-E^T Q E supplies no decay along E = v", f"k_xi = {k_xi!r}, k_xi0 = {k_xi0!r} (exact binary "
                   "values)", res.method, "counterexample", pd=res.to_dict(), v_T_S_v=quad,
                   rayleigh_bound_on_lambda_min=res.witness_rayleigh)], info


def _lyapunov_exact(A: np.ndarray, P: list[list[fmpq]], alpha: fmpq) -> list[list[fmpq]]:
    """-(A^T P + P A + 2 alpha P) in exact rationals (A's floats taken exactly)."""
    n = A.shape[0]
    Aq = [[_q(A[i, j]) for j in range(n)] for i in range(n)]
    PA = [[sum((P[i][k] * Aq[k][j] for k in range(n) if Aq[k][j] != 0), fmpq(0)) for j in range(n)]
          for i in range(n)]
    two_a = 2 * alpha
    return [[-(PA[j][i] + PA[i][j] + two_a * P[i][j]) for j in range(n)] for i in range(n)]


def rate_records(As: list[np.ndarray], P: np.ndarray, alpha: float, *, what: str, region: str
                 ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Check a rate certificate exactly: P > 0 and -(A_i^T P + P A_i + 2 alpha' P) > 0 for every A_i.

    ``alpha'`` is the largest of ``alpha * RATE_BACKOFF`` for which every check passes (the solver's own rate
    is tight to its tolerance). Returns the records and a summary (``alpha_exact``, per-matrix least pivots).
    """
    Pq = _sym_exact(np.asarray(P, dtype=float))
    p_res = check_positive_definite(Pq, name="P")
    info: dict[str, Any] = {"P_positive_definite": p_res.to_dict(), "alpha_solver": alpha, "alpha_exact": None}
    if not p_res.positive_definite:
        return [record(f"{what}: P > 0", "the certificate P as returned (exact)", p_res.method, "searched",
                       pd=p_res.to_dict())], info
    tried = []
    for factor in RATE_BACKOFF:
        a = float(alpha) * factor
        aq = _q(a)
        fails = None
        least = math.inf
        for i, A in enumerate(As):
            r = check_positive_definite(_lyapunov_exact(A, Pq, aq), name=f"-(A[{i}]^T P + P A[{i}] + 2 alpha P)")
            least = min(least, r.least_pivot)
            if not r.positive_definite:
                fails = i
                break
        tried.append({"alpha": a, "passed": fails is None, "first_failing_matrix": fails})
        if fails is None:
            info.update(alpha_exact=a, least_pivot=least, tried=tried)
            return [record(f"{what}: P > 0 and -(A_i^T P + P A_i + 2 alpha P) > 0 for all {len(As)} matrices at "
                           f"alpha = {a!r}", region, "exact rational LDL^T (python-flint fmpq) of P and of each "
                           "LMI matrix, every float of A_i and P taken exactly (Sylvester: all pivots > 0)",
                           "proven", alpha=a, least_pivot=least, P_least_pivot=p_res.least_pivot, tried=tried)], info
    info["tried"] = tried
    return [record(f"{what}: the LMI at any rate tried", region, "exact rational LDL^T", "searched",
                   tried=tried)], info


# ------------------------------------------------------------------------------------------------ between points


def _G_ball(th: arb, gm: arb) -> list[list[arb]]:
    """G of (4) over balls of pitch and roll (enclosures of every entry)."""
    c, s = iv.cos(gm), iv.sin(gm)
    ct, tt = iv.cos(th), iv.tan(th)
    return [[c, s, arb(0)], [-s / ct, c / ct, arb(0)], [tt * s, -tt * c, arb(1)]]


def composite_ball(k_xi: float, k_xi0: float, k_omega: float, k_3: float, xi_y: arb, th: arb, gm: arb
                   ) -> list[list[arb]]:
    """The linearised (e0, e1, e2, e3) error matrix of (26), (49), (63) (12 x 12) over balls of its parameters."""
    n = 12
    A = [[arb(0)] * n for _ in range(n)]
    G = _G_ball(th, gm)
    for i in range(3):
        A[i][3 + i] = arb(1)
        A[3 + i][i] = arb(-k_xi0)
        A[3 + i][3 + i] = arb(-k_xi)
        A[3 + i][6 + i] = xi_y
        A[6 + i][3 + i] = -xi_y
        A[6 + i][6 + i] = -(arb(k_omega) + arb(0.75))
        A[9 + i][9 + i] = arb(-k_3)
        for j in range(3):
            A[6 + i][9 + j] = G[i][j]
            A[9 + i][6 + j] = -G[j][i]
    return A


def _interval_pd(M: list[list[arb]]) -> tuple[bool, bool, float]:
    """Interval LDL^T of a ball matrix: (every member positive definite, some member certainly not, least pivot).

    The factorisation in ball arithmetic encloses the exact factorisation of every member matrix; if every
    pivot ball is > 0 they all are positive definite. If the pivots before ``k`` are > 0 and pivot ``k`` is
    < 0 for certain, no member is (used at point cells only, where the balls are tight).
    """
    n = len(M)
    L = [[arb(0)] * n for _ in range(n)]
    D: list[arb] = []
    least = math.inf
    for k in range(n):
        d = M[k][k] - sum((L[k][j] * L[k][j] * D[j] for j in range(k)), arb(0))
        D.append(d)
        least = min(least, float(d.lower().mid()))
        if not d > 0:
            return False, bool(d < 0), least
        for i in range(k + 1, n):
            L[i][k] = (M[i][k] - sum((L[i][j] * L[k][j] * D[j] for j in range(k)), arb(0))) / d
    return True, False, least


def _lyapunov_ball(A: list[list[arb]], P: list[list[arb]], alpha: arb) -> list[list[arb]]:
    n = len(A)
    cols = [[k for k in range(n) if not A[k][j].is_zero()] for j in range(n)]  # A is sparse (about 1/3 filled)
    PA = [[sum((P[i][k] * A[k][j] for k in cols[j]), arb(0)) for j in range(n)] for i in range(n)]
    return [[-(PA[j][i] + PA[i][j] + 2 * alpha * P[i][j]) for j in range(n)] for i in range(n)]


def region_records(gains: tuple[float, float, float, float], P: np.ndarray, alpha: float,
                   box: dict[str, tuple[float, float]], *, max_cells: int = 700, max_seconds: float = 30.0,
                   factors: tuple[float, ...] = (0.5, 0.75, 0.9, 1.0)) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The grid certificate P between the grid points: the LMI over every cell of ``box`` (interval LDL^T).

    ``P`` is the certificate :func:`rate_records` checked (``P > 0`` is proved there, exactly, for the same
    rational symmetrisation of its floats).

    ``box`` maps ``xi_y`` [1/rad], ``theta`` and ``gamma`` [rad] to their ranges. For each rate
    ``alpha * factor`` in turn (increasing; the first that does not close ends the search), cells are split
    (widest side first, relative to the box) until every cell is certified, a cell's centre is certainly not
    (a counterexample: the grid certificate does not hold there at that rate), or the budget (``max_cells``
    per rate, ``max_seconds`` in all) runs out. The largest rate certified over the whole box is reported.
    The cell budget decides (the result is the same run to run); the time budget is a safety net only.
    """
    k_xi, k_xi0, k_omega, k_3 = gains
    # the same P as the exact checks of rate_records (its floats symmetrised in rationals, P > 0 proved there)
    Pb = [[arb(x) for x in row] for row in _sym_exact(np.asarray(P, dtype=float))]
    names = ("xi_y", "theta", "gamma")
    sides0 = tuple(tuple(map(float, box[k])) for k in names)
    scale = [max(hi - lo, 1e-300) for lo, hi in sides0]
    tried = []
    start = time.perf_counter()
    old = ctx.prec
    ctx.prec = 64
    try:
        for factor in factors:
            a = arb(float(alpha) * factor)
            todo = [sides0]
            cells = 0
            bad = None
            while todo and cells < max_cells and time.perf_counter() - start < max_seconds:
                cur = todo.pop()
                cells += 1
                balls = [arb(lo).union(arb(hi)) if hi > lo else arb(lo) for lo, hi in cur]
                ok, _, _ = _interval_pd(_lyapunov_ball(composite_ball(k_xi, k_xi0, k_omega, k_3, *balls), Pb, a))
                if ok:
                    continue
                centre = [0.5 * (lo + hi) for lo, hi in cur]
                ok_c, certainly_not, _ = _interval_pd(_lyapunov_ball(
                    composite_ball(k_xi, k_xi0, k_omega, k_3, *(arb(c) for c in centre)), Pb, a))
                if certainly_not:
                    bad = dict(zip(names, centre))
                    break
                k = max(range(3), key=lambda i: (cur[i][1] - cur[i][0]) / scale[i])
                lo, hi = cur[k]
                mid = 0.5 * (lo + hi)
                if not lo < mid < hi:
                    bad = {"unresolved_cell": dict(zip(names, cur))}
                    break
                todo += [cur[:k] + ((lo, mid),) + cur[k + 1:], cur[:k] + ((mid, hi),) + cur[k + 1:]]
            done = not todo and bad is None
            tried.append({"alpha": float(alpha) * factor, "cells": cells, "certified": done,
                          "counterexample_point": bad if bad and "unresolved_cell" not in bad else None,
                          "open_cells": len(todo)})
            if not done:
                break
    finally:
        ctx.prec = old
    best = next((t for t in reversed(tried) if t["certified"]), None)
    region = (f"Xi_y in [{sides0[0][0]:.6g}, {sides0[0][1]:.6g}] 1/rad, pitch in [{math.degrees(sides0[1][0]):g}, "
              f"{math.degrees(sides0[1][1]):g}] deg, roll in [{math.degrees(sides0[2][0]):g}, "
              f"{math.degrees(sides0[2][1]):g}] deg (every point, not only the grid)")
    method = ("the LMI matrix -(A^T P + P A + 2 alpha P) enclosed over each cell by arb ball arithmetic (G of (4) "
              "over the cell), decided by an interval LDL^T (all pivot balls > 0: every matrix of the cell is "
              "positive definite); cells split until decided; a cell centre whose tight factorisation has a "
              "negative pivot is a counterexample for that rate")
    info = {"tried": tried, "alpha_region": best["alpha"] if best else None}
    if best is not None:
        return [record(f"the grid certificate P proves the rate alpha = {best['alpha']:.6g} over the whole region",
                       region, method, "proven", tried=tried)], info
    return [record("the grid certificate P over the region between the grid points", region, method, "searched",
                   tried=tried)], info
