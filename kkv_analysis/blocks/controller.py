"""The proposed controller, eqs (20)-(62): constraint mapping, backstepping,
Delta G adaptation, RBF network, dynamic signal r, and the integral control.

Inputs ``xi, omega, d_hat, xi_d, xi_d_dot, y_up, y_low`` (3 each). Output
``u`` (the physical command F of the paper; the integrator u' = v of (8),
(62) is a state of this block) and diagnostic outputs ``e1, e2, e3, v``
(3 each), ``dG_norm``, ``theta_norm``, ``r``.

States, in order: ``e0`` (3, the integral of e1), ``dG`` (9, Delta G-hat
row-major), ``theta`` (3 m, Theta-hat row-major, m x 3), ``r`` (1),
``beta1_f`` and ``beta2_f`` (3 each, the first-order filters), ``u`` (3).

The law, as printed (with the choices the paper leaves open marked):

* (20)-(23) ``e1 = Xi(y) - Xi(y_d)``, ``Xi_y`` the diagonal Jacobian at y.
* (25) ``beta1 = Xi_y^-1 (-k_xi e1 - k_xi0 e0 - dG_hat omega) + y_d'``.
* (32) ``dG_hat' = eta_G (e1 omega^T - sigma_G dG_hat)``; (27) ``e0' = e1``.
* filters (Sec. 4, formula lost; reconstructed as the standard first-order
  filter) ``tau beta_f' = beta - beta_f``, derivative estimate
  ``beta' ~ (beta - beta_f) / tau``.
* ``e2 = G omega - beta1`` (nominal G of (4); Delta G is unknown).
* (36) ``r' = -gamma_0 r + rho``, ``rho = xi^T xi + omega^T omega`` (37).
* (51) ``phi_rho = 16 e2 rho / (Gamma_r e2^T e2) Tanh^T(e2/eps) Tanh(e2/eps)``,
  evaluated through ``tanh(x)/x`` so that it is exact and smooth at e2 = 0,
  where its limit is 0 (see :func:`phi_rho`).
* (45) ``beta2 = G^-1 [-k_w e2 - Xi_y^T e1 - 3/4 e2 + beta1' - phi_rho]
  - h - Theta_hat^T Phi(xi, omega, r) - d_hat``.
* (56) ``Theta_hat' = eta_Theta (Phi e2^T - sigma_Theta Theta_hat)``.
* ``e3 = g(u) - beta2``; (61) ``v = (dg/du)^-1 [-k_3 e3 - G^T e2 + beta2']``;
  (62) ``u' = v``.

:func:`controller_rhs_into` is the one place the law is written (a numba
``register_jitable`` kernel, see ``kinematics``, calling the per-axis kernels
of the constraint map, the RBF layer and h): the compiled engine inlines it,
and :func:`controller_kernel` composes it, as the engine does, for the block;
:func:`controller_law` runs that compiled, for parameter dataclasses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import control as ct
import numpy as np

from ..parameters import Validated, param
from .actuator import ActuatorParams, actuator_into
from .constraint import band_position, xi_error_axis, xi_jacobian_axis
from .kernel import compiled, inline_kernel, kernel
from .kinematics import MODEL_SIGN, kinematics_into, nominal_h_axis
from .layout import Field, Layout
from .rbf import RBF_INPUT_LAYOUT, RBFParams, rbf_layer, rbf_node

__all__ = [
    "ControllerParams",
    "ControllerLaw",
    "controller_law",
    "controller_kernel",
    "law_buffer",
    "controller_rhs_into",
    "controller_norms_into",
    "CONTROLLER_WORKSPACE_LAYOUT",
    "controller_output_values",
    "GAIN_ORDER",
    "controller_states",
    "phi_rho",
    "phi_rho_gain",
    "tanh_ratio",
    "make_controller",
    "CONTROLLER_INPUTS",
    "CONTROLLER_OUTPUTS",
    "CONTROLLER_INPUT_LAYOUT",
    "CONTROLLER_OUTPUT_LAYOUT",
    "controller_state_layout",
]

#: inputs of the controller block (the proposed law's and the DOBC baseline's)
CONTROLLER_INPUT_LAYOUT = Layout.of(
    Field("xi", (3,), "rad", "measured attitude"),
    Field("omega", (3,), "rad/s", "measured body rates"),
    Field("d_hat", (3,), "rad/s^2", "disturbance estimate of the observer"),
    Field("xi_d", (3,), "rad", "attitude reference"),
    Field("xi_d_dot", (3,), "rad/s", "its rate"),
    Field("y_up", (3,), "rad", "upper band edge"),
    Field("y_low", (3,), "rad", "lower band edge"),
)
#: outputs of the controller block: the command u and diagnostics
CONTROLLER_OUTPUT_LAYOUT = Layout.of(
    Field("u", (3,), "", "command u (a state: the integral control (62))"),
    Field("e1", (3,), "", "mapped tracking error (21)"),
    Field("e2", (3,), "rad/s", "virtual-control error"),
    Field("e3", (3,), "rad/s^2", "actuator error g(u) - beta2 (60)"),
    Field("v", (3,), "1/s", "u' = v (61), (62)"),
    Field("dG_norm", (), "", "Frobenius norm of Delta G-hat"),
    Field("theta_norm", (), "", "Frobenius norm of Theta-hat"),
    Field("r", (), "", "dynamic signal r (36)"),
)


def controller_state_layout(m: int) -> Layout:
    """States of the proposed controller with ``m`` RBF nodes, in order (see the module docstring)."""
    return Layout.of(
        Field("e0", (3,), "rad s", "integral of e1 (27)"),
        Field("dG", (3, 3), "1/s", "Delta G-hat (32), row-major"),
        Field("theta", (m, 3), "rad/s^2", "Theta-hat (56), m x 3 row-major"),
        Field("r", (), "", "dynamic signal r (36)"),
        Field("beta1_f", (3,), "rad/s", "filtered beta1"),
        Field("beta2_f", (3,), "rad/s^2", "filtered beta2"),
        Field("u", (3,), "", "command u (62)"),
    )


# offsets for the kernels: fixed-size layouts as (start, stop) constants; the state layout's field
# positions (its sizes depend on m, its order does not) index ControllerParams.state_layout.starts
_IN = CONTROLLER_INPUT_LAYOUT
_I_XI, _I_OMEGA, _I_DHAT = _IN.bounds("xi"), _IN.bounds("omega"), _IN.bounds("d_hat")
_I_XD, _I_XD_DOT, _I_UP, _I_LOW = _IN.bounds("xi_d"), _IN.bounds("xi_d_dot"), _IN.bounds("y_up"), _IN.bounds("y_low")
_OUT = CONTROLLER_OUTPUT_LAYOUT
_O_U, _O_E1, _O_E2, _O_E3, _O_V = (_OUT.bounds(n) for n in ("u", "e1", "e2", "e3", "v"))
_O_DG, _O_TH, _O_R = _OUT.start("dG_norm"), _OUT.start("theta_norm"), _OUT.start("r")
_N_OUT = _OUT.size
_SL = controller_state_layout(1)
_E0, _DG, _TH, _R, _B1, _B2, _U = (_SL.position(n) for n in ("e0", "dG", "theta", "r", "beta1_f", "beta2_f", "u"))
_Z_XI, _Z_OMEGA, _Z_R = RBF_INPUT_LAYOUT.bounds("xi"), RBF_INPUT_LAYOUT.bounds("omega"), RBF_INPUT_LAYOUT.start("r")
_N_Z = RBF_INPUT_LAYOUT.size
_N_U = _O_U[1] - _O_U[0]  # the command's size
_N_G = (_I_XI[1] - _I_XI[0]) * (_I_OMEGA[1] - _I_OMEGA[0])  # G(xi), row-major


@dataclass(frozen=True)
class ControllerParams(Validated):
    """Gains and design constants of the proposed controller (Sec. 3, Sec. 4)."""

    section = "controller"
    k_xi: float = param(5.0, domain="positive", doc="k_ξ of (25), Sec. 4")
    k_xi0: float = param(1.0, domain="nonneg", doc="k_ξ,0 of (25), Sec. 4")
    k_omega: float = param(20.0, domain="positive", doc="k_ω of (45), Sec. 4")
    k_3: float = param(30.0, domain="positive", doc="k_3 of (61), Sec. 4")
    eta_G: float = param(5.0, domain="nonneg", doc="adaptive gain η_G of (32), Sec. 4 (0 = no adaptation)")
    sigma_G: float = param(0.1, domain="nonneg", doc="σ-modification σ_G of (32), Sec. 4")
    eta_Theta: float = param(5.0, domain="nonneg", doc="adaptive gain η_Θ of (56), Sec. 4 (0 = no adaptation)")
    sigma_Theta: float = param(0.9, domain="nonneg", doc="σ-modification σ_Θ of (56), Sec. 4")
    gamma_0: float = param(5.0, domain="positive", unit="1/s", doc="γ_0 of (36); Sec. 4: ṙ = −5 r + …")
    Gamma_r: float = param(1.0, domain="positive", doc="Γ_r of (48), (51), Sec. 4")
    eps_rho: float = param(1.0, domain="positive", doc="ε_ρ of (51), Sec. 4")
    filter_tau: float = param(
        0.01, domain="positive", unit="s", doc="time constant of the filters giving β̇₁, β̇₂ (Sec. 4; value ours)"
    )
    model: str = param(
        "paper", domain="choice", choices=("paper", "euler"),
        doc="nominal h used in (45): f as printed in (5), or the Euler form (1)",
    )
    inertia: tuple[float, float, float] = param(
        (1.0, 0.5, 0.2), shape=(3,), domain="positive", unit="kg m^2", doc="nominal inertia in h = J⁻¹ f (5)"
    )
    rbf: RBFParams = param(RBFParams(), doc="RBF network (17)-(18)")

    @cached_property
    def J(self) -> np.ndarray:
        return np.asarray(self.inertia)

    @cached_property
    def gains(self) -> np.ndarray:
        """The scalar gains in :data:`GAIN_ORDER`, as :func:`controller_kernel` reads them."""
        return np.array([float(getattr(self, name)) for name in GAIN_ORDER])

    @property
    def n_theta(self) -> int:
        return 3 * self.rbf.n_nodes

    @cached_property
    def state_layout(self) -> Layout:
        """The block's state layout (:func:`controller_state_layout` of ``rbf.n_nodes``)."""
        return controller_state_layout(self.rbf.n_nodes)

    @property
    def nstates(self) -> int:
        return self.state_layout.size

    @property
    def slices(self) -> dict[str, slice]:
        """State-vector slices by name, in the order documented above."""
        return self.state_layout.slices


# scalar gains in the order controller_kernel reads them (ControllerParams.gains)
GAIN_ORDER = (
    "k_xi", "k_xi0", "k_omega", "k_3", "eta_G", "sigma_G", "eta_Theta", "sigma_Theta",
    "gamma_0", "Gamma_r", "eps_rho", "filter_tau",
)

CONTROLLER_INPUTS = CONTROLLER_INPUT_LAYOUT.labels()
CONTROLLER_OUTPUTS = CONTROLLER_OUTPUT_LAYOUT.labels()


def controller_states(p: ControllerParams) -> list[str]:
    """State names in order (e0, dG, theta, r, beta1_f, beta2_f, u)."""
    return p.state_layout.labels()


_SMALL = 1e-4


@kernel
def _tanh_ratio_scalar(x: float) -> float:
    if abs(x) < _SMALL:
        x2 = x * x
        return 1.0 - x2 / 3.0 + 2.0 * x2 * x2 / 15.0
    return math.tanh(x) / x


@kernel
def _tanh_ratio(x: np.ndarray) -> np.ndarray:
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = _tanh_ratio_scalar(x[i])
    return out


def tanh_ratio(x: np.ndarray) -> np.ndarray:
    """tanh(x)/x of a 1-D array, with its series 1 - x^2/3 + 2 x^4/15 for |x| < 1e-4 (exact limit 1 at 0)."""
    return _tanh_ratio(np.atleast_1d(np.asarray(x, dtype=float)))


@kernel
def phi_rho_gain(e2: np.ndarray, i_e2: int, n: int, rho: float, Gamma_r: float, eps_rho: float) -> float:
    """k with phi_rho = k e2 (51), for ``e2 = e2[i_e2:i_e2 + n]``; 0 at e2 = 0 (the one place (51) is written).

    With ``w_i = tanh(x_i)/x_i``, ``x_i = e2_i/eps``:
    ``Tanh^T Tanh / e2^T e2 = sum(w_i^2 e2_i^2) / (eps^2 sum(e2_i^2))``, a
    ratio in ``(0, 1/eps^2]`` that tends to ``1/eps^2`` as e2 -> 0. Hence
    ``phi_rho -> 16 rho e2 / (Gamma_r eps^2) -> 0``; at exactly e2 = 0 the
    gain is 0 (the limit of phi_rho), never NaN.
    """
    n2 = 0.0
    for i in range(n):
        n2 += e2[i_e2 + i] * e2[i_e2 + i]
    if n2 == 0.0:
        return 0.0
    num = 0.0
    for i in range(n):
        e2_i = e2[i_e2 + i]
        w = _tanh_ratio_scalar(e2_i / eps_rho)
        num += w * w * e2_i * e2_i
    ratio = num / (eps_rho * eps_rho * n2)
    return 16.0 * rho / Gamma_r * ratio


@kernel
def phi_rho(e2: np.ndarray, rho: float, Gamma_r: float, eps_rho: float) -> np.ndarray:
    """phi_rho of (51), guarded at e2 = 0: :func:`phi_rho_gain` times e2."""
    return phi_rho_gain(e2, 0, e2.shape[0], rho, Gamma_r, eps_rho) * e2


class ControllerLaw(NamedTuple):
    """Everything the law computes at one instant (for diagnosis and audit)."""

    dx: np.ndarray
    u: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    e3: np.ndarray
    v: np.ndarray
    beta1: np.ndarray
    beta2: np.ndarray
    beta1_dot: np.ndarray
    beta2_dot: np.ndarray
    xi_y: np.ndarray
    phi: np.ndarray
    phi_rho: np.ndarray
    rho: float
    dg_du: np.ndarray
    dG_hat: np.ndarray
    theta_hat: np.ndarray
    r: float


#: scratch of :func:`controller_rhs_into` (the caller's preallocated workspace)
CONTROLLER_WORKSPACE_LAYOUT = Layout.of(
    Field("xi_y", (3,), "1/rad", "Xi_y of (23)"),
    Field("inner", (3,), "rad/s^2", "the bracket of (45)"),
    Field("z", (RBF_INPUT_LAYOUT.size,), "", "RBF input z = [xi, omega, r] (17)"),
    Field("beta1", (3,), "rad/s", "virtual control beta1 (25)"),
    Field("beta2", (3,), "rad/s^2", "virtual control beta2 (45)"),
    Field("phi_rho", (3,), "rad/s^2", "phi_rho of (51)"),
    Field("rho", (), "", "rho = xi^T xi + omega^T omega (37)"),
)
_W_XY, _W_IN = CONTROLLER_WORKSPACE_LAYOUT.start("xi_y"), CONTROLLER_WORKSPACE_LAYOUT.start("inner")
_W_Z, _W_B1 = CONTROLLER_WORKSPACE_LAYOUT.start("z"), CONTROLLER_WORKSPACE_LAYOUT.start("beta1")
_W_B2, _W_PHR = CONTROLLER_WORKSPACE_LAYOUT.start("beta2"), CONTROLLER_WORKSPACE_LAYOUT.start("phi_rho")
_W_RHO, _N_W = CONTROLLER_WORKSPACE_LAYOUT.start("rho"), CONTROLLER_WORKSPACE_LAYOUT.size


@inline_kernel
def controller_rhs_into(
    x: np.ndarray, i_x: int, i_xi: int, i_omega: int, ws: np.ndarray, i_d_hat: int, i_xi_d: int, i_xi_d_dot: int,
    i_y_up: int, i_y_low: int, i_g_u: int, i_dg_u: int, i_G: int, i_Gi: int, gains: np.ndarray, J: np.ndarray,
    model_sign: float, centers: np.ndarray, width: float, starts: np.ndarray, dx: np.ndarray, i_dx: int,
    i_out: int, i_ws: int,
) -> None:
    """The law (20)-(62) with no temporary array: the one place the proposed law is written.

    The compiled engine inlines it; :func:`controller_kernel` (the array form
    the block calls) composes it with the actuator and kinematics kernels.
    The matrix products are summed from 0.0 in column order; the per-axis
    formulas are those of :mod:`.constraint` (Xi, Xi_y, e1), :mod:`.rbf`
    (Phi), :mod:`.kinematics` (h) and :func:`phi_rho_gain` (51).
    It takes whole arrays and integer offsets into them, no slices (inlined
    into the engine's right-hand side, each slice would be an array view with
    its own atomic reference count): the controller's states are ``x[i_x:]``
    (offsets ``starts``, ``ControllerParams.state_layout.starts``) and the
    plant's ``xi``, ``omega`` are ``x[i_xi:i_xi + 3]``, ``x[i_omega:i_omega + 3]``;
    the other inputs of :data:`CONTROLLER_INPUT_LAYOUT` (``d_hat``, ``xi_d``,
    ``xi_d_dot``, ``y_up``, ``y_low``) are read from ``ws`` at their offsets,
    with what the loop computes once per evaluation for every block:
    ``g_u = g(u)``, ``dg_u = dg/du`` (:func:`~.actuator.actuator_into`) and
    ``G``, ``Gi`` (G(xi) and its inverse, row-major,
    :func:`~.kinematics.kinematics_into`). Writes the state derivative into
    ``dx[i_dx:]`` (the controller's states) and the block outputs ``u, e1,
    e2, e3, v, r`` into ``ws[i_out:]`` (:data:`CONTROLLER_OUTPUT_LAYOUT`; the
    two norms are :func:`controller_norms_into`'s); ``ws[i_ws:]`` is scratch
    of ``CONTROLLER_WORKSPACE_LAYOUT.size``, which also receives ``beta1``,
    ``beta2``, ``phi_rho`` and ``rho``. ``v`` divides by dg/du without a
    guard (inf or NaN at a zero slope, which the simulation monitor
    diagnoses).
    """
    k_xi, k_xi0, k_omega, k_3 = gains[0], gains[1], gains[2], gains[3]
    eta_G, sigma_G, eta_Theta, sigma_Theta = gains[4], gains[5], gains[6], gains[7]
    gamma_0, Gamma_r, eps_rho, filter_tau = gains[8], gains[9], gains[10], gains[11]
    m = centers.shape[0]
    s_e0, s_dG, s_th, s_r, s_b1, s_b2, s_u = (
        starts[_E0], starts[_DG], starts[_TH], starts[_R], starts[_B1], starts[_B2], starts[_U]
    )
    r = x[i_x + s_r]
    for i in range(3):
        # (20)-(23)
        up_i, low_i = ws[i_y_up + i], ws[i_y_low + i]
        xy = xi_jacobian_axis(band_position(x[i_xi + i], up_i, low_i), up_i, low_i)
        e1 = xi_error_axis(x[i_xi + i], ws[i_xi_d + i], up_i, low_i)
        ws[i_ws + _W_XY + i] = xy
        ws[i_out + _O_E1[0] + i] = e1
        # (25)
        mg = 0.0
        for j in range(3):
            mg += x[i_x + s_dG + 3 * i + j] * x[i_omega + j]
        beta1 = (-k_xi * e1 - k_xi0 * x[i_x + s_e0 + i] - mg) / xy + ws[i_xi_d_dot + i]
        ws[i_ws + _W_B1 + i] = beta1
        dx[i_dx + s_b1 + i] = (beta1 - x[i_x + s_b1 + i]) / filter_tau  # beta1'
        g_om = 0.0
        for j in range(3):
            g_om += ws[i_G + 3 * i + j] * x[i_omega + j]
        ws[i_out + _O_E2[0] + i] = g_om - beta1  # e2
    e2_0, e2_1, e2_2 = ws[i_out + _O_E2[0]], ws[i_out + _O_E2[0] + 1], ws[i_out + _O_E2[0] + 2]
    # (36), (37)
    rho_xi = 0.0
    rho_om = 0.0
    for i in range(3):
        rho_xi += x[i_xi + i] * x[i_xi + i]
    for i in range(3):
        rho_om += x[i_omega + i] * x[i_omega + i]
    rho = rho_xi + rho_om
    ws[i_ws + _W_RHO] = rho
    # (51), as phi_rho: phi_rho = k_rho e2 (0 at e2 = 0)
    k_rho = phi_rho_gain(ws, i_out + _O_E2[0], 3, rho, Gamma_r, eps_rho)
    # (17), (18): z = [xi, omega, r]; Theta-hat^T Phi and (56) in one pass over the nodes
    i_z = i_ws + _W_Z
    for i in range(3):
        ws[i_z + _Z_XI[0] + i] = x[i_xi + i]
        ws[i_z + _Z_OMEGA[0] + i] = x[i_omega + i]
    ws[i_z + _Z_R] = r
    tp0 = 0.0
    tp1 = 0.0
    tp2 = 0.0
    for k in range(m):
        phi_k = rbf_node(ws, i_z, centers, k, width)
        o = s_th + 3 * k
        tp0 += x[i_x + o] * phi_k
        tp1 += x[i_x + o + 1] * phi_k
        tp2 += x[i_x + o + 2] * phi_k
        dx[i_dx + o] = eta_Theta * (phi_k * e2_0 - sigma_Theta * x[i_x + o])  # (56)
        dx[i_dx + o + 1] = eta_Theta * (phi_k * e2_1 - sigma_Theta * x[i_x + o + 1])
        dx[i_dx + o + 2] = eta_Theta * (phi_k * e2_2 - sigma_Theta * x[i_x + o + 2])
    # (45): the bracket, then beta2 = G^-1 [...] - h - Theta-hat^T Phi - d_hat
    for i in range(3):
        e2_i = ws[i_out + _O_E2[0] + i]
        phr = k_rho * e2_i
        ws[i_ws + _W_PHR + i] = phr
        e1_i = ws[i_out + _O_E1[0] + i]
        ws[i_ws + _W_IN + i] = -k_omega * e2_i - ws[i_ws + _W_XY + i] * e1_i - 0.75 * e2_i + dx[i_dx + s_b1 + i] - phr
    wz, wy, wx = x[i_omega + 0], x[i_omega + 1], x[i_omega + 2]
    for i in range(3):
        h = nominal_h_axis(i, wz, wy, wx, J, model_sign)
        tp = tp0 if i == 0 else (tp1 if i == 1 else tp2)
        gi_in = 0.0
        for j in range(3):
            gi_in += ws[i_Gi + 3 * i + j] * ws[i_ws + _W_IN + j]
        beta2 = gi_in - h - tp - ws[i_d_hat + i]
        ws[i_ws + _W_B2 + i] = beta2
        beta2_dot = (beta2 - x[i_x + s_b2 + i]) / filter_tau
        dx[i_dx + s_b2 + i] = beta2_dot
        # (60)-(62)
        u_i = x[i_x + s_u + i]
        e3 = ws[i_g_u + i] - beta2
        gt_e2 = 0.0 + ws[i_G + i] * e2_0 + ws[i_G + 3 + i] * e2_1 + ws[i_G + 6 + i] * e2_2
        v = (-k_3 * e3 - gt_e2 + beta2_dot) / ws[i_dg_u + i]
        dx[i_dx + s_u + i] = v  # (62)
        ws[i_out + _O_U[0] + i] = u_i
        ws[i_out + _O_E3[0] + i] = e3
        ws[i_out + _O_V[0] + i] = v
    for i in range(3):
        e1 = ws[i_out + _O_E1[0] + i]
        dx[i_dx + s_e0 + i] = e1  # (27)
        for j in range(3):
            dx[i_dx + s_dG + 3 * i + j] = eta_G * (e1 * x[i_omega + j] - sigma_G * x[i_x + s_dG + 3 * i + j])  # (32)
    dx[i_dx + s_r] = -gamma_0 * r + rho  # (36)
    ws[i_out + _O_R] = r


@inline_kernel
def controller_norms_into(x: np.ndarray, i_x: int, starts: np.ndarray, out: np.ndarray, i_out: int) -> None:
    """The outputs ``dG_norm`` and ``theta_norm`` (Frobenius, summed in state order) of the controller's states
    ``x[i_x:]`` into ``out[i_out:]`` (:data:`CONTROLLER_OUTPUT_LAYOUT`)."""
    acc = 0.0
    for i in range(i_x + starts[_DG], i_x + starts[_DG + 1]):
        acc += x[i] * x[i]
    out[i_out + _O_DG] = np.sqrt(acc)
    acc = 0.0
    for i in range(i_x + starts[_TH], i_x + starts[_TH + 1]):
        acc += x[i] * x[i]
    out[i_out + _O_TH] = np.sqrt(acc)


@kernel
def law_buffer(x: np.ndarray, inp: np.ndarray, s_u: int, act_code: int, act_a: float, act_b: float, n_scratch: int):
    """A control law's local buffer ``[inp, x, g(u), dg/du, G, G^-1, outputs, scratch]`` for calling its
    ``_into`` kernel on its own arrays, with g(u), dg/du (u = ``x[s_u:]``) and G(xi), G(xi)^-1 filled in as the
    engine fills them once per evaluation; returns it and the offsets of ``x``, g, dg, G, G^-1, the outputs
    (:data:`CONTROLLER_OUTPUT_LAYOUT`) and the scratch (``n_scratch`` entries)."""
    n_in, n_x = inp.shape[0], x.shape[0]
    i_x = n_in
    i_g = i_x + n_x
    i_dg = i_g + _N_U
    i_G = i_dg + _N_U
    i_Gi = i_G + _N_G
    i_out = i_Gi + _N_G
    i_ws = i_out + _N_OUT
    buf = np.empty(i_ws + n_scratch)
    buf[:n_in] = inp
    buf[i_x:i_g] = x
    actuator_into(buf, i_x + s_u, _N_U, act_code, act_a, act_b, buf, i_g, i_dg)
    kinematics_into(buf, _I_XI[0], buf, i_G, i_Gi)
    return buf, i_x, i_g, i_dg, i_G, i_Gi, i_out, i_ws


@kernel
def controller_kernel(
    x: np.ndarray, inp: np.ndarray, gains: np.ndarray, J: np.ndarray, model_sign: float,
    centers: np.ndarray, width: float, act_code: int, act_a: float, act_b: float, starts: np.ndarray,
):
    """Kernel of :func:`controller_law`: the law (20)-(62) on arrays and floats.

    :func:`controller_rhs_into` after the actuator's
    :func:`~.actuator.actuator_into` and :func:`~.kinematics.kinematics_into`,
    composed as the compiled engine composes them, on one local buffer
    ``[inp, x, g(u), dg/du, G, G^-1, outputs, scratch]``. ``gains`` in
    :data:`GAIN_ORDER`; ``model_sign`` from ``kinematics.MODEL_SIGN``;
    ``centers`` (m, 7) and ``width`` of the RBF layer; ``act_*`` the actuator
    map's kernel arguments; ``starts`` the state layout's offsets
    (``ControllerParams.state_layout.starts``). Returns the fields of
    :class:`ControllerLaw` as a tuple, in order (``u``, ``dG_hat``,
    ``theta_hat`` are views on ``x``). ``v`` divides by dg/du without a
    guard (inf or NaN at a zero slope, which the simulation monitor
    diagnoses).
    """
    m = centers.shape[0]
    s_u = starts[_U]
    buf, i_x, i_g, i_dg, i_G, i_Gi, i_out, i_ws = law_buffer(x, inp, s_u, act_code, act_a, act_b, _N_W)
    dx = np.empty(x.shape[0])
    controller_rhs_into(
        buf, i_x, _I_XI[0], _I_OMEGA[0], buf, _I_DHAT[0], _I_XD[0], _I_XD_DOT[0], _I_UP[0], _I_LOW[0], i_g, i_dg,
        i_G, i_Gi, gains, J, model_sign, centers, width, starts, dx, 0, i_out, i_ws,
    )
    out, w = buf[i_out:i_ws], buf[i_ws:]
    phi = rbf_layer(w[_W_Z:_W_Z + _N_Z], centers, width)
    return (
        dx, x[s_u:starts[_U + 1]], out[_O_E1[0]:_O_E1[1]], out[_O_E2[0]:_O_E2[1]], out[_O_E3[0]:_O_E3[1]],
        out[_O_V[0]:_O_V[1]], w[_W_B1:_W_B1 + 3], w[_W_B2:_W_B2 + 3], dx[starts[_B1]:starts[_B1 + 1]],
        dx[starts[_B2]:starts[_B2 + 1]], w[_W_XY:_W_XY + 3], phi, w[_W_PHR:_W_PHR + 3], w[_W_RHO],
        buf[i_dg:i_G], x[starts[_DG]:starts[_DG + 1]].reshape((3, 3)),
        x[starts[_TH]:starts[_TH + 1]].reshape((m, 3)), x[starts[_R]],
    )


_controller_kernel_compiled = compiled(controller_kernel)


def controller_law(x: np.ndarray, inp: np.ndarray, p: ControllerParams, act: ActuatorParams) -> ControllerLaw:
    """Evaluate the control law (20)-(62) at state ``x`` with inputs ``inp``.

    Parameters
    ----------
    x : ndarray
        Controller state (see module docstring for the layout).
    inp : ndarray, shape (21,)
        ``[xi, omega, d_hat, xi_d, xi_d_dot, y_up, y_low]``.
    p, act : ControllerParams, ActuatorParams
        Gains and the (assumed known) actuator map.
    """
    values = _controller_kernel_compiled(
        np.asarray(x, dtype=float, order="C"), np.asarray(inp, dtype=float, order="C"), p.gains, p.J,
        MODEL_SIGN[p.model], p.rbf.centers, float(p.rbf.width), act.code, float(act.a), float(act.b),
        p.state_layout.starts,
    )
    law = ControllerLaw(*values)
    # u, dG_hat and theta_hat are views on the state x in the kernel; the law owns copies
    return law._replace(u=law.u.copy(), dG_hat=law.dG_hat.copy(), theta_hat=law.theta_hat.copy())


@kernel
def controller_output_values(
    u: np.ndarray, e1: np.ndarray, e2: np.ndarray, e3: np.ndarray, v: np.ndarray,
    dG_hat: np.ndarray, theta_hat: np.ndarray, r: float,
) -> np.ndarray:
    """Kernel: block outputs in the order of CONTROLLER_OUTPUTS (norms are Frobenius)."""
    out = np.empty(_N_OUT)
    out[_O_U[0]:_O_U[1]] = u
    out[_O_E1[0]:_O_E1[1]] = e1
    out[_O_E2[0]:_O_E2[1]] = e2
    out[_O_E3[0]:_O_E3[1]] = e3
    out[_O_V[0]:_O_V[1]] = v
    out[_O_DG] = np.sqrt(np.sum(dG_hat * dG_hat))
    out[_O_TH] = np.sqrt(np.sum(theta_hat * theta_hat))
    out[_O_R] = r
    return out


def controller_output_vector(law: ControllerLaw) -> np.ndarray:
    """Block outputs in the order of CONTROLLER_OUTPUTS."""
    return controller_output_values(law.u, law.e1, law.e2, law.e3, law.v, law.dG_hat, law.theta_hat, law.r)


class _LawCache:
    """One-entry memo of :func:`controller_law` keyed on (x, inputs, params).

    python-control evaluates a block's output function several times per
    right-hand-side call (to settle the interconnect) and its update function
    once more with the same arguments; the law is the expensive part, so it is
    computed once per distinct argument set. The cached function stays pure.
    """

    __slots__ = ("key", "p", "act", "value")

    def __init__(self):
        self.key = self.p = self.act = self.value = None

    def __call__(self, x, inp, p, act) -> ControllerLaw:
        key = (x.tobytes(), inp.tobytes())
        if key != self.key or p is not self.p or act is not self.act:
            self.value = controller_law(x, inp, p, act)
            self.key, self.p, self.act = key, p, act
        return self.value


def make_controller(p: ControllerParams, act: ActuatorParams, name: str = "controller") -> ct.NonlinearIOSystem:
    """The proposed controller as a ``control.NonlinearIOSystem``."""
    cache = _LawCache()

    def update(t, x, u, params):
        return cache(x, u, params.get("controller", p), params.get("actuator", act)).dx

    i_up, i_low, o_u = _IN.slice("y_up"), _IN.slice("y_low"), _OUT.slice("u")

    def output(t, x, u, params):
        # python-control settles the interconnect by fixed-point iteration that
        # starts from all-zero internal signals, i.e. an empty band
        # (y_up = y_low = 0) where the law is undefined (0/0). Its NaN would
        # poison every signal through the connection matrix (0 * NaN = NaN), so
        # for an empty band the block reports u (a state, always valid) and zero
        # diagnostics. A real run never has an empty band (the reference block
        # guarantees b > 0), so no recorded sample is affected.
        if not np.all(u[i_up] > u[i_low]):
            out = np.zeros(_N_OUT)
            out[o_u] = x[params.get("controller", p).slices["u"]]
            return out
        return controller_output_vector(cache(x, u, params.get("controller", p), params.get("actuator", act)))

    return ct.nlsys(
        update,
        output,
        inputs=CONTROLLER_INPUTS,
        outputs=CONTROLLER_OUTPUTS,
        states=controller_states(p),
        name=name,
        params={"controller": p, "actuator": act},
    )
