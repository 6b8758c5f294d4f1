"""The method registry (kkv_analysis.methods): every control method is one record, read by the loop,
the simulation, the trim and the studies."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from kkv_analysis import methods
from kkv_analysis.closed_loop import build_closed_loop, initial_state
from kkv_analysis.scenario import CONTROL_METHODS, InitialCondition, Scenario
from kkv_analysis.stops import Monitor

PACKAGE = Path(methods.__file__).parent


def test_scenario_methods_are_the_registered_records():
    assert CONTROL_METHODS == tuple(methods.METHODS) == ("proposed", "dobc")
    for name, m in methods.METHODS.items():
        s = Scenario(t_final=1.0, method=name)
        assert methods.method_of(s) is m
        assert s.active_controller is getattr(s, m.controller_section)
        assert isinstance(s.active_controller, m.controller_class)
        assert isinstance(m.observer_params(s), m.observer_class)


def test_a_method_name_is_registered_once():
    with pytest.raises(ValueError, match="registered already"):
        methods.register(methods.METHODS["dobc"])


@pytest.mark.parametrize("name, stops", [("proposed", True), ("dobc", False)])
def test_band_stop_applies_by_the_record(name, stops):
    s = Scenario(t_final=1.0, method=name)
    assert Monitor(build_closed_loop(s), s).stop_at_band is stops


def test_initial_state_from_the_records():
    # STDO: omega_hat(0) = omega(0), p2(0) = 0; NDO: z(0) = -L omega(0); proposed: r(0) = initial.r
    s = Scenario(t_final=1.0, initial=InitialCondition(r=0.25))
    loop = build_closed_loop(s)
    x = initial_state(loop, s)
    np.testing.assert_array_equal(x[loop.state_index("observer_omega_hat[0]"):][:3], [0.5, 0.5, 0.5])
    assert x[loop.state_index("controller_r")] == 0.25
    d = Scenario(t_final=1.0, method="dobc")
    loop_d = build_closed_loop(d)
    xd = initial_state(loop_d, d)
    np.testing.assert_allclose(xd[loop_d.block_slices["observer"]], -d.ndo.L * np.array([0.5, 0.5, 0.5]), rtol=0, atol=0)


def test_no_branch_on_the_method_name_outside_the_registry():
    """``if method == ...`` on the control method, and guessing states from names, stay in methods.py
    (report modules filtering runs by method for display are allowed)."""
    pattern = re.compile(r"\.method\s*[!=]=\s*['\"](proposed|dobc)['\"]|['\"]r['\"] in cs")
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "methods.py" or rel.endswith("_report.py") or rel.endswith("_figures.py"):
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{rel}:{i}: {line.strip()}")
    assert offenders == []
