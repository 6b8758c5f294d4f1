"""The method-comparison report and its typed result, from constructed results (no simulation).

Covers the JSON round trip (``load_result`` equals the result; the PDF
rendered from the loaded result is byte-identical), the verdict matrices and
their thresholds, every verdict branch of ``findings()``, the prose computed
from the numbers, and text checks of the PDF (no raw keys, Python literals,
non-finite numbers as text, ASCII stand-ins for symbols).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pypdf
import pytest

from kkv_analysis.report import write_json
from kkv_analysis.report.jsonio import to_jsonable
from kkv_analysis.report.typed import VERDICTS, result_to_json
from kkv_analysis.scenario import scenario_from_mapping
from kkv_analysis.studies import claims, load_result
from kkv_analysis.studies.method_comparison import study as mc
from kkv_analysis.studies.method_comparison.report import (
    band_detail_sentences,
    bottom_line,
    comparator_sentences,
    iae_sentences,
)
from kkv_analysis.studies.method_comparison.result import (
    ComparisonResult,
    ComparisonRun,
    Entry,
    ErrorDynamics,
    Provenance,
    RunDiagnosis,
    RunMetrics,
    StudySettings,
    stop_words,
)
from kkv_analysis.studies.method_comparison.verdicts import (
    axis_ratios,
    claim_verdicts,
    disturbance_verdict,
    ratio_outcome,
)

MARGIN = 0.05
PROPOSED, DOBC, WITHOUT = "proposed", "DOBC", "without adaptive laws"


def _metrics(late, iae, *, count=(0, 0, 0), stopped=False, t_end=30.0):
    late = tuple(float(x) for x in late)
    return RunMetrics(
        max_error_deg=tuple(10 * x for x in late), max_error_after_transient_deg=late,
        iae_deg_s=tuple(float(x) for x in iae), ise_deg2_s=tuple(float(x) ** 2 for x in iae),
        settling_s=((0.5, None), (0.6,), ()), step_times_s=((0.0, 5.0), (0.0,), (0.0,)),
        band_violation_count=tuple(int(c) for c in count),
        band_violation_time_s=tuple(0.25 * c for c in count), band_violation_worst_deg=tuple(0.5 * c for c in count),
        stopped_at_band_edge=stopped, u_norm_peak=12.5, u_norm_integral=40.0, v_peak=(100.0, 200.0, math.nan),
        t_end=t_end, late_samples=100,
    )


def _scenario_dict(method: str, mname: str = "") -> dict:
    m = {"method": "dobc"} if method == "dobc" else {}
    if mname == WITHOUT:  # the law without adaptation: both adaptive gains at zero, as studies/method_comparison.toml
        m = {"controller": {"eta_G": 0.0, "eta_Theta": 0.0}}
    return to_jsonable(scenario_from_mapping(m).to_dict())


def _run(sname, mname, late, iae, *, method="proposed", count=(0, 0, 0), stop_at=None):
    stopped = stop_at is not None
    diag = RunDiagnosis("band_left", stop_at, "output xi[0] = 10 deg left the band [-12, -8] deg") if stopped else None
    return ComparisonRun(
        name=f"{sname} / {mname}", scenario_name=sname, method_name=mname, method=method,
        outcome="completed 30 s" if not stopped else f"band_left at t = {stop_at} s", success=not stopped,
        diagnosis=diag, metrics=_metrics(late, iae, count=count, stopped=stopped, t_end=stop_at or 30.0),
        error_dynamics=ErrorDynamics(5.0, 1.0, 20.75, 30.0, 28.6, ((-0.02, 0.0), (-12.9, 27.6), (-12.9, -27.6))),
        n_rhs=1000, n_steps=200, t_final=30.0,
        # keys out of order: the saved JSON sorts them, and the report must not depend on the order
        overrides={"scenario": {"plant": {"inertia_scale": [1.2, 0.85, 1.15], "delta_G": 0.0}}, "method": {}},
        scenario=_scenario_dict(method, mname),
    )


def _signals(run: ComparisonRun) -> dict:
    t_end = run.metrics.t_end
    t = np.linspace(0.0, t_end, max(2, round(t_end / 0.1) + 1))
    xi_d = np.tile([10.0, 10.0, 1.0], (len(t), 1))
    late = np.array(run.metrics.max_error_after_transient_deg)
    xi = xi_d + np.exp(-t)[:, None] * 3 * late + late * np.sin(t)[:, None]
    u = np.column_stack([np.cos(t), np.sin(t), 0.5 * np.ones_like(t)])
    return {"t": t, "xi_deg": xi, "xi_d_deg": xi_d, "y_up_deg": xi_d + 2.0, "y_low_deg": xi_d - 2.0, "u": u,
            "u_norm": np.linalg.norm(u, axis=1), "v": 2 * u, "d_hat": 0.1 * u}


def make_result(runs, scenarios, *, quick=False, tol=0.2) -> ComparisonResult:
    study = StudySettings(
        title="Comparison test", source="test.toml", quick=quick, transient_s=1.0, settling_tolerance_deg=tol,
        precision_margin=MARGIN, gain_rule="matched",
        scenarios=tuple(Entry(s, f"Scenario {s}.") for s in scenarios),
        methods=(Entry(PROPOSED, "The proposed law."), Entry(DOBC, "DOBC."), Entry(WITHOUT, "No adaptation.")),
    )
    runs = tuple(runs)
    prov = Provenance("0.0", "abc", "3.11", "0" * 64, {"numpy": "2"})
    return ComparisonResult(study=study, provenance=prov, runs=runs, verdicts=claim_verdicts(study, runs),
                            disturbance=disturbance_verdict(study, runs),
                            signals={r.name: _signals(r) for r in runs})


def reviewer_case() -> ComparisonResult:
    """The situation of issue 13: raw references (S0) stop the proposed law at t = 5 s while the DOBC runs on
    outside the band; in C3 the DOBC is better on pitch and yaw; the law without adaptation within 2 %."""
    return make_result([
        _run("S0 raw", PROPOSED, (0.01, 0.01, 0.01), (0.05, 0.05, 0.05), stop_at=5.0),
        _run("S0 raw", DOBC, (20.0, 20.0, 1.3), (27.0, 18.0, 1.2), method="dobc", count=(6, 4, 0)),
        _run("S0 raw", WITHOUT, (0.01, 0.01, 0.01), (0.05, 0.05, 0.05), stop_at=5.0),
        _run("C3 strong", PROPOSED, (0.0747, 0.0644, 0.0649), (0.44, 0.532, 0.556)),
        _run("C3 strong", DOBC, (0.0705, 0.0540, 0.0870), (0.643, 0.655, 0.990), method="dobc"),
        _run("C3 strong", WITHOUT, (0.0752, 0.0644, 0.0661), (0.446, 0.538, 0.562)),
    ], ["S0 raw", "C3 strong"])


def _plain(parts) -> str:
    return "".join(str(p) for p in parts) if isinstance(parts, list) else str(parts)


# ---------------------------------------------------------------- thresholds of the verdict matrix


def test_ratio_outcome_just_inside_and_just_outside_the_margin():
    # with m = 0.05: proposed better above 1/(1 - m) = 1.0526..., comparator better below 1 - m = 0.95
    up, down = 1.0 / (1.0 - MARGIN), 1.0 - MARGIN
    assert ratio_outcome(up * (1 + 1e-9), MARGIN) == "proposed better"
    assert ratio_outcome(up * (1 - 1e-9), MARGIN) == "equal"
    assert ratio_outcome(down * (1 - 1e-9), MARGIN) == "comparator better"
    assert ratio_outcome(down * (1 + 1e-9), MARGIN) == "equal"
    assert ratio_outcome(math.inf, MARGIN) == "proposed better"
    assert ratio_outcome(math.nan, MARGIN) == "not comparable"


def test_axis_ratios_are_comparator_over_proposed():
    cells = axis_ratios([0.1, 0.0, 0.2], [0.3, 0.0, 0.1], MARGIN)
    assert [a.axis for a in cells] == ["pitch", "yaw", "roll"]
    assert cells[0].ratio == pytest.approx(3.0) and cells[0].outcome == "proposed better"
    assert cells[1].ratio == 1.0 and cells[1].outcome == "equal"  # both zero
    assert cells[2].ratio == pytest.approx(0.5) and cells[2].outcome == "comparator better"


# ---------------------------------------------------------------- verdicts and findings, each branch


def _by_claim(result):
    return {f.claim_id: f for f in result.findings()}


def test_findings_answer_exactly_the_claims_of_this_study():
    ids = {c.id for c in claims.CLAIMS if "method_comparison" in c.answered_by}
    found = reviewer_case().findings()
    assert {f.claim_id for f in found} == ids
    assert all(f.verdict in VERDICTS and f.evidence for f in found)
    assert all(e.study == "method_comparison" for f in found for e in f.evidence)


def test_reviewer_case_c3_rests_on_roll_alone_so_it_is_mixed_not_a_win():
    result = reviewer_case()
    prec = result.verdict("precision")
    c3 = next(p for p in prec.pairs if p.scenario_name == "C3 strong" and p.comparator == DOBC)
    # 0.0705 / 0.0747 = 0.944 < 0.95 and 0.054 / 0.0644 = 0.839: the DOBC is better on pitch and yaw
    assert [a.outcome for a in c3.late] == ["comparator better", "comparator better", "proposed better"]
    assert c3.late[0].ratio == pytest.approx(0.0705 / 0.0747) and c3.status == "mixed" and not c3.holds
    # S0: the proposed run stopped; nothing is comparable and the pair fails
    s0 = next(p for p in prec.pairs if p.scenario_name == "S0 raw" and p.comparator == DOBC)
    assert s0.status == "fails" and all(a.outcome == "not comparable" for a in s0.late)
    assert "stopped at t = 5 s" in s0.note
    f = _by_claim(result)
    assert f["cmp.efficiency"].verdict == "not supported"  # no pair holds; C3 DOBC is mixed, not equal-or-worse
    assert f["cmp.band_others"].verdict == "not supported"  # the proposed law reached the edge in S0
    assert f["cmp.without_adaptation"].verdict == "not supported"


def test_sentences_say_the_dobc_wins_two_axes_of_c3_and_the_variant_is_within_two_percent():
    result = reviewer_case()
    text = " ".join(_plain([str(x) for x in s]) for s in comparator_sentences(result))
    # 0.0705/0.0747 = 0.944, 0.054/0.0644 = 0.839, 0.087/0.0649 = 1.34
    assert "in C3 the DOBC run is better on pitch (0.944) and yaw (0.839), and the proposed law only on roll (1.34)" \
        in text and "a mixed result, not a win" in text
    # without adaptation: largest |ratio - 1| = 0.0661/0.0649 - 1 = 1.85 %
    assert f"within {100 * (0.0661 / 0.0649 - 1):.2g} % of the proposed law" in text
    line = _plain([str(x) for x in bottom_line(result)])
    assert ("the proposed law and the 'without adaptive laws' run stopped at t = 5 s: pitch reached the band edge"
            in line)
    assert "the DOBC run leaves it 10 times (2.5 s outside)" in line  # 6 + 4 excursions, 0.25 s each


def test_band_and_iae_details_are_computed():
    result = reviewer_case()
    band = band_detail_sentences(result)
    # 6 + 4 excursions of 0.25 s each; worst excess 0.5 deg per excursion count: max(3, 2, 0) = 3 deg
    assert "In S0 the DOBC run is outside the band 10 times, 2.5 s in all, at worst 3° beyond the edge" in band[0]
    assert band[1].startswith("In S0 the proposed law and the 'without adaptive laws' run stopped at t = 5 s")
    assert "0 sampled excursions" in band[1]
    iae = iae_sentences(result)
    # C3 IAE ratios DOBC / proposed: 0.655/0.532 = 1.23 (least), 0.99/0.556 = 1.78 (largest); the variant is
    # within the margin after the transient, so it gets no IAE sentence of its own
    assert iae == [("Over the whole run (IAE, transients included) the DOBC run's error is 1.23 to 1.78 times the "
                    "proposed law's in C3; the proposed law is better in IAE on every axis of these scenarios.")]


def _three(late_p, late_d, late_w, *, iae_p=(1, 1, 1), iae_d=(3, 3, 3), iae_w=(1, 1, 1), scen=("A", "B")):
    runs = []
    for s in scen:
        runs += [_run(s, PROPOSED, late_p, iae_p), _run(s, DOBC, late_d, iae_d, method="dobc"),
                 _run(s, WITHOUT, late_w, iae_w)]
    return make_result(runs, list(scen))


def test_precision_supported_when_every_pair_holds_on_every_axis():
    up = 1.0 / (1.0 - MARGIN)
    r = _three((0.1,) * 3, (0.1 * up * 1.001,) * 3, (0.1 * up * 1.001,) * 3, iae_w=(3, 3, 3))
    f = _by_claim(r)
    assert f["cmp.efficiency"].verdict == "supported" and f["cmp.without_adaptation"].verdict == "supported"
    # just inside the margin on one axis of the variant: it is no longer better there
    r = _three((0.1,) * 3, (0.3,) * 3, (0.1 * up * 1.001, 0.1 * up * 1.001, 0.1 * up * 0.999), iae_w=(3, 3, 3))
    f = _by_claim(r)
    assert f["cmp.efficiency"].verdict == "supported only in"
    assert f["cmp.efficiency"].scope == "A against DOBC; B against DOBC"


def test_refuted_when_every_comparator_is_equal_or_better_everywhere():
    r = _three((0.1,) * 3, (0.1 * 0.96,) * 3, (0.1,) * 3)
    f = _by_claim(r)
    assert f["cmp.without_adaptation"].verdict == "refuted" and f["cmp.efficiency"].verdict == "refuted"
    # one axis of the DOBC beyond the margin in the proposed law's favour: the precision claim is not refuted any
    # more, but the claim about the law without adaptation is judged on that law's runs alone, which still tie
    r = _three((0.1,) * 3, (0.1 * 0.96, 0.1 * 0.96, 0.2), (0.1,) * 3)
    assert _by_claim(r)["cmp.efficiency"].verdict == "not supported"
    assert _by_claim(r)["cmp.without_adaptation"].verdict == "refuted"
    # and the other way round: the law without adaptation better-ruled on one axis, the DOBC tying everywhere
    r = _three((0.1,) * 3, (0.1,) * 3, (0.1, 0.1, 0.2))
    assert _by_claim(r)["cmp.without_adaptation"].verdict == "not supported"


def test_band_claim_holds_where_the_comparator_leaves_and_the_proposed_law_keeps_it():
    runs = [_run("A", PROPOSED, (0.1,) * 3, (1,) * 3), _run("A", DOBC, (0.3,) * 3, (3,) * 3, method="dobc",
                                                              count=(1, 0, 0)),
            _run("A", WITHOUT, (0.1,) * 3, (1,) * 3, count=(0, 0, 1))]
    f = _by_claim(make_result(runs, ["A"]))
    assert f["cmp.band_others"].verdict == "supported"
    runs[2] = _run("A", WITHOUT, (0.1,) * 3, (1,) * 3)
    f = _by_claim(make_result(runs, ["A"]))
    assert f["cmp.band_others"].verdict == "supported only in" and f["cmp.band_others"].scope == "A against DOBC"
    assert f["cmp.band_others"].fails_in == ("A against without adaptive laws",)


def test_disturbance_claim_threshold_is_the_settling_tolerance():
    tol = 0.2
    ok = _three((tol,) * 3, (0.5,) * 3, (0.5,) * 3, scen=("A",))  # exactly at the tolerance: within
    assert _by_claim(ok)["sim.disturbance"].verdict == "supported"
    out = _three((tol * (1 + 1e-9), tol, tol), (0.5,) * 3, (0.5,) * 3, scen=("A",))
    assert _by_claim(out)["sim.disturbance"].verdict == "not supported"
    mixed = make_result([_run("A", PROPOSED, (0.1,) * 3, (1,) * 3), _run("A", DOBC, (0.3,) * 3, (3,) * 3, method="dobc"),
                         _run("A", WITHOUT, (0.1,) * 3, (1,) * 3), _run("B", PROPOSED, (0.3,) * 3, (1,) * 3),
                         _run("B", DOBC, (0.3,) * 3, (3,) * 3, method="dobc"), _run("B", WITHOUT, (0.1,) * 3, (1,) * 3)],
                        ["A", "B"])
    f = _by_claim(mixed)["sim.disturbance"]
    assert f.verdict == "supported only in" and f.scope == "A"
    assert "largest 0.3 deg" in f.summary and "tolerance 0.2 deg" in f.summary


def test_findings_summaries_carry_computed_numbers():
    f = _by_claim(reviewer_case())
    s = f["cmp.without_adaptation"].summary
    # the variant (C3 only comparable): ratios 0.0752/0.0747, 0.0644/0.0644 = 1, 0.0661/0.0649; all within 5 %
    hi = 0.0661 / 0.0649
    assert f"without adaptive laws within {100 * (hi - 1):.2g} % of the proposed law (ratio 1 to {hi:.4g})" in s
    assert "DOBC" not in s  # the claim is about the law without adaptation: judged by its runs, not the DOBC's
    assert all(e.item.endswith(WITHOUT) for e in f["cmp.without_adaptation"].evidence)
    assert "DOBC / proposed from 0.839 to 1.34" in f["cmp.efficiency"].summary  # 0.054/0.0644 and 0.087/0.0649
    s0 = [e.text for e in f["cmp.efficiency"].evidence if e.item == "S0 raw, DOBC"]
    assert s0 == ["fails: max |e| after the transient and IAE not comparable (the proposed run stopped at t = 5 s: pitch "
                  "reached the band edge)"]
    ev = [e.text for e in f["cmp.efficiency"].evidence if e.item.startswith("C3 strong, DOBC")]
    assert ev and ev[0].startswith("mixed: max |e| after 1 s, DOBC / proposed: pitch 0.944, yaw 0.839, roll 1.34")


def test_stop_words_name_the_axis_and_the_diagnosis_in_words():
    r = reviewer_case().run_of("S0 raw", PROPOSED)
    assert stop_words(r) == "stopped at t = 5 s: pitch reached the band edge"
    assert stop_words(reviewer_case().run_of("C3 strong", DOBC)) == "completed 30 s"


# ---------------------------------------------------------------- round trip and the PDF


def _save(result, tmp_path):
    path = tmp_path / "cmp.json"
    write_json(path, result_to_json(result))
    folder = tmp_path / "cmp-signals"
    folder.mkdir()
    mc.write_signals(result, folder)
    return path


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cmp")
    result = reviewer_case()
    json_path = _save(result, tmp)
    pdf = mc.render(result, tmp / "a.pdf")
    return result, json_path, pdf


def test_json_round_trip_equals_and_renders_byte_identical(rendered, tmp_path):
    result, json_path, pdf = rendered
    loaded = load_result(json_path)
    assert isinstance(loaded, ComparisonResult) and loaded == result
    assert set(loaded.signals) == set(result.signals)
    for name, sig in result.signals.items():
        for key, v in sig.items():
            np.testing.assert_array_equal(loaded.signals[name][key], v)  # exact: the CSV keeps every digit
    again = mc.render(loaded, tmp_path / "b.pdf")
    assert again.read_bytes() == pdf.read_bytes()


def test_read_signals_names_a_missing_csv(rendered, tmp_path):
    from kkv_analysis.errors import ReportError

    _, json_path, _ = rendered
    lone = tmp_path / "lone.json"
    lone.write_text(json_path.read_text())
    with pytest.raises(ReportError, match=r"the signals of run 'S0 raw / proposed' are missing"):
        load_result(lone)


def _text(pdf) -> str:
    return "\n".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages)


def test_pdf_has_no_raw_keys_literals_or_ascii_stand_ins(rendered):
    text = _text(rendered[2])
    head, _, rest = text.partition("Configuration\nEvery method runs")
    _, _, tail = rest.partition("Reconstructions and deviations from the paper")
    assert head and tail, "the configuration section must be found (its parameter table gives study-file keys)"
    for part in (head, tail):
        assert not re.search(r"\b[a-z][a-z0-9]*_[a-z0-9_]+\b", part), re.findall(r"\b[a-z][a-z0-9]*_[a-z0-9_]+\b", part)
        dotted = r"\b[a-z]+\.(?!toml\b)[a-z_]+\b"  # a dotted key (the study file's name is not one)
        assert not re.search(dotted, part), re.findall(dotted, part)
    for bad in ("True", "False", "None", "see the JSON", "+-", ">=", "<=", "DESIGN"):
        assert bad not in text, bad
    assert not re.search(r"\b(nan|inf)\b", text)
    assert "∞" in text or "—" in text  # the non-finite peak |v| of the constructed runs is shown as a symbol


def test_pdf_page_one_has_the_bottom_line_the_verdicts_and_the_matrix(rendered):
    page1 = " ".join(pypdf.PdfReader(rendered[2]).pages[0].extract_text().split())
    assert "Bottom line" in page1 and "Verdict matrix" in page1 and "reading" in page1
    assert "not supported" in page1 and "a mixed result, not a win" in page1


def test_pdf_figure_captions_say_where_a_run_stopped(rendered):
    text = _text(rendered[2])
    assert ("The proposed run and the 'without adaptive laws' run stopped at t = 5 s: pitch reached the band edge "
            "(the crosses mark their last samples)") in " ".join(text.split())


def test_quick_result_says_its_horizon():
    r = dataclasses.replace(reviewer_case(), study=dataclasses.replace(reviewer_case().study, quick=True))
    assert _plain([str(x) for x in bottom_line(r)]).startswith("Quick smoke run: every run is cut to 30 s")


def test_runs_that_all_stop_early_get_an_axis_sized_to_them(tmp_path):
    from kkv_analysis.studies.method_comparison.figures import time_span

    runs = [_run("A", PROPOSED, (0.1,) * 3, (1,) * 3, stop_at=6e-4),
            _run("A", DOBC, (0.1,) * 3, (1,) * 3, method="dobc", stop_at=6e-4),
            _run("A", WITHOUT, (0.1,) * 3, (1,) * 3, stop_at=6e-4)]
    result = make_result(runs, ["A"])
    assert time_span(result, list(result.runs)) == pytest.approx(6e-4)  # not the 30 s horizon
    text = " ".join(_text(mc.render(result, tmp_path / "early.pdf")).split())
    assert "over 0.0006 s" in text and "stopped at t = 0.0006 s: pitch reached the band edge" in text


@pytest.mark.parametrize(("scale", "decides"), [(0.4, False), (1.0, False), (1.0 + 1e-9, True)])
def test_runs_that_end_before_the_first_reference_jump_decide_no_claim(scale, decides):
    import dataclasses

    from kkv_analysis.studies.common import first_reference_jump_s

    base = reviewer_case()
    jump = first_reference_jump_s(base.runs[0].scenario)
    assert math.isfinite(jump)
    runs = tuple(dataclasses.replace(r, t_final=jump * scale) for r in base.runs)
    res = dataclasses.replace(base, runs=runs)
    verdicts = {f.claim_id: f.verdict for f in res.findings()}
    assert set(verdicts) == {"cmp.efficiency", "cmp.band_others", "cmp.without_adaptation", "sim.disturbance"}
    assert (set(verdicts.values()) == {"not checkable"}) is (not decides)


def test_to_pandas_is_one_row_per_run_and_axis():
    result = reviewer_case()
    df = result.to_pandas()
    assert len(df) == 3 * len(result.runs)
    r = result.runs[1]
    rows = df[df["run"] == r.name]
    assert list(rows["axis"]) == ["pitch", "yaw", "roll"]
    assert list(rows["iae [deg s]"]) == list(r.metrics.iae_deg_s)
    assert list(rows["max_error_after_transient [deg]"]) == list(r.metrics.max_error_after_transient_deg)
    assert set(rows["u_norm_peak [rad/s^2]"]) == {r.metrics.u_norm_peak}
    assert (rows["method"] == r.method_name).all() and (rows["outcome"] == r.outcome).all()
