"""Benchmark: Monte Carlo throughput on a local dask cluster (samples per second).

Runs N samples of ``studies/monte_carlo.toml`` (its distributions and base
scenario, with the horizon, engine, workers and chunk size given here) on a
LocalCluster exactly as the study does -- chunked tasks, results committed to
an SQLite store as they arrive -- and prints, all measured in this one run:

* cluster start-up and warm-up (every worker imports the package and runs one
  0.05 s sample, which compiles the engine for ``--engine compiled``);
* throughput of the N samples: N / wall time from the first submit to the
  last stored record;
* mean wall time of one sample inside its worker, and the parallel
  efficiency (sum of sample times / (wall time x workers)).

Target (issue 6): >= 20 full 30 s runs per second on a 2-core machine with
the compiled engine.

With ``--scaling`` it runs the same samples on 1 worker and then on ``--workers`` workers, simulations
only (per-sample margins off), and prints both throughputs and their ratio, measured in the one run.

Usage::

    python benchmarks/bench_monte_carlo.py --samples 40 --engine compiled
    python benchmarks/bench_monte_carlo.py --samples 8 --engine interconnect
    python benchmarks/bench_monte_carlo.py --samples 60 --scaling
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

from kkv_analysis.montecarlo.runner import dask_client, run_pending
from kkv_analysis.montecarlo.store import SampleStore
from kkv_analysis.montecarlo.task import run_sample
from kkv_analysis.simulation import ENGINES
from kkv_analysis.studies import load_study
from kkv_analysis.studies.monte_carlo import sample_task

REPO = Path(__file__).resolve().parents[1]


def _warm_up(task):
    """Run on every worker: import, build, (compile) with one very short sample."""
    short = dataclasses.replace(task, base=dataclasses.replace(task.base, t_final=0.05))
    return run_sample(short, 0)["outcome"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=40, help="number of samples N (default 40)")
    ap.add_argument("--engine", choices=ENGINES, default="compiled", help="simulation engine (default compiled)")
    ap.add_argument("--t-final", type=float, default=30.0, help="horizon of each sample [s] (default 30)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster workers, 1 thread each (default 2)")
    ap.add_argument("--chunk-size", type=int, default=10, help="samples per dask task (default 10)")
    ap.add_argument("--study", default=str(REPO / "studies" / "monte_carlo.toml"))
    ap.add_argument("--scaling", action="store_true", help="1 worker, then --workers workers (simulations only)")
    args = ap.parse_args()

    _module, config, _raw = load_study(args.study)
    config = dataclasses.replace(config, settings=dataclasses.replace(config.settings, engine=args.engine))
    task = sample_task(config)
    task = dataclasses.replace(task, base=dataclasses.replace(task.base, t_final=args.t_final))

    if args.scaling:
        task = dataclasses.replace(task, margins=None)  # simulations only
        one = measure(task, 1, args.samples, args.chunk_size)
        many = measure(task, args.workers, args.samples, args.chunk_size)
        print(f"engine              : {args.engine}; {args.samples} samples of {args.t_final:g} s, simulations only")
        print(f"1 worker            : {one['rate']:.2f} samples/s ({one['elapsed']:.2f} s)")
        print(f"{args.workers} workers           : {many['rate']:.2f} samples/s ({many['elapsed']:.2f} s)")
        print(f"speed-up            : {many['rate'] / one['rate']:.2f}x on {args.workers} workers "
              "(measured in this one run)")
        print(f"FIGURE Monte Carlo, simulations alone, {args.workers} workers: {many['rate']:.2f} runs/s "
              f"(target >= 80 runs/s, {args.t_final:g} s runs)")
        return
    r = measure(task, args.workers, args.samples, args.chunk_size)
    walls, stats, records = r["walls"], r["stats"], r["records"]
    outcomes = Counter(rec["outcome"] for rec in records)
    rate = r["rate"]
    print(f"engine              : {args.engine}")
    print(f"samples             : {len(records)} of {args.samples}, horizon {args.t_final:g} s, chunk {args.chunk_size}")
    print(f"outcomes            : {dict(outcomes)}")
    print(f"cluster             : LocalCluster {args.workers} workers x 1 thread (processes); start {r['start']:.2f} s")
    print(f"warm-up             : {r['warm_s']:.2f} s ({', '.join(sorted(set(r['warm'].values())))} on {len(r['warm'])} workers)")
    print(f"wall time           : {stats.elapsed_s:.2f} s for {len(records)} samples")
    print(f"throughput          : {rate:.2f} samples/s  (target with the compiled engine, 30 s runs: >= 20)")
    print(f"per-sample wall     : mean {walls.mean():.3f} s, min {walls.min():.3f} s, max {walls.max():.3f} s (inside the worker)")
    print(f"parallel efficiency : {walls.sum() / (stats.elapsed_s * args.workers):.2f} (sum of sample times / (wall x workers))")
    print(f"FIGURE Monte Carlo, simulations and per-sample margins together, {args.workers} workers: {rate:.2f} "
          "samples/s (no target: issue 17's >= 80 runs/s is for simulations alone, see --scaling)")


def measure(task, workers: int, samples: int, chunk_size: int) -> dict:
    """Run ``samples`` samples on a fresh LocalCluster of ``workers`` workers; the timings and the records."""
    t0 = time.perf_counter()
    with dask_client(workers=workers) as client:
        t_start = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = client.run(_warm_up, task)
        t_warm = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp, SampleStore(Path(tmp) / "bench.sqlite", "bench") as store:
            stats = run_pending(client, task, range(samples), store, chunk_size=chunk_size, retries=0)
            records = store.records()
    if stats.lost:
        print(f"lost chunks: {stats.lost}", file=sys.stderr)
    walls = np.array([rec["wall_s"] for rec in records])
    return {"start": t_start, "warm": warm, "warm_s": t_warm, "stats": stats, "records": records, "walls": walls,
            "rate": len(records) / stats.elapsed_s, "elapsed": stats.elapsed_s}

if __name__ == "__main__":
    main()
