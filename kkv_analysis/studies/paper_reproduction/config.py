"""The paper-reproduction study's ``[study]`` settings, declared (the key reference and the schema are generated
from them, :mod:`kkv_analysis.studies.keys`)."""

from __future__ import annotations

from dataclasses import dataclass

from ...parameters import Validated, param
from ...simulation import ENGINES

__all__ = ["DEFAULT_ENGINE", "PaperSettings"]

#: The default engine: the compiled one, the fastest that gives the same answer (the study's runs agree with
#: the interconnect engine to round-off in every metric, with the same diagnoses at the same times;
#: ``tests/test_engine.py`` keeps the two in agreement).
DEFAULT_ENGINE = "compiled"


@dataclass(frozen=True)
class PaperSettings(Validated):
    """The ``[study]`` table of a paper-reproduction study file."""

    section = "study"
    kind: str = param("paper_reproduction", domain="choice", choices=("paper_reproduction",), doc="study kind")
    title: str = param("Paper reproduction", domain="text", doc="report title")
    engine: str = param(DEFAULT_ENGINE, domain="choice", choices=tuple(ENGINES),
                        doc="simulation engine ('compiled' runs the same block functions fused and compiled, equal "
                            "to round-off; 'interconnect' steps the python-control interconnect itself, several "
                            "times slower)")
    quick_t_final: float = param(2.0, domain="positive", unit="s", doc="horizon of --quick runs")
    transient_s: float = param(1.0, domain="positive", unit="s", doc="metrics 'after the transient' start here")
    steady_error_fraction: float = param(0.1, domain="left_open", lo=0.0, hi=1.0,
                                         doc="'disturbances well suppressed' holds when the error after the transient "
                                             "stays below this fraction of the band half-width (our threshold)")
