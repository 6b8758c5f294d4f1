"""The robust-stability report's μ figure draws what a frequency-free (quadratic) analysis has: its lower bound's
points and the bound μ <= 1/lower at every frequency (the figure was empty when no interval steps existed)."""

from __future__ import annotations

import numpy as np

from kkv_analysis.studies.robust_stability.report import mu_figure
from kkv_analysis.studies.robust_stability.result import BoundRecord


def _bound(route: str, intervals=()) -> BoundRecord:
    return BoundRecord(family="box", lower=0.25, upper=0.5, critical_frequency=10.0, status="stable_over_box",
                       method="quadratic", destabilising={}, verification={"lower_route": route},
                       mu_intervals=tuple(intervals), mu_lower_points=((10.0, 1.5), (20.0, 2.0)), grade="sampled")


def _lines(fig):
    return [line for line in fig.axes[0].lines if line.get_label() != "$\\mu = 1$: the box itself"]


def test_a_quadratic_bound_draws_its_points_and_the_line_at_one_over_lower():
    lines = _lines(mu_figure(_bound("quadratic")))
    points = [ln for ln in lines if ln.get_linestyle() == "None"]
    assert len(points) == 1 and list(points[0].get_ydata()) == [1.5, 2.0]
    flat = [ln for ln in lines if ln.get_linestyle() == ":"]
    assert len(flat) == 1 and np.allclose(flat[0].get_ydata(), 1.0 / 0.25)  # mu <= 1/k_lo = 4 at every frequency


def test_interval_steps_are_drawn_and_no_frequency_free_line_beside_them():
    lines = _lines(mu_figure(_bound("frequency", intervals=[(1.0, 10.0, 3.0), (10.0, float("inf"), 3.5)])))
    steps = [ln for ln in lines if ln.get_linestyle() == "-"]
    assert sorted(float(ln.get_ydata()[0]) for ln in steps) == [3.0, 3.5]
    assert not [ln for ln in lines if ln.get_linestyle() == ":"]
    # the other route's name does not draw the quadratic line either
    assert not [ln for ln in _lines(mu_figure(_bound("sweep"))) if ln.get_linestyle() == ":"]
