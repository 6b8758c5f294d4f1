"""The shared stop conditions (kkv_analysis.stops): one definition evaluated by both engines.

The compiled monitor (engine.fused.monitor_code) and the Python Monitor must name the same condition on the
same state; here both are evaluated on states just inside and just outside each threshold (thresholds from
the scenario's own settings, computed here independently), and the import structure that keeps the
simulation path and the engine apart is checked in a fresh interpreter.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from kkv_analysis import stops
from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.blocks.reference import ReferenceParams
from kkv_analysis.closed_loop import build_closed_loop, initial_state
from kkv_analysis.scenario import InitialCondition, Scenario


def test_stop_codes_are_the_public_diagnoses_in_order():
    assert [c.code for c in stops.STOPS] == [
        "non_finite_state", "band_left", "kinematic_singularity", "actuator_not_invertible"
    ]
    assert {c.code for c in stops.STOPS} <= set(stops.DIAGNOSES)
    assert [c.number for c in stops.STOPS] == [1, 2, 3, 4]


def test_neither_engine_imports_the_other_driver():
    code = (
        "import sys; import kkv_analysis.engine, kkv_analysis.stops, kkv_analysis.runs; "
        "print('kkv_analysis.simulation' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _both_monitors(s: Scenario, x: np.ndarray, prev_slope: np.ndarray, t: float = 0.0):
    from kkv_analysis.engine.fused import monitor_code
    from kkv_analysis.engine.packing import pack_scenario

    loop = build_closed_loop(s)
    mon = stops.Monitor(loop, s)
    found = mon.check(t, x, prev_slope)
    number = monitor_code(t, x, pack_scenario(s), prev_slope, mon.theta_max, mon.slope_min)
    return (found[0] if found else None), (stops.STOP_BY_NUMBER[number].code if number else None)


def _state(s: Scenario):
    loop = build_closed_loop(s)
    return loop, initial_state(loop, s)


@pytest.mark.parametrize("delta_deg, expected", [(-1e-6, None), (+1e-6, "kinematic_singularity")])
def test_singularity_threshold_both_monitors(delta_deg, expected):
    margin = 5.0
    s = Scenario(
        t_final=1.0, solver=dataclasses.replace(Scenario().solver, singularity_margin_deg=margin),
        initial=InitialCondition(xi_deg=(80.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)),
        reference=ReferenceParams(offset_deg=(80.0, 0.0, 0.0), amplitude_deg=(0.0, 0.0, 0.0),
                                  band_deg=(20.0, 20.0, 20.0)),
    )
    loop, x = _state(s)
    x[loop.state_index("plant_xi[0]")] = np.radians(90.0 - margin + delta_deg)  # 85 deg +- 1e-6: inside the band
    prev = stops.Monitor(loop, s).slope(x)
    assert _both_monitors(s, x, prev) == (expected, expected)


@pytest.mark.parametrize("u, expected", [(0.5, None), (-0.5, "actuator_not_invertible")])
def test_slope_sign_change_both_monitors(u, expected):
    # u tanh u: dg/du = tanh u + u (1 - tanh^2 u) is odd in u, so it changes sign between u = 0.5 and -0.5
    s = Scenario(t_final=1.0, actuator=ActuatorParams(kind="u_tanh_u"),
                 initial=InitialCondition(u_mode="given", u=(0.5, 0.5, 0.5)))
    loop, x = _state(s)
    mon = stops.Monitor(loop, s)
    prev = mon.slope(x)  # positive at u = 0.5
    x[mon.i_u[1]] = u
    assert _both_monitors(s, x, prev) == (expected, expected)


def test_band_stop_only_where_it_applies_and_non_finite_first():
    s = Scenario(t_final=1.0)
    loop, x = _state(s)
    mon = stops.Monitor(loop, s)
    prev = mon.slope(x)
    assert _both_monitors(s, x, prev) == (None, None)
    half_band = np.radians(s.reference.band_deg[2])
    y = x.copy()
    centre = loop.reference_signals(0.0, x, s)[2]
    y[mon.i_xi[2]] = centre + half_band * (1.0 - 0.5e-6)  # 1 - |s| = 5e-7 <= BAND_EDGE_MARGIN = 1e-6
    assert _both_monitors(s, y, prev) == ("band_left", "band_left")
    y[mon.i_xi[2]] = centre + half_band * (1.0 - 2e-6)  # 1 - |s| = 2e-6: inside
    assert _both_monitors(s, y, prev) == (None, None)
    y[0] = np.nan
    assert _both_monitors(s, y, prev) == ("non_finite_state", "non_finite_state")
