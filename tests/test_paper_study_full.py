"""Full-horizon paper study (slow: about 15 s of simulation); run with -m slow."""

from __future__ import annotations

import pytest

from kkv_analysis.studies import load_study

pytestmark = pytest.mark.slow


def test_full_paper_study(repo):
    module, config, _ = load_study(repo / "studies" / "paper_reproduction.toml")
    result = module.run(config)
    runs = {r.name: r for r in result.runs}
    for r in result.conditions:
        assert r.success, r.outcome
        assert not r.metrics.band_left
        assert max(r.metrics.max_error_deg) < 2.0
    v1 = runs["V1 literal paper configuration"]
    assert v1.diagnosis.code == "actuator_not_invertible" and v1.diagnosis.time < 0.01
    v2 = runs["V2 raw square waves only"]
    # the first reference jump is theta_d at t = 5 s (period 10 s)
    assert v2.diagnosis.code == "band_left" and v2.diagnosis.time == pytest.approx(5.0)
    verdicts = {v.id: v.verdict for v in result.verdicts}
    assert verdicts["as_printed"] == "not supported"
