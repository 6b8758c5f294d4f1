"""Bounds on the structured singular value mu for diagonal complex scalar uncertainty (the multi-loop disk margins).

``alpha = 1 / sup_w mu(M(jw))`` (:mod:`.margins`) needs an upper bound on mu
at every grid frequency -- a valid bound gives a valid (lower-bound) disk
margin -- and a lower bound at the worst frequency, to say how tight it is.

* Upper bound, at most three scalar blocks: SLICOT AB13MD (what
  :func:`control.disk_margins` uses), exact there. Above three blocks the
  D-scaling bound ``min_D sigma_max(D M D^-1)`` by BFGS
  (:func:`mu_upper_scaled`): AB13MD was seen never to return (an endless
  loop inside the Fortran routine) on a 6 x 6 matrix of this project's output
  loop at 0.1 rad/s, and above three blocks it is only a bound anyway.
* Over a grid (:func:`mu_upper_grid`, what the disk margins use at every
  size): the cheap bound at the Osborne scaling everywhere, vectorised,
  then BFGS in ``log d`` (:func:`mu_upper_scaled_batch`, many points in one
  batched search) only where it can raise the sup. With at most three
  blocks this D-scaling bound is mu itself, the number AB13MD computes.
* Lower bound ``max_Q rho(Q M)`` over unitary diagonal ``Q``
  (:func:`mu_lower`), started from the phases that align the top singular
  vectors of the optimally scaled matrix.
* Reducible matrices (:func:`irreducible_blocks`): when ``M`` can be
  permuted to block-triangular form -- one-way coupled loops, e.g. ``L =
  C / s`` with ``C`` triangular -- ``det(I - M Delta)`` is the product of
  the determinants of its irreducible diagonal blocks, so ``mu(M)`` is the
  largest ``mu`` of those blocks, exactly. Each bound is computed block by
  block. (Without this the Osborne scaling of a reducible matrix runs off to
  ``d ~ 1e-150``, the optimum being at infinity, and the SVD fails.) Every
  ``log d`` is also kept within ``+-LOG_SCALE_MAX``: any positive ``D``
  gives a valid bound, so a clipped scaling costs tightness, never
  correctness.
* Other block structures (:func:`mu_bounds_blocks`): full complex blocks
  and repeated complex scalar blocks ``delta I_r``, for definitions that need
  them (one disk factor shared by several channels is a repeated scalar;
  an unstructured MIMO perturbation a full block). Upper bound ``min_D
  sigma_max(D M D^-1)`` over the ``D`` that commute with the structure
  (``d_k I`` for a full block, a Hermitian positive definite ``D_k`` for a
  repeated scalar), lower bound ``max_Q rho(Q M)`` over the unitary ``Q`` in
  the structure; closed forms checked in the tests: one repeated scalar
  block gives ``rho(M)``, one full block ``sigma_max(M)``.

These are written here rather than taken from a library: python-control
and slycot offer AB13MD only, and dkpy (D-K iteration on python-control)
is pre-1.0 with no API guarantee. The D-scaling bound could also be solved
as an LMI with cvxpy, one semidefinite program per frequency; BFGS in
``log d`` (the bound is convex in ``log d``) is far cheaper on hundreds of
frequencies, and the tests check that its value sits on the LMI's
feasibility boundary. Both bounds are the textbook ones (Packard and Doyle,
"The complex structured singular value", Automatica 29(1), 1993).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

try:  # slycot is a declared dependency; keep a pure-scipy fallback anyway.
    from slycot import ab13md as _ab13md
except ImportError:  # pragma: no cover
    _ab13md = None

__all__ = [
    "AB13MD_AVAILABLE",
    "LOG_SCALE_MAX",
    "irreducible_blocks",
    "mu_bounds_blocks",
    "osborne_log_scaling",
    "scaled_sigma",
    "mu_upper_scaled",
    "mu_upper",
    "mu_upper_with_scaling",
    "mu_upper_steps",
    "all_steps",
    "mu_upper_grid",
    "mu_lower",
]

#: Whether SLICOT's AB13MD (via slycot) is used for up to three blocks.
AB13MD_AVAILABLE = _ab13md is not None

#: Every ``log d`` of a D-scaling is kept in ``[-LOG_SCALE_MAX, LOG_SCALE_MAX]`` (``d`` within 1e-12 .. 1e12).
LOG_SCALE_MAX = math.log(1e12)

#: An off-diagonal entry below ``REDUCIBLE_RTOL * max |M|`` counts as a structural zero in :func:`irreducible_blocks`.
REDUCIBLE_RTOL = 1e-13


def irreducible_blocks(M: np.ndarray) -> list[np.ndarray]:
    """Index sets of the irreducible diagonal blocks of ``M`` (one matrix (n, n) or a batch (N, n, n)).

    ``M`` is reducible when a permutation makes it block triangular; its
    irreducible blocks are the strongly connected components of the graph
    with an edge ``i -> j`` wherever ``|m_ij| > REDUCIBLE_RTOL max |M|``
    (:func:`scipy.sparse.csgraph.connected_components`). For a batch the
    pattern is the union over the batch, so the blocks are valid for every
    matrix in it. An irreducible ``M`` gives one block ``[0 .. n-1]``.
    """
    A = np.abs(np.asarray(M))
    if A.ndim == 3:
        A = A.max(axis=0) if A.shape[0] else np.zeros(A.shape[1:])
    n = A.shape[0]
    if n <= 1:
        return [np.arange(n)]
    scale = float(np.max(A)) if np.all(np.isfinite(A)) else math.inf
    if not math.isfinite(scale) or scale == 0.0:
        return [np.arange(n)]
    pattern = (A > REDUCIBLE_RTOL * scale) | np.eye(n, dtype=bool)
    if pattern.all():  # every off-diagonal entry present (the common, dense case): irreducible, no graph needed
        return [np.arange(n)]
    k, labels = connected_components(csr_matrix(pattern & ~np.eye(n, dtype=bool)), directed=True, connection="strong")
    return [np.flatnonzero(labels == i) for i in range(k)]


def osborne_log_scaling(M: np.ndarray, sweeps: int = 12) -> np.ndarray:
    """Osborne balancing of a batch of square matrices: ``log d`` of shape (N, n), ``d_0 = 1``.

    Minimises ``||D M D^-1||_F`` over positive diagonal ``D`` by cyclic exact
    coordinate steps (``d_k^2 = sqrt(sum_i |m_ik|^2 d_i^2 / sum_j |m_kj|^2
    d_j^-2)``, off-diagonal sums), vectorised over the batch. Since
    ``sigma_max <= ||.||_F`` this is a cheap D-scaling start, and
    ``sigma_max(D M D^-1)`` at it is already a valid mu upper bound.
    """
    a2 = np.abs(M) ** 2
    N, n, _ = a2.shape
    off = 1.0 - np.eye(n)
    a2 = a2 * off[None]
    x = np.ones((N, n))  # x = d^2
    tiny = 1e-300
    for _ in range(sweeps):
        for k in range(n):
            col = np.einsum("ni,ni->n", a2[:, :, k], x)  # sum_i |m_ik|^2 d_i^2
            row = np.einsum("nj,nj->n", a2[:, k, :], 1.0 / x)  # sum_j |m_kj|^2 / d_j^2
            x[:, k] = np.sqrt((col + tiny) / (row + tiny))
    logd = 0.5 * np.log(x)
    return np.clip(logd - logd[:, :1], -LOG_SCALE_MAX, LOG_SCALE_MAX)


def scaled_sigma(M: np.ndarray, logd: np.ndarray) -> np.ndarray:
    """``sigma_max(D M D^-1)`` for a batch (N, n, n) and ``log d`` (N, n)."""
    d = np.exp(logd)
    return np.linalg.svd((d[:, :, None] * M) / d[:, None, :], compute_uv=False)[:, 0]


def _scaled_sigma_grad(M: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Objective and gradient of the D-scaling search for a batch: ``M`` (K, n, n), ``x = log d[1:]`` (K, n-1).

    ``f = sigma_max(D M D^-1)`` at the clipped ``x`` plus the distance clipped off (so a step beyond
    ``+-LOG_SCALE_MAX`` is penalised and the gradient points back inside); ``d f / d log d_k = sigma (|u_k|^2 -
    |v_k|^2)`` (u, v the top singular vectors). Every operation acts on each matrix of the batch alone, so
    an item's numbers do not depend on the batch it is in.
    """
    clipped = np.clip(x, -LOG_SCALE_MAX, LOG_SCALE_MAX)
    d = np.exp(np.concatenate([np.zeros((x.shape[0], 1)), clipped], axis=1))
    U, sv, Vh = np.linalg.svd((d[:, :, None] * M) / d[:, None, :])
    s0 = sv[:, 0]
    grad = (s0[:, None] * (np.abs(U[:, :, 0]) ** 2 - np.abs(Vh[:, 0, :]) ** 2))[:, 1:]
    out = x - clipped
    return s0 + np.abs(out).sum(axis=1), np.where(out != 0.0, np.sign(out), grad)


#: Stopping rule of the D-scaling search: gradient (inf-norm) below ``DSCALE_GTOL``, at most
#: ``DSCALE_MAX_EVALS`` evaluations per matrix, or a step halved below ``DSCALE_MIN_STEP``.
DSCALE_GTOL = 1e-9
DSCALE_MAX_EVALS = 150
#: ... or ``DSCALE_WINDOW`` evaluations that together lower it by at most ``DSCALE_WINDOW_RTOL`` relative
#: (at a kink, where ``sigma_max`` is repeated, the gradient never vanishes and the steps only creep).
DSCALE_WINDOW = 12
DSCALE_WINDOW_RTOL = 1e-10
DSCALE_MIN_STEP = 1e-12


def mu_upper_scaled_batch(M: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mu_upper_scaled` for a batch: ``M`` (K, n, n), ``start`` (K, n) ``log d`` (``d_0 = 1``).

    BFGS in ``log d[1:]`` with a backtracking (Armijo) line search, run on
    every matrix of the batch at once (one batched SVD per round): the
    first step is the gradient scaled by ``1 / sigma`` (a change of ``log
    d`` of order one), the inverse-Hessian estimate is rescaled once by
    ``s^T y / y^T y`` (Nocedal and Wright, eq. 6.20) and updated only when
    ``s^T y > 0``. Each matrix stops on its own: gradient inf-norm below
    :data:`DSCALE_GTOL`, :data:`DSCALE_WINDOW` evaluations that gain less
    than :data:`DSCALE_WINDOW_RTOL` relative or a step halved below
    :data:`DSCALE_MIN_STEP` (at a kink, where ``sigma_max`` is repeated), or
    :data:`DSCALE_MAX_EVALS` evaluations.
    Every ``D`` gives a valid bound, so a stop short of the minimum costs
    tightness only. Returns the bounds (K,) -- never above the value at
    ``start`` -- and the ``log d`` (K, n) attaining them. An item's result
    does not depend on the other items of the batch.
    """
    vals, logd, _ = _dscale_search(M, start)
    return vals, logd


def _dscale_search(M: np.ndarray, start: np.ndarray, H0: np.ndarray | None = None, warm: np.ndarray | None = None):
    """:func:`mu_upper_scaled_batch`, optionally warm-started with the inverse-Hessian estimates ``H0``
    (K, n-1, n-1) of a neighbouring search (``warm``: a mask (K,) of the items that are; default all when
    ``H0`` is given); also returns the final estimates. An item's search is the one it gets alone."""
    M = np.asarray(M)
    K, n, _ = M.shape
    start = np.asarray(start, dtype=float).reshape(K, n)
    q = n - 1
    if n == 1 or K == 0:
        return (np.abs(M[:, 0, 0]) if n == 1 else np.zeros(0)), np.zeros((K, n)), np.zeros((K, q, q))
    x = np.clip(start[:, 1:], -LOG_SCALE_MAX, LOG_SCALE_MAX)
    f, g = _scaled_sigma_grad(M, x)
    x0, f0 = x.copy(), f.copy()
    if H0 is None:
        H = np.broadcast_to(np.eye(q), (K, q, q)) / np.maximum(f, 1e-300)[:, None, None]
        fresh = np.ones(K, dtype=bool)  # H not yet rescaled by the first curvature pair
    elif warm is None:  # warm start: the inverse-Hessian estimate of a neighbouring matrix's search
        H = np.asarray(H0, dtype=float).reshape(K, q, q)
        fresh = np.zeros(K, dtype=bool)
    else:  # some items warm, the others fresh
        warm = np.asarray(warm, dtype=bool).reshape(K)
        fresh_H = np.broadcast_to(np.eye(q), (K, q, q)) / np.maximum(f, 1e-300)[:, None, None]
        H = np.where(warm[:, None, None], np.asarray(H0, dtype=float).reshape(K, q, q), fresh_H)
        fresh = ~warm
    H = H.copy()
    p = -np.einsum("kij,kj->ki", H, g)
    t = np.ones(K)
    evals = np.ones(K, dtype=int)
    active = np.max(np.abs(g), axis=1) > DSCALE_GTOL
    mark, f_mark = evals.copy(), f.copy()
    while np.any(active):
        idx = np.flatnonzero(active)
        xt = x[idx] + t[idx, None] * p[idx]
        ft, gt = _scaled_sigma_grad(M[idx], xt)
        evals[idx] += 1
        gp = np.einsum("ki,ki->k", g[idx], p[idx])
        ok = ft <= f[idx] + 1e-4 * t[idx] * gp
        acc, rej = idx[ok], idx[~ok]
        if acc.size:
            s_ = xt[ok] - x[acc]
            y_ = gt[ok] - g[acc]
            sy = np.einsum("ki,ki->k", s_, y_)
            yy = np.einsum("ki,ki->k", y_, y_)
            upd = sy > 1e-300
            # first curvature pair: rescale the initial estimate (Nocedal and Wright 6.20)
            rs = upd & fresh[acc]
            if np.any(rs):
                H[acc[rs]] = np.eye(q)[None] * (sy[rs] / yy[rs])[:, None, None]
                fresh[acc[rs]] = False
            if np.any(upd):
                a, s1, y1, sy1 = acc[upd], s_[upd], y_[upd], sy[upd]
                rho = 1.0 / sy1
                Hy = np.einsum("kij,kj->ki", H[a], y1)
                yHy = np.einsum("ki,ki->k", y1, Hy)
                # H+ = (I - rho s y^T) H (I - rho y s^T) + rho s s^T
                H[a] = (H[a] - rho[:, None, None] * (np.einsum("ki,kj->kij", Hy, s1) + np.einsum("ki,kj->kij", s1, Hy))
                        + ((rho * rho * yHy + rho)[:, None, None] * np.einsum("ki,kj->kij", s1, s1)))
            x[acc], f[acc], g[acc] = xt[ok], ft[ok], gt[ok]
            pn = -np.einsum("kij,kj->ki", H[acc], g[acc])
            descent = np.einsum("ki,ki->k", pn, g[acc]) < 0.0
            if not np.all(descent):  # a lost positive definiteness: restart from the scaled gradient
                bad = acc[~descent]
                H[bad] = np.eye(q)[None] / np.maximum(f[bad], 1e-300)[:, None, None]
                fresh[bad] = True
                pn[~descent] = -np.einsum("kij,kj->ki", H[bad], g[bad])
            p[acc] = pn
            t[acc] = 1.0
            active[acc] = np.max(np.abs(g[acc]), axis=1) > DSCALE_GTOL
        if rej.size:
            t[rej] *= 0.5
            active[rej] = t[rej] >= DSCALE_MIN_STEP
        active &= evals < DSCALE_MAX_EVALS
        # a kink: the steps keep being accepted but the bound no longer moves (DSCALE_WINDOW evaluations)
        check = active & (evals >= mark + DSCALE_WINDOW)
        if np.any(check):
            c = np.flatnonzero(check)
            active[c] = f_mark[c] - f[c] > DSCALE_WINDOW_RTOL * f_mark[c]
            mark[c], f_mark[c] = evals[c], f[c]
    x = np.clip(x, -LOG_SCALE_MAX, LOG_SCALE_MAX)
    fx = _scaled_sigma_grad(M, x)[0]
    better = fx < f0
    vals = np.where(better, fx, f0)
    logd = np.concatenate([np.zeros((K, 1)), np.where(better[:, None], x, x0)], axis=1)
    return vals, logd, H


def mu_upper_scaled(M: np.ndarray, start: np.ndarray) -> tuple[float, np.ndarray]:
    """D-scaling bound ``min_D sigma_max(D M D^-1)`` from ``start`` (``log d``, d_0 = 1).

    BFGS in ``log d`` (:func:`mu_upper_scaled_batch` with one matrix). The
    gradient is analytic: ``d sigma / d log d_k = sigma (|u_k|^2 -
    |v_k|^2)`` (u, v the top singular vectors; ``d(D M D^-1)/d log d_k = E_k N
    - N E_k``). ``sigma_max`` is not smooth where it is repeated, but every D
    gives a valid bound, so a stop short of the minimum only costs margin,
    never correctness; the study reports the gap to the mu lower bound.
    Returns the bound and the ``log d`` attaining it.
    """
    vals, logd = mu_upper_scaled_batch(np.asarray(M)[None], np.asarray(start, dtype=float)[None])
    return float(vals[0]), logd[0]


def mu_upper(M: np.ndarray, start: np.ndarray | None = None) -> float:
    """Upper bound on mu of ``M`` for diagonal complex scalar uncertainty.

    SLICOT AB13MD (exact for up to 3 scalar blocks) is used there; with more
    blocks it is only a bound anyway, and it was seen to never return (an
    endless loop inside the Fortran routine) on a 6 x 6 matrix of this
    project's output loop at 0.1 rad/s. Above 3 blocks the D-scaling bound of
    :func:`mu_upper_scaled` is used (from ``start``, default the Osborne
    scaling): any positive diagonal D gives ``sigma_max(D M D^-1) >= mu``, so
    a local minimum is still a valid upper bound (the disk margin a valid
    lower bound).
    """
    return mu_upper_with_scaling(M, start)[0]


def all_steps(steps: list):
    """Run several step generators (each yields a list of D-scaling searches ``(M, start, H0)`` and is sent
    the list of their results) as one: yields their waiting searches together, returns their return values
    in order."""
    results: list = [None] * len(steps)
    waiting: dict = {}
    for i, g in enumerate(steps):
        try:
            waiting[i] = next(g)
        except StopIteration as stop:
            results[i] = stop.value
    while waiting:
        order = list(waiting)
        answers = yield [r for i in order for r in waiting[i]]
        pos, now = 0, {}
        for i in order:
            k = len(waiting[i])
            try:
                now[i] = steps[i].send(answers[pos:pos + k])
            except StopIteration as stop:
                results[i] = stop.value
            pos += k
        waiting = now
    return results


def mu_upper_steps(M: np.ndarray, start: np.ndarray | None = None):
    """The one decision path of :func:`mu_upper`, as a generator of its D-scaling searches.

    SISO: ``|M|``; a non-finite ``M``: inf; a reducible ``M``: the largest
    bound over its irreducible diagonal blocks (their searches yielded
    together, :func:`all_steps`); up to three blocks: SLICOT AB13MD; else the
    D-scaling bound from ``start`` (default the Osborne scaling), capped by
    ``sigma_max(M)``. Each search is yielded as a list ``[(M, start, None)]``
    and the generator is sent the list of its results ``(values, log d,
    estimates)`` of a batch of one, so a caller may run the searches of many
    matrices in common batches (the disk margins, ``disk._run_lockstep``; an
    item's search does not depend on its batch) or one at a time
    (:func:`mu_upper_with_scaling`). Returns ``(bound, log d)``, ``log d``
    None from AB13MD, SISO or a reducible ``M``.
    """
    n = M.shape[0]
    if n == 1:
        return float(abs(M[0, 0])), None
    if not np.all(np.isfinite(M)):
        return math.inf, None
    blocks = irreducible_blocks(M)
    if len(blocks) > 1:
        parts = yield from all_steps([mu_upper_steps(M[np.ix_(b, b)]) for b in blocks])
        return max(v for v, _ in parts), None
    if _ab13md is not None and n <= 3:
        try:
            return float(_ab13md(np.asarray(M, dtype=complex), np.ones(n, dtype=int), 2 * np.ones(n, dtype=int))[0]), None
        except Exception:  # pragma: no cover - fall back to D scaling
            pass
    if start is None:
        start = osborne_log_scaling(M[None])[0]
    (v, logd, _), = yield [(M, start, None)]
    return float(min(float(v[0]), np.linalg.norm(M, 2))), logd[0]


def mu_upper_with_scaling(M: np.ndarray, start: np.ndarray | None = None) -> tuple[float, np.ndarray | None]:
    """:func:`mu_upper` and the ``log d`` attaining it (None from AB13MD, SISO, or a reducible ``M``, whose
    bound is the largest over its irreducible blocks): :func:`mu_upper_steps` with each search run alone."""
    steps = mu_upper_steps(M, start)
    try:
        requests = next(steps)
        while True:
            requests = steps.send([_dscale_search(Mr[None], np.asarray(sr, dtype=float)[None]) for Mr, sr, _ in requests])
    except StopIteration as stop:
        return stop.value


def mu_upper_grid(Mg: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """mu upper bounds over a frequency grid (N, n, n); the sup is what the disk margin needs.

    Every point first gets the cheap bound at its Osborne scaling
    (:func:`osborne_log_scaling` and one batched SVD: ``min(sigma_max(D M
    D^-1), sigma_max(M))``). The points are then tightened by BFGS in ``log
    d`` (:func:`mu_upper_scaled_batch`, a batch of points at once) in
    decreasing order of that cheap bound, until the next cheap bound is not
    above the largest tightened value found: those points cannot raise the
    sup (each value reported is ``min(cheap, tightened)``, still an upper
    bound at its frequency). The sup is therefore the same as tightening
    every point, at a fraction of the cost. For at most three blocks the
    D-scaling bound is mu itself (Packard and Doyle 1993), the number SLICOT
    AB13MD computes one matrix at a time (:func:`mu_upper`). Returns the
    values and the ``log d`` per point (None for a SISO or a reducible grid),
    used to warm-start the refinement.
    """
    vals, logd, hess = _grid_bounds(Mg)
    return vals, (None if hess is None else logd)


#: :func:`mu_upper_grid` tightens this many points (those of largest cheap bound) in its first batch, and
#: up to four times as many in each further one.
GRID_FIRST_BATCH = 8


def _grid_bounds(Mg: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """:func:`mu_upper_grid`'s values, the ``log d`` of each point (the Osborne scaling, or the tightened
    one) and the final inverse-Hessian estimate of each tightened point's search (NaN elsewhere), for the
    refinement's warm starts; ``log d`` and the estimates are None for a SISO or a reducible grid."""
    return _grid_bounds_many([Mg])[0]


def _grid_bounds_many(Mgs: list) -> list:
    """:func:`_grid_bounds` of several grids (e.g. one per disk-margin skew) with their BFGS searches run
    in common batches. Each grid is pruned against its own sup; an item's search does not depend on its
    batch, so each result is the one :func:`_grid_bounds` gives the grid alone."""
    out: list = [None] * len(Mgs)
    states = []
    for g, Mg in enumerate(Mgs):
        N, n, _ = Mg.shape
        if n == 1:
            # abs of each numpy scalar, as mu_upper takes it: numpy's vectorised complex abs may differ by an
            # ulp, and an ulp can decide a tie between two grid maxima, hence which peaks the refinement visits
            out[g] = (np.array([float(abs(z)) for z in Mg[:, 0, 0]]), None, None)
            continue
        finite = np.all(np.isfinite(Mg.reshape(N, -1)), axis=1)
        blocks = irreducible_blocks(Mg[finite])
        if len(blocks) > 1:  # exact: mu of a block-triangular M is the largest mu of its diagonal blocks
            out[g] = (np.max([mu_upper_grid(Mg[:, b][:, :, b])[0] for b in blocks], axis=0), None, None)
            continue
        vals = np.full(N, math.inf)
        logd = np.zeros((N, n))
        hess = np.full((N, n - 1, n - 1), np.nan)
        if np.any(finite):
            Mf = Mg[finite]
            ld = osborne_log_scaling(Mf)
            vals[finite] = np.minimum(scaled_sigma(Mf, ld), np.linalg.norm(Mf, 2, axis=(1, 2)))
            logd[finite] = ld
        out[g] = (vals, logd, hess)
        if np.all(finite):
            # [grid, order, next position, best so far, batch size]
            states.append([g, np.argsort(-vals, kind="stable"), 0, -math.inf, GRID_FIRST_BATCH])
    while True:
        jobs = []
        for stt in states:
            g, order, pos, best, batch = stt
            vals = out[g][0]
            stop = pos
            while stop < order.size and stop - pos < batch and vals[order[stop]] > best:
                stop += 1
            if stop > pos:
                jobs.append((stt, order[pos:stop]))
        if not jobs:
            break
        by_size: dict = {}
        for job in jobs:  # one batched search per matrix size
            by_size.setdefault(Mgs[job[0][0]].shape[1], []).append(job)
        for group in by_size.values():
            v, ldk, Hk = _dscale_search(np.concatenate([Mgs[stt[0]][ks] for stt, ks in group]),
                                        np.concatenate([out[stt[0]][1][ks] for stt, ks in group]))
            i = 0
            for stt, ks in group:
                vals, logd, hess = out[stt[0]]
                j = slice(i, i + ks.size)
                lower = v[j] < vals[ks]
                vals[ks[lower]], logd[ks[lower]], hess[ks[lower]] = v[j][lower], ldk[j][lower], Hk[j][lower]
                stt[3] = max(stt[3], float(vals[ks].max()))
                stt[2] += ks.size
                stt[4] = 4 * GRID_FIRST_BATCH
                i += ks.size
    return out


def mu_lower(M: np.ndarray, n_starts: int = 2, seed: int = 0, target: float = math.inf,
             scaling: np.ndarray | None = None) -> float:
    """Lower bound ``max_Q rho(Q M)`` over unitary diagonal ``Q`` (tight for
    complex scalar blocks at the global maximum; local search here).

    Stops early once the bound reaches ``target`` (the upper bound) to
    within 1e-9 relative: mu is then known, further starts cannot add.
    ``scaling``: the ``log d`` of an optimal D-scaling of ``M`` when the
    caller has one (the disk margins pass the one of their upper bound);
    default: :func:`mu_upper_scaled` from the Osborne scaling.
    """
    n = M.shape[0]
    if n == 1:
        return float(abs(M[0, 0]))
    if not np.all(np.isfinite(M)):
        return math.inf
    blocks = irreducible_blocks(M)
    if len(blocks) > 1:
        # mu is the largest block's: blocks by decreasing sigma_max (an upper bound on theirs), each searched
        # only while it can raise the bound, and none once the bound reaches the target
        subs = sorted((M[np.ix_(b, b)] for b in blocks), key=lambda S: -np.linalg.norm(S, 2))
        best = 0.0
        for S in subs:
            if best >= target * (1.0 - 1e-9) or np.linalg.norm(S, 2) <= best:
                break
            best = max(best, mu_lower(S, n_starts=n_starts, seed=seed, target=target))
        return best

    def negrho(theta: np.ndarray) -> float:
        q = np.exp(1j * np.concatenate([[0.0], theta]))
        return -float(np.max(np.abs(np.linalg.eigvals(q[:, None] * M))))

    # First start: the phases that align the top singular vectors of the optimally D-scaled matrix.
    # With N = D M D^-1, N v = s u and |u_k| = |v_k| at a smooth D-scaling optimum, Q = diag(v_k / u_k)
    # is unitary and Q N v = s v, so rho(Q M) = rho(Q N) >= s: the lower bound meets the upper one.
    logd = mu_upper_scaled(M, osborne_log_scaling(M[None])[0])[1] if scaling is None else np.asarray(scaling, float)
    d = np.exp(logd)
    U, _, Vh = np.linalg.svd((d[:, None] * M) / d[None, :])
    ph = np.angle(Vh[0].conj() / np.where(np.abs(U[:, 0]) > 0, U[:, 0], 1.0))
    aligned = ph[1:] - ph[0]
    rng = np.random.default_rng(seed)
    best = max(-negrho(np.zeros(n - 1)), -negrho(aligned))
    for k in range(n_starts):
        if best >= target * (1.0 - 1e-9):
            break
        x0 = aligned if k == 0 else rng.uniform(-math.pi, math.pi, n - 1)
        res = optimize.minimize(negrho, x0, method="Nelder-Mead",
                                options={"xatol": 1e-7, "fatol": 1e-12, "maxiter": 100 * (n - 1)})
        best = max(best, -float(res.fun))
    return best


# --------------------------------------------------------------------------
# general block structures
# --------------------------------------------------------------------------
BLOCK_KINDS = ("scalar", "full")


def _check_blocks(blocks, n: int) -> list[tuple[str, int]]:
    try:
        out = [(str(kind), int(size)) for kind, size in blocks]
    except (TypeError, ValueError):
        raise ValueError(f"blocks: must be a sequence of (kind, size) pairs, kind in {BLOCK_KINDS}; got {blocks!r}") from None
    for kind, size in out:
        if kind not in BLOCK_KINDS or size < 1:
            raise ValueError(f"blocks: each block must be (kind, size) with kind in {BLOCK_KINDS} and size >= 1; "
                             f"got ({kind!r}, {size})")
    if sum(size for _, size in out) != n:
        raise ValueError(f"blocks: the sizes must add up to the matrix size {n}; got {[s for _, s in out]}")
    return out


def _hermitian(x: np.ndarray, r: int) -> np.ndarray:
    """An r x r Hermitian matrix from r^2 real parameters (diagonal, then real and imaginary upper parts)."""
    H = np.diag(x[:r]).astype(complex)
    iu = np.triu_indices(r, 1)
    k = len(iu[0])
    H[iu] = x[r:r + k] + 1j * x[r + k:r + 2 * k]
    H[(iu[1], iu[0])] = np.conj(H[iu])
    return H


def _expm_hermitian(H: np.ndarray, scale: complex = 1.0) -> np.ndarray:
    """``exp(scale H)`` for Hermitian ``H`` by its eigendecomposition (``scale`` 1: positive definite,
    ``1j``: unitary)."""
    lam, V = np.linalg.eigh(H)
    return (V * np.exp(scale * lam)) @ V.conj().T


def mu_bounds_blocks(M: np.ndarray, blocks, n_starts: int = 3, seed: int = 0) -> tuple[float, float]:
    """Lower and upper bounds on mu of ``M`` for complex blocks of two kinds.

    Parameters
    ----------
    M : ndarray (n, n), complex
    blocks : sequence of (kind, size)
        ``("scalar", r)``: a complex scalar repeated ``r`` times, ``delta I_r``
        (``r = 1`` is the ordinary scalar of the multi-loop disk margin);
        ``("full", r)``: a full complex ``r x r`` block. The blocks sit on the
        diagonal of ``Delta`` in order; their sizes add up to ``n``.
    n_starts : int
        Starts of the local searches (the first from the identity/alignment).
    seed : int
        Seed of the further random starts.

    Returns
    -------
    lower, upper : float
        ``max rho(Q M)`` found over the unitary ``Q`` of the structure
        (``q_k I_r`` for a repeated scalar, any unitary ``U_k`` for a full
        block) and ``min sigma_max(D M D^-1)`` found over the ``D`` that
        commute with it (a Hermitian positive definite ``D_k`` for a repeated
        scalar, ``d_k I_r`` for a full block). Every ``Q`` gives a valid
        lower bound and every ``D`` a valid upper bound, so a local search
        that stops short costs tightness only.

    Notes
    -----
    Written here because no maintained Python library offers mu with
    repeated scalar blocks (SLICOT AB13MD, through slycot, takes full complex
    blocks and real scalars, not repeated complex scalars). The closed forms
    ``mu = rho(M)`` (one repeated scalar block) and ``mu = sigma_max(M)`` (one
    full block) and AB13MD on structures it does take are the tests.
    """
    M = np.asarray(M, dtype=complex)
    n = M.shape[0]
    blocks = _check_blocks(blocks, n)
    if not np.all(np.isfinite(M)):
        return math.inf, math.inf
    offsets = np.cumsum([0] + [r for _, r in blocks])
    # parameters per block: repeated scalar r x r Hermitian log D (r^2); full block one log d
    npar_d = [r * r if kind == "scalar" else 1 for kind, r in blocks]
    npar_q = [1 if kind == "scalar" else r * r for kind, r in blocks]

    def D_of(x: np.ndarray) -> np.ndarray:
        D = np.zeros((n, n), dtype=complex)
        i = 0
        for (kind, r), a, b, k in zip(blocks, offsets[:-1], offsets[1:], npar_d):
            xx = np.clip(x[i:i + k], -LOG_SCALE_MAX, LOG_SCALE_MAX)
            D[a:b, a:b] = _expm_hermitian(_hermitian(xx, r)) if kind == "scalar" else math.exp(xx[0]) * np.eye(r)
            i += k
        return D

    def upper_of(x: np.ndarray) -> float:
        D = D_of(x)
        return float(np.linalg.svd(D @ M @ np.linalg.inv(D), compute_uv=False)[0])

    def Q_of(x: np.ndarray) -> np.ndarray:
        Q = np.zeros((n, n), dtype=complex)
        i = 0
        for (kind, r), a, b, k in zip(blocks, offsets[:-1], offsets[1:], npar_q):
            Q[a:b, a:b] = np.exp(1j * x[i]) * np.eye(r) if kind == "scalar" else _expm_hermitian(_hermitian(x[i:i + k], r), 1j)
            i += k
        return Q

    def rho_of(x: np.ndarray) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(Q_of(x) @ M))))

    rng = np.random.default_rng(seed)
    nd, nq = sum(npar_d), sum(npar_q)
    best_up = float(np.linalg.svd(M, compute_uv=False)[0])  # D = I
    for k in range(max(1, n_starts)):
        x0 = np.zeros(nd) if k == 0 else rng.normal(0.0, 0.5, nd)
        res = optimize.minimize(upper_of, x0, method="Nelder-Mead" if nd <= 2 else "BFGS",
                                options={"maxiter": 2000})
        best_up = min(best_up, float(res.fun), upper_of(res.x))
    best_lo = rho_of(np.zeros(nq))
    for k in range(max(1, n_starts)):
        x0 = np.zeros(nq) if k == 0 else rng.uniform(-math.pi, math.pi, nq)
        res = optimize.minimize(lambda x: -rho_of(x), x0, method="Nelder-Mead",
                                options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 4000})
        best_lo = max(best_lo, -float(res.fun))
    return best_lo, max(best_up, best_lo)
