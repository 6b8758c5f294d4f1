"""Independent analyses ("points") of a study on dask, one task each, resumable through a sample store.

The margins study's operating points and the robust-stability study's points are the same kind of work: a
list of picklable jobs, each analysed by a top-level function, in this process (one worker, no scheduler)
or on a dask cluster (:func:`kkv_analysis.montecarlo.runner.dask_client`: a running scheduler when
``scheduler`` or ``DASK_SCHEDULER_ADDRESS`` names one, else a local cluster of ``workers`` processes), each
result handed to a ``sink`` as it arrives (a store's writer), and with a
:class:`~kkv_analysis.montecarlo.store.SampleStore` the points already stored read back instead of run
again. :func:`run_points` and :func:`run_stored` are that part of the skeleton; the rest of it (the
session that owns the stores and the cluster, the nominal point in this process) is
:mod:`.cluster_study`.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["discard_damaged", "point_progress", "remove_store", "run_points", "run_stored"]


def remove_store(path: Path) -> None:
    """Delete a store file a run created and left empty (with SQLite's WAL and shared-memory files)."""
    for p in (path, path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")):
        with contextlib.suppress(FileNotFoundError):
            p.unlink()


def point_progress(progress: Any, total: int) -> Callable[[str, int, int, float, float], None] | None:
    """Adapt the CLI's progress object: ``progress.points(label, done, total, rate)`` when it has one
    (one line per decile, the last point named), else the generic per-run callback."""
    if progress is None:
        return None
    points = getattr(progress, "points", None)
    if points is None:
        return progress
    t0 = time.perf_counter()
    count = [0]

    def cb(name: str, k: int, n: int, t: float, tf: float) -> None:
        if t >= tf:
            count[0] += 1
            points(name, count[0], total, count[0] / max(time.perf_counter() - t0, 1e-9))

    return cb


def run_points(analyse: Callable[[Any], Any], jobs: Sequence[Any], labels: Sequence[str], *, workers: int,
               progress: Callable[[str, int, int, float, float], None] | None = None, scheduler: str | None = None,
               sink: Callable[[int, Any], None] | None = None, remote: Callable[[Any], Any] | None = None,
               retries: int = 2) -> list[Any]:
    """Every job, in order: ``analyse(job)`` in this process (``workers <= 1`` or one job, and no scheduler)
    or ``remote(job)`` (default ``analyse``; a top-level function returning a picklable result) on a dask
    cluster; ``sink(k, result)`` with each result as it arrives.

    A task whose worker died is retried (``retries``) on another. On an interrupt or an error the pending
    tasks are cancelled before the exception propagates. ``progress(label, k, n, t, t_final)`` before
    (``t = 0``, in process only) and after (``t = t_final = 1``) each job.
    """
    from ..montecarlo.runner import dask_client, scheduler_address

    n = len(jobs)
    address = scheduler_address(scheduler)  # a malformed address is a named error, even with no point to run
    if n == 0:
        return []
    if not address and (workers <= 1 or n <= 1):
        out = []
        for k, job in enumerate(jobs):
            if progress is not None:
                progress(labels[k], k, n, 0.0, 1.0)
            out.append(analyse(job))
            if sink is not None:
                sink(k, out[-1])
            if progress is not None:
                progress(labels[k], k, n, 1.0, 1.0)
        return out
    from distributed import as_completed

    results: list[Any] = [None] * n
    with dask_client(address, workers=min(workers, n)) as client:
        futures = {client.submit(remote or analyse, job, pure=False, retries=retries): k for k, job in enumerate(jobs)}
        try:
            for done, fut in enumerate(as_completed(futures)):
                k = futures[fut]
                results[k] = fut.result()
                if sink is not None:
                    sink(k, results[k])
                if progress is not None:
                    progress(labels[k], done, n, 1.0, 1.0)
        finally:
            client.cancel([f for f in futures if not f.done()])
    return results


def discard_damaged(store: Any, noun: str = "point") -> list[dict]:
    """Delete the records of ``store`` that failed its checks, each reported on stderr (a damaged record is
    never used: its ``noun`` runs again); returns them (``index`` and ``reason`` each)."""
    damaged = list(store.damaged)
    if damaged:
        store.discard(d["index"] for d in damaged)
        for d in damaged:
            print(f"kkv: {store.path.name}: {noun} {d['index']} is damaged ({d['reason']}); it runs again",
                  file=sys.stderr)
    return damaged


def run_stored(store: Any, keys: Sequence[str], jobs: Sequence[Any], labels: Sequence[str], *,
               run: Callable[..., list[Any]], encode: Callable[[int, str, Any], dict[str, Any]],
               decode: Callable[[dict[str, Any]], Any], progress: Any = None, first: int = 1) -> tuple[list[Any], int]:
    """The results of ``jobs[first:]`` through the resumable ``store`` (open; its owner closes it), and how many
    of them were read back: the stored ones (same index, same key) read back with ``decode(record)``, the
    others run by ``run(jobs, labels, progress, sink)`` and stored as they arrive (``encode(index, key,
    result)``: the record, with ``index``, ``outcome`` and ``key``).

    A damaged record is never used: it is reported, deleted, and its point runs again
    (:func:`discard_damaged`); so does a record that passes the store's checks but cannot be decoded (a
    crafted one). Removing a store the run created and left empty is its owner's part
    (:class:`~.cluster_study.ClusterStudy`).
    """
    path = store.path
    stored = store.records()
    discard_damaged(store, "point")
    out: dict[int, Any] = {}
    for r in stored:
        k = r["index"]
        if first <= k < len(jobs) and r["key"] == keys[k]:
            try:
                out[k] = decode(r)
            except (ValueError, TypeError, RecursionError):  # a crafted record: its point runs again
                print(f"kkv: {path.name}: point {k} cannot be read back; it runs again", file=sys.stderr)
    if out:
        print(f"kkv: {path.name}: {len(out)} of {len(jobs) - first} points resumed from the store", file=sys.stderr)
    for n_done, k in enumerate(sorted(out)):
        if progress is not None:
            progress(labels[k], n_done, len(jobs) - first, 1.0, 1.0)
    pending = [k for k in range(first, len(jobs)) if k not in out]
    resumed = len(out)

    def sink(i: int, result: Any) -> None:
        store.write([encode(pending[i], keys[pending[i]], result)])

    fresh = run([jobs[k] for k in pending], [labels[k] for k in pending], progress, sink)
    out.update(zip(pending, fresh))
    return [out[k] for k in range(first, len(jobs))], resumed
