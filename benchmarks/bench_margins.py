"""Benchmark of the margins study: one operating point, a 50-point sweep, and the mu bound.

Run ``python benchmarks/bench_margins.py [--points 50]``. Every figure is
measured in this run on this machine; ratios compare runs made here, one
after the other (the machines are noisy: read the ratios, not the seconds).

1. One operating point with the settings of ``studies/margins.toml`` (241
   frequencies, skews 0, +1, -1): trim, linearisation, pole check and the
   whole margin set, with the time of each stage and of each part of the
   input and output stages (classical, uniform gain, multi-loop disk,
   loop-at-a-time disk, singular values), and its ratio to issue 17's target
   of 0.3 s.
2. A sweep of ``--points`` pitch values from 0 to 89 deg, in this process
   and on the study's local dask cluster of 2 worker processes
   (``[study].workers = 2``, the Monte Carlo study's cluster): seconds per
   point (cluster start included) and the speed-up.
3. The multi-loop mu upper bound of the 9-block input-output margin at the
   nominal point: BFGS D-scaling at every grid point (the reference the
   pruned bound must equal) against :func:`_mu_upper_grid` (Osborne bound
   everywhere, BFGS only where it can raise the sup): time ratio and the
   difference of the sup.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import REPO
from kkv_analysis.linear import margins as mg
from kkv_analysis.linear import mu
from kkv_analysis.linear.operating_point import analyse_operating_point
from kkv_analysis.studies import load_study
from kkv_analysis.studies.margins import study as study


#: issue 17's targets: one operating point, and the full margins study (122 points) on 2 cores
ONE_POINT_TARGET_S = 0.3
STUDY_POINTS = 122
STUDY_TARGET_S = 25.0


def one_point(cfg, repeats: int = 5) -> None:
    settings = cfg.settings(quick=False)
    analyse_operating_point(cfg.base, reference_deg=cfg.nominal_deg, settings=settings)  # warm caches and imports
    times, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        p = analyse_operating_point(cfg.base, reference_deg=cfg.nominal_deg, settings=settings)
        cpu.append(time.process_time() - c0)
        times.append((p.elapsed_s, p.timings_s, p.timings_parts_s))
    best = min(times, key=lambda t: t[0])
    print(f"one operating point ({settings.omega.size} frequencies, skews {settings.sigmas}): "
          f"{best[0]:.3f} s (best of {repeats}; CPU time of this process {min(cpu):.3f} s, best of {repeats}: "
          "on a loaded machine the wall time is the longer one)")
    print("  stages [ms]: " + ", ".join(f"{k} {1e3 * v:.0f}" for k, v in best[1].items()))
    for side, parts in best[2].items():
        print(f"  {side} [ms]: " + ", ".join(f"{k} {1e3 * v:.0f}" for k, v in parts.items()))
    print(f"FIGURE margins, one operating point with the study's settings: {best[0]:.3f} s (best of {repeats}); "
          f"target <= {ONE_POINT_TARGET_S:g} s: {best[0] / ONE_POINT_TARGET_S:.2f}x the target "
          f"({'met' if best[0] <= ONE_POINT_TARGET_S else 'not met'})")


def sweep(cfg, n: int) -> None:
    settings = cfg.settings(quick=False)
    jobs = [(cfg.base, (float(th), cfg.nominal_deg[1], cfg.nominal_deg[2]), settings)
            for th in np.linspace(0.0, 89.0, n)]
    labels = [f"pitch {j[1][0]:.1f}" for j in jobs]
    t0 = time.perf_counter()
    serial = study._analyse_all(jobs, labels, 1, None)
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    pooled = study._analyse_all(jobs, labels, 2, None)
    t_pool = time.perf_counter() - t0
    same = all(
        a.to_dict()["worst"] == b.to_dict()["worst"] for a, b in zip(serial, pooled)
    )
    print(f"{n}-point pitch sweep: in this process {t_serial:.1f} s ({t_serial / n:.3f} s/point); "
          f"local dask cluster of 2 workers {t_pool:.1f} s ({t_pool / n:.3f} s/point, incl. cluster start); "
          f"speed-up {t_serial / t_pool:.2f}x; same reduced margins: {same}")
    print(f"FIGURE margins study, {STUDY_POINTS} points on a local dask cluster of 2 workers, projected from this {n}-point sweep: "
          f"{t_pool / n * STUDY_POINTS:.1f} s (target <= {STUDY_TARGET_S:g} s)")


def mu_bound(cfg) -> None:
    settings = cfg.settings(quick=False)
    p = analyse_operating_point(cfg.base, reference_deg=cfg.nominal_deg, settings=settings)
    P, K = p.P, -p.K
    import control

    Si = control.feedback(control.ss([], [], [], np.eye(3)), K * P, sign=-1)
    So = control.feedback(control.ss([], [], [], np.eye(6)), P * K, sign=-1)
    KSo, SoP = control.feedback(K, P, sign=-1), control.feedback(P, K, sign=-1)
    w = mg.frequency_grid(settings.omega, Si, So)
    c = -0.5

    def resp(sys):
        return np.moveaxis(np.asarray(sys.horner(1j * w)), -1, 0)

    Mg = np.concatenate([
        np.concatenate([resp(Si) + c * np.eye(3), -resp(KSo)], axis=2),
        np.concatenate([resp(SoP), resp(So) + c * np.eye(6)], axis=2),
    ], axis=1)
    t0 = time.perf_counter()
    vals, _ = mu.mu_upper_grid(Mg)
    t_pruned = time.perf_counter() - t0
    t0 = time.perf_counter()
    full = []
    for Mk in Mg:
        start = mu.osborne_log_scaling(Mk[None])[0]
        cheap = float(min(mu.scaled_sigma(Mk[None], start[None])[0], np.linalg.norm(Mk, 2)))
        full.append(min(cheap, mu.mu_upper_scaled(Mk, start)[0]))
    t_full = time.perf_counter() - t0
    print(f"mu upper bound, 9 blocks, {w.size} frequencies: BFGS everywhere {t_full:.3f} s, pruned "
          f"{t_pruned:.3f} s, ratio {t_full / t_pruned:.1f}x; sup differs by "
          f"{abs(max(full) - vals.max()) / max(full):.1e} (relative)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=50, help="points of the pitch sweep (default 50)")
    args = parser.parse_args()
    _, cfg, _ = load_study(REPO / "studies" / "margins.toml")
    one_point(cfg)
    mu_bound(cfg)
    if args.points > 0:
        sweep(cfg, args.points)


if __name__ == "__main__":
    main()
