"""Monte Carlo study: typed result, JSON round trip, findings and the report, from constructed records (no simulation).

The records are built here with the fields a stored sample has
(:data:`kkv_analysis.montecarlo.task.RECORD_KEYS`) and drawn values from the
study's own distributions (sampling only); :func:`summarise` turns them into
the typed result the report renders, exactly as after a run.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re

import pypdf
import pytest

from kkv_analysis.linear.operating_point import WORST_KEYS
from kkv_analysis.montecarlo.sampling import flatten_values, sample_values
from kkv_analysis.montecarlo.task import METRIC_COLUMNS, RECORD_KEYS
from kkv_analysis.report import write_json
from kkv_analysis.report.typed import VERDICTS, result_from_json, result_to_json
from kkv_analysis.studies import load_result
from kkv_analysis.studies.monte_carlo import study as mc
from kkv_analysis.studies.claims import CLAIMS
from kkv_analysis.studies.monte_carlo.result import (
    MonteCarloResult,
    first_reference_jump_s,
)

MAPPING = {
    "study": {"kind": "monte_carlo", "seed": 11, "samples": 12, "engine": "interconnect", "worst_count": 4,
              "top_parameters": 3, "margins": {"enabled": True, "every": 1,
                                               "thresholds": {"gain_margin_db": 6.0, "phase_margin_deg": 45.0,
                                                              "disk_alpha": 0.5, "delay_margin_s": 0.005}}},
    # 6 s: past the first jump of the square wave (period 10 s: a jump every 5 s), so the horizon decides
    "base": {"t_final": 6.0, "reference": {"period_s": [10.0, 10.0, 15.0]}},
    "distributions": {
        "plant": {"inertia_scale": {"dist": "uniform", "lo": 0.8, "hi": 1.2},
                  "delta_G": {"dist": "uniform", "lo": -0.05, "hi": 0.05, "mode": "add"}},
        "plant.disturbance_scale": {"dist": "uniform", "lo": 0.0, "hi": 3.0},
        "initial.xi_deg": {"dist": "normal", "mean": 0.0, "std": 0.4, "lo": -0.8, "hi": 0.8, "mode": "add"},
    },
}


def config(t_final=6.0, margins=True, n=12):
    m = copy.deepcopy(MAPPING)
    m["base"]["t_final"] = t_final
    m["study"]["samples"] = n
    m["study"]["margins"]["enabled"] = margins
    return mc.load(m, "mc_report_test.toml")


def margins_entry(status="stable", disk=0.04, gm=2.0):
    m = {"status": status, "diagnosis": "" if status == "stable" else f"{status}: pole at 0.1 + 2j 1/s",
         "elapsed_s": 0.6}
    if status == "stable":
        m.update({k: 50.0 for k in WORST_KEYS})  # far above every threshold unless set below
        m.update(disk_alpha_lat_input=0.9, disk_alpha_lat_output=0.9, disk_alpha_multi_input=0.8,
                 disk_alpha_multi_output=0.8, disk_alpha_input_output=disk, gain_margin_db_input=gm,
                 delay_margin_s_output="inf", uniform_gain_lower=0.6)
    else:
        m.update({k: None for k in WORST_KEYS}, uniform_gain_lower=None)
    return m


def record(cfg, i, *, outcome="completed", err=1.0, late=0.3, dist=1.0, margins=None):
    """A stored record: drawn values from the study's distributions, metrics as given (deg, s, N m)."""
    r = {"index": i, "outcome": outcome, "wall_s": 0.07, "message": "", "margins": margins,
         "params": flatten_values(sample_values(cfg.distributions, cfg.settings.seed, i))}
    r.update({k: None for k in METRIC_COLUMNS})
    if outcome in ("invalid_scenario", "error"):
        r["message"] = f"sample {i}: plant.inertia_scale[0] must be finite and > 0; got -0.1"
        return r
    stop = 2.5 if outcome != "completed" else None
    r.update({"t_end_s": stop or cfg.base.t_final, "diagnosis_time_s": stop, "max_error_deg": err,
              "max_error_deg[0]": err, "max_error_deg[1]": err / 2, "max_error_deg[2]": err / 3,
              "max_error_after_transient_deg": late, "iae_deg_s": 0.1 + 0.01 * i, "band_distance_deg": dist,
              "band_violation": outcome == "band_left", "band_exit_time_s": stop if outcome == "band_left" else None,
              "u_norm_peak": 40.0 + i, "u_norm_integral": 2.0 + 0.1 * i, "n_rhs": 600, "n_steps": 90})
    if outcome == "band_left":
        r["message"] = "band_left at t = 2.5 s: xi[0] reached the band edge"
    assert set(r) == set(RECORD_KEYS)
    return r


def result_of(cfg, recs, n=None) -> MonteCarloResult:
    return mc.summarise(cfg, recs, n=len(recs) if n is None else n, quick=False, fingerprint_hex="f" * 64,
                        store_name="mc_report_test.sqlite")


def varied(cfg, n=12):
    """Completed runs, one band exit, one invalid draw; margins stable, one unstable, one analysis error."""
    recs = []
    for i in range(n):
        outcome = "band_left" if i == 3 else "invalid_scenario" if i == 7 else "completed"
        status = "unstable" if i == 5 else "error" if i == 9 else "stable"
        m = None if outcome == "invalid_scenario" else margins_entry(status, disk=0.02 + 0.005 * i)
        recs.append(record(cfg, i, outcome=outcome, err=0.8 + 0.1 * i if i != 3 else 2.0, late=0.1 + 0.02 * i,
                           dist=1.2 - 0.1 * i if i != 3 else 0.0, margins=m))
    return recs


def pdf_text(path) -> str:
    return " ".join(" ".join(p.extract_text() for p in pypdf.PdfReader(path).pages).split())


# --------------------------------------------------------------------------- JSON round trip


def test_json_round_trip_equals_and_renders_the_same_bytes(tmp_path):
    cfg = config()
    res = result_of(cfg, varied(cfg))
    path = tmp_path / "mc_report_test.json"
    write_json(path, result_to_json(res))
    back = load_result(path)
    assert isinstance(back, MonteCarloResult) and back == res
    assert back.samples[3].band_exit_time_s == 2.5 and back.sample(0).margins.delay_margin_s_output == math.inf
    a = mc.render(res, tmp_path / "a.pdf").read_bytes()
    b = mc.render(back, tmp_path / "b.pdf").read_bytes()
    assert a == b
    # the JSON holds every sample's record (the CSV's content), without wall times
    data = result_to_json(res)
    assert [s["index"] for s in data["samples"]] == list(range(12))
    assert all("wall_s" not in s and (s["margins"] is None or "elapsed_s" not in s["margins"]) for s in data["samples"])
    assert data["samples"][0]["margins"]["delay_margin_s_output"] == "inf"
    # the typed samples give back the stored records (less the wall times) for the CSV and the statistics
    rec = varied(cfg)[3]
    rec.pop("wall_s")
    rec["margins"].pop("elapsed_s")
    assert res.sample(3).to_record() == {**rec, "margins": {**rec["margins"], "delay_margin_s_output": math.inf}}


def test_disabled_margins_round_trip(tmp_path):
    cfg = config(margins=False)
    res = result_of(cfg, [record(cfg, i) for i in range(3)])
    assert res.margins is None
    assert result_from_json(MonteCarloResult, result_to_json(res)) == res


# --------------------------------------------------------------------------- findings

_IDS = [c.id for c in CLAIMS if "monte_carlo" in c.answered_by]


def findings(res):
    out = {f.claim_id: f for f in res.findings()}
    assert sorted(out) == sorted(_IDS) and all(f.verdict in VERDICTS for f in out.values())
    return out


def test_the_claims_answered_are_those_of_the_catalogue():
    assert sorted(_IDS) == ["sim.band", "sim.stability_robustness", "sim.two_degrees"]


def test_band_kept_everywhere_is_supported_with_the_least_distance():
    cfg = config()
    recs = [record(cfg, i, dist=0.3 + 0.1 * i) for i in range(5)]
    f = findings(result_of(cfg, recs))["sim.band"]
    assert f.verdict == "supported" and "5 of 5" in f.summary
    assert "0.3 deg" in f.summary  # min(0.3 + 0.1 i) = 0.3, the least distance to the band edge


def test_band_left_in_one_sample_is_supported_only_in_the_others():
    cfg = config()
    recs = [record(cfg, i, outcome="band_left" if i == 2 else "completed") for i in range(5)]
    f = findings(result_of(cfg, recs))["sim.band"]
    assert f.verdict == "supported only in" and f.scope == "4 of 5 sampled plants"
    assert any("first exit at 2.5 s" in e.text for e in f.evidence)


def test_band_left_everywhere_is_not_supported_and_no_simulation_is_not_checkable():
    cfg = config()
    f = findings(result_of(cfg, [record(cfg, i, outcome="band_left") for i in range(3)]))["sim.band"]
    assert f.verdict == "not supported"
    none = findings(result_of(cfg, [record(cfg, i, outcome="invalid_scenario") for i in range(3)]))
    assert none["sim.band"].verdict == none["sim.two_degrees"].verdict == "not checkable"


@pytest.mark.parametrize(("t_final", "decides"), [(5.0, False), (5.001, True)])
def test_a_horizon_that_ends_at_the_first_reference_jump_does_not_decide(t_final, decides):
    # the square wave of period 10 s jumps first at 10 / 2 = 5 s; the horizon must pass it
    cfg = config(t_final=t_final)
    out = findings(result_of(cfg, [record(cfg, i) for i in range(4)]))
    for cid in ("sim.band", "sim.two_degrees"):
        assert (out[cid].verdict == "supported") is decides
        assert (out[cid].verdict == "not checkable") is not decides
    if not decides:
        assert "first jump at 5 s" in out["sim.band"].summary and "4 of 4" in out["sim.band"].summary


def test_first_reference_jump():
    assert first_reference_jump_s({"reference": {"amplitude_deg": [10, 10, 0], "period_s": [10, 10, 15]}}) == 5.0
    # the roll command of amplitude 0 never moves: its shorter period does not count
    assert first_reference_jump_s({"reference": {"amplitude_deg": [0, 10, 0], "period_s": [4, 12, 2]}}) == 6.0
    assert first_reference_jump_s({"reference": {"amplitude_deg": [0, 0, 0], "period_s": [4, 4, 4]}}) == math.inf


@pytest.mark.parametrize(("worst", "verdict"), [(1.999, "supported"), (2.0, "supported"),
                                                (2.001, "supported only in")])
def test_two_degrees_just_inside_and_just_outside(worst, verdict):
    # "within 2 deg": a sample meets it when its largest |xi - xi_d| <= 2 deg
    cfg = config()
    recs = [record(cfg, i, err=1.0) for i in range(3)] + [record(cfg, 3, err=worst)]
    f = findings(result_of(cfg, recs))["sim.two_degrees"]
    assert f.verdict == verdict
    if verdict == "supported only in":
        assert f.scope == "3 of 4 sampled plants"
    assert f"largest {worst:.3g} deg" in f.summary


def test_two_degrees_exceeded_everywhere_is_not_supported():
    cfg = config()
    f = findings(result_of(cfg, [record(cfg, i, err=2.5 + i) for i in range(3)]))["sim.two_degrees"]
    assert f.verdict == "not supported" and "smallest 2.5 deg" in f.summary


@pytest.mark.parametrize(("disk", "meets"), [(0.5, True), (0.4999, False)])
def test_margins_threshold_just_inside_and_just_outside(disk, meets):
    # every other margin is far above its threshold; the disk margin decides (value >= 0.5 meets it)
    cfg = config()
    recs = [record(cfg, i, margins=margins_entry(disk=disk, gm=10.0)) for i in range(3)]
    f = findings(result_of(cfg, recs))["sim.stability_robustness"]
    assert f.verdict == ("supported" if meets else "not supported")
    assert ("3 meet every margin threshold" in f.summary) is meets


def test_margins_met_by_some_is_supported_only_in_them_and_disabled_is_not_checkable():
    cfg = config()
    recs = [record(cfg, 0, margins=margins_entry(disk=0.7, gm=10.0)), record(cfg, 1, margins=margins_entry(disk=0.04)),
            record(cfg, 2, margins=margins_entry("unstable"))]
    f = findings(result_of(cfg, recs))["sim.stability_robustness"]
    # denominator: the 3 finished analyses (unstable counts and meets none)
    assert f.verdict == "supported only in" and f.scope == "1 of 3 analysed sampled plants"
    assert "2 of 3 sampled plants are stable" in f.summary
    off = config(margins=False)
    f = findings(result_of(off, [record(off, 0)]))["sim.stability_robustness"]
    assert f.verdict == "not checkable"
    # only failed analyses: nothing finished, nothing to judge
    f = findings(result_of(cfg, [record(cfg, 0, margins=margins_entry("error"))]))["sim.stability_robustness"]
    assert f.verdict == "not checkable"


# --------------------------------------------------------------------------- the report

_FILES = re.compile(r"[\w.-]+\.(?:toml|csv|sqlite|json)")
_DOTTED = re.compile(r"\b[a-z][a-z0-9_]*\.[a-z_][a-z0-9_]*\b")
_SNAKE = re.compile(r"\b[a-z][a-z0-9]*_[a-z0-9_]+\b")


def _reader_text(text: str) -> str:
    """The text a reader meets, the configuration section included (its tables name the parameters in words
    since issue 27, not by their study-file keys); file names left out."""
    assert re.search(r"\d+ Configuration The parameters are those of the study file", text)
    return _FILES.sub("FILE", text)


#: The diagnoses quoted as they were recorded (the example of each outcome): they name the parameter on purpose.
_QUOTED = re.compile(r"band_left at t = [\d.]+ s: xi\[0\] reached the band edge|"
                     r"sample \d+: plant\.inertia_scale\[0\] must be finite and > 0; got -0\.1")


def check_clean(text: str) -> None:
    reader = _QUOTED.sub("MESSAGE", _reader_text(text))
    assert not _DOTTED.findall(reader), _DOTTED.findall(reader)
    assert not _SNAKE.findall(reader), _SNAKE.findall(reader)
    for bad in ("+-", ">=", "see the JSON"):
        assert bad not in text, bad
    assert not re.findall(r"\b(?:True|False|None|nan|NaN|inf|-inf)\b", text)


def test_report_of_a_varied_result_has_every_section_and_no_raw_values(tmp_path):
    cfg = config()
    res = result_of(cfg, varied(cfg))
    text = pdf_text(mc.render(res, tmp_path / "mc.pdf"))
    check_clean(text)
    # page 1: the bottom line, the verdicts with the claims' words, the headline numbers
    assert text.index("Bottom line") < text.index("The paper's claims this study answers") < text.index("Headline")
    assert "supported only in 10 of 11 sampled plants" in text  # one band exit of 11 simulated
    for heading in ("Outcomes", "Tracking error, band distance and control effort", "Worst samples",
                    "Influence of the sampled parameters", "Stability margins of the sampled plants", "Method",
                    "Configuration", "Sampled parameters", "Reconstructions and deviations from the paper",
                    "Provenance"):
        assert heading in text, heading
    assert "left the band" in text and "invalid drawn values" in text and "When the samples that left the band" in text
    assert "analysis failed" in text and "unstable" in text
    assert "Drawn values of the worst samples" in text and "mc_report_test-samples.csv" in text
    assert "∞" in text  # an infinite delay margin in the statistics


def test_report_with_margins_disabled_prints_the_note(tmp_path):
    cfg = config(margins=False)
    res = result_of(cfg, [record(cfg, i, err=0.5 + 0.1 * i) for i in range(4)])
    text = pdf_text(mc.render(res, tmp_path / "mc.pdf"))
    assert "Stability margins were not computed in this run" in text
    assert "No simulated sample left the band" in text


def test_report_without_any_simulated_sample_and_with_missing_ones(tmp_path):
    cfg = config()
    res = result_of(cfg, [record(cfg, i, outcome="invalid_scenario") for i in range(3)], n=5)
    assert [m.index for m in res.missing] == [3, 4]
    text = pdf_text(mc.render(res, tmp_path / "mc.pdf"))
    check_clean(text)
    assert "INCOMPLETE: 2 of 5 samples are missing" in text and "Not one of the 3 stored samples was simulated" in text
    assert "No sample was simulated" in text


def test_short_horizon_report_says_what_it_cannot_decide(tmp_path):
    cfg = config(t_final=0.5)
    res = result_of(cfg, [record(cfg, i, late=None) for i in range(4)])
    assert res.ranking_metric == "max_error_deg"
    text = pdf_text(mc.render(res, tmp_path / "mc.pdf"))
    check_clean(text)
    assert "ends before the reference's first jump" in text and "not checkable" in text
    assert "no error after the transient" in text


def test_typed_result_is_frozen():
    cfg = config()
    res = result_of(cfg, [record(cfg, 0)])
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.ranking_metric = "x"


def test_render_refuses_what_is_not_a_typed_result(tmp_path):
    from kkv_analysis.errors import SimulationTypeError

    with pytest.raises(SimulationTypeError, match=r"monte_carlo.render: result must be a MonteCarloResult .*got dict"):
        mc.render({"study": {}}, tmp_path / "x.pdf")
    assert not (tmp_path / "x.pdf").exists()


def test_to_pandas_has_one_row_per_sample_with_its_metrics_and_margins():
    cfg = config()
    recs = varied(cfg)
    df = result_of(cfg, recs).to_pandas()
    assert list(df.index) == list(range(12))
    assert df.loc[3, "outcome"] == "band_left" and df.loc[3, "max_error_deg"] == 2.0
    assert df.loc[4, "max_error_deg"] == pytest.approx(0.8 + 0.4)  # as constructed: 0.8 + 0.1 i
    assert df.loc[4, "margin.disk_alpha_input_output"] == pytest.approx(0.02 + 0.005 * 4)
    assert df.loc[5, "margin.status"] == "unstable"
    drawn = next(iter(recs[0]["params"]))
    assert df.loc[0, f"param.{drawn}"] == pytest.approx(recs[0]["params"][drawn])
