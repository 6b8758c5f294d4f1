"""The mixed-mu upper bound over every frequency by a verified sweep: pointwise D-G LMIs and a rigorous Lipschitz bound.

The generalised-KYP route (:mod:`.robust_lmi`) carries the state matrix in its
LMI (size ``states + channels``); for a loop of tens of states (the KKV
closed loop: 56 states, 23 real parameters) each such SDP took minutes in
cvxpy and Clarabel failed on stiff realisations (poles spread over three
decades). This route keeps the SDP at the size of the channels.

What is proven, per frequency piece
-----------------------------------
Let ``Phi(M) = M^* D_z M + j(G M - M^* G^*) - W`` (the D-G inequality of
:mod:`.robust_lmi`; ``Phi(M(jw)) < 0`` proves ``mu(M(jw)) < beta``). At a
frequency ``w0``:

1. ``R0 = (j w0 I - A)^-1``, ``Cz R0``, ``R0 Bw`` and ``M(j w0)`` are enclosed
   in complex balls by FLINT's ``acb_mat`` (rigorous interval arithmetic);
   ``M~`` is the midpoint, ``e0`` a bound on ``||M(j w0) - M~||``.
2. For ``|w - w0| <= h`` with ``h ||R0|| < 1``:
   ``M(jw) - M(jw0) = -j(w - w0) Cz R0 (I + j(w - w0) R0)^-1 R0 Bw``, so
   ``||M(jw) - M~|| <= rho = h ||Cz R0|| ||R0 Bw|| / (1 - h ||R0||) + e0``
   (upper bounds of the spectral norms from the balls' entrywise bounds, :func:`_norm_upper`).
3. With ``M = M~ + E``, ``||E|| <= rho``: ``Phi(M) = Phi(M~) + E^* D_z M~ +
   M~^* D_z E + E^* D_z E + j(G E - E^* G^*)``, whose added part has norm at
   most ``c = 2 ||D_z|| ||M~|| rho + ||D_z|| rho^2 + 2 ||G|| rho``.
4. ``-Phi(M~) - c I`` is proven positive definite in exact rational
   arithmetic (:func:`.exact.positive_definite_exact`, ``M~``, ``D``, ``G``
   and ``c`` as exact rationals, ``c`` rounded up): then ``Phi(M(jw)) < 0`` on
   the whole piece.

The tail ``[W, inf]``: for ``w >= W > ||A||``, ``||(jwI - A)^-1|| <= 1/(w -
||A||)``, so ``||M(jw) - Dzw|| <= ||Cz|| ||Bw|| / (W - ||A||)`` and one
certificate at ``M~ = Dzw`` (exact) covers it, ``w = inf`` (well-posedness)
included. The pieces are placed greedily from 0 upward, each of the width
its certificate allows, a gap re-queued; together they cover ``[0, inf]``, and
the argument of :mod:`.robust` (nominal Hurwitz, continuity) turns the cover
into the proven stability margin.
"""

from __future__ import annotations

import math
import time
from typing import Any

import cvxpy as cp
import numpy as np
from flint import acb, acb_mat, arb, ctx, fmpq

from .exact import hermitian_embedding, positive_definite_exact, to_fmpq_mat
from .robust_lmi import _balanced, _herm, scaling_variables
from .uncertain import UncertainSystem, UReal

__all__ = ["SweepLMI", "sweep_cover"]

#: Each piece's certified width is chosen so that the perturbation bound ``c`` takes at most this share of
#: the point's margin (the rest absorbs rounding in the exact check).
MARGIN_SHARE = 0.5
#: Width of a piece at most this multiple of its centre frequency (and at least ``MIN_WIDTH`` rad/s).
MAX_RELATIVE_WIDTH = 0.5
MIN_WIDTH = 1e-9
#: From this many channels the pointwise SDP goes to SCS instead of Clarabel: Clarabel factors the dense
#: scaling block of its PSD cone (of order (2 nw)^2 / 2 rows), whose cost grows with the fourth power of the
#: channel count; SCS's first-order steps do not (the answer is only a proposal: the exact check decides).
SCS_CHANNELS = 12
#: Working precision [bits] of the ball arithmetic of the enclosures (53 left radii of 1e3 on a realisation
#: with ||(jwI - A)^-1|| of 1e7; the midpoint is rounded to double afterwards, its distance counted in e0).
ENCLOSURE_BITS = 128
#: The pointwise SDP minimises ``lambda + SCALING_PRICE * (sum ||G_i||_F + sum tr D_i)``.
SCALING_PRICE = 1e-4


def _up(x: float) -> float:
    """A float at least ``x`` (one relative 1e-9 up: covers the rounding of the float steps before it)."""
    return float(x) * (1.0 + 1e-9) + 1e-300 if x >= 0 else float(x) * (1.0 - 1e-9)


def _arb_upper(x: arb) -> float:
    return _up(float(x.mid()) + float(x.rad()))


def _acb_of(X: np.ndarray) -> acb_mat:
    X = np.asarray(X, dtype=complex)
    r, c = X.shape
    return acb_mat(r, c, [acb(float(v.real), float(v.imag)) for v in X.ravel()])


def _norm_upper(X: acb_mat) -> float:
    """An upper bound on the spectral norm of every matrix in the ball ``X``: with ``U`` the entrywise upper
    bounds of ``|X|`` (rounded up), ``||X||_2 <= || |X| ||_2 <= ||U||_2 <= min(||U||_F, sqrt(||U||_1
    ||U||_inf))`` (the spectral norm is monotone in the entrywise absolute value; Hoelder's bound), the float
    sums inflated by a relative 1e-9, far above their rounding."""
    r, c = X.nrows(), X.ncols()
    U = np.array([_arb_upper(e.abs_upper()) for e in X.entries()], dtype=float).reshape(r, c)
    fro = _up(float(np.sqrt(np.sum(U * U))))
    holder = _up(float(np.sqrt(np.max(np.sum(U, axis=0)) * np.max(np.sum(U, axis=1))))) if U.size else 0.0
    return min(fro, holder)


def _mid_rad(X: acb_mat) -> tuple[np.ndarray, float]:
    """The midpoint (float, complex) and an upper bound on the Frobenius norm of the radii."""
    r, c = X.nrows(), X.ncols()
    mid = np.zeros((r, c), dtype=complex)
    rad2 = 0.0
    for k, e in enumerate(X.entries()):
        re, im = e.real, e.imag
        mid.flat[k] = complex(float(re.mid()), float(im.mid()))
        rr = float(re.rad()) + float(im.rad()) + abs(float(re.mid()) - mid.flat[k].real) + abs(
            float(im.mid()) - mid.flat[k].imag)
        rad2 += rr * rr
    return mid, _up(math.sqrt(rad2))


class SweepLMI:
    """The pointwise D-G problem of an uncertain system (size of its channels), built once, and the checks.

    Parameters
    ----------
    usys : UncertainSystem
    scaled : sequence of bool, optional
        As :class:`.robust_lmi.IntervalLMI`.
    """

    def __init__(self, usys: UncertainSystem, scaled=None) -> None:
        p = usys.parts
        self.n, self.nw, self.nz = p.A.shape[0], p.Bw.shape[1], p.Cz.shape[0]
        # the exact power-of-2 balancing of the states only (the same transfer function; robust_lmi._balanced):
        # the norms of the Lipschitz bound are those of a balanced realisation, not of one with a gain of 1e11
        self.A, self.Bw, self.Cz, self.Dzw = _balanced(p.A, p.Bw, p.Cz, p.Dzw, np.zeros(self.nw, dtype=bool))
        self.scaled = [True] * len(usys.blocks) if scaled is None else [bool(s) for s in scaled]
        self.layout = []
        w0 = z0 = 0
        for (b, r), sc in zip(usys.blocks, self.scaled):
            rw, rz = (r, r) if isinstance(b, UReal) else (b.rows, b.cols)
            self.layout.append(("real" if isinstance(b, UReal) else "complex", rw, rz, w0, z0, sc))
            w0, z0 = w0 + rw, z0 + rz
        self.solves = 0
        self.norm_A = _up(float(np.linalg.norm(self.A, "fro"))) if self.n else 0.0
        self.norm_B = _up(float(np.linalg.norm(self.Bw, "fro")))
        self.norm_C = _up(float(np.linalg.norm(self.Cz, "fro")))
        self._build()

    def _build(self) -> None:
        if all(rw == 1 and rz == 1 for _, rw, rz, _, _, _ in self.layout):
            self._build_scalar()
            return
        self.scalar = False
        nw, nz = self.nw, self.nz
        self.Mp = cp.Parameter((nz, nw), complex=True)
        self.beta2 = cp.Parameter(nonneg=True)
        sv = scaling_variables(self.layout, nw, nz, real_scalars=True)
        cons, self.D, self.G = sv.cons, sv.D, sv.G
        Dz, W_s, W_f, Gt = sv.Dz, sv.W_s, sv.W_f, sv.Gt
        W = self.beta2 * W_s + W_f
        self.lam = cp.Variable()
        T = 1j * (Gt @ self.Mp) - 1j * (self.Mp.H @ Gt.H) - W - self.lam * np.eye(nw)
        S = cp.bmat([[T, self.Mp.H @ Dz], [Dz @ self.Mp, -Dz]])
        cons += [0.5 * (S + S.H) << 0, self.lam >= -1.0]
        # a small price on the size of the scalings: where a term does not matter (G at a frequency where M
        # is real) the solver would otherwise return any size, and the piece's width shrinks with ||G||
        reg = sum(cp.norm(g, "fro") for g in self.G if g is not None) + sum(
            cp.real(cp.trace(d)) if not d.is_scalar() else d for d in self.D)
        self.problem = cp.Problem(cp.Minimize(self.lam + SCALING_PRICE * reg), cons)

    def _build_scalar(self) -> None:
        """Every block a single channel (the common case): ``D = diag(d)``, ``G = diag(g)`` and the LMI in its
        real embedding with real parameters ``Re M``, ``Im M``; canonicalised once by cvxpy (the complex form
        took over a minute per solve at 23 channels)."""
        self.scalar = True
        n = self.nw
        self.Mr = cp.Parameter((n, n))
        self.Mi = cp.Parameter((n, n))
        self.beta2 = cp.Parameter(nonneg=True)
        d = cp.Variable(n)
        is_real = np.array([k == "real" for k, *_ in self.layout])
        g = cp.Variable(n)
        sc = np.array([float(s_) for *_, s_ in self.layout])
        Dz = cp.diag(d)
        G = cp.diag(cp.multiply(g, is_real.astype(float)))
        ws = cp.diag(cp.multiply(d, sc))
        wf = cp.diag(cp.multiply(d, 1.0 - sc))
        self.lam = cp.Variable()
        W = self.beta2 * ws + wf
        GMi, GMr = G @ self.Mi, G @ self.Mr
        Tr = -(GMi + GMi.T) - W - self.lam * np.eye(n)
        Ti = GMr - GMr.T
        Sr = cp.bmat([[Tr, self.Mr.T @ Dz], [Dz @ self.Mr, -Dz]])
        Si = cp.bmat([[Ti, -(self.Mi.T @ Dz)], [Dz @ self.Mi, np.zeros((n, n))]])
        E = cp.bmat([[Sr, -Si], [Si, Sr]])
        cons = [0.5 * (E + E.T) << 0, d >= 1.0, self.lam >= -1.0]
        self.d_var, self.g_var, self.is_real = d, g, is_real
        self.problem = cp.Problem(cp.Minimize(self.lam + SCALING_PRICE * (cp.sum(d) + cp.norm1(g))), cons)

    def _solved(self, **options: Any) -> bool:
        """Solve the problem as built (Clarabel unless ``options`` name another solver); False when the solver
        fails or gives no usable answer (the caller then has no certificate: never a bound)."""
        try:
            self.problem.solve(**({"solver": cp.CLARABEL} | options))
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException:  # noqa: BLE001 - cvxpy's SolverError and Clarabel's Rust panics
            return False
        return self.problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self.lam.value is not None

    def solve(self, M: np.ndarray, beta: float) -> dict[str, Any] | None:
        """The solver's (D, G) at a matrix ``M`` (None on failure)."""
        if self.scalar:
            M = np.asarray(M, dtype=complex)
            self.Mr.value, self.Mi.value = M.real, M.imag
            self.beta2.value = float(beta) ** 2
            self.solves += 1
            scs = dict(solver=cp.SCS, eps_abs=1e-7, eps_rel=1e-7) if self.nw >= SCS_CHANNELS else {}
            if not self._solved(**scs):
                return None
            dv, gv = np.asarray(self.d_var.value), np.asarray(self.g_var.value)
            return {"lambda": float(self.lam.value), "D": [np.array([[x]]) for x in dv],
                    "G": [np.array([[x]]) if r else None for x, r in zip(gv, self.is_real)]}
        self.Mp.value = np.asarray(M, dtype=complex)
        self.beta2.value = float(beta) ** 2
        self.solves += 1
        if not self._solved():
            return None
        return {"lambda": float(self.lam.value), "D": [np.atleast_2d(np.asarray(d.value)) for d in self.D],
                "G": [None if g is None else np.atleast_2d(np.asarray(g.value)) for g in self.G]}

    def _scalings(self, cand: dict, beta: float):
        """Exact (re, im) of D_z, W, G and float norms of D_z and G, from a candidate."""
        nw, nz = self.nw, self.nz
        bq = fmpq(*float(beta).as_integer_ratio())
        Dz_re, Dz_im = np.zeros((nz, nz)), np.zeros((nz, nz))
        W_re, W_im = np.zeros((nw, nw)), np.zeros((nw, nw))
        G_re, G_im = np.zeros((nw, nz)), np.zeros((nw, nz))
        Wf_re, Wf_im = np.zeros((nw, nw)), np.zeros((nw, nw))
        ok = True
        for (kind, rw, rz, w0, z0, sc), Dv, Gv in zip(self.layout, cand["D"], cand["G"]):
            if kind == "real":
                dre, dim = _herm(Dv)
                ok &= positive_definite_exact(hermitian_embedding(to_fmpq_mat(dre), to_fmpq_mat(dim)))[
                    "positive_definite"]
                Dz_re[z0:z0 + rz, z0:z0 + rz], Dz_im[z0:z0 + rz, z0:z0 + rz] = dre, dim
                tgt = (W_re, W_im) if sc else (Wf_re, Wf_im)
                tgt[0][w0:w0 + rw, w0:w0 + rw], tgt[1][w0:w0 + rw, w0:w0 + rw] = dre, dim
                gre, gim = _herm(Gv)
                G_re[w0:w0 + rw, z0:z0 + rz], G_im[w0:w0 + rw, z0:z0 + rz] = gre, gim
            else:
                d = float(np.real(Dv).ravel()[0])
                ok &= d > 0
                Dz_re[z0:z0 + rz, z0:z0 + rz] = d * np.eye(rz)
                (W_re if sc else Wf_re)[w0:w0 + rw, w0:w0 + rw] = d * np.eye(rw)
        q = to_fmpq_mat
        b2 = bq * bq
        Wq_re = q(W_re) * b2 + q(Wf_re)
        Wq_im = q(W_im) * b2 + q(Wf_im)
        norms = (_up(float(np.linalg.norm(Dz_re + 1j * Dz_im, "fro"))), _up(float(np.linalg.norm(G_re + 1j * G_im,
                                                                                                    "fro"))))
        return ok, (q(Dz_re), q(Dz_im)), (Wq_re, Wq_im), (q(G_re), q(G_im)), norms

    def check(self, Mt: np.ndarray, rho: float, beta: float, cand: dict, shift: float | None = None) -> dict[str, Any]:
        """Prove ``-Phi(M~) - c I > 0`` exactly, with ``c`` the perturbation bound for ``||E|| <= rho`` (or
        ``c = shift`` when given)."""
        ok, (Dre, Dim), (Wre, Wim), (Gre, Gim), (nD, nG) = self._scalings(cand, beta)
        rec: dict[str, Any] = {"rho": rho, "scalings_positive_definite": bool(ok)}
        if not ok:
            rec["certified"] = False
            return rec
        nM = _up(float(np.linalg.norm(Mt, "fro")))
        c = _up(2 * nD * nM * rho + nD * rho * rho + 2 * nG * rho) if shift is None else float(shift)
        rec["perturbation_bound"] = c
        rec["norms"] = (nD, nG, nM)
        Mre, Mim = to_fmpq_mat(Mt.real), to_fmpq_mat(Mt.imag)
        MreT, MimT = Mre.transpose(), Mim.transpose()
        # M^* Dz M, with M^* = M_re^T - j M_im^T
        DM_re = Dre * Mre - Dim * Mim
        DM_im = Dre * Mim + Dim * Mre
        Q_re = MreT * DM_re + MimT * DM_im
        Q_im = MreT * DM_im - MimT * DM_re
        # j (G M - M^* G^*): G M = (Gre Mre - Gim Mim) + j (Gre Mim + Gim Mre); X - X^* is 2j Im-part-Hermitian
        GM_re = Gre * Mre - Gim * Mim
        GM_im = Gre * Mim + Gim * Mre
        # j (X - X^*) with X = GM: real part -(X_im + X_im^T), imaginary part (X_re - X_re^T)
        J_re = -(GM_im + GM_im.transpose())
        J_im = GM_re - GM_re.transpose()
        Phi_re = Q_re + J_re - Wre
        Phi_im = Q_im + J_im - Wim
        cq = fmpq(*float(c).as_integer_ratio())
        S = hermitian_embedding(-Phi_re, -Phi_im)
        for i in range(S.nrows()):
            S[i, i] = S[i, i] - cq
        chk = positive_definite_exact(S)
        rec["margin_float"] = chk["least_eigenvalue_float"]
        rec["certified"] = bool(chk["positive_definite"])
        return rec

    # ------------------------------------------------------------------ frequency pieces
    def enclose(self, w0: float) -> dict[str, Any]:
        """Rigorous enclosures at ``w0``: ``M~``, ``e0``, ``||R0||``, ``||Cz R0||``, ``||R0 Bw||`` (upper)."""
        n = self.n
        if n == 0:
            return {"M": self.Dzw.astype(complex), "e0": 0.0, "r": 0.0, "a": 0.0, "b": 0.0}
        old = ctx.prec
        ctx.prec = ENCLOSURE_BITS
        try:
            K = _acb_of(1j * w0 * np.eye(n) - self.A)
            R0 = K.inv()
            CR = _acb_of(self.Cz) * R0
            RB = R0 * _acb_of(self.Bw)
            Mb = CR * _acb_of(self.Bw) + _acb_of(self.Dzw)
            Mt, e0 = _mid_rad(Mb)
        finally:
            ctx.prec = old
        return {"M": Mt, "e0": e0, "r": _norm_upper(R0), "a": _norm_upper(CR), "b": _norm_upper(RB)}


def _width(lmi: SweepLMI, enc: dict, beta: float, cand: dict, w0: float, h_guess: float):
    """The certified half-width of the piece around ``w0``: one exact check proves ``-Phi(M~) > m I`` (``m``
    half the float margin); then the largest ``rho`` with ``c(rho) <= m`` (a quadratic, rounded down) and
    the ``h`` with ``h a b / (1 - h r) + e0 = rho``. None when nothing is certified."""
    rec = lmi.check(enc["M"], 0.0, beta, cand)
    lam = rec.get("margin_float", 0.0)
    if not rec["certified"] or not lam > 0:
        return None
    m = 0.5 * lam
    rec = lmi.check(enc["M"], 0.0, beta, cand, shift=m)
    if not rec["certified"]:
        return None
    nD, nG, nM = rec["norms"]
    # nD rho^2 + (2 nD nM + 2 nG) rho - m <= 0
    bq = 2.0 * nD * nM + 2.0 * nG
    rho = (2.0 * m / (bq + math.sqrt(bq * bq + 4.0 * nD * m))) * (1.0 - 1e-9) if nD > 0 else m / max(bq, 1e-300)
    room = rho - enc["e0"]
    if not room > 0:
        return None
    ab, r = enc["a"] * enc["b"], enc["r"]
    h = room / (ab + r * room) * (1.0 - 1e-9) if ab + r * room > 0 else math.inf
    h = min(h, max(MAX_RELATIVE_WIDTH * w0, 4.0 * h_guess, MIN_WIDTH) * 1e6)
    if not h >= MIN_WIDTH:
        return None
    return h, -cand["lambda"]


def sweep_cover(lmi: SweepLMI, target: float, deadline: float, max_points: int = 4000,
                w_start: float = 0.0) -> tuple[list[tuple[float, float, float]], dict[str, Any]]:
    """Cover ``[0, inf]`` with certified pieces at ``beta = target`` (raised by 1.1 at a point where it cannot
    be certified): returns ``[(lo, hi, beta)]`` and a record; ``"failed"`` in the record when the budget ran
    out (then the cover is incomplete and proves nothing)."""
    pieces: list[tuple[float, float, float]] = []
    records = []
    # the tail first: W large enough that the tail's perturbation is small
    tail_rec = None
    beta = target
    M_inf = lmi.Dzw.astype(complex)
    cand = lmi.solve(M_inf, beta)
    W = math.inf
    if cand is not None and cand["lambda"] < 0:
        m = -cand["lambda"]
        for k in range(60):
            # rho = ||Cz|| ||Bw|| / (W - ||A||); choose W so that rho is small against the margin
            scale = 2.0 ** k
            W_try = lmi.norm_A + scale * max(lmi.norm_B * lmi.norm_C, 1e-300) / max(m, 1e-300)
            rho = lmi.norm_B * lmi.norm_C / (W_try - lmi.norm_A) if lmi.n else 0.0
            rec = lmi.check(M_inf, _up(rho), beta, cand)
            if rec["certified"]:
                W, tail_rec = W_try, rec
                break
    if tail_rec is None:
        return [], {"failed": "the tail [W, inf] could not be certified"}
    pieces.append((W, math.inf, beta))
    stack = [(w_start, W)]
    h_guess = max(W * 1e-3, MIN_WIDTH)
    while stack:
        a, b = stack.pop()
        if a >= b:
            continue
        if time.monotonic() > deadline or lmi.solves > max_points:
            return pieces, {"failed": f"budget ran out at {a:.6g} rad/s", "points": len(records)}
        w0 = 0.0 if a == 0.0 else min(a + 0.5 * h_guess, b)
        enc = lmi.enclose(w0)
        beta_w = target
        got = None
        for _ in range(40):
            cand = lmi.solve(enc["M"], beta_w)
            if cand is not None and cand["lambda"] < 0:
                got = _width(lmi, enc, beta_w, cand, w0, h_guess)
                if got is not None:
                    break
            beta_w *= 1.1
        if got is None:
            return pieces, {"failed": f"no certificate at {w0:.6g} rad/s", "points": len(records)}
        h, margin = got
        pieces.append((max(a, w0 - h), min(b, w0 + h), beta_w))
        records.append({"w": w0, "h": h, "beta": beta_w, "margin": margin})
        h_guess = h
        if w0 + h < b:
            stack.append((w0 + h, b))
        if w0 - h > a:
            stack.append((a, w0 - h))
    pieces.sort()
    return pieces, {"points": len(records), "tail_from": W, "solves": lmi.solves}
