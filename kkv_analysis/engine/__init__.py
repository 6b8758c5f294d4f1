"""The compiled simulation engine: one fused right-hand side, numba-compiled.

``simulate(scenario, engine="compiled")`` runs here. The right-hand side is
composed from the blocks' own kernels (:mod:`.fused`), integrated by a
compiled replica of scipy's RK45 or by fixed-step RK4 (:mod:`.stepper`),
and driven by :mod:`.driver` with the reference path's diagnoses;
:func:`simulate_batch` (:mod:`.batch`) runs many scenarios in one call (a
Monte Carlo chunk), each exactly as ``simulate`` runs it. The
python-control interconnect stays the reference model; the two are held
together by ``tests/test_engine.py``.

Compilation happens once per specialisation (control method and integrator;
its measured time is in ``benchmarks/RESULTS.md``); the machine code is cached on disk
(:mod:`.cache` keeps that cache in step with the kernel sources), so later
processes start in well under a second. When numba does compile, a line on
stderr says so and another gives the time it took (:mod:`.notice`).
"""

from numba.core.registry import CPUDispatcher

from . import fused, notice, samples, stepper
from .cache import invalidate_stale
from .batch import simulate_batch
from .driver import COMPILED_METHODS, simulate_compiled

__all__ = ["simulate_compiled", "simulate_batch", "COMPILED_METHODS", "DISPATCHERS", "is_cached", "warm_up", "COMPILE_NOTICE"]

DISPATCHERS = [
    obj for mod in (fused, stepper, samples) for obj in vars(mod).values() if isinstance(obj, CPUDispatcher)
]
invalidate_stale(DISPATCHERS)
COMPILE_NOTICE = notice.install()  # a line on stderr whenever numba compiles the engine (a cold cache)


def is_cached() -> bool:
    """Whether numba's on-disk cache holds the engine's integrator (a new process then starts fast)."""
    from pathlib import Path

    try:
        return Path(stepper.rk45_segment._cache._cache_file._index_path).is_file()
    except AttributeError:  # a numba without this cache layout: assume not cached
        return False


def warm_up(scenario, solvers: tuple[str, ...] = ("RK45",)) -> float:
    """Compile (or load) the engine by a 10 ms run of ``scenario`` per solver; returns the wall time [s].

    Studies that start worker processes call this first, so that the workers
    load the cache written here instead of each compiling for about a minute.

    Parameters
    ----------
    scenario : Scenario
        The run to shorten (its control method chooses the kernels compiled).
    solvers : tuple of str
        The integrators to compile, each one of :data:`COMPILED_METHODS` (default: RK45 only).
    """
    import dataclasses
    import time

    from ..errors import ParameterError

    bad = [m for m in solvers if m not in COMPILED_METHODS]
    if bad or not solvers:
        raise ParameterError(f"warm_up: solvers must be a non-empty tuple of {COMPILED_METHODS}; got {solvers!r}")
    t0 = time.perf_counter()
    with COMPILE_NOTICE.collect():
        for method in solvers:
            short = dataclasses.replace(
                scenario, t_final=0.01, solver=dataclasses.replace(scenario.solver, output_dt=0.01, method=method)
            )
            simulate_compiled(short)
    return time.perf_counter() - t0
