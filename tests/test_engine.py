"""The compiled engine against the reference (interconnect) path.

The compiled engine re-expresses scipy's RK45 decision for decision and
composes the same block kernels, so the two paths take the same steps
(identical RHS and step counts) and their trajectories differ by round-off
only. The stated tolerance of the agreement tests is 1e-6 rad on the angles
(the issue's figure) and 1e-6 relative on every state; what the paths
actually reach (about 1e-13 rad, see benchmarks/bench_engine.py) is far
inside it. The first test in a fresh checkout compiles the engine (about
30 s); later processes load numba's on-disk cache.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.blocks.kernel import STAMP_SUFFIX
from kkv_analysis.blocks.plant import PlantParams
from kkv_analysis.blocks.reference import ReferenceParams
from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.engine import cache as engine_cache
from kkv_analysis.engine import driver as engine_driver
from kkv_analysis.errors import ParameterError
from kkv_analysis.scenario import InitialCondition, Scenario
from kkv_analysis.simulation import simulate

ANGLE_TOL = 1e-6  # rad


def _words(message: str) -> str:
    return re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", message)


def _solver(s: Scenario, **kw) -> Scenario:
    return dataclasses.replace(s, solver=dataclasses.replace(s.solver, **kw))


def _both(s: Scenario):
    return simulate(s, engine="interconnect"), simulate(s, engine="compiled")


def _assert_agree(ref, res):
    assert res.state_names == ref.state_names and res.output_names == ref.output_names
    np.testing.assert_array_equal(res.t, ref.t)
    assert (res.n_rhs, res.n_steps) == (ref.n_rhs, ref.n_steps)
    np.testing.assert_allclose(res.signal("xi"), ref.signal("xi"), rtol=0, atol=ANGLE_TOL)
    scale = np.maximum(1.0, np.max(np.abs(ref.states), axis=0))
    assert np.max(np.abs(res.states - ref.states) / scale) < 1e-6
    oscale = np.maximum(1.0, np.nanmax(np.abs(ref.outputs), axis=0))
    assert np.nanmax(np.abs(res.outputs - ref.outputs) / oscale) < 1e-6


def test_rk45_agrees_with_interconnect_across_a_breakpoint():
    # condition C3-like plant (disturbance x3, chi, eta, Delta h) over 5.5 s: the
    # pitch command switches at t = 5 s, a segment boundary of both paths
    plant = PlantParams(
        disturbance_scale=3.0, disturbance_phase=(0.0, 1.0, 2.0), chi_xi_gain=1.5, chi_eta_gain=3.0,
        eta_decay=1.0, delta_h_xi=((0.5, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.0, 0.5)),
        delta_G=((0.05, 0.025, 0.0), (-0.025, 0.05, 0.025), (0.0, -0.025, 0.05)),
        inertia_scale=(1.2, 0.85, 1.15),
    )
    s = Scenario(t_final=5.5, plant=plant)
    ref, res = _both(s)
    assert ref.success and res.success
    _assert_agree(ref, res)


def test_agrees_with_interconnect_with_another_number_of_rbf_nodes(short_scenario):
    """5 RBF nodes: the centre matrix is 5 x 7, not square as with the default 7 nodes (state offsets in
    the fused right-hand side depend on the number of nodes, not on the input size)."""
    from kkv_analysis.parameters import replace_path

    s = replace_path(short_scenario, "controller.rbf.n_nodes", 5)
    assert s.controller.rbf.centers.shape == (5, 7)
    _assert_agree(*_both(s))


def test_rk4_fixed_step_agrees_with_interconnect(short_scenario):
    s = _solver(short_scenario, method="RK4", fixed_step=2e-3)
    ref, res = _both(s)
    assert ref.success and res.success
    assert res.n_steps == 250 and res.n_rhs == 1 + 4 * 250
    _assert_agree(ref, res)


def test_euler_model_and_linear_map_agree(short_scenario):
    s = dataclasses.replace(
        short_scenario,
        actuator=ActuatorParams(kind="linear", b=1.5),
        controller=dataclasses.replace(short_scenario.controller, model="euler"),
        observer=dataclasses.replace(short_scenario.observer, model="euler", sign_smoothing=0.0),
    )
    ref, res = _both(s)
    _assert_agree(ref, res)


DIAGNOSIS_CASES = {
    "band_left": Scenario(t_final=5.5, reference=ReferenceParams(prefilter="none")),
    "actuator_not_invertible": Scenario(
        t_final=1.0, actuator=ActuatorParams(kind="u_tanh_u"), initial=InitialCondition(u_mode="given", u=(1.0, 1.0, 1.0))
    ),
    "kinematic_singularity": _solver(
        Scenario(
            t_final=1.0,
            reference=ReferenceParams(
                offset_deg=(85.0, 0.0, 0.0), amplitude_deg=(0.0, 0.0, 0.0), band_deg=(10.0, 10.0, 10.0)
            ),
            initial=InitialCondition(xi_deg=(85.0, 0.0, 0.0), omega=(0.5, 0.0, 0.0)),
        ),
        singularity_margin_deg=4.8,
    ),
    "integrator_failure": _solver(Scenario(t_final=0.5), max_steps=5),
}


def _assert_same_diagnosis(ref, res, code: str) -> None:
    assert ref.diagnosis is not None and ref.diagnosis.code == code
    assert res.diagnosis is not None and res.diagnosis.code == code
    assert res.diagnosis.time == pytest.approx(ref.diagnosis.time, rel=1e-9, abs=1e-12)
    # same wording; the numbers in it are read at the located stop time, where u
    # may change fast (the u tanh u case crosses u = 0 steeply), so only the
    # text around them is compared
    assert _words(res.diagnosis.message) == _words(ref.diagnosis.message)
    # same samples; the last is the located stop time (bisection, agrees to round-off)
    assert res.t.shape == ref.t.shape
    np.testing.assert_allclose(res.t, ref.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.signal("xi"), ref.signal("xi"), rtol=0, atol=ANGLE_TOL)


@pytest.mark.parametrize("code", sorted(DIAGNOSIS_CASES))
def test_same_diagnosis_as_reference(code):
    _assert_same_diagnosis(*_both(DIAGNOSIS_CASES[code]), code)


def test_slope_stop_with_another_number_of_rbf_nodes():
    """The slope monitor reads u behind the RBF weights, whose number depends on the nodes: with 5 nodes
    the u tanh u case stops where the reference path stops, with the same diagnosis."""
    from kkv_analysis.parameters import replace_path

    ref, res = _both(replace_path(DIAGNOSIS_CASES["actuator_not_invertible"], "controller.rbf.n_nodes", 5))
    assert ref.diagnosis is not None and ref.diagnosis.code == "actuator_not_invertible"
    assert res.diagnosis is not None and res.diagnosis.code == "actuator_not_invertible"
    assert res.diagnosis.time == pytest.approx(ref.diagnosis.time, rel=1e-9, abs=1e-12)


def test_actuator_not_invertible_at_start_compiled():
    s = Scenario(t_final=1.0, actuator=ActuatorParams(kind="u_tanh_u"), initial=InitialCondition(u_mode="given"))
    res = simulate(s, engine="compiled")
    assert res.diagnosis.code == "actuator_not_invertible" and res.diagnosis.time == 0.0
    assert res.n_steps == 0


def test_singular_slope_without_threshold_is_diagnosed_not_raised():
    # with the slope threshold at 1e-300 only the sign change of dg/du (or the
    # integrator's collapse at dg/du ~ 0) can stop the run: both paths must end
    # with the same named diagnosis, never an exception or a silent NaN
    s = _solver(DIAGNOSIS_CASES["actuator_not_invertible"], actuator_slope_min=1e-300)
    ref, res = _both(s)
    assert ref.diagnosis is not None and res.diagnosis is not None
    assert res.diagnosis.code == ref.diagnosis.code
    assert res.diagnosis.time == pytest.approx(ref.diagnosis.time, rel=1e-9, abs=1e-12)


def test_non_finite_state_compiled(monkeypatch, short_scenario):
    real = engine_driver.initial_state

    def poisoned(loop, scenario):
        x = real(loop, scenario)
        x[loop.state_index("plant_eta")] = np.nan
        return x

    monkeypatch.setattr(engine_driver, "initial_state", poisoned)
    res = simulate(short_scenario, engine="compiled")
    assert res.diagnosis.code == "non_finite_state" and "plant_eta" in res.diagnosis.message


def test_wall_clock_budget_compiled():
    res = simulate(_solver(Scenario(t_final=30.0), wall_clock_s=1e-4), engine="compiled")
    assert res.diagnosis.code == "wall_clock_budget"
    assert res.diagnosis.time < 30.0 and res.t[-1] <= res.diagnosis.time


def test_progress_reported_compiled(short_scenario):
    seen = []
    simulate(short_scenario, engine="compiled", progress=lambda t, tf: seen.append((t, tf)))
    assert seen and seen[-1][0] == pytest.approx(0.5)
    assert all(b >= a for (a, _), (b, _) in zip(seen, seen[1:]))


def test_given_loop_is_used_and_checked(short_scenario):
    loop = build_closed_loop(short_scenario)
    res = simulate(short_scenario, engine="compiled", loop=loop)
    assert res.state_names == loop.state_names
    raw = dataclasses.replace(short_scenario, reference=ReferenceParams(prefilter="none"))
    with pytest.raises(ParameterError, match="structure"):
        simulate(raw, engine="compiled", loop=loop)


def test_bad_engine_and_method_are_clear_errors(short_scenario):
    with pytest.raises(ParameterError, match=r"engine must be one of .*'interconnect'.*got 'fast'"):
        simulate(short_scenario, engine="fast")
    with pytest.raises(ParameterError, match=r"solver.method must be one of \('RK45', 'RK4'\).*got 'LSODA'"):
        simulate(_solver(short_scenario, method="LSODA"), engine="compiled")


class _FakeCache:
    def __init__(self, path):
        self._cache_path = str(path)


class _FakeDispatcher:
    """Stands in for a numba dispatcher: a cache path and a py_func from engine/fused.py."""

    def __init__(self, path):
        self._cache = _FakeCache(path)

        def f():
            return None

        f.__code__ = f.__code__.replace(co_filename=str(engine_cache._PACKAGE / "engine" / "fused.py"))
        self.py_func = f


def test_cache_invalidated_when_kernel_sources_change(tmp_path, monkeypatch):
    stale = [tmp_path / "fused.closed_loop_rhs-54.py311.nbi", tmp_path / "fused.closed_loop_rhs-54.py311.1.nbc"]
    other = tmp_path / "unrelated.f-1.py311.nbi"
    for p in [*stale, other]:
        p.write_bytes(b"x")
    d = _FakeDispatcher(tmp_path)
    # no stamp yet: the cache may predate the stamp, so it is cleared
    assert sorted(engine_cache.invalidate_stale([d])) == sorted(stale)
    assert not any(p.exists() for p in stale) and other.exists()
    assert (tmp_path / ("fused" + STAMP_SUFFIX)).read_text().strip() == engine_cache.source_digest()
    # stamp current: nothing is removed
    stale[0].write_bytes(b"x")
    assert engine_cache.invalidate_stale([d]) == []
    assert stale[0].exists()
    # a kernel source changes (simulated through the digest): the cache goes
    monkeypatch.setattr(engine_cache, "source_digest", lambda: "0" * 64)
    assert engine_cache.invalidate_stale([d]) == [stale[0]]


def test_source_digest_covers_the_kernels():
    names = {p.name for p in engine_cache._sources()}
    assert {"controller.py", "plant.py", "observer.py", "reference.py", "kernel.py", "fused.py", "stepper.py",
            "integrators.py"} <= names
    # the console notice and the cache's own bookkeeping compile nothing: editing them keeps the cache
    assert not {"notice.py", "cache.py"} & names
    # the method packages: their records bind each pack class to a kernel set when the engine compiles
    rel = {p.relative_to(engine_cache._PACKAGE).as_posix() for p in engine_cache._sources()}
    assert {"methods/record.py", "methods/proposed/__init__.py", "methods/proposed/packing.py",
            "methods/dobc/__init__.py", "methods/dobc/packing.py"} <= rel


def test_compiled_primitives_equal_numpy():
    # matvec, matvec_t, outer_flat and dot have loop implementations for numba
    # (kernel.py); compiled, they must compute what the numpy expressions do
    from numba import njit

    from kkv_analysis.blocks.kernel import dot, matvec, matvec_t, outer_flat, row_sq_dist

    @njit
    def compiled(A, x, a, b):
        return matvec(A, x), matvec_t(A, a), outer_flat(a, x), dot(a, b), row_sq_dist(x, A)

    rng = np.random.default_rng(7)
    for n, m in ((3, 3), (7, 3), (3, 7)):
        A, x = rng.standard_normal((n, m)), rng.standard_normal(m)
        a, b = rng.standard_normal(n), rng.standard_normal(n)
        mv, mvt, of, d, sq = compiled(A, x, a, b)
        np.testing.assert_allclose(sq, np.sum((x[None, :] - A) ** 2, axis=1), rtol=1e-14, atol=0)
        np.testing.assert_allclose(mv, A @ x, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(mvt, A.T @ a, rtol=1e-14, atol=1e-14)
        np.testing.assert_array_equal(of, np.outer(a, x).ravel())  # single products: exact
        assert d == pytest.approx(float(a @ b), rel=1e-14, abs=1e-14)
        # from Python they are the numpy expressions themselves
        np.testing.assert_array_equal(matvec(A, x), A @ x)
        np.testing.assert_array_equal(matvec_t(A, a), A.T @ a)
        np.testing.assert_array_equal(outer_flat(a, x), np.outer(a, x).ravel())
        np.testing.assert_array_equal(row_sq_dist(x, A), np.sum((x[None, :] - A) ** 2, axis=1))


def test_nominal_h_is_f_over_J():
    from kkv_analysis.blocks.kinematics import MODEL_SIGN, gyroscopic, nominal_h

    rng = np.random.default_rng(3)
    for _ in range(20):
        omega, J = rng.standard_normal(3), rng.uniform(0.1, 2.0, 3)
        for model, sign in MODEL_SIGN.items():
            np.testing.assert_allclose(nominal_h(omega, J, sign), gyroscopic(omega, J, model) / J, rtol=1e-15, atol=0)


def test_paper_study_quick_same_results_with_either_engine(repo):
    import tomllib

    from kkv_analysis.studies.paper_reproduction import study as pr

    mapping = tomllib.loads((repo / "studies" / "paper_reproduction.toml").read_text())
    mapping["study"]["quick_t_final"] = 1.0
    runs = {}
    for engine in ("interconnect", "compiled"):
        mapping["study"]["engine"] = engine
        result = pr.run(pr.load(mapping, "paper_reproduction.toml"), quick=True)
        assert result.study.engine == engine
        runs[engine] = result.runs
    for a, b in zip(runs["interconnect"], runs["compiled"]):
        assert (a.name, a.diagnosis and a.diagnosis.code) == (b.name, b.diagnosis and b.diagnosis.code)
        for key in ("max_error_deg", "iae_deg_s", "band_distance_deg"):
            np.testing.assert_allclose(getattr(b.metrics, key), getattr(a.metrics, key), rtol=1e-9, atol=1e-9)


def test_warm_up_leaves_the_engine_cached(short_scenario):
    from kkv_analysis import engine

    assert engine.warm_up(short_scenario) >= 0.0
    assert engine.is_cached()  # the checkout's __pycache__ is writable here and in CI


def test_step_budget_spent_on_the_last_step_same_in_both(short_scenario):
    # issue 26: a run that reached t_final is never a budget stop (the last step may spend the budget)
    n = simulate(short_scenario, engine="compiled").n_steps
    ref, res = _both(_solver(short_scenario, max_steps=n))
    assert ref.diagnosis is None and res.diagnosis is None
    assert res.t_end == ref.t_end == short_scenario.t_final and res.n_steps == ref.n_steps == n
    # just outside: one step fewer, the budget runs out before the horizon, in both alike
    ref, res = _both(_solver(short_scenario, max_steps=n - 1))
    assert ref.diagnosis.code == res.diagnosis.code == "integrator_failure"
    assert res.diagnosis.time == pytest.approx(ref.diagnosis.time, rel=1e-9, abs=1e-12)  # as the file's other stops
    assert res.diagnosis.time < short_scenario.t_final


# --------------------------------------------------------------------------- the start of an RK45 run from rest

def _at_rest(t_final: float = 0.5, **plant) -> Scenario:
    """Zero commands, zero initial attitude and rate, no disturbance: with ``plant`` empty the closed loop
    is exactly at an equilibrium (every derivative is 0.0: g(0) = 0, the RBF weights start at 0, e = 0)."""
    from kkv_analysis.scenario import scenario_from_mapping

    return scenario_from_mapping({
        "t_final": t_final,
        "plant": {"disturbance_scale": 0.0, "chi_xi_gain": 0.0, "chi_eta_gain": 0.0, **plant},
        "reference": {"amplitude_deg": [0, 0, 0], "offset_deg": [0, 0, 0]},
        "initial": {"xi_deg": [0, 0, 0], "omega": [0, 0, 0]},
    })


def test_rk45_from_an_equilibrium_takes_the_textbook_steps():
    """f = 0 at the start and after the probe step, so the initial-step rule (Hairer, Norsett & Wanner,
    *Solving ODEs I*, II.4; scipy's ``select_initial_step``) gives d1 = d2 = 0: h0 = 1e-6 (d1 < 1e-5),
    h1 = max(1e-6, 1e-3 h0) = 1e-6, h = min(100 h0, h1) = 1e-6 s. Every step then has zero error and grows
    by scipy's largest factor 10 until max_step = 0.05 s: 1e-6, 1e-5, 1e-4, 1e-3, 1e-2 (sum 0.011111 s),
    then ceil((0.5 - 0.011111) / 0.05) = 10 steps of at most 0.05 s: 15 steps; evaluations 1 (start)
    + 1 (probe) + 6 per step (FSAL Dormand-Prince) = 92."""
    s = _at_rest()
    assert s.solver.max_step == 0.05 and s.solver.method == "RK45"
    for engine in ("interconnect", "compiled"):
        res = simulate(s, engine=engine)
        assert res.success
        assert (res.n_steps, res.n_rhs) == (15, 92), engine
        assert np.all(res.states == 0.0)


def test_rk45_from_a_zero_state_with_a_disturbance_agrees():
    """y0 = 0 (d0 = 0 < 1e-5, so h0 = 1e-6) but f0 != 0 (the disturbance bias): the other branch of the
    initial-step rule, h1 = (0.01 / max(d1, d2))^(1/5); both paths must take the same steps."""
    s = _at_rest(disturbance_scale=1.0)
    ref, res = _both(s)
    assert ref.success and res.success
    assert ref.n_steps > 15  # the disturbance makes the steps differ from the rest case
    _assert_agree(ref, res)


def test_compiled_progress_after_every_chunk_and_spaced():
    """``progress`` is called about 200 times over the horizon at most (spacing >= t_final/200), and the
    compiled engine reports after every chunk of CHUNK_STEPS steps when a chunk spans more than that:
    fixed-step RK4 at 1 ms over 2 s is 2000 steps, 7 whole chunks of 256 (0.256 s each) and the end."""
    s = _solver(dataclasses.replace(Scenario(), t_final=2.0), method="RK4", fixed_step=1e-3)
    seen = []
    simulate(s, engine="compiled", progress=lambda t, tf: seen.append(t))
    assert engine_driver.CHUNK_STEPS == 256
    assert len(seen) >= 2000 // 256 + 1
    assert seen[-1] == pytest.approx(2.0)
    gaps = np.diff(seen[:-1])
    assert np.all(gaps >= 2.0 / 200 - 1e-12)
    assert np.max(gaps) <= 256 * 1e-3 + 1e-9


def _edited(labels: list[str], how: str) -> list[str]:
    if how == "swapped":  # same count, another order: what a count-only guard misses
        return [labels[1], labels[0], *labels[2:]]
    if how == "one more":
        return [*labels, "extra[0]"]
    return labels[:-1]  # one fewer


@pytest.mark.parametrize("which", ["states", "outputs"])
@pytest.mark.parametrize("how", ["swapped", "one more", "one fewer"])
def test_layout_mismatch_is_refused(monkeypatch, short_scenario, which, how):
    """The compiled kernels address the state and output vectors by the declared layouts' offsets: a
    loop whose state or output names differ from them (in order, or by one name more or fewer) must be
    refused before any step, naming the first difference, never run."""
    from types import SimpleNamespace

    if which == "states":
        real = engine_driver.loop_layout

        def fake(scenario):
            labels = real(scenario).state_labels()
            return SimpleNamespace(state_labels=lambda: _edited(labels, how))

        monkeypatch.setattr(engine_driver, "loop_layout", fake)
    else:
        labels = engine_driver.LOOP_OUTPUT_LAYOUT.labels()
        monkeypatch.setattr(engine_driver, "LOOP_OUTPUT_LAYOUT", SimpleNamespace(labels=lambda: _edited(labels, how)))
    with pytest.raises(RuntimeError, match=f"layout does not match the interconnect \\({which[:-1]} "):
        simulate(short_scenario, engine="compiled")


@pytest.mark.parametrize("engine", ["interconnect", "compiled"])
def test_wall_clock_budget_is_spent_before_the_stop(engine):
    """The wall-clock stop comes after the budget, not before: a 30 s fixed-step run at 0.1 ms (1,200,000
    evaluations, about 1 s on the warm compiled engine, far longer than 0.05 s on any machine) with a 0.05 s
    budget stops with ``wall_clock_budget`` having run at least 0.05 s. (A lower bound only: a loaded machine
    makes the run slower, never faster.)"""
    budget = 0.05
    s = _solver(Scenario(t_final=30.0), method="RK4", fixed_step=1e-4, wall_clock_s=budget)
    res = simulate(s, engine=engine)
    assert res.diagnosis is not None and res.diagnosis.code == "wall_clock_budget"
    assert res.wall_s >= budget
    assert 0.0 < res.diagnosis.time < 30.0


@pytest.mark.parametrize("t_final, steps", [(0.061106, 6), (0.061116, 7)])
def test_rk45_first_step_from_rest_is_exactly_a_microsecond(t_final, steps):
    """From rest the steps are 1e-6 * 10^k s exactly (see the test above): after five of them t = 0.011111 s,
    the sixth is max_step = 0.05 s, reaching 0.061111 s. A horizon 5e-6 s short of that ends with the sixth
    step (clipped); 5e-6 s beyond needs a seventh. A first step even 0.1 % longer (1.001e-6 s, so the five
    sum to 0.0111222 s) would reach 0.0611222 s in six and tell the two horizons apart no more."""
    s = _at_rest(t_final=t_final)
    for engine in ("interconnect", "compiled"):
        res = simulate(s, engine=engine)
        assert res.success
        assert (res.n_steps, res.n_rhs) == (steps, 2 + 6 * steps), engine


# --------------------------------------------------------------------------- the DOBC baseline, compiled
# The same agreement tests for the second registered method: its own kernels (ndo_estimate/ndo_rhs,
# dobc_kernel) in the same fused loop, a second compiled specialisation of every engine function.


def _dobc(s: Scenario) -> Scenario:
    return dataclasses.replace(s, method="dobc")


def test_dobc_rk45_agrees_with_interconnect_across_a_breakpoint():
    plant = PlantParams(
        disturbance_scale=3.0, disturbance_phase=(0.0, 1.0, 2.0), chi_xi_gain=1.5, chi_eta_gain=3.0,
        eta_decay=1.0, delta_h_xi=((0.5, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.0, 0.5)),
        delta_G=((0.05, 0.025, 0.0), (-0.025, 0.05, 0.025), (0.0, -0.025, 0.05)),
        inertia_scale=(1.2, 0.85, 1.15),
    )
    ref, res = _both(Scenario(t_final=5.5, plant=plant, method="dobc"))
    assert ref.success and res.success
    _assert_agree(ref, res)


def test_dobc_rk4_and_other_models_agree(short_scenario):
    s = _solver(_dobc(short_scenario), method="RK4", fixed_step=2e-3)
    s = dataclasses.replace(
        s, actuator=ActuatorParams(kind="linear", b=1.5), dobc=dataclasses.replace(s.dobc, model="euler"),
        ndo=dataclasses.replace(s.ndo, model="euler", L=7.0),
    )
    ref, res = _both(s)
    assert ref.success and res.success
    assert res.n_steps == 250 and res.n_rhs == 1 + 4 * 250
    _assert_agree(ref, res)


def test_dobc_runs_on_past_the_band_jump_in_both_engines():
    # raw square waves: the band jumps at t = 5 s; the DOBC law does not use the band, so neither engine stops
    # there (the record's band check does not apply) and both measure the same excursion
    s = Scenario(t_final=5.5, method="dobc", reference=ReferenceParams(prefilter="none"))
    ref, res = _both(s)
    assert ref.success and res.success
    assert np.any(np.degrees(res.signal("xi")[:, 0]) > np.degrees(res.signal("y_up")[:, 0]))
    _assert_agree(ref, res)


@pytest.mark.parametrize("code", ["actuator_not_invertible", "kinematic_singularity", "integrator_failure"])
def test_dobc_same_diagnosis_as_reference(code):
    s = _dobc(DIAGNOSIS_CASES[code])
    if code == "actuator_not_invertible":
        # the DOBC's u crosses 0 so steeply that with the default threshold 1e-6 the located stop time (the same to
        # round-off) falls on either side of the sign change, so one message says "below" and the other
        # "crossed zero"; a threshold of 1e-2 is crossed well before the sign change, so both say "below"
        s = _solver(s, actuator_slope_min=1e-2)
    _assert_same_diagnosis(*_both(s), code)


def test_dobc_compiled_rhs_equals_the_interconnect_at_perturbed_states(short_scenario):
    from kkv_analysis.closed_loop import initial_state
    from kkv_analysis.engine.fused import closed_loop_rhs, outputs_at
    from kkv_analysis.engine.packing import pack_scenario
    from kkv_analysis.methods.dobc.packing import DobcPack

    s = _dobc(short_scenario)
    loop = build_closed_loop(s)
    loop.system._update_params(loop.params_for(s))
    P = pack_scenario(s)
    assert isinstance(P, DobcPack)
    rng = np.random.default_rng(11)
    x0 = initial_state(loop, s)
    for _ in range(5):
        x = x0 + rng.uniform(-0.01, 0.01, x0.size)
        t = float(rng.uniform(0.0, 0.5))
        want = loop.system._rhs(t, x, np.zeros(0))
        np.testing.assert_allclose(closed_loop_rhs(t, x, P), want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(outputs_at(t, x, P), loop.outputs(t, x), rtol=1e-12, atol=1e-12)


def test_compiled_wall_clock_stop_waits_for_its_budget(short_scenario):
    """Warm engine, a 0.2 s budget on a 30 s RK4 run at 0.1 ms (300,000 steps, about 1 s warm here, so it
    cannot finish inside the budget): the run keeps stepping past its first chunk of 256 steps (25.6 ms of
    simulated time), which the warm engine takes in about a millisecond (about 100x inside the budget), and
    stops after the budget. A deadline computed wrongly in the past would stop it at the first chunk.
    Without numba's JIT (the mutation runs) a chunk takes longer than the budget, so only the lower bound on
    the wall time is checked there."""
    import numba

    step = 1e-4
    s = _solver(Scenario(t_final=30.0), method="RK4", fixed_step=step, wall_clock_s=0.2)
    simulate(dataclasses.replace(s, t_final=0.01), engine="compiled")  # warm: RK4 compiled or loaded in this process
    res = simulate(s, engine="compiled")
    assert res.diagnosis is not None and res.diagnosis.code == "wall_clock_budget"
    assert res.wall_s >= 0.2
    if not numba.config.DISABLE_JIT:
        assert res.diagnosis.time > 256 * step


def test_compiled_progress_skips_chunks_shorter_than_its_spacing():
    """Chunks shorter than t_final/200 are not each reported: RK4 at 15 us over 1 s is 66,667 steps, chunks
    of 256 steps span 3.84 ms < 5 ms = t_final/200, so reports come every second chunk (7.68 ms apart) and
    never closer than 5 ms (a spacing computed from t alone would report every chunk)."""
    s = _solver(dataclasses.replace(Scenario(), t_final=1.0), method="RK4", fixed_step=1.5e-5)
    seen = []
    simulate(s, engine="compiled", progress=lambda t, tf: seen.append(t))
    gaps = np.diff(seen[:-1])
    assert gaps.size > 50
    assert np.all(gaps >= 1.0 / 200 - 1e-12)
    assert np.max(gaps) <= 2 * 256 * 1.5e-5 + 1e-9
