"""The fused closed-loop right-hand side, outputs and stop checks, compiled by numba.

Each function composes the blocks' own kernels (``plant_rhs``, the method's
observer and law: ``observer_estimate``/``observer_rhs`` and
``controller_kernel`` for the proposed law, ``ndo_estimate``/``ndo_rhs`` and
``dobc_kernel`` for the DOBC baseline; ``reference_signals``/``reference_rhs``)
in the order of the interconnect's
signal flow, which has no algebraic loop: the plant outputs its state, the
controller outputs its state ``u``, the reference its state (or the raw
command), and the observer's ``d_hat`` depends only on its state and
``omega``. The result is the same function of ``(t, x)`` as the
python-control interconnect's ``_rhs``, without its per-call overhead.

The argument ``P`` is the named tuple of :func:`~kkv_analysis.engine.packing.pack_scenario`
(a ``ProposedPack`` or a ``DobcPack``). The method-specific parts are chosen
by the pack's type at compile time (``loop_law``, ``loop_observer_rhs``,
``loop_controller_outputs``, overloaded on it), so every function here and in
:mod:`.stepper` has one compiled specialisation per method, each kept in
numba's on-disk cache (a jitted function passed as an argument, or a
closure, would not be cached);
every offset is derived from the blocks' declared layouts (module constants
for the fixed-size layouts, ``P.plant_lo``, ``P.ctrl_starts``, ``P.u_lo``, ... for
those that depend on the loop's structure).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import overload

from ..blocks.actuator import g_slope
from ..blocks.constraint import BAND_EDGE_MARGIN, normalised_position
from ..blocks.controller import CONTROLLER_INPUT_LAYOUT, ControllerLaw, controller_kernel, controller_output_values
from ..blocks.dobc import DOBCLaw, dobc_kernel, dobc_output_values
from ..blocks.ndo import ndo_estimate, ndo_rhs
from ..blocks.observer import observer_estimate, observer_rhs
from ..blocks.plant import PLANT_OUTPUT_LAYOUT, PLANT_STATE_LAYOUT, plant_rhs
from ..blocks.reference import REFERENCE_OUTPUT_LAYOUT, reference_rhs, reference_signals
from .. import stops
from ..closed_loop import LOOP_OUTPUT_BLOCKS, LOOP_OUTPUT_LAYOUT
from .packing import DobcPack, ProposedPack

__all__ = ["closed_loop_rhs", "closed_loop_outputs", "outputs_at", "monitor_code", "actuator_slopes", "N_OUTPUTS"]

N_OUTPUTS = LOOP_OUTPUT_LAYOUT.size

# monitor codes (0: no stop condition): the numbers of the shared stop conditions (kkv_analysis.stops)
NON_FINITE, BAND_LEFT, SINGULAR, SLOPE = (c.number for c in (stops.NON_FINITE, stops.BAND_LEFT, stops.SINGULAR,
                                                             stops.SLOPE))
assert (stops.NON_FINITE, stops.BAND_LEFT, stops.SINGULAR, stops.SLOPE) == stops.STOPS, "monitor_code's order"

# --- offsets, all from the declared layouts
_XI, _OMEGA = PLANT_STATE_LAYOUT.bounds("xi"), PLANT_STATE_LAYOUT.bounds("omega")
_R_UP, _R_LOW = REFERENCE_OUTPUT_LAYOUT.bounds("y_up"), REFERENCE_OUTPUT_LAYOUT.bounds("y_low")
_N_IN = CONTROLLER_INPUT_LAYOUT.size
_I_DHAT = CONTROLLER_INPUT_LAYOUT.bounds("d_hat")
# the controller reads the plant's outputs and the reference's outputs as two contiguous runs of its inputs
_I_PLANT = (CONTROLLER_INPUT_LAYOUT.start("xi"), CONTROLLER_INPUT_LAYOUT.start("xi") + PLANT_OUTPUT_LAYOUT.size)
_I_REF = (CONTROLLER_INPUT_LAYOUT.start("xi_d"), CONTROLLER_INPUT_LAYOUT.start("xi_d") + REFERENCE_OUTPUT_LAYOUT.size)
assert CONTROLLER_INPUT_LAYOUT.labels()[slice(*_I_PLANT)] == PLANT_OUTPUT_LAYOUT.labels()
assert CONTROLLER_INPUT_LAYOUT.labels()[slice(*_I_REF)] == REFERENCE_OUTPUT_LAYOUT.labels()
_P_OUT = (0, PLANT_OUTPUT_LAYOUT.size)  # the plant's outputs are its leading states (plant.py)
_O_PLANT, _O_OBS = LOOP_OUTPUT_BLOCKS.bounds("plant"), LOOP_OUTPUT_BLOCKS.bounds("observer")
_O_CTRL, _O_REF = LOOP_OUTPUT_BLOCKS.bounds("controller"), LOOP_OUTPUT_BLOCKS.bounds("reference")


@njit(cache=True, inline="always")
def _ref_signals(t, x, P):
    return reference_signals(t, x[P.ref_lo:P.ref_hi], P.offset, P.amplitude, P.period, P.band, P.prefiltered)


@njit(cache=True, inline="always")
def _controller_inputs(x, d_hat, ref, P):
    """The controller's inputs (CONTROLLER_INPUT_LAYOUT) from the plant's state, d_hat and the reference."""
    inp = np.empty(_N_IN)
    inp[_I_PLANT[0]:_I_PLANT[1]] = x[P.plant_lo + _P_OUT[0]:P.plant_lo + _P_OUT[1]]
    inp[_I_DHAT[0]:_I_DHAT[1]] = d_hat
    inp[_I_REF[0]:_I_REF[1]] = ref
    return inp


# --- the proposed law's kernels (ProposedPack)

_CL = ControllerLaw._fields
_L_U, _L_E1, _L_E2, _L_E3, _L_V = (_CL.index(n) for n in ("u", "e1", "e2", "e3", "v"))
_L_DG, _L_TH, _L_R = (_CL.index(n) for n in ("dG_hat", "theta_hat", "r"))
_DL = DOBCLaw._fields
_D_U, _D_E1, _D_E2, _D_E3, _D_V = (_DL.index(n) for n in ("u", "e1", "e2", "e3", "v"))
assert _CL[0] == _DL[0] == "dx"


@njit(cache=True, inline="always")
def _proposed_law(t, x, P):
    omega = x[P.plant_lo + _OMEGA[0]:P.plant_lo + _OMEGA[1]]
    ref = _ref_signals(t, x, P)
    d_hat = observer_estimate(x[P.obs_lo:P.obs_hi], omega, P.obs_k_d, P.obs_k_p1, P.obs_eps)
    inp = _controller_inputs(x, d_hat, ref, P)
    law = controller_kernel(x[P.ctrl_lo:P.ctrl_hi], inp, P.gains, P.ctrl_J, P.ctrl_sign, P.centers, P.width,
                            P.act_code, P.act_a, P.act_b, P.ctrl_starts)
    return law, d_hat, ref


@njit(cache=True, inline="always")
def _proposed_observer_rhs(x_obs, omega, u, d_hat, P):
    return observer_rhs(x_obs, omega, u, d_hat, P.obs_k_p2, P.obs_eps, P.obs_J, P.obs_sign, P.act_code, P.act_a,
                        P.act_b)


@njit(cache=True, inline="always")
def _proposed_outputs(law, P):
    return controller_output_values(law[_L_U], law[_L_E1], law[_L_E2], law[_L_E3], law[_L_V], law[_L_DG],
                                    law[_L_TH], law[_L_R])


# --- the DOBC baseline's kernels (DobcPack)


@njit(cache=True, inline="always")
def _dobc_law(t, x, P):
    omega = x[P.plant_lo + _OMEGA[0]:P.plant_lo + _OMEGA[1]]
    ref = _ref_signals(t, x, P)
    d_hat = ndo_estimate(x[P.obs_lo:P.obs_hi], omega, P.ndo_L)
    inp = _controller_inputs(x, d_hat, ref, P)
    law = dobc_kernel(x[P.ctrl_lo:P.ctrl_hi], inp, P.dobc_gains, P.dobc_J, P.dobc_sign, P.act_code, P.act_a,
                      P.act_b)
    return law, d_hat, ref


@njit(cache=True, inline="always")
def _ndo_rhs(x_obs, omega, u, d_hat, P):
    return ndo_rhs(x_obs, omega, u, P.ndo_L, P.ndo_J, P.ndo_sign, P.act_code, P.act_a, P.act_b)


@njit(cache=True, inline="always")
def _dobc_outputs(law, P):
    return dobc_output_values(law[_D_U], law[_D_E1], law[_D_E2], law[_D_E3], law[_D_V])


# --- dispatch on the pack's type (one compiled specialisation per method; numba's cache keeps each)

#: pack class -> (law, observer_rhs, controller outputs)
KERNELS_BY_PACK = {
    ProposedPack: (_proposed_law, _proposed_observer_rhs, _proposed_outputs),
    DobcPack: (_dobc_law, _ndo_rhs, _dobc_outputs),
}


def _kernel(P, i):
    try:
        return KERNELS_BY_PACK[P.instance_class][i]
    except (AttributeError, KeyError):
        raise TypeError(f"no compiled kernels for a pack of type {P}; packs: {list(KERNELS_BY_PACK)}") from None


def loop_law(t, x, P):
    """(law tuple, d_hat, reference signals) at (t, x): the method's observer output and control law."""
    return KERNELS_BY_PACK[type(P)][0](t, x, P)


def loop_observer_rhs(x_obs, omega, u, d_hat, P):
    """The method's observer dynamics."""
    return KERNELS_BY_PACK[type(P)][1](x_obs, omega, u, d_hat, P)


def loop_controller_outputs(law, P):
    """The controller block's outputs (CONTROLLER_OUTPUT_LAYOUT) from the law tuple."""
    return KERNELS_BY_PACK[type(P)][2](law, P)


@overload(loop_law, inline="always")
def _loop_law(t, x, P):
    k = _kernel(P, 0)

    def impl(t, x, P):
        return k(t, x, P)

    return impl


@overload(loop_observer_rhs, inline="always")
def _loop_observer_rhs(x_obs, omega, u, d_hat, P):
    k = _kernel(P, 1)

    def impl(x_obs, omega, u, d_hat, P):
        return k(x_obs, omega, u, d_hat, P)

    return impl


@overload(loop_controller_outputs, inline="always")
def _loop_controller_outputs(law, P):
    k = _kernel(P, 2)

    def impl(law, P):
        return k(law, P)

    return impl


@njit(cache=True)
def closed_loop_rhs(t, x, P):
    """dx/dt of the closed loop at (t, x): plant (8), the method's observer and law, prefilter."""
    law, d_hat, ref = loop_law(t, x, P)
    u = x[P.u_lo:P.u_hi]
    omega = x[P.plant_lo + _OMEGA[0]:P.plant_lo + _OMEGA[1]]
    dx = np.empty(x.size)
    dx[P.plant_lo:P.plant_hi] = plant_rhs(
        t, x[P.plant_lo:P.plant_hi], u, P.J, P.J_true, P.dG, P.A_h, P.B_h, P.d_bias, P.d_amp, P.d_phase,
        P.plant_coeffs, P.act_code, P.act_a, P.act_b,
    )
    dx[P.obs_lo:P.obs_hi] = loop_observer_rhs(x[P.obs_lo:P.obs_hi], omega, u, d_hat, P)
    dx[P.ctrl_lo:P.ctrl_hi] = law[0]
    if P.prefiltered:
        dx[P.ref_lo:P.ref_hi] = reference_rhs(t, x[P.ref_lo:P.ref_hi], P.offset, P.amplitude, P.period, P.wn,
                                                P.zeta)
    return dx


@njit(cache=True)
def outputs_at(t, x, P):
    """Closed-loop outputs at (t, x), in the interconnect's output order (N_OUTPUTS values)."""
    law, d_hat, ref = loop_law(t, x, P)
    out = np.empty(N_OUTPUTS)
    out[_O_PLANT[0]:_O_PLANT[1]] = x[P.plant_lo + _P_OUT[0]:P.plant_lo + _P_OUT[1]]
    out[_O_OBS[0]:_O_OBS[1]] = d_hat
    out[_O_CTRL[0]:_O_CTRL[1]] = loop_controller_outputs(law, P)
    out[_O_REF[0]:_O_REF[1]] = ref
    return out


@njit(cache=True, nogil=True)
def closed_loop_outputs(ts, xs, P):
    """Outputs at every sample: (N,) times and (N, n) states -> (N, N_OUTPUTS)."""
    out = np.empty((ts.size, N_OUTPUTS))
    for k in range(ts.size):
        out[k] = outputs_at(ts[k], xs[k], P)
    return out


@njit(cache=True)
def actuator_slopes(x, P):
    """dg/du at the controller's state u (the divisor of (61))."""
    return g_slope(x[P.u_lo:P.u_hi], P.act_code, P.act_a, P.act_b)


@njit(cache=True)
def monitor_code(t, x, P, prev_slope, theta_max, slope_min):
    """First stop condition violated at (t, x), as a code (0 = none).

    The conditions of :data:`kkv_analysis.stops.STOPS`, in their order (as ``stops.Monitor.check``):
    non-finite state, band left (1 - max|s| <= BAND_EDGE_MARGIN), |theta| beyond
    ``theta_max``, and |dg/du| below ``slope_min`` or of changed sign.
    """
    for i in range(x.size):
        if not np.isfinite(x[i]):
            return NON_FINITE
    xi = x[P.plant_lo + _XI[0]:P.plant_lo + _XI[1]]
    ref = _ref_signals(t, x, P)
    s = normalised_position(xi, ref[_R_UP[0]:_R_UP[1]], ref[_R_LOW[0]:_R_LOW[1]])
    if P.band_stop and 1.0 - np.max(np.abs(s)) <= BAND_EDGE_MARGIN:
        return BAND_LEFT
    if theta_max - abs(xi[0]) <= 0.0:
        return SINGULAR
    sl = actuator_slopes(x, P)
    for i in range(3):
        if abs(sl[i]) < slope_min or np.sign(sl[i]) != np.sign(prev_slope[i]):
            return SLOPE
    return 0
