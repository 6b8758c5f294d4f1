"""The record of a control method (:class:`ControlMethod`) and the registry it is kept in (:data:`METHODS`).

A method is an observer block and a controller block with the same signal
interface (``OBSERVER_*_LAYOUT``, ``CONTROLLER_INPUT/OUTPUT_LAYOUT``), so the
loop, the simulation, the trim and the studies treat every method alike and
read what differs from its record: the block factories and parameter
classes, the state layouts, the law that gives the initial state, the
trim's start values, the stop checks that apply, the gain rule, the pack of
its compiled kernel and what the reports say about it. Nothing outside a
method's own package (:mod:`kkv_analysis.methods.proposed`,
:mod:`kkv_analysis.methods.dobc`) branches on a method's name;
``Scenario.method`` names a record of :data:`METHODS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from ..blocks.layout import Layout

__all__ = ["ControlMethod", "MethodProse", "METHODS", "method_of", "register"]


@dataclass(frozen=True)
class MethodProse:
    """What the reports say about a method, as rich text (:func:`kkv_analysis.report.typst_doc.rich`).

    Every piece is optional: a report prints what the methods of its study
    provide, in the registry's order, and branches on no method's name.

    Attributes
    ----------
    baseline : tuple
        Paragraphs describing the method as a comparator of the reference
        law (the comparison report's "Baselines and their gains").
    variants : tuple
        Paragraphs on configurations of the method the comparison runs as
        comparators of their own (e.g. the proposed law without adaptation).
    gain_rule : callable or None
        ``gain_rule(rule, scenarios) -> rich text``: the gain rule ``rule``
        (``"matched"`` or ``"explicit"``) in words, for the comparison's
        first scenario's runs ``scenarios`` (``{method name: [scenario as a
        mapping, ...]}``).
    rests_on : callable or None
        ``rests_on(rule) -> str``: what a verdict against this method rests
        on under ``rule`` (the overview prints it beside the verdict).
    """

    baseline: tuple = ()
    variants: tuple = ()
    gain_rule: Callable[[str, Mapping[str, list]], Any] | None = None
    rests_on: Callable[[str], str] | None = None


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
        The name of the method's compiled kernels in the engine
        (:data:`kkv_analysis.engine.fused.KERNELS`), or None (interconnect
        engine only).
    pack : callable or None
        ``pack(scenario, shared) -> named tuple``: the argument of the
        compiled kernels, the method's own parameter values added to
        ``shared`` (the plant, actuator, reference and layout values every
        method's pack holds, :func:`kkv_analysis.engine.packing.shared_fields`).
        Required with ``kernel``.
    pack_class : type or None
        The named tuple ``pack`` returns (the compiled kernels are chosen by
        its type). Required with ``kernel``.
    unadapted : callable or None
        ``unadapted(scenario_mapping) -> bool``: whether a scenario, as a
        mapping, runs this method with its adaptation switched off (the law
        "without the designed control approach" of Sec. 4), or None (the
        method has no adaptation).
    prose : MethodProse
        What the reports say about the method.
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
    pack: Callable[[Any, Mapping[str, Any]], Any] | None = None
    pack_class: type | None = None
    unadapted: Callable[[Mapping[str, Any]], bool] | None = None
    prose: MethodProse = MethodProse()

    def __post_init__(self) -> None:
        if len({self.kernel is None, self.pack is None, self.pack_class is None}) != 1:
            raise ValueError(f"control method {self.name!r}: kernel, pack and pack_class go together (a compiled "
                             f"kernel reads its pack); got kernel={self.kernel!r}, pack={self.pack!r}, "
                             f"pack_class={self.pack_class!r}")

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
