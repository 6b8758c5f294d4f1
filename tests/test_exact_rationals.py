"""The package's one float/rational converter and its one exact LDL^T decision (kkv_analysis.linear.exact),
which the audit's certifiers and SOS check call.

Expected values are worked by hand beside each case (the LDL^T pivots of a 2x2 matrix [[a, b], [b, c]] are
a and c - b^2/a; Sylvester's criterion: positive definite iff both are > 0).
"""

from fractions import Fraction

import pytest
import sympy as sp
from flint import fmpq

from kkv_analysis.audit import check_positive_definite  # the public path (as tests/test_audit_certify.py)
from kkv_analysis.errors import ParameterError
from kkv_analysis.linear.exact import ldl_exact, to_fmpq


def q(*rows):
    return [[fmpq(x) if not isinstance(x, fmpq) else x for x in r] for r in rows]


def test_to_fmpq_takes_every_number_exactly():
    # 0.1 is the binary double 3602879701896397 / 2^55 (IEEE 754 round-to-nearest of 1/10)
    assert to_fmpq(0.1) == fmpq(3602879701896397, 2 ** 55)
    assert to_fmpq(7) == fmpq(7)
    assert to_fmpq(Fraction(-3, 8)) == fmpq(-3, 8)
    assert to_fmpq("0.1") == fmpq(1, 10)  # a decimal string is the decimal, not its nearest double
    assert to_fmpq(sp.Rational(3, 7)) == fmpq(3, 7)  # the SOS check's exact sympy coefficients
    assert to_fmpq(sp.Integer(-5)) == fmpq(-5)
    assert to_fmpq(fmpq(2, 3)) == fmpq(2, 3)


@pytest.mark.parametrize("bad", [True, float("inf"), float("nan")])
def test_to_fmpq_refuses_a_truth_value_and_a_non_finite_float_by_name(bad):
    with pytest.raises(ParameterError, match="to_fmpq: .*got"):
        to_fmpq(bad)


def test_ldl_exact_pivots_of_a_positive_definite_matrix():
    # [[2, 1], [1, 2]]: pivots 2 and 2 - 1/2 = 3/2
    d = ldl_exact(q([2, 1], [1, 2]))
    assert d.positive_definite and d.pivots == (fmpq(2), fmpq(3, 2)) and d.witness is None


def test_ldl_exact_witness_of_an_indefinite_matrix():
    # [[1, 2], [2, 1]]: pivots 1 and 1 - 4 = -3; L = [[1, 0], [2, 1]], v = L^{-T} e_2 = (-2, 1),
    # v^T A v = (-2, 1) . (0, -3) = -3
    d = ldl_exact(q([1, 2], [2, 1]))
    assert not d.positive_definite and d.failing_index == 1
    assert d.witness == (fmpq(-2), fmpq(1)) and d.quad == fmpq(-3)


def test_ldl_exact_threshold_just_inside_and_just_outside():
    # [[1, 1], [1, 1 + e]]: second pivot e; positive definite iff e > 0
    tiny = fmpq(1, 2 ** 52)
    assert ldl_exact(q([1, 1], [1, fmpq(1) + tiny])).positive_definite
    singular = ldl_exact(q([1, 1], [1, 1]))
    # e = 0: v = (-1, 1) with A v = 0, so v^T A v = 0 exactly (semidefinite, not definite)
    assert not singular.positive_definite and singular.quad == 0 and singular.witness == (fmpq(-1), fmpq(1))
    assert not ldl_exact(q([1, 1], [1, fmpq(1) - tiny])).positive_definite


def test_the_certifier_reports_the_linear_decision():
    r = check_positive_definite([[1.0, 2.0], [2.0, 1.0]], name="M")
    assert not r.positive_definite and r.failing_index == 1 and r.witness_value == "-3"
    assert check_positive_definite([[2, 1], [1, 2]]).least_pivot == 1.5


# ------------------------------------------------------------------ Routh's array and the residual bound

def test_routh_sign_changes_count_the_right_half_plane_roots():
    import numpy as np

    from kkv_analysis.linear.exact import hurwitz_exact

    # det(sI - A) for A = diag(1, 2, -4): (s - 1)(s - 2)(s + 4) = s^3 + s^2 - 10 s + 8; Routh's first column
    # 1, 1, (1 * -10 - 1 * 8) / 1 = -18, 8: signs +, +, -, +, two changes = the two roots 1 and 2
    two = hurwitz_exact(np.diag([1.0, 2.0, -4.0]))
    assert two["first_column_signs"] == [1, 1, -1, 1] and two["sign_changes"] == 2 and not two["hurwitz"]
    # A = diag(1, -2, -4): s^3 + 5 s^2 + 2 s - 8; column 1, 5, (5 * 2 + 8) / 5 = 18/5, -8: one change
    one = hurwitz_exact(np.diag([1.0, -2.0, -4.0]))
    assert one["first_column_signs"] == [1, 1, 1, -1] and one["sign_changes"] == 1
    stable = hurwitz_exact(np.diag([-1.0, -2.0, -4.0]))
    assert stable["hurwitz"] and stable["sign_changes"] == 0


def test_the_residual_bound_decides_not_the_float_image():
    from flint import fmpq_mat

    from kkv_analysis.linear.exact import positive_definite_exact

    # S = diag(1/2, y) exactly, with the float image 0.5 I: tau = 1/4, L L^T = I/4, R = S - L L^T - tau I =
    # diag(0, y - 1/2), so the proof holds iff (y - 1/2)^2 < tau^2 = 1/16, i.e. |y - 1/2| < 1/4
    def proven(y):
        S = fmpq_mat(2, 2, [fmpq(1, 2), 0, 0, y])
        return positive_definite_exact(S, S_float=[[0.5, 0.0], [0.0, 0.5]])["positive_definite"]

    assert proven(fmpq(26, 100)) and proven(fmpq(74, 100))  # just inside
    assert not proven(fmpq(1, 4)) and not proven(fmpq(3, 4))  # on the bound: not proven
    assert not proven(fmpq(0))  # singular S: a misleading float image proves nothing (residual 1/4 < 1)
