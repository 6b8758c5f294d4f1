"""Benchmark: Monte Carlo on a local dask cluster -- simulation throughput and margin throughput, apart.

Runs samples of ``studies/monte_carlo.toml`` (its distributions, base
scenario and per-sample margin plan, with the horizon, engine, workers and
chunk size given here) on one LocalCluster exactly as the study does --
chunked tasks, results committed to an SQLite store as they arrive -- and
measures, in this one run, the two kinds of work apart (a study that
analyses every 10th sample mixes them, and a mixed rate measures neither):

* **simulation throughput** [runs/s]: ``--samples`` samples with the margins
  off, N / wall time from the first submit to the last stored record;
  issue 17's target: >= 80 full 30 s runs/s on 2 workers (compiled engine);
* **margin throughput** [analyses/s]: the per-sample margin analyses of
  ``--margin-samples`` samples selected by the study's plan (indices
  0, every, 2 every, ...), alone on the same cluster, one analysis per task
  (0.5-1 s each: the scheduler's overhead is negligible, and both workers
  get some); issue 17's target is one operating point in <= 0.3 s (stated
  for the margins study's settings), i.e. >= workers / 0.3 s analyses/s;
* the cluster start-up and warm-up (every worker imports the package and runs
  one 0.05 s sample with its margins, which compiles or loads the engine),
  the mean wall time of one item inside its worker and the parallel
  efficiency (sum of item times / (wall time x workers)).

With ``--together`` it also runs the samples the way the study does (each
selected sample's margins in its task) and prints that mixed rate, labelled
as such. With ``--scaling`` it runs the simulations on 1 worker and then on
``--workers`` workers and prints both throughputs and their ratio.

Usage::

    python benchmarks/bench_monte_carlo.py                   # 80 runs + 10 analyses on 2 workers
    python benchmarks/bench_monte_carlo.py --quick           # 20 runs + 4 analyses
    python benchmarks/bench_monte_carlo.py --samples 8 --engine interconnect
    python benchmarks/bench_monte_carlo.py --scaling --together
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

from kkv_analysis.montecarlo.margins import sample_margins
from kkv_analysis.montecarlo.runner import chunked, dask_client, run_pending
from kkv_analysis.montecarlo.sampling import sample_values, scenario_for_sample
from kkv_analysis.montecarlo.store import SampleStore
from kkv_analysis.montecarlo.task import _loop_for, run_sample
from kkv_analysis.simulation import ENGINES
from kkv_analysis.studies import load_study
from kkv_analysis.studies.monte_carlo.study import sample_task

REPO = Path(__file__).resolve().parents[1]
#: issue 17: one operating point's margins with the study's settings in at most this long [s]
MARGIN_POINT_TARGET_S = 0.3
SIMULATION_TARGET = 80.0  # runs/s on 2 workers, 30 s runs, simulations alone (issue 17)


def _warm_up(task):
    """Run on every worker: import, build, (compile) with one very short sample and its margins."""
    short = dataclasses.replace(task, base=dataclasses.replace(task.base, t_final=0.05))
    return run_sample(short, 0)["outcome"]


def margins_chunk(task, indices: list[int]) -> list[dict]:
    """The per-sample margin analyses alone (no simulation): the sample's scenario, then its margin entry."""
    out = []
    for index in indices:
        t0 = time.perf_counter()
        values = sample_values(task.distributions, task.seed, index)
        scenario = scenario_for_sample(task.base.to_dict(), values, index)
        entry = sample_margins(scenario, task.margins, loop_for=_loop_for)
        out.append({"index": index, "status": entry["status"], "wall_s": time.perf_counter() - t0})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=None, help="simulations timed (default 80; --quick 20)")
    ap.add_argument("--margin-samples", type=int, default=None,
                    help="margin analyses timed (default 10; --quick 4)")
    ap.add_argument("--quick", action="store_true", help="fewer samples and analyses (a short check)")
    ap.add_argument("--engine", choices=ENGINES, default="compiled", help="simulation engine (default compiled)")
    ap.add_argument("--t-final", type=float, default=30.0, help="horizon of each sample [s] (default 30)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster workers, 1 thread each (default 2)")
    ap.add_argument("--chunk-size", type=int, default=10, help="samples per dask task (default 10)")
    ap.add_argument("--study", default=str(REPO / "studies" / "monte_carlo.toml"))
    ap.add_argument("--together", action="store_true",
                    help="also the study's mix: simulations with every selected sample's margins in its task")
    ap.add_argument("--scaling", action="store_true", help="also the simulations on 1 worker (speed-up)")
    args = ap.parse_args()
    samples = args.samples if args.samples is not None else (20 if args.quick else 80)
    n_margins = args.margin_samples if args.margin_samples is not None else (4 if args.quick else 10)
    for name, value in (("--samples", samples), ("--margin-samples", n_margins), ("--workers", args.workers),
                        ("--chunk-size", args.chunk_size)):
        if value < (0 if name == "--margin-samples" else 1):
            ap.error(f"{name} must be >= {0 if name == '--margin-samples' else 1}; got {value}")

    _module, config, _raw = load_study(args.study)
    config = dataclasses.replace(config, settings=dataclasses.replace(config.settings, engine=args.engine))
    task = sample_task(config)
    task = dataclasses.replace(task, base=dataclasses.replace(task.base, t_final=args.t_final))
    sims_only = dataclasses.replace(task, margins=None)
    if n_margins and task.margins is None:
        print("the study's margins are disabled: no margin throughput", file=sys.stderr)
        n_margins = 0

    t0 = time.perf_counter()
    with dask_client(workers=args.workers) as client:
        t_start = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = client.run(_warm_up, task)
        t_warm = time.perf_counter() - t0
        print(f"engine              : {args.engine}; horizon {args.t_final:g} s; chunk {args.chunk_size}")
        print(f"cluster             : LocalCluster {args.workers} workers x 1 thread (processes); "
              f"start {t_start:.2f} s")
        print(f"warm-up             : {t_warm:.2f} s ({', '.join(sorted(set(warm.values())))} on {len(warm)} workers)")

        sim = measure(client, sims_only, samples, args.chunk_size)
        outcomes = Counter(rec["outcome"] for rec in sim["records"])
        print(f"simulations alone   : {len(sim['records'])} of {samples} runs, outcomes {dict(outcomes)}")
        print(f"  wall time         : {sim['elapsed']:.2f} s; per run in its worker: mean {sim['walls'].mean():.3f} s, "
              f"max {sim['walls'].max():.3f} s")
        print(f"  parallel eff.     : {sim['walls'].sum() / (sim['elapsed'] * args.workers):.2f} "
              "(sum of run times / (wall x workers))")
        print(f"FIGURE Monte Carlo simulation throughput (simulations alone, {args.workers} workers, "
              f"{args.t_final:g} s runs, {args.engine}): {sim['rate']:.2f} runs/s "
              f"(target >= {SIMULATION_TARGET:g} runs/s on 2 workers)")

        if n_margins:
            mar = measure_margins(client, task, n_margins)
            statuses = Counter(r["status"] for r in mar["records"])
            target = args.workers / MARGIN_POINT_TARGET_S
            print(f"margins alone       : {len(mar['records'])} analyses (samples {mar['indices'][0]}, "
                  f"{mar['indices'][1] if len(mar['indices']) > 1 else ''}...; every {task.margins.every}), "
                  f"statuses {dict(statuses)}")
            print(f"  wall time         : {mar['elapsed']:.2f} s; per analysis in its worker: mean "
                  f"{mar['walls'].mean():.3f} s, max {mar['walls'].max():.3f} s")
            print(f"FIGURE Monte Carlo margin throughput (per-sample margin analyses alone, {args.workers} workers): "
                  f"{mar['rate']:.2f} analyses/s, {mar['walls'].mean():.3f} s each in its worker "
                  f"(target >= {target:.1f} analyses/s: <= {MARGIN_POINT_TARGET_S:g} s per operating point)")

        if args.together:
            mix = measure(client, task, samples, args.chunk_size)
            analysed = sum(1 for r in mix["records"] if r.get("margins"))
            print(f"FIGURE Monte Carlo, the study's mix (simulations with {analysed} margin analyses in their tasks, "
                  f"{args.workers} workers): {mix['rate']:.2f} samples/s (no target: a mix of the two figures above)")

    if args.scaling:
        with dask_client(workers=1) as client:
            client.run(_warm_up, sims_only)
            one = measure(client, sims_only, samples, args.chunk_size)
        print(f"1 worker            : {one['rate']:.2f} runs/s ({one['elapsed']:.2f} s), simulations alone")
        print(f"{args.workers} workers           : {sim['rate']:.2f} runs/s ({sim['elapsed']:.2f} s)")
        print(f"FIGURE Monte Carlo simulation speed-up, {args.workers} workers over 1: {sim['rate'] / one['rate']:.2f}x "
              f"(ideal {args.workers}x)")


def measure(client, task, samples: int, chunk_size: int) -> dict:
    """Run ``samples`` samples of ``task`` on ``client`` as the study does (store included); timings, records."""
    with tempfile.TemporaryDirectory() as tmp, SampleStore(Path(tmp) / "bench.sqlite", "bench") as store:
        stats = run_pending(client, task, range(samples), store, chunk_size=chunk_size, retries=0)
        records = store.records()
    if stats.lost:
        print(f"lost chunks: {stats.lost}", file=sys.stderr)
    walls = np.array([rec["wall_s"] for rec in records])
    return {"stats": stats, "records": records, "walls": walls, "rate": len(records) / stats.elapsed_s,
            "elapsed": stats.elapsed_s}


def measure_margins(client, task, n: int) -> dict:
    """The margin analyses of the first ``n`` samples the plan selects, alone, one per task."""
    from distributed import wait

    indices = [k * task.margins.every for k in range(n)]
    t0 = time.perf_counter()
    futures = [client.submit(margins_chunk, task, chunk, pure=False) for chunk in chunked(indices, 1)]
    wait(futures)
    records = [r for f in futures for r in f.result()]
    elapsed = time.perf_counter() - t0
    walls = np.array([r["wall_s"] for r in records])
    return {"indices": indices, "records": records, "walls": walls, "rate": len(records) / elapsed,
            "elapsed": elapsed}


if __name__ == "__main__":
    main()
