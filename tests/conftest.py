"""Shared fixtures: short scenarios that run in a fraction of a second; the compiled engine warmed once.

The compiled engine compiles for about a minute on its first use with a cold numba cache (a fresh clone, or
after an edit of a kernel). :func:`pytest_collection_finish` warms it once, after collection and before the
first test, so that no test's timing (``--durations``) carries the compile; the terminal shows how long
the warm-up took (a load of the on-disk cache takes well under a second) and whether it compiled. It is
skipped when no collected test module imports the simulation or the engine (nothing can run the engine) and under
``NUMBA_DISABLE_JIT=1`` (nothing to compile), and when ``KKV_ENGINE_WARM_UP=0`` (``benchmarks/mutation.py``
sets it: its selections leave the compiled engine out, and a mutated kernel would otherwise recompile all four
specialisations for every mutant).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kkv_analysis.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]

# what the session's warm-up did: seconds (wall time), compiled_s (numba compile time within it), skipped (why)
ENGINE_WARM_UP: dict = {}
# under pytest-xdist, in the controller: each worker's ENGINE_WARM_UP, by worker id
WORKER_WARM_UPS: dict = {}


def _warm_up_engine() -> dict:
    """Run every compiled method on both compiled integrators for 10 ms, the audit's per-sample loop and every
    method for 10 ms on the interconnect (whose blocks run the kernels compiled).

    Returns what it took.
    """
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
    # the proof audit's per-sample loop of the plant's kernels (about 10 s cold), with the argument types it uses
    from kkv_analysis.blocks.plant import PLANT_INPUT_LAYOUT, PLANT_STATE_LAYOUT
    from kkv_analysis.engine.samples import plant_terms_along

    s = Scenario()
    with engine.COMPILE_NOTICE.collect():
        plant_terms_along(np.zeros(1), np.zeros((1, PLANT_STATE_LAYOUT.size)), np.zeros((1, PLANT_INPUT_LAYOUT.size)),
                          s.plant, s.actuator, s.observer.J, -1.0)
        # the python-control blocks run the same kernels compiled (blocks.kernel.compiled): a 10 ms run of each
        # method on the interconnect compiles (or loads) them
        from kkv_analysis.simulation import simulate

        for name in METHODS:
            short = Scenario(method=name, t_final=0.01)
            simulate(dataclasses.replace(short, solver=dataclasses.replace(short.solver, output_dt=0.01)),
                     engine="interconnect")
    return {"seconds": time.perf_counter() - t0, "compiled_s": sum(engine.COMPILE_NOTICE.compile_s[n0:])}


def _warm_up_line(warm: dict | None = None) -> str:
    warm = ENGINE_WARM_UP if warm is None else warm
    if "skipped" in warm:
        return f"kkv: compiled engine not warmed ({warm['skipped']})"
    if warm.get("compiled_s"):
        return (f"kkv: compiled engine warmed in {warm['seconds']:.1f} s at session start "
                f"(compiled for {warm['compiled_s']:.1f} s: the numba cache was cold)")
    return f"kkv: compiled engine warmed in {warm['seconds']:.2f} s at session start (loaded from numba's cache)"


def _xdist_worker(config: pytest.Config) -> bool:
    return hasattr(config, "workerinput")


def _one_worker_at_a_time(config: pytest.Config):
    """A lock shared by the xdist workers of this run (keyed by its ``testrunuid``); no lock in a plain run."""
    if not _xdist_worker(config):
        return contextlib.nullcontext()
    import tempfile

    from filelock import FileLock

    run_id = config.workerinput["testrunuid"]  # the same in every worker of this run
    return FileLock(str(Path(tempfile.gettempdir()) / f"kkv-engine-warm-up-{run_id}.lock"))


# the modules whose own work (not a wait on the quick overview) took longest in a measured run of the default
# suite (``--durations=0`` summed per module), longest first: started early, so that short modules fill the end of
# the run on both workers (see :func:`pytest_collection_modifyitems`); a module missing here is only started later
LONG_MODULES = ("test_margins_study", "test_examples", "test_worst_case", "test_monte_carlo_report",
                "test_reader_text", "test_audit_lemmas", "test_study_cli", "test_audit_study",
                "test_robust_stability_study", "test_comparison_report")


def _module_name(item) -> str:
    module = getattr(item, "module", None)
    return module.__name__.rpartition(".")[2] if module is not None else ""


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list) -> None:
    """Order the test modules for two workers, each module kept whole and in its own order.

    First the modules that ask for :func:`overview_quick_run` themselves, then :data:`LONG_MODULES`, then the
    modules that read the overview's folder through :func:`quick_study_run`, then every other module, most tests
    first (pytest-xdist's own order, which ``--no-loadscope-reorder`` in pyproject's addopts turns off so that
    this one holds).

    Why: the quick overview (every repository quick study, once per test run) is the longest single piece of
    the run. Under ``--dist loadfile`` xdist hands out whole modules in this order; started first, the overview
    runs in one worker while the other works through the long modules, and the modules that read its folder find
    it done instead of waiting idle on its lock (86 s of one worker in a run where a module reading the overview
    was handed out before the overview was done); the short modules last fill both workers to the end. The order
    changes no outcome: the modules are independent of one another.
    """
    overview = {_module_name(i) for i in items if "overview_quick_run" in getattr(i, "fixturenames", ())
                and "quick_study_run" not in getattr(i, "fixturenames", ())}
    readers = {_module_name(i) for i in items if "quick_study_run" in getattr(i, "fixturenames", ())} - overview
    counts: dict[str, int] = {}
    for item in items:
        counts[_module_name(item)] = counts.get(_module_name(item), 0) + 1

    def rank(item) -> tuple:
        name = _module_name(item)
        if name in overview:
            return (0, 0)
        if name in LONG_MODULES:
            return (1, LONG_MODULES.index(name))
        if name in readers:
            return (2, 0)
        return (3, -counts[name])

    items.sort(key=rank)  # stable: a module's own order is kept, and modules of equal rank stay in collection order


def pytest_collection_finish(session: pytest.Session) -> None:
    """Warm the compiled engine once, before the first test, if a collected module can run it.

    Under pytest-xdist each worker warms its own process, one at a time behind a file lock: the first
    compiles and writes numba's cache, the others then load it (about a second) instead of compiling the same
    code at once and racing on the cache's files.
    """
    if ENGINE_WARM_UP or session.config.option.collectonly or not session.items:
        return
    if "kkv_analysis.simulation" not in sys.modules and "kkv_analysis.engine" not in sys.modules:
        ENGINE_WARM_UP["skipped"] = "no collected test imports the simulation or the engine"
    else:
        with _one_worker_at_a_time(session.config):
            ENGINE_WARM_UP.update(_warm_up_engine())
    if _xdist_worker(session.config):  # the controller prints it (below)
        session.config.workeroutput["kkv_engine_warm_up"] = dict(ENGINE_WARM_UP)
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(_warm_up_line())


def pytest_testnodedown(node, error) -> None:
    """The xdist controller: keep each worker's warm-up for the summary (a worker's own lines are not shown)."""
    warm = getattr(node, "workeroutput", {}).get("kkv_engine_warm_up")
    if warm:
        WORKER_WARM_UPS[node.gateway.id] = warm


def pytest_terminal_summary(terminalreporter) -> None:
    if ENGINE_WARM_UP:
        terminalreporter.write_line(_warm_up_line())
    for worker, warm in sorted(WORKER_WARM_UPS.items()):
        terminalreporter.write_line(f"[{worker}] {_warm_up_line(warm)}")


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


def _kkv_run_quick(study: str, out: Path) -> str:
    """``kkv run studies/<study>.toml --quick --output out``, which must succeed: what it printed on stderr."""
    import contextlib
    import io

    from kkv_analysis.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["run", str(REPO / "studies" / f"{study}.toml"), "--quick", "--output", str(out)])
    assert code == 0, err.getvalue()[-3000:]
    return err.getvalue()


def _shared_by_this_run(tmp_path_factory: pytest.TempPathFactory, config: pytest.Config) -> Path:
    """A folder shared by every process of this test run: the xdist workers' common base temporary folder (each
    worker's own base folder is a child of it), or the base folder of a plain run."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if _xdist_worker(config) else base


@pytest.fixture(scope="session")
def overview_quick_run(tmp_path_factory, request) -> Path:
    """One ``kkv run studies/overview.toml --quick`` per test run: the folder holding every quick study's files.

    The first process of the run to ask for it runs the overview (every repository quick study) behind a file
    lock; any other pytest-xdist worker waits for the lock and reads the same folder, so the quick studies run
    once per test run, not once per test module or worker. No test may write into the folder (copy what a test
    changes). The run's stderr (every study's progress lines) is kept beside it
    (:func:`overview_quick_stderr`).
    """
    from filelock import FileLock

    shared = _shared_by_this_run(tmp_path_factory, request.config)
    out = shared / "overview-quick"
    done = shared / "overview-quick.done"
    with FileLock(str(shared / "overview-quick.lock")):
        if not done.is_file():
            if out.exists():  # a run that failed in another process: start again
                import shutil

                shutil.rmtree(out)
            out.mkdir()
            (shared / "overview-quick-stderr.log").write_text(_kkv_run_quick("overview", out))
            done.write_text("ok")
    return out


@pytest.fixture(scope="session")
def overview_quick_stderr(overview_quick_run) -> str:
    """What the session's quick overview run printed on stderr (every study's progress and summary lines)."""
    return (overview_quick_run.parent / "overview-quick-stderr.log").read_text()


def _session_makes_the_overview(session: pytest.Session) -> bool:
    """Whether a collected test of this run asks for :func:`overview_quick_run` itself (not through
    :func:`quick_study_run`): then the quick overview runs in this test run anyway."""
    return any("overview_quick_run" in getattr(item, "fixturenames", ())
               and "quick_study_run" not in getattr(item, "fixturenames", ()) for item in session.items)


@pytest.fixture(scope="session")
def quick_study_run(request, tmp_path_factory):
    """``files(name)``: the folder holding ``kkv run studies/<name>.toml --quick``'s files, and that run's stderr.

    When this test run makes the quick overview anyway (tests/test_repository_studies.py is collected), the
    files are the overview's (one run of each quick study per test run); otherwise (a module run on its own)
    the study alone runs once per session, into a folder of its own. No test may write into the folder.
    """
    made: dict[str, tuple[Path, str]] = {}

    def files(name: str) -> tuple[Path, str]:
        if _session_makes_the_overview(request.session):
            return request.getfixturevalue("overview_quick_run"), request.getfixturevalue("overview_quick_stderr")
        if name not in made:
            out = tmp_path_factory.mktemp(f"{name}-quick")
            made[name] = (out, _kkv_run_quick(name, out))
        return made[name]

    return files


@pytest.fixture(scope="module")
def mc():
    """The shipped Monte Carlo study (``studies/monte_carlo.toml``) loaded: its base scenario and its box, which
    the uncertain-model tests build their families from."""
    import tomllib

    from kkv_analysis.studies.monte_carlo.study import load

    raw = (REPO / "studies" / "monte_carlo.toml").read_bytes()
    return load(tomllib.loads(raw.decode()), "monte_carlo.toml", raw)
