"""The plant's terms at every sample of a run, compiled: what the proof audit reads along a trajectory.

The audit of (67) (:mod:`kkv_analysis.audit.trajectory`) needs, at each of
the ~30,000 output samples of a 30 s run, the plant's own acceleration
``omega'`` (8), the nominal model ``h(omega)`` of (5) the observer uses, the
actuator's ``g(u)`` and the kinematic matrix ``G(xi)`` of (4): the lumped
disturbance the observer (46) estimates is ``omega' - h(omega) - g(u)``.
Evaluated one sample at a time from Python, with numpy on 3-vectors, they
cost most of the proof audit's time (a Python call per 3-vector operation
and sample). :func:`plant_terms_along` makes
one compiled loop of the very same kernels (``plant_rhs``, ``nominal_h``,
``g_map``, ``kinematic_matrix`` of :mod:`kkv_analysis.blocks`), so the values
are those of ``plant_update`` and friends to round-off (numba's loop form of
the 3 x 3 products and its libm ``sin``/``cos`` against numpy's; held by
``tests/test_engine_samples.py``).

It lives in the engine, and not in the audit, so that numba's on-disk cache
of it is kept in step with the kernels it inlines (:mod:`.cache`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..blocks.actuator import ActuatorParams, g_map
from ..blocks.kinematics import kinematic_matrix, nominal_h
from ..blocks.plant import PLANT_INPUT_LAYOUT, PLANT_STATE_LAYOUT, PlantParams, plant_rhs
from ..errors import ParameterError
from ..parameters import shown

__all__ = ["plant_terms_along"]

_N_PLANT, _N_U = PLANT_STATE_LAYOUT.size, PLANT_INPUT_LAYOUT.size
_N_XI, _N_OMEGA = PLANT_STATE_LAYOUT.field("xi").size, PLANT_STATE_LAYOUT.field("omega").size
_XI = PLANT_STATE_LAYOUT.slice("xi")
_OMEGA = PLANT_STATE_LAYOUT.slice("omega")


@njit(cache=True, error_model="numpy")
def _terms(t, x, u, J, J_true, dG, A_h, B_h, d_bias, d_amp, d_phase, coeffs, act_code, act_a, act_b, J_model,
           sign, xi_lo, xi_hi, om_lo, om_hi):
    n = t.shape[0]
    x_dot = np.empty((n, x.shape[1]))
    h = np.empty((n, _N_OMEGA))
    g_u = np.empty((n, _N_U))
    G = np.empty((n, _N_XI, _N_OMEGA))
    for k in range(n):
        x_dot[k] = plant_rhs(t[k], x[k], u[k], J, J_true, dG, A_h, B_h, d_bias, d_amp, d_phase, coeffs, act_code,
                             act_a, act_b)
        h[k] = nominal_h(x[k, om_lo:om_hi], J_model, sign)
        g_u[k] = g_map(u[k], act_code, act_a, act_b)
        G[k] = kinematic_matrix(x[k, xi_lo:xi_hi])
    return x_dot, h, g_u, G


def plant_terms_along(t: np.ndarray, x_plant: np.ndarray, u: np.ndarray, plant: PlantParams,
                      actuator: ActuatorParams, J_model, sign: float) -> dict[str, np.ndarray]:
    """The plant's derivative, h(omega), g(u) and G(xi) at every sample of a run.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    x_plant : ndarray, shape (n, PLANT_STATE_LAYOUT.size)
        The plant's state at each sample, in ``PLANT_STATE_LAYOUT`` order ([xi, omega, eta]).
    u : ndarray, shape (n, PLANT_INPUT_LAYOUT.size)
        The command at each sample [rad/s^2 units of u].
    plant, actuator : PlantParams, ActuatorParams
        The plant's and the actuator's parameters (``plant_update``'s arguments).
    J_model : array_like, shape (3,)
        The nominal inertia of the model ``h`` [kg m^2] (the observer's ``J``).
    sign : float
        The model's sign (:data:`~kkv_analysis.blocks.kinematics.MODEL_SIGN`).

    Returns
    -------
    dict
        ``"x_dot"`` (n, PLANT_STATE_LAYOUT.size): ``plant_update`` at each sample; ``"omega_dot"`` (n, 3) its omega part;
        ``"h"`` (n, 3): ``nominal_h(omega, J_model, sign)``; ``"g_u"`` (n, 3): ``actuator_map(u)``;
        ``"G"`` (n, 3, 3): ``kinematic_matrix(xi)``.
    """
    t = np.ascontiguousarray(t, dtype=float)
    x_plant = np.ascontiguousarray(x_plant, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    n = t.shape[0]
    if t.ndim != 1 or x_plant.shape != (n, _N_PLANT) or u.shape != (n, _N_U):
        raise ParameterError(
            f"plant_terms_along: t must be (n,), x_plant (n, {_N_PLANT}) and u (n, {_N_U}); got shapes {t.shape}, "
            f"{x_plant.shape} and {u.shape}")
    J_model = np.ascontiguousarray(J_model, dtype=float)
    if J_model.shape != (_N_OMEGA,):
        raise ParameterError(
            f"plant_terms_along: J_model must be {_N_OMEGA} inertias [kg m^2]; got {shown(J_model)}")
    a = plant.arrays
    x_dot, h, g_u, G = _terms(t, x_plant, u, a.J, a.J_true, np.ascontiguousarray(a.dG, dtype=float),
                              np.ascontiguousarray(a.A_h, dtype=float), np.ascontiguousarray(a.B_h, dtype=float),
                              a.d_bias, a.d_amp, a.d_phase, a.coeffs, actuator.code, float(actuator.a),
                              float(actuator.b), J_model, float(sign), _XI.start, _XI.stop, _OMEGA.start,
                              _OMEGA.stop)
    return {"x_dot": x_dot, "omega_dot": x_dot[:, _OMEGA], "h": h, "g_u": g_u, "G": G}
