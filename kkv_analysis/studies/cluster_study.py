"""The run skeleton of the resumable dask studies, written once.

The Monte Carlo, worst-case, retune, margins and robust-stability studies run their work on dask and keep
what they computed in SQLite stores in the output directory, so that an interrupted run resumes. Their
``run`` functions share one frame, which is this module:

* the stores' file names (:func:`store_file`, :func:`store_files`): ``<study>[-quick][suffix].sqlite``;
* a :class:`ClusterStudy` session: the scheduler address checked before anything is created, the stores'
  directory (the output directory, or a temporary one discarded afterwards), the stores it opens (a store
  the run created and left empty is removed when the run fails or is interrupted, so a refused or killed
  run leaves nothing behind), the engine compiled once in this process before local workers start (they
  load it from the cache), the dask client (a given one, a running scheduler, or a local cluster) and the
  line that says where the work ran;
* for the studies whose work is a list of independent points (margins, robust stability),
  :func:`run_nominal_and_points`: the nominal point in this process (its linear models and time responses
  are drawn, and they do not pickle), every other point through the resumable store on dask
  (:func:`~.point_jobs.run_stored` and :func:`~.point_jobs.run_points`).

What differs between the studies (the samples' chunks, the searches' evaluators, the points' analysis)
stays in each study's ``run``.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..montecarlo.runner import dask_client, scheduler_address
from .point_jobs import discard_damaged, point_progress, remove_store, run_points, run_stored

__all__ = ["ClusterStudy", "PointStore", "PointsRun", "discard_damaged", "note", "run_nominal_and_points", "store_file",
           "store_files"]


def store_file(source: str, directory: str | Path, *, quick: bool = False, suffix: str = "") -> Path:
    """``<directory>/<stem of source>[-quick]<suffix>.sqlite``: a study's resumable store (``-quick`` for
    ``--quick``; ``suffix`` names a second store of the same run, e.g. the worst-case study's ``-mc``)."""
    return Path(directory) / f"{Path(source).stem}{'-quick' if quick else ''}{suffix}.sqlite"


def store_files(source: str, suffixes: Sequence[str] = ("",)) -> list[str]:
    """The store file names a study keeps in its output directory: full and ``--quick``, each suffix."""
    return [store_file(source, ".", quick=q, suffix=s).name for q in (False, True) for s in suffixes]


def note(progress: Any, text: str) -> None:
    """One line for the console through the CLI's progress object (its ``note`` method), if it has one."""
    if progress is not None and hasattr(progress, "note"):
        progress.note(text)


class ClusterStudy:
    """One run of a resumable dask study: its stores' directory, the stores, the engine and the cluster.

    A context manager::

        with ClusterStudy(output_dir=..., temp_prefix="kkv-mc-", scheduler=..., workers=2) as session:
            store = session.open(session.path(source, quick=quick), lambda p: SampleStore(p, ...))
            session.warm_up(engine, base)
            with session.client() as client:
                ...

    On entry the scheduler address is checked (a malformed one is a named error before any store exists).
    On an exception or an interrupt, every store this session created and left empty is closed and
    deleted (with SQLite's WAL and shared-memory files) before the exception propagates; a store with
    records is kept, for the next run to resume.

    Parameters
    ----------
    output_dir : path-like or None
        The stores' directory; ``None``: a temporary directory (prefix ``temp_prefix``) removed on exit, or
        none at all when ``temp_prefix`` is ``None`` too (a run without stores).
    scheduler : str, optional
        A running dask scheduler's address; default: ``DASK_SCHEDULER_ADDRESS``, else a local cluster.
    client : distributed.Client, optional
        Use this client (and its cluster) instead of creating one.
    workers, processes, host
        The local cluster's worker processes (one thread each), processes or threads (tests), interface.
    """

    def __init__(self, *, output_dir: str | Path | None, temp_prefix: str | None = "kkv-", scheduler: str | None = None,
                 client: Any = None, workers: int = 2, processes: bool = True, host: str = "127.0.0.1") -> None:
        self._output_dir = output_dir
        self._temp_prefix = temp_prefix
        self._scheduler = scheduler
        self._given = client
        self._workers = workers
        self._processes = processes
        self._host = host
        self._stack = contextlib.ExitStack()
        self.address: str | None = None
        self.directory: Path = Path(".")

    def __enter__(self) -> ClusterStudy:
        self.address = scheduler_address(self._scheduler)  # a malformed address: a named error, nothing created
        if self._output_dir is None and self._temp_prefix is not None:
            self.directory = Path(self._stack.enter_context(tempfile.TemporaryDirectory(prefix=self._temp_prefix)))
        elif self._output_dir is not None:
            self.directory = Path(self._output_dir)
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        return self._stack.__exit__(exc_type, exc, tb)

    def path(self, source: str, *, quick: bool = False, suffix: str = "") -> Path:
        """The store file of study ``source`` in this run's directory (:func:`store_file`)."""
        return store_file(source, self.directory, quick=quick, suffix=suffix)

    def open(self, path: Path, opener: Callable[[Path], Any]) -> Any:
        """``opener(path)`` (a store, refused for another configuration before any work), closed on exit;
        a store this call creates is removed on failure while it is empty."""
        created = not Path(path).exists()
        store = self._stack.enter_context(opener(Path(path)))
        if created:
            self._stack.push(lambda exc_type, exc, tb: _drop_if_empty(store, exc_type))  # runs before its close
        return store

    @property
    def local(self) -> bool:
        """Whether the work runs on a local cluster this session starts (no given client, no scheduler)."""
        return self._given is None and not self.address

    def warm_up(self, engine_name: str, base: Any) -> None:
        """Compile (or load) the compiled engine here once when local worker processes will run ``base``, so
        that each worker loads the cache instead of compiling on its own (the engine announces a compilation
        on stderr itself, :mod:`kkv_analysis.engine.notice`)."""
        if engine_name == "compiled" and self.local:
            from .. import engine

            engine.warm_up(base)

    @property
    def where(self) -> str:
        """Where the work runs, for the console: the given client, the scheduler, or the local cluster."""
        if self._given is not None:
            return f"given client ({self._given.scheduler.address})"
        kind = "processes" if self._processes else "threads"
        return self.address or f"LocalCluster({self._workers} workers x 1 thread, {kind})"

    def client(self) -> contextlib.AbstractContextManager:
        """The dask client: the given one (left open), or a new one closed with its local cluster on exit."""
        if self._given is not None:
            return contextlib.nullcontext(self._given)
        return dask_client(self._scheduler, workers=self._workers, processes=self._processes, host=self._host)


def _drop_if_empty(store: Any, exc_type: type | None) -> bool:
    """On a failure, close and delete ``store`` (with SQLite's WAL and shared-memory files) when it holds no
    record: a run refused or killed before its first result leaves no store behind."""
    if exc_type is not None:
        try:
            empty = len(store) == 0
        except Exception:  # closed or unreadable (a store error): kept, for its owner to judge
            empty = False
        if empty:
            store.close()
            remove_store(store.path)
    return False


@dataclass(frozen=True)
class PointsRun:
    """What :func:`run_nominal_and_points` returns: the nominal point's result, the others' in order, how many
    of them were read back from the store, and the nominal point's wall time [s]."""

    nominal: Any
    rest: list
    resumed: int
    nominal_s: float


@dataclass(frozen=True)
class PointStore:
    """How a points study keeps its points: the store file, the identity its fingerprint is taken of, the
    study's file name, the keys each record holds, and each point's key, record encoder and decoder
    (:func:`~.point_jobs.run_stored`)."""

    path: Path
    identity: Mapping[str, Any]
    source: str
    required: tuple[str, ...]
    keys: Sequence[str]
    encode: Callable[[int, str, Any], dict[str, Any]]
    decode: Callable[[Mapping[str, Any]], Any]


def run_nominal_and_points(analyse: Callable[[Any], Any], jobs: Sequence[Any], labels: Sequence[str], *,
                           workers: int, progress: Any = None, scheduler: str | None = None,
                           store: PointStore | None = None, remote: Callable[[Any], Any] | None = None,
                           nominal: Callable[[Any], Any] | None = None) -> PointsRun:
    """``jobs[0]`` (the nominal point) by ``nominal`` (default ``analyse``) in this process, then every other
    job by ``analyse`` (``remote`` on a dask worker, default ``analyse``) through ``store`` when given.

    ``progress`` is the CLI's progress object or a ``progress(label, k, n, t, t_final)`` callback
    (:func:`~.point_jobs.point_progress`), told before and after the nominal point and after each other
    point. With a store, the points already stored are read back instead of run again; a store this run
    created is removed when the run fails before anything was stored in it (:class:`ClusterStudy`).
    """
    from ..montecarlo.store import SampleStore, fingerprint

    progress = point_progress(progress, len(jobs))
    with ClusterStudy(output_dir=None if store is None else store.path.parent, temp_prefix=None,
                      scheduler=scheduler) as session:
        opened = None if store is None else session.open(store.path, lambda p: SampleStore(
            p, fingerprint(dict(store.identity)), study=store.source, required=store.required, records="points"))
        t0 = time.perf_counter()
        if progress is not None:
            progress(labels[0], 0, len(jobs), 0.0, 1.0)
        first = (nominal or analyse)(jobs[0])
        nominal_s = time.perf_counter() - t0
        if progress is not None:
            progress(labels[0], 0, len(jobs), 1.0, 1.0)
        shift = (lambda name, k, n, t, tf: progress(name, k + 1, len(jobs), t, tf)) if progress is not None else None

        def run_jobs(js, ls, prog, sink=None):
            return run_points(analyse, js, ls, workers=workers, progress=prog, scheduler=scheduler, sink=sink,
                              remote=remote)

        if opened is None:
            return PointsRun(first, run_jobs(jobs[1:], labels[1:], shift), 0, nominal_s)
        rest, resumed = run_stored(opened, store.keys, jobs, labels, run=run_jobs, encode=store.encode,
                                   decode=store.decode, progress=shift, first=1)
        return PointsRun(first, rest, resumed, nominal_s)
