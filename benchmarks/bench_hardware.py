"""Benchmark: what the hardware options cost on the compiled engine (C1 of the paper study).

Runs condition C1 of ``studies/paper_reproduction.toml`` through ``simulate(..., engine="compiled")`` with the
options off, with a transport delay on the control input (``hardware.input_delay_s``; the adaptive step is then
limited to the delay, so a short delay costs steps) and with a torque limit that binds
(``hardware.torque_limit_nm``: half the free run's peak torque per axis) and with a sampled controller
(``hardware.sample_period_s``: every sample instant restarts the integrator), and prints, measured in this run, the
median wall time of each, its steps and its ratio to the run without options.

Usage: ``python benchmarks/bench_hardware.py [--t-final 30] [--repeat 5] [--delay 0.005] [--period 0.005]``
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from kkv_analysis.blocks.actuator import actuator_map
from kkv_analysis.blocks.hardware import HardwareParams
from kkv_analysis.simulation import simulate

from _common import c1_scenario  # benchmarks/_common.py (the script's own directory)


def timed(s, repeat: int):
    simulate(s, engine="compiled")  # cache load or compile, not timed
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = simulate(s, engine="compiled")
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-final", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--delay", type=float, default=0.005, help="input delay [s]")
    ap.add_argument("--period", type=float, default=0.005, help="sample period of the controller [s]")
    args = ap.parse_args()
    base = c1_scenario(args.t_final)
    t_off, free = timed(base, args.repeat)
    u = free.outputs[:, [free.output_names.index(f"u[{i}]") for i in range(3)]]
    limit = 0.5 * np.max(np.abs(actuator_map(u, base.actuator) * base.plant.arrays.J), axis=0)
    cases = [("options off", base, t_off, free)]
    for label, hw in ((f"input delay {1e3 * args.delay:g} ms", HardwareParams(input_delay_s=args.delay)),
                      ("torque limit (half the peak)", HardwareParams(torque_limit_nm=tuple(float(v) for v in limit))),
                      (f"sampled controller {1e3 * args.period:g} ms", HardwareParams(sample_period_s=args.period))):
        s = dataclasses.replace(base, hardware=hw)
        wall, r = timed(s, args.repeat)
        cases.append((label, s, wall, r))
    for label, _, wall, r in cases:
        outcome = "completed" if r.diagnosis is None else r.diagnosis.code
        print(f"  {label:30s}: {1e3 * wall:8.1f} ms median of {args.repeat}, {r.n_steps} steps, {outcome}, "
              f"{wall / t_off:.2f}x the run without options")
    print(f"FIGURE compiled C1 {args.t_final:g} s: input delay {1e3 * args.delay:g} ms costs "
          f"{cases[1][2] / t_off:.2f}x, torque limit {cases[2][2] / t_off:.2f}x, sampled controller "
          f"{1e3 * args.period:g} ms {cases[3][2] / t_off:.2f}x (options off {1e3 * t_off:.1f} ms)")


if __name__ == "__main__":
    main()
