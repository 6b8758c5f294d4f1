"""The method-comparison study: loading, the gain rule, the verdict logic, and the --quick run end to end."""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.studies.method_comparison import report as cr
from kkv_analysis.studies.method_comparison import study as mc

STUDY = Path(__file__).resolve().parents[1] / "studies" / "method_comparison.toml"


@pytest.fixture(scope="module")
def mapping():
    return tomllib.loads(STUDY.read_text())


def test_every_method_on_every_scenario_with_the_same_plant(mapping):
    cfg = mc.load(mapping, "method_comparison.toml")
    assert len(cfg.runs) == len(cfg.scenarios) * len(cfg.methods) == 12
    by = {(r.scenario_name, r.method_name): r.scenario for r in cfg.runs}
    for sname, _ in cfg.scenarios:
        runs = [by[(sname, m)] for m, _ in cfg.methods]
        for s in runs[1:]:  # same plant, disturbance, reference, band, integrator, initial state
            for section in ("plant", "reference", "solver", "initial", "actuator"):
                assert getattr(s, section) == getattr(runs[0], section)
            assert s.t_final == runs[0].t_final
    assert by[("C1 nominal", "DOBC")].method == "dobc"
    assert by[("C1 nominal", "without adaptive laws")].controller.eta_G == 0.0


def test_matched_gain_rule_applied_and_conflict_reported(mapping):
    m = copy.deepcopy(mapping)
    m["base"]["controller"] = {"k_xi": 4.0, "k_omega": 15.0}
    cfg = mc.load(m, "x.toml")
    dobc = next(r.scenario for r in cfg.runs if r.method_name == "DOBC")
    assert (dobc.dobc.k_xi, dobc.dobc.k_omega, dobc.ndo.L) == (4.0, 15.75, 15.75)
    m["methods"][1]["overrides"]["dobc"] = {"k_xi": 9.0}
    with pytest.raises(ConfigError, match=r"methods\[1\].overrides.dobc is set, but study.gain_rule = 'matched'"):
        mc.load(m, "x.toml")
    m["study"]["gain_rule"] = "explicit"
    dobc = next(r.scenario for r in mc.load(m, "x.toml").runs if r.method_name == "DOBC")
    assert dobc.dobc.k_xi == 9.0


@pytest.mark.parametrize("change, err, message", [
    ({"study": {"extra": 1}}, ConfigError, "unknown key 'study.extra'"),
    ({"study": {"gain_rule": "tuned"}}, ParameterError, "study.gain_rule must be one of 'matched', 'explicit'; got 'tuned'"),
    ({"study": {"precision_margin": 1.5}}, ParameterError, r"study.precision_margin must be a number in \[0, 1\); got 1.5"),
    ({"study": {"settling_tolerance_deg": -1}}, ParameterError, "study.settling_tolerance_deg must be finite and > 0"),
])
def test_bad_study_values_are_named(mapping, change, err, message):
    m = copy.deepcopy(mapping)
    m["study"].update(change["study"])
    with pytest.raises(err, match=message):
        mc.load(m, "x.toml")


def test_duplicate_and_missing_entries(mapping):
    m = copy.deepcopy(mapping)
    m["methods"].append(copy.deepcopy(m["methods"][0]))
    with pytest.raises(ConfigError, match=r"methods\[3\].name' = 'proposed' is used twice"):
        mc.load(m, "x.toml")
    m = copy.deepcopy(mapping)
    m["scenarios"] = []
    with pytest.raises(ConfigError, match=r"'scenarios' must be a non-empty array"):
        mc.load(m, "x.toml")


def _fake_run(sname, mname, *, success=True, late=0.1, iae=1.0, count=0, stopped=False, scenario=None):
    from kkv_analysis.studies.method_comparison.result import (
        ComparisonRun,
        ErrorDynamics,
        RunDiagnosis,
        RunMetrics,
    )

    metrics = RunMetrics(
        max_error_deg=(late, late / 2, 0.0), max_error_after_transient_deg=(late, late / 2, 0.0),
        iae_deg_s=(iae, 0.0, 0.0), ise_deg2_s=(0.0, 0.0, 0.0), settling_s=((), (), ()), step_times_s=((0.0,),) * 3,
        band_violation_count=(count, 0, 0), band_violation_time_s=(0.0, 0.0, 0.0),
        band_violation_worst_deg=(0.0, 0.0, 0.0), stopped_at_band_edge=stopped, u_norm_peak=1.0, u_norm_integral=1.0,
        v_peak=(1.0, 1.0, 1.0), t_end=30.0 if success else 5.0, late_samples=10)
    return ComparisonRun(
        name=f"{sname} / {mname}", scenario_name=sname, method_name=mname, method="proposed",
        outcome="completed 30 s" if success else "band_left at t = 5 s: x", success=success,
        diagnosis=None if success else RunDiagnosis("band_left", 5.0, "x"), metrics=metrics,
        error_dynamics=ErrorDynamics(1.0, 1.0, 1.0, 1.0, 1.0, ()), n_rhs=1, n_steps=1, t_final=30.0,
        overrides={}, scenario=scenario or {},
    )


def test_verdict_logic_on_constructed_results():
    from kkv_analysis.studies.method_comparison.result import Entry, StudySettings

    # proposed beats B by far, ties with C (within the 5 % margin); C leaves the band. Roll: both errors 0, so
    # equal; pitch and yaw decide (the verdicts are now per axis: a tie on one axis is no longer a win)
    study = StudySettings(title="t", source="t.toml", quick=False, transient_s=1.0, settling_tolerance_deg=0.2,
                          precision_margin=0.05, gain_rule="matched", scenarios=(Entry("S"),),
                          methods=(Entry("P"), Entry("B"), Entry("C")))
    # B is the law without adaptation (both adaptive gains 0): the claim about that law is judged on B alone
    without = {"method": "proposed", "controller": {"eta_G": 0.0, "eta_Theta": 0.0}}
    runs = [_fake_run("S", "P", late=0.10, iae=1.0), _fake_run("S", "B", late=0.30, iae=3.0, scenario=without),
            _fake_run("S", "C", late=0.102, iae=1.02, count=2)]
    v = {x.id: x for x in mc.verdicts(study, runs)}
    assert v["precision"].verdict == "not supported"  # no pair holds on every axis
    assert [p.status for p in v["precision"].pairs] == ["mixed", "fails"]  # vs B: pitch and yaw better, roll equal
    assert (v["constraint_only_proposed"].verdict, v["constraint_only_proposed"].scope) == ("supported only in",
                                                                                            "S against C")
    assert [(p.comparator, p.status) for p in v["suppression"].pairs] == [("B", "mixed")]
    # no method without adaptation in the study: the claim about it is not checkable (DOBC-like runs do not count)
    plain = [runs[0], _fake_run("S", "B", late=0.30, iae=3.0), runs[2]]
    v0 = {x.id: x for x in mc.verdicts(study, plain)}
    assert v0["suppression"].verdict == "not checkable" and v0["suppression"].pairs == ()
    # the same with yaw IAE and a roll error in every run: B is worse on every axis, so the pair with B holds
    def with_roll(r, roll):
        m = dataclasses.replace(r.metrics, max_error_after_transient_deg=r.metrics.max_error_after_transient_deg[:2]
                                + (roll,), iae_deg_s=(r.metrics.iae_deg_s[0], r.metrics.iae_deg_s[0] / 2, roll))
        return dataclasses.replace(r, metrics=m)
    runs2 = [with_roll(runs[0], 0.1), with_roll(runs[1], 0.3), with_roll(runs[2], 0.1)]
    v = {x.id: x for x in mc.verdicts(study, runs2)}
    assert (v["precision"].verdict, v["precision"].scope) == ("supported only in", "S against B")
    assert (v["suppression"].verdict, v["suppression"].scope) == ("supported", "")  # its one pair holds
    assert [p.status for p in v["precision"].pairs] == ["holds", "fails"]
    # the proposed run stops at the band edge: nothing is supported
    runs[0] = _fake_run("S", "P", success=False, stopped=True)
    v = {x.id: x for x in mc.verdicts(study, runs)}
    assert all(x.verdict == "not supported" for x in v.values())


def test_error_dynamics_poles_match_the_characteristic_polynomial():
    # DOBC with k_xi = 5, k_xi0 = 1, inner 20.75: det(sI - A) = s^3 + 25.75 s^2 + (5*20.75 + 1 + 1) s + 20.75
    from kkv_analysis.scenario import scenario_from_mapping

    p = mc.error_dynamics_poles(scenario_from_mapping({"method": "dobc"}))
    roots = np.sort_complex(np.roots([1.0, 25.75, 5 * 20.75 + 2.0, 20.75]))
    got = np.sort_complex(np.array([complex(a, b) for a, b in p.poles]))
    np.testing.assert_allclose(got, roots, rtol=1e-10)
    # proposed: coupling Xi = 1/b, b = 2 deg: s^3 + 25.75 s^2 + (5*20.75 + 1 + Xi^2) s + 20.75
    q = mc.error_dynamics_poles(scenario_from_mapping({}))
    xi = 1.0 / np.radians(2.0)
    roots = np.sort_complex(np.roots([1.0, 25.75, 5 * 20.75 + 1.0 + xi * xi, 20.75]))
    np.testing.assert_allclose(np.sort_complex(np.array([complex(a, b) for a, b in q.poles])), roots, rtol=1e-10)


def test_command_steps_per_axis():
    from kkv_analysis.scenario import Scenario

    steps = mc.command_steps(Scenario(), 30.0)
    assert steps[0] == pytest.approx([0.0, 5.0, 10.0, 15.0, 20.0, 25.0])  # pitch: period 10 s
    assert steps[1] == pytest.approx([0.0, 7.5, 15.0, 22.5])  # yaw: period 15 s
    assert steps[2] == [0.0]  # roll: zero amplitude, no steps




# ---------------------------------------------------------------- report prose computed from the runs


def _prose_result(L: float, k_d: float, output_dt: float, rule: str = "matched"):
    from kkv_analysis.studies.method_comparison.result import (
        ComparisonResult,
        DisturbanceVerdict,
        Entry,
        Provenance,
        StudySettings,
    )

    def run(method: str, scen: str = "S1"):
        r = _fake_run(scen, f"{method}-{scen}")
        return dataclasses.replace(r, method=method, scenario={
            "method": method, "ndo": {"L": L}, "observer": {"k_d": k_d}, "solver": {"output_dt": output_dt}})

    study = StudySettings(title="t", source="t.toml", quick=False, transient_s=1.0, settling_tolerance_deg=0.2,
                          precision_margin=0.05, gain_rule=rule, scenarios=(Entry("S1"), Entry("S2")),
                          methods=(Entry("proposed"), Entry("dobc")))
    return ComparisonResult(study=study, provenance=Provenance("0", "x", "3", "0", {}),
                            runs=(run("proposed"), run("dobc"), run("proposed", "S2")), verdicts=(),
                            disturbance=DisturbanceVerdict("not supported", "", ()))


def _words(rich_text) -> str:
    """Rich text (plain strings and typst math) as one string, math source included."""
    return "".join(str(p) for p in rich_text)


@pytest.mark.parametrize(
    "L, k_d, text",
    [
        # defaults: 20.75 / 0.1
        (20.75, 0.1, 'L = 20.75 "1/s", 207.5 times the super-twisting observer\'s linear gain k_d = 0.1 "1/s"'),
        (15.7, 0.1, 'L = 15.7 "1/s", 157 times the super-twisting observer\'s linear gain k_d = 0.1 "1/s"'),  # 15.7 / 0.1
        (20.75, 0.5, 'L = 20.75 "1/s", 41.5 times the super-twisting observer\'s linear gain k_d = 0.5 "1/s"'),
    ],
)
def test_gain_rule_observer_speed_ratio_is_computed(L, k_d, text):
    prose = _words(cr.gain_rule_text(_prose_result(L, k_d, 0.01)))
    assert text in prose and "200 times" not in prose


def test_gain_rule_text_without_a_ratio_and_for_the_explicit_rule():
    assert "times the super-twisting" not in _words(cr.gain_rule_text(_prose_result(20.75, 0.0, 0.01)))  # k_d = 0
    explicit = _words(cr.gain_rule_text(_prose_result(20.75, 0.1, 0.01, rule="explicit")))
    assert explicit.startswith("Gain rule (explicit)") and "207.5 times" in explicit


@pytest.mark.parametrize("dt, text", [(0.01, "on the 10 ms samples"), (0.005, "on the 5 ms samples"),
                                      (0.002, "on the 2 ms samples")])
def test_metric_definitions_name_the_sample_spacing(dt, text):
    defs = [_words(d) for d in cr.metric_definitions(_prose_result(20.75, 0.1, dt))]
    assert text in defs[0] and "{samples}" not in " ".join(defs)


def test_settling_ignores_a_command_jump_at_the_last_sample():
    # pitch's square wave (period 10 s) jumps at t = 5 s; a run ending exactly there must not count its last
    # sample (already at the new level) against the window of the step at t = 0
    import dataclasses as dc

    from kkv_analysis.scenario import Scenario
    from kkv_analysis.simulation import simulate

    s = Scenario(t_final=5.0)
    s = dc.replace(s, solver=dc.replace(s.solver, output_dt=0.05))
    res = simulate(s)
    m = mc.comparison_metrics(res, s, transient_s=1.0, settle_tol_deg=0.2)
    assert res.t[-1] == 5.0 and m.step_times_s[0] == (0.0,)
    assert m.settling_s[0][0] is not None and 0.0 < m.settling_s[0][0] < 5.0
    # without the guard the last sample (|xi - c| about the 10 deg jump at t = 5 s) is outside the tolerance
    from kkv_analysis.blocks.reference import command
    assert abs(np.degrees(res.signal("xi")[-1, 0] - command(5.0, s.reference)[0])) > 0.2


def test_settling_is_measured_against_the_reference_the_loop_follows():
    """A loop that follows its prefiltered reference xi_d exactly has settled at once after every step, however
    slowly the prefilter itself moves: settling is measured against xi_d (issue 27), not the raw square wave c
    (against c it would be the prefilter's own delay, here about 4.6 time constants of 0.5 s for 0.2 deg of a
    20 deg step: 0.5 ln(20 / 0.2) = 2.3 s)."""
    import types

    from kkv_analysis.blocks.reference import command
    from kkv_analysis.scenario import Scenario

    s = Scenario(t_final=10.0)
    t = np.linspace(0.0, 10.0, 2001)
    c = np.array([command(tk, s.reference) for tk in t])  # [rad], pitch jumps by 20 deg at t = 5 s
    jump = t >= 5.0
    xi_d = c.copy()
    xi_d[jump, 0] = c[0, 0] + (c[jump, 0] - c[0, 0]) * (1.0 - np.exp(-(t[jump] - 5.0) / 0.5))  # first-order lag
    band = np.radians(2.0)
    signals = {"xi": xi_d, "xi_d": xi_d, "y_up": xi_d + band, "y_low": xi_d - band, "u": np.zeros_like(t[:, None]) +
               np.zeros(3), "v": np.zeros((len(t), 3))}
    res = types.SimpleNamespace(t=t, t_end=10.0, diagnosis=None, signal=lambda name: signals[name])
    m = mc.comparison_metrics(res, s, transient_s=1.0, settle_tol_deg=0.2)
    assert m.step_times_s[0] == (0.0, 5.0)
    assert m.settling_s[0] == (0.0, 0.0)  # settled on the first sample of each window
    # the same run measured against c: the lag is what would be counted
    lag = t[jump][np.argmax(np.degrees(np.abs(xi_d[jump, 0] - c[jump, 0])) <= 0.2)] - 5.0
    assert lag == pytest.approx(0.5 * np.log(20.0 / 0.2), abs=0.01)
