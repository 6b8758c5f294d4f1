"""The proof audit's typed result and report, from constructed items (no audit run, no simulation).

* the JSON round trip: ``load_result`` of the written JSON equals the result and renders to the same bytes;
* every report section renders from constructed items, and the PDF text holds no raw keys, Python literals,
  non-finite numbers, ASCII operators or pointers to the JSON;
* ``findings()``: each mapping from the audit's verdicts to the overview's vocabulary, the two claims read
  differently, and a real threshold (Assumption 3's rate ``gamma1 < 2 a_eta``) just inside and just outside;
* the number formatting of the curated rows and the paper references of the item ids.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pypdf
import pytest

from kkv_analysis.audit import assumptions as A
from kkv_analysis.audit.items import (
    FAILS,
    HOLDS,
    INCONCLUSIVE,
    REGION,
    UNCHECKABLE,
    AuditItem,
    Curve,
    Panel,
    Plot,
    Row,
    num,
    reference,
)
from kkv_analysis.report.jsonio import dumps, write_json
from kkv_analysis.report.typed import VERDICTS as OVERVIEW_VERDICTS
from kkv_analysis.report.typed import result_to_json
from kkv_analysis.report.typst_doc import Document
from kkv_analysis.scenario import Scenario
from kkv_analysis.studies import claims, load_result
from kkv_analysis.studies.proof_audit import study as pa

# ----------------------------------------------------------------------------- text checks of a PDF

#: snake_case or dotted identifiers (``max_abs_diff``, ``f5_vs_eq1.max_abs_diff``) as they would leak from a dict
_RAW_KEY = re.compile(r"\b[a-z][a-z0-9]*(?:[_.][a-z0-9]+)*_[a-z0-9]+\b|\b[a-z]+[0-9]*\.[a-z_]+[a-z0-9_]*\b")
_FORBIDDEN = re.compile(r"\b(?:True|False|None|nan|NaN|inf|Infinity)\b|\+-|>=|<=|see the JSON")


def pdf_text(path) -> str:
    return "\n".join(page.extract_text() for page in pypdf.PdfReader(path).pages)


def assert_clean_text(path) -> None:
    """No raw keys, Python literals, nan/inf, ASCII ``+-``/``>=``/``<=`` or "see the JSON" in the PDF's text."""
    text = pdf_text(path)
    # file names and versions are data, not keys (e.g. "proof_audit.toml" in the provenance)
    scrubbed = re.sub(r"\S+\.toml\b|\b(?:i\.e|e\.g)\.", "", text)
    keys = _RAW_KEY.findall(scrubbed)
    assert not keys, f"raw keys in the report: {sorted(set(keys))[:10]}"
    bad = _FORBIDDEN.findall(text)
    assert not bad, f"forbidden text in the report: {sorted(set(bad))}"


def test_the_text_checks_catch_what_they_are_for(tmp_path):
    # the checks themselves, on a document that has each defect once (and a clean one)
    for defect in ("f5_vs_eq1.max_abs_diff", "equal True", "value None", "x nan", "margin inf", "xi_d +- 2",
                   "a >= b", "(see the JSON)", "max_rel_diff"):
        doc = Document("t")
        doc.paragraph(f"evidence {defect} here")
        doc.write_pdf(tmp_path / "bad.pdf")
        with pytest.raises(AssertionError):
            assert_clean_text(tmp_path / "bad.pdf")
    doc = Document("t")
    doc.paragraph("the study file proof_audit.toml, margin 2.15 dB, γ ≥ 0")
    doc.write_pdf(tmp_path / "good.pdf")
    assert_clean_text(tmp_path / "good.pdf")


# ----------------------------------------------------------------------------- constructed results


#: a grade each verdict admits, for constructed items (the audit's own grades are tested in test_audit_grades.py)
_GRADE_OF = {HOLDS: "sampled", FAILS: "sampled", REGION: "sampled", INCONCLUSIVE: "simulated",
             UNCHECKABLE: "not_checkable"}


def _item(id_: str, verdict: str, *, region: str = "", headline: str = "", plot: Plot | None = None,
          evidence: dict | None = None, grade: str | None = None) -> AuditItem:
    return AuditItem(
        id_, f"Statement of {reference(id_)} with $x >= 0$.", "Method with $sum_i x_i$.", verdict,
        evidence=evidence or {"max_abs_diff": 1e-13, "worst_sample": {"xi": [0.1, 0.2, 0.3]}, "equal": True,
                              "bound": math.inf, "missing": math.nan},
        summary=f"Finding of {reference(id_)}: $gamma = 0.5 \"1/s\"$.",
        title=f"the title of {reference(id_)} with $Q$",
        rows=(Row("a quantity $lambda_min (Q)$", num(0.25, 4, "1/s"), "$> 0$ to hold"),
              Row("samples", num(400)), Row("no number", num(math.nan)), Row("unbounded", num(math.inf))),
        region=region or ("the ball ‖(ξ, ω)‖ ≤ 3.57" if verdict == REGION else ""),
        headline=headline or f"The headline of {reference(id_)}: γ = 0.5 1/s.",
        plot=plot,
        grade=grade or _GRADE_OF[verdict],
    )


_PLOT = Plot(panels=(Panel((Curve((0.0, 1.0, 2.0), (1.0, 0.5, 0.25), r"$V$ of (66)"),
                            Curve((0.0, 2.0), (0.3, 0.3), r"$\kappa$", "--", "C3"),
                            Curve((0.0, 1.0), (0.2, 0.1), "region", "fill", "C2")),
                           r"time $t$ [s]", r"$V$ [1]", yscale="log"),
                     Panel((Curve((0.0, 1.0), (-5.0, 1e3), "needed"),), r"$t$ [s]", r"$\varepsilon_f$ [1/s]",
                           yscale="symlog", linthresh=1.0)),
             caption="What the figure shows with $epsilon_f$; look at the peak.")

#: one item per verdict, and the items of every claim the audit answers
_VERDICT_OF = {"eq1-4": HOLDS, "eq5": FAILS, "lemma2": REGION, "lemma5": UNCHECKABLE, "eq67-trajectories": INCONCLUSIVE,
               "eq24": REGION, "eq24-26": REGION, "eq60-65": HOLDS, "sec4-actuator": FAILS, "assumption1": HOLDS,
               "assumption2": HOLDS, "assumption3": REGION, "eq30": FAILS, "eq30-decay": HOLDS, "eq68": FAILS,
               "eq68-recomputed": REGION, "theorem1": FAILS}


def _result(verdicts: dict[str, str] | None = None, **regions: str) -> pa.ProofAuditResult:
    verdicts = _VERDICT_OF if verdicts is None else verdicts
    items = []
    for k, (i, v) in enumerate(verdicts.items()):
        region = regions.get(i.replace("-", "_"), "")
        if i == "sec4-actuator" and v == FAILS and not region:
            region = "every u with ∂g/∂u ≠ 0"
        items.append(_item(i, v, region=region, plot=_PLOT if k in (2, 4) else None))
    return pa.ProofAuditResult(
        title="Proof audit", source="proof_audit.toml", quick=True, items=tuple(items),
        provenance=pa.Provenance("0.1.0", "0123456789abcdef0123456789abcdef01234567", "3.11.7", "ab" * 32,
                                 {"numpy": "2.4.6", "cvxpy": "1.9.3"}),
        quick_t_final=2.0)


def test_round_trip_equal_and_byte_identical_pdf(tmp_path):
    result = _result()
    write_json(tmp_path / "proof_audit.json", result_to_json(result))
    loaded = load_result(tmp_path / "proof_audit.json")
    assert isinstance(loaded, pa.ProofAuditResult)
    assert dumps(result_to_json(loaded)) == dumps(result_to_json(result))
    # the typed parts come back typed and equal (evidence is bulk JSON data: nan/inf as their strings)
    assert loaded.items[0].rows == result.items[0].rows and loaded.items[2].plot == result.items[2].plot
    assert isinstance(loaded.items[2].plot.panels[0].curves[0], Curve) and loaded.provenance == result.provenance
    assert loaded.items[0].evidence["missing"] == "nan" and loaded.items[0].evidence["bound"] == "inf"
    pa.render(result, tmp_path / "a.pdf")
    pa.render(loaded, tmp_path / "b.pdf")
    assert (tmp_path / "a.pdf").read_bytes() == (tmp_path / "b.pdf").read_bytes()


def test_every_section_renders_from_constructed_items_and_reads_clean(tmp_path):
    result = _result()
    pa.render(result, tmp_path / "r.pdf")
    reader = pypdf.PdfReader(tmp_path / "r.pdf")
    first = reader.pages[0].extract_text()
    assert "Bottom line" in first and "Every audited item, what fails first" in first
    text = pdf_text(tmp_path / "r.pdf")
    for section in ("Contents", "Results", "Method", "Configuration", "Reconstructions and deviations",
                    "Provenance", "Evidence of (5)", "Evidence of Lemma 2", "What the figure shows"):
        assert section in text, section
    # the curated rows with their units and thresholds, NaN as a dash and infinity as ∞
    assert "a quantity 𝜆min(𝑄) 0.25 1/s > 0 to hold\nsamples 400\nno number —\nunbounded ∞" in text
    # the hash in groups that fit the page, the region in words
    assert "abababababababab abababababababab" in text
    assert "the ball ‖(ξ, ω)‖ ≤ 3.57" in text
    # the bulk evidence stays in the JSON: the worst sample (0.1, 0.2, 0.3) is not printed
    assert "0.1, 0.2" not in text and "0.3]" not in text
    assert_clean_text(tmp_path / "r.pdf")


def test_every_item_needs_a_grade_its_verdict_admits_and_proven_needs_its_argument():
    with pytest.raises(ValueError, match="'x': grade must be one of"):
        AuditItem("x", "c", "m", HOLDS)  # no grade
    with pytest.raises(ValueError, match="'x': grade must be one of"):
        AuditItem("x", "c", "m", HOLDS, grade="not checkable")  # the vocabulary's word is not_checkable
    with pytest.raises(ValueError, match="'x': a 'holds' verdict admits"):
        AuditItem("x", "c", "m", HOLDS, grade="counterexample", evidence={"rigorous": [{"what": "w"}]})
    with pytest.raises(ValueError, match="'x': a 'holds' verdict admits"):
        AuditItem("x", "c", "m", HOLDS, grade="searched")  # a search never shows that a claim holds
    with pytest.raises(ValueError, match="'x': a 'fails' verdict admits"):
        AuditItem("x", "c", "m", FAILS, grade="proven", evidence={"rigorous": [{"what": "w"}]})
    with pytest.raises(ValueError, match="'x': grade 'proven' needs its exact or interval argument"):
        AuditItem("x", "c", "m", HOLDS, grade="proven")
    with pytest.raises(ValueError, match="'x': grade 'counterexample' needs"):
        AuditItem("x", "c", "m", FAILS, grade="counterexample", evidence={"rigorous": []})
    ok = AuditItem("x", "c", "m", HOLDS, grade="proven", evidence={"rigorous": [{"what": "w", "grade": "proven"}]})
    assert ok.to_dict()["grade"] == "proven"


def test_grade_counts_follow_the_items_on_page_one_and_in_the_table(tmp_path):
    result = _result()
    assert result.grade_counts["sampled"] == 15 and result.grade_counts["simulated"] == 1
    assert result.grade_counts["not_checkable"] == 1 and sum(result.grade_counts.values()) == len(result.items)
    text = "".join(str(p) for p in pa.bottom_line(result))
    assert "By how each verdict was established: " in text and "15 checked on samples only" in text
    assert [row[2] for row in pa._verdict_rows(result)][:2] == ["sampled", "sampled"]
    from kkv_analysis.errors import ReportError

    data = result_to_json(result)
    data["grade_counts"]["sampled"] = 14
    write_json(tmp_path / "proof_audit.json", data)
    with pytest.raises((ValueError, ReportError), match="grade_counts must match"):
        load_result(tmp_path / "proof_audit.json")


def test_counts_follow_the_items_and_a_tampered_json_is_refused(tmp_path):
    from kkv_analysis.errors import ReportError

    result = _result()
    assert result.counts == {v: list(_VERDICT_OF.values()).count(v) for v in pa.VERDICTS}
    data = result_to_json(result)
    assert data["counts"][FAILS] == 5
    data["counts"][FAILS] = 4
    write_json(tmp_path / "proof_audit.json", data)
    with pytest.raises((ValueError, ReportError), match="counts must match"):
        load_result(tmp_path / "proof_audit.json")


def test_verdict_table_leads_with_what_fails():
    rows = pa._verdict_rows(_result())
    order = [r[1] for r in rows]
    assert order == sorted(order, key=pa.SEVERITY.index)
    assert order[0] == FAILS and order[-1] == UNCHECKABLE


def test_plot_drawing_has_one_axes_per_panel_with_the_scales_asked():
    fig = pa.draw_plot(_PLOT)
    assert len(fig.axes) == 2
    assert fig.axes[0].get_yscale() == "log" and fig.axes[1].get_yscale() == "symlog"
    assert fig.axes[0].get_xlabel() == r"time $t$ [s]"


# ----------------------------------------------------------------------------- findings


def _finding(result, claim_id):
    found = {f.claim_id: f for f in result.findings()}
    return found.get(claim_id)


def test_findings_cover_every_claim_the_audit_answers():
    answered = {c.id for c in claims.CLAIMS if "proof_audit" in c.answered_by}
    assert set(pa.CLAIM_ITEMS) == answered
    got = _result().findings()
    assert {f.claim_id for f in got} == answered
    for f in got:
        assert f.verdict in OVERVIEW_VERDICTS and f.summary.endswith(".")
        assert re.search(r"\d", f.summary), f.summary  # the deciding number
        assert "$" not in f.summary and all("$" not in e.text for e in f.evidence)  # plain text
        assert all(e.study == "proof_audit" for e in f.evidence) and f.evidence


@pytest.mark.parametrize(("verdict", "expected"), [
    (HOLDS, "supported"), (REGION, "supported only in"), (FAILS, "refuted"), (INCONCLUSIVE, "not supported"),
    (UNCHECKABLE, "not checkable"),
])
def test_each_audit_verdict_maps_to_the_overview_vocabulary(verdict, expected):
    # Q of (30) rests on one item: its verdict decides alone
    result = _result({"eq30": verdict})
    f = _finding(result, "proof.q_matrix")
    assert f.verdict == expected
    assert (f.scope == "the ball ‖(ξ, ω)‖ ≤ 3.57") == (verdict == REGION)
    assert f.summary == "(30): the headline of (30): γ = 0.5 1/s."


def test_several_items_combine_to_the_most_severe():
    base = {"assumption1": HOLDS, "assumption2": HOLDS, "assumption3": HOLDS}
    assert _finding(_result(base), "proof.assumptions").verdict == "supported"
    region = _finding(_result({**base, "assumption3": REGION}, assumption3="the ball of radius 3.57"),
                      "proof.assumptions")
    assert region.verdict == "supported only in" and region.scope == "the ball of radius 3.57"
    assert "Assumption 3" in region.summary and "Assumption 1" not in region.summary
    # two items on a region: both regions, each named by its paper number, in one sentence
    two = _finding(_result({"eq24": REGION, "eq24-26": REGION}, eq24="band A", eq24_26="set B"), "design.mapping")
    assert two.verdict == "supported only in" and two.scope == "(24): band A; (24)\u2013(26): set B"
    assert two.summary.count(".") == 1 + two.summary.count("0.5")
    assert _finding(_result({**base, "assumption3": REGION, "assumption1": FAILS}), "proof.assumptions").verdict \
        == "refuted"
    assert _finding(_result({**base, "assumption2": INCONCLUSIVE, "assumption3": REGION}),
                    "proof.assumptions").verdict == "not supported"
    assert _finding(_result({**base, "assumption2": UNCHECKABLE}), "proof.assumptions").verdict == "supported"
    assert _finding(_result({"assumption2": UNCHECKABLE}), "proof.assumptions").verdict == "not checkable"
    assert pa.combine([HOLDS, UNCHECKABLE]) == HOLDS and pa.combine([UNCHECKABLE]) == UNCHECKABLE


@pytest.mark.parametrize("claim_id", sorted(pa.CLAIM_ITEMS))
@pytest.mark.parametrize("verdict", [HOLDS, FAILS, INCONCLUSIVE, REGION, UNCHECKABLE])
def test_one_mapping_of_the_audits_words_for_every_claim(claim_id, verdict):
    """An audit verdict becomes the same overview word whichever claim it decides (issue 27): a failing Theorem 1
    or a failing Sec. 4 actuator map is "refuted" like any other failing step (the overview says what refuted
    means: the statement, or a step of its argument, violated at a point), never read differently per claim."""
    deciding, _ = pa.CLAIM_ITEMS[claim_id]
    verdicts = {i: HOLDS for i in deciding}
    verdicts[deciding[-1]] = verdict
    regions = {deciding[-1].replace("-", "_"): "a region"} if verdict == REGION else {}
    f = _finding(_result(verdicts, **regions), claim_id)
    # the items combine to the most severe decided verdict (an uncheckable item beside holding ones: holds)
    combined = verdict if verdict != UNCHECKABLE or len(deciding) == 1 else HOLDS
    assert f.verdict == pa.TO_OVERVIEW[combined]
    # the grade is the weakest of the items at the claim's verdict; here every item at verdict v is graded
    # _GRADE_OF[v], so the claim's grade is that of its combined verdict
    assert f.grade == _GRADE_OF[combined]
    assert (pa.reference(deciding[-1]) in f.fails_in) is (verdict in (FAILS, INCONCLUSIVE, REGION))


def test_an_item_grade_is_used_when_the_audit_gives_one():
    item = _item("eq30", FAILS)
    graded = type("Graded", (), {"grade": "counterexample", "verdict": FAILS, "id": "eq30"})()
    assert pa.item_grade(item) == "sampled" and pa.item_grade(graded) == "counterexample"
    bad = type("Graded", (), {"grade": "certain", "verdict": FAILS, "id": "eq30"})()
    with pytest.raises(ValueError, match="audit item 'eq30' grade must be one of"):
        pa.item_grade(bad)


def test_missing_items_give_no_finding_and_an_item_without_headline_is_an_error():
    assert _result({"eq1-4": HOLDS}).findings() == []
    item = AuditItem("eq30", "c", "m", FAILS, summary="s", title="t", rows=(Row("x", "$1$"),), grade="sampled")
    result = pa.ProofAuditResult(title="t", source="s", quick=False, items=(item,), provenance=_result().provenance)
    with pytest.raises(ValueError, match="eq30.*headline"):
        result.findings()


def test_assumption3_rate_threshold_just_inside_and_just_outside():
    # (10) with V = eta^2/2 needs gamma1 < 2 a_eta (a_eta = 3 in Sec. 4): -(a - gamma1/2) eta^2 must dominate eta c
    s = Scenario()
    a = s.plant.eta_decay
    inside = A.assumption3(s, gamma1=2 * a * (1 - 1e-6))
    outside = A.assumption3(s, gamma1=2 * a)
    assert inside.verdict == REGION and outside.verdict == FAILS
    base = {i: _item(i, HOLDS) for i in ("assumption1", "assumption2")}
    prov = _result().provenance
    got_in = pa.ProofAuditResult(title="t", source="s", quick=False, items=(*base.values(), inside),
                                 provenance=prov).findings()
    got_out = pa.ProofAuditResult(title="t", source="s", quick=False, items=(*base.values(), outside),
                                  provenance=prov).findings()
    assert got_in[0].verdict == "supported only in" and "ball" in got_in[0].scope
    assert got_out[0].verdict == "refuted"


# ----------------------------------------------------------------------------- items, numbers, references


def test_item_validation_names_the_item():
    with pytest.raises(ValueError, match="'x'.*region is required"):
        AuditItem("x", "c", "m", REGION, grade="sampled")
    with pytest.raises(ValueError, match="'x'.*not allowed otherwise"):
        AuditItem("x", "c", "m", HOLDS, region="somewhere", grade="sampled")
    with pytest.raises(ValueError, match="'x'.*at most 8"):
        AuditItem("x", "c", "m", HOLDS, rows=tuple(Row(str(k), "1") for k in range(9)), grade="sampled")
    with pytest.raises(ValueError, match="unbalanced"):
        AuditItem("x", "c $x", "m", HOLDS, grade="sampled")
    with pytest.raises(ValueError, match="plain text"):
        AuditItem("x", "c", "m", HOLDS, headline="$x$", grade="sampled")
    with pytest.raises(ValueError, match="x has 2 points, y has 1"):
        Curve((0.0, 1.0), (1.0,))


def test_num_sets_numbers_as_typst_math_with_units():
    assert num(0.278464542761, 12) == "$0.278464542761$"
    assert num(1.4e-13, 2) == "$1.4 dot 10^(-13)$"
    assert num(1e-6, 2) == "$10^(-6)$" and num(-1e-6, 2) == "$-10^(-6)$"
    assert num(2000.99, 3) == "$2 dot 10^(3)$"
    assert num(400) == "$400$" and num(np.int64(7)) == "$7$"
    assert num(0.25, 4, "rad/s²") == '$0.25 "rad/s²"$'
    assert num(math.nan) == "\u2014" and num(math.inf) == "$oo$" and num(-math.inf) == "$-oo$"
    with pytest.raises(TypeError, match="truth value"):
        num(True)


def test_references_read_as_the_paper_numbers():
    assert [reference(i) for i in ("eq24-26", "eq12", "eq30-decay", "eq68-recomputed", "eq67-trajectories",
                                   "lemma1", "assumption3", "theorem1", "sec4-actuator")] == [
        "(24)\u2013(26)", "(12)", "(30), decay rate", "(68), recomputed", "(67) along runs", "Lemma 1",
        "Assumption 3", "Theorem 1", "Sec. 4, g(u)"]


def test_table_widths_are_validated_and_used():
    doc = Document("t")
    doc.table(["a", "b"], [[1, 2]], widths=["1fr", "3cm"])
    assert "columns: (1fr, 3cm,)" in doc.source()
    for bad in (["1fr"], ["wide", "auto"], ["1fr", "-2cm"]):
        with pytest.raises(ValueError, match="widths must be 2 entries"):
            Document("t").table(["a", "b"], [[1, 2]], widths=bad)
