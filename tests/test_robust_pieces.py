"""Branch and bound over sub-boxes (kkv_analysis.linear.robust_pieces): a textbook oscillator whose stability
boundary and single-certificate bound are known in closed form, the thresholds just inside and outside, and
named errors for bad input."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from kkv_analysis.errors import ParameterError
from kkv_analysis.linear.robust_pieces import pieces_bound
from kkv_analysis.linear.robust_quadratic import quadratic_bound
from kkv_analysis.linear.uncertain import UReal, from_parametric

C = 0.2  # damping of x'' + c x' + (1 + p) x = 0
A0 = np.array([[0.0, 1.0], [-1.0, -C]])
M = np.array([[0.0, 0.0], [-1.0, 0.0]])  # d A / d p: the stiffness 1 + p
P = UReal("p", 0.0, -1.0, 1.0)


def test_one_certificate_gives_the_complex_stability_radius():
    """With one constant-scaled certificate the real parameter is treated as a complex one: the bound is the
    complex stability radius 1 / sup_w |G(jw)| of G(s) = -1 / (s^2 + c s + 1) (M = B C, B = [0; -1],
    C = [1, 0]), i.e. c sqrt(1 - c^2 / 4) (Hinrichsen and Pritchard, Mathematical Systems Theory I, 2005,
    section 5.3), far below the real boundary |p| < 1 (the stiffness 1 + p > 0)."""
    G = from_parametric(ct.ss(A0, np.zeros((2, 1)), np.zeros((1, 2)), 0.0), {"p": (M, None, None, None)}, {"p": P})
    radius = C * math.sqrt(1.0 - C * C / 4.0)
    lower = quadratic_bound(G, k_max=2.0).lower
    assert 0.99 * radius <= lower <= radius


def test_pieces_prove_the_box_just_inside_the_real_boundary_and_never_outside():
    """The box scaled by k is stable exactly when k < 1 (the member p = -k has stiffness 1 - k). Pieces prove
    k = 0.97 (each piece's own certificate), and at k = 1.02 the piece holding p = -1.02 (an unstable member) is
    never proven: the run ends unproven at its bound on certificates."""
    inside = pieces_bound(A0, {"p": M}, {"p": P}, 0.97, max_pieces=40)
    assert inside.proven and inside.reason == "" and inside.least_piece_scale == 1.0
    assert inside.certified >= 2 and inside.certificates == inside.certified + sum(inside.splits.values())
    outside = pieces_bound(A0, {"p": M}, {"p": P}, 1.02, max_pieces=12)
    assert not outside.proven and outside.certificates == 12 and "max_pieces" in outside.reason
    # one certificate alone cannot prove the inside target: the pieces are what proves it
    assert pieces_bound(A0, {"p": M}, {"p": P}, 0.97, max_pieces=1).proven is False


def test_pieces_bound_names_its_bad_input():
    with pytest.raises(ParameterError, match=r"target must be a finite number > 0; got 0"):
        pieces_bound(A0, {"p": M}, {"p": P}, 0.0)
    with pytest.raises(ParameterError, match=r"max_pieces must be an integer >= 1; got 0"):
        pieces_bound(A0, {"p": M}, {"p": P}, 0.5, max_pieces=0)
    with pytest.raises(ParameterError, match=r"time_limit_s must be a finite number > 0; got inf"):
        pieces_bound(A0, {"p": M}, {"p": P}, 0.5, time_limit_s=math.inf)
    with pytest.raises(ParameterError, match=r"'q' is in only one of them"):
        pieces_bound(A0, {"p": M, "q": M}, {"p": P}, 0.5)
    assert pieces_bound(A0, {"p": M}, {"p": P}, 0.1, max_pieces=1).proven  # the smallest budget, a provable box


def test_a_given_split_order_is_followed_and_named_when_wrong():
    """With ``split``, pieces are halved only along the named parameters: a second parameter that does not
    move the boundary (its term 0.01 M) is never split, and the inside target is still proven."""
    terms = {"p": M, "q": 0.01 * M}
    params = {"p": P, "q": UReal("q", 0.0, -1.0, 1.0)}
    r = pieces_bound(A0, terms, params, 0.9, max_pieces=40, split=["p"])
    assert r.proven and set(r.splits) == {"p"}
    with pytest.raises(ParameterError, match=r"split must name parameters of terms; got \['z'\]"):
        pieces_bound(A0, terms, params, 0.9, split=["z"])
    with pytest.raises(ParameterError, match=r"split must name parameters of terms; got \[\]"):
        pieces_bound(A0, terms, params, 0.9, split=[])
