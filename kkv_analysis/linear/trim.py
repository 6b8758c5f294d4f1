"""Operating points (trim) of the closed loop and of the plant, and the linearisation there.

An operating point needs an autonomous system, and the scenarios of the
paper are not: the disturbance ``d0(t) = s_d (bias + amplitude sin(w_d t +
phase))``, the term ``c_xi xi sin(w_chi t)`` of chi and the square-wave
reference all depend on t. :func:`trim_scenario` is the explicit, documented
transformation that freezes them:

* reference: amplitude 0 and offset = the requested attitude ``[pitch, yaw,
  roll]`` deg, so ``xi_d`` is constant, ``xi_d' = 0`` and the band stays
  ``xi_d +- b`` (the prefilter, when present, is kept and starts at rest);
* disturbance: ``"none"`` sets bias and amplitude to 0; ``"constant"`` sets
  the amplitude to 0 and keeps the bias, so ``d0 = s_d bias``;
* chi: ``c_xi = 0``; the autonomous part ``c_eta eta (xi + omega)`` is kept;
* initial condition: at the reference, at rest (``omega = 0``, ``eta = 0``,
  ``r = 0``, consistent ``u(0)``), so a simulation of the trim scenario
  settles from a nearby state.

Structure of the equilibrium (proposed law), which the solver's start value
uses: ``e0' = e1 = 0`` forces ``xi = xi_d``; ``xi' = (G + Delta G) omega = 0``
forces ``omega = 0`` (G + Delta G invertible); the plant is then at rest at
``xi_d`` with ``g(u)`` balancing the lumped disturbance, which is exactly
:func:`trim_plant`; the STDO sits at ``e = 0`` (``p2' = k_p2 tanh(e/eps_s) =
0``) with ``d_hat = p2`` = that lumped disturbance (so ``p2`` does have an
equilibrium: the smoothing makes ``sign`` invertible at 0); ``Delta G-hat =
0`` (sigma-modification with ``e1 = 0``), ``r = rho / gamma_0``, the filters
sit on their inputs and ``Theta-hat = Phi e2^T / sigma_Theta``. Hence a
closed-loop equilibrium exists only if the plant can be trimmed at ``xi_d``
(e.g. ``g(u) = u tanh u`` cannot balance a disturbance that needs negative
acceleration).

:func:`trim_closed_loop` solves ``f(x) = 0`` for the interconnect's
right-hand side with ``control.find_operating_point`` (``scipy.optimize.root``,
MINPACK ``hybr`` by default). When that fails or its residual is not below
``tol``, the documented fallback is: simulate the trim scenario to steady
state (``settle_time`` s, :func:`kkv_analysis.simulation.simulate`) and
refine the final state with ``scipy.optimize.root`` on the same right-hand
side. A trim whose final residual ``||f(x_eq)||_inf`` is not below ``tol``
is an error (:class:`TrimError`, naming the residual, the tolerance and
every method tried), never a result.

:func:`linearize_closed_loop` is ``control.linearize`` at the trim, made
exact for the one non-smooth term (:func:`linearize`). A single forward
difference (step ``eps``) is exact to O(eps) for every block except the STDO
term ``k_p1 |e|^(1/2) sign(e)``, which is C^1 but not C^2 at the equilibrium
``e = 0``: its exact derivative there is 0, the forward difference gives
``k_p1 sqrt(eps) tanh(eps/eps_s)/eps ~ k_p1 sqrt(eps) / eps_s``
(:func:`observer_fd_bias`): 0.1 at python-control's default ``eps = 1e-6``
(doubling the observer's linear gain ``k_d = 0.1``), 3.2e-3 at ``eps =
1e-9``. That bias is no detail here: the observer's lightly damped pole pair
(``s^2 + k_d s + k_p2/eps_s``, about ``-0.05 +- 10j`` with the Sec. 4 gains)
sets the margins, and a 3 % error in its damping is a 3 % error in them.
:func:`linearize` therefore extrapolates in ``sqrt(eps)`` (Richardson):
``J = 2 J(eps) - J(4 eps)`` cancels the ``sqrt(eps)`` term exactly and
leaves O(eps) for the smooth terms.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np
import scipy.optimize as so

from ..blocks.actuator import actuator_inverse, actuator_map, actuator_slope
from ..blocks.plant import PLANT_INPUT_LAYOUT, PLANT_OUTPUT_LAYOUT, PLANT_STATE_LAYOUT, plant_state
from ..blocks.reference import reference_initial_state
from ..closed_loop import ClosedLoop, build_closed_loop, initial_state
from ..errors import ParameterError, SimulationError
from ..methods import method_of
from ..scenario import InitialCondition, Scenario
from .jacobian import BlockMemo, forward_difference

__all__ = [
    "TrimError",
    "Trim",
    "PlantTrim",
    "LINEARIZE_EPS",
    "trim_scenario",
    "is_autonomous",
    "trim_plant",
    "trim_closed_loop",
    "linearize_closed_loop",
    "closed_loop_residual",
    "observer_fd_bias",
    "linearize",
]

DISTURBANCE_MODES = ("none", "constant")

LINEARIZE_EPS = 1e-9
"""Forward-difference step of every ``control.linearize`` call here (see the module docstring)."""

_NO_INPUT = np.zeros(0)


class TrimError(SimulationError):
    """No operating point to the requested tolerance (message: residual, tol, methods tried, reasons)."""


# --------------------------------------------------------------------------- scenario


def trim_scenario(scenario: Scenario, *, reference_deg, disturbance: str = "none") -> Scenario:
    """The autonomous version of ``scenario`` for a constant reference attitude.

    Parameters
    ----------
    scenario : Scenario
        Supplies the vehicle, gains, actuator, band and solver settings.
    reference_deg : sequence of 3 floats
        Constant attitude command ``[pitch, yaw, roll]`` [deg].
    disturbance : {"none", "constant"}
        ``"none"``: ``d0 = 0``; ``"constant"``: ``d0 = s_d bias`` (amplitude 0).

    Returns
    -------
    Scenario
        Reference amplitude 0 and offset ``reference_deg`` (prefilter, band
        and structure unchanged), the disturbance frozen as above, ``c_xi =
        0``, and the initial condition at the reference at rest.
    """
    if disturbance not in DISTURBANCE_MODES:
        raise ParameterError(f"trim_scenario: disturbance must be one of {DISTURBANCE_MODES}; got {disturbance!r}")
    ref_deg = tuple(float(v) for v in np.asarray(reference_deg, dtype=float).reshape(-1))
    if len(ref_deg) != 3 or not np.all(np.isfinite(ref_deg)):
        raise ParameterError(f"trim_scenario: reference_deg must be 3 finite angles [deg]; got {reference_deg!r}")
    ref = dataclasses.replace(scenario.reference, amplitude_deg=(0.0, 0.0, 0.0), offset_deg=ref_deg)
    plant = dataclasses.replace(scenario.plant, disturbance_amplitude=(0.0, 0.0, 0.0), chi_xi_gain=0.0)
    if disturbance == "none":
        plant = dataclasses.replace(plant, disturbance_bias=(0.0, 0.0, 0.0))
    initial = InitialCondition(xi_deg=ref_deg, omega=(0.0, 0.0, 0.0), eta=0.0, r=0.0, u_mode="consistent")
    return dataclasses.replace(
        scenario, name=f"{scenario.name}-trim", reference=ref, plant=plant, initial=initial
    )


def is_autonomous(scenario: Scenario) -> tuple[bool, list[str]]:
    """Whether the closed loop of ``scenario`` is time-invariant, and the time-varying terms if not."""
    p, r = scenario.plant, scenario.reference
    why = []
    if np.any(r.amplitude != 0.0):
        why.append(f"reference.amplitude_deg = {r.amplitude_deg} (square wave)")
    if p.disturbance_scale != 0.0 and p.disturbance_frequency != 0.0 and np.any(np.asarray(p.disturbance_amplitude) != 0):
        why.append(f"plant.disturbance_amplitude = {p.disturbance_amplitude} (sine)")
    if p.chi_xi_gain != 0.0 and p.chi_frequency != 0.0:
        why.append(f"plant.chi_xi_gain = {p.chi_xi_gain:g} (c_xi xi sin(w_chi t))")
    return (not why), why


def _require_autonomous(scenario: Scenario, what: str) -> None:
    ok, why = is_autonomous(scenario)
    if not ok:
        raise ParameterError(
            f"{what}: scenario {scenario.name!r} is time-varying ({'; '.join(why)}); an operating point needs "
            f"an autonomous system: use trim_scenario(scenario, reference_deg=..., disturbance=...)"
        )


def _params(loop: ClosedLoop, scenario: Scenario) -> dict:
    return loop.params_for(scenario)


def closed_loop_residual(loop: ClosedLoop, scenario: Scenario, x: np.ndarray) -> np.ndarray:
    """The interconnect's right-hand side f(x) (t = 0; the trim scenario is autonomous)."""
    loop.system._update_params(_params(loop, scenario))
    with np.errstate(all="ignore"):
        return np.asarray(loop.system._rhs(0.0, np.asarray(x, dtype=float), _NO_INPUT), dtype=float)


def _inf_norm(v: np.ndarray) -> float:
    v = np.asarray(v, dtype=float)
    return float(np.max(np.abs(v))) if v.size and np.all(np.isfinite(v)) else float("inf") if v.size else 0.0


# --------------------------------------------------------------------------- plant trim


@dataclass
class PlantTrim:
    """Operating point of the plant alone at rest (omega = 0) at a given attitude."""

    scenario: Scenario
    state: np.ndarray  # [xi (3), omega (3), eta]
    u: np.ndarray
    residual: float  # ||f(x, u)||_inf of the plant's right-hand side
    tol: float
    method: str
    message: str
    nfev: int

    @property
    def attitude_deg(self) -> np.ndarray:
        return np.degrees(self.state[PLANT_STATE_LAYOUT.slice("xi")])

    @property
    def eta(self) -> float:
        return float(self.state[PLANT_STATE_LAYOUT.start("eta")])

    @property
    def g_u(self) -> np.ndarray:
        """g(u) at trim [rad/s^2]: the acceleration that balances the lumped disturbance."""
        return actuator_map(self.u, self.scenario.actuator)

    @property
    def dg_du(self) -> np.ndarray:
        return actuator_slope(self.u, self.scenario.actuator)


def _plant_block(loop: ClosedLoop):
    return next(s for s in loop.system.syslist if s.name == "plant")


def _required_acceleration(plant, prm: dict, xi: np.ndarray, eta: float, act) -> np.ndarray:
    """g(u) that makes omega' = 0 at (xi, omega = 0, eta): omega' is affine in g(u) with slope J / J_true."""
    p = prm["plant"]
    ratio = np.asarray(p.inertia_scale)  # J_true / J
    x = plant_state(xi=xi, omega=0.0, eta=eta)
    u0 = np.zeros(PLANT_INPUT_LAYOUT.size)
    plant._update_params(prm)
    wdot = plant._rhs(0.0, x, u0)[PLANT_STATE_LAYOUT.slice("omega")]
    return actuator_map(u0, act) - ratio * wdot


def trim_plant(
    scenario: Scenario, *, attitude_deg=None, tol: float = 1e-9, loop: ClosedLoop | None = None,
    root_method: str | None = None,
) -> PlantTrim:
    """Operating point of the plant alone at rest at ``attitude_deg``: the u that balances the disturbance.

    ``control.find_operating_point`` on the plant block with xi and omega = 0
    fixed, eta and u free, and the constraints omega' = 0, eta' = 0
    (xi' = (G + Delta G) omega vanishes at omega = 0). The start value is
    eta = 0 and ``u = g^-1(g_req)`` where ``g_req`` makes omega' = 0.

    Parameters
    ----------
    scenario : Scenario
        An autonomous scenario (see :func:`trim_scenario`).
    attitude_deg : sequence of 3 floats, optional
        ``[pitch, yaw, roll]`` [deg]; default the (constant) reference command.
    tol : float
        Largest accepted ``||f(x_eq, u_eq)||_inf``.

    Raises
    ------
    TrimError
        The residual is not below ``tol``; the message names the residual,
        ``tol``, the method and, when the actuator cannot produce the needed
        acceleration (``u tanh u`` >= 0), the axis and value.
    """
    _require_autonomous(scenario, "trim_plant")
    loop = loop or build_closed_loop(scenario)
    prm = _params(loop, scenario)
    plant = _plant_block(loop)
    if attitude_deg is None:
        attitude = np.asarray(scenario.reference.offset, dtype=float)
    else:
        attitude = np.radians(np.asarray(attitude_deg, dtype=float).reshape(3))
    act = scenario.actuator
    p = scenario.plant
    eta0 = p.eta_xi_gain * attitude[0] * attitude[1] * attitude[2] / p.eta_decay  # eta' = 0 at omega = 0
    g_req = _required_acceleration(plant, prm, attitude, eta0, act)
    u_guess = actuator_inverse(g_req, act)
    u_guess = np.where(np.isfinite(u_guess), u_guess, 0.5)
    x0 = plant_state(xi=attitude, omega=0.0, eta=0.0)
    lay = PLANT_STATE_LAYOUT
    fixed = list(range(lay.start("xi"), lay.slice("omega").stop))  # xi, omega held; eta (and any later state) free
    at_rest = list(range(lay.start("omega"), lay.size))  # omega' = eta' = 0 (and every later state at rest)
    method, message, nfev = "find_operating_point", "", 0
    x_eq, u_eq = x0.copy(), u_guess.copy()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            # y0 is not given, so the outputs are no constraints; python-control 0.10.2 still counts
            # them ("number of constraints (10) does not match ... (4)"), a spurious warning
            warnings.filterwarnings("ignore", message="number of constraints", category=UserWarning)
            op = ct.find_operating_point(
                plant, x0, u_guess, params=prm, state_indices=fixed, deriv_indices=at_rest,
                root_method=root_method, return_result=True,
            )
        res = op.result
        message, nfev = _text(res.message), int(getattr(res, "nfev", 0))
        if op.states is not None:
            x_eq, u_eq = np.asarray(op.states, dtype=float), np.asarray(op.inputs, dtype=float)
    except (RuntimeError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        message = f"find_operating_point raised {type(exc).__name__}: {exc}"
    plant._update_params(prm)
    with np.errstate(all="ignore"):
        residual = _inf_norm(plant._rhs(0.0, x_eq, u_eq))
    if not residual < tol:
        detail = ""
        bad = np.flatnonzero(~np.isfinite(actuator_inverse(g_req, act)))
        if bad.size:
            i = int(bad[0])
            detail = (
                f"; no equilibrium: omega' = 0 needs g(u)[{i}] = {g_req[i]:.6g} rad/s^2, which actuator "
                f"'{act.kind}' cannot produce (u tanh u >= 0)"
            )
        raise TrimError(
            f"plant trim at attitude {np.degrees(attitude).round(6).tolist()} deg failed: residual "
            f"||f||_inf = {residual:.3e} not below tol = {tol:.3e} (method {method}: {message}){detail}"
        )
    return PlantTrim(scenario, x_eq, u_eq, residual, tol, method, message, nfev)


# --------------------------------------------------------------------------- closed-loop trim


@dataclass
class Trim:
    """Operating point of the closed loop (autonomous trim scenario).

    ``state`` is ordered as ``state_names`` (the interconnect's states);
    ``residual = ||f(state)||_inf`` is below ``tol`` by construction.
    """

    scenario: Scenario
    state: np.ndarray
    state_names: list[str]
    block_slices: dict[str, slice]
    residual: float
    tol: float
    method: str  # "find_operating_point" or "simulate+refine"
    message: str  # the root finder's message (and iteration count)
    nfev: int
    notes: list[str] = field(default_factory=list)  # why a fallback was used, start value, warnings
    elapsed_s: float = 0.0
    u_value: np.ndarray | None = None  # u[0..2] at the trim, from the loop's outputs (a user law need not hold u as a state)
    outputs: np.ndarray | None = None  # the closed loop's outputs at the trim, ordered as output_names
    output_names: list[str] = field(default_factory=list)

    @property
    def operating_point(self) -> ct.OperatingPoint:
        """The trim as python-control's ``OperatingPoint`` (states, outputs; the closed loop has no inputs).

        Its ``states`` are ordered as :attr:`state_names` (the interconnect's ``state_labels``) and its
        ``outputs`` as :attr:`output_names`, so ``control.linearize(loop.system, op.states, op.inputs)``
        and ``loop.system.output(0, op.states, op.inputs)`` take it as it is.
        """
        return ct.OperatingPoint(self.state.copy(), np.zeros(0),
                                 None if self.outputs is None else self.outputs.copy())

    def value(self, name: str) -> float:
        """One state by name, e.g. ``'plant_xi[0]'``."""
        return float(self.state[self.state_names.index(name)])

    def values(self, prefix: str) -> np.ndarray:
        """States whose name starts with ``prefix + '['``, e.g. ``'controller_u'``."""
        idx = [i for i, n in enumerate(self.state_names) if n.startswith(prefix + "[")]
        if not idx:
            raise KeyError(f"no states named {prefix}[...]")
        return self.state[idx]

    @property
    def named(self) -> dict[str, float]:
        return dict(zip(self.state_names, map(float, self.state)))

    def block_state(self, block: str) -> np.ndarray:
        return self.state[self.block_slices[block]]

    @property
    def attitude_deg(self) -> np.ndarray:
        return np.degrees(self.values("plant_xi"))

    @property
    def omega(self) -> np.ndarray:
        return self.values("plant_omega")

    @property
    def measured(self) -> np.ndarray:
        """[xi, omega] at trim: the plant's outputs (the loop-breaking point y)."""
        xp = self.block_state("plant")
        return np.concatenate([xp[PLANT_STATE_LAYOUT.slice(f.name)] for f in PLANT_OUTPUT_LAYOUT.fields])

    @property
    def u(self) -> np.ndarray:
        """The command u at the trim: the loop's outputs ``u[0..2]`` (the registered laws' state ``controller_u``)."""
        if self.u_value is not None:
            return np.asarray(self.u_value, dtype=float)
        return self.values("controller_u")

    @property
    def g_u(self) -> np.ndarray:
        return actuator_map(self.u, self.scenario.actuator)

    @property
    def dg_du(self) -> np.ndarray:
        return actuator_slope(self.u, self.scenario.actuator)

    def summary(self) -> dict:
        """Plain-data summary (for reports and JSON)."""
        return {
            "method": self.method,
            "residual_inf": self.residual,
            "tol": self.tol,
            "nfev": self.nfev,
            "message": self.message,
            "notes": list(self.notes),
            "attitude_deg": self.attitude_deg.tolist(),
            "omega": self.omega.tolist(),
            "u": self.u.tolist(),
            "g_u": self.g_u.tolist(),
            "dg_du": self.dg_du.tolist(),
        }  # elapsed_s stays an attribute: a summary holds results, not wall times


def _start_value(loop: ClosedLoop, scenario: Scenario, notes: list[str]) -> np.ndarray:
    """``initial_state`` at the reference, warmed with the plant trim (see the module docstring).

    A user's block keeps its own initial state (``controller_x0`` / ``observer_x0``); the method's
    observer, when in the loop, is set at rest on the plant trim's g(u) as for the method's controller.
    """
    sl = loop.block_slices
    try:
        x = initial_state(loop, scenario)
    except ParameterError as exc:
        x = None
        notes.append(f"initial_state not usable as start ({exc})")
    try:
        pt = trim_plant(scenario, loop=loop)
    except TrimError as exc:
        notes.append(f"plant trim at the reference failed, so the closed loop has no equilibrium there: {exc}")
        if x is None:
            raise TrimError(f"closed-loop trim: no start value: {'; '.join(notes)}") from exc
        return x
    if x is None:
        x = np.zeros(loop.system.nstates)
        x[sl["reference"]] = reference_initial_state(scenario.reference)
    xp = pt.state
    x[sl["plant"]] = xp
    g = pt.g_u
    method = method_of(scenario)
    warmed = ["eta"]
    if loop.user_block("controller") is None:
        cs = scenario.active_controller.slices
        xc = x[sl["controller"]].copy()
        xc[cs["u"]] = pt.u
        xc[cs["beta2_f"]] = g
        xc[cs["beta1_f"]] = 0.0
        xc[cs["e0"]] = 0.0
        for name, value in method.trim_controller(scenario, xp[PLANT_STATE_LAYOUT.slice("xi")]).items():
            xc[cs[name]] = value
        x[sl["controller"]] = xc
        warmed[:0] = ["u", "g(u)"]
    if loop.user_block("observer") is None and method.trim_observer is not None:
        x[sl["observer"]] = method.trim_observer(g)
        warmed.append("d_hat")
    notes.append(f"start: initial_state at the reference, warmed with the plant trim ({', '.join(warmed)})")
    return x


def _text(message) -> str:
    """A solver message on one line (MINPACK's contain line breaks)."""
    return " ".join(str(message).split())


def _failure(tol: float, tried: list[str], notes: list[str]) -> str:
    """The TrimError message: every method tried with its residual and reason, and the plant-trim verdict."""
    plant = [n for n in notes if n.startswith("plant trim")]
    return f"closed-loop trim failed (tol = {tol:.3e}): " + " | ".join(tried + plant)


def _refine(
    loop: ClosedLoop, scenario: Scenario, x0: np.ndarray, root_method: str | None, root_kwargs: dict | None,
    tol: float, restarts: int = 5,
):
    """``scipy.optimize.root`` on f(x) from ``x0``, restarted while the residual keeps falling.

    MINPACK ``hybr`` stops on a relative step of ``xtol`` (default 1.5e-8),
    which from a simulated state can leave ``||f||`` near 1e-8; the default
    here is ``xtol = 1e-13`` and up to ``restarts`` restarts (each with a
    fresh finite-difference Jacobian) while the residual drops tenfold.
    """

    def fun(x):
        return closed_loop_residual(loop, scenario, x)

    kw = dict(root_kwargs or {})
    kw.pop("method", None)
    method = root_method or "hybr"
    if method == "hybr":
        kw["options"] = {"xtol": 1e-13, **kw.get("options", {})}
    x, best, res, nfev = np.asarray(x0, dtype=float), _inf_norm(fun(x0)), None, 0
    for _ in range(restarts):
        res = so.root(fun, x, method=method, **kw)
        nfev += int(getattr(res, "nfev", 0))
        r = _inf_norm(fun(res.x))
        if not r < best:
            break
        improved = r < 0.1 * best
        x, best = np.asarray(res.x, dtype=float), r
        if best < tol or not improved:
            break
    return x, best, res, nfev


#: The engine of the trim's fallback simulation (and of the model every margin is read from: the interconnect).
FALLBACK_ENGINE = "interconnect"


def trim_closed_loop(
    scenario: Scenario,
    *,
    tol: float = 1e-9,
    x0: np.ndarray | None = None,
    loop: ClosedLoop | None = None,
    root_method: str | None = None,
    root_kwargs: dict | None = None,
    settle_time: float = 30.0,
    engine: str = FALLBACK_ENGINE,
) -> Trim:
    """Operating point of the closed loop of an autonomous scenario.

    Parameters
    ----------
    scenario : Scenario
        Autonomous (see :func:`trim_scenario`); otherwise ``ParameterError``.
    tol : float
        Largest accepted residual ``||f(x_eq)||_inf`` of the closed-loop
        right-hand side (mixed units: rad/s, rad/s^2, ...).
    x0 : ndarray, optional
        Start value (closed-loop state order); default :func:`initial_state`
        at the reference warmed with :func:`trim_plant` (module docstring).
    root_method, root_kwargs
        Passed to ``scipy.optimize.root`` (via ``control.find_operating_point``
        and in the refinement); default ``'hybr'``.
    settle_time : float
        Horizon [s] of the fallback simulation to steady state.
    engine : str
        Engine of the fallback simulation (``simulate(engine=...)``).

    Returns
    -------
    Trim
        ``method`` is ``"find_operating_point"`` or, after the fallback,
        ``"simulate+refine"``; ``notes`` say why.

    Raises
    ------
    TrimError
        Neither method reached ``||f||_inf < tol``; names the residuals,
        ``tol``, the methods and their reasons. Also when the root has
        ``|dg/du| < solver.actuator_slope_min`` on an axis (``u tanh u`` at
        ``u = 0``): f = 0 there only because (61) gives 0/0-like values; the
        law is singular, so it is no operating point.
    """
    from ..simulation import simulate

    _require_autonomous(scenario, "trim_closed_loop")
    if not tol > 0:
        raise ParameterError(f"trim_closed_loop: tol must be > 0; got {tol!r}")
    wall0 = time.perf_counter()
    loop = loop or build_closed_loop(scenario)
    prm = _params(loop, scenario)
    notes: list[str] = []
    if x0 is None:
        x0 = _start_value(loop, scenario, notes)
    else:
        x0 = np.asarray(x0, dtype=float).reshape(loop.system.nstates)
        notes.append("start: caller's x0")
    tried: list[str] = []

    def done(x, method, message, nfev, residual):
        loop.system._update_params(prm)
        y = np.asarray(loop.outputs(0.0, np.asarray(x, dtype=float)), dtype=float)  # the loop's outputs at the trim
        u = y[loop.u_outputs]
        slope = actuator_slope(u, scenario.actuator)
        if loop.checks_actuator_slope and np.any(~(np.abs(slope) >= scenario.solver.actuator_slope_min)):
            i = int(np.argmin(np.abs(slope)))
            raise TrimError(
                f"closed-loop trim ({method}, residual {residual:.3e}, tol = {tol:.3e}) lies where dg/du[{i}] = "
                f"{slope[i]:.3g} is below solver.actuator_slope_min = {scenario.solver.actuator_slope_min:g} "
                f"(actuator '{scenario.actuator.kind}'): the law (61) divides by dg/du, so this is a singular "
                f"point of the closed loop, not an operating point to linearise"
            )
        return Trim(
            scenario=scenario, state=np.asarray(x, dtype=float).copy(), state_names=list(loop.state_names),
            block_slices=dict(loop.block_slices), residual=residual, tol=tol, method=method, message=message,
            nfev=nfev, notes=notes, elapsed_s=time.perf_counter() - wall0, u_value=u,
            outputs=y.copy(), output_names=list(loop.output_names),
        )

    # 1. control.find_operating_point
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            op = ct.find_operating_point(
                loop.system, x0, [], params=prm, root_method=root_method,
                root_kwargs=dict(root_kwargs or {}), return_result=True,
            )
        res = op.result
        x_fop = np.asarray(res.x if op.states is None else op.states, dtype=float)
        r_fop = _inf_norm(closed_loop_residual(loop, scenario, x_fop))
        msg = f"{_text(res.message)} (success={bool(res.success)}, nfev={getattr(res, 'nfev', '?')})"
        if r_fop < tol:
            return done(x_fop, "find_operating_point", msg, int(getattr(res, "nfev", 0)), r_fop)
        reason = f"find_operating_point: residual {r_fop:.3e} not below tol {tol:.3e}: {msg}"
    except (RuntimeError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        reason = f"find_operating_point raised {type(exc).__name__}: {exc}"
    tried.append(reason)
    notes.append(reason + "; falling back to simulate+refine")

    # 2. fallback: simulate the trim scenario to steady state, then refine
    settle = dataclasses.replace(
        scenario, t_final=float(settle_time),
        solver=dataclasses.replace(scenario.solver, output_dt=min(scenario.solver.output_dt, float(settle_time))),
    )
    try:
        sim = simulate(settle, loop=loop, engine=engine)
    except (ParameterError, SimulationError, RuntimeError) as exc:
        tried.append(f"simulate({settle_time:g} s) could not run: {type(exc).__name__}: {exc}")
        raise TrimError(_failure(tol, tried, notes)) from exc
    if not sim.success:
        tried.append(f"simulate({settle_time:g} s) stopped: {sim.outcome}")
        raise TrimError(_failure(tol, tried, notes))
    x_sim = sim.states[-1]
    r_sim = _inf_norm(closed_loop_residual(loop, scenario, x_sim))
    notes.append(f"simulated {settle_time:g} s ({engine}): residual at the end {r_sim:.3e}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            x_ref, r_ref, res, nfev = _refine(loop, scenario, x_sim, root_method, root_kwargs, tol)
        msg = f"{_text(res.message)} (success={bool(res.success)}, nfev={nfev})"
    except (RuntimeError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        x_ref, r_ref, msg, nfev = x_sim, r_sim, f"scipy.optimize.root raised {type(exc).__name__}: {exc}", 0
    if r_ref < tol:
        notes.append(f"refined: moved ||x - x_sim||_inf = {_inf_norm(x_ref - x_sim):.3e} from the simulated state")
        return done(x_ref, "simulate+refine", msg, nfev, r_ref)
    tried.append(
        f"simulate+refine: residual {r_ref:.3e} not below tol {tol:.3e} (after {settle_time:g} s: {r_sim:.3e}): {msg}"
    )
    raise TrimError(_failure(tol, tried, notes))


# --------------------------------------------------------------------------- linearisation


def observer_fd_bias(scenario: Scenario, eps: float = LINEARIZE_EPS) -> float:
    """Spurious gain a forward difference of step ``eps`` adds at the trim (the method's ``fd_bias``).

    The STDO's: ``k_p1 sqrt(eps) tanh(eps/eps_s)/eps`` at e = 0 (exact: 0); the NDO's: 0 (smooth).
    """
    return method_of(scenario).fd_bias(scenario, eps)


def linearize(sys, x, u, *, params: dict, eps: float = LINEARIZE_EPS, memo: BlockMemo | None = None,
              **kwargs) -> ct.StateSpace:
    """``control.linearize`` with the ``sqrt(eps)`` bias of a non-smooth term extrapolated away.

    A Jacobian entry that a forward difference of step ``h`` gets as ``J0 +
    c sqrt(h) + O(h)`` (the observer's ``|e|^(1/2)`` term at ``e = 0``, see
    the module docstring; ``c = 0`` for smooth terms) is recovered as ``2
    J(eps) - J(4 eps) = J0 + O(eps)``: one Richardson step in ``sqrt(h)``.
    Every matrix (A, B, C, D) is combined the same way. ``kwargs`` name the
    result (``name``, ``inputs``, ``outputs``, ``states``, as for
    ``control.linearize``). The cost is two linearisations, each the matrices
    ``control.linearize`` returns, bit for bit, with every block evaluated
    once per distinct argument (:func:`~.jacobian.forward_difference`;
    ``memo``: a :class:`~.jacobian.BlockMemo` shared with other
    linearisations of the same blocks).
    """
    memo = memo if memo is not None else BlockMemo()
    with np.errstate(all="ignore"):
        one = forward_difference(sys, x, u, params=params, eps=eps, memo=memo)
        four = forward_difference(sys, x, u, params=params, eps=4.0 * eps, memo=memo)
    mats = [2.0 * a - b for a, b in zip(one, four)]
    return ct.ss(*mats, **kwargs)


def linearize_closed_loop(
    scenario: Scenario, trim: Trim, *, eps: float = LINEARIZE_EPS, loop: ClosedLoop | None = None,
    memo: BlockMemo | None = None,
) -> ct.StateSpace:
    """The closed loop linearised at ``trim`` (:func:`linearize`): all states, no inputs, all outputs.

    The A matrix is the Jacobian of the interconnect's right-hand side
    (forward differences of step ``eps`` and ``4 eps``, extrapolated; see
    the module docstring for the observer's non-smooth term); C holds every
    closed-loop output. States and outputs keep the interconnect's names.
    """
    loop = loop or build_closed_loop(scenario)
    if list(trim.state_names) != loop.state_names:
        raise ParameterError("linearize_closed_loop: the trim's states do not match this loop's states")
    prm = _params(loop, scenario)
    lin = linearize(loop.system, trim.state, [], params=prm, eps=eps, memo=memo, name="closed_loop_lin",
                    states=loop.state_names, outputs=loop.output_names)
    if not np.all(np.isfinite(lin.A)):
        bad = sorted({loop.state_names[j] for j in np.flatnonzero(~np.all(np.isfinite(lin.A), axis=0))})
        raise SimulationError(f"linearize_closed_loop: non-finite Jacobian in the columns of {bad[:4]}")
    return lin
