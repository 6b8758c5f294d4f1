"""Guards on the memos of the margin pipeline (:mod:`kkv_analysis.linear.lti`): a hit is what the plain
computation returns, a realisation that differs in content misses, and the shortcut is taken (issue 34).

The plain computation is python-control's own ``StateSpace.horner`` (the frequency response at ``j w``);
the memo key is the realisation's content (its matrices' bytes and ``dt``), cached on the object with the
ids of the arrays it was made from. The inputs are built to make the memo matter: two systems with the same
shapes and one entry different (a key of shapes only would confuse them), one object whose ``A`` is replaced
after its key was cached (a key cached per object only would serve the old response), and a memo filled
past its size (the oldest entry goes first).

Inventory: ``lti._sys_key`` (per-object key cache), ``lti._remember`` (eviction), ``lti._freqresp``
(response memo), ``lti._laub`` (Hessenberg memo).
"""

from __future__ import annotations

import control as ct
import numpy as np

from kkv_analysis.linear import lti


def _sys(a01=1.0):
    A = np.array([[-1.0, a01], [0.0, -2.0]])
    return ct.ss(A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])


W = np.array([0.1, 1.0, 10.0])


def _plain(sys, w):
    return np.asarray(sys.horner(1j * w)).transpose(2, 0, 1)


def test_a_hit_is_the_plain_response_and_is_taken_for_equal_content():
    a, b = _sys(), _sys()  # two objects, the same numbers
    ra = lti._freqresp(a, W)
    np.testing.assert_allclose(ra, _plain(a, W), rtol=1e-13)
    rb = lti._freqresp(b, W)
    assert rb is ra  # the memo is taken: the same read-only array, not a recomputation
    assert not rb.flags.writeable


def test_a_realisation_that_differs_in_one_entry_misses():
    a, c = _sys(1.0), _sys(1.5)
    ra, rc = lti._freqresp(a, W), lti._freqresp(c, W)
    assert rc is not ra
    np.testing.assert_allclose(rc, _plain(c, W), rtol=1e-13)
    # by hand: G(s) = C (sI - A)^-1 B = a01 / ((s + 1)(s + 2)); at s = j: a01 / (1 + 3j)
    assert abs(rc[1, 0, 0] - 1.5 / (1 + 3j)) < 1e-14
    assert abs(ra[1, 0, 0] - 1.0 / (1 + 3j)) < 1e-14


def test_a_matrix_replaced_on_the_object_changes_its_key():
    s = _sys(1.0)
    k0 = lti._sys_key(s)
    assert lti._sys_key(s) is k0  # cached on the object: the bytes are read once
    s.A = np.array([[-1.0, 2.0], [0.0, -2.0]])
    k1 = lti._sys_key(s)
    assert k1 != k0
    assert abs(lti._freqresp(s, W)[1, 0, 0] - 2.0 / (1 + 3j)) < 1e-14


def test_a_full_memo_forgets_its_oldest_entry():
    memo: dict = {}
    for k in ("a", "b", "c"):
        assert lti._remember(memo, k, k.upper(), size=2) == k.upper()
    assert list(memo) == ["b", "c"]
    lti._remember(memo, "d", "D", size=2)
    assert list(memo) == ["c", "d"]
