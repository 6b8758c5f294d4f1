"""The typed result of the robust-stability study (issue 29), and its answer to the robustness claim.

:class:`RobustStabilityResult` is what :func:`kkv_analysis.studies.robust_stability.study.run` returns and what the
report renders; ``robust_stability.json`` is its JSON form. Per operating point (:class:`PointResult`):
how the linearised loop's dependence on the box was covered (:class:`FamilyRecord`), the proven lower
bounds on the stability margin of the whole box and of its exact sub-box (:class:`BoundRecord`, the
answers of :func:`kkv_analysis.linear.robust_stability`), the smallest verified destabilising member of
the nonlinear loop (:class:`MemberRecord`), the worst-case disk margins (:class:`DiskRecord`), the gap
and the evidence grade of each bound (:mod:`kkv_analysis.evidence`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from ...evidence import GRADES, weakest
from ...report.typed import Evidence, Finding, Provenance, StudyResult, no_json

__all__ = ["BoundRecord", "DiskRecord", "FamilyRecord", "MemberRecord", "ParameterRecord", "PointResult",
           "Provenance", "RobustStabilityResult", "RobustnessVerdict", "RunInfo", "StudyInfo", "TimeResponse",
           "POINT_STATUSES", "CLAIM_ID"]

#: The claim of the paper this study answers (:mod:`kkv_analysis.studies.claims`).
CLAIM_ID = "sim.stability_robustness"

#: ``analysed``; ``nominal_unstable`` (the nominal linearised loop has a pole in the closed right half plane: no
#: margin); ``trim_failed`` (no operating point); ``error`` (the analysis raised: the message says what).
POINT_STATUSES = ("analysed", "nominal_unstable", "trim_failed", "error")


@dataclass(frozen=True)
class StudyInfo:
    """What was run."""

    title: str
    source: str
    monte_carlo_source: str
    margins_source: str
    quick: bool
    disturbance: str
    normal_k: float
    vertices: int
    interior: int
    seed: int
    search_iterations: int
    search_bisections: int
    response_t_final: float
    store: str


@dataclass(frozen=True)
class ParameterRecord:
    """One parameter of the family: its range [physical units] and how the linearisation depends on it."""

    name: str
    unit: str
    nominal: float
    lo: float
    hi: float
    kind: str  # "exact" or "trim_coupled" (kkv_analysis.linear.kkv_uncertain.classify)


@dataclass(frozen=True)
class FamilyRecord:
    """How the linearised loop's dependence on the box was built (:class:`~kkv_analysis.linear.kkv_uncertain.ParametricModel`).

    ``block_rows``, ``block_cols``, ``block_bound``: the complex block that encloses the trim-coupled deviation
    (0 without one); ``block_tolerance``: the largest complex perturbation on that support the nominal loop
    tolerates (small gain, on a frequency grid; attained at ``block_tolerance_frequency`` [rad/s]), and
    ``block_scale_limit = block_tolerance / block_bound``: the most that enclosure can prove
    (:func:`kkv_analysis.linear.kkv_uncertain.block_tolerance`); ``remainder_*``: the deviation from the affine
    part (the chords), for the record.

    ``box_route``: how the whole box's family was built. ``"input_scaled"``
    (:func:`kkv_analysis.linear.kkv_uncertain.whole_box_family`): every parameter a real scalar, the
    trim-coupled ones by their secants in the input-scaled coordinates (``reciprocal``: the entries taken as
    their reciprocal), and the ``block_*`` fields and ``remainder_max``/``remainder_growth`` are then the
    remainder block's; ``"complex_block"``: the trim-coupled deviation as one complex block (the loop has no
    input-scaled coordinates). ``box_channels``: the whole box's LFT's ``(w, z)`` channel counts.
    """

    states: int
    lft_states: int
    parameters: tuple[ParameterRecord, ...]
    left_out: dict[str, str]
    affinity_defect: float
    remainder_samples: int
    remainder_vertices: int
    remainder_growth: float
    remainder_max: float
    coupled_max: float
    block_rows: int
    block_cols: int
    block_bound: float
    block_tolerance: float
    block_tolerance_frequency: float
    block_scale_limit: float
    coverage_grade: str
    nominal_max_real_pole: float
    evaluations: int
    box_route: str = "complex_block"
    box_channels: tuple[int, int] = (0, 0)
    reciprocal: tuple[str, ...] = ()

    @property
    def exact(self) -> list[str]:
        return [p.name for p in self.parameters if p.kind == "exact"]

    @property
    def trim_coupled(self) -> list[str]:
        return [p.name for p in self.parameters if p.kind == "trim_coupled"]


@dataclass(frozen=True)
class BoundRecord:
    """One robust-stability analysis of an LFT family (:func:`kkv_analysis.linear.robust_stability`).

    ``family``: ``"box"`` (every parameter; the trim-coupled ones as a complex block) or ``"exact"`` (the
    exact parameters only, the trim-coupled ones nominal). ``lower`` is proven for the LFT family;
    ``grade`` is the grade of "every member of the KKV loop's box scaled by ``lower`` is stable" (the
    weakest of the LFT proof and the family's coverage). ``mu_intervals``: ``(w_lo, w_hi, beta)`` [rad/s, -],
    the proven mu upper bound ``beta`` over each frequency interval; ``mu_lower_points``: ``(w, mu)`` of the
    mu lower bound at the frequencies it was evaluated. ``error``: why there is no analysis (e.g. the
    LFT's size limit), else ``""``.
    """

    family: str
    lower: float
    upper: float
    critical_frequency: float
    status: str
    method: str
    destabilising: dict[str, float]
    verification: Any
    mu_intervals: tuple[tuple[float, float, float], ...]
    mu_lower_points: tuple[tuple[float, float], ...]
    grade: str
    error: str = ""


@dataclass(frozen=True)
class MemberRecord:
    """A member of the box whose own nonlinear loop was re-trimmed and re-linearised.

    ``scale``: the box scaled by this about the nominal holds it on its boundary (normalised, the LFT's
    normalisation); ``max_real_pole`` [1/s] and ``frequency`` [rad/s]: its pole of largest real part;
    ``sensitivity``: ``d Re(lambda)/d delta_i`` there, for the parameters that move it most.
    """

    scale: float
    values: dict[str, float]
    deltas: dict[str, float]
    max_real_pole: float
    frequency: float
    diagnosis: str
    sensitivity: dict[str, float]


@dataclass(frozen=True)
class DiskRecord:
    """The worst-case disk margin over a family (:func:`kkv_analysis.linear.worst_case_disk_margin`), at the
    plant ``input`` or ``output``, balanced skew; ``lower`` is the proven bound on alpha over the LFT family,
    ``worst_alpha`` its worst member's (the LFT's), ``member_alpha`` that member's own nonlinear loop re-trimmed
    and re-linearised, ``nominal_alpha`` the nominal loop's (:func:`kkv_analysis.linear.disk.disk_margins_mimo`)."""

    loop: str
    family: str
    lower: float
    worst_alpha: float
    member_alpha: float
    nominal_alpha: float
    critical_frequency: float
    worst_member: dict[str, float]
    status: str
    method: str
    grade: str
    error: str = ""


@dataclass(frozen=True)
class PointResult:
    """Everything measured at one operating point.

    ``lower``: the proven lower bound on the box's stability margin (the ``box`` family's; NaN without one);
    ``upper``: the scale of the smallest verified destabilising member (inf: none found up to the search's
    largest scale); ``gap = upper / lower - 1``. ``grades``: the evidence grade of each (``lower``,
    ``upper``, ``lower_exact``).
    """

    label: str
    reference_deg: tuple[float, float, float]
    status: str
    diagnosis: str
    family: FamilyRecord | None
    box: BoundRecord | None
    exact: BoundRecord | None
    member: MemberRecord | None
    stable_below: MemberRecord | None
    disk: tuple[DiskRecord, ...]
    lower: float
    upper: float
    grades: dict[str, str]
    search_evaluations: int

    @property
    def gap(self) -> float:
        if not (math.isfinite(self.lower) and self.lower > 0 and math.isfinite(self.upper)):
            return math.inf
        return self.upper / self.lower - 1.0


@dataclass(frozen=True)
class TimeResponse:
    """The nonlinear loop of one member (its trim scenario, a 0.5 deg pitch offset at the start), simulated with
    the compiled engine: the peak of the observer error ``|omega_hat - omega|`` [rad/s] over each window of
    ``window_s`` seconds, against the window's end time [s]; ``max_real_pole``: its linearisation's [1/s]."""

    label: str
    scale: float
    max_real_pole: float
    frequency: float
    window_s: float
    t: tuple[float, ...]
    peak_observer_error: tuple[float, ...]
    peak_attitude_error_deg: tuple[float, ...]
    outcome: str


@dataclass(frozen=True)
class RobustnessVerdict:
    """The study's answer to :data:`CLAIM_ID`, with its evidence grade (:mod:`kkv_analysis.evidence`)."""

    verdict: str
    scope: str
    grade: str
    summary: str
    evidence: tuple[Evidence, ...]

    def __post_init__(self) -> None:
        if self.grade not in GRADES:
            raise ValueError(f"RobustnessVerdict.grade must be one of {list(GRADES)}; got {self.grade!r}")


@dataclass(frozen=True)
class RunInfo:
    """What one call of ``run`` did (console only)."""

    resumed: int
    analysed: int
    elapsed_s: float
    nominal_s: float


@dataclass(frozen=True)
class RobustStabilityResult(StudyResult):
    """The robust-stability study's result (``robust_stability.json``)."""

    kind: ClassVar[str] = "robust_stability"
    schema_version: ClassVar[int] = 1

    study: StudyInfo
    provenance: Provenance
    nominal: PointResult
    points: tuple[PointResult, ...]
    responses: tuple[TimeResponse, ...]
    verdict: RobustnessVerdict
    run_info: RunInfo | None = no_json(None)

    def all_points(self) -> list[PointResult]:
        return [self.nominal, *self.points]

    def findings(self) -> list[Finding]:
        """The answer to the robustness claim, with its grade (:attr:`RobustnessVerdict.grade`), the points
        where it fails (a verified unstable member within the box, or an unstable nominal loop) and what it
        rests on."""
        v = self.verdict
        fails_in = () if v.verdict == "supported" else tuple(
            p.label for p in self.all_points() if p.status == "nominal_unstable" or p.upper <= 1.0)
        return [Finding(claim_id=CLAIM_ID, verdict=v.verdict, scope=v.scope, summary=v.summary, evidence=v.evidence,
                        study="robust_stability", grade=v.grade, fails_in=fails_in,
                        rests_on=("the linearisation at each trim (a finite-difference Jacobian) of the loop with the "
                                  "reconstructed, smoothed observer at zero estimation error, whose square-root "
                                  "term adds damping at any finite error; for the trim-coupled parameters, a "
                                  "deviation bound measured on sampled members"))]


def combined_grade(*grades: str) -> str:
    """The grade of a conclusion resting on all of ``grades`` (:func:`kkv_analysis.evidence.weakest`)."""
    return weakest(grades)
