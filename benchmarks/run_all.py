"""Run every benchmark of ``benchmarks/`` in turn and print each figure with its target (issue 17).

Each script runs in its own process, one after the other (they would
otherwise compete for the machine's two cores), with its own output shown
as it comes. Every script prints its figures as lines ``FIGURE <what>:
<value> (<target>)``; they are collected, in the order measured, into the
summary at the end -- every figure measured in this run. ``mutation.py``
(mutation testing, not a benchmark) is not run.

Usage::

    python benchmarks/run_all.py                     # everything, default sizes
    python benchmarks/run_all.py --only margins      # scripts whose name contains "margins"
    python benchmarks/run_all.py --quick             # smaller sizes (a figure of a smaller run says so)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SKIP = {"mutation.py", "run_all.py", "_common.py"}

#: Arguments of each script in this run (full / --quick). Monte Carlo measures simulations alone and the
#: per-sample margin analyses alone (two figures: issue 17 sets the simulations' target).
ARGS = {
    "bench_margins.py": (["--points", "50"], ["--points", "4"]),
    "bench_monte_carlo.py": ([], ["--quick"]),
    # --quick: a 5 s horizon (the interconnect's RK4 reference alone takes minutes at 30 s on a loaded machine)
    "bench_engine.py": (["--repeat", "5"], ["--repeat", "2", "--t-final", "5"]),
    "bench_preflight.py": (["--repeat", "15"], ["--repeat", "3"]),
    "bench_paper_scenario.py": ([], ["--t-final", "10", "--rhs-calls", "1000"]),
    "bench_proof_audit.py": ([], []),
    "fused_yardstick.py": (["--repeat", "5"], ["--repeat", "2"]),
}


def scripts(only: str | None) -> list[Path]:
    found = sorted(p for p in HERE.glob("*.py") if p.name not in SKIP)
    return [p for p in found if only is None or only in p.name]


def run(script: Path, args: list[str]) -> tuple[int, list[str], float]:
    """Run one script, echo its output, return (exit code, its FIGURE lines, wall time)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE.parent), env.get("PYTHONPATH", "")) if p)
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, str(script), *args], cwd=HERE, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)
    figures = []
    assert proc.stdout is not None
    for line in proc.stdout:
        print("  " + line, end="", flush=True)
        if line.startswith("FIGURE "):
            figures.append(line[len("FIGURE "):].rstrip())
    return proc.wait(), figures, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="run only the scripts whose file name contains this")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (fewer points, samples and repeats)")
    args = ap.parse_args()
    summary: list[tuple[str, str]] = []
    failed: list[str] = []
    for script in scripts(args.only):
        extra = ARGS.get(script.name, ([], []))[1 if args.quick else 0]
        print(f"== {script.name} {' '.join(extra)}", flush=True)
        code, figures, wall = run(script, extra)
        print(f"== {script.name}: exit {code}, {wall:.1f} s", flush=True)
        if code != 0:
            failed.append(script.name)
        if not figures:
            summary.append((script.name, "no FIGURE line printed" + (f" (exit {code})" if code else "")))
        summary.extend((script.name, f) for f in figures)
    print("\nFigures of this run (each with its issue-17 target):")
    width = max((len(n) for n, _ in summary), default=0)
    for name, fig in summary:
        print(f"  {name:<{width}}  {fig}")
    if failed:
        print(f"failed: {', '.join(failed)}")
        raise SystemExit(1)


if __name__ == "__main__":
    main()
