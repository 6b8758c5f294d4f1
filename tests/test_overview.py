"""The overview study: the combination rule, the answer on page 1, the claims list of overview.json, bad input."""

from __future__ import annotations

import re

import pypdf
import pytest

from kkv_analysis.errors import ConfigError
from kkv_analysis.report.typed import VERDICTS, Evidence, Finding
from kkv_analysis.studies import load_study
from kkv_analysis.studies import overview as ov
from kkv_analysis.studies.claims import CLAIMS, claim


def _f(cid, verdict, study, scope="", summary="s."):
    return Finding(cid, verdict, summary, (Evidence(study, "item", f"{study} number"),), scope=scope, study=study)


BAND = claim("sim.band")  # answered by the paper study and the Monte Carlo study


@pytest.mark.parametrize(("verdicts", "expected"), [
    (("supported", "supported"), "supported"),
    (("supported", "not checkable"), "supported"),  # an undecided study does not weaken a decided one
    (("not checkable", "not checkable"), "not checkable"),
    (("supported", "supported only in"), "supported only in"),
    (("supported only in", "not supported"), "not supported"),
    (("not supported", "refuted"), "refuted"),
    (("refuted", "supported"), "refuted"),
])
def test_the_most_severe_decided_finding_sets_the_verdict(verdicts, expected):
    fs = [_f("sim.band", v, s, scope="C1" if v == "supported only in" else "")
          for v, s in zip(verdicts, ("paper_reproduction", "monte_carlo"))]
    row = ov.combine(BAND, fs, {"paper_reproduction", "monte_carlo"})
    assert row.verdict == expected
    assert row.scope == ("Monte Carlo: C1" if expected == "supported only in" and verdicts[1] == "supported only in"
                         else "paper reproduction: C1" if expected == "supported only in" else "")
    assert [e.study for e in row.evidence] == ["paper_reproduction", "monte_carlo"]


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
    return ov.OverviewResult(title="Overview", source="overview.toml", quick=quick, studies=used, claims=tuple(rows),
                             provenance={"project_version": "0", "git_commit": "abc", "python": "3",
                                         "config_sha256": "0" * 64})


def test_answer_counts_every_verdict_and_names_what_fails():
    verdicts = [VERDICTS[k % len(VERDICTS)] for k in range(len(CLAIMS))]
    res = _result(verdicts)
    text = "".join(map(str, ov_report().answer(res)))
    counts = {v: verdicts.count(v) for v in VERDICTS}
    assert (f"Of the paper's {len(CLAIMS)} claims we check, {counts['supported']} are supported, "
            f"{counts['supported only in']} only under some conditions, {counts['not supported']} are not supported, "
            f"{counts['refuted']} are refuted and {counts['not checkable']} cannot be decided") in text
    refuted = [c for c, v in zip(CLAIMS, verdicts) if v == "refuted"]
    assert all(f"{c.label} (refuted)" in text for c in refuted)
    assert "What does not hold" in text


def ov_report():
    from kkv_analysis.studies import overview_report

    return overview_report


def test_overview_pdf_from_a_constructed_result(tmp_path):
    res = _result(["supported"] * 5 + ["refuted"] * 5 + ["not supported"] * 5)
    pages = [p.extract_text() for p in pypdf.PdfReader(ov.render(res, tmp_path / "o.pdf")).pages]
    page1 = " ".join(pages[0].split())
    assert page1.index("Can this design be trusted?") < page1.index("Of the paper's 15 claims")
    assert "refuted" in page1 and claim("proof.theorem1").label in " ".join(" ".join(pages).split())
    assert "deciding number of " + claim("proof.theorem1").label in " ".join(" ".join(pages).split())
    text = " ".join(" ".join(pages).split())
    for raw in ("True", "False", "None", "sim.band", "proof.theorem1", "paper_reproduction:", "see the JSON"):
        assert raw not in text, raw
    assert not re.search(r"\b(nan|inf)\b", text)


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
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_study(path)


def test_every_claim_has_a_label():
    assert all(c.label for c in CLAIMS)
