"""Full method-comparison study (slow: 12 runs of 30 s, about 30 s); run with -m slow."""

from __future__ import annotations

import pytest

from kkv_analysis.studies import load_study

pytestmark = pytest.mark.slow


def test_full_method_comparison(repo):
    module, config, _ = load_study(repo / "studies" / "method_comparison.toml")
    result = module.run(config)
    by = {(r.scenario_name, r.method_name): r for r in result.runs}
    # prefiltered scenarios: every method completes the horizon
    for sname in ("C1 nominal", "C2 mass-property and kinematic uncertainty", "C3 strong disturbance and unmodelled dynamics"):
        for m in ("proposed", "DOBC", "without adaptive laws"):
            assert by[(sname, m)].success, by[(sname, m)].outcome
    # raw references: the proposed law stops at the first jump (t = 5 s); the DOBC runs on outside the band
    s0 = "S0 paper references as printed"
    assert by[(s0, "proposed")].diagnosis.code == "band_left"
    assert by[(s0, "DOBC")].success and sum(by[(s0, "DOBC")].metrics.band_violation_count) > 0
    assert {v.id for v in result.verdicts} == {"precision", "constraint_only_proposed", "suppression"}
    # the proposed S0 run reached the band edge (continuous check) with no sample outside (sampled count 0)
    assert by[(s0, "proposed")].metrics.stopped_at_band_edge and by[(s0, "proposed")].metrics.sampled_excursions == 0
    assert by[(s0, "proposed")].metrics.left_band
