"""Trim, linearisation and loop breaking (kkv_analysis.linear.trim, .loops)."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.errors import ParameterError, SimulationError
from kkv_analysis.linear.loops import (
    check_loop_poles,
    closed_loop_poles_from_loop,
    compare_poles,
    input_loop,
    output_loop,
    plant_and_controller,
)
from kkv_analysis.linear.trim import (
    LINEARIZE_EPS,
    TrimError,
    closed_loop_residual,
    is_autonomous,
    linearize_closed_loop,
    observer_fd_bias,
    trim_closed_loop,
    trim_plant,
    trim_scenario,
)
from kkv_analysis.scenario import Scenario


@pytest.fixture(scope="module")
def trimmed():
    """Default scenario, constant reference [10, 10, 0] deg, constant disturbance."""
    ts = trim_scenario(Scenario(), reference_deg=(10.0, 10.0, 0.0), disturbance="constant")
    loop = build_closed_loop(ts)
    return ts, loop, trim_closed_loop(ts, loop=loop)


def test_trim_scenario_is_autonomous_and_documented_transformation():
    s = Scenario()
    assert not is_autonomous(s)[0]
    ts = trim_scenario(s, reference_deg=(10.0, -5.0, 2.0), disturbance="constant")
    assert is_autonomous(ts)[0]
    assert ts.reference.amplitude_deg == (0.0, 0.0, 0.0) and ts.reference.offset_deg == (10.0, -5.0, 2.0)
    assert ts.reference.band_deg == s.reference.band_deg and ts.reference.prefilter == s.reference.prefilter
    assert ts.plant.disturbance_amplitude == (0.0, 0.0, 0.0) and ts.plant.chi_xi_gain == 0.0
    assert ts.plant.disturbance_bias == s.plant.disturbance_bias
    assert trim_scenario(s, reference_deg=(0, 0, 0)).plant.disturbance_bias == (0.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match="trim_scenario"):
        trim_closed_loop(s)
    with pytest.raises(ParameterError, match="disturbance"):
        trim_scenario(s, reference_deg=(0, 0, 0), disturbance="sine")


def test_closed_loop_trim_default_reference(trimmed):
    ts, loop, tr = trimmed
    assert tr.method == "find_operating_point"
    assert tr.residual < 1e-9 == tr.tol
    assert np.max(np.abs(closed_loop_residual(loop, ts, tr.state))) == pytest.approx(tr.residual, abs=1e-15)
    np.testing.assert_allclose(tr.attitude_deg, [10.0, 10.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(tr.omega, 0.0, atol=1e-10)
    # g(u) balances the constant disturbance d/J (no Delta h, eta = 0 at zero roll)
    bias = np.asarray(ts.plant.disturbance_bias) / np.asarray(ts.plant.inertia)
    np.testing.assert_allclose(tr.g_u, -bias, atol=1e-9)
    np.testing.assert_allclose(tr.values("observer_p2"), bias, atol=1e-9)  # d_hat = p2 at e = 0
    assert np.all(tr.dg_du > 1.0)
    assert tr.summary()["method"] == "find_operating_point"


def test_closed_loop_trim_at_pitch_60():
    ts = trim_scenario(Scenario(), reference_deg=(60.0, 0.0, 0.0), disturbance="constant")
    tr = trim_closed_loop(ts)
    assert tr.residual < 1e-9
    np.testing.assert_allclose(tr.attitude_deg, [60.0, 0.0, 0.0], atol=1e-8)


def test_impossible_tolerance_is_an_error_naming_residual_and_tol():
    ts = trim_scenario(Scenario(), reference_deg=(10.0, 10.0, 0.0), disturbance="constant")
    with pytest.raises(TrimError) as info:
        trim_closed_loop(ts, tol=1e-300, root_kwargs={"options": {"maxfev": 3}}, settle_time=0.5)
    msg = str(info.value)
    assert isinstance(info.value, SimulationError)
    assert "tol = 1.000e-300" in msg and "residual" in msg
    assert "find_operating_point" in msg and "simulate+refine" in msg


def test_no_equilibrium_when_actuator_cannot_produce_the_torque():
    # u tanh u >= 0 cannot produce the negative acceleration that balances the positive bias
    s = dataclasses.replace(Scenario(), actuator=ActuatorParams(kind="u_tanh_u"))
    ts = trim_scenario(s, reference_deg=(10.0, 10.0, 0.0), disturbance="constant")
    with pytest.raises(TrimError, match=r"cannot produce.*u tanh u >= 0"):
        trim_plant(ts)
    with pytest.raises(TrimError, match=r"closed loop has no equilibrium.*tol = 1.000e-09"):
        trim_closed_loop(ts, settle_time=0.5)


def test_trim_at_a_zero_actuator_slope_is_an_error():
    # u tanh u with no disturbance: f(x) = 0 at u = 0, but dg/du = 0 there and (61) divides by it
    s = dataclasses.replace(Scenario(), actuator=ActuatorParams(kind="u_tanh_u"))
    ts = trim_scenario(s, reference_deg=(10.0, 10.0, 0.0), disturbance="none")
    with pytest.raises(TrimError, match=r"dg/du\[\d\] = .* below solver.actuator_slope_min"):
        trim_closed_loop(ts)


def test_fallback_simulate_and_refine(monkeypatch):
    ts = trim_scenario(Scenario(), reference_deg=(10.0, 10.0, 0.0), disturbance="constant")

    def broken(*args, **kwargs):
        raise RuntimeError("forced failure")

    monkeypatch.setattr(ct, "find_operating_point", broken)
    tr = trim_closed_loop(ts, settle_time=10.0)
    assert tr.method == "simulate+refine"
    assert tr.residual < 1e-9
    assert any("forced failure" in n for n in tr.notes)
    assert any(n.startswith("simulated 10 s") for n in tr.notes)
    np.testing.assert_allclose(tr.attitude_deg, [10.0, 10.0, 0.0], atol=1e-8)
    # the note says how far the refinement moved from the simulated state: re-simulate the same 10 s here
    from kkv_analysis.simulation import simulate

    settle = dataclasses.replace(ts, t_final=10.0, solver=dataclasses.replace(ts.solver, output_dt=min(ts.solver.output_dt, 10.0)))
    x_sim = simulate(settle, engine="interconnect").states[-1]
    moved = float(np.max(np.abs(tr.state - x_sim)))
    (note,) = [n for n in tr.notes if n.startswith("refined: moved")]
    assert float(note.split("= ")[1].split()[0]) == pytest.approx(moved, rel=5e-3)  # printed with 4 digits
    assert moved > 0.0


def test_plant_trim_at_rest():
    ts = trim_scenario(Scenario(), reference_deg=(10.0, 10.0, 5.0), disturbance="constant")
    pt = trim_plant(ts, attitude_deg=(10.0, 10.0, 5.0))
    assert pt.residual < 1e-9
    np.testing.assert_allclose(pt.state[3:6], 0.0)
    xi = np.radians([10.0, 10.0, 5.0])
    assert pt.eta == pytest.approx(np.prod(xi) / ts.plant.eta_decay, rel=1e-9)  # eta' = -3 eta + theta psi gamma
    plant = next(s for s in build_closed_loop(ts).system.syslist if s.name == "plant")
    np.testing.assert_allclose(plant._rhs(0.0, pt.state, pt.u), 0.0, atol=1e-9)


def test_linearisation_matches_central_difference_jacobian(trimmed):
    ts, loop, tr = trimmed
    lin = linearize_closed_loop(ts, tr, loop=loop)
    assert lin.A.shape == (loop.system.nstates,) * 2 and lin.ninputs == 0
    assert lin.noutputs == loop.system.noutputs
    # columns that do not feed the observer's |e|^(1/2) term (see observer_fd_bias)
    for name in ("plant_xi[0]", "plant_xi[1]", "plant_eta", "controller_e0[2]", "controller_theta[3,1]", "controller_u[2]"):
        j = loop.state_index(name)
        h = 1e-6
        dx = np.zeros(loop.system.nstates)
        dx[j] = h
        col = (closed_loop_residual(loop, ts, tr.state + dx) - closed_loop_residual(loop, ts, tr.state - dx)) / (2 * h)
        np.testing.assert_allclose(lin.A[:, j], col, rtol=1e-4, atol=1e-4 * max(1.0, np.abs(col).max()), err_msg=name)


def test_observer_linearisation_is_exact_despite_the_sqrt_term(trimmed):
    ts, loop, tr = trimmed
    lin = linearize_closed_loop(ts, tr, loop=loop)
    i = loop.state_index("observer_omega_hat[0]")
    # omega_hat' = ... + k_d e + k_p1 |e|^(1/2) tanh(e/eps_s) + p2, e = omega - omega_hat: exact d/d omega_hat = -k_d
    assert lin.A[i, i] == pytest.approx(-ts.observer.k_d, abs=1e-8)
    # one plain forward difference carries the documented bias k_p1 sqrt(eps) tanh(eps/eps_s)/eps
    with np.errstate(all="ignore"):
        plain = ct.linearize(loop.system, tr.state, [], params=loop.params_for(ts), eps=LINEARIZE_EPS)
    assert plain.A[i, i] == pytest.approx(-(ts.observer.k_d + observer_fd_bias(ts, LINEARIZE_EPS)), rel=1e-4)
    assert observer_fd_bias(ts, 1e-6) == pytest.approx(0.1, rel=1e-3)


def test_closed_loop_eigenvalues_equal_poles_from_broken_loops(trimmed):
    ts, loop, tr = trimmed
    P, K = plant_and_controller(ts, tr, loop=loop)
    assert (P.ninputs, P.noutputs, P.nstates) == (3, 6, 7)
    assert (K.ninputs, K.noutputs) == (6, 3) and P.nstates + K.nstates == loop.system.nstates
    Li, Lo = input_loop(P, K), output_loop(P, K)
    assert (Li.ninputs, Li.noutputs, Lo.ninputs, Lo.noutputs) == (3, 3, 6, 6)
    eig = np.linalg.eigvals(linearize_closed_loop(ts, tr, loop=loop).A)
    for L in (Li, Lo):
        cmp = compare_poles(eig, closed_loop_poles_from_loop(L))
        assert cmp.passed, cmp.summary()
        assert cmp.max_error < 1e-6 and cmp.max_cluster_error < 1e-6
    # the wrong sign (positive feedback of L) gives other poles
    assert not compare_poles(eig, ct.feedback(Li, np.eye(3), sign=1).poles()).passed
    assert np.all(eig.real < 0)


def test_check_loop_poles_off_axis_trim():
    ts = trim_scenario(Scenario(), reference_deg=(20.0, -15.0, 10.0), disturbance="constant")
    tr = trim_closed_loop(ts)
    res = check_loop_poles(ts, tr)
    assert res["input"].passed and res["output"].passed
    assert res["input"].max_error < 1e-6


@pytest.mark.parametrize("eps_s", [0.0, 0.05])
def test_observer_fd_bias_is_the_difference_quotient_of_the_sqrt_term(eps_s):
    """The spurious gain a forward difference of step eps gets from k_p1 |e|^(1/2) sgn(e) at e = 0 is
    [k_p1 sqrt(eps) s(eps) - 0] / eps, with s the sign (eps_s = 0: 1, so k_p1 / sqrt(eps)) or its smoothing
    tanh(e / eps_s) of (46) as reconstructed."""
    import dataclasses as dc

    s = Scenario()
    s = dc.replace(s, observer=dc.replace(s.observer, k_p1=1.7, sign_smoothing=eps_s))
    eps = 1e-6
    sign = 1.0 if eps_s == 0.0 else np.tanh(eps / eps_s)
    assert observer_fd_bias(s, eps) == pytest.approx(1.7 * np.sqrt(eps) * sign / eps, rel=1e-12)
