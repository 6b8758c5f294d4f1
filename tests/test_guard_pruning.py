"""Guards on the pruning and batching of the mu upper bound over a frequency grid (issue 34).

:func:`kkv_analysis.linear.mu.mu_upper_grid` gives every point a cheap bound (the Osborne scaling) and
tightens points by BFGS in decreasing order of that cheap bound, in batches (``GRID_FIRST_BATCH``, then
four times as many), until the next cheap bound is not above the largest tightened value: the disk margin
reads the sup. The reference here is the plain computation: every point tightened from the same start,
one at a time (:func:`~kkv_analysis.linear.mu.mu_upper_scaled`). The grids are built so that each
shortcut matters -- the cheap sup is above the tightened sup (not tightening would be wrong), and the
first batch does not reach the sup (stopping after it would be wrong) -- and the tests check that the
shortcut is taken (fewer points tightened than the grid has), so that they are not vacuous.
:func:`~kkv_analysis.linear.mu._grid_bounds_many` runs several grids' searches in common batches; it must
give each grid what it gets alone.

Inventory: ``mu._grid_bounds_many`` (pruning, batch growth, cross-grid batching), ``mu.mu_lower`` (early exit
at ``target``). tests/test_margins.py compares the pruned sup with the plain one on one random grid, where the
first batch already holds the sup.
"""

from __future__ import annotations

import numpy as np
import pytest

from kkv_analysis.linear import mu


def _cheap_and_tight(Mk):
    start = mu.osborne_log_scaling(Mk[None])[0]
    cheap = float(min(mu.scaled_sigma(Mk[None], start[None])[0], np.linalg.norm(Mk, 2)))
    return cheap, min(cheap, mu.mu_upper_scaled(Mk, start)[0])


@pytest.fixture(scope="module")
def two_batch_grid():
    """10 points of cheap bound 1 that tighten below 1/1.05; 12 of cheap bound 0.99 that tighten to within
    2 % of it; 20 of cheap bound 0.5. The first batch (8 of the first kind) leaves a best value below 0.99,
    so the second batch must run; the third kind is never tightened."""
    rng = np.random.default_rng(1)
    big, close = [], []
    while len(big) < 10 or len(close) < 12:
        M = rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4))
        c, t = _cheap_and_tight(M)
        if c / t > 1.05 and len(big) < 10:
            big.append(M / c)
        elif 1.005 < c / t < 1.02 and len(close) < 12:
            close.append(0.99 * M / c)
    low = [0.5 * M / _cheap_and_tight(M)[0] for M in rng.normal(size=(20, 4, 4)) + 1j * rng.normal(size=(20, 4, 4))]
    order = rng.permutation(42)  # the order of the grid must not matter
    return np.stack(big + close + low)[order]


def _spy(monkeypatch):
    sizes = []
    real = mu._dscale_search

    def counting(M, start, *args, **kwargs):
        sizes.append(M.shape[0])
        return real(M, start, *args, **kwargs)

    monkeypatch.setattr(mu, "_dscale_search", counting)
    return sizes


def test_the_pruned_sup_equals_tightening_every_point_when_a_second_batch_is_needed(two_batch_grid, monkeypatch):
    Mg = two_batch_grid
    plain = np.array([_cheap_and_tight(Mk) for Mk in Mg])
    cheap, tight = plain[:, 0], plain[:, 1]
    # the shortcuts matter on this grid: the cheap sup is not the sup, nor is the first batch's best
    assert cheap.max() > tight.max() * 1.005
    first_batch = np.argsort(-cheap, kind="stable")[: mu.GRID_FIRST_BATCH]
    assert tight[first_batch].max() < tight.max() / 1.01
    sizes = _spy(monkeypatch)
    vals, logd = mu.mu_upper_grid(Mg)
    assert vals.max() == pytest.approx(tight.max(), rel=1e-9)
    # batches of 8, then the other 2 of cheap bound 1 and the 12 of cheap bound 0.99: 22 of 42 points tightened
    assert sizes == [mu.GRID_FIRST_BATCH, 14]
    # every value is an upper bound at its own point: min(cheap, tightened) where tightened, cheap elsewhere
    assert np.all(vals <= cheap * (1 + 1e-12))
    low = cheap < 0.6
    np.testing.assert_array_equal(vals[low], cheap[low])  # never tightened: the cheap bound as it is
    assert logd is not None and logd.shape == (42, 4)


def test_the_first_batch_is_enough_when_it_holds_the_sup(two_batch_grid, monkeypatch):
    # without the 10 points of cheap bound 1, and with four of the 0.99 ones scaled by 2 (cheap 1.98,
    # tightened above 1.94): the first batch holds them, and no other cheap bound (<= 0.99) exceeds its best
    Mg = two_batch_grid.copy()
    cheap = np.array([_cheap_and_tight(Mk)[0] for Mk in Mg])
    keep = np.flatnonzero(cheap < 0.995)  # drop the 10 of cheap bound 1
    Mg = Mg[keep]
    top = np.flatnonzero(np.isclose(cheap[keep], 0.99))[:4]
    Mg[top] *= 2.0  # cheap bound 1.98, tightened >= 1.94: above every other cheap bound (<= 0.99)
    ref = max(_cheap_and_tight(Mk)[1] for Mk in Mg)  # the plain computation, before the spy counts
    sizes = _spy(monkeypatch)
    vals, _ = mu.mu_upper_grid(Mg)
    assert vals.max() == pytest.approx(ref, rel=1e-9)
    # one batch of 8 (the 4 scaled ones and 4 others), then nothing above the best: no second batch
    assert sizes == [mu.GRID_FIRST_BATCH]


def test_grids_batched_together_give_what_each_gives_alone(two_batch_grid, monkeypatch):
    g1 = two_batch_grid
    g2 = two_batch_grid[::-1][:30] * 1.5
    alone = [mu._grid_bounds(g1), mu._grid_bounds(g2)]
    sizes = _spy(monkeypatch)
    both = mu._grid_bounds_many([g1, g2])
    for (va, la, ha), (vb, lb, hb) in zip(alone, both):
        np.testing.assert_array_equal(va, vb)
        np.testing.assert_array_equal(la, lb)
        np.testing.assert_array_equal(ha, hb)
    # the batching is taken: one search per round for both grids (not one per grid and round)
    assert len(sizes) <= 3 and sum(sizes) == sum(int(np.isfinite(h[:, 0, 0]).sum()) for _, _, h in alone)


def test_mu_lower_stops_at_the_target_and_searches_on_below_it(monkeypatch):
    rng = np.random.default_rng(5)
    M = rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4))
    calls = []
    real = mu.optimize.minimize

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(mu.optimize, "minimize", counting)
    free = mu.mu_lower(M, n_starts=3)
    assert len(calls) == 3  # no target: every start is searched
    calls.clear()
    # a target the starting phases already reach: no search at all, the same or a lower value returned
    assert mu.mu_lower(M, n_starts=3, target=1e-9) <= free
    assert calls == []
    calls.clear()
    assert mu.mu_lower(M, n_starts=3, target=np.inf) == pytest.approx(free, rel=1e-12) and len(calls) == 3


def test_the_aligned_start_alone_meets_the_upper_bound_where_the_scaling_optimum_is_smooth():
    # mu_lower's first start: with N = D M D^-1 at the optimal D-scaling, N v = s u and |u_k| = |v_k|, the
    # phases Q = diag(v_k / u_k) give rho(Q M) = s, the upper bound (the argument in mu_lower). Without any
    # search (n_starts = 0) the lower bound must therefore reach the upper one on such matrices; draws 1-3 of
    # this generator have a smooth optimum (draw 0 does not: a gap of 1.6 % remains, so it is left out)
    rng = np.random.default_rng(5)
    Ms = [rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4)) for _ in range(4)][1:]
    for M in Ms:
        upper = mu.mu_upper(M)
        upper = upper[0] if isinstance(upper, tuple) else upper
        assert mu.mu_lower(M, n_starts=0) == pytest.approx(upper, rel=1e-9)
