"""Benchmark: the first run on a fresh clone, and every engine specialisation, compiled on an empty numba cache.

Each measurement runs in a fresh interpreter whose ``NUMBA_CACHE_DIR`` is a new empty directory (numba's
cache then lives there instead of the ``__pycache__`` beside the sources, so the tree's own cache is
neither used nor touched), and prints CPU seconds (user + system of that process, which compiles on one
thread) beside the wall time and the machine's load average, since the machine is shared:

* ``first run``: ``kkv run studies/paper_reproduction.toml`` on an empty cache (the issue's target:
  30 s including everything it compiles);
* ``again``: the same command on the cache the first wrote: the number of functions it compiled (0: the
  first run's cache is used, nothing is compiled twice);
* ``every specialisation``: what the test session's warm-up compiles (``tests/conftest.py``: every method
  with a compiled kernel on both integrators, the proof audit's per-sample loop and every method for
  10 ms on the interconnect, whose blocks run the kernels compiled), on an empty cache of its own (target:
  45 s);
* with ``--profile``, the compilations of the first run, the slowest first: numba's ``numba:compile``
  events (one per function and signature; a nested one is part of its caller's time).

Usage: ``python benchmarks/bench_first_compile.py [--profile] [--first-run-only]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import REPO  # benchmarks/_common.py (the script's own directory)

#: run in the child: record every numba compilation (function, nesting depth, wall and CPU seconds), then
#: run the code given as argv[1]; the records go to the JSON file argv[2]
_CHILD = r"""
import json, sys, time
from numba.core import event
code, out = sys.argv[1], sys.argv[2]  # before the code runs: it may set sys.argv (the kkv command does)
records, stack = [], []
class Listener(event.Listener):
    def on_start(self, ev):
        stack.append((ev.data.get("dispatcher"), time.perf_counter(), time.process_time()))
    def on_end(self, ev):
        d, w0, c0 = stack.pop()
        f = getattr(d, "py_func", None)
        records.append({"name": f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', d)}",
                        "depth": len(stack), "wall": time.perf_counter() - w0, "cpu": time.process_time() - c0})
event.register("numba:compile", Listener())
try:
    exec(code)
finally:
    with open(out, "w") as f:
        json.dump(records, f)
"""

_FIRST_RUN = ("import sys; from kkv_analysis.cli import main; "
              "sys.argv = ['kkv', 'run', 'studies/paper_reproduction.toml', '--out', {out!r}]; main()")

_EVERY_SPECIALISATION = (
    "import sys; sys.path.insert(0, 'tests'); import conftest; print(conftest._warm_up_engine(), file=sys.stderr)"
)


def _load() -> str:
    return " / ".join(f"{x:.1f}" for x in os.getloadavg())


def _run(code: str, cache: Path) -> tuple[float, float, list[dict]]:
    """Run ``code`` in a fresh interpreter with numba's cache in ``cache``: (wall s, CPU s, compile records)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p))
    env.pop("KKV_ENGINE_WARM_UP", None)
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        records_path = f.name
    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, code, records_path], cwd=REPO, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = os.times()
    if proc.returncode != 0:
        sys.exit(f"bench_first_compile: the child failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    records = json.loads(Path(records_path).read_text())
    os.unlink(records_path)
    return wall, cpu, records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", action="store_true", help="print the first run's compilations, slowest first")
    ap.add_argument("--first-run-only", action="store_true", help="measure the first run alone")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="kkv-bench-compile-") as tmp:
        root = Path(tmp)
        load0 = _load()
        code = _FIRST_RUN.format(out=str(root / "out"))
        wall, cpu, records = _run(code, root / "cache-first")
        top = [r for r in records if r["depth"] == 0]
        compiled_cpu = sum(r["cpu"] for r in top)
        print(f"FIGURE first run on an empty cache (kkv run studies/paper_reproduction.toml): {cpu:.1f} s CPU, "
              f"{wall:.1f} s wall, of it compiling {compiled_cpu:.1f} s CPU in {len(top)} entry points "
              f"({len(records)} functions) (target <= 30 s; load {load0})")
        if args.profile:
            for r in sorted(records, key=lambda r: -r["cpu"])[:40]:
                print(f"  {r['cpu']:6.2f} s CPU {r['wall']:6.2f} s wall  depth {r['depth']}  {r['name']}")
        if args.first_run_only:
            return
        wall2, cpu2, again = _run(code, root / "cache-first")
        print(f"FIGURE the same run again on the cache it wrote: {len(again)} functions compiled, {cpu2:.1f} s CPU, "
              f"{wall2:.1f} s wall (target 0 compiled)")
        load1 = _load()
        wall3, cpu3, every = _run(_EVERY_SPECIALISATION, root / "cache-every")
        print(f"FIGURE every engine specialisation on an empty cache (the test session's warm-up): {cpu3:.1f} s CPU, "
              f"{wall3:.1f} s wall, {len([r for r in every if r['depth'] == 0])} entry points "
              f"(target <= 45 s; load {load1} at its start, {_load()} at the end)")


if __name__ == "__main__":
    main()
