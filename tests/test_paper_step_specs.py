"""The paper study's step-response specifications at each axis's first reference jump
(kkv_analysis.studies.paper_reproduction.study.first_jump_specs), against second-order closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kkv_analysis.studies.paper_reproduction.study import first_jump_specs


def _second_order(t, zeta, wn):
    # unit-step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), zeta < 1 (any control textbook, e.g. Ogata 5-3):
    # 1 - e^{-zeta wn t} (cos(wd t) + zeta / sqrt(1 - zeta^2) sin(wd t)), wd = wn sqrt(1 - zeta^2)
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


def test_first_jump_of_a_second_order_response_has_the_closed_form_specs():
    # axis 0: period 10 s, amplitude 10 deg; the attitude sits at +10 deg until the jump at 5 s and then follows
    # a second-order response down to -10 deg. Overshoot 100 exp(-zeta pi / sqrt(1 - zeta^2)) %, peak at
    # pi / wd after the jump (closed forms of the same textbook section); samples every 1 ms, so the sampled
    # peak is within 1 ms of it and the sampled maximum within (wn dt)^2 of the true one.
    zeta, wn, dt = 0.4, 4.0, 1e-3
    t = np.arange(0.0, 12.0 + dt / 2, dt)
    y = np.where(t < 5.0, 10.0, 10.0 - 20.0 * _second_order(np.clip(t - 5.0, 0.0, None), zeta, wn))
    xi = np.column_stack([y, np.full_like(t, 3.0), np.zeros_like(t)])
    xi_d = np.column_stack([np.where(t < 5.0, 10.0, -10.0), np.full_like(t, 3.0), np.zeros_like(t)])
    (spec,) = first_jump_specs(t, xi, xi_d, (10.0, 15.0, 10.0), (10.0, 0.0, 0.0))  # axes 1, 2: no jump
    assert spec.axis == 0 and spec.jump_s == pytest.approx(5.0, abs=dt) and spec.step_deg == pytest.approx(-20.0)
    assert spec.overshoot_pct == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-3)
    assert spec.peak_s == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=dt)
    # 2 % settling lies between the envelope bound's crossing and the first crossing of the response itself
    assert spec.settling_s <= -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn) + dt


def test_no_entry_when_the_run_ends_before_the_window():
    t = np.arange(0.0, 9.0, 0.01)  # the window of a 10 s period is [5, 10] s
    xi = np.zeros((t.size, 3))
    assert first_jump_specs(t, xi, xi + 1.0, (10.0, 10.0, 10.0), (10.0, 10.0, 10.0)) == ()
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)  # just long enough: the window's end is the last sample
    xi = np.zeros((t.size, 3))
    assert len(first_jump_specs(t, xi, xi + 1.0, (10.0, 10.0, 10.0), (10.0, 10.0, 10.0))) == 3
