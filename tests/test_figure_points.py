"""Figures drawn for the page: long series thinned with every peak kept, several figures drawn in parallel.

:func:`page_points` decides what a report draws of a long series; :func:`figures_svg` draws a report's
figures in forked workers and must give the bytes a serial loop gives.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from kkv_analysis.report.figures import figure_svg, figures_svg, page_points


def test_a_series_that_fits_is_returned_as_it_is():
    t = np.arange(100.0)
    y = np.sin(t)
    kept_t, kept_y = page_points(t, y, max_points=100)  # just inside: n == max_points
    assert kept_t is t and kept_y is y


def test_one_sample_more_is_thinned_to_the_limit():
    t = np.arange(101.0)
    y = np.cos(t)
    kept_t, kept_y = page_points(t, y, max_points=100)  # just outside: n == max_points + 1
    assert len(kept_t) <= 100 and len(kept_t) < 101
    assert np.all(np.diff(kept_t) > 0)  # time order, no sample twice
    np.testing.assert_array_equal(kept_y, np.cos(kept_t))  # the same samples of every array


def test_one_sample_spikes_first_and_last_samples_survive():
    n = 30_001
    t = np.linspace(0.0, 30.0, n)
    y = np.zeros(n)
    y[12_345] = 7.0  # a spike one sample wide
    y[23_456] = -3.0  # and a dip
    kept_t, kept_y = page_points(t, y, max_points=500)
    assert len(kept_t) <= 500
    assert kept_t[0] == t[0] and kept_t[-1] == t[-1]
    assert kept_y.max() == 7.0 and kept_t[np.argmax(kept_y)] == t[12_345]
    assert kept_y.min() == -3.0 and kept_t[np.argmin(kept_y)] == t[23_456]


def test_every_column_keeps_its_extremes_and_nan_is_never_an_extreme():
    n = 5000
    t = np.arange(n, dtype=float)
    y = np.zeros((n, 2))
    y[1000, 0] = 1.0
    y[4000, 1] = -1.0
    z = np.ones(n)
    z[2000:2100] = np.nan
    z[2500] = 9.0
    kept_t, kept_y, kept_z = page_points(t, y, z, max_points=200)
    assert len(kept_t) <= 200 and kept_y.shape[1] == 2
    assert kept_y[:, 0].max() == 1.0 and kept_y[:, 1].min() == -1.0
    assert np.nanmax(kept_z) == 9.0
    # 199 // 7 = 28 buckets of ceil(5000 / 28) = 179 samples: a NaN is kept only as a bucket's first sample,
    # and no bucket starts (at a multiple of 179) inside the NaN run 2000-2099
    assert not np.any(np.isnan(kept_z))


def test_max_points_below_eight_is_refused_by_name():
    t = np.arange(50.0)
    assert len(page_points(t, t, max_points=8)[0]) <= 8  # just inside
    with pytest.raises(ValueError, match="max_points must be at least 8, got 7"):
        page_points(t, t, max_points=7)  # just outside


def _line_figure(k: int) -> Figure:
    fig = Figure(figsize=(3, 2))
    ax = fig.subplots()
    ax.plot(np.arange(10.0), np.arange(10.0) ** k, label=f"$x^{k}$")
    ax.legend()
    return fig


def test_parallel_figures_are_the_serial_bytes_in_order():
    builders = [lambda k=k: _line_figure(k) for k in range(3)]
    serial = [figure_svg(b()) for b in builders]
    assert figures_svg(builders, workers=2) == serial
    assert figures_svg(builders, workers=1) == serial
    assert len(set(serial)) == 3  # three different figures: the order is tested


def test_a_failing_builder_raises_in_the_caller():
    def broken() -> Figure:
        raise RuntimeError("no data for this figure")

    with pytest.raises(RuntimeError, match="no data for this figure"):
        figures_svg([lambda: _line_figure(1), broken], workers=2)


def test_a_bad_worker_count_in_the_environment_is_named(monkeypatch):
    monkeypatch.setenv("KKV_FIGURE_WORKERS", "two")
    with pytest.raises(ValueError, match="KKV_FIGURE_WORKERS must be a whole number of processes, got 'two'"):
        figures_svg([lambda: _line_figure(1), lambda: _line_figure(2)])
    monkeypatch.setenv("KKV_FIGURE_WORKERS", "1")
    assert figures_svg([lambda: _line_figure(1)]) == [figure_svg(_line_figure(1))]
