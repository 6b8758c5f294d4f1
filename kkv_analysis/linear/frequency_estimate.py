"""The frequency response of the nonlinear loop, estimated from simulation (MATLAB's ``frestimate``).

The margins of :mod:`.operating_point` are properties of the loop linearised
at a trim. Whether they describe the loop itself is a question for the loop
itself: inject a small sine at a loop-breaking point of the *nonlinear*
closed loop, simulate until the response is periodic, and read the
broken-loop response off the steady state, as ``frestimate`` does.

The signal: one sine per run (MATLAB's *sinestream*), not a multisine. A
multisine puts every frequency in one run, but in a nonlinear loop the
frequencies mix (intermodulation lands on the other lines) and the run must
last one period of the *lowest* line; one sine per run leaves only the
harmonics of the injected frequency, which a fit over whole periods rejects
exactly, and a run at a high frequency is short. The estimate is the
Fourier coefficient at the injected frequency (a least-squares fit of ``c +
a cos(w t) + b sin(w t)`` over ``fit_periods`` whole periods sampled
``samples_per_period`` times a period, :func:`fourier_coefficient`) after
``settle_periods`` periods of transient.

Loop breaking (:mod:`.loops`): at the plant input, ``w`` is added to the
command on its way to the plant only (``u_p = u + w``; the observer reads the
controller's ``u``, as in ``K``); at the plant output, ``w`` is added to the
measured attitude ``xi`` that the controller reads (``xi_m = xi + w``). With
the sine on channel ``j`` only, the loop of channel ``j`` with every other
channel closed -- the loop whose classical margins the study reports,
:func:`~.classical.loop_at_a_time` -- is read from the two signals on either
side of the injection point: the plant input and the controller output give
``u_j = -l_j u_p,j`` (``-L`` is the forward loop under the negative-feedback
convention of :mod:`.loops`), so ``l_j(jw) = -U_j / U_p,j``; at the output,
``l_j(jw) = -Xi_j / Xi_m,j``. Both phasors come from the same run, so the
injected signal's own accuracy cancels.

The start: the trim state plus the linearisation's periodic orbit for the
sine (:func:`periodic_start`), ``x(0) = x* + Im((jw I - A)^-1 B a)``: the loop
linearised at the trim is then on its steady orbit from ``t = 0``, and what
remains to settle is only the nonlinear loop's difference from it. Without it
the KKV loop's lightly damped observer pair (about ``-0.05 +- 10j`` 1/s)
would need some 200 s to settle to 1e-4. The start does not bias the
estimate toward the linearisation: the mismatch it leaves decays like any
transient, and the settle periods bound what is left of it.

Why a driver here rather than :func:`kkv_analysis.simulation.simulate`: the
run must start at a given closed-loop state (the trim and the orbit) and the
injected loop has an input; ``simulate`` starts at a scenario's initial
condition and runs loops without inputs. The driver steps
``scipy.integrate.DOP853`` on the injected interconnect's public
``dynamics``, checks a step and a wall-clock budget after every step and
refuses a non-finite state, so a run that cannot succeed ends with a named
:class:`FrequencyEstimateError`.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np
import scipy.integrate as si

from ..closed_loop import ClosedLoop
from ..errors import ParameterError, SimulationError
from ..parameters import Validated, param, shown
from ..scenario import Scenario
from .classical import loop_at_a_time
from .loops import U_NAMES
from .trim import LINEARIZE_EPS, Trim, linearize

__all__ = [
    "FrequencyEstimateError",
    "SineExperiment",
    "fourier_coefficient",
    "periodic_start",
    "sine_run",
    "settled",
    "injected_loop",
    "LoopResponseCheck",
    "loop_response_check",
    "INJECTION_POINTS",
    "DESCRIBES_WITHIN",
]

#: the linear loop *describes* the nonlinear one at a frequency when ``|l_est - l_lin| <= DESCRIBES_WITHIN |l_lin|``:
#: a relative error of 0.1 in ``l`` moves ``|l|`` by at most 20 log10(1.1) = 0.83 dB and its phase by at most
#: asin(0.1) = 5.7 deg, small beside the study's thresholds (6 dB, 45 deg)
DESCRIBES_WITHIN = 0.1

#: the loop-breaking points a sine can be injected at: (name, injected input, signal after, signal before)
INJECTION_POINTS = {
    "input": ("w_u", "u_p", "u"),  # plant input: u_p = u + w_u; l = -u / u_p
    "output": ("w_xi", "xi_m", "xi"),  # measured attitude: xi_m = xi + w_xi; l = -xi / xi_m
}


class FrequencyEstimateError(SimulationError):
    """A sine run that could not give an estimate (budget, non-finite state, band left), with the reason."""


def _positive(name: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a finite number > 0 [{unit}]; got {shown(value)}")
    return float(value)


@dataclass(frozen=True)
class SineExperiment(Validated):
    """How one sine run is made and read (validated).

    Attributes
    ----------
    settle_periods : int
        Periods simulated before the fit window (the transient).
    fit_periods : int
        Whole periods the Fourier fit spans (>= 1).
    samples_per_period : int
        Samples a period in the fit window (>= 8; an integer, so the
        window's samples are evenly spaced over whole periods and the fit
        rejects every harmonic below ``samples_per_period - 1``).
    rtol, atol : float
        DOP853's tolerances.
    max_steps : int
        Step budget of one run.
    wall_clock_s : float
        Wall-clock budget of one run [s].
    """

    settle_periods: int = param(3, domain="int", lo=0, doc="periods simulated before the fit window")
    fit_periods: int = param(2, domain="int", lo=1, doc="whole periods the Fourier fit spans")
    samples_per_period: int = param(64, domain="int", lo=8, doc="samples a period in the fit window")
    rtol: float = param(1e-9, domain="open_range", lo=0.0, hi=1e-2, doc="DOP853's relative tolerance")
    atol: float = param(1e-12, domain="open_range", lo=0.0, hi=1e-2, doc="DOP853's absolute tolerance")
    max_steps: int = param(200_000, domain="int", lo=1, doc="step budget of one run")
    wall_clock_s: float = param(120.0, domain="positive", unit="s", doc="wall-clock budget of one run")

    def fit_times(self, omega: float) -> np.ndarray:
        """The fit window's sample times [s]: ``fit_periods`` whole periods after ``settle_periods``, endpoint
        excluded (evenly spaced over whole periods)."""
        period = 2.0 * math.pi / omega
        n = self.fit_periods * self.samples_per_period
        return period * (self.settle_periods + np.arange(n) / self.samples_per_period)

    def horizon(self, omega: float) -> float:
        """The run's length [s]."""
        return 2.0 * math.pi / omega * (self.settle_periods + self.fit_periods)


def fourier_coefficient(t, y, omega: float) -> np.ndarray:
    """The complex amplitude ``Y`` of ``y ~ c + Re(Y exp(j w t))`` by least squares on ``[1, cos, sin]``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s] (evenly spaced over whole periods of ``w`` makes
        the fit the discrete Fourier coefficient and rejects the harmonics).
    y : array_like, shape (N,) or (N, m)
        The samples (one column per signal).
    omega : float
        The frequency [rad/s].

    Returns
    -------
    ndarray, complex, shape () or (m,)
        ``Y = a - j b`` for ``y ~ c + a cos(w t) + b sin(w t)``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape[0] != t.size or t.size < 3:
        raise ParameterError(f"fourier_coefficient: t must be 1-D with len(t) = len(y) >= 3; got shapes {t.shape}, {y.shape}")
    basis = np.column_stack([np.ones_like(t), np.cos(omega * t), np.sin(omega * t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return coef[1] - 1j * coef[2]


def periodic_start(A, B, omega: float, amplitude: float) -> np.ndarray:
    """The state offset of the linear system ``x' = A x + B w`` on its periodic orbit for ``w = a sin(w t)`` at t = 0.

    The steady response is ``x(t) = Im(X exp(j w t))`` with ``X = (j w I - A)^-1 B a``, so ``x(0) = Im(X)``.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).reshape(A.shape[0])
    X = np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, b * amplitude)
    return X.imag


def settled(fn, t, x, u, params, *, where: str) -> np.ndarray:
    """``fn(t, x, u, params)`` (an interconnect's ``dynamics`` or ``output``), a block's NaN a named error.

    python-control cannot settle the static signals of an interconnect in which a block returned NaN and says
    "algebraic loop detected"; in the KKV loop that is the control law evaluated outside its band.
    """
    try:
        return fn(t, x, u, params)
    except RuntimeError as exc:
        if "algebraic loop" not in str(exc):
            raise
        raise FrequencyEstimateError(
            f"{where}: a block returned NaN at t = {t:.6g} s (the control law is undefined outside its band: the "
            f"measured attitude left its band)") from None


def sine_run(system: ct.NonlinearIOSystem, x0, input_index: int, omega: float, amplitude: float,
             experiment: SineExperiment, *, params: dict | None = None, check=None) -> tuple[np.ndarray, np.ndarray]:
    """Simulate ``system`` from ``x0`` with ``a sin(w t)`` on input ``input_index`` (the others 0).

    Returns the fit window's times and the outputs there (N, noutputs), sampled from DOP853's dense output.
    ``check(t, x)``, when given, returns a reason (str) to stop, or None; it runs after every step.

    Raises
    ------
    FrequencyEstimateError
        The step or wall-clock budget ran out, the integrator failed, the state became non-finite, or ``check``
        stopped the run (the message names which, at what time).
    """
    omega = _positive("omega", omega, "rad/s")
    amplitude = _positive("amplitude", amplitude, "input unit")
    if not (isinstance(input_index, (int, np.integer)) and 0 <= input_index < system.ninputs):
        raise ParameterError(f"input_index must be an int in [0, {system.ninputs - 1}]; got {shown(input_index)}")
    prm = None if params is None else dict(params)  # a StateSpace takes no params (python-control warns)
    w = np.zeros(system.ninputs)

    def rhs(t, x):
        w[input_index] = amplitude * math.sin(omega * t)
        return settled(system.dynamics, t, x, w, prm, where=where)

    where = f"sine of {omega:g} rad/s on input {system.input_labels[input_index]}"
    t_fit = experiment.fit_times(omega)
    t_end = experiment.horizon(omega)
    solver = si.DOP853(rhs, 0.0, np.asarray(x0, dtype=float), t_end, rtol=experiment.rtol, atol=experiment.atol,
                       max_step=2.0 * math.pi / omega / 8.0)
    wall0 = time.perf_counter()
    ys = np.empty((t_fit.size, system.noutputs))
    k, n_steps = 0, 0
    while solver.status == "running":
        msg = solver.step()
        n_steps += 1
        if solver.status == "failed":
            raise FrequencyEstimateError(f"{where}: the integrator failed at t = {solver.t:.6g} s: {msg}")
        if not np.all(np.isfinite(solver.y)):
            raise FrequencyEstimateError(f"{where}: the state became non-finite at t = {solver.t:.6g} s")
        reason = check(solver.t, solver.y) if check is not None else None
        if reason is not None:
            raise FrequencyEstimateError(f"{where}: {reason} at t = {solver.t:.6g} s")
        if k < t_fit.size and t_fit[k] <= solver.t:
            dense = solver.dense_output()
            while k < t_fit.size and t_fit[k] <= solver.t:
                tk = t_fit[k]
                xk = dense(tk)
                w[input_index] = amplitude * math.sin(omega * tk)
                ys[k] = settled(system.output, tk, xk, w, prm, where=where)
                k += 1
        if solver.status == "running" and n_steps >= experiment.max_steps:
            raise FrequencyEstimateError(f"{where}: the step budget max_steps = {experiment.max_steps} ran out at "
                                         f"t = {solver.t:.6g} of {t_end:.6g} s")
        if solver.status == "running" and time.perf_counter() - wall0 > experiment.wall_clock_s:
            raise FrequencyEstimateError(f"{where}: the wall-clock budget wall_clock_s = {experiment.wall_clock_s:g} s "
                                         f"ran out at t = {solver.t:.6g} of {t_end:.6g} s")
    if k < t_fit.size:  # the last sample sits within round-off of the horizon
        raise FrequencyEstimateError(f"{where}: the run ended at t = {solver.t:.17g} s before the fit window's last "
                                     f"sample at {t_fit[k]:.17g} s")
    return t_fit, ys


def _labels(name: str) -> list[str]:
    return [f"{name}[{i}]" for i in range(3)]


def injected_loop(loop: ClosedLoop) -> ct.InterconnectedSystem:
    """``loop`` with a sine input at the plant input and at the measured attitude (module docstring).

    Inputs ``w_u[0..2]`` (added to the plant's ``u`` only) and ``w_xi[0..2]`` [rad] (added to the ``xi`` the
    controller reads); outputs ``u_p``, ``u``, ``xi_m``, ``xi`` (each ``[0..2]``) and the band ``xi_d``,
    ``y_up``, ``y_low``. Its states are the loop's, in the loop's order.
    """
    blocks = {s.name: s for s in loop.system.syslist}
    plant = blocks["plant"]
    n_x = len(plant.output_labels)
    if list(plant.output_labels) != _labels("xi") + _labels("omega") or plant.ninputs != 3:
        raise ParameterError(f"injected_loop: the plant must read u[0..2] and output xi[0..2], omega[0..2]; this "
                             f"loop's plant reads {list(plant.input_labels)} and outputs {list(plant.output_labels)}")

    # The injections live inside the plant block: python-control settles the static signals by passes over the
    # blocks, and a separate junction on xi would hand the controller a stale xi = 0 (outside the band, NaN) on a
    # pass; the plant's outputs depend on its state and the external w only, so they are right on the first pass.
    def update(t, x, v, params):
        return plant.updfcn(t, x, v[0:3] + v[3:6], params)

    def output(t, x, v, params):
        y = np.asarray(plant.outfcn(t, x, v[0:3] + v[3:6], params), dtype=float).reshape(n_x)
        return np.concatenate([y[0:3] + v[6:9], y[3:6], y[0:3], v[0:3] + v[3:6]])

    plant_i = ct.nlsys(
        update, output, inputs=U_NAMES + _labels("w_u") + _labels("w_xi"),
        outputs=_labels("xi") + _labels("omega") + _labels("xi_true") + _labels("u_p"),
        states=list(plant.state_labels), name="plant", params=dict(plant.params),
    )
    # the controller and the observer read the measured xi (= xi_true + w_xi) and u; the plant is driven by u_p
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the controller's diagnostic outputs are left unused
        sys = ct.interconnect(
            [plant_i, blocks["observer"], blocks["controller"], blocks["reference"]],
            inplist=_labels("w_u") + _labels("w_xi"), inputs=_labels("w_u") + _labels("w_xi"),
            outlist=_labels("u_p") + U_NAMES + _labels("xi") + _labels("xi_true") + _labels("xi_d") + _labels("y_up")
            + _labels("y_low"),
            outputs=_labels("u_p") + U_NAMES + _labels("xi_m") + _labels("xi") + _labels("xi_d") + _labels("y_up")
            + _labels("y_low"),
            name="injected_loop", check_unused=False,
        )
    if list(sys.state_labels) != list(loop.state_names):
        raise ParameterError("injected_loop: the injected loop's states are not the loop's (a block was renamed)")
    return sys


@dataclass(frozen=True)
class LoopResponseCheck:
    """The nonlinear loop's estimated loop-at-a-time responses against the linearisation's.

    Attributes
    ----------
    point : {"input", "output"}
        Where the sine was injected (module docstring).
    channels : tuple of int
        The channels (0, 1, 2: pitch, yaw, roll), one run per channel and frequency.
    omega : ndarray
        The frequencies [rad/s].
    amplitude : float
        The sine's amplitude (``u`` units at the input, rad at the output).
    estimate, linear : ndarray, complex, shape (len(channels), len(omega))
        ``l_j(jw)`` of the nonlinear loop (simulated) and of the linearised loop (``loop_at_a_time``).
    cpu_s : float
        The process CPU time the runs took [s].
    """

    point: str
    channels: tuple[int, ...]
    omega: np.ndarray
    amplitude: float
    estimate: np.ndarray
    linear: np.ndarray
    cpu_s: float = 0.0
    runs: int = field(default=0)

    @property
    def relative_error(self) -> np.ndarray:
        """``|l_est - l_lin| / |l_lin|`` per channel and frequency."""
        return np.abs(self.estimate - self.linear) / np.abs(self.linear)

    @property
    def worst(self) -> tuple[float, int, float]:
        """(largest relative error, its channel, its frequency [rad/s])."""
        e = self.relative_error
        i, k = np.unravel_index(int(np.argmax(e)), e.shape)
        return float(e[i, k]), int(self.channels[i]), float(self.omega[k])


def loop_response_check(scenario: Scenario, trim: Trim, L, loop: ClosedLoop, omega, *, point: str = "input",
                        channels=(0, 1, 2), amplitude: float, experiment: SineExperiment | None = None,
                        system: ct.InterconnectedSystem | None = None, eps: float | None = None) -> LoopResponseCheck:
    """Estimate the loop-at-a-time responses of the nonlinear loop at ``trim`` and compare them with ``L``'s.

    Parameters
    ----------
    scenario : Scenario
        The trim scenario (:func:`~.trim.trim_scenario`, autonomous) the trim belongs to.
    trim : Trim
        The operating point the runs start at.
    L : control.StateSpace
        The linearised loop at ``point``: ``L_i`` (3 x 3) at the input, ``L_o`` (6 x 6, xi first) at the output.
    loop : ClosedLoop
        The loop ``trim`` was found on.
    omega : array_like
        Frequencies [rad/s].
    point : {"input", "output"}
    channels : sequence of int
        Channels of ``point`` to inject on (0..2).
    amplitude : float
        The sine's amplitude (``u`` units at the input, rad at the output).
    experiment : SineExperiment, optional
    system : control.InterconnectedSystem, optional
        :func:`injected_loop` of ``loop``, when the caller has it.
    eps : float, optional
        Forward-difference step of the injected loop's linearisation (the periodic start); the project's default.

    Raises
    ------
    FrequencyEstimateError
        A run left the band or failed (the message says which and when).
    """
    if point not in INJECTION_POINTS:
        raise ParameterError(f"point must be one of {tuple(INJECTION_POINTS)}; got {shown(point)}")
    chans = tuple(channels) if isinstance(channels, (tuple, list)) else ()
    if not chans or any(isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c not in (0, 1, 2)
                        for c in chans):
        raise ParameterError(f"channels must be a non-empty sequence of 0, 1, 2 (pitch, yaw, roll); got {shown(channels)}")
    w = np.asarray(omega, dtype=float).ravel()
    if w.size < 1 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ParameterError(f"omega must hold finite frequencies > 0 [rad/s]; got {shown(omega)}")
    amplitude = _positive("amplitude", amplitude, "u units at the input, rad at the output")
    exp = experiment or SineExperiment()
    sys = system or injected_loop(loop)
    prm = loop.params_for(scenario)
    x_star = np.asarray(trim.state, dtype=float)
    n_in = sys.ninputs
    lin = linearize(sys, x_star, np.zeros(n_in), params=prm, eps=eps or LINEARIZE_EPS, name="injected")
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    name_in, after, before = INJECTION_POINTS[point]
    outs = list(sys.output_labels)
    i_xi, i_up, i_low = (np.array([outs.index(f"{n}[{i}]") for i in range(3)]) for n in ("xi", "y_up", "y_low"))

    def band(t, x):
        # on the true attitude (its outputs do not depend on the sine)
        y = settled(sys.output, t, x, np.zeros(n_in), prm, where="the band check")
        if np.any(y[i_xi] >= y[i_up]) or np.any(y[i_xi] <= y[i_low]):
            return "the attitude left its band"
        return None

    cpu0 = time.process_time()
    est = np.empty((len(chans), w.size), dtype=complex)
    linear = np.empty_like(est)
    chans = tuple(int(c) for c in chans)
    for r, j in enumerate(chans):
        col = list(sys.input_labels).index(f"{name_in}[{j}]")
        ia, ib = outs.index(f"{after}[{j}]"), outs.index(f"{before}[{j}]")
        l_lin = loop_at_a_time(L, j)
        linear[r] = np.asarray(l_lin(1j * w)).reshape(-1)
        for k, wk in enumerate(w):
            x0 = x_star + periodic_start(A, B[:, col], wk, amplitude)
            t, y = sine_run(sys, x0, col, wk, amplitude, exp, params=prm, check=band)
            ya, yb = fourier_coefficient(t, y[:, [ia, ib]], wk)
            est[r, k] = -yb / ya
    return LoopResponseCheck(point=point, channels=chans, omega=w, amplitude=amplitude, estimate=est, linear=linear,
                             cpu_s=time.process_time() - cpu0, runs=len(chans) * w.size)
