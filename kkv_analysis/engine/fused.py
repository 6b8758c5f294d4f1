"""The fused closed-loop right-hand side, outputs and stop checks, compiled by numba.

Each function composes the blocks' own allocation-free kernels (the ``_into``
forms, which write into arrays the caller preallocated: ``plant_rhs_into``,
the method's observer and law: ``observer_into`` and ``controller_rhs_into``
for the proposed law, ``ndo_into`` and ``dobc_rhs_into`` for the DOBC
baseline; ``reference_signals_into``/``reference_rhs_into``; and what several
blocks read, computed once per evaluation: ``actuator_into`` (g(u), dg/du)
and ``kinematics_into`` (G(xi), its inverse)) in the order of the
interconnect's signal flow, which has no algebraic loop: the plant outputs its
state, the controller outputs its state ``u``, the reference its state (or the
raw command), and the observer's ``d_hat`` depends only on its state and
``omega``. The result is the same function of ``(t, x)`` as the
python-control interconnect's ``_rhs``, without its per-call overhead; each
``_into`` kernel is held to its block's array kernel by
``tests/test_into_kernels.py``. With a transport delay on the control input
(``P.in_delay > 0``, :mod:`kkv_analysis.blocks.input_delay`) the plant is
actuated by g(u(t - tau)), read from the pack's history, while the observer
and the law read g(u(t)); without one the branch is not taken and the history
arrays are never read.

The signals between the blocks live in one scratch array, the workspace
(:data:`WORKSPACE_LAYOUT`, :data:`WS_SIZE`), which the integrator allocates
once per segment and passes down: :func:`closed_loop_rhs_into`,
:func:`outputs_at_into` and :func:`monitor_code_into` allocate nothing.
:func:`closed_loop_rhs`, :func:`outputs_at` and :func:`monitor_code` are the
same with their own arrays (for Python callers and tests).

The argument ``P`` is the named tuple of :func:`~kkv_analysis.engine.packing.pack_scenario`
(the pack class of the method's record). The method-specific parts are chosen
by the pack's type at compile time (``loop_law_into``, ``loop_observer_into``,
``loop_outputs_into``, overloaded on it), so every function here and in
:mod:`.stepper` has one compiled specialisation per method, each kept in
numba's on-disk cache (a jitted function passed as an argument, or a
closure, would not be cached). The method's law and observer are compiled
as functions of their own that the right-hand side calls (their overloads
are ``inline="never"``): numba inlines an overload only after compiling it
standalone to type it (``numba.core.typing.templates``), then types the
inlined copy again, which made the cold compile of the right-hand side
about 1.7 times as long, and the inlined right-hand side was not faster
(its time per evaluation: ``benchmarks/bench_engine.py``);
every function here is compiled with the kernels' error model
(``error_model="numpy"``: a division by zero gives inf or NaN, as in numpy,
which the stop conditions then diagnose), since the ``_into`` kernels are
inlined into them (:func:`~kkv_analysis.blocks.kernel.inline_kernel`);
every offset is derived from the blocks' declared layouts (module constants
for the fixed-size layouts, ``P.plant_lo``, ``P.ctrl_starts``, ``P.u_lo``, ... for
those that depend on the loop's structure). The kernels take the whole state,
workspace and derivative with those offsets, never a slice: inlined here, a
slice is an array view whose reference count numba's pruning cannot remove
(two atomic operations per view and evaluation); with the pack's parameter
tuples (:mod:`.packing`), :func:`closed_loop_rhs_into` counts references only
of its arguments ``x`` and ``dx`` and of the RBF centres for the proposed law,
and none for the DOBC baseline (see :func:`~kkv_analysis.blocks.kernel.inline_kernel`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import overload

from ..blocks.actuator import actuator_into, g_slope_scalar
from ..blocks.controller import (
    CONTROLLER_OUTPUT_LAYOUT,
    CONTROLLER_WORKSPACE_LAYOUT,
    controller_norms_into,
    controller_rhs_into,
)
from ..blocks.dobc import DOBC_WORKSPACE_LAYOUT, dobc_rhs_into
from ..blocks.hardware import saturated_accelerations_into
from ..blocks.input_delay import delayed_input_into
from ..blocks.kinematics import kinematics_into
from ..blocks.layout import Field, Layout
from ..blocks.ndo import ndo_into
from ..blocks.observer import OBSERVER_OUTPUT_LAYOUT, observer_into
from ..blocks.plant import PLANT_INPUT_LAYOUT, PLANT_OUTPUT_LAYOUT, PLANT_STATE_LAYOUT, plant_rhs_into
from ..blocks.reference import REFERENCE_OUTPUT_LAYOUT, reference_rhs_into, reference_signals_into
from .. import stops
from ..closed_loop import LOOP_OUTPUT_BLOCKS, LOOP_OUTPUT_LAYOUT
from ..methods import METHODS

__all__ = ["closed_loop_rhs", "closed_loop_rhs_into", "closed_loop_outputs", "outputs_at", "outputs_at_into",
           "monitor_code", "monitor_code_into", "monitored_slopes", "actuator_slopes", "actuator_slopes_into",
           "state_reference_outputs", "STATE_REFERENCE_OUTPUTS", "N_OUTPUTS", "WORKSPACE_LAYOUT", "WS_SIZE"]

N_OUTPUTS = LOOP_OUTPUT_LAYOUT.size

# monitor codes (0: no stop condition): the numbers of the shared stop conditions (kkv_analysis.stops)
NON_FINITE, BAND_LEFT, SINGULAR, SLOPE = (c.number for c in (stops.NON_FINITE, stops.BAND_LEFT, stops.SINGULAR,
                                                             stops.SLOPE))
assert (stops.NON_FINITE, stops.BAND_LEFT, stops.SINGULAR, stops.SLOPE) == stops.STOPS, "monitor_code's order"

_KIN_SHAPE = (PLANT_STATE_LAYOUT.field("xi").size, PLANT_STATE_LAYOUT.field("omega").size)  # G maps omega to xi'
#: the fused functions' scratch (one preallocated array, passed down): the signals between the blocks and the
#: controller's own scratch
WORKSPACE_LAYOUT = Layout.of(
    Field("reference", (REFERENCE_OUTPUT_LAYOUT.size,), "", "the reference block's outputs"),
    Field("g", (PLANT_INPUT_LAYOUT.size,), "rad/s^2", "the actuator's output g(u) (plant, observer and law read it)"),
    Field("dg", (PLANT_INPUT_LAYOUT.size,), "", "its slope dg/du (the divisor of (61))"),
    Field("G", _KIN_SHAPE, "", "G(xi) of (4), row-major (plant and law read it)"),
    Field("G_inv", _KIN_SHAPE, "", "its inverse, row-major"),
    Field("d_hat", (OBSERVER_OUTPUT_LAYOUT.size,), "rad/s^2", "the observer's output"),
    Field("controller", (CONTROLLER_OUTPUT_LAYOUT.size,), "", "the controller block's outputs"),
    Field("law", (CONTROLLER_WORKSPACE_LAYOUT.size,), "", "the proposed law's scratch"),
    Field("u_plant", (PLANT_INPUT_LAYOUT.size,), "", "the delayed command u(t - tau) the plant is actuated by"),
    Field("dg_plant", (PLANT_INPUT_LAYOUT.size,), "", "the slope at u(t - tau) (unused: g_pair gives both)"),
)
WS_SIZE = WORKSPACE_LAYOUT.size
assert DOBC_WORKSPACE_LAYOUT.size <= CONTROLLER_WORKSPACE_LAYOUT.size, "the DOBC law's scratch is the law field"

# --- offsets, all from the declared layouts
_XI, _OMEGA = PLANT_STATE_LAYOUT.bounds("xi"), PLANT_STATE_LAYOUT.bounds("omega")
_R_XD, _R_XD_DOT = REFERENCE_OUTPUT_LAYOUT.bounds("xi_d"), REFERENCE_OUTPUT_LAYOUT.bounds("xi_d_dot")
_R_UP, _R_LOW = REFERENCE_OUTPUT_LAYOUT.bounds("y_up"), REFERENCE_OUTPUT_LAYOUT.bounds("y_low")
_P_OUT = (0, PLANT_OUTPUT_LAYOUT.size)  # the plant's outputs are its leading states (plant.py)
_O_PLANT, _O_OBS = LOOP_OUTPUT_BLOCKS.bounds("plant"), LOOP_OUTPUT_BLOCKS.bounds("observer")
_O_CTRL, _O_REF = LOOP_OUTPUT_BLOCKS.bounds("controller"), LOOP_OUTPUT_BLOCKS.bounds("reference")
_W_REF, _W_DHAT = WORKSPACE_LAYOUT.bounds("reference"), WORKSPACE_LAYOUT.bounds("d_hat")
_W_CTRL, _W_LAW = WORKSPACE_LAYOUT.bounds("controller"), WORKSPACE_LAYOUT.bounds("law")
_W_G, _W_DG = WORKSPACE_LAYOUT.bounds("g"), WORKSPACE_LAYOUT.bounds("dg")
_W_K, _W_KI = WORKSPACE_LAYOUT.bounds("G"), WORKSPACE_LAYOUT.bounds("G_inv")
_W_UP, _W_DGP = (WORKSPACE_LAYOUT.bounds(n) for n in ("u_plant", "dg_plant"))
assert LOOP_OUTPUT_LAYOUT.size == (PLANT_OUTPUT_LAYOUT.size + OBSERVER_OUTPUT_LAYOUT.size
                                   + CONTROLLER_OUTPUT_LAYOUT.size + REFERENCE_OUTPUT_LAYOUT.size)


@njit(cache=True, error_model="numpy", inline="always")
def _ref_signals_into(t, x, P, ws):
    reference_signals_into(t, x, P.ref_lo, P.offset, P.amplitude, P.period, P.band, P.prefiltered, ws, _W_REF[0])


@njit(cache=True, error_model="numpy", inline="always")
def _shared_into(x, P, ws):
    """What several blocks read, once per evaluation: g(u), dg/du and G(xi), G(xi)^-1 into ``ws``."""
    actuator_into(x, P.u_lo, P.u_hi - P.u_lo, P.act_code, P.act_a, P.act_b, ws, _W_G[0], _W_DG[0])
    kinematics_into(x, P.plant_lo + _XI[0], ws, _W_K[0], _W_KI[0])


@njit(cache=True, error_model="numpy", inline="always")
def _plant_input_into(t, x, P, ws):
    """Overwrite g(u(t)) in ``ws`` with the g the plant is actuated by (called once the observer and the law have
    read g(u(t))): with a transport delay g(u(t - tau)) from the history (:mod:`kkv_analysis.blocks.input_delay`),
    clipped to the torque limit when there is one (:func:`~kkv_analysis.blocks.hardware.saturated_accelerations_into`).
    """
    n = P.u_hi - P.u_lo
    if P.in_delay > 0.0:
        delayed_input_into(t - P.in_delay, x, P.u_lo, n, P.hist_t, P.hist_y, P.hist_n[0], ws, _W_UP[0])
        actuator_into(ws, _W_UP[0], n, P.act_code, P.act_a, P.act_b, ws, _W_G[0], _W_DGP[0])
    if P.torque_limited:
        saturated_accelerations_into(ws, _W_G[0], n, P.J, P.torque_limit)


# --- the proposed law's kernels (ProposedPack)


@njit(cache=True, error_model="numpy", inline="always")
def _stdo_into(x, P, ws, dx):
    """The STDO (46): d_hat into ``ws``, its derivative into ``dx``."""
    observer_into(x, P.obs_lo, P.plant_lo + _OMEGA[0], P.obs_k_d, P.obs_k_p1, P.obs_k_p2, P.obs_eps, P.obs_J,
                  P.obs_sign, ws, _W_G[0], _W_DHAT[0], dx, P.obs_lo)


@njit(cache=True, error_model="numpy", inline="always")
def _proposed_law_into(x, P, ws, dx):
    """The law (20)-(62): dx of the controller, its outputs into ``ws``."""
    controller_rhs_into(
        x, P.ctrl_lo, P.plant_lo + _XI[0], P.plant_lo + _OMEGA[0],
        ws, _W_DHAT[0], _W_REF[0] + _R_XD[0], _W_REF[0] + _R_XD_DOT[0], _W_REF[0] + _R_UP[0], _W_REF[0] + _R_LOW[0],
        _W_G[0], _W_DG[0], _W_K[0], _W_KI[0],
        P.gains, P.ctrl_J, P.ctrl_sign, P.centers, P.width, P.ctrl_starts,
        dx, P.ctrl_lo, _W_CTRL[0], _W_LAW[0],
    )


@njit(cache=True, error_model="numpy", inline="always")
def _proposed_outputs_into(x, P, ws):
    controller_norms_into(x, P.ctrl_lo, P.ctrl_starts, ws, _W_CTRL[0])


# --- the DOBC baseline's kernels (DobcPack)


@njit(cache=True, error_model="numpy", inline="always")
def _ndo_into(x, P, ws, dx):
    ndo_into(x, P.obs_lo, P.plant_lo + _OMEGA[0], P.ndo_L, P.ndo_J, P.ndo_sign, ws, _W_G[0], _W_DHAT[0], dx,
             P.obs_lo)


@njit(cache=True, error_model="numpy", inline="always")
def _dobc_law_into(x, P, ws, dx):
    dobc_rhs_into(
        x, P.ctrl_lo, P.plant_lo + _XI[0], P.plant_lo + _OMEGA[0],
        ws, _W_DHAT[0], _W_REF[0] + _R_XD[0], _W_REF[0] + _R_XD_DOT[0], _W_G[0], _W_DG[0], _W_K[0], _W_KI[0],
        P.dobc_gains, P.dobc_J, P.dobc_sign, dx, P.ctrl_lo, _W_CTRL[0], _W_LAW[0],
    )


@njit(cache=True, error_model="numpy", inline="always")
def _dobc_outputs_into(x, P, ws):
    pass  # dobc_rhs_into wrote every output (the norms and r are 0)


# --- dispatch on the pack's type (one compiled specialisation per method; numba's cache keeps each)

#: kernel set name (``ControlMethod.kernel``) -> (law, observer, outputs)
KERNELS = {
    "proposed": (_proposed_law_into, _stdo_into, _proposed_outputs_into),
    "dobc": (_dobc_law_into, _ndo_into, _dobc_outputs_into),
}


def kernels_of(pack_class) -> tuple:
    """(law, observer, outputs) of the method whose pack is ``pack_class`` (read from the registry at each call,
    so a method registered after this module's import is found)."""
    for m in METHODS.values():
        if m.kernel is not None and m.pack_class is pack_class:
            if m.kernel not in KERNELS:
                raise TypeError(f"method {m.name!r}: no compiled kernel set {m.kernel!r}; sets: {sorted(KERNELS)}")
            return KERNELS[m.kernel]
    raise TypeError(f"no compiled kernels for a pack of type {pack_class}; packs: "
                    f"{[m.pack_class for m in METHODS.values() if m.kernel is not None]}")


def _kernel(P, i):
    return kernels_of(getattr(P, "instance_class", None))[i]


def loop_law_into(x, P, ws, dx):
    """The method's control law: dx of the controller, its outputs into ``ws`` (which must hold the
    reference's signals, the shared values and d_hat already)."""
    return kernels_of(type(P))[0](x, P, ws, dx)


def loop_observer_into(x, P, ws, dx):
    """The method's observer: d_hat into ``ws``, its dynamics into ``dx`` (the shared values in ``ws``)."""
    return kernels_of(type(P))[1](x, P, ws, dx)


def loop_outputs_into(x, P, ws):
    """Complete the controller block's outputs in ``ws`` (those only the outputs need)."""
    return kernels_of(type(P))[2](x, P, ws)


@overload(loop_law_into, inline="never", jit_options={"error_model": "numpy"})
def _loop_law_into(x, P, ws, dx):
    k = _kernel(P, 0)

    def impl(x, P, ws, dx):
        return k(x, P, ws, dx)

    return impl


@overload(loop_observer_into, inline="never", jit_options={"error_model": "numpy"})
def _loop_observer_into(x, P, ws, dx):
    k = _kernel(P, 1)

    def impl(x, P, ws, dx):
        return k(x, P, ws, dx)

    return impl


@overload(loop_outputs_into, inline="always")
def _loop_outputs_into(x, P, ws):
    k = _kernel(P, 2)

    def impl(x, P, ws):
        return k(x, P, ws)

    return impl


@njit(cache=True, error_model="numpy", inline="always")
def _signals_into(t, x, P, ws, dx):
    """Every signal between the blocks at (t, x) into ``ws`` (reference, shared values, d_hat, controller
    outputs), with the observer's and the controller's derivatives into ``dx``."""
    _ref_signals_into(t, x, P, ws)
    _shared_into(x, P, ws)
    loop_observer_into(x, P, ws, dx)
    loop_law_into(x, P, ws, dx)


@njit(cache=True, error_model="numpy")
def closed_loop_rhs_into(t, x, P, ws, dx):
    """dx/dt of the closed loop at (t, x) into ``dx``: plant (8), the method's observer and law, prefilter.

    ``ws`` is scratch of :data:`WS_SIZE` (after the call it holds the
    signals between the blocks at (t, x); with a hardware option its ``g`` is the plant's, :func:`_plant_input_into`).
    No array is allocated.
    """
    _signals_into(t, x, P, ws, dx)
    if P.in_delay > 0.0 or P.torque_limited:  # the hardware's g for the plant (the observer and law have read theirs)
        _plant_input_into(t, x, P, ws)
    plant_rhs_into(
        t, x, P.plant_lo, ws, _W_G[0], _W_K[0], P.J, P.J_true, P.dG, P.A_h, P.B_h, P.d_bias, P.d_amp, P.d_phase,
        P.plant_coeffs, dx, P.plant_lo,
    )
    if P.prefiltered:
        reference_rhs_into(t, x, P.ref_lo, P.offset, P.amplitude, P.period, P.wn, P.zeta, dx, P.ref_lo)
    if P.sample_period > 0.0:  # a sampled controller: the observer's and the law's states held between the
        for i in range(P.obs_lo, P.ctrl_hi):  # instants (blocks.hardware; the driver advances them at each one)
            dx[i] = 0.0


@njit(cache=True, error_model="numpy")
def closed_loop_rhs(t, x, P):
    """dx/dt of the closed loop at (t, x) (a new array; :func:`closed_loop_rhs_into` without one)."""
    dx = np.empty(x.size)
    closed_loop_rhs_into(t, x, P, np.empty(WS_SIZE), dx)
    return dx


@njit(cache=True, error_model="numpy")
def outputs_at_into(t, x, P, ws, dx, out):
    """Closed-loop outputs at (t, x) into ``out``, in the interconnect's output order (N_OUTPUTS values);
    ``ws`` and ``dx`` (the state's size) are scratch.

    The signals come from a call of :func:`closed_loop_rhs_into` (which leaves them in ``ws``), not from a
    second inlined copy of the observer and the law: the outputs are evaluated once per output sample, so the
    plant's derivative it also computes costs little, while a second inlined copy doubled the engine's
    compile time on a cold cache.
    """
    closed_loop_rhs_into(t, x, P, ws, dx)
    loop_outputs_into(x, P, ws)
    for i in range(_P_OUT[1] - _P_OUT[0]):
        out[_O_PLANT[0] + i] = x[P.plant_lo + _P_OUT[0] + i]
    for i in range(_O_OBS[1] - _O_OBS[0]):
        out[_O_OBS[0] + i] = ws[_W_DHAT[0] + i]
    for i in range(_O_CTRL[1] - _O_CTRL[0]):
        out[_O_CTRL[0] + i] = ws[_W_CTRL[0] + i]
    for i in range(_O_REF[1] - _O_REF[0]):
        out[_O_REF[0] + i] = ws[_W_REF[0] + i]


@njit(cache=True, error_model="numpy")
def outputs_at(t, x, P):
    """Closed-loop outputs at (t, x), in the interconnect's output order (N_OUTPUTS values)."""
    out = np.empty(N_OUTPUTS)
    outputs_at_into(t, x, P, np.empty(WS_SIZE), np.empty(x.size), out)
    return out


@njit(cache=True, error_model="numpy", nogil=True)
def closed_loop_outputs(ts, xs, P):
    """Outputs at every sample: (N,) times and (N, n) states -> (N, N_OUTPUTS)."""
    out = np.empty((ts.size, N_OUTPUTS))
    ws = np.empty(WS_SIZE)
    dx = np.empty(xs.shape[1])
    for k in range(ts.size):
        outputs_at_into(ts[k], xs[k], P, ws, dx, out[k])
    return out


#: the outputs :func:`state_reference_outputs` computes: the plant's (its leading states), the controller's ``u``
#: (its state u, the integral control (62)) and the reference block's, as offsets in the loop's output order
_O_U = tuple(_O_CTRL[0] + b for b in CONTROLLER_OUTPUT_LAYOUT.bounds("u"))
STATE_REFERENCE_OUTPUTS = (tuple(range(*_O_PLANT)) + tuple(range(*_O_U)) + tuple(range(*_O_REF)))


@njit(cache=True, error_model="numpy", nogil=True)
def state_reference_outputs(ts, xs, P):
    """The outputs :data:`STATE_REFERENCE_OUTPUTS` at every sample, as :func:`closed_loop_outputs` gives them:
    (N,) times and (N, n) states -> (N, N_OUTPUTS), every other column NaN.

    They need no block but the reference to be evaluated (the plant's outputs and ``u`` are states), so a
    caller that reads only these (the Monte Carlo metrics: ``xi``, ``u``, ``xi_d``, ``y_up``, ``y_low``)
    skips the observer and the law at every sample.
    """
    out = np.full((ts.size, N_OUTPUTS), np.nan)
    ws = np.empty(WS_SIZE)
    for k in range(ts.size):
        x = xs[k]
        _ref_signals_into(ts[k], x, P, ws)
        for i in range(_P_OUT[1] - _P_OUT[0]):
            out[k, _O_PLANT[0] + i] = x[P.plant_lo + _P_OUT[0] + i]
        for i in range(_O_U[1] - _O_U[0]):
            out[k, _O_U[0] + i] = x[P.u_lo + i]
        for i in range(_O_REF[1] - _O_REF[0]):
            out[k, _O_REF[0] + i] = ws[_W_REF[0] + i]
    return out


@njit(cache=True, error_model="numpy")
def actuator_slopes_into(x, P, out):
    """dg/du at the controller's state u (the divisor of (61)) into ``out`` (3)."""
    for i in range(P.u_hi - P.u_lo):
        out[i] = g_slope_scalar(x[P.u_lo + i], P.act_code, P.act_a, P.act_b)


@njit(cache=True, error_model="numpy")
def actuator_slopes(x, P):
    """dg/du at the controller's state u (the divisor of (61))."""
    out = np.empty(P.u_hi - P.u_lo)
    actuator_slopes_into(x, P, out)
    return out


@njit(cache=True, error_model="numpy")
def monitor_code_into(t, x, P, ws, prev_slope, theta_max, slope_min):
    """First stop condition violated at (t, x), as a code (0 = none); ``ws`` is scratch of :data:`WS_SIZE`.

    The conditions of :data:`kkv_analysis.stops.STOPS`, in their order (as ``stops.Monitor.check``), each
    evaluated by the same kernel of :mod:`kkv_analysis.stops` as ``Monitor`` evaluates it: non-finite state,
    band left (``band_margin_of``, ``band_left_at``), |theta| beyond ``theta_max`` (``singular_margin_of``,
    ``singular_at``), and |dg/du| below ``slope_min`` or of changed sign (``slope_bad_at``). When it returns 0, ``ws`` holds
    dg/du at x (:func:`monitored_slopes` reads it).
    """
    for i in range(x.size):
        if not np.isfinite(x[i]):
            return NON_FINITE
    _ref_signals_into(t, x, P, ws)
    i_xi = P.plant_lo + _XI[0]
    if P.band_stop and stops.band_left_at(
            stops.band_margin_of(x, i_xi, _XI[1] - _XI[0], ws, _W_REF[0] + _R_UP[0], _W_REF[0] + _R_LOW[0])):
        return BAND_LEFT
    if stops.singular_at(stops.singular_margin_of(theta_max, x[i_xi])):
        return SINGULAR
    for i in range(P.u_hi - P.u_lo):
        sl = g_slope_scalar(x[P.u_lo + i], P.act_code, P.act_a, P.act_b)
        if stops.slope_bad_at(sl, prev_slope[i], slope_min):
            return SLOPE
        ws[_W_DG[0] + i] = sl
    return 0


@njit(cache=True, error_model="numpy")
def monitored_slopes(P, ws, out):
    """dg/du as :func:`monitor_code_into` left it in ``ws`` (after a 0 return) into ``out``."""
    for i in range(P.u_hi - P.u_lo):
        out[i] = ws[_W_DG[0] + i]


@njit(cache=True, error_model="numpy")
def monitor_code(t, x, P, prev_slope, theta_max, slope_min):
    """:func:`monitor_code_into` with its own scratch."""
    return monitor_code_into(t, x, P, np.empty(WS_SIZE), prev_slope, theta_max, slope_min)
