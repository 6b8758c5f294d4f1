"""The paper's claims, in its own words, with where it makes them: the rows of the overview.

Each study's typed result answers some of these through
:meth:`~kkv_analysis.report.typed.StudyResult.findings` (a
:class:`~kkv_analysis.report.typed.Finding` names a claim by its ``id``);
the overview study (:mod:`kkv_analysis.studies.overview.study`) gathers the findings
of the six studies per claim. The words are quoted from Ning et al. (2023); ``source`` is the section, figure or equation that
makes the claim.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["CLAIMS", "Claim", "claim"]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper.

    Parameters
    ----------
    id : str
        Stable identifier (used by :class:`~kkv_analysis.report.typed.Finding`).
    words : str
        The claim as the paper words it (quoted).
    source : str
        Where the paper makes it (section, figure, equation).
    answered_by : tuple of str
        The study kinds whose findings decide it.
    label : str
        A few words naming the claim in tables and in the overview's answer.
    """

    id: str
    words: str
    source: str
    answered_by: tuple[str, ...]
    label: str = ""


CLAIMS: tuple[Claim, ...] = (
    Claim("sim.tracking",
          "the system states track the desired signals properly in the presence of output constraint as well as "
          "non-affine dynamics", "Sec. 4, Figs. 2–4", ("paper_reproduction",), label="tracking under the working conditions"),
    Claim("sim.band",
          "the output of the system satisfy the output constraint all the time", "Sec. 4, Figs. 2–4",
          ("paper_reproduction", "monte_carlo"), label="output constraint kept at all times"),
    Claim("sim.two_degrees",
          "the tracking errors of the attitude angles can be limited within 2 deg", "Sec. 4",
          ("paper_reproduction", "monte_carlo"), label="tracking errors within 2°"),
    Claim("sim.disturbance",
          "the disturbances are well suppressed", "Sec. 4, Figs. 5–7", ("paper_reproduction", "method_comparison"), label="disturbances well suppressed"),
    Claim("sim.bounded_signals",
          "the KKV system performs appropriately [...] in spite of the non-affine dynamics as well as the output "
          "constraint (angular velocities, adaptive parameters and control signals of Figs. 5–7 stay bounded)",
          "Sec. 4, Figs. 5–7", ("paper_reproduction",), label="bounded rates, estimates and control"),
    Claim("sim.stability_robustness",
          "The stability and robustness of the system can be seen explicitly", "Sec. 4",
          ("margins", "monte_carlo", "robust_stability"), label="stability and robustness"),
    Claim("cmp.without_adaptation",
          "without the designed control approach, the disturbances and uncertainties cannot be suppressed well so "
          "that the system states miss the desired signals to some extent", "Sec. 4, Figs. 8–10",
          ("method_comparison",), label="worse tracking without the adaptive laws"),
    Claim("cmp.band_others",
          "other control algorithms cannot guarantee the restriction of output signals", "Sec. 4, Figs. 8–10",
          ("method_comparison",), label="other laws cannot keep the constraint"),
    Claim("cmp.efficiency",
          "The high efficiency of the proposed method can be seen clearly", "Sec. 4, Figs. 8–10",
          ("method_comparison",), label="higher efficiency than the other laws"),
    Claim("design.mapping",
          "the output constraint can be transformed to the limitation of the introduced dynamic signal which is "
          "simple to achieve. The high control precision can be guaranteed", "Sec. 1 (contributions); Sec. 3, (9)–(12)",
          ("proof_audit",), label="constraint reduced to a bounded signal"),
    Claim("design.indirect_control",
          "By designing an indirect control signal as well as integrating it, the control law can be obtained in "
          "the presence of nonaffine dynamics", "Sec. 1 (contributions); Sec. 3, (57)–(62)",
          ("proof_audit",), label="non-affine input handled by the integrated control"),
    Claim("proof.assumptions",
          "the assumptions made in this paper are all proper and reasonable", "Remark 1 (Assumptions 1–3)",
          ("proof_audit",), label="assumptions proper and reasonable"),
    Claim("proof.q_matrix",
          "−E_ξᵀ Q E_ξ in (29)–(31), with Q of (30) and E_ξ = [e₀; e₁] (e₀ the integral of the tracking "
          "error e₁), makes V₁ decrease (the λ_min(Q) term of γ in (68))",
          "Sec. 3, (29)–(31)", ("proof_audit",), label="Q of (30) makes the tracking error decay"),
    Claim("proof.gamma",
          "V̇ ≤ −γV + ε_f with γ > 0 of (68), so that every closed-loop signal is bounded", "Sec. 3, (63)–(68)",
          ("proof_audit",), label="decay rate γ of (68) positive"),
    Claim("proof.theorem1",
          "the boundedness of all the signals can be ensured and the tracking errors can converge to zero",
          "Theorem 1", ("proof_audit", "paper_reproduction"), label="Theorem 1: bounded signals, errors converge to zero"),
)

_BY_ID = {c.id: c for c in CLAIMS}


def claim(claim_id: str) -> Claim:
    """The claim with id ``claim_id``.

    Raises
    ------
    KeyError
        No such claim; the message lists the ids.
    """
    try:
        return _BY_ID[claim_id]
    except KeyError:
        raise KeyError(f"no claim {claim_id!r}; the claims are {sorted(_BY_ID)}") from None
