"""Disk margins (Seiler, Packard and Gahinet 2020): SISO, multi-loop, uniform, input and output at once, and per frequency.

Definitions in :mod:`.margins`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import control
import numpy as np
from scipy import optimize

from kkv_analysis.errors import ParameterError

from .classical import _sensitivity, loop_at_a_time
from .lti import (
    _NAN, DEFINED_STATUSES, _as_ss, _check_grid, _check_sigma, _check_square, _db, _derived, _dt, _freqresp, _nyquist,
    _static, frequency_grid, stability,
)
from .margin_results import DiskMargin, DiskMarginCurve
from .mu import mu_lower as _mu_lower
from .mu import mu_upper as _mu_upper
from .mu import _dscale_search, _grid_bounds_many, irreducible_blocks, mu_upper_steps
from .mu import all_steps as _all_steps

#: ``exact`` is True when the disk margin's bounds meet: ``alpha_upper <= alpha (1 + EXACT_RTOL)``.
EXACT_RTOL = 1e-6

def disk_gain_phase(alpha: float, sigma: float = 0.0) -> tuple[float, float, float]:
    """Gain and phase margins of the disk ``D(alpha, sigma)`` (module docstring).

    Parameters
    ----------
    alpha : float
        Disk size (>= 0, may be ``inf``).
    sigma : float
        Skew.

    Returns
    -------
    gmin, gmax : float
        The positive real gains in the disk form ``(gmin, gmax)``: ``gmin =
        0`` when the gain may drop to zero, ``gmax = inf`` when unbounded.
        For a disk that is the outside of a circle (``|1 + sigma| alpha / 2
        > 1``) whose excluded interval lies on the positive axis, this is
        the interval around 1 between 0 or ``inf`` and the excluded part.
    phase_margin_deg : float
        ``arccos((1 + g1 g2) / (g1 + g2))`` in degrees with the *signed*
        real-axis intercepts ``g1 = f(-alpha)``, ``g2 = f(+alpha)``
        (``arccos g1`` when ``g2`` is at infinity: a half plane), 180 when the
        unit circle lies inside the disk.
    """
    alpha = float(alpha)
    sigma = float(sigma)
    if math.isnan(alpha) or math.isnan(sigma):
        return _NAN, _NAN, _NAN
    if math.isinf(alpha):
        return 0.0, math.inf, 180.0
    p, q = (1.0 - sigma) / 2.0, (1.0 + sigma) / 2.0  # f(delta) = (1 + p delta) / (1 - q delta)
    eps = 1e-12  # snap round-off at the boundary cases (e.g. alpha = 2, sigma = 0)

    def f(delta: float) -> float:
        num, den = 1.0 + p * delta, 1.0 - q * delta
        if abs(num) <= eps:
            return 0.0
        if abs(den) <= eps:
            return math.inf
        return num / den

    g1, g2 = f(-alpha), f(alpha)
    outside = abs(q) * alpha > 1.0 + eps  # the pole delta = 1/q lies inside |delta| < alpha
    # the real axis inside the disk: between the intercepts (inside of the circle) or beyond them (outside)
    finite = [g for g in (g1, g2) if math.isfinite(g)]
    lo, hi = (min(finite), max(finite)) if len(finite) == 2 else (finite[0], math.inf) if finite else (0.0, math.inf)
    if not outside and len(finite) == 2:
        gmin, gmax = max(lo, 0.0), hi
    elif len(finite) < 2:  # a half plane Re f > g (q > 0) or Re f < g (q < 0), containing f(0) = 1
        g = finite[0] if finite else 0.0
        gmin, gmax = (max(g, 0.0), math.inf) if g < 1.0 else (0.0, g)
    else:  # outside of the circle through lo and hi; 1 is outside [lo, hi]
        if hi <= 0.0:
            gmin, gmax = 0.0, math.inf
        elif hi < 1.0:
            gmin, gmax = hi, math.inf
        else:  # lo > 1
            gmin, gmax = 0.0, lo
    if len(finite) == 2:
        c = (1.0 + g1 * g2) / (g1 + g2) if g1 + g2 != 0.0 else math.inf
    else:
        c = finite[0] if finite else 0.0
    pm = math.degrees(math.acos(c)) if abs(c) <= 1.0 else 180.0
    return gmin, gmax, pm


#: Grid frequencies within this relative distance of their neighbour form one point for the refinement's
#: candidates: a grid built from several systems that share poles holds each resonance's neighbours once per
#: system, a few ulps to ~1e-9 apart (each system's eigenvalues carry their own round-off), and the values
#: at such twins differ by round-off alone.
CANDIDATE_MERGE_RTOL = 1e-8
#: Grid values within ``CANDIDATE_TIE_RTOL`` times the grid's largest finite value of each other tie when the
#: local maxima are found (round-off on a slope otherwise makes spurious maxima of near-equal values); a run
#: of tied maxima is one candidate, bracketed by the points on either side of the run.
CANDIDATE_TIE_RTOL = 1e-9
#: The refinement of each candidate: bounded Brent in ``log10 w`` to ``REFINE_XATOL``, at most
#: ``REFINE_MAX_EVALS`` evaluations (a bracket two grid steps wide needs about 20 golden-section steps).
REFINE_XATOL = 1e-6
REFINE_MAX_EVALS = 40
#: A candidate whose Brent run ends below its own grid value has a peak narrower than ``REFINE_XATOL`` (a
#: pole pair of damping ~1e-6); it is searched again within ``REFINE_FINE_HALF_WIDTH`` (in ``log10 w``) of
#: its grid point, to ``REFINE_FINE_HALF_WIDTH * REFINE_FINE_XATOL`` (the same budget).
REFINE_FINE_HALF_WIDTH = 10.0 * REFINE_XATOL
REFINE_FINE_XATOL = 1e-4


def _grid_candidates(w: np.ndarray, vals: np.ndarray, refine: bool, n_candidates: int):
    """The grid's largest value (NaN counted as +inf) and its frequency, and the brackets ``(lo, hi, w_top,
    v_top)`` of the ``n_candidates`` largest local maxima to refine (largest first, with the grid point and
    value of each; none when ``refine`` is false or the largest value is not finite). Shared by
    :func:`_worst_frequency` and :func:`_worst_frequency_steps`.

    Twins closer than :data:`CANDIDATE_MERGE_RTOL` are one point (its largest value, its bracket reaching
    past all of them), and values tying within :data:`CANDIDATE_TIE_RTOL` are equal: a run of tied local
    maxima (brackets that would overlap) is one candidate whose bracket spans the run and its two outer
    neighbours. So round-off cannot make several candidates of one peak, crowding out another, nor a
    bracket between two twins that excludes the peak beside them.
    """
    vals = np.where(np.isnan(vals), math.inf, np.asarray(vals, dtype=float))
    w = np.asarray(w, dtype=float)
    k0 = int(np.argmax(vals))
    mu_grid, w_grid = float(vals[k0]), float(w[k0])
    if not refine or not math.isfinite(mu_grid):
        return mu_grid, w_grid, []
    # clusters of twins: a new one wherever a point is more than CANDIDATE_MERGE_RTOL above the previous one
    starts = np.flatnonzero(np.r_[True, w[1:] > w[:-1] * (1.0 + CANDIDATE_MERGE_RTOL)])
    ends = np.r_[starts[1:], w.size] - 1
    cv = np.maximum.reduceat(vals, starts)
    tol = CANDIDATE_TIE_RTOL * mu_grid
    left = np.r_[-math.inf, cv[:-1]]
    right = np.r_[cv[1:], -math.inf]
    is_max = (cv >= left - tol) & (cv >= right - tol)
    # runs of consecutive tied maxima
    edges = np.diff(np.r_[0, is_max.astype(int), 0])
    run_a, run_b = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    found = []
    for a, b in zip(run_a, run_b):
        lo = w[ends[a - 1]] if a > 0 else w[starts[a]]
        hi = w[starts[b + 1]] if b + 1 < cv.size else w[ends[b]]
        if lo <= 0.0:
            lo = hi * 1e-3 if hi > 0 else 0.0
        if hi <= lo or lo <= 0.0:
            continue
        k = starts[a] + int(np.argmax(vals[starts[a]:ends[b] + 1]))
        found.append((-float(vals[k]), float(lo), float(hi), float(w[k])))
    found.sort(key=lambda t: t[0])  # largest first; stable, so ties keep the grid's order
    return mu_grid, w_grid, [(lo, hi, w_top, -v) for v, lo, hi, w_top in found[:n_candidates]]


def _value_steps(f):
    """A plain function of ``w`` as the step generator :func:`_worst_frequency_steps` takes (no searches)."""
    def steps(x: float):
        return f(x)
        yield  # pragma: no cover - makes this a generator that asks for nothing

    return steps


def _worst_frequency(
    mu_of_w, w: np.ndarray, vals: np.ndarray, refine: bool, n_candidates: int = 3
) -> tuple[float, float, float, float, bool]:
    """Maximise ``mu_of_w`` over ``w`` (grid values ``vals``, then refine in log10 w, :func:`_worst_frequency_steps`).
    Returns (mu_best, w_best, mu_grid, w_grid, located)."""
    steps = _worst_frequency_steps(_value_steps(mu_of_w), w, vals, refine, n_candidates)
    try:
        next(steps)
    except StopIteration as stop:
        return stop.value
    raise RuntimeError("_worst_frequency: a plain function asked for a D-scaling search")  # pragma: no cover


def _bounded_brent(x1: float, x2: float, xatol: float, maxiter: int = 500):
    """scipy's bounded Brent minimisation (``minimize_scalar(method="bounded")``, scipy 1.17's
    ``_minimize_scalar_bounded``), operation for operation, as a generator: it yields each point ``x`` where
    it needs the function and is sent ``f(x)``; it returns ``(x_min, f_min)``, what scipy's result holds in
    ``x`` and ``fun``. Written out so that several refinements can run side by side and have their mu
    searches batched (:func:`_run_lockstep`); tests/test_margins_speed.py checks the points and the result
    against scipy's."""
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = x1, x2
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = yield x
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * np.abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while np.abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = 1
        if np.abs(e) > tol1:  # parabolic fit
            golden = 0
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = np.abs(q)
            r = e
            e = rat
            if (np.abs(p) < np.abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = np.sign(xm - xf) + ((xm - xf) == 0)
                    rat = tol1 * si
            else:
                golden = 1
        if golden:  # golden-section step
            if xf >= xm:
                e = a - xf
            else:
                e = b - xf
            rat = golden_mean * e
        si = np.sign(rat) + (rat == 0)
        x = xf + si * np.maximum(np.abs(rat), tol1)
        fu = yield x
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * np.abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return np.asarray(xf)[()], np.asarray(fx)[()]


def _worst_frequency_steps(mu_steps, w: np.ndarray, vals: np.ndarray, refine: bool, n_candidates: int = 3):
    """Maximise mu over ``w``: the grid's candidates (:func:`_grid_candidates`), each refined by bounded
    Brent in ``log10 w`` (:func:`_bounded_brent`, to :data:`REFINE_XATOL`, at most :data:`REFINE_MAX_EVALS`
    evaluations), all candidates side by side.

    ``mu_steps(x)`` is a generator (it may yield mu searches to batch, see :func:`_run_lockstep`; its return
    value is mu at ``x``). Each round evaluates every running candidate's next point, their searches yielded
    together (:func:`~.mu.all_steps`), so a process takes as many rounds as its longest candidate, not their
    sum, and never more than :data:`REFINE_MAX_EVALS`.

    Returns ``(mu_best, w_best, mu_grid, w_grid, located)``: ``located`` is True when the largest value is
    reached, within :data:`CANDIDATE_TIE_RTOL`, by a refinement that converged inside its budget -- the
    peak itself, not the grid point nearest to it; False without refinement.
    """
    mu_grid, w_grid, brackets = _grid_candidates(w, vals, refine, n_candidates)
    # each run: (log10 w of its t = 0, scale of t in log10 w, t bounds, xatol in t)
    runs = yield from _brent_runs(mu_steps, [(0.0, 1.0, (math.log10(lo), math.log10(hi)), REFINE_XATOL)
                                             for lo, hi, _, _ in brackets])
    # a run ending below its own grid value (by more than a tie): a peak narrower than REFINE_XATOL, searched
    # again near its grid point
    h = REFINE_FINE_HALF_WIDTH
    again = [(math.log10(w_top), h, (max(-1.0, (math.log10(lo) - math.log10(w_top)) / h),
                                     min(1.0, (math.log10(hi) - math.log10(w_top)) / h)), REFINE_FINE_XATOL)
             for (lo, hi, w_top, v_top), (_, f_min, _) in zip(brackets, runs)
             if -f_min < v_top * (1.0 - CANDIDATE_TIE_RTOL)]
    runs += yield from _brent_runs(mu_steps, again)
    best_mu, best_w = mu_grid, w_grid
    for x_min, f_min, _ in runs:
        if -f_min > best_mu:
            best_mu, best_w = float(-f_min), float(10.0**x_min)
    tol = CANDIDATE_TIE_RTOL * abs(best_mu) if math.isfinite(best_mu) else 0.0
    located = any(evals < REFINE_MAX_EVALS and -f_min >= best_mu - tol for _, f_min, evals in runs)
    return best_mu, best_w, mu_grid, w_grid, located


def _brent_runs(mu_steps, specs: list):
    """Bounded Brent maximisations of ``mu_steps`` side by side, one per ``(x0, scale, (t_lo, t_hi), xatol)``:
    in ``t`` with ``log10 w = x0 + scale t`` (a local coordinate keeps Brent's own relative tolerance,
    ``sqrt(eps) |t|``, below a fine ``xatol``), at most :data:`REFINE_MAX_EVALS` evaluations each; every
    round's evaluations yielded together. Returns ``[(log10 w_min, -mu there, evaluations)]``."""
    runs = []  # [Brent generator, its next point, evaluations, (t_min, f_min) once done]
    for _, _, (t_lo, t_hi), xatol in specs:
        brent = _bounded_brent(t_lo, t_hi, xatol, maxiter=REFINE_MAX_EVALS)
        runs.append([brent, next(brent), 1, None])
    active = list(range(len(runs)))
    while active:
        values = yield from _all_steps([mu_steps(10.0 ** (specs[i][0] + specs[i][1] * runs[i][1])) for i in active])
        still = []
        for i, v in zip(active, values):
            try:
                runs[i][1] = runs[i][0].send(-v)
                runs[i][2] += 1
                still.append(i)
            except StopIteration as stop:
                runs[i][3] = stop.value
        active = still
    return [(spec[0] + spec[1] * float(r[3][0]), float(r[3][1]), r[2]) for spec, r in zip(specs, runs)]


def _mu_upper_steps(M: np.ndarray, start: np.ndarray | None = None):
    """:func:`~.mu.mu_upper` of one matrix as steps (:func:`~.mu.mu_upper_steps`, its one decision path): the
    bound alone, its D-scaling searches yielded to be batched with others."""
    value, _ = yield from mu_upper_steps(M, start)
    return value


def _mu_upper_batch(Ms) -> np.ndarray:
    """``[mu_upper(M) for M in Ms]``, value for value, with every D-scaling search run in one batch per size:
    each matrix's :func:`_mu_upper_steps`, all of them as one process of :func:`_run_lockstep` (the disk-margin
    curves tighten the bound at a few hundred frequencies)."""
    return np.array(_run_lockstep([_all_steps([_mu_upper_steps(M) for M in Ms])])[0], dtype=float)


def _run_lockstep(processes: list) -> list:
    """Run disk-margin generators (:func:`_disk_steps`) side by side; returns their results in order.

    Each process yields the D-scaling searches it needs, a list of ``(M, start, H0)`` (one matrix each;
    ``H0`` None for a fresh search), and is sent their results, ``(values, log d, estimates)`` of a batch of
    one each. The searches waiting at one time are run together, one batch per matrix size
    (:func:`~.mu._dscale_search`: an item's search does not depend on its batch), so each process gets the
    numbers it would get alone.
    """
    results: list = [None] * len(processes)
    waiting: dict = {}

    def advance(i: int, value) -> None:
        try:
            waiting[i] = processes[i].send(value)
        except StopIteration as stop:
            results[i] = stop.value

    for i in range(len(processes)):
        advance(i, None)
    while waiting:
        requests = [(i, j, req) for i, reqs in waiting.items() for j, req in enumerate(reqs)]
        answers = {i: [None] * len(reqs) for i, reqs in waiting.items()}
        waiting.clear()
        by_size: dict = {}
        for item in requests:
            by_size.setdefault(item[2][0].shape[0], []).append(item)
        for group in by_size.values():
            Ms = np.stack([req[0] for _, _, req in group])
            starts = np.stack([req[1] for _, _, req in group])
            q = Ms.shape[1] - 1
            warm = np.array([req[2] is not None for _, _, req in group])
            H0 = np.stack([req[2] if req[2] is not None else np.zeros((q, q)) for _, _, req in group])
            v, ld, H = _dscale_search(Ms, starts, H0, warm=warm)
            for k, (i, j, _) in enumerate(group):
                answers[i][j] = (v[k:k + 1], ld[k:k + 1], H[k:k + 1])
        for i, ans in answers.items():
            advance(i, ans)
    return results


def _disk_from_M(
    M_of_w,
    M_inf: np.ndarray | None,
    w: np.ndarray,
    *,
    sigma: float,
    refine: bool,
    loop: str,
    channel: int | None,
    n_blocks: int,
    method: str,
    status: str = "stable",
    tol: float = _NAN,
    dt: float = 0.0,
    bounds: tuple | None = None,
) -> DiskMargin:
    """``alpha = 1 / sup_w mu(M(jw))`` over the grid ``w`` (with 0), refined, and ``w = inf`` via ``M_inf``
    (None for a discrete loop, whose grid ends at its Nyquist frequency). ``bounds``: the grid's irreducible
    blocks and their bounds (:func:`_split_grid_bounds`), when the caller computed them (:func:`_grid_bounds_for`)."""
    return _run_lockstep([_disk_steps(
        M_of_w, M_inf, w, sigma=sigma, refine=refine, loop=loop, channel=channel, n_blocks=n_blocks, method=method,
        status=status, tol=tol, dt=dt, bounds=bounds)])[0]


def _disk_steps(
    M_of_w,
    M_inf: np.ndarray | None,
    w: np.ndarray,
    *,
    sigma: float,
    refine: bool,
    loop: str,
    channel: int | None,
    n_blocks: int,
    method: str,
    status: str = "stable",
    tol: float = _NAN,
    dt: float = 0.0,
    bounds: tuple | None = None,
):
    """:func:`_disk_from_M` as a generator for :func:`_run_lockstep`: it yields the refinement's D-scaling
    searches and returns the :class:`DiskMargin`."""
    grid = np.unique(np.concatenate([[0.0], w]))
    split, parts = bounds if bounds is not None else _split_grid_bounds([M_of_w], grid)[0]
    # the sup over w of mu(M) is the largest of its irreducible blocks' sups (mu of a block-triangular M is
    # its largest block's): each block refined on its own, so no block's peak is hidden in the kink of a max
    finite = [bnd[0][np.isfinite(bnd[0])] for bnd in parts]
    best = [max((float(f.max()) for f in finite if f.size), default=-math.inf)]  # shared: prunes weak blocks
    sups = yield from _all_steps([_sup_steps(_restricted(M_of_w, idx, n_blocks), grid, bnd, refine, best)
                                  for idx, bnd in zip(split, parts)])
    i = max(range(len(sups)), key=lambda j: sups[j][0])
    mu_best, w_best, _, _, located, scaling = sups[i]
    j = max(range(len(sups)), key=lambda j: sups[j][2])
    mu_grid, w_grid = sups[j][2], sups[j][3]
    block = split[i]
    if M_inf is not None:
        mu_inf = _mu_upper(M_inf)
        if mu_inf > mu_best:
            mu_best, w_best, located = mu_inf, math.inf, True  # the value at w = inf is the peak itself
            if mu_inf > mu_grid:
                mu_grid, w_grid = mu_inf, math.inf
    alpha = 1.0 / mu_best if mu_best > 0 else math.inf
    grid_alpha = 1.0 / mu_grid if mu_grid > 0 else math.inf
    if n_blocks == 1 or not math.isfinite(mu_best):
        alpha_upper = alpha
    else:
        if math.isinf(w_best):
            mlow = _mu_lower(M_inf, target=mu_best)
        else:  # the winning block's lower bound, from the scaling of its upper bound there
            mlow = _mu_lower(M_of_w(np.array([w_best]))[0][np.ix_(block, block)], target=mu_best, scaling=scaling)
        alpha_upper = 1.0 / mlow if mlow > 0 else math.inf
        alpha_upper = max(alpha_upper, alpha)
    met = bool(alpha_upper <= alpha * (1.0 + EXACT_RTOL)) if math.isfinite(alpha) else bool(alpha_upper == alpha)
    exact = met and located  # the bounds met at the peak the refinement located, not at a grid point
    return DiskMargin(
        status=status, loop=loop, channel=channel, sigma=sigma, alpha=alpha, alpha_upper=alpha_upper, exact=exact,
        frequency=w_best, grid_alpha=grid_alpha, grid_frequency=w_grid, **_disk_numbers(alpha, sigma),
        stability_tolerance=tol, dt=dt, method=method,
    )


def _restricted(M_of_w, idx: np.ndarray, n: int):
    """``M_of_w`` restricted to the rows and columns ``idx`` (itself when they are all ``n``)."""
    if idx.size == n:
        return M_of_w
    return lambda x: M_of_w(x)[:, idx][:, :, idx]


def _split_grid_bounds(Ms_of_w: list, grid: np.ndarray) -> list:
    """For each ``M(w)`` on ``grid``: its irreducible blocks over the grid (:func:`~.mu.irreducible_blocks`
    of the finite points, the union pattern) and each block's grid bounds (:func:`~.mu._grid_bounds`), all
    the blocks' searches batched together (:func:`~.mu._grid_bounds_many`; each as computed alone)."""
    splits, grids = [], []
    for M_of_w in Ms_of_w:
        Mg = M_of_w(grid)
        finite = np.all(np.isfinite(Mg.reshape(grid.size, -1)), axis=1)
        blocks = irreducible_blocks(Mg[finite]) if Mg.shape[1] > 1 and np.any(finite) else [np.arange(Mg.shape[1])]
        splits.append(blocks)
        grids += [Mg if b.size == Mg.shape[1] else Mg[:, b][:, :, b] for b in blocks]
    bounds = iter(_grid_bounds_many(grids))
    return [(blocks, [next(bounds) for _ in blocks]) for blocks in splits]


def _sup_steps(M_of_w, grid: np.ndarray, bounds: tuple, refine: bool, best: list):
    """``sup_w mu(M(jw))`` of one irreducible ``M`` (or a SISO one): the grid's bounds ``bounds``
    (:func:`~.mu._grid_bounds`) refined by :func:`_worst_frequency_steps`, the refinement's D-scaling searches
    yielded (:func:`_run_lockstep`). ``best`` (a one-item list, shared by the blocks of one matrix) is the
    largest bound evaluated so far. Returns ``(mu_best, w_best, mu_grid, w_grid, located, log d at w_best)``
    (the last None when no search was made there)."""
    grid_vals, grid_logd, grid_hess = bounds
    log_grid = np.log(np.maximum(grid, 1e-300))
    warm: list = []  # the refinement's searches so far: (log w, log d, inverse-Hessian estimate)
    scalings: dict = {}  # frequency -> the log d of a tightened bound there (the mu lower bound starts from it)
    if grid_hess is not None:
        for k in np.flatnonzero(np.all(np.isfinite(grid_hess.reshape(grid.size, -1)), axis=1)):
            scalings[float(grid[k])] = grid_logd[k]

    def mu(x: float):
        Mx = M_of_w(np.array([x]))[0]
        if Mx.shape[0] == 1 or grid_logd is None or not np.all(np.isfinite(Mx)):
            return (yield from _mu_upper_steps(Mx))
        k = int(np.argmin(np.abs(log_grid - math.log(max(x, 1e-300)))))
        # as on the grid (mu.mu_upper_grid), a cheap bound that cannot raise the sup is returned as it is --
        # at the scaling of the nearest grid point (its Osborne scaling, or its tightened one) -- and the
        # tight bound (BFGS in log d, warm-started from the refinement's search nearest in frequency -- the
        # candidates run side by side -- or from the nearest grid point's) is computed only where the cheap
        # bound exceeds the best value so far
        d = np.exp(grid_logd[k])
        # sigma_max of D M D^-1 and of M (= np.linalg.norm(M, 2)) in one batched SVD
        cheap = float(np.min(np.linalg.svd(np.stack([(d[:, None] * Mx) / d[None, :], Mx]), compute_uv=False)[:, 0]))
        if cheap <= best[0]:
            return cheap
        if len(irreducible_blocks(Mx)) > 1:
            val = yield from _mu_upper_steps(Mx)  # a reducible matrix: split into its irreducible blocks
        else:
            lx = math.log(max(x, 1e-300))
            near = min(warm, key=lambda r: abs(r[0] - lx)) if warm else None
            if near is not None and abs(near[0] - lx) <= abs(log_grid[k] - lx):
                start, H0 = near[1], near[2]
            elif np.all(np.isfinite(grid_hess[k])):
                start, H0 = grid_logd[k], grid_hess[k]
            else:
                start, H0 = grid_logd[k], None
            (v, ld, H), = yield [(Mx, start, H0)]  # _dscale_search(Mx[None], start[None], H0[None]), batched
            warm.append((lx, ld[0], H[0]))
            val = float(min(cheap, v[0]))
            scalings[float(x)] = ld[0]
        best[0] = max(best[0], val)
        return val

    mu_best, w_best, mu_grid, w_grid, located = yield from _worst_frequency_steps(mu, grid, grid_vals, refine)
    return mu_best, w_best, mu_grid, w_grid, located, scalings.get(float(w_best))


def _disk_numbers(alpha: float, sigma: float) -> dict[str, float]:
    """The gain interval (factors and dB), the single gain margin and the phase margin of the disk ``D(alpha, sigma)``."""
    gmin, gmax, pm = disk_gain_phase(alpha, sigma)
    return {"gain_margin_min": gmin, "gain_margin_max": gmax, "gain_margin_min_db": _db(gmin),
            "gain_margin_max_db": _db(gmax), "gain_margin_db": min(-_db(gmin), _db(gmax)), "phase_margin_deg": pm}


def _mimo_method(prefix: str, n: int) -> str:
    return (prefix + ", mu upper bound by D-scaling (Osborne scaling, then BFGS in log d where it can raise the "
            "sup; exact for 3 channels or fewer, as SLICOT AB13MD)"
            + "; reducible M split into its irreducible diagonal blocks")


def _sensitivity_M(L: control.StateSpace, sigma: float):
    """``M(w) = S(jw) + (sigma - 1)/2 I`` as a function of a frequency array, and ``M(j inf)`` (None in
    discrete time), for the disk margins of ``L``."""
    m = L.ninputs
    S = _sensitivity(L)
    shift = (sigma - 1.0) / 2.0 * np.eye(m)

    def M_of_w(x: np.ndarray) -> np.ndarray:
        return _freqresp(S, x) + shift[None, :, :]

    M_inf = None if _dt(L) > 0 else np.linalg.inv(np.eye(m) + np.asarray(L.D, dtype=float)) + shift
    return S, M_of_w, M_inf


def disk_margin(
    L: Any,
    *,
    sigma: float = 0.0,
    omega: Any = None,
    refine: bool = True,
    loop: Literal["siso", "mimo", "uniform"] | None = None,
    channel: int | None = None,
) -> DiskMargin:
    """Disk margin of a loop (Seiler, Packard & Gahinet 2020).

    Parameters
    ----------
    L : control.StateSpace or control.TransferFunction
        Square loop transfer (negative feedback), continuous-time or
        discrete-time.
    sigma : float
        Skew: 0 balanced, +1 S-based, -1 T-based.
    omega : array_like, optional
        Frequency grid [rad/s]; default a dense log grid around the
        closed-loop pole frequencies; a given grid is augmented with points
        next to every closed-loop pole frequency inside it (:func:`frequency_grid`).
        ``w = 0`` and ``w = inf`` (the Nyquist frequency in discrete time)
        are always checked.
    refine : bool
        Refine the worst frequency between grid points (bounded Brent
        minimisation in ``log10 w``, :func:`_bounded_brent`, around the three
        largest local maxima of the grid: twins closer than
        :data:`CANDIDATE_MERGE_RTOL` and values tying within
        :data:`CANDIDATE_TIE_RTOL` merged, at most :data:`REFINE_MAX_EVALS`
        evaluations each, :func:`_worst_frequency_steps`).
    loop : {None, "siso", "mimo"}
        ``None`` (default): a SISO loop gets its exact margin; a MIMO loop
        gets **both** answers, as MATLAB's ``diskmargin`` does -- the
        returned margin is the multi-loop one (``loop="mimo"``, the one to
        trust: every channel perturbed at once) and ``loop_at_a_time`` holds
        every channel's loop-at-a-time margin (optimistic: one channel at a
        time, the others nominal). ``"siso"``: loop-at-a-time only (channel
        ``channel`` with the others closed -- :func:`loop_at_a_time` -- or,
        when ``channel`` is None, the worst channel, all in
        ``per_channel``). ``"mimo"``: multi-loop only,
        ``alpha = 1 / sup_w mu(S + (sigma - 1)/2 I)``. ``"uniform"``: one
        disk factor ``f`` shared by every channel (the disk counterpart of
        :func:`uniform_gain_margin`): ``Delta = delta I`` is a repeated
        complex scalar, whose mu is the spectral radius exactly
        (:func:`~.mu.mu_bounds_blocks`), so ``alpha = 1 / sup_w rho(S +
        (sigma - 1)/2 I)``, exact.
    channel : int, optional
        Channel for ``loop="siso"`` on a MIMO loop.

    Returns
    -------
    DiskMargin
        ``status="unstable"`` with NaN numbers when the nominal closed loop
        is unstable; a marginal loop gets its margins (0 when the pole on
        the boundary is seen by the loop) with ``status="marginal"``.
    """
    L = _as_ss(L)
    m = _check_square(L)
    sigma = _check_sigma(sigma)
    if loop not in (None, "siso", "mimo", "uniform"):
        raise ParameterError(f"loop: must be None, 'siso', 'mimo' or 'uniform', got {loop!r}")
    if channel is not None and loop != "siso" and m > 1:
        raise ParameterError(f"channel: only with loop='siso' (loop-at-a-time); got channel={channel!r}, loop={loop!r}")
    status, _, tol = stability(L)
    lp0 = loop or ("siso" if m == 1 else "mimo")
    if status not in DEFINED_STATUSES:
        return DiskMargin(status=status, loop=lp0, channel=channel, sigma=sigma, stability_tolerance=tol, dt=_dt(L))
    if loop is None and m > 1:
        multi = disk_margin(L, sigma=sigma, omega=omega, refine=refine, loop="mimo")
        lat = tuple(disk_margin(L, sigma=sigma, omega=omega, refine=refine, loop="siso", channel=i)
                    for i in range(m))
        return dataclasses.replace(multi, loop_at_a_time=lat)
    if lp0 == "siso" and m > 1:
        if channel is not None:
            Li = loop_at_a_time(L, channel)
            r = disk_margin(Li, sigma=sigma, omega=omega, refine=refine, loop="siso")
            return dataclasses.replace(r, channel=int(channel))
        per = tuple(
            disk_margin(L, sigma=sigma, omega=omega, refine=refine, loop="siso", channel=i)
            for i in range(m)
        )
        worst = min(per, key=lambda r: r.alpha)
        return dataclasses.replace(worst, per_channel=per)

    S, M_of_w, M_inf = _sensitivity_M(L, sigma)
    w = frequency_grid(omega, S)
    if lp0 == "uniform":
        return _uniform_disk(M_of_w, M_inf, w, sigma=sigma, refine=refine, status=status, tol=tol, dt=_dt(L))
    if m == 1:
        method = "exact SISO: 1 / sup_w |S + (sigma-1)/2|"
        lp = "siso"
    else:
        method = _mimo_method("multi-loop: 1 / sup_w mu_upper(S + (sigma-1)/2 I)", m)
        lp = "mimo"
    return _disk_from_M(
        M_of_w, M_inf, w, sigma=sigma, refine=refine, loop=lp,
        channel=(channel if m == 1 else None), n_blocks=m, method=method, status=status, tol=tol, dt=_dt(L),
    )


def _grid_bounds_for(Ms_of_w: list, w: np.ndarray) -> list:
    """The irreducible blocks and their grid bounds of several ``M(w)`` on one grid (``w`` with 0, as
    :func:`_disk_from_M` takes it), their searches batched together (:func:`_split_grid_bounds`)."""
    return _split_grid_bounds(Ms_of_w, np.unique(np.concatenate([[0.0], w])))


def disk_margins_mimo(L: Any, sigmas, *, omega: Any = None, refine: bool = True) -> list[DiskMargin]:
    """``[disk_margin(L, sigma=s, omega=omega, refine=refine, loop="mimo") for s in sigmas]``, the same
    numbers, with the mu bounds of every skew's grid computed in common batches, and the skews' refinements
    run side by side with their D-scaling searches batched (:func:`_run_lockstep`)."""
    L = _as_ss(L)
    m = _check_square(L)
    sigmas = [_check_sigma(s) for s in sigmas]
    if m == 1:
        return [disk_margin(L, sigma=s, omega=omega, refine=refine, loop="mimo") for s in sigmas]
    status, _, tol = stability(L)
    if status not in DEFINED_STATUSES:
        return [DiskMargin(status=status, loop="mimo", channel=None, sigma=s, stability_tolerance=tol, dt=_dt(L))
                for s in sigmas]
    parts = [_sensitivity_M(L, s) for s in sigmas]
    w = frequency_grid(omega, parts[0][0])
    bounds = _grid_bounds_for([p[1] for p in parts], w)
    method = _mimo_method("multi-loop: 1 / sup_w mu_upper(S + (sigma-1)/2 I)", m)
    return _run_lockstep([
        _disk_steps(M_of_w, M_inf, w, sigma=s, refine=refine, loop="mimo", channel=None, n_blocks=m, method=method,
                    status=status, tol=tol, dt=_dt(L), bounds=b)
        for s, (_, M_of_w, M_inf), b in zip(sigmas, parts, bounds)])


def simultaneous_disk_margins(P: Any, K: Any, sigmas, *, omega: Any = None, refine: bool = True) -> list[DiskMargin]:
    """``[simultaneous_disk_margin(P, K, sigma=s, omega=omega, refine=refine) for s in sigmas]``, the same
    numbers, with the mu bounds of every skew's grid computed in common batches, and the skews' refinements
    run side by side with their D-scaling searches batched (:func:`_run_lockstep`)."""
    P, K = _check_pk(P, K)
    sigmas = [_check_sigma(s) for s in sigmas]
    status, _, tol = stability(K * P)
    if status not in DEFINED_STATUSES:
        return [DiskMargin(status=status, loop="input-output", channel=None, sigma=s, stability_tolerance=tol,
                           dt=_dt(P)) for s in sigmas]
    parts = [_input_output_M(P, K, s) for s in sigmas]
    w = frequency_grid(omega, *parts[0][2])
    bounds = _grid_bounds_for([p[0] for p in parts], w)
    n = P.ninputs + P.noutputs
    method = _mimo_method("input-output: 1 / sup_w mu_upper(M), M as documented", n)
    return _run_lockstep([
        _disk_steps(M_of_w, M_inf, w, sigma=s, refine=refine, loop="input-output", channel=None, n_blocks=n,
                    method=method, status=status, tol=tol, dt=_dt(P), bounds=b)
        for s, (M_of_w, M_inf, _), b in zip(sigmas, parts, bounds)])


def _uniform_disk(M_of_w, M_inf, w, *, sigma, refine, status, tol, dt) -> DiskMargin:
    """``alpha = 1 / sup_w rho(M(jw))``: the disk margin for one factor shared by every channel (exact)."""
    def rho(x: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(M_of_w(np.array([x]))[0]))))

    grid = np.unique(np.concatenate([[0.0], w]))
    vals = np.max(np.abs(np.linalg.eigvals(M_of_w(grid))), axis=1)
    r_best, w_best, r_grid, w_grid, located = _worst_frequency(rho, grid, vals, refine)
    if M_inf is not None:
        r_inf = float(np.max(np.abs(np.linalg.eigvals(M_inf))))
        if r_inf > r_best:
            r_best, w_best, located = r_inf, math.inf, True
            if r_inf > r_grid:
                r_grid, w_grid = r_inf, math.inf
    alpha = 1.0 / r_best if r_best > 0 else math.inf
    return DiskMargin(
        status=status, loop="uniform", channel=None, sigma=sigma, alpha=alpha, alpha_upper=alpha, exact=located,
        frequency=w_best, grid_alpha=1.0 / r_grid if r_grid > 0 else math.inf, grid_frequency=w_grid,
        **_disk_numbers(alpha, sigma), stability_tolerance=tol, dt=dt,
        method="uniform: 1 / sup_w rho(S + (sigma-1)/2 I), one repeated complex scalar (exact)",
    )


def _check_pk(P: Any, K: Any) -> tuple[control.StateSpace, control.StateSpace]:
    P = _as_ss(P, "P")
    K = _as_ss(K, "K")
    if K.ninputs != P.noutputs or K.noutputs != P.ninputs:
        raise ParameterError(
            f"K: must be {P.ninputs}x{P.noutputs} for a {P.noutputs}x{P.ninputs} plant, "
            f"got {K.noutputs}x{K.ninputs}"
        )
    if _dt(P) != _dt(K):
        raise ParameterError(f"K: must share the plant's time base (dt = {_dt(P):g} s); got dt = {_dt(K):g} s")
    return P, K


def _input_output_M(P: control.StateSpace, K: control.StateSpace, sigma: float):
    """The matrix ``M(w)`` of :func:`simultaneous_disk_margin`, ``M(j inf)`` (None in discrete time) and the
    systems whose poles shape it."""
    nu, ny = P.ninputs, P.noutputs
    Si = _sensitivity(_derived("series", lambda: K * P, K, P))
    So = _sensitivity(_derived("series", lambda: P * K, P, K))
    KSo = _derived("feedback", lambda: control.feedback(K, P, sign=-1), K, P)
    SoP = _derived("feedback", lambda: control.feedback(P, K, sign=-1), P, K)
    c = (sigma - 1.0) / 2.0

    def M_of_w(x: np.ndarray) -> np.ndarray:
        top = np.concatenate([_freqresp(Si, x) + c * np.eye(nu), -_freqresp(KSo, x)], axis=2)
        bot = np.concatenate([_freqresp(SoP, x), _freqresp(So, x) + c * np.eye(ny)], axis=2)
        return np.concatenate([top, bot], axis=1)

    if _dt(P) > 0:
        M_inf = None
    else:
        Dp = np.asarray(P.D, dtype=float)
        Dk = np.asarray(K.D, dtype=float)
        Si_inf = np.linalg.inv(np.eye(nu) + Dk @ Dp)
        So_inf = np.linalg.inv(np.eye(ny) + Dp @ Dk)
        M_inf = np.vstack([
            np.hstack([Si_inf + c * np.eye(nu), -Dk @ So_inf]),
            np.hstack([So_inf @ Dp, So_inf + c * np.eye(ny)]),
        ])
    return M_of_w, M_inf, (Si, So)


def simultaneous_disk_margin(
    P: Any,
    K: Any,
    *,
    sigma: float = 0.0,
    omega: Any = None,
    refine: bool = True,
) -> DiskMargin:
    """Disk margin for simultaneous perturbations at plant input and output.

    K is in the negative-feedback convention (u = -K y). The KKV loop's
    :func:`kkv_analysis.linear.loops.plant_and_controller` returns K with u = +K y,
    so pass ``-K`` (with ``+K`` the nominal loop is reported unstable).

    The loop ``L_i = K P`` / ``L_o = P K`` alone cannot express this (both
    ends of the plant are perturbed), so the plant and controller are
    passed. Independent disk factors ``f = 1 + delta / (1 - c delta)``,
    ``c = (1 + sigma)/2``, multiply every plant input (``n_u`` of them) and
    every plant output (``n_y``). Pulling the ``delta`` out (input:
    ``u_p = u_c + w_i``, ``z_i = u_c + c w_i``; output: ``y_m = y_p + w_o``,
    ``z_o = y_p + c w_o``; ``u_c = -K y_m``, ``y_p = P u_p``) gives::

        M = [[S_i + (sigma-1)/2 I,  -K S_o      ],
             [S_o P,                 S_o + (sigma-1)/2 I]]

    with ``S_i = (I + K P)^-1``, ``S_o = (I + P K)^-1``
    (``-K S_o = -S_i K = -feedback(K, P)``, ``S_o P = feedback(P, K)``).
    ``alpha = 1 / sup_w mu(M)`` for ``Delta = diag(delta_1..delta_{nu+ny})``.
    With more than three scalar blocks the D-scaling bound on ``mu`` need not
    be tight, so ``alpha`` is a **lower bound**, with ``alpha_upper`` from a
    ``mu`` lower bound at the worst frequency; ``exact`` says whether they met.

    Parameters
    ----------
    P : control.StateSpace
        Plant, ``n_y x n_u``.
    K : control.StateSpace
        Controller, ``n_u x n_y`` (negative feedback ``u = -K y``), on the
        plant's time base.
    sigma, omega, refine
        As in :func:`disk_margin`.

    Returns
    -------
    DiskMargin
        ``loop="input-output"``.
    """
    P, K = _check_pk(P, K)
    sigma = _check_sigma(sigma)
    status, _, tol = stability(K * P)
    if status not in DEFINED_STATUSES:
        return DiskMargin(status=status, loop="input-output", channel=None, sigma=sigma, stability_tolerance=tol,
                          dt=_dt(P))
    M_of_w, M_inf, shaping = _input_output_M(P, K, sigma)
    w = frequency_grid(omega, *shaping)
    n = P.ninputs + P.noutputs
    method = _mimo_method("input-output: 1 / sup_w mu_upper(M), M as documented", n)
    return _disk_from_M(
        M_of_w, M_inf, w, sigma=sigma, refine=refine, loop="input-output",
        channel=None, n_blocks=n, method=method, status=status, tol=tol, dt=_dt(P),
    )


def disk_margin_curve(
    L: Any,
    omega: Any,
    *,
    sigma: float = 0.0,
    loop: Literal["siso", "mimo", "uniform"] | None = None,
    channel: int | None = None,
    K: Any = None,
) -> DiskMarginCurve:
    """The disk margin at each frequency: ``alpha(w) = 1 / mu(M(jw))`` and the gain and phase margins of its disk.

    ``min_w alpha(w)`` over a fine enough grid is the disk margin of
    :func:`disk_margin`; the curve shows where the loop is weak (MATLAB's
    ``diskmarginplot``). Each frequency gets a fully tightened mu bound (no
    pruning), so every value is a valid lower bound at its own frequency.

    Parameters
    ----------
    L : control.StateSpace
        Square loop transfer; or, with ``K`` given, the plant ``P`` of a
        simultaneous input-output margin (:func:`simultaneous_disk_margin`).
    omega : array_like
        Frequencies [rad/s] (one or more; at most ``pi / dt`` in discrete
        time).
    sigma : float
        Skew.
    loop : {None, "siso", "mimo", "uniform"}
        For a MIMO ``L``: ``"siso"`` with ``channel`` (that channel, the
        others closed), ``"mimo"`` (default: multi-loop) or ``"uniform"``
        (one disk factor shared by every channel, as :func:`disk_margin`
        has it: ``alpha(w) = 1 / rho(M(jw))``, exact).
    channel : int, optional
        Channel of a loop-at-a-time curve.
    K : control.StateSpace, optional
        Controller (negative feedback): the curve of the simultaneous
        input-output margin of ``(P, K) = (L, K)``.

    Returns
    -------
    DiskMarginCurve
    """
    sigma = _check_sigma(sigma)
    w = _check_grid(omega, min_points=1)
    if K is not None:
        P, Kc = _check_pk(L, K)
        status, _, _ = stability(Kc * P)
        lp = "input-output"
        if status in DEFINED_STATUSES:
            M_of_w, _, _ = _input_output_M(P, Kc, sigma)
        nyq = _nyquist(P)
    else:
        L = _as_ss(L)
        m = _check_square(L)
        if loop not in (None, "siso", "mimo", "uniform"):
            raise ParameterError(f"loop: must be None, 'siso', 'mimo' or 'uniform', got {loop!r}")
        if m > 1 and loop == "siso":
            if channel is None:
                raise ParameterError("channel: needed for a loop-at-a-time curve (loop='siso') of a MIMO loop")
            L = loop_at_a_time(L, channel)
        status, _, _ = stability(L)
        lp = "uniform" if loop == "uniform" else "siso" if L.ninputs == 1 else "mimo"
        if status in DEFINED_STATUSES:
            _, M_of_w, _ = _sensitivity_M(L, sigma)
        nyq = _nyquist(L)
    if w.max() > nyq * (1 + 1e-12):
        raise ParameterError(f"omega: the loop is defined up to its Nyquist frequency {nyq:.6g} rad/s; got "
                             f"frequencies up to {w.max():.6g} rad/s")
    nanv = np.full(w.shape, _NAN)
    if status not in DEFINED_STATUSES:
        return DiskMarginCurve(status=status, loop=lp, sigma=sigma, omega=w, alpha=nanv, gain_margin_min=nanv,
                               gain_margin_max=nanv, phase_margin_deg=nanv, gain_margin_db=nanv)
    Mg = M_of_w(w)
    # uniform: Delta = delta I, a repeated complex scalar, whose mu is the spectral radius exactly
    mus = np.max(np.abs(np.linalg.eigvals(Mg)), axis=1) if lp == "uniform" else _mu_upper_batch(Mg)
    with np.errstate(divide="ignore"):
        alpha = np.where(mus > 0, 1.0 / mus, math.inf)
    gp = np.array([disk_gain_phase(a, sigma) for a in alpha]).reshape(-1, 3)
    db = np.array([min(-_db(lo), _db(hi)) for lo, hi in gp[:, :2]])
    return DiskMarginCurve(status=status, loop=lp, sigma=sigma, omega=w, alpha=alpha,
                           gain_margin_min=gp[:, 0], gain_margin_max=gp[:, 1], phase_margin_deg=gp[:, 2],
                           gain_margin_db=db)

