"""Design search: gains in a box, their evaluations (simulations and margin points) on dask, NSGA-II, a store.

The worst-case search (:mod:`.search`) looks for the worst *plant* in an
uncertainty box; this module looks for the best *controller*: a vector of
scalar scenario parameters (observer and controller gains) inside bounds,
scored on several objectives under constraints. It supplies the parts the
retune study (:mod:`kkv_analysis.studies.retune.study`) assembles:

The design space
----------------
:class:`DesignSpace` is a tuple of :class:`Gain` (a dotted scenario path, its
bounds and whether it is searched on a log scale). The optimiser works on the
unit cube ``q in [0, 1]^n``; coordinate ``j`` maps to
``lo_j + q_j (hi_j - lo_j)`` (linear) or ``lo_j (hi_j / lo_j)^q_j`` (log).

Evaluation units
----------------
A design is scored from *units* of work, each one dask task's worth and one
row of the store:

``("sim", name)``
    a simulation of a named scenario (a working condition) with the design's
    gains: :func:`.task.run_values`'s record (outcome, tracking metrics, band);
``("margins", name)``
    the margin entry (:func:`.margins.sample_margins`) of a named scenario
    with the design's gains, trimmed at the unit's attitude.

:class:`UnitSpec` says which scenario, horizon and trim each unit has;
:func:`evaluate_units` (a top-level function of plain arguments) runs a list
of them in a worker. :class:`DesignEvaluator` looks every unit of a batch of
designs up in the :class:`~.search.EvaluationStore` (key: the design's values
written exactly, :func:`.search.member_key`; kind: ``"<kind>:<name>"``), runs
the missing ones, commits them, and hands the records of each design to the
caller's scoring function.

The search
----------
:func:`nsga2` is pymoo's NSGA-II driven by ask and tell: each generation is
scored as one batch (so its units run in parallel on the cluster), seeded
(``seed`` fixes pymoo's random state), with an initial population of a
seeded Latin hypercube whose first members may be given (``start_points``,
e.g. the paper's gains). Constraints are pymoo's inequality constraints
``g <= 0`` (met), kept apart from the objectives: pymoo ranks a feasible
design above any infeasible one and infeasible ones by their total
violation, so no constraint is hidden in a weighted cost.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..scenario import Scenario
from .margins import MarginPlan, sample_margins
from .sampling import _field_meta, scenario_for_sample
from .search import EvaluationStore, member_key
from .task import SampleTask, _loop_for, run_values

__all__ = [
    "DesignEvaluator",
    "DesignSpace",
    "Gain",
    "NSGA2Outcome",
    "UnitSpec",
    "design_key",
    "dask_unit_submitter",
    "evaluate_units",
    "gain_meta",
    "local_unit_submitter",
    "nsga2",
]

#: Kinds of evaluation unit.
UNIT_KINDS = ("sim", "margins")


def gain_meta(path: str) -> Mapping[str, Any]:
    """The metadata (domain, unit, ...) of the real scalar scenario parameter at ``path``.

    Raises
    ------
    ConfigError
        Not a scenario parameter, not real-valued, or not a scalar (the message names it).
    """
    meta = _field_meta(path)
    if tuple(meta.get("shape") or ()) != ():
        raise ConfigError(f"parameter '{path}' has shape {tuple(meta['shape'])}; a gain must be a scalar parameter")
    return meta


@dataclass(frozen=True)
class Gain:
    """One decision variable: a scalar scenario parameter searched between bounds.

    Attributes
    ----------
    path : str
        Dotted scenario path (``observer.k_d``, ``controller.k_omega``, ...).
    lo, hi : float
        Bounds, ``lo < hi`` (``lo > 0`` on a log scale).
    log : bool
        Search ``log(value)`` uniformly (gains spanning decades).
    unit : str
    """

    path: str
    lo: float
    hi: float
    log: bool = False
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise ValueError(f"Gain {self.path}: bounds must be finite with lo < hi; got [{self.lo!r}, {self.hi!r}]")
        if self.log and self.lo <= 0:
            raise ValueError(f"Gain {self.path}: a log-scale gain needs lo > 0; got lo = {self.lo!r}")

    def value(self, q: float) -> float:
        """The gain at unit coordinate ``q`` (clipped to [0, 1])."""
        q = min(max(float(q), 0.0), 1.0)
        if self.log:
            return float(self.lo * (self.hi / self.lo) ** q)
        return float(self.lo + q * (self.hi - self.lo))

    def unit_coordinate(self, value: float) -> float | None:
        """The unit coordinate of ``value``, or None when it lies outside the bounds."""
        v = float(value)
        if not math.isfinite(v) or v < self.lo * (1 - 1e-12) - 1e-300 or v > self.hi * (1 + 1e-12) + 1e-300:
            return None
        q = math.log(v / self.lo) / math.log(self.hi / self.lo) if self.log else (v - self.lo) / (self.hi - self.lo)
        return min(max(q, 0.0), 1.0)


@dataclass(frozen=True)
class DesignSpace:
    """The decision variables of a design search (module notes)."""

    gains: tuple[Gain, ...]

    def __post_init__(self) -> None:
        if not self.gains:
            raise ConfigError("a design space needs at least one gain")
        paths = [g.path for g in self.gains]
        if len(set(paths)) != len(paths):
            raise ConfigError(f"a design space's gains must be distinct parameters; got {paths}")

    @property
    def dimension(self) -> int:
        return len(self.gains)

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(g.path for g in self.gains)

    def values(self, q: Sequence[float]) -> dict[str, float]:
        """``{path: value}`` at unit-cube point ``q``."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dimension,):
            raise ValueError(f"DesignSpace.values: q must have {self.dimension} coordinates; got shape {q.shape}")
        return {g.path: g.value(x) for g, x in zip(self.gains, q)}

    def unit_point(self, values: Mapping[str, float]) -> np.ndarray | None:
        """The unit-cube point of a design given by its values, or None when one lies outside its bounds."""
        out = []
        for g in self.gains:
            if g.path not in values:
                return None
            c = g.unit_coordinate(values[g.path])
            if c is None:
                return None
            out.append(c)
        return np.asarray(out)


def design_key(values: Mapping[str, float]) -> str:
    """The store key of a design: :func:`.search.member_key` of its values (written exactly)."""
    return member_key({p: np.asarray([v], dtype=float) for p, v in values.items()})


# ---------------------------------------------------------------------------
# evaluation units


@dataclass(frozen=True)
class UnitSpec:
    """One evaluation unit of every design (module notes).

    Attributes
    ----------
    kind : {"sim", "margins"}
    name : str
        Unique among the units (a condition's name, or the trim attitude's label).
    base : Scenario
        The scenario the design's gains are applied to.
    engine : str
        Simulation engine (``sim`` units).
    transient_s : float
        Start of "after the transient" [s] (``sim`` units).
    plan : MarginPlan or None
        The trim attitude and frequency grid (``margins`` units).
    """

    kind: str
    name: str
    base: Scenario
    engine: str = "compiled"
    transient_s: float = 1.0
    plan: MarginPlan | None = None

    def __post_init__(self) -> None:
        if self.kind not in UNIT_KINDS:
            raise ValueError(f"UnitSpec.kind must be one of {UNIT_KINDS}; got {self.kind!r}")
        if self.kind == "margins" and self.plan is None:
            raise ValueError(f"UnitSpec {self.name!r}: a margins unit needs a MarginPlan")

    @property
    def store_kind(self) -> str:
        """The unit's kind in the store: ``"<kind>:<name>"``."""
        return f"{self.kind}:{self.name}"

    def identity(self) -> dict[str, Any]:
        """Everything that fixes the unit's record (hashed into the store's fingerprint)."""
        return {"kind": self.kind, "name": self.name, "base": self.base.to_dict(), "engine": self.engine,
                "transient_s": self.transient_s, "plan": None if self.plan is None else self.plan.identity()}


def _run_unit(spec: UnitSpec, key: str, values: Mapping[str, float]) -> dict[str, Any]:
    vals = {p: np.asarray(v, dtype=float) for p, v in values.items()}
    label = f"design {key[:12]} {spec.name}"
    if spec.kind == "sim":
        task = SampleTask(base=spec.base, distributions=(), seed=0, engine=spec.engine, transient_s=spec.transient_s)
        rec = run_values(task, vals, 0, label=label, margins=False)
    else:
        rec: dict[str, Any] = {"params": {p: float(v) for p, v in values.items()}}
        try:
            scenario = scenario_for_sample(spec.base.to_dict(), vals, 0, label=label)
        except Exception as exc:  # noqa: BLE001 -- an invalid design is recorded, never fatal
            rec.update(outcome="invalid_scenario", message=str(exc), margins=None)
        else:
            rec.update(outcome="analysed", message="", margins=sample_margins(scenario, spec.plan, loop_for=_loop_for))
    rec["key"] = key
    rec["unit"] = spec.store_kind
    return rec


def evaluate_units(jobs: list[tuple[UnitSpec, str, dict[str, float]]]) -> list[dict[str, Any]]:
    """The records of several ``(unit, design key, design values)`` jobs (a dask task); one record each."""
    return [_run_unit(spec, key, values) for spec, key, values in jobs]


def dask_unit_submitter(client: Any, retries: int = 2) -> Callable[[list[list[tuple]]], Iterator[list[dict]]]:
    """``submit`` for :class:`DesignEvaluator`: one dask task per chunk of jobs (``pure=False``), each chunk's
    records yielded as its task completes (so the evaluator stores them as they arrive); the tasks still pending
    are cancelled when the caller stops early (an interrupt, an error)."""

    def submit(chunks: list[list[tuple]]) -> Iterator[list[dict]]:
        from distributed import as_completed

        futures = [client.submit(evaluate_units, chunk, retries=retries, pure=False) for chunk in chunks]
        try:
            for fut in as_completed(futures):
                yield fut.result()
                fut.release()
        finally:
            client.cancel([f for f in futures if not f.done()])

    return submit


def local_unit_submitter(chunks: list[list[tuple]]) -> Iterator[list[dict]]:
    """``submit`` for :class:`DesignEvaluator` in this process (tests, small searches)."""
    for chunk in chunks:
        yield evaluate_units(chunk)


class DesignEvaluator:
    """Every unit of a batch of designs, from the store or computed on the cluster (module notes).

    Parameters
    ----------
    units : sequence of UnitSpec
    store : EvaluationStore
    submit : callable
        ``submit(chunks)``: an iterable of each chunk's records, in any order (:func:`dask_unit_submitter`,
        :func:`local_unit_submitter`); each chunk is stored as it arrives, so an interrupted batch keeps what
        it finished.
    chunk_size : int
        Jobs per task (the margin units take about a second each, the simulations a tenth of it).
    after_batch : callable, optional
        ``after_batch(evaluator)`` after each batch (progress).

    Attributes
    ----------
    new : int
        Units computed by this evaluator (the rest came from the store).
    found : int
        Units found in the store.
    designs : int
        Designs asked for (with repeats).
    """

    def __init__(self, units: Sequence[UnitSpec], store: EvaluationStore,
                 submit: Callable[[list[list[tuple]]], Iterable[list[dict]]], chunk_size: int = 2,
                 after_batch: Callable[[DesignEvaluator], None] | None = None) -> None:
        names = [u.store_kind for u in units]
        if len(set(names)) != len(names):
            raise ConfigError(f"evaluation units must have distinct names; got {names}")
        self.units, self.store, self.submit = tuple(units), store, submit
        self.chunk_size = int(chunk_size)
        self.after_batch = after_batch
        self.new = self.found = self.designs = 0

    def evaluate(self, designs: Sequence[Mapping[str, float]]) -> list[dict[str, dict[str, Any]]]:
        """For each design (``{path: value}``), ``{unit name: record}`` of every unit."""
        keyed = [(design_key(d), {p: float(v) for p, v in d.items()}) for d in designs]
        self.designs += len(keyed)
        have: dict[tuple[str, str], dict[str, Any]] = {}
        for u in self.units:
            for k, rec in self.store.get([k for k, _ in keyed], u.store_kind).items():
                have[(k, u.store_kind)] = rec
        jobs, seen = [], set()
        for k, vals in keyed:
            for u in self.units:
                if (k, u.store_kind) not in have and (k, u.store_kind) not in seen:
                    seen.add((k, u.store_kind))
                    jobs.append((u, k, vals))
        self.found += len(have)
        if jobs:
            # margin units first: they are the slow ones, so the cluster starts on them
            jobs.sort(key=lambda j: j[0].kind != "margins")
            chunks = [jobs[i:i + self.chunk_size] for i in range(0, len(jobs), self.chunk_size)]
            for chunk in self.submit(chunks):
                self.store.write((rec["key"], rec["unit"], rec) for rec in chunk)
                self.new += len(chunk)
                have.update({(rec["key"], rec["unit"]): rec for rec in chunk})
        out = [{u.name: have[(k, u.store_kind)] for u in self.units} for k, _ in keyed]
        if self.after_batch is not None:
            self.after_batch(self)
        return out


# ---------------------------------------------------------------------------
# NSGA-II


@dataclass(frozen=True)
class NSGA2Outcome:
    """What :func:`nsga2` evaluated.

    Attributes
    ----------
    X : ndarray, shape (n, d)
        Unit-cube points of every design evaluated, in order.
    F : ndarray, shape (n, m)
        Their objectives (minimised).
    G : ndarray, shape (n, k)
        Their constraints (``<= 0``: met).
    generation : ndarray of int, shape (n,)
        Generation of each (0: the initial population).
    front : tuple of int
        Indices (into ``X``) of the feasible, non-dominated designs (pymoo's result); when no design is
        feasible, pymoo's least-violating one.
    """

    X: np.ndarray
    F: np.ndarray
    G: np.ndarray
    generation: np.ndarray
    front: tuple[int, ...]


def nsga2(score: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], dimension: int, *, n_obj: int,
          n_constr: int, population: int, generations: int, seed: int,
          start_points: Iterable[Sequence[float]] = ()) -> NSGA2Outcome:
    """NSGA-II (pymoo) on the unit cube, each generation scored as one batch (module notes).

    Parameters
    ----------
    score : callable
        ``score(Q) -> (F, G)`` for a batch ``Q`` of unit-cube points (rows): objectives to minimise,
        shape ``(len(Q), n_obj)``, and constraints ``<= 0``, shape ``(len(Q), n_constr)``.
    dimension : int
    n_obj, n_constr : int
    population : int
        Designs per generation (>= 2).
    generations : int
        Generations after the initial population (>= 0): at most ``population * (generations + 1)`` designs
        are scored (pymoo drops offspring that repeat a design already scored).
    seed : int
        Seeds the Latin hypercube and pymoo.
    start_points : iterable of points
        Replace the first members of the initial population (at most ``population``).
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem
    from scipy.stats import qmc

    if population < 2:
        raise ValueError(f"nsga2: population must be >= 2; got {population}")
    if generations < 0:
        raise ValueError(f"nsga2: generations must be >= 0; got {generations}")
    init = qmc.LatinHypercube(d=dimension, rng=np.random.default_rng([int(seed), 3])).random(population)
    for k, q in enumerate(list(start_points)[:population]):
        init[k] = np.clip(np.asarray(q, dtype=float), 0.0, 1.0)
    problem = Problem(n_var=dimension, n_obj=n_obj, n_ieq_constr=n_constr, xl=np.zeros(dimension),
                      xu=np.ones(dimension))
    algorithm = NSGA2(pop_size=population, sampling=init, eliminate_duplicates=True)
    algorithm.setup(problem, termination=("n_gen", generations + 1), seed=int(seed), verbose=False)
    xs, fs, gs, gen = [], [], [], []
    k = 0
    while algorithm.has_next():
        pop = algorithm.ask()
        Q = np.asarray(pop.get("X"), dtype=float)
        F, G = score(Q)
        F = np.asarray(F, dtype=float).reshape(len(Q), n_obj)
        G = np.asarray(G, dtype=float).reshape(len(Q), n_constr)
        Evaluator().eval(StaticProblem(problem, F=F, G=G), pop)
        algorithm.tell(infills=pop)
        xs.append(Q), fs.append(F), gs.append(G), gen.append(np.full(len(Q), k))
        k += 1
    X, F, G = np.vstack(xs), np.vstack(fs), np.vstack(gs)
    res = algorithm.result()
    front: list[int] = []
    if res.X is not None:
        for x in np.atleast_2d(res.X):
            hit = np.flatnonzero(np.all(X == x, axis=1))
            if hit.size:
                front.append(int(hit[0]))
    return NSGA2Outcome(X=X, F=F, G=G, generation=np.concatenate(gen), front=tuple(sorted(set(front))))
