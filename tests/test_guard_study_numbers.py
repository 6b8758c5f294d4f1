"""Guards on the deciding numbers the paper-reproduction and method-comparison findings quote (issue 34).

Each claim is about the worst case, so each finding quotes a worst value over runs and axes: the least
band distance, the largest error, the largest error after the transient, the disturbance threshold from
the narrowest band; and the comparison quotes the range of ratios comparator / proposed and, when every
axis is equal, the largest deviation from 1 either way. The runs below put the extreme on a middle axis of
a middle run, with a stopped run holding an even more extreme value that must not count (only completed
runs decide the number), so that a slip taking the first, the last, the other side or every run quotes
another number.

Inventory (function: the reduction; the input that separates the alternatives):

==========================================  ===============================================  =================
function                                    reduction                                        made to differ
==========================================  ===============================================  =================
paper_result._deciding_number               min of min / max of max over completed runs     stopped run's
                                                                                             value more extreme
paper_result.verdicts (disturbance)         threshold fraction x the narrowest band axis    bands differ per axis
comparison_result.comparator_range_text     min..max of finite ratios; equal: max |r - 1|   dev below 1 largest
comparison_result.findings (disturbance)    largest max |e| after the transient             in the middle
comparison_result.band_words                summed time outside, worst excess               per-axis values
==========================================  ===============================================  =================
"""

from __future__ import annotations

import math

from kkv_analysis.studies.method_comparison.result import AxisRatio, PairJudgement, band_words, comparator_range_text
from kkv_analysis.studies.paper_reproduction.result import _deciding_number
from tests.paper_results import make_result, make_run


def _runs():
    return [make_run("C1 a", max_err=(0.3, 1.2, 0.4), after=(0.02, 0.05, 0.01), band_distance=(0.9, 0.4, 0.8)),
            make_run("C2 b", max_err=(0.5, 1.7234, 0.2), after=(0.01, 0.08123, 0.03),
                     band_distance=(0.7, 0.2468, 0.6)),
            make_run("C3 c", max_err=(0.6, 0.9, 0.1), after=(0.04, 0.02, 0.03), band_distance=(0.5, 0.6, 0.45)),
            # stopped: more extreme everywhere, but it does not decide the quoted number
            make_run("V1 d", group="variant", success=False, max_err=(9.0, 9.0, 9.0), after=(5.0, 5.0, 5.0),
                     band_distance=(0.0, 0.0, 0.0))]


def test_the_deciding_numbers_are_the_worst_over_the_completed_runs():
    runs = _runs()
    # by hand over C1-C3: least band distance min(0.4, 0.2468, 0.45) = 0.2468 (C2's middle axis); largest error
    # max(1.2, 1.7234, 0.9) = 1.7234; largest after the transient max(0.05, 0.08123, 0.04) = 0.08123; each
    # quoted to 3 significant digits
    assert _deciding_number("constraint", runs) == "; least distance to the band edge over the completed runs 0.247°"
    assert _deciding_number("error_2deg", runs) == "; largest tracking error 1.72° (bound 2°)"
    assert _deciding_number("disturbance", runs) == "; largest error after the transient 0.0812°"
    assert _deciding_number("tracking", runs) == ""
    assert _deciding_number("constraint", runs[3:]) == ""  # no completed run: no number


def test_the_disturbance_threshold_is_the_fraction_of_the_narrowest_band_axis():
    # frac 0.05, bands (2, 1.2, 3) deg: threshold 0.05 * 1.2 = 0.06 deg. Run A's worst late error 0.059 holds
    # (just inside), run B's 0.061 fails (just outside); with the widest axis (3 deg -> 0.15) both would hold
    a = make_run("C1 a", band=(2.0, 1.2, 3.0), after=(0.01, 0.059, 0.02))
    b = make_run("C2 b", band=(2.0, 1.2, 3.0), after=(0.061, 0.01, 0.02))
    res = make_result(a, b, frac=0.05)
    v = res.verdict("disturbance")
    assert v.supported_in == ("C1 a",)
    assert "(threshold 0.06°)" in next(e.numbers for e in v.evidence if e.run == "C2 b")


def _cell(ratio, outcome):
    return AxisRatio("pitch", 1.0, ratio, ratio, outcome)


def _pair(comparator, cells):
    return PairJudgement("A", comparator, "mixed", "", tuple(cells))


def test_the_comparator_range_spans_the_finite_ratios_and_names_the_largest_deviation():
    pairs = [_pair("DOBC", [_cell(1.8, "proposed better"), _cell(0.7, "comparator better"),
                            _cell(math.nan, "not comparable")]),
             _pair("DOBC", [_cell(3.2, "proposed better"), _cell(1.1, "proposed better")]),
             _pair("other", [_cell(9.0, "proposed better")])]
    # DOBC's finite ratios {1.8, 0.7, 3.2, 1.1}: 0.7 to 3.2 (neither first nor last); "other" left out
    assert comparator_range_text(pairs, "DOBC") == "DOBC / proposed from 0.7 to 3.2"
    eq = [_pair("W", [_cell(1.01, "equal"), _cell(0.97, "equal"), _cell(1.02, "equal")])]
    # every axis equal: the largest |ratio - 1| is 0.03, from the ratio below 1 (the largest ratio is 1.02)
    assert comparator_range_text(eq, "W") == "W within 3 % of the proposed law (ratio 0.97 to 1.02)"
    assert comparator_range_text([_pair("W", [_cell(math.nan, "not comparable")])], "W") == "W: not comparable"


def test_band_words_sum_the_time_outside_and_name_the_worst_excess():
    from tests.test_comparison_report import DOBC, _run

    # count per axis (1, 4, 2): 0.25 s each -> 1.75 s outside; worst excess 0.5 deg per count -> max 2 deg (pitch
    # the middle axis); 7 excursions in all
    r = _run("A", DOBC, (0.3,) * 3, (3,) * 3, method="dobc", count=(1, 4, 2))
    text = band_words(r)
    assert text == ("DOBC 7 sampled excursions outside the band, 1.75 s outside, worst 2 deg beyond the edge")


def test_the_comparison_disturbance_finding_quotes_the_largest_late_error_of_the_runs_that_ran_on():
    from tests.test_comparison_report import DOBC, PROPOSED, WITHOUT, _by_claim, _run
    from tests.test_comparison_report import make_result as comparison_result

    runs = []
    lates = {"A": (0.05, 0.1, 0.02), "B": (0.03, 0.15, 0.04), "C": (0.01, 0.02, 0.05)}
    for s, late in lates.items():
        runs += [_run(s, PROPOSED, late, (1,) * 3), _run(s, DOBC, (0.3,) * 3, (3,) * 3, method="dobc"),
                 _run(s, WITHOUT, (0.3,) * 3, (3,) * 3)]
    # a stopped proposed run with a larger value: it fails, and its number is not a post-transient error
    runs += [_run("D", PROPOSED, (0.9,) * 3, (1,) * 3, stop_at=5.0), _run("D", DOBC, (0.3,) * 3, (3,) * 3,
                                                                          method="dobc"),
             _run("D", WITHOUT, (0.3,) * 3, (3,) * 3)]
    f = _by_claim(comparison_result(runs, ["A", "B", "C", "D"], tol=0.12))["sim.disturbance"]
    # by hand: tolerance 0.12 deg; A (0.1) and C (0.05) hold, B (0.15) does not, D stopped; largest of A-C 0.15
    assert f.verdict == "supported only in" and f.scope == "A, C"
    assert "in 2 of 4 scenarios (largest 0.15 deg)" in f.summary
    assert f.fails_in == ("B", "D")
