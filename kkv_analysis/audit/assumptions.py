"""Audit items for the model (1)-(8) and Assumptions 1-3, eqs (9), (10), for the functions of Sec. 4.

* :func:`assumption1` -- a bound d-bar on the disturbance d0(t) of Sec. 4 (and d = J^-1 d0);
* :func:`assumption2` -- Delta G constant;
* :func:`assumption3` -- (9) the bound on chi, (10) exponential ISpS of the eta dynamics, with the region;
* :func:`eq1_4_kinematics` (id ``eq1-4``) -- G of (4) against the scalar kinematic equations of (1);
* :func:`eq5_gyroscopic` (id ``eq5``) -- f of (5) against the Euler equations of (1);
* :func:`eq6_8_plant` (id ``eq6-8``) -- the simulated plant against (6)-(8) written out;
* :func:`sec4_actuator` (id ``sec4-actuator``) -- g(u) = u tanh u against what (60), (61) need;
* :func:`model_consistency` (id ``eq1-8``) -- the four model items rolled into one.

The checks use the functions the plant actually simulates
(:func:`~kkv_analysis.blocks.plant.disturbance_torque`,
:func:`~kkv_analysis.blocks.plant.coupled_uncertainty`, the eta dynamics of
:func:`~kkv_analysis.blocks.plant.plant_rhs`) with the parameters of a
:class:`~kkv_analysis.scenario.Scenario` (default: Sec. 4's values).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize, minimize_scalar

from ..blocks.actuator import ActuatorParams, actuator_map, actuator_slope, slope_bounds
from ..blocks.kinematics import gyroscopic_euler, gyroscopic_paper, kinematic_matrix
from ..blocks.plant import (
    PLANT_INPUT_LAYOUT,
    PLANT_STATE_LAYOUT,
    PlantParams,
    coupled_uncertainty,
    disturbance_torque,
    plant_state,
    plant_update,
)
from . import regions
from .exact import exact_records, exact_row, item_grade, record
from .items import (
    FAILS,
    HOLDS,
    REGION,
    AuditItem,
    Curve,
    Panel,
    Plot,
    Row,
    check_inequality,
    compare_sides,
    identity_rows,
    num,
    reference,
)

_P_XI, _P_OMEGA = PLANT_STATE_LAYOUT.slice("xi"), PLANT_STATE_LAYOUT.slice("omega")
_P_ETA = PLANT_STATE_LAYOUT.start("eta")

__all__ = [
    "SEC4_DISTURBANCE",
    "disturbance_sup",
    "assumption1",
    "assumption2",
    "assumption3",
    "eq1_4_kinematics",
    "eq5_gyroscopic",
    "eq6_8_plant",
    "sec4_actuator",
    "model_consistency",
    "assumption_items",
    "ASSUMPTION_CHECKS",
]

# Sec. 4: d0(t) = [0.02 + 0.04 sin(6.28 t/5), 0.03 + 0.03 sin(6.28 t/5), 0.04 + 0.02 sin(6.28 t/5)] N m, J = diag(1, .5, .2)
SEC4_DISTURBANCE = {
    "bias": (0.02, 0.03, 0.04),
    "amplitude": (0.04, 0.03, 0.02),
    "frequency": 6.28 / 5.0,
    "phase": (0.0, 0.0, 0.0),
    "scale": 1.0,
    "inertia": (1.0, 0.5, 0.2),
}
_SQ3 = math.sqrt(3.0)


def _plant(scenario) -> PlantParams:
    return PlantParams() if scenario is None else scenario.plant


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


# --------------------------------------------------------------------------- Assumption 1


def disturbance_sup(bias, amplitude, frequency, phase, scale=1.0, weight=(1.0, 1.0, 1.0)) -> dict[str, Any]:
    """sup_t ||W s (bias + amplitude sin(w t + phase))|| (W = diag(weight)): grid over one period + local refinement.

    Also returns the per-axis upper bound ``||W s (|bias| + |amplitude|)||`` and, when all phases are equal,
    the analytic value ``max(||W s (b + a)||, ||W s (b - a)||)`` (the squared norm is convex in sin).
    """
    b = scale * np.asarray(bias, float) * np.asarray(weight, float)
    a = scale * np.asarray(amplitude, float) * np.asarray(weight, float)
    ph = np.asarray(phase, float)
    per_axis = float(np.linalg.norm(np.abs(b) + np.abs(a)))
    if frequency == 0.0:
        v = b + a * np.sin(ph)
        return {"sup_norm": float(np.linalg.norm(v)), "t_at_sup": 0.0, "per_axis_bound": per_axis,
                "constant": True}
    n2 = lambda th: float(np.sum((b + a * np.sin(th + ph)) ** 2))  # noqa: E731
    th = np.linspace(0.0, 2.0 * np.pi, 100_001)
    vals = np.sum((b[:, None] + a[:, None] * np.sin(th[None, :] + ph[:, None])) ** 2, axis=0)
    i = int(np.argmax(vals))
    h = th[1] - th[0]
    res = minimize_scalar(lambda x: -n2(x), bounds=(th[i] - h, th[i] + h), method="bounded",
                          options={"xatol": 1e-13})
    th_star = float(res.x) if -res.fun >= vals[i] else float(th[i])
    sup = math.sqrt(max(-res.fun, vals[i]))
    out = {"sup_norm": sup, "t_at_sup": float((th_star % (2 * np.pi)) / frequency),
           "period": float(2 * np.pi / frequency), "grid_sup_norm": float(math.sqrt(vals[i])),
           "per_axis_bound": per_axis, "inf_norm": float(math.sqrt(vals.min())), "constant": False}
    if np.allclose(ph, ph[0]):
        out["analytic_equal_phase"] = float(max(np.linalg.norm(b + a), np.linalg.norm(b - a)))
    return out


def _lumped_bound(p: PlantParams, xi_norm: float, omega_norm: float, eta_abs: float) -> dict[str, Any]:
    """Upper bounds of the state-dependent parts of what the observer estimates, on a given state set."""
    chi = abs(p.chi_xi_gain) * xi_norm + abs(p.chi_eta_gain) * eta_abs * (xi_norm + omega_norm)
    dh = np.linalg.norm(np.asarray(p.delta_h_omega), 2) * omega_norm + np.linalg.norm(np.asarray(p.delta_h_xi), 2) * xi_norm
    J = np.asarray(p.inertia) * np.asarray(p.inertia_scale)
    jz, jy, jx = J
    # |wi wj| <= ||w||^2 / 2; h_euler = J^-1 f_euler; the paper's (5) is -f, so the mismatch is 2 h_euler
    h_bound = float(np.linalg.norm([abs(jx - jy) / jz, abs(jz - jx) / jy, abs(jy - jz) / jx]) * omega_norm**2 / 2)
    return {"chi": float(chi), "delta_h": float(dh), "model_sign_mismatch_2h_if_observer_uses_(5)": 2 * h_bound}


def assumption1(scenario=None, *, xi_norm_max: float | None = None, omega_norm_max: float = _SQ3) -> AuditItem:
    """Assumption 1: there is d-bar with ||d(t)|| <= d-bar for all t >= 0 (d = J^-1 d0 of (6))."""
    p = _plant(scenario)
    s4 = SEC4_DISTURBANCE
    paper_torque = disturbance_sup(s4["bias"], s4["amplitude"], s4["frequency"], s4["phase"], s4["scale"])
    paper_accel = disturbance_sup(s4["bias"], s4["amplitude"], s4["frequency"], s4["phase"], s4["scale"],
                                  weight=1.0 / np.asarray(s4["inertia"]))
    J_true = np.asarray(p.inertia) * np.asarray(p.inertia_scale)
    sc_torque = disturbance_sup(p.disturbance_bias, p.disturbance_amplitude, p.disturbance_frequency,
                                p.disturbance_phase, p.disturbance_scale)
    sc_accel = disturbance_sup(p.disturbance_bias, p.disturbance_amplitude, p.disturbance_frequency,
                               p.disturbance_phase, p.disturbance_scale, weight=1.0 / J_true)
    # the simulated function itself, sampled, never exceeds the computed sup
    period = 2 * np.pi / p.disturbance_frequency if p.disturbance_frequency > 0 else 1.0
    ts = np.linspace(0.0, 3.0 * period, 3001)
    sampled = check_inequality(lambda d: sc_torque["sup_norm"] * (1 + 1e-12) - np.linalg.norm(disturbance_torque(d["t"], p)),
                               [{"t": float(t)} for t in ts])
    # state-dependent parts (not covered by Assumption 1): bounded only on bounded state sets
    xi_n = math.radians(12.0) * _SQ3 if xi_norm_max is None else xi_norm_max
    c_max = abs(p.eta_xi_gain) * (xi_n**2 / 3) ** 1.5 + abs(p.eta_omega_gain) * (omega_norm_max**2 / 3) ** 1.5
    eta_abs = c_max / p.eta_decay  # |eta| <= max(|eta0|, sup|c|/a), eta0 = 0 in Sec. 4
    lumped = _lumped_bound(p, xi_n, omega_norm_max, eta_abs)
    rigorous = (regions.assumption1_records(s4["bias"], s4["amplitude"], s4["frequency"], s4["phase"], s4["scale"],
                                            (1.0, 1.0, 1.0), paper_torque["sup_norm"], "Sec. 4, d0")
                + regions.assumption1_records(s4["bias"], s4["amplitude"], s4["frequency"], s4["phase"], s4["scale"],
                                              1.0 / np.asarray(s4["inertia"]), paper_accel["sup_norm"],
                                              "Sec. 4, J^-1 d0")
                + regions.assumption1_records(p.disturbance_bias, p.disturbance_amplitude, p.disturbance_frequency,
                                              p.disturbance_phase, p.disturbance_scale, 1.0 / J_true,
                                              sc_accel["sup_norm"], "audited scenario, J^-1 d0"))
    evidence = {
        "rigorous": rigorous,
        "paper_sec4_d0_torque": paper_torque,
        "paper_sec4_d_accel_J^-1_d0": paper_accel,
        "scenario_d0_torque": sc_torque,
        "scenario_d_accel_J_true^-1_d0": sc_accel,
        "scenario_sampled_disturbance_torque": sampled,
        "d_bar": sc_accel["sup_norm"],
        "d0_bar": sc_torque["sup_norm"],
        "lumped_disturbance_note": (
            "what the observer (46) estimates is d plus every unmodelled term: chi, Delta h, the inertia error times "
            "(f + g(u)), and 2h if the observer uses the sign of (5); these depend on the state (and on u) and are "
            "bounded only on bounded state sets, not by a constant given in advance. Bounds of the state-dependent "
            "parts on ||xi|| <= xi_norm, ||omega|| <= omega_norm, |eta| <= sup|c|/a_eta:"),
        "lumped_region": {"xi_norm": xi_n, "omega_norm": omega_norm_max, "eta_abs": eta_abs},
        "lumped_state_dependent_bounds": lumped,
    }
    return AuditItem(
        id="assumption1",
        title="the disturbance is bounded",
        claim="Assumption 1: there is a constant $overline(d)$ with $norm(d(t)) <= overline(d)$ for all $t >= 0$.",
        method=("The supremum over one period of $norm(d_0(t))$ and of $norm(J^(-1) d_0(t))$ for the disturbance "
                "$d_0 = s (b + a sin(w t + phi))$ of Sec. 4 (per axis): a grid of 100 001 phases with a bounded local "
                "refinement, against the analytic value for equal phases and the per-axis bound $norm(|b| + |a|)$; "
                "for Sec. 4's values and for the audited scenario's; the simulated disturbance torque sampled over "
                "three periods. The state-dependent parts of the lumped disturbance the observer estimates are "
                "bounded on the simulation box (in the JSON). Rigorously: $norm(d(t))^2 <= overline(d)^2 (1 + "
                "10^(-9))^2$ certified by interval branch-and-bound over one period of the phase."),
        verdict=HOLDS,
        evidence=evidence,
        grade=item_grade(HOLDS, rigorous, fallback="sampled"),
        summary=(f"Bounded: for Sec. 4's $d_0$, $sup norm(d_0) = {paper_torque['sup_norm']:.6f} \"N m\"$ "
                 f"($= 0.06 sqrt(3)$) and $sup norm(J^(-1) d_0) = {paper_accel['sup_norm']:.6f} \"rad/s\"^2$; the "
                 f"audited scenario's $overline(d) = {sc_accel['sup_norm']:.6f} \"rad/s\"^2$."),
        headline=(f"The Sec. 4 disturbance is bounded: sup ‖J⁻¹d₀‖ = {paper_accel['sup_norm']:.4f} rad/s² "
                  f"(sup ‖d₀‖ = {paper_torque['sup_norm']:.4f} N m)."),
        rows=(Row("Sec. 4: $sup_t norm(d_0(t))$", num(paper_torque["sup_norm"], 6, "N m"),
                  "$0.06 sqrt(3) = $" + num(0.06 * _SQ3, 6, "N m")),
              Row("Sec. 4: $overline(d) = sup_t norm(J^(-1) d_0(t))$", num(paper_accel["sup_norm"], 6, "rad/s²")),
              Row("audited scenario: $overline(d)$", num(sc_accel["sup_norm"], 6, "rad/s²")),
              Row("samples of the simulated torque above its supremum", num(sampled["violations"]),
                  f"0 of {sampled['samples']}"),
              Row("state-dependent part $chi$ on the simulation box, bound", num(lumped["chi"], 4, "rad/s²"),
                  "not covered by Assumption 1"),
              exact_row(rigorous)),
    )


# --------------------------------------------------------------------------- Assumption 2


def assumption2(scenario=None) -> AuditItem:
    """Assumption 2: d(Delta G)/dt = 0 (the paper: ~ 0 near the equilibrium)."""
    p = _plant(scenario)
    dG = np.asarray(p.delta_G, float)
    rigorous = [record("Delta G is constant in the simulated plant", "every t and state",
                       "by construction (exact, no computation): PlantParams.delta_G is a constant matrix of a frozen "
                       "parameter set, added to G(xi) in the plant's right-hand side with no time or state argument",
                       "proven")]
    return AuditItem(
        id="assumption2",
        title="the uncertainty $Delta G$ is constant",
        claim=("Assumption 2: near the equilibrium the uncertain part $Delta G$ of $G$ is unchanged, "
               "$dot(Delta G) approx 0$."),
        method=("By construction of the simulated plant: $Delta G$ is a constant matrix of the plant's parameters, "
                "added to $G(xi)$ in $dot(xi) = (G + Delta G) omega$; it has no time or state argument."),
        verdict=HOLDS,
        grade="proven",
        evidence={
            "rigorous": rigorous,
            "delta_G": dG.tolist(),
            "frobenius_norm": float(np.linalg.norm(dG)),
            "d_delta_G_dt": 0.0,
            "note": ("exact in our plant (dDelta G/dt = 0); the paper only claims ~ 0 near the equilibrium, while the "
                     "adaptive law (32) and (67) treat Delta G as constant. A Delta G that varied with the state "
                     "would add -Delta G' terms the proof does not contain."),
        },
        summary=(f"Holds by construction: $Delta G$ is constant ($norm(Delta G)_F = {np.linalg.norm(dG):.4g}$); the "
                 "paper claims only $dot(Delta G) approx 0$, while the adaptive law (32) and (67) treat it as "
                 "exactly constant."),
        headline=(f"Holds in the simulated plant by construction (ΔG constant, ‖ΔG‖_F = {np.linalg.norm(dG):.4g}); "
                  "a ΔG varying with the state would add terms the proof does not contain."),
        rows=(Row("$norm(Delta G)_F$ of the audited scenario", num(float(np.linalg.norm(dG)), 4)),
              Row("how $Delta G$ enters the plant", "$dot(xi) = (G + Delta G) omega$", "a constant matrix"),
              Row("$norm(dot(Delta G))_F$ in the simulated plant", num(0.0, unit="1/s"), "the paper: $approx 0$")),
    )


# --------------------------------------------------------------------------- Assumption 3


def _c_eta(xi: np.ndarray, omega: np.ndarray, b_xi: float, b_w: float) -> float:
    """The forcing of eta' = -a eta + c: c = b_xi theta psi gamma + b_w wz wy wx (Sec. 4)."""
    return b_xi * xi[0] * xi[1] * xi[2] + b_w * omega[0] * omega[1] * omega[2]


def _eq9(p: PlantParams, delta: float) -> dict[str, Any]:
    cx, ce = abs(p.chi_xi_gain), abs(p.chi_eta_gain)

    def phi1(xi, om):
        return cx * math.sqrt(xi @ xi + delta**2) + ce * float((xi + om) @ (xi + om)) / 2.0

    def phi2(eta):
        return ce * eta * eta / 2.0

    rng = _rng(20301)
    samples = []
    for _ in range(3000):
        xi = rng.normal(size=3) * 10 ** rng.uniform(-3, 2)
        om = rng.normal(size=3) * 10 ** rng.uniform(-3, 2)
        eta = float(rng.normal() * 10 ** rng.uniform(-3, 2))
        samples.append({"t": float(rng.uniform(0, 100)), "xi": xi, "omega": om, "eta": eta})
    # tight cases: |sin(w t)| = 1, xi, omega, chi aligned and |eta| = ||xi + omega|| (Young with equality)
    t_peak = (math.pi / 2) / p.chi_frequency if p.chi_frequency > 0 else 0.0
    for k in range(200):
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        r = 10 ** rng.uniform(-3, 2)
        xi, om = r * v, r * v * rng.uniform(0, 2)
        eta = float(np.linalg.norm(xi + om)) * np.sign(p.chi_xi_gain * p.chi_eta_gain or 1.0)
        samples.append({"t": t_peak, "xi": xi, "omega": om, "eta": eta})

    def margin(d):
        chi = coupled_uncertainty(d["t"], d["xi"], d["omega"], d["eta"], p)
        return phi1(d["xi"], d["omega"]) + phi2(d["eta"]) - float(np.linalg.norm(chi))

    res = check_inequality(margin, samples)
    return {"phi1": f"|c_xi| sqrt(xi'xi + delta^2) + |c_eta| ||xi + omega||^2 / 2, delta = {delta:g}",
            "phi2": "|c_eta| eta^2 / 2",
            "derivation": ("||chi|| <= |c_xi| |sin(w t)| ||xi|| + |c_eta| |eta| ||xi + omega|| and "
                           "|eta| ||xi + omega|| <= (eta^2 + ||xi + omega||^2)/2 (Young); both functions are smooth "
                           "and non-negative; read componentwise, |chi_i| <= ||chi|| gives the same bound"),
            "c_xi": p.chi_xi_gain, "c_eta": p.chi_eta_gain, "samples": res, "holds": res["holds"],
            "note": "chi of Sec. 4 depends on t through sin(w t) as well; |sin| <= 1 removes it"}


def _first_crossing(fun) -> float:
    """The s > 0 where a function with fun(0) <= 0 that decreases, then increases to +inf, becomes positive."""
    hi = 1.0
    while fun(hi) <= 0:
        hi *= 2.0
    lo = hi
    while fun(lo) > 0 and lo > 1e-300:
        lo /= 2.0
    if fun(lo) > 0:
        return 0.0
    return float(brentq(fun, lo, hi, xtol=1e-15, rtol=1e-15))


def _eq10_region(a: float, bx: float, bw: float, gamma1: float, gamma2: float) -> dict[str, Any]:
    """Where (10) holds for V_eta = eta^2/2: the set c(xi, omega)^2 <= K (rho + gamma2), K = 4a - 2 gamma1."""
    K = 4.0 * a - 2.0 * gamma1
    bmax = max(abs(bx), abs(bw))
    c_unit = bmax * 3.0**-1.5  # max of |c| on the unit sphere of (xi, omega) in R^6 (AM-GM + convexity)
    # numeric confirmation of c_unit
    rng = _rng(20302)
    U = rng.normal(size=(20000, 6))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    cu = np.abs(bx * U[:, 0] * U[:, 1] * U[:, 2] + bw * U[:, 3] * U[:, 4] * U[:, 5])
    best = float(cu.max())
    for v0 in U[np.argsort(-cu)[:6]]:
        r = minimize(lambda v: -abs(_c_eta(v[:3] / np.linalg.norm(v), v[3:] / np.linalg.norm(v), bx, bw)), v0,
                     method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000})
        best = max(best, -float(r.fun))

    def ball_radius(Kv, g2):
        if c_unit == 0:
            return math.inf
        if g2 == 0:
            return (Kv / c_unit**2) ** 0.25
        f = lambda r: c_unit**2 * r**6 - Kv * (r * r + g2)  # noqa: E731
        hi = 1.0
        while f(hi) < 0:
            hi *= 2.0
        return brentq(f, 0.0 if f(0.0) < 0 else 1e-300, hi, xtol=1e-14)

    R = ball_radius(K, gamma2)

    # exact reduction to the norms (s1, s2) = (||xi||, ||omega||): max |c| with those norms is C(s1, s2)
    def F(s1, s2):
        C = abs(bx) * (s1 * s1 / 3) ** 1.5 + abs(bw) * (s2 * s2 / 3) ** 1.5
        return C * C - K * (s1 * s1 + s2 * s2 + gamma2)

    def omega_max(s1):
        """Largest ||omega|| with F(s1, s) <= 0 on [0, it]; -1 if none (F(s1, .) decreases, then increases)."""
        if F(s1, 0.0) > 0:
            return -1.0
        return math.inf if bw == 0 else _first_crossing(lambda s: F(s1, s))

    xi_alone = math.inf if bx == 0 else _first_crossing(lambda s: F(s, 0.0))
    curve = {f"{s1:g}": omega_max(s1) for s1 in (0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0) if s1 < xi_alone}
    return {"K_4a_minus_2gamma1": K, "c_max_on_unit_sphere_analytic": c_unit, "c_max_on_unit_sphere_numeric": best,
            "joint_ball_radius": R, "xi_norm_limit_at_omega_0": xi_alone, "omega_norm_max_vs_xi_norm": curve,
            "_F": F, "_omega_max": omega_max, "_ball": ball_radius}


def assumption3(scenario=None, *, gamma1: float | None = None, gamma2: float = 0.0, delta: float = 1e-3,
                xi_box_deg: float = 12.0, omega_box: float = 1.0) -> AuditItem:
    """Assumption 3: (9) ||chi|| <= phi1(xi, omega) + phi2(eta) and (10) exponential ISpS of eta, Sec. 4 functions.

    (10) is checked with V_eta = eta^2/2 (alpha1 = alpha2 = s^2/2, class K-infinity) and the paper's rho =
    xi'xi + omega'omega; ``gamma1`` (default a_eta) and ``gamma2`` are the constants of (10). The region
    reported is where the inequality holds for every eta; ``xi_box_deg``/``omega_box`` give a simulation-sized
    box |xi_i| <= xi_box_deg, |omega_i| <= omega_box whose inclusion is reported.
    """
    p = _plant(scenario)
    a, bx, bw = p.eta_decay, p.eta_xi_gain, p.eta_omega_gain
    g1 = a if gamma1 is None else float(gamma1)
    eq9 = _eq9(p, delta)
    ev10: dict[str, Any] = {"a_eta": a, "b_xi": bx, "b_w": bw, "gamma1": g1, "gamma2": gamma2,
                            "V_eta": "eta^2/2", "rho": "xi'xi + omega'omega"}
    ev10["reduction"] = ("dV/deta * f_eta = -a eta^2 + eta c, c = b_xi theta psi gamma + b_w wx wy wz; the maximum over "
                         "eta of LHS - RHS is c^2/(4(a - gamma1/2)) - rho - gamma2 (a > gamma1/2), so (10) holds at "
                         "(xi, omega) for every eta iff c^2 <= (4a - 2 gamma1)(rho + gamma2); c is cubic and rho "
                         "quadratic, so it cannot hold globally unless b_xi = b_w = 0")
    if g1 <= 0:
        raise ValueError(f"assumption3: gamma1 must be > 0; got {g1}")
    region_words, rows = "", ()
    if bx == 0 and bw == 0:
        verdict, summary = HOLDS, "(10) holds globally: the $eta$ dynamics are unforced."
        headline = "(9) holds globally and (10) holds globally: the η dynamics are unforced."
        region = None
    elif g1 >= 2 * a:
        verdict = FAILS
        region = None
        summary = (f"(10) fails: $gamma_1 = {g1:g} >= 2 a_eta = {2 * a:g}$, so $-(a - gamma_1 slash 2) eta^2$ cannot "
                   "dominate $eta c$.")
        headline = f"(10) fails for γ₁ = {g1:g} ≥ 2 a_η = {2 * a:g}."
    else:
        region = _eq10_region(a, bx, bw, g1, gamma2)
        F, omega_max, R = region.pop("_F"), region.pop("_omega_max"), region["joint_ball_radius"]
        ball = region.pop("_ball")
        ev10["region"] = region
        ev10["sup_joint_ball_radius_gamma1_to_0"] = ball(4.0 * a, gamma2)
        # check the unreduced inequality on samples inside the ball (random and worst-case eta), and just outside
        kk = a - g1 / 2.0

        def margin(d):
            xi, om, eta = d["xi"], d["omega"], d["eta"]
            lhs = eta * (-a * eta + _c_eta(xi, om, bx, bw))
            return (-g1 * eta * eta / 2.0 + float(xi @ xi + om @ om) + gamma2) - lhs

        rng = _rng(20303)
        inside = []
        for _ in range(3000):
            v = rng.normal(size=6)
            v *= R * rng.uniform(0, 1) ** (1 / 6) * (1 - 1e-9) / np.linalg.norm(v)
            xi, om = v[:3], v[3:]
            c = _c_eta(xi, om, bx, bw)
            inside.append({"xi": xi, "omega": om, "eta": c / (2 * kk)})
            inside.append({"xi": xi, "omega": om, "eta": float(rng.normal() * 10 ** rng.uniform(-3, 2))})
        # the worst direction: all of (xi, omega) on the vector with the larger gain, equal |components|
        u = np.zeros(6)
        if abs(bx) >= abs(bw):
            u[0:3] = np.array([1.0, 1.0, np.sign(bx)]) / _SQ3  # c = |b_xi| 3^(-3/2) on the unit sphere
        else:
            u[3:6] = np.array([1.0, 1.0, np.sign(bw)]) / _SQ3
        boundary = []
        for f in (1 - 1e-6, 1 - 1e-9, 1 + 1e-9, 1 + 1e-6, 1.01):
            x = f * R * u
            c = _c_eta(x[:3], x[3:], bx, bw)
            boundary.append({"scale_of_R": f, "xi": x[:3], "omega": x[3:], "eta": c / (2 * kk)})
        tol = 1e-9 * (1 + R * R)
        ins = check_inequality(margin, inside, tol=tol)
        bnd_in = check_inequality(margin, [b for b in boundary if b["scale_of_R"] < 1], tol=tol)
        bnd_out = [{"scale_of_R": b["scale_of_R"], "slack": float(margin(b))} for b in boundary if b["scale_of_R"] > 1]
        ev10["samples_inside_ball"] = ins
        ev10["just_inside_worst_direction"] = bnd_in
        ev10["just_outside_worst_direction"] = bnd_out
        ev10["counterexample"] = {"scale_of_R": 1.01, "xi": (1.01 * R * u[:3]).tolist(),
                                  "omega": (1.01 * R * u[3:]).tolist(), "eta": boundary[-1]["eta"],
                                  "slack": bnd_out[-1]["slack"]}
        # simulation-sized states: the initial condition and the box |xi_i| <= xi_box, |omega_i| <= omega_box
        init = scenario.initial if scenario is not None else None
        xi0 = init.xi if init is not None else np.radians([10.0, 10.0, 1.0])
        om0 = np.asarray(init.omega if init is not None else (0.5, 0.5, 0.5), float)
        s1b, s2b = math.radians(xi_box_deg) * _SQ3, omega_box * _SQ3
        grid = np.linspace(0.0, s1b, 401)
        om_allowed = min(omega_max(s) for s in grid)
        ev10["initial_state"] = {"xi_norm": float(np.linalg.norm(xi0)), "omega_norm": float(np.linalg.norm(om0)),
                                 "worst_slack_over_directions": -F(float(np.linalg.norm(xi0)), float(np.linalg.norm(om0))),
                                 "joint_norm_over_R": float(np.hypot(np.linalg.norm(xi0), np.linalg.norm(om0)) / R)}
        ev10["simulation_box"] = {"xi_box_deg": xi_box_deg, "omega_box": omega_box, "xi_norm_max": s1b,
                                  "omega_norm_max": s2b, "omega_norm_allowed_for_all_xi_in_box": om_allowed,
                                  "inside_region": bool(om_allowed >= s2b),
                                  "joint_norm_over_R": float(math.hypot(s1b, s2b) / R)}
        gamma0 = scenario.controller.gamma_0 if scenario is not None else 5.0
        if gamma0 < 2 * a:
            ev10["with_gamma1_at_gamma0"] = {
                "gamma0": gamma0, "note": ("(36)-(37) take gamma0 in (0, gamma3); if gamma3 is the ISpS rate gamma1 "
                                           "(as in the dynamic-signal construction cited), gamma1 > gamma0 shrinks K"),
                "joint_ball_radius_gamma1=gamma0": ball(4 * a - 2 * gamma0, gamma2)}
        else:
            ev10["with_gamma1_at_gamma0"] = {"gamma0": gamma0, "note": "gamma0 >= 2 a_eta: no gamma1 in (gamma0, 2a)"}
        verdict = REGION if eq9["holds"] and ins["holds"] and bnd_in["holds"] else FAILS
        inside_box = om_allowed >= s2b
        summary = (f"(9) holds globally with $phi_1 = |c_xi| sqrt(norm(xi)^2 + delta^2) + |c_eta| norm(xi + omega)^2 "
                   f"slash 2$, $phi_2 = |c_eta| eta^2 slash 2$. (10) with $V_eta = eta^2 slash 2$, $gamma_1 = {g1:g}$, "
                   f"$gamma_2 = {gamma2:g}$ holds exactly where $c^2 <= {region['K_4a_minus_2gamma1']:g} (rho + "
                   f"gamma_2)$: on the ball $norm((xi, omega)) <= {R:.4f}$, and it fails outside (a cubic against a "
                   f"quadratic); the box $|xi_i| <= {xi_box_deg:g}°$, $|omega_i| <= {omega_box:g} \"rad/s\"$ is "
                   + ("inside it." if inside_box else "not inside it."))
        region_words = (f"the ball ‖(ξ, ω)‖ ≤ {R:.3f}, ξ in rad and ω in rad/s, which contains the box |ξᵢ| ≤ "
                        f"{xi_box_deg:g}°, |ωᵢ| ≤ {omega_box:g} rad/s" if inside_box else
                        f"the ball ‖(ξ, ω)‖ ≤ {R:.3f}, ξ in rad and ω in rad/s")
        headline = (f"(9) holds globally; (10) holds only on the ball ‖(ξ, ω)‖ ≤ {R:.3f} and fails just outside it "
                    f"(slack {bnd_out[-1]['slack']:.3g} at 1.01 times the radius).")
        rows = (Row("samples where (9) is checked, violations", f"{num(eq9['samples']['samples'])}, "
                    f"{num(eq9['samples']['violations'])}", "0 violations to hold"),
                Row("radius of the largest ball where (10) holds", num(R, 6)),
                Row("least slack of (10) inside the ball (6000 samples)", num(ins["least_slack"], 4), "$>= 0$"),
                Row("slack of (10) at 1.01 times the radius, worst direction", num(bnd_out[-1]["slack"], 4),
                    "$< 0$: fails outside"),
                Row(f"largest $norm(omega)$ allowed for every $|xi_i| <= {xi_box_deg:g}°$", num(om_allowed, 4, "rad/s"),
                    f"box: {num(s2b, 4, 'rad/s')}"),
                Row("initial state, $norm((xi, omega)) slash$ radius", num(ev10["initial_state"]["joint_norm_over_R"], 3),
                    "$<= 1$: inside"))
    rigorous: list[dict[str, Any]] = []
    if region is not None and verdict == REGION:
        rigorous = regions.assumption3_records(a, bx, bw, g1, gamma2, region["joint_ball_radius"], ev10["counterexample"])
    if not eq9["holds"]:
        verdict = FAILS
        summary = "(9) fails: the exhibited $phi_1$, $phi_2$ do not bound $chi$ at every sample."
        headline = f"(9) fails: the exhibited φ₁, φ₂ do not bound χ at {eq9['samples']['violations']} samples."
        region_words = ""
    plot = None
    if region is not None:
        sim = ev10["simulation_box"]
        s_init = ev10["initial_state"]
        x_end = region["xi_norm_limit_at_omega_0"]
        top = 1.3 * max(R, sim["omega_norm_max"])
        if math.isfinite(x_end) and bw != 0:
            s1 = np.linspace(0.0, x_end, 241)
            s2 = np.array([max(omega_max(v), 0.0) for v in s1])
            s2 = np.minimum(s2, top)
            border = (Curve(tuple(s1), tuple(s2), r"(10) holds for every $\eta$", "fill", "C2"),
                      Curve(tuple(s1), tuple(s2), "", "-", "C2"))
        else:
            border = ()
        th = np.linspace(0.0, np.pi / 2, 91)
        bx_, by_ = sim["xi_norm_max"], sim["omega_norm_max"]
        plot = Plot(
            panels=(Panel(
                curves=(*border,
                        Curve(tuple(R * np.cos(th)), tuple(R * np.sin(th)), rf"largest ball, $R = {R:.3f}$", "--", "C0"),
                        Curve((0.0, bx_, bx_, 0.0, 0.0), (0.0, 0.0, by_, by_, 0.0), "simulation box", "-", "C3"),
                        Curve((s_init["xi_norm"],), (s_init["omega_norm"],), "initial state", "x", "k")),
                xlabel=r"$\|\xi\|$ [rad]", ylabel=r"$\|\omega\|$ [rad/s]", legend="upper right"),),
            caption=(f"Where (10) holds for every $eta$ (green), over $norm(xi)$ and $norm(omega)$, with $gamma_1 = "
                     f"{g1:g}$, $gamma_2 = {gamma2:g}$. Look at the red box of simulation-sized states: it lies "
                     + ("inside the green region" if sim["inside_region"] else "partly outside the green region")
                     + "; beyond the green edge the assumption fails."),
            height=2.5,
        )
    return AuditItem(
        id="assumption3",
        title="the unmodelled dynamics $eta$",
        claim=("Assumption 3: (9) $chi(xi, omega, eta) <= phi_1(xi, omega) + phi_2(eta)$ with non-negative smooth "
               "$phi_1$, $phi_2$; (10) $eta$ is exponentially input-to-state practically stable: "
               "$alpha_1(|eta|) <= V_eta <= alpha_2(|eta|)$, $(partial V_eta) / (partial eta) f_eta <= -gamma_1 V_eta "
               "+ rho(xi, omega) + gamma_2$ with $rho = xi^T xi + omega^T omega$, for the $chi$ and $dot(eta)$ of "
               "Sec. 4."),
        method=("(9): $phi_1$, $phi_2$ exhibited (triangle and Young inequalities) and $norm(chi) <= phi_1 + phi_2$ "
                "checked with the simulated coupled uncertainty on 3200 samples (magnitudes log-uniform from "
                "$10^(-3)$ to $10^2$, plus tight aligned cases). (10): $V_eta = eta^2 slash 2$, maximised over "
                "$eta$ analytically; the region $c^2 <= K (rho + gamma_2)$ reduced exactly to the norms "
                "$(norm(xi), norm(omega))$ (by AM–GM, $|theta psi gamma| <= (norm(xi)^2 slash 3)^(3 slash 2)$); the "
                "largest ball in closed form or by Brent's method, the largest $|c|$ on the unit sphere confirmed by "
                "sampling and Nelder–Mead; the unreduced inequality on 6000 samples inside the ball (worst-case and "
                "random $eta$), at $R (1 - 10^(-6))$, $R (1 - 10^(-9))$ and outside at $R (1 + 10^(-9))$, "
                "$R (1 + 10^(-6))$, $1.01 R$."),
        verdict=verdict,
        evidence={"eq9": eq9, "eq10": ev10, "rigorous": rigorous},
        grade=item_grade(verdict, rigorous, fallback="sampled"),
        summary=summary,
        region=region_words if verdict == REGION else "",
        headline=headline,
        rows=(*rows, exact_row(rigorous)) if rigorous else rows,
        plot=plot,
    )


# --------------------------------------------------------------------------- model (1)-(8), Sec. 4 actuator


def _states(n: int, seed: int) -> list[dict]:
    rng = _rng(seed)
    out = []
    for _ in range(n):
        xi = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi)])
        out.append({"xi": xi, "omega": rng.normal(size=3) * 2.0, "J": rng.uniform(0.1, 2.0, 3)})
    return out


def eq1_4_kinematics() -> AuditItem:
    """(4) G maps [wz, wy, wx] to [theta', psi', gamma'] as the scalar kinematic equations of (1)."""
    samples = _states(1000, 20401)

    def scalar_eq1(d):
        th, _, gm = d["xi"]
        wz, wy, wx = d["omega"]
        gamma_dot = wx - math.tan(th) * (wy * math.cos(gm) - wz * math.sin(gm))
        psi_dot = (wy * math.cos(gm) - wz * math.sin(gm)) / math.cos(th)
        theta_dot = wy * math.sin(gm) + wz * math.cos(gm)
        return [theta_dot, psi_dot, gamma_dot]

    res = compare_sides(lambda d: kinematic_matrix(d["xi"]) @ d["omega"], scalar_eq1, samples, rtol=1e-10, atol=1e-12)
    rigorous = exact_records("eq1-4")
    verdict = HOLDS if res["equal"] else FAILS
    return AuditItem(
        id="eq1-4",
        title="the kinematic matrix $G$",
        claim="(3), (4): $dot(xi) = G omega$ with $G$ of (4) restates the three kinematic equations of (1).",
        method=("$G$ of (4) (ordering $xi = (theta, psi, gamma)$, $omega = (omega_z, omega_y, omega_x)$) times "
                "$omega$ against the scalar equations of (1) written out independently, at 1000 random states "
                "($|theta| < 1.5 \"rad\"$), relative tolerance $10^(-10)$; exactly, $G omega$ against (1) as sympy "
                "expressions written from the paper."),
        verdict=verdict,
        evidence=dict(res, rigorous=rigorous),
        grade=item_grade(verdict, rigorous, fallback="sampled"),
        summary=("$G$ of (4) reproduces the kinematics of (1) (largest relative difference "
                 f"{num(res['max_rel_diff'], 2)})." if res["equal"] else "$G$ of (4) differs from (1)."),
        rows=(*identity_rows(res, lhs="$G omega$", rhs="(1)", unit="rad/s", rtol=1e-10), exact_row(rigorous)),
    )


def _euler_from_eq1(d: dict) -> np.ndarray:
    """J w' - M of the dynamic equations of (1), ordered [z, y, x]: -(Jy - Jx) wx wy, -(Jx - Jz) wz wx, -(Jz - Jy) wy wz."""
    wz, wy, wx = d["omega"]
    jz, jy, jx = d["J"]
    return np.array([-(jy - jx) * wx * wy, -(jx - jz) * wz * wx, -(jz - jy) * wy * wz])


def _minus_w_cross_Jw(d: dict) -> np.ndarray:
    """Physical rigid body -w x (J w) in body axes (x, y, z), returned in the paper's order [z, y, x]."""
    wz, wy, wx = d["omega"]
    jz, jy, jx = d["J"]
    w = np.array([wx, wy, wz])
    m = -np.cross(w, np.array([jx, jy, jz]) * w)
    return m[::-1]


def eq5_gyroscopic() -> AuditItem:
    """(5): f(xi, omega) = [(Jy - Jx) wx wy, (Jx - Jz) wz wx, (Jz - Jy) wy wz] vs the Euler equations of (1)."""
    samples = _states(1000, 20402)
    paper_vs_1 = compare_sides(lambda d: gyroscopic_paper(d["omega"], d["J"]), _euler_from_eq1, samples)
    paper_vs_phys = compare_sides(lambda d: gyroscopic_paper(d["omega"], d["J"]), _minus_w_cross_Jw, samples)
    paper_vs_neg = compare_sides(lambda d: gyroscopic_paper(d["omega"], d["J"]), lambda d: -_minus_w_cross_Jw(d), samples)
    eq1_vs_phys = compare_sides(_euler_from_eq1, _minus_w_cross_Jw, samples)
    euler_vs_phys = compare_sides(lambda d: gyroscopic_euler(d["omega"], d["J"]), _minus_w_cross_Jw, samples)
    ok = paper_vs_1["equal"]
    rigorous = exact_records("eq5")
    return AuditItem(
        id="eq5",
        title="the gyroscopic term $f$",
        claim=("(3), (5): $J dot(omega) = f(xi, omega) + overline(g)(u) + d_0$ with $f$ of (5) is the rotational "
               "dynamics of (1)."),
        method=("At 1000 random rates and random inertias: $f$ of (5) as printed against the $f$ implied by (1) "
                "($J_z dot(omega)_z = M_z + d_z - (J_y - J_x) omega_x omega_y$ etc., written out independently) and "
                "against the physical $-omega times J omega$; the simulated plant's gyroscopic term against "
                "$-omega times J omega$. Exactly: (5), (1) and $-omega times J omega$ as sympy expressions."),
        verdict=HOLDS if ok else FAILS,
        grade=item_grade(HOLDS if ok else FAILS, rigorous, fallback="sampled"),
        evidence={"f5_vs_eq1": paper_vs_1, "f5_vs_minus_w_cross_Jw": paper_vs_phys,
                  "f5_vs_plus_w_cross_Jw": paper_vs_neg, "eq1_vs_minus_w_cross_Jw": eq1_vs_phys,
                  "plant_gyroscopic_euler_vs_minus_w_cross_Jw": euler_vs_phys, "rigorous": rigorous,
                  "relation": "f of (5) = -(f of (1)) = +w x (J w): the sign of (5) is opposite to (1)"},
        summary=("$f$ of (5) is the gyroscopic term of (1)." if ok else
                 "Wrong sign: $f$ of (5) is the negative of the gyroscopic term of (1), i.e. $+omega times J omega$; "
                 "(1) itself is the physical $-omega times J omega$, which the simulated plant integrates."),
        rows=(Row("samples (rates and inertias)", num(paper_vs_1["samples"])),
              Row("(5) against (1): largest relative difference", num(paper_vs_1["max_rel_diff"], 3),
                  "round-off level $10^(-9)$"),
              Row("(5) against $+omega times J omega$: largest relative difference", num(paper_vs_neg["max_rel_diff"], 2),
                  "round-off level $10^(-9)$"),
              Row("(1) against $-omega times J omega$: largest relative difference", num(eq1_vs_phys["max_rel_diff"], 2),
                  "round-off level $10^(-9)$"),
              Row("simulated plant against $-omega times J omega$", num(euler_vs_phys["max_rel_diff"], 2),
                  "round-off level $10^(-9)$"),
              exact_row(rigorous)),
    )


def eq6_8_plant() -> AuditItem:
    """(6)-(8) with f of (1): the simulated plant (plant_update) against the equations written out."""
    rng = _rng(20403)
    base = PlantParams(
        delta_G=tuple(map(tuple, 0.05 * rng.normal(size=(3, 3)))),
        delta_h_omega=tuple(map(tuple, 0.1 * rng.normal(size=(3, 3)))),
        delta_h_xi=tuple(map(tuple, 0.1 * rng.normal(size=(3, 3)))),
        disturbance_phase=(0.1, 0.2, 0.3),
    )
    act = ActuatorParams(kind="u_tanh_u")
    samples = []
    for _ in range(300):
        xi = np.concatenate([[rng.uniform(-1.3, 1.3)], rng.uniform(-3, 3, 2)])
        x = plant_state(xi=xi, omega=rng.normal(size=3), eta=rng.normal())
        samples.append({"t": float(rng.uniform(0, 30)), "x": x, "u": rng.normal(size=PLANT_INPUT_LAYOUT.size) * 2})
    p = base

    def written_out(d):
        t, x, u = d["t"], d["x"], d["u"]
        xi, om, eta = x[_P_XI], x[_P_OMEGA], x[_P_ETA]
        J = np.asarray(p.inertia)
        wz, wy, wx = om
        h = np.array([(J[2] - J[1]) * wx * wy, (J[0] - J[2]) * wz * wx, (J[1] - J[0]) * wy * wz]) / J  # (1)/J
        d0 = np.asarray(p.disturbance_bias) + np.asarray(p.disturbance_amplitude) * np.sin(
            p.disturbance_frequency * t + np.asarray(p.disturbance_phase))
        g = u * np.tanh(u)
        dh = np.asarray(p.delta_h_omega) @ om + np.asarray(p.delta_h_xi) @ np.sin(xi)
        chi = p.chi_xi_gain * xi * math.sin(p.chi_frequency * t) + p.chi_eta_gain * eta * (xi + om)
        xi_dot = (kinematic_matrix(xi) + np.asarray(p.delta_G)) @ om
        om_dot = h + dh + g + chi + d0 / J
        eta_dot = -p.eta_decay * eta + p.eta_xi_gain * xi[0] * xi[1] * xi[2] + p.eta_omega_gain * wz * wy * wx
        return np.concatenate([xi_dot, om_dot, [eta_dot]])

    res = compare_sides(lambda d: plant_update(d["t"], d["x"], d["u"], p, act), written_out, samples, rtol=1e-9)
    return AuditItem(
        id="eq6-8",
        title="the plant model (8)",
        claim=("(6)–(8): with $h = J^(-1) f$, $d = J^(-1) d_0$, $g = J^(-1) overline(g)$, the model is "
               "$dot(xi) = (G + Delta G) omega$, $dot(omega) = h + Delta h + g(u) + chi + d$, $dot(eta) = f_eta$, "
               "$dot(u) = v$ (the simulated plant implements this with $f$ of (1))."),
        method=("The simulated plant's right-hand side (unit inertia scale, random $Delta G$ and $Delta h$, the "
                "actuator $u tanh u$, Sec. 4's $chi$, $eta$ and $d_0$ with phases) against (8) written out "
                "independently with $h$ from (1), at 300 random $(t, x, u)$."),
        verdict=HOLDS if res["equal"] else FAILS,
        evidence=res,
        grade="sampled",
        summary=("The definitions (6) are consistent and the plant is (8) with $f$ of (1) (largest relative "
                 f"difference {num(res['max_rel_diff'], 2)})." if res["equal"] else "The plant differs from (8)."),
        rows=identity_rows(res, lhs="the plant", rhs="(8)"),
    )


def sec4_actuator(scenario=None) -> AuditItem:
    """Sec. 4's g(u) = u tanh u against the controllability that (60)-(61) need (dg/du invertible)."""
    paper = ActuatorParams(kind="u_tanh_u")
    slope0 = float(actuator_slope(np.zeros(1), paper)[0])
    root = brentq(lambda u: float(actuator_slope(np.array([u]), paper)[0]), -0.5, 0.7, xtol=1e-15)
    u = np.linspace(-10, 10, 200_001)
    g = actuator_map(u, paper)
    even = compare_sides(lambda d: actuator_map(np.array([d["u"]]), paper),
                         lambda d: actuator_map(np.array([-d["u"]]), paper), [{"u": float(x)} for x in u[::2000]])
    lo, hi = slope_bounds(paper)
    ev: dict[str, Any] = {
        "g": "u tanh u (per axis, acceleration level)",
        "dg_du": "tanh u + u sech^2 u",
        "dg_du_at_0": slope0,
        "zero_of_dg_du_rootfind": root,
        "min_g_on_[-10,10]": float(g.min()),
        "g_is_even": even,
        "slope_bounds_over_R": [lo, hi],
        "consequences": ("(61) divides by dg/du, which is 0 at u = 0 (and u(0) = 0 is the natural start): v is "
                         "unbounded there; g is even and >= 0, so no command produces a negative acceleration and g "
                         "is not invertible; the standard non-affine condition 0 < g_min <= dg/du <= g_max fails"),
    }
    ev["rigorous"] = rigorous = exact_records("sec4-actuator")
    if scenario is not None:
        act = scenario.actuator
        s_lo, s_hi = slope_bounds(act)
        ev["scenario_actuator"] = {"kind": act.kind, "slope_bounds": [s_lo, s_hi], "controllable": bool(s_lo > 0)}
    return AuditItem(
        id="sec4-actuator",
        title="the non-affine input $g(u) = u tanh u$",
        claim=("Sec. 4 with (60)–(62): the non-affine input $g(u) = \"diag\"(tanh u_i) u$ is usable by the law "
               "(61), which needs $(partial g) / (partial u)$ invertible along the trajectory."),
        method=("$(partial g) / (partial u)$ at $u = 0$ and its zero by Brent's method; $g$ on a grid of 200 001 "
                "points in $[-10, 10]$ (least value; evenness); the slope bounds over $RR$ analytically."),
        verdict=FAILS,
        evidence=ev,
        grade=item_grade(FAILS, rigorous, fallback="sampled"),
        summary=("$(partial g) / (partial u) = tanh u + u \"sech\"^2 u$ vanishes at $u = 0$ (root found at "
                 f"{num(root, 2)}), so (61) is singular there; $g$ is even and $>= 0$ (not invertible, no negative "
                 f"acceleration); the slope ranges over $[{lo:.4f}, {hi:.4f}]$."),
        region="every u with ∂g/∂u ≠ 0, i.e. u ≠ 0 on each axis for the paper's g(u) = u tanh u",
        headline=(f"For the paper's g(u) = u tanh u, ∂g/∂u = tanh u + u sech²u vanishes at u = 0 (root at "
                  f"{root:.1e}), so the law (61), which divides by it, is singular there, including at the start "
                  "u(0) = 0."),
        rows=(Row("$(partial g) / (partial u)$ at $u = 0$", num(slope0, 4), "must be $!= 0$"),
              Row("zero of $(partial g) / (partial u)$ found by root-finding", num(root, 2)),
              Row("least $g(u)$ on $[-10, 10]$", num(float(g.min()), 4, "rad/s²"), "$< 0$ needed for negative "
                  "acceleration"),
              Row("$g(u) - g(-u)$, largest", num(even["max_abs_diff"], 2, "rad/s²"), "0: $g$ is even"),
              Row("slope bounds of $g$ over $RR$", f"{num(lo, 5)} to {num(hi, 5)}",
                  "$0 < g_min <= (partial g) / (partial u)$ needed"),
              exact_row(rigorous)),
    )


def model_consistency(scenario=None) -> AuditItem:
    """(1)-(8) and the actuator of Sec. 4, one roll-up item (id ``eq1-8``) of the four items above."""
    subs = [eq1_4_kinematics(), eq5_gyroscopic(), eq6_8_plant(), sec4_actuator(scenario)]
    failing = [s.id for s in subs if s.verdict != HOLDS]
    return AuditItem(
        id="eq1-8",
        title="the model (1)–(8)",
        claim="The model equations (1)–(8) and the Sec. 4 actuator map are consistent with one another.",
        method="The items (1)–(4), (5), (6)–(8) and the Sec. 4 actuator (see each).",
        verdict=FAILS if failing else HOLDS,
        evidence={**{s.id: {"verdict": s.verdict, "grade": s.grade, "summary": s.summary} for s in subs},
                  "rigorous": [r for s in subs if s.verdict == (FAILS if failing else HOLDS)
                               for r in s.evidence.get("rigorous", [])]},
        grade=_rollup_grade(subs, FAILS if failing else HOLDS),
        summary=("Fails: " + " ".join(f"{reference(s.id)}: {s.summary}" for s in subs if s.verdict != HOLDS)
                 + " Holds: " + ", ".join(reference(s.id) for s in subs if s.verdict == HOLDS) + "."
                 ) if failing else "All four hold.",
        rows=tuple(Row(reference(s.id), s.verdict) for s in subs),
    )


def _rollup_grade(subs: list[AuditItem], verdict: str) -> str:
    """A roll-up's grade: the deciding items' (every failing one for ``fails``, all for ``holds``), the weakest."""
    from ..evidence import weakest

    deciding = [s.grade for s in subs if s.verdict == verdict] if verdict == FAILS else [s.grade for s in subs]
    g = weakest(deciding)
    return g if verdict == FAILS or g != "counterexample" else "sampled"


#: The checks of this module in paper order: the model items split (the ``eq1-8`` roll-up
#: :func:`model_consistency` is left out so no finding is counted twice), then Assumptions 1-3.
#: Functions with parameters take the scenario as their first positional argument.
ASSUMPTION_CHECKS = [eq1_4_kinematics, eq5_gyroscopic, eq6_8_plant, sec4_actuator, assumption1, assumption2,
                     assumption3]


def assumption_items(scenario=None) -> list[AuditItem]:
    """The items of :data:`ASSUMPTION_CHECKS`, in paper order."""
    return [fn(scenario) if fn.__code__.co_argcount else fn() for fn in ASSUMPTION_CHECKS]

