"""The worst-case study's ``[study]`` settings (kept apart from the study module, as the Monte Carlo study's are,
so that the report and :mod:`kkv_analysis.studies.keys` read them without importing the study)."""

from __future__ import annotations

from dataclasses import dataclass

from ...limits import MAX_SAMPLES
from ...parameters import Validated, param
from ...simulation import ENGINES
from ..budget import QuickBudget

__all__ = ["ScaleSearch", "SearchBudget", "WorstCaseSettings"]


@dataclass(frozen=True)
class SearchBudget(QuickBudget, Validated):
    """The budget and settings of one differential-evolution search (``[study.search]``, ``[study.margin_search]``).

    A search evaluates ``population * (generations + 1)`` members (``--quick``: the ``quick_`` values).
    """

    section = "study.search"
    population: int = param(16, domain="int", lo=5, hi=10_000, doc="members per generation (a seeded Latin "
                            "hypercube starts it); scipy's least is 5")
    generations: int = param(12, domain="int", lo=0, hi=10_000, doc="generations after the initial population")
    quick_population: int = param(6, domain="int", lo=5, hi=10_000, doc="population of --quick")
    quick_generations: int = param(2, domain="int", lo=0, hi=10_000, doc="generations of --quick")
    mutation_lo: float = param(0.5, domain="range", lo=0.0, hi=2.0, doc="least differential weight F "
                               "(dithered per generation in [mutation_lo, mutation_hi])")
    mutation_hi: float = param(1.0, domain="range", lo=0.0, hi=2.0, doc="greatest differential weight F")
    recombination: float = param(0.7, domain="range", lo=0.0, hi=1.0, doc="crossover probability CR")

    def _check(self) -> None:
        if self.mutation_lo > self.mutation_hi:
            self._fail("mutation_lo", f"must be <= {self.section}.mutation_hi (= {self.mutation_hi:g}); "
                       f"got {self.mutation_lo:g}")

    def evaluations(self, quick: bool) -> int:
        """The evaluation budget of one search."""
        return self.members(quick)


@dataclass(frozen=True)
class MarginSearchBudget(SearchBudget):
    """``[study.margin_search]``: the disk-margin search (each evaluation trims and linearises: the costliest one)."""

    section = "study.margin_search"
    population: int = param(10, domain="int", lo=5, hi=10_000, doc="members per generation")
    generations: int = param(5, domain="int", lo=0, hi=10_000, doc="generations after the initial population")
    quick_population: int = param(5, domain="int", lo=5, hi=10_000, doc="population of --quick")
    quick_generations: int = param(1, domain="int", lo=0, hi=10_000, doc="generations of --quick")


@dataclass(frozen=True)
class ScaleSearch(QuickBudget, Validated):
    """``[study.scale]``: the smallest scaling of the box at which some member leaves the band or is stopped.

    The scale is bracketed first (1, then doubled up to ``max``; or [0, 1] when the box itself fails) and
    then bisected ``steps`` times; each scale is a band-distance search that stops at the first failing member.
    """

    section = "study.scale"
    enabled: bool = param(True, domain="bool", doc="run the scale search (d)")
    entries: str = param("plant", domain="choice", choices=("plant", "all"),
                         doc="which entries are scaled: 'plant' (plant.*; the initial state keeps its box) or 'all'")
    max: float = param(4.0, domain="range", lo=1.0, hi=1000.0, doc="largest scale tried; no failure up to it is "
                       "reported as 'above max'")
    steps: int = param(4, domain="int", lo=0, hi=50, doc="bisection steps after the bracket")
    quick_steps: int = param(1, domain="int", lo=0, hi=50, doc="bisection steps of --quick")
    population: int = param(12, domain="int", lo=5, hi=10_000, doc="members per generation of each scale's search")
    generations: int = param(4, domain="int", lo=0, hi=10_000, doc="generations of each scale's search")
    quick_population: int = param(5, domain="int", lo=5, hi=10_000, doc="population of --quick")
    quick_generations: int = param(1, domain="int", lo=0, hi=10_000, doc="generations of --quick")

    def prefixes(self) -> tuple[str, ...]:
        """The path prefixes of the scaled entries."""
        return ("plant.",) if self.entries == "plant" else ("",)


@dataclass(frozen=True)
class WorstCaseSettings(Validated):
    """The ``[study]`` table of a worst-case study file."""

    section = "study"
    kind: str = param("worst_case", domain="choice", choices=("worst_case",), doc="study kind")
    title: str = param("Worst-case search over the uncertainty set", domain="text", doc="report title")
    monte_carlo: str = param("monte_carlo.toml", domain="text",
                             doc="the Monte Carlo study file (relative to this one) whose [base], [distributions], "
                                 "seed, transient and [study.margins] trim this study uses")
    seed: int = param(0, domain="int", lo=0, doc="seed of every search (the initial Latin hypercube and the "
                      "differential evolution)")
    normal_k: float = param(3.0, domain="positive", doc="a normal entry without truncation spans mean -/+ normal_k "
                            "std in the box; with truncation, the intersection")
    quick_t_final: float = param(2.0, domain="positive", unit="s", doc="horizon of --quick runs (past the transient, "
                                 "so that the post-transient error exists)")
    engine: str = param("compiled", domain="choice", choices=tuple(ENGINES), doc="simulation engine")
    workers: int = param(2, domain="int", lo=1, hi=256, doc="workers of the local dask cluster (1 thread each)")
    chunk_size: int = param(4, domain="int", lo=1, hi=MAX_SAMPLES, doc="members per dask task")
    retries: int = param(2, domain="int", lo=0, hi=100, doc="retries of a dask task that raised")
    local_host: str = param("127.0.0.1", domain="text", doc="interface the local dask cluster listens on")
    worker_wait_s: float = param(60.0, domain="positive", unit="s",
                                 doc="how long the comparison sample waits for a worker before a named error")
    comparison_samples: int = param(200, domain="int", lo=1, hi=MAX_SAMPLES,
                                    doc="Monte Carlo samples drawn (as the Monte Carlo study draws them, same seed) "
                                        "to compare each worst case with")
    quick_comparison_samples: int = param(8, domain="int", lo=1, hi=MAX_SAMPLES, doc="comparison samples of --quick")
    comparison_margin_every: int = param(4, domain="int", lo=1, hi=MAX_SAMPLES,
                                         doc="comparison samples whose index % this == 0 get margins (the disk-margin "
                                             "comparison)")
    quick_comparison_margin_every: int = param(2, domain="int", lo=1, hi=MAX_SAMPLES,
                                               doc="comparison_margin_every of --quick")
    start_from_comparison: bool = param(True, domain="bool",
                                        doc="each search's initial population holds the worst comparison sample on "
                                            "its objective (so the search starts where sampling ended)")
    search: SearchBudget = param(SearchBudget(), doc="the band-distance and tracking-error searches")
    margin_search: MarginSearchBudget = param(MarginSearchBudget(), doc="the disk-margin search")
    scale: ScaleSearch = param(ScaleSearch(), doc="the smallest failing scale of the box")
