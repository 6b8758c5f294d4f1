"""Every limit of kkv_analysis.limits, just inside (accepted) and just outside (a ParameterError with the estimate)."""

from __future__ import annotations

import pytest

from kkv_analysis import limits
from kkv_analysis.blocks.reference import ReferenceParams
from kkv_analysis.errors import ParameterError
from kkv_analysis.parameters import check_value
from kkv_analysis.scenario import InitialCondition, Scenario, SolverParams
from kkv_analysis.studies.margins import study as margins
from kkv_analysis.studies.monte_carlo.study import MonteCarloSettings


def _flat(t_final: float, output_dt: float) -> Scenario:
    """A scenario without reference jumps (zero amplitudes), so only the output grid counts."""
    return Scenario(t_final=t_final, solver=SolverParams(output_dt=output_dt),
                    reference=ReferenceParams(amplitude_deg=(0.0, 0.0, 0.0)),
                    initial=InitialCondition(xi_deg=(0.0, 0.0, 0.0)))


def test_output_samples_limit():
    # t_final / output_dt + 1 samples: 999,999 / 1 + 1 = 1,000,000 is the limit itself
    assert limits.MAX_OUTPUT_SAMPLES == 1_000_000
    assert _flat(999_999.0, 1.0).t_final == 999_999.0
    with pytest.raises(ParameterError) as exc:
        _flat(1_000_000.0, 1.0)
    msg = str(exc.value)
    assert msg.startswith("solver.output_dt: the output samples t_final / solver.output_dt + 1 = 1,000,001 exceeds")
    assert "got t_final = 1e+06 s, solver.output_dt = 1 s" in msg and "GiB" in msg


def _stepping(t_final: float) -> Scenario:
    """Pitch command of period 2 s: 2 t_final / 2 = t_final breakpoints (the other axes do not jump)."""
    return Scenario(t_final=t_final, solver=SolverParams(output_dt=1.0),
                    reference=ReferenceParams(amplitude_deg=(10.0, 0.0, 0.0), period_s=(2.0, 15.0, 10.0)),
                    initial=InitialCondition(xi_deg=(10.0, 0.0, 1.0)))


def test_breakpoint_limit_counts_without_enumerating():
    assert limits.MAX_BREAKPOINTS == 100_000
    ok = _stepping(100_000.0)
    assert ok.reference.breakpoint_count(ok.t_final) == 100_000.0
    with pytest.raises(ParameterError) as exc:
        _stepping(100_000.5)
    assert "reference.period_s: the reference breakpoints" in str(exc.value)
    assert "= 100000.5 exceeds the limit of 100,000" in str(exc.value)
    # the enumeration itself refuses a count beyond the limit instead of hanging before the run's clock starts
    with pytest.raises(ParameterError, match="exceeds the limit of 100,000"):
        ReferenceParams(amplitude_deg=(10.0, 0.0, 0.0), period_s=(2.0, 15.0, 10.0)).breakpoints(100_000.5)


def test_breakpoint_count_bounds_the_enumeration():
    # per axis of period T the jumps are k T / 2 < t_final, k >= 1: ceil(2 t_final / T) - 1 of them, so the
    # bound 2 t_final / T exceeds each axis's count by at most 1; the enumeration merges coinciding jumps
    ref = ReferenceParams()  # periods 10 and 15 s on pitch and yaw, roll amplitude 0
    for t_final in (30.0, 31.0, 7.4):
        per_axis = sum(int(-(-2 * t_final // per)) - 1 for per in (10.0, 15.0))
        bound = ref.breakpoint_count(t_final)
        assert len(ref.breakpoints(t_final)) <= per_axis <= bound <= per_axis + 2


@pytest.mark.parametrize("field", ["samples", "quick_samples", "chunk_size"])
def test_sample_limit(field):
    assert MonteCarloSettings(**{field: limits.MAX_SAMPLES}).to_dict()[field] == 100_000
    with pytest.raises(ParameterError, match=rf"study.{field} must be an integer in \[1, 100,000\]; got 100001"):
        MonteCarloSettings(**{field: limits.MAX_SAMPLES + 1})


def test_integer_limit_is_int64():
    assert check_value("n", 2**63 - 1, domain="int", lo=0) == 2**63 - 1
    with pytest.raises(ParameterError, match=r"n must be an integer in \[0, 2\^63 - 1\]; got 9223372036854775808"):
        check_value("n", 2**63, domain="int", lo=0)


def _map(nx: int, ny: int) -> dict:
    return {"name": "m", "x": {"parameter": "controller.k_xi", "values": {"start": 1.0, "stop": 2.0, "num": nx}},
            "y": {"parameter": "controller.k_omega", "values": {"start": 1.0, "stop": 2.0, "num": ny}}}


def test_map_point_limit():
    margins._check_point_count([], [_map(100, 100)], "f.toml")  # 10,000: the limit itself
    with pytest.raises(ParameterError, match=r"f.toml: maps\[0\].x.values: .* = 10,100 exceeds the limit of 10,000"):
        margins._check_point_count([], [_map(100, 101)], "f.toml")


def test_study_point_limit():
    sweeps = [{"name": f"s{k}", "values": {"start": 0.0, "stop": 1.0, "num": 1000}} for k in range(20)]
    margins._check_point_count(sweeps, [], "f.toml")  # 20,000: the limit itself
    with pytest.raises(ParameterError, match=r"= 20,001 exceeds the limit of 20,000"):
        margins._check_point_count(sweeps + [{"name": "x", "values": [1.0]}], [], "f.toml")
