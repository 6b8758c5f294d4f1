"""Worst-case search over a Monte Carlo uncertainty set: the box, the objectives, DE on dask, a resumable store.

The Monte Carlo study draws its uncertain parameters from ``[distributions]``
(:mod:`.sampling`); the worst-case search reads the same entries as a *box*
and looks inside it, by global optimisation, for the member that is worst on
an objective.

The box
-------
Each element of a distribution entry is one coordinate of the box, its
*draw* ``x`` (the number the distribution would produce, before ``mode``
applies it: value = x, nominal + x or nominal * x), bounded by

* ``dist = "uniform"``: ``[lo, hi]``;
* ``dist = "normal"``: its truncation bounds ``lo``/``hi`` where the entry
  gives them, else ``mean -/+ k std`` (``k``: :attr:`Box.normal_k`, the
  study's ``normal_k``, 3 by default); with both, the intersection
  (the tighter of the two on each side).

An element with equal bounds is held at that value and is not a coordinate;
a ``shared = true`` entry is one coordinate (one quantile for all its
elements, as its draws are). The optimiser works on the unit cube
``q in [0, 1]^n``; coordinate ``j`` maps to ``x = lo_j + q_j (hi_j - lo_j)``.

Scaling (:meth:`Box.scaled`) shrinks or grows the box about the nominal
draw ``x0`` (the draw that gives the ``[base]`` value: the nominal itself
for ``set``, 0 for ``add``, 1 for ``scale``): ``lo_s = x0 + s (lo - x0)``,
``hi_s = x0 + s (hi - x0)``. Scale 1 is the box, 0 the nominal plant. A
scaled bound beyond the parameter's domain is clipped to the domain (a
positive parameter, such as an inertia scale, to 1 % of its nominal value;
a non-negative one, such as the disturbance amplitude, to 0), so that a
scaled box holds only plants; :attr:`Box.scaled_prefixes` limits the scaling
to some entries (the others keep their box).

Objectives
----------
An evaluation is the Monte Carlo record of the member
(:func:`.task.run_values`: the same simulation, metrics and margin entry as
a Monte Carlo sample). Each objective maps a record to a cost the optimiser
minimises (:data:`OBJECTIVES`):

``band_distance``
    the least distance of the output to the band edge over the run [deg],
    minimised. A run stopped by a diagnosis at ``t_stop`` before the horizon
    ``T`` scores its least distance minus ``(1 - t_stop / T)`` deg, so that an
    earlier stop ranks worse; the reported value is the least distance itself
    with the outcome.
``tracking_error``
    the largest |xi - xi_d| after the transient [deg], maximised (its
    negative minimised). A run stopped before the transient ends has no
    such error; it scores its largest error over the run.
``disk_margin``
    the simultaneous input-output disk margin alpha at the trim (balanced,
    sigma = 0; :mod:`.margins`), minimised; an unstable or marginal loop
    scores 0 (no margin).

A member whose scenario is invalid, or whose evaluation raised, scores
:data:`NOT_A_MEMBER` on every objective (a trim that fails scores so on the
disk margin): the optimiser moves away from it, and it is counted apart.

Evaluations and the store
-------------------------
:class:`Evaluator` is the map-like callable that
:func:`scipy.optimize.differential_evolution` takes as ``workers``: given a
generation of unit-cube vectors it looks each member up in the
:class:`EvaluationStore` (SQLite, keyed by the member's draws written
exactly, so the same member is found whatever box or scale produced it),
runs the missing ones on dask in chunks (:func:`evaluate_chunk`), commits
their records as they arrive and returns the costs. A rerun of the same
seeded search asks for the same members and finds every one stored.
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

import numpy as np

from ..errors import ConfigError, StoreIntegrityError
from .store_faults import connect, damaged_message, refuse_outside_link, store_fault
from ..report.jsonio import dumps
from .code_identity import analysis_code_digest
from .store import code_changed_message
from .sampling import ParameterDistribution, element_names, value_domain
from .task import SIMULATED_OUTCOMES, SampleTask, run_values

__all__ = [
    "NOT_A_MEMBER",
    "OBJECTIVES",
    "Box",
    "Coordinate",
    "EvaluationStore",
    "Evaluator",
    "Objective",
    "SearchOutcome",
    "evaluate_chunk",
    "is_failure",
    "member_key",
    "search",
]

#: The cost of a point that is not a member of the uncertainty set (invalid scenario, failed evaluation).
NOT_A_MEMBER = 1.0e6

#: Version of the evaluation store's layout (part of its fingerprint).
STORE_FORMAT = "kkv-worst-case-store/1"


# ---------------------------------------------------------------------------
# the box


@dataclass(frozen=True)
class Coordinate:
    """One coordinate of the box: the draw of one element of a distribution entry (or of a shared entry).

    Attributes
    ----------
    path : str
        The entry's dotted scenario path.
    name : str
        Element name (``plant.delta_G[0][1]``; the path itself for a scalar or a shared entry).
    elements : tuple of int
        Flat indices of the entry's elements this coordinate sets.
    lo, hi : tuple of float
        Bounds of the draw of each of those elements (the scaled box's).
    nominal : tuple of float
        The nominal draw of each element (:attr:`Box` notes).
    unit : str
    """

    path: str
    name: str
    elements: tuple[int, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    nominal: tuple[float, ...]
    unit: str = ""


def _nominal_draw(d: ParameterDistribution) -> np.ndarray:
    nominal = np.asarray(d.nominal, dtype=float)
    if d.mode == "add":
        return np.zeros(d.size)
    if d.mode == "scale":
        return np.ones(d.size)
    return nominal


def _draw_bounds(d: ParameterDistribution, normal_k: float) -> tuple[np.ndarray, np.ndarray]:
    """The bounds of every element's draw (module notes: uniform lo/hi; normal truncation or mean -/+ k std)."""
    if d.dist == "uniform":
        return np.asarray(d.lo, dtype=float), np.asarray(d.hi, dtype=float)
    mean, std = np.asarray(d.mean, dtype=float), np.asarray(d.std, dtype=float)
    lo, hi = mean - normal_k * std, mean + normal_k * std
    if d.lo is not None:
        lo = np.maximum(lo, np.asarray(d.lo, dtype=float))
    if d.hi is not None:
        hi = np.minimum(hi, np.asarray(d.hi, dtype=float))
    return lo, hi


def _domain_draw_limits(d: ParameterDistribution) -> tuple[np.ndarray, np.ndarray]:
    """Per element, the draws whose value lies in the parameter's domain (module notes: a positive parameter is
    kept at or above 1 % of its nominal value, a lower bound excluded from the domain is kept 1e-9 inside)."""
    vlo, vhi, open_lo = value_domain(d.path)
    nominal = np.asarray(d.nominal, dtype=float)
    lo = np.full(d.size, vlo)
    if open_lo:
        lo = np.where(vlo == 0.0, 0.01 * np.abs(nominal), vlo + 1e-9 * max(1.0, abs(vlo)))
    hi = np.full(d.size, vhi)
    if d.mode == "add":
        return lo - nominal, hi - nominal
    if d.mode == "scale":
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = lo / nominal, hi / nominal
        a = np.where(nominal == 0, -np.inf, a)
        b = np.where(nominal == 0, np.inf, b)
        return np.where(nominal < 0, b, a), np.where(nominal < 0, a, b)
    return lo, hi


@dataclass(frozen=True)
class Box:
    """The uncertainty box of a tuple of distribution entries (module notes), at a scale about the nominal.

    Parameters
    ----------
    distributions : tuple of ParameterDistribution
    normal_k : float
        Half-width of a normal entry's bound in standard deviations where it is not truncated.
    scale : float
        Scale of the box about the nominal draw (1: the box itself).
    scaled_prefixes : tuple of str
        Only the entries whose path starts with one of these are scaled (the others keep their box);
        default: every entry.

    A scaled bound beyond the parameter's domain is clipped to the domain (a
    positive parameter to 1 % of its nominal value): a scaled box holds only plants.
    """

    distributions: tuple[ParameterDistribution, ...]
    normal_k: float = 3.0
    scale: float = 1.0
    scaled_prefixes: tuple[str, ...] = ("",)
    coordinates: tuple[Coordinate, ...] = field(init=False, repr=False)
    fixed: dict[str, tuple[float, ...]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.normal_k) and self.normal_k > 0):
            raise ValueError(f"Box.normal_k must be finite and > 0; got {self.normal_k!r}")
        if not (math.isfinite(self.scale) and self.scale >= 0):
            raise ValueError(f"Box.scale must be finite and >= 0; got {self.scale!r}")
        coords: list[Coordinate] = []
        fixed: dict[str, tuple[float, ...]] = {}
        for d in self.distributions:
            lo, hi = _draw_bounds(d, self.normal_k)
            x0 = _nominal_draw(d)
            if self.scale != 1.0 and any(d.path.startswith(p) for p in self.scaled_prefixes):
                lo, hi = x0 + self.scale * (lo - x0), x0 + self.scale * (hi - x0)
                dlo, dhi = _domain_draw_limits(d)
                lo, hi = np.clip(lo, dlo, dhi), np.clip(hi, dlo, dhi)
            names = element_names(d.path, d.shape)
            base = lo.copy()
            if d.shared:
                free = [k for k in range(d.size) if hi[k] > lo[k]]
                if free:
                    coords.append(Coordinate(d.path, d.path, tuple(range(d.size)), tuple(map(float, lo)),
                                             tuple(map(float, hi)), tuple(map(float, x0)), d.unit))
            else:
                for k in range(d.size):
                    if hi[k] > lo[k]:
                        coords.append(Coordinate(d.path, names[k], (k,), (float(lo[k]),), (float(hi[k]),),
                                                 (float(x0[k]),), d.unit))
            fixed[d.path] = tuple(map(float, base))
        object.__setattr__(self, "coordinates", tuple(coords))
        object.__setattr__(self, "fixed", fixed)

    @property
    def dimension(self) -> int:
        """Number of coordinates (the optimiser's dimension)."""
        return len(self.coordinates)

    def scaled(self, scale: float, prefixes: tuple[str, ...] | None = None) -> Box:
        """The same box at another scale about the nominal (of the entries under ``prefixes``; default: as now)."""
        return Box(self.distributions, self.normal_k, scale, self.scaled_prefixes if prefixes is None else prefixes)

    def unit_point(self, params: Mapping[str, float]) -> np.ndarray | None:
        """The unit-cube point of a member given by its parameter values (element names, as a Monte Carlo
        sample's ``params``), or None when it lies outside the box (or a value is missing)."""
        by_path = {d.path: d for d in self.distributions}
        q = np.empty(self.dimension)
        for j, c in enumerate(self.coordinates):
            d = by_path[c.path]
            names = element_names(d.path, d.shape)
            k = next((e for e, lo, hi in zip(c.elements, c.lo, c.hi) if hi > lo), c.elements[0])
            i = c.elements.index(k)
            value = params.get(names[k])
            if value is None or not math.isfinite(value):
                return None
            nominal = d.nominal[k]
            draw = value - nominal if d.mode == "add" else (value / nominal if d.mode == "scale" else value)
            qj = (draw - c.lo[i]) / (c.hi[i] - c.lo[i])
            if not -1e-9 <= qj <= 1.0 + 1e-9:
                return None
            q[j] = min(max(qj, 0.0), 1.0)
        return q

    def draws(self, q: Sequence[float]) -> dict[str, np.ndarray]:
        """The draw of every element of every entry (flat per entry) at unit-cube point ``q``."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dimension,):
            raise ValueError(f"Box.draws: q must have {self.dimension} coordinates; got shape {q.shape}")
        out = {d.path: np.asarray(self.fixed[d.path], dtype=float).copy() for d in self.distributions}
        for c, qj in zip(self.coordinates, np.clip(q, 0.0, 1.0)):
            for k, lo, hi in zip(c.elements, c.lo, c.hi):
                out[c.path][k] = lo + qj * (hi - lo)
        return out

    def values(self, draws: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The parameter values of the draws (``mode`` applied, each of its entry's shape)."""
        out = {}
        for d in self.distributions:
            x = np.asarray(draws[d.path], dtype=float)
            nominal = np.asarray(d.nominal, dtype=float)
            if d.mode == "add":
                x = nominal + x
            elif d.mode == "scale":
                x = nominal * x
            out[d.path] = x.reshape(d.shape)
        return out

    def describe(self) -> list[dict[str, Any]]:
        """Plain data of every coordinate (name, unit, bounds of its first element, nominal draw)."""
        return [{"name": c.name, "path": c.path, "unit": c.unit, "lo": c.lo[0], "hi": c.hi[0],
                 "nominal": c.nominal[0], "elements": len(c.elements)} for c in self.coordinates]


def member_key(draws: Mapping[str, np.ndarray]) -> str:
    """The store key of a member: SHA-256 of its draws written exactly (sorted paths, ``repr`` of each float)."""
    exact = {p: [repr(float(x)) for x in np.asarray(v, dtype=float).ravel()] for p, v in sorted(draws.items())}
    text = json.dumps(exact, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# ---------------------------------------------------------------------------
# objectives


def is_failure(rec: Mapping[str, Any]) -> bool:
    """Whether a record leaves the band or is stopped by a diagnosis (the failure of the scale search)."""
    if rec["outcome"] not in SIMULATED_OUTCOMES:
        return False
    return rec["outcome"] != "completed" or bool(rec.get("band_violation"))


def _simulated(rec: Mapping[str, Any]) -> bool:
    return rec["outcome"] in SIMULATED_OUTCOMES


def _band_value(rec: Mapping[str, Any]) -> float | None:
    return rec["band_distance_deg"] if _simulated(rec) else None


def _band_cost(rec: Mapping[str, Any], t_final: float) -> float:
    if not _simulated(rec) or rec["band_distance_deg"] is None or not math.isfinite(rec["band_distance_deg"]):
        return NOT_A_MEMBER
    cost = float(rec["band_distance_deg"])
    if rec["outcome"] != "completed" and t_final > 0:
        cost -= 1.0 - float(rec["t_end_s"]) / t_final
    return cost


def _tracking_value(rec: Mapping[str, Any]) -> float | None:
    if not _simulated(rec):
        return None
    v = rec["max_error_after_transient_deg"]
    if v is None or not math.isfinite(v):
        v = rec["max_error_deg"]
    return None if v is None or not math.isfinite(v) else float(v)


def _tracking_cost(rec: Mapping[str, Any], t_final: float) -> float:
    v = _tracking_value(rec)
    return NOT_A_MEMBER if v is None else -v


def _disk_value(rec: Mapping[str, Any]) -> float | None:
    m = rec.get("margins")
    if m is None:
        return None
    if m["status"] in ("unstable", "marginal"):
        return 0.0
    if m["status"] != "stable" or m["disk_alpha_input_output"] is None:
        return None
    v = float(m["disk_alpha_input_output"])  # "inf" (no crossover at all) reads as inf
    return v


def _disk_cost(rec: Mapping[str, Any], t_final: float) -> float:
    v = _disk_value(rec)
    return NOT_A_MEMBER if v is None or not math.isfinite(v) else v


@dataclass(frozen=True)
class Objective:
    """One objective of the search.

    Attributes
    ----------
    name : str
    label : str
        What it is, for reports.
    unit : str
    sense : {"min", "max"}
        Whether the worst case is the least or the greatest value.
    margins : bool
        Needs the margin entry of each evaluation (a trim and linearisation, about 15x a simulation).
    value : callable
        ``value(record) -> float or None``: the objective's value (None: not a member).
    cost : callable
        ``cost(record, t_final) -> float``: what the optimiser minimises (module notes).
    """

    name: str
    label: str
    unit: str
    sense: str
    margins: bool
    value: Callable[[Mapping[str, Any]], float | None]
    cost: Callable[[Mapping[str, Any], float], float]

    def worse(self, a: float, b: float) -> bool:
        """Whether value ``a`` is worse than ``b``."""
        return a < b if self.sense == "min" else a > b

    def badness(self, worst: float, reference: float) -> float:
        """By how much ``worst`` is worse than ``reference`` (positive: worse), in the objective's unit."""
        return reference - worst if self.sense == "min" else worst - reference


#: The objectives, by name (module notes).
OBJECTIVES: dict[str, Objective] = {
    o.name: o for o in (
        Objective("band_distance", "least distance to the band edge", "deg", "min", False,
                  _band_value, _band_cost),
        Objective("tracking_error", "largest tracking error after the transient", "deg", "max", False,
                  _tracking_value, _tracking_cost),
        Objective("disk_margin", "simultaneous input-output disk margin at the trim", "", "min", True,
                  _disk_value, _disk_cost),
    )
}


# ---------------------------------------------------------------------------
# the store


def _digest(key: str, text: str) -> str:
    return hashlib.sha256(f"{key}\n{text}".encode("utf-8")).hexdigest()


def store_fingerprint(identity: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of what fixes an evaluation's record, the package version and the analysis
    code's digest (:func:`~.code_identity.analysis_code_digest`)."""
    import kkv_analysis

    content = {"format": STORE_FORMAT, "kkv_analysis": kkv_analysis.__version__, "code": analysis_code_digest(),
               **identity}
    return hashlib.sha256(dumps(content).encode("utf-8")).hexdigest()


_WHAT = "evaluation store"


class EvaluationStore:
    """Evaluation records keyed by member (:func:`member_key`) and kind (``"sim"`` or ``"margins"``); SQLite.

    A record of kind ``"margins"`` also holds the simulation, so it answers a
    ``"sim"`` request too. Each row carries the SHA-256 of its key and record;
    a row whose digest does not match is ignored (and recomputed), never used.

    Raises
    ------
    ConfigError
        The file is not an evaluation store, or holds the evaluations of another configuration.
    """

    def __init__(self, path: str | Path, fingerprint: str) -> None:
        self.path = Path(path)
        self.fingerprint = fingerprint
        self.damaged = 0
        self._db = None
        refuse_outside_link(self.path, _WHAT)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise store_fault(self.path, exc, _WHAT, "evaluations") from None
        try:
            self._db = connect(self.path)
            with self._db:
                self._db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
                self._db.execute("CREATE TABLE IF NOT EXISTS evaluations (key TEXT NOT NULL, kind TEXT NOT NULL, "
                                 "record TEXT NOT NULL, digest TEXT NOT NULL, PRIMARY KEY (key, kind))")
                row = self._db.execute("SELECT value FROM meta WHERE key = 'fingerprint'").fetchone()
                code = self._db.execute("SELECT value FROM meta WHERE key = 'code'").fetchone()
                if row is None:
                    self._db.executemany("INSERT INTO meta (key, value) VALUES (?, ?)",
                                         [("fingerprint", fingerprint), ("code", analysis_code_digest())])
        except sqlite3.DatabaseError as exc:
            if self._db is not None:
                self._db.close()
            fault = store_fault(self.path, exc, _WHAT, "evaluations")
            if fault is not None:
                raise fault from None
            raise ConfigError(f"{self.path}: not an evaluation store of the worst-case or retune study ({exc}); "
                              "delete it or choose another --output directory") from None
        if row is not None and row[0] != fingerprint:
            self._db.close()
            raise ConfigError(code_changed_message(self.path, "evaluations", code) or (
                f"{self.path} holds evaluations of a different configuration (store {row[0][:12]}..., "
                f"this study {fingerprint[:12]}...): delete it to start afresh, or choose another --output directory"))

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    def _fault(self, exc: sqlite3.DatabaseError) -> Exception:
        fault = store_fault(self.path, exc, _WHAT, "evaluations")
        return fault if fault is not None else StoreIntegrityError(damaged_message(self.path, str(exc), _WHAT))

    def __len__(self) -> int:
        try:
            return int(self._db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0])
        except sqlite3.DatabaseError as exc:
            raise self._fault(exc) from None

    def get(self, keys: Iterable[str], kind: str) -> dict[str, dict[str, Any]]:
        """The sound records of ``keys`` of ``kind`` (``"sim"`` requests are also answered by ``"margins"``)."""
        kinds = ("sim", "margins") if kind == "sim" else (kind,)
        out: dict[str, dict[str, Any]] = {}
        keys = list(dict.fromkeys(keys))
        for start in range(0, len(keys), 500):
            part = keys[start:start + 500]
            marks = ",".join("?" * len(part))
            kmarks = ",".join("?" * len(kinds))
            try:
                rows = self._db.execute(f"SELECT key, kind, record, digest FROM evaluations WHERE key IN ({marks}) "
                                        f"AND kind IN ({kmarks})", (*part, *kinds)).fetchall()
            except sqlite3.DatabaseError as exc:
                raise self._fault(exc) from None
            for key, _kind, text, digest in rows:
                if digest != _digest(f"{key}/{_kind}", text):
                    self.damaged += 1
                    continue
                try:
                    out[key] = json.loads(text)
                except (ValueError, RecursionError):  # a crafted row: not JSON, or nested too deeply
                    self.damaged += 1
        return out

    def write(self, items: Iterable[tuple[str, str, Mapping[str, Any]]]) -> int:
        """Store ``(key, kind, record)`` items in one transaction (a damaged row is replaced); returns how many."""
        rows = []
        for key, kind, rec in items:
            text = json.dumps(rec, sort_keys=True)
            rows.append((key, kind, text, _digest(f"{key}/{kind}", text)))
        try:
            with self._db:
                self._db.executemany("INSERT OR REPLACE INTO evaluations (key, kind, record, digest) "
                                     "VALUES (?, ?, ?, ?)", rows)
        except sqlite3.DatabaseError as exc:
            raise self._fault(exc) from None
        return len(rows)


# ---------------------------------------------------------------------------
# evaluations on dask


def evaluate_chunk(task: SampleTask, members: list[tuple[str, dict[str, list]]], margins: bool) -> list[dict[str, Any]]:
    """The records of several members (a dask task): ``members`` are ``(key, {path: value})``.

    Each record is :func:`.task.run_values`'s, labelled ``member <key[:12]>``;
    ``margins`` adds the margin entry at the task's trim.
    """
    out = []
    for key, values in members:
        vals = {p: np.asarray(v, dtype=float) for p, v in values.items()}
        rec = run_values(task, vals, 0, label=f"member {key[:12]}", margins=margins)
        rec["key"] = key
        out.append(rec)
    return out


class Evaluator:
    """The map-like ``workers`` of :func:`scipy.optimize.differential_evolution`, with a store (module notes).

    Parameters
    ----------
    box : Box
        The (scaled) box whose unit cube the optimiser searches.
    objective : Objective
    task : SampleTask
        The base scenario, engine, metric and margin settings of every evaluation.
    store : EvaluationStore
    submit : callable
        ``submit(task, members, margins) -> list of records`` for a list of chunks, run wherever it
        likes: e.g. :func:`dask_submitter` of a client, or an in-process map.
    chunk_size : int
        Members per task.
    after_batch : callable, optional
        ``after_batch(evaluator)`` after each batch (a generation): progress reports.

    Attributes
    ----------
    history : list of float
        The objective's value of every evaluation in the order asked (NaN for a non-member).
    costs : list of float
        The cost of each.
    new : int
        Evaluations computed by this evaluator (not found in the store).
    best : (cost, q, record) or None
    failure : dict or None
        The first failing record met (a record that leaves the band or is stopped, :func:`is_failure`).
    """

    def __init__(self, box: Box, objective: Objective, task: SampleTask, store: EvaluationStore,
                 submit: Callable[[SampleTask, list[list[tuple[str, dict]]], bool], list[list[dict]]],
                 chunk_size: int = 4, after_batch: Callable[[Evaluator], None] | None = None) -> None:
        self.box, self.objective, self.task, self.store = box, objective, task, store
        self.after_batch = after_batch
        self.submit, self.chunk_size = submit, int(chunk_size)
        self.history: list[float] = []
        self.costs: list[float] = []
        self.new = 0
        self.not_members = 0
        self.best: tuple[float, np.ndarray, dict[str, Any]] | None = None
        self.failure: dict[str, Any] | None = None
        self.failure_q: np.ndarray | None = None

    @property
    def kind(self) -> str:
        return "margins" if self.objective.margins else "sim"

    def __call__(self, func: Any, iterable: Iterable[Sequence[float]]) -> list[float]:
        """Evaluate a generation (``func``, scipy's wrapper of the scalar objective, is not used: the costs
        come from the records)."""
        return self.evaluate(list(iterable))

    def scalar(self, q: Sequence[float]) -> float:
        """The cost of one point (the scalar objective scipy is given)."""
        return self.evaluate([q])[0]

    def evaluate(self, qs: Sequence[Sequence[float]]) -> list[float]:
        """The costs of the unit-cube points ``qs``, from the store or computed (and stored)."""
        qs = [np.asarray(q, dtype=float) for q in qs]
        members = []
        for q in qs:
            draws = self.box.draws(q)
            key = member_key(draws)
            values = {p: np.asarray(v, dtype=float).tolist() for p, v in self.box.values(draws).items()}
            members.append((key, values))
        found = self.store.get([k for k, _ in members], self.kind)
        missing = list({k: (k, v) for k, v in members if k not in found}.values())
        if missing:
            chunks = [missing[i:i + self.chunk_size] for i in range(0, len(missing), self.chunk_size)]
            results = self.submit(self.task, chunks, self.objective.margins)
            new = [rec for chunk in results for rec in chunk]
            self.store.write((rec["key"], self.kind, rec) for rec in new)
            self.new += len(new)
            found.update({rec["key"]: rec for rec in new})
        out = []
        for q, (key, _) in zip(qs, members):
            rec = found[key]
            cost = float(self.objective.cost(rec, self.task.base.t_final))
            value = self.objective.value(rec)
            self.costs.append(cost)
            self.history.append(math.nan if cost >= NOT_A_MEMBER or value is None else float(value))
            if cost >= NOT_A_MEMBER:
                self.not_members += 1
            if self.best is None or cost < self.best[0]:
                self.best = (cost, q, rec)
            if self.failure is None and is_failure(rec):
                self.failure, self.failure_q = rec, q
            out.append(cost)
        if self.after_batch is not None:
            self.after_batch(self)
        return out

    def convergence(self) -> list[float]:
        """The worst value found after each evaluation (NaN until a member was evaluated)."""
        out, best = [], math.nan
        for v in self.history:
            if not math.isnan(v) and (math.isnan(best) or self.objective.worse(v, best)):
                best = v
            out.append(best)
        return out


def dask_submitter(client: Any, retries: int = 2) -> Callable[..., list[list[dict]]]:
    """``submit`` for :class:`Evaluator`: one dask task per chunk (``pure=False``), gathered in order."""

    def submit(task: SampleTask, chunks: list[list[tuple[str, dict]]], margins: bool) -> list[list[dict]]:
        futures = [client.submit(evaluate_chunk, task, chunk, margins, retries=retries, pure=False) for chunk in chunks]
        try:
            return client.gather(futures)
        finally:
            for f in futures:
                f.release()

    return submit


def local_submitter(task: SampleTask, chunks: list[list[tuple[str, dict]]], margins: bool) -> list[list[dict]]:
    """``submit`` for :class:`Evaluator` in this process (tests, small searches)."""
    return [evaluate_chunk(task, chunk, margins) for chunk in chunks]


# ---------------------------------------------------------------------------
# the search


@dataclass(frozen=True)
class SearchOutcome:
    """What one search found.

    Attributes
    ----------
    best_cost : float
    best_q : ndarray
        Unit-cube point of the best member.
    record : dict
        Its evaluation record.
    evaluations : int
        Evaluations the optimiser asked for.
    new : int
        Of which computed in this call (the rest came from the store).
    not_members : int
        Evaluations that were not members (invalid scenario, failed evaluation or trim).
    convergence : list of float
        Worst value found after each evaluation.
    stopped_early : bool
        The search stopped at its ``stop`` condition.
    message : str
        The optimiser's message.
    """

    best_cost: float
    best_q: np.ndarray
    record: dict[str, Any]
    evaluations: int
    new: int
    not_members: int
    convergence: list[float]
    stopped_early: bool
    message: str


def search(evaluator: Evaluator, *, population: int, generations: int, seed: int,
           mutation: tuple[float, float] = (0.5, 1.0), recombination: float = 0.7,
           stop: Callable[[Evaluator], bool] | None = None,
           start_points: Sequence[Sequence[float]] = ()) -> SearchOutcome:
    """Differential evolution (:func:`scipy.optimize.differential_evolution`) over the evaluator's unit cube.

    The initial population is a seeded Latin hypercube of ``population``
    points (scipy's ``init`` array, so the population size is exactly
    ``population`` whatever the dimension); each of ``generations``
    generations evaluates ``population`` trial members as one batch through
    the evaluator (``workers``, ``updating="deferred"``). No polishing (the
    objectives are not smooth), no tolerance stop: the budget is exactly
    ``population * (generations + 1)`` evaluations unless ``stop(evaluator)``
    ends the search after a generation. ``start_points`` (unit-cube points, at
    most ``population``) replace the first members of the initial population:
    a search seeded with the worst sample found so far is at least as bad.
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    n = evaluator.box.dimension
    if n == 0:
        raise ConfigError("the uncertainty box has no free coordinate (every element has lo = hi): nothing to search")
    if population < 5:
        raise ValueError(f"search: population must be >= 5 (scipy's least); got {population}")
    init = qmc.LatinHypercube(d=n, rng=np.random.default_rng([int(seed), 1])).random(population)
    for k, q in enumerate(list(start_points)[:population]):
        init[k] = np.clip(np.asarray(q, dtype=float), 0.0, 1.0)
    stopped = False

    def callback(intermediate_result: Any) -> bool:
        nonlocal stopped
        if stop is not None and stop(evaluator):
            stopped = True
            return True
        return False

    start = len(evaluator.history)
    new0, nm0 = evaluator.new, evaluator.not_members
    if generations == 0:
        evaluator.evaluate(list(init))
        message = "initial population only (generations = 0)"
    else:
        res = differential_evolution(
            evaluator.scalar, [(0.0, 1.0)] * n, init=init, maxiter=generations, tol=0.0, atol=0.0,
            mutation=mutation, recombination=recombination, polish=False, updating="deferred",
            workers=evaluator, rng=np.random.default_rng([int(seed), 2]), callback=callback,
        )
        message = str(res.message)
    assert evaluator.best is not None
    cost, q, rec = evaluator.best
    return SearchOutcome(best_cost=cost, best_q=np.asarray(q), record=rec, evaluations=len(evaluator.history) - start,
                         new=evaluator.new - new0, not_members=evaluator.not_members - nm0,
                         convergence=evaluator.convergence()[start:], stopped_early=stopped, message=message)
