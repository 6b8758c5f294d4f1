"""Closed-loop runs: tracking, and every diagnosis triggered on purpose."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import kkv_analysis.simulation as simmod
from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.blocks.reference import ReferenceParams
from kkv_analysis.metrics import tracking_metrics
from kkv_analysis.scenario import InitialCondition, Scenario
from kkv_analysis.simulation import DIAGNOSES, simulate


def _with_solver(s: Scenario, **kw) -> Scenario:
    return dataclasses.replace(s, solver=dataclasses.replace(s.solver, **kw))


def test_short_run_tracks(short_scenario):
    res = simulate(short_scenario, engine="interconnect")
    assert res.success, res.outcome
    assert res.t[0] == 0.0 and res.t[-1] == pytest.approx(0.5)
    e = np.degrees(res.signal("xi") - res.signal("xi_d"))
    # the initial rates (0.5 rad/s on each axis) push the attitude towards the
    # band edge; the law must keep it inside the +-2 deg band ...
    assert np.max(np.abs(e)) < 2.0
    # ... and bring it back near the reference: after 0.4 s the error is small
    late = res.t >= 0.4
    assert np.max(np.abs(e[late])) < 0.2
    m = tracking_metrics(res)
    assert not m["band_left"] and min(m["band_distance_deg"]) > 0
    assert res.n_rhs > 0 and res.n_steps > 0


def test_signals_have_names(short_scenario):
    res = simulate(short_scenario, engine="interconnect")
    assert res.signal("xi").shape == (len(res.t), 3)
    np.testing.assert_array_equal(res.signal("xi[1]"), res.signal("xi")[:, 1])
    np.testing.assert_array_equal(res.signal("xi"), res.state("plant_xi"))
    with pytest.raises(KeyError, match="no signal named 'nope'"):
        res.signal("nope")


def test_band_left_when_raw_reference_jumps():
    # Sec. 4 as printed: theta_d jumps from +10 to -10 deg at t = 5 s while the
    # band is theta_d +- 2 deg; theta is continuous, so at t = 5 s it sits 20 deg
    # from the new reference, far outside the band.
    s = Scenario(t_final=5.5, reference=ReferenceParams(prefilter="none"))
    res = simulate(s, engine="interconnect")
    assert res.diagnosis is not None and res.diagnosis.code == "band_left"
    assert res.diagnosis.time == pytest.approx(5.0)
    assert "left the band" in res.diagnosis.message and "jumped" in res.diagnosis.message
    assert res.t[-1] < 5.0


def test_actuator_not_invertible_with_paper_map():
    # g(u) = u tanh u is never negative; the law drives u through 0, where dg/du = 0.
    s = Scenario(
        t_final=1.0,
        actuator=ActuatorParams(kind="u_tanh_u"),
        initial=InitialCondition(u_mode="given", u=(1.0, 1.0, 1.0)),
    )
    res = simulate(s, engine="interconnect")
    assert res.diagnosis is not None and res.diagnosis.code == "actuator_not_invertible"
    assert 0.0 < res.diagnosis.time < 0.01
    assert "dg/du" in res.diagnosis.message and "u_tanh_u" in res.diagnosis.message


def test_actuator_not_invertible_at_start():
    s = Scenario(t_final=1.0, actuator=ActuatorParams(kind="u_tanh_u"), initial=InitialCondition(u_mode="given"))
    res = simulate(s, engine="interconnect")
    assert res.diagnosis.code == "actuator_not_invertible" and res.diagnosis.time == 0.0
    assert res.n_steps == 0


def test_kinematic_singularity():
    # theta(0) = 85 deg with theta' = wz = 0.5 rad/s upward; with a 4.8 deg margin
    # the run must stop once |theta| exceeds 85.2 deg, during the first overshoot.
    s = Scenario(
        t_final=1.0,
        reference=ReferenceParams(offset_deg=(85.0, 0.0, 0.0), amplitude_deg=(0.0, 0.0, 0.0), band_deg=(10.0, 10.0, 10.0)),
        initial=InitialCondition(xi_deg=(85.0, 0.0, 0.0), omega=(0.5, 0.0, 0.0)),
    )
    res = simulate(_with_solver(s, singularity_margin_deg=4.8), engine="interconnect")
    assert res.diagnosis.code == "kinematic_singularity"
    assert 0.0 < res.diagnosis.time < 0.1
    assert "85.2 deg" in res.diagnosis.message


def test_non_finite_state(monkeypatch, short_scenario):
    real = simmod.initial_state

    def poisoned(loop, scenario):
        x = real(loop, scenario)
        x[loop.state_index("plant_eta")] = np.nan
        return x

    monkeypatch.setattr(simmod, "initial_state", poisoned)
    res = simulate(short_scenario, engine="interconnect")
    assert res.diagnosis.code == "non_finite_state"
    assert "plant_eta" in res.diagnosis.message


def test_step_budget(short_scenario):
    res = simulate(_with_solver(short_scenario, max_steps=5), engine="interconnect")
    assert res.diagnosis.code == "integrator_failure"
    assert "step budget of 5 steps" in res.diagnosis.message
    assert res.n_steps == 5


def test_integrator_failure_is_named(monkeypatch, short_scenario):
    # a right-hand side that turns NaN after t = 0.1 s: the solver rejects every
    # step and gives up; the run ends with a named diagnosis, not an exception.
    res0 = simulate(short_scenario, engine="interconnect")
    from kkv_analysis.closed_loop import build_closed_loop

    loop = build_closed_loop(short_scenario)
    real = loop.system._rhs

    def broken(t, x, u):
        return real(t, x, u) if t < 0.1 else np.full(len(x), np.nan)

    monkeypatch.setattr(loop.system, "_rhs", broken)
    res = simulate(short_scenario, loop=loop, engine="interconnect")
    assert res.diagnosis.code == "integrator_failure"
    assert "integrator gave up" in res.diagnosis.message
    assert 0.05 < res.diagnosis.time <= 0.1
    assert res0.success


def test_wall_clock_budget(short_scenario):
    res = simulate(_with_solver(short_scenario, wall_clock_s=1e-4), engine="interconnect")
    assert res.diagnosis.code == "wall_clock_budget"
    assert res.diagnosis.time < short_scenario.t_final


def test_every_diagnosis_code_is_tested():
    # the tests above trigger each code of DIAGNOSES once
    assert set(DIAGNOSES) == {
        "band_left", "kinematic_singularity", "actuator_not_invertible",
        "non_finite_state", "integrator_failure", "wall_clock_budget",
    }


def test_progress_reported(short_scenario):
    seen = []
    simulate(short_scenario, progress=lambda t, tf: seen.append((t, tf)), engine="interconnect")
    assert seen and seen[-1][0] == pytest.approx(0.5) and all(tf == 0.5 for _, tf in seen)
    assert all(b >= a for (a, _), (b, _) in zip(seen, seen[1:]))


def test_interconnect_progress_spaced_by_a_two_hundredth_of_the_horizon(short_scenario):
    seen = []
    res = simulate(short_scenario, engine="interconnect", progress=lambda t, tf: seen.append(t))
    gaps = np.diff(seen[:-1])
    assert np.all(gaps >= 0.5 / 200 - 1e-12)
    # RK45 steps of this run are shorter than 0.05 s, so no gap exceeds a step plus the spacing
    assert np.max(gaps) <= 0.05 + 0.5 / 200
    assert len(seen) >= min(res.n_steps, 200) // 2


def test_controller_model_choice_changes_the_law(short_scenario):
    # Eq. (5) prints f with the sign opposite to (1); both models must run, and
    # they must differ (the gyroscopic term is non-zero at the initial rates).
    euler = dataclasses.replace(
        short_scenario,
        controller=dataclasses.replace(short_scenario.controller, model="euler"),
        observer=dataclasses.replace(short_scenario.observer, model="euler"),
    )
    a, b = simulate(short_scenario, engine="interconnect"), simulate(euler, engine="interconnect")
    assert a.success and b.success
    assert np.max(np.abs(a.signal("u") - b.signal("u"))) > 1e-3


def test_a_diagnosis_is_an_immutable_value():
    d = simmod.Diagnosis("band_left", 5.0, "left")
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.time = 6.0  # a result's record of why it stopped cannot be edited afterwards
    assert d == simmod.Diagnosis("band_left", 5.0, "left") and len({d, simmod.Diagnosis("band_left", 5.0, "left")}) == 1


@pytest.mark.parametrize("method", ["RK23", "DOP853", "LSODA"])
def test_scipy_methods_take_scipys_own_steps(method):
    """Any scipy method other than the fixed-step 'RK4' runs as scipy's own solver: over 0.3 s (no reference
    jump, one segment) the run ends where ``scipy.integrate.solve_ivp`` with the same method, tolerances and
    max_step ends on the interconnect's public dynamics, in as many steps, with as many evaluations."""
    import scipy.integrate as si

    from kkv_analysis.closed_loop import build_closed_loop, initial_state

    s = _with_solver(Scenario(t_final=0.3), method=method, output_dt=0.3)
    loop = build_closed_loop(s)
    params = loop.params_for(s)
    x0 = initial_state(loop, s)
    sol = si.solve_ivp(lambda t, x: loop.system.dynamics(t, x, [], params), (0.0, 0.3), x0, method=method,
                       rtol=s.solver.rtol, atol=s.solver.atol, max_step=s.solver.max_step)
    assert sol.success
    res = simulate(s, engine="interconnect", loop=loop)
    assert res.success
    np.testing.assert_allclose(res.states[-1], sol.y[:, -1], rtol=1e-9, atol=1e-12)
    # DOP853's dense output (the run builds one per step) costs 3 more stages per step (scipy's
    # ``DOP853._dense_output_impl``); the other methods' dense outputs cost none
    assert res.n_rhs == sol.nfev + (3 * res.n_steps if method == "DOP853" else 0)
    assert res.n_steps == sol.t.size - 1  # scipy's accepted steps (its t holds every step's end)


@pytest.mark.parametrize("engine", ["interconnect", "compiled"])
def test_samples_are_the_output_grid_from_t0(engine):
    """A completed run is sampled at 0, dt, 2 dt, ... t_final exactly (dt = solver.output_dt), the initial
    state first: 0.3 s at dt = 0.02 s is 16 samples."""
    s = _with_solver(Scenario(t_final=0.3), output_dt=0.02)
    res = simulate(s, engine=engine)
    assert res.success
    np.testing.assert_allclose(res.t, np.linspace(0.0, 0.3, 16), rtol=0, atol=1e-15)
    from kkv_analysis.closed_loop import build_closed_loop, initial_state

    np.testing.assert_array_equal(res.states[0], initial_state(build_closed_loop(s), s))


# --------------------------------------------------------------------------- the default engine (issue 33)

@pytest.mark.parametrize("method", ["proposed", "dobc"])
def test_the_default_runs_compiled_and_gives_the_interconnects_answer(short_scenario, method):
    """``simulate(s)`` runs the compiled engine and returns the reference model's trajectory: the same samples,
    outputs equal to round-off (1e-9 of each signal's scale), the same outcome."""
    s = dataclasses.replace(short_scenario, method=method)
    auto, ref = simulate(s), simulate(s, engine="interconnect")
    assert auto.engine == "compiled" and ref.engine == "interconnect"
    assert auto.outcome == ref.outcome and auto.diagnosis is None
    np.testing.assert_array_equal(auto.t, ref.t)
    assert auto.output_names == ref.output_names
    scale = np.maximum(np.max(np.abs(ref.outputs), axis=0), 1.0)
    assert np.max(np.abs(auto.outputs - ref.outputs) / scale) < 1e-9


def test_the_default_stops_with_the_same_diagnosis_at_the_same_time(short_scenario):
    """A run that leaves the band (the raw square wave's jump, prefilter off) is diagnosed alike by both."""
    s = dataclasses.replace(short_scenario, t_final=1.2,  # the pitch command's first jump at 1 s
                            reference=ReferenceParams(period_s=(2.0, 3.0, 10.0), prefilter="none"))
    auto, ref = simulate(s), simulate(s, engine="interconnect")
    assert auto.engine == "compiled"
    assert auto.diagnosis is not None and auto.diagnosis.code == ref.diagnosis.code == "band_left"
    assert auto.diagnosis.time == pytest.approx(ref.diagnosis.time, abs=1e-9)


def test_the_default_falls_back_to_the_interconnect_where_compiled_cannot_run(short_scenario):
    import control as ct

    from kkv_analysis.closed_loop import build_closed_loop

    brief = dataclasses.replace(short_scenario, t_final=0.1)  # which engine ran is decided before the first step
    assert simulate(_with_solver(brief, method="RK23")).engine == "interconnect"  # no compiled RK23
    t = np.array([0.0, 0.1])
    assert simulate(brief, disturbance=(t, np.zeros((2, 3)))).engine == "interconnect"  # external input
    names = lambda b: [f"{b}[{i}]" for i in range(3)]  # noqa: E731
    pd = ct.nlsys(None, lambda t, x, u, p: -4.0 * (u[0:3] - u[6:9]) - 5.0 * u[3:6],
                  inputs=names("xi") + names("omega") + names("xi_d"), outputs=names("u"), name="pd")
    linear = dataclasses.replace(brief, actuator=ActuatorParams(kind="linear"))
    assert simulate(linear, loop=build_closed_loop(linear, controller=pd)).engine == "interconnect"  # user block
    with pytest.raises(simmod.ParameterError, match="engine must be one of"):
        simulate(short_scenario, engine="fast")
