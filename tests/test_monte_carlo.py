"""Monte Carlo study: sampling, validation, dask runner, store/resume, failures, report.

Short horizons (0.1-0.3 s) and the interconnect engine keep the file fast; a
threads-based LocalCluster serves most tests, processes are used for the
worker-death test and the CLI run (the study's default cluster).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pypdf
import pytest

from kkv_analysis.cli import main
from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.montecarlo import analysis
from kkv_analysis.montecarlo.runner import dask_client, run_pending, scheduler_address
from kkv_analysis.montecarlo.sampling import flatten_values, sample_values
from kkv_analysis.montecarlo.store import SampleStore, fingerprint
from kkv_analysis.montecarlo.task import run_chunk, run_sample
from kkv_analysis.report.jsonio import to_jsonable
from kkv_analysis.studies import load_result, load_study
from kkv_analysis.studies.monte_carlo import study as mc
from kkv_analysis.studies.common import csv_cell
from tests.test_monte_carlo_report import check_clean

REPO = Path(__file__).resolve().parents[1]
STUDY = REPO / "studies" / "monte_carlo.toml"

BASE_MAPPING = {
    "study": {"kind": "monte_carlo", "seed": 7, "samples": 6, "engine": "interconnect", "chunk_size": 2, "workers": 2},
    "base": {"t_final": 0.15, "solver": {"output_dt": 0.01}},
    "distributions": {
        "plant": {
            "inertia_scale": {"dist": "uniform", "lo": 0.8, "hi": 1.2},
            "delta_G": {"dist": "uniform", "lo": -0.05, "hi": 0.05, "mode": "add"},
        },
        "plant.disturbance_scale": {"dist": "uniform", "lo": 0.0, "hi": 3.0},
        "initial.xi_deg": {"dist": "normal", "mean": 0.0, "std": 0.4, "lo": -0.8, "hi": 0.8, "mode": "add"},
    },
}


def make_config(changes: dict | None = None, study: dict | None = None, source: str = "mc_test.toml"):
    m = copy.deepcopy(BASE_MAPPING)
    if study:
        m["study"].update(study)
    if changes is not None:
        m["distributions"] = changes
    return mc.load(m, source)


@pytest.fixture(scope="module")
def threads_client():
    """One in-process cluster (2 workers x 1 thread) shared by the tests of this file."""
    with dask_client(workers=2, processes=False) as client:
        yield client


# --------------------------------------------------------------------------
# sampling


def test_sampling_is_reproducible_sample_by_sample():
    cfg = make_config()
    d = cfg.distributions
    a = [flatten_values(sample_values(d, 7, i)) for i in range(5)]
    b = [flatten_values(sample_values(d, 7, i)) for i in reversed(range(5))][::-1]
    assert a == b  # order of evaluation does not matter
    assert a[0] != a[1]  # samples differ
    assert flatten_values(sample_values(d, 8, 0)) != a[0]  # the seed matters
    # a parameter's value does not depend on which other parameters are sampled
    only_one = tuple(x for x in d if x.path == "plant.inertia_scale")
    alone = flatten_values(sample_values(only_one, 7, 3))
    assert all(a[3][k] == v for k, v in alone.items())
    # domains and modes
    many = [sample_values(d, 7, i) for i in range(200)]
    scale = np.array([m["plant.inertia_scale"] for m in many])
    assert scale.shape == (200, 3) and scale.min() >= 0.8 and scale.max() <= 1.2
    xi = np.array([m["initial.xi_deg"] for m in many])
    nominal = np.asarray(cfg.base.initial.xi_deg)
    assert np.all(np.abs(xi - nominal) <= 0.8 + 1e-12)  # truncated normal, added to the nominal
    assert abs(np.std(xi - nominal) - 0.4) < 0.1  # truncation at 2 sigma shrinks the std a little
    dG = np.array([m["plant.delta_G"] for m in many])
    assert dG.shape == (200, 3, 3) and np.abs(dG).max() <= 0.05


def test_shared_draw_is_one_draw_for_all_elements():
    cfg = make_config({"plant.inertia_scale": {"dist": "uniform", "lo": [0.5, 1.0, 2.0], "hi": [1.5, 2.0, 4.0], "shared": True}})
    for i in range(10):
        v = sample_values(cfg.distributions, 1, i)["plant.inertia_scale"]
        q = (v - np.array([0.5, 1.0, 2.0])) / np.array([1.0, 1.0, 2.0])
        assert np.allclose(q, q[0])


def test_sampled_values_reach_the_scenario():
    cfg = make_config()
    task = mc.sample_task(cfg)
    rec = run_sample(task, 2)
    values = sample_values(cfg.distributions, 7, 2)
    assert rec["outcome"] == "completed"
    assert rec["params"] == flatten_values(values)
    from kkv_analysis.montecarlo.sampling import scenario_for_sample

    s = scenario_for_sample(task.base.to_dict(), values, 2)
    assert s.plant.inertia_scale == tuple(values["plant.inertia_scale"].tolist())
    assert np.allclose(s.plant.delta_G, values["plant.delta_G"])


# --------------------------------------------------------------------------
# validation


@pytest.mark.parametrize(
    "dists, err, needles",
    [
        ({"plant.inertia_scal": {"dist": "uniform", "lo": 0, "hi": 1}}, ConfigError,
         ["mc_test.toml", "distributions.plant.inertia_scal", "unknown parameter 'plant.inertia_scal'", "inertia_scale"]),
        ({"plant.inertia_scale": {"dist": "uniform", "low": 0, "hi": 1}}, ConfigError,
         ["mc_test.toml", "unknown key 'distributions.plant.inertia_scale.low'", "lo"]),
        ({"plant.eta_decay": {"dist": "normal", "mean": 3.0, "std": -1.0}}, ParameterError,
         ["mc_test.toml", "distributions.plant.eta_decay.std must be finite and > 0", "-1.0"]),
        ({"plant.eta_decay": {"dist": "uniform", "lo": 5.0, "hi": 1.0}}, ParameterError,
         ["distributions.plant.eta_decay.lo must be <= distributions.plant.eta_decay.hi", "lo = 5", "hi = 1"]),
        ({"plant.inertia_scale": {"dist": "uniform", "lo": [0.8, 0.9], "hi": 1.2}}, ParameterError,
         ["distributions.plant.inertia_scale.lo must have shape (3,)", "[0.8, 0.9]"]),
        ({"plant.eta_decay": {"dist": "beta", "lo": 0, "hi": 1}}, ParameterError,
         ["distributions.plant.eta_decay.dist must be one of 'uniform', 'normal'", "'beta'"]),
        ({"plant.eta_decay": {"dist": "uniform", "hi": 1}}, ConfigError,
         ["missing required key 'distributions.plant.eta_decay.lo'"]),
        ({"plant.eta_decay": {"dist": "uniform", "lo": 0, "hi": 1, "std": 1}}, ConfigError,
         ["'distributions.plant.eta_decay.std' does not apply to dist = 'uniform'"]),
        ({"plant": {"dist_": 1}}, ConfigError, ["distributions.plant.dist_ must be a table"]),
        ({"plant.eta_decay": {"dist": "uniform", "lo": 0, "hi": "x"}}, ParameterError,
         ["distributions.plant.eta_decay.hi must be a number", "'x'"]),
        ({"plant.eta_decay": {"dist": "uniform", "lo": 0, "hi": 1, "mode": "mul"}}, ParameterError,
         ["distributions.plant.eta_decay.mode must be one of 'set', 'add', 'scale'", "'mul'"]),
        ({"plant": {"dist": "uniform", "lo": 0, "hi": 1}}, ConfigError, ["'plant' is a table, not a parameter"]),
        ({"solver.method": {"dist": "uniform", "lo": 0, "hi": 1}}, ConfigError, ["only real-valued parameters"]),
        ({}, ConfigError, ["'distributions' must be a non-empty table"]),
    ],
)
def test_bad_distributions_are_clear_errors(dists, err, needles):
    with pytest.raises(err) as exc:
        make_config(dists)
    for needle in needles:
        assert needle in str(exc.value), (needle, str(exc.value))


@pytest.mark.parametrize(
    "study, err, needle",
    [
        ({"sample": 3}, ConfigError, "mc_test.toml: unknown key 'study.sample'"),
        ({"samples": 0}, ParameterError, "mc_test.toml: study.samples must be an integer in [1, 100,000]; got 0"),
        ({"engine": "fast"}, ParameterError, "study.engine must be one of 'interconnect', 'compiled'; got 'fast'"),
        ({"chunk_size": 1.5}, ParameterError, "study.chunk_size must be an integer in [1, 100,000]; got 1.5"),
    ],
)
def test_bad_study_settings_are_clear_errors(study, err, needle):
    with pytest.raises(err) as exc:
        make_config(study=study)
    assert needle in str(exc.value)


def test_study_file_loads_and_unknown_top_level_key(tmp_path):
    _module, cfg, _raw = load_study(STUDY)
    assert cfg.settings.samples >= 100 and len(cfg.distributions) >= 10
    paths = {d.path for d in cfg.distributions}
    assert {"plant.inertia_scale", "plant.delta_G", "initial.xi_deg", "initial.omega"} <= paths
    bad = tmp_path / "bad.toml"
    bad.write_text(STUDY.read_text() + "\n[extra]\nx = 1\n")
    with pytest.raises(ConfigError, match="bad.toml: unknown key 'extra'"):
        load_study(bad)


# --------------------------------------------------------------------------
# running: determinism, resume, failures, retries


def _strip(samples):
    """Canonical JSON of records: stored ones (dicts) or the typed samples of a result (in the store's form)."""
    return [json.dumps(to_jsonable(r.to_record() if hasattr(r, "to_record") else r), sort_keys=True) for r in samples]


def test_same_samples_whatever_the_workers_and_chunks(threads_client):
    cfg = make_config()
    two = mc.run(cfg, client=threads_client)
    one_cfg = dataclasses.replace(cfg, settings=dataclasses.replace(cfg.settings, workers=1, chunk_size=4))
    one = mc.run(one_cfg, processes=False)  # its own 1-worker cluster, other chunking
    assert [r.index for r in two.samples] == list(range(6))
    assert _strip(two.samples) == _strip(one.samples)
    assert two.run_info.new == 6 and not two.missing


def test_compiled_engine_same_samples_on_two_worker_processes_and_in_this_process():
    # the study's default engine, on process workers (each loads the numba cache):
    # records identical with 2 worker processes / chunk 2 and 1 worker in this process / chunk 3 (one process
    # cluster, not two: the process boundary and the worker count both change between the two runs), and the
    # compiled records agree with the interconnect ones (same outcome; metrics to round-off, see
    # tests/test_engine.py)
    cfg = make_config(study={"engine": "compiled", "samples": 6})
    two = mc.run(cfg, processes=True)
    one_cfg = dataclasses.replace(cfg, settings=dataclasses.replace(cfg.settings, workers=1, chunk_size=3))
    one = mc.run(one_cfg, processes=False)
    assert _strip(two.samples) == _strip(one.samples)
    ref = mc.run(make_config(study={"samples": 6}), processes=False).samples
    for c, r in zip(two.samples, ref):
        assert (c.index, c.outcome) == (r.index, r.outcome)
        assert c.max_error_deg == pytest.approx(r.max_error_deg, rel=1e-9, abs=1e-12)


def test_resume_after_interruption(threads_client, tmp_path):
    cfg = make_config()
    reference = mc.run(cfg, client=threads_client)
    out = tmp_path / "out"
    first = mc.run(cfg, client=threads_client, output_dir=out, stop_after_chunks=1)
    assert first.run_info.stopped_early
    stored = len(first.samples)
    assert 2 <= stored < 6 and len(first.missing) == 6 - stored
    # an interruption from outside (Ctrl-C) between chunks keeps what was committed

    class Interrupt(Exception):
        pass

    def progress(done, total, failed, rate):
        if done > stored:
            raise Interrupt

    with pytest.raises(Interrupt):
        mc.run(cfg, client=threads_client, output_dir=out, progress=progress)
    with SampleStore(mc.store_path(cfg, out), fingerprint(mc.sample_task(cfg).identity())) as store:
        after_interrupt = len(store)
    assert stored < after_interrupt < 6
    final = mc.run(cfg, client=threads_client, output_dir=out)
    assert final.run_info.resumed == after_interrupt and final.run_info.new == 6 - after_interrupt
    assert [r.index for r in final.samples] == list(range(6))  # each exactly once
    assert _strip(final.samples) == _strip(reference.samples)
    assert not final.missing


def test_store_of_another_configuration_is_refused(threads_client, tmp_path):
    cfg = make_config()
    mc.run(cfg, client=threads_client, output_dir=tmp_path)
    other = make_config(study={"seed": 8})
    with pytest.raises(ConfigError) as exc:
        mc.run(other, client=threads_client, output_dir=tmp_path)
    msg = str(exc.value)
    assert "mc_test.sqlite" in msg and "different study configuration" in msg and "delete it" in msg
    # more samples of the same configuration extend the store
    bigger = dataclasses.replace(cfg, settings=dataclasses.replace(cfg.settings, samples=8))
    res = mc.run(bigger, client=threads_client, output_dir=tmp_path)
    assert res.run_info.resumed == 6 and res.run_info.new == 2


def test_failing_samples_are_recorded_with_their_diagnosis(threads_client):
    cfg = make_config(
        {
            "initial.omega": {"dist": "uniform", "lo": 0.0, "hi": 8.0},
            "plant.inertia_scale": {"dist": "uniform", "lo": -0.3, "hi": 1.2, "shared": True},
        },
        study={"samples": 10},
    )
    res = mc.run(cfg, client=threads_client)
    by = {r.outcome for r in res.samples}
    assert {"band_left", "invalid_scenario"} <= by  # this seed gives both
    assert len(res.samples) == 10 and not res.missing
    for r in res.samples:
        if r.outcome == "invalid_scenario":
            assert r.message.startswith(f"sample {r.index}: plant.inertia_scale[0] must be finite and > 0; got -")
            assert r.max_error_deg is None and r.params["plant.inertia_scale[0]"] <= 0
        if r.outcome == "band_left":
            assert r.band_violation and r.band_exit_time_s == r.diagnosis_time_s < cfg.base.t_final
            assert "band_left at t = " in r.message
    counts = res.counts
    assert sum(counts.values()) == 10
    fail = {f.outcome: f for f in res.failures}
    assert fail["band_left"].count == counts["band_left"]
    bv = res.band_violation
    assert bv.violations == counts["band_left"] and bv.ci95[0] <= bv.rate <= bv.ci95[1]


def test_python_error_in_a_sample_is_recorded(monkeypatch):
    import kkv_analysis.montecarlo.task as task_mod

    def boom(*a, **k):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(task_mod, "simulate", boom)
    rec = run_sample(mc.sample_task(make_config()), 0)
    assert rec["outcome"] == "error"
    assert rec["message"].startswith("RuntimeError: solver exploded") and "Traceback" not in rec["message"][:30]
    assert rec["params"]  # the sampled values are kept


def test_task_that_raises_is_retried_or_reported_lost(threads_client, tmp_path):
    cfg = make_config(study={"samples": 2})
    task = mc.sample_task(cfg)
    marker = tmp_path / "failed-once"

    def flaky(task, indices):
        if not marker.exists():
            marker.write_text("x")
            raise OSError("transient")
        return run_chunk(task, indices)

    with SampleStore(tmp_path / "a.sqlite", "fp") as store:
        stats = run_pending(threads_client, task, [0, 1], store, chunk_size=2, retries=1, chunk_fn=flaky)
        assert marker.exists() and stats.written == 2 and not stats.lost
        assert [r["index"] for r in store.records()] == [0, 1]

    def always(task, indices):
        raise OSError("broken worker environment")

    with SampleStore(tmp_path / "b.sqlite", "fp") as store:
        stats = run_pending(threads_client, task, [0, 1, 2], store, chunk_size=2, retries=0, chunk_fn=always)
        assert stats.written == 0 and len(store) == 0  # not stored: a rerun retries them
        assert sorted(i for lost in stats.lost for i in lost["indices"]) == [0, 1, 2]
        assert all("broken worker environment" in lost["error"] for lost in stats.lost)


def test_worker_that_dies_costs_only_its_samples(tmp_path):
    """A process worker exits hard (os._exit) on its first task; the chunk is rerun elsewhere."""
    cfg = make_config(study={"samples": 4})
    task = mc.sample_task(cfg)
    marker = tmp_path / "died"

    def dies_once(task, indices):
        if not os.path.exists(marker):
            with open(marker, "w") as fh:
                fh.write(str(os.getpid()))
            os._exit(1)
        return run_chunk(task, indices)

    with dask_client(workers=2, processes=True) as client, SampleStore(tmp_path / "s.sqlite", "fp") as store:
        stats = run_pending(client, task, range(4), store, chunk_size=2, retries=0, chunk_fn=dies_once)
        records = store.records()
    assert marker.exists() and not stats.lost
    assert [r["index"] for r in records] == [0, 1, 2, 3]
    expected = run_chunk(task, [0, 1, 2, 3])
    strip = lambda rs: _strip([{k: v for k, v in r.items() if k != "wall_s"} for r in rs])
    assert strip(records) == strip(expected)


def test_unreachable_scheduler_is_a_named_error(monkeypatch):
    from kkv_analysis.montecarlo import runner

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 1)
    with pytest.raises(ConfigError, match=r"--scheduler: cannot reach the dask scheduler at 'tcp://127.0.0.1:1' within 1 s"):
        with dask_client("tcp://127.0.0.1:1"):
            pass


def test_existing_scheduler_is_used(threads_client, monkeypatch):
    address = threads_client.scheduler.address
    cfg = make_config(study={"samples": 2})
    res = mc.run(cfg, scheduler=address)
    assert res.run_info.scheduler == address and len(res.samples) == 2
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://example:8786")
    assert scheduler_address() == "tcp://example:8786"
    assert scheduler_address("tcp://given:1") == "tcp://given:1"


# --------------------------------------------------------------------------
# statistics on synthetic records


def _synthetic(n=40):
    rng = np.random.default_rng(0)
    recs = []
    for i in range(n):
        a, b = rng.uniform(0, 1), rng.uniform(0, 1)
        left = a > 0.8
        recs.append({
            "index": i, "outcome": "band_left" if left else "completed", "message": "band_left at t = 1 s: x" if left else "",
            "max_error_deg": float(np.exp(3 * a)), "max_error_after_transient_deg": float(np.exp(3 * a) / 10),
            "band_distance_deg": float(1 - a), "u_norm_peak": float(b),
            "u_norm_integral": float(b + 0.0 * a), "band_violation": bool(left), "band_exit_time_s": 1.0 if left else None,
            "diagnosis_time_s": 1.0 if left else None, "params": {"a": a, "b": b, "fixed": 1.0},
        })
    recs.append({"index": n, "outcome": "invalid_scenario", "message": "sample: bad", "max_error_deg": None,
                 "max_error_after_transient_deg": None,
                 "band_distance_deg": None, "u_norm_peak": None, "u_norm_integral": None, "band_violation": None,
                 "band_exit_time_s": None, "diagnosis_time_s": None, "params": {"a": -1.0, "b": 0.5, "fixed": 1.0}})
    return recs


def test_sensitivity_ranks_the_driving_parameter_first():
    recs = _synthetic()
    sens = analysis.sensitivity(recs)
    assert [r["parameter"] for r in sens] == ["a", "b"]  # the constant element is left out
    assert sens[0]["rho"]["max_error_deg"] == pytest.approx(1.0)  # monotone function of a
    assert sens[0]["rho"]["band_distance_deg"] == pytest.approx(-1.0)
    assert sens[1]["rho"]["u_norm_peak"] == pytest.approx(1.0)
    assert abs(sens[1]["rho"]["max_error_deg"]) < 0.5
    assert sens[0]["rho"]["max_error_after_transient_deg"] == pytest.approx(1.0)


def test_ranking_metric_is_the_error_after_the_transient_when_it_exists():
    recs = _synthetic()
    assert analysis.ranking_metric(recs) == "max_error_after_transient_deg"
    # samples ranked by it: b drives the late error here, a the whole-run one
    for r in recs:
        if r["max_error_after_transient_deg"] is not None:
            r["max_error_after_transient_deg"] = r["params"]["b"]
    assert [r["parameter"] for r in analysis.sensitivity(recs)][0] == "b"
    late = sorted((r["params"]["b"] for r in analysis.simulated(recs)), reverse=True)
    assert [r["max_error_after_transient_deg"] for r in analysis.worst_samples(recs, 3)] == late[:3]
    # a horizon shorter than the transient: no late error, the whole-run max ranks
    for r in recs:
        r["max_error_after_transient_deg"] = None
    assert analysis.ranking_metric(recs) == "max_error_deg"


def test_outcomes_band_rate_and_worst():
    recs = _synthetic()
    sim = analysis.simulated(recs)
    k = sum(r["band_violation"] for r in sim)
    bv = analysis.band_violation(recs)
    assert bv["simulated"] == len(sim) == 40 and bv["violations"] == k and bv["rate"] == k / 40
    assert bv["ci95"][0] < k / 40 < bv["ci95"][1]
    counts = analysis.outcome_counts(recs)
    assert next(iter(counts)) == "completed" and sum(counts.values()) == 41
    worst = analysis.worst_samples(recs, 3, metric="max_error_deg")
    errs = sorted((r["max_error_deg"] for r in sim), reverse=True)
    assert [r["max_error_deg"] for r in worst] == errs[:3]
    s = analysis.metric_summary(recs, "max_error_deg")
    assert s["n"] == 40 and s["max"] == errs[0] and s["min"] <= s["median"] <= s["p95"] <= s["max"]
    fails = {f["outcome"]: f for f in analysis.failures_by_outcome(recs)}
    assert fails["invalid_scenario"]["count"] == 1 and fails["band_left"]["count"] == k


# --------------------------------------------------------------------------
# the study end to end through the CLI


def test_quick_study_through_the_cli(tmp_path, capsys, quick_study_run):
    # the quick study's files as ``kkv run`` wrote them (tests/conftest.py: the session's quick overview run when
    # the test run makes it, else the study's own quick run), copied here because this test runs it again
    import shutil

    first, first_err = quick_study_run("monte_carlo")
    out = tmp_path / "reports"
    out.mkdir()
    for p in first.glob("monte_carlo-quick*"):
        (shutil.copytree if p.is_dir() else shutil.copy2)(p, out / p.name)
    assert "samples 8/8" in first_err  # the progress of the run that wrote them
    pdf = out / "monte_carlo-quick.pdf"
    text = " ".join(" ".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages).split())
    # parameters are named in words, not by their study-file keys (issue 27): the inertia scale's words
    for needle in ("Monte Carlo robustness", "Sampled parameters", "mass-property error", "Worst samples",
                   "most influential parameters", "Stability margins", "Margin analyses by status",
                   "Reduced margins over the stable samples", "Samples meeting each margin threshold",
                   "Empirical CDFs of the balanced disk margins", "least disk margin (input and output)",
                   "Provenance", "config sha256"):
        assert needle in text, needle
    assert "not computed in this run" not in text
    data = json.loads((out / "monte_carlo-quick.json").read_text())
    _m, cfg, _raw = load_study(STUDY)
    n = cfg.settings.quick_samples
    assert data["study"]["quick"] is True and data["study"]["samples"] == n
    assert sum(data["counts"].values()) == n and [r["index"] for r in data["samples"]] == list(range(n))
    assert data["study"]["t_final"] == cfg.settings.quick_t_final
    # margins: the samples whose index is a multiple of quick_every, without their wall time
    every = cfg.settings.margins.quick_every
    assert data["margins"] is not None and data["margins"]["settings"]["every"] == every
    with_margins = [r["index"] for r in data["samples"] if r["margins"] is not None]
    assert with_margins == list(range(0, n, every)) and data["margins"]["analysed"] == len(with_margins)
    assert all("elapsed_s" not in r["margins"] for r in data["samples"] if r["margins"])
    rows = (out / "monte_carlo-quick-samples.csv").read_text().splitlines()
    assert len(rows) == n + 1 and rows[0].startswith("index,outcome,")
    import csv

    table = list(csv.DictReader(rows))
    for r, rec in zip(table, data["samples"]):
        if rec["margins"] is None:
            assert r["margin_status"] == "" and r["disk_alpha_input_output"] == ""
        else:
            assert r["margin_status"] == rec["margins"]["status"]
            v = rec["margins"]["disk_alpha_input_output"]
            assert r["disk_alpha_input_output"] == ("" if v is None else csv_cell(v))
    assert (out / "monte_carlo-quick.sqlite").is_file()
    # run again: everything comes from the store, and the outputs are the same bytes
    before = {p.name: p.read_bytes() for p in (out / "monte_carlo-quick.json", out / "monte_carlo-quick-samples.csv", pdf)}
    assert main(["run", str(STUDY), "--quick", "--output", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"{n} samples resumed from the store, 0 new" in err
    assert "outcomes:" in err and f"margins: {len(with_margins)} samples analysed (every {every})" in err
    # a run that analysed margins says their mean wall time (the resumed run analysed none): the run's own line
    from kkv_analysis.studies.monte_carlo.result import RunInfo

    info = RunInfo(resumed=0, new=n, elapsed_s=1.0, rate=8.0, lost=[], stopped_early=False, scheduler=None,
                   store="s.sqlite", damaged=[], mean_margin_s=0.25)
    lines = mc.summary_lines(dataclasses.replace(load_result(out / "monte_carlo-quick.json"), run_info=info))
    assert "  margin analysis: 0.25 s per analysed sample on average" in lines
    assert f"  0 samples resumed from the store, {n} new, 8.00 samples/s" in lines
    for name, data_bytes in before.items():
        assert (out / name).read_bytes() == data_bytes, name
    # the report again from its JSON alone: the same bytes, and a text with no raw keys, literals or inf/nan
    assert main(["render", str(out / "monte_carlo-quick.json"), "--pdf", str(tmp_path / "again.pdf")]) == 0
    assert (tmp_path / "again.pdf").read_bytes() == before[pdf.name]
    check_clean(text)


def test_cli_scheduler_option_in_help(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "--scheduler" in capsys.readouterr().out


def test_engine_choice_is_checked_at_load():
    assert make_config(study={"engine": "compiled"}).settings.engine == "compiled"
    assert mc.sample_task(make_config()).engine == "interconnect"
    assert mc.load({k: v for k, v in BASE_MAPPING.items() if k != "study"} | {
        "study": {k: v for k, v in BASE_MAPPING["study"].items() if k != "engine"}}, "x.toml").settings.engine == "compiled"


@pytest.mark.parametrize("side", ["hi", "lo"])
def test_normal_truncated_on_one_side_only(side):
    """normal(mean m = 0.3, std s = 2) truncated at one end only (the other end open).

    Inverse transform written from the definition with the untruncated normal's Phi and Phi^-1:
    truncated above at hi, x(q) = m + s Phi^-1(q Phi(b)), b = (hi - m) / s; truncated below at lo,
    x(q) = m + s Phi^-1(Phi(a) + q (1 - Phi(a))), a = (lo - m) / s.
    """
    from scipy.stats import norm

    from kkv_analysis.montecarlo.sampling import parse_distributions
    from kkv_analysis.scenario import Scenario

    m, s, end = 0.3, 2.0, (1.0 if side == "hi" else -1.0)
    (d,) = parse_distributions({"plant": {"chi_xi_gain": {"dist": "normal", "mean": m, "std": s, side: end}}},
                               Scenario(), "t.toml")
    q = np.array([0.1, 0.5, 0.9])
    if side == "hi":
        expected = m + s * norm.ppf(q * norm.cdf((end - m) / s))
        text = "normal(mean 0.3, std 2) truncated to [-inf, 1]; value = x"
    else:
        Fa = norm.cdf((end - m) / s)
        expected = m + s * norm.ppf(Fa + q * (1 - Fa))
        text = "normal(mean 0.3, std 2) truncated to [-1, inf]; value = x"
    np.testing.assert_allclose(d.quantile(q), expected, rtol=1e-9)
    assert d.text() == text
