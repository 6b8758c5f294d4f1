"""The loop as hardware sees it: the scenario's ``[hardware]`` options, each off by default.

The paper's loop (Ning, Liu, Wang and Luo, 2023, eq. (8) with the law (62))
drives the plant with the controller's state ``u(t)`` at once. A real
actuator acts later: :attr:`HardwareParams.input_delay_s` puts a transport
delay between the two (:mod:`.input_delay`). With every option at its
default the loop is the paper's, and a run is bit-identical to one without
the section. :attr:`HardwareParams.torque_limit_nm` saturates the control
torque ``J g(u)`` the plant receives (:func:`saturated_accelerations_into`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..parameters import Validated, param
from .kernel import kernel

__all__ = ["HardwareParams", "saturated_accelerations_into"]


@kernel
def saturated_accelerations_into(ws: np.ndarray, i_g: int, n: int, J, limit) -> None:
    """Clip the actuator's output ``g`` (``ws[i_g:i_g + n]``, rad/s^2) so that the torque ``J_i g_i`` of (8) stays
    within ``+-limit_i`` [N m] (``limit_i = 0``: no limit on that axis). In place; both engines call it."""
    for i in range(n):
        if limit[i] > 0.0:
            g_max = limit[i] / J[i]
            if ws[i_g + i] > g_max:
                ws[i_g + i] = g_max
            elif ws[i_g + i] < -g_max:
                ws[i_g + i] = -g_max


@dataclass(frozen=True)
class HardwareParams(Validated):
    """What the hardware adds to the loop of (8), (62) (every option off by default)."""

    section = "hardware"
    input_delay_s: float = param(
        0.0, domain="nonneg", unit="s",
        doc="transport delay tau of the control input: the plant is actuated by u(t - tau), the observer and the "
            "law see u(t) (0: none; the adaptive step is limited to tau)",
    )

    torque_limit_nm: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), shape=(3,), domain="nonneg", unit="N m",
        doc="saturation of the control torque J g(u) of (8) per axis [z, y, x]: |J_i g_i| within the limit of axis i (0: none)",
    )

    @property
    def torque_limited(self) -> bool:
        """Whether any axis' control torque is saturated."""
        return any(v > 0.0 for v in self.torque_limit_nm)

    @property
    def delayed(self) -> bool:
        """Whether the plant's input is delayed (``input_delay_s > 0``)."""
        return self.input_delay_s > 0.0
