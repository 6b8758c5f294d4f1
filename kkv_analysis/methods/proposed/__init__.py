"""The proposed method: the STDO (46) and the output-constrained neural adaptive law (20)-(62) of the paper.

The law *without adaptation* of the comparison study is this method with
``controller.eta_G = controller.eta_Theta = 0`` (a configuration, not a
record; :func:`.prose.unadapted` recognises it). Its parameters are the
``Scenario`` sections ``observer`` (:class:`~kkv_analysis.blocks.observer.ObserverParams`)
and ``controller`` (:class:`~kkv_analysis.blocks.controller.ControllerParams`);
its compiled kernels are the engine's ``"proposed"`` set, reading
:class:`.packing.ProposedPack`.
"""

from __future__ import annotations

import numpy as np

from ...blocks.controller import ControllerParams, controller_law, make_controller
from ...blocks.observer import OBSERVER_STATE_LAYOUT, ObserverParams, make_observer
from ..record import ControlMethod, MethodProse, register
from . import packing, prose

__all__ = ["PROPOSED"]


def _stdo_initial(omega0: np.ndarray, p: ObserverParams) -> np.ndarray:
    """omega_hat(0) = omega(0), p2(0) = 0: d_hat(0) = 0."""
    x = np.zeros(OBSERVER_STATE_LAYOUT.size)
    x[OBSERVER_STATE_LAYOUT.slice("omega_hat")] = omega0
    return x


def _stdo_at_rest(g: np.ndarray) -> np.ndarray:
    """STDO at e = 0 with d_hat = p2 = the lumped disturbance = -g(u) (h(0) = 0)."""
    x = np.zeros(OBSERVER_STATE_LAYOUT.size)
    x[OBSERVER_STATE_LAYOUT.slice("p2")] = -np.asarray(g)
    return x


def _proposed_trim(scenario, xi: np.ndarray) -> dict:
    # r at rest: r' = -gamma_0 r + |xi|^2 (omega = 0); no adaptation at the start
    return {"r": float(xi @ xi) / scenario.controller.gamma_0, "dG": 0.0, "theta": 0.0}


def _stdo_fd_bias(scenario, eps: float) -> float:
    """k_p1 sqrt(eps) tanh(eps/eps_s)/eps: the |e|^(1/2) term of (46) at e = 0 (exact derivative: 0)."""
    o = scenario.observer
    if o.sign_smoothing == 0.0:
        return float(o.k_p1 / np.sqrt(eps))
    return float(o.k_p1 * np.sqrt(eps) * np.tanh(eps / o.sign_smoothing) / eps)


def _proposed_gains(scenario) -> tuple[float, float, float, float, float]:
    # mapped coordinates: the coupling is Xi_y = 1/b at the band centre; (45) adds 3/4 to k_omega
    c = scenario.controller
    return c.k_xi, c.k_xi0, c.k_omega + 0.75, c.k_3, 1.0 / float(np.min(scenario.reference.band))


PROPOSED = register(ControlMethod(
    name="proposed",
    doc="STDO (46) + the output-constrained neural adaptive law (20)-(62)",
    controller_section="controller", observer_section="observer",
    controller_class=ControllerParams, observer_class=ObserverParams,
    make_controller=make_controller, make_observer=make_observer,
    observer_state_layout=OBSERVER_STATE_LAYOUT,
    law=controller_law,
    observer_initial=_stdo_initial,
    controller_initial=lambda scenario: {"r": scenario.initial.r},
    trim_controller=_proposed_trim,
    trim_observer=_stdo_at_rest,
    stops_at_band=True,
    fd_bias=_stdo_fd_bias,
    error_gains=_proposed_gains,
    kernel="proposed",
    pack=packing.pack, pack_class=packing.ProposedPack,
    unadapted=prose.unadapted,
    prose=MethodProse(variants=prose.VARIANTS),
))
