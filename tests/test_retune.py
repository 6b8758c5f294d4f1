"""Retune study: the design space, NSGA-II against a fixed random sample on constructed objectives with known
optima, the evaluation units with the store and resume, the scoring (criteria, constraints), validation messages,
and a small study end to end (JSON + PDF, resumed from its store).

The search tests score constructed objectives in-process (no simulation), so they run in about a second; the
study test uses one working condition, the nominal trim only, a 2 s horizon and an in-process (threads) cluster.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pypdf
import pytest

from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.montecarlo.design import (
    DesignEvaluator,
    DesignSpace,
    Gain,
    UnitSpec,
    design_key,
    nsga2,
)
from kkv_analysis.montecarlo.margins import MarginPlan
from kkv_analysis.montecarlo.search import EvaluationStore
from kkv_analysis.report.typed import result_to_json
from kkv_analysis.scenario import Scenario
from kkv_analysis.studies import load_result, load_study
from kkv_analysis.studies.retune import study as rt
from kkv_analysis.studies.retune.rerun import with_gains

REPO = Path(__file__).resolve().parents[1]
SHIPPED = tomllib.loads((REPO / "studies" / "retune.toml").read_text())


# --------------------------------------------------------------------------- the design space


def test_gains_map_the_unit_cube_linearly_or_logarithmically_and_back():
    space = DesignSpace((Gain("observer.k_d", 0.01, 100.0, log=True), Gain("controller.k_xi", 1.0, 41.0)))
    v = space.values([0.5, 0.25])
    assert v["observer.k_d"] == pytest.approx(1.0) and v["controller.k_xi"] == pytest.approx(11.0)
    assert space.unit_point(v) == pytest.approx([0.5, 0.25])
    assert space.unit_point({"observer.k_d": 200.0, "controller.k_xi": 5.0}) is None  # outside the bounds
    assert space.values([1.5, -1.0]) == {"observer.k_d": pytest.approx(100.0), "controller.k_xi": 1.0}  # clipped
    with pytest.raises(ValueError, match="log-scale gain needs lo > 0"):
        Gain("observer.k_d", 0.0, 1.0, log=True)
    with pytest.raises(ConfigError, match="distinct"):
        DesignSpace((Gain("observer.k_d", 1, 2), Gain("observer.k_d", 1, 3)))
    # the key is the values written exactly: the same design whatever space produced it
    assert design_key({"a.b": 0.1}) == design_key({"a.b": 0.1}) != design_key({"a.b": 0.1 + 1e-16 * 2})


# --------------------------------------------------------------------------- NSGA-II on known optima


def _zdt1(Q: np.ndarray) -> np.ndarray:
    """ZDT1: f1 = q0, f2 = g (1 - sqrt(q0 / g)), g = 1 + 9 mean(q1..); the Pareto front is g = 1 (q1.. = 0)."""
    g = 1.0 + 9.0 * Q[:, 1:].mean(axis=1)
    return np.column_stack([Q[:, 0], g * (1.0 - np.sqrt(Q[:, 0] / g))])


def _nondominated(F: np.ndarray) -> np.ndarray:
    return F[[i for i, f in enumerate(F) if not any(np.all(o <= f) and np.any(o < f) for o in F)]]


@pytest.mark.parametrize("case", range(5))
def test_nsga2_front_beats_a_random_sample_of_the_same_budget_on_zdt1(case):
    """64 designs (8 x 8 generations) in 4 dimensions: the hypervolume of NSGA-II's front exceeds that of the
    same number of fixed random designs, and its best f2 at small f1 approaches the known front."""
    from pymoo.indicators.hv import HV

    out = nsga2(lambda Q: (_zdt1(Q), -np.ones((len(Q), 1))), 4, n_obj=2, n_constr=1, population=8,
                generations=7, seed=case)
    n = len(out.X)
    assert 8 < n <= 64 and out.F.shape == (n, 2) and out.generation[0] == 0 and out.generation[-1] == 7
    hv = HV(ref_point=np.array([1.1, 11.0]))
    random = np.random.default_rng(2024 + case).random((n, 4))
    assert hv(_nondominated(out.F)) > hv(_nondominated(_zdt1(random))), case
    # the search moved towards the front g = 1: its designs' mean of q1.. fell below the random sample's
    assert out.X[-8:, 1:].mean() < 0.7 * random[:, 1:].mean()


@pytest.mark.parametrize("case", range(5))
def test_nsga2_respects_a_constraint_and_approaches_the_constrained_optimum(case):
    """Distance to q* = (0.2, 0.6, 0.4) under q0 >= 0.3: the constrained optimum is (0.3, 0.6, 0.4) (distance^2
    0.01). NSGA-II's best feasible design is nearer than the best feasible of a random sample of the same size."""
    q_star = np.array([0.2, 0.6, 0.4])

    def score(Q):
        d = np.sum((Q - q_star) ** 2, axis=1)
        return np.column_stack([d, d + 0.1 * Q[:, 1]]), (0.3 - Q[:, 0])[:, None]

    out = nsga2(score, 3, n_obj=2, n_constr=1, population=8, generations=7, seed=case)
    feasible = out.G[:, 0] <= 0
    best = out.X[feasible][np.argmin(out.F[feasible, 0])]
    random = np.random.default_rng(7 + case).random((len(out.X), 3))
    random = random[random[:, 0] >= 0.3]
    assert np.min(out.F[feasible, 0]) < np.min(np.sum((random - q_star) ** 2, axis=1))
    assert np.linalg.norm(best - np.array([0.3, 0.6, 0.4])) < 0.2 and best[0] >= 0.3
    assert all(i in range(len(out.X)) and out.G[i, 0] <= 0 for i in out.front)  # the front is feasible


def test_nsga2_starts_from_the_given_points_and_is_seeded():
    start = np.array([0.123, 0.456])
    a = nsga2(lambda Q: (_zdt1(Q), -np.ones((len(Q), 1))), 2, n_obj=2, n_constr=1, population=4, generations=2,
              seed=3, start_points=[start])
    b = nsga2(lambda Q: (_zdt1(Q), -np.ones((len(Q), 1))), 2, n_obj=2, n_constr=1, population=4, generations=2,
              seed=3, start_points=[start])
    assert np.array_equal(a.X[0], start) and np.array_equal(a.X, b.X)
    with pytest.raises(ValueError, match="population must be >= 2"):
        nsga2(lambda Q: (Q, Q), 2, n_obj=2, n_constr=1, population=1, generations=0, seed=0)


# --------------------------------------------------------------------------- units and the store


class Counting:
    """A submitter that makes records without simulating: a 'sim' record's error is the design's k_d."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, chunks):
        out = []
        for chunk in chunks:
            recs = []
            for spec, key, values in chunk:
                self.calls += 1
                recs.append({"key": key, "unit": spec.store_kind, "outcome": "completed",
                             "max_error_after_transient_deg": values["observer.k_d"]})
            out.append(recs)
        return out


def _units() -> list[UnitSpec]:
    base = Scenario(t_final=1.0)
    plan = MarginPlan(reference_deg=(10.0, 10.0, 0.0), disturbance="constant", frequency_points=11, every=1)
    return [UnitSpec("sim", "C1", base), UnitSpec("sim", "C2", base), UnitSpec("margins", "nominal", base, plan=plan)]


def test_the_evaluator_stores_every_unit_and_a_rerun_finds_them_all(tmp_path):
    designs = [{"observer.k_d": 0.1 * k} for k in range(1, 5)]
    first = Counting()
    with EvaluationStore(tmp_path / "r.sqlite", "test") as store:
        ev = DesignEvaluator(_units(), store, first, chunk_size=2)
        recs = ev.evaluate(designs + designs[:1])  # a design asked twice is computed once
    assert first.calls == 4 * 3 and ev.new == 12 and ev.found == 0
    assert recs[4]["C1"]["max_error_after_transient_deg"] == pytest.approx(0.1)
    assert set(recs[0]) == {"C1", "C2", "nominal"}
    again = Counting()
    with EvaluationStore(tmp_path / "r.sqlite", "test") as store:
        ev2 = DesignEvaluator(_units(), store, again)
        assert ev2.evaluate(designs) == recs[:4]
    assert again.calls == 0 and ev2.new == 0 and ev2.found == 12
    with pytest.raises(ConfigError, match="different configuration"):
        EvaluationStore(tmp_path / "r.sqlite", "other")
    with pytest.raises(ConfigError, match="distinct names"):
        DesignEvaluator(_units() + _units()[:1], None, again)


def test_an_interrupted_batch_keeps_the_chunks_it_finished(tmp_path):
    def interrupted(chunks):
        yield from Counting()(chunks[:2])
        raise KeyboardInterrupt

    designs = [{"observer.k_d": 0.1 * k} for k in range(1, 4)]
    with EvaluationStore(tmp_path / "r.sqlite", "test") as store:
        with pytest.raises(KeyboardInterrupt):
            DesignEvaluator(_units(), store, interrupted, chunk_size=2).evaluate(designs)
        assert len(store) == 4  # two chunks of two units were stored before the interrupt
    again = Counting()
    with EvaluationStore(tmp_path / "r.sqlite", "test") as store:
        ev = DesignEvaluator(_units(), store, again, chunk_size=2)
        ev.evaluate(designs)
    assert again.calls == 9 - 4 and ev.found == 4


def test_a_search_through_the_evaluator_resumes_from_the_store(tmp_path):
    """The same seeded search twice: the second computes nothing; a longer one computes only its new generations."""
    space = DesignSpace((Gain("observer.k_d", 0.01, 1.0, log=True), Gain("observer.k_p1", 0.01, 1.0, log=True)))

    def search(fn, generations):
        with EvaluationStore(tmp_path / "s.sqlite", "test") as store:
            ev = DesignEvaluator(_units()[:1], store, fn)

            def score(Q):
                recs = ev.evaluate([space.values(q) for q in Q])
                e = np.array([r["C1"]["max_error_after_transient_deg"] for r in recs])
                return np.column_stack([e, -e * Q[:, 1]]), -np.ones((len(Q), 1))

            return nsga2(score, 2, n_obj=2, n_constr=1, population=4, generations=generations, seed=5), ev

    one, two, three = Counting(), Counting(), Counting()
    a, _ = search(one, 2)
    b, ev = search(two, 2)
    assert one.calls == len(a.X) and two.calls == 0 and ev.new == 0 and np.array_equal(a.X, b.X)
    c, _ = search(three, 3)
    assert 0 < three.calls <= 4 and np.array_equal(c.X[:len(a.X)], a.X)


# --------------------------------------------------------------------------- scoring


@pytest.fixture(scope="module")
def shipped():
    _, cfg, _ = load_study(REPO / "studies" / "retune.toml")
    return cfg


def _margin_rec(status="stable", **worst):
    from kkv_analysis.linear.operating_point import WORST_KEYS

    good = {"gain_margin_db": 10.0, "phase_margin_deg": 60.0, "delay_margin_s": 0.01, "disk_alpha": 0.7}
    from kkv_analysis.linear.criteria import THRESHOLD_OF

    m = {"status": status, "diagnosis": "" if status == "stable" else "pole at +0.1",
         **{k: (good[THRESHOLD_OF[k]] if status == "stable" else None) for k in WORST_KEYS}}
    m.update(worst)
    return {"outcome": "analysed", "message": "", "margins": m}


def _sim_rec(err=0.01, outcome="completed", band=False):
    return {"outcome": outcome, "band_violation": band, "max_error_after_transient_deg": err, "t_end_s": 2.0,
            "band_distance_deg": 0.5}


def test_scoring_counts_criteria_and_keeps_the_three_constraints_apart(shipped):
    units = rt.units(shipped, quick=True)
    sims = [u for u in units if u.kind == "sim"]
    points = [u for u in units if u.kind == "margins"]
    assert len(sims) == 3 and len(points) == 5 and points[0].plan.reference_deg == (10.0, 10.0, 0.0)
    ref = {u.name: 0.02 for u in sims}
    good = {**{u.name: _sim_rec() for u in sims}, **{u.name: _margin_rec() for u in points}}
    d, pts, F, G = rt.score_design(shipped, units, good, ref, index=1, generation=0, gains={"observer.k_d": 1.0})
    assert d.feasible and d.criteria_met == d.criteria_total == 55 and G.tolist() == [0.0, 0.0, pytest.approx(-0.667,
                                                                                                          abs=1e-3)]
    assert F[0] == -0.7 and F[1] == pytest.approx(0.01) and d.disk_alpha_io_worst == 0.7
    # one point below the phase threshold by a third: its shortfall (1 - 30/45) is the margin violation
    low = dict(good, **{points[2].name: _margin_rec(phase_margin_deg_input=30.0)})
    d, _, _, G = rt.score_design(shipped, units, low, ref, index=2, generation=0, gains={})
    assert d.criteria_met == 54 and G[0] == pytest.approx(1 / 3) and not d.margins_met and not d.feasible
    # an unstable point: every one of its criteria fails (violation 11) and its alpha is 0
    bad = dict(good, **{points[1].name: _margin_rec("unstable")})
    d, pts, F, G = rt.score_design(shipped, units, bad, ref, index=3, generation=0, gains={})
    assert d.unstable_points == 1 and G[0] == 11.0 and F[0] == 0.0 and pts[1].criteria_met == 0
    # the band left on one condition, and an error beyond 1.5 x the paper's on another: the two constraints
    worse = dict(good, **{sims[0].name: _sim_rec(outcome="band_left", band=True),
                          sims[1].name: _sim_rec(err=0.031)})
    d, _, _, G = rt.score_design(shipped, units, worse, ref, index=4, generation=0, gains={})
    assert not d.band_kept and G[1] > 0 and not d.tracking_ok and G[2] == pytest.approx(0.031 / 0.03 - 1)
    assert d.margins_met and not d.feasible


def test_front_and_best_compromise_follow_their_rules(shipped):
    def design(i, alpha, err, met, ok=True, feasible=False):
        return rt.Design(index=i, generation=0, gains={}, criteria_met=met, criteria_total=55,
                         margin_shortfall=55 - met, disk_alpha_io_nominal=alpha, disk_alpha_io_worst=alpha,
                         reduced_margins={}, unstable_points=0, conditions=(), max_error_after_transient_deg=err,
                         band_kept=ok, tracking_ok=ok, margins_met=feasible, feasible=feasible, on_front=False)

    ds = [design(0, 0.04, 0.02, 6), design(1, 0.2, 0.01, 20), design(2, 0.3, 0.015, 30), design(3, 0.25, 0.02, 40),
          design(4, 0.9, 0.001, 55, ok=False)]
    assert rt.pareto_front(ds) == [1, 2]  # 0 and 3 dominated; 4 breaks the band or tracking constraint
    assert rt.best_compromise(ds) == 3  # the most criteria among those keeping band and tracking
    ds.append(design(5, 0.6, 0.03, 55, feasible=True))
    assert rt.best_compromise(ds) == 5


# --------------------------------------------------------------------------- validation


def _bad(mutate):
    m = copy.deepcopy(SHIPPED)
    mutate(m)
    return m


BAD = [
    (lambda m: m["gains"][0].update(parameter="observer.nope"), ConfigError,
     ["gains[0].parameter = 'observer.nope'", "unknown parameter", "observer has: "]),
    (lambda m: m["gains"][0].update(parameter="plant.inertia_scale"), ConfigError,
     ["gains[0].parameter = 'plant.inertia_scale'", "shape (3,)", "a gain must be a scalar"]),
    (lambda m: m["gains"][0].update(parameter="controller.model"), ConfigError,
     ["gains[0].parameter = 'controller.model'", "choice-valued"]),
    (lambda m: m["gains"][0].update(lo=5.0, hi=1.0), ParameterError, ["gains[0].lo must be < hi (= 1)", "got 5"]),
    (lambda m: m["gains"][0].update(lo=0.0), ParameterError, ["gains[0].lo must be > 0 on a log scale", "got 0"]),
    (lambda m: m["gains"][0].update(lo=-1.0, scale="linear"), ParameterError,
     ["gains[0].lo must lie in the domain of observer.k_d", "[0, inf]", "[1/s]", "got -1.0"]),
    (lambda m: m["gains"][4].update(lo=0.0, scale="linear"), ParameterError,
     ["gains[4].lo must lie in the domain of controller.k_xi", "(0, inf]", "got 0.0"]),
    (lambda m: m["gains"][0].update(lo=0.2), ParameterError,
     ["gains[0] (observer.k_d): the paper's value 0.1", "[lo, hi] = [0.2, 50]"]),
    (lambda m: m["gains"][0].update(scale="cubic"), ParameterError,
     ["gains[0].scale must be one of 'log', 'linear'", "'cubic'"]),
    (lambda m: m["gains"][0].update(extra=1), ConfigError, ["unknown key 'gains[0].extra'"]),
    (lambda m: m["gains"][0].pop("hi"), ConfigError, ["gains[0].hi"]),
    (lambda m: m["gains"].append(dict(m["gains"][0])), ConfigError, ["'observer.k_d' is given twice"]),
    (lambda m: m.update(gains=[]), ConfigError, ["'gains' must be a non-empty array of tables", "got []"]),
    (lambda m: m.pop("gains"), ConfigError, ["missing required array of tables 'gains'"]),
    (lambda m: m.update(base={}), ConfigError, ["unknown key 'base'"]),
    (lambda m: m["study"].update(envelope_map="nope"), ConfigError,
     ["study.envelope_map = 'nope'", "no such [[maps]] entry", "'attitude envelope'"]),
    (lambda m: m["study"].update(envelope_map="observer and inner-loop gains"), ConfigError,
     ["sweeps observer.k_d x controller.k_omega", "must sweep the trim attitude"]),
    (lambda m: m["study"].update(tracking_factor=0.5), ParameterError,
     ["study.tracking_factor must be finite and >= 1 and <= 1000", "got 0.5"]),
    (lambda m: m["study"]["search"].update(population=1), ParameterError,
     ["study.search.population must be an integer in [2, 10,000]", "got 1"]),
    (lambda m: m["study"]["search"].update(generations=-1), ParameterError,
     ["study.search.generations must be an integer in [0, 10,000]", "got -1"]),
    (lambda m: m["study"].update(workers=0), ParameterError, ["study.workers must be an integer in [1, 256]", "got 0"]),
    (lambda m: m["study"].update(margins="monte_carlo.toml"), ConfigError,
     ["study.margins = 'monte_carlo.toml' must be a margins study file", "'monte_carlo'"]),
    (lambda m: m["study"].update(paper="nope.toml"), ConfigError, ["study.paper = 'nope.toml'", "no such file"]),
    (lambda m: m["study"]["rerun"].update(monte_carlo="nope.toml"), ConfigError,
     ["study.rerun.monte_carlo = 'nope.toml'", "no such file"]),
    (lambda m: m["study"]["rerun"].update(quick="yes"), ParameterError, ["study.rerun.quick", "'yes'"]),
]


@pytest.mark.parametrize("mutate,exc,needles", BAD, ids=[" ".join(b[2][:1]) for b in BAD])
def test_bad_study_files_are_named_errors(mutate, exc, needles):
    with pytest.raises(exc) as info:
        rt.load(_bad(mutate), "r.toml", directory=REPO / "studies")
    text = str(info.value)
    assert text.startswith("r.toml: "), text
    for needle in needles:
        assert needle in text, (needle, text)


def test_the_shipped_study_file_loads_with_its_margins_and_paper_files(shipped):
    assert shipped.paper_gains == {"observer.k_d": 0.1, "observer.k_p1": 0.1, "observer.k_p2": 0.1,
                                   "observer.sign_smoothing": 0.001, "controller.k_xi": 5.0,
                                   "controller.k_omega": 20.0, "controller.k_3": 30.0}
    assert len(shipped.envelope) == 30 and len(shipped.quick_envelope) == 4
    assert shipped.margins.thresholds == {"gain_margin_db": 6.0, "phase_margin_deg": 45.0, "disk_alpha": 0.5,
                                          "delay_margin_s": 0.005}
    assert len(rt.units(shipped)) == 3 + 31  # C1-C3 and the nominal point with the 30 envelope points
    assert rt.store_names(shipped) == ["retune.sqlite", "retune-quick.sqlite"]


def test_with_gains_merges_into_a_study_files_base_only():
    m = {"study": {"kind": "x"}, "base": {"observer": {"k_p1": 0.3}, "t_final": 3.0}}
    out = with_gains(m, {"observer.k_d": 2.0, "controller.k_3": 10.0})
    assert out["base"] == {"observer": {"k_p1": 0.3, "k_d": 2.0}, "controller": {"k_3": 10.0}, "t_final": 3.0}
    assert m["base"] == {"observer": {"k_p1": 0.3}, "t_final": 3.0}  # the original is untouched


# --------------------------------------------------------------------------- the study


@pytest.fixture(scope="module")
def threads_client():
    """One thread worker: two margin analyses in threads of one process race on the warning filters (as in the
    worst-case tests); the study's default cluster is processes."""
    from kkv_analysis.montecarlo.runner import dask_client

    with dask_client(workers=1, processes=False) as client:
        yield client


def _small(cfg: rt.RetuneConfig) -> rt.RetuneConfig:
    """The shipped study cut down: condition C1 only, the nominal trim only, 2 x 2 designs, no re-runs."""
    s = cfg.settings
    settings = dataclasses.replace(s, search=dataclasses.replace(s.search, quick_population=2, quick_generations=1),
                                   rerun=dataclasses.replace(s.rerun, enabled=False))
    paper = dataclasses.replace(cfg.paper, runs=cfg.paper.runs[:1])
    return dataclasses.replace(cfg, settings=settings, paper=paper, quick_envelope=())


def test_small_study_end_to_end_writes_json_and_pdf_and_resumes_from_its_store(shipped, tmp_path, threads_client):
    cfg = _small(shipped)
    res = rt.run(cfg, quick=True, output_dir=tmp_path, client=threads_client)
    assert 2 < len(res.designs) <= 4 and res.paper == 0
    p = res.design(0)
    assert p.gains == shipped.paper_gains and p.criteria_total == 11 and p.tracking_ok  # the reference itself
    assert p.conditions[0].name.startswith("C1") and p.conditions[0].band_kept
    assert p.disk_alpha_io_worst == pytest.approx(0.042, abs=0.01)  # the margins study's nominal alpha
    assert p.criteria_met < 11  # the paper's gains fail criteria at the nominal point (the margins study)
    assert res.best is not None and res.design(res.best).criteria_met >= p.criteria_met
    assert all(res.design(i).on_front for i in res.front)
    assert res.all_met == any(d.feasible for d in res.designs)
    assert {b.key for b in res.binding} >= {"disk_alpha_input_output", "phase_margin_deg_input"}
    assert res.run_info.new_units > 0 and res.run_info.design_cpu_s_mean > 0
    # the JSON: designs with gains, criteria met of the total, disk margins, tracking, band kept
    data = result_to_json(res)
    first = data["designs"][0]
    assert {"gains", "criteria_met", "criteria_total", "disk_alpha_io_worst", "disk_alpha_io_nominal", "conditions",
            "band_kept"} <= set(first)
    assert {"max_error_after_transient_deg", "band_distance_deg"} <= set(first["conditions"][0])
    assert {"front", "best", "binding", "all_met"} <= set(data)
    from kkv_analysis.report import write_json

    write_json(tmp_path / "retune.json", data)
    pdf = rt.render(res, tmp_path / "retune.pdf")
    text = pypdf.PdfReader(pdf).pages[0].extract_text()
    assert "Bottom line" in text and "paper's gains" in text and "retuned" in text
    back = load_result(tmp_path / "retune.json")
    assert result_to_json(back) == data
    assert rt.render(back, tmp_path / "again.pdf").read_bytes() == pdf.read_bytes()
    # resume: every unit is in the store
    again = rt.run(cfg, quick=True, output_dir=tmp_path, client=threads_client)
    assert again.run_info.new_units == 0 and again.run_info.stored_units == res.run_info.new_units
    assert result_to_json(again) == data


@pytest.mark.slow
def test_shipped_quick_study_through_the_cli(tmp_path):
    from kkv_analysis.cli import main

    assert main(["run", str(REPO / "studies" / "retune.toml"), "--quick", "--output", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "retune-quick.json").read_text())
    assert len(data["designs"]) >= 4 and data["designs"][0]["criteria_total"] == 55
    assert {r["study"] for r in data["rerun"]} == {"paper study", "method comparison", "Monte Carlo", "worst case",
                                                   "proof audit"}
    assert (tmp_path / "retune-quick.pdf").stat().st_size > 10_000
    assert (tmp_path / "retune-quick.sqlite").exists()
    assert math.isfinite(data["designs"][0]["disk_alpha_io_worst"])
    assert dataclasses.is_dataclass(load_result(tmp_path / "retune-quick.json"))
