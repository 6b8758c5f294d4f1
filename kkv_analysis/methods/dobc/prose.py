"""What the reports say about the DOBC baseline: its description, its gain rule and what a verdict rests on."""

from __future__ import annotations

from typing import Any, Mapping

from ...report import fmt
from ...report.typst_doc import Math, mnum, rich

__all__ = ["BASELINE", "gain_rule", "rests_on"]

BASELINE = (
    rich("DOBC: the nonlinear disturbance observer ", Math("dot(z) = -L z - L (L omega + h + g(u))"), ", ",
         Math("hat(d) = z + L omega"), " (so ", Math("dot(hat(d)) = L (d - hat(d))"), "), with the proposed "
         "backstepping law minus exactly its novel parts: no output mapping (", Math("e_1 = xi - xi_d"),
         " in angles), no ", Math("Delta hat(G)"), " adaptation (32), no RBF network (56), no dynamic signal ",
         Math("r"), " and no ", Math("phi_rho"), " (36), (51). Same integral action, same filters for ",
         Math("dot(beta)_1, dot(beta)_2"), ", same integral control ", Math("dot(u) = v"), " through ",
         Math("partial g slash partial u"), " (61), (62), same nominal model. Its law does not use the band, so its "
         "runs continue outside it and the excursions are measured."),
)


def gain_rule(rule: str, scenarios: Mapping[str, list]) -> list[Any]:
    """The gain rule ``rule`` in words, and, when the first scenario's DOBC and proposed runs each have one observer
    gain, how fast the NDO is against the STDO's linear gain (``scenarios``: method name -> scenario mappings)."""
    if rule == "matched":
        text = rich("Gain rule (matched): the DOBC takes the proposed law's gains ", Math("k_xi, k_(xi 0), k_3"),
                    " as they are and ", Math("k_omega + 3 slash 4"), " for its inner loop (the ", Math("3 slash 4"),
                    " that (45) adds), and its observer bandwidth ", Math("L"), " is that inner-loop gain (an observer "
                    "as fast as the loop it serves). The linearised error dynamics of both laws then share the "
                    "outer-loop polynomial ", Math("s^2 + k_xi s + k_(xi 0)"), " and the inner- and actuator-loop "
                    "gains; the table shows their poles.")
    else:
        text = rich("Gain rule (explicit): the DOBC's gains and its observer bandwidth ", Math("L"), " are those of "
                    "the study file; the table shows the poles of both laws' linearised error dynamics.")
    L = [sc["ndo"]["L"] for sc in scenarios.get("dobc", [])]
    k_d = [sc["observer"]["k_d"] for sc in scenarios.get("proposed", [])]
    if L and k_d and len(set(L)) == 1 and len(set(k_d)) == 1 and k_d[0] > 0:
        text += rich(" The baselines are not detuned: the DOBC's observer is a linear first-order estimator of "
                     "bandwidth ", Math(f"L = {mnum(L[0])} \"1/s\""), f", {fmt(L[0] / k_d[0])} times the super-twisting "
                     "observer's linear gain ", Math(f"k_d = {mnum(k_d[0])} \"1/s\""), ".")
    return text


def rests_on(rule: str) -> str:
    """What a verdict against the DOBC rests on under ``rule``: its gains, which the paper does not give."""
    return ("the DOBC with the proposed law's gains (our rule: the paper gives none)"
            if rule == "matched" else "the DOBC gains of the study file (the paper gives none)")
