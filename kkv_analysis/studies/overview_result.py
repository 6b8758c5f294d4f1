"""The overview study's typed result (``overview.json``): the studies used and one row per claim.

:class:`OverviewResult` is what :func:`kkv_analysis.studies.overview.run`
returns and what :mod:`kkv_analysis.studies.overview_report` renders; it lives
apart from the study module so that the report never imports the study (the
names stay importable from :mod:`kkv_analysis.studies.overview`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ..report.typed import VERDICTS, Evidence, Finding, StudyResult, no_json

__all__ = ["STUDY_NAMES", "ClaimRow", "OverviewResult", "StudyUsed"]

#: How the overview names each study.
STUDY_NAMES = {
    "paper_reproduction": "paper reproduction",
    "method_comparison": "method comparison",
    "proof_audit": "proof audit",
    "margins": "margins",
    "monte_carlo": "Monte Carlo",
}


@dataclass(frozen=True)
class StudyUsed:
    """One of the five studies behind the overview: its file, and the saved result the evidence comes from."""

    kind: str
    study_file: str
    result_file: str
    result_sha256: str
    quick: bool


@dataclass(frozen=True)
class ClaimRow:
    """One claim of the paper with its combined verdict and the findings behind it."""

    id: str
    claim: str
    source: str
    verdict: str
    scope: str
    evidence: tuple[Evidence, ...]
    findings: tuple[Finding, ...]


@dataclass(frozen=True)
class OverviewResult(StudyResult):
    """Result of the overview study (``overview.json``)."""

    kind: ClassVar[str] = "overview"
    schema_version: ClassVar[int] = 1

    title: str
    source: str
    quick: bool
    studies: tuple[StudyUsed, ...]
    claims: tuple[ClaimRow, ...]
    provenance: dict[str, Any]
    #: the files the studies run for this overview wrote (the CLI lists them; not saved: reuse changes it)
    also_written: tuple[str, ...] = no_json(default=())

    def counts(self) -> dict[str, int]:
        return {v: sum(c.verdict == v for c in self.claims) for v in VERDICTS}
