"""The whole margin set of the closed loop at one operating point: trim, linearise, break, measure.

:func:`analyse_operating_point` chains the groundwork of this package for
one constant reference attitude:

1. :func:`~.trim.trim_scenario` freezes the time-varying terms,
   :func:`~.trim.trim_plant` trims the plant alone at rest at the
   reference (the u that balances the disturbance; recorded, also when it
   fails: then the closed loop has no equilibrium either) and
   :func:`~.trim.trim_closed_loop` finds the closed loop's operating point (residual
   below ``trim_tol`` or a :class:`~.trim.TrimError`, recorded as the
   point's diagnosis, never as numbers);
2. :func:`~.trim.linearize_closed_loop` and
   :func:`~.loops.plant_and_controller` linearise the whole loop and its
   two sides; the eigenvalues of the former are matched to the poles
   rebuilt from ``L_i = -K P`` and ``L_o = -P K``
   (:func:`~.loops.compare_poles`);
3. nominal stability first (:func:`~.margins.stability`): an unstable
   loop is recorded as ``"unstable"``, one with a closed-loop pole within
   the stability tolerance of the imaginary axis (an undamped observer,
   ``k_d = 0``) as ``"marginal"``, the tolerance stated in the diagnosis;
   neither is asymptotically stable, so no margin of the study's set is
   computed for them (a marginal loop's disk margins are 0 by definition;
   :mod:`.margins` still gives a user the margins of a marginal loop);
4. at the plant input (3 channels) and the plant output (6 channels):
   loop-at-a-time classical margins (gain, phase, delay with their
   frequencies), the gain range of one gain on every channel at once
   (:func:`~.margins.uniform_gain_margin`: at the plant input, a plant
   actuator slope ``k`` times the model's on all axes), loop-at-a-time and
   multi-loop disk margins for every skew
   in ``sigmas``, and the peaks of the singular values of S and T; and the
   simultaneous input-and-output disk margin for every skew.

:func:`worst_margins` reduces a result to the handful of numbers a sweep
plots and an envelope tests. Its definitions (the study's thresholds refer
to them):

* ``gain_margin_db``: the least gain change, up or down, in dB, that
  destabilises one loop with the others closed: ``min over channels of
  min(20 log10 k_upper, -20 log10 k_lower)``;
* ``phase_margin_deg``: the least phase change of either sign: ``min over
  channels and gain crossovers of |PM_k|`` (a stable loop may have a
  crossover with negative ``PM_k``; turning the phase by ``PM_k`` either way
  destabilises it all the same);
* ``delay_margin_s``: ``min over channels`` of the delay margin;
* ``disk_alpha_*``: the disk margin at the balanced skew ``sigma = 0``,
  loop-at-a-time (worst channel), multi-loop, and simultaneous.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..closed_loop import ClosedLoop, build_closed_loop
from ..errors import ParameterError
from ..report.jsonio import to_jsonable
from ..scenario import Scenario
from . import margins as mg
from .jacobian import BlockMemo
from .loops import U_NAMES, Y_NAMES, compare_poles, closed_loop_poles_from_loop, input_loop, output_loop, plant_and_controller
from .trim import (
    DISTURBANCE_MODES, LINEARIZE_EPS, TrimError, linearize_closed_loop, trim_closed_loop, trim_plant, trim_scenario,
)

__all__ = [
    "MarginSettings",
    "OperatingPoint",
    "analyse_operating_point",
    "worst_margins",
    "WORST_KEYS",
    "INPUT_CHANNELS",
    "OUTPUT_CHANNELS",
    "mode_at",
    "without_frozen_states",
    "sigma_key",
]

#: Channel labels at the plant input u (torque command on each body axis) and output y = [xi, omega].
INPUT_CHANNELS = tuple(f"{n} (u on the {a} axis)" for n, a in zip(U_NAMES, ("pitch", "yaw", "roll")))
OUTPUT_CHANNELS = (
    "xi[0] (theta, pitch)", "xi[1] (psi, yaw)", "xi[2] (gamma, roll)",
    "omega[0] (wz)", "omega[1] (wy)", "omega[2] (wx)",
)
assert len(OUTPUT_CHANNELS) == len(Y_NAMES)

#: The reduced margins of :func:`worst_margins`, in the order the study tabulates them.
WORST_KEYS = (
    "gain_margin_db_input", "gain_margin_db_output",
    "phase_margin_deg_input", "phase_margin_deg_output",
    "delay_margin_s_input", "delay_margin_s_output",
    "disk_alpha_lat_input", "disk_alpha_lat_output",
    "disk_alpha_multi_input", "disk_alpha_multi_output",
    "disk_alpha_input_output",
)


@dataclass(frozen=True)
class MarginSettings:
    """How one operating point is analysed (validated).

    Attributes
    ----------
    omega : ndarray
        Frequency grid [rad/s] of every margin, singular-value and loop
        response (at least 3 finite frequencies > 0; ``w = 0`` and ``w =
        inf`` are always added by the disk margins).
    sigmas : tuple of float
        Disk-margin skews; 0 (balanced) is always included, first.
    disturbance : {"none", "constant"}
        How the disturbance is frozen at trim (:func:`~.trim.trim_scenario`).
    trim_tol : float
        Largest accepted trim residual ``||f(x)||_inf``.
    refine : bool
        Refine each disk margin's worst frequency beyond the grid.
    eps : float
        Forward-difference step of the linearisations.
    """

    omega: np.ndarray
    sigmas: tuple[float, ...] = (0.0,)
    disturbance: str = "constant"
    trim_tol: float = 1e-9
    refine: bool = True
    eps: float = LINEARIZE_EPS

    def __post_init__(self) -> None:
        w = np.unique(np.asarray(self.omega, dtype=float).ravel())
        if w.size < 3 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ParameterError(
                f"omega: need at least 3 finite frequencies > 0 [rad/s]; got {np.asarray(self.omega).size} values "
                f"in [{np.min(self.omega) if np.size(self.omega) else 'none'}, "
                f"{np.max(self.omega) if np.size(self.omega) else 'none'}]"
            )
        object.__setattr__(self, "omega", w)
        sig = []
        for s in (0.0, *tuple(self.sigmas)):
            s = float(s)
            if not (math.isfinite(s) and -2.0 <= s <= 2.0):
                raise ParameterError(f"sigmas: each skew must be finite in [-2, 2] (Seiler et al. 2020); got {s!r}")
            if s not in sig:
                sig.append(s)
        object.__setattr__(self, "sigmas", tuple(sig))
        if self.disturbance not in DISTURBANCE_MODES:
            raise ParameterError(f"disturbance: must be one of {DISTURBANCE_MODES}; got {self.disturbance!r}")
        if not (isinstance(self.trim_tol, (int, float)) and 0 < self.trim_tol < 1):
            raise ParameterError(f"trim_tol: must be in (0, 1); got {self.trim_tol!r}")
        if not (isinstance(self.eps, (int, float)) and 0 < self.eps < 1e-3):
            raise ParameterError(f"eps: must be in (0, 1e-3); got {self.eps!r}")


@dataclass
class OperatingPoint:
    """Everything measured at one operating point.

    ``status`` is ``"stable"``, ``"marginal"`` or ``"unstable"`` (nominal
    closed loop, :func:`~.margins.stability`; margins only when stable) or
    ``"trim_failed"`` (``diagnosis`` says why; nothing else).
    ``P``, ``K``, ``L_i``, ``L_o`` are kept for figures and are not in
    :meth:`to_dict`; nor are the wall times: ``elapsed_s``, ``timings_s`` (per
    stage: trim, linearise, input, output, input_output) and
    ``timings_parts_s`` (per part of the input and output stages: classical,
    uniform_gain, disk_multi_loop, disk_loop_at_a_time, sigma).
    """

    reference_deg: tuple[float, float, float]
    status: str
    diagnosis: str = ""
    trim: dict = field(default_factory=dict)
    plant_trim: dict = field(default_factory=dict)
    frozen_states: list = field(default_factory=list)
    max_real_pole: float | None = None
    poles: np.ndarray | None = None
    pole_check: dict = field(default_factory=dict)
    input: dict = field(default_factory=dict)
    output: dict = field(default_factory=dict)
    input_output: dict = field(default_factory=dict)
    worst_mode: dict = field(default_factory=dict)
    elapsed_s: float = 0.0
    timings_s: dict = field(default_factory=dict)
    timings_parts_s: dict = field(default_factory=dict)
    P: Any = None
    K: Any = None
    L_i: Any = None
    L_o: Any = None

    @property
    def stable(self) -> bool:
        return self.status == "stable"

    def to_dict(self) -> dict:
        """Plain JSON-able record (the study's JSON holds one per operating point)."""
        out = {
            "reference_deg": list(self.reference_deg),
            "status": self.status,
            "diagnosis": self.diagnosis,
            "trim": self.trim,
            "plant_trim": self.plant_trim,
            "frozen_states": list(self.frozen_states),
            "max_real_pole": self.max_real_pole,
            "n_poles": None if self.poles is None else int(self.poles.size),
            "pole_check": self.pole_check,
            "input": self.input,
            "output": self.output,
            "input_output": self.input_output,
            "worst_mode": self.worst_mode,
            "worst": worst_margins(self),
        }  # elapsed_s and timings_s stay attributes: a record holds results, not wall times (same inputs, same bytes)
        return to_jsonable(out)


def sigma_key(sigma: float) -> str:
    """The key of a skew's disk margins in a record, e.g. ``"sigma=0"``."""
    return f"sigma={sigma:g}"


def _disk_record(d: mg.DiskMargin) -> dict:
    rec = d.to_dict()
    rec.pop("per_channel", None)
    return rec


def _loop_point(L: ct.StateSpace, channels: tuple[str, ...], settings: MarginSettings,
                uniform: mg.UniformGainMargin | None = None, timings: dict | None = None) -> dict:
    """Margins at one loop-breaking point (the nominal loop is known to be stable); ``uniform``: the loop's
    :func:`~.margins.uniform_gain_margin` when the caller has it (computed here otherwise); ``timings``: a
    dict that gets the wall time [s] of each part (``classical``, ``uniform_gain``, ``disk_multi_loop``,
    ``disk_loop_at_a_time``, ``sigma``)."""
    clock = {} if timings is None else timings
    w = settings.omega
    t = time.perf_counter()
    classical = mg.loop_at_a_time_margins(L, omega=w)
    clock["classical"] = time.perf_counter() - t
    t = time.perf_counter()
    uniform = uniform if uniform is not None else mg.uniform_gain_margin(L)
    clock["uniform_gain"] = time.perf_counter() - t
    t = time.perf_counter()
    multis = mg.disk_margins_mimo(L, settings.sigmas, omega=w, refine=settings.refine)
    clock["disk_multi_loop"] = time.perf_counter() - t
    t = time.perf_counter()
    disk: dict[str, dict] = {}
    for sigma, multi in zip(settings.sigmas, multis):
        lat = [mg.disk_margin(L, sigma=sigma, omega=w, refine=settings.refine, loop="siso", channel=i)
               for i in range(L.ninputs)]
        disk[sigma_key(sigma)] = {
            "loop_at_a_time": [_disk_record(d) for d in lat],
            "multi_loop": _disk_record(multi),
        }
    clock["disk_loop_at_a_time"] = time.perf_counter() - t
    t = time.perf_counter()
    sv = mg.sigma_plot_data(L, w)
    clock["sigma"] = time.perf_counter() - t
    return {
        "channels": list(channels),
        "classical": [c.to_dict() for c in classical],
        "uniform_gain": uniform.to_dict(),
        "disk": disk,
        "peak_sigma_S": sv.peak_S, "peak_sigma_S_frequency": sv.peak_S_frequency,
        "peak_sigma_T": sv.peak_T, "peak_sigma_T_frequency": sv.peak_T_frequency,
    }


def analyse_operating_point(
    scenario: Scenario,
    *,
    reference_deg,
    settings: MarginSettings,
    loop: ClosedLoop | None = None,
) -> OperatingPoint:
    """Trim, linearise and measure every margin at one constant reference attitude.

    Parameters
    ----------
    scenario : Scenario
        Vehicle, gains, actuator, band and solver; its time-varying terms
        are frozen by :func:`~.trim.trim_scenario` (``settings.disturbance``).
    reference_deg : sequence of 3 floats
        ``[pitch, yaw, roll]`` [deg].
    settings : MarginSettings
    loop : ClosedLoop, optional
        A python-control loop of the same structure, to reuse.

    Returns
    -------
    OperatingPoint
        ``status = "trim_failed"`` with the :class:`~.trim.TrimError` text
        when no operating point reaches ``settings.trim_tol``.
    """
    t0 = time.perf_counter()
    ref = tuple(float(v) for v in np.asarray(reference_deg, dtype=float).reshape(-1))
    s = trim_scenario(scenario, reference_deg=ref, disturbance=settings.disturbance)
    loop = loop or build_closed_loop(s)
    timings: dict[str, float] = {}
    try:
        pt = trim_plant(s, tol=settings.trim_tol, loop=loop)
        plant_trim = {"status": "trimmed", "residual_inf": pt.residual, "tol": pt.tol, "method": pt.method,
                      "u": pt.u.tolist(), "g_u": pt.g_u.tolist(), "dg_du": pt.dg_du.tolist(), "eta": pt.eta}
    except TrimError as exc:
        plant_trim = {"status": "trim_failed", "diagnosis": str(exc)}
    try:
        trim = trim_closed_loop(s, tol=settings.trim_tol, loop=loop)
    except TrimError as exc:
        return OperatingPoint(reference_deg=ref, status="trim_failed", diagnosis=str(exc), plant_trim=plant_trim,
                              elapsed_s=time.perf_counter() - t0)
    timings["trim"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    memo = BlockMemo()  # the closed loop's block evaluations serve P's and K's linearisations too
    lin = linearize_closed_loop(s, trim, eps=settings.eps, loop=loop, memo=memo)
    P, K = plant_and_controller(s, trim, eps=settings.eps, loop=loop, memo=memo)
    K, frozen = without_frozen_states(K)
    frozen_set = set(frozen)
    keep = [i for i, n in enumerate(loop.state_names) if n not in frozen_set]
    Li, Lo = input_loop(P, K), output_loop(P, K)
    eig = np.linalg.eigvals(np.asarray(lin.A)[np.ix_(keep, keep)])
    pole_check = {
        "input": compare_poles(eig, closed_loop_poles_from_loop(Li)).summary(),
        "output": compare_poles(eig, closed_loop_poles_from_loop(Lo)).summary(),
    }
    timings["linearise"] = time.perf_counter() - t1
    statuses = [mg.stability(Li), mg.stability(Lo)]
    status = next((st for st in ("unstable", "marginal") if any(x[0] == st for x in statuses)), "stable")
    tol = max(x[2] for x in statuses)
    point = OperatingPoint(
        reference_deg=ref, status=status, trim=trim.summary(),
        plant_trim=plant_trim, frozen_states=list(frozen),
        max_real_pole=float(np.max(eig.real)), poles=eig, pole_check=pole_check, P=P, K=K, L_i=Li, L_o=Lo,
    )
    if status == "marginal":
        point.diagnosis = (
            f"the linearised closed loop is marginally stable, not asymptotically: a pole lies within the stability "
            f"tolerance {tol:.3g} 1/s of the imaginary axis (largest real part {point.max_real_pole:.4g} 1/s; "
            f"tolerance = {mg.STABILITY_RTOL:g} max(1, ||A_cl||)); its disk margins are 0 and the study's margins "
            "are not computed"
        )
    elif not point.stable:
        point.diagnosis = (
            f"the linearised closed loop is not stable: largest real part of its poles {point.max_real_pole:.4g} 1/s "
            f"(stability needs every pole left of -{tol:.3g} 1/s = -{mg.STABILITY_RTOL:g} max(1, ||A_cl||)); "
            "margins are not defined"
        )
    else:
        t2 = time.perf_counter()
        parts: dict[str, dict] = {"input": {}, "output": {}}
        # one gain k on every channel: det(I + k K P) = det(I + k P K), so k at the plant input and k at the
        # plant output close the same loop (the scalar commutes round it) and have the same stable range
        uniform = mg.uniform_gain_margin(Li)
        t_uniform = time.perf_counter() - t2
        point.input = _loop_point(Li, INPUT_CHANNELS, settings, uniform, timings=parts["input"])
        parts["input"]["uniform_gain"] = t_uniform
        timings["input"] = time.perf_counter() - t2
        t3 = time.perf_counter()
        point.output = _loop_point(Lo, OUTPUT_CHANNELS, settings, uniform, timings=parts["output"])
        parts["output"]["uniform_gain"] = 0.0  # the input's (same loop)
        timings["output"] = time.perf_counter() - t3
        t4 = time.perf_counter()
        point.input_output = {
            sigma_key(sigma): _disk_record(d)
            for sigma, d in zip(settings.sigmas, mg.simultaneous_disk_margins(
                P, -K, settings.sigmas, omega=settings.omega, refine=settings.refine))
        }
        timings["input_output"] = time.perf_counter() - t4
        point.timings_parts_s = parts
        w_worst = float(point.input_output[sigma_key(0.0)]["frequency"])
        point.worst_mode = mode_at(np.asarray(lin.A)[np.ix_(keep, keep)], [loop.state_names[i] for i in keep], w_worst)
    point.timings_s = timings
    point.elapsed_s = time.perf_counter() - t0
    return point


FROZEN_RTOL = 1e-13


def without_frozen_states(K: ct.StateSpace) -> tuple[ct.StateSpace, list[str]]:
    """``K`` without its *frozen* states, and their names.

    A state whose row of ``A`` and of ``B`` is zero (to ``FROZEN_RTOL`` of the
    largest entry) has ``x' = 0`` whatever happens: it is a constant, not a
    dynamic state -- the adaptive estimates of the law without adaptation
    (``eta_G = eta_Theta = 0``) are. Kept, each would put a pole at exactly 0
    in the closed loop and make every such loop "not stable"; removed, the
    realisation describes the same input-output map and the same motion (a
    deviation of a constant from its trim value is zero for all time). The
    study records the names it removed.
    """
    A, B = np.asarray(K.A), np.asarray(K.B)
    if not K.nstates:
        return K, []
    scale = max(float(np.max(np.abs(A))) if A.size else 0.0, float(np.max(np.abs(B))) if B.size else 0.0, 1.0)
    row = np.maximum(np.max(np.abs(A), axis=1), np.max(np.abs(B), axis=1) if B.size else 0.0)
    frozen = row <= FROZEN_RTOL * scale
    if not np.any(frozen):
        return K, []
    keep = ~frozen
    names = list(K.state_labels)
    red = ct.ss(A[np.ix_(keep, keep)], B[keep], np.asarray(K.C)[:, keep], K.D, name=K.name,
                inputs=K.input_labels, outputs=K.output_labels, states=[n for n, k in zip(names, keep) if k])
    return red, [n for n, f in zip(names, frozen) if f]


def mode_at(A: np.ndarray, state_names: list[str], w: float, top: int = 4) -> dict:
    """The closed-loop mode nearest ``j w`` and the states that take part in it.

    Participation factors (Perez-Arriaga, Verghese and Schweppe 1982):
    ``p_k = |v_k u_k|`` for the right eigenvector ``v`` and left eigenvector
    ``u`` of that eigenvalue, normalised to sum 1; summed per block (the
    state-name prefix before ``_``) and listed for the ``top`` states. It
    names the part of the loop a worst-case frequency belongs to. When no
    pole lies within 30 % of ``j w`` (a broad peak, not one mode's), only a
    ``note`` saying so is returned.
    """
    import scipy.linalg as sl

    if not math.isfinite(w):
        return {}
    lam, left, right = sl.eig(A, left=True, right=True)
    i = int(np.argmin(np.abs(lam - 1j * w)))
    if abs(lam[i] - 1j * w) > 0.3 * max(w, 1.0):
        # no pole near j w: the worst frequency is not set by one lightly damped mode
        return {"frequency": w, "note": f"no closed-loop pole within 30 % of j {w:.4g} rad/s (nearest "
                f"{complex(lam[i]).real:.4g} {complex(lam[i]).imag:+.4g}j)"}
    part = np.abs(right[:, i] * left[:, i].conj())
    part = part / part.sum() if part.sum() > 0 else part
    blocks: dict[str, float] = {}
    for name, v in zip(state_names, part):
        b = name.split("_", 1)[0]
        blocks[b] = blocks.get(b, 0.0) + float(v)
    order = np.argsort(-part)[:top]
    pole = complex(lam[i])
    return {
        "frequency": w,
        "pole_real": pole.real, "pole_imag": abs(pole.imag),
        "damping": -pole.real / abs(pole) if abs(pole) > 0 else 1.0,
        "blocks": {k: blocks[k] for k in sorted(blocks, key=lambda b: -blocks[b])},
        "states": {state_names[k]: float(part[k]) for k in order},
    }


def _classical_worst(records: list[dict]) -> tuple[float, float, float]:
    """(gain margin dB, |phase margin| deg, delay margin s), worst over channels (module docstring)."""
    gm, pm, dm = math.inf, math.inf, math.inf
    for c in records:
        up, low = float(c["gain_margin_upper"]), float(c["gain_margin_lower"])
        up_db = math.inf if not math.isfinite(up) else 20.0 * math.log10(up)
        low_db = math.inf if low <= 0.0 else -20.0 * math.log10(low)
        gm = min(gm, up_db, low_db)
        pms = [abs(float(p)) for p in c["phase_margins_deg"]]
        pm = min([pm, *pms])
        dm = min(dm, float(c["delay_margin_s"]))
    return gm, pm, dm


def worst_margins(point: OperatingPoint) -> dict[str, float | None]:
    """The reduced margins of a point (module docstring); all None unless the point is stable."""
    if not point.stable:
        return {k: None for k in WORST_KEYS}
    out: dict[str, float | None] = {}
    for side, rec in (("input", point.input), ("output", point.output)):
        gm, pm, dm = _classical_worst(rec["classical"])
        out[f"gain_margin_db_{side}"] = gm
        out[f"phase_margin_deg_{side}"] = pm
        out[f"delay_margin_s_{side}"] = dm
        balanced = rec["disk"][sigma_key(0.0)]
        out[f"disk_alpha_lat_{side}"] = min(float(d["alpha"]) for d in balanced["loop_at_a_time"])
        out[f"disk_alpha_multi_{side}"] = float(balanced["multi_loop"]["alpha"])
    out["disk_alpha_input_output"] = float(point.input_output[sigma_key(0.0)]["alpha"])
    return {k: out[k] for k in WORST_KEYS}
