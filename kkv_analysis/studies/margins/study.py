"""Study: trim, linearisation and stability margins of the closed loop, at a nominal point and across sweeps.

At every operating point :func:`kkv_analysis.linear.operating_point.analyse_operating_point`
trims the loop (constant reference attitude, disturbance frozen), linearises
it, checks the poles rebuilt from the broken loops against the closed loop's
eigenvalues, checks nominal stability and then measures, at the plant input
(u, 3 channels) and the plant output (y = [xi, omega], 6 channels): the
loop-at-a-time gain, phase and delay margins with their frequencies, the
loop-at-a-time and multi-loop disk margins for each skew, the singular values
of S and T; and the disk margin for simultaneous input-and-output
perturbations. The report shows the nominal point in full (Bode, Nyquist,
sigma plots, tables), then each sweep (margins against the swept parameter,
with the thresholds), and the envelope where every margin meets its
threshold. ``run`` returns a :class:`~.result.MarginsResult`; its JSON holds one record per operating
point and the nominal point's linear models (so ``kkv render`` redraws every figure from it); ``<stem>-points.csv``
one row each; ``<stem>-nominal-lti.mat`` the linearised P and K at the nominal
trim (:func:`write_nominal_models`), for a cross-check in another tool.

Study file keys (``studies/margins.toml``):

* ``[study]``: ``kind = "margins"``, ``title``, ``disturbance`` (``"none"``
  or ``"constant"``: how d0 is frozen at trim), ``trim_tol`` (largest
  accepted trim residual), ``sigmas`` (disk-margin skews; 0 is always
  included), ``refine`` (refine each worst frequency beyond the grid),
  ``nominal_deg`` (the nominal ``[pitch, yaw, roll]`` reference attitude,
  deg);
* ``[study.frequency]``: ``min``, ``max`` [rad/s] and ``points`` of the log
  grid; ``quick_points`` for ``--quick``;
* ``[study.thresholds]``: ``gain_margin_db``, ``phase_margin_deg``,
  ``disk_alpha`` and, optionally, ``delay_margin_s``: a point is in the
  envelope when it trims, is nominally stable and every reduced margin
  (:data:`~kkv_analysis.linear.operating_point.WORST_KEYS`) meets its
  threshold;
* ``[base]``: the scenario (vehicle, gains, actuator, band);
* ``[[sweeps]]``: ``name``, ``description``, ``parameter`` and ``values``
  (a list, or a table ``{start, stop, num}``); ``parameter`` is either
  ``"reference.pitch_deg"``/``"reference.yaw_deg"``/``"reference.roll_deg"``
  (one component of the trim attitude, the others nominal) or a dotted
  scenario key (``"controller.k_xi"``, ``"observer.k_d"``, ``"actuator.a"``,
  ...), validated like any scenario value, or ``"observer.error_amplitude"``
  (rad/s, > 0): the STDO replaced by its describing-function equivalent at
  that error amplitude (:mod:`kkv_analysis.linear.describing`; the
  quasi-linear margins at a finite amplitude); ``abscissa = "dg_du"`` plots the
  sweep against the actuator slope measured at each trim (least over the
  axes) instead of the parameter; ``quick_values`` (default 2) is how many
  values ``--quick`` keeps (first and last, evenly in between);
* ``[[maps]]``: ``name``, ``description``, ``x`` and ``y`` (each a table
  ``{parameter, values}`` as in a sweep) and ``quick_values`` (per axis): the
  grid of every (x, y) pair, drawn as maps of the reduced margins with the
  threshold contour;
* ``[[alternatives]]``: ``name``, ``description``, ``overrides`` (a partial
  scenario, e.g. ``{method = "dobc"}``): other controllers analysed at the
  nominal attitude and compared with the base in the report;
  ``[study].gain_rule`` (``"matched"``, default, or ``"explicit"``) sets
  an alternative method's gains (e.g. the DOBC's) as in the method-comparison study
  (:func:`kkv_analysis.studies.method_comparison.study.apply_gain_rule`);
* ``[study].workers``: worker processes of the local dask cluster the
  operating points are spread over (default 2, this project's CI machine;
  1 runs them in this process). The cluster is the Monte Carlo study's
  (:func:`kkv_analysis.montecarlo.runner.dask_client`): local by default, a
  running scheduler with ``kkv run ... --scheduler tcp://host:8786`` (or
  ``DASK_SCHEDULER_ADDRESS``), whatever ``workers`` says.

``--quick`` keeps the balanced skew only, ``frequency.quick_points``
frequencies and ``quick_values`` values per sweep.

Resumable store: run with an output directory (``kkv run``), each point's
record is committed to ``<study>.sqlite`` (``<study>-quick.sqlite`` for
``--quick``) in that directory as it arrives (the Monte Carlo study's
:class:`~kkv_analysis.montecarlo.store.SampleStore`: SQLite, one transaction
per point, a digest per record), so an interrupted run resumes with the
points not yet stored. A record is keyed by its position and by the SHA-256
of its scenario and reference attitude; the store's fingerprint covers the
study's settings (frequencies, skews, trim, refinement, step) and every
point's key, so a store of another configuration is refused with what to do,
as the Monte Carlo study's is. The nominal point always runs again (its
linear models are drawn). A stored point gives the numbers it gave when it was
computed: the record is its :meth:`OperatingPoint.to_dict`, which is all the
study reads of it.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...closed_loop import build_closed_loop, structure_of
from ...errors import ConfigError, ParameterError
from ...limits import MAX_MAP_POINTS, MAX_STUDY_POINTS, check_size
from ...linear.describing import stdo_equivalent
from ...linear.nonlinear_delay import (
    delay_margin_verdict,
    largest_sample_period,
    nonlinear_delay_margin,
    perturbed_trim_scenario,
    sample_period_estimate,
    sample_period_verdict,
)
from ...linear.operating_point import (
    MarginSettings,
    OperatingPoint,
    analyse_operating_point,
)
from ...linear.trim import trim_scenario
from ...linear.trim import FALLBACK_ENGINE as TRIM_ENGINE
from ...parameters import from_mapping, shown
from ...report import fmt, provenance
from ...report.jsonio import dumps, to_jsonable
from ...scenario import Scenario, apply_overrides, deep_merge, scenario_from_mapping
from ..common import check_keys, choice, csv_cell, positive
from .config import MarginsFrequency, MarginsSettings, MarginsThresholds
from .result import (
    AMPLITUDE_PARAMETER,
    THRESHOLD_OF,
    AlternativeResult,
    FrequencyCheck,
    FrequencyGrid,
    MapResult,
    MarginsResult,
    NominalModels,
    NonlinearDelayRecord,
    PointRecord,
    Provenance,
    Settings,
    StudyInfo,
    SweepResult,
    Thresholds,
    Timings,
    criteria_of,
    display_value,
    point_entries,
    point_table,
)
from ..method_comparison.study import apply_gain_rule
from ..cluster_study import PointStore, run_nominal_and_points, store_file, store_files
from ..point_jobs import run_points
from ..protocol import StudyHooks

__all__ = [
    "AMPLITUDE_PARAMETER",
    "RESULT_TYPE",
    "THRESHOLD_OF",
    "EnvelopeMap",
    "MarginsConfig",
    "MarginsResult",
    "Sweep",
    "criteria_of",
    "display_value",
    "envelope_intervals",
    "load",
    "point_entries",
    "point_table",
    "render",
    "run",
    "summary_lines",
    "write_tables",
]

#: The typed result :func:`run` returns (:mod:`.result`); :func:`kkv_analysis.studies.load_result` decodes
#: ``<stem>.json`` into it.
RESULT_TYPE = MarginsResult

_TOP_KEYS = {"study", "base", "sweeps", "maps", "alternatives"}
_ALTERNATIVE_KEYS = {"name", "description", "overrides"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(MarginsSettings)} | {"frequency_check"}
_FREQ_KEYS = {f.name for f in dataclasses.fields(MarginsFrequency)}
_THRESHOLD_KEYS = {f.name for f in dataclasses.fields(MarginsThresholds)}
#: ``[study.frequency_check]`` (optional, parsed by :func:`_frequency_check`, documented in the key catalogue)
_FREQ_CHECK_KEYS = {"omega", "quick_omega", "input_amplitude", "output_amplitude_deg", "channels", "quick_channels",
                    "settle_periods", "fit_periods"}
_SWEEP_KEYS = {"name", "description", "parameter", "values", "abscissa", "quick_values"}
_MAP_KEYS = {"name", "description", "x", "y", "quick_values"}
ATTITUDE_PARAMETERS = {"reference.pitch_deg": 0, "reference.yaw_deg": 1, "reference.roll_deg": 2}
ABSCISSAE = ("value", "dg_du")

LABELS = {
    "gain_margin_db_input": "GM input [dB]", "gain_margin_db_output": "GM output [dB]",
    "phase_margin_deg_input": "PM input [deg]", "phase_margin_deg_output": "PM output [deg]",
    "delay_margin_s_input": "DM input [ms]", "delay_margin_s_output": "DM output [ms]",
    "disk_alpha_lat_input": "disk LAT input", "disk_alpha_lat_output": "disk LAT output",
    "disk_alpha_multi_input": "disk multi input", "disk_alpha_multi_output": "disk multi output",
    "disk_alpha_input_output": "disk in+out",
}


def _pick(n: int, quick: bool, quick_values: int) -> list[int]:
    """All of ``n`` indices, or with ``quick`` ``quick_values`` of them: first, last and evenly in between."""
    if not quick or n <= quick_values:
        return list(range(n))
    return sorted({int(round(k)) for k in np.linspace(0, n - 1, quick_values)})


@dataclass(frozen=True)
class Sweep:
    """One swept parameter: the scenario and trim attitude at each value."""

    name: str
    description: str
    parameter: str
    values: tuple[float, ...]
    abscissa: str
    quick_values: int
    points: tuple[tuple[Scenario, tuple[float, float, float]], ...]

    def selected(self, quick: bool) -> list[int]:
        """Indices of the values run (all; or ``quick_values`` of them with ``--quick``)."""
        return _pick(len(self.values), quick, self.quick_values)


@dataclass(frozen=True)
class EnvelopeMap:
    """Two parameters swept on a grid (e.g. pitch x yaw): ``points[j * len(x_values) + i]`` is (x_i, y_j)."""

    name: str
    description: str
    x_parameter: str
    x_values: tuple[float, ...]
    y_parameter: str
    y_values: tuple[float, ...]
    quick_values: int
    points: tuple[tuple[Scenario, tuple[float, float, float]], ...]

    def selected(self, quick: bool) -> list[tuple[int, int]]:
        """(i, j) index pairs run: all, or ``quick_values`` per axis with ``--quick``."""
        return [(i, j) for j in _pick(len(self.y_values), quick, self.quick_values)
                for i in _pick(len(self.x_values), quick, self.quick_values)]

    def point(self, i: int, j: int) -> tuple[Scenario, tuple[float, float, float]]:
        return self.points[j * len(self.x_values) + i]


@dataclass(frozen=True)
class FrequencyCheckConfig:
    """``[study.frequency_check]``: the nonlinear loop's frequency response at the nominal trim (validated).

    ``omega`` / ``quick_omega`` [rad/s]: the frequencies (one sine run each per channel) of a full and a
    ``--quick`` run; ``input_amplitude``: the sine on the
    plant input (``u`` units); ``output_amplitude_deg``: the sine on the measured attitude [deg];
    ``channels`` / ``quick_channels``: the axes injected on at both points (0, 1, 2: pitch, yaw, roll) in a
    full and a ``--quick`` run; ``settle_periods``, ``fit_periods``: how each run is read
    (:class:`~kkv_analysis.linear.frequency_estimate.SineExperiment`).
    """

    omega: tuple[float, ...]
    quick_omega: tuple[float, ...]
    input_amplitude: float
    output_amplitude_deg: float
    channels: tuple[int, ...] = (0, 1, 2)
    quick_channels: tuple[int, ...] = (0,)
    settle_periods: int = 3
    fit_periods: int = 2

    def selected(self, quick: bool) -> tuple[tuple[float, ...], tuple[int, ...]]:
        """(frequencies, channels) of a full or a ``--quick`` run."""
        return (self.quick_omega, self.quick_channels) if quick else (self.omega, self.channels)


def _frequencies(value: Any, path: str, source: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not 1 <= len(value) <= 64:
        raise ParameterError(f"{source}: {path} must be a list of 1 to 64 frequencies [rad/s]; got {shown(value)}")
    return tuple(positive(v, f"{path}[{k}]", source, unit="rad/s") for k, v in enumerate(value))


def _channels(value: Any, path: str, source: str) -> tuple[int, ...]:
    if (not isinstance(value, list) or not value or len(set(map(repr, value))) != len(value)
            or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 2 for v in value)):
        raise ParameterError(f"{source}: {path} must be a non-empty list of distinct axes 0, 1, 2 (pitch, yaw, roll); "
                             f"got {shown(value)}")
    return tuple(int(v) for v in value)


def _frequency_check(table: Any, source: str) -> FrequencyCheckConfig | None:
    """``[study.frequency_check]`` validated (None when absent)."""
    if table is None:
        return None
    where = "study.frequency_check"
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: {where} must be a table; got {shown(table)}")
    check_keys(table, _FREQ_CHECK_KEYS, where, source)
    for key in ("omega", "input_amplitude", "output_amplitude_deg"):
        if key not in table:
            raise ConfigError(f"{source}: missing key '{where}.{key}'")
    omega = _frequencies(table["omega"], f"{where}.omega", source)
    return FrequencyCheckConfig(
        omega=omega, quick_omega=_frequencies(table.get("quick_omega", list(omega)), f"{where}.quick_omega", source),
        input_amplitude=positive(table["input_amplitude"], f"{where}.input_amplitude", source, unit="u units"),
        output_amplitude_deg=positive(table["output_amplitude_deg"], f"{where}.output_amplitude_deg", source,
                                      unit="deg"),
        channels=_channels(table.get("channels", [0, 1, 2]), f"{where}.channels", source),
        quick_channels=_channels(table.get("quick_channels", [0]), f"{where}.quick_channels", source),
        settle_periods=_integer(table.get("settle_periods", 3), f"{where}.settle_periods", source, 0, 1000),
        fit_periods=_integer(table.get("fit_periods", 2), f"{where}.fit_periods", source, 1, 1000),
    )


@dataclass(frozen=True)
class MarginsConfig:
    """Validated content of a margins study file."""

    title: str
    base: Scenario
    nominal_deg: tuple[float, float, float]
    disturbance: str
    trim_tol: float
    sigmas: tuple[float, ...]
    refine: bool
    frequency: tuple[float, float, int, int]
    thresholds: dict[str, float]
    sweeps: tuple[Sweep, ...]
    maps: tuple[EnvelopeMap, ...]
    alternatives: tuple[tuple[str, str, Scenario], ...]
    workers: int
    source: str
    raw: bytes = b""
    frequency_check: FrequencyCheckConfig | None = None

    def settings(self, quick: bool) -> MarginSettings:
        """The analysis settings; ``--quick`` keeps the balanced skew only and ``quick_points`` frequencies."""
        lo, hi, n, nq = self.frequency
        return MarginSettings(omega=np.logspace(math.log10(lo), math.log10(hi), nq if quick else n),
                              sigmas=(0.0,) if quick else self.sigmas, disturbance=self.disturbance,
                              trim_tol=self.trim_tol, refine=self.refine)


# --------------------------------------------------------------------------- loading


def _angles(value: Any, path: str, source: str) -> tuple[float, float, float]:
    try:
        a = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        a = ()
    if len(a) != 3 or not all(math.isfinite(v) and -90.0 < v < 90.0 for v in a[:1]) or not all(map(math.isfinite, a)):
        raise ParameterError(
            f"{source}: {path} must be 3 finite angles [pitch, yaw, roll] deg with |pitch| < 90; got {shown(value)}")
    return a  # type: ignore[return-value]


def _integer(value: Any, path: str, source: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ParameterError(f"{source}: {path} must be an integer in [{lo}, {hi}]; got {shown(value)}")
    return value


def _values(value: Any, path: str, source: str) -> tuple[float, ...]:
    if isinstance(value, Mapping):
        check_keys(value, {"start", "stop", "num"}, path, source)
        missing = sorted({"start", "stop", "num"} - set(value))
        if missing:
            raise ConfigError(f"{source}: missing key '{path}.{missing[0]}'")
        num = _integer(value["num"], f"{path}.num", source, 1, 1000)
        try:
            vals = np.linspace(float(value["start"]), float(value["stop"]), num)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"{source}: {path}.start/stop must be numbers; got {shown(value)}") from None
    elif isinstance(value, (list, tuple)) and value:
        try:
            vals = np.array([float(v) for v in value])
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"{source}: {path} must be a list of numbers; got {shown(value)}") from None
    else:
        raise ParameterError(f"{source}: {path} must be a non-empty list of numbers or a table {{start, stop, num}}; "
                             f"got {shown(value)}")
    if not np.all(np.isfinite(vals)):
        raise ParameterError(f"{source}: {path} must be finite; got {shown(value)}")
    return tuple(float(v) for v in vals)


def _nested(path: str, value: float) -> dict:
    out: dict = {}
    node = out
    parts = path.split(".")
    for p in parts[:-1]:
        node[p] = {}
        node = node[p]
    node[parts[-1]] = value
    return out


def _check_parameter(parameter: str, where: str, source: str) -> str:
    if parameter.startswith("reference.") and parameter not in ATTITUDE_PARAMETERS:
        raise ParameterError(
            f"{source}: {where} = {parameter!r}: the trim reference is constant; sweep one of "
            f"{sorted(ATTITUDE_PARAMETERS)} or a plant, actuator, observer or controller parameter")
    return parameter


def _point(base_map: Mapping[str, Any], nominal: tuple[float, float, float], assignment: Mapping[str, float],
           where: str, source: str) -> tuple[Scenario, tuple[float, float, float]]:
    """The scenario and trim attitude with ``assignment`` ({parameter: value}) applied to the base and nominal."""
    ref = list(nominal)
    m: Mapping[str, Any] = base_map
    amplitude = None
    for parameter, v in assignment.items():
        if parameter in ATTITUDE_PARAMETERS:
            ref[ATTITUDE_PARAMETERS[parameter]] = v
        elif parameter == AMPLITUDE_PARAMETER:
            amplitude = v
        else:
            m = deep_merge(m, _nested(parameter, v))
    label = ", ".join(f"{k} = {v:g}" for k, v in assignment.items())
    try:
        scenario = scenario_from_mapping(m, source=source, prefix="base")
        if amplitude is not None:
            scenario = dataclasses.replace(scenario, observer=stdo_equivalent(scenario.observer, amplitude))
    except (ConfigError, ParameterError) as exc:
        raise type(exc)(f"{where} ({label}): {exc}") from None
    return scenario, _angles(ref, f"{where}.values ({label})", source)


def _sweep(entry: Mapping[str, Any], k: int, base_map: Mapping[str, Any], nominal: tuple[float, float, float],
           source: str) -> Sweep:
    where = f"sweeps[{k}]"
    check_keys(entry, _SWEEP_KEYS, where, source)
    for key in ("name", "parameter", "values"):
        if key not in entry:
            raise ConfigError(f"{source}: missing key '{where}.{key}'")
    name = str(entry["name"])
    parameter = _check_parameter(str(entry["parameter"]), f"{where}.parameter", source)
    values = _values(entry["values"], f"{where}.values", source)
    abscissa = choice(entry.get("abscissa", "value"), f"{where}.abscissa", source, ABSCISSAE)
    quick_values = _integer(entry.get("quick_values", 2), f"{where}.quick_values", source, 1, 1000)
    points = tuple(_point(base_map, nominal, {parameter: v}, where, source) for v in values)
    return Sweep(name=name, description=str(entry.get("description", "")), parameter=parameter, values=values,
                 abscissa=abscissa, quick_values=quick_values, points=points)


def _map(entry: Mapping[str, Any], k: int, base_map: Mapping[str, Any], nominal: tuple[float, float, float],
         source: str) -> EnvelopeMap:
    where = f"maps[{k}]"
    check_keys(entry, _MAP_KEYS, where, source)
    for key in ("name", "x", "y"):
        if key not in entry:
            raise ConfigError(f"{source}: missing key '{where}.{key}'")
    axes = []
    for ax in ("x", "y"):
        table = entry[ax]
        check_keys(table, {"parameter", "values"}, f"{where}.{ax}", source)
        for key in ("parameter", "values"):
            if key not in table:
                raise ConfigError(f"{source}: missing key '{where}.{ax}.{key}'")
        axes.append((_check_parameter(str(table["parameter"]), f"{where}.{ax}.parameter", source),
                     _values(table["values"], f"{where}.{ax}.values", source)))
    (xp, xv), (yp, yv) = axes
    if xp == yp:
        raise ConfigError(f"{source}: {where}: x and y must be different parameters; both are {xp!r}")
    quick_values = _integer(entry.get("quick_values", 2), f"{where}.quick_values", source, 1, 1000)
    try:
        check_size(f"{where}.x.values", "the map's points len(x.values) * len(y.values)", len(xv) * len(yv),
                   MAX_MAP_POINTS, got=f"{len(xv)} x {len(yv)} values", cost="each is trimmed and linearised")
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None
    points = tuple(_point(base_map, nominal, {xp: x, yp: y}, where, source) for y in yv for x in xv)
    return EnvelopeMap(name=str(entry["name"]), description=str(entry.get("description", "")), x_parameter=xp,
                       x_values=xv, y_parameter=yp, y_values=yv, quick_values=quick_values, points=points)


def _value_count(value: Any) -> int:
    """How many values a ``values`` entry declares (0 when malformed: its own check then names it)."""
    if isinstance(value, Mapping):
        num = value.get("num")
        return num if isinstance(num, int) and not isinstance(num, bool) and num > 0 else 0
    return len(value) if isinstance(value, (list, tuple)) else 0


def _check_point_count(sweeps: Any, maps: Any, source: str) -> None:
    """The operating points of every sweep and map together stay within ``limits.MAX_STUDY_POINTS``.

    Counted from the declarations, before any point is built (each is a
    validated scenario, and later a trim and a linearisation).
    """
    n_sweep, n_map = 0, 0
    try:
        for e in sweeps if isinstance(sweeps, list) else []:
            n_sweep += _value_count(e.get("values")) if isinstance(e, Mapping) else 0
        for k, e in enumerate(maps if isinstance(maps, list) else []):
            if isinstance(e, Mapping) and isinstance(e.get("x"), Mapping) and isinstance(e.get("y"), Mapping):
                nx, ny = _value_count(e["x"].get("values")), _value_count(e["y"].get("values"))
                check_size(f"maps[{k}].x.values", "the map's points len(x.values) * len(y.values)", nx * ny,
                           MAX_MAP_POINTS, got=f"{nx} x {ny} values", cost="each is trimmed and linearised")
                n_map += nx * ny
        check_size("sweeps and maps", "the operating points of all [[sweeps]] and [[maps]]", n_sweep + n_map,
                   MAX_STUDY_POINTS, cost="each is trimmed and linearised",
                   got=f"{len(sweeps) if isinstance(sweeps, list) else 0} sweeps ({n_sweep:,} points) and "
                       f"{len(maps) if isinstance(maps, list) else 0} maps ({n_map:,} points)")
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"") -> MarginsConfig:
    """Validate a parsed margins study file (every swept scenario is built and checked here)."""
    check_keys(mapping, _TOP_KEYS, "<top level>", source)
    check_keys(mapping["study"], _STUDY_KEYS, "study", source)  # a renamed key is named with its new name
    # [study.frequency_check] is parsed on its own (_frequency_check): the declared settings hold the rest
    st = from_mapping(MarginsSettings, {k: v for k, v in mapping["study"].items() if k != "frequency_check"},
                      source=source, prefix="study")
    base_map = copy.deepcopy(dict(mapping.get("base", {})))
    base = scenario_from_mapping(base_map, source=source, prefix="base")
    nominal = st.nominal_deg
    f = st.frequency
    lo, hi, n, nq = f.min, f.max, f.points, f.quick_points
    thresholds = st.thresholds.given()
    try:
        MarginSettings(omega=np.logspace(math.log10(lo), math.log10(hi), n), sigmas=st.sigmas,
                       disturbance=st.disturbance, trim_tol=st.trim_tol, refine=st.refine)
    except ParameterError as exc:
        raise ParameterError(f"{source}: study: {exc}") from None
    entries = mapping.get("sweeps", [])
    if not isinstance(entries, list):
        raise ConfigError(f"{source}: 'sweeps' must be an array of tables ([[sweeps]]); got {entries!r}")
    _check_point_count(entries, mapping.get("maps", []), source)
    sweeps = tuple(_sweep(e, k, base_map, nominal, source) for k, e in enumerate(entries))
    alt_entries = mapping.get("alternatives", [])
    if not isinstance(alt_entries, list):
        raise ConfigError(f"{source}: 'alternatives' must be an array of tables ([[alternatives]]); got {alt_entries!r}")
    rule = st.gain_rule
    alternatives = []
    for k, e in enumerate(alt_entries):
        where = f"alternatives[{k}]"
        check_keys(e, _ALTERNATIVE_KEYS, where, source)
        if "name" not in e:
            raise ConfigError(f"{source}: missing key '{where}.name'")
        ov = e.get("overrides", {})
        try:
            alt = scenario_from_mapping(apply_overrides(base_map, ov), source=source, prefix=f"{where}.overrides")
        except (ConfigError, ParameterError) as exc:
            raise type(exc)(f"{where}: {exc}") from None
        alt = apply_gain_rule(alt, rule, f"{where}.overrides", ov, source)
        alternatives.append((str(e["name"]), str(e.get("description", "")), alt))
    map_entries = mapping.get("maps", [])
    if not isinstance(map_entries, list):
        raise ConfigError(f"{source}: 'maps' must be an array of tables ([[maps]]); got {map_entries!r}")
    maps = tuple(_map(e, k, base_map, nominal, source) for k, e in enumerate(map_entries))
    names = [s.name for s in sweeps] + [m.name for m in maps] + [a[0] for a in alternatives]
    if len(set(names)) != len(names):
        raise ConfigError(f"{source}: sweep, map and alternative names must be unique; got {names}")
    return MarginsConfig(
        title=st.title, base=base, nominal_deg=nominal, disturbance=st.disturbance, trim_tol=st.trim_tol,
        sigmas=st.sigmas, refine=st.refine, frequency=(lo, hi, n, nq), thresholds=thresholds, sweeps=sweeps,
        maps=maps, alternatives=tuple(alternatives), source=source, raw=raw, workers=st.workers,
        frequency_check=_frequency_check(mapping["study"].get("frequency_check"), source),
    )


# --------------------------------------------------------------------------- envelope


def envelope_intervals(x: list[float], inside: list[bool]) -> list[tuple[float, float]]:
    """Maximal runs of consecutive sweep values inside the envelope, as (first, last) pairs."""
    runs, start, prev = [], None, None
    for xi, ok in zip(x, inside):
        if ok and start is None:
            start = xi
        if not ok and start is not None:
            runs.append((start, prev))
            start = None
        prev = xi
    if start is not None:
        runs.append((start, prev))
    return runs


def _dg_du_min(point: OperatingPoint) -> float | None:
    g = point.trim.get("dg_du") if point.trim else None
    return None if g is None else float(min(g))


# --------------------------------------------------------------------------- run


#: Keys every stored point record holds (besides ``index`` and ``outcome``): the point's key, its record
#: (:meth:`OperatingPoint.to_dict` as JSON text, key order kept) and its wall time [s] (console only).
STORE_RECORD_KEYS = ("key", "point", "elapsed_s")


def frequency_check_at_nominal(config: MarginsConfig, nominal: OperatingPoint, quick: bool) -> FrequencyCheck | None:
    """The nonlinear loop's loop-at-a-time responses at the nominal trim against the linearisation's
    (:func:`kkv_analysis.linear.frequency_estimate.loop_response_check`, at the plant input and at the measured
    attitude, on ``[study.frequency_check]``'s channels); None without that table or when the nominal point has no
    margins (not stable). The trim is found again as :func:`~kkv_analysis.linear.operating_point.analyse_operating_point`
    found it (same scenario, same solver: the same state); the linear loops are the nominal point's own."""
    fc = config.frequency_check
    if fc is None or not nominal.stable or nominal.L_i is None:
        return None
    from ...linear.frequency_estimate import DESCRIBES_WITHIN, SineExperiment, injected_loop, loop_response_check
    from ...linear.trim import trim_closed_loop

    s = trim_scenario(config.base, reference_deg=config.nominal_deg, disturbance=config.disturbance)
    loop = build_closed_loop(s)
    trim = trim_closed_loop(s, tol=config.trim_tol, loop=loop)
    system = injected_loop(loop)
    exp = SineExperiment(settle_periods=fc.settle_periods, fit_periods=fc.fit_periods)
    omega, chans = fc.selected(quick)
    checks = [
        loop_response_check(s, trim, nominal.L_i, loop, omega, point="input", channels=chans,
                            amplitude=fc.input_amplitude, experiment=exp, system=system),
        loop_response_check(s, trim, nominal.L_o, loop, omega, point="output", channels=chans,
                            amplitude=math.radians(fc.output_amplitude_deg), experiment=exp, system=system),
    ]
    return FrequencyCheck.of(checks, settle_periods=fc.settle_periods, fit_periods=fc.fit_periods,
                             describes_within=DESCRIBES_WITHIN)


def store_path(config: MarginsConfig, output_dir: str | Path, *, quick: bool = False) -> Path:
    """``<output_dir>/<study>.sqlite`` (``<study>-quick.sqlite`` for ``--quick``): the resumable store."""
    return store_file(config.source, output_dir, quick=quick)


def store_names(config: MarginsConfig) -> list[str]:
    """The store files this study keeps in the output directory (full and --quick)."""
    return store_files(config.source)


def point_key(scenario: Scenario, reference_deg) -> str:
    """SHA-256 of the canonical JSON of a point's scenario and reference attitude [deg]."""
    text = dumps({"scenario": scenario.to_dict(), "reference_deg": [float(v) for v in reference_deg]})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def store_identity(settings: MarginSettings, keys: list[str]) -> dict[str, Any]:
    """What fixes every record of a run (the store's fingerprint): the settings and each point's key."""
    return {"study": "margins", "settings": to_jsonable(dataclasses.asdict(settings)), "points": list(keys)}


@dataclass(frozen=True)
class StoredPoint:
    """An operating point read back from the store: its record (:meth:`OperatingPoint.to_dict`) and its wall
    time; what :func:`run` reads of a point (``to_dict``, ``trim``, ``elapsed_s``)."""

    record: dict
    elapsed_s: float

    @property
    def trim(self) -> dict:
        return self.record["trim"]

    def to_dict(self) -> dict:
        return copy.deepcopy(self.record)


def _stored_record(index: int, key: str, point: OperatingPoint) -> dict[str, Any]:
    return {"index": int(index), "outcome": point.status, "key": key, "elapsed_s": float(point.elapsed_s),
            "point": json.dumps(point.to_dict(), allow_nan=False)}


_LOOPS: dict[tuple, Any] = {}  # per process: one python-control loop per structure


def _analyse(job: tuple[Scenario, tuple[float, float, float], MarginSettings]) -> OperatingPoint:
    """One operating point (top level, so a worker process can run it); loops are reused per structure."""
    scenario, ref, settings = job
    ts = trim_scenario(scenario, reference_deg=ref, disturbance=settings.disturbance)
    key = structure_of(ts)
    if key not in _LOOPS:
        _LOOPS[key] = build_closed_loop(ts)
    return analyse_operating_point(scenario, reference_deg=ref, settings=settings, loop=_LOOPS[key])


def _analyse_remote(job: tuple[Scenario, tuple[float, float, float], MarginSettings]) -> OperatingPoint:
    """:func:`_analyse` without the LTI models (python-control's StateSpace does not pickle; only the
    nominal point's models are drawn, and the nominal point runs in this process)."""
    point = _analyse(job)
    point.P = point.K = point.L_i = point.L_o = None
    return point


def _analyse_all(jobs: list, labels: list[str], workers: int, progress,
                 scheduler: str | None = None, sink: Callable[[int, OperatingPoint], None] | None = None,
                 ) -> list[OperatingPoint]:
    """Every job, in order, in this process or on the Monte Carlo study's dask cluster
    (:func:`~..point_jobs.run_points`); each worker builds its own loops and returns its points without their
    LTI models (:func:`_analyse_remote`)."""
    return run_points(_analyse, jobs, labels, workers=workers, progress=progress, scheduler=scheduler, sink=sink,
                      remote=_analyse_remote)


def _point_store(config: MarginsConfig, quick: bool, settings: MarginSettings, jobs: list,
                 output_dir: str | Path) -> PointStore:
    """How the run keeps its points in ``output_dir`` (module docstring): keyed by each point's scenario and
    attitude, the store's fingerprint taken of the settings and every key."""
    keys = [point_key(scenario, ref) for scenario, ref, _ in jobs]
    return PointStore(path=store_path(config, output_dir, quick=quick), identity=store_identity(settings, keys),
                      source=config.source, required=STORE_RECORD_KEYS, keys=keys, encode=_stored_record,
                      decode=lambda r: StoredPoint(record=json.loads(r["point"]), elapsed_s=float(r["elapsed_s"])))


#: the nonlinear delay margin's run at the nominal trim: the start off the trim on every axis [deg], the horizon
#: and the stability window [s] (:func:`~kkv_analysis.linear.nonlinear_delay.loop_holds`), the bisection's tolerance
#: [s] and its upper end as a multiple of the linear delay margin
NL_DELAY_OFFSET_DEG, NL_DELAY_HORIZON_S, NL_DELAY_WINDOW_S = 0.5, 6.0, 1.5
NL_DELAY_TOLERANCE_S, NL_DELAY_UPPER_FACTOR = 1e-4, 4.0


def nonlinear_delay_at_nominal(base, nominal_deg, disturbance: str, nominal: PointRecord,
                               search: str = "delay") -> NonlinearDelayRecord | None:
    """The nonlinear loop's delay margin at the nominal trim beside the linear one (None when the nominal point
    has no linear delay margin: not stable, or no finite margin to bracket against).

    ``search = "sample_period"``: on the same run, the largest sample period of the observer and the law beside
    its linear estimate ``2 tau_m`` (:func:`~kkv_analysis.linear.nonlinear_delay.largest_sample_period`),
    searched up to :data:`NL_DELAY_UPPER_FACTOR` times the estimate to the same tolerance.
    """
    linear = nominal.worst.delay_margin_s_input if nominal.stable else None
    if linear is None or not (math.isfinite(linear) and linear > 0.0):
        return None
    s = perturbed_trim_scenario(base, nominal_deg, disturbance=disturbance, offset_deg=NL_DELAY_OFFSET_DEG,
                                t_final=NL_DELAY_HORIZON_S)
    if search == "delay":
        predicted, bisect, verdict = float(linear), nonlinear_delay_margin, delay_margin_verdict
    elif search == "sample_period":
        predicted, bisect, verdict = sample_period_estimate(linear), largest_sample_period, sample_period_verdict
    else:
        raise ValueError(f"nonlinear_delay_at_nominal: search must be 'delay' or 'sample_period'; got {search!r}")
    found = bisect(s, upper_s=NL_DELAY_UPPER_FACTOR * predicted, tolerance_s=NL_DELAY_TOLERANCE_S,
                   window_s=NL_DELAY_WINDOW_S)
    describes, sentence = verdict(float(linear), found)
    return NonlinearDelayRecord(
        holds_at_s=found.holds_at, fails_at_s=found.fails_at if found.found else None,
        tolerance_s=found.tolerance, upper_s=found.upper, evaluations=found.evaluations, failure=found.failure,
        offset_deg=NL_DELAY_OFFSET_DEG, horizon_s=NL_DELAY_HORIZON_S, linear_s=predicted, describes=describes,
        sentence=sentence)


def run(config: MarginsConfig, *, quick: bool = False,
        progress: Callable[[str, int, int, float, float], None] | None = None,
        scheduler: str | None = None, output_dir: str | Path | None = None) -> MarginsResult:
    """The nominal point, every sweep, map and alternative, as a :class:`~.result.MarginsResult`
    (with the nominal point's linear models, for the figures and the ``.mat`` export).

    ``progress(name, k, n, t, t_final)`` is called before (``t = 0``) and
    after (``t = t_final = 1``) each point; a progress object with a
    ``points(label, done, total, rate)`` method (the CLI's) gets that instead.
    ``scheduler`` is the address of a running dask scheduler (``kkv run --scheduler``) to run the points
    on; default: ``DASK_SCHEDULER_ADDRESS``, else a local cluster of ``[study].workers`` processes (see
    :func:`_analyse_all`). ``output_dir``: the directory of the resumable store (module docstring); none by
    default (every point runs).

    Raises
    ------
    ConfigError
        The store in ``output_dir`` belongs to another configuration.
    """
    t0 = time.perf_counter()
    settings = config.settings(quick)
    jobs = [(config.base, config.nominal_deg, settings)]
    labels = ["nominal"]
    for sweep in config.sweeps:
        for i in sweep.selected(quick):
            scenario, ref = sweep.points[i]
            jobs.append((scenario, ref, settings))
            labels.append(f"{sweep.name} = {sweep.values[i]:g}")
    for emap in config.maps:
        for i, j in emap.selected(quick):
            scenario, ref = emap.point(i, j)
            jobs.append((scenario, ref, settings))
            labels.append(f"{emap.name} ({emap.x_values[i]:g}, {emap.y_values[j]:g})")
    for name, _, scenario in config.alternatives:
        jobs.append((scenario, config.nominal_deg, settings))
        labels.append(name)
    store = None if output_dir is None else _point_store(config, quick, settings, jobs, output_dir)
    points = run_nominal_and_points(_analyse, jobs, labels, workers=config.workers, progress=progress,
                                    scheduler=scheduler, store=store, remote=_analyse_remote)
    nominal = points.nominal  # analysed in this process: its LTI models are drawn
    done = [nominal, *points.rest]
    th = Thresholds.from_mapping(config.thresholds)
    sweeps_out, pos = [], 1
    for sweep in config.sweeps:
        idx = sweep.selected(quick)
        pts = done[pos:pos + len(idx)]
        pos += len(idx)
        records = []
        for i, p in zip(idx, pts):
            x = sweep.values[i] if sweep.abscissa == "value" else _dg_du_min(p)
            records.append(PointRecord.from_point(p, th, value=sweep.values[i], x=x))
        xs = [r.x for r in records]
        inside = [r.in_envelope for r in records]
        sweeps_out.append(SweepResult(
            name=sweep.name, description=sweep.description, parameter=sweep.parameter, abscissa=sweep.abscissa,
            values=tuple(sweep.values[i] for i in idx), points=tuple(records),
            envelope=tuple((float(a), float(b)) for a, b in envelope_intervals(
                [x if x is not None else math.nan for x in xs], inside)),
        ))
    maps_out = []
    for emap in config.maps:
        idx = emap.selected(quick)
        pts = done[pos:pos + len(idx)]
        pos += len(idx)
        records = [PointRecord.from_point(p, th, x=emap.x_values[i], y=emap.y_values[j])
                   for (i, j), p in zip(idx, pts)]
        maps_out.append(MapResult(
            name=emap.name, description=emap.description, x_parameter=emap.x_parameter, y_parameter=emap.y_parameter,
            x_values=tuple(sorted({emap.x_values[i] for i, _ in idx})),
            y_values=tuple(sorted({emap.y_values[j] for _, j in idx})),
            points=tuple(records), inside=sum(r.in_envelope for r in records),
        ))
    alternatives_out = []
    for (name, description, scenario), p in zip(config.alternatives, done[pos:]):
        alternatives_out.append(AlternativeResult(name=name, description=description, method=scenario.method,
                                                  record=PointRecord.from_point(p, th)))
    pos += len(config.alternatives)
    assert pos == len(done)
    point_times = [p.elapsed_s for p in done]
    omega = settings.omega
    return MarginsResult(
        study=StudyInfo(title=config.title, source=config.source, quick=quick, n_points=len(done)),
        settings=Settings(
            disturbance=settings.disturbance, trim_tol=settings.trim_tol, sigmas=tuple(settings.sigmas),
            refine=settings.refine, eps=settings.eps,
            frequency=FrequencyGrid(min=float(omega[0]), max=float(omega[-1]), points=int(omega.size),
                                    values=tuple(float(w) for w in omega)),
            nominal_deg=tuple(config.nominal_deg),
        ),
        thresholds=th,
        nominal=PointRecord.from_point(nominal, th),
        sweeps=tuple(sweeps_out),
        maps=tuple(maps_out),
        alternatives=tuple(alternatives_out),
        # the linearisation is of the python-control interconnect, and a trim's fallback simulation steps it too
        provenance=Provenance.of(provenance(config.raw), engine=TRIM_ENGINE),
        nominal_models=NominalModels.of(nominal),
        nonlinear_delay=nonlinear_delay_at_nominal(config.base, config.nominal_deg, settings.disturbance,
                                                   PointRecord.from_point(nominal, th)),
        largest_sample_period=nonlinear_delay_at_nominal(config.base, config.nominal_deg, settings.disturbance,
                                                         PointRecord.from_point(nominal, th), "sample_period"),
        base_scenario=config.base.to_dict(),
        # timings go to the console (summary_lines), not into the report or its JSON: the same inputs give the
        # same bytes
        frequency_check=frequency_check_at_nominal(config, nominal, quick),
        timings=Timings(wall_s=time.perf_counter() - t0, point_s_mean=float(np.mean(point_times)),
                        point_s_max=float(np.max(point_times))),
    )


# --------------------------------------------------------------------------- tables and summary


def table_names(stem: str) -> list[str]:
    """The files :func:`write_tables` may write (checked by the CLI before any work)."""
    return [f"{stem}-points.csv", f"{stem}-nominal-lti.mat"]


def write_tables(result: MarginsResult, out_dir: Path, stem: str) -> list[Path]:
    """``<stem>-points.csv``: one row per operating point (status, trim residual, reduced margins, envelope);
    and, when the nominal point was linearised, ``<stem>-nominal-lti.mat`` (:func:`write_nominal_models`)."""
    import csv
    import io

    from ...report import atomic_write_text

    rows = point_table(result)
    cols = list(rows[0])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([csv_cell(r[c]) for c in cols])
    path = Path(out_dir) / f"{stem}-points.csv"
    atomic_write_text(path, buf.getvalue())
    paths = [path]
    if result.nominal_models is not None:
        paths.append(write_nominal_models(result.nominal_models, result.nominal.reference_deg,
                                          Path(out_dir) / f"{stem}-nominal-lti.mat"))
    return paths


def write_nominal_models(models: NominalModels, reference_deg, path: Path) -> Path:
    """The linearised plant and controller side at the nominal trim, as a MATLAB v5 ``.mat`` file.

    For a cross-check in other tools (MATLAB ``diskmargin(P, C)``, Julia
    RobustAndOptimalControl, python-control): ``P_A, P_B, P_C, P_D`` (u ->
    [xi, omega]) and ``K_A, K_B, K_C, K_D`` ([xi, omega] -> u) with the
    project's sign, **u = +K y** (so ``C = -K`` is the controller in the usual
    negative-feedback convention and ``L_i = C P``), frozen states already
    removed; the state, input and output names as cell arrays; the trim
    attitude ``reference_deg``. The matrices are the result's
    (:class:`~kkv_analysis.studies.margins.result.NominalModels`, the same
    numbers as in the JSON). Written with :func:`scipy.io.savemat` into
    memory, then atomically (:func:`kkv_analysis.report.atomic_write_bytes`).
    """
    import io

    from scipy.io import savemat

    from ...report import atomic_write_bytes

    data = {}
    for name, rec in (("P", models.P), ("K", models.K)):
        data.update({f"{name}_{m}": a for m, a in zip("ABCD", rec.matrices())})
        data[f"{name}_states"] = np.array(list(rec.states), dtype=object)
        data[f"{name}_inputs"] = np.array(list(rec.inputs), dtype=object)
        data[f"{name}_outputs"] = np.array(list(rec.outputs), dtype=object)
    data["reference_deg"] = np.asarray(reference_deg, dtype=float)
    data["sign_convention"] = "u = +K y; negative-feedback controller C = -K; L_i = C P, L_o = P C"
    buf = io.BytesIO()
    savemat(buf, data, do_compression=True)
    raw = bytearray(buf.getvalue())
    # the MAT-file header's 116 bytes of text carry savemat's creation time: write a fixed text instead, so that
    # the same inputs give the same bytes (the header text is free-form; readers skip it)
    text = b"MATLAB 5.0 MAT-file, written by kkv-analysis: P and K of the KKV attitude loop at the nominal trim"
    raw[:116] = text.ljust(116, b" ")
    return atomic_write_bytes(path, bytes(raw))


def summary_lines(result: MarginsResult) -> list[str]:
    """What the CLI prints at the end: the nominal margins, each sweep's envelope, maps, alternatives, timings."""
    nom = result.nominal
    lines = [f"  nominal {list(nom.reference_deg)} deg: {nom.status}"
             + ("" if not nom.stable else
                ", " + ", ".join(f"{LABELS[k]} {fmt(display_value(k, nom.worst[k]), 3)}" for k in
                                 ("gain_margin_db_input", "phase_margin_deg_input", "disk_alpha_multi_input",
                                  "disk_alpha_input_output")))]
    for sw in result.sweeps:
        env = sw.envelope
        lines.append(f"  sweep {sw.name}: {len(sw.points)} points, "
                     + (f"envelope {', '.join(f'[{fmt(a, 3)}, {fmt(b, 3)}]' for a, b in env)}" if env else
                        "no point meets every threshold"))
    for m in result.maps:
        lines.append(f"  map {m.name}: {len(m.points)} points, {m.inside} inside the envelope")
    for a in result.alternatives:
        r = a.record
        lines.append(f"  alternative {a.name}: {r.status}"
                     + (f", disk in+out {fmt(r.worst.disk_alpha_input_output, 3)}, "
                        f"{r.n_met}/{len(r.criteria)} criteria met" if r.stable else ""))
    t = result.timings
    if t is not None:
        lines.append(f"  {result.study.n_points} operating points, {fmt(t.point_s_mean, 3)} s each on average "
                     f"(slowest {fmt(t.point_s_max, 3)} s), {fmt(t.wall_s, 3)} s in all")
    return lines


def render(result: MarginsResult, path: str | Path) -> Path:
    """Write the margins report (PDF) to ``path`` (:func:`kkv_analysis.studies.margins.report.render`)."""
    from .report import render as render_report

    return render_report(result, path)


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(table_names=table_names, write_tables=write_tables, summary_lines=summary_lines,
                   run_takes_scheduler=True, run_takes_output_dir=True, store_names=store_names)
