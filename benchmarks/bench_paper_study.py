"""Benchmark: ``kkv run studies/paper_reproduction.toml`` end to end, warm, split into where the time goes.

Runs the study through :func:`kkv_analysis.studies.runner.run_study` (the code path of ``kkv run``: run,
render, JSON and signal CSVs) in this process after one warm-up run, and prints wall and CPU seconds of

* the imports the command needs (measured in a fresh interpreter: ``python -X importtime`` style, by a
  subprocess that only imports),
* the study's simulations (``run``),
* the figures (matplotlib, through :func:`kkv_analysis.report.figures.figures_svg`; CPU of the forked
  workers included) and the typst compile, each on its own,
* the whole ``run_study`` call.

The end-to-end figure (imports + ``run_study``) carries the issue's target of 3 s. The figures are also
drawn one after the other (``KKV_FIGURE_WORKERS=1``) in the same run, so the gain of drawing them in
parallel is a ratio measured side by side. Load averages are printed beside the figures (the machine is
shared).

Usage: ``python benchmarks/bench_paper_study.py [--quick] [--repeat 2]``
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import REPO  # benchmarks/_common.py (the script's own directory)


def _cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class _Clock:
    """Wall and CPU seconds (this process and its finished children) spent inside ``with``."""

    def __init__(self) -> None:
        self.wall = self.cpu = 0.0

    def __enter__(self):
        self._w, self._c = time.perf_counter(), _cpu()
        return self

    def __exit__(self, *exc) -> None:
        self.wall += time.perf_counter() - self._w
        self.cpu += _cpu() - self._c


def _import_seconds() -> float:
    code = ("import time; t = time.perf_counter(); import kkv_analysis.cli, kkv_analysis.studies.paper_reproduction, "
            "kkv_analysis.studies.paper_reproduction.report; print(time.perf_counter() - t)")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(out.stdout.strip())


def _load() -> str:
    return " / ".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the study's --quick version")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs after the warm-up (the best is shown)")
    args = ap.parse_args()

    import kkv_analysis.report.typst_doc as typst_doc
    from kkv_analysis.report import figures
    from kkv_analysis.studies import load_study
    from kkv_analysis.studies.runner import run_study

    study = REPO / "studies" / "paper_reproduction.toml"
    module, config, _ = load_study(study)
    clocks: dict[str, _Clock] = {}
    compile_pdf, draw = typst_doc.Document._compile, figures.figures_svg
    run = module.run

    def timed(name, fn):
        def wrapper(*a, **k):
            with clocks.setdefault(name, _Clock()):
                return fn(*a, **k)
        return wrapper

    typst_doc.Document._compile = timed("typst compile", compile_pdf)
    module.run = timed("simulations (run)", run)
    import kkv_analysis.studies.paper_reproduction.report as paper_report
    paper_report.figures_svg = timed("figures (matplotlib)", draw)

    best: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory(prefix="kkv-bench-paper-") as out:
        for k in range(args.repeat + 1):  # the first is the warm-up (numba cache load, font caches)
            clocks.clear()
            total = clocks.setdefault("run_study", _Clock())
            with total:
                run_study(module, config, study, Path(out), quick=args.quick)
            if k == 0:
                continue
            for name, c in clocks.items():
                if name not in best or c.wall < best[name][0]:
                    best[name] = (c.wall, c.cpu)
        os.environ["KKV_FIGURE_WORKERS"] = "1"  # the same run with the figures drawn one after the other
        clocks.clear()
        run_study(module, config, study, Path(out), quick=args.quick)
        serial = clocks["figures (matplotlib)"].wall
        del os.environ["KKV_FIGURE_WORKERS"]

    imports = _import_seconds()
    label = "quick" if args.quick else "full"
    print(f"load average {_load()} (1 / 5 / 15 min); {os.cpu_count()} CPUs")
    for name in ("simulations (run)", "figures (matplotlib)", "typst compile", "run_study"):
        wall, cpu = best.get(name, (float("nan"), float("nan")))
        print(f"FIGURE paper study ({label}) {name}: {wall:.2f} s wall, {cpu:.2f} s CPU")
    print(f"FIGURE paper study ({label}) imports in a fresh interpreter: {imports:.2f} s wall")
    print(f"FIGURE paper study ({label}) figures drawn one after the other: {serial:.2f} s wall, "
          f"{serial / best['figures (matplotlib)'][0]:.2f}x the parallel drawing")
    e2e = imports + best["run_study"][0]
    print(f"FIGURE paper study ({label}) end to end (imports + run_study), warm: {e2e:.2f} s "
          f"(target <= 3 s; load {_load()})")


if __name__ == "__main__":
    main()
