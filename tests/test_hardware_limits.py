"""Saturation of the control torque (``hardware.torque_limit_nm``, ``kkv_analysis.blocks.hardware``).

Closed form: the toolkit's plant made a double integrator (no inertia error, chi, eta coupling or d0; the
linear actuator g(u) = u), at rest at xi = 0, under a constant command u = [u0, 0, 0] (a user controller whose
state u does not move). With only omega_z non-zero the gyroscopic terms (products of two rates) vanish and
theta' = omega_z cos(gamma) + omega_y sin(gamma) = omega_z (gamma = 0), so with the torque J_z g clipped to
T: omega_z(t) = a t and theta(t) = a t^2 / 2 with a = min(u0, T / J_z) (J_true = J).
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest

from kkv_analysis.blocks.hardware import HardwareParams
from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.errors import ParameterError
from kkv_analysis.scenario import Scenario, scenario_from_mapping
from kkv_analysis.simulation import simulate

U0 = 5.0


def _held_command():
    return ct.nlsys(lambda t, x, u, params: np.zeros(3), lambda t, x, u, params: x, inputs=["xi[0]"],
                    outputs=[f"u[{i}]" for i in range(3)], states=[f"u[{i}]" for i in range(3)], name="controller")


def _run(limit_factor: float):
    base = scenario_from_mapping({
        "t_final": 0.5,
        "plant": {"inertia_scale": [1.0, 1.0, 1.0], "chi_xi_gain": 0.0, "chi_eta_gain": 0.0, "eta_xi_gain": 0.0,
                  "eta_omega_gain": 0.0, "disturbance_scale": 0.0},
        "actuator": {"kind": "linear", "b": 1.0},
        "reference": {"amplitude_deg": [0.0, 0.0, 0.0], "offset_deg": [0.0, 0.0, 0.0], "band_deg": [80.0, 80.0, 80.0]},
        "initial": {"xi_deg": [0.0, 0.0, 0.0], "omega": [0.0, 0.0, 0.0]},
        "solver": {"rtol": 1e-10, "atol": 1e-12, "output_dt": 0.05},
    })
    J_z = base.plant.arrays.J[0]
    s = dataclasses.replace(base, hardware=HardwareParams(torque_limit_nm=(limit_factor * U0 * J_z, 0.0, 0.0)))
    loop = build_closed_loop(s, controller=_held_command(), controller_x0=[U0, 0.0, 0.0])
    return simulate(s, loop=loop, engine="interconnect")


@pytest.mark.parametrize("factor", [0.4, 0.9999, 1.0001])
def test_a_saturated_constant_command_accelerates_at_the_limit(factor):
    r = _run(factor)
    assert r.diagnosis is None
    a = min(U0, factor * U0)  # T / J_z = factor U0: the limit binds just inside (factor < 1), not just outside
    t = r.t
    np.testing.assert_allclose(r.outputs[:, r.output_names.index("omega[0]")], a * t, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(r.outputs[:, r.output_names.index("xi[0]")], 0.5 * a * t**2, rtol=1e-7, atol=1e-10)
    for name in ("omega[1]", "omega[2]", "xi[1]", "xi[2]"):
        assert np.max(np.abs(r.outputs[:, r.output_names.index(name)])) < 1e-12


def test_torque_limit_domain():
    with pytest.raises(ParameterError, match=r"hardware.torque_limit_nm.*>= 0.*got"):
        scenario_from_mapping({"hardware": {"torque_limit_nm": [1.0, -1.0, 1.0]}})
    assert not Scenario().hardware.torque_limited
    assert HardwareParams(torque_limit_nm=(0.0, 0.0, 1e-3)).torque_limited


def test_both_engines_saturate_the_kkv_loop_alike():
    s = Scenario(t_final=0.4)
    s = dataclasses.replace(s, solver=dataclasses.replace(s.solver, output_dt=0.01))
    free = simulate(s, engine="compiled")
    J = s.plant.arrays.J
    from kkv_analysis.blocks.actuator import actuator_map

    u = free.outputs[:, [free.output_names.index(f"u[{i}]") for i in range(3)]]
    torque = np.abs(actuator_map(u, s.actuator) * J)
    limit = 0.5 * np.max(torque, axis=0)  # half the peak torque of the free run: the limit binds on every axis
    limited = dataclasses.replace(s, hardware=HardwareParams(torque_limit_nm=tuple(limit)))
    a = simulate(limited, engine="interconnect")
    b = simulate(limited, engine="compiled")
    assert a.n_steps == b.n_steps and np.array_equal(a.t, b.t) and a.diagnosis == b.diagnosis
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)
    assert np.max(np.abs(b.states[-1] - free.states[-1])) > 1e-4  # the limit changed the run
