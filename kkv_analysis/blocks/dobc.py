"""Disturbance-observer-based backstepping controller: the paper's DOBC baseline.

Sec. 4 (Figs 8-10) compares the proposed law with a "disturbance observer
based control (DOBC)" whose formula the paper does not give. docs/design.md fixes
it as the nonlinear disturbance observer (:mod:`.ndo`) with a backstepping
law, no neural network and no adaptation. To compare like with like, the law
here is the proposed one of (25), (45), (61) with exactly the novel parts
removed, and nothing else changed:

* no output mapping: ``e1 = xi - xi_d`` in angles (the proposed law works on
  ``Xi(y) - Xi(y_d)``, (20)-(23)), so nothing in the law knows the band;
* no Delta G adaptation (32), no RBF network (17)-(18), (56), no dynamic
  signal r and phi_rho (36), (51);
* the same integral action ``e0' = e1``, the same first-order filters for
  beta1', beta2', the same integral control ``u' = v`` through dg/du (60)-(62)
  for the non-affine input, and the same nominal h.

The law::

    beta1 = -k_xi e1 - k_xi0 e0 + xi_d'
    e2    = G omega - beta1
    beta2 = G^-1 [-k_omega e2 - e1 + beta1'] - h - d_hat
    e3    = g(u) - beta2
    v     = (dg/du)^-1 [-k_3 e3 - G^T e2 + beta2'],   u' = v

Gain rule (:meth:`DOBCParams.matched_to`): the DOBC takes the proposed law's
gains, k_omega increased by the 3/4 that (45) adds to it, so the linearised
error dynamics of both laws have the same outer-loop polynomial
``s^2 + k_xi s + k_xi0`` and the same inner-loop and actuator-loop gains
(k_omega + 3/4, k_3); what differs is only what the paper claims makes the
difference.

Block: the proposed controller's interface (inputs ``xi, omega, d_hat, xi_d,
xi_d_dot, y_up, y_low``; outputs ``u, e1, e2, e3, v, dG_norm, theta_norm,
r``; the last three are 0, the DOBC has no such states), states ``e0``,
``beta1_f``, ``beta2_f``, ``u`` (3 each). The band inputs are unused by the
law; the simulation does not stop when a DOBC run leaves the band (its law
stays defined), so band violations can be measured.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import control as ct
import numpy as np

from ..parameters import Validated, param
from .actuator import ActuatorParams
from .controller import (
    CONTROLLER_INPUT_LAYOUT,
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUT_LAYOUT,
    CONTROLLER_OUTPUTS,
    ControllerParams,
    law_buffer,
)
from .kernel import compiled, inline_kernel, kernel
from .kinematics import MODEL_SIGN, nominal_h_axis
from .layout import Field, Layout

__all__ = [
    "dobc_rhs_into",
    "DOBCParams", "DOBCLaw", "DOBC_GAIN_ORDER", "dobc_kernel", "dobc_law", "dobc_states", "make_dobc",
    "dobc_output_values", "DOBC_STATE_LAYOUT", "DOBC_WORKSPACE_LAYOUT",
]

#: states of the DOBC law (its inputs and outputs are the proposed controller's layouts)
DOBC_STATE_LAYOUT = Layout.of(
    Field("e0", (3,), "rad s", "integral of e1"),
    Field("beta1_f", (3,), "rad/s", "filtered beta1"),
    Field("beta2_f", (3,), "rad/s^2", "filtered beta2"),
    Field("u", (3,), "", "command u (u' = v)"),
)
_S_E0, _S_B1, _S_B2, _S_U = (DOBC_STATE_LAYOUT.bounds(n) for n in ("e0", "beta1_f", "beta2_f", "u"))
_N = DOBC_STATE_LAYOUT.size
_IN = CONTROLLER_INPUT_LAYOUT
_I_XI, _I_OMEGA, _I_DHAT = _IN.bounds("xi"), _IN.bounds("omega"), _IN.bounds("d_hat")
_I_XD, _I_XD_DOT = _IN.bounds("xi_d"), _IN.bounds("xi_d_dot")
_OUT = CONTROLLER_OUTPUT_LAYOUT
_O_U, _O_E1, _O_E2, _O_E3, _O_V = (_OUT.bounds(n) for n in ("u", "e1", "e2", "e3", "v"))
_O_ZERO = tuple(_OUT.start(n) for n in ("dG_norm", "theta_norm", "r"))  # outputs this law does not have: 0
_N_OUT = _OUT.size

#: scratch of :func:`dobc_rhs_into`: the virtual controls, for :class:`DOBCLaw`
DOBC_WORKSPACE_LAYOUT = Layout.of(
    Field("beta1", (3,), "rad/s", "virtual control beta1"), Field("beta2", (3,), "rad/s^2", "virtual control beta2")
)
_W_B1, _W_B2 = DOBC_WORKSPACE_LAYOUT.start("beta1"), DOBC_WORKSPACE_LAYOUT.start("beta2")
_N_W = DOBC_WORKSPACE_LAYOUT.size
_N_U = _O_U[1] - _O_U[0]  # the command's size
DOBC_GAIN_ORDER = ("k_xi", "k_xi0", "k_omega", "k_3", "filter_tau")


@dataclass(frozen=True)
class DOBCParams(Validated):
    """Gains of the DOBC baseline (defaults: matched to the proposed law's defaults)."""

    section = "dobc"
    k_xi: float = param(5.0, domain="positive", doc="outer-loop gain (= k_ξ of (25) by the matching rule)")
    k_xi0: float = param(1.0, domain="nonneg", doc="integral gain (= k_ξ,0 of (25))")
    k_omega: float = param(20.75, domain="positive", doc="inner-loop gain (= k_ω + 3/4 of (45))")
    k_3: float = param(30.0, domain="positive", doc="actuator-loop gain (= k_3 of (61))")
    filter_tau: float = param(0.01, domain="positive", unit="s", doc="time constant of the filters giving β̇₁, β̇₂")
    model: str = param(
        "paper", domain="choice", choices=("paper", "euler"), doc="nominal h: f as printed in (5), or (1)"
    )
    inertia: tuple[float, float, float] = param(
        (1.0, 0.5, 0.2), shape=(3,), domain="positive", unit="kg m^2", doc="nominal inertia in h = J⁻¹ f"
    )

    @classmethod
    def matched_to(cls, cp: ControllerParams) -> DOBCParams:
        """The DOBC gains by the matching rule for the proposed law's parameters ``cp``."""
        return cls(
            k_xi=cp.k_xi, k_xi0=cp.k_xi0, k_omega=cp.k_omega + 0.75, k_3=cp.k_3, filter_tau=cp.filter_tau,
            model=cp.model, inertia=cp.inertia,
        )

    @cached_property
    def J(self) -> np.ndarray:
        return np.asarray(self.inertia)

    @cached_property
    def gains(self) -> np.ndarray:
        return np.array([float(getattr(self, name)) for name in DOBC_GAIN_ORDER])

    @property
    def state_layout(self) -> Layout:
        return DOBC_STATE_LAYOUT

    @property
    def nstates(self) -> int:
        return DOBC_STATE_LAYOUT.size

    @property
    def slices(self) -> dict[str, slice]:
        return DOBC_STATE_LAYOUT.slices


def dobc_states() -> list[str]:
    """State names in order (e0, beta1_f, beta2_f, u)."""
    return DOBC_STATE_LAYOUT.labels()


class DOBCLaw(NamedTuple):
    """What the DOBC law computes at one instant."""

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
    dg_du: np.ndarray


@inline_kernel
def dobc_rhs_into(
    x: np.ndarray, i_x: int, i_xi: int, i_omega: int, ws: np.ndarray, i_d_hat: int, i_xi_d: int, i_xi_d_dot: int,
    i_g_u: int, i_dg_u: int, i_G: int, i_Gi: int, gains: np.ndarray, J: np.ndarray, model_sign: float,
    dx: np.ndarray, i_dx: int, i_out: int, i_ws: int,
) -> None:
    """The DOBC law with no temporary array: the one place it is written (the compiled engine's form;
    :func:`dobc_kernel` composes it for the block).

    On whole arrays and offsets, as :func:`~.controller.controller_rhs_into`:
    the law's states are ``x[i_x:]`` and ``xi``, ``omega`` are
    ``x[i_xi:i_xi + 3]``, ``x[i_omega:i_omega + 3]``; ``d_hat``, ``xi_d``,
    ``xi_d_dot``, ``g_u = g(u)``, ``dg_u = dg/du`` and ``G``, ``Gi`` (G(xi)
    and its inverse, row-major) are read from ``ws`` at their offsets; the
    matrix products are summed from 0.0 in column order. Writes the state
    derivative into ``dx[i_dx:]``, the block outputs into ``ws[i_out:]``
    (CONTROLLER_OUTPUT_LAYOUT; ``dG_norm``, ``theta_norm``, ``r`` are 0, as
    :func:`dobc_output_values`) and ``beta1``, ``beta2`` into ``ws[i_ws:]``
    (:data:`DOBC_WORKSPACE_LAYOUT`).
    """
    k_xi, k_xi0, k_omega, k_3, tau = gains[0], gains[1], gains[2], gains[3], gains[4]
    wz, wy, wx = x[i_omega], x[i_omega + 1], x[i_omega + 2]
    for i in range(3):
        e1 = x[i_xi + i] - ws[i_xi_d + i]
        beta1 = -k_xi * e1 - k_xi0 * x[i_x + _S_E0[0] + i] + ws[i_xi_d_dot + i]
        ws[i_ws + _W_B1 + i] = beta1
        g_om = 0.0 + ws[i_G + 3 * i] * wz + ws[i_G + 3 * i + 1] * wy + ws[i_G + 3 * i + 2] * wx
        ws[i_out + _O_E1[0] + i] = e1
        ws[i_out + _O_E2[0] + i] = g_om - beta1
        dx[i_dx + _S_E0[0] + i] = e1
        dx[i_dx + _S_B1[0] + i] = (beta1 - x[i_x + _S_B1[0] + i]) / tau  # beta1'
    e2_0, e2_1, e2_2 = ws[i_out + _O_E2[0]], ws[i_out + _O_E2[0] + 1], ws[i_out + _O_E2[0] + 2]
    in0 = -k_omega * e2_0 - ws[i_out + _O_E1[0]] + dx[i_dx + _S_B1[0]]
    in1 = -k_omega * e2_1 - ws[i_out + _O_E1[0] + 1] + dx[i_dx + _S_B1[0] + 1]
    in2 = -k_omega * e2_2 - ws[i_out + _O_E1[0] + 2] + dx[i_dx + _S_B1[0] + 2]
    for i in range(3):
        h = nominal_h_axis(i, wz, wy, wx, J, model_sign)
        gi_in = 0.0 + ws[i_Gi + 3 * i] * in0 + ws[i_Gi + 3 * i + 1] * in1 + ws[i_Gi + 3 * i + 2] * in2
        beta2 = gi_in - h - ws[i_d_hat + i]
        ws[i_ws + _W_B2 + i] = beta2
        beta2_dot = (beta2 - x[i_x + _S_B2[0] + i]) / tau
        e3 = ws[i_g_u + i] - beta2
        gt_e2 = 0.0 + ws[i_G + i] * e2_0 + ws[i_G + 3 + i] * e2_1 + ws[i_G + 6 + i] * e2_2
        v = (-k_3 * e3 - gt_e2 + beta2_dot) / ws[i_dg_u + i]
        dx[i_dx + _S_B2[0] + i] = beta2_dot
        dx[i_dx + _S_U[0] + i] = v
        ws[i_out + _O_U[0] + i] = x[i_x + _S_U[0] + i]
        ws[i_out + _O_E3[0] + i] = e3
        ws[i_out + _O_V[0] + i] = v
    for o in _O_ZERO:
        ws[i_out + o] = 0.0


@kernel
def dobc_kernel(
    x: np.ndarray, inp: np.ndarray, gains: np.ndarray, J: np.ndarray, model_sign: float,
    act_code: int, act_a: float, act_b: float,
):
    """The DOBC law on arrays and floats: :func:`dobc_rhs_into` after the actuator's
    :func:`~.actuator.actuator_into` and :func:`~.kinematics.kinematics_into`, composed as the compiled engine
    composes them, on one local buffer ``[inp, x, g(u), dg/du, G, G^-1, outputs, scratch]``; returns the
    fields of :class:`DOBCLaw` in order (``u`` a view on ``x``)."""
    buf, i_x, i_g, i_dg, i_G, i_Gi, i_out, i_ws = law_buffer(x, inp, _S_U[0], act_code, act_a, act_b, _N_W)
    dx = np.empty(_N)
    dobc_rhs_into(
        buf, i_x, _I_XI[0], _I_OMEGA[0], buf, _I_DHAT[0], _I_XD[0], _I_XD_DOT[0], i_g, i_dg, i_G, i_Gi, gains, J,
        model_sign, dx, 0, i_out, i_ws,
    )
    out, w = buf[i_out:i_ws], buf[i_ws:]
    return (
        dx, x[_S_U[0]:_S_U[1]], out[_O_E1[0]:_O_E1[1]], out[_O_E2[0]:_O_E2[1]], out[_O_E3[0]:_O_E3[1]],
        out[_O_V[0]:_O_V[1]], w[_W_B1:_W_B1 + _N_U], w[_W_B2:_W_B2 + _N_U], dx[_S_B1[0]:_S_B1[1]],
        dx[_S_B2[0]:_S_B2[1]], buf[i_dg:i_G],
    )


_dobc_kernel_compiled = compiled(dobc_kernel)


def dobc_law(x: np.ndarray, inp: np.ndarray, p: DOBCParams, act: ActuatorParams) -> DOBCLaw:
    """Evaluate the DOBC law at controller state ``x`` with the 21 controller inputs ``inp``."""
    values = _dobc_kernel_compiled(
        np.asarray(x, dtype=float, order="C"), np.asarray(inp, dtype=float, order="C"), p.gains, p.J,
        MODEL_SIGN[p.model], act.code, float(act.a), float(act.b),
    )
    law = DOBCLaw(*values)
    return law._replace(u=law.u.copy())


@kernel
def dobc_output_values(u: np.ndarray, e1: np.ndarray, e2: np.ndarray, e3: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Kernel: block outputs in the order of CONTROLLER_OUTPUTS (dG_norm, theta_norm, r are 0)."""
    out = np.zeros(_N_OUT)
    out[_O_U[0]:_O_U[1]] = u
    out[_O_E1[0]:_O_E1[1]] = e1
    out[_O_E2[0]:_O_E2[1]] = e2
    out[_O_E3[0]:_O_E3[1]] = e3
    out[_O_V[0]:_O_V[1]] = v
    return out


def dobc_output_vector(law: DOBCLaw) -> np.ndarray:
    """Block outputs in the order of CONTROLLER_OUTPUTS (dG_norm, theta_norm, r are 0)."""
    return dobc_output_values(law.u, law.e1, law.e2, law.e3, law.v)


def make_dobc(p: DOBCParams, act: ActuatorParams, name: str = "controller") -> ct.NonlinearIOSystem:
    """The DOBC law as a ``control.NonlinearIOSystem`` with the proposed controller's signals."""

    def update(t, x, u, params):
        return dobc_law(x, u, params.get("dobc", p), params.get("actuator", act)).dx

    def output(t, x, u, params):
        return dobc_output_vector(dobc_law(x, u, params.get("dobc", p), params.get("actuator", act)))

    return ct.nlsys(
        update,
        output,
        inputs=CONTROLLER_INPUTS,
        outputs=CONTROLLER_OUTPUTS,
        states=dobc_states(),
        name=name,
        params={"dobc": p, "actuator": act},
    )
