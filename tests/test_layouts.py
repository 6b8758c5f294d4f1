"""The declared layouts (kkv_analysis.blocks.layout) against the built blocks' and interconnect's own names.

Every offset of the compiled kernels, every Python slice and every python-control label comes from the
layouts; here each layout is compared, in order, with the names python-control reports for the systems
built from it (``state_labels``, ``input_labels``, ``output_labels``), and the layout arithmetic with
hand-counted values.
"""

from __future__ import annotations

import numpy as np
import pytest

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.blocks.controller import (
    CONTROLLER_INPUT_LAYOUT, CONTROLLER_OUTPUT_LAYOUT, ControllerParams, controller_state_layout, make_controller,
)
from kkv_analysis.blocks.dobc import DOBC_STATE_LAYOUT, DOBCParams, make_dobc
from kkv_analysis.blocks.layout import Field, Layout
from kkv_analysis.blocks.ndo import NDO_STATE_LAYOUT, NDOParams, make_ndo
from kkv_analysis.blocks.observer import (
    OBSERVER_INPUT_LAYOUT, OBSERVER_OUTPUT_LAYOUT, OBSERVER_STATE_LAYOUT, ObserverParams, make_observer,
)
from kkv_analysis.blocks.plant import (
    PLANT_INPUT_LAYOUT, PLANT_OUTPUT_LAYOUT, PLANT_STATE_LAYOUT, PlantParams, make_plant,
)
from kkv_analysis.blocks.rbf import RBFParams
from kkv_analysis.blocks.reference import REFERENCE_OUTPUT_LAYOUT, ReferenceParams, make_reference, reference_state_layout
from kkv_analysis.closed_loop import LOOP_OUTPUT_LAYOUT, build_closed_loop, loop_layout
from kkv_analysis.parameters import replace_path
from kkv_analysis.scenario import Scenario

ACT = ActuatorParams()


def _names(sys):
    return list(sys.state_labels), list(sys.input_labels), list(sys.output_labels)


def test_field_labels_and_layout_arithmetic():
    lay = Layout.of(Field("a", ()), Field("b", (2,)), Field("M", (2, 3)))
    assert lay.labels() == ["a", "b[0]", "b[1]", "M[0,0]", "M[0,1]", "M[0,2]", "M[1,0]", "M[1,1]", "M[1,2]"]
    assert lay.labels("blk_")[:2] == ["blk_a", "blk_b[0]"]
    assert lay.size == 9
    assert lay.slice("b") == slice(1, 3) and lay.bounds("M") == (3, 9) and lay.start("a") == 0
    assert lay.position("M") == 2
    np.testing.assert_array_equal(lay.starts, [0, 1, 3, 9])
    assert lay.starts.dtype == np.int64
    with pytest.raises(KeyError, match="no field 'c'"):
        lay.slice("c")
    with pytest.raises(ValueError, match="unique"):
        Layout.of(Field("a"), Field("a"))


@pytest.mark.parametrize("make, states, inputs, outputs", [
    (lambda: make_plant(PlantParams(), ACT), PLANT_STATE_LAYOUT, PLANT_INPUT_LAYOUT, PLANT_OUTPUT_LAYOUT),
    (lambda: make_observer(ObserverParams(), ACT), OBSERVER_STATE_LAYOUT, OBSERVER_INPUT_LAYOUT, OBSERVER_OUTPUT_LAYOUT),
    (lambda: make_ndo(NDOParams(), ACT), NDO_STATE_LAYOUT, OBSERVER_INPUT_LAYOUT, OBSERVER_OUTPUT_LAYOUT),
    (lambda: make_dobc(DOBCParams(), ACT), DOBC_STATE_LAYOUT, CONTROLLER_INPUT_LAYOUT, CONTROLLER_OUTPUT_LAYOUT),
    (lambda: make_controller(ControllerParams(), ACT), controller_state_layout(7), CONTROLLER_INPUT_LAYOUT,
     CONTROLLER_OUTPUT_LAYOUT),
    (lambda: make_controller(ControllerParams(rbf=RBFParams(n_nodes=4)), ACT), controller_state_layout(4),
     CONTROLLER_INPUT_LAYOUT, CONTROLLER_OUTPUT_LAYOUT),
    (lambda: make_reference(ReferenceParams()), reference_state_layout(True), Layout.of(), REFERENCE_OUTPUT_LAYOUT),
    (lambda: make_reference(ReferenceParams(prefilter="none")), reference_state_layout(False), Layout.of(),
     REFERENCE_OUTPUT_LAYOUT),
])
def test_block_layouts_name_the_built_blocks_signals_in_order(make, states, inputs, outputs):
    assert _names(make()) == (states.labels(), inputs.labels(), outputs.labels())


def test_controller_state_layout_sizes_by_hand():
    # e0 (3), dG (9), theta (3 m), r (1), beta1_f, beta2_f, u (3 each): 22 + 3 m
    for m in (1, 5, 7):
        lay = controller_state_layout(m)
        assert lay.size == 22 + 3 * m
        assert lay.slice("theta") == slice(12, 12 + 3 * m)
        assert lay.slice("u") == slice(19 + 3 * m, 22 + 3 * m)
    assert controller_state_layout(2).labels()[12:18] == [f"theta[{i},{j}]" for i in range(2) for j in range(3)]


@pytest.mark.parametrize("overrides", [
    {}, {"reference.prefilter": "none"}, {"controller.rbf.n_nodes": 5}, {"method": "dobc"},
    {"method": "dobc", "reference.prefilter": "none"},
])
def test_loop_layout_names_the_interconnect_states_and_outputs_in_order(overrides):
    s = Scenario(t_final=1.0)
    for path, value in overrides.items():
        s = replace_path(s, path, value)
    loop = build_closed_loop(s)
    lay = loop_layout(s)
    assert list(loop.system.state_labels) == lay.state_labels()
    assert list(loop.system.output_labels) == LOOP_OUTPUT_LAYOUT.labels()
    assert {name: lay.blocks.slice(name) for name in lay.blocks.names} == loop.block_slices
    # one field of one block, in the loop's state vector
    sl = lay.slice("controller", "u")
    assert loop.state_names[sl] == [f"controller_u[{i}]" for i in range(3)]
