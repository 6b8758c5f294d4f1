"""Guards on the proof audit's exact rate certificate: which rate is reported, which pivot is "least", and
the early exit at the first failing matrix (issue 34).

:func:`kkv_analysis.audit.certificates.rate_records` tries ``alpha * factor`` for the factors of
``RATE_BACKOFF`` in turn and keeps the first at which every matrix passes; within one rate it stops at the
first matrix that fails. With ``P = I`` and ``A_i = -r_i I`` the LMI matrix is
``-(A_i^T P + P A_i + 2 a P) = 2 (r_i - a) I``: it is positive definite iff ``a < r_i``, with every pivot
``2 (r_i - a)``. So the kept rate, the least pivot and the failing matrix are derived by hand below, on
matrices whose order makes the alternatives (first vs least pivot, first vs last failing matrix, first vs
last passing factor) differ.

Also :func:`kkv_analysis.audit.exact.item_grade`, the grade of an item from its rigorous records: the
strongest grade only when every supporting record allows it.

Inventory: ``certificates.rate_records`` (first passing factor; least pivot over the matrices; early exit),
``exact.item_grade`` (all vs any supporting record; contrast records left out), ``exact.exact_row`` (counts).
"""

from __future__ import annotations

import numpy as np
import pytest

from kkv_analysis.audit import certificates as cert


def _run(rates, alpha, P=None):
    As = [-r * np.eye(2) for r in rates]
    return cert.rate_records(As, np.eye(2) if P is None else P, alpha, what="t", region="r")


def test_the_first_backoff_at_which_every_matrix_passes_is_kept_with_the_least_pivot():
    # alpha = 0.52, r = (1, 0.5): a < 0.5 needed. Factors 1 ... 0.99 give a >= 0.5148 (fail at matrix 1);
    # 0.9 gives a = 0.468 (passes); 0.5 would too, but the first passing factor is kept
    recs, info = _run((1.0, 0.5), 0.52)
    assert recs[0]["grade"] == "proven"
    assert info["alpha_exact"] == pytest.approx(0.52 * 0.9, rel=1e-15)
    # pivots 2 (1 - 0.468) = 1.064 and 2 (0.5 - 0.468) = 0.064: the least is the second matrix's
    assert info["least_pivot"] == pytest.approx(2 * (0.5 - 0.468), rel=1e-9)
    tried = info["tried"]
    assert [t["passed"] for t in tried] == [False] * 5 + [True]
    assert all(t["first_failing_matrix"] == 1 for t in tried[:5]) and tried[5]["first_failing_matrix"] is None
    # the same matrices in the other order: the least pivot now comes from the first matrix, the same value
    _, info = _run((0.5, 1.0), 0.52)
    assert info["least_pivot"] == pytest.approx(2 * (0.5 - 0.468), rel=1e-9)
    assert info["tried"][0]["first_failing_matrix"] == 0


def test_a_rate_just_below_the_slowest_matrix_passes_at_once_and_just_above_backs_off():
    _, info = _run((1.0, 0.5), 0.5 * (1 - 1e-9))  # just inside: a < 0.5 at factor 1
    assert info["alpha_exact"] == 0.5 * (1 - 1e-9) and len(info["tried"]) == 1
    _, info = _run((1.0, 0.5), 0.5)  # at the boundary the pivot is 0: not positive; the next factor passes
    assert info["tried"][0]["passed"] is False and info["alpha_exact"] == pytest.approx(0.5 * (1 - 1e-7), rel=1e-15)
    # no factor passes: alpha = 1.25, the smallest factor 0.5 gives a = 0.625 > 0.5: searched, no rate
    recs, info = _run((1.0, 0.5), 1.25)
    assert recs[0]["grade"] == "searched" and info["alpha_exact"] is None and len(info["tried"]) == 7


def test_the_check_stops_at_the_first_failing_matrix(monkeypatch):
    calls = []
    real = cert.check_positive_definite

    def counting(M, **kwargs):
        calls.append(kwargs.get("name", ""))
        return real(M, **kwargs)

    monkeypatch.setattr(cert, "check_positive_definite", counting)
    # r = (0.1, 1, 1): at a = 0.2 * factor the first matrix fails for factors down to 0.9 (a = 0.18 > 0.1);
    # factor 0.5 (a = 0.1) gives a zero pivot: fails too. Per rate: one check (matrix 0), the other two skipped
    _, info = _run((0.1, 1.0, 1.0), 0.2)
    assert info["alpha_exact"] is None
    assert calls[0] == "P" and len(calls) == 1 + len(cert.RATE_BACKOFF)
    assert all(c.startswith("-(A[0]") for c in calls[1:])
    # the plain computation (every matrix checked) finds the same: no rate passes for the first matrix
    for factor in cert.RATE_BACKOFF:
        assert not 0.2 * factor < 0.1


def test_a_p_that_is_not_positive_definite_is_refused_before_any_rate():
    recs, info = _run((1.0,), 0.5, P=np.diag([1.0, -1e-12]))
    assert recs[0]["grade"] == "searched" and recs[0]["what"] == "t: P > 0"
    assert info["alpha_exact"] is None and "tried" not in info
    assert info["P_positive_definite"]["positive_definite"] is False


def _r(grade, role="supports", **kw):
    return {"what": "w", "region": "r", "method": "m", "grade": grade, "role": role, **kw}


def test_an_item_is_proven_only_when_every_supporting_record_is():
    from kkv_analysis.audit.exact import exact_row, item_grade

    assert item_grade("holds", [_r("proven"), _r("proven")], "sampled") == "proven"
    assert item_grade("holds", [_r("proven"), _r("searched")], "sampled") == "sampled"  # all, not any
    # a contrast record does not enter the grade, whatever it is
    assert item_grade("holds", [_r("proven"), _r("searched", role="contrast")], "sampled") == "proven"
    assert item_grade("holds", [_r("proven", role="contrast")], "sampled") == "sampled"  # nothing supports
    # a record that disagrees with the audit's reading: the fallback, even a contrast one
    assert item_grade("holds", [_r("proven"), _r("proven", role="contrast", agrees=False)], "bounded") == "bounded"
    assert item_grade("fails", [_r("proven"), _r("counterexample")], "sampled") == "counterexample"
    assert item_grade("fails", [_r("proven")], "sampled") == "sampled"  # no counterexample among them
    assert item_grade("holds", [_r("proven"), _r("counterexample")], "sampled") == "sampled"
    assert item_grade("holds only on a region", [_r("proven"), _r("counterexample")], "sampled") == "proven"
    assert item_grade("unclear", [_r("proven")], "sampled") == "sampled"
    row = exact_row([_r("proven"), _r("counterexample"), _r("searched"), _r("proven", role="contrast")])
    assert row.value == "1 proven, 1 refuted by a counterexample, 1 not decided" and row.reference == "of 3 statements"
