"""Reference block: the square-wave attitude commands of Section 4 and the band.

Section 4: ``theta_d = 10 square(0.2 pi t) deg``, ``psi_d = 10 square(2 pi t /
15) deg``, ``gamma_d = 0``, and the output constraint ``y_up = xi_d + 2 deg``,
``y_low = xi_d - 2 deg`` (the band moves with the reference).

``square`` follows the usual convention (as ``scipy.signal.square``): +1 on the
first half of each period, -1 on the second, so the commands start at +10 deg,
matching the paper's initial attitude.

Two forms, selected by ``prefilter``:

* ``"none"``: the raw square wave. Its derivative is zero between the jumps
  (the Dirac impulses at the jumps are not representable and are dropped) and
  the band jumps with it.
* ``"second_order"`` (our reconstruction, stated in every report): each
  command passes through ``x1' = x2``, ``x2' = wn^2 (c - x1) - 2 zeta wn x2``;
  ``xi_d = x1`` and ``xi_d' = x2`` are then continuous, and so is the band.

Block signals: no inputs; outputs ``xi_d[0..2]``, ``xi_d_dot[0..2]``,
``y_up[0..2]``, ``y_low[0..2]`` (rad, rad/s); states (prefiltered form only)
``xr[0..2]``, ``xr_dot[0..2]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np

from ..parameters import Validated, param

__all__ = [
    "ReferenceParams",
    "square_wave",
    "command",
    "reference_output",
    "reference_update",
    "reference_initial_state",
    "make_reference",
    "REFERENCE_OUTPUTS",
]

DEG = np.pi / 180.0

REFERENCE_OUTPUTS = (
    [f"xi_d[{i}]" for i in range(3)]
    + [f"xi_d_dot[{i}]" for i in range(3)]
    + [f"y_up[{i}]" for i in range(3)]
    + [f"y_low[{i}]" for i in range(3)]
)


@dataclass(frozen=True)
class ReferenceParams(Validated):
    """Square-wave commands and output band of Section 4."""

    section = "reference"
    amplitude_deg: tuple[float, float, float] = param(
        (10.0, 10.0, 0.0), shape=(3,), unit="deg", doc="square-wave amplitude [theta, psi, gamma] (Sec. 4)"
    )
    period_s: tuple[float, float, float] = param(
        (10.0, 15.0, 10.0), shape=(3,), domain="positive", unit="s",
        doc="square-wave period; Sec. 4: square(0.2 pi t), square(2 pi t/15)",
    )
    offset_deg: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), shape=(3,), unit="deg", doc="constant added to each command"
    )
    band_deg: tuple[float, float, float] = param(
        (2.0, 2.0, 2.0), shape=(3,), domain="positive", unit="deg",
        doc="half-width b of the band y_up/low = xi_d +- b (Sec. 4)",
    )
    prefilter: str = param(
        "second_order", domain="choice", choices=("none", "second_order"),
        doc="raw square wave, or through a 2nd-order prefilter (our reconstruction)",
    )
    natural_frequency: float = param(
        3.0, domain="positive", unit="rad/s", doc="prefilter natural frequency wn"
    )
    damping: float = param(1.0, domain="positive", doc="prefilter damping ratio zeta")

    @cached_property
    def amplitude(self) -> np.ndarray:
        return np.asarray(self.amplitude_deg) * DEG

    @cached_property
    def offset(self) -> np.ndarray:
        return np.asarray(self.offset_deg) * DEG

    @cached_property
    def band(self) -> np.ndarray:
        return np.asarray(self.band_deg) * DEG

    @cached_property
    def period(self) -> np.ndarray:
        return np.asarray(self.period_s)

    @property
    def nstates(self) -> int:
        return 0 if self.prefilter == "none" else 6

    def breakpoints(self, t_final: float) -> list[float]:
        """Times in (0, t_final) where a command with non-zero amplitude jumps."""
        times: set[float] = set()
        for amp, per in zip(self.amplitude, self.period):
            if amp == 0.0:
                continue
            k = 1
            while k * per / 2.0 < t_final:
                times.add(_switch_time(k, float(per)))
                k += 1
        return sorted(times)


def square_wave(t: float, period: np.ndarray) -> np.ndarray:
    """+1 on the first half of each period, -1 on the second."""
    frac = np.mod(t / period, 1.0)
    return np.where(frac < 0.5, 1.0, -1.0)


def _switch_time(k: int, period: float) -> float:
    """The first float t at which ``square_wave`` has its k-th new value.

    ``k T / 2`` is not always where the floating-point wave switches (for
    T = 1.1, 1.65 / 1.1 = 1.4999999999999998, so the wave is still +1 at
    1.65); step by ulps to the exact switching float so that integration
    segments end exactly where the wave changes.
    """
    target = 1.0 if k % 2 == 0 else -1.0
    per = np.asarray([period])
    t = float(k * period / 2.0)
    while square_wave(t, per)[0] != target:
        t = float(np.nextafter(t, np.inf))
    while square_wave(float(np.nextafter(t, -np.inf)), per)[0] == target:
        t = float(np.nextafter(t, -np.inf))
    return t


def command(t: float, p: ReferenceParams) -> np.ndarray:
    """The raw (unfiltered) attitude command c(t) [rad]."""
    return p.offset + p.amplitude * square_wave(t, p.period)


def reference_initial_state(p: ReferenceParams) -> np.ndarray:
    """Prefilter at rest on the initial command (no initial transient)."""
    if p.prefilter == "none":
        return np.zeros(0)
    return np.concatenate([command(0.0, p), np.zeros(3)])


def reference_update(t: float, x: np.ndarray, p: ReferenceParams) -> np.ndarray:
    """Prefilter dynamics (second-order, critically damped by default)."""
    if p.prefilter == "none":
        return np.zeros(0)
    wn, zeta = p.natural_frequency, p.damping
    x1, x2 = x[:3], x[3:6]
    return np.concatenate([x2, wn * wn * (command(t, p) - x1) - 2.0 * zeta * wn * x2])


def reference_output(t: float, x: np.ndarray, p: ReferenceParams) -> np.ndarray:
    """[xi_d, xi_d_dot, y_up, y_low] (12 values, rad and rad/s)."""
    if p.prefilter == "none":
        xd, xd_dot = command(t, p), np.zeros(3)
    else:
        xd, xd_dot = x[:3], x[3:6]
    return np.concatenate([xd, xd_dot, xd + p.band, xd - p.band])


def make_reference(p: ReferenceParams, name: str = "reference") -> ct.NonlinearIOSystem:
    """The reference block as a ``control.NonlinearIOSystem``.

    Parameter values are read from ``params['reference']`` at run time when
    given, so one built block serves a sweep.
    """

    def _p(params):
        return params.get("reference", p) if params else p

    kwargs = {}
    update = None
    if p.nstates:
        kwargs["states"] = [f"xr[{i}]" for i in range(3)] + [f"xr_dot[{i}]" for i in range(3)]
        update = lambda t, x, u, params: reference_update(t, x, _p(params))  # noqa: E731
    return ct.nlsys(
        update,
        lambda t, x, u, params: reference_output(t, x, _p(params)),
        inputs=0,
        outputs=REFERENCE_OUTPUTS,
        name=name,
        params={"reference": p},
        **kwargs,
    )
