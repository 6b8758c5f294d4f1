"""The Monte Carlo study's ``[study]`` settings, and the words its report uses when margins are off.

Kept apart from :mod:`kkv_analysis.studies.monte_carlo.study` (which runs the study
and imports its report) so that :mod:`kkv_analysis.studies.monte_carlo.report`
and :mod:`kkv_analysis.studies.keys` read them without importing the study
module; both names stay importable from :mod:`kkv_analysis.studies.monte_carlo.study`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...limits import MAX_SAMPLES
from ...montecarlo.margins import MonteCarloMargins
from ...parameters import Validated, param
from ...simulation import ENGINES

__all__ = ["MARGINS_NOTE", "MonteCarloSettings"]

MARGINS_NOTE = (
    "Stability margins were not computed in this run ([study.margins].enabled = false). To add them per sample, set "
    "[study.margins] enabled = true (with 'every' to analyse one sample in so many); studies/margins.toml gives the "
    "margins of the nominal loop at operating points and across sweeps of attitude, gains, actuator slope and "
    "observer gain."
)


@dataclass(frozen=True)
class MonteCarloSettings(Validated):
    """The ``[study]`` table of a Monte Carlo study file."""

    section = "study"
    kind: str = param("monte_carlo", domain="choice", choices=("monte_carlo",), doc="study kind")
    title: str = param("Monte Carlo robustness study", domain="text", doc="report title")
    seed: int = param(0, domain="int", lo=0, doc="seed; sample i of parameter p draws from NumPy's generator seeded by (seed, i, CRC-32 of p's name)")
    samples: int = param(1000, domain="int", lo=1, hi=MAX_SAMPLES, doc=f"number of samples of the full study (at most {MAX_SAMPLES})")
    quick_samples: int = param(8, domain="int", lo=1, hi=MAX_SAMPLES, doc=f"number of samples of --quick (at most {MAX_SAMPLES})")
    quick_t_final: float = param(0.5, domain="positive", unit="s", doc="horizon of --quick runs")
    transient_s: float = param(1.0, domain="positive", unit="s", doc="metrics 'after the transient' start here")
    engine: str = param("compiled", domain="choice", choices=tuple(ENGINES), doc="simulation engine of every sample")
    workers: int = param(2, domain="int", lo=1, hi=256, doc="workers of the local dask cluster (1 thread each)")
    chunk_size: int = param(10, domain="int", lo=1, hi=MAX_SAMPLES, doc="samples per dask task")
    quick_chunk_size: int = param(2, domain="int", lo=1, hi=MAX_SAMPLES, doc="samples per dask task with --quick")
    retries: int = param(2, domain="int", lo=0, hi=100, doc="retries of a dask task that raised")
    worker_wait_s: float = param(
        60.0, domain="positive", unit="s",
        doc="how long the study waits while the cluster has no worker before it stops with a named error",
    )
    local_host: str = param(
        "127.0.0.1", domain="text",
        doc="interface the local dask cluster (scheduler, workers, dashboard) listens on; '0.0.0.0' for every one",
    )
    worst_count: int = param(10, domain="int", lo=1, hi=MAX_SAMPLES, doc="worst samples listed in the report")
    top_parameters: int = param(4, domain="int", lo=1, hi=1000, doc="most influential parameters plotted against the metrics")
    margins: MonteCarloMargins = param(MonteCarloMargins(), doc="per-sample stability margins ([study.margins])")
