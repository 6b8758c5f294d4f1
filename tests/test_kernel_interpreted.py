"""The blocks' kernels run as Python inside ``kernel.interpreted()``: the initial state of a run compiles nothing.

A run's consistent initial state evaluates the law three times and the reference once; on a cold numba
cache compiling them took most of a first run's wait, so :func:`kkv_analysis.closed_loop.initial_state`
evaluates them interpreted. These tests hold the switch to its contract: inside the context the compiled
dispatcher is not called, outside it is; numpy's error model is kept (a division by zero gives inf, no
warning, and a Python ``ZeroDivisionError`` falls back on the compiled kernel); and the interpreted initial
state is the compiled one to round-off.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from kkv_analysis.blocks import controller, reference
from kkv_analysis.blocks.kernel import compiled, interpreted
from kkv_analysis.closed_loop import _initial_state, build_closed_loop, initial_state
from kkv_analysis.scenario import Scenario


def _ratio(a, b):
    return a / b


class _Refused:
    """A stand-in dispatcher that fails the test when called."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __call__(self, *args):
        raise AssertionError(f"{self.name}: the compiled kernel was called inside interpreted()")


def test_inside_the_context_the_python_function_runs_and_outside_the_dispatcher(monkeypatch):
    fn = compiled(_ratio)
    calls = []
    monkeypatch.setattr(fn, "dispatcher", lambda *a: calls.append(a) or -1.0)
    with interpreted():
        assert fn(3.0, 4.0) == 0.75  # the Python function: 3/4
    assert calls == []
    assert fn(3.0, 4.0) == -1.0  # outside: the (stand-in) dispatcher
    assert calls == [(3.0, 4.0)]


def test_the_error_model_is_numpys_inside_the_context():
    fn = compiled(_ratio)
    before = np.geterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning would fail here
        with interpreted():
            # numpy floats: inf, as compiled with error_model="numpy", and no warning
            assert fn(np.float64(1.0), np.float64(0.0)) == np.inf
            # Python floats raise ZeroDivisionError in Python: the compiled kernel answers instead (inf)
            assert fn(1.0, 0.0) == np.inf
    assert fn.dispatcher.signatures  # the fallback compiled it
    assert np.geterr() == before  # numpy's error handling is restored after the context


def test_the_context_nests_and_restores_the_mode(monkeypatch):
    fn = compiled(_ratio)
    monkeypatch.setattr(fn, "dispatcher", lambda *a: "compiled")
    with interpreted():
        with interpreted():
            assert fn(1.0, 2.0) == 0.5
        assert fn(1.0, 2.0) == 0.5  # still inside the outer context
    assert fn(1.0, 2.0) == "compiled"


@pytest.mark.parametrize("method", ["proposed", "dobc"])
def test_initial_state_calls_no_compiled_kernel_and_equals_the_compiled_one(monkeypatch, method):
    s = Scenario(method=method)
    loop = build_closed_loop(s)
    want = _initial_state(loop, s, None)  # outside interpreted(): the compiled kernels
    monkeypatch.setattr(controller._controller_kernel_compiled, "dispatcher", _Refused("controller_kernel"))
    monkeypatch.setattr(reference._reference_signals_compiled, "dispatcher", _Refused("reference_signals"))
    from kkv_analysis.blocks import dobc

    monkeypatch.setattr(dobc._dobc_kernel_compiled, "dispatcher", _Refused("dobc_kernel"))
    got = initial_state(loop, s)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)
