"""Robust stability over a real-parametric box: a proven lower bound, a verified destabilising member.

:func:`robust_stability` answers MATLAB's ``robstab`` question for an
:class:`~.uncertain.UncertainSystem` (the closed loop, its state matrix the
one whose stability counts): the stability margin ``k*``, the largest ``k``
such that every member with ``|delta_i| <= k`` (every complex block of norm
at most ``k`` times its bound) is stable.

The lower bound is a proof
--------------------------
1. The nominal state matrix ``A`` is proven Hurwitz exactly
   (:func:`.exact.hurwitz_exact`: charpoly and Routh array in rationals).
2. ``[0, inf]`` is covered by frequency pieces on each of which ``mu(M(jw))
   < beta`` is proven for every ``w``, ``inf`` included, by one of two routes
   (:func:`proven_bound`): intervals with rational ends shared by
   neighbours, one LMI of the generalised KYP lemma with D-G scalings each
   (:mod:`.robust_lmi`); or a sweep of pointwise D-G LMIs whose pieces'
   widths come from a rigorous Lipschitz bound on ``M(jw)`` (ball
   arithmetic) and a tail certificate at ``M(j inf)`` (:mod:`.robust_sweep`).
   Every solver answer is only a proposal, re-checked in exact rational
   arithmetic.
3. Then every member with ``||Delta|| <= 1/beta`` is stable: along
   ``t Delta``, ``t`` in ``[0, 1]``, the member stays well posed
   (``det(I - Dzw t Delta) != 0``, the FDI at ``w = inf``), so its eigenvalues
   move continuously from the Hurwitz nominal; one reaching ``Re s >= 0``
   would cross the axis at some ``s = jw``, where ``det(sI - A(t Delta)) =
   det(sI - A) det(I - M(s) t Delta) / det(I - Dzw t Delta)`` would vanish,
   contradicting step 2. So ``lower = 1/beta`` (rounded down). The
   pieces are refined where a certificate fails (an interval split in two,
   a sweep piece narrowed) and, past a budget, a piece's ``beta`` is raised
   until it is certified: the bound is always a proof, the refinement only
   decides how tight. A cover that cannot be completed in the budget gives
   ``lower = 0`` with the reason in ``verification``, never a partial claim.

A frequency-free route
----------------------
Before the frequency cover, one certificate of quadratic stability with
constant D scalings (:mod:`.robust_quadratic`: an LMI in a Lyapunov matrix
and one scale per block, found by a bounded-real Riccati equation and checked
in exact rationals) proves a bound for every frequency at once. It is
conservative (constant scalings, no G) but cheap; the frequency routes run
after it only when it falls short of the target on a small system (or when
asked for), and the larger proven bound is ``lower``.

The upper bound is a member
---------------------------
A search over directions ``d`` of the real parameters (``max |d_i| = 1``;
every vertex of the box for up to :data:`VERTEX_LIMIT` parameters, else the
coordinate directions and seeded random vertices, then Nelder-Mead from the
best) finds the smallest ``t`` at which the member ``t d`` has an eigenvalue
with ``Re s >= 0`` (a scan in ``t`` and a bisection). The member just past
that crossing is rebuilt from its *physical* values by
:meth:`~.uncertain.UncertainSystem.at` and its state matrix proven not
Hurwitz exactly; ``upper`` is its scale, ``destabilising`` its physical
values, ``critical_frequency`` the imaginary part of its rightmost
eigenvalue. Complex blocks stay at 0 in the search (a valid, possibly looser,
upper bound). The pair ``(w_c, 1 / t_c)`` of each searched direction is a
point of a mu lower bound (the crossing makes ``I - M(j w_c) t_c D_d``
singular).
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize

from kkv_analysis.errors import ParameterError, SimulationTypeError
from kkv_analysis.parameters import shown
from kkv_analysis.report.jsonio import to_jsonable
from kkv_analysis.report.typed import from_jsonable

from .exact import hurwitz_exact
from .robust_lmi import Interval, IntervalLMI
from .robust_quadratic import quadratic_bound
from .uncertain import LFT_MAX_CHANNELS, LFT_MAX_STATES, QUADRATIC_MAX_CHANNELS, UncertainSystem, UReal

__all__ = [
    "ROBUST_STATUSES",
    "VERTEX_LIMIT",
    "FrequencyBound",
    "RobustStability",
    "destabilising_search",
    "proven_bound",
    "robust_stability",
]

#: The answers of :func:`robust_stability`.
ROBUST_STATUSES = ("stable_over_box", "unstable_member_in_box", "undecided", "nominal_unstable")
#: Every vertex of the box is a start of the destabilising search up to this many real parameters.
VERTEX_LIMIT = 8
#: Relative stability tolerance of the search: ``Re s > STABILITY_RTOL * max(1, rho(A))`` counts as unstable
#: (``rho`` the nominal's spectral radius); the member reported is then proven unstable exactly.
STABILITY_RTOL = 1e-9


@dataclass(frozen=True)
class FrequencyBound:
    """A proven mu upper bound ``beta`` over the frequency interval ``[lo, hi]`` [rad/s] (``hi`` may be inf)."""

    lo: float
    hi: float
    beta: float


@dataclass(frozen=True)
class RobustStability:
    """The robust stability of an uncertain system over its box (module docstring).

    Attributes
    ----------
    lower : float
        Proven: every member with all ``|delta_i| <= lower`` (complex blocks scaled likewise) is stable.
    upper : float
        A member at scale ``upper`` (``max |delta_i|``) is verified unstable; ``inf`` if none was found.
    critical_frequency : float
        [rad/s] ``|Im s|`` of that member's rightmost eigenvalue (NaN if none).
    destabilising : dict of str to float
        Its physical parameter values (every real parameter).
    status : str
        ``"stable_over_box"`` (``lower >= 1``), ``"unstable_member_in_box"`` (``upper <= 1``),
        ``"undecided"`` or ``"nominal_unstable"``.
    method : str
        How the bounds were computed, in words.
    verification : dict
        What was checked and how, per bound (JSON-able).
    intervals : tuple of FrequencyBound
        The proven mu upper bounds, covering ``[0, inf]``: ``lower = 1 / max beta``.
    mu_lower_points : tuple of (float, float)
        ``(w [rad/s], mu lower bound)`` at each searched direction's crossing.
    elapsed_s : float
        Wall-clock time of the analysis [s].
    """

    lower: float
    upper: float
    critical_frequency: float
    destabilising: dict[str, float]
    status: str
    method: str
    verification: dict[str, Any]
    intervals: tuple[FrequencyBound, ...] = ()
    mu_lower_points: tuple[tuple[float, float], ...] = ()
    elapsed_s: float = 0.0

    def __post_init__(self) -> None:
        # the verification record is kept in its JSON form, so a result equals its JSON round trip
        object.__setattr__(self, "verification", to_jsonable(self.verification))
        if self.status not in ROBUST_STATUSES:
            raise ValueError(f"RobustStability.status must be one of {ROBUST_STATUSES}; got {self.status!r}")

    @property
    def gap(self) -> float:
        """``upper / lower - 1`` (inf when either side is missing)."""
        if not (self.lower > 0 and math.isfinite(self.upper)):
            return math.inf
        return self.upper / self.lower - 1.0

    def to_json(self) -> dict[str, Any]:
        """The JSON form (:func:`kkv_analysis.report.jsonio.to_jsonable`)."""
        return to_jsonable(self)

    @classmethod
    def from_json(cls, data: Any) -> "RobustStability":
        """Rebuild from :meth:`to_json` (:func:`kkv_analysis.report.typed.from_jsonable`)."""
        return from_jsonable(cls, data)


# ---------------------------------------------------------------------- the search
def _real_layout(usys: UncertainSystem) -> list[tuple[str, UReal, int, int]]:
    """(name, parameter, first w channel, repeat) of each real parameter."""
    out = []
    w0 = 0
    for b, r in usys.blocks:
        if isinstance(b, UReal):
            out.append((b.name, b, w0, r))
            w0 += r
        else:
            w0 += b.rows
    return out


class _Members:
    """Fast state matrices of the members at normalised real deltas (complex blocks at 0)."""

    def __init__(self, usys: UncertainSystem) -> None:
        self.usys = usys
        p = usys.parts
        self.p = p
        self.layout = _real_layout(usys)
        self.nw, self.nz = usys.nchannels
        self._pos = self._positions()
        # relative to the nominal's spectral radius, not ||A||: a badly scaled realisation (a gain of 1e11) has
        # a huge norm and eigenvalues of a few thousand
        self.tol = STABILITY_RTOL * max(1.0, float(np.max(np.abs(np.linalg.eigvals(p.A)))) if p.A.size else 1.0)
        self.evals = 0

    def delta(self, d: np.ndarray) -> np.ndarray:
        """``Delta`` at normalised real deltas ``d``: real blocks on its diagonal (z and w channels aligned for
        a real block), complex blocks 0. The channel positions are laid out once (:meth:`_positions`)."""
        wi, zi, k = self._pos
        D = np.zeros((self.nw, self.nz))
        D[wi, zi] = np.asarray(d, dtype=float)[k]
        return D

    def _positions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w channel, z channel, parameter index) of every diagonal entry the real parameters fill."""
        wis, zis, ks = [], [], []
        zi = wi = k = 0
        for b, r in self.usys.blocks:
            if isinstance(b, UReal):
                wis += range(wi, wi + r)
                zis += range(zi, zi + r)
                ks += [k] * r
                k += 1
                wi, zi = wi + r, zi + r
            else:
                wi, zi = wi + b.rows, zi + b.cols
        return np.array(wis, dtype=int), np.array(zis, dtype=int), np.array(ks, dtype=int)

    def abscissa(self, d: np.ndarray) -> tuple[float, complex]:
        """Largest real part of the eigenvalues of the member at normalised ``d`` (inf if not well posed)."""
        self.evals += 1
        p = self.p
        if not p.A.size:
            return -math.inf, complex(math.nan)
        Delta = self.delta(d)
        IDD = np.eye(self.nz) - p.Dzw @ Delta
        if self.nz and np.linalg.cond(IDD) > 1e12:
            return math.inf, complex(math.nan)
        A = p.A + p.Bw @ Delta @ np.linalg.solve(IDD, p.Cz) if self.nz else p.A
        ev = np.linalg.eigvals(A)
        i = int(np.argmax(ev.real))
        return float(ev.real[i]), complex(ev[i])

    def abscissa_grad(self, d: np.ndarray) -> tuple[float, np.ndarray]:
        """The spectral abscissa at ``d`` and its gradient: ``d Re(l) / d delta_k = Re(v^H dA_k u) / Re-part of
        (v^H u)`` with ``u``, ``v`` the right and left eigenvectors and ``dA_k = Bw (I - Delta Dzw)^-1 E_k
        (I - Dzw Delta)^-1 Cz`` (``E_k`` the channels of parameter ``k``)."""
        from scipy import linalg as sla

        self.evals += 1
        p = self.p
        Delta = self.delta(d)
        nz = self.nz
        L = np.linalg.inv(np.eye(self.nw) - Delta @ p.Dzw)
        R = np.linalg.inv(np.eye(nz) - p.Dzw @ Delta)
        A = p.A + p.Bw @ Delta @ R @ p.Cz
        lam, vl, vr = sla.eig(A, left=True, right=True)
        i = int(np.argmax(lam.real))
        u, v = vr[:, i], vl[:, i]
        left = v.conj() @ p.Bw @ L
        right = R @ p.Cz @ u
        den = v.conj() @ u
        g = np.zeros(len(self.layout))
        zi = wi = k = 0
        for b, r in self.usys.blocks:
            if isinstance(b, UReal):
                g[k] = float(np.real(left[wi:wi + r] @ right[zi:zi + r] / den))
                k += 1
                wi, zi = wi + r, zi + r
            else:
                wi, zi = wi + b.rows, zi + b.cols
        return float(lam[i].real), g

    def unstable(self, d: np.ndarray) -> bool:
        return self.abscissa(d)[0] > self.tol


def _crossing(m: _Members, d: np.ndarray, t_max: float, n_scan: int = 24, iters: int = 40) -> float | None:
    """Smallest ``t`` in ``(0, t_max]`` with the member ``t d`` unstable, to a relative 1e-10 (a scan of
    ``n_scan`` points, then bisection); None when none of the scanned points is unstable."""
    prev = 0.0
    for k in range(1, n_scan + 1):
        t = t_max * k / n_scan
        if m.unstable(t * d):
            lo, hi = prev, t
            for _ in range(iters):
                if hi - lo <= 1e-10 * hi:
                    break
                mid = 0.5 * (lo + hi)
                if m.unstable(mid * d):
                    hi = mid
                else:
                    lo = mid
            return hi
        prev = t
    return None


def destabilising_search(usys: UncertainSystem, *, t_max: float = 10.0, seed: int = 0, max_evals: int = 20000,
                         refine: bool = True) -> dict[str, Any] | None:
    """The smallest-scale unstable member found over directions of the real parameters (module docstring).

    Returns None when no member up to scale ``t_max`` was found unstable, else a dict: ``scale`` (the
    crossing ``t_c``), ``direction`` (normalised, max-norm 1), ``directions_tried``, ``points`` (the
    ``(w_c, 1/t_c)`` of every direction that crossed).
    """
    m = _Members(usys)
    k = len(m.layout)
    if k == 0:
        return None
    # the normalisations' poles: a scale past 1/|b| is not a finite parameter
    skews = [abs(b.skew) for _, b, _, _ in m.layout]
    cap = min([t_max] + [0.999999 / s for s in skews if s > 0])
    rng = np.random.default_rng(seed)
    if k <= VERTEX_LIMIT:
        starts = [np.array(v, dtype=float) for v in itertools.product((-1.0, 1.0), repeat=k)]
    else:
        starts = [s * e for e in np.eye(k) for s in (-1.0, 1.0)]
        starts += [rng.choice([-1.0, 1.0], size=k) for _ in range(4 * VERTEX_LIMIT)]
    best_t, best_d = math.inf, None
    points = []
    for d in starts:
        if m.evals > max_evals:
            break
        t = _crossing(m, d, min(cap, best_t) if math.isfinite(best_t) else cap)
        if t is not None:
            points.append((abs(m.abscissa(t * d)[1].imag), 1.0 / t))
            if t < best_t:
                best_t, best_d = t, d
    if best_d is None:
        return None
    if refine and k > 1:
        # the smallest box reaching instability: min t s.t. abscissa(delta) >= tol, |delta_i| <= t (SLSQP)
        for d0 in (best_d,):
            y0 = np.concatenate([best_t * d0 * (1 + 1e-6), [best_t * (1 + 1e-6)]])
            cons = [{"type": "ineq", "fun": lambda y: y[-1] - np.abs(y[:-1]),
                     "jac": lambda y: np.hstack([-np.diag(np.sign(y[:-1]) + (y[:-1] == 0)), np.ones((k, 1))])},
                    {"type": "ineq", "fun": lambda y: np.array([m.abscissa_grad(y[:-1])[0] - m.tol]),
                     "jac": lambda y: np.concatenate([m.abscissa_grad(y[:-1])[1], [0.0]])[None, :]}]
            try:
                with np.errstate(all="ignore"):
                    res = optimize.minimize(lambda y: y[-1], y0, jac=lambda y: np.eye(k + 1)[-1], method="SLSQP",
                                            constraints=cons, options={"maxiter": 100, "ftol": 1e-12})
                x = res.x[:-1]
            except (np.linalg.LinAlgError, ValueError):
                continue
            if np.all(np.isfinite(x)) and np.max(np.abs(x)) > 0:
                dx = x / float(np.max(np.abs(x)))
                t = _crossing(m, dx, min(cap, best_t * 1.01), n_scan=48)
                if t is not None:
                    points.append((abs(m.abscissa(t * dx)[1].imag), 1.0 / t))
                    if t < best_t:
                        best_t, best_d = t, dx

    if refine and 1 < k <= VERTEX_LIMIT:
        def f(x: np.ndarray) -> float:
            nx = float(np.max(np.abs(x)))
            if nx == 0 or m.evals > max_evals:
                return 1e9
            d = x / nx
            t = _crossing(m, d, min(cap, 1.5 * best_t), n_scan=8)
            return 1e9 if t is None else t

        res = optimize.minimize(f, best_d, method="Nelder-Mead",
                                options={"maxfev": 20 * k, "xatol": 1e-6, "fatol": 1e-9 * best_t})
        if res.fun < best_t:
            x = res.x / float(np.max(np.abs(res.x)))
            t = _crossing(m, x, min(cap, 1.5 * best_t))
            if t is not None and t < best_t:
                best_t, best_d = t, x
                points.append((abs(m.abscissa(t * x)[1].imag), 1.0 / t))
    return {"scale": best_t, "direction": best_d, "directions_tried": len(starts), "points": points,
            "evaluations": m.evals}


def _verified_member(usys: UncertainSystem, scale: float, direction: np.ndarray) -> dict[str, Any] | None:
    """The member just past the crossing, rebuilt from physical values with :meth:`UncertainSystem.at` and
    proven unstable exactly; its scale may be raised a little (relative 1e-8 .. 1e-3) until it is."""
    layout = _real_layout(usys)
    for bump in (1e-8, 1e-6, 1e-4, 1e-3):
        t = scale * (1.0 + bump)
        values = {name: b.value(t * float(v)) for (name, b, _, _), v in zip(layout, direction)}
        try:
            member = usys.at(values)
        except ParameterError:
            continue
        A = np.asarray(member.A, dtype=float)
        ev = np.linalg.eigvals(A)
        proof = hurwitz_exact(A)
        if not proof["hurwitz"]:
            i = int(np.argmax(ev.real))
            return {"scale": float(max(abs(b.delta(values[name])) for name, b, _, _ in layout)), "values": values,
                    "rightmost_eigenvalue": [float(ev[i].real), float(ev[i].imag)], "exact": proof}
    return None


# ----------------------------------------------------------------- the proven bound
def _initial_intervals(usys: UncertainSystem, extra: list[float]) -> list[Interval]:
    A = usys.parts.A
    mags = np.abs(np.linalg.eigvals(A)) if A.size else np.zeros(0)
    mags = mags[mags > 1e-9]
    lo = float(mags.min()) / 10.0 if mags.size else 0.1
    hi = float(mags.max()) * 10.0 if mags.size else 10.0
    pts = set(np.geomspace(lo, hi, max(2, int(math.ceil(math.log10(hi / lo))) + 1)).tolist())
    for w in extra:
        if math.isfinite(w) and w > 0:
            pts.update((w * 0.9, w * 1.1))
    pts = sorted(float(p) for p in pts if p > 0)
    ivs = [Interval(0.0, pts[0])] + [Interval(a, b) for a, b in zip(pts, pts[1:])] + [Interval(pts[-1], math.inf)]
    return ivs


def _prove(lmi: IntervalLMI, target: float, ivs: list[Interval], max_solves: int, max_depth: int,
           deadline: float) -> tuple[list[tuple[Interval, float, dict]], dict[str, Any]]:
    """Cover the intervals with certified bounds: ``target`` where it can be certified (splitting an
    interval where it cannot, down to ``max_depth``), else the least of ``target * 1.25^k`` that is."""
    done: list[tuple[Interval, float, dict]] = []
    queue = [(iv, 0) for iv in ivs]
    failed: list[Interval] = []
    while queue:
        iv, depth = queue.pop(0)
        rec = lmi.certify(iv, target) if lmi.solves < max_solves and time.monotonic() < deadline else None
        if rec is not None:
            done.append((iv, target, rec))
        elif depth < max_depth and lmi.solves < max_solves and time.monotonic() < deadline:
            a, b = iv.split()
            queue = [(a, depth + 1), (b, depth + 1)] + queue
        else:
            failed.append(iv)
    raised = 0
    for iv in failed:
        beta = target
        rec = None
        for _ in range(60):
            beta *= 1.25
            rec = lmi.certify(iv, beta)
            raised += 1
            if rec is not None:
                break
        if rec is None:
            return done, {"failed_interval": [iv.lo, iv.hi], "raised_solves": raised}
        done.append((iv, beta, rec))
    done.sort(key=lambda x: x[0].lo)
    return done, {"raised_solves": raised, "intervals_raised": len(failed)}


#: ``method="auto"`` uses the generalised-KYP intervals (:mod:`.robust_lmi`) when their LMI (states +
#: channels) is at most this size, and the verified sweep (:mod:`.robust_sweep`, an SDP of the channels'
#: size) above it or when the KYP route finds no certificate within :data:`KYP_AUTO_SOLVES` solves. (The
#: sweep's pieces shrink with ``||(jwI - A)^-1||``: on a companion-form realisation it needed 26 s where KYP
#: needed 5 s; on a stiff one KYP failed and the sweep did not.)
KYP_MAX_SIZE = 16
PROOF_METHODS = ("auto", "kyp", "sweep")
#: The ``method`` values of :func:`robust_stability`.
ROBUST_METHODS = PROOF_METHODS + ("quadratic",)
#: In ``method="auto"``, above this many states the frequency routes are not tried when the quadratic
#: certificate (:mod:`.robust_quadratic`) falls short of the target: on the KKV loop's 46-state family one
#: KYP LMI took minutes and the sweep stalled near its slow poles, while the quadratic route took seconds.
FREQUENCY_ROUTE_MAX_STATES = 24
#: In ``method="auto"`` the KYP route gets at most this many solves before the sweep takes over.
KYP_AUTO_SOLVES = 120


def proven_bound(usys: UncertainSystem, target: float, *, scaled=None, extra=(), max_solves: int = 400,
                 max_depth: int = 14, deadline: float = math.inf, method: str = "auto",
                 max_points: int = 4000) -> tuple[float, tuple[FrequencyBound, ...], dict]:
    """The proven part (module docstring, steps 2-3): ``1/beta`` with ``mu < beta`` certified on pieces
    covering ``[0, inf]``, aiming at ``beta = target``; the blocks with ``scaled[i]`` False are held at their
    box (``|delta_i| <= 1``), the others scaled by ``1/beta``. ``method``: ``"kyp"`` (frequency intervals,
    one generalised-KYP LMI each, :mod:`.robust_lmi`), ``"sweep"`` (pointwise LMIs and a rigorous
    Lipschitz bound, :mod:`.robust_sweep`) or ``"auto"`` (:data:`KYP_MAX_SIZE`). Returns ``(lower,
    intervals, record)``; ``lower = 0`` when the cover could not be completed. The nominal must have been
    proven Hurwitz by the caller."""
    if method not in PROOF_METHODS:
        raise ParameterError(f"method: must be one of {PROOF_METHODS}; got {shown(method)}")
    size = usys.nstates + usys.nchannels[0]
    records: dict[str, Any] = {}
    if method == "kyp" or (method == "auto" and size <= KYP_MAX_SIZE):
        budget = max_solves if method == "kyp" else min(max_solves, KYP_AUTO_SOLVES)
        lower, intervals, rec = _kyp_bound(usys, target, scaled, extra, budget, max_depth, deadline)
        if lower > 0 or method == "kyp":
            return lower, intervals, {"method": "kyp", **rec}
        records["kyp_attempt"] = {k: v for k, v in rec.items() if k != "per_interval"}
    lower, intervals, rec = _sweep_bound(usys, target, scaled, deadline, max_points)
    return lower, intervals, {"method": "sweep", **rec, **records}


def _sweep_bound(usys, target, scaled, deadline, max_points):
    from .robust_sweep import SweepLMI, sweep_cover

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lmi = SweepLMI(usys, scaled)
        pieces, info = sweep_cover(lmi, target, deadline, max_points=max_points)
    merged: list[list[float]] = []
    for lo, hi, b in sorted(pieces):
        if merged and merged[-1][2] == b and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi, b])
    intervals = tuple(FrequencyBound(lo, hi, b) for lo, hi, b in merged)
    if "failed" in info:
        return 0.0, intervals, {"what": f"the frequency sweep could not be completed ({info['failed']}); lower = 0",
                                **info}
    beta = max(b for _, _, b in pieces)
    return _round_down_reciprocal(beta), intervals, {
        "what": "mu(M(jw)) < beta for every w in [0, inf]: at each sweep point a pointwise D-G LMI (Clarabel) "
                "checked in exact rationals with the perturbation of a rigorous (FLINT acb_mat) Lipschitz bound "
                "over its piece, and a tail certificate at M(j inf) = Dzw from ||M(jw) - Dzw|| <= ||Cz|| ||Bw|| "
                "/ (w - ||A||); the nominal Hurwitz: every member with ||Delta|| <= 1/beta is stable",
        "beta": beta, **info}


def _kyp_bound(usys, target, scaled, extra, max_solves, max_depth, deadline):
    lmi = IntervalLMI(usys, scaled)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ivs = _initial_intervals(usys, list(extra))
        done, info = _prove(lmi, target, ivs, max_solves, max_depth, deadline)
    intervals = tuple(FrequencyBound(iv.lo, iv.hi, b) for iv, b, _ in done)
    if "failed_interval" in info:
        return 0.0, intervals, {"what": "no certificate found on one interval even at a raised beta; lower = 0",
                                **info, "solves": lmi.solves}
    beta = max(b for _, b, _ in done)
    record = {
        "what": "mu(M(jw)) < beta for every w in [0, inf] (intervals with shared rational ends, each an LMI of "
                "the generalised KYP lemma with D-G scalings, verified in exact rational arithmetic), the "
                "nominal Hurwitz: every member with ||Delta|| <= 1/beta is stable",
        "beta": beta, "solves": lmi.solves, "intervals": len(done), **info,
        "least_lmi_margin": min(r["lmi_margin_float"] for _, _, r in done),
        "per_interval": [{k: r[k] for k in ("interval", "beta", "lmi_margin_float", "lmi_residual_frobenius",
                                            "least_scaling_eigenvalue")} for _, _, r in done]}
    return _round_down_reciprocal(beta), intervals, record


def _round_down_reciprocal(beta: float) -> float:
    """A float <= 1/beta exactly."""
    from fractions import Fraction

    x = 1.0 / beta
    while Fraction(x) > 1 / Fraction(beta):
        x = math.nextafter(x, 0.0)
    return x


def _check_size(usys: UncertainSystem, quadratic_only: bool = False) -> None:
    """The documented size limit (:data:`.uncertain.LFT_MAX_STATES`, :data:`.uncertain.LFT_MAX_CHANNELS`; with
    ``quadratic_only``, no frequency route to be tried, :data:`.uncertain.QUADRATIC_MAX_CHANNELS`)."""
    nw, nz = usys.nchannels
    if quadratic_only and usys.nstates <= LFT_MAX_STATES and max(nw, nz) > QUADRATIC_MAX_CHANNELS:
        raise ParameterError(f"usys: {usys.nstates} states and {max(nw, nz)} uncertainty channels; the documented "
                             f"limit of the quadratic route is QUADRATIC_MAX_CHANNELS = {QUADRATIC_MAX_CHANNELS} "
                             f"channels")
    if usys.nstates > LFT_MAX_STATES or (max(nw, nz) > LFT_MAX_CHANNELS and not quadratic_only):
        raise ParameterError(f"usys: {usys.nstates} states and {max(nw, nz)} uncertainty channels; the documented "
                             f"limit is LFT_MAX_STATES = {LFT_MAX_STATES} states and LFT_MAX_CHANNELS = "
                             f"{LFT_MAX_CHANNELS} channels")


def robust_stability(usys: UncertainSystem, *, gap: float = 0.02, t_max: float = 10.0, max_solves: int = 400,
                     max_depth: int = 14, time_limit_s: float = 120.0, seed: int = 0,
                     method: str = "auto") -> RobustStability:
    """Robust stability margin of an uncertain closed loop: proven lower bound, verified upper bound.

    Parameters
    ----------
    usys : UncertainSystem
        The closed loop (its members' state matrices are what must be stable).
    gap : float
        The relative gap aimed at: the LMIs are asked for ``beta = (1 + gap) / upper``.
    t_max : float
        The largest scale the destabilising search looks at (and the bound aimed at when no unstable
        member is found up to it).
    max_solves, max_depth, time_limit_s : int, int, float
        The refinement's budget: LMI solves, interval halvings, seconds; past it an interval's ``beta``
        is raised until certified (the bound stays a proof, looser).
    seed : int
        Seed of the search's random starts (more than :data:`VERTEX_LIMIT` parameters).
    method : str
        How the lower bound is proven: ``"quadratic"`` (one frequency-free certificate,
        :mod:`.robust_quadratic`), ``"kyp"`` or ``"sweep"`` (every frequency covered, :func:`proven_bound`), or
        ``"auto"``: the quadratic certificate, then for systems of at most :data:`FREQUENCY_ROUTE_MAX_STATES`
        states the frequency routes when it falls short of the target; the larger bound counts.

    Returns
    -------
    RobustStability
    """
    t0 = time.monotonic()
    if not isinstance(usys, UncertainSystem):
        raise SimulationTypeError(f"robust_stability: usys must be an UncertainSystem; got {type(usys).__name__}")
    for name, v in (("gap", gap), ("t_max", t_max), ("time_limit_s", time_limit_s)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ParameterError(f"robust_stability: {name} must be a finite number > 0; got {shown(v)}")
    if method not in ROBUST_METHODS:
        raise ParameterError(f"robust_stability: method must be one of {ROBUST_METHODS}; got {shown(method)}")
    _check_size(usys, quadratic_only=method == "quadratic" or (method == "auto"
                                                                and usys.nstates > FREQUENCY_ROUTE_MAX_STATES))
    A = usys.parts.A
    nominal_values = {name: b.nominal for name, b in usys.parameters.items()}
    nominal_proof = hurwitz_exact(A)
    verification: dict[str, Any] = {"nominal": {"what": "the nominal state matrix is Hurwitz", **nominal_proof}}
    if not nominal_proof["hurwitz"]:
        ev = np.linalg.eigvals(A) if A.size else np.zeros(0)
        i = int(np.argmax(ev.real)) if ev.size else 0
        return RobustStability(0.0, 0.0, float(abs(ev[i].imag)) if ev.size else math.nan, nominal_values,
                               "nominal_unstable", "nominal state matrix not Hurwitz (exact Routh array)",
                               verification, elapsed_s=time.monotonic() - t0)
    # upper bound: search, then the verified member
    found = destabilising_search(usys, t_max=t_max, seed=seed)
    upper, wc, dest, points = math.inf, math.nan, {}, ()
    if found is not None:
        member = _verified_member(usys, found["scale"], found["direction"])
        if member is not None:
            upper = member["scale"]
            wc = abs(member["rightmost_eigenvalue"][1])
            dest = {k: float(v) for k, v in member["values"].items()}
            verification["upper"] = {
                "what": "the member at scale `upper`, rebuilt from its physical values by UncertainSystem.at, "
                        "has a state matrix that is not Hurwitz",
                "search": {"directions": found["directions_tried"], "evaluations": found["evaluations"]},
                **member}
        points = tuple((float(w), float(mu)) for w, mu in found["points"])
    else:
        verification["upper"] = {"what": f"no unstable member found up to scale t_max = {t_max}"}
    # lower bound: the frequency-free quadratic certificate first, then (small systems, or asked for) the
    # frequency routes when it falls short of the target; the larger proven bound counts
    target_k = upper / (1.0 + gap) if math.isfinite(upper) else t_max
    lower, intervals = 0.0, ()
    if method in ("auto", "quadratic"):
        qb = quadratic_bound(usys, k_max=target_k, time_limit_s=time_limit_s, nominal_proof=nominal_proof)
        lower = qb.lower
        verification["lower_quadratic"] = {"lower": qb.lower, "scales": list(qb.scales),
                                           "grid_peak": qb.peak_on_grid, **qb.verification}
    if method in ("kyp", "sweep") or (method == "auto" and lower < target_k
                                      and usys.nstates <= FREQUENCY_ROUTE_MAX_STATES):
        f_lower, f_intervals, verification["lower"] = proven_bound(
            usys, 1.0 / target_k, extra=[wc], max_solves=max_solves, max_depth=max_depth,
            deadline=t0 + time_limit_s, method=method if method != "auto" else "auto")
        if f_lower > lower:
            lower, intervals = f_lower, f_intervals
    if "lower" not in verification:
        verification["lower"] = {"method": "quadratic", "lower": lower,
                                 "what": "the quadratic certificate (lower_quadratic) is the bound"}
    verification["lower_route"] = "quadratic" if not intervals else "frequency intervals"
    if lower >= 1.0:
        status = "stable_over_box"
    elif upper <= 1.0:
        status = "unstable_member_in_box"
    else:
        status = "undecided"
    method = ("lower: the larger of a frequency-free quadratic-stability certificate with constant D scalings "
              "(robust_quadratic) and a mixed-mu upper bound with D-G scalings covering every frequency "
              "(generalised-KYP intervals or a verified sweep with a rigorous Lipschitz bound, cvxpy + Clarabel), "
              "each certificate re-checked in exact rational arithmetic (FLINT); "
              "upper: search over the real parameters' directions (vertices, Nelder-Mead), the member rebuilt by "
              "UncertainSystem.at and proven unstable by an exact Routh array")
    return RobustStability(lower, upper, wc, dest, status, method, verification, intervals, points,
                           time.monotonic() - t0)
