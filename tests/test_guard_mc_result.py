"""Guards on the numbers the Monte Carlo findings and report quote: first exit, least distance, largest and
smallest error, the disk-margin range, the worst samples (issue 34).

tests/test_monte_carlo_report.py decides each verdict just inside and just outside its threshold; its
records put the extreme value first or last (increasing distances, the worst error appended), so a slip
taking the first or the last record, or the max for the min, quotes the same number there. Here the
extreme sits in the middle and the alternatives differ. Records come from that module's builders (the
stored sample's fields), summarised by :func:`kkv_analysis.studies.monte_carlo.summarise` as after a run.

Inventory (function: the reduction; the input that separates the alternatives):

=====================================  ==========================================  ==============================
function                               reduction                                   alternatives made to differ
=====================================  ==========================================  ==============================
MonteCarloResult._band_finding         least distance; first (earliest) exit        min at a middle index; an exit
                                                                                   earlier at a later index
MonteCarloResult._two_degrees_finding  largest error; smallest when none within     max / min in the middle
MonteCarloResult._margins_finding      disk alpha min .. max over stable samples    unstable sample's value
MonteCarloResult.outcome_counts        completed first, then count down, name up   failure more frequent
summarise: worst, margins.worst        worst_samples / worst_margin_samples        ties, a smaller unstable one
=====================================  ==========================================  ==============================
"""

from __future__ import annotations

import pytest

from tests.test_monte_carlo_report import config, margins_entry, record, result_of


def _findings(res):
    return {f.claim_id: f for f in res.findings()}


def _exit(r, t):
    r.update(band_exit_time_s=t, diagnosis_time_s=t, t_end_s=t)
    return r


def test_band_finding_quotes_the_least_distance_and_the_earliest_exit():
    cfg = config()
    recs = [record(cfg, 0, dist=0.9), record(cfg, 1, dist=0.25), record(cfg, 2, dist=0.6),
            _exit(record(cfg, 3, outcome="band_left", dist=0.0), 4.0),
            _exit(record(cfg, 4, outcome="band_left", dist=0.0), 1.5),
            _exit(record(cfg, 5, outcome="band_left", dist=0.0), 3.0)]
    f = _findings(result_of(cfg, recs))["sim.band"]
    # by hand: distances {0.9, 0.25, 0.6, 0, 0, 0} -> least 0; exits at {4, 1.5, 3} s -> first 1.5 s
    assert f.verdict == "supported only in" and f.scope == "3 of 6 sampled plants"
    assert any(e.text == "first exit at 1.5 s" for e in f.evidence)
    assert "least distance to its edge 0 deg" in f.summary
    kept = _findings(result_of(cfg, recs[:3]))["sim.band"]
    # no exit: least of {0.9, 0.25, 0.6} = 0.25 (neither the first nor the last record)
    assert kept.verdict == "supported" and "least distance to its edge 0.25 deg" in kept.summary
    assert not any("first exit" in e.text for e in kept.evidence)


def test_two_degrees_finding_quotes_the_largest_and_the_smallest_error():
    cfg = config()
    recs = [record(cfg, i, err=e) for i, e in enumerate((1.0, 1.7, 0.4, 1.2))]
    f = _findings(result_of(cfg, recs))["sim.two_degrees"]
    assert f.verdict == "supported" and "(largest 1.7 deg)" in f.summary and "in 4 of 4" in f.summary
    recs = [record(cfg, i, err=e) for i, e in enumerate((3.0, 2.2, 5.0, 2.9))]
    f = _findings(result_of(cfg, recs))["sim.two_degrees"]
    assert f.verdict == "not supported" and "(smallest 2.2 deg)" in f.summary
    assert any("largest tracking error over the samples 5 deg" in e.text for e in f.evidence)


def test_margins_finding_quotes_the_disk_range_over_the_stable_samples_only():
    cfg = config()
    recs = [record(cfg, 0, margins=margins_entry(disk=0.3)), record(cfg, 1, margins=margins_entry(disk=0.7)),
            record(cfg, 2, margins=margins_entry(disk=0.45)), record(cfg, 3, margins=margins_entry("unstable"))]
    res = result_of(cfg, recs)
    f = _findings(res)["sim.stability_robustness"]
    # by hand: stable disks {0.3, 0.7, 0.45}: from 0.3 to 0.7, "at most 0.7"; 3 of 4 finished are stable
    assert "at most 0.7 (threshold 0.5)" in f.summary and "3 of 4 sampled plants are stable" in f.summary
    assert any(e.text.startswith("α from 0.3 to 0.7 over the stable samples") for e in f.evidence)
    # the margins' worst samples: smallest disk first (0.3 at index 0, 0.45 at 2, 0.7 at 1); unstable out
    assert res.margins.worst[:3] == (0, 2, 1)


def test_the_worst_samples_and_the_outcome_order_of_the_result():
    cfg = config()
    recs = [record(cfg, 0, late=0.2), record(cfg, 1, late=0.9), record(cfg, 2, late=0.5),
            record(cfg, 3, late=0.9), record(cfg, 4, outcome="band_left", late=0.1),
            record(cfg, 5, outcome="band_left", late=0.3), record(cfg, 6, outcome="invalid_scenario")]
    res = result_of(cfg, recs)
    # ranking metric: the late error; worst_count 4: 0.9 (1), 0.9 (3), 0.5 (2), 0.3 (5)
    assert res.ranking_metric == "max_error_after_transient_deg"
    assert res.worst == (1, 3, 2, 5)
    assert res.outcome_counts() == [("completed", 4), ("band_left", 2), ("invalid_scenario", 1)]
    fail = {r.outcome: r for r in res.failures}
    assert fail["band_left"].count == 2 and fail["band_left"].indices == (4, 5)


def test_the_margin_counts_thresholds_in_words_and_per_axis_errors_are_kept():
    import dataclasses

    from kkv_analysis.studies.monte_carlo import result as mcr

    cfg = config()
    recs = [record(cfg, 0, err=1.2, margins=margins_entry(disk=0.7, gm=10.0)), record(cfg, 1, margins=margins_entry())]
    res = result_of(cfg, recs)
    assert res.margins.count("stable") == 2 and res.margins.count("unstable") == 0  # absent status: none
    # the thresholds of MAPPING in words, each with its unit and scale (the delay in ms)
    assert mcr._threshold_text("gain_margin_db", 6.0) == "gain margin 6 dB"
    assert mcr._threshold_text("phase_margin_deg", 45.0) == "phase margin 45°"
    assert mcr._threshold_text("disk_alpha", 0.5) == "disk margin α 0.5"
    assert mcr._threshold_text("delay_margin_s", 0.005) == "delay margin 5 ms"
    assert mcr._threshold_text("new_margin", 2.0) == "new margin 2"
    # the record's per-axis maxima (err, err / 2, err / 3 in the builder), all three
    assert res.sample(0).max_error_axes_deg == pytest.approx((1.2, 0.6, 0.4))
    # every result type of the module is frozen (typed results are values)
    for name in dir(mcr):
        obj = getattr(mcr, name)
        if isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == mcr.__name__:
            assert obj.__dataclass_params__.frozen, name
