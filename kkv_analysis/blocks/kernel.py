"""The ``kernel`` decorator and the small linear-algebra primitives the kernels share.

A *kernel* is a block function on arrays and floats that runs as ordinary
Python when called from Python (the python-control blocks) and is compiled
inline when called from the fused engine (:mod:`kkv_analysis.engine`):
numba's ``register_jitable``, with ``error_model="numpy"`` so that a
division by zero gives inf/NaN as in numpy (which the simulation monitor
then diagnoses) instead of raising ``ZeroDivisionError`` inside compiled
code.

:func:`dot`, :func:`matvec`, :func:`matvec_t`, :func:`outer_flat` and
:func:`row_sq_dist` are ``a @ b``, ``A @ x``, ``A.T @ x``,
``np.outer(a, b).ravel()`` and ``np.sum((z - C)**2, axis=1)``. From Python they are exactly
those numpy expressions; in compiled code numba uses the loop
implementations registered below, because numba's ``@`` calls BLAS and
``np.outer`` allocates twice, and at 3 x 3 and 7 x 3 that overhead is most
of the cost of the right-hand side (measured: 0.11 us per BLAS ``3x3 @ 3``
against 0.04 us for the loop). The two implementations compute the same
sums in the same order as BLAS for these sizes up to round-off.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import threading
from pathlib import Path

import numpy as np
from numba import njit
from numba.extending import overload, register_jitable

__all__ = ["kernel", "inline_kernel", "compiled", "interpreted", "files_digest", "STAMP_SUFFIX", "drop_stale_cache", "dot", "matvec", "matvec_t",
           "outer_flat", "row_sq_dist"]

kernel = register_jitable(error_model="numpy")

_BLOCKS = Path(__file__).resolve().parent
STAMP_SUFFIX = ".kkv_sources.sha256"


def files_digest(paths, root: Path) -> str:
    """sha256 over the names (relative to ``root``) and contents of ``paths``, in the order given."""
    h = hashlib.sha256()
    for path in paths:
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def drop_stale_cache(dispatcher, digest: str) -> list[Path]:
    """Delete the on-disk cache files of ``dispatcher``'s source module when ``digest`` differs from its stamp.

    numba invalidates a cached function only when *its own* source file
    changes, but a compiled function inlines kernels from other files (a
    known numba limitation, see the "Cache invalidation" notes of numba's
    caching documentation). The stamp ``<module>.kkv_sources.sha256`` beside
    the cache records the digest of every source the module's compiled
    functions depend on; on a mismatch the module's ``.nbi``/``.nbc`` files
    are deleted before anything is loaded. Returns the deleted paths. A cache
    directory that cannot be written is left alone (numba then compiles in
    memory).
    """
    path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    if path is None:
        return []
    directory = Path(path)
    stem = Path(dispatcher.py_func.__code__.co_filename).stem
    stamp = directory / (stem + STAMP_SUFFIX)
    removed: list[Path] = []
    try:
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return []
        if directory.is_dir():
            for f in directory.iterdir():
                if f.suffix in (".nbi", ".nbc") and f.name.split(".")[0] == stem:
                    f.unlink(missing_ok=True)
                    removed.append(f)
        directory.mkdir(parents=True, exist_ok=True)
        tmp = directory / f".{stamp.name}.{os.getpid()}"
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        pass
    return removed


_blocks_digest: list[str] = []
_MODE = threading.local()  # .interpreted: within interpreted() in this thread


@contextlib.contextmanager
def interpreted():
    """Within this context (in this thread), the kernels of :func:`compiled` run as Python, uncompiled.

    For the one-off evaluations before a run -- the consistent initial state
    evaluates the law three times and the reference once -- whose compile on a
    cold cache (about 10 s of CPU for the proposed law) would be most of a first
    run's wait, while the interpreted kernels take a fraction of a millisecond.
    The result does not depend on the state of the cache. The kernels' error
    model is kept: numpy's floating-point warnings are silenced (a division by
    zero gives inf or NaN, as compiled), and a kernel that raises an
    ``ArithmeticError`` as Python (a division of Python floats by zero) is run
    compiled instead.
    """
    before = getattr(_MODE, "interpreted", False)
    _MODE.interpreted = True
    try:
        with np.errstate(all="ignore"):
            yield
    finally:
        _MODE.interpreted = before


def compiled(fn):
    """A kernel compiled for Python callers (``numba.njit``, cached on disk, ``error_model="numpy"``).

    The python-control blocks call their block's kernels through this, so
    the interconnect runs the very machine code of the formulas the compiled
    engine inlines (one source, compiled on both paths); inside
    :func:`interpreted` the same source runs as Python. The on-disk cache of
    the module is dropped whenever any file of ``kkv_analysis/blocks`` changed
    (:func:`drop_stale_cache`), since the kernels inline one another across
    modules. Returns a function with the dispatcher as ``.dispatcher``; it is
    compiled at its first call outside :func:`interpreted`.
    """
    if not _blocks_digest:
        _blocks_digest.append(files_digest(sorted(_BLOCKS.glob("*.py")), _BLOCKS))
    dispatcher = njit(cache=True, error_model="numpy")(fn)
    drop_stale_cache(dispatcher, _blocks_digest[0])

    @functools.wraps(fn)
    def call(*args):
        if getattr(_MODE, "interpreted", False):
            try:
                return fn(*args)
            except ArithmeticError:
                pass
        return call.dispatcher(*args)

    call.dispatcher = dispatcher
    return call


def inline_kernel(fn):
    """:data:`kernel`, inlined into its compiled caller at numba's IR level (``inline="always"``).

    For the compiled engine's allocation-free ``_into`` kernels. They take
    whole arrays and integer offsets, never slices, and the engine passes
    its fixed-size parameters as tuples, not arrays: numba's reference count
    pruning leaves the increment and decrement of an array whose live range
    spans a kernel's loops and branches, so each array view (or array read
    from the pack) costs two atomic operations per evaluation. Counted in
    the LLVM IR of the fused right-hand side of the proposed law: 40
    increments and 42 decrements with views and array parameters, 3 and 4
    without. A new decorator per function: numba's ``register_jitable``
    consumes its ``inline`` option on first use.
    """
    return register_jitable(error_model="numpy", inline="always")(fn)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """a @ b for 1-D a and b, as a float."""
    return float(a @ b)


def matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A @ x for a 2-D A and 1-D x."""
    return A @ x


def matvec_t(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A.T @ x for a 2-D A and 1-D x."""
    return A.T @ x


def outer_flat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.outer(a, b).ravel() (row-major)."""
    return np.outer(a, b).ravel()


def row_sq_dist(z: np.ndarray, C: np.ndarray) -> np.ndarray:
    """|z - C[k]|^2 for every row k of C (1-D z of C's row length)."""
    d = z[None, :] - C
    return np.sum(d * d, axis=1)


@overload(row_sq_dist, jit_options={"error_model": "numpy"})
def _row_sq_dist_loops(z, C):
    def impl(z, C):
        m, n = C.shape
        out = np.empty(m)
        for k in range(m):
            acc = 0.0
            for j in range(n):
                d = z[j] - C[k, j]
                acc += d * d
            out[k] = acc
        return out

    return impl


@overload(dot, jit_options={"error_model": "numpy"})
def _dot_loop(a, b):
    def impl(a, b):
        acc = 0.0
        for i in range(a.shape[0]):
            acc += a[i] * b[i]
        return acc

    return impl


@overload(matvec, jit_options={"error_model": "numpy"})
def _matvec_loops(A, x):
    def impl(A, x):
        n, m = A.shape
        out = np.empty(n)
        for i in range(n):
            acc = 0.0
            for j in range(m):
                acc += A[i, j] * x[j]
            out[i] = acc
        return out

    return impl


@overload(matvec_t, jit_options={"error_model": "numpy"})
def _matvec_t_loops(A, x):
    def impl(A, x):
        n, m = A.shape
        out = np.zeros(m)
        for i in range(n):
            xi = x[i]
            for j in range(m):
                out[j] += A[i, j] * xi
        return out

    return impl


@overload(outer_flat, jit_options={"error_model": "numpy"})
def _outer_flat_loops(a, b):
    def impl(a, b):
        n, m = a.shape[0], b.shape[0]
        out = np.empty(n * m)
        for i in range(n):
            for j in range(m):
                out[i * m + j] = a[i] * b[j]
        return out

    return impl
