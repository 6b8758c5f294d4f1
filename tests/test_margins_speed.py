"""The shortcuts of the margins pipeline give the numbers of the long way (issue 17), bit for bit.

* :func:`kkv_analysis.linear.jacobian.forward_difference` against ``control.linearize`` on the loops of
  every registered method, their plant and controller sides, and a user's own controller;
* the polynomial crossovers of the classical margins against ``control.stability_margins``;
* the memoised loop-at-a-time loops and sensitivities against freshly built ones;
* one gain at the plant input and at the plant output: the same stable range (det(I + kKP) = det(I + kPK));
* the batched mu upper bound of the disk-margin curves against the one-matrix-at-a-time bound.
"""

from __future__ import annotations

import warnings

import control as ct
import numpy as np
import pytest

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.linear import classical, disk
from kkv_analysis.linear import margins as mg
from kkv_analysis.linear.jacobian import BlockMemo, forward_difference
from kkv_analysis.linear.loops import controller_side_system, input_loop, output_loop, plant_and_controller
from kkv_analysis.linear.trim import LINEARIZE_EPS, trim_closed_loop, trim_scenario
from kkv_analysis.methods import METHODS
from kkv_analysis.scenario import Scenario


def _bits(a) -> bytes:
    return np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes()


def _same(lin: ct.StateSpace, mats) -> bool:
    return all(_bits(getattr(lin, k)) == _bits(m) for k, m in zip("ABCD", mats))


@pytest.fixture(scope="module", params=sorted(METHODS))
def trimmed(request):
    ts = trim_scenario(Scenario(method=request.param), reference_deg=(10.0, 10.0, 0.0), disturbance="constant")
    loop = build_closed_loop(ts)
    return ts, loop, trim_closed_loop(ts, loop=loop)


def test_forward_difference_is_control_linearize_bit_for_bit(trimmed):
    ts, loop, tr = trimmed
    prm = loop.params_for(ts)
    ksys = controller_side_system(loop)
    idx = [loop.state_names.index(n) for n in ksys.state_labels]
    plant = next(s for s in loop.system.syslist if s.name == "plant")
    cases = [(loop.system, tr.state, []), (ksys, tr.state[idx], tr.measured), (plant, tr.block_state("plant"), tr.u)]
    memo = BlockMemo()  # shared, as the operating point shares it: a hit must be what a call would return
    for eps in (LINEARIZE_EPS, 4.0 * LINEARIZE_EPS, 1e-6):
        for sys, x, u in cases:
            with np.errstate(all="ignore"):
                ref = ct.linearize(sys, x, u, params=prm, eps=eps)
                got = forward_difference(sys, x, u, params=prm, eps=eps, memo=memo)
            assert _same(ref, got), (sys.name, eps)
    assert memo.hits > memo.misses  # the controller side re-uses the closed loop's evaluations


def test_forward_difference_of_a_users_controller():
    def pd_law(t, x, u, params):
        return -4.0 * (u[0:3] - u[6:9]) - 5.0 * u[3:6]

    names = lambda base: [f"{base}[{i}]" for i in range(3)]  # noqa: E731
    pd = ct.nlsys(None, pd_law, inputs=names("xi") + names("omega") + names("xi_d"), outputs=names("u"), name="pd")
    ts = trim_scenario(Scenario(actuator=ActuatorParams(kind="linear")), reference_deg=(5.0, -3.0, 2.0),
                       disturbance="none")
    loop = build_closed_loop(ts, controller=pd)
    x = np.linspace(-0.1, 0.1, loop.system.nstates)
    prm = loop.params_for(ts)
    with np.errstate(all="ignore"):
        ref = ct.linearize(loop.system, x, [], params=prm, eps=1e-7)
        got = forward_difference(loop.system, x, [], params=prm, eps=1e-7)
    assert _same(ref, got)


def test_forward_difference_checks_sizes(trimmed):
    ts, loop, tr = trimmed
    with pytest.raises(ValueError, match="states"):
        forward_difference(loop.system, tr.state[:-1], [], params=loop.params_for(ts), eps=1e-9)


@pytest.fixture(scope="module")
def kkv_loops(trimmed):
    ts, loop, tr = trimmed
    P, K = plant_and_controller(ts, tr, loop=loop)
    return P, K, input_loop(P, K), output_loop(P, K)


def test_polynomial_crossovers_are_stability_margins(kkv_loops):
    s = ct.tf("s")
    loops = [ct.ss(25 / (s**3 + 10 * s**2 + 10 * s + 10)), ct.ss((2 * s + 1) / (s + 3)),
             ct.ss(4 / (s * (s + 1) * (s + 2)))]
    for L in kkv_loops[2:]:
        loops += [mg.loop_at_a_time(L, i) for i in range(L.ninputs)]
    for L in loops:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            out = ct.stability_margins(L, returnall=True)
            wgc, wpc = classical._polynomial_crossovers(L)
        assert _bits(wgc) == _bits(np.atleast_1d(out[4])) and _bits(wpc) == _bits(np.atleast_1d(out[3]))


def test_memoised_loops_are_freshly_built_ones(kkv_loops):
    for L in kkv_loops[2:]:
        for i in range(L.ninputs):
            K = np.eye(L.ninputs)
            K[i, i] = 0.0
            fresh = ct.feedback(L, ct.ss([], [], [], K), sign=-1)[i, i]
            assert all(_bits(getattr(mg.loop_at_a_time(L, i), k)) == _bits(getattr(fresh, k)) for k in "ABCD")
        fresh = ct.feedback(ct.ss([], [], [], np.eye(L.ninputs)), L, sign=-1)
        assert all(_bits(getattr(disk._sensitivity(L), k)) == _bits(getattr(fresh, k)) for k in "ABCD")


def test_one_gain_at_the_input_or_the_output_has_one_range(kkv_loops):
    _, _, Li, Lo = kkv_loops
    a, b = mg.uniform_gain_margin(Li), mg.uniform_gain_margin(Lo)
    assert a.to_dict() == b.to_dict()


@pytest.mark.parametrize("f, bounds", [
    (lambda t: (t - 0.3) ** 2, (-1.0, 2.0)),
    (lambda t: -abs(np.sin(3.0 * t)) + 0.01 * t, (-2.0, 1.5)),
    (lambda t: 1.0 if t < 0.2 else 0.0, (0.0, 1.0)),  # a plateau: golden-section steps only
    (lambda t: -np.exp(-(t + 1.7) ** 2 / 1e-6), (-2.0, -1.0)),  # a needle
    (lambda t: float(np.cos(t)), (np.log10(0.31), np.log10(7.9))),
])
def test_bounded_brent_is_scipys_step_for_step(f, bounds):
    from scipy import optimize

    seen = []
    res = optimize.minimize_scalar(lambda t: seen.append(t) or f(t), bounds=bounds, method="bounded",
                                   options={"xatol": 1e-6})
    gen, ours = disk._bounded_brent(*bounds, 1e-6), []
    x = next(gen)
    try:
        while True:
            ours.append(x)
            x = gen.send(f(x))
    except StopIteration as stop:
        x_min, f_min = stop.value
    assert [float(a) for a in ours] == [float(a) for a in seen]
    assert float(x_min) == float(res.x) and float(f_min) == float(res.fun)


def test_batched_refinements_are_the_refinements_alone(trimmed, kkv_loops):
    if trimmed[0].method != "proposed":
        pytest.skip("one method is enough here (the DOBC loop's margins take half a minute alone)")
    P, K, Li, Lo = kkv_loops
    w = np.logspace(-3, 3, 31)
    for L in (Lo,):
        together = mg.disk_margins_mimo(L, (0.0, 1.0, -1.0), omega=w)
        alone = [mg.disk_margin(L, sigma=s, omega=w, loop="mimo") for s in (0.0, 1.0, -1.0)]
        assert [d.to_dict() for d in together] == [d.to_dict() for d in alone]
    together = mg.simultaneous_disk_margins(P, -K, (0.0, 1.0), omega=w)
    alone = [mg.simultaneous_disk_margin(P, -K, sigma=s, omega=w) for s in (0.0, 1.0)]
    assert [d.to_dict() for d in together] == [d.to_dict() for d in alone]


def test_batched_mu_upper_is_the_one_at_a_time_bound_bit_for_bit(kkv_loops):
    """``disk._mu_upper_batch`` (the disk-margin curves' bound) against ``mu_upper`` matrix by matrix: every path of
    ``mu_upper_with_scaling`` (SISO, non-finite, reducible, AB13MD for <= 3 blocks, D-scaling search for
    more) in one list, so a batched search that let one item's numbers depend on another's would show."""
    from kkv_analysis.linear.mu import mu_upper

    rng = np.random.default_rng(5)

    def cplx(*shape):
        return rng.normal(size=shape) + 1j * rng.normal(size=shape)

    reducible = cplx(5, 5)
    reducible[3:, :3] = 0.0  # block triangular: blocks {0, 1, 2} and {3, 4}
    with_nan = cplx(4, 4)
    with_nan[1, 2] = np.nan
    Ms = [cplx(1, 1), cplx(2, 2), cplx(3, 3), *[cplx(4, 4) for _ in range(3)], *[cplx(6, 6) for _ in range(4)],
          reducible, with_nan, cplx(6, 6) * 1e-3]
    P, K = kkv_loops[:2]
    Pc, Kc = disk._check_pk(P, -K)
    M_of_w, _, _ = disk._input_output_M(Pc, Kc, 0.0)  # the project's own 6 x 6 input-output M
    Ms += list(M_of_w(np.logspace(-2, 2, 12)))
    got = disk._mu_upper_batch(Ms)
    want = np.array([mu_upper(M) for M in Ms])
    assert _bits(got) == _bits(want)
    assert got.shape == (len(Ms),) and np.isinf(got[11]) and np.all(np.isfinite(np.delete(got, 11)))
