"""The loop as hardware sees it: the scenario's ``[hardware]`` options, each off by default.

The paper's loop (Ning, Liu, Wang and Luo, 2023, eq. (8) with the law (62))
drives the plant with the controller's state ``u(t)`` at once. A real
actuator acts later: :attr:`HardwareParams.input_delay_s` puts a transport
delay between the two (:mod:`.input_delay`). With every option at its
default the loop is the paper's, and a run is bit-identical to one without
the section.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import Validated, param

__all__ = ["HardwareParams"]


@dataclass(frozen=True)
class HardwareParams(Validated):
    """What the hardware adds to the loop of (8), (62) (every option off by default)."""

    section = "hardware"
    input_delay_s: float = param(
        0.0, domain="nonneg", unit="s",
        doc="transport delay tau of the control input: the plant is actuated by u(t - tau), the observer and the "
            "law see u(t) (0: none; the adaptive step is limited to tau)",
    )

    @property
    def delayed(self) -> bool:
        """Whether the plant's input is delayed (``input_delay_s > 0``)."""
        return self.input_delay_s > 0.0
