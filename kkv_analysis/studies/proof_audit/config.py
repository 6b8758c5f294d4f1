"""The proof audit's ``[study]`` settings, declared (the key reference and the schema are generated from them,
:mod:`kkv_analysis.studies.keys`)."""

from __future__ import annotations

from dataclasses import dataclass

from ...parameters import Validated, param

__all__ = ["AuditSettings"]


@dataclass(frozen=True)
class AuditSettings(Validated):
    """The ``[study]`` table of a proof-audit study file.

    ``trajectories`` (optional: a path, read and checked by the study's ``load`` relative to the file) is a
    plain field, documented in :data:`kkv_analysis.studies.keys._PLAIN_FIELDS`.
    """

    section = "study"
    kind: str = param("proof_audit", domain="choice", choices=("proof_audit",), doc="study kind")
    title: str = param("Proof audit", domain="text", doc="report title")
    quick_t_final: float = param(2.0, domain="positive", unit="s", doc="horizon of --quick trajectory runs")
    grid: int = param(3, domain="int", lo=2, hi=20, doc="points per axis of the state grids of the pointwise checks")
    trajectories: str | None = None
