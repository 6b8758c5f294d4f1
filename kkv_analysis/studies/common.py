"""Helpers shared by the study modules: study files, strict key checks, loose values, verdicts, signal CSVs.

Each study validates its own ``[study]`` table with these, so that every
study file reports an unknown key or a bad value the same way (file, dotted
key, value, expected domain).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import re
import tomllib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, ParameterError
from ..limits import check_file_name
from ..parameters import check_value

__all__ = [
    "check_keys", "check_file_names", "positive", "choice", "verdict", "save_csv", "write_signals", "flatten", "slug", "shortened",
    "simulate_runs", "tracking_signals", "csv_cell", "QUICK_WALL_CLOCK_S", "CSV_FLOAT", "as_saved", "read_csv_signals",
    "read_toml", "DIAGNOSIS_WORDS", "short_places", "ENGINE_WORDS", "engine_row", "symbols", "unit_text",
    "parameter_words", "parameter_rows", "overrides_text", "rich_symbols", "diagnosis_words",
    "recording_reads", "check_run_settings",
]

#: The lists :func:`read_toml` appends every file it reads to (one per open :func:`recording_reads`).
_READS: contextvars.ContextVar[tuple[list[Path], ...]] = contextvars.ContextVar("kkv_reads", default=())


@contextlib.contextmanager
def recording_reads() -> Iterator[list[Path]]:
    """Within this context, every file :func:`read_toml` reads is appended to the list it yields.

    Loading a study reads other files (the proof audit's trajectory study, the worst-case study's Monte
    Carlo file, the overview's six studies); the runner must never write over any of them
    (:mod:`kkv_analysis.report.outputs`), and only the loader knows which they are.
    """
    files: list[Path] = []
    token = _READS.set(_READS.get() + (files,))
    try:
        yield files
    finally:
        _READS.reset(token)


def read_toml(path: str | Path, what: str = "study file") -> dict[str, Any]:
    """Parse a TOML file strictly; every way it can be unreadable is a :class:`ConfigError` naming it.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for the messages (``"study file"``, ``"study.trajectories file"``).

    Raises
    ------
    FileNotFoundError
        No such file (the message names it).
    ConfigError
        A directory or another non-regular file, an unreadable file, not
        UTF-8, not TOML, or nested too deeply for the parser.
    """
    path = Path(path)
    for files in _READS.get():
        files.append(path)
    if path.is_dir():
        raise ConfigError(f"{what} {path} is a directory, not a TOML file; give the path of a .toml file")
    if not path.exists():
        raise FileNotFoundError(f"{what} not found: {path}")
    if not path.is_file():
        raise ConfigError(f"{what} {path} is not a regular file; give the path of a .toml file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML: not UTF-8 text (byte {exc.start}: {raw[exc.start:exc.start + 1]!r})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path.name}: not valid TOML: arrays or tables nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits (Python's int/str conversion limit)
        raise ConfigError(f"{path.name}: not valid TOML: {exc}") from None


#: keys a study file may no longer use: where.old key -> its new name (an old file gets an error naming it)
RENAMED_KEYS = {
    "study.dobc_gain_rule": "study.gain_rule",  # issue 28: study keys are method-neutral
}


def check_keys(table: Any, allowed: set[str], where: str, source: str) -> None:
    """That ``table`` (at ``where`` of ``source``) is a table of ``allowed`` keys only; a renamed key
    (:data:`RENAMED_KEYS`) is named with its new name."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: '{where}' must be a table; got {table!r}")
    unknown = sorted(set(table) - allowed)
    for key in unknown:
        new = RENAMED_KEYS.get(f"{where}.{key}")
        if new is not None:
            raise ConfigError(f"{source}: key '{where}.{key}' was renamed: write '{new}' instead (same values)")
    if unknown:
        raise ConfigError(f"{source}: unknown key '{where}.{unknown[0]}'; expected one of: {', '.join(sorted(allowed))}")


def positive(value: Any, path: str, source: str, unit: str = "s") -> float:
    try:
        return check_value(path, value, domain="positive", unit=unit)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def choice(value: Any, path: str, source: str, choices: tuple[str, ...]) -> str:
    try:
        return check_value(path, value, domain="choice", choices=choices)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def verdict(cid: str, claim: str, flags: list[tuple[str, bool]], evidence, runs: list[dict]) -> dict:
    supported = [n for n, f in flags if f]
    if len(supported) == len(flags):
        verdict = "supported"
    elif supported:
        verdict = "supported only in: " + ", ".join(supported)
    else:
        verdict = "not supported"
    return {
        "id": cid,
        "claim": claim,
        "verdict": verdict,
        "evidence": [{"run": r["name"], "holds": f, "numbers": evidence(r)} for (n, f), r in zip(flags, runs)],
    }


#: How a signal CSV writes a number (9 significant digits): :func:`as_saved` rounds a signal the same way, so that a
#: report drawn at run time and one drawn again from the CSV (``kkv render``) are the same bytes.
CSV_FLOAT = ".9g"


def as_saved(sig: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``sig`` rounded exactly as :func:`save_csv` writes it (and :func:`read_csv_signals` reads it back)."""
    fmt_ = "{:" + CSV_FLOAT + "}"
    return {k: np.array([float(fmt_.format(x)) for x in np.asarray(v, dtype=float).ravel()]).reshape(np.shape(v))
            for k, v in sig.items()}


def read_csv_signals(path: Path) -> dict[str, np.ndarray]:
    """The signals of a CSV written by :func:`save_csv`: ``name[i]`` columns are gathered into one 2-d array.

    Raises
    ------
    ReportError
        The file is missing or is not a signal table (the message names it).
    """
    import csv

    from ..errors import ResultFileError

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ResultFileError(f"signal file {path} cannot be read: {exc.strerror or exc}") from None
    if not rows:
        raise ResultFileError(f"signal file {path} is empty")
    header, body = [_column_name(h) for h in rows[0]], rows[1:]
    try:
        data = np.array([[float(x) for x in r] for r in body], dtype=float).reshape(len(body), len(header))
    except ValueError:
        raise ResultFileError(f"signal file {path}: every row must hold {len(header)} numbers") from None
    out: dict[str, list[int]] = {}
    for j, name in enumerate(header):
        out.setdefault(name.split("[", 1)[0], []).append(j)
    return {k: data[:, cols[0]] if len(cols) == 1 and "[" not in header[cols[0]] else data[:, cols]
            for k, cols in out.items()}


def _column_name(header: str) -> str:
    """The signal name of a CSV column header ``"xi_deg[0] [deg]"`` (a header without a unit, as written
    before the units were added, is the name itself)."""
    name, sep, unit = header.rpartition(" [")
    return name if sep and unit.endswith("]") else header


def save_csv(path: Path, sig: Mapping[str, np.ndarray], exact: bool = False) -> None:
    """Write named signals as one CSV (vector signals as ``name[i]`` columns, each header followed by its unit,
    ``"xi_deg[0] [deg]"``, ``"t [s]"``: :func:`kkv_analysis.runs.signal_unit`; the names are those
    :meth:`kkv_analysis.runs.SimulationResult.signal` takes); 9 significant digits, or with ``exact`` the
    shortest text that reads back as the same float (a report redrawn from the CSV is then byte-identical)."""
    from ..report import atomic_write_text
    from ..runs import signal_unit

    cols, names = [], []
    for k, v in sig.items():
        v = np.asarray(v)
        unit = signal_unit(k)
        if v.ndim == 1:
            cols.append(v[:, None])
            names.append(f"{k} [{unit}]")
        else:
            cols.append(v)
            names.extend(f"{k}[{i}] [{unit}]" for i in range(v.shape[1]))
    data = np.hstack(cols) if cols else np.zeros((0, 0))
    cell = (lambda x: repr(float(x))) if exact else (lambda x: f"{x:{CSV_FLOAT}}")
    lines = [",".join(names)] + [",".join(cell(x) for x in row) for row in data]
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_signals(result: Any, directory: Path) -> list[Path]:
    """One CSV of sampled signals per run (open format, beside the JSON): ``result.signals`` (a typed result) or
    ``result["_signals"]``."""
    paths = []
    signals = result["_signals"] if isinstance(result, Mapping) else result.signals
    for name, sig in signals.items():
        p = directory / f"{slug(name)}.csv"
        save_csv(p, sig)
        paths.append(p)
    return paths


def flatten(m: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in m.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, Mapping):
            out.extend(flatten(v, key))
        else:
            out.append((key, v))
    return out


def slug(name: str) -> str:
    """A file-name-safe form of a run name."""
    return "".join(c if c.isalnum() else "_" for c in name).strip("_").lower()


def check_file_names(names: list[str], where: str, source: str) -> None:
    """Every run name gives its own, non-empty file name (:func:`slug`); checked at load time.

    Raises
    ------
    ConfigError
        A name whose file name is empty (``"..."`` would write a hidden
        ``.csv``), or two names that give the same file name (``"C1 nominal"``
        and ``"C1_nominal"`` would write one CSV); the message names both.
    """
    seen: dict[str, str] = {}
    for name in names:
        s = slug(name)
        if not s:
            raise ConfigError(
                f"{source}: {where} name {name!r} has no letter or digit, so it gives no file name for its signals; "
                "use a name with at least one letter or digit"
            )
        if s in seen:
            raise ConfigError(
                f"{source}: {where} names {seen[s]!r} and {name!r} both give the file name '{s}.csv'; "
                "names must differ in more than case, spaces and punctuation"
            )
        seen[s] = name
        try:
            check_file_name(f"{s}.csv", f"{where} name {name!r}")
        except ParameterError as exc:
            raise ConfigError(f"{source}: {exc}") from None


#: Wall-clock budget of one run of a ``--quick`` study [s]: a smoke run ends (completed or diagnosed) within it,
#: whatever ``solver.wall_clock_s`` says (600 s by default, for the full study).
QUICK_WALL_CLOCK_S = 30.0


def shortened(scenario, t_final: float):
    """``scenario`` over at most ``t_final`` seconds (the ``--quick`` smoke version of a run).

    The run's wall-clock budget is also capped at :data:`QUICK_WALL_CLOCK_S`,
    so that a stiff configuration on the interconnect engine ends its smoke
    run with ``wall_clock_budget`` instead of grinding for the full budget.
    """
    import dataclasses

    return dataclasses.replace(
        scenario, t_final=min(scenario.t_final, t_final),
        solver=dataclasses.replace(scenario.solver, output_dt=min(scenario.solver.output_dt, t_final),
                                   wall_clock_s=min(scenario.solver.wall_clock_s, QUICK_WALL_CLOCK_S)),
    )


def check_run_settings(runs, *, source: str, quick_t_final: float, transient_s: float | None, engine: str) -> None:
    """The study settings that must agree with every run, checked at load (before any work).

    ``runs`` are ``(name, scenario)`` pairs. ``study.transient_s`` must end before each run's horizon (full,
    and ``--quick``'s ``min(t_final, quick_t_final)``), or the metrics "after the transient" have no
    sample; the ``--quick`` version of each run (:func:`shortened`) must be a valid scenario (an RK4
    ``fixed_step`` beyond ``quick_t_final`` is not); and on ``study.engine = "compiled"`` every run must have
    compiled kernels (a solver other than RK45/RK4, or a method without a kernel, is refused here instead of
    failing after the runs before it).

    At ``transient_s`` equal to the horizon one sample is left (the last); ``transient_s = None`` skips the
    transient's check (the Monte Carlo study's smoke samples run 0.5 s with a 1 s transient, and its tests
    0.1 s: the metric after the transient is then empty by design of those files, reported, not refused).

    Raises
    ------
    ParameterError
        The message names the study file, the run, both settings and their values.
    """
    for name, scenario in runs:
        horizons = [("t_final", scenario.t_final),
                    ("--quick horizon min(t_final, study.quick_t_final)", min(scenario.t_final, quick_t_final))]
        for label, horizon in horizons if transient_s is not None else ():
            if not transient_s <= horizon:
                raise ParameterError(
                    f"{source}: study.transient_s must be <= the {label} = {horizon:g} s of run {name!r} (the "
                    f"metrics after the transient need samples); got {transient_s:g} s")
        try:
            shortened(scenario, quick_t_final)
        except ParameterError as exc:
            raise ParameterError(f"{source}: run {name!r} with --quick (study.quick_t_final = {quick_t_final:g} s): "
                                 f"{exc}") from None
        if engine == "compiled":
            from ..engine.driver import check_compiled

            try:
                check_compiled(scenario, None)
            except ParameterError as exc:
                raise ParameterError(f"{source}: run {name!r} cannot run on study.engine = 'compiled': {exc}") from None


def simulate_runs(runs, *, source: str, quick_t_final: float | None = None, progress=None,
                  engine: str = "interconnect"):
    """Simulate named scenarios in turn; yields ``(name, scenario_run, SimulationResult)``.

    One python-control loop is built per loop structure and reused;
    ``quick_t_final`` shortens every run (``--quick``); ``progress(name, k,
    n, t, t_final)`` reports each run's progress; a scenario the simulation
    rejects (e.g. no consistent u(0)) raises a ``ParameterError`` naming the
    study file and the run.
    """
    from ..closed_loop import build_closed_loop, structure_of
    from ..simulation import simulate

    runs = list(runs)  # a first-use compilation of the compiled engine is announced by the engine itself
    loops: dict[tuple, Any] = {}
    for k, (name, scenario) in enumerate(runs):
        s = shortened(scenario, quick_t_final) if quick_t_final is not None else scenario
        key = structure_of(s)
        if key not in loops:
            loops[key] = build_closed_loop(s)
        cb = None
        if progress is not None:
            cb = lambda t, tf, _name=name, _k=k: progress(_name, _k, len(runs), t, tf)  # noqa: E731
        try:
            res = simulate(s, loop=loops[key], progress=cb, engine=engine)
        except ParameterError as exc:
            raise ParameterError(f"{source}: run {name!r}: {exc}") from None
        yield name, s, res


def tracking_signals(res) -> dict[str, np.ndarray]:
    """The sampled signals every study keeps first: t, and xi, xi_d, y_up, y_low in degrees."""
    return {
        "t": res.t,
        "xi_deg": np.degrees(res.signal("xi")),
        "xi_d_deg": np.degrees(res.signal("xi_d")),
        "y_up_deg": np.degrees(res.signal("y_up")),
        "y_low_deg": np.degrees(res.signal("y_low")),
    }


def csv_cell(v: Any) -> str:
    """One CSV cell of a study's table: empty for None, ``true``/``false``, floats to 10 significant digits
    (``inf``/``nan`` as Python writes them); quoting is left to :mod:`csv`."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def first_reference_jump_s(base_scenario: Mapping[str, Any]) -> float:
    """The first jump of the square-wave reference [s]: half the shortest period of a moving axis (``inf``: none).

    A command of period T jumps every T / 2 (:mod:`kkv_analysis.blocks.reference`); an axis of amplitude 0
    never moves.
    """
    ref = base_scenario.get("reference", {})
    periods = [float(t) for a, t in zip(ref.get("amplitude_deg", ()), ref.get("period_s", ())) if float(a) != 0.0]
    return min(periods) / 2.0 if periods else math.inf


def decides_manoeuvre(t_final: float, scenario: Mapping[str, Any]) -> bool:
    """Whether a run of horizon ``t_final`` [s] passes the first reference jump of ``scenario`` (a scenario
    dict): a run that ends before it has seen only the start-up transient, so it cannot decide a claim about
    tracking the manoeuvre (every study's findings use this rule)."""
    return t_final > first_reference_jump_s(scenario)


#: The simulation's diagnoses (:class:`kkv_analysis.simulation.Diagnosis` codes) in words, for every report.
DIAGNOSIS_WORDS = {
    "band_left": "reached the band edge",
    "kinematic_singularity": "came near the kinematic singularity at |θ| = 90°",
    "actuator_not_invertible": "asked for an acceleration the actuator map cannot produce",
    "non_finite_state": "produced a non-finite state",
    "integrator_failure": "the integrator failed",
    "wall_clock_budget": "ran out of its wall-clock budget",
}


def diagnosis_words(code: str) -> str:
    """A simulation diagnosis code in words (:data:`DIAGNOSIS_WORDS`; an unknown code with spaces for ``_``)."""
    return DIAGNOSIS_WORDS.get(code, code.replace("_", " "))


_CODE = re.compile(r"\b([A-Z]\d{1,2})\b [^,;()]*?(?=( against |, |; |\)|$))")


def short_places(text: str) -> str:
    """Run names shortened to their codes for a table cell: ``"C1 nominal, V2 raw square waves only"`` →
    ``"C1, V2"`` (a name that does not open with a code such as C1, V2 or S0 is kept whole)."""
    return _CODE.sub(lambda m: m.group(1), text)


#: The simulation engines in words, for a report's provenance (:func:`kkv_analysis.simulation.simulate`).
ENGINE_WORDS = {
    "compiled": "compiled (the block functions fused and compiled with numba)",
    "interconnect": "interconnect (python-control's interconnected input/output system, stepped by SciPy)",
    "": "not recorded (a result saved before the engine was recorded)",
}


def engine_row(provenance: Any) -> tuple[str, str]:
    """The provenance table's row naming the simulation engine the study ran, read from its provenance record
    (so what a report states about how it ran is what the result says ran)."""
    engine = str(getattr(provenance, "engine", ""))
    return ("simulation engine", ENGINE_WORDS.get(engine, engine))


#: ASCII stand-ins a parameter's documentation or unit may carry, and the symbols they mean.
_ASCII_SYMBOLS = (("+-", "±"), (">=", "≥"), ("<=", "≤"), ("!=", "≠"), ("^-1", "⁻¹"), ("^2", "²"), ("^3", "³"),
                  ("Delta ", "Δ"))


def symbols(words: str) -> str:
    """Text with its ASCII stand-ins (``+-``, ``>=``, ``^2``, ``Delta G``) set as the symbols they mean."""
    for ascii_, symbol in _ASCII_SYMBOLS:
        words = words.replace(ascii_, symbol)
    return words


def unit_text(unit: str) -> str:
    """A unit as a reader sees it: ``"kg m^2"`` → ``"kg·m²"``, ``"rad/s^3"`` → ``"rad/s³"``, ``""`` → ``"–"``."""
    return symbols(str(unit)).replace(" ", "·") if unit else "–"


def _value_text(value: str) -> str:
    """A configuration value in words: a choice such as ``linear_plus_tanh`` with its underscores as spaces."""
    return value.replace("_", " ") if re.fullmatch(r"[a-z][a-z0-9]*(?:_[a-z0-9]+)+", value) else value


def parameter_words(path: str) -> str:
    """The documentation of the scenario parameter at dotted ``path`` (``"plant.inertia_scale"``), in words with
    its symbols (:func:`symbols`): how a report names a parameter instead of its study-file key. A path the
    scenario does not have is given with its dots and underscores as spaces."""
    import dataclasses

    from ..scenario import Scenario

    obj: Any = Scenario()
    meta: Mapping[str, Any] = {}
    for part in path.split("."):
        fields = {f.name: f for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else {}
        if part not in fields:
            return path.replace(".", " ").replace("_", " ")
        meta, obj = fields[part].metadata, getattr(obj, part)
    doc = str(meta.get("doc", "")) or path.rsplit(".", 1)[-1].replace("_", " ")
    return symbols(doc)


#: A symbol with an ASCII subscript in a parameter's documentation (``k_d``, ``k_p1``, ``A_h``, ``η_G``, ``ε_s``).
_SUBSCRIPTED = re.compile(r"(?<![\w'])([A-Za-zΑ-Ωα-ω])_([A-Za-z0-9Α-Ωα-ω]+(?:,[0-9]+)?)(?![\w'])")
#: A choice value quoted in a documentation (``'u_tanh_u'``).
_QUOTED_CHOICE = re.compile(r"'([a-z][a-z0-9]*(?:_[a-z0-9]+)+)'")


def rich_symbols(text: str) -> Any:
    """A documentation string as typst rich text: its ASCII stand-ins as symbols (:func:`symbols`), each
    subscripted symbol (``k_p1``) as math, and quoted choice values (``'u_tanh_u'``) in words."""
    from ..report.typst_doc import Math, rich

    text = _QUOTED_CHOICE.sub(lambda m: m.group(1).replace("_", " "), symbols(text))
    parts: list[Any] = []
    last = 0
    for m in _SUBSCRIPTED.finditer(text):
        parts.append(text[last:m.start()])
        sub = m.group(2)
        parts.append(Math(f"{m.group(1)}_{sub}" if len(sub) == 1 else f'{m.group(1)}_("{sub}")'))
        last = m.end()
    parts.append(text[last:])
    parts = [p for p in parts if p]
    return text if len(parts) <= 1 and not any(isinstance(p, Math) for p in parts) else rich(*parts)


def parameter_rows(obj: Any) -> list[list[Any]]:
    """A configuration table's rows ``[parameter in words, value, unit]`` for a validated parameter object
    (:func:`kkv_analysis.parameters.describe`): names in words with their symbols set as math, units and values
    as a reader writes them (the study-file keys are in ``kkv describe``'s reference, not in the report)."""
    from ..parameters import describe

    return [[rich_symbols(meaning) if meaning else key.rsplit(".", 1)[-1].replace("_", " "), _value_text(value),
             unit_text(unit)] for key, value, unit, meaning in describe(obj)]


def overrides_text(pairs: list[tuple[str, Any]]) -> Any:
    """``"true inertia = … = [1.2, 0.85, 1.15]; …"``: flattened overrides (:func:`flatten`) in words, as rich
    text (:func:`rich_symbols`)."""
    return rich_symbols("; ".join(f"{parameter_words(k)}: {_value_text(str(v))}" for k, v in pairs)
                        if pairs else "none")
