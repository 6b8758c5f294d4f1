"""The compiled engine says so on the console when numba compiles it (first use), and a warm process is quiet.

The listener is tested on small functions compiled here (a fraction of a second); the end-to-end check
(a fresh process on an empty numba cache prints the notice and its time, a second one on the same cache
prints nothing) costs a full compile of the engine and is marked slow.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import pytest
from numba.core import event

from kkv_analysis.engine import notice

pytestmark = pytest.mark.skipif(numba.config.DISABLE_JIT, reason="nothing is compiled with NUMBA_DISABLE_JIT")

RUN = (
    "from kkv_analysis.scenario import Scenario\n"
    "from kkv_analysis.simulation import simulate\n"
    "r = simulate(Scenario(t_final=0.05), engine='compiled')\n"
    "print('t_end', r.t[-1])\n"
)


def _listener(functions):
    lines: list[str] = []
    listener = notice.CompileNotice(wanted=lambda d: d in functions, write=lines.append)
    return listener, lines


def _fresh_functions():
    @numba.njit(cache=False)
    def inner(x):
        return 2.0 * x

    @numba.njit(cache=False)
    def outer(x):
        return inner(x) + 1.0

    @numba.njit(cache=False)
    def other(x):
        return x - 1.0

    return inner, outer, other


def test_a_compilation_is_announced_once_with_its_time():
    inner, outer, other = _fresh_functions()
    listener, lines = _listener({inner, outer})
    with event.install_listener("numba:compile", listener):
        assert outer(1.0) == 3.0  # compiles outer, and inner inside it: one notice
        assert outer(2.0) == 5.0  # compiled already: nothing
        assert other(1.0) == 0.0  # not one of the wanted functions: nothing
    assert len(lines) == 2, lines
    assert lines[0].startswith(notice.PREFIX + " (outer; first use")
    assert "not cached on disk" in lines[0]  # cache=False
    assert lines[1].startswith("kkv: compiled the simulation engine in ")
    assert len(listener.compile_s) == 1 and listener.compile_s[0] > 0.0
    assert lines[1] == f"kkv: compiled the simulation engine in {listener.compile_s[0]:.1f} s"


def test_entry_points_compiled_in_one_call_are_one_notice():
    inner, outer, other = _fresh_functions()
    listener, lines = _listener({inner, outer, other})
    with event.install_listener("numba:compile", listener):
        with listener.collect():
            outer(1.0)
            other(1.0)  # a second entry point of the same call: no second start line
        with listener.collect():
            outer(1.0)  # all compiled: the call says nothing
    assert [line.split(" (")[0] for line in lines[:1]] == [notice.PREFIX]
    assert len(lines) == 2, lines
    assert len(listener.compile_s) == 1
    assert lines[1] == f"kkv: compiled the simulation engine in {listener.compile_s[0]:.1f} s"


def test_a_failed_compilation_leaves_the_listener_ready_for_the_next():
    @numba.njit(cache=False)
    def bad(x):
        return x.no_such_attribute

    inner, outer, other = _fresh_functions()
    listener, lines = _listener({bad, other})
    with event.install_listener("numba:compile", listener):
        with pytest.raises(numba.core.errors.TypingError):
            bad(1.0)
        assert len(lines) == 1 and not listener.compile_s  # a start line, no "compiled in" for a failure
        other(1.0)
    assert len(lines) == 3 and lines[1].startswith(notice.PREFIX + " (other;") and len(listener.compile_s) == 1


def test_the_engine_registers_one_listener():
    from kkv_analysis import engine

    assert notice.install() is engine.COMPILE_NOTICE


def test_the_session_warm_up_ran_before_the_tests(engine_warm_up):
    """conftest warms the engine after collection: this module imports the engine, so it ran (unless the
    warm-up was turned off on purpose: NUMBA_DISABLE_JIT=1 or KKV_ENGINE_WARM_UP=0, as the mutation tool does)."""
    if engine_warm_up.get("skipped") in ("NUMBA_DISABLE_JIT is set", "KKV_ENGINE_WARM_UP=0"):
        pytest.skip(f"warm-up turned off: {engine_warm_up['skipped']}")
    assert "skipped" not in engine_warm_up, engine_warm_up
    assert engine_warm_up["seconds"] > 0.0


def _run(env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True, env=env, timeout=900)


def test_a_warm_process_says_nothing(engine_warm_up):
    """The session warm-up left numba's cache warm: a new process loads it and prints no notice."""
    env = dict(os.environ)
    res = _run(env)
    assert res.returncode == 0, res.stderr
    assert "t_end 0.05" in res.stdout
    assert notice.PREFIX not in res.stderr, res.stderr


@pytest.mark.slow
def test_a_cold_cache_is_announced_and_timed_then_a_second_process_is_quiet(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    cold = _run(env)
    assert cold.returncode == 0, cold.stderr
    lines = [line for line in cold.stderr.splitlines() if line.startswith("kkv: compil")]
    assert len(lines) == 2, cold.stderr  # one notice for the whole first run, then its time
    assert lines[0].startswith(notice.PREFIX) and str(tmp_path / "numba-cache") in lines[0]
    seconds = float(lines[1].removeprefix("kkv: compiled the simulation engine in ").removesuffix(" s"))
    assert seconds > 1.0  # a real compile, not a cache load
    warm = _run(env)
    assert warm.returncode == 0, warm.stderr
    assert "kkv: compil" not in warm.stderr, warm.stderr


def test_the_notice_names_what_is_compiled_in_a_users_words():
    """The engine's compiled functions are named by what they are, never by their internal function name;
    a function outside the package (a user's own kernel) keeps its own name."""
    from kkv_analysis.engine import fused, samples, stepper

    assert notice.what_is_compiled(stepper.rk45_segment) == "the adaptive RK45 integrator"
    assert notice.what_is_compiled(stepper.rk45_start) == "the adaptive RK45 integrator"
    assert notice.what_is_compiled(stepper.rk4_segment) == "the fixed-step RK4 integrator"
    assert notice.what_is_compiled(stepper._rms) == "the integrator"
    assert notice.what_is_compiled(samples._terms) == "the proof audit's per-sample plant terms"
    assert notice.what_is_compiled(fused.actuator_slopes).startswith("the closed loop's equations")
    # the python-control blocks' kernels, by their block (kkv_analysis.blocks.kernel.compiled)
    from kkv_analysis.blocks import actuator, controller, reference

    assert notice.what_is_compiled(controller._controller_kernel_compiled.dispatcher) == (
        "the proposed control law, as a block of the python-control interconnect")
    assert notice.what_is_compiled(reference._reference_signals_compiled.dispatcher).startswith("the reference,")
    assert notice.what_is_compiled(actuator._g_slope_compiled.dispatcher).startswith("the actuator map,")
    inner, outer, other = _fresh_functions()
    assert notice.what_is_compiled(outer) == "outer"
