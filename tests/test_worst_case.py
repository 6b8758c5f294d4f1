"""Worst-case study: the box, the objectives, DE against random sampling on a known optimum, the store and
resume, validation messages, and a small study end to end (JSON + PDF).

The search tests evaluate a constructed objective in-process (no simulation), so they run in a second; the
study tests use a small uncertainty set, short horizons and an in-process (threads) dask cluster.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pypdf
import pytest

from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.montecarlo.search import (
    NOT_A_MEMBER,
    OBJECTIVES,
    Box,
    EvaluationStore,
    Evaluator,
    local_submitter,
    search,
)
from kkv_analysis.parameters import from_mapping
from kkv_analysis.report.typed import result_to_json
from kkv_analysis.studies import load_result, load_study
from kkv_analysis.studies.monte_carlo import study as mc
from kkv_analysis.studies.worst_case import study as wc
from kkv_analysis.studies.worst_case.config import WorstCaseSettings

REPO = Path(__file__).resolve().parents[1]

MC_MAPPING = {
    "study": {"kind": "monte_carlo", "seed": 7, "samples": 6, "engine": "compiled", "transient_s": 0.1,
              "margins": {"reference_deg": [10.0, 10.0, 0.0], "frequency_points": 31}},
    "base": {"t_final": 0.3, "solver": {"output_dt": 0.01}, "actuator": {"kind": "linear_plus_tanh", "a": 0.5},
             "reference": {"prefilter": "second_order", "natural_frequency": 3.0, "damping": 1.0},
             "initial": {"xi_deg": [10.0, 10.0, 1.0], "omega": [0.5, 0.5, 0.5], "u_mode": "consistent"}},
    "distributions": {
        "plant": {
            "inertia_scale": {"dist": "uniform", "lo": 0.8, "hi": 1.2},
            "delta_G": {"dist": "uniform", "lo": [[-0.05, 0, 0], [0, -0.05, 0], [0, 0, 0]],
                        "hi": [[0.05, 0, 0], [0, 0.05, 0], [0, 0, 0]], "mode": "add"},
        },
        "plant.disturbance_scale": {"dist": "uniform", "lo": 0.0, "hi": 3.0},
        "initial.xi_deg": {"dist": "normal", "mean": 0.0, "std": 0.4, "lo": -0.8, "hi": 0.8, "mode": "add"},
        "initial.omega": {"dist": "normal", "mean": 0.5, "std": 0.05, "shared": True},
    },
}

SMALL = {"kind": "worst_case", "seed": 3, "workers": 2, "chunk_size": 3, "quick_t_final": 0.3,
         "comparison_samples": 6, "comparison_margin_every": 3,
         "search": {"population": 6, "generations": 2},
         "margin_search": {"population": 5, "generations": 0},
         "scale": {"max": 2.0, "steps": 1, "population": 5, "generations": 0}}


def config(study: dict | None = None, mc_mapping: dict | None = None) -> wc.WorstCaseConfig:
    settings = from_mapping(WorstCaseSettings, {**SMALL, **(study or {})}, source="wc_test.toml", prefix="study")
    return wc.WorstCaseConfig(settings=settings, monte_carlo=mc.load(copy.deepcopy(mc_mapping or MC_MAPPING),
                                                                     "mc_test.toml"), source="wc_test.toml")


# --------------------------------------------------------------------------- the box


def test_box_reads_uniform_bounds_normal_truncation_and_mean_k_std():
    cfg = config()
    box = Box(cfg.monte_carlo.distributions, normal_k=3.0)
    by = {c.name: c for c in box.coordinates}
    assert (by["plant.inertia_scale[1]"].lo, by["plant.inertia_scale[1]"].hi) == ((0.8,), (1.2,))
    assert by["plant.disturbance_scale"].nominal == (1.0,)  # 'set': the nominal draw is the base value
    # the normal initial attitude: truncated at -/+0.8 (tighter than mean -/+ 3 std = -/+1.2); 'add': nominal draw 0
    assert by["initial.xi_deg[2]"].lo == (-0.8,) and by["initial.xi_deg[2]"].hi == (0.8,)
    assert by["initial.xi_deg[2]"].nominal == (0.0,)
    # an untruncated normal: mean -/+ k std; a shared entry is one coordinate for its three elements
    om = by["initial.omega"]
    assert om.elements == (0, 1, 2) and om.lo == pytest.approx((0.35,) * 3) and om.hi == pytest.approx((0.65,) * 3)
    assert Box(cfg.monte_carlo.distributions, normal_k=2.0).coordinates[[c.name for c in box.coordinates].index(
        "initial.omega")].hi == pytest.approx((0.6,) * 3)
    # elements with lo = hi are held, not searched: 2 of the 9 delta_G elements are free
    assert sum(c.path == "plant.delta_G" for c in box.coordinates) == 2
    assert box.dimension == 3 + 2 + 1 + 3 + 1


def test_box_maps_the_unit_cube_to_values_and_back():
    box = Box(config().monte_carlo.distributions)
    q = np.linspace(0.05, 0.95, box.dimension)
    values = box.values(box.draws(q))
    assert values["plant.delta_G"].shape == (3, 3) and values["plant.delta_G"][2, 2] == 0.0
    assert values["initial.xi_deg"] == pytest.approx(np.array([10.0, 10.0, 1.0]) + box.draws(q)["initial.xi_deg"])
    from kkv_analysis.montecarlo.sampling import flatten_values

    assert box.unit_point(flatten_values(values)) == pytest.approx(q)
    outside = flatten_values(box.values(box.draws(q)))
    outside["plant.inertia_scale[0]"] = 1.3
    assert box.unit_point(outside) is None


def test_a_scaled_box_grows_about_the_nominal_and_stays_in_each_domain():
    box = Box(config().monte_carlo.distributions)
    big = box.scaled(3.0)
    by = {c.name: c for c in big.coordinates}
    inertia = by["plant.inertia_scale[0]"]
    assert inertia.lo == pytest.approx((0.4,)) and inertia.hi == pytest.approx((1.6,))
    # disturbance_scale in [0, 3] about its nominal 1: scale 3 gives [-2, 7], clipped to its domain (>= 0)
    assert by["plant.disturbance_scale"].lo == (0.0,) and by["plant.disturbance_scale"].hi == pytest.approx((7.0,))
    # a positive parameter stops at 1 % of its nominal value
    assert {c.name: c for c in box.scaled(10.0).coordinates}["plant.inertia_scale[0]"].lo == pytest.approx((0.01,))
    # only the plant's entries when asked
    plant_only = {c.name: c for c in box.scaled(3.0, ("plant.",)).coordinates}
    assert plant_only["initial.xi_deg[0]"].hi == (0.8,)
    assert plant_only["plant.inertia_scale[0]"].hi == pytest.approx((1.6,))
    assert box.scaled(0.0).dimension == 0  # the nominal plant only


# --------------------------------------------------------------------------- objectives


def _record(**kw):
    rec = {"outcome": "completed", "t_end_s": 10.0, "band_distance_deg": 0.5, "max_error_after_transient_deg": 0.1,
           "max_error_deg": 1.0, "band_violation": False, "margins": None, "params": {}}
    rec.update(kw)
    return rec


def test_objective_costs_rank_failures_worse_and_non_members_last():
    band, track, disk = OBJECTIVES["band_distance"], OBJECTIVES["tracking_error"], OBJECTIVES["disk_margin"]
    assert band.cost(_record(), 10.0) == 0.5
    early = band.cost(_record(outcome="band_left", t_end_s=2.0, band_distance_deg=0.0), 10.0)
    late = band.cost(_record(outcome="band_left", t_end_s=8.0, band_distance_deg=0.0), 10.0)
    assert early == pytest.approx(-0.8) and late == pytest.approx(-0.2)  # an earlier stop ranks worse
    assert band.cost(_record(outcome="invalid_scenario"), 10.0) == NOT_A_MEMBER
    assert track.cost(_record(), 10.0) == -0.1
    assert track.value(_record(max_error_after_transient_deg=None)) == 1.0  # stopped before the transient ended
    stable = {"status": "stable", "diagnosis": "", "disk_alpha_input_output": 0.03}
    assert disk.cost(_record(margins=stable), 10.0) == 0.03
    assert disk.value(_record(margins={**stable, "status": "unstable", "disk_alpha_input_output": None})) == 0.0
    assert disk.cost(_record(margins={**stable, "status": "trim_failed", "disk_alpha_input_output": None}),
                     10.0) == NOT_A_MEMBER
    assert band.badness(0.2, 0.5) == pytest.approx(0.3) and track.badness(0.4, 0.1) == pytest.approx(0.3)


# --------------------------------------------------------------------------- the search


class Constructed:
    """A known optimum: the band distance of a member is its squared distance (in the unit cube) to ``q_star``.

    The records are made here, not simulated; ``calls`` counts the members evaluated."""

    def __init__(self, box: Box, q_star: np.ndarray) -> None:
        self.box, self.q_star, self.calls = box, q_star, 0

    def __call__(self, task, chunks, margins):
        from kkv_analysis.montecarlo.sampling import flatten_values

        out = []
        for chunk in chunks:
            recs = []
            for key, values in chunk:
                self.calls += 1
                q = self.box.unit_point(flatten_values({p: np.asarray(v) for p, v in values.items()}))
                recs.append(_record(key=key, band_distance_deg=float(np.sum((q - self.q_star) ** 2))))
            out.append(recs)
        return out


def _search(tmp_path, box, fn, *, population=8, generations=5, name="s.sqlite", seed=11):
    cfg = config()
    task = wc.search_task(cfg)
    with EvaluationStore(tmp_path / name, "test") as store:
        ev = Evaluator(box, OBJECTIVES["band_distance"], task, store, fn, chunk_size=4)
        return search(ev, population=population, generations=generations, seed=seed), ev


SMALL_SET = {"plant": {"inertia_scale": {"dist": "uniform", "lo": 0.8, "hi": 1.2}},
             "plant.disturbance_scale": {"dist": "uniform", "lo": 0.0, "hi": 3.0}}


@pytest.mark.parametrize("case", range(5))
def test_differential_evolution_beats_a_random_sample_of_the_same_budget_and_approaches_the_optimum(tmp_path, case):
    """60 evaluations (6 members x 10 generations) in a 4-coordinate box, five known optima: the search ends far
    nearer each optimum than the best of 60 fixed random members."""
    cfg = config(mc_mapping={**MC_MAPPING, "distributions": SMALL_SET})
    box = Box(cfg.monte_carlo.distributions)
    assert box.dimension == 4
    q_star = np.random.default_rng(100 + case).random(box.dimension) * 0.8 + 0.1
    fn = Constructed(box, q_star)
    with EvaluationStore(tmp_path / "s.sqlite", "test") as store:
        ev = Evaluator(box, OBJECTIVES["band_distance"], wc.search_task(cfg), store, fn, chunk_size=4)
        out = search(ev, population=6, generations=9, seed=case, mutation=(0.5, 0.8), recombination=0.9)
    assert out.evaluations == 60 and fn.calls <= 60  # the budget; a member asked for twice is computed once
    rng = np.random.default_rng(2024)
    random_best = min(float(np.sum((rng.random(box.dimension) - q_star) ** 2)) for _ in range(out.evaluations))
    assert out.best_cost < 0.7 * random_best, (out.best_cost, random_best)
    assert np.linalg.norm(out.best_q - q_star) < 0.2  # the known optimum is approached (the cube's diagonal is 2)
    conv = out.convergence
    assert len(conv) == out.evaluations and all(b <= a for a, b in zip(conv, conv[1:]))  # never gets better
    assert conv[-1] == pytest.approx(out.best_cost)


def test_a_search_started_from_a_point_is_at_least_as_bad_as_that_point(tmp_path):
    box = Box(config().monte_carlo.distributions)
    fn = Constructed(box, np.full(box.dimension, 0.5))
    cfg = config()
    with EvaluationStore(tmp_path / "s.sqlite", "test") as store:
        ev = Evaluator(box, OBJECTIVES["band_distance"], wc.search_task(cfg), store, fn)
        out = search(ev, population=5, generations=0, seed=1, start_points=[np.full(box.dimension, 0.5001)])
    assert out.best_cost <= box.dimension * 1e-8


def test_resume_reuses_every_stored_evaluation(tmp_path):
    box = Box(config().monte_carlo.distributions)
    q_star = np.full(box.dimension, 0.3)
    first = Constructed(box, q_star)
    out1, _ = _search(tmp_path, box, first, population=6, generations=2)
    assert first.calls == 18
    again = Constructed(box, q_star)
    out2, ev2 = _search(tmp_path, box, again, population=6, generations=2)
    assert again.calls == 0 and ev2.new == 0 and out2.new == 0  # every member found in the store
    assert out2.best_cost == out1.best_cost and np.array_equal(out2.best_q, out1.best_q)
    # a longer search with the same seed repeats the first generations: only the new ones are computed
    longer = Constructed(box, q_star)
    out3, _ = _search(tmp_path, box, longer, population=6, generations=4)
    assert out3.evaluations == 30 and longer.calls == 12
    # another configuration's store is refused by name
    with pytest.raises(ConfigError, match="different configuration"):
        EvaluationStore(tmp_path / "s.sqlite", "other")


def test_a_damaged_stored_evaluation_is_recomputed_not_used(tmp_path):
    import sqlite3

    box = Box(config().monte_carlo.distributions)
    fn = Constructed(box, np.full(box.dimension, 0.3))
    _search(tmp_path, box, fn, population=5, generations=0)
    with sqlite3.connect(tmp_path / "s.sqlite") as db:
        key = db.execute("SELECT key FROM evaluations LIMIT 1").fetchone()[0]
        db.execute("UPDATE evaluations SET record = replace(record, '\"completed\"', '\"band_left\"') WHERE key = ?",
                   (key,))
    again = Constructed(box, np.full(box.dimension, 0.3))
    _, ev = _search(tmp_path, box, again, population=5, generations=0)
    assert again.calls == 1 and ev.store.damaged == 1


# --------------------------------------------------------------------------- validation

BOUNDS = [
    # (key under [study], just inside, just outside, words of the domain in the message)
    ("seed", 0, -1, "an integer in [0,"),
    ("normal_k", 1e-9, 0.0, "finite and > 0"),
    ("quick_t_final", 1e-6, 0.0, "finite and > 0"),
    ("workers", 1, 0, "an integer in [1, 256]"),
    ("workers", 256, 257, "an integer in [1, 256]"),
    ("chunk_size", 1, 0, "an integer in [1,"),
    ("retries", 100, 101, "an integer in [0, 100]"),
    ("comparison_samples", 1, 0, "an integer in [1,"),
    ("comparison_samples", 100_000, 100_001, "an integer in [1, 100,000]"),
    ("comparison_margin_every", 1, 0, "an integer in [1,"),
    ("search.population", 5, 4, "an integer in [5, 10,000]"),
    ("search.population", 10_000, 10_001, "an integer in [5, 10,000]"),
    ("search.generations", 0, -1, "an integer in [0, 10,000]"),
    ("search.recombination", 1.0, 1.01, "finite and >= 0 and <= 1"),
    ("search.recombination", 0.0, -0.01, "finite and >= 0 and <= 1"),
    ("search.mutation_hi", 2.0, 2.01, "finite and >= 0 and <= 2"),
    ("margin_search.quick_population", 5, 4, "an integer in [5, 10,000]"),
    ("scale.max", 1.0, 0.99, "finite and >= 1 and <= 1000"),
    ("scale.max", 1000.0, 1000.5, "finite and >= 1 and <= 1000"),
    ("scale.steps", 50, 51, "an integer in [0, 50]"),
    ("scale.entries", "all", "some", "one of 'plant', 'all'"),
    ("engine", "interconnect", "fast", "one of"),
]


def _with(key: str, value):
    study = copy.deepcopy(SMALL)
    *heads, last = key.split(".")
    node = study
    for h in heads:
        node = node.setdefault(h, {})
    node[last] = value
    return study


@pytest.mark.parametrize("key,inside,outside,domain", BOUNDS, ids=[f"{b[0]}={b[2]}" for b in BOUNDS])
def test_each_bound_accepts_just_inside_and_names_key_value_and_domain_just_outside(tmp_path, key, inside,
                                                                                      outside, domain):
    (tmp_path / "monte_carlo.toml").write_bytes((REPO / "studies" / "monte_carlo.toml").read_bytes())
    ok = wc.load({"study": _with(key, inside)}, "wc.toml", directory=tmp_path)
    node = ok.settings
    for part in key.split("."):
        node = getattr(node, part)
    assert node == inside
    with pytest.raises(ParameterError) as exc:
        wc.load({"study": _with(key, outside)}, "wc.toml", directory=tmp_path)
    text = str(exc.value)
    assert text.startswith("wc.toml: ") and f"study.{key}" in text and domain in text, text
    assert repr(outside) in text or str(outside) in text, text


def test_mutation_bounds_must_be_ordered_and_the_message_names_both():
    with pytest.raises(ParameterError, match=r"study.search.mutation_lo must be <= study.search.mutation_hi"):
        wc.load({"study": _with("search.mutation_lo", 1.5)}, "wc.toml", directory=REPO / "studies")


def test_unknown_keys_and_a_bad_monte_carlo_file_are_named(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key 'study.search.popsize'"):
        wc.load({"study": _with("search.popsize", 5)}, "wc.toml", directory=REPO / "studies")
    with pytest.raises(ConfigError, match=r"unknown key 'base'"):
        wc.load({"study": SMALL, "base": {}}, "wc.toml", directory=REPO / "studies")
    with pytest.raises(ConfigError, match=r"study.monte_carlo = 'nope.toml': no such file"):
        wc.load({"study": _with("monte_carlo", "nope.toml")}, "wc.toml", directory=REPO / "studies")
    with pytest.raises(ConfigError, match=r"must be a monte_carlo study file; its study.kind is 'margins'"):
        wc.load({"study": _with("monte_carlo", "margins.toml")}, "wc.toml", directory=REPO / "studies")
    (tmp_path / "mc.toml").write_text('[study]\nkind = "monte_carlo"\nsamples = 0\n[distributions]\n'
                                      'plant.eta_decay = { dist = "uniform", lo = 1, hi = 5 }\n')
    with pytest.raises(ParameterError, match=r"study.monte_carlo = 'mc.toml': mc.toml: study.samples must be"):
        wc.load({"study": _with("monte_carlo", "mc.toml")}, "wc.toml", directory=tmp_path)


def test_the_shipped_study_file_loads_with_its_monte_carlo_set():
    module, cfg, _ = load_study(REPO / "studies" / "worst_case.toml")
    assert module is wc and cfg.monte_carlo.source == "monte_carlo.toml"
    assert Box(cfg.monte_carlo.distributions, cfg.settings.normal_k).dimension == 43


# --------------------------------------------------------------------------- the study


@pytest.fixture(scope="module")
def threads_client():
    """An in-process cluster of ONE thread worker: two margin analyses in threads of one process race on the
    process-wide warning filters (python-control's trim warning then surfaces as a margin status "error" in
    one of them), so the threaded tests run them one at a time; the study's default cluster is processes."""
    from kkv_analysis.montecarlo.runner import dask_client

    with dask_client(workers=1, processes=False) as client:
        yield client


def test_small_study_end_to_end_writes_json_and_pdf_and_resumes_from_its_stores(tmp_path, threads_client):
    cfg = config()
    res = wc.run(cfg, quick=False, output_dir=tmp_path, client=threads_client)
    names = [o.name for o in res.objectives]
    assert names == ["band_distance", "tracking_error", "disk_margin"]
    for o in res.objectives:
        assert o.resimulation_agrees, o  # the worst case re-simulated from its parameters gives the same value
        assert o.worst_value is not None and o.monte_carlo_worst_value is not None
        assert o.at_least_as_bad is True and o.worse_by >= 0  # started from the worst sample: at least as bad
        assert len(o.convergence) == o.evaluations
        assert o.value_with_nominal_initial is not None  # the same plant from the nominal initial state
    assert res.objective("band_distance").evaluations == 6 * 3
    assert res.objective("disk_margin").evaluations == 5
    assert res.objective("disk_margin").monte_carlo_samples == 2  # samples 0 and 3 of 6 have margins
    assert res.scale is not None and res.scale.steps[0].scale == 0.0
    assert res.run_info.new_evaluations > 0 and res.run_info.comparison_new == 6
    # the JSON: objectives with the worst value, its unit, the Monte Carlo worst, the parameters, the evaluations
    data = result_to_json(res)
    first = data["objectives"][0]
    assert {"worst_value", "unit", "monte_carlo_worst_value", "parameters", "evaluations"} <= set(first)
    assert first["unit"] == "deg" and "plant.inertia_scale[0]" in first["parameters"]
    # the PDF, from the result and again from the JSON
    from kkv_analysis.report import write_json

    write_json(tmp_path / "worst_case.json", data)
    pdf = wc.render(res, tmp_path / "worst_case.pdf")
    text = pypdf.PdfReader(pdf).pages[0].extract_text()
    assert "Bottom line" in text and "Search against sampling" in text
    back = load_result(tmp_path / "worst_case.json")
    assert result_to_json(back) == data
    assert wc.render(back, tmp_path / "again.pdf").read_bytes() == pdf.read_bytes()
    # resume: a second run finds every evaluation and every comparison sample in the stores
    again = wc.run(cfg, quick=False, output_dir=tmp_path, client=threads_client)
    assert again.run_info.new_evaluations == 0 and again.run_info.comparison_new == 0
    assert again.run_info.stored_evaluations == res.run_info.new_evaluations
    assert result_to_json(again) == data


def test_without_the_comparison_start_the_search_and_sampling_are_independent(tmp_path, threads_client):
    cfg = config({"start_from_comparison": False, "scale": {"enabled": False}, "comparison_samples": 3,
                  "search": {"population": 5, "generations": 1}})
    res = wc.run(cfg, output_dir=tmp_path, client=threads_client)
    assert res.scale is None and not res.study.start_from_comparison
    for o in res.objectives:
        assert o.at_least_as_bad == (o.worse_by >= 0)
        assert o.worse_by == pytest.approx(o.worst_value - o.monte_carlo_worst_value if o.sense == "max"
                                           else o.monte_carlo_worst_value - o.worst_value)


@pytest.mark.slow
def test_shipped_quick_study_through_the_cli(tmp_path):
    from kkv_analysis.cli import main

    assert main(["run", str(REPO / "studies" / "worst_case.toml"), "--quick", "--output", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "worst_case-quick.json").read_text())
    assert [o["name"] for o in data["objectives"]] == ["band_distance", "tracking_error", "disk_margin"]
    assert all(o["at_least_as_bad"] for o in data["objectives"])
    assert (tmp_path / "worst_case-quick.pdf").stat().st_size > 10_000
    assert (tmp_path / "worst_case-quick.sqlite").exists() and (tmp_path / "worst_case-quick-mc.sqlite").exists()
    assert dataclasses.is_dataclass(load_result(tmp_path / "worst_case-quick.json"))
