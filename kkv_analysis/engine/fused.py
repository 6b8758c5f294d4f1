"""The fused closed-loop right-hand side, outputs and stop checks, compiled by numba.

Each function composes the blocks' own kernels (``plant_rhs``,
``observer_estimate``/``observer_rhs``, ``controller_kernel``,
``reference_signals``/``reference_rhs``) in the order of the interconnect's
signal flow, which has no algebraic loop: the plant outputs its state, the
controller outputs its state ``u``, the reference its state (or the raw
command), and the observer's ``d_hat`` depends only on its state and
``omega``. The result is the same function of ``(t, x)`` as the
python-control interconnect's ``_rhs``, without its per-call overhead.

The argument ``P`` is the named tuple of :func:`~kkv_analysis.engine.packing.pack_scenario`;
every offset is derived from the blocks' declared layouts (module constants
for the fixed-size layouts, ``P.blocks``/``P.ctrl_starts``/``P.u_lo`` for
those that depend on the loop's structure).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..blocks.actuator import g_slope
from ..blocks.constraint import BAND_EDGE_MARGIN, normalised_position
from ..blocks.controller import CONTROLLER_INPUT_LAYOUT, controller_kernel, controller_output_values
from ..blocks.observer import observer_estimate, observer_rhs
from ..blocks.plant import PLANT_OUTPUT_LAYOUT, PLANT_STATE_LAYOUT, plant_rhs
from ..blocks.reference import REFERENCE_OUTPUT_LAYOUT, reference_rhs, reference_signals
from .. import stops
from ..closed_loop import BLOCK_ORDER, LOOP_OUTPUT_BLOCKS, LOOP_OUTPUT_LAYOUT

__all__ = ["closed_loop_rhs", "closed_loop_outputs", "outputs_at", "monitor_code", "actuator_slopes", "N_OUTPUTS"]

N_OUTPUTS = LOOP_OUTPUT_LAYOUT.size

# monitor codes (0: no stop condition): the numbers of the shared stop conditions (kkv_analysis.stops)
NON_FINITE, BAND_LEFT, SINGULAR, SLOPE = (c.number for c in (stops.NON_FINITE, stops.BAND_LEFT, stops.SINGULAR,
                                                             stops.SLOPE))
assert (stops.NON_FINITE, stops.BAND_LEFT, stops.SINGULAR, stops.SLOPE) == stops.STOPS, "monitor_code's order"

# --- offsets, all from the declared layouts
_PLANT, _OBS, _CTRL, _REF = (BLOCK_ORDER.index(b) for b in ("plant", "observer", "controller", "reference"))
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


@njit(cache=True)
def _ref_signals(t, x, P):
    b = P.blocks
    return reference_signals(t, x[b[_REF]:b[_REF + 1]], P.offset, P.amplitude, P.period, P.band, P.prefiltered)


@njit(cache=True)
def _law(t, x, P):
    b = P.blocks
    xp = x[b[_PLANT]:b[_PLANT + 1]]
    omega = xp[_OMEGA[0]:_OMEGA[1]]
    ref = _ref_signals(t, x, P)
    d_hat = observer_estimate(x[b[_OBS]:b[_OBS + 1]], omega, P.obs_k_d, P.obs_k_p1, P.obs_eps)
    inp = np.empty(_N_IN)
    inp[_I_PLANT[0]:_I_PLANT[1]] = xp[_P_OUT[0]:_P_OUT[1]]
    inp[_I_DHAT[0]:_I_DHAT[1]] = d_hat
    inp[_I_REF[0]:_I_REF[1]] = ref
    law = controller_kernel(x[b[_CTRL]:b[_CTRL + 1]], inp, P.gains, P.ctrl_J, P.ctrl_sign, P.centers, P.width,
                            P.act_code, P.act_a, P.act_b, P.ctrl_starts)
    return law, d_hat, ref


@njit(cache=True)
def closed_loop_rhs(t, x, P):
    """dx/dt of the closed loop at (t, x): plant (8), STDO (46), law (20)-(62), prefilter."""
    b = P.blocks
    law, d_hat, ref = _law(t, x, P)
    u = x[P.u_lo:P.u_hi]
    omega = x[b[_PLANT]:b[_PLANT + 1]][_OMEGA[0]:_OMEGA[1]]
    dx = np.empty(x.size)
    dx[b[_PLANT]:b[_PLANT + 1]] = plant_rhs(
        t, x[b[_PLANT]:b[_PLANT + 1]], u, P.J, P.J_true, P.dG, P.A_h, P.B_h, P.d_bias, P.d_amp, P.d_phase,
        P.plant_coeffs, P.act_code, P.act_a, P.act_b,
    )
    dx[b[_OBS]:b[_OBS + 1]] = observer_rhs(
        x[b[_OBS]:b[_OBS + 1]], omega, u, d_hat, P.obs_k_p2, P.obs_eps, P.obs_J, P.obs_sign, P.act_code, P.act_a,
        P.act_b,
    )
    dx[b[_CTRL]:b[_CTRL + 1]] = law[0]
    if P.prefiltered:
        dx[b[_REF]:b[_REF + 1]] = reference_rhs(t, x[b[_REF]:b[_REF + 1]], P.offset, P.amplitude, P.period, P.wn,
                                                P.zeta)
    return dx


@njit(cache=True)
def outputs_at(t, x, P):
    """Closed-loop outputs at (t, x), in the interconnect's output order (N_OUTPUTS values)."""
    b = P.blocks
    law, d_hat, ref = _law(t, x, P)
    out = np.empty(N_OUTPUTS)
    out[_O_PLANT[0]:_O_PLANT[1]] = x[b[_PLANT]:b[_PLANT + 1]][_P_OUT[0]:_P_OUT[1]]
    out[_O_OBS[0]:_O_OBS[1]] = d_hat
    out[_O_CTRL[0]:_O_CTRL[1]] = controller_output_values(law[1], law[2], law[3], law[4], law[5], law[15], law[16],
                                                          law[17])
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
    b = P.blocks
    xi = x[b[_PLANT]:b[_PLANT + 1]][_XI[0]:_XI[1]]
    ref = _ref_signals(t, x, P)
    s = normalised_position(xi, ref[_R_UP[0]:_R_UP[1]], ref[_R_LOW[0]:_R_LOW[1]])
    if 1.0 - np.max(np.abs(s)) <= BAND_EDGE_MARGIN:
        return BAND_LEFT
    if theta_max - abs(xi[0]) <= 0.0:
        return SINGULAR
    sl = actuator_slopes(x, P)
    for i in range(3):
        if abs(sl[i]) < slope_min or np.sign(sl[i]) != np.sign(prev_slope[i]):
            return SLOPE
    return 0
