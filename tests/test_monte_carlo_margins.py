"""Per-sample stability margins of the Monte Carlo study ([study.margins]).

The margin analysis itself (kkv_analysis.linear.operating_point) is tested in
tests/test_operating_point.py; here: the table's validation, which samples
get margins, that a record holds exactly what an independent call of the
analysis gives, that a failing analysis keeps the simulation record, the
statistics of the margin section and the store's identity. One real margin
analysis costs about 0.5 s, so only two tests run it; the others substitute
the analysis where the selection or the bookkeeping is what is tested.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pypdf
import pytest
from scipy import stats

import kkv_analysis.montecarlo.margins as margins_mod
import kkv_analysis.montecarlo.task as task_mod
from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.linear.operating_point import (
    WORST_KEYS,
    MarginSettings,
    analyse_operating_point,
    worst_margins,
)
from kkv_analysis.montecarlo import analysis
from kkv_analysis.montecarlo.margins import MARGIN_FIELDS, MarginPlan
from kkv_analysis.montecarlo.sampling import sample_values, scenario_for_sample
from kkv_analysis.montecarlo.store import SampleStore, fingerprint
from kkv_analysis.montecarlo.task import METRIC_COLUMNS, run_chunk, run_sample
from kkv_analysis.studies.monte_carlo import study as mc

BASE = {
    "study": {"kind": "monte_carlo", "seed": 7, "samples": 7, "engine": "interconnect", "chunk_size": 2},
    "base": {"t_final": 0.1, "solver": {"output_dt": 0.01}},
    "distributions": {
        "plant.inertia_scale": {"dist": "uniform", "lo": 0.8, "hi": 1.2},
        "plant.delta_h_omega": {"dist": "uniform", "lo": -0.2, "hi": 0.2, "mode": "add"},
        "plant.disturbance_scale": {"dist": "uniform", "lo": 0.0, "hi": 3.0},
        "initial.xi_deg": {"dist": "normal", "mean": 0.0, "std": 0.4, "lo": -0.8, "hi": 0.8, "mode": "add"},
    },
}


def make_config(margins: dict | None = None, **study):
    m = copy.deepcopy(BASE)
    m["study"].update(study)
    if margins is not None:
        m["study"]["margins"] = margins
    return mc.load(m, "mcm_test.toml")


def _scenario(task, index):
    return scenario_for_sample(task.base.to_dict(), sample_values(task.distributions, task.seed, index), index)


def _simulation_part(rec):
    """The record without margins and wall time, as JSON text (NaN metrics compare equal)."""
    return json.dumps({k: v for k, v in rec.items() if k not in ("margins", "wall_s")}, sort_keys=True)


# --------------------------------------------------------------------------- validation


def test_defaults_and_plan():
    off = make_config()
    m = off.settings.margins
    assert (m.enabled, m.reference_deg, m.disturbance, m.frequency_points, m.every, m.quick_every) == (
        False, (10.0, 10.0, 0.0), "constant", 61, 1, 1)
    assert m.thresholds.as_dict() == {"gain_margin_db": 6.0, "phase_margin_deg": 45.0, "disk_alpha": 0.5}
    assert m.plan() is None and mc.sample_task(off).margins is None
    on = make_config({"enabled": True, "every": 5, "quick_every": 2, "reference_deg": [20, 0, 5],
                      "disturbance": "none", "frequency_points": 31, "thresholds": {"delay_margin_s": 0.01}})
    assert mc.sample_task(on).margins == MarginPlan((20.0, 0.0, 5.0), "none", 31, 5)
    assert mc.sample_task(on, quick=True).margins.every == 2
    assert on.settings.margins.thresholds.as_dict()["delay_margin_s"] == 0.01
    w = mc.sample_task(on).margins.settings().omega
    assert w.size == 31 and w[0] == pytest.approx(1e-3) and w[-1] == pytest.approx(1e3)


@pytest.mark.parametrize(
    "margins, err, needles",
    [
        ({"enable": True}, ConfigError, ["mcm_test.toml: unknown key 'study.margins.enable'", "enabled"]),
        ({"thresholds": {"disk": 0.5}}, ConfigError, ["unknown key 'study.margins.thresholds.disk'", "disk_alpha"]),
        ({"enabled": "yes"}, ParameterError, ["mcm_test.toml: study.margins.enabled must be true or false; got 'yes'"]),
        ({"every": 0}, ParameterError, ["study.margins.every must be an integer in [1, 100,000]; got 0"]),
        ({"quick_every": 2.5}, ParameterError, ["study.margins.quick_every must be an integer in [1, 100,000]; got 2.5"]),
        ({"frequency_points": 2}, ParameterError, ["study.margins.frequency_points must be an integer in [3, 100,000]; got 2"]),
        ({"disturbance": "sine"}, ParameterError,
         ["study.margins.disturbance must be one of 'none', 'constant'; got 'sine'"]),
        ({"reference_deg": [95.0, 10.0, 0.0]}, ParameterError,
         ["study.margins.reference_deg must be 3 finite angles", "|pitch| < 90", "got [95.0, 10.0, 0.0]"]),
        ({"reference_deg": [10.0, 10.0]}, ParameterError, ["study.margins.reference_deg must have shape (3,)"]),
        ({"reference_deg": [10.0, "x", 0.0]}, ParameterError, ["study.margins.reference_deg[1] must be a number"]),
        ({"reference_deg": [10.0, float("nan"), 0.0]}, ParameterError, ["study.margins.reference_deg[1] must be finite"]),
        ({"thresholds": {"disk_alpha": -0.5}}, ParameterError,
         ["study.margins.thresholds.disk_alpha must be finite and > 0; got -0.5"]),
        ({"thresholds": {"delay_margin_s": 0}}, ParameterError,
         ["study.margins.thresholds.delay_margin_s must be finite and > 0 [s]; got 0"]),
        ({"thresholds": 3}, ConfigError, ["'study.margins.thresholds' must be a table"]),
        (True, ConfigError, ["'study.margins' must be a table"]),
    ],
)
def test_bad_margin_settings_are_clear_errors(margins, err, needles):
    with pytest.raises(err) as exc:
        make_config(margins)
    for needle in needles:
        assert needle in str(exc.value), (needle, str(exc.value))


def test_identity_holds_the_margin_settings_that_fix_a_record(tmp_path):
    def fp(margins, **study):
        return fingerprint(mc.sample_task(make_config(margins, **study)).identity())

    on = {"enabled": True, "every": 3}
    ref = fp(on)
    changed = [fp(None), fp({**on, "every": 4}), fp({**on, "reference_deg": [10, 10, 1]}),
               fp({**on, "disturbance": "none"}), fp({**on, "frequency_points": 62})]
    assert len({ref, *changed}) == 6  # each change gives another store identity
    # thresholds and quick_every do not change a full-run record (thresholds are applied when summarising)
    assert fp({**on, "thresholds": {"disk_alpha": 0.1}}) == ref == fp({**on, "quick_every": 7})
    # quick runs use quick_every
    quick = fingerprint(mc.sample_task(make_config({**on, "quick_every": 5}), quick=True).identity())
    assert quick != fingerprint(mc.sample_task(make_config({**on, "quick_every": 6}), quick=True).identity())
    # and the store refuses a configuration with other margin settings
    with SampleStore(tmp_path / "s.sqlite", ref):
        pass
    with pytest.raises(ConfigError, match="different study configuration"):
        SampleStore(tmp_path / "s.sqlite", fp({**on, "every": 4}))


# --------------------------------------------------------------------------- the record


def test_recorded_margins_are_an_independent_analysis_of_the_sample():
    """Sample 3 (every = 3): its entry equals analyse_operating_point on scenario_for_sample(3), on a fresh loop;
    sample 4, simulated after it on the same per-thread loop, is the same as without margins."""
    cfg = make_config({"enabled": True, "every": 3, "reference_deg": [12.0, 8.0, 2.0]})
    task = mc.sample_task(cfg)
    recs = run_chunk(task, [3, 4])
    plain = run_chunk(mc.sample_task(make_config()), [3, 4])
    assert [_simulation_part(r) for r in recs] == [_simulation_part(r) for r in plain]
    assert recs[0]["outcome"] == "completed" and recs[1]["margins"] is None
    entry = recs[0]["margins"]
    assert set(entry) == set(MARGIN_FIELDS)

    settings = MarginSettings(omega=np.logspace(-3, 3, 61), sigmas=(0.0,), disturbance="constant")
    point = analyse_operating_point(_scenario(task, 3), reference_deg=(12.0, 8.0, 2.0), settings=settings)
    assert point.status == entry["status"] == "stable" and entry["diagnosis"] == ""
    direct = worst_margins(point)
    for key in WORST_KEYS:
        assert float(entry[key]) == pytest.approx(float(direct[key]), rel=1e-9), key
    k_lower = point.input["uniform_gain"]["k_lower"]
    assert float(entry["uniform_gain_lower"]) == pytest.approx(float(k_lower), rel=1e-9)
    assert entry["elapsed_s"] > 0


def test_margins_depend_on_the_loop_not_on_the_terms_the_trim_freezes():
    """What the report says of its margin ranking: the initial state, the disturbance phases and chi_xi_gain do
    not enter the trimmed loop (identical margins), the drawn inertia does (other margins)."""
    task = mc.sample_task(make_config({"enabled": True}))
    plan = task.margins
    s = _scenario(task, 3)
    frozen = dataclasses.replace(
        s, initial=dataclasses.replace(s.initial, xi_deg=(9.4, 10.7, 0.6), omega=(0.7, 0.3, 0.4)),
        plant=dataclasses.replace(s.plant, disturbance_phase=(1.0, 2.0, 3.0), chi_xi_gain=1.4))
    heavier = dataclasses.replace(s, plant=dataclasses.replace(s.plant, inertia_scale=(1.2, 1.2, 1.2)))
    a, b, c = (margins_mod.sample_margins(x, plan) for x in (s, frozen, heavier))
    assert a["status"] == b["status"] == c["status"] == "stable"
    assert all(a[k] == b[k] for k in WORST_KEYS)
    assert c["disk_alpha_input_output"] != pytest.approx(a["disk_alpha_input_output"], rel=1e-3)


def _fake_margins(calls):
    def fake(scenario, plan, *, loop_for=None):
        index = int(scenario.name.split()[-1])
        calls.append(index)
        out = {"status": "stable", "diagnosis": ""}
        out.update({k: 0.1 * (index + 1) for k in WORST_KEYS})
        out.update(uniform_gain_lower=0.9, elapsed_s=0.0)
        return out
    return fake


def test_every_selects_exactly_the_multiples(monkeypatch):
    calls: list[int] = []
    monkeypatch.setattr(task_mod, "sample_margins", _fake_margins(calls))
    cfg = make_config({"enabled": True, "every": 3, "quick_every": 2})
    recs = run_chunk(mc.sample_task(cfg), list(range(7)))
    assert calls == [0, 3, 6]
    assert [r["index"] for r in recs if r["margins"] is not None] == [0, 3, 6]
    assert all(r["margins"] is None for r in recs if r["index"] % 3)
    calls.clear()
    run_chunk(mc.sample_task(cfg, quick=True), list(range(7)))
    assert calls == [0, 2, 4, 6]


def test_invalid_sample_has_no_margins_and_is_counted(monkeypatch):
    calls: list[int] = []
    monkeypatch.setattr(task_mod, "sample_margins", _fake_margins(calls))
    m = copy.deepcopy(BASE)
    m["distributions"]["plant.inertia_scale"] = {"dist": "uniform", "lo": -1.0, "hi": 1.2, "shared": True}
    m["study"]["margins"] = {"enabled": True}
    cfg = mc.load(m, "mcm_test.toml")
    recs = run_chunk(mc.sample_task(cfg), list(range(7)))
    invalid = [r["index"] for r in recs if r["outcome"] == "invalid_scenario"]
    assert invalid and calls == [i for i in range(7) if i not in invalid]
    res = mc.summarise(cfg, recs, n=7, quick=False, fingerprint_hex="x", store_name="x")
    assert list(res.margins.without_scenario) == invalid
    assert res.margins.selected == 7 and res.margins.analysed == 7 - len(invalid)


def test_failing_margin_analysis_keeps_the_simulation_record(monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("linearisation exploded")

    monkeypatch.setattr(margins_mod, "analyse_operating_point", boom)
    cfg = make_config({"enabled": True})
    rec = run_sample(mc.sample_task(cfg), 1)
    plain = run_sample(mc.sample_task(make_config()), 1)
    assert rec["outcome"] == "completed" and _simulation_part(rec) == _simulation_part(plain)
    m = rec["margins"]
    assert m["status"] == "error" and m["diagnosis"] == "RuntimeError: linearisation exploded"
    assert all(m[k] is None for k in WORST_KEYS) and m["uniform_gain_lower"] is None
    # a trim loop that cannot be built is the same kind of failure (the simulation's loop still builds)
    loop_for = task_mod._loop_for

    def no_trim_loop(scenario):
        if scenario.name.endswith("-trim"):
            raise ValueError("no loop")
        return loop_for(scenario)

    monkeypatch.setattr(task_mod, "_loop_for", no_trim_loop)
    rec2 = run_sample(mc.sample_task(cfg), 2)
    assert rec2["outcome"] == "completed" and rec2["margins"]["diagnosis"] == "ValueError: no loop"
    # the error is counted apart: not in the denominators of the threshold fractions
    res = mc.summarise(cfg, [rec], n=1, quick=False, fingerprint_hex="x", store_name="x")
    assert [s.status for s in res.margins.statuses] == ["error"]
    assert all(t.n == 0 for t in res.margins.thresholds)


# --------------------------------------------------------------------------- statistics


def test_quantiles_match_numpy_and_extend_to_infinite_margins():
    rng = np.random.default_rng(3)
    p = [0.0, 0.05, 0.5, 0.95, 1.0]
    for n in (1, 2, 7, 100):
        v = rng.normal(size=n)
        assert analysis.quantiles(v, p) == pytest.approx(np.quantile(v, p), rel=1e-12, abs=1e-15)
    # [1, 2, 3, inf]: h = 3 p; the 95 % point lies between 3 and inf, the median between 2 and 3
    assert analysis.quantiles([3.0, math.inf, 1.0, 2.0], p) == [1.0, 1.15, 2.5, math.inf, math.inf]
    assert analysis.quantiles([math.inf, math.inf], [0.5]) == [math.inf]
    with pytest.raises(ValueError, match="NaN"):
        analysis.quantiles([1.0, math.nan], [0.5])


def test_clopper_pearson_interval_against_the_beta_quantiles():
    # independent: low = B^-1(a/2; k, n-k+1), high = B^-1(1-a/2; k+1, n-k)
    for k, n in ((0, 2), (3, 10), (10, 10), (37, 100)):
        lo, hi = analysis.proportion_ci(k, n)
        ref_lo = 0.0 if k == 0 else stats.beta.ppf(0.025, k, n - k + 1)
        ref_hi = 1.0 if k == n else stats.beta.ppf(0.975, k + 1, n - k)
        assert (lo, hi) == pytest.approx((ref_lo, ref_hi), rel=1e-9, abs=1e-12)
    assert analysis.proportion_ci(0, 2)[1] == pytest.approx(1 - 0.025 ** 0.5)


def _margin_rec(i, status, disk=None, gm=None, a=0.0):
    m = {"status": status, "diagnosis": "" if status == "stable" else f"{status} because"}
    for k in WORST_KEYS:
        m[k] = None
    if status == "stable":
        m.update({k: 100.0 for k in WORST_KEYS})
        m.update(disk_alpha_input_output=disk, gain_margin_db_input=gm, delay_margin_s_input="inf")
    m.update(uniform_gain_lower=0.8 if status == "stable" else None, elapsed_s=0.5)
    return {"index": i, "outcome": "completed", "message": "", "params": {"a": a, "fixed": 1.0}, "margins": m}


def test_threshold_fractions_statistics_worst_and_ranking():
    recs = [_margin_rec(i, "stable", disk=0.1 * (i + 1), gm=7.0 if i % 2 else 5.0, a=float(-i)) for i in range(8)]
    recs += [_margin_rec(8, "unstable"), _margin_rec(9, "trim_failed"), _margin_rec(10, "error")]
    recs.append({"index": 11, "outcome": "completed", "message": "", "params": {"a": 0.0, "fixed": 1.0},
                 "margins": None})
    th = {"gain_margin_db": 6.0, "disk_alpha": 0.5, "phase_margin_deg": 1.0}
    rows = {t["key"]: t for t in analysis.margin_thresholds(recs, th)}
    # denominator: the 10 finished analyses (8 stable, unstable, trim_failed); error and no-margins excluded
    disk = rows["disk_alpha_input_output"]
    assert (disk["meeting"], disk["n"]) == (4, 10)  # 0.5 (i = 4) ... 0.8: value >= threshold
    assert disk["ci95"] == pytest.approx(analysis.proportion_ci(4, 10))
    assert (rows["gain_margin_db_input"]["meeting"], rows["phase_margin_deg_input"]["meeting"]) == (4, 8)
    assert "delay_margin_s_input" not in rows  # no delay threshold given: not tested
    assert rows["all"]["meeting"] == 2  # i = 5, 7: odd (GM 7 dB) and disk >= 0.5
    counts = {s["status"]: s["count"] for s in analysis.margin_status_counts(recs)}
    assert counts == {"stable": 8, "unstable": 1, "trim_failed": 1, "error": 1}
    s = analysis.margin_summary(recs, "disk_alpha_input_output")
    ref = np.quantile([0.1 * (i + 1) for i in range(8)], [0.0, 0.05, 0.5, 0.95, 1.0])
    assert s["n"] == 8 and [s[k] for k in ("min", "p05", "median", "p95", "max")] == pytest.approx(ref)
    dm = analysis.margin_summary(recs, "delay_margin_s_input")
    assert dm["n_infinite"] == 8 and dm["median"] == math.inf
    assert [r["index"] for r in analysis.worst_margin_samples(recs, 3)] == [0, 1, 2]
    sens = analysis.margin_sensitivity(recs)
    assert [r["parameter"] for r in sens] == ["a"] and sens[0]["rho"]["disk_alpha_input_output"] == pytest.approx(-1.0)


# --------------------------------------------------------------------------- report and tables


def test_disabled_margins_give_none_records_and_the_note(tmp_path):
    cfg = make_config(samples=2)
    recs = run_chunk(mc.sample_task(cfg), [0, 1])
    assert [r["margins"] for r in recs] == [None, None]
    res = mc.summarise(cfg, recs, n=2, quick=False, fingerprint_hex="x", store_name="x")
    assert res.margins is None  # disabled: no margin part; the report prints mc.MARGINS_NOTE (below)
    assert all(r.margins is None for r in res.samples)
    (csv_path,) = mc.write_tables(res, tmp_path, "t")
    head = csv_path.read_text().splitlines()[0].split(",")
    assert "margin_status" not in head and head[2:2 + len(METRIC_COLUMNS)] == list(METRIC_COLUMNS)
    pdf = mc.render(res, tmp_path / "t.pdf")
    text = " ".join(" ".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages).split())
    assert "Stability margins were not computed in this run ([study.margins].enabled = false)" in text
    assert "studies/margins.toml" in text
