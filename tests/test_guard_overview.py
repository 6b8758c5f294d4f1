"""Guards on the overview's choices a reader sees: which grade is "the strongest", which claim is "central",
which qualifications are listed, and how a chain of grades is combined (issue 34).

tests/test_overview.py covers :func:`~kkv_analysis.studies.overview.combine`'s verdict rule; its answer
test gives every claim the same grade, so the strongest and the weakest grade coincide there. Here the
alternatives differ on purpose.

Inventory (function: the reduction; the input that separates the alternatives):

===================================  ===========================================  ===============================
function                             reduction                                    alternatives made to differ
===================================  ===========================================  ===============================
evidence.weakest                     max over GRADES order                        strongest vs weakest, order
overview.combine (grade, rests_on)   refuted: strongest refuting; else weakest    two refuting grades differ
overview_report.answer               "no verdict stronger than" the best grade    claims graded proven...sampled
overview_report._central             most severe verdict resting on a choice      severe claim later in order
overview_report._rests               a qualification another extends left out     prefix vs extension
overview_report._few                 the first ``keep`` names and the rest count  keep + 1 vs keep + 2 names
===================================  ===========================================  ===============================
"""

from __future__ import annotations

import pytest

from kkv_analysis.evidence import GRADES, weakest
from kkv_analysis.report.typed import Evidence, Finding
from kkv_analysis.studies.overview import study as ov
from kkv_analysis.studies.overview import report as rep
from kkv_analysis.studies.claims import CLAIMS, claim


def _f(cid, verdict, study, grade, rests_on="", scope="", fails_in=None):
    if fails_in is None:
        fails_in = () if verdict in ("supported", "not checkable") else ("run X",)
    return Finding(cid, verdict, "s.", (Evidence(study, "item", "n"),), scope=scope, study=study,
                   fails_in=fails_in, rests_on=rests_on, grade=grade)


def test_weakest_is_the_last_in_grade_order_whatever_the_input_order():
    # GRADES strongest first: proven < counterexample < bounded < searched < sampled < simulated < not_checkable
    assert weakest(["sampled", "proven", "bounded"]) == "sampled"
    assert weakest(["bounded", "searched"]) == "searched" and weakest(["searched", "bounded"]) == "searched"
    assert weakest(["simulated", "sampled"]) == "simulated"
    assert weakest(iter(["proven", "counterexample"])) == "counterexample"
    with pytest.raises(ValueError, match=r"grades\[\] must be one of"):
        weakest(["proven", "exact"])


def test_a_refutation_takes_its_strongest_refuting_grade_and_a_support_its_weakest():
    band = claim("sim.band")
    fs = [_f(band.id, "refuted", "monte_carlo", "sampled"), _f(band.id, "refuted", "paper_reproduction", "proven")]
    row = ov.combine(band, fs, {"monte_carlo", "paper_reproduction"})
    assert row.verdict == "refuted" and row.grade == "proven"  # min over GRADES: one proven refutation suffices
    fs = [_f(band.id, "supported", "monte_carlo", "sampled"), _f(band.id, "supported", "paper_reproduction", "proven")]
    assert ov.combine(band, fs, set()).grade == "sampled"


def test_rests_on_is_named_per_study_once_and_only_for_decided_findings():
    band = claim("sim.band")
    fs = [_f(band.id, "supported", "monte_carlo", "sampled", rests_on="the box of Table 1"),
          _f(band.id, "supported", "paper_reproduction", "simulated", rests_on="the reconstruction of (12)"),
          _f(band.id, "not checkable", "margins", "not_checkable", rests_on="ignored")]
    row = ov.combine(band, fs, set())
    assert row.rests_on == ("Monte Carlo: the box of Table 1", "paper reproduction: the reconstruction of (12)")
    row = ov.combine(band, fs[:1] * 2, set())
    assert row.rests_on == ("Monte Carlo: the box of Table 1",)


def _row(c, verdict, grade, rests_on=()):
    return ov.ClaimRow(id=c.id, claim=c.words, source=c.source, verdict=verdict, scope="", evidence=(),
                       findings=(), grade=grade, fails_in=(), rests_on=tuple(rests_on))


def _result(rows):
    return ov.OverviewResult(title="Overview", source="overview.toml", quick=False, studies=(), claims=tuple(rows),
                             provenance={"project_version": "0", "git_commit": "abc", "python": "3",
                                         "config_sha256": "0" * 64})


def test_the_answer_names_the_strongest_grade_any_verdict_reaches():
    # grades across claims: sampled, proven, simulated, not_checkable: the strongest decided one is "proven"
    rows = [_row(CLAIMS[0], "supported", "sampled"), _row(CLAIMS[1], "supported", "proven"),
            _row(CLAIMS[2], "supported", "simulated"), _row(CLAIMS[3], "not checkable", "not_checkable")]
    text = "".join(map(str, rep.answer(_result(rows))))
    assert "No verdict is stronger than proven evidence" in text
    # without the proven claim: sampled (GRADES index 4) beats simulated (5)
    text = "".join(map(str, rep.answer(_result([rows[0], rows[2], rows[3]]))))
    assert "No verdict is stronger than sampled evidence" in text
    # nothing decided: no qualification sentence at all
    text = "".join(map(str, rep.answer(_result([rows[3]]))))
    assert "stronger than" not in text and text.startswith("This overview cannot tell")


def test_the_central_qualification_is_the_most_severely_judged_claim_resting_on_a_choice():
    a, b, c, d = CLAIMS[:4]
    rows = [_row(a, "supported", "sampled", ["Monte Carlo: the box"]),
            _row(b, "supported only in", "sampled", ["margins: the trim"]),
            _row(c, "not supported", "sampled", ["paper reproduction: the reconstruction", "x: second"]),
            _row(d, "refuted", "proven")]  # refuted but resting on nothing: not central
    assert rep._central(_result(rows)) == (c.label, "the reconstruction")
    # between two equally severe claims, the first in claim order
    rows2 = [_row(a, "supported only in", "sampled", ["s: first"]), _row(b, "supported only in", "sampled", ["s: 2nd"])]
    assert rep._central(_result(rows2)) == (a.label, "first")
    # a refuted one resting on a choice outranks a not supported one listed before it
    rows3 = [rows[2], _row(d, "refuted", "proven", ["audit: the rounding"])]
    assert rep._central(_result(rows3)) == (d.label, "the rounding")
    assert rep._central(_result([rows[3]])) is None
    assert rep._central(_result([_row(a, "not checkable", "not_checkable", ["s: x"])])) is None
    # the answer's sentence names that claim and that qualification, in that order
    text = "".join(map(str, rep.answer(_result(rows))))
    assert f"above all, the verdict on {c.label} rests on the reconstruction." in text


def _finding(verdict, study, grade, scope="", fails_in=()):
    return Finding("sim.band", verdict, "s.", (), scope=scope, study=study, fails_in=fails_in, grade=grade)


def test_where_lists_the_decided_findings_only():
    band = claim("sim.band")
    row = ov.combine(band, [_finding("supported only in", "monte_carlo", "sampled", scope="C1 nominal, C2 wind",
                                     fails_in=("C3 gust",)),
                            _finding("not checkable", "paper_reproduction", "not_checkable")], set())
    # by hand: the Monte Carlo finding holds in C1, C2 and fails in C3; the undecided one is not listed
    assert rep._where(row) == "holds: Monte Carlo: C1, C2. fails: Monte Carlo: C3"
    row = ov.combine(band, [_finding("supported", "monte_carlo", "sampled"),
                            _finding("not supported", "paper_reproduction", "simulated", fails_in=("V1 raw",))], set())
    assert rep._where(row) == "holds: Monte Carlo: everywhere it tested. fails: paper reproduction: V1"
    nothing = ov.combine(band, [_finding("not checkable", "monte_carlo", "not_checkable")], set())
    assert rep._where(nothing) == "no study could decide it"


def test_a_qualification_that_another_extends_is_listed_once_as_the_longer():
    a, b = CLAIMS[:2]
    rows = [_row(a, "supported", "sampled", ["margins: the trim", "margins: the trim at 2 km"]),
            _row(b, "supported", "sampled", ["margins: the trim", "audit: other"])]
    assert rep._rests(_result(rows)) == ["margins: the trim at 2 km", "audit: other"]


def test_few_keeps_a_list_of_keep_plus_one_and_shortens_a_longer_one():
    assert rep._few(("A", "B", "C", "D")) == "A, B, C, D"  # keep + 1 = 4 names: all (saying "1 more" saves nothing)
    assert rep._few(("A", "B", "C", "D", "E")) == "A, B, C and 2 more"
    assert rep._few(("C1 nominal", "V2 raw"), keep=1) == "C1, V2"


def test_grades_order_is_the_documented_one():
    # the order every reduction above relies on (evidence.py's module docstring)
    assert GRADES == ("proven", "counterexample", "bounded", "searched", "sampled", "simulated", "not_checkable")
