"""The margin criteria: which threshold each reduced margin is tested against, and the pass/fail rule.

One rule for every study that thresholds margins: the margins study's
envelope (:mod:`kkv_analysis.studies.margins.study`) and the Monte Carlo study's
per-sample margin statistics (:mod:`kkv_analysis.montecarlo.analysis`). It
lives in the linear layer, beside the reduced margins
(:data:`~kkv_analysis.linear.operating_point.WORST_KEYS`) it reads, so that
both can import it without one study layer module importing another.
"""

from __future__ import annotations

from collections.abc import Mapping

from .operating_point import WORST_KEYS

__all__ = ["THRESHOLD_OF", "criteria_of"]

#: Which threshold each reduced margin is tested against (the envelope's criteria).
THRESHOLD_OF = {
    "gain_margin_db_input": "gain_margin_db", "gain_margin_db_output": "gain_margin_db",
    "phase_margin_deg_input": "phase_margin_deg", "phase_margin_deg_output": "phase_margin_deg",
    "delay_margin_s_input": "delay_margin_s", "delay_margin_s_output": "delay_margin_s",
    "disk_alpha_lat_input": "disk_alpha", "disk_alpha_lat_output": "disk_alpha",
    "disk_alpha_multi_input": "disk_alpha", "disk_alpha_multi_output": "disk_alpha",
    "disk_alpha_input_output": "disk_alpha",
}
assert set(THRESHOLD_OF) == set(WORST_KEYS)


def criteria_of(worst: Mapping[str, float | None], thresholds: Mapping[str, float]) -> dict[str, bool] | None:
    """Pass/fail (``value >= threshold``) of every thresholded reduced margin; None when the point has no margins.

    ``worst`` maps :data:`~kkv_analysis.linear.operating_point.WORST_KEYS` to
    numbers, ``thresholds`` the names of :data:`THRESHOLD_OF`'s values to the
    thresholds given (the Monte Carlo study uses the same rule per sample).
    """
    if any(worst.get(k) is None for k in WORST_KEYS):
        return None
    out = {}
    for key in WORST_KEYS:
        th = thresholds.get(THRESHOLD_OF[key])
        if th is None:
            continue
        out[key] = bool(float(worst[key]) >= th)
    return out
