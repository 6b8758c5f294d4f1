"""Plant block: KKV attitude dynamics with uncertainty, eqs (1), (2), (8).

State ``[xi (3), omega (3), eta]``, input ``u`` (3), outputs ``xi``, ``omega``.

Implemented equations (acceleration level, as in (8)):

* ``xi' = (G(xi) + Delta G) omega`` -- (4), (8); Delta G constant
  (Assumption 2).
* ``omega' = J_true^-1 (f_euler(omega; J_true) + J g(u) + d0(t))
  + Delta h(xi, omega) + chi(xi, omega, eta)`` -- (1), (6), (8). ``J`` is the
  nominal inertia; the actuator map g of Section 4 is at acceleration level
  (``g = J^-1 g_bar`` in (6)), so the physical torque is ``J g(u)``. With
  ``inertia_scale = 1`` this is exactly ``h + g(u) + d + Delta h + chi``.
  The gyroscopic term is the physical one of (1) (see ``kinematics``).
* ``eta' = -a_eta eta + b_xi theta psi gamma + b_w wx wy wz`` -- the
  unmeasured dynamics of Section 4 (a_eta = 3, b = 1 there).
* ``chi = c_xi xi sin(w_chi t) + c_eta eta (xi + omega)`` -- Section 4
  (c_xi = 0.5, w_chi = 1 rad/s, c_eta = 1 there).
* ``d0(t) = s_d (bias + amplitude sin(w_d t + phase))`` [N m], ordered
  [z, y, x] like omega -- Section 4: bias (0.02, 0.03, 0.04), amplitude
  (0.04, 0.03, 0.02), w_d = 6.28/5 rad/s.
* ``Delta h = A_h omega + B_h sin(xi)`` -- our parameterisation of the
  unmodelled part of h (Table 1, which held its values, is lost).

:func:`plant_rhs_into` is the one place these equations are written (a numba
``register_jitable`` kernel, see ``kinematics``): the compiled engine inlines
it, and the block's :func:`plant_update` runs it compiled through
:func:`plant_rhs` (with the actuator's and the kinematics' kernels, composed as
the engine composes them).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np

from ..errors import ParameterError
from ..parameters import Validated, param
from .actuator import ActuatorParams, actuator_into, actuator_map
from .external import DISTURBANCE_KEY
from .hardware import saturated_accelerations_into
from .input_delay import HISTORY_KEY
from .kernel import compiled, inline_kernel, kernel
from .kinematics import gyroscopic_euler_axis, kinematics_into
from .layout import Field, Layout

__all__ = [
    "PlantParams",
    "plant_update",
    "plant_output",
    "plant_state",
    "plant_rhs",
    "plant_rhs_into",
    "disturbance_torque",
    "disturbance_axis",
    "coupled_uncertainty",
    "chi_axis",
    "make_plant",
    "PLANT_STATES",
    "PLANT_OUTPUTS",
    "PLANT_STATE_LAYOUT",
    "PLANT_INPUT_LAYOUT",
    "PLANT_OUTPUT_LAYOUT",
]

_ZERO3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

_XI = Field("xi", (3,), "rad", "attitude [theta, psi, gamma] (pitch, yaw, roll)")
_OMEGA = Field("omega", (3,), "rad/s", "body rates [wz, wy, wx]")
#: states: xi, omega and the unmeasured state eta of Sec. 4
PLANT_STATE_LAYOUT = Layout.of(_XI, _OMEGA, Field("eta", (), "", "unmeasured dynamics eta (Sec. 4)"))
#: input: the command u (the actuator map g turns it into an acceleration)
PLANT_INPUT_LAYOUT = Layout.of(Field("u", (3,), "", "command u (F of the paper)"))
#: outputs: the measured xi and omega
PLANT_OUTPUT_LAYOUT = Layout.of(_XI, _OMEGA)
PLANT_STATES = PLANT_STATE_LAYOUT.labels()
PLANT_OUTPUTS = PLANT_OUTPUT_LAYOUT.labels()
_S_XI, _S_OMEGA = PLANT_STATE_LAYOUT.bounds("xi"), PLANT_STATE_LAYOUT.bounds("omega")
_S_ETA = PLANT_STATE_LAYOUT.start("eta")
_N = PLANT_STATE_LAYOUT.size
_N_AXES = _XI.size  # the three body axes
# the outputs are the leading states (a view, not a copy, on the interconnect's hot path)
_OUT = slice(0, PLANT_OUTPUT_LAYOUT.size)
assert PLANT_STATES[_OUT] == PLANT_OUTPUTS, "plant outputs must be the leading states"


@dataclass(frozen=True)
class PlantParams(Validated):
    """The true vehicle: inertia, uncertainty, disturbance, unmodelled dynamics."""

    section = "plant"
    inertia: tuple[float, float, float] = param(
        (1.0, 0.5, 0.2), shape=(3,), domain="positive", unit="kg m^2",
        doc="nominal inertia diag(Jz, Jy, Jx) (5), Sec. 4",
    )
    inertia_scale: tuple[float, float, float] = param(
        (1.0, 1.0, 1.0), shape=(3,), domain="positive",
        doc="true inertia = nominal inertia × this scale (mass-property error)",
    )
    delta_G: tuple[tuple[float, float, float], ...] = param(
        _ZERO3, shape=(3, 3), unit="-", doc="constant kinematic uncertainty ΔG (8), Assumption 2"
    )
    delta_h_omega: tuple[tuple[float, float, float], ...] = param(
        _ZERO3, shape=(3, 3), unit="1/s", doc="A_h in Δh = A_h ω + B_h sin ξ (8)"
    )
    delta_h_xi: tuple[tuple[float, float, float], ...] = param(
        _ZERO3, shape=(3, 3), unit="rad/s^2", doc="B_h in Δh = A_h ω + B_h sin ξ (8)"
    )
    chi_xi_gain: float = param(0.5, unit="1/s^2", doc="c_ξ in χ = c_ξ ξ sin(w t) + c_η η (ξ + ω), Sec. 4")
    chi_frequency: float = param(1.0, domain="nonneg", unit="rad/s", doc="w_χ, frequency of the χ term, Sec. 4")
    chi_eta_gain: float = param(1.0, unit="1/s", doc="c_η of the χ term, Sec. 4")
    eta_decay: float = param(3.0, domain="positive", unit="1/s", doc="a_η in η̇ = −a_η η + …, Sec. 4")
    eta_xi_gain: float = param(1.0, doc="b_ξ of the θ ψ γ term of η̇, Sec. 4")
    eta_omega_gain: float = param(1.0, doc="b_ω of the ω_x ω_y ω_z term of η̇, Sec. 4")
    disturbance_bias: tuple[float, float, float] = param(
        (0.02, 0.03, 0.04), shape=(3,), unit="N m", doc="bias of d0 [z, y, x], Sec. 4"
    )
    disturbance_amplitude: tuple[float, float, float] = param(
        (0.04, 0.03, 0.02), shape=(3,), unit="N m", doc="sine amplitude of d0, Sec. 4"
    )
    disturbance_frequency: float = param(6.28 / 5.0, domain="nonneg", unit="rad/s", doc="w_d of d₀, Sec. 4")
    disturbance_phase: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), shape=(3,), unit="rad", doc="phase of each sine of d0"
    )
    disturbance_scale: float = param(1.0, domain="nonneg", doc="multiplies d₀")

    @cached_property
    def arrays(self) -> "PlantArrays":
        return PlantArrays(self)


class PlantArrays:
    """Numpy views of :class:`PlantParams`, computed once per parameter set."""

    def __init__(self, p: PlantParams):
        self.J = np.asarray(p.inertia)
        self.J_true = self.J * np.asarray(p.inertia_scale)
        self.dG = np.asarray(p.delta_G)
        self.A_h = np.asarray(p.delta_h_omega)
        self.B_h = np.asarray(p.delta_h_xi)
        self.d_bias = np.asarray(p.disturbance_bias)
        self.d_amp = np.asarray(p.disturbance_amplitude)
        self.d_phase = np.asarray(p.disturbance_phase)
        # scalar coefficients in the order plant_rhs reads them
        self.coeffs = np.array(
            [
                p.chi_xi_gain, p.chi_frequency, p.chi_eta_gain, p.eta_decay, p.eta_xi_gain,
                p.eta_omega_gain, p.disturbance_frequency, p.disturbance_scale,
            ]
        )
        self.p = p


@kernel
def disturbance_axis(t: float, i: int, d_bias, d_amp, d_phase, freq: float, scale: float) -> float:
    """Element ``i`` of d0(t) = s_d (bias + amplitude sin(w_d t + phase)) [N m] (Sec. 4): the one place it is
    written (:func:`disturbance_torque` and :func:`plant_rhs_into` call it)."""
    return scale * (d_bias[i] + d_amp[i] * np.sin(freq * t + d_phase[i]))


@kernel
def chi_axis(sin_wt: float, xi_i: float, omega_i: float, eta: float, c_xi: float, c_eta: float) -> float:
    """Element ``i`` of chi = c_xi xi sin(w_chi t) + c_eta eta (xi + omega) [rad/s^2] (Sec. 4), given
    ``sin_wt = sin(w_chi t)``: the one place it is written (:func:`coupled_uncertainty` and
    :func:`plant_rhs_into` call it)."""
    return c_xi * xi_i * sin_wt + c_eta * eta * (xi_i + omega_i)


def disturbance_torque(t: float, p: PlantParams) -> np.ndarray:
    """d0(t) [N m] of Section 4, ordered [z, y, x]."""
    a = p.arrays
    return np.array([
        disturbance_axis(t, i, a.d_bias, a.d_amp, a.d_phase, p.disturbance_frequency, p.disturbance_scale)
        for i in range(_N_AXES)
    ])


def coupled_uncertainty(t: float, xi: np.ndarray, omega: np.ndarray, eta: float, p: PlantParams) -> np.ndarray:
    """chi(xi, omega, eta) of Section 4 [rad/s^2]."""
    sw = np.sin(p.chi_frequency * t)
    return np.array([chi_axis(sw, xi[i], omega[i], eta, p.chi_xi_gain, p.chi_eta_gain) for i in range(_N_AXES)])


@inline_kernel
def plant_rhs_into(
    t: float, x: np.ndarray, i_x: int, ws: np.ndarray, i_g_u: int, i_G: int, J: np.ndarray, J_true: np.ndarray,
    dG: np.ndarray, A_h: np.ndarray, B_h: np.ndarray, d_bias: np.ndarray, d_amp: np.ndarray, d_phase: np.ndarray,
    coeffs: np.ndarray, dx: np.ndarray, i_dx: int,
) -> None:
    """The plant (8) with the Euler equations (1): the derivative of the plant's states ``x[i_x:]`` written into
    ``dx[i_dx:]``, with no temporary array. The one place the plant's equations are written.

    The compiled engine's form, on whole arrays and offsets (no slices): the
    actuator's output ``g_u = g(u)`` (``ws[i_g_u:i_g_u + 3]``) and ``G =
    G(xi)`` (row-major, ``ws[i_G:i_G + 9]``, :func:`~.kinematics.kinematics_into`)
    are given, computed once per evaluation for every block that reads them;
    ``dG``, ``A_h``, ``B_h`` are read row by row (``dG[i][j]``), so they may be
    3 x 3 arrays or, as the compiled engine's pack holds them, tuples of rows;
    ``coeffs`` as ``PlantArrays.coeffs``. The matrix products are summed from
    0.0 in column order. :func:`plant_rhs` (the array form the blocks call)
    composes it with the actuator and kinematics kernels.
    """
    c_xi, w_chi, c_eta, a_eta, b_xi, b_w, w_d, s_d = (
        coeffs[0], coeffs[1], coeffs[2], coeffs[3], coeffs[4], coeffs[5], coeffs[6], coeffs[7]
    )
    i_xi, i_om = i_x + _S_XI[0], i_x + _S_OMEGA[0]
    o_xi, o_om = i_dx + _S_XI[0], i_dx + _S_OMEGA[0]
    wz, wy, wx = x[i_om], x[i_om + 1], x[i_om + 2]
    eta = x[i_x + _S_ETA]
    sx0, sx1, sx2 = np.sin(x[i_xi]), np.sin(x[i_xi + 1]), np.sin(x[i_xi + 2])
    sw = np.sin(w_chi * t)
    for i in range(3):
        # xi' = (G + Delta G) omega
        dG_i, A_h_i, B_h_i = dG[i], A_h[i], B_h[i]
        dx[o_xi + i] = (0.0 + (ws[i_G + 3 * i] + dG_i[0]) * wz + (ws[i_G + 3 * i + 1] + dG_i[1]) * wy
                        + (ws[i_G + 3 * i + 2] + dG_i[2]) * wx)
        # torque = f_euler(omega; J_true) + J g(u) + d0(t)
        torque = (gyroscopic_euler_axis(i, wz, wy, wx, J_true) + J[i] * ws[i_g_u + i]
                  + disturbance_axis(t, i, d_bias, d_amp, d_phase, w_d, s_d))
        delta_h = (0.0 + A_h_i[0] * wz + A_h_i[1] * wy + A_h_i[2] * wx) + (
            0.0 + B_h_i[0] * sx0 + B_h_i[1] * sx1 + B_h_i[2] * sx2
        )
        chi = chi_axis(sw, x[i_xi + i], x[i_om + i], eta, c_xi, c_eta)
        dx[o_om + i] = torque / J_true[i] + delta_h + chi
    dx[i_dx + _S_ETA] = -a_eta * eta + b_xi * x[i_xi] * x[i_xi + 1] * x[i_xi + 2] + b_w * wz * wy * wx


#: scratch of :func:`plant_rhs`: what the engine computes once per evaluation for every block
_WS = Layout.of(
    Field("g", (PLANT_INPUT_LAYOUT.size,)), Field("dg", (PLANT_INPUT_LAYOUT.size,)),
    Field("G", (_XI.size, _OMEGA.size)), Field("G_inv", (_XI.size, _OMEGA.size)),
)
_W_G, _W_DG, _W_K, _W_KI = (_WS.start(n) for n in ("g", "dg", "G", "G_inv"))
_N_WS, _N_U = _WS.size, PLANT_INPUT_LAYOUT.size


@kernel
def plant_rhs(
    t: float, x: np.ndarray, u: np.ndarray, J: np.ndarray, J_true: np.ndarray, dG: np.ndarray,
    A_h: np.ndarray, B_h: np.ndarray, d_bias: np.ndarray, d_amp: np.ndarray, d_phase: np.ndarray,
    coeffs: np.ndarray, act_code: int, act_a: float, act_b: float,
) -> np.ndarray:
    """The plant's derivative as an array: :func:`plant_rhs_into` after the actuator's
    :func:`~.actuator.actuator_into` and :func:`~.kinematics.kinematics_into`, exactly as the compiled engine
    composes them. ``coeffs`` as ``PlantArrays.coeffs``, ``act_*`` from the actuator."""
    ws = np.empty(_N_WS)
    actuator_into(u, 0, _N_U, act_code, act_a, act_b, ws, _W_G, _W_DG)
    kinematics_into(x, _S_XI[0], ws, _W_K, _W_KI)
    out = np.empty(_N)
    plant_rhs_into(t, x, 0, ws, _W_G, _W_K, J, J_true, dG, A_h, B_h, d_bias, d_amp, d_phase, coeffs, out, 0)
    return out


_plant_rhs_compiled = compiled(plant_rhs)


def plant_update(t: float, x: np.ndarray, u: np.ndarray, p: PlantParams, act: ActuatorParams) -> np.ndarray:
    """Right-hand side of the plant (8) with the physical Euler equations (1)."""
    a = p.arrays
    return _plant_rhs_compiled(
        float(t), np.asarray(x, dtype=float, order="C"), np.asarray(u, dtype=float, order="C"), a.J, a.J_true, a.dG, a.A_h, a.B_h, a.d_bias, a.d_amp, a.d_phase, a.coeffs,
        act.code, float(act.a), float(act.b),
    )


def plant_state(**parts) -> np.ndarray:
    """A plant state vector (:data:`PLANT_STATE_LAYOUT`) from named parts (``xi=``, ``omega=``, ``eta=``, ...).

    A field not given is 0 (a state a plant variant adds starts, and rests, at
    0 unless its caller names it); a name that is not a field is an error.
    """
    unknown = sorted(set(parts) - set(PLANT_STATE_LAYOUT.names))
    if unknown:
        raise ParameterError(
            f"plant_state: {unknown[0]!r} is not a plant state; the plant's states are {list(PLANT_STATE_LAYOUT.names)}"
        )
    out = np.zeros(PLANT_STATE_LAYOUT.size)
    for name, value in parts.items():
        out[PLANT_STATE_LAYOUT.slice(name)] = value
    return out


def plant_output(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Measured outputs [xi, omega] (y = xi in (8); omega is measured too)."""
    return x[_OUT]


def make_plant(p: PlantParams, act: ActuatorParams, name: str = "plant") -> ct.NonlinearIOSystem:
    """The plant as a ``control.NonlinearIOSystem`` (input u, outputs xi, omega).

    ``params['plant']`` / ``params['plant_actuator']`` override the values at
    run time, so one built loop serves a sweep. An external disturbance
    torque series ``params[DISTURBANCE_KEY]`` (a
    :class:`~.external.TimeSeries` [N m], see :mod:`.external`) is added to
    ``d0(t)``: ``omega'`` gains ``J_true^-1 d(t)``. A run with a transport
    delay on the control input puts its :class:`~.input_delay.InputHistory`
    under ``params[HISTORY_KEY]``: the plant then reads ``u(t - tau)`` from it
    instead of its input ``u(t)``; ``params['hardware']`` (the scenario's
    :class:`~.hardware.HardwareParams`) saturates the control torque ``J g``.
    """
    i_omega = PLANT_STATE_LAYOUT.slice("omega")

    def update(t, x, u, params):
        pp = params.get("plant", p)
        history = params.get(HISTORY_KEY)
        if history is not None:  # a transport delay: the plant is actuated by u(t - tau) (.input_delay)
            u = history.value(t, u)
        pa = params.get("plant_actuator", act)
        dx = plant_update(t, x, u, pp, pa)
        hw = params.get("hardware")
        if hw is not None and hw.torque_limited:  # the torque J g(u) saturated (blocks.hardware)
            g = actuator_map(u, pa)
            g_sat = g.copy()
            saturated_accelerations_into(g_sat, 0, g.size, pp.arrays.J, np.asarray(hw.torque_limit_nm, dtype=float))
            dx[i_omega] += pp.arrays.J * (g_sat - g) / pp.arrays.J_true
        ext = params.get(DISTURBANCE_KEY)
        if ext is not None:
            dx[i_omega] += ext.value(t) / pp.arrays.J_true
        return dx

    return ct.nlsys(
        update,
        lambda t, x, u, params: plant_output(t, x, u),
        inputs=PLANT_INPUT_LAYOUT.labels(),
        outputs=PLANT_OUTPUTS,
        states=PLANT_STATES,
        name=name,
        params={"plant": p, "plant_actuator": act},
    )
