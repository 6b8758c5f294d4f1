"""Results as python-control types: ``SimulationResult.to_timeresponse()`` and ``Trim.operating_point``.

The expected values are the toolkit's own arrays (the conversion must not change a number) and, for the
operating point, the physics of a trim: the attitude outputs equal the commanded attitude, the rates are
zero, and the closed loop's right-hand side, evaluated by python-control's public ``dynamics``, vanishes.
"""

from __future__ import annotations


import control as ct
import matplotlib
import numpy as np
import pytest

from kkv_analysis.blocks.reference import ReferenceParams
from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.linear.trim import trim_closed_loop, trim_scenario
from kkv_analysis.scenario import Scenario
from kkv_analysis.simulation import simulate

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def run():
    s = Scenario(t_final=0.3)
    return simulate(s, engine="interconnect")


def test_timeresponse_keeps_every_named_signal_and_state(run):
    tr = run.to_timeresponse()
    assert isinstance(tr, ct.TimeResponseData)
    assert list(tr.output_labels) == run.output_names and list(tr.state_labels) == run.state_names
    np.testing.assert_array_equal(tr.time, run.t)
    np.testing.assert_array_equal(tr.outputs, run.outputs.T)
    np.testing.assert_array_equal(tr.states, run.states.T)
    assert tr.success is True and tr.message is None
    # one column per signal and state, named as the result names them
    df = tr.to_pandas()
    assert list(df.columns) == ["time", *run.output_names, *run.state_names]
    np.testing.assert_array_equal(df["xi[1]"].to_numpy(), run.signal("xi[1]"))
    np.testing.assert_array_equal(df["controller_u[2]"].to_numpy(), run.state("controller_u[2]"))
    # the result is not shared with the returned object
    tr.outputs[0, 0] = 123.0
    assert run.outputs[0, 0] != 123.0


@pytest.mark.filterwarnings("ignore:Tight layout not applied")  # 39 panels in one default-size figure
def test_timeresponse_plots_one_panel_per_output(run):
    cp = run.to_timeresponse().plot()
    assert cp.axes.shape == (len(run.output_names), 1)
    matplotlib.pyplot.close("all")


def test_timeresponse_of_a_stopped_run_carries_the_diagnosis():
    s = Scenario(t_final=5.5, reference=ReferenceParams(prefilter="none"))  # leaves the band at t = 5 s
    res = simulate(s, engine="compiled")
    assert res.diagnosis is not None and res.diagnosis.code == "band_left"
    tr = res.to_timeresponse()
    assert tr.success is False and "band_left" in tr.message
    np.testing.assert_array_equal(tr.time, res.t)  # the samples up to the stop
    assert tr.time[-1] <= res.diagnosis.time


def test_trim_exposes_an_operating_point_python_control_accepts():
    ts = trim_scenario(Scenario(), reference_deg=(10.0, -5.0, 0.0), disturbance="constant")
    loop = build_closed_loop(ts)
    tr = trim_closed_loop(ts, loop=loop)
    op = tr.operating_point
    assert isinstance(op, ct.OperatingPoint)
    np.testing.assert_array_equal(op.states, tr.state)
    assert op.inputs.shape == (0,) and op.outputs.shape == (len(loop.output_names),)
    assert tr.output_names == loop.output_names
    # at a trim the attitude output is the command and the rate output is zero
    y = dict(zip(tr.output_names, op.outputs))
    np.testing.assert_allclose([y["xi[0]"], y["xi[1]"], y["xi[2]"]], np.radians([10.0, -5.0, 0.0]), atol=1e-9)
    np.testing.assert_allclose([y["omega[0]"], y["omega[1]"], y["omega[2]"]], 0.0, atol=1e-9)
    # python-control's public dynamics at the operating point: f(x*) = 0 to the trim's tolerance
    params = loop.params_for(ts)
    f = loop.system.dynamics(0.0, op.states, op.inputs, params)
    assert np.max(np.abs(f)) < tr.tol
    # and linearize accepts it as it is
    lin = ct.linearize(loop.system, op.states, op.inputs, params=params)
    assert lin.nstates == len(tr.state) and lin.ninputs == 0
    # a copy: editing the operating point does not move the trim
    op.states[0] = 99.0
    assert tr.state[0] != 99.0


def test_a_stop_on_a_grid_time_is_not_sampled_twice():
    """The stop state is kept as a last, off-grid sample only when it lies after the last grid sample: a stop
    exactly on a grid time would otherwise repeat that time (the samples' times must increase strictly)."""
    from kkv_analysis.runs import append_stop_sample

    ts, xs = [0.0, 0.01], [np.zeros(2), np.ones(2)]
    append_stop_sample((0.01, np.full(2, 7.0)), ts, xs)
    assert ts == [0.0, 0.01] and len(xs) == 2
    append_stop_sample((np.nextafter(0.01, 1.0), np.full(2, 7.0)), ts, xs)
    assert ts == [0.0, 0.01, np.nextafter(0.01, 1.0)] and xs[-1][0] == 7.0
    append_stop_sample(None, ts, xs)
    assert len(ts) == 3
