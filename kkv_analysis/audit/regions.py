"""The inequalities of the lemmas and assumptions certified over their regions (interval arithmetic).

Each function returns records for an item's ``evidence["rigorous"]`` (:func:`~.exact.record`): a
:func:`~kkv_analysis.audit.certifiers.certify` run over the stated box (``proven``, or a counterexample with the
failing sub-box and a point re-evaluated at 256 bits, or ``undecided``), a root enclosed by interval Newton
(:func:`~kkv_analysis.audit.certifiers.enclose_root`), or an exact argument for an unbounded tail that a box
cannot hold (written out in the record). Statements are written here from the paper: Lemma 1 (11),
Lemma 3 (13), Lemma 4 (16), Assumption 1 and Assumption 3 (9), (10), with the paper's printed constants
as exact decimals.
"""

from __future__ import annotations

import functools
import math
from typing import Any

from flint import arb, ctx

from .certifiers import CHECK_PREC, certify, enclose_root, iv
from .exact import record

__all__ = ["lemma1_records", "lemma3_records", "lemma4_records", "assumption1_records", "assumption3_records",
           "exact_decimal"]


def exact_decimal(x: float) -> arb:
    """A printed constant (a float such as 0.2785) as the exact decimal it was written as (its ``repr``)."""
    return iv.exact(repr(float(x)))


def _cert(res, what: str, region: str, expect: str = "proven") -> dict[str, Any]:
    grade = res.grade if res.status == expect else ("searched" if res.status == "undecided" else res.grade)
    return record(what, region, res.method, grade, certificate=res.to_dict(), expected=expect,
                  agrees=res.status == expect)


def _root(enc, what: str) -> dict[str, Any]:
    return record(what, f"the interval [{enc.start[0]:g}, {enc.start[1]:g}]", enc.method,
                  "proven" if enc.unique else "searched", enclosure=enc.to_dict())


def _F(s):
    """F(s) = |s| - s tanh s of (11) after the scaling z = eps s (for s >= 0)."""
    return s - s * iv.tanh(s)


@functools.lru_cache(maxsize=8)
def lemma1_records(kappa: float, s_max: float = 40.0) -> tuple[dict[str, Any], ...]:
    """(11): 0 <= F(s) <= kappa for s >= 0 (F is even), with kappa* = max F enclosed by interval Newton."""
    k = exact_decimal(kappa)
    root = enclose_root(lambda s: 1 - iv.tanh(s) - s * iv.sech(s) ** 2, (0.5, 2.0),
                        statement="F'(s) = 1 - tanh s - s sech^2 s = 0 (the maximiser s* of F)")
    old = ctx.prec
    ctx.prec = CHECK_PREC
    try:
        s_ball = arb(root.lo).union(arb(root.hi))
        kappa_ball = s_ball - s_ball * s_ball.tanh()
        kappa_star = {"ball": kappa_ball.str(30, radius=True), "lo": float(kappa_ball.lower().mid()),
                      "hi": float(kappa_ball.upper().mid())}
    finally:
        ctx.prec = old
    upper = certify(lambda s: _F(s) - k, {"s": (0.0, s_max)}, statement=f"F(s) - {kappa!r} <= 0")
    # the lower bound in the cancellation-free form 2 s / (exp(2 s) + 1) (the identity is in the exact records):
    # the printed form s - s tanh s cancels to ~1e-30 near s = 35, below what its enclosure can resolve
    lower = certify(lambda s: -2 * s / (iv.exp(2 * s) + 1), {"s": (0.0, s_max)},
                    statement="-2 s / (exp(2 s) + 1) <= 0")
    tail_bound = 2 * s_max * math.exp(-2 * s_max)
    tail = record(f"F(s) <= {tail_bound:.3g} < kappa for s >= {s_max:g}", f"s >= {s_max:g}",
                  "exact argument: F(s) = 2 s / (exp(2 s) + 1) (identity, exact record) <= 2 s exp(-2 s), which "
                  "decreases for s > 1/2 (its derivative is 2 (1 - 2 s) exp(-2 s)); F >= 0 as a quotient of "
                  "non-negative terms", "proven" if tail_bound < float(kappa) else "searched",
                  bound=tail_bound)
    return (_root(root, "the maximiser s* of F, enclosed (existence and uniqueness in the interval proven)"),
            record("kappa* = F(s*), enclosed by evaluating F over the ball of s*", "s* (above)",
                   f"arb ball arithmetic at {CHECK_PREC} bits", "proven" if root.unique else "searched",
                   kappa_star=kappa_star),
            _cert(upper, f"F(s) <= kappa = {kappa!r} (the upper bound of (11))", f"s in [0, {s_max:g}]",
                  expect="proven" if upper.status != "counterexample" else "counterexample"),
            _cert(lower, "F(s) = 2 s / (exp(2 s) + 1) >= 0 (the lower bound of (11))", f"s in [0, {s_max:g}]"),
            tail)


@functools.lru_cache(maxsize=2)
def lemma3_records(g_lower: float = 0.69, x_max: float = 8.0) -> tuple[dict[str, Any], ...]:
    """(13): g(x) = x^2 / sqrt(x^2 + 1) + 1 - x >= g_lower > 0 for every x >= 0."""
    res = certify(lambda x: iv.exact(repr(g_lower)) - (x * x / iv.sqrt(x * x + 1) + 1 - x), {"x": (0.0, x_max)},
                  statement=f"{g_lower!r} - g(x) <= 0")
    tail = record(f"g(x) >= 1 - 1/(2 x) >= {1 - 1 / (2 * x_max):g} > {g_lower!r} for x >= {x_max:g}",
                  f"x >= {x_max:g}", "exact argument: g(x) = 1 - x / (q (q + x)) with q = sqrt(x^2 + 1) > x "
                  "(identity, exact record), so x / (q (q + x)) < x / (2 x^2) = 1 / (2 x)",
                  "proven" if 1 - 1 / (2 * x_max) > g_lower else "searched")
    return (_cert(res, f"the scaled slack g of (13) is >= {g_lower!r} > 0", f"x = ||xi|| / eps in [0, {x_max:g}]"),
            tail)


def lemma4_boundary_enclosure():
    """atanh(1/4) as the root of 16 tanh^2 s - 1 in [0.1, 1], by interval Newton."""
    return enclose_root(lambda s: 16 * iv.tanh(s) ** 2 - 1, (0.1, 1.0),
                        statement="16 tanh^2 s - 1 = 0 (the exact boundary of (16), atanh(1/4))")


@functools.lru_cache(maxsize=8)
def lemma4_records(threshold: float, s_max: float = 50.0, vector_factor: float = 1.001
                   ) -> tuple[dict[str, Any], ...]:
    """(16): the stated threshold against the exact boundary, and 1 - 16 tanh^2 s <= 0 beyond it (scalar, vector)."""
    enc = lemma4_boundary_enclosure()
    s_hi = math.nextafter(enc.hi, math.inf)  # >= the exact boundary
    out = [_root(enc, "the exact boundary atanh(1/4) of (16), enclosed")]
    thr = exact_decimal(threshold)
    old = ctx.prec
    ctx.prec = CHECK_PREC
    try:
        at = 1 - 16 * thr.tanh() ** 2
    finally:
        ctx.prec = old
    if at > 0:
        out.append(record(f"1 - 16 tanh^2(x/eps) > 0 at ||x|| = {threshold!r} eps: (16) fails there",
                          f"||x|| = {threshold!r} eps (every eps > 0, scalar or on a coordinate axis)",
                          f"arb ball arithmetic at {CHECK_PREC} bits, the constant as an exact decimal",
                          "counterexample", value=at.str(25, radius=True)))
        start = s_hi
        where = f"the exact region |x|/eps >= {s_hi!r} (the upper end of the enclosure of atanh(1/4))"
    else:
        start = float(threshold)
        where = f"|x|/eps >= {threshold!r} (the stated region)"
    res = certify(lambda s: 1 - 16 * iv.tanh(s) ** 2, {"s": (start, s_max)}, statement="1 - 16 tanh^2 s <= 0")
    out.append(_cert(res, "(16), scalar: 1 - 16 tanh^2(x/eps) <= 0", f"{where}, up to {s_max:g}"))
    out.append(record(f"(16) for |x|/eps > {s_max:g}", f"|x|/eps > {s_max:g}",
                      "exact argument: tanh^2 increases with |s|, so 1 - 16 tanh^2 s <= 1 - 16 tanh^2(50) < 0",
                      "proven"))
    r0 = vector_factor * start
    vec = certify(lambda p, t: 1 - 16 * (iv.tanh(r0 * iv.sin(p) * iv.cos(t)) ** 2
                                         + iv.tanh(r0 * iv.sin(p) * iv.sin(t)) ** 2 + iv.tanh(r0 * iv.cos(p)) ** 2),
                  {"phi": (0.0, 1.5708), "theta": (0.0, 1.5708)}, max_boxes=20_000, max_seconds=10.0,
                  statement="1 - 16 sum_i tanh^2(r0 u_i) <= 0 on the unit sphere (first octant; the sum is even "
                            "in each u_i)")
    out.append(_cert(vec, f"the vector form used in (50)-(52), (69): 1 - 16 Tanh^T Tanh <= 0 for ||x||/eps >= "
                          f"{r0:.9g} (= {vector_factor:g} times the boundary; every larger radius by the "
                          "monotonicity of tanh^2)", f"||x||/eps = {r0:.9g}, every direction (spherical angles "
                          "phi, theta in [0, 1.5708] and the symmetry u_i -> -u_i)"))
    out.append(lemma4_vector_record(start, where))
    return tuple(out)


def lemma4_vector_record(start: float, where: str) -> dict[str, Any]:
    """(16)'s vector form on the whole exact region: ``sum_i tanh^2(x_i) >= tanh^2(||x||)`` by concavity.

    The argument: ``g(q) = tanh^2(sqrt q)`` has ``g'(q) = h(t) = (tanh t / t) sech^2 t`` at ``t = sqrt q``
    (identity 1); ``tanh t / t`` decreases for ``t > 0`` since its derivative is ``(t - sinh t cosh t) /
    (t^2 cosh^2 t)`` (identity 2) and ``sinh t cosh t = sinh(2t)/2 >= t`` (the series of ``sinh`` has positive
    coefficients); ``sech^2`` decreases (derivative ``-2 sinh / cosh^3``, identity 3); both are positive, so ``h``
    decreases and ``g`` is concave on ``[0, inf)`` with ``g(0) = 0``, hence subadditive:
    ``sum_i g(x_i^2) >= g(sum_i x_i^2) = tanh^2(||x||)``. So ``1 - 16 Tanh^T Tanh <= 1 - 16 tanh^2(||x||/eps)
    <= 0`` wherever the scalar form holds (``||x||/eps >= start``, certified by the scalar record). The three
    identities are checked by sympy; the inequalities are the classical facts stated.
    """
    ids = _lemma4_concavity_identities()
    ok = all(r.identical for r in ids)
    return record(f"the vector form used in (50)-(52), (69): 1 - 16 Tanh^T Tanh <= 0 on the whole exact region "
                  f"||x||/eps >= {start!r}, every direction (no sliver left)", f"{where}, x in R^n, every n",
                  "exact argument: q -> tanh^2(sqrt q) is concave with value 0 at 0 (its derivative (tanh t / t) "
                  "sech^2 t decreases: tanh t / t by sinh(2t) >= 2t, sech^2 by its derivative), so subadditive: "
                  "sum_i tanh^2(x_i/eps) >= tanh^2(||x||/eps); the three derivative identities checked with sympy; "
                  "then the scalar form, certified above",
                  "proven" if ok else "searched", identities=[r.to_dict() for r in ids])


@functools.cache
def _lemma4_concavity_identities() -> tuple[Any, ...]:
    """The three derivative identities of :func:`lemma4_vector_record`'s argument, checked by sympy (once)."""
    import sympy as sp

    from .certifiers import check_identity

    q, t = sp.symbols("q t", positive=True)
    S, C = sp.sinh, sp.cosh
    r = sp.sqrt(q)
    ids = [check_identity(sp.diff((S(r) / C(r)) ** 2, q), S(r) / (C(r) ** 3 * r),
                          statement="d/dq tanh^2(sqrt q) = tanh(t) sech^2(t) / t at t = sqrt q"),
           check_identity(sp.diff(S(t) / (C(t) * t), t), (t - S(t) * C(t)) / (t ** 2 * C(t) ** 2),
                          statement="d/dt (tanh t / t) = (t - sinh t cosh t) / (t^2 cosh^2 t)"),
           check_identity(sp.diff(1 / C(t) ** 2, t), -2 * S(t) / C(t) ** 3,
                          statement="d/dt sech^2 t = -2 sinh t / cosh^3 t")]
    return tuple(ids)


def assumption1_records(bias, amplitude, frequency, phase, scale, weight, sup: float, label: str
                        ) -> list[dict[str, Any]]:
    """sup_t ||W s (b + a sin(w t + phase))|| <= sup (1 + 1e-9), certified over one period of the phase."""
    b = [scale * float(x) * float(w) for x, w in zip(bias, weight)]
    a = [scale * float(x) * float(w) for x, w in zip(amplitude, weight)]
    ph = [float(x) for x in phase]
    bound = sup * (1 + 1e-9)
    if frequency == 0.0:
        vals = [bi + ai * math.sin(p) for bi, ai, p in zip(b, a, ph)]
        grade = "proven" if math.fsum(v * v for v in vals) <= bound * bound else "searched"
        return [record(f"{label}: the constant disturbance has norm <= {bound:.12g}", "every t", "exact: a "
                       "constant", grade)]
    res = certify(lambda th: sum((bi + ai * iv.sin(th + p)) ** 2 for bi, ai, p in zip(b, a, ph)) - bound * bound,
                  {"phase w t": (0.0, 6.2832)}, statement=f"||d(t)||^2 - {bound:.12g}^2 <= 0")
    return [_cert(res, f"{label}: ||d(t)|| <= {bound:.12g} for every t (the bound of Assumption 1, with a "
                       "relative margin 1e-9 over the computed supremum)",
                  "w t over [0, 6.2832] (one period of sin, so every t >= 0)")]


def assumption3_records(a: float, bx: float, bw: float, g1: float, gamma2: float, R: float, worst_point: dict
                        ) -> list[dict[str, Any]]:
    """(9) by a chain of exact inequalities; (10) on the ball ||(xi, omega)|| <= R; its failure just outside."""
    import sympy as sp

    from .certifiers import check_identity

    eta, r = sp.symbols("eta r", real=True)
    young = check_identity((eta ** 2 + r ** 2) / 2 - sp.Abs(eta) * r, (sp.Abs(eta) - r) ** 2 / 2,
                           statement="Young: (eta^2 + r^2)/2 - |eta| r = (|eta| - r)^2 / 2")
    out = [record("(9): ||chi|| <= phi_1 + phi_2 for every t, xi, omega, eta", "every state",
                  "exact argument: ||chi|| <= |c_xi| |sin w t| ||xi|| + |c_eta| |eta| ||xi + omega|| (triangle "
                  "inequality), |sin| <= 1, ||xi|| <= sqrt(||xi||^2 + delta^2), and Young's inequality |eta| r <= "
                  "(eta^2 + r^2)/2 (the identity checked with sympy)", young.grade, identity=young.to_dict())]
    c, e, A, G1, rho, G2 = sp.symbols("c eta a gamma_1 rho gamma_2", real=True)
    kk = A - G1 / 2
    lhs = (-G1 * e ** 2 / 2 + rho + G2) - e * (-A * e + c)
    square = check_identity(lhs, kk * (e - c / (2 * kk)) ** 2 - c ** 2 / (4 * kk) + rho + G2,
                            statement="(10) with V_eta = eta^2/2: slack = (a - gamma1/2)(eta - c/(2(a - gamma1/2)))^2 "
                                      "- c^2/(4(a - gamma1/2)) + rho + gamma2")
    # the two inequalities of the bound on c, each from an identity whose right side is manifestly >= 0:
    # AM-GM, 27 x1^2 x2^2 x3^2 <= |x|^6, and p^3 + q^3 <= (p^2 + q^2)^(3/2) for p, q >= 0
    x1, x2, x3, pp, qq = sp.symbols("x1 x2 x3 p q", real=True)
    amgm = check_identity((x1 ** 2 + x2 ** 2 + x3 ** 2) ** 3 - 27 * x1 ** 2 * x2 ** 2 * x3 ** 2,
                          sp.Rational(1, 2) * (x1 ** 2 + x2 ** 2 + x3 ** 2) * ((x1 ** 2 - x2 ** 2) ** 2
                                                                             + (x2 ** 2 - x3 ** 2) ** 2
                                                                             + (x3 ** 2 - x1 ** 2) ** 2)
                          + 3 * (x1 ** 2 * (x2 ** 2 - x3 ** 2) ** 2 + x2 ** 2 * (x3 ** 2 - x1 ** 2) ** 2
                                 + x3 ** 2 * (x1 ** 2 - x2 ** 2) ** 2),
                          statement="|x|^6 - 27 x1^2 x2^2 x3^2 = a sum of products of squares (AM-GM: |x1 x2 x3| <= "
                                    "3^(-3/2) |x|^3)")
    cubes = check_identity((pp ** 2 + qq ** 2) ** 3 - (pp ** 3 + qq ** 3) ** 2,
                           pp ** 2 * qq ** 2 * (2 * pp ** 2 + 2 * qq ** 2 + (pp - qq) ** 2),
                           statement="(p^2 + q^2)^3 - (p^3 + q^3)^2 = p^2 q^2 (2 p^2 + 2 q^2 + (p - q)^2) (so "
                                     "p^3 + q^3 <= (p^2 + q^2)^(3/2) for p, q >= 0)")
    K = 4 * a - 2 * g1
    cu = max(abs(bx), abs(bw)) * 3.0 ** -1.5
    ok_ball = gamma2 >= 0 and K > 0 and (cu == 0 or cu * cu * R ** 4 <= K * (1 + 1e-12))
    out.append(record(f"(10) holds for every eta on the ball ||(xi, omega)|| <= {R:.12g}",
                      f"||(xi, omega)|| <= {R:.12g}, every eta",
                      "exact argument: the slack is a square plus rho + gamma2 - c^2/(4(a - gamma1/2)) (identity "
                      "checked with sympy), so (10) holds for every eta iff c^2 <= (4a - 2 gamma1)(rho + gamma2); on "
                      "the ball, |c| <= max(|b_xi|, |b_w|) 3^(-3/2) (|xi|^3 + |omega|^3) (AM-GM on each product of "
                      "three coordinates) <= max(|b_xi|, |b_w|) 3^(-3/2) r^3 (p^3 + q^3 <= (p^2 + q^2)^(3/2)), both "
                      "from identities checked with sympy whose right sides are sums of products of squares, so "
                      "c^2 <= c_unit^2 r^6 <= K r^2 when r^4 <= K / c_unit^2",
                      "proven" if square.identical and amgm.identical and cubes.identical and ok_ball else "searched",
                      identity=square.to_dict(), am_gm=amgm.to_dict(), cubes=cubes.to_dict(), K=K, c_unit=cu))
    old = ctx.prec
    ctx.prec = CHECK_PREC
    try:
        xi = [arb(v) for v in worst_point["xi"]]
        om = [arb(v) for v in worst_point["omega"]]
        et = arb(worst_point["eta"])
        cc = bx * xi[0] * xi[1] * xi[2] + bw * om[0] * om[1] * om[2]
        rho_v = sum(v * v for v in xi) + sum(v * v for v in om)
        slack = (-g1 * et * et / 2 + rho_v + gamma2) - et * (-a * et + cc)
    finally:
        ctx.prec = old
    out.append(record("(10) fails just outside the ball", f"the point at {worst_point['scale_of_R']:g} R in the "
                      "worst direction, with the worst eta", f"arb ball arithmetic at {CHECK_PREC} bits at the "
                      "float point", "counterexample" if slack < 0 else "searched",
                      point={k: worst_point[k] for k in ("xi", "omega", "eta")}, slack=slack.str(20, radius=True)))
    return out
