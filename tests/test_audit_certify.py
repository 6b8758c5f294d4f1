"""The public certifiers (kkv_analysis.audit.certify, check_identity, enclose_root, check_positive_definite)
on statements with known answers, bad input and budgets.

Every expected value is computed here independently of the code under test: closed forms, mpmath at 50
digits, Python's ``fractions`` for exact rationals.
"""

from __future__ import annotations

import math
import re
import time
from fractions import Fraction

import mpmath
import pytest
import sympy as sp

from kkv_analysis.audit import (
    CertifyError,
    certify,
    check_identity,
    check_positive_definite,
    enclose_root,
    iv,
)
from kkv_analysis.errors import ParameterError

# ----------------------------------------------------------------------------- certify: known answers


def test_true_inequality_tight_at_a_corner_is_proven_and_just_outside_is_refuted():
    # x^2 + y^2 <= 2 on [0, 1]^2: equality at the corner (1, 1) only
    res = certify(lambda x, y: x * x + y * y - 2, {"x": (0.0, 1.0), "y": (0.0, 1.0)})
    assert res.status == "proven" and res.grade == "proven"
    assert res.upper_bound == 0.0  # decided at the corner itself, where the value is exactly 0
    # just outside: the box grown by 2^-20 on each side contains points with x^2 + y^2 > 2
    h = 1.0 + 2.0**-20
    bad = certify(lambda x, y: x * x + y * y - 2, {"x": (0.0, h), "y": (0.0, h)})
    assert bad.status == "counterexample" and bad.grade == "counterexample"
    px, py = bad.point
    assert Fraction(px) ** 2 + Fraction(py) ** 2 > 2  # exact re-check of the reported point
    (x0, x1), (y0, y1) = bad.failing_box
    assert x0 <= px <= x1 and y0 <= py <= y1


def _bump(height: str, width: float = 1e-5, at: tuple[float, float] = (0.3141, 0.2718)):
    """-10^-3 + height exp(-(r/width)^2): positive only on a disc of radius ~width near ``at`` when height > 1e-3."""
    h = iv.exact(height)

    def f(x, y):
        r2 = ((x - at[0]) ** 2 + (y - at[1]) ** 2) / (width * width)
        return -iv.exact("0.001") + h * iv.exp(-r2)

    return f


def test_false_inequality_violated_only_on_a_tiny_sub_box_is_found():
    # violated where exp(-r^2) > 1/2, i.e. r < sqrt(ln 2) * 1e-5: a disc of area ~ 2e-10 of the unit square
    res = certify(_bump("0.002"), {"x": (0.0, 1.0), "y": (0.0, 1.0)}, max_boxes=20_000)
    assert res.status == "counterexample"
    px, py = res.point
    with mpmath.workdps(50):
        r2 = ((mpmath.mpf(px) - mpmath.mpf(0.3141)) ** 2 + (mpmath.mpf(py) - mpmath.mpf(0.2718)) ** 2) / mpmath.mpf(1e-5) ** 2
        value = -mpmath.mpf("0.001") + mpmath.mpf("0.002") * mpmath.exp(-r2)
    assert value > 0
    (x0, x1), (y0, y1) = res.failing_box
    assert (x1 - x0) * (y1 - y0) < 1e-6  # a small sub-box, found by the best-first search


def test_the_same_bump_just_below_the_threshold_is_proven():
    # height 0.0009999: the maximum is -10^-7 < 0 (just inside the threshold of the previous test's statement)
    res = certify(lambda x: -iv.exact("0.001") + iv.exact("0.0009999") * iv.exp(-((x - 0.3141) / 1e-5) ** 2),
                  {"x": (0.0, 1.0)}, max_boxes=50_000)
    assert res.status == "proven" and res.upper_bound < 0


def test_lemma1_constant_just_above_and_just_below_the_exact_maximum():
    # kappa* = max_s s (1 - tanh s) = 0.2784645427...: independent value by mpmath's root finder at 50 digits
    with mpmath.workdps(50):
        s_star = mpmath.findroot(lambda s: 1 - mpmath.tanh(s) - s / mpmath.cosh(s) ** 2, 0.64)
        kappa_star = s_star * (1 - mpmath.tanh(s_star))
    assert 0.27846 < kappa_star < 0.27847

    def F(k):
        return lambda s: s - s * iv.tanh(s) - iv.exact(k)

    assert certify(F("0.27847"), {"s": (0.0, 40.0)}).status == "proven"
    below = certify(F("0.27846"), {"s": (0.0, 40.0)})
    assert below.status == "counterexample"
    s = below.point[0]
    with mpmath.workdps(50):
        assert mpmath.mpf(s) * (1 - mpmath.tanh(mpmath.mpf(s))) > mpmath.mpf("0.27846")


def test_a_statement_on_a_degenerate_side_and_a_constant():
    assert certify(lambda x, y: x + y - 1, {"x": (0.5, 0.5), "y": (0.0, 0.5)}).status == "proven"
    assert certify(lambda x: iv.exact("-1"), {"x": (0.0, 1.0)}).status == "proven"
    assert certify(lambda x: iv.exact("1"), {"x": (0.0, 1.0)}).status == "counterexample"


# ----------------------------------------------------------------------------- certify: budgets, bad input


def test_a_region_too_fine_for_the_budget_is_undecided_never_proven():
    # -(x - 1/2)^2 <= 0 is true but tight at an interior point, where no enclosure can reach below 0
    res = certify(lambda x: -(x - 0.5) ** 2, {"x": (0.0, 1.0)}, max_boxes=200)
    assert res.status == "undecided" and res.grade == "searched"
    assert res.boxes == 200 and "box budget" in res.reason
    assert 0 < res.unresolved_volume < 1 and 0 < res.unresolved_fraction < 1
    lo, hi = res.failing_box[0]
    assert lo <= 0.5 <= hi


def test_the_time_budget_ends_the_search_in_bounded_time():
    start = time.perf_counter()
    # true (sin sin <= 1) but tight at ~ 9000 points of the square: far more boxes than 0.3 s allows
    res = certify(lambda x, y: iv.sin(300 * x) * iv.sin(300 * y) - 1, {"x": (0.0, 1.0), "y": (0.0, 1.0)},
                  max_boxes=2_000_000, max_seconds=0.3)
    assert res.status == "undecided" and "time budget" in res.reason
    assert time.perf_counter() - start < 3.0


def test_an_expression_undefined_on_part_of_the_box_is_undecided():
    # sqrt(x) - 10 <= 0 is true where it is defined; on x < 0 it is not defined: never a silent "holds"
    res = certify(lambda x: iv.sqrt(x) - 10, {"x": (-1.0, 1.0)}, max_boxes=500)
    assert res.status == "undecided" and "NaN" in res.reason
    assert res.unresolved_volume == pytest.approx(1.0, abs=0.01)  # the half x < 0
    # the same statement on x >= 0 (a side starting exactly at 0) is proven
    assert certify(lambda x: iv.sqrt(x) - 10, {"x": (0.0, 1.0)}).status == "proven"


@pytest.mark.parametrize("box, words", [
    ({"x": (0.0, math.inf)}, ["'x'", "finite", "inf"]),
    ({"x": (-math.inf, 0.0)}, ["'x'", "finite"]),
    ({"x": (math.nan, 1.0)}, ["'x'", "finite", "nan"]),
    ({"x": (1.0, 0.0)}, ["'x'", "inverted", "lo = 1.0 > hi = 0.0"]),
    ({"x": (0.0,)}, ["'x'", "pair (lo, hi)"]),
    ({}, ["at least one side"]),
    ("x in [0, 1]", ["box must be a mapping"]),
])
def test_bad_boxes_are_named_errors(box, words):
    with pytest.raises(ParameterError) as info:
        certify(lambda x: x, box)
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("kw, words", [
    ({"max_boxes": 0}, ["max_boxes", "0"]), ({"max_boxes": True}, ["max_boxes"]),
    ({"max_boxes": 10**9}, ["max_boxes", "2000000"]), ({"max_seconds": 0.0}, ["max_seconds"]),
    ({"max_seconds": math.inf}, ["max_seconds", "600"]), ({"min_width": -1.0}, ["min_width"]),
])
def test_bad_budgets_are_named_errors(kw, words):
    with pytest.raises(ParameterError) as info:
        certify(lambda x: x, {"x": (0.0, 1.0)}, **kw)
    for w in words:
        assert w in str(info.value)


def test_a_statement_that_cannot_be_evaluated_on_balls_is_a_named_error():
    with pytest.raises(CertifyError, match="cannot be evaluated on interval balls.*iv.sin"):
        certify(lambda x: math.sin(x) - 2, {"x": (0.0, 1.0)})
    with pytest.raises(CertifyError, match="must return a number"):
        certify(lambda x: True, {"x": (0.0, 1.0)})
    with pytest.raises(CertifyError, match="integer power"):
        certify(lambda x: x ** 0.5, {"x": (0.0, 1.0)})


def test_the_interval_functions_work_on_floats_and_enclose_on_balls():
    from flint import arb

    assert iv.tanh(0.5) == math.tanh(0.5) and iv.sqrt(2.0) == math.sqrt(2.0)
    ball = iv.sin(arb(1).union(arb(2)))
    assert ball.contains(math.sin(1.0)) and ball.contains(math.sin(1.5)) and ball.contains(math.sin(2.0))
    assert (iv.exact("1/3") * 3).contains(1) and not iv.exact("0.2785").contains(arb(0.2786))
    with pytest.raises(CertifyError, match="iv.exact"):
        iv.exact("zero point two")


# ----------------------------------------------------------------------------- check_identity


def test_identities_and_ones_that_differ_by_one_sign():
    a, b = sp.symbols("a b", real=True)
    assert check_identity((a + b) ** 2, a ** 2 + 2 * a * b + b ** 2).status == "identical"
    res = check_identity((a + b) ** 2, a ** 2 - 2 * a * b + b ** 2)
    assert res.status == "different" and res.grade == "counterexample"
    assert sp.simplify(sp.sympify(res.difference, locals={"a": a, "b": b}) - 4 * a * b) == 0
    w = {k: Fraction(v) for k, v in res.witness.items()}
    assert (w["a"] + w["b"]) ** 2 != w["a"] ** 2 - 2 * w["a"] * w["b"] + w["b"] ** 2  # exact re-check
    x = sp.Symbol("x", real=True)
    assert check_identity(sp.sin(x) ** 2 + sp.cos(x) ** 2, 1).identical
    assert check_identity(sp.sin(x) ** 2 - sp.cos(x) ** 2, 1).status == "different"
    # the determinant of (4) with the sign of (12) and without it
    th, gm = sp.symbols("theta gamma", real=True)
    G = sp.Matrix([[sp.cos(gm), sp.sin(gm), 0], [-sp.sin(gm) / sp.cos(th), sp.cos(gm) / sp.cos(th), 0],
                   [sp.tan(th) * sp.sin(gm), -sp.tan(th) * sp.cos(gm), 1]])
    assert check_identity(G.det(), 1 / sp.cos(th)).identical
    assert check_identity(G.det(), -1 / sp.cos(th)).status == "different"
    assert check_identity("x**2 - 1", "(x - 1)*(x + 1)").identical  # strings
    assert check_identity(sp.Matrix([a, b]), [a, b]).identical  # matrices elementwise


def test_check_identity_bad_input():
    with pytest.raises(ParameterError, match=re.escape("lhs = 'x +' is not an expression")):
        check_identity("x +", "x")
    with pytest.raises(ParameterError, match="same shape"):
        check_identity(sp.Matrix([1, 2]), sp.Matrix([1, 2, 3]))
    with pytest.raises(ParameterError, match="rhs must be"):
        check_identity("x", object())


# ----------------------------------------------------------------------------- enclose_root


def test_interval_newton_encloses_atanh_quarter_and_the_lemma1_maximiser():
    enc = enclose_root(lambda s: 16 * iv.tanh(s) ** 2 - 1, (0.1, 1.0))
    assert enc.unique and enc.radius < 1e-30
    with mpmath.workdps(50):
        exact = mpmath.atanh(mpmath.mpf(1) / 4)
    assert enc.lo <= float(exact) <= enc.hi or abs(enc.mid - float(exact)) < 1e-16
    enc2 = enclose_root(lambda s: 1 - iv.tanh(s) - s * iv.sech(s) ** 2, (0.5, 2.0))
    assert enc2.unique and enc2.mid == pytest.approx(0.6392322713805, abs=1e-12)


def test_enclose_root_bad_input():
    with pytest.raises(ParameterError, match="no root"):
        enclose_root(lambda s: s * s + 1, (0.0, 1.0))
    with pytest.raises(ParameterError, match="lo < hi"):
        enclose_root(lambda s: s, (1.0, 0.0))


# ----------------------------------------------------------------------------- exact positive definiteness


def _ldl(L: list[list[Fraction]], d: list[Fraction]) -> list[list[Fraction]]:
    n = len(d)
    return [[sum(L[i][k] * d[k] * L[j][k] for k in range(n)) for j in range(n)] for i in range(n)]


def test_a_matrix_positive_definite_only_to_1e_minus_12():
    # M = L D L^T with an integer unit lower-triangular L and D = diag(1, 2, 3, 1, 2, delta): exactly PD iff delta > 0
    L = [[Fraction(int(i == j) if j >= i else (3 * i - 2 * j) % 7 - 3) for j in range(6)] for i in range(6)]
    for delta, pd in ((Fraction(1, 10**12), True), (Fraction(-1, 10**12), False), (Fraction(0), False)):
        M = _ldl(L, [Fraction(v) for v in (1, 2, 3, 1, 2)] + [delta])
        res = check_positive_definite(M)
        assert res.positive_definite is pd
        if pd:
            assert Fraction(res.least_pivot_exact) == delta  # the pivots of LDL^T are D exactly
        else:
            v = [Fraction(x) for x in res.witness]
            quad = sum(v[i] * M[i][j] * v[j] for i in range(6) for j in range(6))
            assert quad <= 0 and quad == Fraction(res.witness_value)  # exact re-check of the witness


def test_a_float_matrix_is_decided_exactly_as_given():
    # [[1, 1], [1, 1 - 1e-12]]: det = -(1e-12 as a double) < 0, not PD; v = (-1, 1) gives v^T M v = -that double
    res = check_positive_definite([[1.0, 1.0], [1.0, 1.0 - 1e-12]])
    assert not res.positive_definite
    v = [Fraction(x) for x in res.witness]
    M = [[Fraction(1), Fraction(1)], [Fraction(1), Fraction(1.0 - 1e-12)]]
    assert sum(v[i] * M[i][j] * v[j] for i in range(2) for j in range(2)) < 0
    assert check_positive_definite([[1.0, 1.0], [1.0, 1.0 + 1e-12]]).positive_definite
    with pytest.raises(ParameterError, match=r"exactly symmetric; entry \(0, 1\)"):
        check_positive_definite([[1.0, 0.5], [0.5000000001, 1.0]])
    with pytest.raises(ParameterError, match="square"):
        check_positive_definite([[1.0, 0.0]])


def test_the_readme_example_runs_and_says_what_its_comments_say(capsys):
    # the code block of the README section "Proving your own statements", executed as written
    from readme_blocks import run_python_block

    run_python_block("### Proving your own statements")
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("proven ") and lines[1].startswith("counterexample (0.64453125,)")
    assert lines[2] == "identical" and lines[3].startswith("different 2/cos(theta)")


def test_enclose_root_bisects_towards_the_sign_change_when_the_slope_contains_zero():
    # f(x) = 2 - x^2 on [-0.5, 3]: f' = -2x contains 0, so the start is bisected first: f(-0.5) = 1.75 > 0 and
    # f(1.25) = 0.4375 > 0, so the root is in the upper half [1.25, 3] (Bolzano), where Newton then encloses
    # the one root sqrt(2) = 1.41421356237...
    r = enclose_root(lambda x: 2 - x * x, (-0.5, 3.0))
    assert r.unique and r.lo <= math.sqrt(2.0) <= r.hi and r.hi - r.lo < 1e-12
