"""The declared [study] settings of the paper-reproduction, method-comparison, proof-audit, overview and margins
studies: every threshold just inside and just outside, and the messages naming the key, the value and the
domain. The domains are the ones the study files document (docs/study-keys.md): steady_error_fraction in
(0, 1], precision_margin in [0, 1), |pitch| < 90 deg, frequency.max > frequency.min, thresholds > 0.
"""

from __future__ import annotations

import math

import pytest

from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.parameters import from_mapping
from kkv_analysis.studies.margins.config import MarginsFrequency, MarginsSettings, MarginsThresholds
from kkv_analysis.studies.method_comparison.config import ComparisonSettings
from kkv_analysis.studies.overview.config import OverviewSettings
from kkv_analysis.studies.paper_reproduction.config import PaperSettings
from kkv_analysis.studies.proof_audit.config import AuditSettings

BELOW_ONE = math.nextafter(1.0, 0.0)
ABOVE_ONE = math.nextafter(1.0, 2.0)


def load(cls, table):
    return from_mapping(cls, table, source="s.toml", prefix="study")


def test_steady_error_fraction_is_in_the_half_open_interval_zero_one():
    assert load(PaperSettings, {"steady_error_fraction": 1.0}).steady_error_fraction == 1.0
    assert load(PaperSettings, {"steady_error_fraction": 5e-324}).steady_error_fraction == 5e-324
    for bad in (0.0, ABOVE_ONE, -0.1):
        with pytest.raises(ParameterError, match=rf"s.toml: study.steady_error_fraction must be a number in "
                                                 rf"\(0, 1\]; got {bad!r}"):
            load(PaperSettings, {"steady_error_fraction": bad})
    with pytest.raises(ParameterError, match=r"steady_error_fraction must be a number in \(0, 1\]; got 'x'"):
        load(PaperSettings, {"steady_error_fraction": "x"})  # not "a number, a number in ..."


def test_precision_margin_is_in_the_half_open_interval_zero_one():
    assert load(ComparisonSettings, {"precision_margin": 0.0}).precision_margin == 0.0
    assert load(ComparisonSettings, {"precision_margin": BELOW_ONE}).precision_margin == BELOW_ONE
    for bad in (1.0, -5e-324):
        with pytest.raises(ParameterError, match=rf"study.precision_margin must be a number in \[0, 1\); got "
                                                 rf"{bad!r}"):
            load(ComparisonSettings, {"precision_margin": bad})


def test_the_defaults_are_the_documented_ones():
    p, c, a, o, m = PaperSettings(), ComparisonSettings(), AuditSettings(), OverviewSettings(), MarginsSettings()
    assert (p.title, p.engine, p.quick_t_final, p.transient_s, p.steady_error_fraction) == (
        "Paper reproduction", "compiled", 2.0, 1.0, 0.1)
    assert (c.settling_tolerance_deg, c.precision_margin, c.gain_rule) == (0.2, 0.05, "matched")
    assert (a.grid, a.trajectories, o.reuse) == (3, None, True)
    assert (m.nominal_deg, m.sigmas, m.workers, m.frequency.points, m.frequency.quick_points) == (
        (10.0, 10.0, 0.0), (0.0,), 2, 241, 61)
    assert m.thresholds.given() == {}


def test_audit_grid_bounds():
    assert load(AuditSettings, {"grid": 2}).grid == 2 and load(AuditSettings, {"grid": 20}).grid == 20
    for bad in (1, 21):
        with pytest.raises(ParameterError, match=rf"study.grid must be an integer in \[2, 20\]; got {bad}"):
            load(AuditSettings, {"grid": bad})


def test_kind_and_unknown_keys_are_named():
    with pytest.raises(ParameterError, match="study.kind must be one of 'overview'; got 'margins'"):
        load(OverviewSettings, {"kind": "margins"})
    with pytest.raises(ConfigError, match="unknown key 'study.bogus'"):
        load(OverviewSettings, {"bogus": 1})


def test_nominal_pitch_just_inside_and_just_outside_ninety_degrees():
    inside = math.nextafter(90.0, 0.0)
    assert load(MarginsSettings, {"nominal_deg": [inside, 0.0, 0.0]}).nominal_deg[0] == inside
    assert load(MarginsSettings, {"nominal_deg": [-inside, 5.0, 170.0]}).nominal_deg == (-inside, 5.0, 170.0)
    for bad in (90.0, -90.0):
        with pytest.raises(ParameterError, match=r"study.nominal_deg must be 3 finite angles \[pitch, yaw, roll\] "
                                                 r"deg with \|pitch\| < 90; got \["):
            load(MarginsSettings, {"nominal_deg": [bad, 0.0, 0.0]})


def test_frequency_max_must_exceed_min():
    lo = 2.0
    assert load(MarginsSettings, {"frequency": {"min": lo, "max": math.nextafter(lo, 3.0)}}).frequency.min == lo
    with pytest.raises(ParameterError, match=r"study.frequency.max must exceed study.frequency.min; got 2.0 <= 2.0"):
        load(MarginsSettings, {"frequency": {"min": lo, "max": lo}})
    assert MarginsFrequency(min=1.0, max=10.0, points=3).points == 3
    with pytest.raises(ParameterError, match=r"study.frequency.points must be an integer in \[3, 100,000\]; got 2"):
        MarginsFrequency(points=2)


def test_sigmas_are_a_list_of_finite_numbers_of_any_length():
    assert load(MarginsSettings, {"sigmas": [-1, 0.5, 2]}).sigmas == (-1.0, 0.5, 2.0)
    assert load(MarginsSettings, {"sigmas": []}).sigmas == ()
    for bad in (["a"], [True], 0.5, [math.inf]):
        with pytest.raises(ParameterError, match=r"study.sigmas must be a list of numbers \(skews in \[-2, 2\]\)"):
            load(MarginsSettings, {"sigmas": bad})


def test_thresholds_are_optional_and_each_given_one_positive():
    th = load(MarginsSettings, {"thresholds": {"disk_alpha": 0.3, "gain_margin_db": 6}}).thresholds
    assert th.given() == {"disk_alpha": 0.3, "gain_margin_db": 6.0} and th.phase_margin_deg is None
    assert list(th.given()) == ["disk_alpha", "gain_margin_db"]  # sorted by name
    assert MarginsThresholds(delay_margin_s=5e-324).given() == {"delay_margin_s": 5e-324}
    for name, unit in (("gain_margin_db", r" \[dB\]"), ("phase_margin_deg", r" \[deg\]"),
                       ("delay_margin_s", r" \[s\]"), ("disk_alpha", "")):
        with pytest.raises(ParameterError, match=rf"study.thresholds.{name} must be finite and > 0{unit}; got 0"):
            load(MarginsSettings, {"thresholds": {name: 0}})
