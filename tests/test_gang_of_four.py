"""The gang of four and their H-infinity norms (kkv_analysis.linear.gang_of_four), against closed forms and
python-control's own reference values."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from kkv_analysis.errors import ParameterError
from kkv_analysis.linear import gang_of_four as g4

s = control.tf("s")


@pytest.mark.parametrize("zeta", [0.05, 0.3, 0.7])
def test_second_order_resonance_peak(zeta):
    # |1 / (1 - w^2 + 2 j zeta w)|^2 is largest where d/dw [(1 - w^2)^2 + 4 zeta^2 w^2] = 0:
    # w^2 = 1 - 2 zeta^2 (for zeta < 1/sqrt 2), where the value is 1 / (2 zeta sqrt(1 - zeta^2))
    norm, w = g4.hinf_norm(1 / (s**2 + 2 * zeta * s + 1))
    assert norm == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta**2)), rel=1e-9)
    assert w == pytest.approx(math.sqrt(1 - 2 * zeta**2), rel=1e-4)


def test_second_order_peak_moves_to_zero_past_one_over_root_two():
    # just inside zeta = 1/sqrt 2 the resonance still exists (a peak above 1 away from 0); just outside it
    # the magnitude decreases monotonically from 1 at w = 0
    z0 = 1 / math.sqrt(2)
    inside, w_in = g4.hinf_norm(1 / (s**2 + 2 * (z0 - 1e-3) * s + 1))
    outside, w_out = g4.hinf_norm(1 / (s**2 + 2 * (z0 + 1e-3) * s + 1))
    zi = z0 - 1e-3
    assert inside == pytest.approx(1 / (2 * zi * math.sqrt(1 - zi**2)), rel=1e-9) and inside > 1.0
    assert w_in == pytest.approx(math.sqrt(1 - 2 * zi**2), rel=2e-2)
    assert outside == pytest.approx(1.0, rel=1e-9) and w_out == pytest.approx(0.0, abs=1e-6)


def test_first_order_and_python_controls_references():
    # 1/(s + a): |.| = 1/sqrt(w^2 + a^2), largest (1/a) at w = 0
    norm, w = g4.hinf_norm(1 / (s + 4))
    assert norm == pytest.approx(0.25, rel=1e-10) and w == pytest.approx(0.0, abs=1e-8)
    # python-control control/tests/sysnorm_test.py (values computed in MATLAB): G1 = 1/(s+1) and its
    # sampled version (dt = 0.1) have norm 1; the third-order 2x2 system G4 has 4.276759162964244, sampled
    # 4.276759162964228
    assert g4.hinf_norm(1 / (s + 1))[0] == pytest.approx(1.0, rel=1e-9)
    assert g4.hinf_norm(control.sample_system(1 / (s + 1), 0.1))[0] == pytest.approx(1.0, rel=1e-9)
    A = np.array([[-1.017041847539126, -0.224182952826418, 0.042538079149249],
                  [-0.310374015319095, -0.516461581407780, -0.119195790221750],
                  [-1.452723568727942, 1.7995860837102088, -1.491935830615152]])
    B = np.array([[0.312858596637428, -0.164879019209038],
                  [-0.864879917324456, 0.627707287528727],
                  [-0.030051296196269, 1.093265669039484]])
    C = np.array([[1.109273297614398, 0.077359091130425, -1.113500741486764],
                  [-0.863652821988714, -1.214117043615409, -0.006849328103348]])
    G4 = control.ss(A, B, C, np.zeros((2, 2)))
    norm, w = g4.hinf_norm(G4)
    assert norm == pytest.approx(4.276759162964244, rel=1e-9)
    # independent: sigma_max on a dense grid never exceeds it and comes within 1e-6 of it near the peak
    grid = np.linspace(max(w - 0.05, 0.0), w + 0.05, 20_001)
    sv = np.linalg.svd(np.moveaxis(G4(1j * grid), -1, 0), compute_uv=False)[:, 0]
    assert sv.max() <= norm * (1 + 1e-12) and sv.max() == pytest.approx(norm, rel=1e-6)
    assert g4.hinf_norm(control.sample_system(G4, 0.1))[0] == pytest.approx(4.276759162964228, rel=1e-9)


def test_unstable_static_and_bad_input():
    assert g4.hinf_norm(1 / (s - 1))[0] == math.inf  # the H-infinity norm of an unstable system is infinite
    assert g4.hinf_norm(control.ss([], [], [], [[3.0, 4.0]])) == (5.0, 0.0)  # sigma_max([3, 4]) = 5
    with pytest.raises(ParameterError, match="tol"):
        g4.hinf_norm(1 / (s + 1), tol=0.0)
    with pytest.raises(ParameterError, match="G"):
        g4.hinf_norm("1/(s+1)")
    with pytest.raises(ParameterError, match="K"):
        g4.gang_of_four_norms(control.ss(1 / (s + 1)), control.ss([], [], [], np.zeros((2, 2))))


def test_gang_of_a_second_order_loop_in_closed_form():
    # P = 1/(s (s + 1)), K = k = 4 (u = -K y): T = k/(s^2 + s + k), wn = 2, zeta = 1/(2 sqrt k) = 1/4:
    # ||T|| = 1/(2 zeta sqrt(1 - zeta^2)) = 2.0656 at wn sqrt(1 - 2 zeta^2) = 1.8708 rad/s;
    # PS = 1/(s^2 + s + k) = T / k; KS = k s (s + 1)/(s^2 + s + k) = k S; SISO: S_i = S_o, T_i = T_o.
    # ||S|| from |S|^2 = w^2 (w^2 + 1) / ((4 - w^2)^2 + w^2): by the dense evaluation below.
    k, zeta = 4.0, 0.25
    r = g4.gang_of_four_norms(control.ss(1 / (s * (s + 1))), control.ss(control.tf([k], [1])))
    assert r.status == "stable" and [n.name for n in r.norms] == list(g4.GANG_NAMES)
    t_peak = 1 / (2 * zeta * math.sqrt(1 - zeta**2))
    for name in ("T_i", "T_o"):
        assert r.norm(name).norm == pytest.approx(t_peak, rel=1e-9)
        assert r.norm(name).peak_frequency == pytest.approx(2 * math.sqrt(1 - 2 * zeta**2), rel=1e-4)
    assert r.norm("PS").norm == pytest.approx(t_peak / k, rel=1e-9)
    # |S| rises from 0 at w = 0, peaks near 2.1 rad/s and falls to 1 as w -> inf (|S(j50)| = 1.0016): the
    # peak is in [1, 4], sampled every 1e-5 rad/s (the value within ~1e-10 of the top)
    w = np.linspace(1.0, 4.0, 300_001)
    S = np.abs((1j * w) * (1j * w + 1) / ((1j * w) ** 2 + 1j * w + k))
    for name in ("S_i", "S_o"):
        assert r.norm(name).norm == pytest.approx(S.max(), rel=1e-9)
        assert r.norm(name).norm_db == pytest.approx(20 * math.log10(S.max()), rel=1e-9)
    assert r.norm("KS").norm == pytest.approx(k * S.max(), rel=1e-9)


def test_gang_of_an_unstable_loop_has_no_norms():
    r = g4.gang_of_four_norms(control.ss(1 / (s - 1)), control.ss(control.tf([0.5], [1])))  # 1 + 0.5/(s-1): pole 0.5
    assert r.status == "unstable" and r.norms == ()
    with pytest.raises(ParameterError, match="S_i"):
        r.norm("S_i")


def test_curves_stay_below_the_norms():
    P, K = control.ss(1 / (s * (s + 1))), control.ss(control.tf([4.0], [1]))
    r = g4.gang_of_four_norms(P, K)
    w = np.logspace(-2, 2, 4001)
    for name, c in g4.sigma_max_curves(P, K, w).items():
        assert c.max() <= r.norm(name).norm * (1 + 1e-9)
        assert c.max() == pytest.approx(r.norm(name).norm, rel=1e-3)
