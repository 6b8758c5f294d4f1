"""The retune study's ``[study]`` settings and ``[[gains]]`` entries (kept apart from the study module, as the
worst-case study's are, so that the report and :mod:`kkv_analysis.studies.keys` read them without importing it)."""

from __future__ import annotations

from dataclasses import dataclass

from ...limits import MAX_SAMPLES
from ...parameters import Validated, param
from ...simulation import ENGINES
from ..budget import QuickBudget

__all__ = ["GainEntry", "RerunSettings", "RetuneBudget", "RetuneSettings"]


@dataclass(frozen=True)
class GainEntry(Validated):
    """One ``[[gains]]`` entry: a scalar scenario parameter searched between bounds."""

    section = "gains[]"
    parameter: str = param(domain="text", doc="dotted scenario path of a real scalar parameter, e.g. 'observer.k_d'")
    lo: float = param(domain="finite", doc="lower bound (in the parameter's unit; > 0 on a log scale)")
    hi: float = param(domain="finite", doc="upper bound (> lo)")
    scale: str = param("log", domain="choice", choices=("log", "linear"),
                       doc="search the value ('linear') or its logarithm ('log') uniformly")

    def _check(self) -> None:
        if not self.lo < self.hi:
            self._fail("lo", f"must be < hi (= {self.hi:g}) for '{self.parameter}'; got {self.lo:g}")
        if self.scale == "log" and not self.lo > 0:
            self._fail("lo", f"must be > 0 on a log scale (scale = 'log') for '{self.parameter}'; got {self.lo:g}")


@dataclass(frozen=True)
class RetuneBudget(QuickBudget, Validated):
    """``[study.search]``: the NSGA-II budget (``population * (generations + 1)`` designs at most)."""

    section = "study.search"
    population: int = param(8, domain="int", lo=2, hi=10_000, doc="designs per generation (a seeded Latin "
                            "hypercube starts it, with the paper's gains as its first member)")
    generations: int = param(3, domain="int", lo=0, hi=10_000, doc="generations after the initial population")
    quick_population: int = param(3, domain="int", lo=2, hi=10_000, doc="population of --quick")
    quick_generations: int = param(1, domain="int", lo=0, hi=10_000, doc="generations of --quick")

    def designs(self, quick: bool) -> int:
        """The most designs a search scores."""
        return self.members(quick)


@dataclass(frozen=True)
class RerunSettings(Validated):
    """``[study.rerun]``: the other studies run again with the retuned gains as their base."""

    section = "study.rerun"
    enabled: bool = param(True, domain="bool", doc="re-run the studies below with the best compromise's gains "
                          "(and with the paper's, for the side-by-side table)")
    quick: bool = param(True, domain="bool", doc="run the Monte Carlo and worst-case studies' --quick versions "
                        "(false: their full versions); the paper study and the comparison run in full unless the "
                        "retune study itself runs --quick")
    method_comparison: str = param("method_comparison.toml", domain="text",
                                   doc="the method-comparison study file (relative to this one); '' skips it")
    monte_carlo: str = param("monte_carlo.toml", domain="text", doc="the Monte Carlo study file; '' skips it")
    worst_case: str = param("worst_case.toml", domain="text", doc="the worst-case study file; '' skips it")
    proof_audit: str = param("proof_audit.toml", domain="text", doc="the proof-audit study file; '' skips it")


@dataclass(frozen=True)
class RetuneSettings(Validated):
    """The ``[study]`` table of a retune study file."""

    section = "study"
    kind: str = param("retune", domain="choice", choices=("retune",), doc="study kind")
    title: str = param("Retuning the observer and controller gains", domain="text", doc="report title")
    margins: str = param("margins.toml", domain="text",
                         doc="the margins study file (relative to this one): its thresholds, nominal attitude, "
                             "frequency grid, [base] and the pitch x roll map named by envelope_map")
    envelope_map: str = param("attitude envelope", domain="text",
                              doc="name of the margins study's [[maps]] entry whose points are the envelope")
    paper: str = param("paper_reproduction.toml", domain="text",
                       doc="the paper study file: its [[conditions]] (C1-C3) are simulated for every design, its "
                           "[base] holds the paper's gains")
    seed: int = param(0, domain="int", lo=0, doc="seed of the search (the Latin hypercube and NSGA-II)")
    tracking_factor: float = param(1.5, domain="range", lo=1.0, hi=1000.0,
                                   doc="a design's post-transient error on each condition must be at most this "
                                       "times the paper gains' (a constraint)")
    engine: str = param("compiled", domain="choice", choices=tuple(ENGINES), doc="simulation engine")
    workers: int = param(2, domain="int", lo=1, hi=256, doc="workers of the local dask cluster (1 thread each)")
    chunk_size: int = param(2, domain="int", lo=1, hi=MAX_SAMPLES, doc="evaluation units per dask task")
    retries: int = param(2, domain="int", lo=0, hi=100, doc="retries of a dask task that raised")
    local_host: str = param("127.0.0.1", domain="text", doc="interface the local dask cluster listens on")
    search: RetuneBudget = param(RetuneBudget(), doc="the NSGA-II budget")
    rerun: RerunSettings = param(RerunSettings(), doc="the other studies re-run with the retuned gains")
