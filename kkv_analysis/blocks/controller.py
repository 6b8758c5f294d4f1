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

:func:`controller_kernel` (the law on arrays and floats) and the helpers it
calls are kernels (numba ``register_jitable``, see ``kinematics``) shared by
the block and the compiled engine; :func:`controller_law` wraps it for
parameter dataclasses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import control as ct
import numpy as np

from ..parameters import Validated, param
from .actuator import ActuatorParams, g_map, g_slope
from .constraint import xi_error, xi_map_jacobian
from .kernel import dot, inline_kernel, kernel, matvec, matvec_t, outer_flat
from .kinematics import MODEL_SIGN, kinematic_matrix, kinematic_matrix_inverse, nominal_h
from .layout import Field, Layout
from .rbf import RBF_INPUT_LAYOUT, RBFParams, rbf_layer

__all__ = [
    "ControllerParams",
    "ControllerLaw",
    "controller_law",
    "controller_kernel",
    "controller_rhs_into",
    "controller_norms_into",
    "CONTROLLER_WORKSPACE_LAYOUT",
    "controller_output_values",
    "GAIN_ORDER",
    "controller_states",
    "phi_rho",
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
def phi_rho(e2: np.ndarray, rho: float, Gamma_r: float, eps_rho: float) -> np.ndarray:
    """phi_rho of (51), guarded at e2 = 0.

    With ``w_i = tanh(x_i)/x_i``, ``x_i = e2_i/eps``:
    ``Tanh^T Tanh / e2^T e2 = sum(w_i^2 e2_i^2) / (eps^2 sum(e2_i^2))``, a
    ratio in ``(0, 1/eps^2]`` that tends to ``1/eps^2`` as e2 -> 0. Hence
    ``phi_rho -> 16 rho e2 / (Gamma_r eps^2) -> 0``; at exactly e2 = 0 the
    function returns 0 (its limit), never NaN.
    """
    n2 = dot(e2, e2)
    if n2 == 0.0:
        return np.zeros_like(e2)
    num = 0.0
    for i in range(e2.shape[0]):
        w = _tanh_ratio_scalar(e2[i] / eps_rho)
        num += w * w * e2[i] * e2[i]
    ratio = num / (eps_rho * eps_rho * n2)
    return 16.0 * rho / Gamma_r * ratio * e2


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


@kernel
def controller_kernel(
    x: np.ndarray, inp: np.ndarray, gains: np.ndarray, J: np.ndarray, model_sign: float,
    centers: np.ndarray, width: float, act_code: int, act_a: float, act_b: float, starts: np.ndarray,
):
    """Kernel of :func:`controller_law`: the law (20)-(62) on arrays and floats.

    ``gains`` in :data:`GAIN_ORDER`; ``model_sign`` from
    ``kinematics.MODEL_SIGN``; ``centers`` (m, 7) and ``width`` of the RBF
    layer; ``act_*`` the actuator map's kernel arguments; ``starts`` the
    state layout's offsets (``ControllerParams.state_layout.starts``). Returns the fields
    of :class:`ControllerLaw` as a tuple, in order. ``v`` divides by dg/du
    without a guard (inf or NaN at a zero slope, which the simulation
    monitor diagnoses).
    """
    k_xi, k_xi0, k_omega, k_3 = gains[0], gains[1], gains[2], gains[3]
    eta_G, sigma_G, eta_Theta, sigma_Theta = gains[4], gains[5], gains[6], gains[7]
    gamma_0, Gamma_r, eps_rho, filter_tau = gains[8], gains[9], gains[10], gains[11]
    m = centers.shape[0]
    xi, omega, d_hat = inp[_I_XI[0]:_I_XI[1]], inp[_I_OMEGA[0]:_I_OMEGA[1]], inp[_I_DHAT[0]:_I_DHAT[1]]
    xi_d, xi_d_dot = inp[_I_XD[0]:_I_XD[1]], inp[_I_XD_DOT[0]:_I_XD_DOT[1]]
    y_up, y_low = inp[_I_UP[0]:_I_UP[1]], inp[_I_LOW[0]:_I_LOW[1]]
    s_e0, s_dG, s_th, s_r, s_b1, s_b2, s_u = (
        starts[_E0], starts[_DG], starts[_TH], starts[_R], starts[_B1], starts[_B2], starts[_U]
    )
    e0 = x[s_e0:starts[_E0 + 1]]
    x_dG = x[s_dG:starts[_DG + 1]]
    x_th = x[s_th:starts[_TH + 1]]
    dG_hat = x_dG.reshape((3, 3))  # views on the state
    theta_hat = x_th.reshape((m, 3))
    r = x[s_r]
    beta1_f, beta2_f, u = x[s_b1:starts[_B1 + 1]], x[s_b2:starts[_B2 + 1]], x[s_u:starts[_U + 1]]

    G = kinematic_matrix(xi)
    # (20)-(23)
    xi_y = xi_map_jacobian(xi, y_up, y_low)
    e1 = xi_error(xi, xi_d, y_up, y_low)
    # (25)
    beta1 = (-k_xi * e1 - k_xi0 * e0 - matvec(dG_hat, omega)) / xi_y + xi_d_dot
    beta1_dot = (beta1 - beta1_f) / filter_tau
    e2 = matvec(G, omega) - beta1
    # (36), (37), (51)
    rho = dot(xi, xi) + dot(omega, omega)
    phr = phi_rho(e2, rho, Gamma_r, eps_rho)
    # (17), (18): z = [xi, omega, r]
    z = np.empty(_N_Z)
    z[_Z_XI[0]:_Z_XI[1]] = xi
    z[_Z_OMEGA[0]:_Z_OMEGA[1]] = omega
    z[_Z_R] = r
    phi = rbf_layer(z, centers, width)
    h = nominal_h(omega, J, model_sign)
    # (45)
    inner = -k_omega * e2 - xi_y * e1 - 0.75 * e2 + beta1_dot - phr
    beta2 = matvec(kinematic_matrix_inverse(xi), inner) - h - matvec_t(theta_hat, phi) - d_hat
    beta2_dot = (beta2 - beta2_f) / filter_tau
    # (60)-(62)
    e3 = g_map(u, act_code, act_a, act_b) - beta2
    dg = g_slope(u, act_code, act_a, act_b)
    v = (-k_3 * e3 - matvec_t(G, e2) + beta2_dot) / dg

    dx = np.empty(x.size)
    dx[s_e0:starts[_E0 + 1]] = e1
    dx[s_dG:starts[_DG + 1]] = eta_G * (outer_flat(e1, omega) - sigma_G * x_dG)  # (32)
    dx[s_th:starts[_TH + 1]] = eta_Theta * (outer_flat(phi, e2) - sigma_Theta * x_th)  # (56)
    dx[s_r] = -gamma_0 * r + rho  # (36)
    dx[s_b1:starts[_B1 + 1]] = beta1_dot
    dx[s_b2:starts[_B2 + 1]] = beta2_dot
    dx[s_u:starts[_U + 1]] = v  # (62)
    return (
        dx, u, e1, e2, e3, v, beta1, beta2, beta1_dot, beta2_dot, xi_y, phi, phr, rho, dg,
        dG_hat, theta_hat, r,
    )


#: scratch of :func:`controller_rhs_into` (the caller's preallocated workspace)
CONTROLLER_WORKSPACE_LAYOUT = Layout.of(
    Field("xi_y", (3,), "1/rad", "Xi_y of (23)"),
    Field("inner", (3,), "rad/s^2", "the bracket of (45)"),
    Field("z", (RBF_INPUT_LAYOUT.size,), "", "RBF input z = [xi, omega, r] (17)"),
)
_W_XY, _W_IN = CONTROLLER_WORKSPACE_LAYOUT.start("xi_y"), CONTROLLER_WORKSPACE_LAYOUT.start("inner")
_W_Z = CONTROLLER_WORKSPACE_LAYOUT.start("z")


@inline_kernel
def controller_rhs_into(
    x: np.ndarray, i_x: int, i_xi: int, i_omega: int, ws: np.ndarray, i_d_hat: int, i_xi_d: int, i_xi_d_dot: int,
    i_y_up: int, i_y_low: int, i_g_u: int, i_dg_u: int, i_G: int, i_Gi: int, gains: np.ndarray, J: np.ndarray,
    model_sign: float, centers: np.ndarray, width: float, starts: np.ndarray, dx: np.ndarray, i_dx: int,
    i_out: int, i_ws: int,
) -> None:
    """:func:`controller_kernel` with no temporary array: the compiled engine's form of the law (20)-(62).

    The same formulas in the same order of operations, axis by axis (the
    matrix products summed from 0.0 in column order, as the compiled
    ``matvec``/``matvec_t``/``dot``), so the values equal
    :func:`controller_kernel`'s to round-off (``tests/test_into_kernels.py``).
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
    of ``CONTROLLER_WORKSPACE_LAYOUT.size``. ``v`` divides by dg/du without a
    guard, as :func:`controller_kernel`.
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
        # (20)-(23), as xi_map_jacobian and xi_error
        width_i = ws[i_y_up + i] - ws[i_y_low + i]
        s_i = (2.0 * x[i_xi + i] - ws[i_y_up + i] - ws[i_y_low + i]) / width_i
        s_d = (2.0 * ws[i_xi_d + i] - ws[i_y_up + i] - ws[i_y_low + i]) / width_i
        xy = 2.0 / ((ws[i_y_up + i] - ws[i_y_low + i]) * (1.0 - s_i * s_i)) if abs(s_i) < 1.0 else np.nan
        e1 = math.atanh(s_i) - math.atanh(s_d) if abs(s_i) < 1.0 and abs(s_d) < 1.0 else np.nan
        ws[i_ws + _W_XY + i] = xy
        ws[i_out + _O_E1[0] + i] = e1
        # (25)
        mg = 0.0
        for j in range(3):
            mg += x[i_x + s_dG + 3 * i + j] * x[i_omega + j]
        beta1 = (-k_xi * e1 - k_xi0 * x[i_x + s_e0 + i] - mg) / xy + ws[i_xi_d_dot + i]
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
    # (51), as phi_rho: phi_rho = k_rho e2 (0 at e2 = 0)
    n2 = 0.0 + e2_0 * e2_0 + e2_1 * e2_1 + e2_2 * e2_2
    zero_phr = n2 == 0.0
    k_rho = 0.0
    if not zero_phr:
        num = 0.0
        for i in range(3):
            e2_i = ws[i_out + _O_E2[0] + i]
            w = _tanh_ratio_scalar(e2_i / eps_rho)
            num += w * w * e2_i * e2_i
        ratio = num / (eps_rho * eps_rho * n2)
        k_rho = 16.0 * rho / Gamma_r * ratio
    # (17), (18): z = [xi, omega, r]; Theta-hat^T Phi and (56) in one pass over the nodes
    i_z = i_ws + _W_Z
    for i in range(3):
        ws[i_z + _Z_XI[0] + i] = x[i_xi + i]
        ws[i_z + _Z_OMEGA[0] + i] = x[i_omega + i]
    ws[i_z + _Z_R] = r
    ww = width * width
    tp0 = 0.0
    tp1 = 0.0
    tp2 = 0.0
    for k in range(m):
        acc = 0.0
        for j in range(_N_Z):
            d = ws[i_z + j] - centers[k, j]
            acc += d * d
        phi_k = np.exp(-acc / ww)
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
        phr = 0.0 if zero_phr else k_rho * e2_i
        e1_i = ws[i_out + _O_E1[0] + i]
        ws[i_ws + _W_IN + i] = -k_omega * e2_i - ws[i_ws + _W_XY + i] * e1_i - 0.75 * e2_i + dx[i_dx + s_b1 + i] - phr
    wz, wy, wx = x[i_omega + 0], x[i_omega + 1], x[i_omega + 2]
    jz, jy, jx = J[0], J[1], J[2]
    for i in range(3):
        if i == 0:
            h, tp = model_sign * ((jx - jy) * wx * wy) / jz, tp0
        elif i == 1:
            h, tp = model_sign * ((jz - jx) * wz * wx) / jy, tp1
        else:
            h, tp = model_sign * ((jy - jz) * wy * wz) / jx, tp2
        gi_in = 0.0
        for j in range(3):
            gi_in += ws[i_Gi + 3 * i + j] * ws[i_ws + _W_IN + j]
        beta2 = gi_in - h - tp - ws[i_d_hat + i]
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
    with np.errstate(divide="ignore", invalid="ignore"):
        values = controller_kernel(
            x, inp, p.gains, p.J, MODEL_SIGN[p.model], p.rbf.centers, p.rbf.width, act.code, act.a, act.b,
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
