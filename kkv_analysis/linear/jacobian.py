"""Forward-difference linearisation of a python-control system: :func:`control.linearize`'s numbers, fewer calls.

:func:`forward_difference` returns the matrices ``control.linearize(sys, x0,
u0, params=params, eps=eps)`` returns -- the same perturbations ``x0 + dx``,
the same differences ``(f(x0 + dx) - f0) / eps`` -- for a
``control.NonlinearIOSystem`` or a ``control.InterconnectedSystem`` of them.
What changes is how often the blocks are evaluated. python-control settles
an interconnect's internal signals by fixed-point iteration from zero, every
block every round, once for the right-hand side and once more for the
outputs of the same point; one Jacobian column of the KKV loop costs about
twenty block evaluations, of which one or two are new. Here

* every block evaluation (output and right-hand side) is memoised on the
  block, its parameter values and the bytes of its state and input
  (:class:`BlockMemo`); a memo can be shared by several linearisations of
  systems made of the same blocks (the closed loop and the controller side of
  the same loop, :func:`~.loops.plant_and_controller`), which then evaluate
  each distinct block argument once;
* the internal signals of a perturbed point are settled block by block in the
  interconnect's order (Gauss-Seidel), starting from the settled signals of
  the unperturbed point; a round in which no block output changes ends it.

The signals it settles on are python-control's: each block's input is the
row of ``connect_map @ y + input_map @ u`` python-control computes (the same
matrix products), and on a loop without algebraic loops that fixed point is
unique -- every signal is a function of the states and external inputs alone,
whatever the order the blocks are visited in. The blocks' functions must be
pure (the package's are: functions of ``(t, x, u, params)`` only), as
python-control's own repeated evaluation assumes. The blocks are evaluated
through python-control's own ``_out`` and ``_rhs`` with the parameter values
``_update_params`` gave them (``_current_params``, read for the memo key;
python-control has no public route to either). ``tests/test_jacobian.py``
checks the equality with ``control.linearize``, bit for bit, on the loops of
every registered method and on a user's block.
"""

from __future__ import annotations

import control as ct
import numpy as np

__all__ = ["BlockMemo", "forward_difference"]


class BlockMemo:
    """Memo of block evaluations: ``(kind, block, its parameter values, x bytes, u bytes) -> value``.

    A block is identified by the object, its parameters by the identity of each value of its current
    parameter dict (the package's parameter values are frozen dataclasses); the memo keeps a reference to
    both, so an identity cannot be reused while an entry lives. At most ``size`` entries (oldest dropped).
    """

    def __init__(self, size: int = 4096):
        self.size = int(size)
        self._values: dict = {}
        self._pins: list = []
        self.hits = 0
        self.misses = 0

    @staticmethod
    def block_key(sub, t: float) -> tuple:
        """The part of a key that names the block, its current parameter values and the time."""
        prm = sub._current_params or {}
        return (id(sub), tuple(sorted((str(k), id(v)) for k, v in prm.items())), float(t))

    def evaluate(self, kind: str, sub, bkey: tuple, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``sub._out(t, x, u)`` (``kind="out"``) or ``sub._rhs(t, x, u)`` (``"rhs"``), memoised (read-only);
        ``bkey``: :meth:`block_key` of ``sub`` at ``t``."""
        key = (kind, bkey, x.tobytes(), u.tobytes())
        hit = self._values.get(key)
        if hit is not None:
            self.hits += 1
            return hit
        self.misses += 1
        fn = sub._out if kind == "out" else sub._rhs
        val = np.array(fn(t, x, u), dtype=float).reshape(-1)
        val.flags.writeable = False
        if len(self._values) >= self.size:
            self._values.pop(next(iter(self._values)))
            self._pins = self._pins[-self.size:]
        self._values[key] = val
        self._pins.append((sub, sub._current_params))
        return val


class _Interconnect:
    """An interconnect's right-hand side and outputs from its blocks' memoised evaluations (module docstring)."""

    def __init__(self, sys: ct.InterconnectedSystem, memo: BlockMemo, t: float):
        self.sys, self.memo, self.t = sys, memo, float(t)
        self.subs = list(sys.syslist)
        self.connect = np.asarray(sys.connect_map)
        self.input_map = np.asarray(sys.input_map)
        self.output_map = np.asarray(sys.output_map)
        self.ninputs_all, self.noutputs_all = self.connect.shape
        self.xs, self.us, self.ys = [], [], []
        xi = ui = yi = 0
        for sub in self.subs:
            self.xs.append(slice(xi, xi + sub.nstates))
            self.us.append(slice(ui, ui + sub.ninputs))
            self.ys.append(slice(yi, yi + sub.noutputs))
            xi += sub.nstates
            ui += sub.ninputs
            yi += sub.noutputs
        self.keys = [memo.block_key(sub, t) for sub in self.subs]  # after the parameters are set
        self.nominal_y: np.ndarray | None = None

    def settle(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(ulist, ylist)`` as python-control's ``_compute_static_io`` returns them."""
        ext = np.dot(self.input_map, u)
        y = np.zeros(self.noutputs_all) if self.nominal_y is None else self.nominal_y.copy()
        blocks = list(zip(self.subs, self.keys, self.xs, self.us, self.ys))
        uall = self.connect @ y + ext  # python-control's expression for the blocks' inputs
        for _ in range(len(self.subs) + 1):
            changed = False
            for sub, bkey, xs, us, ys in blocks:
                yb = self.memo.evaluate("out", sub, bkey, self.t, x[xs], uall[us])
                if yb.tobytes() != y[ys].tobytes():
                    y[ys] = yb
                    uall = self.connect @ y + ext
                    changed = True
            if not changed:
                break
        else:
            raise RuntimeError("algebraic loop detected")
        return uall, np.concatenate([y, uall])

    def rhs_out(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ulist, ylist = self.settle(x, u)
        xdot = np.zeros(self.sys.nstates)
        for sub, bkey, xs, us in zip(self.subs, self.keys, self.xs, self.us):
            if sub.nstates != 0:
                xdot[xs] = self.memo.evaluate("rhs", sub, bkey, self.t, x[xs], ulist[us])
        return xdot, self.output_map @ ylist


class _Single:
    """A system that is one block: its own memoised ``_rhs`` and ``_out``."""

    def __init__(self, sys, memo: BlockMemo, t: float):
        self.sys, self.memo, self.t = sys, memo, float(t)
        self.key = memo.block_key(sys, t)  # after the parameters are set

    def rhs_out(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (self.memo.evaluate("rhs", self.sys, self.key, self.t, x, u),
                self.memo.evaluate("out", self.sys, self.key, self.t, x, u))


def forward_difference(sys, x0, u0, *, params: dict, eps: float, t: float = 0.0,
                       memo: BlockMemo | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of ``control.linearize(sys, x0, u0, params=params, eps=eps)`` (module docstring).

    Parameters
    ----------
    sys : control.NonlinearIOSystem or control.InterconnectedSystem
    x0, u0 : array_like
        State and input of the operating point (1-D, the system's sizes).
    params : dict
        Parameter values, pushed into the system as ``control.linearize`` does.
    eps : float
        Forward-difference step.
    t : float
        Time of the evaluation.
    memo : BlockMemo, optional
        Shared memo of block evaluations (a fresh one by default).
    """
    memo = memo if memo is not None else BlockMemo()
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    u0 = np.asarray(u0, dtype=float).reshape(-1)
    if x0.size != sys.nstates or u0.size != sys.ninputs:
        raise ValueError(f"forward_difference: x0 has {x0.size} entries and u0 {u0.size}; the system has "
                         f"{sys.nstates} states and {sys.ninputs} inputs")
    sys._update_params(params)
    ev = _Interconnect(sys, memo, t) if isinstance(sys, ct.InterconnectedSystem) else _Single(sys, memo, t)
    F0, H0 = ev.rhs_out(x0, u0)
    if isinstance(ev, _Interconnect):
        ev.nominal_y = ev.settle(x0, u0)[1][:ev.noutputs_all].copy()
    n, m, p = x0.size, u0.size, H0.size
    A, B = np.zeros((n, n)), np.zeros((n, m))
    C, D = np.zeros((p, n)), np.zeros((p, m))
    for i in range(n):
        dx = np.zeros((n,))
        dx[i] = eps
        f, h = ev.rhs_out(x0 + dx, u0)
        A[:, i] = (f - F0) / eps
        C[:, i] = (h - H0) / eps
    for i in range(m):
        du = np.zeros((m,))
        du[i] = eps
        f, h = ev.rhs_out(x0, u0 + du)
        B[:, i] = (f - F0) / eps
        D[:, i] = (h - H0) / eps
    return A, B, C, D
