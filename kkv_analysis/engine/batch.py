"""Many runs in one call: :func:`simulate_batch`, the compiled engine's entry point for a Monte Carlo chunk.

Each scenario of the batch runs exactly as ``simulate(scenario,
engine="compiled")`` runs it -- the same checks, the same consistent initial
state, the same pre-flight verdict, the same integration
(:func:`~.driver.integrate`) and the same diagnoses -- so every number of its
result is the one ``simulate`` gives. What a batch saves is the work around
the integrator that one run at a time repeats:

* the loop of each structure is looked up, and checked against the declared
  layouts, once per batch;
* the initial state is computed once per run (``simulate`` computes it for
  the pre-flight check and again for the run);
* the pre-flight check is made as ``simulate`` makes it, on the compiled
  right-hand side first (:func:`~.driver.preflight_verdict`);
* with ``signals``, only the named outputs are evaluated and kept: a caller
  that reads the attitude, the command and the band (the Monte Carlo
  metrics) gets them from the states and the reference block alone
  (:func:`~.fused.state_reference_outputs`), skipping the observer and the
  law at every output sample.

A scenario that fails (a ``ParameterError`` such as no consistent ``u(0)``,
or any other exception) does not stop the batch: its place in the returned
list holds the exception, with its traceback.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from ..closed_loop import ClosedLoop, initial_state, structure_of
from ..errors import SimulationTypeError
from ..methods import method_of
from ..parameters import shown
from ..runs import SimulationResult
from ..scenario import Scenario
from ..stops import Diagnosis
from .driver import PREFLIGHT_FACTOR, _check_layout, check_compiled, integrate, loop_for, preflight_verdict
from .fused import STATE_REFERENCE_OUTPUTS, closed_loop_outputs, state_reference_outputs
from .notice import install
from .packing import pack_scenario

__all__ = ["simulate_batch", "PREFLIGHT_FACTOR", "output_columns"]


def output_columns(loop: ClosedLoop, signals: Sequence[str]) -> list[int]:
    """The columns of ``loop``'s outputs named by ``signals`` (``"xi"``, ``"xi[1]"``, ...), in output order.

    Raises
    ------
    KeyError
        A name that is neither an output nor the base name of one (the message lists the signals).
    """
    names = loop.output_names
    cols: set[int] = set()
    for name in signals:
        found = [i for i, n in enumerate(names) if n == name or n.startswith(name + "[")]
        if not found:
            raise KeyError(f"no signal named {name!r}; signals: {sorted({n.split('[')[0] for n in names})}")
        cols.update(found)
    return sorted(cols)


def simulate_batch(scenarios: Sequence[Scenario], *, signals: Sequence[str] | None = None
                   ) -> list[SimulationResult | Exception]:
    """Run every scenario on the compiled engine; one result (or the exception it raised) each, in order.

    Parameters
    ----------
    scenarios : sequence of Scenario
        Any mix of structures and methods with a compiled kernel.
    signals : sequence of str, optional
        Output signals to evaluate and keep (base names such as ``"xi"`` or
        elements such as ``"xi[0]"``); default: every output, as
        ``simulate``. A result with ``signals`` has only those outputs
        (``output_names`` and the columns of ``outputs``, in the loop's
        output order); its states, times, diagnosis and counts are complete.

    Returns
    -------
    list
        Per scenario, the :class:`~kkv_analysis.runs.SimulationResult`
        ``simulate(scenario, engine="compiled")`` returns (restricted to
        ``signals``), or the exception raised for it (e.g. the
        ``ParameterError`` of a scenario with no consistent ``u(0)``).

    Raises
    ------
    SimulationTypeError
        An item is not a :class:`~kkv_analysis.scenario.Scenario` (checked before any run).
    """
    for k, s in enumerate(scenarios):
        if not isinstance(s, Scenario):
            raise SimulationTypeError(
                f"simulate_batch: scenarios[{k}] must be a kkv_analysis.scenario.Scenario; got {shown(s)} of type "
                f"{type(s).__name__}"
            )
    notice = install()
    checked: dict[tuple, list[int] | None] = {}  # structure -> the columns of ``signals`` (None: every output)
    out: list[SimulationResult | Exception] = []
    with notice.collect():  # a first-use compilation is one notice on stderr, with its time
        for scenario in scenarios:
            try:
                out.append(_one(scenario, signals, checked))
            except Exception as exc:  # noqa: BLE001 -- one scenario's failure is its result, not the batch's
                out.append(exc)
    return out


def _one(scenario: Scenario, signals: Sequence[str] | None, checked: dict) -> SimulationResult:
    """One run, in ``simulate``'s order: the pre-flight verdict first, then the engine's own checks."""
    wall0 = time.perf_counter()
    loop = loop_for(scenario)
    loop.params_for(scenario)
    x0 = initial_state(loop, scenario)
    P = pack_scenario(scenario) if method_of(scenario).kernel is not None else None
    found = preflight_verdict(scenario, loop, x0, P)
    key = structure_of(scenario)
    if key not in checked:
        checked[key] = None if signals is None else output_columns(loop, signals)
    cols = checked[key]
    if found is not None:  # as simulate's _degenerate_start: the run ends at t = 0
        t, xs, diagnosis, n_rhs, n_steps = np.zeros(1), x0[None, :].copy(), Diagnosis(found[0], 0.0, found[1]), 1, 0
        ys = np.asarray(loop.outputs(0.0, x0)).reshape(1, -1)
    else:
        check_compiled(scenario, None)
        if key not in _LAYOUT_CHECKED:
            _check_layout(loop, scenario)
            _LAYOUT_CHECKED.add(key)
        t, xs, diagnosis, n_rhs, n_steps = integrate(scenario, loop, P, x0, wall0)
        ts, xc = np.ascontiguousarray(t), np.ascontiguousarray(xs)
        if cols is not None and set(cols) <= set(STATE_REFERENCE_OUTPUTS):
            ys = state_reference_outputs(ts, xc, P)
        else:
            ys = closed_loop_outputs(ts, xc, P)
    names = loop.output_names
    if cols is not None:
        ys, names = ys[:, cols], [names[i] for i in cols]
    return SimulationResult(
        scenario=scenario, t=t, states=xs, outputs=ys, state_names=loop.state_names, output_names=names,
        diagnosis=diagnosis, n_rhs=int(n_rhs), n_steps=int(n_steps), wall_s=time.perf_counter() - wall0,
        t_end=float(diagnosis.time) if diagnosis is not None else scenario.t_final,
    )


#: structures whose loop (one per process, :func:`~.driver.loop_for`) was checked against the declared layouts
_LAYOUT_CHECKED: set[tuple] = set()
