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
threshold. The JSON holds one record per operating point.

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
* ``[study].workers``: processes the operating points are spread over
  (default 2, this project's CI machine; 1 runs them in this process).

``--quick`` keeps the balanced skew only, ``frequency.quick_points``
frequencies and ``quick_values`` values per sweep.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..closed_loop import build_closed_loop, structure_of
from ..errors import ConfigError, ParameterError
from ..linear.operating_point import (
    INPUT_CHANNELS, OUTPUT_CHANNELS, WORST_KEYS, MarginSettings, OperatingPoint, analyse_operating_point,
)
from ..linear.describing import stdo_equivalent
from ..linear.trim import DISTURBANCE_MODES, trim_scenario
from ..report import Document, figure_svg, fmt, provenance
from ..scenario import Scenario, deep_merge, scenario_from_mapping
from . import margins_figures as figs
from .common import check_keys, choice, positive

__all__ = ["MarginsConfig", "Sweep", "load", "run", "render", "write_tables", "summary_lines", "criteria_of",
           "envelope_intervals"]

_TOP_KEYS = {"study", "base", "sweeps", "maps"}
_STUDY_KEYS = {
    "kind", "title", "disturbance", "trim_tol", "sigmas", "refine", "nominal_deg", "frequency", "thresholds", "workers",
}
_FREQ_KEYS = {"min", "max", "points", "quick_points"}
_THRESHOLD_KEYS = {"gain_margin_db", "phase_margin_deg", "disk_alpha", "delay_margin_s"}
_SWEEP_KEYS = {"name", "description", "parameter", "values", "abscissa", "quick_values"}
_MAP_KEYS = {"name", "description", "x", "y", "quick_values"}
ATTITUDE_PARAMETERS = {"reference.pitch_deg": 0, "reference.yaw_deg": 1, "reference.roll_deg": 2}
#: Sweep parameter: the STDO replaced by its describing-function equivalent at this error amplitude [rad/s]
#: (:func:`kkv_analysis.linear.describing.stdo_equivalent`).
AMPLITUDE_PARAMETER = "observer.error_amplitude"
ABSCISSAE = ("value", "dg_du")

#: Which reduced margin each threshold tests (the envelope's criteria).
THRESHOLD_OF = {
    "gain_margin_db_input": "gain_margin_db", "gain_margin_db_output": "gain_margin_db",
    "phase_margin_deg_input": "phase_margin_deg", "phase_margin_deg_output": "phase_margin_deg",
    "delay_margin_s_input": "delay_margin_s", "delay_margin_s_output": "delay_margin_s",
    "disk_alpha_lat_input": "disk_alpha", "disk_alpha_lat_output": "disk_alpha",
    "disk_alpha_multi_input": "disk_alpha", "disk_alpha_multi_output": "disk_alpha",
    "disk_alpha_input_output": "disk_alpha",
}
assert set(THRESHOLD_OF) == set(WORST_KEYS)

LABELS = {
    "gain_margin_db_input": "GM input [dB]", "gain_margin_db_output": "GM output [dB]",
    "phase_margin_deg_input": "PM input [deg]", "phase_margin_deg_output": "PM output [deg]",
    "delay_margin_s_input": "DM input [ms]", "delay_margin_s_output": "DM output [ms]",
    "disk_alpha_lat_input": "disk LAT input", "disk_alpha_lat_output": "disk LAT output",
    "disk_alpha_multi_input": "disk multi input", "disk_alpha_multi_output": "disk multi output",
    "disk_alpha_input_output": "disk in+out",
}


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
        n = len(self.values)
        if not quick or n <= self.quick_values:
            return list(range(n))
        return sorted({int(round(k)) for k in np.linspace(0, n - 1, self.quick_values)})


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
        def pick(n: int) -> list[int]:
            if not quick or n <= self.quick_values:
                return list(range(n))
            return sorted({int(round(k)) for k in np.linspace(0, n - 1, self.quick_values)})

        return [(i, j) for j in pick(len(self.y_values)) for i in pick(len(self.x_values))]

    def point(self, i: int, j: int) -> tuple[Scenario, tuple[float, float, float]]:
        return self.points[j * len(self.x_values) + i]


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
    workers: int
    source: str
    raw: bytes = b""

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
            f"{source}: {path} must be 3 finite angles [pitch, yaw, roll] deg with |pitch| < 90; got {value!r}")
    return a  # type: ignore[return-value]


def _integer(value: Any, path: str, source: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ParameterError(f"{source}: {path} must be an integer in [{lo}, {hi}]; got {value!r}")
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
        except (TypeError, ValueError):
            raise ParameterError(f"{source}: {path}.start/stop must be numbers; got {value!r}") from None
    elif isinstance(value, (list, tuple)) and value:
        try:
            vals = np.array([float(v) for v in value])
        except (TypeError, ValueError):
            raise ParameterError(f"{source}: {path} must be a list of numbers; got {value!r}") from None
    else:
        raise ParameterError(f"{source}: {path} must be a non-empty list of numbers or a table {{start, stop, num}}; "
                             f"got {value!r}")
    if not np.all(np.isfinite(vals)):
        raise ParameterError(f"{source}: {path} must be finite; got {value!r}")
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
    points = tuple(_point(base_map, nominal, {xp: x, yp: y}, where, source) for y in yv for x in xv)
    return EnvelopeMap(name=str(entry["name"]), description=str(entry.get("description", "")), x_parameter=xp,
                       x_values=xv, y_parameter=yp, y_values=yv, quick_values=quick_values, points=points)


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"") -> MarginsConfig:
    """Validate a parsed margins study file (every swept scenario is built and checked here)."""
    check_keys(mapping, _TOP_KEYS, "<top level>", source)
    study = mapping["study"]
    check_keys(study, _STUDY_KEYS, "study", source)
    base_map = copy.deepcopy(dict(mapping.get("base", {})))
    base = scenario_from_mapping(base_map, source=source, prefix="base")
    nominal = _angles(study.get("nominal_deg", [10.0, 10.0, 0.0]), "study.nominal_deg", source)
    disturbance = choice(study.get("disturbance", "constant"), "study.disturbance", source, DISTURBANCE_MODES)
    trim_tol = positive(study.get("trim_tol", 1e-9), "study.trim_tol", source, unit="")
    sig = study.get("sigmas", [0.0])
    if not isinstance(sig, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in sig):
        raise ParameterError(f"{source}: study.sigmas must be a list of numbers (skews in [-2, 2]); got {sig!r}")
    refine = study.get("refine", True)
    if not isinstance(refine, bool):
        raise ParameterError(f"{source}: study.refine must be true or false; got {refine!r}")
    freq = study.get("frequency", {})
    check_keys(freq, _FREQ_KEYS, "study.frequency", source)
    lo = positive(freq.get("min", 1e-3), "study.frequency.min", source, unit="rad/s")
    hi = positive(freq.get("max", 1e3), "study.frequency.max", source, unit="rad/s")
    if not hi > lo:
        raise ParameterError(f"{source}: study.frequency.max must exceed study.frequency.min; got {hi!r} <= {lo!r}")
    n = _integer(freq.get("points", 241), "study.frequency.points", source, 3, 100_000)
    nq = _integer(freq.get("quick_points", 61), "study.frequency.quick_points", source, 3, 100_000)
    th = study.get("thresholds", {})
    check_keys(th, _THRESHOLD_KEYS, "study.thresholds", source)
    thresholds = {}
    for key in sorted(_THRESHOLD_KEYS):
        if key in th:
            thresholds[key] = positive(th[key], f"study.thresholds.{key}", source, unit="")
    try:
        MarginSettings(omega=np.logspace(math.log10(lo), math.log10(hi), n), sigmas=tuple(sig),
                       disturbance=disturbance, trim_tol=trim_tol, refine=refine)
    except ParameterError as exc:
        raise ParameterError(f"{source}: study: {exc}") from None
    entries = mapping.get("sweeps", [])
    if not isinstance(entries, list):
        raise ConfigError(f"{source}: 'sweeps' must be an array of tables ([[sweeps]]); got {entries!r}")
    sweeps = tuple(_sweep(e, k, base_map, nominal, source) for k, e in enumerate(entries))
    map_entries = mapping.get("maps", [])
    if not isinstance(map_entries, list):
        raise ConfigError(f"{source}: 'maps' must be an array of tables ([[maps]]); got {map_entries!r}")
    maps = tuple(_map(e, k, base_map, nominal, source) for k, e in enumerate(map_entries))
    names = [s.name for s in sweeps] + [m.name for m in maps]
    if len(set(names)) != len(names):
        raise ConfigError(f"{source}: sweep and map names must be unique; got {names}")
    return MarginsConfig(
        title=str(study.get("title", "Stability margins")), base=base, nominal_deg=nominal, disturbance=disturbance,
        trim_tol=trim_tol, sigmas=tuple(float(x) for x in sig), refine=refine, frequency=(lo, hi, n, nq),
        thresholds=thresholds, sweeps=sweeps, maps=maps, source=source, raw=raw,
        workers=_integer(study.get("workers", 2), "study.workers", source, 1, 256),
    )


# --------------------------------------------------------------------------- envelope


def criteria_of(worst: Mapping[str, float | None], thresholds: Mapping[str, float]) -> dict[str, bool] | None:
    """Pass/fail of every thresholded reduced margin (None when the point has no margins)."""
    if any(worst.get(k) is None for k in WORST_KEYS):
        return None
    out = {}
    for key in WORST_KEYS:
        th = thresholds.get(THRESHOLD_OF[key])
        if th is None:
            continue
        v = float(worst[key])
        out[key] = bool(v >= th)
    return out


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


def _record(point: OperatingPoint, thresholds: Mapping[str, float], **extra) -> dict:
    rec = point.to_dict()
    crit = criteria_of(rec["worst"], thresholds)
    rec["criteria"] = crit
    rec["in_envelope"] = bool(crit is not None and all(crit.values()))
    rec["failing"] = [] if crit is None else [k for k, ok in crit.items() if not ok]
    rec.update(extra)
    return rec


def _dg_du_min(point: OperatingPoint) -> float | None:
    g = point.trim.get("dg_du") if point.trim else None
    return None if g is None else float(min(g))


# --------------------------------------------------------------------------- run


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


def _analyse_all(jobs: list, labels: list[str], workers: int, progress) -> list[OperatingPoint]:
    """Every job, in order: in this process (``workers = 1``) or on a pool of ``workers`` processes.

    The pool uses the ``spawn`` start method (no fork of a process that may
    hold threads); each worker builds its own loops. On an interrupt or an
    error the pending points are cancelled before the exception propagates.
    """
    n = len(jobs)
    if workers <= 1 or n <= 1:
        out = []
        for k, job in enumerate(jobs):
            if progress is not None:
                progress(labels[k], k, n, 0.0, 1.0)
            out.append(_analyse(job))
            if progress is not None:
                progress(labels[k], k, n, 1.0, 1.0)
        return out
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from concurrent.futures.process import BrokenProcessPool

    results: list[OperatingPoint | None] = [None] * n
    pool = ProcessPoolExecutor(max_workers=min(workers, n), mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = {pool.submit(_analyse_remote, job): k for k, job in enumerate(jobs)}
        for done, fut in enumerate(as_completed(futures)):
            k = futures[fut]
            results[k] = fut.result()
            if progress is not None:
                progress(labels[k], done, n, 1.0, 1.0)
    except BrokenProcessPool as exc:
        # e.g. a script without an `if __name__ == "__main__":` guard (spawn re-imports it), or a killed worker
        import sys

        todo = [k for k in range(n) if results[k] is None]
        print(f"kkv: the worker pool failed ({exc}); analysing the {len(todo)} remaining points in this process",
              file=sys.stderr)
        for k in todo:
            results[k] = _analyse(jobs[k])
            if progress is not None:
                progress(labels[k], k, n, 1.0, 1.0)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return results  # type: ignore[return-value]


def _point_progress(progress: Any, total: int) -> Callable[[str, int, int, float, float], None] | None:
    """Adapt the CLI's progress object: ``progress.points(label, done, total, rate)`` when it has one
    (one line per decile, the last point named), else the generic per-run callback."""
    if progress is None:
        return None
    points = getattr(progress, "points", None)
    if points is None:
        return progress
    t0 = time.perf_counter()
    count = [0]

    def cb(name: str, k: int, n: int, t: float, tf: float) -> None:
        if t >= tf:
            count[0] += 1
            points(name, count[0], total, count[0] / max(time.perf_counter() - t0, 1e-9))

    return cb


def run(config: MarginsConfig, *, quick: bool = False,
        progress: Callable[[str, int, int, float, float], None] | None = None) -> dict:
    """The nominal point and every sweep; plain data (``_nominal`` keeps the LTI models for the figures).

    ``progress(name, k, n, t, t_final)`` is called before (``t = 0``) and
    after (``t = t_final = 1``) each point; a progress object with a
    ``points(label, done, total, rate)`` method (the CLI's) gets that instead.
    """
    t0 = time.perf_counter()
    progress = _point_progress(progress, 1 + sum(len(sw.selected(quick)) for sw in config.sweeps)
                               + sum(len(m.selected(quick)) for m in config.maps))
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
    if progress is not None:
        progress(labels[0], 0, len(jobs), 0.0, 1.0)
    nominal = _analyse(jobs[0])  # in this process: its LTI models are drawn
    if progress is not None:
        progress(labels[0], 0, len(jobs), 1.0, 1.0)
    shift = (lambda name, k, n, t, tf: progress(name, k + 1, len(jobs), t, tf)) if progress is not None else None
    done = [nominal] + _analyse_all(jobs[1:], labels[1:], config.workers, shift)
    sweeps_out, pos = [], 1
    for sweep in config.sweeps:
        idx = sweep.selected(quick)
        pts = done[pos:pos + len(idx)]
        pos += len(idx)
        records = []
        for i, p in zip(idx, pts):
            x = sweep.values[i] if sweep.abscissa == "value" else _dg_du_min(p)
            records.append(_record(p, config.thresholds, value=sweep.values[i], x=x))
        xs = [r["x"] for r in records]
        inside = [r["in_envelope"] for r in records]
        sweeps_out.append({
            "name": sweep.name, "description": sweep.description, "parameter": sweep.parameter,
            "abscissa": sweep.abscissa, "values": [sweep.values[i] for i in idx], "points": records,
            "envelope": [list(iv) for iv in envelope_intervals(
                [x if x is not None else math.nan for x in xs], inside)],
        })
    maps_out = []
    for emap in config.maps:
        idx = emap.selected(quick)
        pts = done[pos:pos + len(idx)]
        pos += len(idx)
        records = [_record(p, config.thresholds, x=emap.x_values[i], y=emap.y_values[j]) for (i, j), p in zip(idx, pts)]
        maps_out.append({
            "name": emap.name, "description": emap.description,
            "x_parameter": emap.x_parameter, "y_parameter": emap.y_parameter,
            "x_values": sorted({emap.x_values[i] for i, _ in idx}), "y_values": sorted({emap.y_values[j] for _, j in idx}),
            "points": records, "inside": sum(r["in_envelope"] for r in records),
        })
    assert pos == len(done)
    point_times = [p.elapsed_s for p in done]
    return {
        "study": {
            "kind": "margins", "title": config.title, "source": config.source, "quick": quick,
            "wall_s": time.perf_counter() - t0, "n_points": len(done),
            "point_s_mean": float(np.mean(point_times)), "point_s_max": float(np.max(point_times)),
        },
        "settings": {
            "disturbance": settings.disturbance, "trim_tol": settings.trim_tol, "sigmas": list(settings.sigmas),
            "refine": settings.refine, "eps": settings.eps,
            "frequency": {"min": float(settings.omega[0]), "max": float(settings.omega[-1]),
                          "points": int(settings.omega.size)},
            "nominal_deg": list(config.nominal_deg),
        },
        "thresholds": dict(config.thresholds),
        "nominal": _record(nominal, config.thresholds),
        "sweeps": sweeps_out,
        "maps": maps_out,
        "provenance": provenance(config.raw),
        "_nominal": nominal,
        "_omega": settings.omega,
    }


# --------------------------------------------------------------------------- tables and summary


def _table_rows(result: dict) -> list[dict]:
    rows = []
    items = [("nominal", "", None, None, result["nominal"])]
    for sw in result["sweeps"]:
        items += [(sw["name"], sw["parameter"], r["value"], r["x"], r) for r in sw["points"]]
    for m in result.get("maps", []):
        items += [(m["name"], f"{m['x_parameter']} x {m['y_parameter']}", f"({r['x']:g}, {r['y']:g})", None, r)
                  for r in m["points"]]
    for name, parameter, value, x, r in items:
        row = {"sweep": name, "parameter": parameter, "value": value, "x": x,
               "pitch_deg": r["reference_deg"][0], "yaw_deg": r["reference_deg"][1], "roll_deg": r["reference_deg"][2],
               "status": r["status"], "trim_residual": (r["trim"] or {}).get("residual_inf"),
               "in_envelope": r["in_envelope"]}
        row.update({k: r["worst"][k] for k in WORST_KEYS})
        rows.append(row)
    return rows


def write_tables(result: dict, out_dir: Path, stem: str) -> list[Path]:
    """``<stem>-points.csv``: one row per operating point (status, trim residual, reduced margins, envelope)."""
    from ..report import atomic_write_text

    rows = _table_rows(result)
    cols = list(rows[0])

    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, bool):
            return "1" if v else "0"
        if isinstance(v, float):
            return f"{v:.9g}"
        text = str(v)
        return '"' + text.replace('"', '""') + '"' if ("," in text or '"' in text) else text

    lines = [",".join(cols)] + [",".join(cell(r[c]) for c in cols) for r in rows]
    path = Path(out_dir) / f"{stem}-points.csv"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return [path]


def summary_lines(result: dict) -> list[str]:
    nom = result["nominal"]
    lines = [f"  nominal {nom['reference_deg']} deg: {nom['status']}"
             + ("" if nom["status"] != "stable" else
                ", " + ", ".join(f"{LABELS[k]} {fmt(_display(k, nom['worst'][k]), 3)}" for k in
                                 ("gain_margin_db_input", "phase_margin_deg_input", "disk_alpha_multi_input",
                                  "disk_alpha_input_output")))]
    for sw in result["sweeps"]:
        env = sw["envelope"]
        lines.append(f"  sweep {sw['name']}: {len(sw['points'])} points, "
                     + (f"envelope {', '.join(f'[{fmt(a, 3)}, {fmt(b, 3)}]' for a, b in env)}" if env else
                        "no point meets every threshold"))
    for m in result.get("maps", []):
        lines.append(f"  map {m['name']}: {len(m['points'])} points, {m['inside']} inside the envelope")
    s = result["study"]
    lines.append(f"  {s['n_points']} operating points, {fmt(s['point_s_mean'], 3)} s each on average")
    return lines


def _display(key: str, v: float | None) -> float | None:
    """Delay margins are shown in ms."""
    if v is None:
        return None
    return 1e3 * v if key.startswith("delay") else v


# --------------------------------------------------------------------------- report


def _classical_rows(rec: dict) -> list[list[Any]]:
    rows = []
    for ch, c in zip(rec["channels"], rec["classical"]):
        rows.append([
            ch, _db_text(c["gain_margin_upper"]), c["gain_margin_upper_frequency"], _db_text(c["gain_margin_lower"]),
            c["gain_margin_lower_frequency"], c["phase_margin_deg"], c["phase_margin_frequency"],
            _ms(c["delay_margin_s"]), c["delay_margin_frequency"], len(c["gain_crossovers"]),
        ])
    return rows


def _db_text(k: Any) -> Any:
    k = float(k)
    if k <= 0.0:
        return "-inf"
    if math.isinf(k):
        return "inf"
    return 20.0 * math.log10(k)


def _ms(v: Any) -> Any:
    v = float(v)
    return v * 1e3 if math.isfinite(v) else "inf"


def _disk_rows(rec: dict, sigmas: list[float]) -> list[list[Any]]:
    rows = []
    for sigma in sigmas:
        d = rec["disk"][f"sigma={sigma:g}"]
        for ch, m in zip(rec["channels"], d["loop_at_a_time"]):
            rows.append([f"{sigma:g}", ch, m["alpha"], m["gain_margin_min_db"], m["gain_margin_max_db"],
                         m["phase_margin_deg"], m["frequency"]])
        m = d["multi_loop"]
        rows.append([f"{sigma:g}", "all channels at once (multi-loop)", m["alpha"], m["gain_margin_min_db"],
                     m["gain_margin_max_db"], m["phase_margin_deg"], m["frequency"]])
    return rows


def _findings(result: dict) -> list[str]:
    """Plain statements from the measured numbers (no number here is typed in by hand)."""
    th = result["thresholds"]
    nom = result["nominal"]
    out = []
    if nom["status"] != "stable":
        out.append(f"Nominal point {nom['reference_deg']} deg: {nom['status']}: {nom['diagnosis']}")
        return out
    w = nom["worst"]
    failing = nom["failing"]
    out.append(_bottom_line(result))
    out.append(
        f"Nominal point (reference {nom['reference_deg']} deg, disturbance '{result['settings']['disturbance']}'): "
        f"trim residual {fmt(nom['trim']['residual_inf'], 3)} by {nom['trim']['method']}; nominally stable, largest "
        f"pole real part {fmt(nom['max_real_pole'], 4)} 1/s; poles from the broken loops match the closed loop's "
        f"eigenvalues to {fmt(max(nom['pole_check']['input']['max_error'], nom['pole_check']['output']['max_error']), 2)} "
        f"(relative; {'passed' if nom['pole_check']['input']['passed'] and nom['pole_check']['output']['passed'] else 'FAILED'})."
    )
    out.append(
        "Loop at a time, plant input: the least destabilising gain change is "
        f"{fmt(w['gain_margin_db_input'], 3)} dB, the least phase change {fmt(w['phase_margin_deg_input'], 3)} deg, "
        f"the least delay {fmt(1e3 * w['delay_margin_s_input'], 3)} ms; at the plant output "
        f"{fmt(w['gain_margin_db_output'], 3)} dB, {fmt(w['phase_margin_deg_output'], 3)} deg, "
        f"{fmt(1e3 * w['delay_margin_s_output'], 3)} ms."
    )
    out.append(
        f"Balanced disk margins: loop at a time {fmt(w['disk_alpha_lat_input'], 3)} (input) and "
        f"{fmt(w['disk_alpha_lat_output'], 3)} (output); multi-loop {fmt(w['disk_alpha_multi_input'], 3)} and "
        f"{fmt(w['disk_alpha_multi_output'], 3)}; input and output at once {fmt(w['disk_alpha_input_output'], 3)}."
    )
    if failing:
        out.append(
            "Against the thresholds (" + ", ".join(f"{k} >= {fmt(v, 3)}" for k, v in sorted(th.items()))
            + f"), the nominal point fails {len(failing)} of {len(nom['criteria'])} criteria: "
            + ", ".join(LABELS[k] for k in failing) + "."
        )
    else:
        out.append("The nominal point meets every threshold.")
    wm = nom.get("worst_mode") or {}
    if wm:
        blocks = ", ".join(f"{b} {fmt(100 * v, 3)} %" for b, v in list(wm["blocks"].items())[:3])
        states = ", ".join(list(wm["states"])[:3])
        out.append(
            f"The simultaneous input-output disk margin is set at {fmt(wm['frequency'], 4)} rad/s, next to the "
            f"closed-loop pole pair {fmt(wm['pole_real'], 4)} +- {fmt(wm['pole_imag'], 4)}j (damping ratio "
            f"{fmt(wm['damping'], 3)}); its participation factors lie in {blocks} (states {states})."
        )
    ug = nom["input"]["uniform_gain"]
    out.append(
        "One gain k on all three plant inputs at once (a plant actuator slope k times the model's on every axis) "
        f"keeps the loop stable for k in ({fmt(ug['k_lower'], 4)}, {fmt(ug['k_upper'], 4)})"
        + (f" (searched up to {fmt(ug['searched_to'], 2)})" if ug["k_upper"] == "inf" or ug["k_upper"] == math.inf else "")
        + "."
    )
    for sw in result["sweeps"]:
        if sw["abscissa"] == "dg_du":
            out.append(_slope_finding(sw))
        if sw["parameter"] == AMPLITUDE_PARAMETER:
            out.append(_amplitude_finding(sw))
    for m in result.get("maps", []):
        stable = [p for p in m["points"] if p["status"] == "stable"]
        text = (f"Map '{m['name']}' ({m['x_parameter']} x {m['y_parameter']}, {len(m['points'])} points): "
                f"{m['inside']} inside the envelope, {len(m['points']) - len(stable)} without margins")
        if stable:
            a = [float(p["worst"]["disk_alpha_input_output"]) for p in stable]
            text += f"; input-output disk margin {fmt(min(a), 3)} to {fmt(max(a), 3)}"
        out.append(text + ".")
    for sw in result["sweeps"]:
        pts = sw["points"]
        stable = [p for p in pts if p["status"] == "stable"]
        bad = [p for p in pts if p["status"] != "stable"]
        text = f"Sweep '{sw['name']}' ({sw['parameter']}, {len(pts)} points): "
        if stable:
            a = [p["worst"]["disk_alpha_multi_input"] for p in stable]
            b = [p["worst"]["disk_alpha_input_output"] for p in stable]
            text += (f"multi-loop input disk margin {fmt(min(a), 3)} to {fmt(max(a), 3)}, "
                     f"input-output {fmt(min(b), 3)} to {fmt(max(b), 3)}; ")
        if bad:
            text += f"{len(bad)} point(s) without margins ({', '.join(sorted({p['status'] for p in bad}))}); "
        if sw["envelope"]:
            text += "envelope " + ", ".join(f"[{fmt(a, 4)}, {fmt(b, 4)}]" for a, b in sw["envelope"]) + "."
        else:
            text += "no point meets every threshold."
        out.append(text)
    return out


def _bottom_line(result: dict) -> str:
    """Envelope count over every point, and where the simultaneous disk margin is largest (measured)."""
    pts = [("nominal", None, result["nominal"])] + [
        (sw["name"], p["value"], p) for sw in result["sweeps"] for p in sw["points"]]
    for m in result.get("maps", []):
        pts += [(f"{m['name']} ({m['x_parameter']}, {m['y_parameter']})", f"({fmt(p['x'], 4)}, {fmt(p['y'], 4)})", p)
                for p in m["points"]]
    inside = sum(p["in_envelope"] for _, _, p in pts)
    stable = [(n, v, p) for n, v, p in pts if p["status"] == "stable"]
    text = f"Bottom line: {inside} of {len(pts)} operating points meet every threshold."
    if stable:
        n, v, p = max(stable, key=lambda t: float(t[2]["worst"]["disk_alpha_input_output"]))
        nom = result["nominal"]["worst"]["disk_alpha_input_output"]
        text += (f" The largest simultaneous input-output disk margin, {fmt(p['worst']['disk_alpha_input_output'], 3)}"
                 + (f" (nominal {fmt(nom, 3)})" if nom is not None else "")
                 + (f", is at {n} = {v if isinstance(v, str) else fmt(v, 4)}" if v is not None else
                    ", is at the nominal point")
                 + f"; there the point fails: {', '.join(LABELS[k] for k in p['failing']) or 'nothing'}.")
    return text


def _amplitude_finding(sw: dict) -> str:
    """What the describing-function sweep says about the validity of the infinitesimal margins (measured)."""
    pts = sorted((p for p in sw["points"] if p["status"] == "stable"), key=lambda p: p["value"])
    if len(pts) < 2:
        return f"Sweep '{sw['name']}': fewer than two stable points."
    a, b = pts[0], pts[-1]

    def show(p: dict) -> str:
        w = p["worst"]
        return (f"A = {fmt(p['value'], 3)} rad/s: multi-loop input disk margin {fmt(w['disk_alpha_multi_input'], 3)}, "
                f"input-output {fmt(w['disk_alpha_input_output'], 3)}, input gain margin "
                f"{fmt(w['gain_margin_db_input'], 3)} dB")
    return (
        "Validity of the linearisation: the margins above hold for infinitesimal perturbations. The STDO's "
        "|e|^(1/2) path has zero slope at e = 0 but acts, at an error amplitude A, as a gain ~0.915 k_p1 sqrt(A) "
        f"/ eps_s in parallel with k_d (describing function). Sweep '{sw['name']}': {show(a)}; {show(b)}. "
        "These quasi-linear margins are an approximation (one harmonic), not a guarantee."
    )


def _slope_finding(sw: dict) -> str:
    """How much the reduced margins move over a sweep plotted against the slope at trim (measured)."""
    pts = [p for p in sw["points"] if p["status"] == "stable"]
    if len(pts) < 2:
        return f"Sweep '{sw['name']}': fewer than two stable points, no slope comparison."
    xs = [p["x"] for p in pts]
    spread = 0.0
    for k in WORST_KEYS:
        v = np.array([float(p["worst"][k]) for p in pts])
        if np.all(np.isfinite(v)) and np.max(np.abs(v)) > 0:
            spread = max(spread, float((v.max() - v.min()) / np.max(np.abs(v))))
    return (
        f"Sweep '{sw['name']}': dg/du at trim from {fmt(min(xs), 4)} to {fmt(max(xs), 4)}; every reduced margin "
        f"varies by at most {fmt(100 * spread, 3)} % (relative). When the controller's model of g is the plant's, "
        "law (61) divides by the same dg/du, so the slope cancels in the linearised loop; a slope that differs "
        "from the model's is a gain at the plant input, bounded by the input gain margins above."
    )


def render(result: dict, path: str | Path) -> Path:
    """Write the margins report (PDF) to ``path``."""
    study, settings, th = result["study"], result["settings"], result["thresholds"]
    nominal: OperatingPoint | None = result.get("_nominal")
    omega = result.get("_omega")
    doc = Document(study["title"], subtitle="kkv-analysis margins study" + (" (quick smoke run)" if study["quick"] else ""))
    doc.heading("Findings")
    doc.bullets(_findings(result))
    doc.heading("Method")
    doc.paragraph(
        "Each operating point is a constant reference attitude with the time-varying terms frozen (reference "
        "amplitude 0, disturbance '" + settings["disturbance"] + "', c_xi = 0): the trim solves f(x) = 0 for the whole "
        "interconnect with control.find_operating_point (fallback: simulate to steady state, then refine), and a "
        f"residual not below {fmt(settings['trim_tol'], 2)} is an error, not a result. control.linearize (forward steps "
        f"{fmt(settings['eps'], 2)} and four times that, extrapolated in sqrt(step) so that the observer's |e|^(1/2) "
        "term, not differentiable twice at e = 0, gets its exact derivative 0) gives the closed loop and its two sides: the plant P (u -> [xi, omega]) and the "
        "controller side K (observer, controller and reference; [xi, omega] -> u, u = +K y). The loop transfers, in "
        "negative feedback, are L_i = -K P at the plant input and L_o = -P K at the plant output; the closed loop's "
        "eigenvalues are checked against the poles of feedback(L_i, I) and of feedback(L_o, I)."
    )
    doc.paragraph(
        "Margins are computed only for a nominally stable loop. Loop at a time: one channel broken, the others "
        "closed. Gain margin: the least gain change up or down, in dB; phase margin: the least |PM| over every gain "
        "crossover; delay margin: min over crossovers of PM/w. Disk margins (Seiler, Packard and Gahinet 2020): alpha "
        "for skews " + ", ".join(f"{s:g}" for s in settings["sigmas"]) + "; loop at a time, multi-loop (an "
        "independent disk factor in every channel, alpha = 1/sup mu, a lower bound above three channels, with the "
        "upper bound beside it in the JSON), and input and output at once (3 + 6 factors). Frequency grid: "
        f"{settings['frequency']['points']} points from {fmt(settings['frequency']['min'], 2)} to "
        f"{fmt(settings['frequency']['max'], 2)} rad/s, plus w = 0 and w = inf; each worst frequency is refined "
        "beyond the grid."
    )
    if nominal is not None and nominal.stable and omega is not None:
        _render_nominal(doc, result, nominal, omega)
    elif nominal is not None:
        doc.heading("Nominal operating point")
        doc.paragraph(f"{nominal.status}: {nominal.diagnosis}")
    _render_sweeps(doc, result)
    for m in result.get("maps", []):
        doc.page_break()
        doc.heading(f"Map: {m['name']}")
        if m["description"]:
            doc.paragraph(m["description"])
        doc.figure(figure_svg(figs.envelope_map(m, th)),
                   f"Reduced margins over {m['x_parameter']} x {m['y_parameter']}; red line: the threshold; "
                   "o: inside the envelope; x: no margins (trim failed or unstable).")
    doc.heading("Envelope")
    doc.paragraph("A point is in the envelope when it trims, is nominally stable and meets every threshold: "
                  + ", ".join(f"{k} >= {fmt(v, 3)}" for k, v in sorted(th.items())) + ".")
    rows = []
    for sw in result["sweeps"]:
        pts = sw["points"]
        fails: dict[str, int] = {}
        for p in pts:
            for k in p["failing"]:
                fails[k] = fails.get(k, 0) + 1
        binding = ", ".join(f"{LABELS[k]} ({n})" for k, n in sorted(fails.items(), key=lambda kv: -kv[1])[:3])
        env = "; ".join(f"[{fmt(a, 4)}, {fmt(b, 4)}]" for a, b in sw["envelope"]) or "none"
        rows.append([sw["name"], len(pts), sum(p["in_envelope"] for p in pts), env, binding or "-"])
    for m in result.get("maps", []):
        fails = {}
        for p in m["points"]:
            for k in p["failing"]:
                fails[k] = fails.get(k, 0) + 1
        binding = ", ".join(f"{LABELS[k]} ({n})" for k, n in sorted(fails.items(), key=lambda kv: -kv[1])[:3])
        inside = [f"({fmt(p['x'], 4)}, {fmt(p['y'], 4)})" for p in m["points"] if p["in_envelope"]]
        rows.append([m["name"], len(m["points"]), m["inside"], "; ".join(inside[:8]) or "none", binding or "-"])
    doc.table(["sweep", "points", "inside", "envelope", "most often failing (points)"], rows,
              caption="The envelope per sweep", align=["left", "right", "right", "left", "left"])
    doc.heading("Provenance")
    prov = result["provenance"]
    pairs = [("project version", prov["project_version"]), ("git commit", prov["git_commit"]), ("python", prov["python"]),
             ("study file", study["source"]), ("config sha256", prov["config_sha256"]),
             ("operating points", study["n_points"]), ("mean time per point [s]", fmt(study["point_s_mean"], 3)),
             ("study wall time [s]", fmt(study["wall_s"], 3))]
    pairs += [(k, v) for k, v in sorted(prov["packages"].items())]
    doc.key_values(pairs, caption="Provenance")
    return doc.write_pdf(path)


def _render_nominal(doc: Document, result: dict, point: OperatingPoint, omega: np.ndarray) -> None:
    nom = result["nominal"]
    sigmas = result["settings"]["sigmas"]
    doc.heading("Nominal operating point")
    t = nom["trim"]
    pt = nom.get("plant_trim") or {}
    doc.key_values([
        ("reference [pitch, yaw, roll] [deg]", str(nom["reference_deg"])),
        ("plant alone at rest: residual, u",
         f"{fmt(pt.get('residual_inf'), 3)}, [" + ", ".join(fmt(v, 5) for v in pt.get("u", [])) + "]"
         if pt.get("status") == "trimmed" else str(pt.get("diagnosis", "-"))),
        ("trim method", t["method"]), ("trim residual ||f||_inf", t["residual_inf"]), ("tolerance", t["tol"]),
        ("trim notes", "; ".join(t["notes"]) or "-"),
        ("u at trim", "[" + ", ".join(fmt(v, 5) for v in t["u"]) + "]"),
        ("dg/du at trim", "[" + ", ".join(fmt(v, 5) for v in t["dg_du"]) + "]"),
        ("closed-loop poles", nom["n_poles"]), ("largest real part [1/s]", nom["max_real_pole"]),
        ("pole check input (max rel. error, clustered)",
         f"{fmt(nom['pole_check']['input']['max_error'], 2)}, {fmt(nom['pole_check']['input']['max_cluster_error'], 2)}"),
        ("pole check output (max rel. error, clustered)",
         f"{fmt(nom['pole_check']['output']['max_error'], 2)}, {fmt(nom['pole_check']['output']['max_cluster_error'], 2)}"),
        ("time for this point [s]", point.elapsed_s),
    ], caption="Trim and linearisation at the nominal point")
    doc.figure(figure_svg(figs.pole_map(point)), "Closed-loop poles at the nominal point (right: near the imaginary axis).")
    heads = ["channel", "GM up [dB]", "at [rad/s]", "GM down [dB]", "at [rad/s]", "PM [deg]", "at [rad/s]",
             "DM [ms]", "at [rad/s]", "crossovers"]
    doc.table(heads, _classical_rows(nom["input"]), caption="Loop-at-a-time classical margins at the plant input")
    doc.table(heads, _classical_rows(nom["output"]), caption="Loop-at-a-time classical margins at the plant output")
    rows = []
    for side in ("input", "output"):
        u = nom[side]["uniform_gain"]
        rows.append([f"plant {side}", u["k_lower"], u["k_lower_db"], u["k_upper"], u["k_upper_db"], u["searched_to"]])
    doc.table(["one gain on every channel", "k lower", "[dB]", "k upper", "[dB]", "searched to"], rows,
              caption="Gain range of k L (all channels scaled together; stable for k between the limits)")
    dheads = ["sigma", "loop", "alpha", "gain min [dB]", "gain max [dB]", "phase [deg]", "at [rad/s]"]
    doc.table(dheads, _disk_rows(nom["input"], sigmas), caption="Disk margins at the plant input")
    doc.table(dheads, _disk_rows(nom["output"], sigmas), caption="Disk margins at the plant output")
    rows = []
    for sigma in sigmas:
        m = nom["input_output"][f"sigma={sigma:g}"]
        rows.append([f"{sigma:g}", m["alpha"], m["alpha_upper"], m["gain_margin_min_db"], m["gain_margin_max_db"],
                     m["phase_margin_deg"], m["frequency"]])
    doc.table(["sigma", "alpha (lower bound)", "alpha upper bound", "gain min [dB]", "gain max [dB]", "phase [deg]",
               "at [rad/s]"], rows, caption="Disk margins for simultaneous perturbations at plant input and output")
    doc.figure(figure_svg(figs.bode(point.L_i, INPUT_CHANNELS, omega, "plant input")),
               "Bode plots of the loop-at-a-time loops at the plant input (others closed).")
    doc.figure(figure_svg(figs.bode(point.L_o, OUTPUT_CHANNELS, omega, "plant output")),
               "Bode plots of the loop-at-a-time loops at the plant output (others closed).")
    alpha_th = result["thresholds"].get("disk_alpha")
    doc.figure(figure_svg(figs.nyquist(point.L_i, point.L_o, omega, alpha_th)),
               "Nyquist plots of the loop-at-a-time loops near -1. The shaded disk is the region a loop must avoid "
               "for a balanced disk margin of the threshold alpha" + (f" = {alpha_th:g}" if alpha_th else "") + ".")
    doc.figure(figure_svg(figs.sigma_plots(point.L_i, point.L_o, omega)),
               "Singular values of S and T at the plant input and output.")


def _render_sweeps(doc: Document, result: dict) -> None:
    th = result["thresholds"]
    for sw in result["sweeps"]:
        doc.page_break()
        doc.heading(f"Sweep: {sw['name']}")
        if sw["description"]:
            doc.paragraph(sw["description"])
        xlabel = sw["parameter"] if sw["abscissa"] == "value" else "dg/du at trim (least over the axes)"
        doc.figure(figure_svg(figs.sweep_margins(sw, th, xlabel)),
                   f"Margins against {xlabel}; dashed: thresholds; shaded: inside the envelope; x: no margins "
                   "(trim failed or unstable).")
        slope = sw["abscissa"] != "value"
        keys = ("gain_margin_db_input", "gain_margin_db_output", "phase_margin_deg_input", "delay_margin_s_input",
                "disk_alpha_multi_input", "disk_alpha_multi_output", "disk_alpha_input_output")
        rows = []
        for p in sw["points"]:
            w = p["worst"]
            rows.append([fmt(p["value"], 4)] + ([fmt(p["x"], 4)] if slope else []) + [p["status"]]
                        + [_display(k, w[k]) for k in keys] + ["yes" if p["in_envelope"] else "no"])
        doc.table([sw["name"]] + (["dg/du at trim"] if slope else []) + ["status"] + [LABELS[k] for k in keys]
                  + ["envelope"], rows, caption=f"Sweep {sw['name']}: reduced margins (the JSON holds every channel)")
        bad = [p for p in sw["points"] if p["status"] != "stable"]
        for p in bad[:3]:
            doc.paragraph(f"{sw['parameter']} = {fmt(p['value'], 4)}: {p['status']}: {p['diagnosis']}")
        fallback = [p for p in sw["points"] if p["trim"] and p["trim"]["method"] != "find_operating_point"]
        for p in fallback[:3]:
            doc.paragraph(f"{sw['parameter']} = {fmt(p['value'], 4)}: trimmed by the fallback "
                          f"({p['trim']['method']}): " + "; ".join(p["trim"]["notes"]))
