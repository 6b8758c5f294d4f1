"""A proven bound on a scaled box by pieces: one quadratic-stability certificate per sub-box (branch and bound).

Why pieces
----------
One certificate of :mod:`.robust_quadratic` (a common Lyapunov matrix for the whole box, constant D
scalings) is conservative: a box can be stable in every member while no single ``P`` serves all of them.
Cutting the box into sub-boxes and proving each with its own certificate removes part of that conservatism;
the box is proven stable when every piece is (each member lies in some piece, and each piece's certificate
proves every member of it Hurwitz: :mod:`.robust_quadratic`'s proof, applied to the piece's LFT). The
price is one certificate per piece, so the number of pieces is bounded (``max_pieces``) as is the time.
This is the standard branch and bound of robust analysis over parameter boxes (e.g. Barmish, *New Tools
for Robustness of Linear Systems*, 1994, the partition of the box; Ferreres, *A Practical Approach to
Robustness Analysis with Aeronautical Applications*, 1999, for mu bounds on sub-boxes). A parameter-
dependent Lyapunov function (affine ``P(delta)`` with multi-convexity conditions) was the alternative;
it needs an SDP solver on an LMI of ``n (n + 1) / 2`` unknowns per parameter, out of reach for the KKV
loop's 46 states (:mod:`.robust_quadratic`'s reasons), while each piece here is one Riccati equation.

The family
----------
An affine family in real coordinates ``c_i`` (each a :class:`~.uncertain.UReal`),
``A(c) = A0 + sum_i (c_i - c_i0) M_i``, plus optionally a remainder ``E`` with ``|E| <= R`` entrywise on
a support, enclosed by one complex block of bound ``||R_sub||_2``
(:func:`kkv_analysis.linear.kkv_uncertain._lft_family`). A piece is a sub-box of the normalised
coordinates ``delta_i in [a_i, b_i]`` of the box scaled by ``target``; its LFT has the nominal at the
middle of the piece's physical interval ``[c_i(a_i), c_i(b_i)]`` (the map ``c_i(delta)`` is monotone),
each parameter's range that interval (symmetric, so its normalisation is linear), the same terms and
the same remainder block (which covers every member of the box, hence of the piece). The piece is
proven when its certificate holds at scale 1 (``quadratic_bound(..., k_max=1)`` returns 1).

Splitting: the unproven piece is halved (in ``delta``) along the parameter that moves its first-crossing
eigenvalue most. At the piece's nominal ``A`` each eigenvalue ``lambda_j`` (right and left eigenvectors
``v_j``, ``w_j``) moves by ``d lambda_j = w_j^* M_i v_j / (w_j^* v_j) d c_i`` to first order (Wilkinson,
*The Algebraic Eigenvalue Problem*, 1965, section 2.8); with the piece's half-widths ``h_i`` of ``c_i``
the eigenvalue that a first-order extrapolation brings to the axis first is the one with the least
``-Re(lambda_j) / sum_i |Re(d lambda_j / d c_i)| h_i``, and the parameter split is the largest term of
that sum (ties to the first in order). Or, given ``split`` (names), the piece is halved along the one of
those whose normalised interval is widest (ties to the first given): for the KKV loop the parameters that
move the verified destabilising member's pole most (the inertia scales), which the first-order rule at
the nominal does not find (it digs into parameters whose halving does not help the certificate). Either
rule only orders the work; soundness rests on each piece's certificate. Pieces are proven depth first; the run stops, unproven, at ``max_pieces``
certificates or ``time_limit_s``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np
from scipy import linalg

from ..errors import ParameterError
from ..parameters import shown
from .robust_quadratic import quadratic_bound
from .uncertain import UReal

__all__ = ["PiecesBound", "pieces_bound"]


@dataclass(frozen=True)
class PiecesBound:
    """The outcome of :func:`pieces_bound`.

    Attributes
    ----------
    target : float
        The scale of the box that was to be proven.
    proven : bool
        Every piece's certificate holds: every member of the box scaled by ``target`` is Hurwitz.
    certified : int
        Pieces proven (their union is the box when ``proven``).
    certificates : int
        Certificates attempted (proven or not).
    splits : dict
        Parameter name -> how often a piece was halved along it.
    least_piece_scale : float
        The smallest ``quadratic_bound`` scale over the pieces tried and not split further (1 when
        ``proven``; the piece that stopped the run otherwise).
    reason : str
        Why the run stopped unproven (``""`` when proven).
    elapsed_s : float
    """

    target: float
    proven: bool
    certified: int
    certificates: int
    splits: dict[str, int]
    least_piece_scale: float
    reason: str
    elapsed_s: float = field(default=0.0, compare=False)


def _piece_family(A0: np.ndarray, terms: Mapping[str, np.ndarray], params: Mapping[str, UReal],
                  box: Mapping[str, tuple[float, float]], remainder: np.ndarray | None):
    """The LFT of the piece ``box`` (name -> normalised interval) (module docstring, "The family")."""
    from .kkv_uncertain import _lft_family

    n = A0.shape[0]
    A = np.array(A0, dtype=float)
    mats, ps = {}, {}
    for name, M in terms.items():
        q = params[name]
        lo, hi = sorted((q.value(box[name][0]), q.value(box[name][1])))
        mid = 0.5 * (lo + hi)
        A = A + (mid - q.nominal) * M
        mats[name] = (M, np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1)))
        ps[name] = UReal(name, mid, lo, hi)
    nominal = ct.ss(A, np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1)), inputs=["v"], outputs=["s"])
    fam, _ = _lft_family(nominal, mats, ps, {"A": remainder} if remainder is not None else None, "remainder")
    return fam


def _split_parameter(A0: np.ndarray, terms: Mapping[str, np.ndarray], params: Mapping[str, UReal],
                     box: Mapping[str, tuple[float, float]]) -> str:
    """The parameter to halve the piece ``box`` along (module docstring, "Splitting")."""
    names = list(terms)
    A = np.array(A0, dtype=float)
    half = {}
    for k in names:
        q = params[k]
        lo, hi = sorted((q.value(box[k][0]), q.value(box[k][1])))
        A = A + (0.5 * (lo + hi) - q.nominal) * terms[k]
        half[k] = 0.5 * (hi - lo)
    lam, W, V = linalg.eig(A, left=True, right=True)
    den = np.einsum("ij,ij->j", W.conj(), V)
    sens = np.array([np.abs(np.real(np.einsum("ij,ik,kj->j", W.conj(), terms[k], V) / den)) * half[k]
                     for k in names])  # (parameters, eigenvalues)
    total = sens.sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(total > 0, -lam.real / total, np.inf)
    j = int(np.argmin(reach))
    return names[int(np.argmax(sens[:, j]))] if np.isfinite(reach[j]) else names[0]


def pieces_bound(A0: np.ndarray, terms: Mapping[str, np.ndarray], params: Mapping[str, UReal], target: float, *,
                 remainder: np.ndarray | None = None, max_pieces: int = 16, time_limit_s: float = 120.0,
                 split: Sequence[str] | None = None, progress=None) -> PiecesBound:
    """Prove the box scaled by ``target`` stable piece by piece (module docstring).

    Parameters
    ----------
    A0 : ndarray
        The nominal state matrix (n x n, Hurwitz).
    terms, params : mappings of name
        ``M_i`` (n x n) and its coordinate's :class:`~.uncertain.UReal`, same names.
    target : float
        The scale of the box to prove, ``> 0``.
    remainder : ndarray, optional
        Entrywise bound (n x n, >= 0) on the deviation from the affine part over the box scaled by
        ``target``: the complex block of every piece.
    max_pieces : int
        At most this many certificates (``>= 1``).
    time_limit_s : float
        Stop, unproven, past this many seconds of wall time.
    split : sequence of str, optional
        Split only along these parameters, the widest first (module docstring, "Splitting"); default: the
        first-order eigenvalue rule over every parameter.
    progress : callable, optional
        Called as ``progress(certificates, certified, pending)`` after each certificate.

    Raises
    ------
    ParameterError
        ``target``, ``max_pieces`` or ``time_limit_s`` out of domain, or ``terms`` and ``params`` naming
        different parameters.
    """
    t0 = time.monotonic()
    if isinstance(target, bool) or not isinstance(target, (int, float)) or not math.isfinite(target) or target <= 0:
        raise ParameterError(f"pieces_bound: target must be a finite number > 0; got {shown(target)}")
    if isinstance(max_pieces, bool) or not isinstance(max_pieces, (int, np.integer)) or max_pieces < 1:
        raise ParameterError(f"pieces_bound: max_pieces must be an integer >= 1; got {shown(max_pieces)}")
    if (isinstance(time_limit_s, bool) or not isinstance(time_limit_s, (int, float)) or not math.isfinite(time_limit_s)
            or time_limit_s <= 0):
        raise ParameterError(f"pieces_bound: time_limit_s must be a finite number > 0; got {shown(time_limit_s)}")
    if set(terms) != set(params):
        extra = sorted(set(terms) ^ set(params))
        raise ParameterError(f"pieces_bound: terms and params must name the same parameters; {extra[0]!r} is in "
                             "only one of them")
    if split is not None:
        split = list(split)
        unknown = sorted(set(split) - set(terms))
        if not split or unknown:
            raise ParameterError(f"pieces_bound: split must name parameters of terms; got {shown(split)}")
    stack = [{k: (-float(target), float(target)) for k in terms}]
    certified, tried, least = 0, 0, 1.0
    splits: dict[str, int] = {}
    reason = ""
    while stack:
        if tried >= max_pieces:
            reason = f"{max_pieces} certificates (max_pieces) used with {len(stack)} pieces unproven"
            break
        if time.monotonic() - t0 > time_limit_s:
            reason = f"past the time limit of {time_limit_s:g} s with {len(stack)} pieces unproven"
            break
        box = stack.pop()
        fam = _piece_family(A0, terms, params, box, remainder)
        qb = quadratic_bound(fam, k_max=1.0, time_limit_s=max(time_limit_s - (time.monotonic() - t0), 1.0))
        tried += 1
        if qb.lower >= 1.0:
            certified += 1
        else:
            name = (_split_parameter(A0, terms, params, box) if split is None else
                    max(split, key=lambda k: box[k][1] - box[k][0]))
            a, b = box[name]
            m = 0.5 * (a + b)
            stack += [{**box, name: (m, b)}, {**box, name: (a, m)}]
            splits[name] = splits.get(name, 0) + 1
            least = min(least, float(qb.lower))
        if progress is not None:
            progress(tried, certified, len(stack))
    proven = not stack and not reason
    return PiecesBound(float(target), proven, certified, tried, splits, 1.0 if proven else least, reason,
                       time.monotonic() - t0)
