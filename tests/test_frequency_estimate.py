"""The frequency response estimated from simulation (kkv_analysis.linear.frequency_estimate).

Linear systems: the estimate equals python-control's ``frequency_response`` to a tolerance derived from the
integrator's tolerance and the transient's decay. The KKV loop: the injected loop's linearisation is the
margins' loop (the wiring), and the estimate tends to the linearisation's as the amplitude shrinks, at the
rate its nonlinearity predicts.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.errors import ParameterError
from kkv_analysis.linear import frequency_estimate as fe
from kkv_analysis.linear.classical import loop_at_a_time
from kkv_analysis.linear.loops import input_loop, output_loop, plant_and_controller
from kkv_analysis.linear.operating_point import without_frozen_states
from kkv_analysis.linear.trim import linearize, trim_closed_loop, trim_scenario
from kkv_analysis.scenario import Scenario

RTOL = 1e-9  # SineExperiment's default DOP853 tolerance
# The integrator's part of the error: DOP853 keeps each step's local error below rtol |x| + atol; over a run of
# (settle + fit) = 5 periods at max_step = period / 8 (>= 40 steps) the global error stays below ~40 rtol
# relative, and the estimate is a ratio of two fitted phasors (twice that). 1e-6 leaves a factor 10 above it.
INTEGRATOR_TOL = 1e-6


def _bode(sys, w):
    return np.asarray(ct.frequency_response(sys, [w]).complex).reshape(-1)[0]


G = ct.tf([10.0], [1.0, 11.0, 10.0])  # 10 / ((s + 1)(s + 10)): poles -1 and -10


@pytest.mark.parametrize("w", [0.3, 1.0, 3.0, 20.0])
def test_linear_plant_estimate_from_its_periodic_start_equals_its_bode_data(w):
    sys = ct.ss(G)
    exp = fe.SineExperiment()
    x0 = fe.periodic_start(sys.A, sys.B[:, 0], w, 0.5)
    t, y = fe.sine_run(sys, x0, 0, w, 0.5, exp)
    est = fe.fourier_coefficient(t, y[:, 0], w) / (-0.5j)  # a sin(w t) = Re(-j a e^{jwt})
    # started on the orbit, no transient: only the integrator's error
    assert abs(est / _bode(G, w) - 1.0) <= INTEGRATOR_TOL


@pytest.mark.parametrize("w", [0.5, 2.0, 5.0])
def test_linear_plant_estimate_from_rest_is_within_the_transients_bound(w):
    # From x(0) = 0 the output is the steady sine plus the transient sum_p Res[G(s) W(s) e^{st}, s = p], with
    # W(s) = a w / (s^2 + w^2): at p = -1, c1 = 10/9 a w / (1 + w^2) e^{-t}; at p = -10, c2 = -10/9 a w /
    # (100 + w^2) e^{-10 t}. The fit over whole periods is the discrete Fourier sum (2/N) sum y(t_k) e^{-jwt_k},
    # so the transient moves the phasor by at most 2 max |y_tr| over the window, <= 2 (|c1| e^{-Ts} + |c2| e^{-10 Ts})
    # at the window's start Ts; relative to the steady amplitude a |G(jw)|.
    a = 0.5
    exp = fe.SineExperiment(settle_periods=4, fit_periods=2)
    t, y = fe.sine_run(ct.ss(G), np.zeros(2), 0, w, a, exp)
    est = fe.fourier_coefficient(t, y[:, 0], w) / (-1j * a)
    ts = 4 * 2 * math.pi / w
    c1, c2 = 10 / 9 * a * w / (1 + w**2), 10 / 9 * a * w / (100 + w**2)
    bound = 2 * (c1 * math.exp(-ts) + c2 * math.exp(-10 * ts)) / (a * abs(_bode(G, w)))
    err = abs(est / _bode(G, w) - 1.0)
    assert err <= bound + INTEGRATOR_TOL
    # the bound is not vacuous here, and with a single settle period (the window starting 4x earlier) a
    # residual transient of the predicted size is really there: the error is well above the integrator's part
    assert bound < 0.05
    t1, y1 = fe.sine_run(ct.ss(G), np.zeros(2), 0, w, a, fe.SineExperiment(settle_periods=0, fit_periods=1))
    err1 = abs(fe.fourier_coefficient(t1, y1[:, 0], w) / (-1j * a) / _bode(G, w) - 1.0)
    assert err1 > 100 * INTEGRATOR_TOL


def _pd_loop():
    """P = 1 / (s (s + 1)) under u = -3 (s + 2) / (s + 8) y, w added at the plant input (u_p = u + w)."""
    P = ct.ss(ct.tf([1.0], [1.0, 1.0, 0.0]), inputs="u_p", outputs="y", name="P")
    K = ct.ss(ct.tf([-3.0, -6.0], [1.0, 8.0]), inputs="y", outputs="u", name="K")
    junction = ct.summing_junction(inputs=["u", "w"], output="u_p", name="sum")
    loop = ct.interconnect([P, K, junction], inplist=["w"], inputs=["w"], outlist=["u_p", "u"], outputs=["u_p", "u"])
    L = ct.tf([3.0, 6.0], [1.0, 9.0, 8.0, 0.0])  # -K P: the loop under the negative-feedback convention
    return loop, L


@pytest.mark.parametrize("w", [0.5, 1.5, 4.0, 12.0])
def test_broken_loop_of_a_linear_closed_loop_equals_its_bode_data(w):
    # l = -U / U_p from one run with w at the plant input (module docstring of frequency_estimate)
    loop, L = _pd_loop()
    A, B = np.asarray(loop.A), np.asarray(loop.B)
    assert np.max(np.linalg.eigvals(A).real) < 0  # the closed loop is stable: a steady response exists
    x0 = fe.periodic_start(A, B[:, 0], w, 0.1)
    t, y = fe.sine_run(loop, x0, 0, w, 0.1, fe.SineExperiment())
    up, u = fe.fourier_coefficient(t, y, w)
    assert abs((-u / up) / _bode(L, w) - 1.0) <= INTEGRATOR_TOL


def test_fourier_coefficient_rejects_harmonics_and_offset():
    # y = 2 + 3 cos(wt) - 4 sin(wt) + cos(3wt) + sin(7wt) on 64 samples a period: Y = 3 + 4j exactly
    w = 2.5
    exp = fe.SineExperiment(settle_periods=0, fit_periods=3, samples_per_period=64)
    t = exp.fit_times(w)
    y = 2 + 3 * np.cos(w * t) - 4 * np.sin(w * t) + np.cos(3 * w * t) + np.sin(7 * w * t)
    assert fe.fourier_coefficient(t, y, w) == pytest.approx(3 + 4j, abs=1e-12)


@pytest.mark.parametrize("kwargs, name", [
    ({"fit_periods": 0}, "fit_periods"), ({"settle_periods": -1}, "settle_periods"),
    ({"samples_per_period": 7}, "samples_per_period"), ({"rtol": 0.0}, "rtol"), ({"atol": 0.02}, "atol"),
    ({"max_steps": 0}, "max_steps"), ({"wall_clock_s": -1.0}, "wall_clock_s"), ({"fit_periods": 1.5}, "fit_periods"),
])
def test_experiment_refuses_bad_settings_by_name(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        fe.SineExperiment(**kwargs)


def test_experiment_accepts_the_edges_of_its_domains():
    # just inside each domain
    e = fe.SineExperiment(settle_periods=0, fit_periods=1, samples_per_period=8, rtol=9.9e-3, max_steps=1)
    assert e.fit_times(1.0).size == 8


def test_a_run_that_cannot_finish_ends_with_a_named_reason():
    sys = ct.ss(G)
    with pytest.raises(fe.FrequencyEstimateError, match="max_steps = 3"):
        fe.sine_run(sys, np.zeros(2), 0, 1.0, 1.0, fe.SineExperiment(max_steps=3))
    with pytest.raises(fe.FrequencyEstimateError, match="stopped here"):
        fe.sine_run(sys, np.zeros(2), 0, 1.0, 1.0, fe.SineExperiment(), check=lambda t, x: "stopped here")
    for bad, name in ((0.0, "omega"), (-1.0, "omega"), (math.nan, "omega")):
        with pytest.raises(ParameterError, match=name):
            fe.sine_run(sys, np.zeros(2), 0, bad, 1.0, fe.SineExperiment())
    with pytest.raises(ParameterError, match="amplitude"):
        fe.sine_run(sys, np.zeros(2), 0, 1.0, 0.0, fe.SineExperiment())
    with pytest.raises(ParameterError, match="input_index"):
        fe.sine_run(sys, np.zeros(2), 1, 1.0, 1.0, fe.SineExperiment())


# --------------------------------------------------------------------------- the KKV loop at the nominal trim


@pytest.fixture(scope="module")
def kkv():
    s = trim_scenario(Scenario(), reference_deg=(10.0, 10.0, 0.0), disturbance="constant")
    loop = build_closed_loop(s)
    trim = trim_closed_loop(s, tol=1e-9, loop=loop)
    P, K = plant_and_controller(s, trim, loop=loop)
    K, _ = without_frozen_states(K)
    return {"s": s, "loop": loop, "trim": trim, "Li": input_loop(P, K), "Lo": output_loop(P, K),
            "sys": fe.injected_loop(loop)}


def test_injected_loop_linearises_to_the_margins_loops(kkv):
    # the injected loop's own linearisation at the trim, read as -U/U_p (input) and -Xi/Xi_m (output) for a
    # unit w on channel j, is the loop-at-a-time transfer of L_i / L_o from loops.py: the injection is wired at
    # the margins' breaking points. The two come from different forward differences (the whole injected loop
    # vs P and K; loops.py's pole check accepts 1e-6 between such), so they agree to 1e-5, not to round-off.
    sys, prm = kkv["sys"], kkv["loop"].params_for(kkv["s"])
    lin = linearize(sys, kkv["trim"].state, np.zeros(sys.ninputs), params=prm, name="injected",
                    inputs=list(sys.input_labels), outputs=list(sys.output_labels))
    outs = list(sys.output_labels)
    for point, L in (("input", kkv["Li"]), ("output", kkv["Lo"])):
        w_in, after, before = fe.INJECTION_POINTS[point]
        for j in range(3):
            col = list(sys.input_labels).index(f"{w_in}[{j}]")
            ia, ib = outs.index(f"{after}[{j}]"), outs.index(f"{before}[{j}]")
            for w in (3.0, 10.0, 40.0):
                H = np.asarray(ct.frequency_response(lin, [w]).complex)[:, :, 0]
                est = -H[ib, col] / H[ia, col]
                ref = _bode(loop_at_a_time(L, j), w)
                assert abs(est / ref - 1.0) < 1e-5, (point, j, w)


def test_kkv_estimate_tends_to_the_linearisation_as_the_amplitude_shrinks(kkv):
    # At the plant input the sine is a disturbance the STDO must estimate: its error e is excited, and its
    # term k_p1 |e|^(1/2) tanh(e / eps_s) (46), whose derivative at e = 0 (the linearisation's gain) is 0,
    # behaves like k_p1 |e|^(3/2) / eps_s for |e| << eps_s, whose describing-function gain at amplitude A is
    # proportional to A^(1/2): the discrepancy shrinks like the square root of the amplitude, a factor
    # sqrt(10) = 3.162 per decade. At the plant output the sine is a measurement offset the observer does not
    # see (it reads omega and u); what remains are smooth nonlinearities, whose odd (cubic) terms move the
    # fundamental by O(A^2): a factor 100 per decade. Both within 10 % (the next order of each expansion).
    w = 40.0
    common = dict(scenario=kkv["s"], trim=kkv["trim"], loop=kkv["loop"], omega=[w], channels=(0,), system=kkv["sys"])
    e_in = [fe.loop_response_check(L=kkv["Li"], point="input", amplitude=a, **common).relative_error[0, 0]
            for a in (1e-4, 1e-5, 1e-6)]
    assert e_in[0] > e_in[1] > e_in[2]
    for big, small in zip(e_in, e_in[1:]):
        assert big / small == pytest.approx(math.sqrt(10.0), rel=0.1)
    e_out = [fe.loop_response_check(L=kkv["Lo"], point="output", amplitude=a, **common).relative_error[0, 0]
             for a in (1e-4, 1e-5)]
    assert e_out[0] / e_out[1] == pytest.approx(100.0, rel=0.1)
    assert e_out[1] < 1e-6  # the output loop is linear to 1e-6 at 1e-5 rad (0.6 mdeg)


def test_kkv_check_refuses_bad_arguments_by_name(kkv):
    common = dict(scenario=kkv["s"], trim=kkv["trim"], L=kkv["Li"], loop=kkv["loop"], system=kkv["sys"])
    with pytest.raises(ParameterError, match="point"):
        fe.loop_response_check(omega=[1.0], point="middle", amplitude=1e-4, **common)
    with pytest.raises(ParameterError, match="channels"):
        fe.loop_response_check(omega=[1.0], channels=(3,), amplitude=1e-4, **common)
    with pytest.raises(ParameterError, match="omega"):
        fe.loop_response_check(omega=[-1.0], amplitude=1e-4, **common)
    with pytest.raises(ParameterError, match="amplitude"):
        fe.loop_response_check(omega=[1.0], amplitude=0.0, **common)


def test_kkv_run_that_leaves_the_band_is_a_named_error(kkv):
    # a sine of 0.06 rad (3.4 deg) on the measured attitude at 1 rad/s, where the loop's gain is large
    # (|l| ~ 10^4): the loop makes the measured attitude follow xi_d, so the true one moves by about the sine and
    # leaves its 2 deg band, or the measured one does and the law is undefined: a named error either way
    with pytest.raises(fe.FrequencyEstimateError, match="left its band"):
        fe.loop_response_check(kkv["s"], kkv["trim"], kkv["Lo"], kkv["loop"], [1.0], point="output", channels=(0,),
                               amplitude=0.06, system=kkv["sys"])


def test_describes_threshold_just_inside_and_just_outside():
    # FrequencyCheck.describes: max |l_est - l_lin| / |l_lin| <= DESCRIBES_WITHIN (0.1)
    from kkv_analysis.studies.margins.result import FrequencyCheck

    def check(rel):
        lin = np.array([[2.0 + 0.0j, -1.0 + 1.0j]])
        est = lin * np.array([[1.0 + rel, 1.0 + 0.5 * rel]])  # relative errors rel and rel / 2
        return fe.LoopResponseCheck(point="input", channels=(1,), omega=np.array([5.0, 9.0]), amplitude=1e-4,
                                    estimate=est, linear=lin)

    d = fe.DESCRIBES_WITHIN
    inside = FrequencyCheck.of([check(d * (1 - 1e-6))], settle_periods=3, fit_periods=2, describes_within=d)
    outside = FrequencyCheck.of([check(d * (1 + 1e-6))], settle_periods=3, fit_periods=2, describes_within=d)
    assert inside.describes and not outside.describes
    assert outside.max_relative_error == pytest.approx(d * (1 + 1e-6), rel=1e-12)
    assert (outside.worst_point, outside.worst_channel, outside.worst_omega) == ("input", 1, 5.0)
    assert outside.worst_at("output") is None and outside.worst_at("input")[2] == 5.0
