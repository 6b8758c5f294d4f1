"""Benchmark: the 30 s paper scenario (condition C1) through the public API.

Prints the wall time, the number of right-hand-side evaluations and steps,
and the cost per RHS evaluation, all measured in this one run. It also times
the bare interconnect RHS against the bare block functions, as a ratio, so
the overhead of python-control's interconnect is visible (a compiled engine
follows in another issue and reuses the block functions).

Usage: ``python benchmarks/bench_paper_scenario.py [--t-final 30]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from kkv_analysis.blocks.controller import controller_law
from kkv_analysis.blocks.observer import observer_output, observer_update
from kkv_analysis.blocks.plant import plant_update
from kkv_analysis.blocks.reference import reference_output, reference_update
from kkv_analysis.closed_loop import build_closed_loop, initial_state
from kkv_analysis.simulation import simulate

from _common import c1_scenario  # benchmarks/_common.py (the script's own directory)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-final", type=float, default=30.0)
    ap.add_argument("--rhs-calls", type=int, default=5000)
    args = ap.parse_args()
    s = c1_scenario(args.t_final)

    t0 = time.perf_counter()
    loop = build_closed_loop(s)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = simulate(s, loop=loop, engine="interconnect")  # the reference model (the default runs compiled)
    wall = time.perf_counter() - t0
    print(f"scenario            : {s.name}, {s.t_final:g} s, solver {s.solver.method} rtol={s.solver.rtol:g}")
    print(f"outcome             : {res.outcome}")
    print(f"build closed loop   : {t_build * 1e3:.1f} ms")
    print(f"simulate wall time  : {wall:.3f} s")
    print(f"RHS evaluations     : {res.n_rhs}   steps: {res.n_steps}")
    print(f"wall per RHS        : {wall / max(res.n_rhs, 1) * 1e6:.1f} us (includes output sampling)")
    print(f"FIGURE interconnect path (the reference model), C1 {s.t_final:g} s {s.solver.method}: {wall:.2f} s "
          "(no target: the compiled engine's are in bench_engine.py)")

    # bare interconnect RHS vs the same maths called directly on the blocks
    x0 = initial_state(loop, s)
    sysm = loop.system
    sysm._update_params(loop.params_for(s))
    n = args.rhs_calls
    t0 = time.perf_counter()
    for _ in range(n):
        sysm._rhs(0.1, x0, np.zeros(0))
    t_ic = (time.perf_counter() - t0) / n
    sl = loop.block_slices

    def fused(t, x):
        xp, xo, xc, xr = x[sl["plant"]], x[sl["observer"]], x[sl["controller"]], x[sl["reference"]]
        omega = xp[3:6]
        u = xc[s.controller.slices["u"]]
        ref = reference_output(t, xr, s.reference)
        d_hat = observer_output(xo, omega, s.observer)
        law = controller_law(xc, np.concatenate([xp[0:3], omega, d_hat, ref]), s.controller, s.actuator)
        return np.concatenate([
            plant_update(t, xp, u, s.plant, s.actuator),
            observer_update(xo, omega, u, s.observer, s.actuator),
            law.dx,
            reference_update(t, xr, s.reference),
        ])

    np.testing.assert_allclose(fused(0.1, x0), sysm._rhs(0.1, x0, np.zeros(0)), rtol=1e-12, atol=1e-12)
    t0 = time.perf_counter()
    for _ in range(n):
        fused(0.1, x0)
    t_fused = (time.perf_counter() - t0) / n
    print(f"interconnect RHS    : {t_ic * 1e6:.1f} us/call")
    print(f"direct block calls  : {t_fused * 1e6:.1f} us/call")
    print(f"ratio interconnect/direct (same run): {t_ic / t_fused:.2f}x")


if __name__ == "__main__":
    main()
