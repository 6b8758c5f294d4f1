"""Shared fixtures: short scenarios that run in a fraction of a second; the compiled engine warmed once.

The compiled engine compiles for about 30 s on its first use with a cold numba cache (a fresh clone, or
after an edit of a kernel). :func:`pytest_collection_finish` warms it once, after collection and before the
first test, so that no test's timing (``--durations``) carries the compile; the terminal shows how long
the warm-up took (a load of the on-disk cache takes well under a second) and whether it compiled. It is
skipped when no collected test module imports the simulation or the engine (nothing can run the engine) and under
``NUMBA_DISABLE_JIT=1`` (nothing to compile), and when ``KKV_ENGINE_WARM_UP=0`` (``benchmarks/mutation.py``
sets it: its selections leave the compiled engine out, and a mutated kernel would otherwise recompile all four
specialisations for every mutant).
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

import pytest

from kkv_analysis.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]

# what the session's warm-up did: seconds (wall time), compiled_s (numba compile time within it), skipped (why)
ENGINE_WARM_UP: dict = {}


def _warm_up_engine() -> dict:
    """Run every compiled method on both compiled integrators for 10 ms; returns what it took."""
    import numba

    if numba.config.DISABLE_JIT:
        return {"skipped": "NUMBA_DISABLE_JIT is set"}
    if os.environ.get("KKV_ENGINE_WARM_UP") == "0":
        return {"skipped": "KKV_ENGINE_WARM_UP=0"}
    from kkv_analysis import engine
    from kkv_analysis.methods import METHODS

    n0 = len(engine.COMPILE_NOTICE.compile_s)
    t0 = time.perf_counter()
    for name, method in METHODS.items():
        if method.kernel is not None:
            engine.warm_up(Scenario(method=name), solvers=engine.COMPILED_METHODS)
    return {"seconds": time.perf_counter() - t0, "compiled_s": sum(engine.COMPILE_NOTICE.compile_s[n0:])}


def _warm_up_line() -> str:
    if "skipped" in ENGINE_WARM_UP:
        return f"kkv: compiled engine not warmed ({ENGINE_WARM_UP['skipped']})"
    if ENGINE_WARM_UP.get("compiled_s"):
        return (f"kkv: compiled engine warmed in {ENGINE_WARM_UP['seconds']:.1f} s at session start "
                f"(compiled for {ENGINE_WARM_UP['compiled_s']:.1f} s: the numba cache was cold)")
    return f"kkv: compiled engine warmed in {ENGINE_WARM_UP['seconds']:.2f} s at session start (loaded from numba's cache)"


def pytest_collection_finish(session: pytest.Session) -> None:
    """Warm the compiled engine once, before the first test, if a collected module can run it."""
    if ENGINE_WARM_UP or session.config.option.collectonly or not session.items:
        return
    if "kkv_analysis.simulation" not in sys.modules and "kkv_analysis.engine" not in sys.modules:
        ENGINE_WARM_UP["skipped"] = "no collected test imports the simulation or the engine"
    else:
        ENGINE_WARM_UP.update(_warm_up_engine())
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(_warm_up_line())


def pytest_terminal_summary(terminalreporter) -> None:
    if ENGINE_WARM_UP:
        terminalreporter.write_line(_warm_up_line())


@pytest.fixture(scope="session")
def engine_warm_up() -> dict:
    """What the session's warm-up of the compiled engine did (see the module docstring)."""
    return dict(ENGINE_WARM_UP)


@pytest.fixture
def short_scenario() -> Scenario:
    """The default (C1-like) scenario over 0.5 s."""
    s = Scenario(t_final=0.5)
    return dataclasses.replace(s, solver=dataclasses.replace(s.solver, output_dt=0.01))


@pytest.fixture
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def overview_quick_run(tmp_path_factory) -> Path:
    """One ``kkv run studies/overview.toml --quick`` for the session: the folder holding every quick study's files.

    Shared by the determinism test (its first run) and the repository studies' quick smoke tests, which only
    read the files: each quick study then runs once for them all instead of once per test (about 75 s for
    the margins study alone on this 2-core machine).
    """
    from kkv_analysis.cli import main

    out = tmp_path_factory.mktemp("overview-quick")
    assert main(["run", str(REPO / "studies" / "overview.toml"), "--quick", "--output", str(out)]) == 0
    return out
