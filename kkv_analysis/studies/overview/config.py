"""The overview study's ``[study]`` settings, declared (the key reference and the schema are generated from
them, :mod:`kkv_analysis.studies.keys`)."""

from __future__ import annotations

from dataclasses import dataclass

from ...parameters import Validated, param

__all__ = ["OverviewSettings"]


@dataclass(frozen=True)
class OverviewSettings(Validated):
    """The ``[study]`` table of an overview study file."""

    section = "study"
    kind: str = param("overview", domain="choice", choices=("overview",), doc="study kind")
    title: str = param("Overview", domain="text", doc="report title")
    reuse: bool = param(True, domain="bool", doc="reuse a study's saved result written from the same study file by "
                        "the same committed code")
