"""Full Monte Carlo study (slow: 1,000 samples of 30 s and the margins of 100 of them, about 70 s on 2 cores);
run with -m slow."""

from __future__ import annotations

import pytest

from kkv_analysis.linear.operating_point import WORST_KEYS
from kkv_analysis.studies import load_study

pytestmark = pytest.mark.slow


def test_full_monte_carlo_study(repo, tmp_path):
    module, config, _ = load_study(repo / "studies" / "monte_carlo.toml")
    result = module.run(config, output_dir=tmp_path)
    samples = result.samples
    assert [r.index for r in samples] == list(range(config.settings.samples))  # every sample once
    assert not result.missing
    assert sum(result.counts.values()) == len(samples)
    # every sample either completed or carries a named outcome with its message
    assert all(r.outcome == "completed" or r.message for r in samples)
    assert result.ranking_metric == "max_error_after_transient_deg"
    # margins: exactly the samples of index % every == 0 (all of them have valid scenarios here)
    every = config.settings.margins.every
    assert [r.index for r in samples if r.margins is not None] == list(range(0, len(samples), every))
    mr = result.margins
    assert mr.analysed == len(samples) // every and sum(s.count for s in mr.statuses) == mr.analysed
    for r in samples:
        m = r.margins
        if m is not None and m.status == "stable":
            assert all(m.value(k) is not None for k in WORST_KEYS)
        elif m is not None:
            assert m.diagnosis and all(m.value(k) is None for k in WORST_KEYS)
    stable = mr.count("stable")
    disk = mr.stats("disk_alpha_input_output")
    assert disk.n == stable and (stable == 0 or disk.min <= disk.median <= disk.max)
    assert len(mr.sensitivity) > 0 and mr.sensitivity[0].n == stable
    # a second run takes every sample from the store and reproduces the records
    again = module.run(config, output_dir=tmp_path)
    assert again.run_info.new == 0 and again.samples == samples
