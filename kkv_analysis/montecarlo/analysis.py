"""Statistics of Monte Carlo records: outcomes, metric distributions, worst samples, sensitivity.

Pure functions of the records (lists of dicts as :func:`~.task.run_sample`
returns them), so they are tested without simulating. Metric statistics use
the *simulated* samples (completed or stopped with a diagnosis); samples with
invalid sampled values or an error have no metrics and are counted apart.

* The band-violation rate has an exact (Clopper-Pearson) 95 % confidence
  interval from :func:`scipy.stats.binomtest`.
* Influence of a parameter element on a metric is Spearman's rank
  correlation (:func:`scipy.stats.spearmanr`): monotone, insensitive to
  scale, and robust to the heavy tails of the error of failing runs.
  Elements held constant (``lo = hi``) have no correlation and are left out.

Per-sample stability margins (``record["margins"]``, see
:mod:`~.margins`) have their own population: the samples whose margins were
computed. Their statistics (:func:`margin_summary`) are taken over the
*stable* samples (only those have margins); the fraction meeting a threshold
is taken over every sample whose analysis finished (``stable``,
``unstable``, ``trim_failed``), where a sample without margins does not meet
it -- the envelope rule of the margins study -- with the same exact interval
as the band-violation rate (:func:`proportion_ci`). Samples whose analysis
raised (``error``) are counted apart, in neither numerator nor denominator.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

from ..linear.criteria import THRESHOLD_OF, criteria_of
from ..linear.operating_point import WORST_KEYS
from .margins import MARGIN_STATUSES
from .task import SIMULATED_OUTCOMES

__all__ = [
    "MARGIN_SENSITIVITY_METRICS",
    "SENSITIVITY_METRICS",
    "band_violation",
    "failures_by_outcome",
    "margin_records",
    "margin_sensitivity",
    "margin_status_counts",
    "margin_summary",
    "margin_thresholds",
    "metric_summary",
    "outcome_counts",
    "proportion_ci",
    "quantiles",
    "sensitivity",
    "ranking_metric",
    "simulated",
    "worst_margin_samples",
    "worst_samples",
]

#: (reduced margin, label) ranked against the parameters; the first orders the ranking.
MARGIN_SENSITIVITY_METRICS = (
    ("disk_alpha_input_output", "disk margin, input and output at once"),
    ("disk_alpha_multi_input", "multi-loop disk margin, plant input"),
    ("disk_alpha_multi_output", "multi-loop disk margin, plant output"),
    ("gain_margin_db_input", "gain margin, plant input [dB]"),
    ("phase_margin_deg_input", "phase margin, plant input [deg]"),
    ("delay_margin_s_input", "delay margin, plant input [s]"),
)

#: Statuses of a margin analysis that finished (the denominator of the threshold fractions).
FINISHED_MARGIN_STATUSES = ("stable", "marginal", "unstable", "trim_failed")

#: (record field, label) of the metrics ranked against the parameters.
SENSITIVITY_METRICS = (
    ("max_error_after_transient_deg", "max |error| after the transient [deg]"),
    ("max_error_deg", "max |error| [deg]"),
    ("band_distance_deg", "least distance to band edge [deg]"),
    ("u_norm_peak", "peak ||u||"),
    ("u_norm_integral", "integral ||u|| dt"),
)


def simulated(records: Sequence[dict]) -> list[dict]:
    """Records of samples that were simulated (they have metrics)."""
    return [r for r in records if r["outcome"] in SIMULATED_OUTCOMES]


def outcome_counts(records: Sequence[dict]) -> dict[str, int]:
    """Samples per outcome: ``completed`` first, then by decreasing count."""
    c = Counter(r["outcome"] for r in records)
    order = sorted(c, key=lambda k: (k != "completed", -c[k], k))
    return {k: c[k] for k in order}


def failures_by_outcome(records: Sequence[dict], max_indices: int = 12) -> list[dict]:
    """One row per outcome other than ``completed``: count, fraction, samples, an example and stop times."""
    n = len(records)
    out = []
    for outcome, count in outcome_counts(records).items():
        if outcome == "completed":
            continue
        rows = [r for r in records if r["outcome"] == outcome]
        times = [r["diagnosis_time_s"] for r in rows if r.get("diagnosis_time_s") is not None]
        out.append({
            "outcome": outcome,
            "count": count,
            "fraction": count / n if n else math.nan,
            "indices": [r["index"] for r in rows[:max_indices]],
            "example": rows[0]["message"].splitlines()[0] if rows[0]["message"] else "",
            "time_min_s": min(times) if times else None,
            "time_median_s": float(np.median(times)) if times else None,
        })
    return out


def _values(records: Sequence[dict], name: str) -> np.ndarray:
    # float() also reads the strings "inf", "-inf", "nan" of report.jsonio
    v = np.array([np.nan if r.get(name) is None else float(r[name]) for r in records], dtype=float)
    return v


def metric_summary(records: Sequence[dict], name: str) -> dict[str, Any]:
    """``n``, mean, std, min, 5 %, median, 95 %, max of a metric over the simulated samples (finite values)."""
    v = _values(simulated(records), name)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"metric": name, "n": 0}
    q = np.quantile(v, [0.05, 0.5, 0.95])
    return {
        "metric": name, "n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "min": float(v.min()), "p05": float(q[0]), "median": float(q[1]), "p95": float(q[2]), "max": float(v.max()),
    }


def proportion_ci(k: int, n: int, confidence: float = 0.95) -> list[float]:
    """Exact (Clopper-Pearson) confidence interval ``[low, high]`` of a proportion ``k / n`` (``n >= 1``).

    :meth:`scipy.stats.binomtest(k, n).proportion_ci <scipy.stats._result_classes.BinomTestResult.proportion_ci>`
    with ``method="exact"``.
    """
    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return [float(ci.low), float(ci.high)]


def band_violation(records: Sequence[dict]) -> dict[str, Any]:
    """Rate of band violation over the simulated samples, its 95 % CI and the exit times."""
    sim = simulated(records)
    n = len(sim)
    k = sum(1 for r in sim if r["band_violation"])
    out: dict[str, Any] = {"simulated": n, "violations": k}
    if n:
        out.update(rate=k / n, ci95=proportion_ci(k, n))
    times = [r["band_exit_time_s"] for r in sim if r.get("band_exit_time_s") is not None]
    out["exit_times_s"] = {"n": len(times)}
    if times:
        out["exit_times_s"].update(min=min(times), median=float(np.median(times)), max=max(times))
    return out


def ranking_metric(records: Sequence[dict]) -> str:
    """The tracking metric that ranks samples (worst samples, influence ordering).

    The max |error| after the transient when any simulated sample has it:
    the max over the whole run is set by the initial attitude error (in the
    1000-sample study its Spearman rho with the initial roll offset is 0.97),
    so it says little about the controller. A horizon shorter than the
    transient (``--quick``) leaves only the whole-run max, which is used then.
    """
    late = "max_error_after_transient_deg"
    if any(r.get(late) is not None and math.isfinite(r[late]) for r in simulated(records)):
        return late
    return "max_error_deg"


def worst_samples(records: Sequence[dict], count: int, metric: str | None = None) -> list[dict]:
    """The ``count`` simulated samples with the largest ``metric`` (default :func:`ranking_metric`; ties: lower index first)."""
    metric = metric or ranking_metric(records)
    sim = [r for r in simulated(records) if r.get(metric) is not None and math.isfinite(r[metric])]
    sim.sort(key=lambda r: (-r[metric], r["index"]))
    return sim[:count]


def sensitivity(
    records: Sequence[dict], metrics: Sequence[tuple[str, str]] = SENSITIVITY_METRICS, first: str | None = None,
    *, simulated_only: bool = True,
) -> list[dict]:
    """Spearman correlation of every sampled element with each metric, most influential first.

    Parameters
    ----------
    records : sequence of dict
        Records with ``params`` and the metric fields (non-finite values and
        ``None`` are left out pair by pair).
    metrics : sequence of (field, label)
    first : str, optional
        The metric that orders the rows.
    simulated_only : bool
        Use the simulated samples of ``records`` only (default); ``False``:
        every record given (e.g. the rows of :func:`margin_records`).

    Returns
    -------
    list of dict
        One per parameter element: ``parameter``, ``n``, and per metric
        ``rho`` and ``p`` (``None`` when undefined: fewer than 3 samples or a
        constant column); ordered by ``|rho|`` on ``first`` (default
        :func:`ranking_metric`), then on the largest ``|rho|`` of any metric.
    """
    sim = simulated(records) if simulated_only else list(records)
    if not sim:
        return []
    names = list(sim[0]["params"])
    rows = []
    for name in names:
        x = np.array([r["params"].get(name, np.nan) for r in sim], dtype=float)
        if np.nanmax(x) - np.nanmin(x) <= 0:
            continue
        row: dict[str, Any] = {"parameter": name, "n": len(sim), "rho": {}, "p": {}}
        for metric, _label in metrics:
            y = _values(sim, metric)
            ok = np.isfinite(x) & np.isfinite(y)
            rho = p = None
            if ok.sum() >= 3 and np.ptp(y[ok]) > 0:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    res = stats.spearmanr(x[ok], y[ok])
                if np.isfinite(res.statistic):
                    rho, p = float(res.statistic), float(res.pvalue)
            row["rho"][metric] = rho
            row["p"][metric] = p
        rows.append(row)
    first = first or ranking_metric(records)

    def key(r):
        own = r["rho"][first]
        best = max((abs(v) for v in r["rho"].values() if v is not None), default=0.0)
        return (-(abs(own) if own is not None else -1.0), -best, r["parameter"])

    rows.sort(key=key)
    return rows


# --------------------------------------------------------------------------- stability margins


def quantiles(values: Sequence[float] | np.ndarray, probabilities: Sequence[float]) -> list[float]:
    """Quantiles by linear interpolation between order statistics (numpy's default rule), also with +inf values.

    :func:`numpy.quantile` returns NaN as soon as it interpolates next to an
    infinite value (``inf - inf``); here a quantile between a finite order
    statistic and ``+inf`` (or between two ``+inf``) is ``+inf``, the limit of
    the same rule. A gain, phase or delay margin is infinite when its loop
    has no crossover. ``values`` must hold no NaN and no ``-inf``.
    """
    v = np.sort(np.asarray(values, dtype=float).ravel())
    if v.size == 0:
        raise ValueError("quantiles: need at least one value; got none")
    if np.any(np.isnan(v)) or np.any(v == -np.inf):
        raise ValueError("quantiles: values must not be NaN or -inf")
    out = []
    for p in probabilities:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"quantiles: probabilities must be in [0, 1]; got {p!r}")
        h = (v.size - 1) * float(p)
        lo, hi = int(math.floor(h)), int(math.ceil(h))
        a, b = float(v[lo]), float(v[hi])
        if hi == lo or a == b:
            out.append(a)
        elif math.isinf(b):
            out.append(math.inf)
        else:
            out.append(a + (h - lo) * (b - a))
    return out


def margin_records(records: Sequence[dict], status: str | None = "stable") -> list[dict]:
    """One flat row per sample with margins: ``index``, ``outcome``, ``params`` and the margin fields.

    ``status``: only the samples of that margin status (default the stable
    ones, which have margins); ``None``: every sample with a margin entry.
    Values are as stored (an infinite margin is the string ``"inf"``).
    """
    rows = []
    for r in records:
        m = r.get("margins")
        if m is None or (status is not None and m["status"] != status):
            continue
        rows.append({"index": r["index"], "outcome": r["outcome"], "params": r["params"], **m})
    return rows


def margin_status_counts(records: Sequence[dict], max_indices: int = 12) -> list[dict]:
    """Samples per margin status (``stable`` first): count, first samples and an example diagnosis."""
    rows = margin_records(records, status=None)
    c = Counter(r["status"] for r in rows)
    order = sorted(c, key=lambda k: (MARGIN_STATUSES.index(k) if k in MARGIN_STATUSES else len(MARGIN_STATUSES), k))
    out = []
    for status in order:
        picked = [r for r in rows if r["status"] == status]
        out.append({
            "status": status, "count": c[status], "fraction": c[status] / len(rows),
            "indices": [r["index"] for r in picked[:max_indices]],
            "example": picked[0]["diagnosis"].splitlines()[0] if picked[0]["diagnosis"] else "",
        })
    return out


def margin_summary(records: Sequence[dict], key: str) -> dict[str, Any]:
    """``n`` (stable samples), ``n_infinite``, min, 5 %, median, 95 %, max of reduced margin ``key`` (:func:`quantiles`)."""
    v = _values(margin_records(records), key)
    v = v[~np.isnan(v)]
    if v.size == 0:
        return {"key": key, "n": 0, "n_infinite": 0}
    q = quantiles(v, [0.0, 0.05, 0.5, 0.95, 1.0])
    return {"key": key, "n": int(v.size), "n_infinite": int(np.sum(np.isinf(v))),
            "min": q[0], "p05": q[1], "median": q[2], "p95": q[3], "max": q[4]}


def margin_thresholds(records: Sequence[dict], thresholds: dict[str, float]) -> list[dict]:
    """The fraction of samples meeting each threshold, and all of them, with exact 95 % intervals.

    Over the samples whose margin analysis finished (module notes); uses
    :func:`kkv_analysis.linear.criteria.criteria_of` (``value >= threshold``,
    :data:`~kkv_analysis.linear.criteria.THRESHOLD_OF`). The last row,
    ``key = "all"``, counts the samples that meet every threshold given.

    Returns
    -------
    list of dict
        ``key``, ``threshold_name``, ``threshold``, ``meeting``, ``n``,
        ``fraction`` and ``ci95`` (the latter two absent when ``n = 0``).
    """
    rows = [r for r in margin_records(records, status=None) if r["status"] in FINISHED_MARGIN_STATUSES]
    crits = [criteria_of({k: r[k] for k in WORST_KEYS}, thresholds) if r["status"] == "stable" else None for r in rows]
    keys = [k for k in WORST_KEYS if THRESHOLD_OF[k] in thresholds]
    out = []
    for key in [*keys, "all"]:
        if key == "all":
            meeting = sum(1 for c in crits if c is not None and all(c.values()))
            entry: dict[str, Any] = {"key": "all", "threshold_name": "every threshold", "threshold": None}
        else:
            meeting = sum(1 for c in crits if c is not None and c[key])
            entry = {"key": key, "threshold_name": THRESHOLD_OF[key], "threshold": thresholds[THRESHOLD_OF[key]]}
        entry.update(meeting=meeting, n=len(rows))
        if rows:
            entry.update(fraction=meeting / len(rows), ci95=proportion_ci(meeting, len(rows)))
        out.append(entry)
    return out


def worst_margin_samples(records: Sequence[dict], count: int, key: str = "disk_alpha_input_output") -> list[dict]:
    """The ``count`` stable samples with the smallest ``key`` (ties: lower index first), as :func:`margin_records` rows."""
    rows = [r for r in margin_records(records) if r.get(key) is not None and not math.isnan(float(r[key]))]
    rows.sort(key=lambda r: (float(r[key]), r["index"]))
    return rows[:count]


def margin_sensitivity(records: Sequence[dict]) -> list[dict]:
    """Spearman ranking (:func:`sensitivity`) of the parameters against the margins of the stable samples.

    Ordered by ``|rho|`` with ``disk_alpha_input_output``
    (:data:`MARGIN_SENSITIVITY_METRICS`).
    """
    return sensitivity(margin_records(records), MARGIN_SENSITIVITY_METRICS, first=MARGIN_SENSITIVITY_METRICS[0][0],
                       simulated_only=False)
