"""The method-comparison study: loading, the gain rule, the verdict logic, and the --quick run end to end."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import numpy as np
import pypdf
import pytest

from kkv_analysis.cli import main
from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.studies import method_comparison as mc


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
    with pytest.raises(ConfigError, match=r"methods\[1\].overrides.dobc is set, but study.dobc_gain_rule = 'matched'"):
        mc.load(m, "x.toml")
    m["study"]["dobc_gain_rule"] = "explicit"
    dobc = next(r.scenario for r in mc.load(m, "x.toml").runs if r.method_name == "DOBC")
    assert dobc.dobc.k_xi == 9.0


@pytest.mark.parametrize("change, err, message", [
    ({"study": {"extra": 1}}, ConfigError, "unknown key 'study.extra'"),
    ({"study": {"dobc_gain_rule": "tuned"}}, ParameterError, "study.dobc_gain_rule must be one of 'matched', 'explicit'; got 'tuned'"),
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


def _fake_run(sname, mname, *, success=True, late=0.1, iae=1.0, count=0, stopped=False):
    return {
        "scenario_name": sname, "method_name": mname, "success": success,
        "outcome": "completed 30 s" if success else "band_left at t = 5 s: x",
        "metrics": {"max_error_after_transient_deg": [late, late / 2, 0.0], "iae_deg_s": [iae, 0.0, 0.0],
                    "band_violation_count": [count, 0, 0], "stopped_at_band_edge": stopped},
    }


def test_verdict_logic_on_constructed_results():
    # proposed beats B by far, ties with C (within the 5 % margin); C leaves the band
    study = {"methods": [{"name": "P"}, {"name": "B"}, {"name": "C"}], "scenarios": [{"name": "S"}],
             "precision_margin": 0.05, "transient_s": 1.0}
    runs = [_fake_run("S", "P", late=0.10, iae=1.0), _fake_run("S", "B", late=0.30, iae=3.0),
            _fake_run("S", "C", late=0.102, iae=1.02, count=2)]
    v = {x["id"]: x for x in mc.verdicts({"study": study, "runs": runs})}
    assert v["precision"]["verdict"] == "supported only in: S: P vs B"
    assert v["constraint_only_proposed"]["verdict"] == "supported only in: S: P vs C"
    assert v["suppression"]["verdict"] == "supported only in: S: P vs B"
    # the proposed run stops at the band edge: nothing is supported
    runs[0] = _fake_run("S", "P", success=False, stopped=True)
    v = {x["id"]: x for x in mc.verdicts({"study": study, "runs": runs})}
    assert all(x["verdict"] == "not supported" for x in v.values())


def test_error_dynamics_poles_match_the_characteristic_polynomial():
    # DOBC with k_xi = 5, k_xi0 = 1, inner 20.75: det(sI - A) = s^3 + 25.75 s^2 + (5*20.75 + 1 + 1) s + 20.75
    from kkv_analysis.scenario import scenario_from_mapping

    p = mc.error_dynamics_poles(scenario_from_mapping({"method": "dobc"}))
    roots = np.sort_complex(np.roots([1.0, 25.75, 5 * 20.75 + 2.0, 20.75]))
    got = np.sort_complex(np.array([complex(a, b) for a, b in p["poles"]]))
    np.testing.assert_allclose(got, roots, rtol=1e-10)
    # proposed: coupling Xi = 1/b, b = 2 deg: s^3 + 25.75 s^2 + (5*20.75 + 1 + Xi^2) s + 20.75
    q = mc.error_dynamics_poles(scenario_from_mapping({}))
    xi = 1.0 / np.radians(2.0)
    roots = np.sort_complex(np.roots([1.0, 25.75, 5 * 20.75 + 1.0 + xi * xi, 20.75]))
    np.testing.assert_allclose(np.sort_complex(np.array([complex(a, b) for a, b in q["poles"]])), roots, rtol=1e-10)


def test_command_steps_per_axis():
    from kkv_analysis.scenario import Scenario

    steps = mc.command_steps(Scenario(), 30.0)
    assert steps[0] == pytest.approx([0.0, 5.0, 10.0, 15.0, 20.0, 25.0])  # pitch: period 10 s
    assert steps[1] == pytest.approx([0.0, 7.5, 15.0, 22.5])  # yaw: period 15 s
    assert steps[2] == [0.0]  # roll: zero amplitude, no steps


def test_quick_study_end_to_end(tmp_path):
    assert main(["run", str(STUDY), "--quick", "--output", str(tmp_path)]) == 0
    pdf = tmp_path / "method_comparison-quick.pdf"
    text = " ".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages)
    assert "Verdict on the paper's comparison claims" in text and "DOBC" in text
    result = json.loads((tmp_path / "method_comparison-quick.json").read_text())
    assert len(result["runs"]) == 12 and {v["id"] for v in result["verdicts"]} == {
        "precision", "constraint_only_proposed", "suppression"}
    for r in result["runs"]:
        m = r["metrics"]
        assert len(m["settling_s"]) == 3 and len(m["band_violation_count"]) == 3 and len(m["v_peak"]) == 3
    assert (tmp_path / "method_comparison-quick-signals").is_dir()


# ---------------------------------------------------------------- report prose computed from the runs


def _prose_result(L: float, k_d: float, output_dt: float, rule: str = "matched") -> dict:
    def run(method: str, scen: str = "S1") -> dict:
        return {
            "scenario_name": scen,
            "scenario": {"method": method, "ndo": {"L": L}, "observer": {"k_d": k_d}, "solver": {"output_dt": output_dt}},
        }

    return {
        "study": {"dobc_gain_rule": rule, "scenarios": [{"name": "S1"}, {"name": "S2"}]},
        "runs": [run("proposed"), run("dobc"), run("proposed", "S2")],
    }


@pytest.mark.parametrize(
    "L, k_d, text",
    [
        (20.75, 0.1, "L = 20.75 1/s, 207.5 times the STDO's linear gain k_d = 0.1 1/s"),  # defaults: 20.75 / 0.1
        (15.7, 0.1, "L = 15.7 1/s, 157 times the STDO's linear gain k_d = 0.1 1/s"),  # 15.7 / 0.1
        (20.75, 0.5, "L = 20.75 1/s, 41.5 times the STDO's linear gain k_d = 0.5 1/s"),  # 20.75 / 0.5
    ],
)
def test_gain_rule_observer_speed_ratio_is_computed(L, k_d, text):
    prose = mc.gain_rule_text(_prose_result(L, k_d, 0.01))
    assert text in prose and "200 times" not in prose


def test_gain_rule_text_without_a_ratio_and_for_the_explicit_rule():
    assert "times the STDO" not in mc.gain_rule_text(_prose_result(20.75, 0.0, 0.01))  # k_d = 0: no ratio
    explicit = mc.gain_rule_text(_prose_result(20.75, 0.1, 0.01, rule="explicit"))
    assert explicit.startswith("Gain rule ('explicit'") and "207.5 times" in explicit


@pytest.mark.parametrize("dt, text", [(0.01, "on the 10 ms samples"), (0.005, "on the 5 ms samples"),
                                      (0.002, "on the 2 ms samples")])
def test_metric_definitions_name_the_sample_spacing(dt, text):
    defs = mc.metric_definitions(_prose_result(20.75, 0.1, dt))
    assert text in defs[0] and "{samples}" not in " ".join(defs)


# The comparison claims at their thresholds. With precision_margin m = 0.5 the factor 1 - m = 0.5 is exact in
# binary, so the boundaries are exact numbers: the proposed run P has max |e| after the transient 1.0 deg and
# IAE 1.0 deg s; it is *more precise* than B when both of B's exceed 1.0 / (1 - m) = 2.0 (strictly: "more than
# 50 % below"), and B *misses without* the design when B's max |e| exceeds the same 2.0.
_EPS = 1e-9


@pytest.mark.parametrize("late_b, iae_b, precise, misses", [
    (2.0 * (1 + _EPS), 2.0 * (1 + _EPS), True, True),    # both just outside the threshold
    (2.0, 2.0 * (1 + _EPS), False, False),               # max |e| exactly at it: not "more than"
    (2.0 * (1 - _EPS), 10.0, False, False),              # max |e| just inside, IAE far outside
    (10.0, 2.0, False, True),                            # IAE exactly at it
    (10.0, 2.0 * (1 - _EPS), False, True),               # IAE just inside
    (10.0, 2.0 * (1 + _EPS), True, True),
])
def test_verdict_thresholds_of_precision_and_suppression(late_b, iae_b, precise, misses):
    study = {"methods": [{"name": "P"}, {"name": "B"}], "scenarios": [{"name": "S"}],
             "precision_margin": 0.5, "transient_s": 1.0}
    runs = [_fake_run("S", "P", late=1.0, iae=1.0), _fake_run("S", "B", late=late_b, iae=iae_b)]
    v = {x["id"]: x for x in mc.verdicts({"study": study, "runs": runs})}
    assert v["precision"]["verdict"] == ("supported" if precise else "not supported")
    assert v["suppression"]["verdict"] == ("supported" if misses else "not supported")
    # the claims state the margin as a percentage: 100 * 0.5
    assert "both more than 50 % below the other method's" in v["precision"]["claim"]
    assert "more than 50 % larger than the proposed one's" in v["suppression"]["claim"]


def test_verdict_when_a_run_does_not_complete():
    """A method that did not complete counts as less precise, and as missing the desired signals."""
    study = {"methods": [{"name": "P"}, {"name": "B"}], "scenarios": [{"name": "S"}],
             "precision_margin": 0.5, "transient_s": 1.0}
    runs = [_fake_run("S", "P", late=1.0, iae=1.0), _fake_run("S", "B", success=False, late=0.1, iae=0.1)]
    v = {x["id"]: x for x in mc.verdicts({"study": study, "runs": runs})}
    assert v["precision"]["verdict"] == "supported" and v["suppression"]["verdict"] == "supported"
    runs = [_fake_run("S", "P", success=False, late=0.1, iae=0.1), _fake_run("S", "B", late=1.0, iae=1.0)]
    v = {x["id"]: x for x in mc.verdicts({"study": study, "runs": runs})}
    assert v["precision"]["verdict"] == "not supported" and v["suppression"]["verdict"] == "not supported"
