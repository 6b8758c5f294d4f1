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

``reference_rhs_into`` and ``reference_signals_into`` (with the per-axis
``command_axis``) are the one place the block's equations are written (numba
``register_jitable`` kernels, see ``kinematics``): the compiled engine inlines
them, and ``reference_rhs``, ``reference_signals`` (what the block runs,
compiled) call them on their own arrays.

Block signals: no inputs; outputs ``xi_d[0..2]``, ``xi_d_dot[0..2]``,
``y_up[0..2]``, ``y_low[0..2]`` (rad, rad/s); states (prefiltered form only)
``xr[0..2]``, ``xr_dot[0..2]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np

from ..limits import MAX_BREAKPOINTS, check_size
from ..parameters import Validated, param
from .external import REFERENCE_KEY, ExternalInputs
from .kernel import compiled, inline_kernel, kernel
from .layout import Field, Layout

__all__ = [
    "ReferenceParams",
    "square_wave",
    "command",
    "reference_output",
    "reference_update",
    "reference_initial_state",
    "reference_signals",
    "reference_rhs",
    "reference_signals_into",
    "reference_rhs_into",
    "command_signal",
    "command_axis",
    "prefilter_accel",
    "make_reference",
    "REFERENCE_OUTPUTS",
    "REFERENCE_OUTPUT_LAYOUT",
    "REFERENCE_STATE_LAYOUT",
    "reference_state_layout",
    "series_reference_output",
    "series_reference_update",
    "series_reference_initial_state",
]

DEG = np.pi / 180.0

#: outputs: the (filtered) command, its rate, and the band's upper and lower edges
REFERENCE_OUTPUT_LAYOUT = Layout.of(
    Field("xi_d", (3,), "rad", "attitude reference"),
    Field("xi_d_dot", (3,), "rad/s", "its rate (0 for the raw command)"),
    Field("y_up", (3,), "rad", "upper band edge xi_d + b"),
    Field("y_low", (3,), "rad", "lower band edge xi_d - b"),
)
REFERENCE_OUTPUTS = REFERENCE_OUTPUT_LAYOUT.labels()
#: states of the prefiltered form (the raw form has none)
REFERENCE_STATE_LAYOUT = Layout.of(
    Field("xr", (3,), "rad", "prefilter output"), Field("xr_dot", (3,), "rad/s", "its rate")
)
_NO_STATES = Layout.of()


def reference_state_layout(prefiltered: bool) -> Layout:
    """The reference block's state layout: :data:`REFERENCE_STATE_LAYOUT` when prefiltered, else empty."""
    return REFERENCE_STATE_LAYOUT if prefiltered else _NO_STATES


_XR, _XR_DOT = REFERENCE_STATE_LAYOUT.bounds("xr"), REFERENCE_STATE_LAYOUT.bounds("xr_dot")
_O_XD, _O_XD_DOT = REFERENCE_OUTPUT_LAYOUT.bounds("xi_d"), REFERENCE_OUTPUT_LAYOUT.bounds("xi_d_dot")
_O_UP, _O_LOW = REFERENCE_OUTPUT_LAYOUT.bounds("y_up"), REFERENCE_OUTPUT_LAYOUT.bounds("y_low")
_N_STATES = REFERENCE_STATE_LAYOUT.size
_N_OUT = REFERENCE_OUTPUT_LAYOUT.size


@dataclass(frozen=True)
class ReferenceParams(Validated):
    """Square-wave commands and output band of Section 4."""

    section = "reference"
    amplitude_deg: tuple[float, float, float] = param(
        (10.0, 10.0, 0.0), shape=(3,), unit="deg", doc="square-wave amplitude [θ, ψ, γ] (Sec. 4)"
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
        doc="half-width b of the band y_up, y_low = ξ_d ± b (Sec. 4)",
    )
    prefilter: str = param(
        "second_order", domain="choice", choices=("none", "second_order"),
        doc="raw square wave, or through a 2nd-order prefilter (our reconstruction)",
    )
    natural_frequency: float = param(
        3.0, domain="positive", unit="rad/s", doc="prefilter natural frequency wn"
    )
    damping: float = param(1.0, domain="positive", doc="prefilter damping ratio ζ")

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
    def state_layout(self) -> Layout:
        """The block's state layout (:func:`reference_state_layout`)."""
        return reference_state_layout(self.prefilter != "none")

    @property
    def nstates(self) -> int:
        return self.state_layout.size

    def breakpoint_count(self, t_final: float) -> float:
        """How many breakpoints :meth:`breakpoints` would enumerate over ``t_final`` (an upper bound, not enumerated).

        A command of period T jumps every T / 2, so it has ``ceil(2 t_final / T) - 1 < 2 t_final / T`` jumps in
        (0, t_final); the commands of zero amplitude never jump.
        """
        return float(sum(2.0 * t_final / per for amp, per in zip(self.amplitude, self.period) if amp != 0.0))

    def breakpoints(self, t_final: float) -> list[float]:
        """Times in (0, t_final) where a command with non-zero amplitude jumps.

        Raises
        ------
        ParameterError
            More than :data:`~kkv_analysis.limits.MAX_BREAKPOINTS` jumps (the
            enumeration runs before any run's wall-clock budget starts).
        """
        check_size(
            "reference.period_s", "the reference breakpoints 2 t_final / period_s (summed over the axes)",
            self.breakpoint_count(t_final), MAX_BREAKPOINTS,
            got=f"reference.period_s = {list(self.period_s)} s, t_final = {t_final:g} s",
            cost="each jump restarts the integrator",
        )
        times: set[float] = set()
        for amp, per in zip(self.amplitude, self.period):
            if amp == 0.0:
                continue
            k = 1
            while k * per / 2.0 < t_final:
                times.add(_switch_time(k, float(per)))
                k += 1
        return sorted(times)


@kernel
def _square_scalar(t: float, period: float) -> float:
    """+1 on the first half of each period, -1 on the second: the one place the square wave is written."""
    return 1.0 if np.mod(t / period, 1.0) < 0.5 else -1.0


@kernel
def command_axis(t: float, offset: float, amplitude: float, period: float) -> float:
    """c(t) = offset + amplitude square(t) [rad] of one axis: the one place the command is written."""
    return offset + amplitude * _square_scalar(t, period)


@kernel
def square_wave(t: float, period: np.ndarray) -> np.ndarray:
    """+1 on the first half of each period, -1 on the second (``period`` a 1-D array)."""
    out = np.empty(period.shape[0])
    for i in range(period.shape[0]):
        out[i] = _square_scalar(t, period[i])
    return out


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


@kernel
def prefilter_accel(c: float, xr: float, xr_dot: float, wn: float, zeta: float) -> float:
    """x2' = wn^2 (c - x1) - 2 zeta wn x2 of one axis of the prefilter: the one place it is written."""
    return wn * wn * (c - xr) - 2.0 * zeta * wn * xr_dot


@kernel
def command_signal(t: float, offset: np.ndarray, amplitude: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Kernel of :func:`command`: c(t) = offset + amplitude square(t) [rad] (:func:`command_axis` per axis)."""
    out = np.empty(offset.shape[0])
    for i in range(offset.shape[0]):
        out[i] = command_axis(t, offset[i], amplitude[i], period[i])
    return out


@inline_kernel
def reference_rhs_into(
    t: float, x: np.ndarray, i_x: int, offset: np.ndarray, amplitude: np.ndarray, period: np.ndarray, wn: float,
    zeta: float, dx: np.ndarray, i_dx: int,
) -> None:
    """The prefilter ``x1' = x2``, ``x2' = wn^2 (c - x1) - 2 zeta wn x2`` of the states ``x[i_x:]`` written into
    ``dx[i_dx:]``, with no temporary array: the one place it is written (the compiled engine's form, on whole
    arrays and offsets; :func:`reference_rhs` composes it for the block)."""
    for i in range(3):
        xr, xr_dot = x[i_x + _XR[0] + i], x[i_x + _XR_DOT[0] + i]
        c = command_axis(t, offset[i], amplitude[i], period[i])
        dx[i_dx + _XR[0] + i] = xr_dot
        dx[i_dx + _XR_DOT[0] + i] = prefilter_accel(c, xr, xr_dot, wn, zeta)


@inline_kernel
def reference_signals_into(
    t: float, x: np.ndarray, i_x: int, offset: np.ndarray, amplitude: np.ndarray, period: np.ndarray,
    band: np.ndarray, prefiltered: bool, out: np.ndarray, i_out: int,
) -> None:
    """[xi_d, xi_d_dot, y_up, y_low] of the states ``x[i_x:]`` (read only when prefiltered) written into
    ``out[i_out:i_out + 12]``, with no temporary array: the one place they are written (the compiled engine's
    form, on whole arrays and offsets; :func:`reference_signals` composes it for the block)."""
    for i in range(3):
        if prefiltered:
            xi_d = x[i_x + _XR[0] + i]
            out[i_out + _O_XD_DOT[0] + i] = x[i_x + _XR_DOT[0] + i]
        else:
            xi_d = command_axis(t, offset[i], amplitude[i], period[i])
            out[i_out + _O_XD_DOT[0] + i] = 0.0
        out[i_out + _O_XD[0] + i] = xi_d
        out[i_out + _O_UP[0] + i] = xi_d + band[i]
        out[i_out + _O_LOW[0] + i] = xi_d - band[i]


@kernel
def reference_rhs(
    t: float, x: np.ndarray, offset: np.ndarray, amplitude: np.ndarray, period: np.ndarray, wn: float, zeta: float
) -> np.ndarray:
    """Kernel: the prefilter's derivative (:func:`reference_rhs_into` on its own array)."""
    out = np.empty(_N_STATES)
    reference_rhs_into(t, x, 0, offset, amplitude, period, wn, zeta, out, 0)
    return out


@kernel
def reference_signals(
    t: float, x: np.ndarray, offset: np.ndarray, amplitude: np.ndarray, period: np.ndarray, band: np.ndarray,
    prefiltered: bool,
) -> np.ndarray:
    """Kernel: [xi_d, xi_d_dot, y_up, y_low] (12 values) for the raw or prefiltered form
    (:func:`reference_signals_into` on its own array)."""
    out = np.empty(_N_OUT)
    reference_signals_into(t, x, 0, offset, amplitude, period, band, prefiltered, out, 0)
    return out


_reference_rhs_compiled = compiled(reference_rhs)
_reference_signals_compiled = compiled(reference_signals)


def _c(v) -> np.ndarray:
    return np.asarray(v, dtype=float, order="C")


def command(t: float, p: ReferenceParams) -> np.ndarray:
    """The raw (unfiltered) attitude command c(t) [rad]."""
    return command_signal(t, p.offset, p.amplitude, p.period)


def reference_initial_state(p: ReferenceParams) -> np.ndarray:
    """Prefilter at rest on the initial command (no initial transient)."""
    if p.prefilter == "none":
        return np.zeros(0)
    x = np.zeros(REFERENCE_STATE_LAYOUT.size)
    x[REFERENCE_STATE_LAYOUT.slice("xr")] = command(0.0, p)
    return x


def reference_update(t: float, x: np.ndarray, p: ReferenceParams) -> np.ndarray:
    """Prefilter dynamics (second-order, critically damped by default)."""
    if p.prefilter == "none":
        return np.zeros(0)
    return _reference_rhs_compiled(float(t), _c(x), _c(p.offset), _c(p.amplitude), _c(p.period),
                                   float(p.natural_frequency), float(p.damping))


def reference_output(t: float, x: np.ndarray, p: ReferenceParams) -> np.ndarray:
    """[xi_d, xi_d_dot, y_up, y_low] (12 values, rad and rad/s)."""
    return _reference_signals_compiled(float(t), _c(x), _c(p.offset), _c(p.amplitude), _c(p.period), _c(p.band),
                                       p.prefilter != "none")


# ----------------------------------------------------------------- the same block on an external command series


def series_reference_initial_state(p: ReferenceParams, ext: ExternalInputs) -> np.ndarray:
    """The prefilter at rest on the series command ``c(0)`` (empty for the raw reference)."""
    if p.prefilter == "none":
        return np.zeros(0)
    x = np.zeros(REFERENCE_STATE_LAYOUT.size)
    x[REFERENCE_STATE_LAYOUT.slice("xr")] = ext.reference.value(0.0)
    return x


def series_reference_update(t: float, x: np.ndarray, p: ReferenceParams, ext: ExternalInputs) -> np.ndarray:
    """The prefilter of :func:`reference_rhs` driven by the series command ``c(t)`` instead of the square wave."""
    wn, zeta = p.natural_frequency, p.damping
    xr, xr_dot = x[_XR[0]:_XR[1]], x[_XR_DOT[0]:_XR_DOT[1]]
    out = np.empty(_N_STATES)
    out[_XR[0]:_XR[1]] = xr_dot
    c = ext.reference.value(t)
    for i in range(c.shape[0]):
        out[_XR_DOT[0] + i] = prefilter_accel(c[i], xr[i], xr_dot[i], wn, zeta)
    return out


def series_reference_output(t: float, x: np.ndarray, p: ReferenceParams, ext: ExternalInputs) -> np.ndarray:
    """[xi_d, xi_d_dot, y_up, y_low] on the series command (see :mod:`.external`).

    Prefiltered: ``xi_d, xi_d'`` are the prefilter's states. Raw: ``xi_d =
    c(t)``, ``xi_d' =`` the given rate series, else the interpolant's slope.
    """
    out = np.empty(_N_OUT)
    if p.prefilter != "none":
        out[_O_XD[0]:_O_XD[1]] = x[_XR[0]:_XR[1]]
        out[_O_XD_DOT[0]:_O_XD_DOT[1]] = x[_XR_DOT[0]:_XR_DOT[1]]
    else:
        out[_O_XD[0]:_O_XD[1]] = ext.reference.value(t)
        rate = ext.reference_rate.value(t) if ext.reference_rate is not None else ext.reference.slope(t)
        out[_O_XD_DOT[0]:_O_XD_DOT[1]] = rate
    xi_d = out[_O_XD[0]:_O_XD[1]]
    out[_O_UP[0]:_O_UP[1]] = xi_d + p.band
    out[_O_LOW[0]:_O_LOW[1]] = xi_d - p.band
    return out


def make_reference(p: ReferenceParams, name: str = "reference") -> ct.NonlinearIOSystem:
    """The reference block as a ``control.NonlinearIOSystem``.

    Parameter values are read from ``params['reference']`` at run time when
    given, so one built block serves a sweep; an external command series
    (``params[REFERENCE_KEY]``, an :class:`~.external.ExternalInputs` with a
    ``reference``) replaces the square wave for that run.
    """

    def _p(params):
        return params.get("reference", p) if params else p

    def _ext(params):
        ext = params.get(REFERENCE_KEY) if params else None
        return ext if ext is not None and ext.reference is not None else None

    def output(t, x, u, params):
        ext = _ext(params)
        if ext is None:
            return reference_output(t, x, _p(params))
        return series_reference_output(t, x, _p(params), ext)

    def prefilter(t, x, u, params):
        ext = _ext(params)
        if ext is None:
            return reference_update(t, x, _p(params))
        return series_reference_update(t, x, _p(params), ext)

    kwargs = {}
    update = None
    if p.nstates:
        kwargs["states"] = reference_state_layout(True).labels()
        update = prefilter
    return ct.nlsys(
        update,
        output,
        inputs=0,
        outputs=REFERENCE_OUTPUTS,
        name=name,
        params={"reference": p},
        **kwargs,
    )
