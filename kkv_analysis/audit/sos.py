"""Sum-of-squares certificates of a decrease condition ``V' <= -gamma V + mu |w|^2``: found by an SDP, checked exactly.

The statement certified, for polynomial vector fields ``f_1, ..., f_K`` in the state ``x`` and the input ``w``
(the vertices of a parameter interval over which ``V'`` is affine in the parameter, so the vertices decide
every field in between), and a quadratic ``V(x) = x^T P x``:

* ``P > 0``;
* for every ``k``, ``p_k(x, w) = -(grad V(x) . f_k(x, w) + gamma V(x)) + mu |w|^2`` is a sum of squares:
  ``p_k = m^T Q_k m`` with ``Q_k > 0`` for the vector ``m`` of monomials of :func:`gram_basis`;

so ``V' <= -gamma V + mu |w|^2`` for every state, input and field in the convex hull of the ``f_k``.

:func:`find_decrease` solves the Gram-matrix program with cvxpy (Clarabel, :func:`.lmi.solve`);
:func:`verify_decrease` decides whether its floating-point answer is a certificate, in exact rational
arithmetic: ``P`` symmetrised in rationals and decided by the exact LDL^T of
:func:`~.certifiers.check_positive_definite`; each ``p_k`` expanded exactly (sympy, over the rationals, from the
fields as given); each Gram matrix taken exactly, projected onto the affine space of ``m^T Q m = p_k``
(Peyrl and Parrilo's rounding-and-projection: the residual of each monomial spread evenly over the Gram
entries that produce it, which is the orthogonal projection because each entry produces exactly one
monomial); the identity ``m^T Q m = p_k`` re-expanded and compared exactly, and the projected ``Q_k`` decided
by the same exact LDL^T. A Gram matrix positive semidefinite only to round-off fails that last step.

Written here rather than taken from a library: the SOS package on PyPI (``SumOfSquares``) is built on
picos, not on the cvxpy/Clarabel stack the audit uses, and returns floating-point Gram matrices only; the
exact projection and decision need the Gram basis and matrix entry by entry, so the program is small
enough to write in cvxpy directly (one PSD variable per field and one equality per monomial).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
import sympy as sp

from ..errors import ParameterError
from ..parameters import shown
from ..linear.exact import to_fmpq
from .certifiers import check_positive_definite
from .lmi import solve

__all__ = ["gram_basis", "decrease_polynomial", "find_decrease", "verify_decrease", "DecreaseAnswer",
           "DecreaseCheck"]

Monomial = tuple[int, ...]


def gram_basis(n_vars: int, degree: int) -> list[Monomial]:
    """The monomials of degree 1 to ``ceil(degree / 2)`` in ``n_vars`` variables (exponent tuples).

    No constant monomial: ``p_k`` has no constant or linear term when every field vanishes at the origin (an
    equilibrium); a field that does not leaves linear terms no Gram entry produces, and the exact check reports
    them (failed step ``"basis"``).
    """
    half = max(1, -(-int(degree) // 2))
    out: list[Monomial] = []
    for d in range(1, half + 1):
        for combo in itertools.combinations_with_replacement(range(n_vars), d):
            e = [0] * n_vars
            for i in combo:
                e[i] += 1
            out.append(tuple(e))
    return out


def _exact_poly(expr: Any, gens: Sequence[sp.Symbol], what: str) -> sp.Poly:
    poly = sp.Poly(sp.expand(expr), *gens)
    if not (poly.domain.is_ZZ or poly.domain.is_QQ):
        raise ParameterError(f"{what} must be a polynomial in {tuple(map(str, gens))} with exact rational "
                             f"coefficients (build it with sympy.Rational, not floats); got coefficient domain "
                             f"{poly.domain} in {shown(expr)}")
    return poly


def _check_fields(fields: Sequence[Sequence[Any]], states: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol]
                  ) -> list[list[sp.Poly]]:
    n = len(states)
    if n == 0:
        raise ParameterError("states must name at least one state variable; got none")
    if not fields:
        raise ParameterError("fields must hold at least one vector field; got none")
    gens = (*states, *inputs)
    out = []
    for k, f in enumerate(fields):
        if len(f) != n:
            raise ParameterError(f"fields[{k}] must have one component per state ({n}); got {len(f)}")
        out.append([_exact_poly(fi, gens, f"fields[{k}][{i}]") for i, fi in enumerate(f)])
    return out


def decrease_polynomial(field_k: Sequence[sp.Poly], states: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol],
                        P: Sequence[Sequence[Any]], gamma: Any, mu: Any) -> sp.Poly:
    """``-(grad V . f + gamma V) + mu |w|^2`` for ``V = x^T P x``, expanded exactly (every number taken exactly)."""
    gens = (*states, *inputs)
    n = len(states)
    q = [[_rational(P[i][j]) for j in range(n)] for i in range(n)]
    x = [sp.Poly(s, *gens) for s in states]
    Px = [sum((x[j] * q[i][j] for j in range(n) if q[i][j] != 0), sp.Poly(0, *gens)) for i in range(n)]
    V = sum((x[i] * Px[i] for i in range(n)), sp.Poly(0, *gens))
    Vdot = sum((Px[i] * field_k[i] * 2 for i in range(n)), sp.Poly(0, *gens))
    w2 = sum((sp.Poly(w, *gens) ** 2 for w in inputs), sp.Poly(0, *gens))
    return -(Vdot + V * _rational(gamma)) + w2 * _rational(mu)


def _rational(x: Any) -> sp.Rational:
    if isinstance(x, sp.Rational):
        return x
    q = to_fmpq(x)
    return sp.Rational(int(q.p), int(q.q))


def _times_states(poly: sp.Poly, states: Sequence[sp.Symbol], gens: Sequence[sp.Symbol]) -> list[Monomial]:
    """The monomials of ``x_i * poly`` for every state ``x_i`` (those of ``grad V . f``)."""
    return [m for s in states for m in (sp.Poly(s, *gens) * poly).monoms()]


def _products(basis: Sequence[Monomial]) -> dict[Monomial, list[tuple[int, int]]]:
    """Each monomial ``m_a m_b`` of the Gram form and the ordered pairs ``(a, b)`` that produce it."""
    out: dict[Monomial, list[tuple[int, int]]] = {}
    for a, ma in enumerate(basis):
        for b, mb in enumerate(basis):
            out.setdefault(tuple(i + j for i, j in zip(ma, mb)), []).append((a, b))
    return out


@dataclass(frozen=True)
class DecreaseAnswer:
    """The SDP's floating-point answer: ``P``, ``mu``, one Gram matrix per field, and the solver's status."""

    status: str
    solver: str | None
    P: np.ndarray | None
    mu: float | None
    grams: tuple[np.ndarray, ...]
    basis: tuple[Monomial, ...]

    @property
    def solved(self) -> bool:
        """Whether the solver returned a usable answer (optimal, possibly inaccurate)."""
        return self.P is not None and self.status in ("optimal", "optimal_inaccurate")


def find_decrease(fields: Sequence[Sequence[Any]], states: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol] = (),
                  *, gamma: float, margin: float = 1e-7,
                  extra: Callable[[cp.Variable], list[Any]] | None = None,
                  solvers: Sequence[str] = ("CLARABEL",), max_seconds: float = 30.0) -> DecreaseAnswer:
    """Solve the Gram-matrix program for a quadratic ``V`` with ``V' <= -gamma V + mu |w|^2`` on every field.

    Parameters
    ----------
    fields : sequence of sequences of sympy expressions
        The vector fields ``f_k(x, w)``, polynomial with exact rational coefficients.
    states, inputs : sequences of sympy symbols
        The state ``x`` and the input ``w`` (may be empty).
    gamma : float
        The rate claimed [1/time unit of the fields].
    margin : float
        ``P >= margin I`` and ``Q_k >= margin I`` in the SDP, so that the exact check has room for the
        solver's round-off (a strict certificate is what :func:`verify_decrease` can prove).
    extra : callable, optional
        ``extra(P)`` returns further cvxpy constraints on ``P`` (a normalisation, a region constraint).
        With inputs, ``mu`` is minimised; without, ``P >= I`` normalises and the program is a feasibility one.
    solvers : sequence of str
        As in :func:`.lmi.solve`. Clarabel only by default: on a program near infeasibility it may stop with a
        solver error, and the SCS fallback then spends seconds on an answer that the exact check rejects anyway.
    max_seconds : float
        Clarabel's time limit [s] (a solve that reaches it ends without a certificate, never hangs).
    """
    if not np.isfinite(gamma):
        raise ParameterError(f"gamma must be a finite rate; got {shown(gamma)}")
    if not (math.isfinite(max_seconds) and max_seconds > 0):
        raise ParameterError(f"max_seconds must be a positive finite time [s]; got {shown(max_seconds)}")
    polys = _check_fields(fields, states, inputs)
    n, gens = len(states), (*states, *inputs)
    degree = max(1, max(p.total_degree() for f in polys for p in f)) + 1
    basis = gram_basis(len(gens), degree)
    prods = _products(basis)
    P = cp.Variable((n, n), symmetric=True)
    mu = cp.Variable(nonneg=True) if inputs else None
    cons: list[Any] = [P >> margin * np.eye(n)]
    cons += extra(P) if extra is not None else ([] if inputs else [P >> np.eye(n)])
    monos = sorted(set(prods) | {m for f in polys for fi in f for m in _times_states(fi, states, gens)})
    row = {mono: r for r, mono in enumerate(monos)}
    m = len(basis)
    # the Gram form's coefficients: S @ vec(Q) (each entry (a, b) adds to the row of m_a m_b)
    S = np.zeros((len(monos), m * m))
    for mono, pairs in prods.items():
        for a, b in pairs:
            S[row[mono], a * m + b] = 1.0
    W = np.zeros(len(monos))
    for w in inputs:
        W[row[sp.Poly(w ** 2, *gens).monoms()[0]]] = 1.0
    grams = []
    for f in polys:
        # p_k = -(sum_ij P_ij (x_j f_i + x_i f_j + gamma x_i x_j)) + mu |w|^2 = -C @ vec(P) + mu W: affine in P
        C = np.zeros((len(monos), n * n))
        for i, j in itertools.product(range(n), repeat=2):
            xi, xj = sp.Poly(states[i], *gens), sp.Poly(states[j], *gens)
            for mono, c in (xj * f[i] + xi * f[j] + xi * xj * sp.Rational(gamma)).terms():
                C[row[mono], i * n + j] += float(c)
        Q = cp.Variable((m, m), symmetric=True)
        grams.append(Q)
        cons.append(Q >> margin * np.eye(m))
        rhs = -C @ cp.vec(P, order="C") + (mu * W if mu is not None else 0)
        cons.append(S @ cp.vec(Q, order="C") == rhs)
    prob = cp.Problem(cp.Minimize(mu) if mu is not None else cp.Minimize(0), cons)
    opts = {"time_limit": float(max_seconds)} if tuple(solvers) == ("CLARABEL",) else {}
    out = solve(prob, solvers=solvers, **opts)
    ok = out.status in ("optimal", "optimal_inaccurate") and P.value is not None
    return DecreaseAnswer(out.status, out.solver, np.array(P.value) if ok else None,
                          (float(mu.value) if mu is not None else 0.0) if ok else None,
                          tuple(np.array(Q.value) for Q in grams) if ok else (), tuple(basis))


@dataclass(frozen=True)
class DecreaseCheck:
    """The exact verdict on a decrease certificate: proven, or the first step that fails and why."""

    proven: bool
    failed_step: str | None
    P_least_pivot: float | None
    gram_least_pivots: tuple[float, ...]
    identity_residual_max: float | None
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict."""
        return {"proven": self.proven, "failed_step": self.failed_step, "P_least_pivot": self.P_least_pivot,
                "gram_least_pivots": list(self.gram_least_pivots),
                "identity_residual_max": self.identity_residual_max, **self.details}


def verify_decrease(fields: Sequence[Sequence[Any]], states: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol],
                    P: np.ndarray, gamma: Any, mu: Any, grams: Sequence[np.ndarray],
                    basis: Sequence[Monomial]) -> DecreaseCheck:
    """Decide exactly whether ``(P, gamma, mu, grams)`` certifies ``V' <= -gamma V + mu |w|^2`` on every field.

    Every float is taken at its exact binary value; ``P`` and each Gram matrix are symmetrised in rationals,
    each Gram matrix is projected onto ``m^T Q m = p_k`` exactly, the identity is re-expanded and compared
    exactly, and ``P`` and every projected ``Q_k`` are decided by exact LDL^T. ``failed_step`` names the first
    step that fails: ``"P > 0"``, ``"basis"`` (a monomial of ``p_k`` no Gram entry produces),
    ``"identity"`` or ``"Q_k > 0"``.
    """
    polys = _check_fields(fields, states, inputs)
    if len(grams) != len(polys):
        raise ParameterError(f"grams must hold one Gram matrix per field ({len(polys)}); got {len(grams)}")
    n, gens = len(states), (*states, *inputs)
    P = np.asarray(P, dtype=float)
    half = sp.Rational(1, 2)
    Pq = [[(_rational(P[i, j]) + _rational(P[j, i])) * half for j in range(n)] for i in range(n)]
    p_res = check_positive_definite([[to_fmpq(v) for v in row] for row in Pq], name="P")
    details: dict[str, Any] = {"P_pd": p_res.to_dict(), "fields": len(polys), "basis_size": len(basis)}
    if not p_res.positive_definite:
        return DecreaseCheck(False, "P > 0", p_res.least_pivot, (), None, details)
    prods = _products(basis)
    pivots, worst = [], 0.0
    for k, (f, G) in enumerate(zip(polys, grams)):
        target = decrease_polynomial(f, states, inputs, Pq, gamma, mu)
        G = np.asarray(G, dtype=float)
        m = len(basis)
        if G.shape != (m, m):
            raise ParameterError(f"grams[{k}] must be {m} x {m} (the basis); got shape {G.shape}")
        Q = [[(_rational(G[a, b]) + _rational(G[b, a])) * half for b in range(m)] for a in range(m)]
        coeffs = dict(target.terms())
        missing = [mono for mono, c in coeffs.items() if c != 0 and mono not in prods]
        if missing:
            details["missing_monomials"] = [list(x) for x in missing]
            return DecreaseCheck(False, "basis", p_res.least_pivot, tuple(pivots), None, details)
        for mono, pairs in prods.items():
            resid = sp.Rational(coeffs.get(mono, 0)) - sum((Q[a][b] for a, b in pairs), sp.Integer(0))
            worst = max(worst, abs(float(resid)))
            if resid != 0:
                share = resid / len(pairs)
                for a, b in pairs:
                    Q[a][b] += share
        mvec = [sp.Poly(sp.Mul(*[g ** e for g, e in zip(gens, mono)]), *gens) for mono in basis]
        form = sum((mvec[a] * mvec[b] * Q[a][b] for a in range(m) for b in range(m) if Q[a][b] != 0),
                   sp.Poly(0, *gens))
        if form != target:
            return DecreaseCheck(False, "identity", p_res.least_pivot, tuple(pivots), worst, details)
        q_res = check_positive_definite([[to_fmpq(v) for v in row] for row in Q], name=f"Q_{k}")
        pivots.append(q_res.least_pivot)
        if not q_res.positive_definite:
            details[f"Q_{k}_pd"] = q_res.to_dict()
            return DecreaseCheck(False, f"Q_{k} > 0", p_res.least_pivot, tuple(pivots), worst, details)
    return DecreaseCheck(True, None, p_res.least_pivot, tuple(pivots), worst, details)
