"""The Vinnicombe nu-gap (kkv_analysis.linear.nu_gap) against a published value and closed forms."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from kkv_analysis.errors import ParameterError
from kkv_analysis.linear.nu_gap import nu_gap

s = control.tf("s")


def test_mathworks_published_example_stable_and_unstable():
    # MathWorks, Robust Control Toolbox, gapmetric, "Compute Gap Metrics for Stable and Unstable Plant
    # Models": P1 = 1/(s - 0.001), P2 = 1/(s + 0.001), nugap = 0.0020 (4 digits). Closed form here:
    # |P1 - P2| = 0.002/(w^2 + 1e-6), 1 + |P|^2 = (w^2 + 1 + 1e-6)/(w^2 + 1e-6), so the chordal distance is
    # 0.002/(w^2 + 1 + 1e-6), largest at w = 0: 0.002/1.000001
    g = nu_gap(1 / (s - 0.001), 1 / (s + 0.001))
    assert g.condition_met and (g.eta1, g.eta2, g.winding) == (1, 0, 1)
    assert round(g.value, 4) == 0.0020
    assert g.value == pytest.approx(0.002 / 1.000001, rel=1e-9) and g.frequency == 0.0


def test_first_order_closed_form():
    # 1/(s+1) against 1/(s+a): kappa^2 = (a-1)^2 / ((w^2 + 2)(w^2 + a^2 + 1)), largest at w = 0:
    # delta_nu = |a - 1| / sqrt(2 (1 + a^2)); a = 2: 1/sqrt(10)
    for a in (2.0, 0.5, 10.0):
        g = nu_gap(1 / (s + 1), 1 / (s + a))
        assert g.value == pytest.approx(abs(a - 1) / math.sqrt(2 * (1 + a * a)), rel=1e-9)
    assert nu_gap(1 / (s + 1), 1 / (s + 1)).value == 0.0


@pytest.mark.parametrize("k", [10.0, 100.0])
def test_unstable_and_stable_pole_mirror_and_the_winding_condition(k):
    # k/(s-1) and k/(s+1): |P1 - P2| = 2k/(w^2 + 1), 1 + |P|^2 = (w^2 + 1 + k^2)/(w^2 + 1): delta_nu =
    # 2k/(1 + k^2), at w = 0, both orders (symmetry)
    a, b = k / (s - 1), k / (s + 1)
    for g in (nu_gap(a, b), nu_gap(b, a)):
        assert g.condition_met and g.value == pytest.approx(2 * k / (1 + k * k), rel=1e-9)
    # k/(s-1) and -k/(s+1): the chordal distance 2kw/(1 + w^2 + k^2) peaks below 1 (k / sqrt(1 + k^2) at
    # w = sqrt(1 + k^2)), but det(1 + P2~ P1) = 1 + k^2 e^{2j atan w}/(1 + w^2) stays in the upper half plane
    # (no winding) while eta(P1) - eta(P2) = 1: the condition fails and delta_nu = 1
    g = nu_gap(a, -k / (s + 1))
    assert not g.condition_met and g.winding == 0 and g.value == 1.0


def test_mimo_diagonal_plants_take_the_larger_channel_gap():
    # diagonal plants: Psi is diagonal, det(I + P2~ P1) the product (windings add): the larger SISO gap
    P1 = control.append(control.ss(1 / (s + 1)), control.ss(100 / (2 * s + 1)))
    P2 = control.append(control.ss(1 / (s + 2)), control.ss(100 / (2 * s - 1)))
    g = nu_gap(P1, P2)
    assert g.condition_met and (g.eta1, g.eta2) == (0, 1)
    assert g.value == pytest.approx(max(1 / math.sqrt(10), 200 / 10001), rel=1e-9)


def test_discrete_plants_against_a_dense_sweep_of_the_chordal_distance():
    # 0.5/(z - 0.5) and 0.5/(z - 0.25), dt = 0.1: the chordal distance evaluated here on 200001 points of the
    # unit circle from the polynomials
    dt = 0.1
    P1, P2 = control.tf([0.5], [1, -0.5], dt), control.tf([0.5], [1, -0.25], dt)
    g = nu_gap(P1, P2)
    z = np.exp(1j * np.linspace(0.0, math.pi, 200_001))
    a, b = 0.5 / (z - 0.5), 0.5 / (z - 0.25)
    kappa = np.abs(a - b) / np.sqrt((1 + np.abs(a) ** 2) * (1 + np.abs(b) ** 2))
    assert g.condition_met and g.value == pytest.approx(kappa.max(), rel=1e-9)
    assert g.value == pytest.approx(1 / math.sqrt(26), rel=1e-9)  # at z = 1: P1 = 1, P2 = 2/3


def test_bad_input_is_named():
    with pytest.raises(ParameterError, match="P1: a pole on the imaginary axis"):
        nu_gap(1 / s, 1 / (s + 1))
    with pytest.raises(ParameterError, match="P2: must have"):
        nu_gap(1 / (s + 1), control.append(control.ss(1 / (s + 1)), control.ss(1 / (s + 1))))
    with pytest.raises(ParameterError, match="time base"):
        nu_gap(1 / (s + 1), control.tf([0.5], [1, -0.5], 0.1))
