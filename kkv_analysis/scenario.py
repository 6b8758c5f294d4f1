"""A scenario: everything one closed-loop run needs, as one validated object.

A scenario holds the parameters of the four blocks, the initial condition,
the horizon and the integrator settings. Study files (TOML) build scenarios
with :func:`scenario_from_mapping`; working conditions are dotted-key
overrides of a base scenario (:func:`apply_overrides`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping

import numpy as np

from .blocks.actuator import ActuatorParams
from .blocks.controller import ControllerParams
from .blocks.dobc import DOBCParams
from .blocks.hardware import HardwareParams
from .blocks.ndo import NDOParams
from .blocks.observer import ObserverParams
from .blocks.plant import PlantParams
from .blocks.reference import DEG, ReferenceParams, command
from .errors import ConfigError
from .methods import METHODS as _CONTROL_METHODS
from .methods import method_of
from .limits import BYTES_PER_SAMPLE_VALUE, MAX_BREAKPOINTS, MAX_OUTPUT_SAMPLES, check_size
from .parameters import Validated, from_mapping, param

__all__ = ["InitialCondition", "SolverParams", "Scenario", "scenario_from_mapping", "apply_overrides", "deep_merge"]

METHODS = ("RK45", "DOP853", "RK23", "LSODA", "Radau", "BDF", "RK4")
CONTROL_METHODS = tuple(_CONTROL_METHODS)  # the registered control methods (kkv_analysis.methods)


@dataclass(frozen=True)
class InitialCondition(Validated):
    """Initial state of the plant and of the control integrator (Sec. 4)."""

    section = "initial"
    xi_deg: tuple[float, float, float] = param(
        (10.0, 10.0, 1.0), shape=(3,), unit="deg", doc="[θ, ψ, γ](0); Sec. 4: [10, 10, 1]/57.3 rad"
    )
    omega: tuple[float, float, float] = param(
        (0.5, 0.5, 0.5), shape=(3,), unit="rad/s", doc="[wz, wy, wx](0), Sec. 4"
    )
    eta: float = param(0.0, doc="unmeasured state η(0), Sec. 4")
    r: float = param(0.0, domain="nonneg", doc="dynamic signal r(0) (36), Sec. 4")
    u_mode: str = param(
        "consistent", domain="choice", choices=("consistent", "given"),
        doc="u(0) of (62), not given in the paper: g⁻¹(β₂(0)) so that e₃(0) = 0, or the value 'u'",
    )
    u: tuple[float, float, float] = param((0.0, 0.0, 0.0), shape=(3,), doc="u(0) when u_mode = 'given'")

    @cached_property
    def xi(self) -> np.ndarray:
        return np.asarray(self.xi_deg) * DEG


@dataclass(frozen=True)
class SolverParams(Validated):
    """Integrator and run-time guards (every run ends, with a diagnosis if need be)."""

    section = "solver"
    method: str = param(
        "RK45", domain="choice", choices=METHODS,
        doc="integrator: a method of SciPy's initial-value solver, or 'RK4' (the fixed step below); the compiled engine runs RK45 and RK4",
    )
    rtol: float = param(1e-6, domain="open_range", lo=0.0, hi=1.0, doc="relative tolerance")
    atol: float = param(1e-8, domain="positive", doc="absolute tolerance")
    max_step: float = param(0.05, domain="positive", unit="s", doc="largest step the integrator may take")
    fixed_step: float = param(1e-3, domain="positive", unit="s", doc="step of the fixed-step method 'RK4'")
    output_dt: float = param(0.01, domain="positive", unit="s", doc="sampling interval of the returned signals")
    wall_clock_s: float = param(600.0, domain="positive", unit="s", doc="wall-clock budget of one run")
    max_steps: int = param(2_000_000, domain="int", lo=1, doc="step budget of one run")
    singularity_margin_deg: float = param(
        1.0, domain="open_range", lo=0.0, hi=90.0, unit="deg", doc="stop when |θ| > 90° − margin (G singular)"
    )
    actuator_slope_min: float = param(
        1e-6, domain="positive", doc="stop when |dg/du| < this on any axis (g not invertible)"
    )


@dataclass(frozen=True)
class Scenario(Validated):
    """One closed-loop run: blocks, initial condition, horizon, solver."""

    section = ""
    name: str = param("scenario", domain="text", doc="label of the run")
    t_final: float = param(30.0, domain="positive", unit="s", doc="horizon (the default 30 s is ours: the paper's text gives none)")
    plant: PlantParams = param(PlantParams(), doc="true vehicle")
    actuator: ActuatorParams = param(ActuatorParams(), doc="actuator map g (plant, observer and controller)")
    method: str = param(
        "proposed", domain="choice", choices=_CONTROL_METHODS.keys(),  # live: a method registered later is valid
        doc="control method: " + "; ".join(
            f"'{m.name}' ({m.doc})" for m in _CONTROL_METHODS.values()),
    )
    observer: ObserverParams = param(ObserverParams(), doc="STDO (46) (method 'proposed')")
    controller: ControllerParams = param(ControllerParams(), doc="proposed controller (method 'proposed')")
    ndo: NDOParams = param(NDOParams(), doc="nonlinear disturbance observer (method 'dobc')")
    dobc: DOBCParams = param(DOBCParams(), doc="DOBC backstepping law (method 'dobc')")
    reference: ReferenceParams = param(ReferenceParams(), doc="commands and band")
    initial: InitialCondition = param(InitialCondition(), doc="initial condition")
    solver: SolverParams = param(SolverParams(), doc="integrator")
    hardware: HardwareParams = param(HardwareParams(), doc="what the hardware adds: input delay, torque limit, sampled controller (each off by default)")

    @property
    def active_controller(self) -> ControllerParams | DOBCParams:
        """The parameters of the controller block that ``method`` selects (``slices``, ``nstates``)."""
        return method_of(self).controller_params(self)

    def _check(self) -> None:
        xd0 = command(0.0, self.reference)
        off = np.abs(self.initial.xi - xd0)
        band = self.reference.band
        for i in range(3):
            if not off[i] < band[i]:
                self._fail(
                    f"initial.xi_deg[{i}]",
                    f"must lie inside the initial band xi_d(0) +- b = "
                    f"{np.degrees(xd0[i]):g} +- {np.degrees(band[i]):g} deg; got {self.initial.xi_deg[i]:g} deg",
                )
        if abs(self.initial.xi[0]) >= np.pi / 2:
            self._fail("initial.xi_deg[0]", f"(pitch) must satisfy |theta| < 90 deg; got {self.initial.xi_deg[0]:g}")
        if self.solver.output_dt > self.t_final:
            self._fail("solver.output_dt", f"must be <= t_final = {self.t_final:g} s; got {self.solver.output_dt:g}")
        if self.solver.method == "RK4":  # settings that must agree: the fixed step, the horizon, the step budget
            if self.solver.fixed_step > self.t_final:
                self._fail("solver.fixed_step", f"(method 'RK4') must be <= t_final = {self.t_final:g} s; got "
                           f"{self.solver.fixed_step:g} s (one step would overshoot the horizon)")
            needed = math.ceil(self.t_final / self.solver.fixed_step - 1e-9)
            if needed > self.solver.max_steps:
                self._fail("solver.max_steps", f"(method 'RK4') must be >= the {needed:,} steps of "
                           f"t_final / fixed_step = {self.t_final:g} s / {self.solver.fixed_step:g} s, or the run can "
                           f"never reach its horizon; got {self.solver.max_steps:,}")
        delay = self.hardware.input_delay_s
        if delay > 0.0 and self.solver.method == "RK4" and self.solver.fixed_step > delay:
            self._fail("solver.fixed_step", f"(method 'RK4') must be <= hardware.input_delay_s = {delay:g} s, so that "
                       f"every stage reads u(t - tau) from accepted steps (blocks.input_delay); got "
                       f"{self.solver.fixed_step:g} s")
        self.check_sizes()

    @property
    def step_limit(self) -> float:
        """The largest step the adaptive integrators may take [s]: ``solver.max_step``, and at most the input
        delay when there is one (the method of steps, :mod:`kkv_analysis.blocks.input_delay`)."""
        delay = self.hardware.input_delay_s
        return min(self.solver.max_step, delay) if delay > 0.0 else self.solver.max_step

    def check_sizes(self) -> None:
        """The sizes this run implies are within :mod:`kkv_analysis.limits` (no array is allocated to find out).

        Raises
        ------
        ParameterError
            Samples on the output grid above ``MAX_OUTPUT_SAMPLES`` (the
            message gives the estimate and the memory it would take),
            reference breakpoints above ``MAX_BREAKPOINTS``, or as many
            sample instants of a sampled controller.
        """
        n_out = self.t_final / self.solver.output_dt + 1.0
        per_sample = self.controller.nstates + 40  # states and outputs of the loop (a lower bound for the estimate)
        gib = n_out * per_sample * BYTES_PER_SAMPLE_VALUE / 2**30
        check_size(
            "solver.output_dt", "the output samples t_final / solver.output_dt + 1", n_out, MAX_OUTPUT_SAMPLES,
            got=f"t_final = {self.t_final:g} s, solver.output_dt = {self.solver.output_dt:g} s",
            cost=f"at least {gib:.3g} GiB of signals",
        )
        check_size(
            "reference.period_s", "the reference breakpoints 2 t_final / period_s (summed over the axes)",
            self.reference.breakpoint_count(self.t_final), MAX_BREAKPOINTS,
            got=f"reference.period_s = {list(self.reference.period_s)} s, t_final = {self.t_final:g} s",
            cost="each jump restarts the integrator",
        )
        if self.hardware.sampled:
            T = self.hardware.sample_period_s
            check_size(
                "hardware.sample_period_s", "the sample instants t_final / sample_period_s", self.t_final / T,
                MAX_BREAKPOINTS, got=f"hardware.sample_period_s = {T:g} s, t_final = {self.t_final:g} s",
                cost="each instant restarts the integrator",
            )


def deep_merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive merge of TOML tables; ``override`` wins, tables merge."""
    out = copy.deepcopy(dict(base))
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def scenario_from_mapping(mapping: Mapping[str, Any], *, source: str = "<dict>", prefix: str = "") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML table (strict keys)."""
    return from_mapping(Scenario, mapping, source=source, prefix=prefix)


def apply_overrides(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Merge a working condition's overrides into a base scenario table."""
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"overrides must be a table; got {overrides!r}")
    return deep_merge(base, overrides)
