"""Super-twisting disturbance observer (STDO), the lost eq. (46), reconstructed.

The paper gives only the gains (k_d, k_p1, k_p2) and the internal states
(p1, p2, omega_hat) of (46); the equation itself was an image and is lost.
Following ``docs/design.md``, the reconstruction is::

    e          = omega - omega_hat
    omega_hat' = h(omega) + g(u) + k_d e + p1
    p1         = k_p1 |e|^(1/2) sign(e) + p2          (algebraic)
    p2'        = k_p2 sign(e)
    d_hat      = k_d e + p1

so that the estimation error obeys ``e' = d - d_hat``, a super-twisting
algorithm with an extra linear term, and ``p2`` integrates towards the lumped
disturbance (everything in omega' not explained by ``h + g``: d, Delta h,
chi and any model error). ``sign`` is smoothed as ``tanh(e / eps_s)`` when
``sign_smoothing = eps_s > 0`` (a named approximation; ``0`` uses the
discontinuous sign, which makes adaptive integration chatter).

:func:`observer_estimate` and :func:`observer_rhs` are the kernels (numba
``register_jitable``, see ``kinematics``) shared with the compiled engine.

Block: inputs ``omega[0..2]``, ``u[0..2]``; output ``d_hat[0..2]``; states
``omega_hat[0..2]``, ``p2[0..2]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np

from ..parameters import Validated, param
from .actuator import ActuatorParams, actuator_into
from .kernel import compiled, inline_kernel, kernel
from .kinematics import MODEL_SIGN, nominal_h_axis
from .layout import Field, Layout

__all__ = [
    "ObserverParams",
    "observer_update",
    "observer_output",
    "observer_rhs",
    "observer_estimate",
    "stdo_estimate_axis",
    "observer_buffer",
    "observer_into",
    "smooth_sign",
    "make_observer",
    "OBSERVER_STATE_LAYOUT",
    "OBSERVER_INPUT_LAYOUT",
    "OBSERVER_OUTPUT_LAYOUT",
]

#: inputs of either disturbance observer (the STDO here, the NDO of the DOBC baseline)
OBSERVER_INPUT_LAYOUT = Layout.of(
    Field("omega", (3,), "rad/s", "measured body rates"), Field("u", (3,), "", "command u")
)
#: output of either disturbance observer
OBSERVER_OUTPUT_LAYOUT = Layout.of(Field("d_hat", (3,), "rad/s^2", "lumped-disturbance estimate"))
#: states of the STDO (46): the rate estimate and the integral term p2
OBSERVER_STATE_LAYOUT = Layout.of(
    Field("omega_hat", (3,), "rad/s", "rate estimate"), Field("p2", (3,), "rad/s^2", "integral (twisting) term")
)
_W_HAT, _P2 = OBSERVER_STATE_LAYOUT.bounds("omega_hat"), OBSERVER_STATE_LAYOUT.bounds("p2")
_N = OBSERVER_STATE_LAYOUT.size
_IN_OMEGA, _IN_U = OBSERVER_INPUT_LAYOUT.slice("omega"), OBSERVER_INPUT_LAYOUT.slice("u")


@dataclass(frozen=True)
class ObserverParams(Validated):
    """Gains of the reconstructed STDO (46); Sec. 4 sets all three to 0.1."""

    section = "observer"
    k_d: float = param(0.1, domain="nonneg", unit="1/s", doc="linear gain k_d of (46), Sec. 4")
    k_p1: float = param(0.1, domain="nonneg", doc="square-root gain k_p1 of (46), Sec. 4")
    k_p2: float = param(0.1, domain="nonneg", unit="rad/s^3", doc="integral (twisting) gain k_p2 of (46), Sec. 4")
    sign_smoothing: float = param(
        1e-3, domain="nonneg", unit="rad/s", doc="ε_s of sign(e) ≈ tanh(e/ε_s); 0 = exact sign"
    )
    model: str = param(
        "paper", domain="choice", choices=("paper", "euler"),
        doc="nominal h used by the observer: f as printed in (5), or the Euler form (1)",
    )
    inertia: tuple[float, float, float] = param(
        (1.0, 0.5, 0.2), shape=(3,), domain="positive", unit="kg m^2", doc="nominal inertia used in h = J⁻¹ f"
    )

    @cached_property
    def J(self) -> np.ndarray:
        return np.asarray(self.inertia)


@kernel
def _smooth_sign_scalar(e: float, eps: float) -> float:
    """sign(e), or tanh(e/eps) when eps > 0 (the one place the smoothing is written)."""
    if eps > 0.0:
        return np.tanh(e / eps)
    return np.sign(e)


@kernel
def smooth_sign(e: np.ndarray, eps: float) -> np.ndarray:
    """sign(e), or tanh(e/eps) when eps > 0, elementwise of a 1-D array."""
    out = np.empty(e.shape[0])
    for i in range(e.shape[0]):
        out[i] = _smooth_sign_scalar(e[i], eps)
    return out


@kernel
def stdo_estimate_axis(e: float, p2: float, k_d: float, k_p1: float, sg: float) -> float:
    """d_hat = k_d e + k_p1 |e|^(1/2) sign(e) + p2 of one axis (46, reconstructed), ``sg`` the (smoothed)
    sign of ``e = omega - omega_hat``: the one place the estimate is written."""
    return k_d * e + k_p1 * np.sqrt(np.abs(e)) * sg + p2


@kernel
def observer_estimate(x: np.ndarray, omega: np.ndarray, k_d: float, k_p1: float, eps: float) -> np.ndarray:
    """Kernel: d_hat = k_d e + p1, p1 = k_p1 |e|^(1/2) sign(e) + p2 (46, reconstructed)."""
    n = omega.shape[0]
    out = np.empty(n)
    for i in range(n):
        e = omega[i] - x[_W_HAT[0] + i]
        out[i] = stdo_estimate_axis(e, x[_P2[0] + i], k_d, k_p1, _smooth_sign_scalar(e, eps))
    return out


@inline_kernel
def observer_into(
    x: np.ndarray, i_x: int, i_omega: int, k_d: float, k_p1: float, k_p2: float, eps: float, J: np.ndarray,
    model_sign: float, ws: np.ndarray, i_g_u: int, i_d_hat: int, dx: np.ndarray, i_dx: int,
) -> None:
    """The STDO (46, reconstructed): d_hat into ``ws`` (3) and [omega_hat', p2'] into ``dx`` in one pass.

    The one place the observer's dynamics are written: ``omega_hat' = h +
    g(u) + d_hat``, ``p2' = k_p2 sign(e)`` (the estimate is
    :func:`stdo_estimate_axis`). The compiled engine's form, on whole arrays
    and offsets (no slices): the observer's states are ``x[i_x:]``
    (:data:`OBSERVER_STATE_LAYOUT`) and omega is ``x[i_omega:i_omega + 3]``;
    the actuator's output ``g_u = g(u)`` is given in ``ws[i_g_u:i_g_u + 3]``,
    d_hat is written to ``ws[i_d_hat:i_d_hat + 3]`` and the state derivative
    to ``dx[i_dx:]``. ``sign(e)`` (or its smoothing) is evaluated once per
    axis for both, and nothing is allocated. :func:`observer_rhs` composes it
    for the block.
    """
    wz, wy, wx = x[i_omega], x[i_omega + 1], x[i_omega + 2]
    for i in range(3):
        e = x[i_omega + i] - x[i_x + _W_HAT[0] + i]
        sg = _smooth_sign_scalar(e, eps)
        d = stdo_estimate_axis(e, x[i_x + _P2[0] + i], k_d, k_p1, sg)
        ws[i_d_hat + i] = d
        h = nominal_h_axis(i, wz, wy, wx, J, model_sign)
        dx[i_dx + _W_HAT[0] + i] = h + ws[i_g_u + i] + d
        dx[i_dx + _P2[0] + i] = k_p2 * sg


_N_OM, _N_U = _IN_OMEGA.stop - _IN_OMEGA.start, _IN_U.stop - _IN_U.start


@kernel
def observer_buffer(x: np.ndarray, omega: np.ndarray, u: np.ndarray, act_code: int, act_a: float, act_b: float):
    """An observer's local buffer ``[x, omega, g(u), dg/du, d_hat]`` (the engine's arrangement: the states,
    then the shared values) for calling its ``_into`` kernel on its own arrays; returns it and the offsets of
    g(u) and d_hat (the states at 0, omega after them)."""
    n_x = x.shape[0]
    buf = np.empty(n_x + _N_OM + 2 * _N_U + _N_OM)
    buf[:n_x] = x
    buf[n_x:n_x + _N_OM] = omega
    i_g = n_x + _N_OM
    actuator_into(u, 0, _N_U, act_code, act_a, act_b, buf, i_g, i_g + _N_U)
    return buf, i_g, i_g + 2 * _N_U


@kernel
def observer_rhs(
    x: np.ndarray, omega: np.ndarray, u: np.ndarray, k_d: float, k_p1: float, k_p2: float, eps: float,
    J: np.ndarray, model_sign: float, act_code: int, act_a: float, act_b: float,
) -> np.ndarray:
    """Kernel: [omega_hat', p2'] of the STDO: :func:`observer_into` after the actuator's
    :func:`~.actuator.actuator_into`, as the compiled engine composes them.

    ``model_sign`` from ``MODEL_SIGN``, ``act_*`` from the actuator.
    """
    buf, i_g, i_d_hat = observer_buffer(x, omega, u, act_code, act_a, act_b)
    dx = np.empty(_N)
    observer_into(buf, 0, _N, k_d, k_p1, k_p2, eps, J, model_sign, buf, i_g, i_d_hat, dx, 0)
    return dx


_observer_estimate_compiled = compiled(observer_estimate)
_observer_rhs_compiled = compiled(observer_rhs)


def observer_output(x: np.ndarray, omega: np.ndarray, p: ObserverParams) -> np.ndarray:
    """d_hat = k_d e + p1 (46, reconstructed) [rad/s^2]."""
    return _observer_estimate_compiled(_c(x), _c(omega), float(p.k_d), float(p.k_p1), float(p.sign_smoothing))


def _c(v) -> np.ndarray:
    return np.asarray(v, dtype=float, order="C")


def observer_update(
    x: np.ndarray, omega: np.ndarray, u: np.ndarray, p: ObserverParams, act: ActuatorParams
) -> np.ndarray:
    """[omega_hat', p2'] of the reconstructed STDO."""
    return _observer_rhs_compiled(
        _c(x), _c(omega), _c(u), float(p.k_d), float(p.k_p1), float(p.k_p2), float(p.sign_smoothing), p.J,
        MODEL_SIGN[p.model], act.code, float(act.a), float(act.b),
    )


def make_observer(p: ObserverParams, act: ActuatorParams, name: str = "observer") -> ct.NonlinearIOSystem:
    """The STDO as a ``control.NonlinearIOSystem`` (inputs omega, u; output d_hat)."""

    def update(t, x, u, params):
        return observer_update(x, u[_IN_OMEGA], u[_IN_U], params.get("observer", p), params.get("actuator", act))

    def output(t, x, u, params):
        return observer_output(x, u[_IN_OMEGA], params.get("observer", p))

    return ct.nlsys(
        update,
        output,
        inputs=OBSERVER_INPUT_LAYOUT.labels(),
        outputs=OBSERVER_OUTPUT_LAYOUT.labels(),
        states=OBSERVER_STATE_LAYOUT.labels(),
        name=name,
        params={"observer": p, "actuator": act},
    )
