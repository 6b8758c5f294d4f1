"""Benchmark: compiled engine against the interconnect path on the 30 s paper scenario.

Runs condition C1 of ``studies/paper_reproduction.toml`` (30 s, RK45, rtol
1e-6, atol 1e-8) through the public ``simulate`` API with both engines in
one process and prints, measured in this run:

* the first compiled call (loads the on-disk numba cache, or compiles),
* the interconnect wall time (one run; it is the reference model),
* the compiled wall time (median of ``--repeat`` runs),
* their ratio, and the agreement of the two trajectories,
* the same for fixed-step RK4 (``--rk4-step``).

Usage: ``python benchmarks/bench_engine.py [--t-final 30] [--repeat 5]``
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from kkv_analysis.simulation import simulate

from _common import c1_scenario  # benchmarks/_common.py (the script's own directory)


def compare(label: str, s, repeat: int) -> None:
    t0 = time.perf_counter()
    ref = simulate(s, engine="interconnect")
    t_ref = time.perf_counter() - t0
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = simulate(s, engine="compiled")
        walls.append(time.perf_counter() - t0)
    t_c = statistics.median(walls)
    same_grid = ref.t.shape == res.t.shape and np.array_equal(ref.t, res.t)
    d_xi = float(np.max(np.abs(ref.signal("xi") - res.signal("xi")))) if same_grid else float("nan")
    d_x = float(np.max(np.abs(ref.states - res.states))) if same_grid else float("nan")
    print(f"[{label}]")
    print(f"  outcome                : interconnect {ref.outcome}; compiled {res.outcome}")
    print(f"  RHS evals / steps      : interconnect {ref.n_rhs} / {ref.n_steps}; compiled {res.n_rhs} / {res.n_steps}")
    print(f"  interconnect wall      : {t_ref:.3f} s")
    print(f"  compiled wall (median) : {t_c * 1e3:.1f} ms over {repeat} runs (min {min(walls) * 1e3:.1f} ms)")
    print(f"  speed-up               : {t_ref / t_c:.1f}x")
    print(f"  max |xi diff|          : {d_xi:.2e} rad; max |state diff| {d_x:.2e}")
    if res.n_rhs:
        target = "target <= 25 ms warm, 30 s C1" if label.startswith("RK45") else "target about <= 1 us"
        head = f"compiled {label}, {s.t_final:g} s"
        print(f"FIGURE {head}, wall (median): {t_c * 1e3:.1f} ms ({target}); per RHS evaluation "
              f"{t_c / res.n_rhs * 1e6:.2f} us; steps {res.n_steps} (interconnect {ref.n_steps})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-final", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rk4-step", type=float, default=1e-3)
    args = ap.parse_args()
    s = c1_scenario(args.t_final)
    t0 = time.perf_counter()
    simulate(dataclasses.replace(s, t_final=min(0.1, s.t_final)), engine="compiled")
    print(f"first compiled call (cache load or compile): {time.perf_counter() - t0:.2f} s")
    compare("RK45 adaptive", s, args.repeat)
    rk4 = dataclasses.replace(s, solver=dataclasses.replace(s.solver, method="RK4", fixed_step=args.rk4_step))
    compare(f"RK4 fixed step {args.rk4_step:g} s", rk4, args.repeat)


if __name__ == "__main__":
    main()
