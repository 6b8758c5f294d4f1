"""Result types of the margin functions (:mod:`.margins`): frozen dataclasses, NaN for undefined numbers."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from kkv_analysis.report.jsonio import to_jsonable

from .lti import _NAN, DEFINED_STATUSES

class _Result:
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (non-finite floats as "inf"/"-inf"/"nan")."""
        return to_jsonable(dataclasses.asdict(self))

    @property
    def stable(self) -> bool:
        """True iff the nominal closed loop is stable (not marginal, not unstable)."""
        return self.status == "stable"

    @property
    def defined(self) -> bool:
        """True iff the margins are numbers: the nominal loop is stable or marginal."""
        return self.status in DEFINED_STATUSES


@dataclass(frozen=True)
class ClassicalMargins(_Result):
    """Gain, phase and delay margins of a SISO loop (see module docstring).

    Attributes
    ----------
    status : str
        ``"stable"``, ``"marginal"`` or ``"unstable"`` (nominal closed loop,
        :func:`stability`). When ``"unstable"`` every margin below is NaN.
    max_real_pole : float
        Largest real part of the closed-loop poles [1/s] (``-inf`` if the
        loop has no states); in discrete time the largest ``|p| - 1``.
    stability_tolerance : float
        The tolerance the status was decided with (:data:`STABILITY_RTOL`
        times ``max(1, ||A_cl||)``).
    gain_margin, gain_margin_db, gain_margin_frequency : float
        The gain margin nearer to 0 dB: a factor (> 1 upper, < 1 lower),
        in dB (negative for a lower margin), and its phase-crossover
        frequency [rad/s]. ``inf`` / ``inf`` dB / NaN frequency when the
        loop has no phase crossover at all.
    gain_margin_upper, gain_margin_upper_frequency : float
        Smallest critical gain above 1 (``inf`` if none) and its frequency.
    gain_margin_lower, gain_margin_lower_frequency : float
        Largest critical gain below 1 (``0.0`` if none) and its frequency.
    phase_margin_deg, phase_margin_frequency : float
        Phase margin of least magnitude [deg] and its gain crossover [rad/s]
        (``inf`` / NaN if ``|L|`` never crosses 1).
    delay_margin_s, delay_margin_frequency : float
        ``min_k PM_k^+ / w_k`` [s] and the crossover attaining it; 0 at
        ``w = inf`` when ``|L(j inf)| >= 1`` (``delay_margin_note``).
    delay_margin_samples : float
        The delay margin in sampling periods, ``delay_margin_s / dt``, for a
        discrete loop (NaN in continuous time).
    delay_margin_note : str
        Why the delay margin is what it is when not by the formula.
    stability_margin, stability_margin_frequency : float
        ``min_w |1 + L(jw)|``, the distance of the Nyquist curve to -1 (the
        S-based disk margin of a SISO loop), and where it is reached
        [rad/s]: ``1 / ||S||_inf`` computed as a norm
        (:func:`~.gang_of_four.hinf_norm`), not read off the grid; 0 for a
        marginal loop.
    high_frequency_gain : float
        ``|L(j inf)| = |D|`` (continuous time; NaN in discrete time).
    dt : float
        Sampling period [s] (0 for a continuous-time loop).
    gain_crossovers, phase_margins_deg : tuple of float
        All gain crossovers [rad/s] and ``PM_k`` [deg] at each.
    phase_crossovers, critical_gains : tuple of float
        All phase crossovers [rad/s] and the critical gains there.
    """

    status: str
    max_real_pole: float
    stability_tolerance: float = _NAN
    gain_margin: float = _NAN
    gain_margin_db: float = _NAN
    gain_margin_frequency: float = _NAN
    gain_margin_upper: float = _NAN
    gain_margin_upper_frequency: float = _NAN
    gain_margin_lower: float = _NAN
    gain_margin_lower_frequency: float = _NAN
    phase_margin_deg: float = _NAN
    phase_margin_frequency: float = _NAN
    delay_margin_s: float = _NAN
    delay_margin_frequency: float = _NAN
    delay_margin_note: str = ""
    delay_margin_samples: float = _NAN
    stability_margin: float = _NAN
    stability_margin_frequency: float = _NAN
    high_frequency_gain: float = _NAN
    dt: float = 0.0
    gain_crossovers: tuple[float, ...] = ()
    phase_margins_deg: tuple[float, ...] = ()
    phase_crossovers: tuple[float, ...] = ()
    critical_gains: tuple[float, ...] = ()


@dataclass(frozen=True)
class DiskMargin(_Result):
    """Disk margin and the gain/phase margins of its disk.

    Attributes
    ----------
    status : str
        ``"stable"``, ``"marginal"`` or ``"unstable"``; when unstable all
        numbers are NaN.
    loop : str
        ``"siso"`` (SISO loop, or one channel of a MIMO loop with the others
        closed), ``"mimo"`` (multi-loop) or ``"input-output"``
        (simultaneous perturbations at plant input and output).
    channel : int or None
        Channel of a loop-at-a-time margin (the worst one when computed over
        all channels); None when the margin is not one channel's.
    sigma : float
        Skew.
    alpha : float
        Disk margin (exact for SISO; a lower bound, from the mu upper bound,
        otherwise -- see ``exact``).
    alpha_upper : float
        Upper bound on the disk margin (``1 / mu_lower`` at the worst
        frequency); equal to ``alpha`` for SISO.
    exact : bool
        True when the bounds met at the true worst frequency: ``alpha_upper
        <= alpha (1 + EXACT_RTOL)`` (always for SISO) at a peak the
        refinement located (it converged there within its evaluation budget,
        or the peak is at ``w = inf``). False without refinement: the bounds
        then hold at the grid's worst point, not at the loop's.
    frequency : float
        Worst-case frequency [rad/s] after refinement (may be ``inf``).
    grid_alpha, grid_frequency : float
        The grid minimum before refinement.
    gain_margin_min, gain_margin_max : float
        The gain interval ``[gmin, gmax]`` of the disk (factors;
        :func:`disk_gain_phase`).
    gain_margin_min_db, gain_margin_max_db : float
        The same in dB (``-inf`` when ``gmin = 0``, ``inf`` when unbounded).
    gain_margin_db : float
        One disk gain margin: ``min(-dB(gmin), dB(gmax))`` [dB], the smaller
        change either way.
    phase_margin_deg : float
        Disk phase margin [deg] (``+-`` this much phase is tolerated).
    stability_tolerance : float
        The tolerance of the nominal-stability decision.
    dt : float
        Sampling period [s] (0 for continuous time).
    method : str
        How ``alpha`` was computed.
    per_channel : tuple of DiskMargin
        The loop-at-a-time margins of every channel when the worst one was
        asked for (``loop="siso"`` on a MIMO loop); empty otherwise.
    loop_at_a_time : tuple of DiskMargin
        For a multi-loop margin asked for without ``loop=``: every channel's
        loop-at-a-time margin (the optimistic numbers, beside the multi-loop
        ``alpha``); empty otherwise.
    """

    status: str
    loop: str
    channel: int | None
    sigma: float
    alpha: float = _NAN
    alpha_upper: float = _NAN
    exact: bool = False
    frequency: float = _NAN
    grid_alpha: float = _NAN
    grid_frequency: float = _NAN
    gain_margin_min: float = _NAN
    gain_margin_max: float = _NAN
    gain_margin_min_db: float = _NAN
    gain_margin_max_db: float = _NAN
    gain_margin_db: float = _NAN
    phase_margin_deg: float = _NAN
    stability_tolerance: float = _NAN
    dt: float = 0.0
    method: str = ""
    per_channel: tuple[DiskMargin, ...] = ()
    loop_at_a_time: tuple[DiskMargin, ...] = ()

    @property
    def alpha_loop_at_a_time(self) -> float:
        """The smallest loop-at-a-time margin held in ``loop_at_a_time`` (or ``per_channel``); NaN if none."""
        per = self.loop_at_a_time or self.per_channel
        return min(d.alpha for d in per) if per else _NAN


@dataclass(frozen=True)
class DiskMarginCurve(_Result):
    """The disk margin as a function of frequency (:func:`disk_margin_curve`).

    Attributes
    ----------
    status : str
        Nominal stability (NaN arrays when unstable).
    loop : str
        ``"siso"``, ``"mimo"`` or ``"input-output"``.
    sigma : float
        Skew.
    omega : ndarray
        Frequencies [rad/s].
    alpha : ndarray
        ``1 / mu(M(j w))`` at each frequency (multi-loop: from the mu upper
        bound, so a lower bound on the margin at that frequency).
    gain_margin_min, gain_margin_max, phase_margin_deg : ndarray
        The disk's gain interval (factors) and phase margin [deg] at each
        frequency.
    gain_margin_db : ndarray
        The disk gain margin at each frequency, ``min(-dB(gmin), dB(gmax))``
        [dB] (the smaller change either way, as :attr:`DiskMargin.gain_margin_db`).
    """

    status: str
    loop: str
    sigma: float
    omega: np.ndarray
    alpha: np.ndarray
    gain_margin_min: np.ndarray
    gain_margin_max: np.ndarray
    phase_margin_deg: np.ndarray
    gain_margin_db: np.ndarray | None = None


@dataclass(frozen=True)
class UniformGainMargin(_Result):
    """The range of one gain on every channel at once that keeps the loop stable (:func:`uniform_gain_margin`).

    Attributes
    ----------
    status : str
        Nominal stability; NaN numbers when unstable.
    k_lower, k_upper : float
        The stable range ``(k_lower, k_upper)`` containing 1 (0 and ``inf``
        when no limit is found within ``1 / searched_to .. searched_to``).
    k_lower_db, k_upper_db : float
        The same in dB.
    searched_to : float
        The search limit ``k_max``.
    """

    status: str
    k_lower: float = _NAN
    k_upper: float = _NAN
    k_lower_db: float = _NAN
    k_upper_db: float = _NAN
    searched_to: float = _NAN


@dataclass(frozen=True)
class SigmaData(_Result):
    """Singular values of S and T of one loop over a frequency grid.

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Frequencies [rad/s].
    sigma_S, sigma_T : ndarray, shape (N, m)
        Singular values of ``S(jw)`` and ``T(jw)``, descending.
    peak_S, peak_T : float
        Grid maxima of the largest singular value (grid estimates of the
        H-infinity norms).
    peak_S_frequency, peak_T_frequency : float
        Where they occur [rad/s].
    """

    omega: np.ndarray
    sigma_S: np.ndarray
    sigma_T: np.ndarray
    peak_S: float
    peak_T: float
    peak_S_frequency: float
    peak_T_frequency: float


@dataclass(frozen=True)
class LoopResponse(_Result):
    """Bode and Nyquist data of a SISO loop over a grid.

    Attributes
    ----------
    omega : ndarray
        Frequencies [rad/s].
    magnitude_db, phase_deg : ndarray
        Bode magnitude [dB] and unwrapped phase [deg].
    real, imag : ndarray
        Nyquist plot (positive frequencies).
    """

    omega: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    real: np.ndarray
    imag: np.ndarray

