"""Every script in examples/ runs headless (no display) and prints what it says it computes."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(name: str, tmp_path: Path) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, str(REPO / "examples" / name), str(tmp_path)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_every_example_is_tested():
    shipped = {p.name for p in (REPO / "examples").glob("*.py")}
    assert shipped == {"simulate_and_plot.py", "margins_of_your_own_loop.py", "sweep_a_gain.py",
                       "small_monte_carlo.py", "own_controller.py"}


def test_own_controller_margins_are_the_double_integrators(tmp_path):
    out = _run("own_controller.py", tmp_path)
    assert "PD: completed 10 s" in out
    assert "operating point at rest: stable" in out
    # L = (K_D s + K_P) / s^2 per axis (K_P = 4, K_D = 5): |L(j w)| = 1 at w^2 = (K_D^2 + sqrt(K_D^4 + 4 K_P^2)) / 2,
    # PM = atan(K_D w / K_P)
    wc = math.sqrt((25 + math.sqrt(625 + 64)) / 2)
    pm = math.degrees(math.atan(5 * wc / 4))
    got = [float(v) for v in re.findall(r"plant input u\[\d\] .*: phase margin ([0-9.]+) deg", out)]
    assert got == pytest.approx([pm] * 3, abs=1e-3)
    # the closed loop's slowest poles at rest: the STDO's -k_d / 2 = -0.05 1/s (s^2 + k_d s + k_p2 / eps_s)
    assert "largest closed-loop pole real part -0.0500 1/s" in out


def test_margins_of_your_own_loop_match_the_hand_values(tmp_path):
    out = _run("margins_of_your_own_loop.py", tmp_path)
    # L = 2 / (s (s + 1)): |L(j w)| = 1 at w^4 + w^2 - 4 = 0, PM = 180 - 90 - atan(w) = atan(1 / w)
    wc = math.sqrt((-1 + math.sqrt(17)) / 2)
    pm = math.degrees(math.atan(1 / wc))
    m = re.search(r"phase margin ([0-9.]+) deg at ([0-9.]+) rad/s", out)
    assert m and float(m.group(1)) == pytest.approx(pm, abs=0.01) and float(m.group(2)) == pytest.approx(wc, abs=1e-4)
    assert "gain margin inf dB" in out
    # balanced disk margin of a SISO loop: alpha = 2 / max_w |S - T| = 2 / max_w |(1 - L) / (1 + L)|
    import numpy as np

    w = np.logspace(-3, 3, 200001)
    L = 2 / (1j * w * (1j * w + 1))
    alpha = 2 / np.max(np.abs((1 - L) / (1 + L)))
    got = float(re.search(r"balanced disk margin alpha = ([0-9.]+)", out).group(1))
    assert got == pytest.approx(alpha, abs=1e-4)


def test_simulate_and_plot(tmp_path):
    out = _run("simulate_and_plot.py", tmp_path)
    assert "C1 nominal: completed 10 s" in out
    assert float(re.search(r"max \|theta - theta_d\| = ([0-9.]+) deg", out).group(1)) < 2.0
    assert (tmp_path / "c1_pitch.png").stat().st_size > 5_000


def test_sweep_a_gain(tmp_path):
    out = _run("sweep_a_gain.py", tmp_path)
    assert len(re.findall(r"k_xi = +[0-9.]+: completed 6 s", out)) == 4
    assert (tmp_path / "k_xi_sweep.png").stat().st_size > 5_000


def test_small_monte_carlo_dataframe(tmp_path):
    out = _run("small_monte_carlo.py", tmp_path)
    m = re.search(r"(\d+) samples; outcomes: \{(.*)\}", out)
    assert m and int(m.group(1)) == 8  # quick_samples of studies/monte_carlo.toml
    assert "max_error_deg" in out and "band_distance_deg" in out


def test_an_example_without_a_folder_writes_into_reports(tmp_path):
    """Every example that writes files takes OUTPUT_DIR and defaults to reports/ (where ``kkv run`` writes)."""
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, str(REPO / "examples" / "simulate_and_plot.py")], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "reports" / "c1_pitch.png").stat().st_size > 5_000
    for name in ("simulate_and_plot.py", "sweep_a_gain.py", "small_monte_carlo.py"):
        text = (REPO / "examples" / name).read_text()
        assert 'else Path("reports")' in text and "default ``reports/``" in text, name
