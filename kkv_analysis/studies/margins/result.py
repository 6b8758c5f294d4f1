"""The typed result of the margins study: one record per operating point, the sweeps, maps and alternatives.

:class:`MarginsResult` is what :func:`kkv_analysis.studies.margins.study.run`
returns and what the report, the CSV table, the ``.mat`` export and the
console summary read (attributes, never string keys). Its JSON form
(:func:`kkv_analysis.report.typed.result_to_json`) is ``<stem>.json``;
:func:`kkv_analysis.studies.load_result` reads it back equal to the result.

The nominal point's linear models (the plant ``P``, the controller side ``K``
and the closed-loop poles, drawn in the Bode, Nyquist, singular-value, pole
and disk-margin figures) are in the JSON as well (:class:`NominalModels`):
``kkv render margins.json`` then needs that file alone and draws the same
figures from the same numbers as ``kkv run`` (Python's float ``repr`` is
exact, so the matrices come back bit for bit). The alternative, reading them
back from ``<stem>-nominal-lti.mat``, would make the report depend on a second
file a reader may not have copied; the ``.mat`` stays the interchange file for
other tools and is written from the same record.

Why a point record is built by decoding :meth:`OperatingPoint.to_dict`
(:meth:`PointRecord.from_point`): the record :func:`run` returns and the one
read back from the JSON then pass through the same decoder, so they are equal
by construction (NaN fields included: both hold :data:`math.nan` itself, and
tuple comparison checks identity first), and the margin numbers are exactly
those the linear layer measured.

The margin records inside a point (classical, disk and uniform-gain margins)
are the linear layer's own frozen result types
(:class:`~kkv_analysis.linear.margin_results.ClassicalMargins`,
:class:`~kkv_analysis.linear.margin_results.DiskMargin`,
:class:`~kkv_analysis.linear.margin_results.UniformGainMargin`); maps keyed by
a skew (``"sigma=0"``), a state block or a state name are ``dict`` because
their keys are data.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ...linear.criteria import THRESHOLD_OF, criteria_of  # re-exported: public names of the margins study
from ...linear.gang_of_four import GangOfFour, gang_of_four_norms
from ...linear.margin_results import ClassicalMargins, DiskMargin, UniformGainMargin
from ...linear.operating_point import WORST_KEYS, OperatingPoint, sigma_key
from ...report.typed import (
    Evidence,
    Finding,
    Provenance,
    StudyResult,
    from_jsonable,
    no_json,
)

__all__ = [
    "AMPLITUDE_PARAMETER",
    "THRESHOLD_OF",
    "AlternativeResult",
    "Criterion",
    "DiskSet",
    "FrequencyCheck",
    "FrequencyCheckLoop",
    "FrequencyGrid",
    "LoopMargins",
    "MapResult",
    "MarginsResult",
    "NominalModels",
    "PlantTrim",
    "PointRecord",
    "PoleCheck",
    "PoleCheckSide",
    "Provenance",
    "Settings",
    "StateSpaceRecord",
    "StudyInfo",
    "SweepResult",
    "Thresholds",
    "Timings",
    "TrimRecord",
    "WorstMargins",
    "WorstMode",
    "criteria_of",
    "display_value",
    "point_entries",
    "point_table",
    "stability_robustness_finding",
]

Matrix = tuple[tuple[float, ...], ...]

#: Sweep parameter: the STDO replaced by its describing-function equivalent at this error amplitude [rad/s]
#: (:func:`kkv_analysis.linear.describing.stdo_equivalent`).
AMPLITUDE_PARAMETER = "observer.error_amplitude"


@dataclass(frozen=True)
class Thresholds:
    """``[study.thresholds]``: what each reduced margin must reach (``value >= threshold``); None: not tested.

    Attributes
    ----------
    gain_margin_db : float or None
        Gain margin [dB], one loop at a time, plant input and output.
    phase_margin_deg : float or None
        Phase margin [deg] (the least ``|PM|`` over the gain crossovers).
    disk_alpha : float or None
        Disk margin ``alpha`` (balanced skew), every disk criterion.
    delay_margin_s : float or None
        Delay margin [s].
    """

    gain_margin_db: float | None = None
    phase_margin_deg: float | None = None
    disk_alpha: float | None = None
    delay_margin_s: float | None = None

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                      and v > 0):
                raise ValueError(f"Thresholds.{f.name} must be a finite number > 0 or None; got {v!r}")

    @classmethod
    def from_mapping(cls, th: Mapping[str, float]) -> Thresholds:
        return cls(**{k: float(v) for k, v in th.items()})

    def given(self) -> dict[str, float]:
        """The thresholds set, by name (``{"disk_alpha": 0.5, ...}``)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}

    def of(self, key: str) -> float | None:
        """The threshold a reduced margin (a key of :data:`THRESHOLD_OF`) is tested against."""
        return getattr(self, THRESHOLD_OF[key])


@dataclass(frozen=True)
class WorstMargins:
    """The reduced margins of a point (:func:`~kkv_analysis.linear.operating_point.worst_margins`); None unless
    the point is stable. Gain margins in dB, phase margins in degrees, delay margins in seconds, disk margins
    ``alpha`` at the balanced skew."""

    gain_margin_db_input: float | None = None
    gain_margin_db_output: float | None = None
    phase_margin_deg_input: float | None = None
    phase_margin_deg_output: float | None = None
    delay_margin_s_input: float | None = None
    delay_margin_s_output: float | None = None
    disk_alpha_lat_input: float | None = None
    disk_alpha_lat_output: float | None = None
    disk_alpha_multi_input: float | None = None
    disk_alpha_multi_output: float | None = None
    disk_alpha_input_output: float | None = None

    def __getitem__(self, key: str) -> float | None:
        """The margin named by a key of :data:`~kkv_analysis.linear.operating_point.WORST_KEYS` (the keys are
        data where a table or figure loops over them)."""
        if key not in WORST_KEYS:
            raise KeyError(f"WorstMargins: no margin {key!r}; expected one of {list(WORST_KEYS)}")
        return getattr(self, key)

    def as_dict(self) -> dict[str, float | None]:
        return {k: getattr(self, k) for k in WORST_KEYS}


@dataclass(frozen=True)
class Criterion:
    """One envelope criterion at one point: a reduced margin against its threshold.

    Attributes
    ----------
    margin : str
        The reduced margin (a key of :data:`THRESHOLD_OF`).
    value : float
        Its value (units of :class:`WorstMargins`).
    threshold : float
        Its threshold (same unit).
    holds : bool
        ``value >= threshold``.
    """

    margin: str
    value: float
    threshold: float
    holds: bool

    def __post_init__(self) -> None:
        if self.margin not in THRESHOLD_OF:
            raise ValueError(f"Criterion.margin must be one of {list(THRESHOLD_OF)}; got {self.margin!r}")
        if self.holds != bool(self.value >= self.threshold):
            raise ValueError(f"Criterion {self.margin}: holds = {self.holds} but value {self.value!r} "
                             f"{'>=' if self.value >= self.threshold else '<'} threshold {self.threshold!r}")


@dataclass(frozen=True)
class TrimRecord:
    """The closed loop's trim (:meth:`kkv_analysis.linear.trim.Trim.summary`)."""

    method: str
    residual_inf: float
    tol: float
    nfev: int
    message: str
    notes: tuple[str, ...]
    attitude_deg: tuple[float, ...]
    omega: tuple[float, ...]
    u: tuple[float, ...]
    g_u: tuple[float, ...]
    dg_du: tuple[float, ...]


@dataclass(frozen=True)
class PlantTrim:
    """The plant alone trimmed at rest at the reference (``status`` ``"trimmed"`` or ``"trim_failed"``)."""

    status: Literal["trimmed", "trim_failed"]
    diagnosis: str = ""
    residual_inf: float | None = None
    tol: float | None = None
    method: str = ""
    u: tuple[float, ...] = ()
    g_u: tuple[float, ...] = ()
    dg_du: tuple[float, ...] = ()
    eta: float | None = None


@dataclass(frozen=True)
class PoleCheckSide:
    """Closed-loop eigenvalues against the poles rebuilt from one broken loop (:class:`~kkv_analysis.linear.loops.PoleComparison`)."""

    n: int
    n_clustered: int
    max_error: float
    max_cluster_error: float
    rtol: float
    cluster_tol: float
    passed: bool


@dataclass(frozen=True)
class PoleCheck:
    input: PoleCheckSide
    output: PoleCheckSide


@dataclass(frozen=True)
class DiskSet:
    """The disk margins of one skew at one loop-breaking point."""

    loop_at_a_time: tuple[DiskMargin, ...]
    multi_loop: DiskMargin


@dataclass(frozen=True)
class LoopMargins:
    """Every margin at one loop-breaking point (plant input or plant output).

    ``disk`` is keyed by the skew (:func:`~kkv_analysis.linear.operating_point.sigma_key`, ``"sigma=0"``).
    """

    channels: tuple[str, ...]
    classical: tuple[ClassicalMargins, ...]
    uniform_gain: UniformGainMargin
    disk: dict[str, DiskSet]
    peak_sigma_S: float
    peak_sigma_S_frequency: float
    peak_sigma_T: float
    peak_sigma_T_frequency: float

    def balanced(self) -> DiskSet:
        return self.disk[sigma_key(0.0)]


@dataclass(frozen=True)
class WorstMode:
    """The closed-loop mode nearest ``j omega`` at the input-output disk margin's worst frequency
    (:func:`~kkv_analysis.linear.operating_point.mode_at`): participation shares per state block and for the
    leading states, or only a ``note`` when no pole is near."""

    frequency: float
    note: str = ""
    pole_real: float | None = None
    pole_imag: float | None = None
    damping: float | None = None
    blocks: dict[str, float] = field(default_factory=dict)
    states: dict[str, float] = field(default_factory=dict)

    def ranked_blocks(self) -> list[tuple[str, float]]:
        """Blocks by share, largest first (ties by name: the order does not depend on the dict's)."""
        return sorted(self.blocks.items(), key=lambda kv: (-kv[1], kv[0]))

    def ranked_states(self) -> list[str]:
        return [k for k, _ in sorted(self.states.items(), key=lambda kv: (-kv[1], kv[0]))]


@dataclass(frozen=True)
class PointRecord:
    """Everything measured at one operating point, and its envelope criteria.

    ``status`` is ``"stable"``, ``"marginal"``, ``"unstable"`` or
    ``"trim_failed"``; margins (``input``, ``output``, ``input_output``,
    ``worst``, ``criteria``) only for a stable point. ``value`` is a sweep
    point's parameter value, ``x`` its abscissa (the value, or the least slope
    at trim), ``x``/``y`` a map point's coordinates. ``in_envelope`` and
    ``failing`` follow from ``criteria`` (checked); they are stored for
    readers of the JSON.
    """

    reference_deg: tuple[float, float, float]
    status: Literal["stable", "marginal", "unstable", "trim_failed"]
    diagnosis: str
    worst: WorstMargins
    criteria: tuple[Criterion, ...] | None
    in_envelope: bool
    failing: tuple[str, ...]
    trim: TrimRecord | None = None
    plant_trim: PlantTrim | None = None
    frozen_states: tuple[str, ...] = ()
    max_real_pole: float | None = None
    n_poles: int | None = None
    pole_check: PoleCheck | None = None
    input: LoopMargins | None = None
    output: LoopMargins | None = None
    input_output: dict[str, DiskMargin] = field(default_factory=dict)
    worst_mode: WorstMode | None = None
    value: float | None = None
    x: float | None = None
    y: float | None = None

    def __post_init__(self) -> None:
        inside = self.criteria is not None and all(c.holds for c in self.criteria)
        failing = () if self.criteria is None else tuple(c.margin for c in self.criteria if not c.holds)
        if self.in_envelope != inside or tuple(self.failing) != failing:
            raise ValueError(f"PointRecord: in_envelope = {self.in_envelope}, failing = {self.failing} do not follow "
                             f"from its criteria (expected {inside}, {failing})")

    @property
    def stable(self) -> bool:
        return self.status == "stable"

    @property
    def n_met(self) -> int:
        """How many criteria hold (0 without margins)."""
        return 0 if self.criteria is None else sum(c.holds for c in self.criteria)

    @classmethod
    def build(cls, worst: Mapping[str, float | None] | WorstMargins, thresholds: Thresholds, **fields: Any) -> PointRecord:
        """A record with its criteria, ``in_envelope`` and ``failing`` computed from ``worst`` and ``thresholds``
        (for a constructed result; :meth:`from_point` for a measured one)."""
        w = worst if isinstance(worst, WorstMargins) else WorstMargins(**dict(worst))
        crit = _criteria(w, thresholds)
        return cls(worst=w, criteria=crit, in_envelope=crit is not None and all(c.holds for c in crit),
                   failing=() if crit is None else tuple(c.margin for c in crit if not c.holds), **fields)

    @classmethod
    def from_point(cls, point: OperatingPoint, thresholds: Thresholds, **extra: float | None) -> PointRecord:
        """The record of a measured point (module docstring: decoded from :meth:`OperatingPoint.to_dict`)."""
        rec = point.to_dict()
        for key in ("trim", "plant_trim", "pole_check", "input", "output", "worst_mode"):
            if not rec[key]:
                rec[key] = None
        crit = criteria_of(rec["worst"], thresholds.given())
        rec["criteria"] = None if crit is None else [
            {"margin": k, "value": rec["worst"][k], "threshold": thresholds.of(k), "holds": ok} for k, ok in crit.items()]
        rec["in_envelope"] = bool(crit is not None and all(crit.values()))
        rec["failing"] = [] if crit is None else [k for k, ok in crit.items() if not ok]
        rec.update(extra)
        return from_jsonable(cls, rec, "PointRecord")


def _criteria(w: WorstMargins, thresholds: Thresholds) -> tuple[Criterion, ...] | None:
    crit = criteria_of(w.as_dict(), thresholds.given())
    if crit is None:
        return None
    return tuple(Criterion(margin=k, value=float(w[k]), threshold=float(thresholds.of(k)), holds=ok)
                 for k, ok in crit.items())


@dataclass(frozen=True)
class SweepResult:
    """One swept parameter: a record per value run, and the envelope as ``(first, last)`` abscissa intervals."""

    name: str
    description: str
    parameter: str
    abscissa: Literal["value", "dg_du"]
    values: tuple[float, ...]
    points: tuple[PointRecord, ...]
    envelope: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class MapResult:
    """Two parameters on a grid: a record per (x, y) pair run (``x``, ``y`` set), and how many are inside."""

    name: str
    description: str
    x_parameter: str
    y_parameter: str
    x_values: tuple[float, ...]
    y_values: tuple[float, ...]
    points: tuple[PointRecord, ...]
    inside: int

    def __post_init__(self) -> None:
        if self.inside != sum(p.in_envelope for p in self.points):
            raise ValueError(f"MapResult {self.name!r}: inside = {self.inside} is not the number of points in the "
                             f"envelope ({sum(p.in_envelope for p in self.points)})")


@dataclass(frozen=True)
class AlternativeResult:
    """Another controller at the nominal attitude (``[[alternatives]]``)."""

    name: str
    description: str
    method: str
    record: PointRecord


@dataclass(frozen=True)
class FrequencyGrid:
    """The margins' frequency grid [rad/s]: ``values`` exactly as analysed (the figures redraw from them)."""

    min: float
    max: float
    points: int
    values: tuple[float, ...]

    @property
    def omega(self) -> np.ndarray:
        return np.array(self.values, dtype=float)


@dataclass(frozen=True)
class Settings:
    """How every point was analysed (:class:`~kkv_analysis.linear.operating_point.MarginSettings`)."""

    disturbance: str
    trim_tol: float
    sigmas: tuple[float, ...]
    refine: bool
    eps: float
    frequency: FrequencyGrid
    nominal_deg: tuple[float, float, float]


@dataclass(frozen=True)
class StudyInfo:
    title: str
    source: str
    quick: bool
    n_points: int


@dataclass(frozen=True)
class StateSpaceRecord:
    """A linear model ``(A, B, C, D)`` with its state, input and output names (rows of each matrix as tuples)."""

    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    @classmethod
    def of(cls, sys: Any) -> StateSpaceRecord:
        def rows(m: Any) -> Matrix:
            return tuple(tuple(float(v) for v in r) for r in np.asarray(m, dtype=float))

        return cls(A=rows(sys.A), B=rows(sys.B), C=rows(sys.C), D=rows(sys.D), states=tuple(sys.state_labels),
                   inputs=tuple(sys.input_labels), outputs=tuple(sys.output_labels))

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        return (np.array(self.A, dtype=float).reshape(n, n), np.array(self.B, dtype=float).reshape(n, m),
                np.array(self.C, dtype=float).reshape(p, n), np.array(self.D, dtype=float).reshape(p, m))

    def system(self, name: str) -> Any:
        """The python-control state-space model."""
        import control as ct

        return ct.ss(*self.matrices(), name=name, states=list(self.states), inputs=list(self.inputs),
                     outputs=list(self.outputs))


@dataclass(frozen=True)
class NominalModels:
    """The nominal point's linearisation: plant ``P`` (u -> [xi, omega]), controller side ``K``
    ([xi, omega] -> u, frozen states removed, sign ``u = +K y``), the closed-loop poles, and the
    H-infinity norms of the gang of four at plant input and output (:func:`~kkv_analysis.linear.gang_of_four.
    gang_of_four_norms` of ``(P, -K)``; None in a result written before they were)."""

    P: StateSpaceRecord
    K: StateSpaceRecord
    poles_real: tuple[float, ...]
    poles_imag: tuple[float, ...]
    norms: GangOfFour | None = None

    @classmethod
    def of(cls, point: OperatingPoint) -> NominalModels | None:
        if point.P is None or point.K is None or point.poles is None:
            return None
        poles = np.asarray(point.poles, dtype=complex)
        return cls(P=StateSpaceRecord.of(point.P), K=StateSpaceRecord.of(point.K),
                   poles_real=tuple(float(v) for v in poles.real), poles_imag=tuple(float(v) for v in poles.imag),
                   norms=gang_of_four_norms(point.P, -point.K))

    def poles(self) -> np.ndarray:
        return np.array(self.poles_real, dtype=float) + 1j * np.array(self.poles_imag, dtype=float)

    def plant(self) -> Any:
        return self.P.system("P")

    def controller(self) -> Any:
        return self.K.system("K")

    def loops(self) -> tuple[Any, Any]:
        """``(L_i, L_o)``: the loop transfers broken at the plant input and output (:mod:`kkv_analysis.linear.loops`)."""
        from ...linear.loops import input_loop, output_loop

        P, K = self.plant(), self.controller()
        return input_loop(P, K), output_loop(P, K)


@dataclass(frozen=True)
class FrequencyCheckLoop:
    """One loop-at-a-time response of the nonlinear loop, estimated from sine runs, beside the linearisation's.

    ``point`` is where the sine was injected (``"input"``: the plant input u, ``"output"``: the measured
    attitude xi) and ``channel`` the axis (0, 1, 2: pitch, yaw, roll); ``estimate_*`` and ``linear_*`` are the
    real and imaginary parts of ``l(j omega)`` at :attr:`FrequencyCheck.omega`
    (:func:`kkv_analysis.linear.frequency_estimate.loop_response_check`).
    """

    point: Literal["input", "output"]
    channel: int
    estimate_re: tuple[float, ...]
    estimate_im: tuple[float, ...]
    linear_re: tuple[float, ...]
    linear_im: tuple[float, ...]

    def estimate(self) -> np.ndarray:
        return np.array(self.estimate_re, dtype=float) + 1j * np.array(self.estimate_im, dtype=float)

    def linear(self) -> np.ndarray:
        return np.array(self.linear_re, dtype=float) + 1j * np.array(self.linear_im, dtype=float)

    def relative_error(self) -> np.ndarray:
        """``|l_est - l_lin| / |l_lin|`` at each frequency."""
        return np.abs(self.estimate() - self.linear()) / np.abs(self.linear())


@dataclass(frozen=True)
class FrequencyCheck:
    """The frequency-response check at the nominal trim: the nonlinear loop's responses against the linear ones.

    ``omega`` [rad/s] are the frequencies; ``input_amplitude`` (``u`` units) and ``output_amplitude_rad`` [rad]
    the sines' amplitudes at the plant input and at the measured attitude; ``settle_periods`` and
    ``fit_periods`` how each run was read. ``max_relative_error`` is the largest ``|l_est - l_lin| / |l_lin|``
    over every loop and frequency, at ``worst_point``, ``worst_channel``, ``worst_omega``; the linear loop
    describes the nonlinear one where that stays within ``describes_within``
    (:data:`kkv_analysis.linear.frequency_estimate.DESCRIBES_WITHIN`).
    """

    omega: tuple[float, ...]
    input_amplitude: float
    output_amplitude_rad: float
    settle_periods: int
    fit_periods: int
    loops: tuple[FrequencyCheckLoop, ...]
    max_relative_error: float = math.nan
    worst_point: str = ""
    worst_channel: int = -1
    worst_omega: float = math.nan
    describes_within: float = 0.1

    @classmethod
    def of(cls, checks, *, settle_periods: int, fit_periods: int, describes_within: float) -> FrequencyCheck:
        """From :class:`~kkv_analysis.linear.frequency_estimate.LoopResponseCheck` s on the same frequencies."""
        loops, amp = [], {"input": math.nan, "output": math.nan}
        for c in checks:
            amp[c.point] = float(c.amplitude)
            for r, ch in enumerate(c.channels):
                e, lin = np.asarray(c.estimate[r]), np.asarray(c.linear[r])
                loops.append(FrequencyCheckLoop(
                    point=c.point, channel=int(ch), estimate_re=tuple(map(float, e.real)),
                    estimate_im=tuple(map(float, e.imag)), linear_re=tuple(map(float, lin.real)),
                    linear_im=tuple(map(float, lin.imag))))
        omega = tuple(float(w) for w in checks[0].omega)
        worst = max(((float(err), lp, k) for lp in loops for k, err in enumerate(lp.relative_error())),
                    key=lambda t: t[0])
        return cls(omega=omega, input_amplitude=amp["input"], output_amplitude_rad=amp["output"],
                   settle_periods=int(settle_periods), fit_periods=int(fit_periods), loops=tuple(loops),
                   max_relative_error=worst[0], worst_point=worst[1].point, worst_channel=worst[1].channel,
                   worst_omega=omega[worst[2]], describes_within=float(describes_within))

    @property
    def describes(self) -> bool:
        """Whether the linear loop describes the nonlinear one at every frequency checked."""
        return self.max_relative_error <= self.describes_within

    def worst_at(self, point: str) -> tuple[float, int, float] | None:
        """(largest relative error, channel, frequency [rad/s]) at one injection point; None when not run there."""
        cands = [(float(err), lp.channel, self.omega[k]) for lp in self.loops if lp.point == point
                 for k, err in enumerate(lp.relative_error())]
        return max(cands, key=lambda t: t[0]) if cands else None


@dataclass(frozen=True)
class Timings:
    """Wall times of a run, for the console only (never in the report or its JSON: same inputs, same bytes)."""

    wall_s: float
    point_s_mean: float
    point_s_max: float


@dataclass(frozen=True)
class NonlinearDelayRecord:
    """The nonlinear loop's delay margin at the nominal trim beside the linear one
    (:func:`kkv_analysis.linear.nonlinear_delay.nonlinear_delay_margin` on
    :func:`~kkv_analysis.linear.nonlinear_delay.perturbed_trim_scenario`), or, the same record for another
    threshold bisected on the same run, its largest sample period
    (:func:`~kkv_analysis.linear.nonlinear_delay.largest_sample_period`: the threshold is the observer's and the
    law's sample period, ``linear_s`` its linear estimate ``2 tau_m`` and ``describes``, ``sentence``
    :func:`~kkv_analysis.linear.nonlinear_delay.sample_period_verdict`'s).

    The loop runs from ``offset_deg`` off the trim on every axis for ``horizon_s`` with a true transport delay on
    all three control inputs at once; the delay is bisected on ``[0, upper_s]`` to ``tolerance_s``: the loop holds
    at ``holds_at_s`` and fails at ``fails_at_s`` (None: it held up to ``upper_s``) for the reason ``failure``.
    ``linear_s`` is the linear delay margin at the plant input (the worst loop-at-a-time channel);
    ``describes`` and ``sentence`` are :func:`~kkv_analysis.linear.nonlinear_delay.delay_margin_verdict`'s.
    """

    holds_at_s: float
    fails_at_s: float | None
    tolerance_s: float
    upper_s: float
    evaluations: int
    failure: str
    offset_deg: float
    horizon_s: float
    linear_s: float | None
    describes: bool
    sentence: str


@dataclass(frozen=True)
class MarginsResult(StudyResult):
    """The margins study's result (:func:`kkv_analysis.studies.margins.study.run`)."""

    kind = "margins"
    schema_version = 1

    study: StudyInfo
    settings: Settings
    thresholds: Thresholds
    nominal: PointRecord
    sweeps: tuple[SweepResult, ...]
    maps: tuple[MapResult, ...]
    alternatives: tuple[AlternativeResult, ...]
    provenance: Provenance
    nominal_models: NominalModels | None = None
    #: the nonlinear loop's delay margin at the nominal trim (None: the nominal point has no linear margins)
    nonlinear_delay: NonlinearDelayRecord | None = None
    #: the nonlinear loop's largest sample period of the observer and the law at the nominal trim, beside the
    #: linear estimate 2 tau_m (None: the nominal point has no linear margins)
    largest_sample_period: NonlinearDelayRecord | None = None
    #: the study file's base scenario as run (:meth:`~kkv_analysis.scenario.Scenario.to_dict`), for the
    #: report's configuration section
    base_scenario: dict[str, Any] = field(default_factory=dict)
    #: the nonlinear loop's responses estimated from sine runs at the nominal trim against the linear ones
    #: (``[study.frequency_check]``; None when the study file has none, or the nominal point has no margins)
    frequency_check: FrequencyCheck | None = None
    timings: Timings | None = no_json()  # noqa: RUF009 (the contract's field helper: kept out of the JSON)

    def to_pandas(self):
        """The operating points as a pandas DataFrame, one row each (the columns of ``<stem>-points.csv``:
        sweep, parameter, value, abscissa, attitude, status, trim residual, envelope, reduced margins)."""
        import pandas as pd

        return pd.DataFrame(point_table(self))

    def base_points(self) -> list[PointRecord]:
        """Every operating point of the base controller: the nominal point, each sweep's and each map's."""
        return [self.nominal] + [p for s in self.sweeps for p in s.points] + [p for m in self.maps for p in m.points]

    def findings(self) -> list[Finding]:
        return [stability_robustness_finding(self)]


# --------------------------------------------------------------------------- the paper's claim


#: The margins that decide the claim, in the order the finding names them (the loop-at-a-time gain and phase margins
#: at the plant input and the disk margin for perturbations at plant input and output at once).
DECIDING = ("gain_margin_db_input", "phase_margin_deg_input", "disk_alpha_input_output")

#: Each reduced margin in plain words (what a finding's evidence says), with its unit and the scale to it.
_PLAIN = {
    "gain_margin_db_input": ("GM at the plant input", " dB", 1.0),
    "gain_margin_db_output": ("GM at the plant output", " dB", 1.0),
    "phase_margin_deg_input": ("PM at the plant input", "°", 1.0),
    "phase_margin_deg_output": ("PM at the plant output", "°", 1.0),
    "delay_margin_s_input": ("delay margin at the plant input", " ms", 1e3),
    "delay_margin_s_output": ("delay margin at the plant output", " ms", 1e3),
    "disk_alpha_lat_input": ("disk margin α at the plant input, one loop at a time", "", 1.0),
    "disk_alpha_lat_output": ("disk margin α at the plant output, one loop at a time", "", 1.0),
    "disk_alpha_multi_input": ("disk margin α at the plant input, all channels at once", "", 1.0),
    "disk_alpha_multi_output": ("disk margin α at the plant output, all channels at once", "", 1.0),
    "disk_alpha_input_output": ("disk margin α at plant input and output at once", "", 1.0),
}
assert set(_PLAIN) == set(WORST_KEYS)


def _g(v: float, digits: int = 3) -> str:
    from ...report import fmt

    return fmt(v, digits)


def _measure(key: str, value: float | None, threshold: float | None) -> str:
    """``"GM at the plant input 2.15 dB (threshold 6 dB)"`` in plain text."""
    name, unit, scale = _PLAIN[key]
    text = f"{name} {'—' if value is None else _g(scale * value) + unit}"
    return text + (f" (threshold {_g(scale * threshold)}{unit})" if threshold is not None else "")


def stability_robustness_finding(result: MarginsResult) -> Finding:
    """The margins study's answer to ``sim.stability_robustness`` ("The stability and robustness of the
    system can be seen explicitly", Sec. 4).

    The rule (from the nominal point, the base controller's envelope and the
    study's thresholds ``value >= threshold``):

    * the nominal point does not trim, or its linearisation is marginal
      (a pole on the imaginary axis): **not checkable** (the linearisation
      cannot decide stability);
    * the nominal linearised loop is unstable: **refuted** (an unstable
      linearisation means an unstable equilibrium, Lyapunov's indirect method);
    * stable, but at least one criterion fails at the nominal point: **not
      supported** (stability holds, robustness by the study's thresholds
      does not);
    * stable, every criterion holds at the nominal point and at every
      operating point of the sweeps and maps: **supported**;
    * stable, every criterion holds at the nominal point but not at every
      other operating point: **supported only in** the envelope (scope: how
      many points).

    Evidence: the nominal status and largest pole real part, the count of
    criteria met, the deciding margins (:data:`DECIDING`) with their
    thresholds, the envelope count and each alternative controller's count
    (e.g. the DOBC baseline).
    """
    from ..claims import CLAIMS

    claim_id = "sim.stability_robustness"
    assert any(c.id == claim_id for c in CLAIMS)
    nom, th = result.nominal, result.thresholds
    pts = result.base_points()
    inside = sum(p.in_envelope for p in pts)
    n_crit = sum(th.of(k) is not None for k in WORST_KEYS)  # the criteria a stable point is tested on
    ref = ", ".join(_g(v, 4) for v in nom.reference_deg)
    quick = " (quick run)" if result.study.quick else ""
    ev = [Evidence("margins", "nominal point",
                   f"attitude ({ref}) deg: {nom.status.replace('_', ' ')}"
                   + (f", largest closed-loop pole real part {_g(nom.max_real_pole, 4)} 1/s"
                      if nom.max_real_pole is not None else ""))]
    if nom.stable:
        ev.append(Evidence("margins", "criteria at the nominal point",
                           f"{nom.n_met} of {n_crit} margin criteria met"))
        ev += [Evidence("margins", f"nominal point: {_PLAIN[k][0]}", _measure(k, nom.worst[k], th.of(k)))
               for k in DECIDING]
        if result.nonlinear_delay is not None:  # the linear margin against the simulated loop with a true delay
            nl = result.nonlinear_delay.sentence
            ev.append(Evidence("margins", "nominal trim: nonlinear delay margin (every input delayed, simulated)",
                               nl[:1].upper() + nl[1:]))
        if result.largest_sample_period is not None:  # the sampled observer and law (ZOH) against 2 tau_m
            sp = result.largest_sample_period.sentence
            ev.append(Evidence("margins", "nominal trim: largest sample period (observer and law sampled, ZOH, "
                               "simulated)", sp[:1].upper() + sp[1:]))
    ev.append(Evidence("margins", "envelope",
                       f"{inside} of {len(pts)} operating points of the base controller meet every threshold{quick}"))
    compared = []
    for a in result.alternatives:
        r = a.record
        ev.append(Evidence("margins", f"alternative controller: {a.name}",
                           f"{a.name} at the nominal attitude: {r.status.replace('_', ' ')}"
                           + (f", {r.n_met} of {n_crit} margin criteria met, "
                              + _measure("disk_alpha_input_output", r.worst.disk_alpha_input_output,
                                         th.disk_alpha) if r.stable else "")))
        compared.append(f"{a.name} {r.n_met} of {n_crit}" if r.stable else f"{a.name} {r.status.replace('_', ' ')}")
    others = f"; of the other controllers at the nominal attitude, {', '.join(compared)} criteria met" if compared else ""
    ev += _observer_evidence(result, n_crit)
    if nom.status in ("trim_failed", "marginal"):
        what = "does not trim" if nom.status == "trim_failed" else "is marginally stable (a pole on the imaginary axis)"
        return Finding(claim_id, "not checkable",
                       f"At the nominal attitude ({ref}) deg the closed loop {what}, so its linearisation cannot "
                       "decide stability or robustness.", tuple(ev), grade="not_checkable")
    # a margin is read off a frequency grid at one linearisation per point: sampled, not proven
    common = dict(rests_on=rests_on(result), grade="sampled")
    groups = _failing_groups(result)
    failing = (tuple(f"{name} ({bad} of {n} points)" for name, bad, n in groups if bad)
               if any(bad < n for _, bad, n in groups) else (f"every operating point of the sweeps and maps "
                                                           f"({sum(n for _, _, n in groups)})",))
    if nom.status == "unstable":
        return Finding(claim_id, "refuted",
                       f"At the nominal attitude ({ref}) deg the linearised closed loop is unstable (largest pole "
                       f"real part {_g(nom.max_real_pole, 4)} 1/s).", tuple(ev), fails_in=("nominal point",),
                       **common)
    deciding = ", ".join(_measure(k, nom.worst[k], th.of(k)) for k in DECIDING)
    envelope = f"{inside} of {len(pts)} operating points meet every threshold{quick}"
    if nom.failing:
        return Finding(claim_id, "not supported",
                       f"The linearised loop is stable at the nominal attitude but meets only {nom.n_met} of {n_crit} "
                       f"margin criteria: {deciding}; {envelope}{others}.", tuple(ev),
                       fails_in=("nominal point",) + failing, **common)
    if inside == len(pts):
        return Finding(claim_id, "supported",
                       f"The linearised loop is stable and meets all {n_crit} margin criteria at the nominal attitude "
                       f"({deciding}) and at all {len(pts)} operating points{quick}{others}.", tuple(ev), **common)
    return Finding(claim_id, "supported only in",
                   f"The linearised loop meets all {n_crit} margin criteria at the nominal attitude ({deciding}), but "
                   f"only {envelope}{others}.",
                   tuple(ev), scope=f"{inside} of the {len(pts)} operating points analysed (the envelope)",
                   fails_in=failing, **common)


#: The sweeps that move the observer away from the model the margins rest on (see :func:`rests_on`).
OBSERVER_SWEEPS = {"observer.sign_smoothing": ("the sign smoothing ε", " rad/s"),
                   "observer.error_amplitude": ("the observer error amplitude A", " rad/s")}


def rests_on(result: MarginsResult) -> str:
    """What the margins' verdict rests on: the reconstructed, smoothed observer, linearised at e = 0."""
    eps = result.base_scenario.get("observer", {}).get("sign_smoothing") if result.base_scenario else None
    width = f" with ε = {_g(eps)} rad/s" if isinstance(eps, (int, float)) else ""
    return ("the reconstructed super-twisting observer (46), its sign(e) smoothed as tanh(e/ε)" + width
            + ", linearised at observer error e = 0; each margin read off a frequency grid")


def _failing_groups(result: MarginsResult) -> list[tuple[str, int, int]]:
    """(sweep or map name, points outside the envelope, points) for every sweep and map of the base controller."""
    groups = [(sw.name, sw.points) for sw in result.sweeps] + [(m.name, m.points) for m in result.maps]
    return [(name, sum(not p.in_envelope for p in points), len(points)) for name, points in groups]


def _observer_evidence(result: MarginsResult, n_crit: int) -> list[Evidence]:
    """How the verdict moves with the observer choices it rests on: criteria met along each observer sweep."""
    out = []
    for sw in result.sweeps:
        if sw.parameter not in OBSERVER_SWEEPS:
            continue
        name, unit = OBSERVER_SWEEPS[sw.parameter]
        cells = [f"{_g(p.value)}{unit}: " + (f"{p.n_met} of {n_crit}" if p.stable else p.status.replace("_", " "))
                 for p in sw.points]
        out.append(Evidence("margins", f"with {name}", "margin criteria met at the nominal attitude against "
                            f"{name}: " + "; ".join(cells)))
    return out


# --------------------------------------------------------------------------- the points as rows (report, CSV, pandas)


def point_entries(result: MarginsResult, *, alternatives: bool = True) -> list[tuple[str, str, Any, Any, PointRecord]]:
    """Every operating-point record of a result, as ``(group, parameter, value, x, record)``: the nominal
    point, each sweep's points, each map's (value ``"(x, y)"``) and, with ``alternatives``, the other
    controllers (parameter ``"alternative"``, value the method)."""
    items: list[tuple[str, str, Any, Any, PointRecord]] = [("nominal", "", None, None, result.nominal)]
    for sw in result.sweeps:
        items += [(sw.name, sw.parameter, r.value, r.x, r) for r in sw.points]
    for m in result.maps:
        items += [(m.name, f"{m.x_parameter} x {m.y_parameter}", f"({r.x:g}, {r.y:g})", None, r) for r in m.points]
    if alternatives:
        items += [(a.name, "alternative", a.method, None, a.record) for a in result.alternatives]
    return items


def point_table(result: MarginsResult) -> list[dict]:
    """One row per operating point (the rows of ``<stem>-points.csv`` and of :meth:`MarginsResult.to_pandas`):
    sweep, parameter, value, abscissa, attitude [deg], status, trim residual, envelope, and the reduced margins."""
    rows = []
    for name, parameter, value, x, r in point_entries(result):
        row = {"sweep": name, "parameter": parameter, "value": value, "x": x,
               "pitch_deg": r.reference_deg[0], "yaw_deg": r.reference_deg[1], "roll_deg": r.reference_deg[2],
               "status": r.status, "trim_residual": None if r.trim is None else r.trim.residual_inf,
               "in_envelope": r.in_envelope}
        row.update(r.worst.as_dict())
        rows.append(row)
    return rows


def display_value(key: str, v: float | None) -> float | None:
    """Delay margins are shown in ms."""
    if v is None:
        return None
    return 1e3 * v if key.startswith("delay") else v
