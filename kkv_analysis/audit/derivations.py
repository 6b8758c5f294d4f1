"""Derivation steps of the proof, (24)-(65): both sides evaluated at many random states and compared.

Each check draws random states, gains and parameters (:func:`samples`), evaluates
the paper's expression and the one it is derived from, and compares them with
:func:`~.items.compare_sides` (equalities) or :func:`~.items.check_inequality`
(inequalities). Where a step is exact only under a condition the paper does not
state, the check says which and shows the counterexample.

Conventions the checks had to fix, because the paper leaves them open:

* tilde = hat - true, i.e. ``Delta G~ = Delta G^ - Delta G`` and
  ``Theta~ = Theta^ - Theta*``. This is the only convention under which the
  sign of the trace terms in (28) and the inequality (34) are right (the
  other one is shown to break (34)).
* ``E = [e0; e1]`` (the stacked vector of (29)-(30)), 3 axes each.
* Time derivatives of the true signals are taken by the chain rule along the
  plant dynamics (8): ``xi' = (G + Delta G) omega``, ``omega' = h + Delta h +
  g(u) + chi + d``; where a step needs d/dt of a state function, a central
  difference along the straight path of the sampled rates is used (stated).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import numpy as np

from ..blocks.constraint import xi_map, xi_map_jacobian
from ..blocks.controller import phi_rho
from ..blocks.kinematics import kinematic_matrix
from .exact import exact_records, exact_row, item_grade
from .items import (
    FAILS,
    HOLDS,
    REGION,
    AuditItem,
    Row,
    check_inequality,
    compare_sides,
    identity_rows,
    inequality_rows,
    num,
)

__all__ = ["samples", "ALL_DERIVATION_CHECKS", "derivation_items"]

#: What every derivation item's method adds for its exact check.
EXACT_METHOD = (" Exactly: both sides written from the paper as sympy expressions (in the audit, "
                "independent of the numerical kernels) and their difference simplified to 0, or a rational point "
                "where it is not 0 at 50 digits; the samples above are the cross-check.")

N_SAMPLES = 400


def samples(n: int = N_SAMPLES, seed: int = 0) -> Iterator[dict]:
    """Random states, gains and parameters inside the region the proof addresses.

    Attitudes within +-60 deg (pitch), rates within +-2 rad/s, a band of half
    width b in [0.5, 5] deg around a reference, the output strictly inside
    it, gains in ranges around the paper's, Delta G, Delta G^ with entries in
    +-0.2, network weights and errors of order 1.

    The same ``(n, seed)`` always gives the same samples; they are drawn once
    per process (:func:`_drawn`: the random draws cost more than most checks,
    so every check reads the same draws instead of drawing its own) and each
    caller gets fresh copies of the arrays, so no check can change another's.
    """
    for d in _drawn(n, seed):
        yield {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


@functools.lru_cache(maxsize=16)
def _drawn(n: int, seed: int) -> tuple[dict, ...]:
    """The samples of :func:`samples` (drawn in its order from ``default_rng(seed)``)."""
    return tuple(_draw(n, seed))


def _draw(n: int, seed: int) -> Iterator[dict]:
    rng = np.random.default_rng(seed)
    deg = np.pi / 180
    for _ in range(n):
        b = rng.uniform(0.5, 5.0, 3) * deg
        y_d = rng.uniform(-30, 30, 3) * deg
        y_d[0] = rng.uniform(-50, 50) * deg
        s = rng.uniform(-0.95, 0.95, 3)
        xi = y_d + s * b
        m = 7
        yield {
            "xi": xi, "omega": rng.uniform(-2, 2, 3), "y_d": y_d, "y_d_dot": rng.uniform(-1, 1, 3),
            "b": b, "b_dot": rng.uniform(-0.5, 0.5, 3) * deg,
            "e0": rng.normal(0, 1, 3), "e2": rng.normal(0, 1, 3), "e3": rng.normal(0, 1, 3),
            "dG": rng.uniform(-0.2, 0.2, (3, 3)), "dG_hat": rng.uniform(-0.2, 0.2, (3, 3)),
            "theta_hat": rng.normal(0, 1, (m, 3)), "theta_star": rng.normal(0, 1, (m, 3)), "phi": rng.uniform(0, 1, m),
            "d_tilde": rng.normal(0, 1, 3), "eps_theta": rng.normal(0, 1, 3),
            "k_xi": rng.uniform(0.5, 10), "k_xi0": rng.uniform(0.1, 5), "k_omega": rng.uniform(1, 40),
            "k_3": rng.uniform(1, 50), "eta_G": rng.uniform(0.1, 10), "sigma_G": rng.uniform(0.01, 1),
            "eta_T": rng.uniform(0.1, 10), "sigma_T": rng.uniform(0.01, 1), "Gamma_r": rng.uniform(0.5, 2),
            "eps_rho": rng.uniform(0.2, 2), "rho": rng.uniform(0, 5), "dg_du": rng.uniform(0.5, 2, 3),
        }


def _graded(item_id: str, claim: str, method: str, verdict: str, evidence: dict, summary: str = "",
            **kw) -> AuditItem:
    """The item with its exact records in ``evidence["rigorous"]``, their row, and the grade they give."""
    records = exact_records(item_id)
    if item_id == "eq38-42":  # the step is Lemma 3 at xi = phi_1 G^T e2: its interval certificate carries over
        from .regions import lemma3_records

        records += [dict(r) for r in lemma3_records()]
    rows = tuple(kw.pop("rows", ())) + (exact_row(records),)
    return AuditItem(item_id, claim, method + EXACT_METHOD, verdict, dict(evidence, rigorous=records), summary,
                     rows=rows, grade=item_grade(verdict, records, fallback="sampled"), **kw)


def _band(s: dict, t: float = 0.0):
    """y_up, y_low at time t along the straight path (reference and half-width moving at their rates)."""
    yd = s["y_d"] + t * s["y_d_dot"]
    b = s["b"] + t * s.get("b_dot_used", 0.0) * s["b_dot"]
    return yd + b, yd - b


def _e1(s: dict, t: float) -> np.ndarray:
    xi = s["xi"] + t * s["xi_dot"]
    yd = s["y_d"] + t * s["y_d_dot"]
    up, low = _band(s, t)
    return xi_map(xi, up, low) - xi_map(yd, up, low)


def _with_rates(s: dict, moving_width: bool) -> dict:
    s = dict(s)
    s["xi_dot"] = (kinematic_matrix(s["xi"]) + s["dG"]) @ s["omega"]
    s["b_dot_used"] = 1.0 if moving_width else 0.0
    return s


def _e1_dot_true(s: dict, h: float = 1e-7) -> np.ndarray:
    """d/dt e1 by a central difference along the path (xi, y_d and the band moving at their rates)."""
    return (_e1(s, h) - _e1(s, -h)) / (2 * h)


def _xi_y(s: dict) -> np.ndarray:
    up, low = _band(s)
    return xi_map_jacobian(s["xi"], up, low)


def eq24() -> AuditItem:
    """(24): e1' = Xi_y [(G + Delta G) omega - y_d'] -- exact for a band xi_d +- constant, not otherwise."""
    fixed = compare_sides(lambda s: _e1_dot_true(s), lambda s: _xi_y(s) * (s["xi_dot"] - s["y_d_dot"]),
                          (_with_rates(s, False) for s in samples()), rtol=1e-5, atol=1e-6)
    moving = compare_sides(lambda s: _e1_dot_true(s), lambda s: _xi_y(s) * (s["xi_dot"] - s["y_d_dot"]),
                           (_with_rates(s, True) for s in samples()), rtol=1e-5, atol=1e-6)
    ok = fixed["equal"] and not moving["equal"]
    verdict = REGION if ok else (HOLDS if fixed["equal"] and moving["equal"] else FAILS)
    return _graded(
        "eq24", "The derivative of $e_1 = Xi(y) - Xi(y_d)$ is $Xi_y [(G + Delta G) omega - dot(y)_d]$ (24): the "
        "partial derivatives with respect to $y_\"up\"$ and $y_\"low\"$ cancel between the two terms.",
        "$dot(e)_1$ by central differences ($h = 10^(-7) \"s\"$) along the motion ($dot(xi) = (G + Delta G) omega$, "
        "reference and band moving at random rates) at 400 random states, against the last line of (24); once for "
        "the paper's band $y_\"up\", y_\"low\" = xi_d plus.minus b$ with the half-width $b$ constant, once with "
        "$b$ changing too.",
        verdict,
        {"band_xi_d_pm_constant": fixed, "band_with_moving_width": moving},
        "Exact for the paper's band $xi_d plus.minus b$ with constant $b$ (there $Xi(y_d) = 0$); the cancellation "
        f"fails when the band width moves (largest relative difference {num(moving['max_rel_diff'], 2)}).",
        title="the derivative of the mapped error $e_1$",
        region="bands of constant half-width b around the reference attitude (the paper's band)"
        if verdict == REGION else "",
        headline=("(24) is exact for a band of constant half-width around the reference (largest relative difference "
                  f"{fixed['max_rel_diff']:.1g}) and fails when the width moves (largest relative difference "
                  f"{moving['max_rel_diff']:.2g})."),
        rows=(Row("samples", num(fixed["samples"])),
              Row("constant half-width: largest relative difference", num(fixed["max_rel_diff"], 2),
                  "difference-quotient level $10^(-5)$: " + ("equal" if fixed["equal"] else "not equal")),
              Row("moving half-width: largest relative difference", num(moving["max_rel_diff"], 2),
                  "difference-quotient level $10^(-5)$: " + ("equal" if moving["equal"] else "not equal")),
              Row("moving half-width: largest absolute difference", num(moving["max_abs_diff"], 3, "1/s"))),
    )


def _e1_dot_26(s: dict) -> np.ndarray:
    """(26): Xi_y e2 - k_xi e1 - k_xi0 e0 - Delta G~ omega, Delta G~ = Delta G^ - Delta G."""
    e1 = _e1(s, 0.0)
    return _xi_y(s) * s["e2"] - s["k_xi"] * e1 - s["k_xi0"] * s["e0"] - (s["dG_hat"] - s["dG"]) @ s["omega"]


def _e1_dot_24_25(s: dict) -> np.ndarray:
    """(24) with beta1 of (25) substituted: Xi_y [e2 + beta1 + Delta G omega - y_d']."""
    e1 = _e1(s, 0.0)
    xy = _xi_y(s)
    beta1 = (-s["k_xi"] * e1 - s["k_xi0"] * s["e0"] - s["dG_hat"] @ s["omega"]) / xy + s["y_d_dot"]
    return xy * (s["e2"] + beta1 + s["dG"] @ s["omega"] - s["y_d_dot"])


def eq24_26() -> AuditItem:
    """(24) + (25) -> (26): -Delta G^ omega + Xi_y Delta G omega is written -Delta G~ omega."""
    res = compare_sides(_e1_dot_24_25, _e1_dot_26, (_with_rates(s, False) for s in samples()))
    unit = compare_sides(
        _e1_dot_24_25, _e1_dot_26,
        # Xi_y = 2 / ((y_up - y_low)(1 - s^2)) = 1 / b at the band centre: b = 1 rad makes it I
        (dict(_with_rates(dict(s, b=np.ones(3), xi=s["y_d"].copy()), False)) for s in samples(100, 1)),
    )
    nodG = compare_sides(_e1_dot_24_25, _e1_dot_26, (dict(_with_rates(s, False), dG=np.zeros((3, 3))) for s in samples(100, 2)))
    verdict = REGION if (not res["equal"] and unit["equal"] and nodG["equal"]) else (HOLDS if res["equal"] else FAILS)
    return _graded(
        "eq24-26", "Substituting $beta_1$ of (25) into (24) gives (26): $dot(e)_1 = Xi_y e_2 - k_xi e_1 - k_(xi 0) e_0 "
        "- tilde(Delta G) omega$.",
        "Both sides at 400 random states ($tilde(x) = hat(x) - x$); then on the subsets $Xi_y = I$ (band "
        "half-width 1 rad, output at the band centre) and $Delta G = 0$.",
        verdict,
        {"general": res, "xi_y_identity": unit, "delta_G_zero": nodG,
         "difference": "(24)+(25) - (26) = (Xi_y - I) Delta G omega"},
        "The substitution leaves $(Xi_y - I) Delta G omega$: (26) holds only where $Xi_y = I$ or $Delta G omega = 0$ "
        f"(largest relative difference in general {num(res['max_rel_diff'], 2)}).",
        title="substituting $beta_1$ of (25)",
        region="states where the mapping Ξ has unit slope (∂Ξ/∂y = I) or ΔG ω = 0" if verdict == REGION else "",
        headline=("(26) drops the term (∂Ξ/∂y − I) ΔG ω, so it holds only where ∂Ξ/∂y = I or ΔG ω = 0 (largest relative "
                  f"difference elsewhere {res['max_rel_diff']:.2g})."),
        rows=(Row("samples, general", num(res["samples"])),
              Row("general: largest relative difference", num(res["max_rel_diff"], 2), "round-off level $10^(-9)$"),
              Row("where $Xi_y = I$: largest relative difference", num(unit["max_rel_diff"], 2),
                  "round-off level $10^(-9)$"),
              Row("where $Delta G = 0$: largest relative difference", num(nodG["max_rel_diff"], 2),
                  "round-off level $10^(-9)$")),
    )


def _E(s: dict) -> np.ndarray:
    return np.concatenate([s["e0"], _e1(s, 0.0)])


def _Q(k: float, k0: float) -> np.ndarray:
    eye = np.eye(3)
    return np.block([[np.zeros((3, 3)), -eye], [k0 * eye, k * eye]])


def eq28_30() -> AuditItem:
    """(28)-(30): e0'e1 - k_xi e1'e1 - k_xi0 e1'e0 = -E' Q E with Q of (30)."""
    def lhs(s):
        e1 = _e1(s, 0.0)
        return s["e0"] @ e1 - s["k_xi"] * e1 @ e1 - s["k_xi0"] * e1 @ s["e0"]

    res = compare_sides(lhs, lambda s: -_E(s) @ _Q(s["k_xi"], s["k_xi0"]) @ _E(s), (_with_rates(s, False) for s in samples()))
    return _graded(
        "eq28-30", "The quadratic terms of (28) are $-E^T Q E$ with $E = (e_0, e_1)$ and $Q$ of (30) (used with "
        "$<=$ in (29)).",
        "Both sides at 400 random states and gains.",
        HOLDS if res["equal"] else FAILS, res,
        "An identity (an equality; the $<=$ of (29) is not needed). $Q$ is not symmetric: only its symmetric part "
        "enters (item (30)).",
        title="the quadratic form $-E^T Q E$",
        rows=identity_rows(res, lhs="(28)", rhs="$-E^T Q E$"),
    )


def eq31_33() -> AuditItem:
    """(31) with the law (32) gives (33): the trace terms reduce to -sigma_G Tr[Delta G~^T Delta G^]."""
    def lhs(s):
        gt = s["dG_hat"] - s["dG"]
        e1 = _e1(s, 0.0)
        dG_hat_dot = s["eta_G"] * (np.outer(e1, s["omega"]) - s["sigma_G"] * s["dG_hat"])
        return -e1 @ gt @ s["omega"] + np.trace(gt.T @ dG_hat_dot) / s["eta_G"]

    def rhs(s):
        return -s["sigma_G"] * np.trace((s["dG_hat"] - s["dG"]).T @ s["dG_hat"])

    res = compare_sides(lhs, rhs, (_with_rates(s, False) for s in samples()))
    return _graded(
        "eq31-33", "With the adaptive law (32), $-e_1^T tilde(Delta G) omega + \"Tr\"[tilde(Delta G)^T eta_G^(-1) "
        "dot(hat(Delta G))] = -sigma_G \"Tr\"[tilde(Delta G)^T hat(Delta G)]$ ((28) to (31) to (33)).",
        "Both sides at 400 random states, gains and matrices.", HOLDS if res["equal"] else FAILS, res,
        "An identity." if res["equal"] else "Not an identity.",
        title="the adaptive law (32) for $hat(Delta G)$",
        rows=identity_rows(res, lhs="(31)", rhs="(33)"),
    )


def eq34() -> AuditItem:
    """(34): -Tr[G~^T G^] <= -1/2 Tr[G~^T G~] + 1/2 Tr[G^T G] (and (58), the same for Theta)."""
    def slack(s, sign):
        gt = sign * (s["dG_hat"] - s["dG"])
        return (-0.5 * np.sum(gt * gt) + 0.5 * np.sum(s["dG"] * s["dG"])) - (-np.sum(gt * s["dG_hat"]))

    def slack_theta(s):  # (57)-(58): the same step with Theta (m x 3), tilde = hat - ideal
        tt = s["theta_hat"] - s["theta_star"]
        return (-0.5 * np.sum(tt * tt) + 0.5 * np.sum(s["theta_star"] ** 2)) - (-np.sum(tt * s["theta_hat"]))

    ok = check_inequality(lambda s: slack(s, 1.0), samples())
    other = check_inequality(lambda s: slack(s, -1.0), samples())
    theta = check_inequality(slack_theta, samples())
    return _graded(
        "eq34", "$-\"Tr\"[tilde(Delta G)^T hat(Delta G)] <= -1/2 \"Tr\"[tilde(Delta G)^T tilde(Delta G)] + 1/2 "
        "\"Tr\"[Delta G^T Delta G]$ (34), and the same step for $Theta$ in (57)–(58).",
        "The slack (right side minus left side) at 400 random matrices, with $tilde(x) = hat(x) - x$ (the slack is "
        "then $1/2 norm(tilde(Delta G) + Delta G)_F^2 >= 0$) and, for contrast, with $tilde(x) = x - hat(x)$.",
        HOLDS if ok["holds"] and theta["holds"] else FAILS,
        {"tilde_hat_minus_true": ok, "tilde_true_minus_hat": other, "theta_57_58": theta},
        f"With $tilde(x) = hat(x) - x$ it holds for $Delta G$ and for $Theta$ (least slacks {num(ok['least_slack'], 3)}, "
        f"{num(theta['least_slack'], 3)}); with the other sign convention it fails in "
        f"{other['violations']} of {other['samples']} samples.",
        title="the trace inequality",
        rows=(Row("samples", num(ok["samples"])),
              Row("least slack for $Delta G$, $tilde(x) = hat(x) - x$", num(ok["least_slack"], 4), "$>= 0$ to hold"),
              Row("least slack for $Theta$, (57)–(58)", num(theta["least_slack"], 4), "$>= 0$ to hold"),
              Row("violations with $tilde(x) = x - hat(x)$", num(other["violations"]), f"of {other['samples']}")),
    )


def eq38_42() -> AuditItem:
    """(39)-(42): ||v|| phi <= v^T phi_bar + eps with phi_bar of (40): Lemma 3 applied to phi v."""
    def slack(s):
        G = kinematic_matrix(s["xi"])
        v = G.T @ s["e2"]  # (e2^T G)^T
        phi = abs(s["rho"])  # a value of the unknown non-negative phi_1 at this state
        eps = s["eps_rho"]
        phi_bar = phi * (phi * v) / np.sqrt((phi * v) @ (phi * v) + eps * eps)
        return (v @ phi_bar + eps) - np.linalg.norm(v) * phi

    res = check_inequality(slack, samples())
    return _graded(
        "eq38-42", "$norm(e_2^T G) phi_1 <= e_2^T G overline(phi)_1 + epsilon_(phi 1)$ with $overline(phi)_1$ of "
        "(40), and the same form for $phi_2$ in (41)–(42).",
        "Reading $e_2^T G phi_1$ in (40) as the vector $phi_1 G^T e_2$ ($phi_1$ is a scalar function), the "
        "inequality is Lemma 3 with $xi = phi_1 G^T e_2$; its slack at 400 random states with $phi_1 >= 0$ drawn "
        "as a number. $phi_1$, $phi_2$ and $alpha_1$ are unknown functions, so only this algebraic form is "
        "checkable; (38) follows from (9) by Cauchy–Schwarz.",
        HOLDS if res["holds"] else FAILS, res,
        f"It is Lemma 3 (least slack {num(res['least_slack'], 3)}) under the stated reading of (40).",
        title="the bounds of the unknown functions $phi_1$, $phi_2$",
        rows=inequality_rows(res),
    )


def _G_dot_omega(s: dict, h: float = 1e-7) -> np.ndarray:
    """d/dt G(xi) applied to omega, along xi' = (G + Delta G) omega (central difference)."""
    xi, xd = s["xi"], s["xi_dot"]
    return (kinematic_matrix(xi + h * xd) - kinematic_matrix(xi - h * xd)) @ s["omega"] / (2 * h)


def eq43() -> AuditItem:
    """(43): e2' = G [h + Delta h + g + chi + d] - beta1' -- the term G' omega is missing."""
    res = compare_sides(lambda s: _G_dot_omega(s), lambda s: np.zeros(3), (_with_rates(s, False) for s in samples()),
                        atol=1e-6)
    at_rest = compare_sides(lambda s: _G_dot_omega(s), lambda s: np.zeros(3),
                            (_with_rates(dict(s, omega=np.zeros(3)), False) for s in samples(100, 3)), atol=1e-12)
    return _graded(
        "eq43", "The derivative of $e_2 = G omega - beta_1$ is $G [h + Delta h + g(u) + chi + d] - dot(beta)_1$ (43).",
        "$dot(e)_2 = dot(G) omega + G dot(omega) - dot(beta)_1$ by the chain rule; (43) keeps only "
        "$G dot(omega) - dot(beta)_1$. The missing term $dot(G) omega$ (central difference of $G$ along "
        "$dot(xi) = (G + Delta G) omega$) at 400 random states, and at rest ($omega = 0$, where it vanishes).",
        FAILS if not res["equal"] else HOLDS,
        {"missing_term_G_dot_omega": res, "at_rest": at_rest},
        "The term $dot(G) omega$ is missing: it is non-zero whenever the attitude moves (largest element of "
        f"$dot(G) omega$ {num(res['max_abs_diff'], 3, 'rad/s²')} on the samples) and nothing in (45) cancels "
        "it; it vanishes only at rest.",
        title="the derivative of $e_2$",
        rows=(Row("samples", num(res["samples"])),
              Row("largest $|dot(G) omega|$ (an element)", num(res["max_abs_diff"], 4, "rad/s²"),
                  "0 if (43) were exact"),
              Row("largest $|dot(G) omega|$ at rest", num(at_rest["max_abs_diff"], 2, "rad/s²"), "0")),
    )


def eq44_45() -> AuditItem:
    """(44)-(45): with g = e3 + beta2 and beta2 of (45), (44) becomes the closed-loop e2 dynamics of (49)."""
    def lhs(s):
        G = kinematic_matrix(s["xi"])
        e1 = _e1(s, 0.0)
        xy = _xi_y(s)
        phr = phi_rho(s["e2"], s["rho"], s["Gamma_r"], s["eps_rho"])
        beta1_dot = s["y_d_dot"]  # any value: it cancels
        lumped = s["d_tilde"]  # Delta h + chi + d - Theta^T Phi - d_hat, as one vector
        h = s["eps_theta"]  # the nominal h, any value: it cancels
        beta2 = np.linalg.solve(G, -s["k_omega"] * s["e2"] - xy * e1 - 0.75 * s["e2"] + beta1_dot - phr) - h
        return G @ (h + s["e3"] + beta2 + lumped) - beta1_dot

    def rhs(s):
        G = kinematic_matrix(s["xi"])
        e1 = _e1(s, 0.0)
        phr = phi_rho(s["e2"], s["rho"], s["Gamma_r"], s["eps_rho"])
        return -(s["k_omega"] + 0.75) * s["e2"] - _xi_y(s) * e1 - phr + G @ s["e3"] + G @ s["d_tilde"]

    res = compare_sides(lhs, rhs, (_with_rates(s, False) for s in samples()), rtol=1e-8)
    return _graded(
        "eq44-45", "Substituting $g(u) = e_3 + beta_2$ (44) and $beta_2$ of (45) gives $dot(e)_2 = -(k_omega + 3/4) "
        "e_2 - Xi_y^T e_1 - phi_rho + G e_3 + G tilde(d)$ (with $tilde(d)$ the lumped error), the form used in (49).",
        "Both sides at 400 random states ($G^(-1)$ by a linear solve; the lumped error $Delta h + chi + d - "
        "hat(Theta)^T Phi - hat(d)$ as one random vector).",
        HOLDS if res["equal"] else FAILS, res, "An identity, given (43)." if res["equal"] else "Not an identity.",
        title="substituting the virtual control $beta_2$ of (45)",
        rows=identity_rows(res, lhs="(44)", rhs="(49)", unit="rad/s²", rtol=1e-8),
    )


def eq49_56() -> AuditItem:
    """(49), (56)-(57): the network error enters e2' through G, but (49) and the law (56) drop G."""
    def true_term(s):
        G = kinematic_matrix(s["xi"])
        tt = s["theta_hat"] - s["theta_star"]
        return -s["e2"] @ G @ (tt.T @ s["phi"]) + np.trace(tt.T @ (np.outer(s["phi"], s["e2"])))

    res = compare_sides(true_term, lambda s: 0.0, samples(), atol=1e-9)
    at_identity = compare_sides(true_term, lambda s: 0.0, (dict(s, xi=np.zeros(3)) for s in samples(100, 4)))
    verdict = REGION if (not res["equal"] and at_identity["equal"]) else (HOLDS if res["equal"] else FAILS)
    return _graded(
        "eq49-56", "The adaptive law (56) cancels the network term: $-e_2^T tilde(Theta)^T Phi + \"Tr\"[tilde(Theta)^T "
        "eta_Theta^(-1) dot(hat(Theta))]$ leaves $-sigma_Theta \"Tr\"[tilde(Theta)^T hat(Theta)]$ ((49) to (57)).",
        "From (44)–(45) the network error enters $dot(e)_2$ as $-G tilde(Theta)^T Phi$, so $dot(V)_2$ holds "
        "$-e_2^T G tilde(Theta)^T Phi$; with (56) the trace term is $+e_2^T tilde(Theta)^T Phi$. Their sum at 400 "
        "random states, and on the subset $xi = 0$ ($G = I$).",
        verdict,
        {"residual": res, "at_G_identity": at_identity, "residual_formula": "-e2^T (G - I) Theta~^T Phi"},
        "(49) writes $-e_2^T tilde(Theta)^T Phi$ without $G$: the cancellation by (56) holds only where $G = I$ "
        "($theta = gamma = 0$); elsewhere $-e_2^T (G - I) tilde(Theta)^T Phi$ remains (a law $Phi e_2^T G$ would "
        "cancel it).",
        title="the adaptive law (56) for $hat(Theta)$",
        region="attitudes where G = I, i.e. pitch θ = 0 and roll γ = 0" if verdict == REGION else "",
        rows=(Row("samples", num(res["samples"])),
              Row("largest residual $|-e_2^T (G - I) tilde(Theta)^T Phi|$", num(res["max_abs_diff"], 4, "1/s"),
                  "0 if (56) cancelled it"),
              Row("largest residual where $G = I$", num(at_identity["max_abs_diff"], 2, "1/s"), "0")),
    )


def eq50_51() -> AuditItem:
    """(50)-(51): rho/Gamma_r = rho/Gamma_r (1 - 16 Tanh^T Tanh) + e2^T phi_rho."""
    def lhs(s):
        return s["rho"] / s["Gamma_r"]

    def rhs(s):
        t = np.tanh(s["e2"] / s["eps_rho"])
        return s["rho"] / s["Gamma_r"] * (1 - 16 * t @ t) + s["e2"] @ phi_rho(s["e2"], s["rho"], s["Gamma_r"], s["eps_rho"])

    res = compare_sides(lhs, rhs, samples(), rtol=1e-9)
    zero = compare_sides(lhs, rhs, (dict(s, e2=np.zeros(3)) for s in samples(20, 5)), rtol=1e-12)
    return _graded(
        "eq50-51", "Adding and subtracting $e_2^T phi_rho$ with $phi_rho$ of (51) gives (50).",
        "Both sides at 400 random states, and at $e_2 = 0$, where (51) is $0 slash 0$ and the toolkit uses its "
        "limit 0.",
        HOLDS if res["equal"] and zero["equal"] else FAILS, {"random": res, "at_e2_zero": zero},
        "An identity; at $e_2 = 0$ it needs $phi_rho (0) = 0$, the limit of (51).",
        title="the term $phi_rho$ of (51)",
        rows=(*identity_rows(res, lhs="(50)", rhs="$rho slash Gamma_r$"),
              Row("at $e_2 = 0$: largest relative difference", num(zero["max_rel_diff"], 2), "round-off level "
                  "$10^(-12)$")),
    )


def eq53_55() -> AuditItem:
    """(53)-(55): the Young inequalities and the 3/4 = 1/2 + 1/4 bookkeeping."""
    def young53(s):
        G = kinematic_matrix(s["xi"])
        lam = np.linalg.eigvalsh(G.T @ G).max()
        rhs = 0.5 * s["e2"] @ s["e2"] + 0.5 * lam * s["d_tilde"] @ s["d_tilde"]
        return rhs - (-s["e2"] @ G @ s["d_tilde"])

    def young54(s):
        return 0.25 * s["e2"] @ s["e2"] + s["eps_theta"] @ s["eps_theta"] - s["e2"] @ s["eps_theta"]

    a, b = check_inequality(young53, samples()), check_inequality(young54, samples())
    ok = a["holds"] and b["holds"]
    return _graded(
        "eq53-55", "$-e_2^T G tilde(d) <= 1/2 e_2^T e_2 + 1/2 lambda_max (G^T G) norm(tilde(d))^2$ (53); "
        "$e_2^T epsilon_Theta <= 1/4 e_2^T e_2 + norm(epsilon_Theta)^2$ (54); hence $-(k_omega + 3/4) + 1/2 + 1/4 = "
        "-k_omega$ in (55).",
        "The slack of (53) and (54) at 400 random states; the coefficient bookkeeping is exact arithmetic.",
        HOLDS if ok else FAILS, {"eq53": a, "eq54": b},
        f"Both hold (least slacks {num(a['least_slack'], 3)} and {num(b['least_slack'], 3)})." if ok else
        f"Violated (least slacks {num(a['least_slack'], 3)} and {num(b['least_slack'], 3)}).",
        title="the Young inequalities",
        rows=(Row("samples", num(a["samples"])),
              Row("least slack of (53)", num(a["least_slack"], 4), "$>= 0$ to hold"),
              Row("least slack of (54)", num(b["least_slack"], 4), "$>= 0$ to hold"),
              Row("violations of (53), (54)", f"{num(a['violations'])}, {num(b['violations'])}", "0 to hold")),
    )


def eq60_65() -> AuditItem:
    """(60)-(65): e3' = dg/du v - beta2'; with v of (61), e3' = -k_3 e3 - G^T e2 and V3' = -k_3 |e3|^2 - e3^T G^T e2."""
    def lhs(s):
        G = kinematic_matrix(s["xi"])
        beta2_dot = s["d_tilde"]
        v = (-s["k_3"] * s["e3"] - G.T @ s["e2"] + beta2_dot) / s["dg_du"]
        e3_dot = s["dg_du"] * v - beta2_dot
        return np.concatenate([e3_dot, [s["e3"] @ e3_dot]])

    def rhs(s):
        G = kinematic_matrix(s["xi"])
        e3_dot = -s["k_3"] * s["e3"] - G.T @ s["e2"]
        return np.concatenate([e3_dot, [-s["k_3"] * s["e3"] @ s["e3"] - s["e3"] @ G.T @ s["e2"]]])

    res = compare_sides(lhs, rhs, samples(), rtol=1e-9)
    return _graded(
        "eq60-65", "With $v$ of (61), $dot(e)_3 = -k_3 e_3 - G^T e_2$ (63) and $dot(V)_3 = -k_3 e_3^T e_3 - e_3^T G^T "
        "e_2$ (65).",
        "Both sides at 400 random states with $(partial g) / (partial u)$ in $[0.5, 2]$ (exact $dot(beta)_2$). Two "
        "conditions the paper does not state: $(partial g) / (partial u)$ must not vanish (the paper's $g = u tanh u$ "
        "has $(partial g) / (partial u) = 0$ at $u = 0$, item Sec. 4, g(u)), and the simulation's $dot(beta)_2$ is "
        "a filter estimate, so $dot(e)_3$ carries the filter error.",
        HOLDS if res["equal"] else FAILS, res,
        "An identity where $(partial g) / (partial u) != 0$ and $dot(beta)_2$ is exact." if res["equal"] else
        "Not an identity.",
        title="the indirect control $v$ of (61)",
        headline=(f"With v of (61), (63) and (65) hold as identities (largest relative difference "
                  f"{res['max_rel_diff']:.1g}) wherever ∂g/∂u ≠ 0 and β̇₂ is exact." if res["equal"] else
                  f"(63), (65) do not follow from (61) (largest relative difference {res['max_rel_diff']:.2g})."),
        rows=identity_rows(res, lhs="(62) with (61)", rhs="(63), (65)"),
    )


def eq66_67() -> AuditItem:
    """(66)-(67): the cross terms e1^T Xi_y e2, -e2^T Xi_y^T e1, e2^T G e3, -e3^T G^T e2 cancel in V'."""
    def cross(s):
        G = kinematic_matrix(s["xi"])
        e1 = _e1(s, 0.0)
        xy = _xi_y(s)
        return e1 @ (xy * s["e2"]) - s["e2"] @ (xy * e1) + s["e2"] @ G @ s["e3"] - s["e3"] @ G.T @ s["e2"]

    res = compare_sides(cross, lambda s: 0.0, (_with_rates(s, False) for s in samples()), atol=1e-12)
    return _graded(
        "eq66-67", "In $V = V_1 + V_2 + V_3$ (66) the coupling terms of (35), (58) and (65) cancel, giving the first "
        "inequality of (67).",
        "The sum of the four cross terms at 400 random states ($Xi_y$ is diagonal, so $Xi_y^T = Xi_y$).",
        HOLDS if res["equal"] else FAILS, res,
        "The cross terms cancel exactly." if res["equal"] else "The cross terms do not cancel.",
        title="the cross terms of $dot(V)$",
        rows=(Row("samples", num(res["samples"])),
              Row("the four cross terms", "$e_1^T Xi_y e_2$, $-e_2^T Xi_y^T e_1$, $e_2^T G e_3$, $-e_3^T G^T e_2$"),
              Row("largest sum of the four cross terms", num(res["max_abs_diff"], 2, "1/s"), "0 (round-off "
                  "$10^(-12)$)")),
    )


ALL_DERIVATION_CHECKS = (eq24, eq24_26, eq28_30, eq31_33, eq34, eq38_42, eq43, eq44_45, eq49_56, eq50_51, eq53_55, eq60_65,
                         eq66_67)


def derivation_items() -> list[AuditItem]:
    """Every derivation check, in the paper's order."""
    return [check() for check in ALL_DERIVATION_CHECKS]
