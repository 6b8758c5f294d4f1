"""The margins study's ``[study]`` settings, declared (the key reference and the schema are generated from them,
:mod:`kkv_analysis.studies.keys`).

Three kinds of keys have no fixed shape or may be absent, so they are plain fields checked by ``_check`` (and
documented in :data:`kkv_analysis.studies.keys._PLAIN_FIELDS`): the list of disk-margin skews ``sigmas`` (any
length) and the four optional thresholds (a threshold not given is not tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...linear.trim import DISTURBANCE_MODES
from ...parameters import Validated, check_value, param, shown
from ..method_comparison.config import GAIN_RULES

__all__ = ["MarginsFrequency", "MarginsSettings", "MarginsThresholds"]


@dataclass(frozen=True)
class MarginsFrequency(Validated):
    """``[study.frequency]``: the log-spaced frequency grid of every margin."""

    section = "study.frequency"
    min: float = param(1e-3, domain="positive", unit="rad/s", doc="lowest frequency of the grid")
    max: float = param(1e3, domain="positive", unit="rad/s", doc="highest frequency of the grid (> min)")
    points: int = param(241, domain="int", lo=3, hi=100_000, doc="log-spaced grid points")
    quick_points: int = param(61, domain="int", lo=3, hi=100_000, doc="grid points of --quick")

    def _check(self) -> None:
        if not self.max > self.min:
            self._fail("max", f"must exceed study.frequency.min; got {self.max!r} <= {self.min!r}")


#: The thresholds' units, in the order the reference lists them.
THRESHOLD_UNITS = {"gain_margin_db": "dB", "phase_margin_deg": "deg", "delay_margin_s": "s", "disk_alpha": ""}


@dataclass(frozen=True)
class MarginsThresholds(Validated):
    """``[study.thresholds]``: what each margin must reach; a threshold not given is not tested."""

    section = "study.thresholds"
    gain_margin_db: float | None = None
    phase_margin_deg: float | None = None
    delay_margin_s: float | None = None
    disk_alpha: float | None = None

    def _check(self) -> None:
        for name, unit in THRESHOLD_UNITS.items():
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, check_value(f"{self.section}.{name}", v, domain="positive", unit=unit))

    def given(self) -> dict[str, float]:
        """The thresholds given, by name (sorted)."""
        return {k: getattr(self, k) for k in sorted(THRESHOLD_UNITS) if getattr(self, k) is not None}


@dataclass(frozen=True)
class MarginsSettings(Validated):
    """The ``[study]`` table of a margins study file."""

    section = "study"
    kind: str = param("margins", domain="choice", choices=("margins",), doc="study kind")
    title: str = param("Stability margins", domain="text", doc="report title")
    nominal_deg: tuple[float, float, float] = param((10.0, 10.0, 0.0), shape=(3,), unit="deg",
                                                    doc="nominal trim attitude [pitch, yaw, roll], |pitch| < 90")
    disturbance: str = param("constant", domain="choice", choices=DISTURBANCE_MODES,
                             doc="disturbance at trim: none, or frozen at its bias")
    trim_tol: float = param(1e-9, domain="positive", doc="largest accepted trim residual")
    sigmas: tuple[float, ...] = (0.0,)
    refine: bool = param(True, domain="bool", doc="refine the worst disk-margin frequency beyond the grid")
    workers: int = param(2, domain="int", lo=1, hi=256,
                         doc="worker processes of the local dask cluster for the points (1: in this process; "
                             "--scheduler: a running cluster)")
    gain_rule: str = param("matched", domain="choice", choices=GAIN_RULES,
                           doc="gains of an alternative method with a matching rule, e.g. the DOBC (as in the "
                               "comparison study)")
    frequency: MarginsFrequency = param(MarginsFrequency(), doc="the frequency grid")
    thresholds: MarginsThresholds = param(MarginsThresholds(), doc="the margin thresholds")

    def _check(self) -> None:
        if not -90.0 < self.nominal_deg[0] < 90.0:
            self._fail("nominal_deg", f"must be 3 finite angles [pitch, yaw, roll] deg with |pitch| < 90; got "
                                      f"{shown(list(self.nominal_deg))}")
        sig = self.sigmas
        if not isinstance(sig, (list, tuple)) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in sig):
            self._fail("sigmas", f"must be a list of numbers (skews in [-2, 2]); got {shown(sig)}")
        object.__setattr__(self, "sigmas", tuple(float(x) for x in sig))
