"""Say so on the console when numba compiles the engine (its first use with a cold cache: about a minute).

In a fresh checkout (or after an edit of the kernels, see :mod:`.cache`) the
first compiled run compiles the engine for about a minute, and without a word
this is charged to whichever run, test or study came first. A numba event
listener, registered once when :mod:`kkv_analysis.engine` is imported, writes
one line on stderr when numba starts compiling one of the package's functions
and one with the wall time when that compilation is over::

    kkv: compiling the simulation engine (the adaptive RK45 integrator; first use, up to about a minute; cached in ...)
    kkv: compiled the simulation engine in <seconds> s

The line names what is compiled in a user's words (:func:`what_is_compiled`: the integrator, the closed
loop's equations, the proof audit's per-sample plant terms), never by an internal function name.

numba raises its ``numba:compile`` event only on a cache miss (a function
loaded from the on-disk cache raises none), so a warm process says nothing;
nested compilations (the segment function compiles the kernels it calls) are
one notice, and so are the entry points one engine call compiles in turn
(:meth:`CompileNotice.collect`, used by ``simulate`` and ``warm_up``). Lines
go through ``tqdm.write``, which keeps an open progress bar intact.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable

from numba.core import event

__all__ = ["CompileNotice", "install", "PREFIX", "what_is_compiled"]

PREFIX = "kkv: compiling the simulation engine"
_PACKAGE = "kkv_analysis."

#: What a compiled function of the engine is, in a user's words: by the engine module it is defined in
#: (``kkv_analysis.engine.<key>``), refined by the integrator's entry points (a name not listed falls back on
#: its module's words).
_MODULE_WORDS = {
    "stepper": "the integrator",
    "fused": "the closed loop's equations (plant, observer, controller, reference)",
    "samples": "the proof audit's per-sample plant terms",
    "batch": "the Monte Carlo batch of runs",
}
_NAME_WORDS = {
    ("stepper", "rk4"): "the fixed-step RK4 integrator",
    ("stepper", "rk45"): "the adaptive RK45 integrator",
}


#: The python-control blocks' kernels (``kkv_analysis.blocks.<key>``, compiled for the interconnect and the
#: run's stop checks, :func:`kkv_analysis.blocks.kernel.compiled`), by the block they belong to.
_BLOCK_WORDS = {
    "actuator": "the actuator map",
    "controller": "the proposed control law",
    "dobc": "the DOBC baseline's law",
    "ndo": "the DOBC baseline's observer",
    "observer": "the disturbance observer",
    "plant": "the plant",
    "reference": "the reference",
}


def what_is_compiled(dispatcher) -> str:
    """The words the notice uses for what ``dispatcher`` compiles (see :data:`_MODULE_WORDS`).

    A function outside the engine's and the blocks' tables (e.g. a user's own block kernel) is named by its
    own name.
    """
    func = getattr(dispatcher, "py_func", None)
    module = getattr(func, "__module__", "") or ""
    name = getattr(func, "__name__", "?")
    package, _, short = module.rpartition(".")
    if package == _PACKAGE + "blocks" and short in _BLOCK_WORDS:
        return f"{_BLOCK_WORDS[short]}, as a block of the python-control interconnect"
    if package != __name__.rpartition(".")[0]:  # not a module of kkv_analysis.engine
        return name
    return _NAME_WORDS.get((short, name.split("_")[0])) or _MODULE_WORDS.get(short) or name


def _ours(dispatcher) -> bool:
    """Whether ``dispatcher`` compiles a function of this package (numba compiles others too)."""
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
    return module.startswith(_PACKAGE)


def _write_stderr(text: str) -> None:
    """One line on the stderr of the moment (above any open tqdm bar)."""
    stream = sys.stderr
    try:
        from tqdm import tqdm

        tqdm.write(text, file=stream)
    except ImportError:  # pragma: no cover - tqdm is a dependency
        stream.write(text + "\n")
    stream.flush()


class CompileNotice(event.Listener):
    """A numba ``numba:compile`` listener: a line when a compilation starts, one with its time when it ends.

    Inside :meth:`collect` (one engine call, which compiles several entry points one after the other) the
    compilations are one notice: the start line at the first, the total time when the call is over.

    Parameters
    ----------
    wanted : callable, optional
        ``wanted(dispatcher) -> bool``: the compilations to announce (default: functions of ``kkv_analysis``).
    write : callable, optional
        ``write(line)``; default: a line on ``sys.stderr`` (looked up when writing).

    Attributes
    ----------
    compile_s : list of float
        The wall time [s] of every announced compilation (one per :meth:`collect` or lone compilation).
    """

    def __init__(self, wanted: Callable[[object], bool] | None = None,
                 write: Callable[[str], None] | None = None) -> None:
        self._wanted = wanted if wanted is not None else _ours
        self._write = write if write is not None else _write_stderr
        self._depth = 0  # nesting of compilations (numba compiles one at a time, under its global lock)
        self._t0 = 0.0
        self._local = threading.local()  # per thread: depth of collect(), compile time and lines in it
        self._spent = threading.local()  # per thread: every compilation's seconds, summed (compile_clock)
        self.compile_s: list[float] = []

    def compile_clock(self) -> float:
        """The seconds this thread has spent compiling the package's functions so far (a running total).

        A run's wall-clock budget leaves them out (:class:`kkv_analysis.stops.RunClock`): on a cold cache the
        first run compiles the engine for about a minute, which says nothing about the run.
        """
        return getattr(self._spent, "total", 0.0)

    def _group(self):
        g = self._local
        if not hasattr(g, "depth"):
            g.depth, g.seconds, g.announced = 0, 0.0, False
        return g

    def _dispatcher(self, ev):
        data = ev.data if isinstance(ev.data, dict) else {}
        d = data.get("dispatcher")
        return d if d is not None and self._wanted(d) else None

    def on_start(self, ev) -> None:
        d = self._dispatcher(ev)
        if d is None:
            return
        self._depth += 1
        if self._depth != 1:
            return
        self._t0 = time.perf_counter()
        g = self._group()
        if g.depth and g.announced:
            return
        g.announced = bool(g.depth)
        name = what_is_compiled(d)
        where = getattr(getattr(d, "_cache", None), "_cache_path", None)
        cached = f"cached in {where} for later runs" if where else "not cached on disk"
        self._write(f"{PREFIX} ({name}; first use, up to about a minute; {cached})")

    def on_end(self, ev) -> None:
        if self._dispatcher(ev) is None:
            return
        self._depth -= 1
        if self._depth != 0:
            return
        elapsed = time.perf_counter() - self._t0
        self._spent.total = self.compile_clock() + elapsed  # failed compilations took the time too
        g = self._group()
        if g.depth:
            g.seconds += elapsed
            return
        # numba 0.68's Event.is_failed is inverted (True when there was no exception): read the details
        if getattr(ev, "_exc_details", None) is not None:
            return  # the exception (or numba's retry with literal arguments) follows
        self._finished(elapsed)

    def _finished(self, seconds: float) -> None:
        self.compile_s.append(seconds)
        self._write(f"kkv: compiled the simulation engine in {seconds:.1f} s")

    @contextlib.contextmanager
    def collect(self):
        """Within this context, the compilations of this thread are announced as one (see the class)."""
        g = self._group()
        if g.depth == 0:
            g.seconds, g.announced = 0.0, False
        g.depth += 1
        try:
            yield self
        finally:
            g.depth -= 1
            if g.depth == 0 and g.announced:
                self._finished(g.seconds)


_INSTALLED: list[CompileNotice] = []


def install() -> CompileNotice:
    """Register the process-wide :class:`CompileNotice` (once; later calls return the same listener)."""
    if not _INSTALLED:
        listener = CompileNotice()
        event.register("numba:compile", listener)
        _INSTALLED.append(listener)
    return _INSTALLED[0]
