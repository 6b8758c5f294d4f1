"""The baselines of the comparison study: the DOBC (NDO + backstepping) and the law without adaptation.

Each baseline must track a small step on the nominal plant, and the blocks
must be swapped by configuration alone (``Scenario.method``), with the same
signal interface as the proposed observer and controller.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kkv_analysis.blocks.controller import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, ControllerParams
from kkv_analysis.blocks.dobc import DOBCParams, dobc_law, make_dobc
from kkv_analysis.blocks.ndo import NDOParams, make_ndo, ndo_estimate, ndo_initial_state, ndo_rhs
from kkv_analysis.blocks.plant import PlantParams
from kkv_analysis.blocks.reference import ReferenceParams
from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.closed_loop import build_closed_loop, initial_state
from kkv_analysis.errors import ParameterError
from kkv_analysis.scenario import InitialCondition, Scenario, scenario_from_mapping
from kkv_analysis.simulation import simulate

# nominal plant: no disturbance, no chi/eta coupling, exact model (the Euler form of (1))
NOMINAL = PlantParams(disturbance_scale=0.0, chi_xi_gain=0.0, chi_eta_gain=0.0, eta_xi_gain=0.0, eta_omega_gain=0.0)


def _small_step(method: str, **controller) -> Scenario:
    """A 2 deg pitch step (+1 to -1 deg, prefiltered) at t = 2 s, from rest on the initial command, over 4 s."""
    s = Scenario(
        t_final=4.0,
        method=method,
        plant=NOMINAL,
        reference=ReferenceParams(amplitude_deg=(1.0, 0.0, 0.0), period_s=(4.0, 15.0, 10.0), offset_deg=(0.0, 0.0, 0.0)),
        initial=InitialCondition(xi_deg=(1.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)),  # at rest on the initial command
    )
    euler_c = dataclasses.replace(s.controller, model="euler", **controller)
    return dataclasses.replace(
        s, controller=euler_c, observer=dataclasses.replace(s.observer, model="euler"),
        ndo=dataclasses.replace(s.ndo, model="euler"), dobc=DOBCParams.matched_to(euler_c),
    )


@pytest.mark.parametrize("method, controller", [
    ("dobc", {}),
    ("proposed", {"eta_G": 0.0, "eta_Theta": 0.0}),  # the law without adaptive laws
    ("proposed", {}),
])
def test_baseline_tracks_a_small_step(method, controller):
    # command +1 deg for 2 s then -1 deg; the prefilter (wn = 3, zeta = 1) gives
    # xi_d(4 s) = -1 + 2 (1 + 3 * 2) exp(-3 * 2) = -0.9653 deg (critically damped
    # step response 2 s after the step); the output must follow xi_d closely
    s = _small_step(method, **controller)
    res = simulate(s)
    assert res.success, res.outcome
    err = np.degrees(res.signal("xi")[:, 0] - res.signal("xi_d")[:, 0])
    assert np.max(np.abs(err)) < 0.02  # 1 % of the step; measured 0.005-0.006 deg
    xd_end = -1.0 + 2.0 * (1.0 + 3.0 * 2.0) * np.exp(-6.0)
    assert np.degrees(res.signal("xi_d")[-1, 0]) == pytest.approx(xd_end, abs=1e-6)
    assert np.degrees(res.signal("xi")[-1, 0]) == pytest.approx(xd_end, abs=0.01)
    assert np.max(np.abs(np.degrees(res.signal("xi")[:, 1:]))) < 0.05  # the other axes stay put


def test_method_swaps_blocks_by_configuration():
    proposed = build_closed_loop(Scenario())
    dobc = build_closed_loop(scenario_from_mapping({"method": "dobc"}))
    assert [s.name for s in dobc.system.syslist] == [s.name for s in proposed.system.syslist]
    assert dobc.output_names == proposed.output_names  # same signals: the contract
    assert any(n.startswith("observer_z[") for n in dobc.state_names)
    assert not any(n.startswith("controller_theta[") for n in dobc.state_names)
    assert dobc.structure != proposed.structure
    with pytest.raises(ParameterError, match="structure"):
        dobc.params_for(Scenario())


def test_dobc_block_interface_is_the_controller_interface():
    sysm = make_dobc(DOBCParams(), ActuatorParams())
    assert list(sysm.input_labels) == CONTROLLER_INPUTS and list(sysm.output_labels) == CONTROLLER_OUTPUTS
    ndo = make_ndo(NDOParams(), ActuatorParams())
    assert list(ndo.output_labels) == [f"d_hat[{i}]" for i in range(3)]


def test_ndo_estimate_converges_at_rate_L():
    # d_hat' = L (d - d_hat): with omega' = h + g + d and a constant d, the
    # estimation error decays as exp(-L t) (derivation in blocks/ndo.py)
    p, act = NDOParams(L=4.0, model="euler"), ActuatorParams(kind="linear", b=1.0)
    from kkv_analysis.blocks.kinematics import MODEL_SIGN, nominal_h

    d = np.array([0.3, -0.2, 0.1])
    omega = np.array([0.1, 0.2, -0.1])
    u = np.array([0.05, -0.02, 0.01])
    z = ndo_initial_state(omega, p)
    assert np.allclose(ndo_estimate(z, omega, p.L), 0.0)
    dt, n = 1e-4, 5000  # integrate to t = 0.5 s with omega evolving under d
    for _ in range(n):
        omega_dot = nominal_h(omega, p.J, MODEL_SIGN["euler"]) + u + d
        z = z + dt * ndo_rhs(z, omega, u, p.L, p.J, MODEL_SIGN["euler"], act.code, act.a, act.b)
        omega = omega + dt * omega_dot
    expected = d * (1.0 - np.exp(-p.L * n * dt))
    np.testing.assert_allclose(ndo_estimate(z, omega, p.L), expected, rtol=2e-3, atol=1e-5)  # Euler step error O(dt L)


def test_matched_gain_rule():
    cp = ControllerParams(k_xi=4.0, k_xi0=0.5, k_omega=12.0, k_3=25.0, filter_tau=0.02)
    d = DOBCParams.matched_to(cp)
    assert (d.k_xi, d.k_xi0, d.k_omega, d.k_3, d.filter_tau) == (4.0, 0.5, 12.75, 25.0, 0.02)


def test_dobc_initial_state_is_consistent():
    s = scenario_from_mapping({"method": "dobc"})
    loop = build_closed_loop(s)
    x0 = initial_state(loop, s)
    sl = loop.block_slices
    inp = np.concatenate([x0[0:6], np.zeros(3), loop.reference_signals(0.0, x0, s)])
    law = dobc_law(x0[sl["controller"]], inp, s.dobc, s.actuator)
    np.testing.assert_allclose(law.e3, 0.0, atol=1e-12)  # u(0) = g^-1(beta2(0))
    np.testing.assert_allclose(law.beta1_dot, 0.0, atol=1e-9)  # filters start on their inputs
    np.testing.assert_allclose(law.beta2_dot, 0.0, atol=1e-9)
    np.testing.assert_allclose(ndo_estimate(x0[sl["observer"]], x0[3:6], s.ndo.L), 0.0, atol=1e-15)


def test_dobc_run_continues_outside_the_band_and_a_method_without_kernel_is_refused_compiled(monkeypatch):
    # raw square waves: the band jumps 20 deg at t = 5 s; the proposed law stops there
    # (Xi undefined), the DOBC law does not use the band and keeps running
    s = scenario_from_mapping({"method": "dobc", "t_final": 5.5, "reference": {"prefilter": "none"}})
    res = simulate(s)
    assert res.success and res.t[-1] == pytest.approx(5.5)
    xi = np.degrees(res.signal("xi")[:, 0])
    up = np.degrees(res.signal("y_up")[:, 0])
    assert np.any(xi > up)  # just after the jump the output is above the new band
    # every registered method has a compiled kernel; one without (a user's own controller) is refused clearly
    from kkv_analysis import methods

    monkeypatch.setitem(methods.METHODS, "dobc", dataclasses.replace(methods.METHODS["dobc"], kernel=None, pack=None, pack_class=None))
    with pytest.raises(ParameterError, match=r"method 'dobc' has no compiled kernel .*\['proposed'\].*interconnect"):
        simulate(s, engine="compiled")
