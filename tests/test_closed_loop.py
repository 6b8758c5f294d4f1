"""The interconnect wiring and the consistent initial state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kkv_analysis.blocks.actuator import ActuatorParams, actuator_map
from kkv_analysis.blocks.controller import controller_law
from kkv_analysis.blocks.reference import ReferenceParams
from kkv_analysis.closed_loop import build_closed_loop, initial_state
from kkv_analysis.errors import ParameterError
from kkv_analysis.scenario import InitialCondition, Scenario


def test_blocks_are_named_and_connected_by_name(short_scenario):
    loop = build_closed_loop(short_scenario)
    sysm = loop.system
    assert [s.name for s in sysm.syslist] == ["plant", "observer", "controller", "reference"]
    assert sysm.ninputs == 0
    # every block input is driven by exactly one block output (connect_map rows)
    assert np.all(np.abs(sysm.connect_map).sum(axis=1) == 1)
    labels = []
    for s in sysm.syslist:
        labels += [f"{s.name}.{n}" for n in s.input_labels]
    outputs = []
    for s in sysm.syslist:
        outputs += list(s.output_labels)
    for row, lab in zip(sysm.connect_map, labels):
        src = outputs[int(np.flatnonzero(row)[0])]
        assert src == lab.split(".", 1)[1], f"{lab} is fed by {src}"
    # all block outputs are closed-loop outputs, with their signal names
    assert set(outputs) == set(loop.output_names)
    assert loop.state_names[:3] == ["plant_xi[0]", "plant_xi[1]", "plant_xi[2]"]


def test_state_count_matches_blocks(short_scenario):
    loop = build_closed_loop(short_scenario)
    cp = short_scenario.controller
    # plant 7 + observer 6 + controller (3 + 9 + 3m + 1 + 3 + 3 + 3) + reference 6
    assert loop.system.nstates == 7 + 6 + (22 + 3 * cp.rbf.n_nodes) + 6
    raw = dataclasses.replace(short_scenario, reference=ReferenceParams(prefilter="none"))
    assert build_closed_loop(raw).system.nstates == 7 + 6 + (22 + 3 * cp.rbf.n_nodes)


def test_initial_state_is_consistent(short_scenario):
    loop = build_closed_loop(short_scenario)
    x0 = initial_state(loop, short_scenario)
    sl = loop.block_slices
    xc = x0[sl["controller"]]
    ref = loop.reference_signals(0.0, x0, short_scenario)
    ic = short_scenario.initial
    inp = np.concatenate([ic.xi, ic.omega, np.zeros(3), ref])
    law = controller_law(xc, inp, short_scenario.controller, short_scenario.actuator)
    # filters start on their inputs, so the derivative estimates start at zero
    np.testing.assert_allclose(law.beta1_dot, 0.0, atol=1e-9)
    np.testing.assert_allclose(law.beta2_dot, 0.0, atol=1e-9)
    # u(0) = g^-1(beta2(0)): e3(0) = 0
    np.testing.assert_allclose(law.e3, 0.0, atol=1e-9)
    np.testing.assert_allclose(actuator_map(law.u, short_scenario.actuator), law.beta2, rtol=1e-12, atol=1e-12)


def test_consistent_u0_impossible_with_paper_map(short_scenario):
    s = dataclasses.replace(short_scenario, actuator=ActuatorParams(kind="u_tanh_u"))
    with pytest.raises(ParameterError, match=r"initial.u_mode = 'consistent'.*cannot produce beta2\(0\)"):
        initial_state(build_closed_loop(s), s)


def test_one_loop_serves_a_parameter_sweep(short_scenario):
    loop = build_closed_loop(short_scenario)
    x0 = initial_state(loop, short_scenario)
    f0 = loop.system.dynamics(0.0, x0, [], loop.params_for(short_scenario))
    other = dataclasses.replace(short_scenario, plant=dataclasses.replace(short_scenario.plant, inertia_scale=(2.0, 1.0, 1.0)))
    f1 = loop.system.dynamics(0.0, x0, [], loop.params_for(other))
    rebuilt = build_closed_loop(other)
    f2 = rebuilt.system.dynamics(0.0, x0, [], rebuilt.params_for(other))
    assert not np.allclose(f0, f1)
    np.testing.assert_allclose(f1, f2, rtol=1e-13, atol=1e-13)
    wrong = dataclasses.replace(short_scenario, reference=ReferenceParams(prefilter="none"))
    with pytest.raises(ParameterError, match="structure"):
        loop.params_for(wrong)


def test_initial_condition_outside_band_rejected():
    with pytest.raises(ParameterError, match=r"initial.xi_deg\[2\] must lie inside the initial band"):
        Scenario(initial=InitialCondition(xi_deg=(10.0, 10.0, 3.0)))


def test_outputs_match_python_control(short_scenario):
    loop = build_closed_loop(short_scenario)
    x0 = initial_state(loop, short_scenario)
    params = loop.params_for(short_scenario)
    y_ref = loop.system.output(0.3, x0, [], params)
    np.testing.assert_array_equal(loop.outputs(0.3, x0), y_ref)
