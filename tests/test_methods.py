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

PACKAGE = Path(methods.__file__).parents[1]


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


#: a branch on a control method's name: ``x.method == "dobc"``, ``x.method in (...)``,
#: ``get("method", "proposed") == ...``, ``METHODS["dobc"]``, or guessing states from names
BRANCH_ON_A_NAME = re.compile(
    r"\.method\s*[!=]=\s*['\"](proposed|dobc)['\"]|\.method\s+(not\s+)?in\s*[(\[{]"
    r"|get\(\s*['\"]method['\"]\s*,\s*['\"](proposed|dobc)['\"]\s*\)\s*[!=]="
    r"|METHODS\[\s*['\"](proposed|dobc)['\"]\s*\]|['\"]r['\"] in cs")


def branches_on_a_name(package: Path) -> list[str]:
    """Every line of ``package`` (a folder of the package) outside a method's own package (``methods/<name>/``)
    that branches on a method's name."""
    offenders = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).as_posix()
        if rel.startswith("methods/") and rel.count("/") >= 2:
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if BRANCH_ON_A_NAME.search(line):
                offenders.append(f"{rel}:{i}: {line.strip()}")
    return offenders


def test_the_branch_scan_sees_each_form_of_branch(tmp_path):
    """The scan finds a branch in a study module, a report and a figures module, and not inside a method's
    package (so the test below is not vacuous)."""
    (tmp_path / "studies").mkdir()
    (tmp_path / "methods" / "dobc").mkdir(parents=True)
    (tmp_path / "studies" / "a_report.py").write_text('if run.method == "dobc":\n    pass\n')
    (tmp_path / "studies" / "b_figures.py").write_text('ok = sc.get("method", "proposed") == "proposed"\n')
    (tmp_path / "studies" / "c.py").write_text('m = METHODS["dobc"]\nif s.method in ("dobc",):\n    pass\n')
    (tmp_path / "methods" / "dobc" / "prose.py").write_text('if run.method == "dobc":\n    pass\n')
    assert [o.split(":")[0] for o in branches_on_a_name(tmp_path)] == [
        "studies/a_report.py", "studies/b_figures.py", "studies/c.py", "studies/c.py"]


def test_no_branch_on_the_method_name_outside_the_method_packages():
    """``if method == ...`` on the control method, and guessing states from names, stay in the methods' own
    packages (``methods/<name>/``): the loop, the engine, the studies, their reports and figures read records."""
    assert branches_on_a_name(PACKAGE) == []
