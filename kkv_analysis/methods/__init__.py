"""The control methods, as data: one :class:`ControlMethod` record per method.

A method is an observer block and a controller block with the same signal
interface (``OBSERVER_*_LAYOUT``, ``CONTROLLER_INPUT/OUTPUT_LAYOUT``), so the
loop, the simulation, the trim and the studies treat every method alike and
read what differs from its record: the block factories and parameter
classes, the state layouts, the law that gives the initial state, the
trim's start values, the stop checks that apply, and the compiled kernel
(its name in :mod:`kkv_analysis.engine`). Nothing outside this module
branches on a method's name; ``Scenario.method`` names a record of
:data:`METHODS`.

Records:

* ``"proposed"``: the STDO (46) and the law (20)-(62) of the paper. The law
  *without adaptation* of the comparison study is this method with
  ``controller.eta_G = controller.eta_Theta = 0`` (a configuration, not a
  record).
* ``"dobc"``: the DOBC baseline, NDO + backstepping (:mod:`.blocks.dobc`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .blocks.controller import ControllerParams, controller_law, make_controller
from .blocks.dobc import DOBCParams, dobc_law, make_dobc
from .blocks.layout import Layout
from .blocks.ndo import NDO_STATE_LAYOUT, NDOParams, make_ndo, ndo_initial_state
from .blocks.observer import OBSERVER_STATE_LAYOUT, ObserverParams, make_observer

__all__ = ["ControlMethod", "METHODS", "method_of", "register"]


@dataclass(frozen=True)
class ControlMethod:
    """One control method: its blocks, parameters, initial state, checks and compiled kernel.

    Attributes
    ----------
    name, doc : str
        The ``Scenario.method`` value and one line for reports.
    controller_section, observer_section : str
        The ``Scenario`` fields holding the controller's and the observer's
        parameters (also their keys in the loop's run-time ``params``).
    controller_class, observer_class : type
        Their parameter classes.
    make_controller, make_observer : callable
        ``make(params, actuator) -> control.NonlinearIOSystem``, named
        ``"controller"`` / ``"observer"`` by default.
    observer_state_layout : Layout
        The observer's states (the controller's are
        ``params.state_layout``).
    law : callable
        ``law(x_c, inputs, params, actuator)``, with ``.beta1`` and
        ``.beta2`` (the initial state starts the filters on them).
    observer_initial : callable
        ``observer_initial(omega0, observer_params)``: the observer state
        with ``d_hat(0) = 0``.
    controller_initial : callable
        ``controller_initial(scenario) -> {field: value}``: the controller
        states set from the initial condition, beyond e0, the filters and u.
    trim_controller : callable
        ``trim_controller(scenario, xi) -> {field: value}``: the states the
        closed-loop trim's start value sets at attitude ``xi``, beyond e0,
        the filters and u.
    trim_observer : callable or None
        ``trim_observer(g) -> observer state`` at rest with ``g(u) = g``
        balancing the disturbance, or None to keep ``initial_state``'s.
    stops_at_band : bool
        Whether the run stops at the band edge (the law is undefined outside
        the band); else band violations are measured.
    fd_bias : callable
        ``fd_bias(scenario, eps)``: the spurious gain a forward difference of
        step ``eps`` gets from a non-smooth term at the trim (see
        :func:`kkv_analysis.linear.trim.observer_fd_bias`).
    error_gains : callable
        ``error_gains(scenario) -> (k_xi, k_xi0, k_2, k_3, coupling)`` of the
        linearised per-axis error dynamics at the band centre.
    matched : callable or None
        ``matched(scenario) -> scenario`` with this method's gains set by the
        matching rule from the proposed law's (None: the method has none).
    kernel : str or None
        The name of the method's compiled kernel
        (:data:`kkv_analysis.engine.packing.PACKERS`), or None (interconnect
        engine only).
    """

    name: str
    doc: str
    controller_section: str
    observer_section: str
    controller_class: type
    observer_class: type
    make_controller: Callable[[Any, Any], Any]
    make_observer: Callable[[Any, Any], Any]
    observer_state_layout: Layout
    law: Callable[..., Any]
    observer_initial: Callable[[np.ndarray, Any], np.ndarray]
    controller_initial: Callable[[Any], dict]
    trim_controller: Callable[[Any, np.ndarray], dict]
    trim_observer: Callable[[np.ndarray], np.ndarray] | None
    stops_at_band: bool
    fd_bias: Callable[[Any, float], float]
    error_gains: Callable[[Any], tuple[float, float, float, float, float]]
    matched: Callable[[Any], Any] | None = None
    kernel: str | None = None

    def controller_params(self, scenario) -> Any:
        return getattr(scenario, self.controller_section)

    def observer_params(self, scenario) -> Any:
        return getattr(scenario, self.observer_section)

    def controller_state_layout(self, scenario) -> Layout:
        return self.controller_params(scenario).state_layout

    def build_observer(self, scenario):
        return self.make_observer(self.observer_params(scenario), scenario.actuator)

    def build_controller(self, scenario):
        return self.make_controller(self.controller_params(scenario), scenario.actuator)


METHODS: dict[str, ControlMethod] = {}


def register(method: ControlMethod) -> ControlMethod:
    """Add ``method`` to :data:`METHODS` (its name must be new)."""
    if method.name in METHODS:
        raise ValueError(f"a control method named {method.name!r} is registered already")
    METHODS[method.name] = method
    return method


def method_of(scenario) -> ControlMethod:
    """The record of ``scenario.method``."""
    try:
        return METHODS[scenario.method]
    except KeyError:
        raise KeyError(f"no control method {scenario.method!r}; registered: {sorted(METHODS)}") from None


# --------------------------------------------------------------------------- the proposed law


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
))


# --------------------------------------------------------------------------- the DOBC baseline


def _dobc_matched(scenario):
    """The DOBC gains from the proposed law's (DOBCParams.matched_to) and the NDO bandwidth L = k_omega + 3/4."""
    cp = scenario.controller
    return dataclasses.replace(scenario, dobc=DOBCParams.matched_to(cp),
                               ndo=dataclasses.replace(scenario.ndo, L=cp.k_omega + 0.75))


def _dobc_gains(scenario) -> tuple[float, float, float, float, float]:
    c = scenario.dobc  # in angles: coupling 1
    return c.k_xi, c.k_xi0, c.k_omega, c.k_3, 1.0


DOBC = register(ControlMethod(
    name="dobc",
    doc="nonlinear disturbance observer + backstepping (no output mapping, network or adaptation)",
    controller_section="dobc", observer_section="ndo",
    controller_class=DOBCParams, observer_class=NDOParams,
    make_controller=make_dobc, make_observer=make_ndo,
    observer_state_layout=NDO_STATE_LAYOUT,
    law=dobc_law,
    observer_initial=ndo_initial_state,
    controller_initial=lambda scenario: {},
    trim_controller=lambda scenario, xi: {},
    trim_observer=None,
    stops_at_band=False,  # the law is defined outside the band: violations are measured
    fd_bias=lambda scenario, eps: 0.0,  # the NDO is smooth
    error_gains=_dobc_gains,
    matched=_dobc_matched,
    kernel="dobc",
))
