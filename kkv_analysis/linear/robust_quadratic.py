"""A frequency-free proven lower bound on the stability margin: constant D scalings and one Riccati certificate.

What is proven
--------------
Let ``x' = A x + Bw w``, ``z = Cz x + Dzw w``, ``w = Delta z`` be an uncertain
system (:mod:`.uncertain`) with the structure ``Delta = diag(delta_i I_{r_i},
Delta_j)`` (real repeated scalars ``|delta_i| <= k``, complex full blocks
``||Delta_j|| <= k b_j``, ``b_j`` the block's bound), ``A`` Hurwitz. Put
``K = diag(k b_j I)`` on the ``z`` channels (``b_j = 1`` on a real block) and
take one scale ``s_j > 0`` per block, ``S_z = diag(s_j I)`` on its ``z``
channels and ``S_w = diag(s_j I)`` on its ``w`` channels. If a real symmetric
``P`` satisfies

.. math::

    N = \\begin{bmatrix} A^T P + P A + C_z^T K S_z K C_z & P B_w + C_z^T K S_z K D_{zw} \\\\
        B_w^T P + D_{zw}^T K S_z K C_z & D_{zw}^T K S_z K D_{zw} - S_w \\end{bmatrix} \\prec 0,
    \\tag{Q}

then every member ``A(Delta) = A + Bw Delta (I - Dzw Delta)^-1 Cz`` of the box
scaled by ``k`` is well posed and Hurwitz. Proof: the ``(2,2)`` block of
(Q) gives ``||K S_z^{1/2} Dzw S_w^{-1/2}|| < 1``, hence ``I - Dzw Delta``
nonsingular (the block structure commutes with the scalings). Its ``(1,1)``
block gives ``A^T P + P A < 0``, so ``P > 0`` as ``A`` is Hurwitz
(Lyapunov). Let ``A(Delta) x = lambda x``, ``x != 0`` (complex), ``w = Delta
(I - Dzw Delta)^-1 Cz x`` and ``z = Cz x + Dzw w``, so that ``w = Delta z``
and ``A x + Bw w = lambda x``. (Q) on ``[x; w]`` gives ``2 Re(lambda) x^* P x
+ z^* K S_z K z - w^* S_w w < 0``, and per block ``k^2 b_j^2 s_j ||z_j||^2 -
s_j ||Delta_j z_j||^2 >= 0``: so ``Re(lambda) < 0``. This is quadratic
stability against the structured, norm-bounded uncertainty with constant D
scalings (Boyd, El Ghaoui, Feron and Balakrishnan, *Linear Matrix
Inequalities in System and Control Theory*, SIAM 1994, section 5.1;
Zhou, Doyle and Glover, *Robust and Optimal Control*, 1996, section 11.3). It
covers every frequency by construction (no frequency appears), at the price
of constant scalings and no G scalings on the real blocks, so it is
conservative against the mixed-mu bound of :mod:`.robust_lmi`; but one
certificate is a proof for the whole box.

How the certificate is found (and why not with an SDP solver)
-------------------------------------------------------------
The LMI (Q) has ``n (n + 1) / 2`` unknowns in ``P``; for the KKV loop's
46 states one Clarabel solve through cvxpy took minutes, and the bound needs a
bisection in ``k``. So the two unknowns are found separately, each by a
standard, fast computation, and only their *combination* is checked:

1. the scales: for a fixed ``S`` (Q) is feasible exactly when the scaled
   ``K S_z^{1/2} M(s) S_w^{-1/2}`` has H-infinity norm below 1 (the bounded
   real lemma), ``M(s) = Cz (sI - A)^-1 Bw + Dzw``. ``log s`` is chosen to
   minimise a smooth maximum (log-sum-exp) of the largest singular value of
   the scaled ``M(j w)`` on a frequency grid, by L-BFGS with the exact
   gradient ``sigma (|u_z|^2 - |v_w|^2)`` summed over each block's channels
   (``u``, ``v`` the singular vectors). The grid decides only how good the
   scales are, never whether the bound holds;
2. ``P``: the stabilising solution of the bounded real lemma's Riccati
   equation with a margin ``eps I`` added to its constant term, from the
   stable invariant subspace of its Hamiltonian matrix (an ordered real Schur
   form, :func:`scipy.linalg.schur`; ``solve_continuous_are`` refuses the
   indefinite weight of this equation for the KKV loop). At that solution the Schur
   complement of (Q)'s ``(2,2)`` block is ``-eps I``, so (Q) holds strictly
   whenever the ``(2,2)`` block is negative definite;
3. ``k`` is bisected on the floating-point test (the largest eigenvalue of
   ``N``), and the final ``(P, S, k)`` is taken as exact rationals (each float
   is a rational) and ``-N`` proven positive definite in exact rational
   arithmetic (:func:`.exact.positive_definite_exact`), ``A`` proven Hurwitz
   exactly (:func:`.exact.hurwitz_exact`). A certificate that fails the exact
   test is discarded and ``k`` lowered; none found gives ``lower = 0``.

The certificate proves every *frozen* member stable; it proves in fact more
(a common Lyapunov function, so even time-varying parameters inside the box).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from flint import fmpq
from scipy import linalg, optimize

from kkv_analysis.errors import ParameterError, SimulationTypeError
from kkv_analysis.parameters import shown

from .exact import block, hurwitz_exact, positive_definite_exact, to_fmpq_mat
from .uncertain import UncertainSystem, UReal, _channels

__all__ = ["QuadraticBound", "quadratic_bound", "quadratic_certificate_holds", "block_scales"]

#: Relative Riccati margins ``eps`` (times the largest entry of its constant term), tried largest first: the
#: margin must stay below the scaled channels' resolvent gain, which for the KKV loop is ~1e5 (its slow poles).
_EPS = (1e-9, 1e-11, 1e-12)
#: Bisection steps in ``k`` (relative resolution about ``2^-steps`` of the bracket).
_BISECTIONS = 30


@dataclass(frozen=True)
class QuadraticBound:
    """A proven lower bound on the stability margin by (Q) (module docstring).

    Attributes
    ----------
    lower : float
        Every member with ``|delta_i| <= lower`` (complex blocks ``<= lower * bound``) is Hurwitz; 0 if no
        certificate was proven.
    scales : tuple of float
        The block scales ``s_j`` of the certificate, in the order of the blocks.
    peak_on_grid : float
        The grid maximum of the scaled ``sigma_max(M(j w))`` at those scales (``1 / peak`` is what the scales
        aim at; the proven ``lower`` is at most that).
    verification : dict
        What was checked and how (JSON-able).
    elapsed_s : float
        Wall-clock time [s].
    """

    lower: float
    scales: tuple[float, ...]
    peak_on_grid: float
    verification: dict[str, Any]
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class _Channels:
    """The channel realisation ``(A, Bw, Cz, Dzw)`` in a balanced state basis, with the block layout.

    The basis is ``T = diag(2^e)`` (:func:`scipy.linalg.matrix_balance` without permutation): multiplying a
    float by a power of two is exact, so ``T^-1 A T``, ``T^-1 Bw`` and ``Cz T`` are *exactly* similar to the
    system given (the same members, the same eigenvalues) and a certificate for them is one for it. The
    Riccati equation of the KKV loop (entries from 1e-3 to 1e5) is solved reliably only in such a basis.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    zb: np.ndarray
    wb: np.ndarray
    bounds: np.ndarray
    exponents: np.ndarray

    @classmethod
    def of(cls, usys: UncertainSystem) -> "_Channels":
        zb, wb, bounds = [], [], []
        for j, (b, r) in enumerate(usys.blocks):
            cw, cz = _channels(b, r)
            wb += [j] * cw
            zb += [j] * cz
            bounds.append(1.0 if isinstance(b, UReal) else float(b.bound))
        p = usys.parts
        if p.A.size:
            _, (t, _) = linalg.matrix_balance(p.A, permute=False, separate=True)
        else:
            t = np.ones(0)
        e = np.round(np.log2(t)).astype(int)
        t = np.ldexp(1.0, e)
        A = p.A * (1.0 / t)[:, None] * t[None, :]
        return cls(A, p.Bw * (1.0 / t)[:, None], p.Cz * t[None, :], np.array(p.Dzw, dtype=float),
                   np.array(zb, dtype=int), np.array(wb, dtype=int), np.array(bounds), e)


def _grid(A: np.ndarray, points: int) -> np.ndarray:
    """Frequencies [rad/s] for choosing the scales: 0, a log grid spanning the poles' moduli by two decades
    either side, and every pole's imaginary part (where lightly damped peaks sit)."""
    lam = np.linalg.eigvals(A)
    mod = np.abs(lam[np.abs(lam) > 0])
    lo, hi = (float(mod.min()), float(mod.max())) if mod.size else (1.0, 1.0)
    w = np.concatenate([[0.0], np.logspace(math.log10(lo) - 2, math.log10(hi) + 2, points),
                        np.abs(lam.imag[lam.imag > 0])])
    return np.unique(w)


def _responses(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``M(j w) = C (j w I - A)^-1 B + D`` at each frequency (a stack), via one Hessenberg reduction."""
    H, Q = linalg.hessenberg(A, calc_q=True)
    Bh, Ch = Q.T @ B, C @ Q
    n = A.shape[0]
    out = np.empty((w.size, C.shape[0], B.shape[1]), dtype=complex)
    for i, wi in enumerate(w):
        out[i] = Ch @ linalg.solve(1j * wi * np.eye(n) - H, Bh) + D
    return out


def block_scales(sys: _Channels, *, grid_points: int = 48, iterations: int = 40) -> tuple[np.ndarray, float]:
    """The block scales ``s_j`` minimising the peak of the scaled ``sigma_max`` on a grid (module docstring, 1).

    Returns
    -------
    (ndarray, float)
        The scales (normalised to geometric mean 1) and the grid peak of ``sigma_max(Kb S_z^1/2 M S_w^-1/2)``
        at them, ``Kb = diag(b_j)``.
    """
    zb, wb, bounds = sys.zb, sys.wb, sys.bounds
    nb = bounds.size
    Ms = _responses(sys.A, sys.B, sys.C, sys.D, _grid(sys.A, grid_points))
    Ms = np.concatenate([Ms, sys.D[None].astype(complex)])  # w = inf
    Ms = Ms * bounds[zb][None, :, None]

    def peak_and_grad(y: np.ndarray, beta: float) -> tuple[float, np.ndarray, float]:
        dz, dw = np.exp(0.5 * y[zb]), np.exp(-0.5 * y[wb])
        X = Ms * dz[None, :, None] * dw[None, None, :]
        # the top singular triplet from the Hermitian X^H X (a batched eigh: cheaper than a full SVD)
        lam, V = np.linalg.eigh(np.conj(np.swapaxes(X, 1, 2)) @ X)
        s = np.sqrt(np.maximum(lam[:, -1], 0.0))
        v = V[:, :, -1]
        u = np.einsum("fij,fj->fi", X, v) / np.maximum(s, 1e-300)[:, None]
        top = float(s.max())
        e = np.exp(beta * (s / top - 1.0))
        f = top * (1.0 + math.log(e.sum()) / beta)
        wts = e / e.sum()
        # d sigma / d y_j = sigma / 2 (sum_{z in j} |u|^2 - sum_{w in j} |v|^2)
        gu = np.abs(u) ** 2
        gv = np.abs(v) ** 2
        g = np.zeros(nb)
        np.add.at(g, zb, 0.5 * (wts * s) @ gu)
        np.add.at(g, wb, -0.5 * (wts * s) @ gv)
        return f, g, top

    y = np.zeros(nb)
    if nb > 1:
        for beta in (20.0, 200.0):
            res = optimize.minimize(lambda v: peak_and_grad(v, beta)[:2], y, jac=True, method="L-BFGS-B",
                                    options={"maxiter": iterations})
            y = res.x - res.x.mean()
    y = np.clip(y, -60.0, 60.0)
    return np.exp(y), peak_and_grad(y, 200.0)[2]


def _scaled(sys: _Channels, scales: np.ndarray, k: float):
    zb, wb, bounds = sys.zb, sys.wb, sys.bounds
    kz = k * bounds[zb] * np.sqrt(scales[zb])
    iw = 1.0 / np.sqrt(scales[wb])
    return sys.A, sys.B * iw[None, :], sys.C * kz[:, None], sys.D * kz[:, None] * iw[None, :]


def _riccati(sys: _Channels, scales: np.ndarray, k: float, eps_rel: float) -> np.ndarray | None:
    """The stabilising solution of the bounded real lemma's Riccati equation for the scaled channels at ``k``,
    with ``eps I`` added to its constant term (module docstring, 2); None when it has none."""
    A, B, C, D = _scaled(sys, scales, k)
    R = np.eye(D.shape[1]) - D.T @ D
    if np.linalg.eigvalsh(0.5 * (R + R.T))[0] <= 0:
        return None
    Ri = np.linalg.inv(R)
    Ab = A + B @ Ri @ (D.T @ C)
    Q = C.T @ (np.eye(C.shape[0]) + D @ Ri @ D.T) @ C
    Q = 0.5 * (Q + Q.T)
    Q = Q + eps_rel * max(float(np.max(np.abs(Q))), 1e-300) * np.eye(A.shape[0])
    G = B @ Ri @ B.T
    n = A.shape[0]
    H = np.block([[Ab, 0.5 * (G + G.T)], [-Q, -Ab.T]])
    try:
        T, Z, sdim = linalg.schur(H, output="real", sort="lhp")
    except (np.linalg.LinAlgError, ValueError):
        return None
    if sdim != n:
        return None
    X1, X2 = Z[:n, :n], Z[n:, :n]
    try:
        P = np.linalg.solve(X1.T, X2.T).T
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(P)):
        return None
    return 0.5 * (P + P.T)


def _n_float(sys: _Channels, P: np.ndarray, scales: np.ndarray, k: float) -> np.ndarray:
    """(Q)'s matrix ``N`` in floating point."""
    zb, wb, bounds = sys.zb, sys.wb, sys.bounds
    kz2 = (k * bounds[zb]) ** 2 * scales[zb]
    Cs, Ds = sys.C * kz2[:, None], sys.D * kz2[:, None]
    N11 = sys.A.T @ P + P @ sys.A + sys.C.T @ Cs
    N12 = P @ sys.B + sys.C.T @ Ds
    N22 = sys.D.T @ Ds - np.diag(scales[wb])
    N = np.block([[N11, N12], [N12.T, N22]])
    return 0.5 * (N + N.T)


def _float_ok(sys: _Channels, scales: np.ndarray, k: float) -> np.ndarray | None:
    """A ``P`` whose float ``N`` at ``k`` is negative definite with some room, else None."""
    for eps in _EPS:
        P = _riccati(sys, scales, k, eps)
        if P is None:
            continue
        N = _n_float(sys, P, scales, k)
        lam = np.linalg.eigvalsh(N)
        if lam[-1] < -1e-12 * max(1.0, float(np.max(np.abs(lam)))):
            return P
    return None


def quadratic_certificate_holds(sys: _Channels, P: np.ndarray, scales: np.ndarray, k: float
                                ) -> dict[str, Any]:
    """Whether (Q) holds for the float matrices given, decided in exact rational arithmetic.

    ``P``, the scales and ``k`` are taken as the rationals their floats are; ``A, Bw, Cz, Dzw`` likewise. The
    answer ``holds`` is a proof (together with ``A`` Hurwitz, module docstring); ``False`` only means this
    certificate does not prove it.
    """
    zb, wb, bounds = sys.zb, sys.wb, sys.bounds
    kq = fmpq(*float(k).as_integer_ratio())
    Aq, Bq, Cq, Dq, Pq = (to_fmpq_mat(x) for x in (sys.A, sys.B, sys.C, sys.D, P))
    nz, nw = Cq.nrows(), Bq.ncols()
    # K S_z K on z (diagonal), S_w on w (diagonal): exact products of the rational scales and bounds
    sq = [fmpq(*float(s).as_integer_ratio()) for s in scales]
    bq = [fmpq(*float(b).as_integer_ratio()) for b in bounds]
    KSK = to_fmpq_mat(np.zeros((nz, nz)))
    for i, j in enumerate(zb):
        KSK[i, i] = kq * kq * bq[j] * bq[j] * sq[j]
    Sw = to_fmpq_mat(np.zeros((nw, nw)))
    for i, j in enumerate(wb):
        Sw[i, i] = sq[j]
    CtK = Cq.transpose() * KSK
    N11 = Aq.transpose() * Pq + Pq * Aq + CtK * Cq
    N12 = Pq * Bq + CtK * Dq
    N22 = Dq.transpose() * KSK * Dq - Sw
    N = block([[N11, N12], [N12.transpose(), N22]])
    pd = positive_definite_exact(-N, -_n_float(sys, P, scales, k))
    return {"holds": bool(pd["positive_definite"]), "size": N.nrows(),
            "least_eigenvalue_of_minus_N": pd["least_eigenvalue_float"], "tau": pd["tau"],
            "residual_frobenius": pd["residual_frobenius"]}


def quadratic_bound(usys: UncertainSystem, *, k_max: float = 10.0, grid_points: int = 48,
                    time_limit_s: float = 60.0, nominal_proof: dict[str, Any] | None = None) -> QuadraticBound:
    """The largest ``k`` (up to ``k_max``) proven by one certificate of (Q) (module docstring).

    Parameters
    ----------
    usys : UncertainSystem
        The closed loop; its nominal ``A`` must be Hurwitz (else ``lower = 0`` with the reason).
    k_max : float
        The largest scale looked for (a bound above it is reported as ``k_max``).
    grid_points : int
        Log-spaced frequencies (besides 0, inf and the poles') for choosing the scales.
    time_limit_s : float
        The bisection stops once past it (the bound found so far stays proven).
    nominal_proof : dict, optional
        :func:`.exact.hurwitz_exact` of ``usys``'s ``A`` when the caller has it (the exact Routh array of a
        46-state matrix takes seconds); computed here otherwise.

    Returns
    -------
    QuadraticBound
    """
    t0 = time.monotonic()
    if not isinstance(usys, UncertainSystem):
        raise SimulationTypeError(f"quadratic_bound: usys must be an UncertainSystem; got {type(usys).__name__}")
    for name, v in (("k_max", k_max), ("time_limit_s", time_limit_s)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ParameterError(f"quadratic_bound: {name} must be a finite number > 0; got {shown(v)}")
    if isinstance(grid_points, bool) or not isinstance(grid_points, (int, np.integer)) or grid_points < 2:
        raise ParameterError(f"quadratic_bound: grid_points must be an integer >= 2; got {shown(grid_points)}")
    A = usys.parts.A
    nominal = hurwitz_exact(A) if nominal_proof is None else dict(nominal_proof)
    ver: dict[str, Any] = {"method": "constant D scalings, bounded-real Riccati certificate, exact rational check "
                                     "of the LMI (Q) (kkv_analysis.linear.robust_quadratic)",
                           "nominal": {"what": "the nominal state matrix is Hurwitz", **nominal}}
    nb = len(usys.blocks)
    if not nominal["hurwitz"] or nb == 0:
        ver["lower"] = ("the nominal state matrix is not Hurwitz: no margin" if not nominal["hurwitz"] else
                        "no uncertain blocks")
        return QuadraticBound(0.0 if not nominal["hurwitz"] else k_max, (), math.nan, ver, time.monotonic() - t0)
    sys = _Channels.of(usys)
    scales, peak = block_scales(sys, grid_points=grid_points)
    # bisection on the float test between lo (passed, or 0) and hi
    aim = min(k_max, 1.0 / peak if peak > 0 else k_max)
    lo, lo_P, hi = 0.0, None, aim
    P = _float_ok(sys, scales, hi)
    if P is not None:
        lo, lo_P = hi, P
    else:
        for _ in range(_BISECTIONS):
            if time.monotonic() - t0 > time_limit_s:
                break
            mid = 0.5 * (lo + hi)
            P = _float_ok(sys, scales, mid)
            if P is not None:
                lo, lo_P = mid, P
            else:
                hi = mid
            if hi - lo <= 2e-3 * hi:
                break
    ver["scales"] = {"what": "one scale per block, chosen on a frequency grid (it decides how tight, not whether)",
                     "grid_peak_sigma_max": peak, "aimed_k": aim}
    # exact check; on failure step down
    k = lo
    for attempt in range(6):
        if lo_P is None or k <= 0:
            break
        check = quadratic_certificate_holds(sys, lo_P, scales, k)
        if check["holds"]:
            ver["lower"] = {"what": "the LMI (Q) at k = lower holds exactly: every member of the box scaled by "
                                    "lower is Hurwitz (module docstring's proof)", "k": k, **check,
                            "attempts": attempt + 1}
            return QuadraticBound(float(k), tuple(float(s) for s in scales), float(peak), ver, time.monotonic() - t0)
        k = k * (1.0 - 1e-3 * 4 ** attempt)
        lo_P = _float_ok(sys, scales, k)
    ver["lower"] = "no certificate of (Q) passed the exact check: no proven bound from this route"
    return QuadraticBound(0.0, tuple(float(s) for s in scales), float(peak), ver, time.monotonic() - t0)
