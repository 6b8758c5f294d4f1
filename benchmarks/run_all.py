"""Run every benchmark of ``benchmarks/`` in turn and print each figure with its target (issue 17).

Each script runs in its own process, one after the other (they would
otherwise compete for the machine's two cores), with its own output shown
as it comes. Every script prints its figures as lines ``FIGURE <what>:
<value> (<target>)``; they are collected, in the order measured, into the
summary at the end -- every figure measured in this run -- and written to
``benchmarks/RESULTS.md`` (``--results`` another file), with the machine's
load average at the start and the end of the run beside them: measured
figures live there, not in docstrings. ``mutation.py`` (mutation testing,
not a benchmark) is not run.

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
    "bench_frequency_estimate.py": ([], ["--quick"]),
    "bench_monte_carlo.py": ([], ["--quick"]),
    # --quick: a 5 s horizon (the interconnect's RK4 reference alone takes minutes at 30 s on a loaded machine)
    "bench_engine.py": (["--repeat", "5"], ["--repeat", "2", "--t-final", "5"]),
    "bench_preflight.py": (["--repeat", "15"], ["--repeat", "3"]),
    "bench_paper_scenario.py": ([], ["--t-final", "10", "--rhs-calls", "1000"]),
    "bench_proof_audit.py": ([], []),
    "bench_paper_study.py": ([], ["--quick", "--repeat", "1"]),
    "fused_yardstick.py": (["--repeat", "5"], ["--repeat", "2"]),
    "bench_hardware.py": (["--repeat", "5"], ["--repeat", "2", "--t-final", "5"]),
    # --quick: the first run alone (every specialisation on an empty cache takes minutes on a loaded machine)
    "bench_first_compile.py": ([], ["--first-run-only"]),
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


def _load() -> str:
    """The 1-, 5- and 15-minute load averages (the machine is shared: a figure is read beside them)."""
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on Linux
        return "unknown"


def write_results(path: Path, summary: list[tuple[str, str]], failed: list[str], *, quick: bool,
                  started: str, load_start: str, load_end: str, wall_s: float) -> None:
    """Write the figures of this run as a markdown table (one row per FIGURE line, in the order measured)."""
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True,
                            text=True).stdout.strip() or "unknown"
    lines = [
        "# Benchmark results",
        "",
        "Written by `python benchmarks/run_all.py`" + (" --quick (smaller sizes)" if quick else "")
        + "; every figure below was measured in that one run. Each prints its target in brackets.",
        "",
        f"- started: {started} UTC; commit {commit}; {os.cpu_count()} CPUs; wall time {wall_s:.0f} s",
        f"- load average (1 / 5 / 15 min): {load_start} at the start, {load_end} at the end",
        f"- failed scripts: {', '.join(failed) if failed else 'none'}",
        "",
        "| script | figure (target) |",
        "|---|---|",
    ]
    lines += [f"| {name} | {fig.replace('|', '/')} |" for name, fig in summary]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="run only the scripts whose file name contains this")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (fewer points, samples and repeats)")
    ap.add_argument("--results", type=Path, default=HERE / "RESULTS.md",
                    help="markdown file the figures are written to (default: benchmarks/RESULTS.md)")
    args = ap.parse_args()
    started, load_start, t_start = time.strftime("%Y-%m-%d %H:%M", time.gmtime()), _load(), time.perf_counter()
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
    write_results(args.results, summary, failed, quick=args.quick, started=started, load_start=load_start,
                  load_end=_load(), wall_s=time.perf_counter() - t_start)
    print(f"written: {args.results}")
    if failed:
        print(f"failed: {', '.join(failed)}")
        raise SystemExit(1)


if __name__ == "__main__":
    main()
