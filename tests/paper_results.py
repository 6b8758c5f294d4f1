"""Constructed paper-study results (typed, no simulation) for the tests of verdicts, findings and the report."""

from __future__ import annotations

import math

from kkv_analysis.report.typed import Provenance
from kkv_analysis.studies.paper_reproduction.study import (Diagnosis, PaperResult, RunRecord, SignalPeaks, StudyInfo,
                                                     TrackingMetrics, verdicts)


def make_run(name, *, group="condition", success=True, max_err=(0.1, 0.1, 0.1), after=(0.01, 0.01, 0.01),
             band=(2.0, 2.0, 2.0), band_left=False, band_distance=(0.5, 0.6, 0.7), t_final=30.0, diag=None,
             peaks=(1.0, 0.1, 0.2, 3.0)):
    """A run record; a run that did not succeed gets a ``band_left`` diagnosis at 5 s unless ``diag`` is given."""
    if not success and diag is None:
        diag = Diagnosis("band_left", 5.0, "x")
    metrics = TrackingMetrics(max_error_deg=tuple(max_err), max_error_after_transient_deg=tuple(after),
                              transient_s=1.0, iae_deg_s=(0.1, 0.1, 0.1), band_distance_deg=tuple(band_distance),
                              band_left=band_left, u_norm_peak=3.0, u_norm_integral=10.0,
                              t_end=t_final if success else 5.0)
    outcome = f"completed {t_final:g} s" if success else f"{diag.code} at t = {diag.time:g} s: {diag.message}"
    return RunRecord(name=name, group=group, description="", outcome=outcome, success=success, diagnosis=diag,
                     metrics=metrics, peaks=SignalPeaks(*peaks), n_rhs=1, n_steps=1, t_final=t_final, overrides={},
                     scenario={"reference": {"band_deg": list(band), "amplitude_deg": [10.0, 10.0, 0.0],
                                             "period_s": [10.0, 10.0, 10.0]}})  # first jump at 5 s


def make_study(frac=0.05, transient=1.0, quick=False):
    return StudyInfo(title="t", source="s.toml", quick=quick, transient_s=transient, steady_error_fraction=frac,
                     engine="interconnect")


def make_result(*runs, frac=0.05, transient=1.0, quick=False):
    study = make_study(frac, transient, quick)
    return PaperResult(study=study, provenance=Provenance("0", "abc", "3", "0" * 64, {}), runs=tuple(runs), verdicts=tuple(verdicts(study, runs)))


NAN = math.nan
