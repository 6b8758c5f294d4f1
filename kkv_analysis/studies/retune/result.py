"""The typed result of the retune study.

:class:`RetuneResult` is what :func:`kkv_analysis.studies.retune.study.run` returns
and what the report renders; ``retune.json`` is its JSON form
(:func:`~kkv_analysis.report.typed.result_to_json`), with ``designs``: every
design the search scored, each with its gains, the margin criteria met out of
the total (over the nominal point and the envelope), its disk margins, its
tracking metrics on each working condition and whether the band was kept;
``front`` (the Pareto front of the input-output disk margin against the
post-transient error), ``best`` (the best compromise), ``binding`` (which
criteria bind) and ``rerun`` (the other studies with the paper's and the
retuned gains side by side).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ...report.typed import Provenance, StudyResult, no_json

__all__ = ["ConditionOutcome", "CriterionBinding", "Design", "GainInfo", "PointMargins", "Provenance",
           "RerunRow", "RetuneResult", "RunInfo", "StudyInfo"]


@dataclass(frozen=True)
class StudyInfo:
    """What was run: the study file and the files it reads, horizon, seed, budget, thresholds and envelope."""

    title: str
    source: str
    margins_source: str
    paper_source: str
    quick: bool
    seed: int
    engine: str
    t_final: float
    transient_s: float
    tracking_factor: float
    thresholds: dict[str, float]
    nominal_deg: tuple[float, float, float]
    envelope_map: str
    envelope_deg: tuple[tuple[float, float, float], ...]
    frequency_points: int
    population: int
    generations: int
    store: str
    settings: dict[str, Any]


@dataclass(frozen=True)
class GainInfo:
    """One decision variable: its parameter, unit, bounds, scale and the paper's value."""

    parameter: str
    unit: str
    lo: float
    hi: float
    scale: str
    paper: float


@dataclass(frozen=True)
class ConditionOutcome:
    """A design on one working condition (a 30 s simulation, or the quick horizon).

    ``max_error_after_transient_deg`` is the largest |xi - xi_d| over the axes after the transient (None when the
    run stopped before it ended); ``limit_deg`` the constraint on it (``tracking_factor`` times the paper gains').
    """

    name: str
    outcome: str
    band_kept: bool
    max_error_after_transient_deg: float | None
    band_distance_deg: float | None
    limit_deg: float | None


@dataclass(frozen=True)
class PointMargins:
    """A design's margins at one operating point (the nominal attitude or an envelope point).

    ``worst`` holds the reduced margins (:data:`~kkv_analysis.linear.operating_point.WORST_KEYS`; None unless the
    point is stable), ``criteria_met`` how many of its thresholded criteria it meets.
    """

    label: str
    reference_deg: tuple[float, float, float]
    status: str
    diagnosis: str
    criteria_met: int
    criteria_total: int
    worst: dict[str, float | None]


@dataclass(frozen=True)
class Design:
    """One design the search scored.

    Attributes
    ----------
    index : int
        Order of scoring (0: the paper's gains).
    generation : int
        NSGA-II generation (0: the initial population).
    gains : dict of str to float
        The decision variables' values.
    criteria_met, criteria_total : int
        Margin criteria met, over the nominal point and every envelope point (11 per point with a delay-margin
        threshold).
    margin_shortfall : float
        Sum over points and criteria of ``max(0, 1 - value / threshold)`` (1 per criterion of a point that is not
        stable): the margin constraint, 0 when every criterion is met.
    disk_alpha_io_nominal, disk_alpha_io_worst : float
        The simultaneous input-output disk margin at the nominal point and its least over the nominal point and
        the envelope (0 at a point that is not stable): the first objective.
    reduced_margins : dict of str to float or None
        Each reduced margin's least over the points (None when a point is not stable).
    unstable_points : int
        Points that are not stable (unstable, marginal, trim failed or error).
    conditions : tuple of ConditionOutcome
    max_error_after_transient_deg : float or None
        The largest post-transient error over the conditions: the second objective.
    band_kept, tracking_ok, margins_met : bool
        The three constraints.
    feasible : bool
        All three met.
    on_front : bool
        On the Pareto front (of the designs that keep the band and the tracking constraint).
    """

    index: int
    generation: int
    gains: dict[str, float]
    criteria_met: int
    criteria_total: int
    margin_shortfall: float
    disk_alpha_io_nominal: float
    disk_alpha_io_worst: float
    reduced_margins: dict[str, float | None]
    unstable_points: int
    conditions: tuple[ConditionOutcome, ...]
    max_error_after_transient_deg: float | None
    band_kept: bool
    tracking_ok: bool
    margins_met: bool
    feasible: bool
    on_front: bool


@dataclass(frozen=True)
class CriterionBinding:
    """One margin criterion across the search: how near any design came to its threshold.

    ``best_value`` is the largest, over the designs, of the criterion's least value over the points (None when no
    design was stable at every point); ``designs_meeting`` how many designs meet it at every point;
    ``compromise_failing_points`` at how many points the best compromise fails it. A criterion binds when no
    design meets it (or the best compromise fails it).
    """

    key: str
    threshold: float
    unit: str
    paper_value: float | None
    compromise_value: float | None
    best_value: float | None
    designs_meeting: int
    compromise_failing_points: int


@dataclass(frozen=True)
class RerunRow:
    """One number of another study, with the paper's gains and with the retuned gains."""

    study: str
    quantity: str
    unit: str
    paper: float | None
    retuned: float | None
    better: str
    note: str


@dataclass(frozen=True)
class RunInfo:
    """What one call of ``run`` did (console only: not in the JSON nor the report)."""

    new_units: int
    stored_units: int
    elapsed_s: float
    design_cpu_s_mean: float
    unit_cpu_s: dict[str, float]
    rerun_s: float
    scheduler: str


@dataclass(frozen=True)
class RetuneResult(StudyResult):
    """The retune study's result (``retune.json``)."""

    kind: ClassVar[str] = "retune"
    schema_version: ClassVar[int] = 1

    study: StudyInfo
    provenance: Provenance
    gains: tuple[GainInfo, ...]
    designs: tuple[Design, ...]
    paper: int
    front: tuple[int, ...]
    best: int | None
    all_met: bool
    binding: tuple[CriterionBinding, ...]
    paper_points: tuple[PointMargins, ...]
    best_points: tuple[PointMargins, ...]
    rerun: tuple[RerunRow, ...]
    rerun_gains: dict[str, float]
    run_info: RunInfo | None = no_json(None)

    def design(self, index: int) -> Design:
        """The design of that index."""
        for d in self.designs:
            if d.index == index:
                return d
        raise KeyError(f"no design {index}; have 0..{len(self.designs) - 1}")
