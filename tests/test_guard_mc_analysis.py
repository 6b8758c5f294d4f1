"""Guards on the numbers a Monte Carlo report shows: every reduction of :mod:`kkv_analysis.montecarlo.analysis`.

Each test builds a handful of records by hand, on which the alternatives a plausible slip would pick differ
(smallest vs largest, first vs last, completed vs all, stable vs every finished sample), and writes the
expected value beside it, derived by hand (issue 34).

Inventory (function: the reduction; the input that separates the alternatives):

========================  =================================================  ==========================================
function                  reduction                                          alternatives made to differ
========================  =================================================  ==========================================
outcome_counts            order: completed first, then count down, name up   a failure more frequent than completed
failures_by_outcome       per failure: count, fraction of all, first times  min vs max stop time, first vs last message
metric_summary            finite values of simulated samples                 an error record and an inf value present
band_violation            k / n over simulated, min/median/max exit times    non-simulated record with a violation
ranking_metric            late max when any finite, else whole-run max       one finite late value among NaNs
worst_samples             largest first, ties lower index first, top count   ties, NaN and None values
sensitivity               order by abs(rho) on ``first``, then best rho      negative rho larger than positive one
quantiles                 interpolation with +inf                            a quantile next to +inf
margin_status_counts      stable first, then MARGIN_STATUSES order           error more frequent than stable
margin_summary            stable samples only, n_infinite                    an unstable sample's smaller value
margin_thresholds         over finished samples; no margins = not meeting    an "error" sample and an unstable one
worst_margin_samples      smallest first, ties lower index                   the largest and the smallest differ
========================  =================================================  ==========================================
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from kkv_analysis.linear.operating_point import WORST_KEYS
from kkv_analysis.montecarlo import analysis as an


def _rec(index, outcome="completed", params=None, **fields):
    r = {"index": index, "outcome": outcome, "params": params or {"a": float(index)}, "message": "",
         "diagnosis_time_s": None, "band_violation": False, "band_exit_time_s": None}
    r.update(fields)
    return r


# ----------------------------------------------------------------------------- outcomes


def test_outcome_counts_puts_completed_first_even_when_a_failure_is_more_frequent():
    recs = [_rec(0), *[_rec(i, "band_left") for i in (1, 2, 3)], _rec(4, "non_finite_state"),
            _rec(5, "non_finite_state"), _rec(6, "error")]
    # by hand: completed 1 (first whatever its count), band_left 3, non_finite_state 2, error 1
    assert list(an.outcome_counts(recs).items()) == [("completed", 1), ("band_left", 3), ("non_finite_state", 2),
                                                     ("error", 1)]
    # equal counts: by name (alphabetical), not by first appearance
    tie = [_rec(0, "zeta"), _rec(1, "alpha")]
    assert list(an.outcome_counts(tie)) == ["alpha", "zeta"]


def test_failures_by_outcome_reports_the_earliest_stop_and_the_first_sample():
    recs = [_rec(0), _rec(1), _rec(2, "band_left", message="first\nsecond line", diagnosis_time_s=9.0),
            _rec(3, "band_left", message="other", diagnosis_time_s=2.0),
            _rec(4, "band_left", message="third", diagnosis_time_s=4.0)]
    (row,) = an.failures_by_outcome(recs, max_indices=2)
    # by hand: 3 of 5 records; times {9, 2, 4}: min 2, median 4; the example is the first record's first line
    assert row["outcome"] == "band_left" and row["count"] == 3
    assert row["fraction"] == pytest.approx(3 / 5)
    assert row["indices"] == [2, 3]  # the first two, max_indices = 2
    assert row["example"] == "first"
    assert row["time_min_s"] == 2.0 and row["time_median_s"] == 4.0
    # every outcome but "completed" gets a row, whichever side of "completed" its name sorts on
    recs += [_rec(5, "non_finite_state", message="nan"), _rec(6, "actuator_not_invertible", message="slope")]
    assert [r["outcome"] for r in an.failures_by_outcome(recs)] == ["band_left", "actuator_not_invertible",
                                                                    "non_finite_state"]


def test_metric_summary_keeps_the_simulated_finite_values_only():
    recs = [_rec(0, m=1.0), _rec(1, m=3.0), _rec(2, "band_left", m=8.0), _rec(3, "error", m=-100.0),
            _rec(4, m=math.inf), _rec(5, m=None)]
    s = an.metric_summary(recs, "m")
    # by hand: {1, 3, 8} (error record and inf/None out): mean 4, sample std sqrt(((-3)^2 + 1 + 16) / 2) = sqrt(13)
    assert s["n"] == 3 and s["min"] == 1.0 and s["max"] == 8.0 and s["median"] == 3.0
    assert s["mean"] == pytest.approx(4.0) and s["std"] == pytest.approx(math.sqrt(13.0))
    # numpy's linear rule: p05 at h = 0.1 between 1 and 3 -> 1.2; p95 at h = 1.9 between 3 and 8 -> 7.5
    assert s["p05"] == pytest.approx(1.2) and s["p95"] == pytest.approx(7.5)
    assert an.metric_summary([_rec(0, "error", m=1.0)], "m") == {"metric": "m", "n": 0}
    assert an.metric_summary([_rec(0, m=2.0)], "m")["std"] == 0.0
    # two values: the sample std |a - b| / sqrt(2) (the one-value rule must not reach n = 2)
    assert an.metric_summary([_rec(0, m=2.0), _rec(1, m=4.0)], "m")["std"] == pytest.approx(math.sqrt(2.0))


def test_band_violation_counts_over_simulated_samples_and_reports_the_exit_spread():
    recs = [_rec(0, band_violation=True, band_exit_time_s=5.0), _rec(1, "band_left", band_violation=True,
                                                                      band_exit_time_s=1.0),
            _rec(2, band_violation=True, band_exit_time_s=3.0), _rec(3), _rec(4, "error", band_violation=True,
                                                                             band_exit_time_s=0.1)]
    b = an.band_violation(recs)
    # by hand: the error record is not simulated: 3 violations of 4; exit times {5, 1, 3}
    assert (b["simulated"], b["violations"]) == (4, 3) and b["rate"] == pytest.approx(0.75)
    ci = stats.binomtest(3, 4).proportion_ci(method="exact")
    assert b["ci95"] == pytest.approx([ci.low, ci.high])
    assert b["exit_times_s"] == {"n": 3, "min": 1.0, "median": 3.0, "max": 5.0}
    assert an.band_violation([_rec(0, "error")]) == {"simulated": 0, "violations": 0, "exit_times_s": {"n": 0}}


def test_proportion_ci_is_clopper_pearson():
    # Clopper-Pearson from the beta quantiles: [B(0.025; k, n-k+1), B(0.975; k+1, n-k)]
    lo, hi = an.proportion_ci(2, 10)
    assert lo == pytest.approx(stats.beta.ppf(0.025, 2, 9)) and hi == pytest.approx(stats.beta.ppf(0.975, 3, 8))


# ----------------------------------------------------------------------------- ranking


def test_ranking_metric_prefers_the_late_error_as_soon_as_one_sample_has_it():
    late = "max_error_after_transient_deg"
    recs = [_rec(0, **{late: math.nan}), _rec(1, **{late: None}), _rec(2, **{late: 0.3})]
    assert an.ranking_metric(recs) == late
    assert an.ranking_metric(recs[:2]) == "max_error_deg"
    # a finite late value on a non-simulated record does not count
    assert an.ranking_metric([*recs[:2], _rec(3, "error", **{late: 0.3})]) == "max_error_deg"


def test_worst_samples_are_the_largest_with_ties_by_index():
    recs = [_rec(0, e=1.0), _rec(1, e=5.0), _rec(2, e=3.0), _rec(3, e=5.0), _rec(4, e=math.nan), _rec(5, e=None),
            _rec(6, "error", e=99.0)]
    # by hand: 5 (index 1), 5 (index 3), 3 (index 2); the error record, NaN and None out
    assert [r["index"] for r in an.worst_samples(recs, 3, "e")] == [1, 3, 2]
    assert [r["index"] for r in an.worst_samples(recs, 10, "e")] == [1, 3, 2, 0]


def test_sensitivity_orders_by_magnitude_of_rho_on_the_first_metric():
    # Spearman without ties: rho = 1 - 6 sum(d^2) / (n (n^2 - 1)), n = 5 -> denominator 120
    y = [10.0, 20.0, 30.0, 40.0, 50.0]
    a = [2.0, 1.0, 3.0, 5.0, 4.0]  # rank differences to y (1, -1, 0, 1, -1): sum 4 -> rho = 0.8
    b = [5.0, 4.0, 3.0, 2.0, 1.0]  # reversed: rho = -1
    recs = [_rec(i, params={"a": a[i], "b": b[i], "c": 7.0}, y=y[i]) for i in range(5)]
    rows = an.sensitivity(recs, (("y", "y"),), first="y")
    # c is constant: left out; b (|rho| = 1) before a (0.8) although a's rho is the larger signed value
    assert [r["parameter"] for r in rows] == ["b", "a"]
    assert rows[0]["rho"]["y"] == pytest.approx(-1.0) and rows[1]["rho"]["y"] == pytest.approx(0.8)
    assert rows[0]["n"] == 5
    assert an.sensitivity([], (("y", "y"),)) == []


def test_sensitivity_breaks_a_tie_on_first_by_the_strongest_other_metric():
    y = [1.0, 2.0, 3.0, 4.0, 5.0]
    r = [1.0, 3.0, 2.0, 5.0, 4.0]  # d = (0, 1, -1, 1, -1): rho(r, y) = 0.8
    p = [2.0, 1.0, 3.0, 5.0, 4.0]  # d = (1, -1, 0, 1, -1): rho(p, y) = 0.8
    q = [6.0 - v for v in r]  # rho(q, y) = -0.8: |rho| on y ties with p's
    # second metric w = r: rho(q, w) = -1; rho(p, w): d = (1, -2, 1, 0, 0), sum 6 -> 1 - 36/120 = 0.7
    recs = [_rec(i, params={"aa": p[i], "zz": q[i]}, y=y[i], w=r[i]) for i in range(5)]
    rows = an.sensitivity(recs, (("y", "y"), ("w", "w")), first="y")
    assert rows[0]["rho"]["y"] == pytest.approx(-0.8) and rows[1]["rho"]["w"] == pytest.approx(0.7)
    assert [r_["parameter"] for r_ in rows] == ["zz", "aa"]  # zz's best |rho| is 1, aa's 0.8: not by name
    # a full tie (both parameters the same column): by name
    recs = [_rec(i, params={"zz": y[i], "aa": y[i] + 0.5}, y=y[i]) for i in range(5)]
    assert [r_["parameter"] for r_ in an.sensitivity(recs, (("y", "y"),), first="y")] == ["aa", "zz"]
    # the default ``first`` is ranking_metric: the late error when present
    late = "max_error_after_transient_deg"
    recs = [_rec(i, params={"aa": p[i], "zz": q[i]}, **{late: r[i], "max_error_deg": y[i]}) for i in range(5)]
    # on the late error (= r): rho(zz) = -1, rho(aa) = 0.7 -> zz first; on max_error_deg both |rho| 0.8
    assert [r_["parameter"] for r_ in an.sensitivity(recs)][0] == "zz"


def test_sensitivity_needs_three_finite_pairs_and_a_varying_metric():
    recs = [_rec(i, params={"a": float(i)}, y=v) for i, v in enumerate([1.0, math.nan, 3.0, math.inf])]
    (row,) = an.sensitivity(recs, (("y", "y"),), first="y")
    assert row["rho"]["y"] is None  # two finite pairs
    recs = [_rec(i, params={"a": float(i)}, y=2.0) for i in range(4)]
    assert an.sensitivity(recs, (("y", "y"),), first="y")[0]["rho"]["y"] is None  # constant metric
    recs = [_rec(i, params={"a": float(i)}, y=float(i)) for i in range(3)]
    assert an.sensitivity(recs, (("y", "y"),), first="y")[0]["rho"]["y"] == pytest.approx(1.0)  # three: defined


# ----------------------------------------------------------------------------- margins


def test_quantiles_follow_numpy_and_reach_infinity_next_to_inf():
    v = [4.0, 1.0, 2.0, 3.0]
    assert an.quantiles(v, [0.0, 0.25, 0.5, 1.0]) == pytest.approx(list(np.quantile(v, [0.0, 0.25, 0.5, 1.0])))
    # sorted [1, 2, inf]: p = 0.25 -> h = 0.5 between 1 and 2 -> 1.5; p = 0.75 -> between 2 and inf -> inf
    assert an.quantiles([math.inf, 2.0, 1.0], [0.25, 0.5, 0.75, 1.0]) == [1.5, 2.0, math.inf, math.inf]
    with pytest.raises(ValueError, match="probabilities"):
        an.quantiles([1.0], [1.5])
    with pytest.raises(ValueError, match="NaN or -inf"):
        an.quantiles([1.0, -math.inf], [0.5])
    with pytest.raises(ValueError, match="at least one"):
        an.quantiles([], [0.5])


def _margins(status, alpha=None, diagnosis="", **over):
    m = {"status": status, "diagnosis": diagnosis}
    for k in WORST_KEYS:
        m[k] = None if status != "stable" else 10.0
    if status == "stable":
        m["disk_alpha_input_output"] = alpha
    m.update(over)
    return m


def test_margin_status_counts_order_by_status_not_by_count():
    recs = [_rec(0, margins=_margins("stable", 0.5)), *[_rec(i, margins=_margins("error", diagnosis=f"boom {i}\nx"))
                                                        for i in (1, 2, 3)],
            _rec(4, margins=_margins("unstable")), _rec(5)]
    rows = an.margin_status_counts(recs, max_indices=2)
    # by hand: stable 1, unstable 1, error 3 (MARGIN_STATUSES order); the record without margins out (n = 5)
    assert [(r["status"], r["count"]) for r in rows] == [("stable", 1), ("unstable", 1), ("error", 3)]
    assert rows[2]["fraction"] == pytest.approx(3 / 5) and rows[2]["indices"] == [1, 2]
    assert rows[2]["example"] == "boom 1"


def test_margin_summary_is_over_stable_samples_and_counts_infinite_ones():
    recs = [_rec(0, margins=_margins("stable", 0.4)), _rec(1, margins=_margins("stable", "inf")),
            _rec(2, margins=_margins("stable", 0.2)),
            _rec(3, margins=_margins("unstable", disk_alpha_input_output=0.01))]
    s = an.margin_summary(recs, "disk_alpha_input_output")
    # by hand: {0.2, 0.4, inf} (the unstable 0.01 out): min 0.2, median 0.4, max inf; p05 at h = 0.1: 0.22
    assert s["n"] == 3 and s["n_infinite"] == 1
    assert s["min"] == 0.2 and s["median"] == 0.4 and s["max"] == math.inf
    assert s["p05"] == pytest.approx(0.22) and s["p95"] == math.inf
    assert an.margin_summary([_rec(0, margins=_margins("unstable"))], "gain_margin_db_input") == {
        "key": "gain_margin_db_input", "n": 0, "n_infinite": 0}


def test_margin_thresholds_count_unstable_as_not_meeting_and_leave_errors_out():
    recs = [_rec(0, margins=_margins("stable", 0.5)), _rec(1, margins=_margins("stable", 0.2)),
            _rec(2, margins=_margins("unstable")), _rec(3, margins=_margins("error")),
            _rec(4, margins=_margins("stable", 0.3, gain_margin_db_input=1.0))]
    th = {"disk_alpha": 0.3, "gain_margin_db": 6.0}
    rows = {r["key"]: r for r in an.margin_thresholds(recs, th)}
    # denominator: 4 finished (error out). disk_alpha_input_output >= 0.3: samples 0 and 4 (0.3 just meets) -> 2;
    # gain_margin_db_input >= 6: samples 0 and 1 (sample 4 has 1 dB) -> 2; every threshold: only sample 0 -> 1
    assert rows["disk_alpha_input_output"]["meeting"] == 2 and rows["disk_alpha_input_output"]["n"] == 4
    assert rows["gain_margin_db_input"]["meeting"] == 2
    assert rows["all"]["meeting"] == 1 and rows["all"]["fraction"] == pytest.approx(0.25)
    assert rows["all"]["threshold"] is None and rows["gain_margin_db_input"]["threshold"] == 6.0
    assert "phase_margin_deg_input" not in rows  # no phase threshold given
    ci = stats.binomtest(1, 4).proportion_ci(method="exact")
    assert rows["all"]["ci95"] == pytest.approx([ci.low, ci.high])
    # just outside: the threshold 0.3000001 drops sample 4
    rows = {r["key"]: r for r in an.margin_thresholds(recs, {"disk_alpha": 0.3000001})}
    assert rows["disk_alpha_input_output"]["meeting"] == 1
    none = an.margin_thresholds([_rec(0, margins=_margins("error"))], th)
    assert none[-1]["n"] == 0 and "fraction" not in none[-1]


def test_worst_margin_samples_are_the_smallest_stable_ones():
    recs = [_rec(0, margins=_margins("stable", 0.5)), _rec(1, margins=_margins("stable", 0.1)),
            _rec(2, margins=_margins("stable", "inf")), _rec(3, margins=_margins("stable", 0.1)),
            _rec(4, margins=_margins("unstable", disk_alpha_input_output=0.0)),
            _rec(5, margins=_margins("stable", math.nan))]
    # by hand: 0.1 (index 1), 0.1 (index 3), 0.5; the unstable 0.0 and NaN out, inf last
    assert [r["index"] for r in an.worst_margin_samples(recs, 3)] == [1, 3, 0]
    assert [r["index"] for r in an.worst_margin_samples(recs, 9)] == [1, 3, 0, 2]
