"""The closed loop: plant, observer, controller and reference, connected by name.

``control.interconnect`` joins the four blocks by signal name (``u[i]``,
``xi[i]``, ``omega[i]``, ``d_hat[i]``, ``xi_d[i]``, ...); every block output
is also a closed-loop output, so no signal is left unused. The loop's
structure depends only on the control method (``Scenario.method``, a record
of :data:`kkv_analysis.methods.METHODS`: the proposed STDO + law, or the
DOBC baseline's NDO + backstepping law, which have the same signal
interface and are swapped by configuration), the
reference form (prefiltered or raw) and the RBF node count; every numerical
value is a run-time parameter (``params``), so one built loop serves a whole
sweep (:meth:`ClosedLoop.params_for`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np

from .blocks.actuator import actuator_inverse
from .blocks.controller import CONTROLLER_INPUT_LAYOUT, CONTROLLER_OUTPUT_LAYOUT
from .blocks.layout import Field, Layout
from .blocks.observer import OBSERVER_OUTPUT_LAYOUT
from .blocks.plant import PLANT_OUTPUT_LAYOUT, PLANT_STATE_LAYOUT, make_plant
from .blocks.reference import REFERENCE_OUTPUT_LAYOUT, make_reference, reference_initial_state, reference_output
from .errors import ParameterError, SimulationTypeError
from .methods import METHODS, method_of
from .parameters import shown
from .scenario import Scenario

__all__ = ["ClosedLoop", "build_closed_loop", "initial_state", "LoopLayout", "loop_layout", "LOOP_OUTPUT_LAYOUT",
           "LOOP_OUTPUT_BLOCKS", "gather"]

BLOCK_ORDER = ("plant", "observer", "controller", "reference")

_BLOCK_OUTPUTS = (PLANT_OUTPUT_LAYOUT, OBSERVER_OUTPUT_LAYOUT, CONTROLLER_OUTPUT_LAYOUT, REFERENCE_OUTPUT_LAYOUT)
#: the closed loop's outputs: every block's outputs, blocks in BLOCK_ORDER
LOOP_OUTPUT_LAYOUT = sum(_BLOCK_OUTPUTS[1:], _BLOCK_OUTPUTS[0])
#: the same outputs grouped by block (offsets of each block's outputs in LOOP_OUTPUT_LAYOUT)
LOOP_OUTPUT_BLOCKS = Layout.of(*(Field(name, (lay.size,)) for name, lay in zip(BLOCK_ORDER, _BLOCK_OUTPUTS)))


@dataclass(frozen=True)
class LoopLayout:
    """The closed loop's state vector: each block's state layout, blocks in :data:`BLOCK_ORDER`.

    python-control names a block's state ``<block>_<state>`` in the
    interconnect (``plant_xi[0]``, ``controller_u[2]``); :meth:`state_labels`
    gives exactly those names, :attr:`blocks` the block-level layout (one
    field per block, for block slices and the kernels' block offsets).
    """

    parts: tuple[tuple[str, Layout], ...]

    @cached_property
    def blocks(self) -> Layout:
        return Layout.of(*(Field(name, (lay.size,)) for name, lay in self.parts))

    def block(self, name: str) -> Layout:
        return dict(self.parts)[name]

    @property
    def size(self) -> int:
        return self.blocks.size

    def state_labels(self) -> list[str]:
        return [lab for name, lay in self.parts for lab in lay.labels(name + "_")]

    def slice(self, block: str, field: str) -> slice:
        """Slice of one field of one block in the closed-loop state vector."""
        b, f = self.blocks.slice(block), self.block(block).slice(field)
        return slice(b.start + f.start, b.start + f.stop)


def loop_layout(scenario: Scenario) -> LoopLayout:
    """The closed-loop state layout of ``scenario``'s structure (the method's blocks from its record)."""
    method = method_of(scenario)
    return LoopLayout((
        ("plant", PLANT_STATE_LAYOUT), ("observer", method.observer_state_layout),
        ("controller", method.controller_state_layout(scenario)), ("reference", scenario.reference.state_layout),
    ))


def gather(target: Layout, **values: np.ndarray) -> np.ndarray:
    """A vector of layout ``target`` from named parts (every field of ``target`` must be given)."""
    out = np.zeros(target.size)
    for f in target.fields:
        out[target.slice(f.name)] = values[f.name]
    return out


@dataclass
class ClosedLoop:
    """A built closed loop and the index maps needed to read its state."""

    system: ct.InterconnectedSystem
    structure: tuple
    scenario: Scenario

    @cached_property
    def state_names(self) -> list[str]:
        return list(self.system.state_labels)

    @cached_property
    def output_names(self) -> list[str]:
        return list(self.system.output_labels)

    @cached_property
    def layout(self) -> LoopLayout:
        """The declared state layout of this loop (checked against the interconnect in ``tests/test_layouts.py``)."""
        return loop_layout(self.scenario)

    @cached_property
    def block_slices(self) -> dict[str, slice]:
        """Slice of the closed-loop state vector owned by each block."""
        out, k = {}, 0
        for sub in self.system.syslist:
            out[sub.name] = slice(k, k + sub.nstates)
            k += sub.nstates
        return out

    def state_index(self, name: str) -> int:
        """Index of a closed-loop state, e.g. ``'plant_xi[0]'``."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise KeyError(f"no state named {name!r}; states are e.g. {self.state_names[:4]}") from None

    def params_for(self, scenario: Scenario) -> dict:
        """Run-time parameter dict for ``scenario`` (checked against the structure)."""
        if structure_of(scenario) != self.structure:
            raise ParameterError(
                f"scenario {scenario.name!r} needs structure {structure_of(scenario)} "
                f"(method, reference.prefilter, controller.rbf.n_nodes) but this loop was built for {self.structure}"
            )
        prm = {"plant": scenario.plant, "plant_actuator": scenario.actuator, "actuator": scenario.actuator}
        for m in METHODS.values():  # every registered method's sections, keyed as its blocks read them
            prm[m.observer_section] = m.observer_params(scenario)
            prm[m.controller_section] = m.controller_params(scenario)
        prm["reference"] = scenario.reference
        return prm

    @cached_property
    def _gather(self) -> tuple[np.ndarray, np.ndarray]:
        """(source of each block input, source of each closed-loop output).

        Both python-control maps are selection matrices here (one 1 per row):
        wiring by name connects each input to exactly one output.
        """
        maps = []
        for m in (self.system.connect_map, self.system.output_map):
            m = np.asarray(m)
            if not (np.all((m != 0).sum(axis=1) == 1) and np.all(m[m != 0] == 1)):
                raise RuntimeError("closed-loop wiring is not a one-to-one selection by name")
            maps.append(np.argmax(m, axis=1))
        return maps[0], maps[1]

    def outputs(self, t: float, x: np.ndarray) -> np.ndarray:
        """Closed-loop outputs at (t, x), robust to NaN in a block's outputs.

        The same fixed-point settling as python-control's interconnect, but
        each signal is *gathered* from the one block output that drives it
        instead of multiplying the whole output vector by the connection
        matrix, where 0 * NaN = NaN would turn one undefined diagnostic (v at
        dg/du = 0) into NaN in every signal. Parameters must already be set
        on the system (``system._update_params``), as they are during a run.
        """
        sysm = self.system
        src, out_src = self._gather
        ulist = np.zeros(len(src))
        ylist = np.zeros(np.asarray(sysm.connect_map).shape[1])
        for _ in range(len(sysm.syslist) + 1):
            xs = ii = oi = 0
            for sub in sysm.syslist:
                ylist[oi:oi + sub.noutputs] = sub._out(t, x[xs:xs + sub.nstates], ulist[ii:ii + sub.ninputs])
                xs += sub.nstates
                ii += sub.ninputs
                oi += sub.noutputs
            new = ylist[src]
            if np.array_equal(new, ulist, equal_nan=True):
                break
            ulist = new
        return ylist[out_src].copy()

    def reference_signals(self, t: float, x: np.ndarray, scenario: Scenario) -> np.ndarray:
        """[xi_d, xi_d_dot, y_up, y_low] at (t, x), from the reference block's function."""
        return reference_output(t, x[self.block_slices["reference"]], scenario.reference)


def structure_of(scenario: Scenario) -> tuple:
    """What fixes the loop's shape: control method, reference form and RBF node count."""
    return (scenario.method, scenario.reference.prefilter, scenario.controller.rbf.n_nodes)


def build_closed_loop(scenario: Scenario) -> ClosedLoop:
    """Interconnect the four blocks of ``scenario`` by signal name.

    Parameters
    ----------
    scenario : Scenario
        Supplies the structure and the default parameter values.

    Returns
    -------
    ClosedLoop
        ``.system`` is the ``control.InterconnectedSystem`` (no inputs; all
        block outputs as outputs).

    Raises
    ------
    SimulationTypeError
        ``scenario`` is not a :class:`~kkv_analysis.scenario.Scenario`.
    """
    if not isinstance(scenario, Scenario):
        raise SimulationTypeError(
            f"build_closed_loop: scenario must be a kkv_analysis.scenario.Scenario; got {shown(scenario)} "
            f"of type {type(scenario).__name__}"
        )
    method = method_of(scenario)
    observer = method.build_observer(scenario)
    controller = method.build_controller(scenario)
    blocks = [make_plant(scenario.plant, scenario.actuator), observer, controller, make_reference(scenario.reference)]
    outlist = LOOP_OUTPUT_LAYOUT.labels()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an unused or unconnected signal is a wiring bug
        system = ct.interconnect(blocks, inplist=[], outlist=outlist, outputs=outlist, name="closed_loop")
    return ClosedLoop(system=system, structure=structure_of(scenario), scenario=scenario)


def initial_state(loop: ClosedLoop, scenario: Scenario) -> np.ndarray:
    """Consistent initial state of the closed loop for ``scenario``.

    * plant: ``[xi0, omega0, eta0]`` of the scenario;
    * observer: the estimate starts at d_hat(0) = 0 (STDO: ``omega_hat(0) =
      omega(0)``, ``p2(0) = 0``; NDO: ``z(0) = -L omega(0)``);
    * reference: prefilter at rest on the initial command;
    * controller: ``e0 = 0`` and, for the proposed law, ``Delta G-hat = 0``,
      ``Theta-hat = 0``, ``r = r0``; filters started on their inputs
      (``beta_f(0) = beta(0)``, so the derivative estimates start at 0
      instead of a spurious ``beta(0)/tau`` spike); ``u(0) = g^-1(beta2(0))``
      (e3(0) = 0) when ``initial.u_mode = 'consistent'``, else the given value.

    Raises
    ------
    ParameterError
        ``u_mode = 'consistent'`` with an actuator map that cannot produce
        beta2(0) (e.g. ``u tanh u`` and a negative demand).
    """
    ic = scenario.initial
    x = np.zeros(loop.system.nstates)
    sl = loop.block_slices
    x[sl["plant"]] = gather(PLANT_STATE_LAYOUT, xi=ic.xi, omega=ic.omega, eta=ic.eta)
    method = method_of(scenario)
    x[sl["observer"]] = method.observer_initial(ic.omega, method.observer_params(scenario))
    cp = method.controller_params(scenario)

    def law(xc, inp):
        return method.law(xc, inp, cp, scenario.actuator)

    x[sl["reference"]] = reference_initial_state(scenario.reference)
    ref = reference_output(0.0, x[sl["reference"]], scenario.reference)
    cs = cp.slices
    xc = np.zeros(cp.nstates)
    for name, value in method.controller_initial(scenario).items():
        xc[cs[name]] = value
    xc[cs["u"]] = ic.u
    inp = gather(
        CONTROLLER_INPUT_LAYOUT, xi=ic.xi, omega=ic.omega, d_hat=0.0,
        **{f.name: ref[REFERENCE_OUTPUT_LAYOUT.slice(f.name)] for f in REFERENCE_OUTPUT_LAYOUT.fields},
    )
    xc[cs["beta1_f"]] = law(xc, inp).beta1
    beta2 = law(xc, inp).beta2
    xc[cs["beta2_f"]] = beta2
    if not np.all(np.isfinite(beta2)):
        # not an actuator problem: the law itself is undefined at the initial state (e.g. a band so narrow
        # that the normalised position s of (20) divides by ~0), whatever u(0) is
        bad = int(np.flatnonzero(~np.isfinite(beta2))[0])
        raise ParameterError(
            f"the control law is undefined at the initial state: beta2(0)[{bad}] = {beta2[bad]:.6g} rad/s^2 "
            f"(beta1(0)[{bad}] = {float(law(xc, inp).beta1[bad]):.6g}), whatever u(0) is; check the band half-width "
            f"reference.band_deg[{bad}] = {scenario.reference.band_deg[bad]:g} deg (Xi (20) divides by it), the initial "
            f"offset initial.xi_deg[{bad}] - xi_d(0)[{bad}] = {np.degrees(ic.xi[bad] - ref[bad]):.6g} deg and the gains"
        )
    if ic.u_mode == "consistent":
        u0 = actuator_inverse(beta2, scenario.actuator)
        if not np.all(np.isfinite(u0)):
            bad = int(np.flatnonzero(~np.isfinite(u0))[0])
            raise ParameterError(
                f"initial.u_mode = 'consistent' needs u(0) = g^-1(beta2(0)), but actuator '{scenario.actuator.kind}' "
                f"cannot produce beta2(0)[{bad}] = {beta2[bad]:.6g} rad/s^2; use initial.u_mode = 'given'"
            )
        xc[cs["u"]] = u0
    x[sl["controller"]] = xc
    return x
