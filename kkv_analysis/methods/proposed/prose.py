"""What the reports say about the proposed law: the configuration the comparison runs without adaptation."""

from __future__ import annotations

from typing import Any, Mapping

from ...report.typst_doc import Math, rich

__all__ = ["VARIANTS", "unadapted"]

VARIANTS = (
    rich("Without adaptive laws: the proposed law with ", Math("eta_G = eta_Theta = 0"), ", so ",
         Math("Delta hat(G)"), " and ", Math("hat(Theta)"), " stay at their initial value 0; everything else, the "
         "super-twisting observer included, as the proposed law."),
)


def unadapted(scenario: Mapping[str, Any]) -> bool:
    """Whether a scenario mapping of this method has both adaptive gains at zero (η_G of (32) and η_Θ of (56)):
    the law "without the designed control approach" of Sec. 4's second comparison."""
    ctrl = scenario.get("controller", {})
    return isinstance(ctrl, Mapping) and ctrl.get("eta_G") == 0.0 and ctrl.get("eta_Theta") == 0.0
