"""Batched Monte Carlo chunks: ``engine.simulate_batch`` and the chunk path give what one run at a time gives.

The chunk path (``montecarlo.task.run_chunk``) builds each sample's scenario
from the sections the draws change only, simulates the chunk in one
``simulate_batch`` call that keeps only the outputs the metrics read, and
scores the runs. Every check here compares that path with the plain one,
number for number: the whole-table ``scenario_from_mapping`` of the merged
base, ``simulate(scenario, engine="compiled")`` with every output, and
``tracking_metrics`` on its result.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.engine import simulate_batch
from kkv_analysis.engine.batch import output_columns
from kkv_analysis.engine.driver import loop_for
from kkv_analysis.engine.fused import STATE_REFERENCE_OUTPUTS, closed_loop_outputs, state_reference_outputs
from kkv_analysis.engine.packing import pack_scenario
from kkv_analysis.errors import ParameterError, SimulationTypeError
from kkv_analysis.metrics import TRACKING_SIGNALS, tracking_metrics
from kkv_analysis.montecarlo.sampling import parse_distributions, sample_values, sample_values_many, scenario_for_sample
from kkv_analysis.montecarlo.task import METRIC_COLUMNS, run_chunk
from kkv_analysis.scenario import Scenario
from kkv_analysis.simulation import simulate
from kkv_analysis.studies.monte_carlo import study as mc
from tests.test_monte_carlo import make_config


def _scenarios() -> list[Scenario]:
    base = Scenario(t_final=0.6)
    raw = dataclasses.replace(base.reference, prefilter="none")
    return [
        base,
        Scenario(t_final=0.6, method="dobc"),
        Scenario(t_final=6.0, reference=raw),  # the raw square wave: band_left at its first jump (5 s)
        Scenario(t_final=0.3, actuator=ActuatorParams(kind="u_tanh_u"),  # as printed: actuator_not_invertible
                 initial=dataclasses.replace(base.initial, u_mode="given")),
    ]


def _same_run(a, b, *, outputs=True) -> None:
    assert np.array_equal(a.t, b.t) and np.array_equal(a.states, b.states)
    assert a.diagnosis == b.diagnosis and a.n_rhs == b.n_rhs and a.n_steps == b.n_steps and a.t_end == b.t_end
    if outputs:
        assert a.output_names == b.output_names
        assert np.array_equal(a.outputs, b.outputs, equal_nan=True)


def test_simulate_batch_is_simulate_run_by_run():
    scenarios = _scenarios()
    refs = [simulate(s, engine="compiled") for s in scenarios]
    outcomes = [r.diagnosis.code if r.diagnosis else "completed" for r in refs]
    assert outcomes == ["completed", "completed", "band_left", "actuator_not_invertible"]
    for ref, res in zip(refs, simulate_batch(scenarios)):
        _same_run(ref, res)
    for ref, res in zip(refs, simulate_batch(scenarios, signals=TRACKING_SIGNALS)):
        _same_run(ref, res, outputs=False)
        assert {n.split("[")[0] for n in res.output_names} == set(TRACKING_SIGNALS)
        for name in TRACKING_SIGNALS:
            assert np.array_equal(ref.signal(name), res.signal(name)), name
        with pytest.raises(KeyError, match="no signal named 'e1'"):
            res.signal("e1")
        np.testing.assert_equal(tracking_metrics(res), tracking_metrics(ref))  # exact (NaN equal to NaN)


def test_simulate_batch_keeps_each_failure_in_its_place():
    good = Scenario(t_final=0.2)
    # u tanh u cannot give a negative demand: no consistent u(0), a ParameterError of simulate
    bad = Scenario(t_final=0.2, actuator=ActuatorParams(kind="u_tanh_u"), initial=dataclasses.replace(
        good.initial, xi_deg=(11.5, 10.0, 1.0)))
    with pytest.raises(ParameterError) as plain:
        simulate(bad, engine="compiled")
    degenerate = Scenario(t_final=0.2, plant=dataclasses.replace(good.plant, inertia=(1e300, 0.5, 0.2)))
    out = simulate_batch([good, bad, degenerate, good])
    assert isinstance(out[1], ParameterError) and str(out[1]) == str(plain.value)
    _same_run(out[0], simulate(good, engine="compiled"))
    _same_run(out[3], out[0])
    _same_run(out[2], simulate(degenerate, engine="compiled"))
    assert out[2].diagnosis.code == "integrator_failure" and out[2].diagnosis.time == 0.0
    with pytest.raises(SimulationTypeError, match=r"scenarios\[1\] must be a kkv_analysis.scenario.Scenario"):
        simulate_batch([good, "C1"])
    with pytest.raises(KeyError, match="no signal named 'xyz'"):
        output_columns(loop_for(good), ["xyz"])


@pytest.mark.parametrize("method", ["proposed", "dobc"])
def test_state_reference_outputs_are_those_of_closed_loop_outputs(method):
    s = Scenario(t_final=0.5, method=method)
    res = simulate(s, engine="compiled")
    P = pack_scenario(s)
    ts, xs = np.ascontiguousarray(res.t), np.ascontiguousarray(res.states)
    full, light = closed_loop_outputs(ts, xs, P), state_reference_outputs(ts, xs, P)
    cols = list(STATE_REFERENCE_OUTPUTS)
    assert np.array_equal(full[:, cols], light[:, cols])
    others = [i for i in range(full.shape[1]) if i not in cols]
    assert others and np.all(np.isnan(light[:, others]))
    names = [res.output_names[i] for i in cols]
    assert {n.split("[")[0] for n in names} >= set(TRACKING_SIGNALS)


def _wide_task():
    """A task whose draws give completed runs, band exits and invalid scenarios."""
    task = mc.sample_task(make_config(study={"engine": "compiled"}))
    table = {"plant": {"inertia_scale": {"dist": "uniform", "lo": 0.3, "hi": 3.0},
                       "disturbance_scale": {"dist": "uniform", "lo": 0.0, "hi": 60.0}},
             "initial": {"xi_deg": {"dist": "uniform", "lo": -2.5, "hi": 2.5, "mode": "add"},
                         "omega": {"dist": "uniform", "lo": -3.0, "hi": 3.0}}}
    d = parse_distributions(table, task.base, "wide")
    return dataclasses.replace(task, distributions=d, base=dataclasses.replace(task.base, t_final=1.5))


def test_scenario_from_changed_sections_equals_the_whole_table():
    task = _wide_task()
    base_mapping = task.base.to_dict()
    kinds = set()
    for index in range(40):
        values = sample_values(task.distributions, task.seed, index)
        try:
            slow = scenario_for_sample(base_mapping, values, index)
        except ParameterError as exc:
            with pytest.raises(ParameterError) as fast:
                scenario_for_sample(base_mapping, values, index, base=task.base)
            assert str(fast.value) == str(exc) and str(exc).startswith(f"sample {index}: ")
            kinds.add("invalid")
            continue
        fast = scenario_for_sample(base_mapping, values, index, base=task.base)
        assert fast == slow and fast.to_dict() == slow.to_dict()
        kinds.add("valid")
    assert kinds == {"valid", "invalid"}
    # a top-level value takes the whole-table path, with its message
    with pytest.raises(ParameterError, match="^sample 3: t_final must be finite and > 0"):
        scenario_for_sample(base_mapping, {"t_final": np.asarray(-1.0)}, 3, base=task.base)


def test_chunk_records_are_the_plain_path_sample_by_sample():
    task = _wide_task()
    records = run_chunk(task, list(range(16)))
    base_mapping = task.base.to_dict()
    outcomes = set()
    for rec in records:
        index = rec["index"]
        values = sample_values(task.distributions, task.seed, index)
        try:
            scenario = scenario_for_sample(base_mapping, values, index)
        except ParameterError as exc:
            assert rec["outcome"] == "invalid_scenario" and rec["message"] == str(exc)
            assert all(rec[k] is None for k in METRIC_COLUMNS)
            outcomes.add("invalid_scenario")
            continue
        res = simulate(scenario, engine="compiled")
        m = tracking_metrics(res, transient_s=task.transient_s)
        assert rec["outcome"] == (res.diagnosis.code if res.diagnosis else "completed")
        assert rec["message"] == ("" if res.diagnosis is None else str(res.diagnosis))
        assert rec["n_rhs"] == res.n_rhs and rec["n_steps"] == res.n_steps and rec["t_end_s"] == res.t_end
        assert rec["max_error_deg"] == float(np.max(m["max_error_deg"]))
        assert rec["iae_deg_s"] == float(np.sum(m["iae_deg_s"]))
        assert rec["band_distance_deg"] == float(np.min(m["band_distance_deg"]))
        assert rec["u_norm_integral"] == m["u_norm_integral"] and rec["u_norm_peak"] == m["u_norm_peak"]
        outcomes.add(rec["outcome"])
    assert {"invalid_scenario", "completed", "band_left"} <= outcomes
    # chunking does not matter
    np.testing.assert_equal([_no_wall(r) for r in run_chunk(task, list(range(8))) + run_chunk(task, list(range(8, 16)))],
                            [_no_wall(r) for r in records])  # exact, NaN equal to NaN


def _no_wall(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k != "wall_s"}


def test_sampling_many_at_once_gives_each_sample_its_own_values():
    task = _wide_task()
    table = {"plant": {"inertia_scale": {"dist": "normal", "mean": 1.0, "std": 0.1, "mode": "scale"},
                       "inertia": {"dist": "uniform", "lo": [0.5, 0.2, 0.1], "hi": [1.5, 1.0, 0.4], "shared": True},
                       "disturbance_scale": {"dist": "normal", "mean": 1.0, "std": 0.5, "lo": 0.0}},
             "initial": {"omega": {"dist": "normal", "mean": 0.5, "std": 0.1, "lo": 0.2, "hi": 0.9, "shared": True}}}
    for dists in (task.distributions, parse_distributions(table, task.base, "extra")):
        for indices in ([5], list(range(13)), [900, 3, 41]):
            for index, many in zip(indices, sample_values_many(dists, task.seed, indices)):
                one = sample_values(dists, task.seed, index)
                assert one.keys() == many.keys()
                for path in one:
                    assert one[path].shape == many[path].shape and np.array_equal(one[path], many[path]), (index, path)
    assert sample_values_many(task.distributions, task.seed, []) == []
