"""Guards on the retune study's choices: the best compromise, the Pareto front, the margin shortfall and the
binding criteria (issue 34).

The designs below are built so that the best by one criterion is not the best by another: the design of
largest disk margin meets fewer criteria, two designs tie on criteria and differ in shortfall the other way
round from their margins, a repeated design appears twice, one design ties another on one objective only.
Expected choices follow the rules of :func:`kkv_analysis.studies.retune.best_compromise` and
:func:`~kkv_analysis.studies.retune.pareto_front` by hand.

Inventory (function: the reduction; the input that separates the alternatives):

=================  ==============================================================  ===========================
function           reduction                                                       made to differ
=================  ==============================================================  ===========================
best_compromise    feasible: max alpha, then lower index; else most criteria,      max alpha vs most criteria;
                   then least shortfall, then max alpha, then lower index;         ties on each key in turn
                   else the first design
pareto_front       non-dominated on (max alpha, min error), repeats once, by alpha  a tie on one objective
_shortfall         sum of max(0, 1 - value / threshold); not stable: every criterion values above and below
bindings           best value = max over designs; failing points of the compromise  the paper vs the best
=================  ==============================================================  ===========================
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from kkv_analysis.linear.operating_point import WORST_KEYS
from kkv_analysis.studies.retune import study as rt
from kkv_analysis.studies.retune.result import PointMargins


def _design(i, alpha, err, met, *, shortfall=None, ok=True, feasible=False, reduced=None):
    return rt.Design(index=i, generation=0, gains={}, criteria_met=met, criteria_total=55,
                     margin_shortfall=float(55 - met) if shortfall is None else shortfall,
                     disk_alpha_io_nominal=alpha, disk_alpha_io_worst=alpha, reduced_margins=reduced or {},
                     unstable_points=0, conditions=(), max_error_after_transient_deg=err, band_kept=ok,
                     tracking_ok=ok, margins_met=feasible, feasible=feasible, on_front=False)


def test_a_feasible_design_of_larger_margin_beats_one_meeting_more_and_ties_go_to_the_lower_index():
    ds = [_design(0, 0.3, 0.02, 50, feasible=True), _design(1, 0.5, 0.02, 45, feasible=True),
          _design(2, 0.5, 0.01, 55, feasible=True), _design(3, 0.9, 0.01, 40)]  # 3 is not feasible
    assert rt.best_compromise(ds) == 1  # alpha 0.5 (1 and 2 tie): the lower index; 3's 0.9 does not count


def test_without_a_feasible_design_the_most_criteria_then_the_least_shortfall_then_the_margin_decide():
    ds = [_design(0, 0.05, 0.02, 10), _design(1, 0.4, 0.02, 40, shortfall=2.0),
          _design(2, 0.1, 0.02, 40, shortfall=1.0), _design(3, 0.8, 0.02, 39, shortfall=0.5),
          _design(4, 0.9, 0.02, 55, ok=False)]
    # 4 breaks the band or tracking; of the rest 1 and 2 meet the most (40): the least shortfall (2) wins
    # although 1 has the larger margin and 3 the least shortfall of all
    assert rt.best_compromise(ds) == 2
    ds[2] = _design(2, 0.1, 0.02, 40, shortfall=2.0)  # now tied on shortfall too: the larger margin (1)
    assert rt.best_compromise(ds) == 1
    ds[2] = _design(2, 0.4, 0.02, 40, shortfall=2.0)  # tied on everything: the lower index
    assert rt.best_compromise(ds) == 1
    # nothing keeps band and tracking: the first design (the paper's gains); nothing at all: None
    assert rt.best_compromise([_design(0, 0.1, 0.1, 1, ok=False), _design(1, 0.9, 0.0, 55, ok=False)]) == 0
    assert rt.best_compromise([]) is None


def test_the_front_keeps_the_non_dominated_designs_once_ordered_by_margin():
    ds = [_design(0, 0.3, 0.02, 0), _design(1, 0.3, 0.01, 0),  # 1 dominates 0: same alpha, smaller error
          _design(2, 0.5, 0.03, 0), _design(3, 0.5, 0.03, 0),  # 3 repeats 2: once, as 2
          _design(4, 0.1, 0.005, 0), _design(5, 0.2, 0.005, 0),  # 5 dominates 4: larger alpha, same error
          _design(6, 0.9, 0.001, 0, ok=False), _design(7, 0.6, None, 0)]  # not candidates
    assert rt.pareto_front(ds) == [5, 1, 2]  # by alpha: 0.2, 0.3, 0.5


def _point(status="stable", **worst):
    w = dict.fromkeys(WORST_KEYS, 100.0)
    w.update(worst)
    if status != "stable":
        w = dict.fromkeys(WORST_KEYS)
    return PointMargins("p", (0.0, 0.0, 0.0), status, "", 0, 7, w)


def test_the_shortfall_adds_the_relative_deficits_and_counts_an_unstable_point_whole():
    th = {"disk_alpha": 0.5, "gain_margin_db": 6.0}
    # disk_alpha_lat_input 0.25 -> 1 - 0.5 = 0.5; gain_margin_db_output 4.5 -> 1 - 0.75 = 0.25; the rest above: 0
    p = _point(disk_alpha_lat_input=0.25, gain_margin_db_output=4.5, disk_alpha_multi_input=0.6)
    assert rt._shortfall(p, th) == pytest.approx(0.75)
    assert rt._shortfall(_point(disk_alpha_lat_input=0.5), th) == 0.0  # at the threshold: no deficit
    assert rt._shortfall(_point("unstable"), th) == 7.0  # criteria_total
    # the status decides, not only missing numbers: an unstable point's margins (if any were kept) do not count
    unstable = PointMargins("p", (0.0, 0.0, 0.0), "unstable", "", 0, 7, dict.fromkeys(WORST_KEYS, 100.0))
    assert rt._shortfall(unstable, th) == 7.0


def test_a_binding_reports_the_best_value_over_the_designs_and_the_compromise_failing_points():
    th = {"disk_alpha": 0.5}
    cfg = SimpleNamespace(margins=SimpleNamespace(thresholds=th))
    red = [dict.fromkeys(WORST_KEYS, 1.0) for _ in range(3)]
    red[0]["disk_alpha_input_output"] = 0.2  # the paper's
    red[1]["disk_alpha_input_output"] = 0.45  # the compromise's
    red[2]["disk_alpha_input_output"] = 0.35
    ds = [_design(i, 0.1, 0.01, 0, reduced=r) for i, r in enumerate(red)]
    best_points = [_point(disk_alpha_input_output=0.6), _point(disk_alpha_input_output=0.45), _point("unstable")]
    rows = {b.key: b for b in rt.bindings(cfg, ds, ds[0], ds[1], best_points)}
    b = rows["disk_alpha_input_output"]
    assert (b.paper_value, b.compromise_value, b.best_value) == (0.2, 0.45, 0.45)  # best: max of 0.2, 0.45, 0.35
    assert b.designs_meeting == 0 and b.compromise_failing_points == 2  # 0.45 < 0.5 and the unstable point
    assert rows["disk_alpha_lat_input"].designs_meeting == 3 and rows["disk_alpha_lat_input"].compromise_failing_points == 1
    assert set(rows) == {k for k in WORST_KEYS if k.startswith("disk_alpha")}  # only the thresholds given
