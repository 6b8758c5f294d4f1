"""Benchmark of the robust-stability study (issue 29): the nominal point's analysis, and the whole study.

Run ``python benchmarks/bench_robust_stability.py [--skip-study]``. Every figure is measured in this run on
this machine, and each is printed as a ratio to a yardstick timed in the same run (the machines are noisy
and shared: read the ratios): the margins study's whole analysis of the same nominal operating point
(:func:`kkv_analysis.linear.operating_point.analyse_operating_point` with ``studies/margins.toml``'s
settings), a workload of the same kind (trim, linearise, mu bounds on a frequency grid).

1. The nominal point of ``studies/robust_stability.toml`` in this process, by stage: the parametric family
   (trim and linearisation of every member it needs), the proven lower bound of the whole box's LFT and of
   the exact sub-box's, the destabilising-member search on the nonlinear loop, the worst-case disk margins;
   against issue 29's target of 10 s on one core. And the gap upper / lower - 1 there (target 5 %), for the
   whole box and for the exact sub-box (the trim-coupled parameters at nominal).
2. With ``--pieces K``: the whole box at the nominal point scaled by ``K``, proven piece by piece
   (:mod:`kkv_analysis.linear.robust_pieces`), or not within ``--max-pieces`` certificates.
3. The whole study (``run``, not --quick) on its local dask cluster of ``[study].workers`` = 2 processes,
   cluster start included, against the target of 2 min.
"""

from __future__ import annotations

import argparse
import math
import resource
import tempfile
import time

from _common import REPO
from kkv_analysis.linear.kkv_members import destabilising_member
from kkv_analysis.linear.kkv_uncertain import closed_loop_family, parametric_model, whole_box_family
from kkv_analysis.linear.operating_point import analyse_operating_point
from kkv_analysis.studies import load_study
from kkv_analysis.studies.robust_stability.study import PointOptions, analyse_point, bounded_robust_stability

#: issue 29's targets
NOMINAL_TARGET_S = 10.0
STUDY_TARGET_S = 120.0
GAP_TARGET = 0.05


def yardstick(repeats: int = 3) -> float:
    """Best wall time of the margins study's analysis of its nominal point [s]."""
    _, mcfg, _ = load_study(REPO / "studies" / "margins.toml")
    settings = mcfg.settings(quick=False)
    analyse_operating_point(mcfg.base, reference_deg=mcfg.nominal_deg, settings=settings)  # warm imports, caches
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        analyse_operating_point(mcfg.base, reference_deg=mcfg.nominal_deg, settings=settings)
        best = min(best, time.perf_counter() - t0)
    return best


def nominal_stages(cfg) -> dict[str, float]:
    """The nominal point's stages, one after the other, each timed [s]."""
    s = cfg.settings
    opts = PointOptions.of(s, quick=False)
    ref = cfg.points[0][1]
    out: dict[str, float] = {}
    t0 = time.perf_counter()
    model = parametric_model(cfg.base, cfg.parameters, reference_deg=ref, disturbance=opts.disturbance,
                             vertices=opts.vertices, interior=opts.interior, seed=opts.seed)
    out["family (members trimmed and linearised)"] = time.perf_counter() - t0
    for coupled, name in ((True, "lower bound, whole box (input-scaled family)"), (False, "lower bound, exact sub-box")):
        usys, _ = whole_box_family(model) if coupled else closed_loop_family(model, coupled=False)
        t0 = time.perf_counter()
        b = bounded_robust_stability(usys, "box" if coupled else "exact", "", opts.lmi_time_limit_s, "nominal")
        out[name] = time.perf_counter() - t0
        print(f"  {name}: lower {b.lower:.4g}, status {b.status}" + (f" ({b.error})" if b.error else ""))
    t0 = time.perf_counter()
    destabilising_member(model, cfg.base, max_scale=opts.max_scale, iterations=opts.iterations,
                         bisections=opts.bisections)
    out["destabilising-member search"] = time.perf_counter() - t0
    return out


def pieces_stage(cfg, target: float, max_pieces: int) -> None:
    """The whole box at the nominal point scaled by ``target``, proven piece by piece (or not within
    ``max_pieces`` certificates), with its CPU time."""
    import numpy as np

    from kkv_analysis.linear.kkv_uncertain import _whole_box_terms
    from kkv_analysis.linear.robust_pieces import pieces_bound

    opts = PointOptions.of(cfg.settings, quick=False)
    model = parametric_model(cfg.base, cfg.parameters, reference_deg=cfg.points[0][1], disturbance=opts.disturbance,
                             vertices=opts.vertices, interior=opts.interior, seed=opts.seed)
    mats, params, *_ = _whole_box_terms(model)
    _, info = whole_box_family(model)
    ix = np.ix_(info["keep"], info["keep"])
    c0, t0 = time.process_time(), time.perf_counter()
    r = pieces_bound(model.A0[ix], {k: M[ix] for k, M in mats.items()}, params, target,
                     remainder=info["remainder"][ix] * target, max_pieces=max_pieces, time_limit_s=3600.0,
                     split=[k for k in mats if k.startswith("1/plant.inertia_scale")])
    print(f"FIGURE whole box scaled by {target:g} at the nominal point, piece by piece: "
          f"{'proven' if r.proven else 'not proven'} ({r.certified} pieces proven of {r.certificates} certificates; "
          f"splits {r.splits}; {r.reason or 'every piece proven'}): {time.perf_counter() - t0:.1f} s wall, "
          f"{time.process_time() - c0:.1f} s CPU")


def _children_cpu() -> float:
    """User + system CPU seconds of this process's finished children (the time-limited analyses run in one)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-study", action="store_true", help="time the nominal point only")
    ap.add_argument("--pieces", type=float, default=None, metavar="K",
                    help="also try to prove the whole box scaled by K at the nominal point piece by piece "
                         "(kkv_analysis.linear.robust_pieces, at most --max-pieces certificates)")
    ap.add_argument("--max-pieces", type=int, default=24)
    args = ap.parse_args()
    _, cfg, _ = load_study(REPO / "studies" / "robust_stability.toml")
    y = yardstick()
    print(f"yardstick (the margins study's nominal operating point): {y:.3f} s")
    stages = nominal_stages(cfg)
    for k, v in stages.items():
        print(f"  {k}: {v:.2f} s ({v / y:.1f}x the yardstick)")
    opts = PointOptions.of(cfg.settings, quick=False)
    job = (cfg.base, cfg.parameters, "nominal", cfg.points[0][1], opts)
    c0, k0, t0 = time.process_time(), _children_cpu(), time.perf_counter()
    point = analyse_point(job)
    wall, cpu, kids = time.perf_counter() - t0, time.process_time() - c0, _children_cpu() - k0
    print(f"FIGURE nominal point (analyse_point, every stage and the disk margins): {wall:.2f} s wall, {cpu:.2f} s "
          f"CPU of this process + {kids:.2f} s CPU of its time-limited children (the LMI routes) = "
          f"{wall / y:.1f}x the yardstick; target {NOMINAL_TARGET_S:g} s: {wall / NOMINAL_TARGET_S:.2f}x the target")
    print(f"FIGURE gap at the nominal point: lower {point.lower:.4g}, upper {point.upper:.4g}, gap "
          f"{100 * point.gap:.3g} % (target {100 * GAP_TARGET:g} %)")
    ex = point.exact
    if ex is not None and ex.lower > 0:
        print(f"FIGURE gap of the exact sub-box at the nominal point: lower {ex.lower:.4g} (quadratic certificate), "
              f"upper {ex.upper:.4g} (its LFT member), gap {100 * (ex.upper / ex.lower - 1):.3g} % "
              f"(target {100 * GAP_TARGET:g} %)")
    if args.pieces is not None:
        pieces_stage(cfg, args.pieces, args.max_pieces)
    if args.skip_study:
        return
    module, cfg2, _ = load_study(REPO / "studies" / "robust_stability.toml")
    with tempfile.TemporaryDirectory() as tmp:
        c0, k0, t0 = time.process_time(), _children_cpu(), time.perf_counter()
        res = module.run(cfg2, quick=False, output_dir=tmp)
        wall, cpu, kids = time.perf_counter() - t0, time.process_time() - c0, _children_cpu() - k0
    print(f"FIGURE study ({1 + len(res.points)} points, local cluster of {cfg2.settings.workers} workers, start "
          f"included): {wall:.1f} s = {wall / y:.0f}x the yardstick; target {STUDY_TARGET_S:g} s: "
          f"{wall / STUDY_TARGET_S:.2f}x the target ({cpu:.1f} s CPU of this process, {kids:.1f} s of finished "
          "children; the dask workers' own CPU is not counted)")
    for p in res.all_points():
        print(f"  {p.label}: lower {p.lower:.4g} ({p.grades.get('lower', '')}), upper {p.upper:.4g}, "
              f"exact sub-box lower {p.exact.lower if p.exact else math.nan:.4g}")


if __name__ == "__main__":
    main()
