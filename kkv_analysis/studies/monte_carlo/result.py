"""The typed result of the Monte Carlo study, and its answers to the paper's claims.

:class:`MonteCarloResult` is what :func:`kkv_analysis.studies.monte_carlo.study.run`
returns and what the report renders; :func:`~kkv_analysis.report.typed.result_from_json`
rebuilds it from ``monte_carlo.json``. Every sample is kept (:class:`Sample`,
the store's record without its wall times), so the JSON holds the same numbers
as ``<study>-samples.csv`` and a report can be rendered again from the JSON alone.

:meth:`MonteCarloResult.findings` answers the claims of
:mod:`kkv_analysis.studies.claims` that name ``monte_carlo``:

* ``sim.band``: the band kept in every simulated sample (``band_violation`` false);
* ``sim.two_degrees``: the largest |xi - xi_d| of every simulated sample at most
  :data:`TWO_DEGREES` (the paper's 2 deg, "within": ``<=``);
* ``sim.stability_robustness``: the sampled plants' linearised loops stable and
  meeting every margin threshold of ``[study.margins.thresholds]`` (those of
  ``studies/margins.toml``).

A claim about the whole manoeuvre cannot be decided by a horizon that ends
before the first reference jump (the ``--quick`` run): then the two simulation
claims are ``"not checkable"`` and the summary says why, with what was seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ...linear.operating_point import WORST_KEYS
from ...report.typed import Evidence, Finding, Provenance, StudyResult, no_json
from ..common import first_reference_jump_s
from ..margins.result import WorstMargins

__all__ = [
    "TWO_DEGREES",
    "BandViolation",
    "Correlation",
    "DistributionInfo",
    "FailureRow",
    "MarginSettingsInfo",
    "MarginStats",
    "MarginsSummary",
    "MetricStats",
    "MissingSample",
    "MonteCarloResult",
    "Provenance",
    "RunInfo",
    "Sample",
    "SampleMargins",
    "StatusRow",
    "StudyInfo",
    "ThresholdRow",
    "first_reference_jump_s",
]

#: The paper's tracking bound (Sec. 4: "limited within 2 deg") [deg]; a sample meets it when max |error| <= 2.
TWO_DEGREES = 2.0


@dataclass(frozen=True)
class SampleMargins(WorstMargins):
    """A sample's stability margins at the trim (the store's margin entry without its wall time): the reduced
    margins of a point (:class:`~..margins.result.WorstMargins`, defined once), its status and the uniform gain.

    ``status`` is ``"stable"``, ``"marginal"``, ``"unstable"``, ``"trim_failed"`` or ``"error"``; the
    reduced margins (:data:`~kkv_analysis.linear.operating_point.WORST_KEYS`; delay margins in s, gain
    margins in dB, phase margins in deg; ``inf`` where a loop has no crossover) are ``None`` unless stable.
    """

    status: str = field(kw_only=True)
    diagnosis: str = field(kw_only=True)
    uniform_gain_lower: float | None = None

    def value(self, key: str) -> float | None:
        """The reduced margin ``key`` (a name of ``WORST_KEYS`` or ``uniform_gain_lower``)."""
        return getattr(self, key)

    @classmethod
    def from_entry(cls, m: dict[str, Any]) -> SampleMargins:
        """From the store's margin entry (infinite margins stored as the string ``"inf"``)."""
        def num(v: Any) -> float | None:
            return None if v is None else float(v)
        return cls(status=m["status"], diagnosis=m["diagnosis"] or "",
                   **{k: num(m[k]) for k in (*WORST_KEYS, "uniform_gain_lower")})


assert tuple(f for f in SampleMargins.__dataclass_fields__ if f not in ("status", "diagnosis")) == (
    *WORST_KEYS, "uniform_gain_lower")


@dataclass(frozen=True)
class Sample:
    """One sample: outcome, metrics over the simulated interval (``None`` when not simulated), drawn values, margins.

    Units: errors and band distance in deg, IAE in deg s, times in s; the command ``u`` in the unit of the
    actuator map g(u), an angular acceleration (rad/s^2; the torque is J g(u)), so peak ‖u‖ in rad/s^2 and
    ∫‖u‖ dt in rad/s. ``max_error_axes_deg`` is per axis [pitch, yaw, roll].
    """

    index: int
    outcome: str
    message: str
    params: dict[str, float]
    margins: SampleMargins | None = None
    t_end_s: float | None = None
    diagnosis_time_s: float | None = None
    max_error_deg: float | None = None
    max_error_axes_deg: tuple[float, float, float] | None = None
    max_error_after_transient_deg: float | None = None
    iae_deg_s: float | None = None
    band_distance_deg: float | None = None
    band_violation: bool | None = None
    band_exit_time_s: float | None = None
    u_norm_peak: float | None = None
    u_norm_integral: float | None = None
    n_rhs: int | None = None
    n_steps: int | None = None

    _SCALARS: ClassVar[tuple[str, ...]] = (
        "t_end_s", "diagnosis_time_s", "max_error_deg", "max_error_after_transient_deg", "iae_deg_s",
        "band_distance_deg", "band_exit_time_s", "u_norm_peak", "u_norm_integral")

    def metric(self, name: str) -> float | None:
        """A metric by its record name (``"max_error_deg"``, ``"u_norm_peak"``, ...)."""
        return getattr(self, name)

    @classmethod
    def from_record(cls, r: dict[str, Any]) -> Sample:
        """From a stored record (:func:`kkv_analysis.montecarlo.task.run_sample`); its wall times are dropped."""
        axes = None if r["max_error_deg[0]"] is None else tuple(float(r[f"max_error_deg[{i}]"]) for i in range(3))

        def num(v: Any) -> float | None:
            return None if v is None else float(v)
        return cls(
            index=int(r["index"]), outcome=r["outcome"], message=r["message"] or "",
            params={k: float(v) for k, v in r["params"].items()},
            margins=None if r.get("margins") is None else SampleMargins.from_entry(r["margins"]),
            max_error_axes_deg=axes, band_violation=None if r["band_violation"] is None else bool(r["band_violation"]),
            n_rhs=r["n_rhs"], n_steps=r["n_steps"], **{k: num(r[k]) for k in cls._SCALARS})

    def to_record(self) -> dict[str, Any]:
        """The store's record form (without wall times): the CSV's row and the input of the analysis functions."""
        rec: dict[str, Any] = {"index": self.index, "outcome": self.outcome, "message": self.message,
                               "params": dict(self.params)}
        rec.update({k: getattr(self, k) for k in self._SCALARS})
        axes = self.max_error_axes_deg
        for i in range(3):
            rec[f"max_error_deg[{i}]"] = None if axes is None else axes[i]
        rec.update(band_violation=self.band_violation, n_rhs=self.n_rhs, n_steps=self.n_steps)
        m = self.margins
        rec["margins"] = None if m is None else {"status": m.status, "diagnosis": m.diagnosis,
                                                 **{k: m.value(k) for k in (*WORST_KEYS, "uniform_gain_lower")}}
        return rec


@dataclass(frozen=True)
class StudyInfo:
    """What was run: the study file, the sample count, horizon, engine, store, and the ``[study]`` settings."""

    title: str
    source: str
    quick: bool
    samples: int
    seed: int
    engine: str
    t_final: float
    transient_s: float
    chunk_size: int
    workers: int
    retries: int
    store: str
    fingerprint: str
    settings: dict[str, Any]


@dataclass(frozen=True)
class DistributionInfo:
    """One sampled parameter: dotted path, unit, shape, nominal value and the distribution in words."""

    path: str
    unit: str
    text: str
    dist: str
    mode: str
    shared: bool
    shape: tuple[int, ...]
    nominal: tuple[float, ...]
    lo: tuple[float, ...] | None = None
    hi: tuple[float, ...] | None = None
    mean: tuple[float, ...] | None = None
    std: tuple[float, ...] | None = None


@dataclass(frozen=True)
class FailureRow:
    """Samples of one outcome other than ``completed``: count, fraction, first samples, stop times, an example."""

    outcome: str
    count: int
    fraction: float
    indices: tuple[int, ...]
    example: str
    time_min_s: float | None
    time_median_s: float | None


@dataclass(frozen=True)
class MetricStats:
    """Statistics of a metric over the simulated samples with a finite value (all ``None`` when ``n = 0``)."""

    metric: str
    n: int
    mean: float | None = None
    std: float | None = None
    min: float | None = None
    p05: float | None = None
    median: float | None = None
    p95: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class BandViolation:
    """Samples that left the band, of the simulated ones, with the exact 95 % interval and the exit times [s]."""

    simulated: int
    violations: int
    rate: float | None
    ci95: tuple[float, float] | None
    exits: int
    exit_min_s: float | None
    exit_median_s: float | None
    exit_max_s: float | None


@dataclass(frozen=True)
class Correlation:
    """Spearman's rho and its p-value of one sampled element with each metric (``None``: undefined)."""

    parameter: str
    n: int
    rho: dict[str, float | None]
    p: dict[str, float | None]


@dataclass(frozen=True)
class MissingSample:
    """A sample not in the store, and why."""

    index: int
    reason: str


@dataclass(frozen=True)
class MarginSettingsInfo:
    """The trim and frequency grid of every sample's margins, and the thresholds."""

    reference_deg: tuple[float, float, float]
    disturbance: str
    frequency_points: int
    frequency_range: tuple[float, float]
    every: int
    sigmas: tuple[float, ...]
    thresholds: dict[str, float]


@dataclass(frozen=True)
class StatusRow:
    """Samples of one margin status."""

    status: str
    count: int
    fraction: float
    indices: tuple[int, ...]
    example: str


@dataclass(frozen=True)
class MarginStats:
    """A reduced margin over the stable samples (``n_infinite``: no crossover)."""

    key: str
    n: int
    n_infinite: int
    min: float | None = None
    p05: float | None = None
    median: float | None = None
    p95: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class ThresholdRow:
    """Samples meeting one threshold (``key = "all"``: every threshold), of those whose analysis finished."""

    key: str
    threshold_name: str
    threshold: float | None
    meeting: int
    n: int
    fraction: float | None
    ci95: tuple[float, float] | None


@dataclass(frozen=True)
class MarginsSummary:
    """The margin part of the study (present when ``[study.margins].enabled``)."""

    settings: MarginSettingsInfo
    selected: int
    selected_expected: int
    analysed: int
    outcomes: dict[str, int]
    without_scenario: tuple[int, ...]
    statuses: tuple[StatusRow, ...]
    statistics: tuple[MarginStats, ...]
    thresholds: tuple[ThresholdRow, ...]
    worst: tuple[int, ...]
    sensitivity: tuple[Correlation, ...]

    def stats(self, key: str) -> MarginStats:
        """The statistics of reduced margin ``key``."""
        return next(s for s in self.statistics if s.key == key)

    @property
    def every_threshold(self) -> ThresholdRow:
        """The row counting the samples that meet every threshold."""
        return next(t for t in self.thresholds if t.key == "all")

    def count(self, status: str) -> int:
        """Samples of margin status ``status``."""
        return next((s.count for s in self.statuses if s.status == status), 0)


@dataclass(frozen=True)
class RunInfo:
    """What one call of ``run`` did (console only: never in the JSON or the report)."""

    resumed: int
    new: int
    elapsed_s: float
    rate: float | None
    lost: list[dict]
    stopped_early: bool
    scheduler: str | None
    store: str
    damaged: list[dict]
    mean_wall_s: float | None = None
    mean_margin_s: float | None = None


def _n(x: float, d: int = 3) -> str:
    return f"{x:.{d}g}"


@dataclass(frozen=True)
class MonteCarloResult(StudyResult):
    """The Monte Carlo study's result (module notes); ``worst`` and ``margins.worst`` are sample indices."""

    kind: ClassVar[str] = "monte_carlo"
    schema_version: ClassVar[int] = 1

    study: StudyInfo
    provenance: Provenance
    distributions: tuple[DistributionInfo, ...]
    counts: dict[str, int]
    failures: tuple[FailureRow, ...]
    metrics: tuple[MetricStats, ...]
    band_violation: BandViolation
    ranking_metric: str
    worst: tuple[int, ...]
    sensitivity: tuple[Correlation, ...]
    missing: tuple[MissingSample, ...]
    margins: MarginsSummary | None
    base_scenario: dict[str, Any]
    samples: tuple[Sample, ...]
    run_info: RunInfo | None = no_json()  # noqa: RUF009 -- a field() with metadata, as the contract defines it
    _by_index: dict = field(default=None, init=False, repr=False, compare=False, metadata={"json": False})

    def to_pandas(self):
        """The samples as a pandas DataFrame, one row per sample indexed by its index (the columns of
        :func:`kkv_analysis.montecarlo.frame.samples_frame`: outcome, metrics, ``param.<key>``,
        ``margin.<name>``)."""
        from ...montecarlo.frame import samples_frame

        return samples_frame(s.to_record() for s in self.samples)

    def sample(self, index: int) -> Sample:
        """The sample of index ``index``."""
        by = self._by_index
        if by is None:
            by = {s.index: s for s in self.samples}
            object.__setattr__(self, "_by_index", by)
        return by[index]

    def outcome_counts(self) -> list[tuple[str, int]]:
        """``(outcome, samples)``, ``completed`` first, then by decreasing count and name (JSON sorts its keys)."""
        return sorted(self.counts.items(), key=lambda kv: (kv[0] != "completed", -kv[1], kv[0]))

    def metric_stats(self, name: str) -> MetricStats:
        """The statistics of metric ``name``."""
        return next(m for m in self.metrics if m.metric == name)

    @property
    def simulated(self) -> list[Sample]:
        """The samples that were simulated (completed, or stopped with a diagnosis)."""
        return [s for s in self.samples if s.max_error_deg is not None]

    @property
    def horizon_decides(self) -> bool:
        """Whether the horizon reaches the reference's first jump (else a whole-manoeuvre claim is undecided)."""
        return self.study.t_final > first_reference_jump_s(self.base_scenario)

    # ------------------------------------------------------------------ findings
    def findings(self) -> list[Finding]:
        """``sim.band``, ``sim.two_degrees`` and ``sim.stability_robustness`` (module notes)."""
        return [self._band_finding(), self._two_degrees_finding(), self._margins_finding()]

    def _undecided(self) -> str:
        return (f"the horizon ({_n(self.study.t_final)} s) ends before the reference's first jump at "
                f"{_n(first_reference_jump_s(self.base_scenario))} s, so it cannot decide a claim about the manoeuvre")

    def _band_finding(self) -> Finding:
        bv = self.band_violation
        sim = self.simulated
        if not sim:
            return Finding("sim.band", "not checkable", "No sample was simulated, so the band was not tested.",
                           grade="not_checkable")
        kept = bv.simulated - bv.violations
        dist = [s.band_distance_deg for s in sim if s.band_distance_deg is not None and math.isfinite(s.band_distance_deg)]
        least = min(dist) if dist else math.nan
        seen = (f"the band was kept in {kept} of {bv.simulated} simulated samples (least distance to its edge "
                f"{_n(least)} deg)")
        ev = [Evidence("monte_carlo", "band violation", f"{bv.violations} of {bv.simulated} simulated samples left the "
                       "band" + ("" if bv.ci95 is None else f" (exact 95 % interval of the rate {_n(bv.ci95[0])} to "
                                                             f"{_n(bv.ci95[1])})")),
              Evidence("monte_carlo", "least band distance", f"least distance to the band edge over the samples "
                       f"{_n(least)} deg")]
        if bv.violations:
            first = min(s.band_exit_time_s for s in sim if s.band_exit_time_s is not None)
            ev.append(Evidence("monte_carlo", "band exit times", f"first exit at {_n(first)} s"))
        common = dict(rests_on=RESTS_ON, grade="sampled")
        if not self.horizon_decides:
            return Finding("sim.band", "not checkable", f"Not decided: {self._undecided()}; over it {seen}.",
                           tuple(ev), grade="not_checkable")
        if bv.violations == 0:
            return Finding("sim.band", "supported", f"Over the uncertainty set, {seen}.", tuple(ev), **common)
        if kept == 0:
            return Finding("sim.band", "not supported", f"Every one of the {bv.simulated} simulated samples left the "
                           "band.", tuple(ev), fails_in=(f"all {bv.simulated} sampled plants",), **common)
        return Finding("sim.band", "supported only in", f"Over the uncertainty set, {seen}; {bv.violations} left it.",
                       tuple(ev), scope=f"{kept} of {bv.simulated} sampled plants",
                       fails_in=(f"{bv.violations} of {bv.simulated} sampled plants",), **common)

    def _two_degrees_finding(self) -> Finding:
        sim = self.simulated
        if not sim:
            return Finding("sim.two_degrees", "not checkable", "No sample was simulated, so the error was not measured.",
                           grade="not_checkable")
        errs = [s.max_error_deg for s in sim]
        within = sum(1 for e in errs if e <= TWO_DEGREES)
        worst = max(errs)
        seen = (f"the largest tracking error stayed within {_n(TWO_DEGREES)} deg in {within} of {len(sim)} simulated "
                f"samples (largest {_n(worst)} deg)")
        ev = [Evidence("monte_carlo", "max |error|", f"largest tracking error over the samples {_n(worst)} deg, "
                       f"median {_n(self.metric_stats('max_error_deg').median)} deg"),
              Evidence("monte_carlo", "within 2 deg", f"{within} of {len(sim)} simulated samples")]
        late = self.metric_stats("max_error_after_transient_deg")
        if late.n:
            ev.append(Evidence("monte_carlo", "max |error| after the transient",
                               f"after {_n(self.study.transient_s)} s: largest {_n(late.max)} deg, "
                               f"95th percentile {_n(late.p95)} deg"))
        common = dict(rests_on=RESTS_ON, grade="sampled")
        if not self.horizon_decides:
            return Finding("sim.two_degrees", "not checkable", f"Not decided: {self._undecided()}; over it {seen}.",
                           tuple(ev), grade="not_checkable")
        if within == len(sim):
            return Finding("sim.two_degrees", "supported", f"Over the uncertainty set, {seen}.", tuple(ev), **common)
        if within == 0:
            return Finding("sim.two_degrees", "not supported", f"In none of the {len(sim)} simulated samples did the "
                           f"error stay within {_n(TWO_DEGREES)} deg (smallest {_n(min(errs))} deg).", tuple(ev),
                           fails_in=(f"all {len(sim)} sampled plants",), **common)
        return Finding("sim.two_degrees", "supported only in", f"Over the uncertainty set, {seen}.", tuple(ev),
                       scope=f"{within} of {len(sim)} sampled plants",
                       fails_in=(f"{len(sim) - within} of {len(sim)} sampled plants",), **common)

    def _margins_finding(self) -> Finding:
        mr = self.margins
        cid = "sim.stability_robustness"
        if mr is None:
            return Finding(cid, "not checkable", "Stability margins were not computed in this run.",
                           grade="not_checkable")
        every = mr.every_threshold
        if every.n == 0:
            return Finding(cid, "not checkable", f"No margin analysis finished ({mr.analysed} samples analysed).",
                           grade="not_checkable")
        stable = mr.count("stable")
        th = mr.settings.thresholds
        disk = mr.stats("disk_alpha_input_output")
        ev = [Evidence("monte_carlo", "margin status", f"{stable} of {every.n} analysed sampled plants have a stable "
                       "linearised loop at the trim"),
              Evidence("monte_carlo", "every threshold", f"{every.meeting} of {every.n} meet every threshold ("
                       + ", ".join(_threshold_text(k, v) for k, v in sorted(th.items())) + ")")]
        if disk.n:
            ev.append(Evidence("monte_carlo", "disk margin, input and output at once",
                               f"α from {_n(disk.min)} to {_n(disk.max)} over the stable samples (threshold "
                               f"{_n(th.get('disk_alpha', math.nan))})"))
        completed = self.counts.get("completed", 0)
        ev.append(Evidence("monte_carlo", "simulations completed", f"{completed} of {len(self.samples)} samples "
                           f"completed the {_n(self.study.t_final)} s horizon"))
        text = (f"{stable} of {every.n} sampled plants are stable at the trim and {every.meeting} meet every margin "
                "threshold of the margins study")
        if disk.n:
            text += (f"; the disk margin for input and output at once is at most {_n(disk.max)} (threshold "
                     f"{_n(th.get('disk_alpha', math.nan))})")
        common = dict(rests_on=RESTS_ON + MARGINS_REST_ON, grade="sampled")
        if every.meeting == every.n:
            return Finding(cid, "supported", text + ".", tuple(ev), **common)
        if every.meeting == 0:
            return Finding(cid, "not supported", text + ".", tuple(ev),
                           fails_in=(f"all {every.n} analysed sampled plants",), **common)
        return Finding(cid, "supported only in", text + ".", tuple(ev),
                       scope=f"{every.meeting} of {every.n} analysed sampled plants",
                       fails_in=(f"{every.n - every.meeting} of {every.n} analysed sampled plants",), **common)


#: What the Monte Carlo verdicts rest on besides the samples (the overview states it beside the verdict).
RESTS_ON = "an uncertainty set of our own (the paper gives none), sampled at random"
#: ... and, for the margins of the sampled plants, what the margins study's verdict rests on too.
MARGINS_REST_ON = ("; each sample's margins at one linearisation of the reconstructed, smoothed observer at "
                   "observer error e = 0")

#: The margin thresholds in words, with their unit and the scale to it (a threshold's key is the margins
#: study's ``[study.thresholds]`` key).
_THRESHOLD_WORDS = {"gain_margin_db": ("gain margin", " dB", 1.0), "phase_margin_deg": ("phase margin", "°", 1.0),
                    "disk_alpha": ("disk margin α", "", 1.0), "delay_margin_s": ("delay margin", " ms", 1e3)}


def _threshold_text(key: str, value: float) -> str:
    """``"gain margin 6 dB"``: one threshold in words (an unknown key with its underscores as spaces)."""
    name, unit, scale = _THRESHOLD_WORDS.get(key, (key.replace("_", " "), "", 1.0))
    return f"{name} {_n(scale * value)}{unit}"
