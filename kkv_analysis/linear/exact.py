"""Exact rational certificates: Hurwitz stability by Routh's array, positive definiteness by a residual bound.

The robust-stability bounds (:mod:`.robust`) rest on two facts about matrices
whose entries are binary floating-point numbers, each of which *is* a rational
number: that a state matrix is (or is not) Hurwitz, and that a symmetric
matrix built from solver output is positive definite. Both are decided here in
exact rational arithmetic (python-flint's ``fmpq``/``fmpq_mat``, FLINT), so
the answer does not depend on rounding.

* :func:`hurwitz_exact`: the characteristic polynomial of ``A`` exactly
  (``fmpq_mat.charpoly``), then Routh's array in rationals. A real
  polynomial with positive leading coefficient has every root in the open left
  half plane iff every first-column entry of its Routh array exists and is
  positive (Routh 1877; Gantmacher, The Theory of Matrices II, ch. XV); a
  zero or negative entry proves a root with ``Re s >= 0``. Both answers are
  proofs, about the matrix as given.
* :func:`positive_definite_exact`: for a rational symmetric ``S``, a
  floating-point Cholesky factor ``L`` of ``S_f - tau I`` (``S_f`` the float
  image, ``tau`` half its least eigenvalue) is taken as exact rationals and
  the residual ``R = S - L L^T - tau I`` computed exactly. Since ``L L^T``
  is positive semidefinite, ``S = L L^T + (tau I + R)`` is positive definite
  when ``||R||_2 < tau``, which ``||R||_F^2 < tau^2`` (exact) implies.
  One exact matrix product instead of an exact factorisation (a
  fraction-free LU's entries grow with the matrix size; a product's do not).
  A sufficient test: fast on the large LMI certificates, it proves the
  positive side only.
* :func:`ldl_exact`: the complete decision, for the audit's smaller matrices: the LDL^T factorisation
  without pivoting in rationals (Sylvester's criterion: positive definite iff every pivot is > 0), with a
  rational witness ``v`` of ``v^T M v <= 0`` when it is not
  (:func:`kkv_analysis.audit.certifiers.check_positive_definite` reports it).
* :func:`to_fmpq`: a number (a float at its exact binary value, an int, a Fraction, a sympy Rational, a
  decimal string) as an exact rational: the one converter of the package.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from flint import fmpq, fmpq_mat, fmpq_poly

from ..errors import ParameterError

__all__ = ["LdlDecision", "hurwitz_exact", "ldl_exact", "positive_definite_exact", "to_fmpq", "to_fmpq_mat",
           "fmpq_to_float"]


def to_fmpq(x: Any) -> fmpq:
    """A float (its exact binary value), an int, a Fraction, a sympy Rational or a decimal string as an exact
    ``fmpq``.

    Raises
    ------
    ParameterError
        A truth value, or a float that is not finite.
    """
    if isinstance(x, fmpq):
        return x
    if isinstance(x, bool):
        raise ParameterError(f"to_fmpq: a truth value is not a number; got {x!r}")
    if isinstance(x, int):
        return fmpq(x)
    if isinstance(x, str):
        f = Fraction(x)
        return fmpq(f.numerator, f.denominator)
    if isinstance(x, numbers.Rational):  # Fraction, and sympy's Rational and Integer (registered as Rational)
        return fmpq(int(x.numerator), int(x.denominator))
    v = float(x)
    if not math.isfinite(v):
        raise ParameterError(f"to_fmpq: expected a finite number; got {x!r}")
    n, d = v.as_integer_ratio()
    return fmpq(n, d)


def to_fmpq_mat(X: np.ndarray) -> fmpq_mat:
    """The real float matrix ``X`` as the exact rational matrix of the same values."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if not np.all(np.isfinite(X)):
        raise ValueError("to_fmpq_mat: the matrix has a non-finite entry")
    r, c = X.shape
    return fmpq_mat(r, c, [to_fmpq(v) for v in X.ravel()])


def fmpq_to_float(X: fmpq_mat) -> np.ndarray:
    """The nearest-float image of a rational matrix (for the floating-point steps only)."""
    r, c = X.nrows(), X.ncols()
    ent = X.entries()
    return np.array([int(e.p) / int(e.q) for e in ent], dtype=float).reshape(r, c)


def hurwitz_exact(A: np.ndarray) -> dict[str, Any]:
    """Whether the float matrix ``A`` is Hurwitz, decided exactly (module docstring).

    Returns
    -------
    dict
        ``hurwitz`` (bool), ``method``, ``degree``, ``first_column_signs`` (the signs of the Routh array's
        first column, ``0`` where it broke off), ``sign_changes`` (the number of roots with ``Re s > 0``
        when the array is regular).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    out: dict[str, Any] = {"method": "exact characteristic polynomial (FLINT fmpq_mat.charpoly) and Routh array in "
                                     "rational arithmetic", "degree": n}
    if n == 0:
        out.update(hurwitz=True, first_column_signs=[], sign_changes=0)
        return out
    first = _routh_first_column(to_fmpq_mat(A).charpoly(), n)
    signs = [(v > 0) - (v < 0) for v in first]
    regular = len(first) == n + 1 and 0 not in signs
    out["first_column_signs"] = signs
    out["sign_changes"] = sum(1 for a, b in zip(signs, signs[1:]) if a * b < 0) if regular else None
    out["hurwitz"] = bool(regular and all(s > 0 for s in signs))
    return out


def _routh_first_column(p: fmpq_poly, n: int) -> list[fmpq]:
    """The first column of the Routh array of the degree-``n`` polynomial ``p``, up to its first zero entry.

    Each row ``r`` of length ``L`` is held as the polynomial ``R(y) = sum_i r[i] y^(L-1-i)``; the Routh step
    ``new[i] = r0[i+1] - (r0[0] / r1[0]) r1[i+1]`` (a row one shorter than ``r0``) is then exactly
    ``R0 - (r0[0] / r1[0]) y^(L0-L1) R1`` (its leading terms cancel), one FLINT ``fmpq_poly`` operation on
    a common denominator instead of a Python loop of rational entries (half the time on the KKV loop's
    46-state matrix). The entries are the same rationals as the array written entry by entry.
    """
    c = [p[i] for i in range(n, -1, -1)]
    r0, r1 = fmpq_poly(c[0::2][::-1]), fmpq_poly(c[1::2][::-1])
    l0, l1 = len(c[0::2]), len(c[1::2])
    first = [c[0]]
    while l1:
        b = r1[l1 - 1]
        first.append(b)
        if b == 0:
            break
        shift = fmpq_poly([0] * (l0 - l1) + [1])
        r0, r1, l0, l1 = r1, r0 - (r0[l0 - 1] / b) * shift * r1, l1, l0 - 1
    return first


def positive_definite_exact(S: fmpq_mat, S_float: np.ndarray | None = None) -> dict[str, Any]:
    """Whether the rational symmetric matrix ``S`` is positive definite, proven by the residual bound.

    ``True`` is a proof (module docstring); ``False`` means the test could not prove it (the float image
    has a least eigenvalue <= 0, or the residual was not small enough), not a proof of the contrary.

    Returns
    -------
    dict
        ``positive_definite`` (bool), ``tau`` (float, the shift used), ``residual_frobenius`` (float, an
        upper estimate of ``||R||_F``), ``least_eigenvalue_float`` (float).
    """
    n = S.nrows()
    if n == 0:
        return {"positive_definite": True, "tau": 0.0, "residual_frobenius": 0.0, "least_eigenvalue_float": 0.0}
    Sf = fmpq_to_float(S) if S_float is None else np.asarray(S_float, dtype=float)
    Sf = 0.5 * (Sf + Sf.T)
    lam = float(np.linalg.eigvalsh(Sf)[0])
    out: dict[str, Any] = {"least_eigenvalue_float": lam}
    if not lam > 0:
        out.update(positive_definite=False, tau=0.0, residual_frobenius=float("nan"))
        return out
    tau = lam / 2.0
    try:
        L = np.linalg.cholesky(Sf - tau * np.eye(n))
    except np.linalg.LinAlgError:
        out.update(positive_definite=False, tau=tau, residual_frobenius=float("nan"))
        return out
    Lq = to_fmpq_mat(L)
    tq = to_fmpq(tau)
    R = S - Lq * Lq.transpose()
    for i in range(n):
        R[i, i] = R[i, i] - tq
    fro2 = sum((e * e for e in R.entries()), fmpq(0))
    ok = fro2 < tq * tq
    out.update(positive_definite=bool(ok), tau=tau, residual_frobenius=float(fro2) ** 0.5 if fro2 < 10 ** 300 else
               float("inf"))
    return out


@dataclass(frozen=True)
class LdlDecision:
    """:func:`ldl_exact`'s answer: the pivots computed (all ``n`` when positive definite), the index where
    the factorisation stopped (``None``: positive definite), and there a witness ``v`` with
    ``v^T M v = quad <= 0`` exactly."""

    positive_definite: bool
    pivots: tuple[fmpq, ...]
    failing_index: int | None = None
    witness: tuple[fmpq, ...] | None = None
    quad: fmpq | None = None


def ldl_exact(A: Sequence[Sequence[fmpq]]) -> LdlDecision:
    """Decide exactly whether the symmetric rational matrix ``A`` (rows of ``fmpq``) is positive definite.

    The LDL^T factorisation without pivoting: ``A`` is positive definite iff every pivot ``d_k`` is > 0 (the
    leading principal minors are the products of the pivots: Sylvester's criterion). At the first pivot
    ``d_k <= 0``, ``v = L^{-T} e_k`` on the first ``k + 1`` coordinates gives ``v^T A v = d_k``; when
    ``d_k = 0`` and ``A v != 0``, a step along a coordinate ``j`` with ``(A v)_j != 0`` makes the value
    negative. Written here (not a library's) because the witness is part of the answer; the caller checks
    the symmetry.
    """
    n = len(A)
    L = [[fmpq(0)] * n for _ in range(n)]
    D: list[fmpq] = []
    for k in range(n):
        d = A[k][k] - sum((L[k][j] * L[k][j] * D[j] for j in range(k)), fmpq(0))
        D.append(d)
        if d <= 0:
            v = [fmpq(0)] * n
            v[k] = fmpq(1)
            for i in range(k - 1, -1, -1):
                v[i] = -sum((L[j][i] * v[j] for j in range(i + 1, k + 1)), fmpq(0))
            if d == 0:
                w = [sum((A[i][j] * v[j] for j in range(n)), fmpq(0)) for i in range(n)]
                j = next((i for i in range(n) if w[i] != 0), None)
                if j is not None:
                    t = -w[j] / A[j][j] if A[j][j] > 0 else (fmpq(-1) if w[j] > 0 else fmpq(1))
                    v[j] += t
            quad = sum((v[i] * A[i][j] * v[j] for i in range(n) for j in range(n)), fmpq(0))
            return LdlDecision(False, tuple(D), k, tuple(v), quad)
        L[k][k] = fmpq(1)
        for i in range(k + 1, n):
            L[i][k] = (A[i][k] - sum((L[i][j] * L[k][j] * D[j] for j in range(k)), fmpq(0))) / d
    return LdlDecision(True, tuple(D))


def hermitian_embedding(re: fmpq_mat, im: fmpq_mat) -> fmpq_mat:
    """The real symmetric embedding ``[[Re, -Im], [Im, Re]]`` of a Hermitian ``Re + j Im`` (positive definite
    iff the Hermitian matrix is)."""
    n = re.nrows()
    out = fmpq_mat(2 * n, 2 * n)
    for i in range(n):
        for j in range(n):
            a, b = re[i, j], im[i, j]
            out[i, j] = a
            out[n + i, n + j] = a
            out[i, n + j] = -b
            out[n + i, j] = b
    return out


def block(rows: Sequence[Sequence[fmpq_mat]]) -> fmpq_mat:
    """A block matrix of rational matrices (every block of a row the same height)."""
    heights = [r[0].nrows() for r in rows]
    widths = [b.ncols() for b in rows[0]]
    out = fmpq_mat(sum(heights), sum(widths))
    r0 = 0
    for row, h in zip(rows, heights):
        c0 = 0
        for b, w in zip(row, widths):
            for i in range(h):
                for j in range(w):
                    v = b[i, j]
                    if v != 0:
                        out[r0 + i, c0 + j] = v
            c0 += w
        r0 += h
    return out
