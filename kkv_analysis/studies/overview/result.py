"""The overview study's typed result (``overview.json``): the studies used and one row per claim.

:class:`OverviewResult` is what :func:`kkv_analysis.studies.overview.study.run`
returns and what :mod:`kkv_analysis.studies.overview.report` renders; it lives
apart from the study module so that the report never imports the study (the
names stay importable from :mod:`kkv_analysis.studies.overview.study`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ...evidence import check_grade
from ...report.typed import VERDICTS, Evidence, Finding, StudyResult, no_json

__all__ = ["STUDY_NAMES", "ClaimRow", "OverviewResult", "StudyUsed", "VerdictWord"]

#: How the overview names each study.
STUDY_NAMES = {
    "paper_reproduction": "paper reproduction",
    "method_comparison": "method comparison",
    "proof_audit": "proof audit",
    "margins": "margins",
    "monte_carlo": "Monte Carlo",
    "robust_stability": "robust stability",
}


@dataclass(frozen=True)
class StudyUsed:
    """One of the six studies behind the overview: its file, and the saved result the evidence comes from."""

    kind: str
    study_file: str
    result_file: str
    result_sha256: str
    quick: bool


@dataclass(frozen=True)
class ClaimRow:
    """One claim of the paper with its combined verdict and the findings behind it.

    ``scope``: where it holds, per study (``"supported only in"``), else ``""``; ``fails_in``: where it was
    tested and does not hold, per study (``"paper reproduction: V1, V2"``); ``grade``: the evidence grade of
    the verdict (:mod:`kkv_analysis.evidence`); ``rests_on``: what the deciding findings rest on besides their
    runs, per study.
    """

    id: str
    claim: str
    source: str
    verdict: str
    scope: str
    evidence: tuple[Evidence, ...]
    findings: tuple[Finding, ...]
    grade: str
    fails_in: tuple[str, ...] = ()
    rests_on: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_grade(self.grade, "ClaimRow.grade")


@dataclass(frozen=True)
class VerdictWord:
    """One word of a study's own verdict vocabulary and the overview word it becomes (the one mapping)."""

    study: str
    word: str
    overview: str


@dataclass(frozen=True)
class OverviewResult(StudyResult):
    """Result of the overview study (``overview.json``)."""

    kind: ClassVar[str] = "overview"
    #: 2: claims carry their evidence grade, where they fail and what they rest on; the studies' verdict words
    schema_version: ClassVar[int] = 2

    title: str
    source: str
    quick: bool
    studies: tuple[StudyUsed, ...]
    claims: tuple[ClaimRow, ...]
    provenance: dict[str, Any]
    #: every study's own verdict words that differ from the overview's, and the overview word each becomes
    verdict_words: tuple[VerdictWord, ...] = ()
    #: the files the studies run for this overview wrote (the CLI lists them; not saved: reuse changes it)
    also_written: tuple[str, ...] = no_json(default=())

    def counts(self) -> dict[str, int]:
        return {v: sum(c.verdict == v for c in self.claims) for v in VERDICTS}
