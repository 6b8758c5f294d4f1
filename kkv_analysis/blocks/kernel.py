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

import numpy as np
from numba.extending import overload, register_jitable

__all__ = ["kernel", "inline_kernel", "dot", "matvec", "matvec_t", "outer_flat", "row_sq_dist"]

kernel = register_jitable(error_model="numpy")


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
