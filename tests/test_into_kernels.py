"""The compiled engine's allocation-free kernels (``*_into``) at offsets, against the blocks' array forms.

Each block's equations are written once, in its ``_into`` kernel (or a per-axis kernel it calls); the
array forms the python-control blocks call (``plant_rhs``, ``controller_kernel``, ``observer_rhs``, ...)
compose that kernel on their own arrays at offset 0, with ``actuator_into`` and ``kinematics_into`` as the
engine composes them. The equations themselves are held to the paper by ``tests/paper_model.py``
(``test_paper_equations.py``, ``test_dobc_equations.py``); what this file holds is the engine's way of
calling them: whole arrays and offsets into them (the engine's state and workspace), parameter matrices as
tuples of rows, the shared values (g(u), dg/du, G, G^-1) computed once and read by several blocks. Here
every input sits at a non-zero offset between pad values that no kernel may read (:func:`_embed`), so a
wrong offset shows as a wrong value; for every actuator kind, both nominal models, with and without sign
smoothing and prefilter, at e2 = 0 (phi_rho's guarded limit) and outside the band (NaN in the same places).

Tolerance: rtol = atol = 1e-12. Called from Python the two calls run the same operations; they may differ
only where numpy's matmul (the test's own shared values) and the kernels' loops sum in different orders,
a few ulps; a wrong offset or operand shows at 1e-3 or worse (the smallest gain ratio in the inputs is 1e-2).
"""

from __future__ import annotations

import numpy as np
import pytest

from kkv_analysis.blocks.actuator import KINDS, ActuatorParams, actuator_into, g_map, g_scalar, g_slope, \
    g_slope_scalar
from kkv_analysis.blocks.controller import (
    CONTROLLER_OUTPUT_LAYOUT,
    CONTROLLER_WORKSPACE_LAYOUT,
    ControllerParams,
    controller_kernel,
    controller_norms_into,
    controller_output_values,
    controller_rhs_into,
)
from kkv_analysis.blocks.dobc import DOBC_WORKSPACE_LAYOUT, DOBCParams, dobc_kernel, dobc_output_values, dobc_rhs_into
from kkv_analysis.blocks.kinematics import MODEL_SIGN, kinematic_matrix, kinematic_matrix_inverse, kinematics_into
from kkv_analysis.blocks.ndo import ndo_estimate, ndo_into, ndo_rhs
from kkv_analysis.blocks.observer import observer_estimate, observer_into, observer_rhs
from kkv_analysis.blocks.plant import PlantParams, plant_rhs, plant_rhs_into
from kkv_analysis.blocks.rbf import RBFParams
from kkv_analysis.blocks.reference import ReferenceParams, reference_rhs, reference_rhs_into, reference_signals, \
    reference_signals_into

TOL = dict(rtol=1e-12, atol=1e-12)
ACTS = [ActuatorParams(kind=k) for k in KINDS]
PAD = 1.0e6  # between the parts of an embedded array: read by mistake, it changes every result


def _embed(*parts):
    """The parts (arrays, or an int n for n NaN to be written) one after the other in one array, each after
    a pad value, and their offsets."""
    chunks, offsets, k = [], [], 0
    for p in parts:
        p = np.full(p, np.nan) if isinstance(p, int) else np.atleast_1d(np.asarray(p, dtype=float))
        chunks += [np.array([PAD]), p]
        offsets.append(k + 1)
        k += 1 + p.size
    return np.concatenate(chunks), offsets


def _band_inputs(rng, inside=True):
    """xi, xi_d, xi_d_dot, y_up, y_low with xi inside the band (or the first axis outside)."""
    xi_d = rng.uniform(-0.2, 0.2, 3)
    b = rng.uniform(0.02, 0.05, 3)
    xi = xi_d + rng.uniform(-0.9, 0.9, 3) * b
    if not inside:
        xi[0] = xi_d[0] + 1.5 * b[0]
    return xi, xi_d, rng.uniform(-0.3, 0.3, 3), xi_d + b, xi_d - b


@pytest.mark.parametrize("act", ACTS, ids=KINDS)
def test_scalar_actuator_maps_equal_the_array_maps(act):
    u = np.linspace(-3.0, 3.0, 13)
    g = np.array([g_scalar(v, act.code, act.a, act.b) for v in u])
    sl = np.array([g_slope_scalar(v, act.code, act.a, act.b) for v in u])
    np.testing.assert_array_equal(g, g_map(u, act.code, act.a, act.b))
    np.testing.assert_array_equal(sl, g_slope(u, act.code, act.a, act.b))
    x, (i_u,) = _embed(u)
    out, (i_g, i_dg) = _embed(u.size, u.size)
    actuator_into(x, i_u, u.size, act.code, act.a, act.b, out, i_g, i_dg)
    np.testing.assert_array_equal(out[i_g:i_g + u.size], g)
    np.testing.assert_array_equal(out[i_dg:i_dg + u.size], sl)


def _shared(xi, u, act):
    """g(u), dg/du, G(xi), G(xi)^-1 (row-major) as the engine computes them once per evaluation."""
    x, (i_xi, i_u) = _embed(xi, u)
    out, (i_g, i_dg, i_G, i_Gi) = _embed(3, 3, 9, 9)
    actuator_into(x, i_u, 3, act.code, act.a, act.b, out, i_g, i_dg)
    kinematics_into(x, i_xi, out, i_G, i_Gi)
    return out[i_g:i_g + 3], out[i_dg:i_dg + 3], out[i_G:i_G + 9], out[i_Gi:i_Gi + 9]


def test_kinematics_into_equals_the_matrices():
    rng = np.random.default_rng(1)
    for _ in range(10):
        xi = rng.uniform(-1.2, 1.2, 3)
        x, (i_xi,) = _embed(xi)
        out, (i_G, i_Gi) = _embed(9, 9)
        kinematics_into(x, i_xi, out, i_G, i_Gi)
        np.testing.assert_array_equal(out[i_G:i_G + 9], kinematic_matrix(xi).ravel())
        np.testing.assert_array_equal(out[i_Gi:i_Gi + 9], kinematic_matrix_inverse(xi).ravel())


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("act", ACTS, ids=KINDS)
def test_plant_rhs_into_equals_plant_rhs(seed, act):
    rng = np.random.default_rng(seed)
    p = PlantParams(
        inertia_scale=tuple(rng.uniform(0.7, 1.3, 3)),
        delta_G=tuple(map(tuple, rng.uniform(-0.1, 0.1, (3, 3)))),
        delta_h_omega=tuple(map(tuple, rng.uniform(-0.3, 0.3, (3, 3)))),
        delta_h_xi=tuple(map(tuple, rng.uniform(-0.3, 0.3, (3, 3)))),
        disturbance_phase=tuple(rng.uniform(-3, 3, 3)),
    )
    a = p.arrays
    args = (a.J, a.J_true, a.dG, a.A_h, a.B_h, a.d_bias, a.d_amp, a.d_phase, a.coeffs)
    for _ in range(5):
        t, x, u = float(rng.uniform(0, 30)), rng.uniform(-0.5, 0.5, 7), rng.uniform(-2, 2, 3)
        g, _, G, _ = _shared(x[:3], u, act)
        xs, (i_x,) = _embed(x)
        ws, (i_g, i_G) = _embed(g, G)
        dx, (i_dx,) = _embed(7)
        plant_rhs_into(t, xs, i_x, ws, i_g, i_G, *args, dx, i_dx)
        np.testing.assert_allclose(dx[i_dx:], plant_rhs(t, x, u, *args, act.code, act.a, act.b), **TOL)


@pytest.mark.parametrize("eps", [1e-3, 0.0])
@pytest.mark.parametrize("act", ACTS, ids=KINDS)
def test_observer_and_ndo_into_equal_their_kernels(eps, act):
    rng = np.random.default_rng(5)
    for model in ("paper", "euler"):
        J, sign = rng.uniform(0.2, 1.0, 3), MODEL_SIGN[model]
        for _ in range(5):
            x, omega, u = rng.uniform(-0.2, 0.2, 6), rng.uniform(-0.5, 0.5, 3), rng.uniform(-2, 2, 3)
            g = g_map(u, act.code, act.a, act.b)
            d_hat = observer_estimate(x, omega, 0.1, 0.2, eps)
            xs, (i_x, i_om) = _embed(x, omega)
            ws, (i_g, i_d) = _embed(g, 3)
            dx, (i_dx,) = _embed(6)
            observer_into(xs, i_x, i_om, 0.1, 0.2, 0.3, eps, J, sign, ws, i_g, i_d, dx, i_dx)
            np.testing.assert_allclose(ws[i_d:i_d + 3], d_hat, **TOL)
            np.testing.assert_allclose(dx[i_dx:], observer_rhs(x, omega, u, 0.1, 0.2, 0.3, eps, J, sign, act.code,
                                                               act.a, act.b), **TOL)
            z = x[:3]
            xs, (i_x, i_om) = _embed(z, omega)
            ws, (i_g, i_d) = _embed(g, 3)
            dx, (i_dx,) = _embed(3)
            ndo_into(xs, i_x, i_om, 20.75, J, sign, ws, i_g, i_d, dx, i_dx)
            np.testing.assert_allclose(ws[i_d:i_d + 3], ndo_estimate(z, omega, 20.75), **TOL)
            np.testing.assert_allclose(dx[i_dx:], ndo_rhs(z, omega, u, 20.75, J, sign, act.code, act.a, act.b),
                                       **TOL)


@pytest.mark.parametrize("prefilter", ["second_order", "none"])
def test_reference_into_equals_its_kernels(prefilter):
    p = ReferenceParams(prefilter=prefilter, offset_deg=(1.0, -2.0, 0.5), amplitude_deg=(10.0, 10.0, 3.0))
    rng = np.random.default_rng(3)
    pre = prefilter != "none"
    for t in [0.0, 2.5, 4.999, 5.0, 7.5, 13.0, *rng.uniform(0, 30, 5)]:
        x = rng.uniform(-0.2, 0.2, 6)
        xs, (i_x,) = _embed(x)
        got, (i_out,) = _embed(12)
        reference_signals_into(t, xs, i_x, p.offset, p.amplitude, p.period, p.band, pre, got, i_out)
        np.testing.assert_array_equal(got[i_out:], reference_signals(t, x, p.offset, p.amplitude, p.period, p.band,
                                                                     pre))
        got, (i_dx,) = _embed(6)
        reference_rhs_into(t, xs, i_x, p.offset, p.amplitude, p.period, 3.0, 0.8, got, i_dx)
        np.testing.assert_allclose(got[i_dx:], reference_rhs(t, x, p.offset, p.amplitude, p.period, 3.0, 0.8), **TOL)


def _controller_case(rng, p: ControllerParams, act: ActuatorParams, inside=True, e2_zero=False):
    xi, xi_d, xi_d_dot, y_up, y_low = _band_inputs(rng, inside)
    omega, d_hat = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.3, 0.3, 3)
    x = rng.uniform(-0.3, 0.3, p.nstates)
    x[p.slices["r"]] = abs(x[p.slices["r"]])
    if e2_zero:  # at rest on the reference: e1 = beta1 = e2 = 0 exactly (u != 0: dg/du of u tanh u vanishes at 0)
        xi, xi_d, xi_d_dot, omega = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
        y_up, y_low = np.full(3, 0.03), np.full(3, -0.03)
        x[:] = 0.0
        x[p.slices["u"]] = 0.5
    inp = np.concatenate([xi, omega, d_hat, xi_d, xi_d_dot, y_up, y_low])
    return x, inp


@pytest.mark.parametrize("case", ["inside", "outside", "e2_zero"])
@pytest.mark.parametrize("act", ACTS, ids=KINDS)
def test_controller_rhs_into_equals_controller_kernel(case, act):
    rng = np.random.default_rng(7)
    for model, n_nodes in (("paper", 7), ("euler", 3)):
        p = ControllerParams(model=model, rbf=RBFParams(n_nodes=n_nodes), eta_G=2.0, sigma_Theta=0.3)
        for _ in range(4):
            x, inp = _controller_case(rng, p, act, inside=case != "outside", e2_zero=case == "e2_zero")
            starts = p.state_layout.starts
            with np.errstate(divide="ignore", invalid="ignore"):
                law = controller_kernel(x, inp, p.gains, p.J, MODEL_SIGN[p.model], p.rbf.centers, p.rbf.width,
                                        act.code, act.a, act.b, starts)
                xi, omega, d_hat, xi_d, xi_d_dot, y_up, y_low = (inp[3 * k:3 * k + 3] for k in range(7))
                xs, (i_xi, i_om, i_x) = _embed(xi, omega, x)
                n_out = CONTROLLER_OUTPUT_LAYOUT.size
                ws, offsets = _embed(d_hat, xi_d, xi_d_dot, y_up, y_low, *_shared(xi, x[p.slices["u"]], act), n_out,
                                     CONTROLLER_WORKSPACE_LAYOUT.size)
                i_out = offsets[-2]
                dx, (i_dx,) = _embed(x.size)
                controller_rhs_into(xs, i_x, i_xi, i_om, ws, *offsets[:9], p.gains, p.J, MODEL_SIGN[p.model],
                                    p.rbf.centers, p.rbf.width, starts, dx, i_dx, i_out, offsets[-1])
                controller_norms_into(xs, i_x, p.state_layout.starts, ws, i_out)
            want_out = controller_output_values(law[1], law[2], law[3], law[4], law[5], law[15], law[16], law[17])
            dx, out = dx[i_dx:], ws[i_out:i_out + n_out]
            np.testing.assert_allclose(dx, law[0], **TOL)
            np.testing.assert_allclose(out, want_out, **TOL)
            if case == "outside":
                assert np.isnan(dx).any()  # the band left: the law is NaN there, in both forms
            if case == "e2_zero":
                assert not np.isnan(dx).any()


@pytest.mark.parametrize("act", ACTS, ids=KINDS)
def test_dobc_rhs_into_equals_dobc_kernel(act):
    rng = np.random.default_rng(9)
    for model in ("paper", "euler"):
        p = DOBCParams(model=model)
        for _ in range(5):
            xi, xi_d, xi_d_dot, y_up, y_low = _band_inputs(rng)
            omega, d_hat = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.3, 0.3, 3)
            x = rng.uniform(-0.3, 0.3, p.nstates)
            inp = np.concatenate([xi, omega, d_hat, xi_d, xi_d_dot, y_up, y_low])
            with np.errstate(divide="ignore", invalid="ignore"):
                law = dobc_kernel(x, inp, p.gains, p.J, MODEL_SIGN[p.model], act.code, act.a, act.b)
                xs, (i_xi, i_om, i_x) = _embed(xi, omega, x)
                n_out = CONTROLLER_OUTPUT_LAYOUT.size
                ws, offsets = _embed(d_hat, xi_d, xi_d_dot, *_shared(xi, x[p.slices["u"]], act), n_out,
                                     DOBC_WORKSPACE_LAYOUT.size)
                dx, (i_dx,) = _embed(x.size)
                dobc_rhs_into(xs, i_x, i_xi, i_om, ws, *offsets[:7], p.gains, p.J, MODEL_SIGN[p.model], dx, i_dx,
                              offsets[-2], offsets[-1])
            np.testing.assert_allclose(dx[i_dx:], law[0], **TOL)
            np.testing.assert_allclose(ws[offsets[-1]:offsets[-1] + 3], law[6], **TOL)  # beta1
            np.testing.assert_allclose(ws[offsets[-1] + 3:offsets[-1] + 6], law[7], **TOL)  # beta2
            np.testing.assert_allclose(ws[offsets[-2]:offsets[-2] + n_out],
                                       dobc_output_values(law[1], law[2], law[3], law[4], law[5]), **TOL)
