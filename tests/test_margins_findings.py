"""The margins study's typed result on constructed values (no simulation): the finding on the paper's claim
``sim.stability_robustness`` (every verdict branch, each threshold just inside and just outside), the JSON round
trip of records without margins, and the report rendered from a constructed result."""

from __future__ import annotations

import dataclasses
import math
import re

import pypdf
import pytest

from kkv_analysis.linear.operating_point import WORST_KEYS
from kkv_analysis.report.typed import VERDICTS, result_from_json, result_to_json
from kkv_analysis.studies import claims
from kkv_analysis.studies.margins import study as margins
from kkv_analysis.studies.margins.result import (
    AlternativeResult,
    Criterion,
    FrequencyGrid,
    MapResult,
    MarginsResult,
    PointRecord,
    Provenance,
    Settings,
    StudyInfo,
    SweepResult,
    Thresholds,
)

CLAIM = "sim.stability_robustness"

#: The repository study's thresholds (studies/margins.toml): 6 dB, 45 deg, alpha 0.5, 5 ms.
TH = Thresholds(gain_margin_db=6.0, phase_margin_deg=45.0, disk_alpha=0.5, delay_margin_s=0.005)

#: Margins comfortably above every threshold (dB, deg, s, alpha).
GOOD = {
    "gain_margin_db_input": 12.0, "gain_margin_db_output": 11.0, "phase_margin_deg_input": 60.0,
    "phase_margin_deg_output": 61.0, "delay_margin_s_input": 0.05, "delay_margin_s_output": 0.06,
    "disk_alpha_lat_input": 0.9, "disk_alpha_lat_output": 0.8, "disk_alpha_multi_input": 0.7,
    "disk_alpha_multi_output": 0.75, "disk_alpha_input_output": 0.6,
}
below = math.nextafter  # the float just below a threshold: nextafter(th, 0)


def point(status: str = "stable", **worst: float) -> PointRecord:
    """A stable point with GOOD margins changed by ``worst``, or a point without margins."""
    if status != "stable":
        return PointRecord.build({}, TH, reference_deg=(10.0, 10.0, 0.0), status=status,
                                 diagnosis=f"constructed {status.replace('_', ' ')} point",
                                 max_real_pole=0.3 if status == "unstable" else None)
    return PointRecord.build({**GOOD, **worst}, TH, reference_deg=(10.0, 10.0, 0.0), status="stable", diagnosis="",
                             max_real_pole=-0.05, n_poles=4)


def result(nominal: PointRecord, sweep_points: tuple[PointRecord, ...] = (), alternatives=(), maps=(),
           quick: bool = False) -> MarginsResult:
    pts = tuple(dataclasses.replace(p, value=float(k), x=float(k)) for k, p in enumerate(sweep_points))
    sweeps = (SweepResult(name="k_xi", description="constructed sweep", parameter="controller.k_xi", abscissa="value",
                          values=tuple(p.value for p in pts), points=pts,
                          envelope=tuple(margins.envelope_intervals([p.x for p in pts], [p.in_envelope for p in pts]))),)
    return MarginsResult(
        study=StudyInfo(title="constructed margins result", source="constructed.toml", quick=quick,
                        n_points=1 + len(pts) + sum(len(m.points) for m in maps) + len(alternatives)),
        settings=Settings(disturbance="constant", trim_tol=1e-9, sigmas=(0.0,), refine=True, eps=1e-9,
                          frequency=FrequencyGrid(min=1e-3, max=1e3, points=3, values=(1e-3, 1.0, 1e3)),
                          nominal_deg=(10.0, 10.0, 0.0)),
        thresholds=TH, nominal=nominal, sweeps=sweeps, maps=tuple(maps), alternatives=tuple(alternatives),
        provenance=Provenance(project_version="0.1.0", git_commit="constructed", python="3.11",
                              config_sha256="0" * 64, packages={"numpy": "2"}),
    )


def finding(res: MarginsResult):
    (f,) = res.findings()
    assert f.claim_id == CLAIM and f.verdict in VERDICTS
    return f


def test_the_claim_is_in_the_catalogue_and_answered_by_this_study():
    claim = next(c for c in claims.CLAIMS if c.id == CLAIM)
    assert "margins" in claim.answered_by
    assert claim.words == "The stability and robustness of the system can be seen explicitly"


def test_every_criterion_met_everywhere_is_supported():
    f = finding(result(point(), (point(), point())))
    assert f.verdict == "supported" and f.scope == ""
    # the deciding numbers with their units and thresholds (GOOD: 12 dB, 60 deg, alpha 0.6)
    assert "all 11 margin criteria" in f.summary
    assert "GM at the plant input 12 dB (threshold 6 dB)" in f.summary
    assert "PM at the plant input 60° (threshold 45°)" in f.summary
    assert "disk margin α at plant input and output at once 0.6 (threshold 0.5)" in f.summary
    assert "all 3 operating points" in f.summary


@pytest.mark.parametrize("key, threshold", [
    ("disk_alpha_input_output", 0.5), ("gain_margin_db_input", 6.0), ("phase_margin_deg_output", 45.0),
    ("delay_margin_s_input", 0.005),
])
def test_a_nominal_margin_at_its_threshold_holds_and_just_below_fails(key, threshold):
    # the rule is value >= threshold: exactly at the threshold is inside, the next float below is outside
    inside = finding(result(point(**{key: threshold}), (point(),)))
    assert inside.verdict == "supported"
    outside = finding(result(point(**{key: below(threshold, 0.0)}), (point(),)))
    assert outside.verdict == "not supported"
    assert "meets only 10 of 11 margin criteria" in outside.summary


def test_a_sweep_point_just_outside_the_envelope_limits_the_verdict_to_the_envelope():
    res = result(point(), (point(), point(disk_alpha_input_output=below(0.5, 0.0)), point()))
    f = finding(res)
    assert f.verdict == "supported only in"
    assert f.scope == "3 of the 4 operating points analysed (the envelope)"
    assert "only 3 of 4 operating points meet every threshold" in f.summary
    # the same point just inside: every point in the envelope
    assert finding(result(point(), (point(), point(disk_alpha_input_output=0.5), point()))).verdict == "supported"


def test_a_sweep_point_without_margins_is_outside_the_envelope():
    f = finding(result(point(), (point(), point("trim_failed"))))
    assert f.verdict == "supported only in" and f.scope.startswith("2 of the 3")


def test_the_numbers_of_the_paper_configuration_are_not_supported():
    # the nominal margins of the quick repository study (GM 2.15 dB, PM 5.45 deg, alpha_io 0.042, delay margins
    # above 5 ms): stable, 2 of 11 criteria met; the DOBC baseline meets 10 of 11 (alpha_io 0.441 < 0.5)
    nominal = point(gain_margin_db_input=2.1547, gain_margin_db_output=5.1475, phase_margin_deg_input=5.4452,
                    phase_margin_deg_output=5.1528, delay_margin_s_input=0.012733, delay_margin_s_output=0.022112,
                    disk_alpha_lat_input=0.0875, disk_alpha_lat_output=0.0879, disk_alpha_multi_input=0.0874,
                    disk_alpha_multi_output=0.0806, disk_alpha_input_output=0.04199)
    dobc = AlternativeResult(name="DOBC baseline", description="", method="dobc",
                             record=point(disk_alpha_input_output=0.441))
    f = finding(result(nominal, (point(gain_margin_db_input=3.0),), alternatives=(dobc,), quick=True))
    assert f.verdict == "not supported"
    assert "meets only 2 of 11 margin criteria" in f.summary
    assert "GM at the plant input 2.15 dB (threshold 6 dB)" in f.summary
    assert "PM at the plant input 5.45° (threshold 45°)" in f.summary
    assert "disk margin α at plant input and output at once 0.042 (threshold 0.5)" in f.summary
    assert "0 of 2 operating points meet every threshold (quick run)" in f.summary
    assert "DOBC baseline 10 of 11" in f.summary
    items = {e.item: e.text for e in f.evidence}
    assert all(e.study == "margins" for e in f.evidence)
    assert items["criteria at the nominal point"] == "2 of 11 margin criteria met"
    assert items["alternative controller: DOBC baseline"].startswith("DOBC baseline at the nominal attitude: stable, "
                                                                    "10 of 11 margin criteria met")
    assert items["envelope"] == "0 of 2 operating points of the base controller meet every threshold (quick run)"


@pytest.mark.parametrize("status, verdict", [
    ("unstable", "refuted"), ("marginal", "not checkable"), ("trim_failed", "not checkable"),
])
def test_a_nominal_point_without_margins(status, verdict):
    f = finding(result(point(status), (point(),)))
    assert f.verdict == verdict
    if status == "unstable":
        assert "unstable (largest pole real part 0.3 1/s)" in f.summary


def test_point_records_check_their_criteria():
    p = point(gain_margin_db_input=5.0)
    assert p.failing == ("gain_margin_db_input",) and not p.in_envelope and p.n_met == 10
    assert [c.margin for c in p.criteria] == list(WORST_KEYS)
    with pytest.raises(ValueError, match="in_envelope"):
        dataclasses.replace(p, in_envelope=True)
    with pytest.raises(ValueError, match="holds"):
        Criterion(margin="gain_margin_db_input", value=5.0, threshold=6.0, holds=True)
    with pytest.raises(ValueError, match="disk_alpha"):
        Thresholds(disk_alpha=-0.5)


def test_json_round_trip_of_a_constructed_result_with_points_without_margins():
    res = result(point(), (point(), point("trim_failed"), point("unstable"), point(gain_margin_db_input=math.inf)))
    back = result_from_json(MarginsResult, result_to_json(res))
    assert back == res
    assert back.sweeps[0].points[3].worst.gain_margin_db_input == math.inf


def _constructed_for_render() -> MarginsResult:
    # every section that needs no linearisation: page 1 with an unstable nominal point, a sweep with points
    # without margins, a 2 x 2 map, an alternative controller, the envelope table, the provenance
    grid = []
    for y in (0.0, 30.0):
        for x in (0.1, 1.0):
            p = point(disk_alpha_input_output=0.3 + x * 0.3 + y / 100) if (x, y) != (0.1, 30.0) else point("unstable")
            grid.append(dataclasses.replace(p, x=x, y=y))
    emap = MapResult(name="k_d and roll", description="constructed map", x_parameter="observer.k_d",
                     y_parameter="reference.roll_deg", x_values=(0.1, 1.0), y_values=(0.0, 30.0), points=tuple(grid),
                     inside=sum(p.in_envelope for p in grid))
    alt = AlternativeResult(name="DOBC baseline", description="the DOBC at the nominal attitude", method="dobc",
                            record=point(gain_margin_db_input=4.0))
    return result(point("unstable"), (point(), point("trim_failed"), point(phase_margin_deg_input=30.0)),
                  alternatives=(alt,), maps=(emap,))


def test_report_renders_from_a_constructed_result(tmp_path):
    res = _constructed_for_render()
    pdf = margins.render(res, tmp_path / "constructed.pdf")
    pages = [p.extract_text() for p in pypdf.PdfReader(pdf).pages]
    text = " ".join(" ".join(pages).split())
    assert "the linearised loop is unstable: constructed unstable point" in " ".join(pages[0].split())
    for heading in ("Sweep: k_xi", "Map: k_d and roll", "Other controllers at the nominal point", "Envelope",
                    "Provenance"):
        assert heading in text
    assert "constructed trim failed point" in text  # the sweep's point without margins says why
    # no raw Python literals, non-finite numbers, plain-text operators or JSON references
    for raw in ("nan", "inf", "None", "True", "False", "+-", ">=", "see the JSON"):
        assert not re.search(r"(?<![A-Za-z_])" + re.escape(raw) + r"(?![A-Za-z_])", text), raw
    ids = set(re.findall(r"\b[A-Za-z]+(?:_[A-Za-z0-9]+)+\b|\b[A-Za-z]+\.[A-Za-z_]+\b", text.replace("k_xi", "").replace("k_d and roll", "")))
    assert ids <= {"e.g", "constructed.toml"}, ids  # no raw keys besides the constructed sweep's and map's names
    again = margins.render(result_from_json(MarginsResult, result_to_json(res)), tmp_path / "again.pdf")
    assert again.read_bytes() == pdf.read_bytes()
