"""The robust-stability study's ``[study]`` settings (apart from the study module, so that the report and
:mod:`kkv_analysis.studies.keys` read them without importing the study)."""

from __future__ import annotations

from dataclasses import dataclass

from ...linear.trim import DISTURBANCE_MODES
from ...parameters import Validated, param

__all__ = ["ENVELOPE_POINTS", "RobustStabilitySettings"]

#: Which points of the margins study's envelope map are analysed besides its nominal point.
ENVELOPE_POINTS = ("none", "corners", "all")


@dataclass(frozen=True)
class RobustStabilitySettings(Validated):
    """The ``[study]`` table of a robust-stability study file."""

    section = "study"
    kind: str = param("robust_stability", domain="choice", choices=("robust_stability",), doc="study kind")
    title: str = param("Robust stability over the uncertainty box", domain="text", doc="report title")
    monte_carlo: str = param("monte_carlo.toml", domain="text",
                             doc="the Monte Carlo study file (relative to this one) whose [base] and [distributions] "
                                 "are the nominal vehicle and the uncertainty box")
    margins: str = param("margins.toml", domain="text",
                         doc="the margins study file (relative to this one) whose nominal_deg and envelope map give "
                             "the operating points")
    envelope_map: str = param("attitude envelope", domain="text", doc="the name of the margins study's [[maps]] "
                              "entry whose grid points are analysed (x: pitch, y: roll, as reference.* parameters)")
    envelope_points: str = param("corners", domain="choice", choices=ENVELOPE_POINTS,
                                 doc="which of that map's points: 'none', its four 'corners', or 'all'")
    disturbance: str = param("constant", domain="choice", choices=DISTURBANCE_MODES,
                             doc="how d0 is frozen at the trim (kkv_analysis.linear.trim.trim_scenario)")
    normal_k: float = param(3.0, domain="positive", doc="a normal entry without truncation spans mean -/+ normal_k std")
    vertices: int = param(16, domain="int", lo=0, hi=4096, doc="vertices of the trim-coupled sub-box evaluated for "
                          "the deviation bound (all of them when there are at most this many)")
    interior: int = param(8, domain="int", lo=0, hi=4096, doc="seeded interior points evaluated for it")
    quick_vertices: int = param(8, domain="int", lo=0, hi=4096, doc="vertices of --quick")
    quick_interior: int = param(4, domain="int", lo=0, hi=4096, doc="interior points of --quick")
    seed: int = param(29, domain="int", lo=0, doc="seed of the deviation design")
    search_iterations: int = param(6, domain="int", lo=1, hi=100, doc="directions of the destabilising-member search")
    search_bisections: int = param(12, domain="int", lo=1, hi=60, doc="bisection steps of the scale per direction")
    max_scale: float = param(2.0, domain="positive", doc="largest box scale the member search tries")
    lmi_time_limit_s: float = param(60.0, domain="positive", unit="s",
                                    doc="wall-clock limit of each lower-bound analysis (robust_stability of one "
                                        "family at one point); past it the bound is recorded as not obtained")
    quick_lmi_time_limit_s: float = param(60.0, domain="positive", unit="s", doc="lmi_time_limit_s of --quick")
    disk: bool = param(True, domain="bool", doc="worst-case disk margins at the plant input and output")
    response_t_final: float = param(120.0, domain="positive", unit="s",
                                    doc="horizon of the destabilising member's nonlinear time response")
    response_window_s: float = param(1.0, domain="positive", unit="s",
                                     doc="window of the peak envelope the time response is stored as")
    workers: int = param(2, domain="int", lo=1, hi=256, doc="workers of the local dask cluster (1 thread each); 1 "
                         "runs the points in this process")
