"""The user's own blocks in the loop, and external input series (issue 14).

Expected values come from the block equations by hand:

* a PD law ``u = (-k_p (xi - xi_d) - k_d omega) / b`` on the plant at rest at ``xi = 0`` with the linear
  actuator ``g(u) = b u``: ``xi' = G(0) omega = omega`` (G of (4) is the identity at 0 in the ordering
  [theta, psi, gamma] / [wz, wy, wx]), ``omega' = J_true^-1 (f(omega) + J b u) + Delta h + chi`` with
  ``f`` quadratic in omega, ``J_true = J``, ``Delta h = 0``, ``c_xi = 0`` (trim scenario) and ``c_eta eta
  (xi + omega)`` bilinear: linearised, ``xi'' = -k_p xi - k_d xi'`` per axis, poles the roots of ``s^2 +
  k_d s + k_p``. The other closed-loop poles belong to blocks that do not feed back into the PD law
  (a block-triangular A): the STDO (46) linearised at e = 0 (``omega_hat' = ... - k_d omega_hat + p2``,
  ``p2' = k_p2 tanh(e / eps_s)``, the ``|e|^(1/2)`` term has derivative 0): ``s^2 + k_d s + k_p2 /
  eps_s``; the prefilter ``s^2 + 2 zeta wn s + wn^2``; ``eta' = -a_eta eta + (cubic terms)``: ``-a_eta``.
* the loop broken at the plant input is ``L = (k_d s + k_p) / s^2`` per axis: ``|L(j w)| = 1`` at ``w^2 =
  (k_d^2 + sqrt(k_d^4 + 4 k_p^2)) / 2``, phase margin ``atan(k_d w / k_p)``.
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.blocks.controller import make_controller
from kkv_analysis.blocks.external import ExternalInputs, TimeSeries
from kkv_analysis.blocks.observer import make_observer
from kkv_analysis.blocks.reference import ReferenceParams, command
from kkv_analysis.closed_loop import build_closed_loop, check_user_block, initial_state
from kkv_analysis.errors import BlockInterfaceError, ParameterError, SimulationTypeError
from kkv_analysis.linear.operating_point import MarginSettings, analyse_operating_point
from kkv_analysis.linear.trim import linearize_closed_loop, trim_closed_loop, trim_scenario
from kkv_analysis.parameters import replace_path
from kkv_analysis.scenario import InitialCondition, Scenario
from kkv_analysis.simulation import simulate

KP = np.array([4.0, 9.0, 2.0])
KD = np.array([5.0, 4.0, 3.0])
B = 2.0  # actuator slope


def _names(base):
    return [f"{base}[{i}]" for i in range(3)]


def pd_block(kp=KP, kd=KD, b=B, name="pd", inputs=None, outputs=None):
    def out(t, x, u, params):
        xi, omega, xi_d = u[0:3], u[3:6], u[6:9]
        return (-kp * (xi - xi_d) - kd * omega) / b

    return ct.nlsys(None, out, inputs=inputs or _names("xi") + _names("omega") + _names("xi_d"),
                    outputs=outputs or _names("u"), name=name)


def pd_scenario(**kw) -> Scenario:
    s = Scenario(name="pd", t_final=2.0, actuator=ActuatorParams(kind="linear", b=B),
                 reference=ReferenceParams(natural_frequency=2.0, damping=0.8))
    return dataclasses.replace(s, **kw)


def _match(a, b):
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    assert a.size == b.size
    r, c = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return np.abs(a[r] - b[c])


# --------------------------------------------------------------------------- the PD law: poles, margins, step


def _pd_as_ss():
    """The same PD law as a static-gain control.ss: u = D [xi; omega; xi_d]."""
    D = np.hstack([np.diag(-KP / B), np.diag(-KD / B), np.diag(KP / B)])
    return ct.ss(np.zeros((0, 0)), np.zeros((0, 9)), np.zeros((3, 0)), D,
                 inputs=_names("xi") + _names("omega") + _names("xi_d"), outputs=_names("u"), name="pd_ss")


@pytest.mark.parametrize("block", [pd_block, _pd_as_ss], ids=["nlsys", "ss"])
def test_pd_loop_linearised_poles_are_the_pd_roots_and_the_blocks_own(block):
    s = pd_scenario()
    loop = build_closed_loop(s, controller=block())
    ts = trim_scenario(s, reference_deg=(0.0, 0.0, 0.0), disturbance="none")
    trim = trim_closed_loop(ts, loop=loop)
    np.testing.assert_allclose(trim.u, 0.0, atol=1e-12)  # from the loop's outputs u[0..2]: no u state here
    lin = linearize_closed_loop(ts, trim, loop=loop)
    o, r, p = s.observer, s.reference, s.plant
    expected = [*(np.roots([1.0, kd, kp]) for kp, kd in zip(KP, KD)),
                *([np.roots([1.0, o.k_d, o.k_p2 / o.sign_smoothing])] * 3),
                *([np.roots([1.0, 2 * r.damping * r.natural_frequency, r.natural_frequency ** 2])] * 3),
                [-p.eta_decay]]
    expected = np.concatenate(expected)
    assert lin.nstates == 7 + 6 + 0 + 6 == expected.size
    err = _match(np.linalg.eigvals(lin.A), expected)
    assert err.max() < 1e-6


def test_pd_loop_margins_at_the_plant_input_are_the_double_integrators():
    s = pd_scenario()
    loop = build_closed_loop(s, controller=pd_block())
    point = analyse_operating_point(s, reference_deg=(0.0, 0.0, 0.0), loop=loop,
                                    settings=MarginSettings(omega=np.logspace(-2, 3, 400), disturbance="none"))
    assert point.status == "stable"
    assert point.pole_check["input"]["passed"] and point.pole_check["output"]["passed"]
    for i, rec in enumerate(point.input["classical"]):
        wc = np.sqrt((KD[i] ** 2 + np.sqrt(KD[i] ** 4 + 4 * KP[i] ** 2)) / 2)
        pm = np.degrees(np.arctan(KD[i] * wc / KP[i]))
        assert rec["phase_margins_deg"] == pytest.approx([pm], abs=1e-3)


def test_pd_loop_tracks_a_step_as_its_characteristic_polynomial_says():
    # a 0.5 deg step on every axis from rest, raw reference (xi_d constant, xi_d' = 0), no disturbance or chi:
    # e(t) = e0 (r2 e^{r1 t} - r1 e^{r2 t}) / (r2 - r1) with r1, r2 the roots of s^2 + k_d s + k_p, e'(0) = 0
    step = np.array([0.5, -0.5, 0.5])
    ref = ReferenceParams(amplitude_deg=(0.0, 0.0, 0.0), offset_deg=tuple(step), band_deg=(5.0, 5.0, 5.0),
                          prefilter="none")
    plant = dataclasses.replace(Scenario().plant, disturbance_scale=0.0, chi_xi_gain=0.0)
    s = pd_scenario(t_final=6.0, reference=ref, plant=plant,
                    initial=InitialCondition(xi_deg=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)))
    run = simulate(s, loop=build_closed_loop(s, controller=pd_block()))
    assert run.success
    e = np.degrees(run.signal("xi")) - step
    for i in range(3):
        r1, r2 = np.roots([1.0, KD[i], KP[i]])
        lin = -step[i] * (r2 * np.exp(r1 * run.t) - r1 * np.exp(r2 * run.t)) / (r2 - r1)
        # the plant's nonlinear terms (G(xi), gyroscopic, eta coupling) are O(|xi|) = O(0.01 rad) relative
        # to the linear ones: 2 % of the step bounds them
        assert np.max(np.abs(e[:, i] - lin.real)) < 0.02 * abs(step[i])
    # tracks: at 6 s the slowest axis (roll, roots -1 and -2) has e/e0 = 2 e^-6 - e^-12 = 0.0050; the nonlinear
    # part is then O(|xi| |e|), far smaller
    assert np.max(np.abs(e[-1])) < 0.01 * 0.5


def test_a_user_law_is_not_stopped_by_the_band_or_the_actuator_slope():
    # soft gains leave the 2 deg band, and u of u tanh u crosses 0, where dg/du = 0: the registered laws stop
    # there (Xi (20) undefined beyond the band; (61) divides by dg/du), a user's law is measured instead
    s = pd_scenario(t_final=3.0, actuator=ActuatorParams(kind="u_tanh_u"))
    run = simulate(s, loop=build_closed_loop(s, controller=pd_block(kp=np.full(3, 0.5), kd=np.full(3, 0.5), b=1.0)))
    assert run.success
    half = (run.signal("y_up") - run.signal("y_low")) / 2
    centre = (run.signal("y_up") + run.signal("y_low")) / 2
    assert np.max(np.abs(run.signal("xi") - centre) / half) > 2.0  # far outside the band
    u = run.signal("u")
    assert np.any(u[1:] * u[:-1] < 0)  # u crossed 0
    paper = simulate(replace_path(replace_path(s, "initial.u_mode", "given"), "initial.u", (0.0, 0.0, 0.0)))
    assert paper.diagnosis.code == "actuator_not_invertible" and paper.diagnosis.time == 0.0


# --------------------------------------------------------------------------- the paper's blocks, as user blocks


def _as_user(block, name):
    """The same functions as a new nlsys without default params (so the loop's params drive it)."""
    return ct.nlsys(block.updfcn, block.outfcn, inputs=list(block.input_labels), outputs=list(block.output_labels),
                    states=list(block.state_labels), name=name)


def test_the_paper_blocks_as_user_blocks_give_the_same_run():
    s = Scenario(t_final=0.5)
    ref_loop = build_closed_loop(s)
    base = simulate(s, loop=ref_loop, engine="interconnect")
    x0 = initial_state(ref_loop, s)
    sl = ref_loop.block_slices
    obs = _as_user(make_observer(s.observer, s.actuator), "my_stdo")
    run = simulate(s, loop=build_closed_loop(s, observer=obs, observer_x0=x0[sl["observer"]]))
    assert run.n_steps == base.n_steps and run.state_names == base.state_names
    np.testing.assert_array_equal(run.states, base.states)
    ctl = _as_user(make_controller(s.controller, s.actuator), "my_law")
    user_loop = build_closed_loop(s, controller=ctl, controller_x0=x0[sl["controller"]])
    run = simulate(s, loop=user_loop)
    assert run.n_steps == base.n_steps
    np.testing.assert_array_equal(run.states, base.states)
    np.testing.assert_array_equal(run.outputs, base.outputs)


def test_a_user_observer_goes_through_the_trim_to_the_methods_operating_point():
    s = Scenario()
    ts = trim_scenario(s, reference_deg=(2.0, -1.0, 0.5), disturbance="constant")
    expected = trim_closed_loop(ts, loop=build_closed_loop(ts))
    obs = _as_user(make_observer(s.observer, s.actuator), "my_stdo")
    trim = trim_closed_loop(ts, loop=build_closed_loop(ts, observer=obs))  # starts from observer_x0 = 0
    assert trim.residual < trim.tol and trim.state_names == expected.state_names
    np.testing.assert_allclose(trim.state, expected.state, rtol=0, atol=1e-10)
    np.testing.assert_allclose(trim.u, expected.u, rtol=0, atol=1e-12)


def test_user_block_initial_state_defaults_to_zeros_and_is_checked():
    s = pd_scenario()
    integ = ct.nlsys(lambda t, x, u, p: u[0:3] - u[3:6], lambda t, x, u, p: -x,
                     inputs=_names("xi") + _names("xi_d"), outputs=_names("u"), states=_names("z"), name="i")
    loop = build_closed_loop(s, controller=integ)
    np.testing.assert_array_equal(initial_state(loop, s)[loop.block_slices["controller"]], 0.0)
    loop = build_closed_loop(s, controller=integ, controller_x0=[1.0, 2.0, 3.0])
    np.testing.assert_array_equal(initial_state(loop, s)[loop.block_slices["controller"]], [1.0, 2.0, 3.0])
    assert loop.layout.block("controller").names == ("z",)
    assert loop.layout.state_labels() == loop.state_names  # the declared layout names the interconnect's states
    with pytest.raises(ParameterError, match=r"controller_x0 must be 3 finite values .*'z\[0\]'"):
        build_closed_loop(s, controller=integ, controller_x0=[1.0, 2.0])
    with pytest.raises(ParameterError, match="observer_x0 is only used with a user observer"):
        build_closed_loop(s, controller=integ, observer_x0=[0.0])


# --------------------------------------------------------------------------- blocks that do not fit


def test_a_wrong_input_name_is_named_with_what_was_expected():
    bad = pd_block(inputs=_names("xi") + _names("omega") + _names("xi_ref"))
    with pytest.raises(BlockInterfaceError) as exc:
        build_closed_loop(pd_scenario(), controller=bad)
    msg = str(exc.value)
    assert "'xi_ref[0]', 'xi_ref[1]', 'xi_ref[2]'" in msg and "which the loop does not give a controller" in msg
    assert "may read xi[0..2], omega[0..2], d_hat[0..2], xi_d[0..2], xi_d_dot[0..2], y_up[0..2], y_low[0..2]" in msg
    assert "must output u[0..2]" in msg


def test_a_missing_output_and_a_clashing_output_are_named():
    with pytest.raises(BlockInterfaceError, match=r"lacks the output\(s\) 'u\[0\]', 'u\[1\]', 'u\[2\]'"):
        build_closed_loop(pd_scenario(), controller=pd_block(outputs=_names("F")))
    clash = ct.nlsys(None, lambda t, x, u, p: np.zeros(6), inputs=_names("xi"), outputs=_names("u") + _names("d_hat"),
                     name="c")
    with pytest.raises(BlockInterfaceError, match=r"outputs 'd_hat\[0\]', 'd_hat\[1\]', 'd_hat\[2\]', which another"):
        build_closed_loop(pd_scenario(), controller=clash)
    obs = ct.nlsys(None, lambda t, x, u, p: np.zeros(3), inputs=_names("omega"), outputs=_names("dhat"), name="o")
    with pytest.raises(BlockInterfaceError, match=r"observer block 'o' .* lacks the output\(s\) 'd_hat\[0\]'.* must "
                                                  r"output d_hat\[0..2\]"):
        build_closed_loop(pd_scenario(), observer=obs)


def test_extra_outputs_are_kept_and_a_params_clash_or_a_non_system_is_refused():
    s = pd_scenario()
    extra = ct.nlsys(None, lambda t, x, u, p: np.concatenate([-u[0:3], [1.0]]), inputs=_names("xi"),
                     outputs=_names("u") + ["my_flag"], name="c")
    loop = build_closed_loop(s, controller=extra)
    assert "my_flag" in loop.output_names
    shadow = ct.nlsys(None, lambda t, x, u, p: -u[0:3], inputs=_names("xi"), outputs=_names("u"), name="c",
                      params={"controller": 1.0})
    with pytest.raises(BlockInterfaceError, match=r"params key\(s\) \['controller'\] are run-time parameter keys"):
        build_closed_loop(s, controller=shadow)
    with pytest.raises(SimulationTypeError, match="controller must be a control.NonlinearIOSystem"):
        build_closed_loop(s, controller=ct.tf([1.0], [1.0, 1.0]))
    check_user_block(pd_block(), "controller")  # fits


def test_the_compiled_engine_refuses_a_user_loop_and_external_inputs():
    s = pd_scenario()
    loop = build_closed_loop(s, controller=pd_block())
    with pytest.raises(ParameterError, match="engine 'compiled' needs a registered kernel .* own controller block"):
        simulate(s, loop=loop, engine="compiled")
    # the engine's own entry point says the same (not a layout mismatch)
    from kkv_analysis.engine import simulate_compiled

    with pytest.raises(ParameterError, match="engine 'compiled' needs a registered kernel .* own controller block"):
        simulate_compiled(s, loop=loop)
    with pytest.raises(ParameterError, match="external inputs .* engine 'interconnect' only"):
        simulate(Scenario(t_final=0.1), engine="compiled", disturbance=([0.0], [[0.0, 0.0, 0.0]]))


# --------------------------------------------------------------------------- external inputs


def test_time_series_interpolation_hold_and_jumps():
    ts = TimeSeries([0.0, 1.0, 1.0, 3.0], [[0, 0, 0], [2, 4, 6], [10, 10, 10], [14, 10, 6]])
    np.testing.assert_array_equal(ts.value(-1.0), [0, 0, 0])
    np.testing.assert_allclose(ts.value(0.25), [0.5, 1.0, 1.5])
    np.testing.assert_array_equal(ts.value(np.nextafter(1.0, 0.0)) > [1.99, 3.99, 5.99], True)
    np.testing.assert_array_equal(ts.value(1.0), [10, 10, 10])  # right-continuous at the jump
    np.testing.assert_allclose(ts.value(2.0), [12, 10, 8])
    np.testing.assert_array_equal(ts.value(5.0), [14, 10, 6])
    np.testing.assert_allclose(ts.slope(0.5), [2, 4, 6])
    np.testing.assert_allclose(ts.slope(1.0), [2, 0, -2])
    np.testing.assert_array_equal(ts.slope(3.0), 0.0)
    np.testing.assert_array_equal(ts.slope(-0.1), 0.0)
    assert ts.jumps() == [1.0]
    with pytest.raises(ParameterError, match=r"non-decreasing; got t\[1\] = 2 > t\[2\] = 1"):
        TimeSeries([0.0, 2.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="at most twice"):
        TimeSeries([0.0, 1.0, 1.0, 1.0], np.zeros((4, 3)))
    with pytest.raises(ParameterError, match=r"shape \(len\(t\), 3\) = \(2, 3\)"):
        TimeSeries([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="finite"):
        TimeSeries([0.0, np.nan], np.zeros((2, 3)))
    with pytest.raises(ParameterError, match="only the reference takes rates"):
        ExternalInputs.of(disturbance=([0.0], [[0, 0, 0]], [[0, 0, 0]]))


def test_a_constant_disturbance_series_is_the_plants_own_bias():
    s = Scenario(t_final=1.0)
    loop = build_closed_loop(s)
    with_bias = simulate(s, loop=loop, engine="interconnect")
    d = s.plant.disturbance_scale * np.asarray(s.plant.disturbance_bias)  # d0 = s_d (bias + amplitude sin)
    s0 = dataclasses.replace(s, plant=dataclasses.replace(s.plant, disturbance_bias=(0.0, 0.0, 0.0)))
    with_series = simulate(s0, loop=loop, disturbance=([0.0, 5.0], [d, d]))
    assert with_series.success and with_series.n_steps == with_bias.n_steps
    # (f + J g + s_d b) / J_true vs (f + J g) / J_true + s_d b / J_true differ by round-off only
    assert np.max(np.abs(with_series.states - with_bias.states)) < 1e-9
    # the series does not stay on the loop: the next run without it is the plain run without the bias
    plain = simulate(s0, loop=loop, engine="interconnect")
    fresh = simulate(s0, engine="interconnect")
    np.testing.assert_array_equal(plain.states, fresh.states)
    assert np.max(np.abs(plain.states - with_bias.states)) > 1e-3


SQ = ReferenceParams(period_s=(2.0, 3.0, 10.0))  # jumps at 1 and 2 s (pitch), 1.5 s (yaw) within 2.5 s


@pytest.fixture(scope="module")
def square_run():
    s = Scenario(t_final=2.5, reference=SQ)
    loop = build_closed_loop(s)
    return s, loop, simulate(s, loop=loop, engine="interconnect")


def test_a_reference_series_with_the_square_waves_jumps_is_the_same_run(square_run):
    s, loop, base = square_run
    bp = s.reference.breakpoints(s.t_final)
    assert bp == [1.0, 1.5, 2.0]
    grid = [float(t) for t in np.linspace(0.0, 2.5, 26) if min(abs(t - b) for b in bp) > 1e-6]
    t = sorted(grid + bp + bp)  # each jump time twice: the old value, then the new one
    c, seen = [], set()
    for tk in t:
        first = tk in bp and tk not in seen
        seen.add(tk)
        c.append(command(float(np.nextafter(tk, 0.0)) if first else tk, s.reference))
    run = simulate(s, loop=loop, reference=(np.array(t), np.array(c)))
    assert run.n_steps == base.n_steps
    np.testing.assert_array_equal(run.states, base.states)


def _sampled(s, dt):
    t = np.arange(0.0, s.t_final + dt / 2, dt)
    return t, np.array([command(tk, s.reference) for tk in t])


def _xi_d_bound(s, dt):
    # linear interpolation turns each jump of height 2A into a ramp over one sample interval: the command's
    # error is a pulse of area at most A dt; the critically damped prefilter's position response to a unit
    # impulse is wn^2 t e^{-wn t} <= wn / e, so each jump moves xi_d by at most A dt wn / e
    r = s.reference
    jumps = [sum(1 for k in range(1, 100) if k * per / 2 < s.t_final) for per in r.period]
    return np.array([n * a * dt * r.natural_frequency / np.e for n, a in zip(jumps, r.amplitude)])


def test_a_finely_sampled_reference_series_gives_nearly_the_same_run(square_run):
    s, loop, base = square_run
    assert s.reference.damping == 1.0
    dt = 1e-3
    run = simulate(s, loop=loop, reference=_sampled(s, dt))
    assert run.success
    dxi_d = np.max(np.abs(run.signal("xi_d") - base.signal("xi_d")), axis=0)
    bound = _xi_d_bound(s, dt)
    # + the two runs' integration errors (RK45, rtol 1e-6 of |xi_d| <= 0.18 rad, atol 1e-8): 1e-6 rad, 0.5 % of it
    assert np.all(dxi_d <= bound + 1e-6)
    assert dxi_d[0] > 0.5 * bound[0] / 2  # not vacuous: the first pitch jump alone reaches A dt wn / e


@pytest.mark.slow
def test_the_sampled_reference_run_converges_at_first_order(square_run):
    s, loop, base = square_run
    d = [np.max(np.abs(simulate(s, loop=loop, reference=_sampled(s, dt)).signal("xi") - base.signal("xi")))
         for dt in (1e-3, 5e-4)]
    assert 1.8 < d[0] / d[1] < 2.2  # the command's error is O(dt), and so is the trajectory's


def test_a_raw_reference_series_gives_xi_d_and_its_rate():
    ref = ReferenceParams(prefilter="none", amplitude_deg=(0.0, 0.0, 0.0), band_deg=(20.0, 20.0, 20.0))
    s = pd_scenario(t_final=1.0, reference=ref)
    loop = build_closed_loop(s, controller=pd_block())
    t = np.array([0.0, 1.0])
    c = np.radians([[0.0, 0.0, 0.0], [2.0, -4.0, 1.0]])
    run = simulate(s, loop=loop, reference=(t, c))
    np.testing.assert_allclose(run.signal("xi_d"), np.outer(run.t, c[1]), atol=1e-15)
    np.testing.assert_allclose(run.signal("xi_d_dot")[:-1], np.tile(c[1], (run.t.size - 1, 1)), atol=1e-12)
    np.testing.assert_allclose(run.signal("y_up") - run.signal("xi_d"), np.tile(ref.band, (run.t.size, 1)), atol=1e-15)
    rate = np.radians([[1.0, 1.0, 1.0], [3.0, 3.0, 3.0]])
    run = simulate(s, loop=loop, reference=(t, c, rate))
    np.testing.assert_allclose(run.signal("xi_d_dot"), np.radians(1.0 + 2.0 * run.t)[:, None] * np.ones(3), atol=1e-15)
    with pytest.raises(ParameterError, match="rate column .* only used with reference.prefilter = 'none'"):
        simulate(replace_path(s, "reference.prefilter", "second_order"), loop=build_closed_loop(
            replace_path(s, "reference.prefilter", "second_order"), controller=pd_block()), reference=(t, c, rate))
