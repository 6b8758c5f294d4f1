"""The comparison claims of Sec. 4 (Figs 8-10) judged on the runs: verdict matrices and verdicts.

Each claim compares the proposed law with the other methods it names, so it
is judged on every (scenario, comparator) pair of those methods (the claim
about the law without adaptation on that law's runs only, not on the DOBC's),
and -- for the precision claims -- on every axis: a *verdict matrix* of ratios
comparator / proposed. With
``m = study.precision_margin``, an axis counts as

* ``"proposed better"`` when the ratio is above ``1 / (1 - m)`` (the proposed
  value is more than ``m`` below the comparator's),
* ``"comparator better"`` when it is below ``1 - m``,
* ``"equal"`` in between (the two differ by less than ``m``),
* ``"not comparable"`` when a run stopped or had no sample after the transient.

A pair *holds* when its axes all count for the proposed law, is *mixed* when
some do, and *fails* when none do; a run that stopped early counts as less
precise than one that completed. So a pair whose "win" rests on one axis
reads as mixed, never as a win.

The verdict on a claim is ``supported`` when every pair holds, ``supported
only in`` (with the pairs) when some do, ``refuted`` when none does and on
every axis of every pair the comparator is equal or better (the opposite of
the claim measured everywhere), else ``not supported``.

The findings the overview collects from these verdicts are written by
:func:`kkv_analysis.studies.method_comparison.result.findings` (with
:meth:`ComparisonResult.findings <kkv_analysis.studies.method_comparison.result.ComparisonResult.findings>`
in the same module, so that the result never imports this one); ``findings``,
``band_words`` and ``comparator_range_text`` are importable from here too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from ...methods import METHODS
from ...metrics import AXES
from ...scenario import Scenario
from .result import (  # findings, band_words and comparator_range_text: re-exported (they moved)
    AxisRatio,
    ClaimVerdict,
    ComparisonRun,
    DisturbanceVerdict,
    PairJudgement,
    StudySettings,
    SuppressionCheck,
    band_words,
    comparator_range_text,
    findings,
    num,
    stop_words,
)

__all__ = [
    "CLAIM_OF", "axis_ratios", "without_adaptation", "band_judgement", "claim_verdicts", "comparator_range_text", "disturbance_verdict",
    "findings",
    "precision_judgement", "ratio_outcome", "suppression_judgement",
]

#: The claim of :mod:`kkv_analysis.studies.claims` each verdict answers.
CLAIM_OF = {"precision": "cmp.efficiency", "constraint_only_proposed": "cmp.band_others",
            "suppression": "cmp.without_adaptation"}


def ratio_outcome(ratio: float, margin: float) -> str:
    """The outcome of one axis from the ratio comparator / proposed (see the module docstring)."""
    if not math.isfinite(ratio) and ratio != math.inf:
        return "not comparable"
    if ratio > 1.0 / (1.0 - margin):
        return "proposed better"
    if ratio < 1.0 - margin:
        return "comparator better"
    return "equal"


def axis_ratios(proposed: Sequence[float], comparator: Sequence[float], margin: float) -> tuple[AxisRatio, ...]:
    """One :class:`AxisRatio` per axis: comparator / proposed (both 0: ratio 1; only the proposed 0: ∞)."""
    out = []
    for axis, p, c in zip(AXES, proposed, comparator):
        p, c = num(p), num(c)
        if math.isnan(p) or math.isnan(c):
            ratio = math.nan
        elif p == 0.0:
            ratio = 1.0 if c == 0.0 else math.inf
        else:
            ratio = num(c / p)
        out.append(AxisRatio(axis, p, c, ratio, ratio_outcome(ratio, margin)))
    return tuple(out)


def _incomparable(cells: tuple[AxisRatio, ...]) -> tuple[AxisRatio, ...]:
    """The cells of a pair where a run stopped early: values kept, no ratio (the windows differ)."""
    return tuple(AxisRatio(a.axis, a.proposed, a.comparator, math.nan, "not comparable") for a in cells)


def _stopped(r: ComparisonRun) -> str:
    return f"the {r.method_name} run {stop_words(r)}" if r.diagnosis is not None else ""


def _status(flags: Sequence[bool]) -> str:
    return "holds" if flags and all(flags) else ("mixed" if any(flags) else "fails")


def precision_judgement(ours: ComparisonRun, other: ComparisonRun, margin: float) -> PairJudgement:
    """Precision (abstract, Sec. 4): post-transient max |e| and IAE both better, on every axis."""
    late = axis_ratios(ours.metrics.max_error_after_transient_deg, other.metrics.max_error_after_transient_deg, margin)
    iae = axis_ratios(ours.metrics.iae_deg_s, other.metrics.iae_deg_s, margin)
    if not ours.success:
        return PairJudgement(ours.scenario_name, other.method_name, "fails", _stopped(ours),
                             _incomparable(late), _incomparable(iae))
    if not other.success:
        return PairJudgement(ours.scenario_name, other.method_name, "holds",
                             _stopped(other) + "; a run that does not complete counts as less precise",
                             _incomparable(late), _incomparable(iae))
    flags = [a.outcome == "proposed better" and b.outcome == "proposed better" for a, b in zip(late, iae)]
    return PairJudgement(ours.scenario_name, other.method_name, _status(flags), "", late, iae)


def suppression_judgement(ours: ComparisonRun, other: ComparisonRun, margin: float) -> PairJudgement:
    """"The states miss the desired signals" without the design: the comparator's post-transient max |e| larger."""
    late = axis_ratios(ours.metrics.max_error_after_transient_deg, other.metrics.max_error_after_transient_deg, margin)
    if not ours.success:
        return PairJudgement(ours.scenario_name, other.method_name, "fails", _stopped(ours), _incomparable(late))
    if not other.success:
        return PairJudgement(ours.scenario_name, other.method_name, "holds", _stopped(other), _incomparable(late))
    return PairJudgement(ours.scenario_name, other.method_name,
                         _status([a.outcome == "proposed better" for a in late]), "", late)


def band_judgement(ours: ComparisonRun, other: ComparisonRun) -> PairJudgement:
    """Only the proposed law keeps the band: it completes inside, the comparator leaves it."""
    if not ours.success or ours.metrics.left_band:
        note = _stopped(ours) if not ours.success else f"the {ours.method_name} run left the band"
        return PairJudgement(ours.scenario_name, other.method_name, "fails", note)
    if not other.metrics.left_band:
        return PairJudgement(ours.scenario_name, other.method_name, "fails",
                             f"the {other.method_name} run also kept the band")
    return PairJudgement(ours.scenario_name, other.method_name, "holds", "")


def _verdict(pairs: Sequence[PairJudgement], may_refute: bool) -> tuple[str, str]:
    held = [f"{p.scenario_name} against {p.comparator}" for p in pairs if p.holds]
    if pairs and len(held) == len(pairs):
        return "supported", ""
    if held:
        return "supported only in", "; ".join(held)
    if may_refute and pairs and all(
        p.late and all(a.outcome in ("equal", "comparator better") for a in p.late) for p in pairs
    ):
        return "refuted", ""
    return "not supported", ""


RULES = {
    "precision": ("The proposed method's control precision is higher than the other methods'",
                  ("on every axis, its max |e| after the transient and its IAE both more than the margin below the "
                   "comparator's (a run that does not complete counts as less precise)")),
    "constraint_only_proposed": ("Other control algorithms cannot guarantee the restriction of the output signals",
                                 "the proposed run completes inside the band and the comparator's leaves it"),
    "suppression": ("Without the designed approach the states miss the desired signals",
                    ("on every axis, the comparator's max |e| after the transient more than the margin above the "
                     "proposed law's")),
}


def without_adaptation(run: ComparisonRun) -> bool:
    """Whether ``run`` is of a method with its adaptation switched off (its record's ``unadapted``: the proposed
    law with both adaptive gains at zero, η_G of (32) and η_Θ of (56)): the law "without the designed control
    approach" of Sec. 4's second comparison, read off the run's scenario."""
    sc = run.scenario
    if not isinstance(sc, Mapping):
        return False
    method = METHODS.get(sc.get("method", Scenario.__dataclass_fields__["method"].default))
    return method is not None and method.unadapted is not None and bool(method.unadapted(sc))


def claim_verdicts(study: StudySettings, runs: Sequence[ComparisonRun]) -> tuple[ClaimVerdict, ...]:
    """The three comparison claims, each judged on the (scenario, comparator) pairs it names: precision and the
    band on every comparator, the claim about the law without adaptation on the runs of that law only
    (:func:`without_adaptation`; ``not checkable`` when the study has none)."""
    by = {(r.scenario_name, r.method_name): r for r in runs}
    ours, m = study.reference_method, study.precision_margin
    judges = {
        "precision": lambda a, b: precision_judgement(a, b, m),
        "constraint_only_proposed": band_judgement,
        "suppression": lambda a, b: suppression_judgement(a, b, m),
    }
    named = {"suppression": lambda c: all(without_adaptation(by[(s.name, c)]) for s in study.scenarios)}
    out = []
    for vid, judge in judges.items():
        comparators = [c for c in study.comparators if named.get(vid, lambda c: True)(c)]
        pairs = tuple(judge(by[(s.name, ours)], by[(s.name, c)]) for s in study.scenarios for c in comparators)
        verdict, scope = _verdict(pairs, may_refute=vid != "constraint_only_proposed") if pairs else \
            ("not checkable", "")
        title, rule = RULES[vid]
        out.append(ClaimVerdict(vid, CLAIM_OF[vid], title, rule, verdict, scope, pairs))
    return tuple(out)


def disturbance_verdict(study: StudySettings, runs: Sequence[ComparisonRun]) -> DisturbanceVerdict:
    """Sec. 4's "the disturbances are well suppressed": the proposed law's max |e| after the transient at most the
    settling tolerance on every axis (a run that stopped fails)."""
    tol = study.settling_tolerance_deg
    checks = []
    for s in study.scenarios:
        r = next(x for x in runs if x.scenario_name == s.name and x.method_name == study.reference_method)
        late = tuple(r.metrics.max_error_after_transient_deg)
        if not r.success:
            checks.append(SuppressionCheck(s.name, "fails", _stopped(r), late, tol))
            continue
        checks.append(SuppressionCheck(s.name, _status([v <= tol for v in late]), "", late, tol))
    held = [c.scenario_name for c in checks if c.status == "holds"]
    if checks and len(held) == len(checks):
        return DisturbanceVerdict("supported", "", tuple(checks))
    if held:
        return DisturbanceVerdict("supported only in", ", ".join(held), tuple(checks))
    return DisturbanceVerdict("not supported", "", tuple(checks))
