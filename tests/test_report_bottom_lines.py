"""The paper-study report's page-1 bottom line and its findings, from constructed typed results (no simulation)."""

from __future__ import annotations

import math

import numpy as np
import pypdf
import pytest

from kkv_analysis.report.typed import Provenance
from kkv_analysis.report.typst_doc import Math
from kkv_analysis.studies.paper_reproduction import study as pr
from kkv_analysis.studies.paper_reproduction.study import Diagnosis
from tests.paper_results import make_result, make_run


def _text(parts) -> str:
    """The bottom line as plain text (math pieces kept as their source)."""
    return "".join(str(p) for p in parts)


def _default():
    return make_result(make_run("C1"), make_run("C2", band_distance=(0.5, 0.7, 0.9), max_err=(2.5, 0.1, 0.1)),
                       make_run("V1", group="variant", success=False, diag=Diagnosis("band_left", 5.0, "m")))


def test_paper_bottom_line_counts_claims_and_names_the_partial_ones():
    text = _text(pr.bottom_line(_default()))
    assert "Under our 2 working conditions (C1, C2), 2 of 2 runs complete over 30 s" in text
    # every claim is judged on every run: the variant V1 stops at 5 s, so none holds in every run; C2 breaks the
    # 2 deg claim as well
    assert ("Judged on every run, the 1 variant of the configuration as printed included, 0 of the 4 claims of "
            "Sec. 4 we test hold in every run") in text
    assert "The tracking errors of the attitude angles are limited within 2° (supported only in: C1)" in text
    assert "The output satisfies the output constraint all the time (supported only in: C1, C2)" in text
    assert "at least 0.5 degree" in text  # the least distance over every condition and axis, as math
    assert "largest tracking error is 2.5 degree" in text
    assert "V1 stops at t = 5 s (reached the band edge)" in text
    assert "Quick smoke run" not in text


def test_paper_bottom_line_says_a_quick_horizon_decides_nothing_beyond_itself():
    res = make_result(make_run("C1", t_final=2.0), quick=True)
    text = _text(pr.bottom_line(res))
    assert text.startswith("Quick smoke run: every run is cut to 2 s, so these verdicts speak for that horizon only")
    assert "The configuration as printed" not in text  # no variant ran


def _findings(res):
    return {f.claim_id: f for f in res.findings()}


def test_findings_follow_the_verdicts_per_condition():
    f = _findings(_default())
    # every run weighs, the variant included: it stopped at the band edge at 5 s, so nothing holds everywhere
    assert f["sim.band"].verdict == "supported only in" and f["sim.band"].scope == "C1, C2"
    assert f["sim.band"].fails_in == ("V1",) and f["sim.band"].grade == "simulated"
    assert "design.mapping" not in f  # the design claim is the proof audit's: no second copy of the band evidence
    assert f["sim.two_degrees"].verdict == "supported only in" and f["sim.two_degrees"].scope == "C1"
    assert f["sim.two_degrees"].fails_in == ("C2", "V1")
    assert f["sim.tracking"].verdict == "supported only in" and f["sim.tracking"].fails_in == ("V1",)
    assert [e.item for e in f["sim.band"].evidence] == ["C1", "C2", "V1"]
    assert f["proof.theorem1"].verdict == "not checkable" and f["proof.theorem1"].grade == "not_checkable"
    # the deciding numbers, from the constructed metrics, over the completed runs: least distance
    # min(0.5, 0.6, 0.7, 0.5, 0.7, 0.9) and largest error max(0.1, 2.5)
    assert f["sim.band"].summary == ("Stays inside the band in 2 of 3 runs; least distance to the band edge over the "
                                     "completed runs 0.5°; not in V1 (stopped at t = 5 s: reached the band edge).")
    assert f["sim.two_degrees"].summary.startswith("Errors stay below 2° in 1 of 3 runs; largest tracking error "
                                                   "2.5° (bound 2°); not in C2 (max |e|: θ 2.5°")
    none = _findings(make_result(make_run("C1", max_err=(2.0, 0.1, 0.1))))  # 2 deg exactly: not "within"
    assert none["sim.two_degrees"].verdict == "not supported"
    # two claims never share an evidence text (each names its own measurement)
    texts = [(e.item, e.text) for x in f.values() for e in x.evidence]
    assert len(texts) == len(set(texts))


@pytest.mark.parametrize("bad", ["omega", "u"])
def test_bounded_signals_need_completed_runs_with_finite_peaks(bad):
    ok = make_run("C1")
    peaks = dict(zip(("omega", "dG", "theta", "u"), (1.0, 0.1, 0.2, 3.0)))
    peaks[bad] = math.inf
    blown = make_run("C2", peaks=tuple(peaks.values()))
    f = _findings(make_result(ok, blown))["sim.bounded_signals"]
    assert f.verdict == "supported only in" and f.scope == "C1"
    assert _findings(make_result(ok))["sim.bounded_signals"].verdict == "supported"
    stopped = make_run("C3", success=False)
    assert _findings(make_result(stopped))["sim.bounded_signals"].verdict == "not supported"


@pytest.mark.parametrize(("t_final", "decides"), [(2.0, False), (5.0, False), (5.0 * (1 + 1e-9), True), (30.0, True)])
def test_a_horizon_that_ends_at_the_first_reference_jump_decides_no_claim(t_final, decides):
    """The commands of make_run jump first at half their 10 s period: a run must pass t = 5 s to decide."""
    f = _findings(make_result(make_run("C1", t_final=t_final), quick=t_final < 30))
    verdicts = {x.verdict for k, x in f.items() if k != "proof.theorem1"}
    assert (verdicts == {"not checkable"}) is (not decides)


def _with_signals(res):
    """``res`` with small synthetic signals for every run (the figures need them)."""
    import dataclasses

    t = np.linspace(0.0, 2.0, 41)
    ones = np.ones((41, 3))
    sig = {"t": t, "xi_deg": 10 * ones + 0.1 * np.sin(t)[:, None], "xi_d_deg": 10 * ones, "y_up_deg": 12 * ones,
           "y_low_deg": 8 * ones, "omega": 0.01 * ones, "u": ones, "u_norm": np.sqrt(3) * np.ones(41),
           "dG_norm": 0.1 * t, "theta_norm": 0.2 * t, "d_hat": 0 * ones}
    return dataclasses.replace(res, signals={r.name: sig for r in res.runs})


def test_report_from_a_constructed_result_reads_as_a_document(tmp_path):
    from kkv_analysis.scenario import Scenario

    res = _default()
    import dataclasses

    scen = Scenario().to_dict()
    res = dataclasses.replace(res, runs=tuple(dataclasses.replace(r, scenario=scen) for r in res.runs),
                              provenance=Provenance("0", "abc", "3", "0" * 64, {"numpy": "2"}))
    pdf = pr.render(_with_signals(res), tmp_path / "r.pdf")
    pages = [p.extract_text() for p in pypdf.PdfReader(pdf).pages]
    page1 = " ".join(pages[0].split())
    assert page1.index("Bottom line") < page1.index("Verdict on the claims of Sec. 4") < page1.index("Contents")
    assert "✗" in page1 and "✓" in page1  # C2 fails the 2 deg claim, C1 holds it
    # before the configuration table (whose rows are the study file's own keys): no raw ids or literals
    body = " ".join(" ".join(pages).split("Configuration")[0].split())
    for raw in ("True", "False", "None", "nan", "+-", ">=", "see the JSON", "max_error_deg", "band_left (",
                "||", "beta2", "xi_d +"):
        assert raw not in body, raw
    for heading in ("Results under the three working conditions", "Method", "Reconstructions and deviations",
                    "Provenance"):
        assert heading in " ".join(pages)


def test_bottom_line_sets_numbers_as_math():
    parts = pr.bottom_line(_default())
    assert any(isinstance(p, Math) and "degree" in p for p in parts)
