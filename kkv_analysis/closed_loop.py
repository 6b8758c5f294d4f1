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

The user's own blocks
---------------------
``build_closed_loop(scenario, controller=..., observer=...)`` puts any
``control.NonlinearIOSystem`` (a ``control.nlsys``, or a ``control.ss``) in
place of the method's controller or observer. The signal *names* are the
contract (:func:`check_user_block`):

* a controller reads any of ``xi, omega, d_hat, xi_d, xi_d_dot, y_up,
  y_low`` (each ``[0..2]``; it need not read them all) and must output
  ``u[0..2]``; the proposed law's diagnostic outputs ``e1, e2, e3, v,
  dG_norm, theta_norm, r`` are optional, and any other output it has is kept
  as a loop output under its own name (a name another block outputs is an
  error);
* an observer reads any of ``omega, u`` and must output ``d_hat[0..2]``.

A block is renamed ``"controller"`` / ``"observer"`` in the loop (its states
are ``controller_<state>``). Its initial state is ``controller_x0`` /
``observer_x0`` (default zeros): the loop fills in nothing else, and it does
not derive a user block's state from the initial condition. The block's own
``params`` are its defaults; their keys must differ from the loop's
run-time parameter keys (:meth:`ClosedLoop.params_for`). With the paper's
controller and a user observer, ``u(0)`` is still made consistent with
``d_hat(0) = 0``. Stops (:mod:`kkv_analysis.stops`): a user controller's
run stops on a non-finite state or the kinematic singularity; the band is
measured, not a stop, and the actuator slope is not checked (a user law
need not divide by dg/du). A user loop runs on the interconnect engine only:
the compiled engine needs a registered kernel.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np

from .blocks.actuator import actuator_inverse
from .blocks.controller import CONTROLLER_INPUT_LAYOUT, CONTROLLER_OUTPUT_LAYOUT
from .blocks.external import ExternalInputs, no_external_params
from .blocks.input_delay import HISTORY_KEY
from .blocks.kernel import interpreted
from .blocks.layout import Field, Layout
from .blocks.observer import OBSERVER_INPUT_LAYOUT, OBSERVER_OUTPUT_LAYOUT
from .blocks.plant import PLANT_OUTPUT_LAYOUT, PLANT_STATE_LAYOUT, make_plant, plant_state
from .blocks.reference import (
    REFERENCE_OUTPUT_LAYOUT, make_reference, reference_initial_state, reference_output, series_reference_initial_state,
    series_reference_output,
)
from .errors import BlockInterfaceError, ParameterError, SimulationTypeError
from .methods import METHODS, method_of
from .parameters import shown
from .scenario import Scenario

__all__ = ["ClosedLoop", "build_closed_loop", "initial_state", "LoopLayout", "loop_layout", "LOOP_OUTPUT_LAYOUT",
           "LOOP_OUTPUT_BLOCKS", "gather", "UserBlocks", "check_user_block", "layout_of_labels",
           "CONTROLLER_REQUIRED_OUTPUTS", "OBSERVER_REQUIRED_OUTPUTS"]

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


# --------------------------------------------------------------------------- the user's own blocks

#: what a user's controller must output (the plant's and the observer's input u)
CONTROLLER_REQUIRED_OUTPUTS = tuple(CONTROLLER_OUTPUT_LAYOUT.field("u").labels())
#: what a user's observer must output (the controller's input d_hat)
OBSERVER_REQUIRED_OUTPUTS = tuple(OBSERVER_OUTPUT_LAYOUT.labels())
_ROLES = {
    # role: (inputs it may read, outputs it must give, the loop's outputs of the other blocks it must not give)
    "controller": (CONTROLLER_INPUT_LAYOUT, CONTROLLER_REQUIRED_OUTPUTS,
                   PLANT_OUTPUT_LAYOUT + OBSERVER_OUTPUT_LAYOUT + REFERENCE_OUTPUT_LAYOUT),
    "observer": (OBSERVER_INPUT_LAYOUT, OBSERVER_REQUIRED_OUTPUTS,
                 PLANT_OUTPUT_LAYOUT + CONTROLLER_OUTPUT_LAYOUT + REFERENCE_OUTPUT_LAYOUT),
}
#: run-time parameter keys of the loop (a user block's own params must use other keys)
LOOP_PARAM_KEYS = frozenset({"plant", "plant_actuator", "actuator", "reference", "hardware", HISTORY_KEY, *no_external_params()})


def _groups(labels) -> str:
    """``['xi[0]', 'xi[1]', 'xi[2]', 'r']`` -> ``'xi[0..2], r'``."""
    out: list[str] = []
    for f in layout_of_labels(list(labels)).fields:
        out.append(f"{f.name}[0..{f.shape[0] - 1}]" if len(f.shape) == 1 else f.name)
    return ", ".join(out)


def _listed(labels) -> str:
    labels = list(labels)
    lay = _try_layout(labels)
    return _groups(labels) if lay is not None else ", ".join(map(repr, labels))


def check_user_block(block: object, role: str, param_keys=LOOP_PARAM_KEYS) -> None:
    """``block`` fits the loop as its ``role`` (``"controller"`` or ``"observer"``), by signal name.

    Raises
    ------
    SimulationTypeError
        ``block`` is not a ``control.NonlinearIOSystem``.
    BlockInterfaceError
        It reads a signal the loop does not have for that role (extra), lacks
        a required output (missing), outputs a signal another block outputs,
        or has a ``params`` key that the loop's run-time parameters use. The
        message names the signals and what was expected.
    """
    allowed, required, others = _ROLES[role]
    if not isinstance(block, ct.NonlinearIOSystem):
        raise SimulationTypeError(
            f"build_closed_loop: {role} must be a control.NonlinearIOSystem (control.nlsys or control.ss) with the "
            f"{role}'s signal names; got {shown(block)} of type {type(block).__name__}"
        )
    name = f"{role} block {block.name!r}"
    ins, outs = list(block.input_labels), list(block.output_labels)
    extra = [s for s in ins if s not in set(allowed.labels())]
    missing = [s for s in required if s not in outs]
    problems = []
    if extra:
        problems.append(f"reads {', '.join(map(repr, extra))}, which the loop does not give a {role}")
    if missing:
        problems.append(f"lacks the output(s) {', '.join(map(repr, missing))}")
    clash = [s for s in outs if s in set(others.labels())]
    if clash:
        problems.append(f"outputs {', '.join(map(repr, clash))}, which another block of the loop outputs")
    dup = sorted({s for s in ins if ins.count(s) > 1} | {s for s in outs if outs.count(s) > 1})
    if dup:
        problems.append(f"names {', '.join(map(repr, dup))} twice")
    if problems:
        optional = ""
        if role == "controller":
            optional = (f"; optional outputs: {_groups([s for s in CONTROLLER_OUTPUT_LAYOUT.labels() if s not in required])}"
                        " (or any name no other block outputs)")
        raise BlockInterfaceError(
            f"{name} does not fit the loop: it {'; it '.join(problems)}. A {role} may read {_groups(allowed.labels())} "
            f"(any of them) and must output {_groups(required)}{optional}; it has inputs [{_listed(ins)}] and outputs "
            f"[{_listed(outs)}]"
        )
    taken = sorted(set(block.params) & set(param_keys))
    if taken:
        raise BlockInterfaceError(
            f"{name}: its params key(s) {taken} are run-time parameter keys of the loop, which would override them; "
            f"rename them (the loop uses {sorted(param_keys)})"
        )


def _try_layout(labels: list[str]) -> Layout | None:
    fields: list[Field] = []
    k = 0
    while k < len(labels):
        lab = labels[k]
        if lab.isidentifier():
            fields.append(Field(lab, ()))
            k += 1
            continue
        base, sep, rest = lab.partition("[")
        if not (sep and base.isidentifier() and rest == "0]"):
            return None
        n = 1
        while k + n < len(labels) and labels[k + n] == f"{base}[{n}]":
            n += 1
        fields.append(Field(base, (n,)))
        k += n
    try:
        return Layout(tuple(fields))
    except ValueError:
        return None


def layout_of_labels(labels: list[str]) -> Layout:
    """The layout of a user block's signals or states from its python-control labels.

    ``x[0], x[1], ...`` (numbered from 0, consecutive) is a vector field ``x``,
    a plain identifier a scalar field; labels of another form make one
    vector field ``"states"`` of the whole size (its labels then differ from
    the block's, which stay the loop's names).
    """
    lay = _try_layout(list(labels))
    return lay if lay is not None else Layout.of(Field("states", (len(labels),)))


@dataclass(frozen=True)
class UserBlocks:
    """The user's own blocks of a loop (None: the method's block) and their initial states."""

    controller: ct.NonlinearIOSystem | None = None
    observer: ct.NonlinearIOSystem | None = None
    controller_x0: np.ndarray | None = None
    observer_x0: np.ndarray | None = None

    @property
    def roles(self) -> tuple[str, ...]:
        return tuple(r for r in ("controller", "observer") if getattr(self, r) is not None)


def _x0(block, x0, role: str) -> np.ndarray | None:
    if block is None:
        if x0 is not None:
            raise ParameterError(f"build_closed_loop: {role}_x0 is only used with a user {role} block; got {shown(x0)}")
        return None
    if x0 is None:
        return np.zeros(block.nstates)
    v = np.asarray(x0, dtype=float).reshape(-1)
    if v.size != block.nstates or not np.all(np.isfinite(v)):
        raise ParameterError(
            f"build_closed_loop: {role}_x0 must be {block.nstates} finite values (the states "
            f"{list(block.state_labels)} of {role} block {block.name!r}); got {shown(x0)}"
        )
    return v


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
    user: UserBlocks | None = None

    def user_block(self, role: str) -> ct.NonlinearIOSystem | None:
        """The user's own block in ``role`` (``"controller"``, ``"observer"``), or None for the method's."""
        return None if self.user is None else getattr(self.user, role)

    @property
    def stops_at_band(self) -> bool:
        """Whether a run stops at the band edge: the method's law is undefined beyond it (a user law: no)."""
        return self.user_block("controller") is None and method_of(self.scenario).stops_at_band

    @property
    def checks_actuator_slope(self) -> bool:
        """Whether a run stops where dg/du vanishes: the method's laws divide by it (61); a user law need not."""
        return self.user_block("controller") is None

    @cached_property
    def u_outputs(self) -> np.ndarray:
        """Indices of ``u[0..2]`` in the loop's outputs."""
        return np.array([self.output_names.index(n) for n in CONTROLLER_REQUIRED_OUTPUTS])

    @cached_property
    def state_names(self) -> list[str]:
        return list(self.system.state_labels)

    @cached_property
    def output_names(self) -> list[str]:
        return list(self.system.output_labels)

    @cached_property
    def layout(self) -> LoopLayout:
        """The declared state layout of this loop (checked against the interconnect in ``tests/test_layouts.py``)."""
        lay = loop_layout(self.scenario)
        if self.user is None:
            return lay
        parts = dict(lay.parts)
        for role in self.user.roles:
            parts[role] = layout_of_labels(list(getattr(self.user, role).state_labels))
        return LoopLayout(tuple((name, parts[name]) for name, _ in lay.parts))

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

    def params_for(self, scenario: Scenario, external: ExternalInputs | None = None) -> dict:
        """Run-time parameter dict for ``scenario`` (checked against the structure) and the run's external inputs.

        The keys of the external inputs (:mod:`kkv_analysis.blocks.external`) are always set (None without them),
        so that a run never inherits the series of an earlier one.
        """
        if structure_of(scenario) != self.structure:
            raise ParameterError(
                f"scenario {scenario.name!r} needs structure {structure_of(scenario)} "
                f"(method, reference.prefilter, controller.rbf.n_nodes) but this loop was built for {self.structure}"
            )
        prm = {"plant": scenario.plant, "plant_actuator": scenario.actuator, "actuator": scenario.actuator,
               "hardware": scenario.hardware}
        for m in METHODS.values():  # every registered method's sections, keyed as its blocks read them
            prm[m.observer_section] = m.observer_params(scenario)
            prm[m.controller_section] = m.controller_params(scenario)
        prm["reference"] = scenario.reference
        if external is not None:
            external.check(scenario.reference)
        prm.update(no_external_params() if external is None else external.params())
        prm[HISTORY_KEY] = None  # no delayed input (the driver of a delayed run sets its history): never an earlier run's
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

    def reference_signals(
        self, t: float, x: np.ndarray, scenario: Scenario, external: ExternalInputs | None = None
    ) -> np.ndarray:
        """[xi_d, xi_d_dot, y_up, y_low] at (t, x), from the reference block's function (on the series, if given)."""
        xr = x[self.block_slices["reference"]]
        if external is not None and external.reference is not None:
            return series_reference_output(t, xr, scenario.reference, external)
        return reference_output(t, xr, scenario.reference)


def structure_of(scenario: Scenario) -> tuple:
    """What fixes the loop's shape: control method, reference form and RBF node count."""
    return (scenario.method, scenario.reference.prefilter, scenario.controller.rbf.n_nodes)


def build_closed_loop(
    scenario: Scenario,
    *,
    controller: ct.NonlinearIOSystem | None = None,
    observer: ct.NonlinearIOSystem | None = None,
    controller_x0=None,
    observer_x0=None,
) -> ClosedLoop:
    """Interconnect the four blocks of ``scenario`` by signal name.

    Parameters
    ----------
    scenario : Scenario
        Supplies the structure and the default parameter values.
    controller, observer : control.NonlinearIOSystem, optional
        The user's own block in place of the method's (module docstring:
        the signal names it may read and must output).
    controller_x0, observer_x0 : array_like, optional
        Initial state of the user's block (default zeros).

    Returns
    -------
    ClosedLoop
        ``.system`` is the ``control.InterconnectedSystem`` (no inputs; all
        block outputs as outputs, blocks in :data:`BLOCK_ORDER`).

    Raises
    ------
    SimulationTypeError
        ``scenario`` is not a :class:`~kkv_analysis.scenario.Scenario`, or a
        user block is not a ``control.NonlinearIOSystem``.
    BlockInterfaceError
        A user block does not fit (:func:`check_user_block`).
    """
    if not isinstance(scenario, Scenario):
        raise SimulationTypeError(
            f"build_closed_loop: scenario must be a kkv_analysis.scenario.Scenario; got {shown(scenario)} "
            f"of type {type(scenario).__name__}"
        )
    method = method_of(scenario)
    user = None
    if controller is not None or observer is not None or controller_x0 is not None or observer_x0 is not None:
        keys = set(LOOP_PARAM_KEYS)
        for m in METHODS.values():
            keys |= {m.observer_section, m.controller_section}
        for role, block in (("controller", controller), ("observer", observer)):
            if block is not None:
                check_user_block(block, role, keys)
        user = UserBlocks(
            controller=_renamed(controller, "controller"), observer=_renamed(observer, "observer"),
            controller_x0=_x0(controller, controller_x0, "controller"), observer_x0=_x0(observer, observer_x0, "observer"),
        )
    observer = user.observer if user is not None and user.observer is not None else method.build_observer(scenario)
    controller = user.controller if user is not None and user.controller is not None else method.build_controller(scenario)
    blocks = [make_plant(scenario.plant, scenario.actuator), observer, controller, make_reference(scenario.reference)]
    outlist = LOOP_OUTPUT_LAYOUT.labels() if user is None else [lab for b in blocks for lab in b.output_labels]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an unused or unconnected signal is a wiring bug
        system = ct.interconnect(blocks, inplist=[], outlist=outlist, outputs=outlist, name="closed_loop")
    return ClosedLoop(system=system, structure=structure_of(scenario), scenario=scenario, user=user)


def _renamed(block, role: str):
    """``block`` named ``role`` (a copy when its name differs), so its states are ``<role>_<state>``."""
    if block is None or block.name == role:
        return block
    return block.copy(name=role)


def initial_state(loop: ClosedLoop, scenario: Scenario, external: ExternalInputs | None = None) -> np.ndarray:
    """Consistent initial state of the closed loop for ``scenario`` (and the run's external inputs).

    A user block starts at its ``controller_x0`` / ``observer_x0`` (see
    :func:`build_closed_loop`); with an external reference series the
    prefilter starts at rest on the series' ``c(0)``.

    * plant: ``[xi0, omega0, eta0]`` of the scenario;
    * observer: the estimate starts at d_hat(0) = 0 (STDO: ``omega_hat(0) =
      omega(0)``, ``p2(0) = 0``; NDO: ``z(0) = -L omega(0)``);
    * reference: prefilter at rest on the initial command;
    * controller: ``e0 = 0`` and, for the proposed law, ``Delta G-hat = 0``,
      ``Theta-hat = 0``, ``r = r0``; filters started on their inputs
      (``beta_f(0) = beta(0)``, so the derivative estimates start at 0
      instead of a spurious ``beta(0)/tau`` spike); ``u(0) = g^-1(beta2(0))``
      (e3(0) = 0) when ``initial.u_mode = 'consistent'``, else the given value.

    The blocks' kernels run interpreted here (:func:`~.blocks.kernel.interpreted`): four evaluations do not
    justify compiling the law on a cold cache, which was most of a first run's wait.

    Raises
    ------
    ParameterError
        ``u_mode = 'consistent'`` with an actuator map that cannot produce
        beta2(0) (e.g. ``u tanh u`` and a negative demand).
    """
    with interpreted():
        return _initial_state(loop, scenario, external)


def _initial_state(loop: ClosedLoop, scenario: Scenario, external: ExternalInputs | None) -> np.ndarray:
    """:func:`initial_state`'s computation."""
    ic = scenario.initial
    x = np.zeros(loop.system.nstates)
    sl = loop.block_slices
    x[sl["plant"]] = plant_state(xi=ic.xi, omega=ic.omega, eta=ic.eta)
    method = method_of(scenario)
    user = loop.user or UserBlocks()
    if user.observer is not None:
        x[sl["observer"]] = user.observer_x0
    else:
        x[sl["observer"]] = method.observer_initial(ic.omega, method.observer_params(scenario))
    if external is not None and external.reference is not None:
        x[sl["reference"]] = series_reference_initial_state(scenario.reference, external)
    else:
        x[sl["reference"]] = reference_initial_state(scenario.reference)
    if user.controller is not None:
        x[sl["controller"]] = user.controller_x0
        return x
    cp = method.controller_params(scenario)

    def law(xc, inp):
        return method.law(xc, inp, cp, scenario.actuator)

    ref = loop.reference_signals(0.0, x, scenario, external)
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
