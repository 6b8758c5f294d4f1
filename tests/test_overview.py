"""The overview study: the combination rule, the answer on page 1, the claims list of overview.json, bad input."""

from __future__ import annotations

import dataclasses
import re

import pypdf
import pytest

from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.report.typed import VERDICTS, Evidence, Finding
from kkv_analysis.studies import load_study
from kkv_analysis.studies.overview import study as ov
from kkv_analysis.studies.claims import CLAIMS, claim


_GRADE_OF = {"paper_reproduction": "simulated", "monte_carlo": "sampled", "proof_audit": "sampled",
             "method_comparison": "simulated", "margins": "sampled"}


def _f(cid, verdict, study, scope="", summary="s.", grade=None, fails_in=None):
    if fails_in is None:
        fails_in = () if verdict in ("supported", "not checkable") else ("run X",)
    grade = "not_checkable" if verdict == "not checkable" else (grade or _GRADE_OF.get(study, "simulated"))
    return Finding(cid, verdict, summary, (Evidence(study, "item", f"the {study.replace('_', ' ')} number"),),
                   scope=scope, study=study,
                   fails_in=fails_in, grade=grade)


BAND = claim("sim.band")  # answered by the paper study and the Monte Carlo study


@pytest.mark.parametrize(("verdicts", "expected"), [
    (("supported", "supported"), "supported"),
    (("supported", "not checkable"), "supported"),  # an undecided study does not weaken a decided one
    (("not checkable", "not checkable"), "not checkable"),
    (("supported", "supported only in"), "supported only in"),
    # it holds somewhere (the first study's C1) and fails elsewhere: supported only there, not "not supported"
    (("supported only in", "not supported"), "supported only in"),
    (("supported", "not supported"), "supported only in"),
    (("not supported", "not supported"), "not supported"),
    (("not supported", "refuted"), "refuted"),
    (("refuted", "supported"), "refuted"),
])
def test_every_finding_is_weighed(verdicts, expected):
    fs = [_f("sim.band", v, s, scope="C1" if v == "supported only in" else "")
          for v, s in zip(verdicts, ("paper_reproduction", "monte_carlo"))]
    row = ov.combine(BAND, fs, {"paper_reproduction", "monte_carlo"})
    assert row.verdict == expected
    names = {"paper_reproduction": "paper reproduction", "monte_carlo": "Monte Carlo"}
    if expected == "supported only in":
        held = [f"{names[f.study]}: " + (f.scope or "wherever it tested") for f in fs
                if f.verdict in ("supported", "supported only in")]
        assert row.scope == "; ".join(held)
    else:
        assert row.scope == ""
    # every place where it fails is named, with its study
    failing = [f for f in fs if f.verdict in ("supported only in", "not supported", "refuted")]
    assert row.fails_in == tuple(f"{names[f.study]}: run X" for f in failing)
    assert [e.study for e in row.evidence] == ["paper_reproduction", "monte_carlo"]


@pytest.mark.parametrize(("grades", "verdicts", "expected"), [
    (("simulated", "sampled"), ("supported", "supported"), "simulated"),  # needs both: the weaker
    (("proven", "sampled"), ("supported", "supported only in"), "sampled"),
    (("sampled", "bounded"), ("supported", "not checkable"), "sampled"),  # the undecided one does not count
    (("counterexample", "sampled"), ("refuted", "refuted"), "counterexample"),  # one refutation suffices
    (("sampled", "proven"), ("refuted", "supported"), "sampled"),  # only the refuting findings grade a refutation
    (("sampled", "sampled"), ("not checkable", "not checkable"), "not_checkable"),
])
def test_a_claims_grade_comes_from_its_findings(grades, verdicts, expected):
    fs = [_f("sim.band", v, s, scope="C1" if v == "supported only in" else "", grade=g)
          for g, v, s in zip(grades, verdicts, ("paper_reproduction", "monte_carlo"))]
    assert ov.combine(BAND, fs, {"paper_reproduction", "monte_carlo"}).grade == expected


def test_any_study_kind_is_combined_the_same_way():
    """A kind the overview does not list (a robust-stability study, say) weighs like the five: no per-kind rule."""
    robust = claim("sim.stability_robustness")
    fs = [_f(robust.id, "supported", "robust_stability", grade="proven"),
          _f(robust.id, "not supported", "margins")]
    row = ov.combine(robust, fs, {"margins", "robust_stability"})
    assert row.verdict == "supported only in" and row.grade == "sampled"
    assert row.scope == "robust stability: wherever it tested" and row.fails_in == ("margins: run X",)
    assert ov.combine(robust, fs[:1], {"robust_stability"}).grade == "proven"


def test_a_finding_cannot_be_supported_where_a_run_contradicts_it_and_states_its_grade():
    with pytest.raises(ValueError, match="fails_in must be empty for a 'supported' finding"):
        Finding("sim.band", "supported", "s.", fails_in=("V1",), grade="simulated")
    with pytest.raises(ValueError, match=r"Finding.grade must be one of \['proven'"):
        Finding("sim.band", "supported", "s.", grade="simulation")
    with pytest.raises(ValueError, match="'not_checkable' exactly when the verdict is 'not checkable'"):
        Finding("sim.band", "not checkable", "s.", grade="simulated")
    with pytest.raises(ValueError, match="'not_checkable' exactly when the verdict is 'not checkable'"):
        Finding("sim.band", "supported", "s.", grade="not_checkable")
    with pytest.raises(TypeError, match="grade"):
        Finding("sim.band", "supported", "s.")  # every study states the grade


def test_a_variant_that_contradicts_the_claim_keeps_it_from_supported():
    """The class of issue 27: every condition keeps the band, the configuration as printed (a variant) reaches
    its edge at t = 5 s; the Monte Carlo samples all keep it. The paper study's finding and the overview's verdict
    must say "supported only in" the conditions, and name the variant where it fails."""
    from tests.paper_results import make_result, make_run

    ok = [make_run(f"C{k} condition") for k in (1, 2, 3)]
    v2 = make_run("V2 raw square waves only", group="variant", success=False, band_left=True)
    paper = {f.claim_id: f for f in make_result(*ok, v2).findings()}
    band = paper["sim.band"]
    assert band.verdict == "supported only in" and band.fails_in == ("V2 raw square waves only",)
    assert band.scope == "C1 condition, C2 condition, C3 condition"
    assert "stopped at t = 5 s: reached the band edge" in band.summary
    mc = _f("sim.band", "supported", "monte_carlo")
    row = ov.combine(BAND, [dataclasses.replace(band, study="paper_reproduction"), mc],
                     {"paper_reproduction", "monte_carlo"})
    assert row.verdict == "supported only in"
    assert row.fails_in == ("paper reproduction: V2 raw square waves only",)
    # without the variant the same conditions support it
    assert {f.claim_id: f for f in make_result(*ok).findings()}["sim.band"].verdict == "supported"


def test_the_studies_own_verdict_words_map_once():
    from kkv_analysis.studies.proof_audit import study as proof_audit

    words = ov.verdict_words({"proof_audit": proof_audit, "paper_reproduction": object()})
    assert {(w.word, w.overview) for w in words} == set(proof_audit.TO_OVERVIEW.items())
    assert all(w.study == "proof_audit" for w in words)
    bad = type("M", (), {"TO_OVERVIEW": {"holds": "true"}})
    with pytest.raises(ValueError, match=r"x.TO_OVERVIEW\['holds'\] must be one of"):
        ov.verdict_words({"x": bad})


def test_a_study_without_a_finding_is_said_and_other_claims_are_ignored():
    fs = [_f("sim.band", "supported", "paper_reproduction"), _f("sim.tracking", "refuted", "paper_reproduction")]
    row = ov.combine(BAND, fs, {"paper_reproduction", "monte_carlo"})
    assert row.verdict == "supported" and len(row.findings) == 1
    assert row.evidence[-1] == Evidence("monte_carlo", "—", "this study gives no finding on the claim")
    # a study that did not run is not named
    row = ov.combine(BAND, fs, {"paper_reproduction"})
    assert all(e.study == "paper_reproduction" for e in row.evidence)
    assert ov.combine(BAND, [], set()).verdict == "not checkable"


def _result(verdicts, quick=False):
    rows = []
    for c, v in zip(CLAIMS, verdicts):
        scope = "C1" if v == "supported only in" else ""
        f = _f(c.id, v, c.answered_by[0], scope=scope, summary=f"deciding number of {c.label}.")
        rows.append(ov.combine(c, [f], set(c.answered_by)))
    used = tuple(ov.StudyUsed(k, f"{k}.toml", f"{k}.json", "ab" * 32, quick) for k in ov.STUDY_ORDER)
    from kkv_analysis.studies.proof_audit import study as proof_audit

    return ov.OverviewResult(title="Overview", source="overview.toml", quick=quick, studies=used, claims=tuple(rows),
                             provenance={"project_version": "0", "git_commit": "abc", "python": "3",
                                         "config_sha256": "0" * 64},
                             verdict_words=ov.verdict_words({"proof_audit": proof_audit}))


def test_answer_counts_every_verdict_and_names_what_fails():
    verdicts = [VERDICTS[k % len(VERDICTS)] for k in range(len(CLAIMS))]
    res = _result(verdicts)
    text = "".join(map(str, ov_report().answer(res)))
    counts = {v: verdicts.count(v) for v in VERDICTS}
    refuted = [c.label for c, v in zip(CLAIMS, verdicts) if v == "refuted"]
    assert text.startswith(f"Not as the paper states it: of the paper's {len(CLAIMS)} claims we check, "
                           f"{counts['supported']} hold wherever the studies tested them, "
                           f"{counts['supported only in']} only in some of the runs that test them, "
                           f"{counts['not supported']} are not supported and {counts['refuted']} are refuted (")
    assert all(label in text for label in refuted)
    assert f"; {counts['not checkable']} cannot be decided by numbers." in text
    # the qualification: the strongest grade any decided verdict reaches (here the constructed studies' sampled)
    assert "No verdict is stronger than sampled evidence (checked at random or grid points only)" in text
    assert text.count(". ") <= 2  # two sentences (the counts, the qualification)


def test_the_answer_word_follows_the_verdicts():
    n = len(CLAIMS)
    assert "".join(map(str, ov_report().answer(_result(["supported"] * n)))).startswith("Yes, wherever it was tested")
    assert "".join(map(str, ov_report().answer(_result(["supported"] * (n - 1) + ["supported only in"])))).startswith(
        "Only in part")
    assert "".join(map(str, ov_report().answer(_result(["supported"] * (n - 1) + ["not supported"])))).startswith(
        "Not as the paper states it")


def ov_report():
    from kkv_analysis.studies.overview import report as overview_report

    return overview_report


def test_overview_pdf_from_a_constructed_result(tmp_path):
    res = _result(["supported"] * 5 + ["refuted"] * 5 + ["not supported"] * 5)
    pages = [" ".join(p.extract_text().split()) for p in pypdf.PdfReader(ov.render(res, tmp_path / "o.pdf")).pages]
    text = " ".join(pages)
    page1 = pages[0]
    # page 1: the answer, then the verdict table with its grade column, then (page 1 or 2) the evidence figure
    assert page1.index("Can this design be trusted?") < page1.index("Not as the paper states it: of the paper's 15")
    assert page1.index("of the paper's 15") < page1.index("verdict grade where it holds and where it fails")
    assert "Figure 1: The claims against the evidence" in " ".join(pages[:2])
    assert text.index("Table 1") < text.index("Figure 1")
    assert "refuted" in page1 and claim("proof.theorem1").label in text
    assert "deciding number of " + claim("proof.theorem1").label in text
    for raw in ("True", "False", "None", "sim.band", "proof.theorem1", "paper_reproduction:", "see the JSON",
                "not_checkable"):
        assert raw not in text, raw
    assert not re.search(r"\b(nan|inf)\b", text)
    # the method states the one mapping of the audit's words and every grade's meaning, once
    assert text.count("The one mapping from a study's own verdict words to the overview's") == 1
    from kkv_analysis.evidence import GRADE_MEANINGS

    assert all(m in text for m in GRADE_MEANINGS.values())


def test_claims_list_of_the_json(tmp_path):
    from kkv_analysis.report.typed import result_from_json, result_to_json

    res = _result(["supported"] * len(CLAIMS))
    data = result_to_json(res)
    assert [c["id"] for c in data["claims"]] == [c.id for c in CLAIMS]
    for c in data["claims"]:
        assert {"id", "claim", "source", "verdict", "evidence"} <= set(c)
        assert c["evidence"] and {"study", "item", "text"} == set(c["evidence"][0])
    assert result_from_json(ov.OverviewResult, data) == res


def test_shipped_overview_file_loads_all_five_studies(repo):
    module, cfg, _ = load_study(repo / "studies" / "overview.toml")
    assert module is ov and [k for k, _ in cfg.studies] == list(ov.STUDY_ORDER) and cfg.reuse is True


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace('margins = "margins.toml"\n', ""), "missing required key 'studies.margins'"),
    (lambda t: t.replace('margins = "margins.toml"', 'margins = "monte_carlo.toml"'),
     "studies.margins = 'monte_carlo.toml' is a study of kind 'monte_carlo', not 'margins'"),
    (lambda t: t.replace('margins = "margins.toml"', 'margins = "nope.toml"'),
     "studies.margins = 'nope.toml': no such study file"),
    (lambda t: t.replace("reuse = true", 'reuse = "yes"'), "study.reuse must be true or false; got 'yes'"),
    (lambda t: t + "extra = 1\n", "unknown key 'studies.extra'"),
])
def test_bad_overview_files_are_named(repo, tmp_path, edit, message):
    import shutil

    for p in (repo / "studies").glob("*.toml"):
        shutil.copy(p, tmp_path / p.name)
    path = tmp_path / "overview.toml"
    path.write_text(edit((repo / "studies" / "overview.toml").read_text()))
    # a value outside its domain (study.reuse = "yes") is a ParameterError, as in every kind that declares its
    # settings; a malformed file is a ConfigError; the message is the same
    with pytest.raises((ConfigError, ParameterError), match=message.replace("(", r"\(").replace(")", r"\)")):
        load_study(path)


def test_every_claim_has_a_label():
    assert all(c.label for c in CLAIMS)
