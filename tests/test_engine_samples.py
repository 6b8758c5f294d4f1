"""The compiled per-sample plant terms (``engine.samples.plant_terms_along``) against the blocks' Python forms.

The proof audit of (67) reads ``omega'``, ``h(omega)``, ``g(u)`` and
``G(xi)`` at every sample of a run from one compiled loop; here each is
held, sample by sample, to the numpy path the python-control blocks run
(``plant_update``, ``nominal_h``, ``actuator_map``, ``kinematic_matrix``)
on random states, for every actuator kind and with every model error of the
plant switched on (Delta G, Delta h, inertia scale, disturbance, chi, eta),
so that no term of (8) can be dropped unnoticed. The two differ only by
round-off (numba's loop sums and libm against numpy's BLAS and SIMD
functions): the tolerance is 1e-12 relative to each quantity's scale.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kkv_analysis.blocks.actuator import KINDS, ActuatorParams, actuator_map
from kkv_analysis.blocks.kinematics import MODEL_SIGN, kinematic_matrix, nominal_h
from kkv_analysis.blocks.plant import PLANT_STATE_LAYOUT, PlantParams, plant_update
from kkv_analysis.engine.samples import plant_terms_along
from kkv_analysis.errors import ParameterError

N = 200


def _plant() -> PlantParams:
    """A plant with every model error non-zero (the paper's C1 has Delta G = Delta h = 0)."""
    base = PlantParams()
    return dataclasses.replace(
        base,
        delta_G=((0.01, -0.02, 0.0), (0.03, 0.01, -0.01), (0.0, 0.02, 0.015)),
        delta_h_omega=((0.1, 0.0, -0.05), (0.02, -0.1, 0.0), (0.0, 0.03, 0.08)),
        delta_h_xi=((0.2, -0.1, 0.0), (0.0, 0.15, 0.05), (-0.05, 0.0, 0.1)),
        inertia_scale=(1.1, 0.9, 1.05),
    )


def _samples(rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.sort(rng.uniform(0.0, 30.0, N))
    x = np.empty((N, PLANT_STATE_LAYOUT.size))
    x[:, PLANT_STATE_LAYOUT.slice("xi")] = rng.uniform(-1.2, 1.2, (N, 3))  # |theta| < pi/2: G defined
    x[:, PLANT_STATE_LAYOUT.slice("omega")] = rng.uniform(-3.0, 3.0, (N, 3))
    x[:, PLANT_STATE_LAYOUT.slice("eta")] = rng.uniform(-0.5, 0.5, (N, 1))
    u = rng.uniform(-4.0, 4.0, (N, 3))
    return t, x, u


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("model", sorted(MODEL_SIGN))
def test_each_term_is_the_blocks_python_form(kind, model):
    rng = np.random.default_rng(17)
    t, x, u = _samples(rng)
    plant, act = _plant(), ActuatorParams(kind=kind)
    J_model = np.array([2.0, 3.0, 4.0])
    sign = MODEL_SIGN[model]
    got = plant_terms_along(t, x, u, plant, act, J_model, sign)
    want = {
        "x_dot": np.array([plant_update(t[k], x[k], u[k], plant, act) for k in range(N)]),
        "h": np.array([nominal_h(x[k, PLANT_STATE_LAYOUT.slice("omega")], J_model, sign) for k in range(N)]),
        "g_u": np.array([actuator_map(u[k], act) for k in range(N)]),
        "G": np.array([kinematic_matrix(x[k, PLANT_STATE_LAYOUT.slice("xi")]) for k in range(N)]),
    }
    for name, w in want.items():
        assert got[name].shape == w.shape, name
        scale = np.max(np.abs(w))
        assert scale > 0.0, name
        np.testing.assert_allclose(got[name], w, rtol=0.0, atol=1e-12 * scale, err_msg=name)
    np.testing.assert_array_equal(got["omega_dot"], got["x_dot"][:, PLANT_STATE_LAYOUT.slice("omega")])


def test_every_plant_term_moves_the_result():
    """Each model error of the plant changes omega' (none is silently ignored by the compiled loop)."""
    rng = np.random.default_rng(3)
    t, x, u = _samples(rng)
    act, J = ActuatorParams(), np.array([2.0, 3.0, 4.0])
    full = plant_terms_along(t, x, u, _plant(), act, J, -1.0)["x_dot"]
    for field, zero in (("delta_G", ((0.0,) * 3,) * 3), ("delta_h_omega", ((0.0,) * 3,) * 3),
                        ("delta_h_xi", ((0.0,) * 3,) * 3), ("inertia_scale", (1.0, 1.0, 1.0))):
        off = plant_terms_along(t, x, u, dataclasses.replace(_plant(), **{field: zero}), act, J, -1.0)["x_dot"]
        assert np.max(np.abs(off - full)) > 1e-6, field


@pytest.mark.parametrize("shapes, needle", [
    (((N,), (N, 6), (N, 3)), "x_plant (n, 7)"),
    (((N,), (N, 7), (N, 2)), "u (n, 3)"),
    (((N, 1), (N, 7), (N, 3)), "t must be (n,)"),
])
def test_bad_shapes_are_named(shapes, needle):
    t, x, u = (np.zeros(s) for s in shapes)
    with pytest.raises(ParameterError, match="plant_terms_along") as err:
        plant_terms_along(t, x, u, PlantParams(), ActuatorParams(), np.ones(3), -1.0)
    assert needle in str(err.value) and "got shapes" in str(err.value)


def test_bad_model_inertia_is_named():
    t, x, u = np.zeros(2), np.zeros((2, 7)), np.zeros((2, 3))
    with pytest.raises(ParameterError, match=r"J_model must be 3 inertias .*got"):
        plant_terms_along(t, x, u, PlantParams(), ActuatorParams(), np.ones(4), -1.0)
