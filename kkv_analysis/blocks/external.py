"""External inputs of a run: a disturbance torque and a reference, each a sampled time series.

The closed loop's own signals are generated inside its blocks (the plant's
``d0(t)`` of Sec. 4, the reference block's square waves). A run can add a
measured disturbance torque and replace the square-wave command by a given
series; both are *values of a run*, not structure: they reach the plant and
reference blocks through the loop's run-time parameters (keys
:data:`DISTURBANCE_KEY` and :data:`REFERENCE_KEY`, ``None`` when absent), so
one built loop serves runs with and without them.

Interpolation (:class:`TimeSeries`): linear between samples, held at the
first and last sample outside ``[t[0], t[-1]]``. A time that appears twice
in a row is a jump: the series is right-continuous there (the second value
holds from that time on), and the jump is an integration breakpoint of the
run (:meth:`ExternalInputs.breakpoints`), as the square wave's are.

* **Disturbance** ``(t, d)``, ``d`` of shape (N, 3) [N m], ordered [z, y, x]
  like omega: an extra torque on the body, *added* to the plant's own
  ``d0(t)`` (set ``plant.disturbance_scale = 0`` to replace it), so
  ``omega' = J_true^-1 (f + J g(u) + d0(t) + d(t)) + Delta h + chi`` (8).
* **Reference** ``(t, c)`` or ``(t, c, c_dot)``, ``c`` of shape (N, 3)
  [rad], ordered [pitch, yaw, roll]: the attitude command in place of the
  square wave (the scenario's ``reference.offset_deg`` and amplitudes are
  not used; ``band_deg`` is: ``y_up, y_low = xi_d +- b``). With the
  scenario's ``reference.prefilter = "second_order"`` the series is the
  prefilter's input and ``xi_d``, ``xi_d'`` are the prefilter's states (no
  derivative of the series is needed, so ``c_dot`` must not be given); the
  prefilter starts at rest on ``c(t = 0)``. With ``prefilter = "none"``,
  ``xi_d = c(t)`` and ``xi_d' = c_dot(t)`` when given (interpolated the same
  way), else the slope of the interpolant (piecewise constant; 0 outside the
  samples, and 0 across a jump, whose impulse is dropped as for the raw
  square wave).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = [
    "TimeSeries",
    "ExternalInputs",
    "DISTURBANCE_KEY",
    "REFERENCE_KEY",
    "no_external_params",
]

#: run-time parameter keys under which the plant and the reference block find the series
DISTURBANCE_KEY = "external_disturbance"
REFERENCE_KEY = "external_reference"


class TimeSeries:
    """Samples ``(t_k, v_k)`` of a 3-vector, interpolated linearly (module docstring).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], finite and non-decreasing; a time may appear at
        most twice in a row (a jump).
    values : array_like, shape (N, 3)
        The samples.
    name : str
        Used in error messages (``disturbance``, ``reference``, ...).
    """

    def __init__(self, t, values, name: str = "series"):
        self.name = name
        t = np.asarray(t, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ParameterError(f"{name}: t must be a 1-D array of at least 1 sample time [s]; got shape {t.shape}")
        if v.shape != (t.size, 3):
            raise ParameterError(
                f"{name}: values must have shape (len(t), 3) = ({t.size}, 3), one 3-vector per sample; got shape {v.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ParameterError(f"{name}: t and values must be finite; got a NaN or an infinity")
        dt = np.diff(t)
        if np.any(dt < 0):
            k = int(np.flatnonzero(dt < 0)[0])
            raise ParameterError(f"{name}: t must be non-decreasing; got t[{k}] = {t[k]:g} > t[{k + 1}] = {t[k + 1]:g} s")
        if dt.size > 1 and np.any((dt[:-1] == 0) & (dt[1:] == 0)):
            k = int(np.flatnonzero((dt[:-1] == 0) & (dt[1:] == 0))[0])
            raise ParameterError(f"{name}: a time may appear at most twice (a jump); t = {t[k]:g} s appears 3 times or more")
        self.t, self.values = t, v
        self._seg = np.concatenate([dt, [0.0]])  # length of the segment starting at each sample

    def _index(self, t: float) -> int:
        """The sample whose segment holds ``t`` (right-continuous at a jump), -1 before the first."""
        return int(np.searchsorted(self.t, t, side="right")) - 1

    def value(self, t: float) -> np.ndarray:
        """The interpolated 3-vector at ``t`` (held outside the samples)."""
        k = self._index(t)
        if k < 0:
            return self.values[0].copy()
        if k >= self.t.size - 1:
            return self.values[-1].copy()
        w = (t - self.t[k]) / self._seg[k]
        return self.values[k] + w * (self.values[k + 1] - self.values[k])

    def slope(self, t: float) -> np.ndarray:
        """The interpolant's slope at ``t`` (right-hand; 0 outside the samples)."""
        k = self._index(t)
        if k < 0 or k >= self.t.size - 1:
            return np.zeros(3)
        return (self.values[k + 1] - self.values[k]) / self._seg[k]

    def jumps(self) -> list[float]:
        """The times of the jumps (a time given twice)."""
        return [float(x) for x in self.t[:-1][np.diff(self.t) == 0]]


def _series(spec, name: str) -> tuple[TimeSeries, TimeSeries | None]:
    if isinstance(spec, TimeSeries):
        return spec, None
    if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 3):
        raise ParameterError(
            f"{name} must be a pair (t, values) of a time series, or (t, values, rates) for the reference; "
            f"got {type(spec).__name__}" + (f" of length {len(spec)}" if isinstance(spec, (tuple, list)) else "")
        )
    if len(spec) == 3 and name != "reference":
        raise ParameterError(f"{name} must be a pair (t, values); got 3 items (only the reference takes rates)")
    main = TimeSeries(spec[0], spec[1], name)
    rate = TimeSeries(spec[0], spec[2], name + " rate") if len(spec) == 3 else None
    return main, rate


@dataclass(frozen=True)
class ExternalInputs:
    """The external inputs of one run (module docstring); every field optional.

    Build it with :meth:`of` from the ``(t, values)`` pairs that
    :func:`kkv_analysis.simulation.simulate` takes.
    """

    disturbance: TimeSeries | None = None
    reference: TimeSeries | None = None
    reference_rate: TimeSeries | None = None

    @classmethod
    def of(cls, disturbance=None, reference=None) -> ExternalInputs | None:
        """From ``disturbance=(t, d)`` and ``reference=(t, c)`` or ``(t, c, c_dot)``; None when neither is given."""
        if disturbance is None and reference is None:
            return None
        d = _series(disturbance, "disturbance")[0] if disturbance is not None else None
        r, rr = _series(reference, "reference") if reference is not None else (None, None)
        return cls(disturbance=d, reference=r, reference_rate=rr)

    def check(self, reference_params) -> None:
        """The reference rate is given only for the raw reference (the prefilter makes its own)."""
        if self.reference_rate is not None and reference_params.prefilter != "none":
            raise ParameterError(
                f"reference: a rate column (t, c, c_dot) is only used with reference.prefilter = 'none'; this "
                f"scenario has reference.prefilter = {reference_params.prefilter!r}, whose states give xi_d and "
                f"xi_d_dot from the command c: pass (t, c)"
            )

    def breakpoints(self, t_final: float) -> list[float]:
        """Jump times of the series in (0, t_final): the integrator restarts there."""
        out: set[float] = set()
        for s in (self.disturbance, self.reference, self.reference_rate):
            if s is not None:
                out.update(x for x in s.jumps() if 0.0 < x < t_final)
        return sorted(out)

    def params(self) -> dict:
        """The run-time parameters the blocks read."""
        return {DISTURBANCE_KEY: self.disturbance, REFERENCE_KEY: self}


def no_external_params() -> dict:
    """The run-time parameters of a run without external inputs (every key, set to None)."""
    return {DISTURBANCE_KEY: None, REFERENCE_KEY: None}
