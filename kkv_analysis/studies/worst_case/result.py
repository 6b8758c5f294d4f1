"""The typed result of the worst-case study.

:class:`WorstCaseResult` is what :func:`kkv_analysis.studies.worst_case.study.run`
returns and what the report renders; ``worst_case.json`` is its JSON form
(:func:`~kkv_analysis.report.typed.result_to_json`), with ``objectives``: for
each objective the worst value found by the search (with its unit), the Monte
Carlo worst value on the same objective, by how much the search is worse, the
parameters of the worst case and the evaluation count.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ...report.typed import Provenance, StudyResult, no_json

__all__ = ["BoxCoordinate", "ObjectiveResult", "Provenance", "RunInfo", "ScaleResult", "ScaleStep", "StudyInfo",
           "WorstCaseResult"]


@dataclass(frozen=True)
class StudyInfo:
    """What was run: the study file, the Monte Carlo file it reads its set from, horizon, seeds, budgets."""

    title: str
    source: str
    monte_carlo_source: str
    quick: bool
    seed: int
    monte_carlo_seed: int
    engine: str
    t_final: float
    transient_s: float
    normal_k: float
    reference_deg: tuple[float, float, float]
    disturbance: str
    frequency_points: int
    comparison_samples: int
    comparison_margin_every: int
    start_from_comparison: bool
    store: str
    comparison_store: str
    settings: dict[str, Any]


@dataclass(frozen=True)
class BoxCoordinate:
    """One coordinate of the box: the draw of one element, its bounds and its nominal draw (unit of the parameter)."""

    name: str
    path: str
    unit: str
    lo: float
    hi: float
    nominal: float
    elements: int


@dataclass(frozen=True)
class ObjectiveResult:
    """One objective: the worst case found by the search and the Monte Carlo worst on the same objective.

    Attributes
    ----------
    name, label, unit : str
        ``band_distance`` (deg), ``tracking_error`` (deg) or ``disk_margin`` (alpha, no unit).
    sense : {"min", "max"}
        The worst case is the least (``min``) or the greatest (``max``) value.
    worst_value : float or None
        The objective at the worst case, as re-simulated from its parameters.
    searched_value : float or None
        The value the search's own evaluation gave (``resimulation_agrees``: equal to 1e-9).
    value_with_nominal_initial : float or None
        The objective of the same member with the initial state (the ``initial.*`` entries) at its nominal
        value: whether the worst case comes from the plant or from where the run starts.
    worst_outcome, worst_message : str
        The re-simulation's outcome (``completed`` or the diagnosis) and its message; with the margin
        status for the disk margin.
    parameters : dict of str to float
        The worst case's parameter values (element names as the Monte Carlo samples'), in their units.
    draws : dict of str to float
        The draws behind them (value = draw, nominal + draw or nominal * draw, as the entry's mode says);
        the box bounds are on the draws.
    evaluations : int
        Evaluations the search asked for (its budget, fewer when stopped early).
    not_members : int
        Of which not members of the set (invalid scenario, failed evaluation or trim).
    monte_carlo_worst_value : float or None
        The worst value among the comparison samples on the same objective.
    monte_carlo_worst_index : int or None
        Its sample index.
    monte_carlo_samples : int
        Comparison samples with a value of this objective.
    at_least_as_bad : bool or None
        Whether the search's worst case is at least as bad as the Monte Carlo worst (None: no comparison).
    worse_by : float or None
        By how much, in the objective's unit (positive: the search found worse).
    convergence : tuple of float
        The worst value found after each evaluation (NaN until the first member).
    """

    name: str
    label: str
    unit: str
    sense: str
    worst_value: float | None
    searched_value: float | None
    resimulation_agrees: bool
    value_with_nominal_initial: float | None
    worst_outcome: str
    worst_message: str
    parameters: dict[str, float]
    draws: dict[str, float]
    evaluations: int
    not_members: int
    monte_carlo_worst_value: float | None
    monte_carlo_worst_index: int | None
    monte_carlo_samples: int
    at_least_as_bad: bool | None
    worse_by: float | None
    convergence: tuple[float, ...]


@dataclass(frozen=True)
class ScaleStep:
    """One scale of the scale search: did its search find a failing member, with how many evaluations."""

    scale: float
    failed: bool
    evaluations: int
    least_band_distance_deg: float | None
    outcome: str
    parameters: dict[str, float]


@dataclass(frozen=True)
class ScaleResult:
    """(d): the smallest scale of the box about the nominal at which a member leaves the band or is stopped.

    ``entries`` says which entries were scaled (``"plant"``: the plant's, the initial state keeping its box;
    ``"all"``).

    ``smallest_failing_scale`` is the least scale at which a failing member was found (``None``: none up
    to ``max_scale``); ``largest_passing_scale`` the greatest scale below it whose search found none (a
    search that finds no failure is evidence, not proof, that there is none).
    """

    entries: str
    steps: tuple[ScaleStep, ...]
    smallest_failing_scale: float | None
    largest_passing_scale: float | None
    max_scale: float
    evaluations: int


@dataclass(frozen=True)
class RunInfo:
    """What one call of ``run`` did (console only: not in the JSON nor the report)."""

    new_evaluations: int
    stored_evaluations: int
    comparison_new: int
    comparison_resumed: int
    elapsed_s: float
    scheduler: str


@dataclass(frozen=True)
class WorstCaseResult(StudyResult):
    """The worst-case study's result (``worst_case.json``)."""

    kind: ClassVar[str] = "worst_case"
    schema_version: ClassVar[int] = 1

    study: StudyInfo
    provenance: Provenance
    box: tuple[BoxCoordinate, ...]
    objectives: tuple[ObjectiveResult, ...]
    scale: ScaleResult | None
    run_info: RunInfo | None = no_json(None)

    def objective(self, name: str) -> ObjectiveResult:
        """The objective of that name."""
        for o in self.objectives:
            if o.name == name:
                return o
        raise KeyError(f"no objective {name!r}; have {[o.name for o in self.objectives]}")
