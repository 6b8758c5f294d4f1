"""Guards on the reduced margins a margins or Monte Carlo report shows, and on the envelope criteria (issue 34).

:func:`~kkv_analysis.linear.operating_point.worst_margins` reduces a point's per-channel margins to the
eleven numbers of ``WORST_KEYS``; each is a minimum over channels and, for the gain margin, over the two
sides of an asymmetric range (a factor above 1 and one below 1, compared in dB). The tests below build an
operating point by hand whose channels disagree: the worst upper side is in one channel and the worst lower
side in another; the least ``|PM|`` is a negative phase margin; the sigma = 1 disks are smaller than the
balanced ones (which the reduction must read). So a slip picking the other side, the signed phase margin,
the first channel, the larger value, or the wrong skew changes the expected number.

Inventory (function: the reduction; the input that separates the alternatives):

======================================  ===========================================  ===========================
function                                reduction                                    alternatives made to differ
======================================  ===========================================  ===========================
operating_point._classical_worst        min over channels of upper/lower dB, |PM|    upper vs lower side, sign
operating_point.worst_margins           balanced (sigma=0) disks, min loop-at-a-time  sigma=0 vs sigma=1, first
criteria.criteria_of                    value >= threshold; None if any margin None  just inside / just outside
margins_result.PointRecord.build        failing in WORST_KEYS order, n_met, envelope  one failing vs all holding
margins_result.WorstMode.ranked_blocks  share down, ties by name                      ties, dict order
margin_results.DiskMargin.alpha_lat     min over loop_at_a_time else per_channel      both present, min vs first
margins_result (finding's fails_in)     groups with points outside, with their counts  a clean group; all fail
======================================  ===========================================  ===========================
"""

from __future__ import annotations

import math

import pytest

from kkv_analysis.linear.criteria import THRESHOLD_OF, criteria_of
from kkv_analysis.linear.margin_results import DiskMargin
from kkv_analysis.linear.operating_point import WORST_KEYS, OperatingPoint, worst_margins
from kkv_analysis.studies.margins.result import MapResult, PointRecord, Thresholds, WorstMargins, WorstMode


def _classical(up, low, pms, dm):
    return {"gain_margin_upper": up, "gain_margin_lower": low, "phase_margins_deg": list(pms), "delay_margin_s": dm}


def _disks(lat, multi):
    return {"loop_at_a_time": [{"alpha": a} for a in lat], "multi_loop": {"alpha": multi}}


def _point(status="stable"):
    inp = {
        "classical": [
            _classical(4.0, 0.5, [60.0, 45.0], 0.30),  # upper 20 log10 4 = 12.04 dB, lower -20 log10 0.5 = 6.02 dB
            _classical(1.5, 0.1, [-30.0], 0.50),  # upper 20 log10 1.5 = 3.52 dB, lower 20 dB
            _classical("inf", 0.0, [], "inf"),  # no crossover: no limit on either side
        ],
        "disk": {"sigma=0": _disks([0.8, 0.6, 0.9], 0.55), "sigma=1": _disks([0.2, 0.1, 0.3], 0.05)},
    }
    out = {
        "classical": [_classical(10.0, 0.9, [25.0, -20.0, 40.0], 0.2), _classical(3.0, 0.7, [50.0], 0.1)],
        "disk": {"sigma=0": _disks([0.7, 0.4], 0.35), "sigma=1": _disks([0.01], 0.01)},
    }
    io = {"sigma=0": {"alpha": 0.33}, "sigma=1": {"alpha": 0.02}}
    return OperatingPoint(reference_deg=(0.0, 0.0, 0.0), status=status, input=inp, output=out, input_output=io)


def test_worst_margins_take_the_nearer_side_of_each_gain_range_and_the_least_abs_phase():
    w = worst_margins(_point())
    assert list(w) == list(WORST_KEYS)
    # input: channel 0 {12.04, 6.02}, channel 1 {20 log10 1.5 = 3.522, -20 log10 0.1 = 20}, channel 2 {inf, inf}
    assert w["gain_margin_db_input"] == pytest.approx(20 * math.log10(1.5))
    # output: channel 0 {20, -20 log10 0.9 = 0.915}, channel 1 {9.54, 3.10}: the lower side of channel 0
    assert w["gain_margin_db_output"] == pytest.approx(-20 * math.log10(0.9))
    # |PM|: input {60, 45, 30} -> 30 (the signed minimum would be -30); output {25, 20, 40, 50} -> 20
    assert w["phase_margin_deg_input"] == 30.0 and w["phase_margin_deg_output"] == 20.0
    assert w["delay_margin_s_input"] == 0.30 and w["delay_margin_s_output"] == 0.1
    # the balanced disks (sigma = 0), not sigma = 1: least loop-at-a-time 0.6 (the middle channel), multi 0.55
    assert w["disk_alpha_lat_input"] == 0.6 and w["disk_alpha_multi_input"] == 0.55
    assert w["disk_alpha_lat_output"] == 0.4 and w["disk_alpha_multi_output"] == 0.35
    assert w["disk_alpha_input_output"] == 0.33


def test_worst_margins_of_a_loop_without_crossovers_are_infinite_and_of_an_unstable_point_none():
    p = _point()
    p.input["classical"][:] = [p.input["classical"][2]]
    w = worst_margins(p)
    assert w["gain_margin_db_input"] == math.inf and w["phase_margin_deg_input"] == math.inf
    assert w["delay_margin_s_input"] == math.inf
    for status in ("unstable", "marginal", "trim_failed"):
        assert set(worst_margins(_point(status)).values()) == {None}


def _worst(**over):
    w = dict.fromkeys(WORST_KEYS, 1.0)
    w.update(over)
    return w


def test_criteria_hold_at_the_threshold_and_fail_just_below_it():
    th = {"disk_alpha": 0.5, "gain_margin_db": 6.0}
    c = criteria_of(_worst(disk_alpha_multi_input=0.5, gain_margin_db_output=6.0 * (1 - 1e-12)), th)
    # only the thresholded keys: 5 disk keys + 2 gain keys; equality holds, just below fails
    assert set(c) == {k for k in WORST_KEYS if THRESHOLD_OF[k] in th}
    assert c["disk_alpha_multi_input"] is True and c["gain_margin_db_output"] is False
    assert c["disk_alpha_lat_input"] is True  # 1.0 >= 0.5
    assert criteria_of(_worst(delay_margin_s_input=None), th) is None  # any None: no criteria at all
    assert criteria_of(_worst(), {}) == {}


def test_a_point_record_names_its_failing_margins_in_key_order_and_counts_the_met_ones():
    th = Thresholds(gain_margin_db=6.0, disk_alpha=0.5)
    r = PointRecord.build(_worst(disk_alpha_input_output=0.49, gain_margin_db_input=5.0, gain_margin_db_output=6.0),
                          th, reference_deg=(0.0, 0.0, 0.0), status="stable", diagnosis="")
    # 7 criteria (2 gain + 5 disk); failing: gain input (5 < 6) and the input-output disk (0.49 < 0.5)
    assert r.failing == ("gain_margin_db_input", "disk_alpha_input_output")
    assert r.n_met == 5 and r.in_envelope is False
    ok = PointRecord.build(_worst(gain_margin_db_input=6.0, gain_margin_db_output=6.0), th, reference_deg=(0.0, 0.0, 0.0), status="stable", diagnosis="")
    assert ok.in_envelope is True and ok.n_met == 7 and ok.failing == ()
    none = PointRecord.build(WorstMargins(), th, reference_deg=(0.0, 0.0, 0.0), status="unstable", diagnosis="")
    assert none.criteria is None and none.n_met == 0 and none.in_envelope is False
    with pytest.raises(ValueError, match="do not follow from its criteria"):
        PointRecord(reference_deg=(0.0, 0.0, 0.0), status="stable", diagnosis="", worst=r.worst, criteria=r.criteria,
                    in_envelope=True, failing=r.failing)


def test_worst_mode_ranks_blocks_by_share_then_name():
    m = WorstMode(frequency=1.0, blocks={"plant": 0.2, "observer": 0.5, "actuator": 0.2, "law": 0.1},
                  states={"x2": 0.3, "x1": 0.3, "x0": 0.4})
    assert m.ranked_blocks() == [("observer", 0.5), ("actuator", 0.2), ("plant", 0.2), ("law", 0.1)]
    assert m.ranked_states() == ["x0", "x1", "x2"]


def test_the_loop_at_a_time_disk_margin_is_the_least_channel():
    per = tuple(DiskMargin("stable", "siso", k, 0.0, alpha=a) for k, a in enumerate((0.7, 0.3, 0.5)))
    assert DiskMargin("stable", "mimo", None, 0.0, alpha=0.2, loop_at_a_time=per).alpha_loop_at_a_time == 0.3
    assert DiskMargin("stable", "siso", 1, 0.0, alpha=0.3, per_channel=per[::-1]).alpha_loop_at_a_time == 0.3
    # loop_at_a_time wins over per_channel when both are held
    other = (DiskMargin("stable", "siso", 0, 0.0, alpha=0.9),)
    assert DiskMargin("stable", "mimo", None, 0.0, loop_at_a_time=other, per_channel=per).alpha_loop_at_a_time == 0.9
    assert math.isnan(DiskMargin("stable", "mimo", None, 0.0).alpha_loop_at_a_time)


def _map(name, points):
    return MapResult(name=name, description="constructed map", x_parameter="a", y_parameter="b",
                     x_values=(0.0, 1.0), y_values=tuple(float(k) for k in range(len(points) // 2)),
                     points=tuple(points), inside=sum(p.in_envelope for p in points))


def test_the_margins_finding_names_the_groups_that_fail_with_their_counts():
    from tests.test_margins_findings import finding, point, result

    bad = point(disk_alpha_input_output=0.1)
    # the sweep: 1 of 3 points outside; the map: 2 of 4 outside; a second map: every point inside
    res = result(point(), (point(), bad, point()), maps=(_map("pitch x yaw", [bad, point(), bad, point()]),
                                                         _map("inside", [point()] * 2)))
    f = finding(res)
    # by hand: 1 + 3 + 4 + 2 = 10 points, 3 outside: 7 inside; groups named with their own counts, the clean one not
    assert f.verdict == "supported only in" and f.scope == "7 of the 10 operating points analysed (the envelope)"
    assert f.fails_in == ("k_xi (1 of 3 points)", "pitch x yaw (2 of 4 points)")
    # every point of every group outside (the nominal holds): the finding says every point, with their number
    res = result(point(), (bad, bad), maps=(_map("pitch x yaw", [bad] * 2),))
    assert finding(res).fails_in == ("every operating point of the sweeps and maps (4)",)
    # the nominal point fails too: not supported, the nominal point named first
    f = finding(result(bad, (point(), bad)))
    assert f.verdict == "not supported" and f.fails_in == ("nominal point", "k_xi (1 of 2 points)")
