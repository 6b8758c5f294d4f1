"""Nonlinear disturbance observer (NDO) of the DOBC baseline (docs/design.md).

The observer of the disturbance-observer-based controller that the paper
compares against (Sec. 4, Figs 8-10; the paper gives no formula, docs/design.md
fixes the standard form of Chen's NDO)::

    z'    = -L z - L (L omega + h(omega) + g(u))
    d_hat = z + L omega

so that ``d_hat' = L (d - d_hat)`` with ``d`` everything in omega' not
explained by the nominal ``h + g`` (the same lumped disturbance the STDO of
(46) estimates): a first-order estimate with bandwidth ``L`` [rad/s], the
same on the three axes. ``z(0) = -L omega(0)`` starts the estimate at 0.

Block: inputs ``omega[0..2]``, ``u[0..2]``; output ``d_hat[0..2]`` (the STDO's
interface, so the two observers are swapped by ``Scenario.method``); states
``z[0..2]``. :func:`ndo_rhs` and :func:`ndo_estimate` are kernels
(:mod:`.kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np

from ..parameters import Validated, param
from .actuator import ActuatorParams
from .kernel import compiled, inline_kernel, kernel
from .kinematics import MODEL_SIGN, nominal_h_axis
from .layout import Field, Layout
from .observer import OBSERVER_INPUT_LAYOUT, OBSERVER_OUTPUT_LAYOUT, observer_buffer

__all__ = ["NDOParams", "ndo_estimate", "ndo_estimate_axis", "ndo_rhs", "ndo_into", "ndo_initial_state", "make_ndo", "NDO_STATE_LAYOUT"]

#: state of the NDO (its inputs and output are the STDO's: OBSERVER_INPUT_LAYOUT, OBSERVER_OUTPUT_LAYOUT)
NDO_STATE_LAYOUT = Layout.of(Field("z", (3,), "rad/s^2", "internal state z = d_hat - L omega"))
_Z = NDO_STATE_LAYOUT.bounds("z")
_IN_OMEGA, _IN_U = OBSERVER_INPUT_LAYOUT.slice("omega"), OBSERVER_INPUT_LAYOUT.slice("u")


@dataclass(frozen=True)
class NDOParams(Validated):
    """Gain of the DOBC baseline's nonlinear disturbance observer."""

    section = "ndo"
    L: float = param(
        20.75, domain="positive", unit="rad/s",
        doc="observer bandwidth L; default = the inner-loop gain k_ω + 3/4 of the proposed law (our rule)",
    )
    model: str = param(
        "paper", domain="choice", choices=("paper", "euler"),
        doc="nominal h used by the NDO: f as printed in (5), or the Euler form (1)",
    )
    inertia: tuple[float, float, float] = param(
        (1.0, 0.5, 0.2), shape=(3,), domain="positive", unit="kg m^2", doc="nominal inertia used in h = J⁻¹ f"
    )

    @cached_property
    def J(self) -> np.ndarray:
        return np.asarray(self.inertia)


@kernel
def ndo_estimate_axis(z: float, omega: float, L: float) -> float:
    """d_hat = z + L omega of one axis: the one place the estimate is written."""
    return z + L * omega


@kernel
def ndo_estimate(x: np.ndarray, omega: np.ndarray, L: float) -> np.ndarray:
    """d_hat = z + L omega."""
    out = np.empty(omega.shape[0])
    for i in range(omega.shape[0]):
        out[i] = ndo_estimate_axis(x[_Z[0] + i], omega[i], L)
    return out


@inline_kernel
def ndo_into(
    x: np.ndarray, i_x: int, i_omega: int, L: float, J: np.ndarray, model_sign: float, ws: np.ndarray,
    i_g_u: int, i_d_hat: int, dx: np.ndarray, i_dx: int,
) -> None:
    """d_hat (:func:`ndo_estimate_axis`) into ``ws`` and z' = -L z - L (L omega + h + g(u)) into ``dx``: the one
    place the NDO's dynamics are written (the compiled engine's form, on whole arrays and offsets as
    :func:`~.observer.observer_into`: states ``x[i_x:]``, omega ``x[i_omega:i_omega + 3]``, ``g_u = g(u)``
    given in ``ws[i_g_u:]``, d_hat into ``ws[i_d_hat:]``, the derivative into ``dx[i_dx:]``;
    :func:`ndo_rhs` composes it for the block)."""
    wz, wy, wx = x[i_omega], x[i_omega + 1], x[i_omega + 2]
    for i in range(3):
        w_i = x[i_omega + i]
        ws[i_d_hat + i] = ndo_estimate_axis(x[i_x + _Z[0] + i], w_i, L)
        h = nominal_h_axis(i, wz, wy, wx, J, model_sign)
        dx[i_dx + _Z[0] + i] = -L * x[i_x + _Z[0] + i] - L * (L * w_i + h + ws[i_g_u + i])


_N = NDO_STATE_LAYOUT.size


@kernel
def ndo_rhs(
    x: np.ndarray, omega: np.ndarray, u: np.ndarray, L: float, J: np.ndarray, model_sign: float,
    act_code: int, act_a: float, act_b: float,
) -> np.ndarray:
    """z' = -L z - L (L omega + h + g(u)): :func:`ndo_into` after the actuator's
    :func:`~.actuator.actuator_into`, as the compiled engine composes them."""
    buf, i_g, i_d_hat = observer_buffer(x, omega, u, act_code, act_a, act_b)
    dx = np.empty(_N)
    ndo_into(buf, 0, _N, L, J, model_sign, buf, i_g, i_d_hat, dx, 0)
    return dx


_ndo_estimate_compiled = compiled(ndo_estimate)
_ndo_rhs_compiled = compiled(ndo_rhs)


def _c(v) -> np.ndarray:
    return np.asarray(v, dtype=float, order="C")


def ndo_initial_state(omega0: np.ndarray, p: NDOParams) -> np.ndarray:
    """z(0) = -L omega(0), so that d_hat(0) = 0 (as the STDO's)."""
    return -p.L * np.asarray(omega0, dtype=float)


def make_ndo(p: NDOParams, act: ActuatorParams, name: str = "observer") -> ct.NonlinearIOSystem:
    """The NDO as a ``control.NonlinearIOSystem`` (inputs omega, u; output d_hat)."""

    def update(t, x, u, params):
        q, a = params.get("ndo", p), params.get("actuator", act)
        return _ndo_rhs_compiled(_c(x), _c(u[_IN_OMEGA]), _c(u[_IN_U]), float(q.L), q.J, MODEL_SIGN[q.model], a.code,
                                 float(a.a), float(a.b))

    def output(t, x, u, params):
        return _ndo_estimate_compiled(_c(x), _c(u[_IN_OMEGA]), float(params.get("ndo", p).L))

    return ct.nlsys(
        update,
        output,
        inputs=OBSERVER_INPUT_LAYOUT.labels(),
        outputs=OBSERVER_OUTPUT_LAYOUT.labels(),
        states=NDO_STATE_LAYOUT.labels(),
        name=name,
        params={"ndo": p, "actuator": act},
    )
