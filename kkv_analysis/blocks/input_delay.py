"""A transport delay on the control input: the plant is actuated by ``u(t - tau)``, the observer and the law see ``u(t)``.

In the paper's loop (Ning, Liu, Wang and Luo, 2023) the control ``u`` is a
state of the controller, the integral of ``v`` (62), and the plant (8) is
driven by ``g(u(t))``. With a delay ``tau`` (``hardware.input_delay_s``) the
plant is driven by ``g(u(t - tau))`` while the STDO (46) and the law, which
run in the flight computer, keep reading the command they issued, ``u(t)``:
the loop becomes a delay differential equation. Before the run starts the
actuator holds ``u(0)`` (``u(s) = u(0)`` for ``s < 0``).

A true delay, not a Pade approximation: the integrators keep a history of
``u`` and ``u'`` at the start of every integration segment and after every
accepted step (:class:`InputHistory`), and ``u(t - tau)`` is the cubic
Hermite interpolant of the two entries around ``t - tau``
(:func:`delayed_input_into`). ``u`` is continuous (a state) and ``u'`` is the
controller's own derivative at the entry, so the interpolant is
third-order accurate inside a step; where ``u'`` jumps (the square-wave
breakpoints of a raw reference, which are segment boundaries) the history
holds both one-sided entries at the same time, and the look-up is
right-continuous.

How the delay meets the adaptive step (method of steps): every stage of a
step from ``t`` to ``t + h`` reads ``u`` at ``t + c h - tau`` with ``c`` in
[0, 1]; with ``h <= tau`` these times are at most ``t``, which the history
already holds from accepted steps, so each step stays explicit (no iteration
on a not-yet-known part of ``u``) and a rejected step leaves no trace in the
history. The drivers therefore limit the adaptive step to ``tau``
(``max_step = min(solver.max_step, tau)``), and the fixed-step RK4 needs
``solver.fixed_step <= tau`` (the scenario checks it). The solver's dense
output of the plant is then still exact for the step (the delayed input is a
known function of time within it), so event location is unchanged.

Both engines use these kernels: the python-control plant block reads
``u(t - tau)`` from an :class:`InputHistory` in the loop's run-time
parameters (key :data:`HISTORY_KEY`), the compiled engine from the same
arrays in its pack; they interpolate with the same arithmetic.
"""

from __future__ import annotations

import numpy as np

from .kernel import compiled, kernel

__all__ = ["HISTORY_KEY", "InputHistory", "delayed_input_into", "history_append", "delayed_input"]

#: run-time parameter key of the loop under which the plant block finds the run's :class:`InputHistory` (None: no delay)
HISTORY_KEY = "input_delay_history"


@kernel
def delayed_input_into(s: float, x: np.ndarray, i_u: int, n: int, hist_t: np.ndarray, hist_y: np.ndarray,
                       count: int, out: np.ndarray, i_out: int) -> None:
    """``u(s)`` from the history into ``out[i_out:i_out + n]``.

    ``hist_t[:count]`` are non-decreasing entry times, ``hist_y[k, :n]`` the
    command ``u`` and ``hist_y[k, n:2n]`` its derivative at entry ``k``. A
    time before the first entry is the pre-start hold ``u(hist_t[0])``; a
    time at or after the last entry (by round-off, with a step of exactly
    ``tau``) is the last entry; an empty history (``count = 0``: a look-up
    before the run starts, at ``t = 0``) is the state's own ``x[i_u:i_u+n]``,
    which is ``u(0)``. In between, the cubic Hermite interpolant of the
    entries ``k``, ``k + 1`` with ``hist_t[k] <= s < hist_t[k + 1]``.
    """
    if count == 0:
        for i in range(n):
            out[i_out + i] = x[i_u + i]
        return
    last = count - 1
    if s <= hist_t[0] or s >= hist_t[last]:
        k = 0 if s <= hist_t[0] else last
        for i in range(n):
            out[i_out + i] = hist_y[k, i]
        return
    lo, hi = 0, last  # invariant: hist_t[lo] <= s < hist_t[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if hist_t[mid] <= s:
            lo = mid
        else:
            hi = mid
    h = hist_t[hi] - hist_t[lo]
    th = (s - hist_t[lo]) / h
    th2 = th * th
    th3 = th2 * th
    a0, b0 = 2.0 * th3 - 3.0 * th2 + 1.0, (th3 - 2.0 * th2 + th) * h
    a1, b1 = -2.0 * th3 + 3.0 * th2, (th3 - th2) * h
    for i in range(n):
        out[i_out + i] = a0 * hist_y[lo, i] + b0 * hist_y[lo, n + i] + a1 * hist_y[hi, i] + b1 * hist_y[hi, n + i]


@kernel
def history_append(hist_t: np.ndarray, hist_y: np.ndarray, hist_n: np.ndarray, t: float, x: np.ndarray, i_u: int,
                   f: np.ndarray, n: int) -> None:
    """Append the entry ``(t, u = x[i_u:i_u+n], u' = f[i_u:i_u+n])`` (the caller reserved room:
    :meth:`InputHistory.reserve`)."""
    k = hist_n[0]
    hist_t[k] = t
    for i in range(n):
        hist_y[k, i] = x[i_u + i]
        hist_y[k, n + i] = f[i_u + i]
    hist_n[0] = k + 1


@kernel
def delayed_input(s: float, x: np.ndarray, i_u: int, n: int, hist_t: np.ndarray, hist_y: np.ndarray,
                  count: int) -> np.ndarray:
    """:func:`delayed_input_into` as a new array of ``n`` values."""
    out = np.empty(n)
    delayed_input_into(s, x, i_u, n, hist_t, hist_y, count, out, 0)
    return out


_delayed_input_compiled = compiled(delayed_input)
_history_append_compiled = compiled(history_append)


class InputHistory:
    """The history of ``u`` and ``u'`` a delayed run reads ``u(t - tau)`` from (module docstring).

    Parameters
    ----------
    delay : float
        The transport delay ``tau`` [s], > 0.
    n : int
        The number of commands (3: one per axis).
    capacity : int
        Entries allocated at first; :meth:`reserve` grows the arrays.

    Attributes
    ----------
    t, y, n_entries : ndarray
        The entry times (capacity,), the entries ``[u, u']`` (capacity, 2 n)
        and the one-element count of entries in use (int64, changed in place
        by the compiled :func:`history_append`).
    """

    def __init__(self, delay: float, n: int, capacity: int = 1024):
        if not delay > 0.0:
            raise ValueError(f"InputHistory: delay must be > 0 s; got {delay!r}")
        self.delay = float(delay)
        self.n = int(n)
        self.t = np.zeros(capacity)
        self.y = np.zeros((capacity, 2 * self.n))
        self.n_entries = np.zeros(1, dtype=np.int64)

    @property
    def count(self) -> int:
        return int(self.n_entries[0])

    def reserve(self, extra: int) -> bool:
        """Room for ``extra`` more entries; True when the arrays were reallocated (a pack holding them is stale)."""
        need = self.count + int(extra)
        if need <= self.t.size:
            return False
        cap = max(need, 2 * self.t.size)
        t, y = np.zeros(cap), np.zeros((cap, 2 * self.n))
        t[:self.count], y[:self.count] = self.t[:self.count], self.y[:self.count]
        self.t, self.y = t, y
        return True

    def forget(self, t_now: float) -> None:
        """Drop the entries no later look-up can reach: those before the last one at or before ``t_now - tau``.

        Every later stage time is at least ``t_now``, so it reads ``u`` at
        ``t_now - tau`` or later. Shifts the arrays in place (no reallocation).
        """
        c = self.count
        if c < 2:
            return
        k = int(np.searchsorted(self.t[:c], t_now - self.delay, side="right")) - 1
        if k <= 0:
            return
        self.t[:c - k] = self.t[k:c].copy()
        self.y[:c - k] = self.y[k:c].copy()
        self.n_entries[0] = c - k

    def record(self, t: float, x: np.ndarray, i_u: int, f: np.ndarray) -> None:
        """Append the entry at ``t`` from the loop's state ``x`` and derivative ``f`` (``u`` at ``x[i_u:]``)."""
        self.reserve(1)
        _history_append_compiled(self.t, self.y, self.n_entries, float(t), np.ascontiguousarray(x, dtype=float),
                                 int(i_u), np.ascontiguousarray(f, dtype=float), self.n)

    def value(self, t: float, u_now: np.ndarray) -> np.ndarray:
        """``u(t - tau)``, the command the plant is actuated by at ``t`` (``u_now``: ``u(t)``, used only before
        the first entry is recorded, where it is ``u(0)``)."""
        return _delayed_input_compiled(float(t) - self.delay, np.ascontiguousarray(u_now, dtype=float), 0, self.n,
                                       self.t, self.y, self.count)
