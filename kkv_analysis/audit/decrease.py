"""The decrease condition ``V' <= -gamma V + mu |w|^2`` of (67) certified on a region of one axis's error state.

The paper claims (67)-(68): along the closed loop, ``V' <= -gamma V + eps_f`` with ``gamma`` of (68) on the
whole band. Items (30) and (68) show that its ``V`` (the identity-weighted sum (66)) gives ``gamma = 0``. This
module asks the question the proof needs answered: is there a quadratic ``V`` and a rate ``gamma > 0`` for which
the decrease condition holds, on which region of the error state, and for which perturbations? It answers with
a sum-of-squares certificate (:mod:`.sos`) checked exactly.

The model, one axis, written from the paper (not from the kernels):

* ``e0' = e1`` (``e0`` the integral of ``e1``, (27));
* ``e1' = Xi_y e2 - k_xi e1 - k_xi0 e0 + w1`` ((24)-(26): ``w1`` [1/s] lumps the adaptive error of the ``e1``
  channel, ``-Delta G^ omega + Xi_y Delta G omega`` from (24) and (25), which (26) writes ``-Delta G~ omega``);
* ``e2' = -(k_omega + 3/4) e2 - Xi_y e1 + e3 + w2`` ((43)-(45), (49): the nominal terms; ``w2`` [rad/s^2] lumps
  every other signal of the ``e2`` channel -- the network approximation error ``eps_Theta`` of (19), (49), the
  estimation errors ``Theta~^T Phi`` and ``G d~`` (the super-twisting observer's error, whose ``|e|^(1/2)``
  dynamics are thereby bounded, not modelled), ``phi_rho`` of (51) and the term ``G' omega`` that (43) drops);
* ``e3' = -k_3 e3 - e2`` ((63));

at level attitude, where ``G`` of (4) is the identity and the axes decouple exactly (the attitude coupling is
what item ``eq68-recomputed`` covers, linearly). The non-polynomial term is the band map's Jacobian: the band is
centred on the command (``y_up, y_low = y_d +- b``), so ``eta_d = 0``, ``eta = e1``, ``s = tanh e1`` and
``Xi_y = 1 / (b (1 - s^2)) = cosh^2(e1) / b`` (from (21)). On the slab ``|e1| <= r1`` it lies in
``[1/b, cosh^2(r1)/b]``, enclosed by ``arb``; ``V'`` is affine in ``Xi_y``, so the condition at the two ends
proves it for every value between, hence for every state of the slab.

The region is the ellipsoid ``Omega = {x^T P x <= 1}``, constrained to lie in the slab
(``[[P, e_1], [e_1^T, r1^2]] > 0``). On it, ``V' <= -gamma V + mu |w|^2`` with ``|w|^2 = w1^2 + w2^2`` (each in
its SI unit); for ``|w| <= E`` with ``mu E^2 < gamma``,
``V' < 0`` on the boundary ``V = 1``, so ``Omega`` is invariant: ``|e1| < r1`` for ever and the output stays in
the band, ``|y - y_d| <= b tanh(r1) < b``. ``E = sqrt(gamma / mu)`` is the perturbation budget of the chain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import sympy as sp
from flint import arb, ctx, fmpq

from ..errors import ParameterError
from ..parameters import shown
from . import sos
from ..linear.exact import to_fmpq
from .certifiers import check_positive_definite
from .exact import exact_row, item_grade, record
from .items import REGION, AuditItem, Curve, Panel, Plot, Row, num

__all__ = ["AXIS_STATES", "AXIS_INPUTS", "REGION_S_MAX", "RATE_FRACTIONS", "xi_y_enclosure", "axis_fields",
           "RegionCertificate", "certify_region", "region_records", "decrease_item", "best_budget"]

AXIS_STATES = sp.symbols("e0 e1 e2 e3", real=True)
AXIS_INPUTS = sp.symbols("w1 w2", real=True)

#: The regions tried: the bound on ``|s| = |y - y_d| / b`` (how far into the band the output may go).
REGION_S_MAX = (0.5, 0.87, 0.95)

#: The rates tried, as fractions of the slowest mode's rate at the slab's worst ``Xi_y`` (no quadratic ``V``
#: beats it there).
RATE_FRACTIONS = (0.5, 0.9)


def _q(x: Any) -> sp.Rational:
    f = to_fmpq(x)
    return sp.Rational(int(f.p), int(f.q))


def xi_y_enclosure(b: float, r1: float) -> tuple[sp.Rational, sp.Rational]:
    """Rational bounds ``lo <= cosh^2(e1) / b <= hi`` for every ``|e1| <= r1`` (``b`` and ``r1`` exact floats).

    ``lo = 1/b`` exactly (``cosh^2 >= 1``, attained at ``e1 = 0``); ``hi`` a rational above the 128-bit ball of
    ``cosh^2(r1) / b`` (``cosh^2`` is even and increasing in ``|e1|``).
    """
    if not (math.isfinite(b) and b > 0):
        raise ParameterError(f"xi_y_enclosure: the half-band b must be a positive finite angle [rad]; got {shown(b)}")
    if not (math.isfinite(r1) and r1 > 0):
        raise ParameterError(f"xi_y_enclosure: r1 must be a positive finite bound on |e1|; got {shown(r1)}")
    old = ctx.prec
    ctx.prec = 128
    try:
        ball = arb(to_fmpq(r1)).cosh() ** 2 / arb(to_fmpq(b))
        hi = math.nextafter(float(ball.upper()), math.inf)
        if not arb(to_fmpq(hi)) > ball:
            raise ParameterError(f"xi_y_enclosure: could not round the bound {ball} up (r1 = {shown(r1)})")
    finally:
        ctx.prec = old
    return 1 / _q(b), _q(hi)


def axis_fields(k_xi: float, k_xi0: float, k_omega: float, k_3: float, xi_values: tuple[Any, ...]
                ) -> list[list[sp.Expr]]:
    """The error dynamics of one axis (module docstring) at each value of ``Xi_y``, in exact rationals."""
    e0, e1, e2, e3 = AXIS_STATES
    w1, w2 = AXIS_INPUTS
    kx, kx0, kw, k3 = map(_q, (k_xi, k_xi0, k_omega, k_3))
    return [[e1, xi * e2 - kx * e1 - kx0 * e0 + w1, -(kw + sp.Rational(3, 4)) * e2 - xi * e1 + e3 + w2,
             -k3 * e3 - e2]
            for xi in map(sp.Rational, xi_values)]


def axis_matrix(gains: tuple[float, float, float, float], xi_y: float) -> np.ndarray:
    """The one-axis error matrix (module docstring) at ``Xi_y`` [1/rad], in floating point (for the ceiling)."""
    k_xi, k_xi0, k_omega, k_3 = gains
    return np.array([[0.0, 1.0, 0.0, 0.0], [-k_xi0, -k_xi, xi_y, 0.0], [0.0, -xi_y, -(k_omega + 0.75), 1.0],
                     [0.0, 0.0, -1.0, -k_3]])


def rate_ceiling(gains: tuple[float, float, float, float], xi_values: tuple[float, ...]) -> float:
    """``min -2 max Re lambda`` over the matrices at ``xi_values`` [1/s]: at each fixed ``Xi_y`` no quadratic
    ``V`` proves a faster rate (along the slowest mode ``V`` decays exactly at ``-2 Re lambda``)."""
    return float(min(-2 * np.max(np.linalg.eigvals(axis_matrix(gains, float(x))).real) for x in xi_values))


@dataclass(frozen=True)
class RegionCertificate:
    """One region's certificate: what was tried, what was proved (exactly) and the budget it gives.

    ``gamma`` [1/s] the rate proved (``None`` if none), ``mu`` its input gain, ``budget`` the largest ``E`` with
    ``mu E^2 < gamma`` (proved exactly; ``w1`` in 1/s, ``w2`` in rad/s^2), ``P`` the certificate,
    ``ball_radius`` the radius of a Euclidean ball of the error state inside ``Omega`` (proved exactly),
    ``attempts`` every rate tried with the exact check's answer.
    """

    s_max: float
    r1: float
    xi_range: tuple[float, float]
    rate_ceiling: float
    gamma: float | None
    mu: float | None
    budget: float | None
    P: tuple[tuple[float, ...], ...] | None
    ball_radius: float | None
    attempts: tuple[dict[str, Any], ...]

    @property
    def proven(self) -> bool:
        """Whether some rate was proved on this region."""
        return self.gamma is not None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict."""
        return {"s_max": self.s_max, "r1": self.r1, "xi_y_range": list(self.xi_range),
                "rate_ceiling": self.rate_ceiling, "gamma": self.gamma, "mu": self.mu, "budget": self.budget,
                "P": [list(r) for r in self.P] if self.P is not None else None, "ball_radius": self.ball_radius,
                "attempts": list(self.attempts)}


def _slab_ok(P: np.ndarray, r1: float) -> dict[str, Any]:
    """``{x^T P x <= 1}`` inside ``|e1| < r1``: the bordered matrix ``[[P, e_1], [e_1^T, r1^2]] > 0``, exactly."""
    n = P.shape[0]
    half = fmpq(1, 2)
    M = [[(to_fmpq(P[i, j]) + to_fmpq(P[j, i])) * half for j in range(n)] + [fmpq(int(i == 1))] for i in range(n)]
    M.append([fmpq(int(j == 1)) for j in range(n)] + [to_fmpq(r1) ** 2])
    return check_positive_definite(M, name="[[P, e_1], [e_1^T, r1^2]]").to_dict()


def _ball_radius(P: np.ndarray) -> float | None:
    """A radius ``rho`` with ``rho^2 lambda <= 1`` for a rational ``lambda`` with ``lambda I - P > 0`` (exact)."""
    lam = float(np.linalg.eigvalsh(0.5 * (P + P.T)).max()) * (1 + 1e-9)
    n = P.shape[0]
    half = fmpq(1, 2)
    M = [[to_fmpq(lam) * int(i == j) - (to_fmpq(P[i, j]) + to_fmpq(P[j, i])) * half for j in range(n)]
         for i in range(n)]
    if not check_positive_definite(M, name="lambda I - P").positive_definite:
        return None
    return math.nextafter(1.0 / math.sqrt(lam), 0.0) * (1 - 1e-12)


def certify_region(gains: tuple[float, float, float, float], b: float, s_max: float, *,
                   fractions: tuple[float, ...] = RATE_FRACTIONS) -> RegionCertificate:
    """The decrease condition on the region ``|y - y_d| <= s_max b`` of one axis (module docstring).

    For each rate ``gamma = fraction * ceiling`` (decreasing, until one is proved), the SDP minimises ``mu`` with
    ``Omega`` inside the slab; the answer is checked exactly (:func:`.sos.verify_decrease`, the slab and the
    budget in rationals). The largest rate proved is kept, with the budget its certificate gives.
    """
    if not (0 < s_max < 1):
        raise ParameterError(f"certify_region: s_max must lie in (0, 1) (a fraction of the half-band); got "
                             f"{shown(s_max)}")
    for name, g in zip(("k_xi", "k_xi0", "k_omega", "k_3"), gains):
        if not (isinstance(g, (int, float)) and math.isfinite(g) and g > 0):
            raise ParameterError(f"certify_region: the gain {name} must be a positive finite number; got {shown(g)}")
    r1 = float(np.arctanh(s_max))
    lo, hi = xi_y_enclosure(b, r1)
    fields = axis_fields(*gains, (lo, hi))
    ceiling = rate_ceiling(gains, (float(lo), float(hi)))
    e = np.zeros((4, 1))
    e[1] = 1.0

    def slab(P: cp.Variable) -> list[Any]:
        return [cp.bmat([[P, e], [e.T, np.array([[r1 ** 2 * (1 - 1e-6)]])]]) >> 0]

    attempts: list[dict[str, Any]] = []
    best: dict[str, Any] | None = None
    for frac in sorted(fractions, reverse=True):
        if best is not None:
            break  # the largest rate proved is kept: the smaller ones are not tried
        gamma = ceiling * frac
        ans = sos.find_decrease(fields, AXIS_STATES, AXIS_INPUTS, gamma=gamma, extra=slab)
        att: dict[str, Any] = {"gamma": gamma, "fraction": frac, "status": ans.status, "solver": ans.solver}
        attempts.append(att)
        if not ans.solved:
            att["proven"] = False
            att["failed_step"] = "the SDP found no certificate"
            continue
        mu = ans.mu * (1 + 1e-6) + 1e-12  # the solver's mu, rounded up: the exact check decides
        chk = sos.verify_decrease(fields, AXIS_STATES, AXIS_INPUTS, ans.P, gamma, mu, ans.grams, ans.basis)
        slab_pd = _slab_ok(ans.P, r1)
        att.update(mu=mu, proven=chk.proven and slab_pd["positive_definite"], failed_step=chk.failed_step
                   or (None if slab_pd["positive_definite"] else "Omega inside the slab"),
                   gram_least_pivots=list(chk.gram_least_pivots), P_least_pivot=chk.P_least_pivot)
        if att["proven"]:
            budget = math.sqrt(gamma / mu) * (1 - 1e-9)
            if not to_fmpq(mu) * to_fmpq(budget) ** 2 < to_fmpq(gamma):
                att["proven"], att["failed_step"] = False, "the budget mu E^2 < gamma"
                continue
            att["budget"] = budget
            best = {"gamma": gamma, "mu": mu, "budget": budget, "P": ans.P}
    P = best["P"] if best else None
    return RegionCertificate(
        s_max=s_max, r1=r1, xi_range=(float(lo), float(hi)), rate_ceiling=ceiling,
        gamma=best["gamma"] if best else None, mu=best["mu"] if best else None,
        budget=best["budget"] if best else None,
        P=tuple(tuple(float(v) for v in row) for row in 0.5 * (P + P.T)) if P is not None else None,
        ball_radius=_ball_radius(P) if P is not None else None, attempts=tuple(attempts))


def region_records(cert: RegionCertificate, b: float) -> list[dict[str, Any]]:
    """The rigorous records of one region's certificate (what was proved, where, how)."""
    if not cert.proven:
        return [record(f"V' ≤ −γV + μ|w|² within {cert.s_max:g} b of the command for some γ tried",
                       f"|e₁| ≤ {cert.r1:.6g}", "SOS (cvxpy, Clarabel) checked exactly", "searched",
                       attempts=list(cert.attempts))]
    band = b * math.tanh(cert.r1)
    return [record(
        f"for one axis, V = x^T P x satisfies V' <= -gamma V + mu |w|^2 (w = (w1, w2)) with "
        f"gamma = {cert.gamma!r} 1/s, "
        f"mu = {cert.mu!r}, on the ellipsoid x^T P x <= 1, which lies in |e1| < {cert.r1!r}; so for every "
        f"|w| <= E = {cert.budget!r} (w1 in 1/s, w2 in rad/s^2) the ellipsoid is invariant and "
        f"the output within {band:.6g} rad of the command, less than b",
        f"Xi_y in [{cert.xi_range[0]:.6g}, {cert.xi_range[1]:.6g}] 1/rad (|e1| <= {cert.r1:.6g}, arb enclosure "
        "of cosh^2(e1)/b), both ends", "SOS Gram matrices from cvxpy/Clarabel, taken exactly, projected onto the "
        "polynomial identity and decided by exact rational LDL^T (python-flint fmpq); P > 0, the ellipsoid in the "
        "slab and mu E^2 < gamma in exact rationals; V' affine in Xi_y, so the two ends decide every value",
        "proven", gamma=cert.gamma, mu=cert.mu, budget=cert.budget, s_max=cert.s_max)]


def ceiling_curve(gains: tuple[float, float, float, float], b: float, s_values: np.ndarray) -> np.ndarray:
    """The rate ceiling [1/s] on the region ``|y - y_d| <= s b`` for each ``s``: at the slab's largest
    ``Xi_y = cosh^2(artanh s) / b = 1 / (b (1 - s^2))`` (floating point, for the figure)."""
    return np.array([rate_ceiling(gains, (1.0 / (b * (1.0 - s * s)),)) for s in s_values])


def _plot(gains: tuple[float, float, float, float], b: float, certs: list[RegionCertificate]) -> Plot:
    s = np.linspace(0.02, 0.995, 120)
    proved = [c for c in certs if c.proven]
    curves = [Curve(tuple(s), tuple(ceiling_curve(gains, b, s)), r"ceiling: $-2\,\max\,\mathrm{Re}\,\lambda$ at the "
                    r"largest $\Xi_y$", "-", "C0")]
    if proved:
        curves.append(Curve(tuple(c.s_max for c in proved), tuple(c.gamma for c in proved),
                            r"$\gamma$ proved (SOS, exact check)", "o", "C2"))
    return Plot(panels=(Panel(curves=tuple(curves), xlabel=r"region $|y - y_d| \leq s\, b$: $s$",
                              ylabel=r"rate $\gamma$ [1/s]", yscale="log", legend="upper right"),),
                caption=("The decrease rate $gamma$ of $dot(V) <= -gamma V + mu |w|^2$ that a quadratic $V$ can have "
                         "on "
                         "the region $|y - y_d| <= s b$ of one axis: the line is the ceiling (the slowest mode at the "
                         "region's largest $Xi_y$, which no quadratic $V$ beats), the dots the rates proved. Look at "
                         "the fall toward the band edge $s -> 1$: no uniform $gamma > 0$ on the whole band (the "
                         "paper's $gamma$ of (68) is 0, off this logarithmic scale)."), height=2.4)


def best_budget(certs: list[RegionCertificate]) -> tuple[float, RegionCertificate] | None:
    """The largest budget ``E`` over the regions proved (each region's certificate at its largest rate proved, the
    ``P`` it is stated with), with its region (``None`` if none was proved)."""
    got = [(c.budget, c) for c in certs if c.budget is not None]
    return max(got, key=lambda t: t[0]) if got else None


def decrease_item(k_xi: float, k_xi0: float, k_omega: float, k_3: float, b: float, *,
                  s_values: tuple[float, ...] = REGION_S_MAX) -> AuditItem:
    """Item ``eq67-sos``: the decrease condition of (67) on regions of one axis's error state, certified exactly.

    ``b`` is the half-band [rad] (the narrowest axis's); ``s_values`` the regions ``|y - y_d| <= s b`` tried.
    """
    gains = (k_xi, k_xi0, k_omega, k_3)
    certs = [certify_region(gains, b, s) for s in s_values]
    proved = [c for c in certs if c.proven]
    records = [r for c in certs for r in region_records(c, b)]
    widest = max(proved, key=lambda c: c.s_max) if proved else None
    outside = [c for c in certs if not c.proven]
    edge_words = ("toward the band edge the slowest mode's rate, the ceiling any quadratic V can prove at the "
                  "slab's largest Xi_y, falls like (k_omega + 3/4) / Xi_y^2 (floating-point eigenvalues): "
                  + ", ".join(f"{c.rate_ceiling:.3g} 1/s at s = {c.s_max:g}" for c in certs))
    records.append(record("the decrease condition fails on the whole band (no uniform gamma > 0)",
                          "the output within b of the command", edge_words + "; not proved rigorously (the slab condition need not "
                          "hold at its largest Xi_y for every state): shown for comparison, not part of the grade",
                          "searched", role="contrast"))
    top = best_budget(certs)
    verdict = REGION if proved else "inconclusive"
    region = (f"one axis at level attitude, the error state in the ellipsoid xᵀPx ≤ 1 inside "
              f"the output within {widest.s_max:g} b of the command (|e₁| ≤ {widest.r1:.3g}), every perturbation of the e₁ and "
              f"e₂ channels with |w| ≤ {widest.budget:.3g} (w₁ in 1/s, w₂ in rad/s²)" if widest else "")
    rows = [Row(f"region $|y - y_d| <= {c.s_max:g} b$: rate $gamma$ proved",
                num(c.gamma, 3, "1/s") if c.gamma is not None else "none",
                f"ceiling {num(c.rate_ceiling, 3, '1/s')}; budget $E$ "
                + (num(c.budget, 3) + " (SI units)" if c.budget is not None else "none")) for c in certs]
    rows.append(Row("the paper's $gamma$ of (68), on the whole band", num(0.0, 3, "1/s"),
                    "$2 lambda_min (\"sym\"(Q)) = 0$ (item (30))"))
    rows.append(exact_row(records))
    grade = item_grade(verdict, records, fallback="searched") if proved else "searched"
    return AuditItem(
        "eq67-sos",
        "What (67)–(68) need: a Lyapunov function with $dot(V) <= -gamma V + c$, $gamma > 0$, along the nonlinear "
        "error dynamics of an axis (the paper claims it with $V$ of (66) on the whole band); here found on regions of "
        "the error state, with the perturbation budget $E$ it allows.",
        "One axis at level attitude ($G = I$ in (4)): $dot(e)_0 = e_1$, $dot(e)_1 = Xi_y e_2 - k_xi e_1 - k_(xi 0) "
        "e_0 + w_1$, $dot(e)_2 = -(k_omega + 3 slash 4) e_2 - Xi_y e_1 + e_3 + w_2$, $dot(e)_3 = -k_3 e_3 - e_2$ "
        "((26), (45), (49), (63)), $w_1$ lumping the adaptive error of the $e_1$ channel, $w_2$ the approximation "
        "error $epsilon_Theta$, the estimation errors, $phi_rho$ and the $dot(G) omega$ that (43) drops; "
        "$Xi_y = cosh^2(e_1) slash b$ (the band centred on $y_d$) enclosed by arb on the slab "
        "$|e_1| <= \"artanh\"(s)$. A quadratic $V = x^T P x$ with $dot(V) <= -gamma V + mu |w|^2$ found as a "
        "sum of squares (cvxpy, Clarabel; $P$ and the Gram matrices) at both ends of the $Xi_y$ range, the "
        "ellipsoid $x^T P x <= 1$ kept inside the slab; everything checked in exact rationals (Gram matrices "
        "projected onto the identity, LDLᵀ). Invariance of the ellipsoid for $|w| <= E$, $mu E^2 < gamma$, "
        "keeps the output in the band.",
        verdict,
        {"regions": [c.to_dict() for c in certs], "largest_region_s": widest.s_max if widest else None,
         "largest_budget": top[0] if top else None, "largest_budget_region_s": top[1].s_max if top else None,
         "model": "one axis, G = I; the e1- and e2-channel perturbations lumped in w = (w1, w2)",
         "rigorous": records},
        (f"Proved exactly on $|y - y_d| <= {widest.s_max:g} b$ with $gamma = {widest.gamma:.3g} \"1/s\"$; the "
         "rate falls steeply toward the band edge"
         + (f" and no certificate was proved at $s = {outside[0].s_max:g}$" if outside else "")
         + " (its ceiling, the slowest mode's rate, tends to 0 there): no uniform $gamma > 0$ on the whole band was "
         "found, and the printed $gamma$ is 0.")
        if widest else "No region was certified.",
        title="the decrease condition on a region (SOS)", region=region,
        headline=(f"A sum-of-squares certificate, checked exactly, proves V' ≤ −γV + μ|w|² for one axis on "
                  f"the output within {widest.s_max:g} b of the command with γ = {widest.gamma:.3g} 1/s (and γ = "
                  f"{proved[0].gamma:.3g} 1/s on {proved[0].s_max:g} b); the rate falls toward the band edge, "
                  "so no uniform γ > 0 on the whole band was found, and (68)'s printed γ is 0." if widest else
                  "No sum-of-squares decrease certificate was proved on any region tried."),
        rows=tuple(rows), grade=grade, plot=_plot(gains, b, certs))
