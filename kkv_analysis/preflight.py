"""Pre-flight check of a run: the right-hand side at the initial state can be integrated at all.

A parameter set can be valid field by field and still make the model
numerically degenerate, e.g. ``plant.inertia = [1e300, 0.5, 0.2]``: the
gyroscopic term (J_z - J_x) / J_y omega_z omega_x is then about 1e300 rad/s^2.
The adaptive integrators choose a first step of about 1e-302 s for such a
right-hand side (scipy's rule, ``h0 = 0.01 ||x / scale|| / ||f / scale||``)
and never fail at t = 0, where the smallest step is ~5e-323 s: the
interconnect engine grinds until the wall-clock budget, and the compiled
engine's start divided by an underflowed step (``ZeroDivisionError``).

:func:`first_step_check` evaluates the right-hand side once at the initial
state (both engines; the interconnect's, the same equations as the compiled
kernels) and reports ``integrator_failure`` at t = 0 when the step it
implies is below :data:`MIN_STEP_FRACTION` of the horizon: the run could not
cover the horizon within any step budget. A non-finite state or derivative
is left to the run's own checks, which name it. Valid
stiff configurations stay far from this bound (the paper's loop starts with
steps of about 1e-4 s; the bound for a 30 s run is 3e-14 s).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MIN_STEP_FRACTION", "first_step_check", "first_step_estimate"]

#: A first step below this fraction of t_final makes the run degenerate (diagnosed at t = 0).
MIN_STEP_FRACTION = 1e-15


def first_step_estimate(scenario, x0: np.ndarray, f0: np.ndarray) -> tuple[float, np.ndarray]:
    """The first step [s] that ``select_initial_step``'s first estimate gives at (``x0``, ``f0`` = dx/dt there):
    0.01 |x0|/|f0| in the solver's error norm (``scale = atol + rtol |x0|``), and that scale.

    Finite ``x0`` and ``f0`` expected (:func:`first_step_check` checks them first).
    """
    sv = scenario.solver
    scale = sv.atol + np.abs(x0) * sv.rtol
    d0 = float(np.sqrt(np.mean((x0 / scale) ** 2)))
    d1 = float(np.sqrt(np.mean((f0 / scale) ** 2)))
    return (0.01 * max(d0, 1e-5) / d1 if d1 > 0 else np.inf), scale


def first_step_check(scenario, loop, x0: np.ndarray) -> tuple[str, str] | None:
    """``("integrator_failure", message)`` when the right-hand side at ``x0`` cannot be integrated, else None.

    Parameters
    ----------
    scenario : Scenario
    loop : ClosedLoop
        Built for ``scenario``'s structure; its interconnect is evaluated once.
    x0 : ndarray
        The initial closed-loop state.
    """
    sysm = loop.system
    sysm._update_params(loop.params_for(scenario))
    with np.errstate(all="ignore"):
        try:
            f0 = np.asarray(sysm._rhs(0.0, x0, np.zeros(0)), dtype=float)
        except (RuntimeError, ArithmeticError, ValueError):
            return None  # the run itself diagnoses what the right-hand side does
        names = loop.state_names
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(f0))):
            return None  # a non-finite state or derivative: the run's own checks name it (non_finite_state, ...)
        h0, scale = first_step_estimate(scenario, x0, f0)
    bound = MIN_STEP_FRACTION * scenario.t_final
    if not h0 >= bound:
        k = int(np.argmax(np.abs(f0 / scale)))
        return "integrator_failure", (
            f"the right-hand side at the initial state is too large to integrate: d {names[k]}/dt = {f0[k]:.3g}, "
            f"so the first step would be about {h0:.3g} s, below {MIN_STEP_FRACTION:g} t_final = {bound:.3g} s; "
            "the model is numerically degenerate for these parameters (check magnitudes such as plant.inertia = "
            f"{list(scenario.plant.inertia)})"
        )
    return None
