"""The method-comparison study's ``[study]`` settings, declared (the key reference and the schema are generated
from them, :mod:`kkv_analysis.studies.keys`)."""

from __future__ import annotations

from dataclasses import dataclass

from ...parameters import Validated, param
from ...simulation import ENGINES

__all__ = ["DEFAULT_ENGINE", "GAIN_RULES", "ComparisonSettings"]

#: The default engine: the compiled one (every registered method has a kernel; same runs to round-off).
DEFAULT_ENGINE = "compiled"

#: How an alternative method's gains are set: from the proposed law's by its package's rule, or as given.
GAIN_RULES = ("matched", "explicit")


@dataclass(frozen=True)
class ComparisonSettings(Validated):
    """The ``[study]`` table of a method-comparison study file."""

    section = "study"
    kind: str = param("method_comparison", domain="choice", choices=("method_comparison",), doc="study kind")
    title: str = param("Method comparison", domain="text", doc="report title")
    quick_t_final: float = param(2.0, domain="positive", unit="s", doc="horizon of --quick runs")
    transient_s: float = param(1.0, domain="positive", unit="s", doc="metrics 'after the transient' start here")
    settling_tolerance_deg: float = param(0.2, domain="positive", unit="deg",
                                          doc="settling: the error stays within this after each reference jump")
    precision_margin: float = param(0.05, domain="right_open", lo=0.0, hi=1.0,
                                    doc="the proposed law 'wins' on precision when its error is below (1 - margin) x "
                                        "the comparator's")
    gain_rule: str = param("matched", domain="choice", choices=GAIN_RULES,
                           doc="'matched': a method with a matching rule (the DOBC baseline) takes its gains from the "
                               "proposed law's; 'explicit': its sections' values as given")
    engine: str = param(DEFAULT_ENGINE, domain="choice", choices=tuple(ENGINES),
                        doc="simulation engine for every method ('compiled' runs each registered method's block "
                            "functions fused and compiled, equal to round-off; 'interconnect' steps the "
                            "python-control interconnect itself)")
