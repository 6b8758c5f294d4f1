"""Sweep the outer-loop gain k_xi of (25) and see how the largest tracking error of condition C1 moves.

Run: ``python examples/sweep_a_gain.py [OUTPUT_DIR]`` (writes ``k_xi_sweep.png`` into OUTPUT_DIR, created
if missing; default ``reports/``, where ``kkv run`` writes).
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

from matplotlib.figure import Figure

from kkv_analysis.metrics import tracking_metrics
from kkv_analysis.parameters import replace_path
from kkv_analysis.scenario import apply_overrides, scenario_from_mapping
from kkv_analysis.simulation import simulate

REPO = Path(__file__).resolve().parents[1]
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("reports")
out.mkdir(parents=True, exist_ok=True)

study = tomllib.loads((REPO / "studies" / "paper_reproduction.toml").read_text())
mapping = apply_overrides(study["base"], study["conditions"][0].get("overrides", {}))
mapping["t_final"] = 6.0  # past the first reference jump at 5 s
base = scenario_from_mapping(mapping, source="paper_reproduction.toml")

values = [2.0, 5.0, 10.0, 20.0]
worst = []
for k in values:
    s = replace_path(base, "controller.k_xi", k)
    res = simulate(s, engine="compiled")
    m = tracking_metrics(res)
    worst.append(max(m["max_error_after_transient_deg"]))
    print(f"k_xi = {k:5.1f}: {res.outcome}; max |e| after 1 s = {worst[-1]:.4f} deg")

fig = Figure(figsize=(5, 3))
ax = fig.subplots()
ax.plot(values, worst, "o-")
ax.set_xscale("log")
ax.set_xlabel(r"$k_\xi$")
ax.set_ylabel(r"max $|e|$ after 1 s [deg]")
fig.tight_layout()
fig.savefig(out / "k_xi_sweep.png", dpi=100)
print(f"wrote {out / 'k_xi_sweep.png'}")
