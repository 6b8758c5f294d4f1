"""The loop as hardware sees it: the scenario's ``[hardware]`` options, each off by default.

The paper's loop (Ning, Liu, Wang and Luo, 2023, eq. (8) with the law (62))
drives the plant with the controller's state ``u(t)`` at once. A real
actuator acts later: :attr:`HardwareParams.input_delay_s` puts a transport
delay between the two (:mod:`.input_delay`). With every option at its
default the loop is the paper's, and a run is bit-identical to one without
the section. :attr:`HardwareParams.torque_limit_nm` saturates the control
torque ``J g(u)`` the plant receives (:func:`saturated_accelerations_into`).
:attr:`HardwareParams.sample_period_s` runs the observer and the law on a
flight computer's clock (:class:`SampleClock`).

The sampled controller
----------------------
A flight computer runs the STDO (46) and the law (62) as difference
equations: at every sample instant ``t_k = k T`` it reads the plant's
outputs, evaluates the observer's and the law's right-hand sides once and
advances their states by forward Euler,

    x_c[k + 1] = x_c[k] + T f_c(t_k, x_c[k], xi(t_k), omega(t_k)),

and holds its outputs (``u[k]``, hence the plant's input ``g(u[k])``: a
zero-order hold) until ``t_{k+1}``. This is what the paper's law implies on
hardware: the law is an ODE in ``u`` (``u' = v``, (62)) and the observer an
ODE (46), so an embedded implementation integrates them with one evaluation
per sample, and forward Euler is the discretisation that uses the measurement
of the instant only (the alternative, integrating the continuous ODE over the
period with the measurement held, needs an ODE solver on board and still
holds ``u``). Both converge to the continuous loop at first order in ``T``
(the ZOH alone is an ``O(T)`` error: an effective delay of ``T / 2``).

The reference generator (the square wave and its prefilter) stays
continuous: it is the exogenous command, and keeping it exact makes the band
the stop conditions check the same as the continuous loop's, so a sampled
run differs from the continuous one only by the controller's sampling (the
law reads the reference at ``t_k``).

In the integrators the observer's and the law's states have zero derivative
between sample instants (the engines zero them), every sample instant is a
segment boundary (like a square-wave breakpoint of the reference:
:func:`kkv_analysis.runs.segments`), and at each boundary the states jump by
the Euler increment computed at the previous instant, before the stop
conditions are checked on the state after the jump. The plant stays
continuous and its event location exact within each step. The law's
recorded diagnostics other than the command (``e1``, ``e2``, ``e3``, ``v``,
...) are what the law computes from the loop's signals at the output time,
so between the instants they are not held: at an instant they are the values
the flight computer used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..parameters import Validated, param
from .kernel import kernel

__all__ = ["HardwareParams", "SampleClock", "saturated_accelerations_into"]


@kernel
def saturated_accelerations_into(ws: np.ndarray, i_g: int, n: int, J, limit) -> None:
    """Clip the actuator's output ``g`` (``ws[i_g:i_g + n]``, rad/s^2) so that the torque ``J_i g_i`` of (8) stays
    within ``+-limit_i`` [N m] (``limit_i = 0``: no limit on that axis). In place; both engines call it."""
    for i in range(n):
        if limit[i] > 0.0:
            g_max = limit[i] / J[i]
            if ws[i_g + i] > g_max:
                ws[i_g + i] = g_max
            elif ws[i_g + i] < -g_max:
                ws[i_g + i] = -g_max


@dataclass(frozen=True)
class HardwareParams(Validated):
    """What the hardware adds to the loop of (8), (62) (every option off by default)."""

    section = "hardware"
    input_delay_s: float = param(
        0.0, domain="nonneg", unit="s",
        doc="transport delay tau of the control input: the plant is actuated by u(t - tau), the observer and the "
            "law see u(t) (0: none; the adaptive step is limited to tau)",
    )

    torque_limit_nm: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), shape=(3,), domain="nonneg", unit="N m",
        doc="saturation of the control torque J g(u) of (8) per axis [z, y, x]: |J_i g_i| within the limit of axis i (0: none)",
    )

    sample_period_s: float = param(
        0.0, domain="nonneg", unit="s",
        doc="sample period T of the flight computer: the observer (46) and the law (62) are advanced by forward "
            "Euler at t_k = k T and their outputs held (zero-order hold) in between; the plant stays continuous "
            "(0: continuous controller)",
    )

    @property
    def sampled(self) -> bool:
        """Whether the observer and the law run at a sample period (``sample_period_s > 0``)."""
        return self.sample_period_s > 0.0

    @property
    def torque_limited(self) -> bool:
        """Whether any axis' control torque is saturated."""
        return any(v > 0.0 for v in self.torque_limit_nm)

    @property
    def delayed(self) -> bool:
        """Whether the plant's input is delayed (``input_delay_s > 0``)."""
        return self.input_delay_s > 0.0


@dataclass(frozen=True)
class SampleClock:
    """The sample instants ``t_k = k T`` of a sampled controller over a run's horizon (module docstring).

    Parameters
    ----------
    period : float
        The sample period ``T`` [s], > 0 (``hardware.sample_period_s``).
    """

    period: float

    def __post_init__(self):
        if not (np.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f"SampleClock: period must be a finite number > 0 s; got {self.period!r}")

    #: relative distance (in periods) under which a time is taken for a sample instant: k T in floating point
    #: and a reference breakpoint at the same instant differ by a few ulps
    TOLERANCE = 1e-9

    def instants(self, t_final: float, breakpoints=()) -> list[float]:
        """The sample instants ``k T`` in (0, t_final), those within :attr:`TOLERANCE` periods of one of
        ``breakpoints`` (or of ``t_final``) left out, so that no segment is a sliver of a few ulps: that breakpoint
        is the instant."""
        T = self.period
        t = T * np.arange(1, int(np.ceil(t_final / T)) + 1, dtype=float)
        t = t[t < t_final]
        near = np.sort(np.asarray([*breakpoints, t_final], dtype=float))
        j = np.searchsorted(near, t)
        below, above = near[np.maximum(j - 1, 0)], near[np.minimum(j, near.size - 1)]
        close = (np.abs(below - t) <= self.TOLERANCE * T) | (np.abs(above - t) <= self.TOLERANCE * T)
        return t[~close].tolist()

    def is_instant(self, t: float) -> bool:
        """Whether ``t`` is a sample instant (to :attr:`TOLERANCE` periods), ``t = 0`` included."""
        k = round(t / self.period)
        return abs(t - k * self.period) <= self.TOLERANCE * self.period
