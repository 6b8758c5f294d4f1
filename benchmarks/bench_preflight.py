"""Benchmark: what the pre-flight check of the first right-hand side costs a run.

``simulate`` evaluates the interconnect's right-hand side once at the initial
state before every run (:mod:`kkv_analysis.preflight`). This script times, in
one process, the compiled engine on condition C1 with and without that check
(median of ``--repeat`` runs each, over ``--t-final`` seconds; 30 s is the
paper's run, 0.5 s the Monte Carlo ``--quick`` one) and the check alone, and
prints the ratios.

Usage: ``python benchmarks/bench_preflight.py [--t-final 30] [--repeat 7]``
"""

from __future__ import annotations

import argparse
import statistics
import time

from kkv_analysis import simulation
from kkv_analysis.closed_loop import initial_state
from kkv_analysis.engine.driver import loop_for
from kkv_analysis.preflight import first_step_check

from _common import c1_scenario  # benchmarks/_common.py (the script's own directory)


def median_wall(fn, repeat: int) -> float:
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    s = c1_scenario(args.t_final)
    simulation.simulate(s, engine="compiled")  # warm: numba cache, loop
    real = simulation.first_step_check
    walls: dict[bool, list[float]] = {True: [], False: []}
    try:
        for _ in range(args.repeat):  # interleaved, so that the load of a shared machine hits both alike
            for checked in (True, False):
                simulation.first_step_check = real if checked else (lambda *a: None)
                walls[checked].append(median_wall(lambda: simulation.simulate(s, engine="compiled"), 1))
    finally:
        simulation.first_step_check = real
    with_check, without = statistics.median(walls[True]), statistics.median(walls[False])
    loop = loop_for(s)
    x0 = initial_state(loop, s)
    check = median_wall(lambda: (initial_state(loop, s), first_step_check(s, loop, x0)), args.repeat * 10)
    print(f"compiled run of {args.t_final:g} s, median of {args.repeat} interleaved runs each:")
    print(f"  with the pre-flight check    {with_check * 1e3:9.2f} ms")
    print(f"  without it                   {without * 1e3:9.2f} ms")
    print(f"  the check alone (with x0)    {check * 1e3:9.3f} ms")
    print(f"  ratio with / without         {with_check / without:9.3f}")
    print(f"  check / run without it       {check / without:9.4f}")
    print(f"FIGURE pre-flight check, share of a compiled {args.t_final:g} s run: {check / without:.4f} "
          "(no issue-17 target)")


if __name__ == "__main__":
    main()
