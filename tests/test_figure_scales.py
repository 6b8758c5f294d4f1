"""Issue 27's figure classes: the scales that make a figure's subject visible.

* Fig. 7 (the control-effort norm): a start-up peak does not flatten the rest -- the y-limit excludes the
  peak and includes every value after the first instants, and the clipped peak is written on the panel.
* Short runs (the paper's variants that stop after 0.6 ms): a time axis in ms and one stop-time format in the
  table, the sentences and the panel title.
* Errors that are the subject: log axes, conditions told apart (colour and dash), the legend off the data.
* Rates read as time constants: the proof audit's rate of (68) as 1/γ against the runs' horizon.

Expected values are worked out by hand beside each assertion, never by calling the code under test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from kkv_analysis.studies import figure_scales as fs
from kkv_analysis.studies.paper_reproduction import report as pr
from kkv_analysis.studies.paper_reproduction.study import Diagnosis
from tests.paper_results import make_result, make_run


# --- time unit and stop-time text -----------------------------------------------------------------------

def test_time_unit_switches_to_ms_just_below_a_tenth_of_a_second():
    assert fs.time_unit(0.0999) == (1e3, "ms")  # just inside the ms range
    assert fs.time_unit(0.1) == (1.0, "s")  # the threshold itself and above: s
    assert fs.time_unit(0.1001) == (1.0, "s")
    with pytest.raises(ValueError, match="span_s = -1.0.*>= 0 s"):
        fs.time_unit(-1.0)
    with pytest.raises(ValueError, match="span_s = nan"):
        fs.time_unit(math.nan)


def test_stop_time_text_is_one_format_in_ms_or_s():
    assert fs.stop_time_text(0.0006074) == "0.607 ms"  # 0.6074 ms to 3 significant digits
    assert fs.stop_time_text(5.0213) == "5.02 s"
    assert fs.stop_time_text(0.0999) == "99.9 ms"


# --- the spike clip (Fig. 7) -----------------------------------------------------------------------------

def _spiky(peak=45.0, rest=(0.2, 0.26, 0.21)):
    """t = 0, 0.1, ..., 2 s; a start-up peak at t = 0 decaying within 0.3 s, then a signal of peak 0.26."""
    t = np.round(np.arange(21) * 0.1, 10)
    y = np.full(21, rest[0])
    y[0], y[1], y[2] = peak, 0.5 * peak, 0.1 * peak
    y[12] = rest[1]  # a reference-jump peak at t = 1.2 s, after the first instants
    y[20] = rest[2]
    return t, y


def test_spike_clip_excludes_the_start_up_peak_and_includes_the_rest():
    t, y = _spiky()
    cut = fs.spike_clip(t, y, 0.5)
    # the largest value from t = 0.5 s on is 0.26 (t = 1.2 s); the limit is 1.15 x that = 0.299
    assert cut.top == pytest.approx(1.15 * 0.26, rel=1e-12)
    assert cut.top < 45.0 and cut.top < 0.1 * 45.0  # the start-up values 45, 22.5, 4.5 are off scale
    assert np.all(y[t >= 0.5] <= cut.top)  # every later value on scale
    assert (cut.peak, cut.t_peak, cut.after_s) == (45.0, 0.0, 0.5)


def test_spike_clip_ratio_threshold_just_inside_and_just_outside():
    rest = 0.26
    t, y = _spiky(peak=2.0 * rest * (1 + 1e-9))  # peak just above 2 x the rest: cut
    assert fs.spike_clip(t, y, 0.5) is not None
    t, y = _spiky(peak=2.0 * rest * (1 - 1e-9))  # just below: no cut (y[1] = y[2]/... stay below too)
    assert fs.spike_clip(t, y, 0.5) is None


def test_spike_clip_names_bad_parameters():
    t, y = _spiky()
    with pytest.raises(ValueError, match="after_s = 0.*time > 0 s"):
        fs.spike_clip(t, y, 0.0)
    with pytest.raises(ValueError, match="headroom = 1.0.*factor > 1"):
        fs.spike_clip(t, y, 0.5, headroom=1.0)
    with pytest.raises(ValueError, match="shapes"):
        fs.spike_clip(t, y[:-1], 0.5)
    assert fs.spike_clip(t, y, 5.0) is None  # no sample after 5 s: nothing to zoom on


def _signals(t, u_norm, err=0.1):
    n = len(t)
    ones = np.ones((n, 3))
    return {"t": t, "xi_deg": 10 * ones + err * np.exp(-t)[:, None], "xi_d_deg": 10 * ones, "y_up_deg": 12 * ones,
            "y_low_deg": 8 * ones, "omega": 0.01 * ones, "u": ones, "u_norm": u_norm, "dG_norm": 0.1 * t,
            "theta_norm": 0.2 * t, "d_hat": 0 * ones}


def test_fig7_axis_excludes_the_spike_and_states_it():
    t, y = _spiky()
    res = make_result(make_run("C1 nominal", t_final=2.0))
    res = dataclasses.replace(res, signals={"C1 nominal": _signals(t, y)})
    series = [(r"$\|u\|_2$", "C0", lambda s: s["u_norm"])]
    fig = pr._multi_figure(res, list(res.conditions), series, "u", clip_after=pr.U_START_S, peak_unit=" rad/s")
    ax = fig.axes[0]
    low, top = ax.get_ylim()
    assert low == 0.0 and top == pytest.approx(1.15 * 0.26)  # 45 off scale, 0.26 at t = 1.2 s on it
    texts = [c.get_text() for c in ax.texts]
    assert any("start-up peak 45 rad/s at t = 0 s" in s for s in texts), texts
    # without a spike (peak 0.4 < 2 x 0.26) the axis is left to matplotlib and nothing is written
    t2, y2 = _spiky(peak=0.4)
    res2 = dataclasses.replace(res, signals={"C1 nominal": _signals(t2, y2)})
    fig2 = pr._multi_figure(res2, list(res2.conditions), series, "u", clip_after=pr.U_START_S)
    assert fig2.axes[0].get_ylim()[1] >= 0.4 and not fig2.axes[0].texts


# --- short runs (the variants) --------------------------------------------------------------------------

def test_a_run_stopping_at_0_6_ms_is_drawn_in_ms_with_its_stop_marked_and_one_format():
    stop = 0.0006074
    v1 = make_run("V1 literal paper configuration", group="variant", success=False,
                  diag=Diagnosis("actuator_unreachable", stop, "x"))
    v2 = make_run("V2 raw square waves only", group="variant", t_final=2.0)
    res = make_result(make_run("C1 nominal", t_final=2.0), v1, v2)
    t_short = np.linspace(0.0, stop, 8)
    t_long = np.linspace(0.0, 2.0, 41)
    res = dataclasses.replace(res, signals={"C1 nominal": _signals(t_long, np.ones(41)),
                                            v1.name: _signals(t_short, np.ones(8)),
                                            v2.name: _signals(t_long, np.ones(41))})
    fig = pr._variant_figure(res, list(res.variants))
    short, long_ = fig.axes[0], fig.axes[1]
    assert short.get_xlabel() == "$t$ [ms]" and long_.get_xlabel() == "$t$ [s]"
    lo, hi = short.get_xlim()
    assert lo == 0.0 and 0.6074 < hi <= 1.1 * 0.6074  # the stop (0.6074 ms) inside the axis, near its end
    stop_lines = [ln for ln in short.get_lines() if list(ln.get_xdata()) == [0.6074, 0.6074]]
    assert len(stop_lines) == 1  # the vertical stop line, in ms
    assert "stopped at t = 0.607 ms" in short.get_title(loc="left")
    assert not short.get_legend() and fig.legends  # the legend is above the panels, off the data
    # the same stop time in the variants table's outcome and in the bottom line
    assert pr._outcome(v1).endswith("at t = 0.607 ms")
    line = "".join(p if isinstance(p, str) else "" for p in pr.bottom_line(res))
    assert "stops at t = 0.607 ms" in line


# --- errors that are the subject ------------------------------------------------------------------------

def test_condition_errors_are_on_log_axes_told_apart_with_the_legend_off_the_data():
    t = np.linspace(0.0, 2.0, 41)
    runs = [make_run(n, t_final=2.0) for n in ("C1 nominal", "C2 mass", "C3 strong")]
    res = make_result(*runs)
    res = dataclasses.replace(res, signals={r.name: _signals(t, np.ones(41), err=0.1 * (k + 1))
                                            for k, r in enumerate(runs)})
    fig = pr._error_figure(res, runs)
    assert len(fig.axes) == 3 and all(ax.get_yscale() == "log" for ax in fig.axes)
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label() in {r.name for r in runs}]
    styles = {(ln.get_color(), str(ln.get_linestyle())) for ln in lines}
    assert len(lines) == 3 and len({c for c, _ in styles}) == 3 and len({d for _, d in styles}) == 3
    # the smallest error after the transient, 0.1 e^-2 = 0.0135 deg (C1 at 2 s), is above the axis floor
    assert fig.axes[0].get_ylim()[0] <= 0.1 * math.exp(-2.0)


def test_comparison_legend_states_a_short_stop_in_ms():
    from kkv_analysis.studies.method_comparison.figures import _legend_name

    class Run:
        method_name = "proposed"
        diagnosis = Diagnosis("band_left", 0.0006074, "x")

    assert _legend_name(Run()) == "proposed (stopped at 0.607 ms)"


# --- rates as time constants (the proof audit's (68)) ---------------------------------------------------

def test_rate_of_68_is_read_as_a_time_constant_against_the_horizon():
    from kkv_analysis.studies.proof_audit import study as pa
    from tests.test_audit_report import _result

    base = _result()
    gamma = 0.001471267520203804  # the whole-region rate of a quick run
    rec = dataclasses.replace(base.item("eq68-recomputed"),
                              evidence={"gamma_recomputed": 0.0029425, "gamma_recomputed_whole_region": gamma})
    traj = dataclasses.replace(base.item("eq67-trajectories"),
                               evidence={"runs": {"C1": {"t_final": 30.0}, "C2": {"t_final": 30.0}}})
    items = tuple(rec if it.id == rec.id else traj if it.id == traj.id else it for it in base.items)
    res = dataclasses.replace(base, items=items, quick=False, quick_t_final=None)
    text = "".join(map(str, pa.rate_reading(res, rec)))
    # 1/gamma = 679.7 s; 679.7 / 30 = 22.66; exp(-gamma 30) = exp(-0.04414) = 0.9568
    assert '1 slash gamma = 680 "s"' in text and "22.7 times the 30 s horizon" in text
    assert "exp(-gamma T) = 0.957" in text and "not a visible decay" in text
    # the printed gamma = 0 has no time constant
    printed = dataclasses.replace(base.item("eq68"), evidence={"gamma_with_sym_Q": 0.0})
    assert "there is none" in "".join(map(str, pa.rate_reading(res, printed)))
    # a rate faster than the horizon (tau = 10 s < 30 s) does not get the 'no visible decay' reading
    fast = dataclasses.replace(rec, evidence={"gamma_recomputed": 0.1, "gamma_recomputed_whole_region": None})
    fast_text = "".join(map(str, pa.rate_reading(res, fast)))
    assert '1 slash gamma = 10 "s"' in fast_text and "0.333 times" in fast_text  # exp(-3) = 0.0498
    assert "exp(-gamma T) = 0.0498" in fast_text and "not a visible decay" not in fast_text
    assert pa.rate_reading(res, base.item("eq5")) == []  # an item without a rate gets none
