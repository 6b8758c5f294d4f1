"""Audit items for the supporting lemmas of Sec. 2.2: Lemmas 1-5, eqs (11)-(16).

Each function returns an :class:`~.items.AuditItem`:

* :func:`lemma1` -- (11) ``0 <= |z| - z tanh(z/eps) <= kappa eps``, kappa = 0.2785;
* :func:`eq12` -- the determinant formula (12), ``det G = -1/cos(theta)``;
* :func:`lemma2` -- G of (4) invertible on a region (and "det G < 0" there);
* :func:`lemma3` -- (13) ``||xi|| < xi'xi / sqrt(xi'xi + eps^2) + eps`` and its proof (14), (15);
* :func:`lemma4` -- (16) ``1 - 16 tanh^2(x/eps) <= 0`` for ``||x|| >= 0.2554 eps``
  (scalar, and the vector form ``Tanh' Tanh`` that (50)-(52), (67), (69) use);
* :func:`lemma5` -- the Barbalat-type statement and the step of the proof of
  Theorem 1 that invokes it.

The stated constants are parameters (``lemma1(kappa=...)``,
``lemma4(threshold=...)``) so that a deliberately wrong constant can be
audited too. Every function runs in well under a second.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize

from ..blocks.kinematics import kinematic_determinant, kinematic_matrix, kinematic_matrix_inverse
from . import regions
from .exact import exact_records, exact_row, item_grade
from .items import (
    FAILS,
    HOLDS,
    REGION,
    UNCHECKABLE,
    AuditItem,
    Curve,
    Panel,
    Plot,
    Row,
    check_inequality,
    compare_sides,
    num,
)

__all__ = [
    "KAPPA_PAPER",
    "LEMMA4_THRESHOLD_PAPER",
    "lemma1_kappa_star",
    "lemma4_boundary",
    "lemma1",
    "lemma2",
    "eq12",
    "lemma3",
    "lemma4",
    "lemma5",
    "lemma_items",
    "LEMMA_CHECKS",
]

KAPPA_PAPER = 0.2785  # (11)
LEMMA4_THRESHOLD_PAPER = 0.2554  # Lemma 4, (69)
_EPS_LIST = (1e-3, 0.1, 1.0, 10.0, 1e3)


def _rng(seed: int = 20230) -> np.random.Generator:
    return np.random.default_rng(seed)


# --------------------------------------------------------------------------- Lemma 1


def _l1_scaled(s: np.ndarray) -> np.ndarray:
    """``|s| - s tanh(s)`` in the cancellation-free form ``2|s| / (exp(2|s|) + 1)``."""
    a = np.abs(np.asarray(s, dtype=float))
    with np.errstate(over="ignore"):
        return 2.0 * a / (np.exp(2.0 * a) + 1.0)


def _l1(z: np.ndarray, eps: float) -> np.ndarray:
    """``|z| - z tanh(z/eps)`` evaluated as printed in (11) (no rescaling)."""
    z = np.asarray(z, dtype=float)
    return np.abs(z) - z * np.tanh(z / eps)


def lemma1_kappa_star() -> tuple[float, float]:
    """(s*, kappa*) with kappa* = max_s (|s| - s tanh s), by root finding on the derivative.

    For s >= 0, f(s) = s (1 - tanh s), f'(s) = 1 - tanh s - s sech^2 s; f' > 0
    at 0+ (f'(0) = 1) and < 0 for large s, with one root s*. At the root
    ``1 - tanh s* = s* sech^2 s*``, so kappa* = s*^2 sech^2 s* as a cross-check.
    """
    s_star = brentq(lambda s: 1.0 - math.tanh(s) - s / math.cosh(s) ** 2, 0.1, 2.0, xtol=1e-15, rtol=1e-15)
    return float(s_star), float(_l1_scaled(s_star))


def lemma1(kappa: float = KAPPA_PAPER) -> AuditItem:
    """Lemma 1 / (11): ``0 <= |z| - z tanh(z/eps) <= kappa eps`` for every eps > 0, z real."""
    s_star, k_star = lemma1_kappa_star()
    k_cross = s_star**2 / math.cosh(s_star) ** 2
    slack = kappa - k_star
    # every eps: the function of z is eps * F(z/eps) -- check it unscaled at several eps
    fine = np.linspace(-30.0, 30.0, 600_001)
    near = s_star * (1.0 + np.concatenate([[0.0], np.outer([1, -1], [1e-10, 1e-8, 1e-6, 1e-4, 1e-2]).ravel()]))
    near = np.concatenate([near, -near])
    per_eps, worst_ratio, worst_at, lower_min = [], -np.inf, None, np.inf
    for eps in _EPS_LIST:
        z = eps * np.concatenate([fine, near, [0.0, 1e-300, 1e3, -1e3, 1e8]])
        v = _l1(z, eps)
        ratio = v / eps
        i = int(np.argmax(ratio))
        per_eps.append({"eps": eps, "max_ratio": float(ratio[i]), "z_at_max": float(z[i]),
                        "min_value": float(np.min(v)), "points": int(z.size)})
        if ratio[i] > worst_ratio:
            worst_ratio, worst_at = float(ratio[i]), {"eps": eps, "z": float(z[i]), "z_over_eps": float(z[i] / eps)}
        lower_min = min(lower_min, float(np.min(v)))
    # targeted samples at and next to the maximiser, both sides of (11), via the shared helper
    samples = [{"eps": e, "z": e * s} for e in _EPS_LIST for s in near]
    upper = check_inequality(lambda d: kappa * d["eps"] - _l1(d["z"], d["eps"]), samples)
    lower = check_inequality(lambda d: _l1(d["z"], d["eps"]), samples)
    holds = slack >= 0.0 and upper["holds"] and lower["holds"] and lower_min >= 0.0
    rigorous = exact_records("lemma1") + [dict(r) for r in regions.lemma1_records(float(kappa))]
    star = next(r for r in rigorous if "kappa_star" in r)["kappa_star"]
    evidence: dict[str, Any] = {
        "rigorous": rigorous,
        "kappa_stated": kappa,
        "kappa_star": k_star,
        "kappa_star_crosscheck_s2_sech2": k_cross,
        "maximiser_s_star": s_star,
        "maximiser_abs_z_over_eps": s_star,
        "slack_kappa_minus_kappa_star": slack,
        "relative_slack": slack / k_star,
        "grid_max_ratio_over_all_eps": worst_ratio,
        "grid_worst": worst_at,
        "lower_bound_min_value": lower_min,
        "per_eps": per_eps,
        "near_maximiser_upper": upper,
        "near_maximiser_lower": lower,
        "scaling": "|z| - z tanh(z/eps) = eps F(z/eps), F(s) = |s| - s tanh s, so kappa* does not depend on eps",
    }
    if holds:
        verdict = HOLDS
        summary = (f"The exact maximum of $|s| - s tanh s$ is $kappa^* = {k_star:.12f}$ at $|s| = {s_star:.9f}$; "
                   f"the stated $kappa = {kappa:g}$ exceeds it by {num(slack, 4)}, and the lower bound 0 holds.")
    else:
        verdict = FAILS
        evidence["counterexample"] = {"eps": 1.0, "z": s_star, "value": k_star, "bound": kappa}
        summary = (f"At $z = {s_star:.6f} epsilon$, $|z| - z tanh(z slash epsilon) = {k_star:.10f} epsilon$ exceeds "
                   f"$kappa epsilon = {kappa:g} epsilon$." if slack < 0 else "The lower bound 0 is violated.")

    grid = np.linspace(-4.0, 4.0, 401)
    plot = Plot(
        panels=(Panel(
            curves=(Curve(tuple(grid), tuple(_l1_scaled(grid)), r"$(|z| - z\tanh(z/\varepsilon))/\varepsilon$"),
                    Curve((-4.0, 4.0), (kappa, kappa), rf"stated $\kappa = {kappa:g}$", "--", "C3"),
                    Curve((-4.0, 4.0), (k_star, k_star), rf"exact maximum $\kappa^* = {k_star:.6f}$", ":", "C2"),
                    Curve((-s_star, s_star), (k_star, k_star), r"maximisers $z = \pm s^*\varepsilon$", "o", "C2")),
            xlabel=r"$z/\varepsilon$ [1]", ylabel=r"value$/\varepsilon$ [1]", legend="center right"),),
        caption=("The expression of (11) divided by $epsilon$, against $z slash epsilon$ (it does not depend on "
                 "$epsilon$ otherwise). Look at the top: the stated $kappa$ (dashed) lies just above the exact "
                 f"maximum $kappa^*$ (dotted), by {num(slack, 3)}; the curve never goes below 0."),
        height=2.0,
    )
    return AuditItem(
        id="lemma1",
        title="the bound $kappa$ of the $tanh$ inequality",
        claim=f"(11): for every $epsilon > 0$ and real $z$, $0 <= |z| - z tanh(z slash epsilon) <= kappa epsilon$ "
              f"with $kappa = {kappa:g}$.",
        method=("Substitute $s = z slash epsilon$: the expression is $epsilon F(s)$ with $F(s) = |s| - s tanh s$, "
                "so the best constant $kappa^* = max_s F(s)$ does not depend on $epsilon$. $kappa^*$ by Brent's "
                "method on $F'(s) = 1 - tanh s - s \"sech\"^2 s$ (tolerance $10^(-15)$), cross-checked by $kappa^* = (s^*)^2 "
                "\"sech\"^2 s^*$; then both sides of (11) evaluated unscaled for $epsilon in {10^(-3), 0.1, 1, 10, "
                "10^3}$ on 600 001 points $|z| <= 30 epsilon$, at the maximiser, at relative offsets $10^(-10)$ to "
                "$10^(-2)$ on both sides of it, and at large $|z|$. Rigorously: the scaling and $F(s) = 2 s slash "
                "(e^(2 s) + 1)$ as sympy identities; $s^*$ enclosed by interval Newton (arb), $kappa^* = F(s^*)$ "
                "over that ball; $F <= kappa$ (the printed decimal, exactly) and $F >= 0$ certified by interval "
                "branch-and-bound on $s in [0, 40]$, the tail $s > 40$ by $F(s) <= 2 s e^(-2 s)$."),
        verdict=verdict,
        evidence=evidence,
        summary=summary,
        grade=item_grade(verdict, rigorous, fallback="sampled"),
        rows=(Row("stated constant $kappa$", num(kappa, 6), "the paper, (11)"),
              Row("exact maximum $kappa^* = max_s (|s| - s tanh s)$", num(k_star, 12), "must be $<= kappa$"),
              Row("margin $kappa - kappa^*$", num(slack, 4), "$>= 0$ to hold"),
              Row("maximiser $|z| slash epsilon$", num(s_star, 10)),
              Row("largest value on the grid, over $epsilon$", num(worst_ratio, 12), "$<= kappa^*$"),
              Row("smallest value (lower bound of (11))", num(lower_min, 3), "$>= 0$ to hold"),
              Row("$kappa^*$ enclosed by interval Newton", f"$[{star['lo']:.15f}, {star['hi']:.15f}]$",
                  "a proof that $kappa^* <= kappa$" if star["hi"] <= kappa else "$kappa$ below it"),
              exact_row(rigorous)),
        plot=plot,
    )


# --------------------------------------------------------------------------- Lemma 2, eq (12)


def _attitudes(n: int = 2000, theta_max_deg: float = 89.9, seed: int = 20231) -> list[dict]:
    rng = _rng(seed)
    th = np.radians(rng.uniform(-theta_max_deg, theta_max_deg, n))
    th[:6] = np.radians([0.0, 80.0, -85.0, 89.0, -89.9, theta_max_deg])
    ps = rng.uniform(-np.pi, np.pi, n)
    gm = rng.uniform(-np.pi, np.pi, n)
    return [{"xi": np.array([a, b, c])} for a, b, c in zip(th, ps, gm)]


def eq12() -> AuditItem:
    """(12): ``det G = -sin^2(gamma)/cos(theta) - cos^2(gamma)/cos(theta) = -1/cos(theta)``."""
    samples = _attitudes()
    det_num = lambda s: np.linalg.det(kinematic_matrix(s["xi"]))  # noqa: E731
    printed = compare_sides(det_num, lambda s: -1.0 / np.cos(s["xi"][0]), samples)
    plus = compare_sides(det_num, lambda s: 1.0 / np.cos(s["xi"][0]), samples, rtol=1e-8)
    magnitude = compare_sides(lambda s: abs(det_num(s)), lambda s: 1.0 / abs(np.cos(s["xi"][0])), samples, rtol=1e-8)
    code = compare_sides(det_num, lambda s: kinematic_determinant(s["xi"]), samples, rtol=1e-8)
    ratios = np.array([det_num(s) * (-np.cos(s["xi"][0])) for s in samples])
    evidence = {
        "samples": len(samples),
        "sampling": "theta uniform in (-89.9, 89.9) deg (plus 0, 80, -85, 89, -89.9), psi, gamma uniform in (-pi, pi)",
        "vs_printed_minus_1_over_cos": printed,
        "vs_plus_1_over_cos": plus,
        "magnitude_1_over_abs_cos": magnitude,
        "vs_kinematic_determinant": code,
        "ratio_numeric_over_printed_min": float(ratios.min()),
        "ratio_numeric_over_printed_max": float(ratios.max()),
        "expansion": ("third column of (4) is (0, 0, 1): det G = G11 G22 - G12 G21 = cos^2(gamma)/cos(theta) "
                      "+ sin^2(gamma)/cos(theta) = +1/cos(theta); (12) has the sign of the G12 G21 term wrong "
                      "and an overall minus"),
    }
    ok = printed["equal"]
    evidence["rigorous"] = rigorous = exact_records("eq12")
    verdict = HOLDS if ok else FAILS
    return AuditItem(
        id="eq12",
        title="the determinant of $G$",
        claim=("(12): $det G = -sin^2 gamma slash cos theta - cos^2 gamma slash cos theta = -1 slash cos theta$ "
               "for $G$ of (4)."),
        method=("The determinant of $G$ of (4) (itself checked against the scalar equations of (1), item (1)–(4)) "
                f"computed numerically at {len(samples)} random attitudes ($theta$ uniform in "
                "$(-89.9°, 89.9°)$ plus 0°, 80°, −85°, 89°, −89.9°; $psi$, $gamma$ uniform in $(-pi, pi)$) and "
                "compared with the printed $-1 slash cos theta$, with $+1 slash cos theta$ and with "
                "$1 slash |cos theta|$ (relative tolerance $10^(-9)$, $10^(-8)$)."),
        verdict=verdict,
        evidence=evidence,
        grade=item_grade(verdict, rigorous, fallback="sampled"),
        summary=("The numerical determinant equals the printed $-1 slash cos theta$ at every sample." if ok else
                 "Wrong sign: $det G = +1 slash cos theta$ (the ratio numerical / printed is "
                 + (f"{num(ratios.min(), 12)} at every sample" if ratios.max() - ratios.min() < 1e-9 else
                    f"{num(ratios.min(), 12)} to {num(ratios.max(), 12)}")
                 + "); the magnitude $1 slash |cos theta|$ holds "
                 f"(largest relative difference {num(magnitude['max_rel_diff'], 2)})."),
        rows=(Row("attitudes sampled", num(len(samples))),
              Row("ratio $det G slash (-1 slash cos theta)$, least", num(float(ratios.min()), 12), "1 if (12) holds"),
              Row("ratio $det G slash (-1 slash cos theta)$, largest", num(float(ratios.max()), 12), "1 if (12) holds"),
              Row("largest relative difference to $+1 slash cos theta$", num(plus["max_rel_diff"], 2),
                  "round-off level $10^(-8)$"),
              Row("largest relative difference of $|det G|$ to $1 slash |cos theta|$", num(magnitude["max_rel_diff"], 2),
                  "round-off level $10^(-8)$"),
              exact_row(rigorous)),
    )


def _cond_G(theta: float) -> float:
    return float(np.linalg.cond(kinematic_matrix(np.array([theta, 0.3, 0.7]))))


def lemma2() -> AuditItem:
    """Lemma 2: G invertible for |theta| < theta_max (etc.); the proof claims det G < 0 there."""
    samples = _attitudes()
    # singular set: det(G^-1) = cos(theta) -> 0; root-find on the numeric determinant of the closed-form inverse
    f_inv = lambda th: float(np.linalg.det(kinematic_matrix_inverse(np.array([th, 0.4, -1.1]))))  # noqa: E731
    th_sing_pos = brentq(f_inv, np.radians(60.0), np.radians(120.0), xtol=1e-15)
    th_sing_neg = brentq(f_inv, np.radians(-120.0), np.radians(-60.0), xtol=1e-15)
    dets = np.array([np.linalg.det(kinematic_matrix(s["xi"])) for s in samples])
    inv_ok = compare_sides(lambda s: kinematic_matrix(s["xi"]) @ kinematic_matrix_inverse(s["xi"]),
                           lambda s: np.eye(3), samples, rtol=1e-9, atol=1e-9)
    # conditioning: independent of psi, gamma; equals (1 + |sin theta|)/cos theta = tan(pi/4 + |theta|/2)
    cond_formula = lambda th: (1.0 + abs(math.sin(th))) / math.cos(th)  # noqa: E731
    cond_check = compare_sides(lambda s: np.linalg.cond(kinematic_matrix(s["xi"])),
                               lambda s: cond_formula(s["xi"][0]), samples[:400], rtol=1e-6)
    cond_at = {f"{d:g} deg": {"cond": _cond_G(math.radians(d)), "1/cos": 1.0 / math.cos(math.radians(d)),
                              "sigma_max": float(np.linalg.norm(kinematic_matrix(np.array([math.radians(d), 0.3, 0.7])), 2))}
               for d in (0.0, 45.0, 80.0, 85.0, 89.0, 89.9)}
    theta_for_cond = {f"cond <= {c:g}": math.degrees(2.0 * math.atan(c) - math.pi / 2.0) for c in (10.0, 100.0, 1e3)}
    rigorous = exact_records("lemma2")
    det_negative_anywhere = bool(np.any(dets < 0))  # det < 0 only for |theta| > 90 deg (det_out)
    th_out = np.radians(np.array([90.5, 120.0, 179.0]))
    det_out = [float(np.linalg.det(kinematic_matrix(np.array([t, 0.0, 0.0])))) for t in th_out]
    evidence = {
        "region_invertible": "cos(theta) != 0, i.e. |theta| < 90 deg on the branch (-90, 90) deg; no condition on psi, gamma",
        "singular_theta_deg_rootfind": [math.degrees(th_sing_neg), math.degrees(th_sing_pos)],
        "singular_rootfind_error_rad": [th_sing_neg + math.pi / 2, th_sing_pos - math.pi / 2],
        "det_min_on_samples": float(dets.min()),
        "det_max_on_samples": float(dets.max()),
        "det_sign_on_abs_theta_lt_90": "positive (det G = 1/cos(theta) >= 1)",
        "det_at_theta_gt_90deg": dict(zip(["90.5", "120", "179"], det_out)),
        "rigorous": rigorous,
        "paper_claims_det_negative": True,
        "det_negative_on_samples": det_negative_anywhere,
        "G_times_inverse_is_identity": inv_ok,
        "cond_G": cond_at,
        "cond_formula": "(1 + |sin theta|)/cos theta = tan(pi/4 + |theta|/2) ~ 2/cos(theta) near 90 deg",
        "cond_formula_check": cond_check,
        "theta_max_deg_for_cond_bound": theta_for_cond,
    }
    deg = np.linspace(0.0, 89.9, 300)
    plot = Plot(
        panels=(Panel(
            curves=(Curve(tuple(deg), tuple(_cond_G(math.radians(d)) for d in deg), r"condition number of $G$"),
                    Curve(tuple(deg), tuple(1.0 / np.cos(np.radians(deg))), r"$|\det G| = 1/\cos\theta$", "--", "C1")),
            xlabel=r"pitch $|\theta|$ [deg]", ylabel="[1]", yscale="log", legend="upper left"),),
        caption=("The condition number of $G$ of (4) and $|det G|$ against the pitch $|theta|$ (neither depends on "
                 "$psi$ or $gamma$). Look at the right end: both grow without bound as $|theta| -> 90°$, the only "
                 "place where $G$ is singular."),
        height=1.9,
    )
    c80, c85, c89 = (cond_at[f"{d} deg"]["cond"] for d in ("80", "85", "89"))
    return AuditItem(
        id="lemma2",
        title="$G$ of (4) invertible",
        claim=("Lemma 2: there are $theta_max, psi_max, gamma_max > 0$ such that $G$ of (4) is invertible (the proof "
               "says $det G < 0$) whenever $|theta| < theta_max$, $|psi| < psi_max$, $|gamma| < gamma_max$."),
        method=("The determinant and condition number of $G$ at 2000 random attitudes; $G G^(-1) = I$ with the "
                "closed-form inverse; the singular set by Brent's method on $det G^(-1) = cos theta$; the condition "
                "number against its closed form $(1 + |sin theta|) slash cos theta$ and at 80°, 85°, 89°."),
        verdict=REGION,
        evidence=evidence,
        grade=item_grade(REGION, rigorous, fallback="sampled"),
        summary=(f"Invertible exactly where $cos theta != 0$ ($psi$, $gamma$ free); singular at $theta = "
                 f"{math.degrees(th_sing_pos):.9f}°$; condition number {num(c80, 3)}, {num(c85, 3)}, {num(c89, 4)} "
                 "at 80°, 85°, 89°. The proof's $det G < 0$ is false there: $det G = 1 slash cos theta > 0$."),
        region="pitch |θ| < 90°, roll and yaw free",
        headline=(f"G of (4) is invertible for pitch |θ| < 90° and singular at θ = {math.degrees(th_sing_pos):.6f}°; "
                  "its determinant is +1/cos θ > 0, not negative as the proof says."),
        rows=(Row("singular pitch found by root-finding", f"${math.degrees(th_sing_pos):.9f}°$", "90° (exact)"),
              Row("least $det G$ on the samples", num(float(dets.min()), 6), "the proof says $< 0$"),
              Row("condition number of $G$ at 80°, 85°, 89°", f"{num(c80, 3)}, {num(c85, 3)}, {num(c89, 4)}"),
              Row("largest error of an element of $G G^(-1) - I$", num(inv_ok["max_abs_diff"], 2),
                  "round-off level $10^(-9)$"),
              Row("pitch below which the condition number is $<= 100$",
                  f"${theta_for_cond['cond <= 100']:.2f}°$"),
              exact_row(rigorous)),
        plot=plot,
    )


# --------------------------------------------------------------------------- Lemma 3


def _l3_slack_scaled(x: np.ndarray) -> np.ndarray:
    """(RHS - LHS)/eps of (13) at ||xi|| = x eps: ``x^2/sqrt(x^2+1) + 1 - x``, cancellation-free."""
    x = np.asarray(x, dtype=float)
    q = np.sqrt(x * x + 1.0)
    return 1.0 - x / (q * (q + x))


def lemma3() -> AuditItem:
    """Lemma 3 / (13): ``||xi|| < xi'xi / sqrt(xi'xi + eps^2) + eps`` for every eps > 0 and xi."""
    # derivative of the scaled slack g(x) = x^2/q + 1 - x: g'(x) = x (x^2 + 2)/q^3 - 1; root x^4 + x^2 - 1 = 0
    gp = lambda x: x * (x * x + 2.0) / (x * x + 1.0) ** 1.5 - 1.0  # noqa: E731
    x_star = brentq(gp, 0.1, 5.0, xtol=1e-15)
    x_exact = math.sqrt((math.sqrt(5.0) - 1.0) / 2.0)
    g_min = float(_l3_slack_scaled(x_star))
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    g_exact = 1.0 - phi**-0.5 + phi**-1.5
    x_grid = np.concatenate([[0.0], np.logspace(-12, 12, 200_001)])
    g_grid = _l3_slack_scaled(x_grid)
    i = int(np.argmin(g_grid))
    # the unreduced inequality on random vectors of several dimensions and scales
    rng = _rng(20233)
    samples = []
    for n in (1, 2, 3, 6, 20):
        for _ in range(200):
            eps = float(10 ** rng.uniform(-3, 3))
            r = eps * float(10 ** rng.uniform(-4, 4))
            v = rng.normal(size=n)
            samples.append({"xi": r * v / np.linalg.norm(v), "eps": eps})
        v = rng.normal(size=n)
        samples.append({"xi": x_star * v / np.linalg.norm(v), "eps": 1.0})  # at the minimiser
        samples.append({"xi": np.zeros(n), "eps": 1.0})

    def margin(d):
        xi, eps = d["xi"], d["eps"]
        return (xi @ xi / math.sqrt(xi @ xi + eps**2) + eps - math.sqrt(xi @ xi)) / eps

    direct = check_inequality(margin, samples)
    # the proof's identity (14): [x'x + eps q]^2 - [||x|| q]^2 = 2 eps x'x q + eps^4, q = sqrt(x'x + eps^2)
    def lhs14(d):
        xi, eps = d["xi"], d["eps"]
        q = math.sqrt(xi @ xi + eps**2)
        return (xi @ xi + eps * q) ** 2 - (math.sqrt(xi @ xi) * q) ** 2

    def rhs14(d):
        xi, eps = d["xi"], d["eps"]
        q = math.sqrt(xi @ xi + eps**2)
        return 2 * eps * (xi @ xi) * q + eps**4

    small = [d for d in samples if 1e-2 < math.sqrt(d["xi"] @ d["xi"]) / d["eps"] < 1e2]
    eq14 = compare_sides(lhs14, rhs14, small, rtol=1e-8)
    holds = g_min > 0 and direct["holds"] and float(g_grid.min()) > 0
    rigorous = exact_records("lemma3") + [dict(r) for r in regions.lemma3_records()]
    evidence = {
        "rigorous": rigorous,
        "reduction": "both sides depend on xi only through r = ||xi||; with r = x eps the slack is eps g(x), "
                     "g(x) = x^2/sqrt(x^2+1) + 1 - x",
        "slack_at_r0_over_eps": float(_l3_slack_scaled(0.0)),
        "slack_limit_r_to_inf_over_eps": 1.0,
        "limit_derivation": "x^2/sqrt(x^2+1) = x - 1/(2x) + O(x^-3), so g(x) = 1 - 1/(2x) + ... -> 1 (slack -> eps)",
        "slack_at_r_1e12_eps_over_eps": float(_l3_slack_scaled(1e12)),
        "minimiser_x_star_rootfind": x_star,
        "minimiser_exact_sqrt((sqrt5-1)/2)": x_exact,
        "min_slack_over_eps": g_min,
        "min_slack_exact_1-phi^-1/2+phi^-3/2": g_exact,
        "grid_min_slack_over_eps": float(g_grid[i]),
        "grid_argmin_x": float(x_grid[i]),
        "direct_vectors": direct,
        "eq14_identity": eq14,
    }
    return AuditItem(
        id="lemma3",
        title="the norm bound of (13)",
        claim=("(13): for every $epsilon > 0$ and $xi in RR^n$, $norm(xi) < xi^T xi slash sqrt(xi^T xi + epsilon^2) "
               "+ epsilon$ (proved through (14), (15))."),
        method=("Both sides depend on $xi$ only through $r = norm(xi) = x epsilon$; the slack is $epsilon g(x)$ with "
                "$g(x) = x^2 slash sqrt(x^2 + 1) + 1 - x$, evaluated in the cancellation-free form "
                "$1 - x slash (q (q + x))$, $q = sqrt(x^2 + 1)$. Its minimum by Brent's method on $g'$ (the root of "
                "$x^4 + x^2 - 1$), on a logarithmic grid $x in [10^(-12), 10^12]$ plus $x = 0$, and the limit "
                "$x -> oo$ analytically; the unreduced (13) on 1010 random vectors ($n$ = 1 to 20, "
                "$epsilon in [10^(-3), 10^3]$); the identity (14) on both sides."),
        verdict=HOLDS if holds else FAILS,
        evidence=evidence,
        grade=item_grade(HOLDS if holds else FAILS, rigorous, fallback="sampled"),
        summary=(f"The slack is $epsilon g(norm(xi) slash epsilon) >= {g_min:.6f} epsilon$ (least at $norm(xi) = "
                 f"{x_star:.6f} epsilon$) and tends to $epsilon$ at 0 and at infinity; (14) is an identity."
                 if holds else "Violated: " + f"least slack {num(g_min, 4)} $epsilon$."),
        rows=(Row("least slack of (13), divided by $epsilon$", num(g_min, 9), "$> 0$ to hold"),
              Row("the same in closed form, $1 - phi^(-1 slash 2) + phi^(-3 slash 2)$", num(g_exact, 9),
                  "$phi$ the golden ratio"),
              Row("where: $norm(xi) slash epsilon$", num(x_star, 9), "$sqrt((sqrt(5) - 1) slash 2)$ = " + num(x_exact, 9)),
              Row("random vectors that violate (13)", num(direct["violations"]), f"0 of {direct['samples']}"),
              Row("largest relative difference of the two sides of (14)", num(eq14["max_rel_diff"], 2),
                  "round-off level $10^(-8)$"),
              exact_row(rigorous)),
    )


# --------------------------------------------------------------------------- Lemma 4


def lemma4_boundary() -> float:
    """Exact boundary (in units of eps) of the scalar (16): atanh(1/4), by brentq on 16 tanh^2 s - 1."""
    return float(brentq(lambda s: 16.0 * math.tanh(s) ** 2 - 1.0, 0.1, 1.0, xtol=1e-16, rtol=1e-15))


def _fib_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    th = np.pi * (1.0 + 5.0**0.5) * i
    return np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)


def _vector_min(r: float, starts: int = 24, seed: int = 20234) -> dict[str, Any]:
    """min over ||u|| = 1 of 16 sum tanh^2(r u_i) (eps = 1): direction grid + scipy refinement from many starts."""
    dirs = _fib_sphere(4000)
    vals = 16.0 * np.sum(np.tanh(r * dirs) ** 2, axis=1)
    rng = _rng(seed)
    best_val, best_u = float(vals.min()), dirs[int(np.argmin(vals))]
    cand = np.concatenate([dirs[np.argsort(vals)[:8]], rng.normal(size=(starts - 8, 3))])

    def f(v):
        u = v / np.linalg.norm(v)
        return 16.0 * float(np.sum(np.tanh(r * u) ** 2))

    for v0 in cand:
        res = minimize(f, v0, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 2000})
        if res.fun < best_val:
            best_val, best_u = float(res.fun), res.x / np.linalg.norm(res.x)
    return {"r_over_eps": r, "min_16_sum_tanh2": best_val, "argmin_direction": np.abs(best_u).tolist(),
            "axis_value_16_tanh2_r": 16.0 * math.tanh(r) ** 2,
            "diagonal_value": 48.0 * math.tanh(r / math.sqrt(3.0)) ** 2}


def lemma4(threshold: float = LEMMA4_THRESHOLD_PAPER, resolution: float = 1e-4) -> AuditItem:
    """Lemma 4 / (16): for ||x|| >= threshold * eps, ``1 - 16 tanh^2(x/eps) <= 0``.

    ``resolution`` is the last printed digit of the stated constant: when the
    constant is below the exact boundary by less than that (a truncated, not a
    wrong, constant) the verdict is "holds only on a region" with the exact
    region; a larger shortfall is "fails".
    """
    s0 = lemma4_boundary()
    s_exact = math.atanh(0.25)
    gap = s0 - threshold
    viol = 1.0 - 16.0 * math.tanh(threshold) ** 2  # > 0 means violated at ||x|| = threshold eps
    # scalar test at and next to the stated threshold and the exact boundary, for several eps
    offs = np.array([0.0, 1e-12, 1e-9, 1e-6, 1e-3])
    samples = []
    for eps in _EPS_LIST:
        for base in (threshold, s0):
            for o in np.concatenate([offs, -offs[1:]]):
                s = base * (1.0 + o)
                if s >= threshold:  # only points outside Omega_eps, where (16) is claimed
                    samples.append({"eps": eps, "x": s * eps, "x_over_eps": s})
        for s in np.linspace(threshold, 50.0, 2001):
            samples.append({"eps": eps, "x": -s * eps, "x_over_eps": -s})
    # tol 1e-12: round-off of tanh at the boundary point itself (16 tanh^2(s0) - 1 = -2e-16)
    claimed = check_inequality(lambda d: 16.0 * math.tanh(d["x"] / d["eps"]) ** 2 - 1.0, samples, tol=1e-12)
    exact_region = check_inequality(lambda d: 16.0 * math.tanh(d["x"] / d["eps"]) ** 2 - 1.0,
                                    [d for d in samples if abs(d["x_over_eps"]) >= s0], tol=1e-12)
    # vector form used in (50)-(52), (67), (69): 1 - 16 Tanh(x/eps)' Tanh(x/eps) <= 0 for ||x|| >= threshold eps
    vec = {"at_threshold": _vector_min(threshold), "at_exact_boundary": _vector_min(s0),
           "just_above_exact": _vector_min(s0 * (1 + 1e-6)), "at_0.3": _vector_min(0.3)}
    # q -> tanh^2(sqrt q) is concave (its derivative tanh(s) sech^2(s)/s decreases in s), so the minimum of
    # sum_i tanh^2(x_i) on the sphere sum x_i^2 = r^2 is at a vertex of the simplex in q = x^2: an axis.
    vec_boundary = s0
    vec_vs_axis = max(abs(v["min_16_sum_tanh2"] - v["axis_value_16_tanh2_r"]) for v in vec.values())
    vec_viol = 1.0 - vec["at_threshold"]["min_16_sum_tanh2"]
    diag_boundary = math.sqrt(3.0) * math.atanh(1.0 / math.sqrt(48.0))
    evidence = {
        "threshold_stated_over_eps": threshold,
        "exact_boundary_over_eps_rootfind": s0,
        "exact_boundary_atanh_quarter": s_exact,
        "gap_exact_minus_stated": gap,
        "violation_at_threshold_1_minus_16tanh2": viol,
        "claimed_region_samples": claimed,
        "exact_region_samples": exact_region,
        "vector_form": vec,
        "vector_boundary_over_eps": vec_boundary,
        "vector_boundary_argument": ("q -> tanh^2(sqrt(q)) is concave, so min over ||x|| = r of sum tanh^2(x_i/eps) "
                                     "is attained on a coordinate axis (confirmed by the multi-start search): the "
                                     "vector boundary equals the scalar one"),
        "vector_min_minus_axis_value_max_abs": vec_vs_axis,
        "vector_violation_at_threshold": vec_viol,
        "diagonal_direction_boundary_over_eps": diag_boundary,
        "resolution_of_stated_constant": resolution,
        "rigorous": [dict(r) for r in regions.lemma4_records(float(threshold))],
    }
    region_text = f"$norm(x) >= epsilon \"artanh\"(1 slash 4) = {s0:.12f} epsilon$"
    region = ""
    if gap <= 0.0 and claimed["holds"]:
        verdict = HOLDS
        summary = (f"The stated ${threshold:g} epsilon$ is at or above the exact boundary "
                   f"$epsilon \"artanh\"(1 slash 4) = {s0:.9f} epsilon$.")
    elif gap < resolution:
        verdict = REGION
        region = f"‖x‖ ≥ ε artanh(1/4) = {s0:.9f} ε"
        summary = (f"Holds for {region_text}; the stated ${threshold:g} epsilon$ is {num(gap, 4)} $epsilon$ below "
                   f"it (a truncated constant): at $norm(x) = {threshold:g} epsilon$, $1 - 16 tanh^2 = $ {num(viol, 4)} "
                   "$> 0$, and the same for the vector form.")
    else:
        verdict = FAILS
        summary = (f"At $norm(x) = {threshold:g} epsilon$, $1 - 16 tanh^2 =$ {num(viol, 4)} $> 0$; the inequality "
                   f"needs {region_text}.")
    if verdict != HOLDS:
        evidence["counterexample"] = {"eps": 1.0, "x": threshold, "value_1_minus_16tanh2": viol}
    enc = evidence["rigorous"][0]["enclosure"]
    return AuditItem(
        id="lemma4",
        title="the $tanh$ inequality outside $Omega_epsilon$",
        claim=(f"Lemma 4, (16): for every $epsilon > 0$ and $x$ outside $Omega_epsilon = {{norm(x) < {threshold:g} "
               "epsilon}$, $1 - 16 tanh^2(x slash epsilon) <= 0$ (used with $\"Tanh\"(e_2 slash epsilon_rho)^T "
               "\"Tanh\"(e_2 slash epsilon_rho)$, $e_2 in RR^3$, in (50)–(52) and (69))."),
        method=("Scalar: the exact boundary by Brent's method on $16 tanh^2 s - 1$ (against $\"artanh\"(1 slash 4)$); "
                "(16) at the stated threshold, at the exact boundary and at relative offsets $10^(-12)$ to $10^(-3)$ "
                "around both, and for $|x|$ up to $50 epsilon$, for $epsilon in {10^(-3), 0.1, 1, 10, 10^3}$. Vector "
                "($RR^3$): the least $16 sum_i tanh^2(x_i slash epsilon)$ over the sphere $norm(x) = r$ from a "
                "4000-direction grid and Nelder–Mead from 24 starts, at the threshold and at and just above the exact "
                "boundary; a concavity argument shows the least value is on a coordinate axis. Rigorously: the "
                "boundary enclosed by interval Newton (arb), the stated constant (an exact decimal) evaluated at 256 "
                "bits, (16) certified by interval branch-and-bound beyond the boundary up to $50 epsilon$ "
                "(monotone beyond), the vector form on the whole exact region by the concavity argument (its three "
                "derivative identities checked with sympy) and, independently, on the whole sphere of radius $1.001$ "
                "times the boundary by interval branch-and-bound."),
        verdict=verdict,
        evidence=evidence,
        summary=summary,
        region=region,
        grade=item_grade(verdict, evidence["rigorous"], fallback="sampled"),
        rows=(Row("stated threshold, divided by $epsilon$", num(threshold, 6), "the paper, Lemma 4"),
              Row("exact boundary $\"artanh\"(1 slash 4)$, divided by $epsilon$", num(s0, 12),
                  "the stated value must be $>=$ it"),
              Row("shortfall of the stated constant", num(gap, 4), f"last printed digit: {num(resolution, 1)}"),
              Row("$1 - 16 tanh^2$ at the stated threshold", num(viol, 4), "$<= 0$ to hold"),
              Row("vector form: $1 - 16 sum_i tanh^2$ at the stated threshold, worst direction", num(vec_viol, 4),
                  "$<= 0$ to hold"),
              Row("samples outside the exact boundary that violate (16)", num(exact_region["violations"]),
                  f"0 of {exact_region['samples']}"),
              Row("exact boundary enclosed by interval Newton", f"$[{enc['lo']:.15f}, {enc['hi']:.15f}]$",
                  "radius " + num(enc["radius"], 2)),
              exact_row(evidence["rigorous"])),
    )


# --------------------------------------------------------------------------- Lemma 5


def lemma5() -> AuditItem:
    """Lemma 5 (Barbalat): not numerically checkable; the use in the proof of Theorem 1 is examined."""
    t = np.linspace(0.0, 2000.0 * np.pi, 400_001)
    e0, e1 = np.sin(t), np.cos(t)
    tail = t > 1000.0 * np.pi
    evidence = {
        "reason": ("the statement is about limits as t -> infinity and uniform continuity on [0, inf): properties of "
                   "an infinite horizon that no finite computation decides"),
        "status": ("a standard, true result (Barbalat's lemma; Lavretsky & Wise, Robust and Adaptive Control, 2013, "
                   "as the paper cites) when its hypotheses hold: f continuously differentiable, lim f(t) exists "
                   "and is finite, f' uniformly continuous => f'(t) -> 0"),
        "use_in_proof": ("end of the proof of Theorem 1: 'due to the boundedness of e0(t), according to Lemma 5, "
                         "lim e1(t) = 0', with e0 = int_0^t e1 (27), so f = e0, f' = e1"),
        "gap": ("Lemma 5 needs lim e0(t) to exist; boundedness of e0 does not give it, and the proof shows only that "
                "V converges to the set Omega_f cap Omega_rho (ultimate boundedness), which gives neither the limit of "
                "e0 nor e1 -> 0. The step 'e0 bounded => e1 -> 0' does not follow from Lemma 5 as stated (it would "
                "also need e1' bounded for uniform continuity)."),
        "counterexample_to_step": {
            "e0": "sin t (bounded, |e0| <= 1)", "e1": "cos t (= e0', uniformly continuous: Lipschitz constant 1)",
            "max_abs_e0": float(np.max(np.abs(e0))), "max_abs_e1_on_t_gt_1000pi": float(np.max(np.abs(e1[tail]))),
            "conclusion": "e1 does not tend to 0, so boundedness of e0 (with e1 uniformly continuous) is not enough",
        },
    }
    return AuditItem(
        id="lemma5",
        title="Barbalat's lemma and its use",
        claim=("Lemma 5: $f$ continuously differentiable on $[0, oo)$, $lim_(t -> oo) f(t)$ exists and is finite, "
               "$dot(f)$ uniformly continuous $=> lim_(t -> oo) dot(f)(t) = 0$; used to conclude $e_1 -> 0$ from "
               "the boundedness of $e_0$."),
        method=("No check is possible for the lemma itself (limits and uniform continuity on an infinite horizon); its "
                "hypotheses are compared with what the proof of Theorem 1 supplies, and the step is tested on "
                "$e_0 = sin t$, $e_1 = dot(e)_0 = cos t$ over $t in [0, 2000 pi]$."),
        verdict=UNCHECKABLE,
        evidence=evidence,
        grade="not_checkable",
        summary=("Not checkable (limits, uniform continuity); true as Barbalat's lemma, but the proof applies it "
                 "with only $e_0$ bounded, which does not give $e_1 -> 0$: $e_0 = sin t$ is bounded and "
                 "$e_1 = cos t$ does not tend to 0."),
        headline=("Barbalat's lemma itself is true but not numerically checkable; the proof applies it with e₀ only "
                  "bounded, which does not give e₁ → 0 (e₀ = sin t, e₁ = cos t: |e₁| keeps reaching 1)."),
        rows=(Row("hypothesis the proof supplies", "$e_0$ bounded", "needs $lim e_0$ to exist"),
              Row("counterexample: largest $|e_0|$ for $e_0 = sin t$", num(evidence["counterexample_to_step"]["max_abs_e0"], 4),
                  "bounded"),
              Row("largest $|e_1|$, $e_1 = cos t$, for $t > 1000 pi$", num(
                  evidence["counterexample_to_step"]["max_abs_e1_on_t_gt_1000pi"], 4), "0 if $e_1 -> 0$")),
    )


def _with_paper_constants(fn):
    """A zero-argument runner of ``fn`` with the paper's constants (callers that pass a scenario to any
    function with parameters must not feed it to ``kappa``/``threshold``)."""

    def run() -> AuditItem:
        return fn()

    run.__name__ = run.__qualname__ = fn.__name__
    run.__doc__ = fn.__doc__
    return run


#: The checks of this module in paper order, each callable with no argument.
LEMMA_CHECKS = [_with_paper_constants(f) for f in (lemma1, lemma2, eq12, lemma3, lemma4, lemma5)]


def lemma_items() -> list[AuditItem]:
    """All items of this module, in paper order."""
    return [fn() for fn in LEMMA_CHECKS]
