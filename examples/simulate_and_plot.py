"""Simulate condition C1 of the paper study for 10 s and plot the pitch angle against its band.

Run: ``python examples/simulate_and_plot.py [OUTPUT_DIR]`` (writes ``c1_pitch.png`` into OUTPUT_DIR,
created if missing; default ``reports/``, where ``kkv run`` writes).
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from kkv_analysis.scenario import apply_overrides, scenario_from_mapping
from kkv_analysis.simulation import simulate

REPO = Path(__file__).resolve().parents[1]
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("reports")
out.mkdir(parents=True, exist_ok=True)

# the study file's base scenario with condition C1's overrides, 10 s, on the compiled engine
study = tomllib.loads((REPO / "studies" / "paper_reproduction.toml").read_text())
c1 = study["conditions"][0]
mapping = apply_overrides(study["base"], c1.get("overrides", {}))
mapping["t_final"] = 10.0
scenario = scenario_from_mapping(mapping, source="paper_reproduction.toml")
res = simulate(scenario, engine="compiled")
print(f"{c1['name']}: {res.outcome}")

t = res.t
theta, theta_d = np.degrees(res.signal("xi")[:, 0]), np.degrees(res.signal("xi_d")[:, 0])
up, low = np.degrees(res.signal("y_up")[:, 0]), np.degrees(res.signal("y_low")[:, 0])
print(f"max |theta - theta_d| = {np.max(np.abs(theta - theta_d)):.3f} deg over {t[-1]:g} s")

fig = Figure(figsize=(7, 3))
ax = fig.subplots()
ax.fill_between(t, low, up, color="0.85", label="band")
ax.plot(t, theta_d, "k--", label=r"$\theta_d$")
ax.plot(t, theta, label=r"$\theta$")
ax.set_xlabel(r"$t$ [s]")
ax.set_ylabel(r"$\theta$ [deg]")
ax.legend()
fig.tight_layout()
fig.savefig(out / "c1_pitch.png", dpi=100)
print(f"wrote {out / 'c1_pitch.png'}")
