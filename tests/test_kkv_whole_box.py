"""The whole box as one LFT of real parameters (kkv_analysis.linear.kkv_uncertain.whole_box_family): the
input-scaled coordinates, the reciprocal inertia coordinate, the remainder's enclosure of fresh members, and the
proven scale checked from the other side by re-trimmed members.

Expected values are derived here from the equations of Ning, Liu, Wang and Luo (2023) as the blocks implement
them: the actuator ``g(u) = u + a tanh(u)`` (the scenario's ``linear_plus_tanh``, ``a = 0.5``), whose slope is
``g'(u) = 1 + a (1 - tanh(u)^2)``; the plant's ``omega' = (J g(u) + d0) / J_true + ...`` (8), so that
``d omega'/d u = g'(u*) / inertia_scale``; the law (61), which divides by ``g'(u*)``. Never by calling the code
under test for them.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from kkv_analysis.errors import ParameterError
from kkv_analysis.linear.kkv_uncertain import (
    SUPPORT_RTOL, coordinate_ureal, input_scaled, member_linearisation, parametric_model, physical_values,
    scaled_value, whole_box_family,
)
from kkv_analysis.studies.robust_stability.study import box_parameters


REF = (10.0, 10.0, 0.0)


@pytest.fixture(scope="module")
def model(mc):
    # a small remainder design (the study uses 16 + 8): enough for the structure under test
    return parametric_model(mc.base, box_parameters(mc.distributions), reference_deg=REF, vertices=8, interior=4,
                            seed=5)


def _slope(u, a=0.5):
    """g'(u) of g(u) = u + a tanh(u), written from the map (not from the actuator block)."""
    t = np.tanh(np.asarray(u, dtype=float))
    return 1.0 + a * (1.0 - t * t)


def _u_states(model):
    return [model.state_names.index(f"controller_u[{k}]") for k in range(3)]


def test_input_scaling_is_the_similarity_by_the_actuator_slopes(mc, model):
    assert mc.base.actuator.kind == "linear_plus_tanh" and mc.base.actuator.a == 0.5  # the map _slope is
    mem = member_linearisation(mc.base, {"plant.disturbance_scale": 3.0}, reference_deg=REF, loops=False)
    s = _slope(mem.trim.u) / _slope(model.nominal_u)
    assert np.all(np.abs(s - 1.0) > 1e-4)  # the member's trim command moved: a real scaling
    T = np.eye(mem.A.shape[0])
    T[_u_states(model), _u_states(model)] = s
    expected = T @ mem.A @ np.linalg.inv(T)
    got = input_scaled(model, mem)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=0.0)
    lam, lam_t = np.linalg.eigvals(mem.A), np.linalg.eigvals(got)
    assert np.max(np.abs(np.sort_complex(lam) - np.sort_complex(lam_t))) <= 1e-8 * np.max(np.abs(lam))


def test_law_and_plant_slopes_cancel_so_the_disturbance_scale_leaves_the_scaled_loop(mc, model):
    """The law divides by g'(u*) and the plant multiplies by it: in the input-scaled coordinates a member that
    moves only u* (the disturbance scale) has the nominal matrix, up to the linearisation's differencing
    noise (relative 1e-9 of the largest entry), while its own matrix moved by about 4 % of it."""
    A0 = model.A0
    mem = member_linearisation(mc.base, {"plant.disturbance_scale": 3.0}, reference_deg=REF, loops=False)
    top = np.max(np.abs(A0))
    assert np.max(np.abs(mem.A - A0)) > 1e-2 * top
    assert np.max(np.abs(input_scaled(model, mem) - A0)) < 1e-9 * top


def test_the_inertia_enters_the_scaled_loop_affinely_in_its_reciprocal(mc, model):
    """``d omega'/d u = g'(u*) / inertia_scale``: the inertia's input-scaled term is affine in ``1 / scale``,
    so the member at 0.9 lies on the line through the nominal along the reciprocal, and off the chord in the
    scale itself by ``(1/0.9 - 1 - (-0.1) * slope)`` times the term, with the chord's slope
    ``(1/1.2 - 1/0.8) / 0.4``."""
    name = "plant.inertia_scale[0]"
    p = next(q for q in model.parameters if q.name == name)
    S = model.S_terms[name]
    mem = member_linearisation(mc.base, {name: 0.9}, reference_deg=REF, loops=False)
    got = input_scaled(model, mem)
    off = np.max(np.abs(got - (model.A0 + (1.0 / 0.9 - 1.0) * S)))
    chord = (1.0 / 1.2 - 1.0 / 0.8) / 0.4
    assert off < 1e-9 * np.max(np.abs(S))
    assert np.max(np.abs(got - (model.A0 + (-0.1 * chord) * S))) > 1e-3 * np.max(np.abs(S))
    # the LFT coordinate 1/J on [1/1.2, 1/0.8]: with J = 1 + 0.2 delta, 1/J(delta) = 1 / (1 + 0.2 delta) is the
    # coordinate's value at -delta, so a scale k is the same box in either coordinate
    q = coordinate_ureal(p)
    assert q.name == "1/" + name and (q.lo, q.nominal, q.hi) == (1.0 / 1.2, 1.0, 1.0 / 0.8)
    for d in (-1.0, -0.37, 0.0, 0.5, 1.0):
        assert q.value(-d) == pytest.approx(1.0 / (1.0 + 0.2 * d), rel=1e-14)
    assert physical_values(model, {"1/" + name: 1.25, "plant.eta_decay": 2.0}) == {name: 0.8, "plant.eta_decay": 2.0}


def test_the_remainder_block_encloses_fresh_members_with_every_parameter_moved(mc, model):
    """Members the remainder was not measured on, with the exact and the trim-coupled parameters all moved:
    each one's deviation from the LFT's affine part lies on the block's support and inside its bound."""
    fam, info = whole_box_family(model)
    keep = np.array(info["keep"])
    ix = np.ix_(keep, keep)
    A0 = model.A0[ix]
    bound = info["bound"]
    on = info["remainder"][ix] > SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0)
    rows, cols = np.flatnonzero(on.any(axis=1)), np.flatnonzero(on.any(axis=0))
    rng = np.random.default_rng(123)
    for _ in range(3):
        d = rng.uniform(-1.0, 1.0, size=len(model.parameters))
        values = {p.name: scaled_value(p, float(x)) for p, x in zip(model.parameters, d)}
        mem = member_linearisation(mc.base, values, reference_deg=REF, loops=False)
        # the LFT's own member at the same parameters (each real scalar at its coordinate's value: the
        # reciprocal for the inertia scales), the remainder block at its nominal 0
        lft = {("1/" + n if n.startswith("plant.inertia_scale") else n):
               (1.0 / v if n.startswith("plant.inertia_scale") else v) for n, v in values.items()}
        affine = np.asarray(fam.at({k: v for k, v in lft.items() if k in fam.parameters}).A)
        E = input_scaled(model, mem)[ix] - affine
        off = E.copy()
        off[np.ix_(rows, cols)] = 0.0
        assert np.all(np.abs(off) <= SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0))
        assert np.linalg.norm(E[np.ix_(rows, cols)], 2) <= bound


def test_whole_box_family_names_its_bad_input(model):
    with pytest.raises(ParameterError, match="no input-scaled family"):
        whole_box_family(model.restricted(model.exact))
    with pytest.raises(ParameterError, match=r"min_scale must be a number in \(0, 1\]; got 0"):
        whole_box_family(model, min_scale=0)
    with pytest.raises(ParameterError, match=r"min_scale must be a number in \(0, 1\]; got 1.0001"):
        whole_box_family(model, min_scale=1.0001)
    _, info = whole_box_family(model, min_scale=1.0)  # the end of the domain
    assert info["min_scale"] == 1.0


@pytest.mark.parametrize(("method", "states", "channels", "ok"), [
    ("quadratic", 46, 128, True), ("quadratic", 46, 129, False), ("auto", 46, 128, True),
    ("auto", 24, 64, True), ("auto", 24, 65, False), ("kyp", 46, 65, False), ("quadratic", 97, 10, False)])
def test_the_quadratic_route_alone_allows_128_channels_just_inside_and_outside(method, states, channels, ok):
    """``QUADRATIC_MAX_CHANNELS = 128`` when no frequency route is tried (method ``quadratic``, or ``auto`` above
    ``FREQUENCY_ROUTE_MAX_STATES = 24`` states), ``LFT_MAX_CHANNELS = 64`` otherwise."""
    from kkv_analysis.linear.robust import FREQUENCY_ROUTE_MAX_STATES, _check_size

    stub = SimpleNamespace(nstates=states, nchannels=(channels, channels))
    quadratic_only = method == "quadratic" or (method == "auto" and states > FREQUENCY_ROUTE_MAX_STATES)
    if ok:
        _check_size(stub, quadratic_only)
    else:
        with pytest.raises(ParameterError, match="CHANNELS|LFT_MAX_STATES"):
            _check_size(stub, quadratic_only)


@pytest.mark.parametrize(("limit_over_min", "route"), [(1.0, "input_scaled"), (1.0 - 1e-9, "complex_block")])
def test_the_study_takes_the_input_scaled_family_only_where_its_block_allows_a_bound(model, monkeypatch,
                                                                                  limit_over_min, route):
    """The remainder block covers the remainder from ``min_scale`` up and allows at most the small-gain limit:
    at a limit equal to ``min_scale`` the input-scaled family is analysed, just below it the complex block."""
    import kkv_analysis.studies.robust_stability.study as rs

    _, info = whole_box_family(model)
    monkeypatch.setattr(rs, "block_tolerance",
                        lambda *a, **k: {"tolerance": 1.0, "frequency": 1.0, "bound": 1.0,
                                         "scale": info["min_scale"] * limit_over_min})
    _, support, got = rs._box_family(model)
    assert got == route and ("min_scale" in support) == (route == "input_scaled")


def _members_stable(mc, model, scale, directions, seed):
    """Re-trimmed, re-linearised members on the box scaled by ``scale``: ``directions`` random vertices of it
    (every parameter at +-scale), each one's largest pole real part [1/s]."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(directions):
        d = rng.choice([-1.0, 1.0], size=len(model.parameters)) * scale
        values = {p.name: scaled_value(p, float(x)) for p, x in zip(model.parameters, d)}
        mem = member_linearisation(mc.base, values, reference_deg=REF, loops=False)
        out.append(float(np.max(np.linalg.eigvals(mem.A).real)))
    return out


@pytest.fixture(scope="module")
def proven(model):
    from kkv_analysis.linear.robust_quadratic import quadratic_bound

    fam, info = whole_box_family(model)
    return quadratic_bound(fam, k_max=0.6, time_limit_s=120.0)


@pytest.mark.slow
def test_dense_sampling_of_the_proven_whole_box_finds_no_unstable_member(mc, model, proven):
    """The other side of the proven scale: 200 vertices of the box scaled by it, re-trimmed and re-linearised
    (their own nonlinear loops, not the LFT), are all stable."""
    assert 0.2 < proven.lower < 0.6
    worst = max(_members_stable(mc, model, proven.lower, 200, seed=7))
    assert worst < 0.0


@pytest.mark.slow
def test_the_whole_box_proven_piece_by_piece_at_40_percent_has_no_unstable_vertex(mc, model):
    """Branch and bound over the inertia scales (kkv_analysis.linear.robust_pieces) proves the box scaled by
    0.4, beyond the single certificate; 200 vertices of that box, re-trimmed and re-linearised, are stable."""
    from kkv_analysis.linear.kkv_uncertain import _whole_box_terms
    from kkv_analysis.linear.robust_pieces import pieces_bound

    mats, params, *_ = _whole_box_terms(model)
    _, info = whole_box_family(model)
    ix = np.ix_(info["keep"], info["keep"])
    r = pieces_bound(model.A0[ix], {k: M[ix] for k, M in mats.items()}, params, 0.4,
                     remainder=info["remainder"][ix] * 0.4, max_pieces=40, time_limit_s=1200.0,
                     split=[k for k in mats if k.startswith("1/plant.inertia_scale")])
    assert r.proven and r.certified >= 2
    assert max(_members_stable(mc, model, 0.4, 200, seed=11)) < 0.0
