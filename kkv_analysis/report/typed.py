"""Typed study results: dataclasses with one JSON round trip, and the findings the overview collects.

Every study's ``run`` returns a frozen dataclass deriving from
:class:`StudyResult`; its ``render`` reads that dataclass (never nested dicts
by string keys), and :func:`result_from_json` rebuilds it from the saved JSON,
so a report can be rendered again from its files alone.

The JSON form is :func:`kkv_analysis.report.jsonio.to_jsonable` of the
dataclass plus two keys, ``kind`` (the study kind) and ``schema_version`` (an
integer the study raises whenever a field changes meaning or disappears).
Fields whose metadata says ``{"json": False}`` (bulk data such as the sampled
signals, saved as CSV beside the JSON) are left out of the JSON and come back
as their default.

Decoding is driven by the dataclass's type hints; the supported annotations
are ``float``, ``int``, ``str``, ``bool``, ``None``, ``X | None``,
``Literal[...]``, ``list[X]``, ``tuple[X, ...]``, ``tuple[X, Y, ...]``,
``dict[str, X]``, nested dataclasses, ``numpy.ndarray`` (float arrays) and
``Any`` (kept as JSON data, with the strings ``"nan"``/``"inf"``/``"-inf"``
left as they are). A float field accepts those three strings and an integer
(JSON does not keep ``1.0`` apart from ``1``).

Why hand-written: the candidates (``dacite``, ``cattrs``, ``pydantic``) are
well kept, but the project's JSON has its own non-finite convention and
integer-keyed maps, which each would need custom hooks for; the rules here fit
in one screen and their errors name the JSON path.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from kkv_analysis.errors import ReportError, ResultFileError
from kkv_analysis.evidence import check_grade
from kkv_analysis.limits import MAX_INT, MAX_RESULT_BYTES, MAX_RESULT_DEPTH
from kkv_analysis.report.jsonio import to_jsonable

__all__ = [
    "VERDICTS",
    "Evidence",
    "Provenance",
    "RunDiagnosis",
    "Finding",
    "StudyResult",
    "from_jsonable",
    "no_json",
    "read_result_json",
    "result_from_json",
    "result_to_json",
]

#: The verdicts a finding can carry (the overview's vocabulary).
VERDICTS = ("supported", "supported only in", "not supported", "refuted", "not checkable")

_NONFINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


@dataclass(frozen=True)
class Evidence:
    """One piece of evidence behind a finding.

    Parameters
    ----------
    study : str
        The study kind that measured it (``"margins"``, ``"proof_audit"``, ...).
    item : str
        What in that study: a run, a verdict id, an audit item, a criterion.
    text : str
        The measurement in words, with its number and unit
        (``"GM at the plant input 2.15 dB, threshold 6 dB"``). Plain text:
        the renderer sets it.
    """

    study: str
    item: str
    text: str


@dataclass(frozen=True)
class Finding:
    """A study's answer to one claim of the paper, in the overview's vocabulary.

    Parameters
    ----------
    claim_id : str
        The claim's id in :mod:`kkv_analysis.studies.claims`.
    verdict : str
        One of :data:`VERDICTS`.
    scope : str
        For ``"supported only in"``: where it holds (``"C1 and C2"``); else ``""``.
    summary : str
        One sentence saying what was found, with the deciding number and its unit.
    evidence : tuple of Evidence
        The measurements behind it.
    study : str
        The study kind that gave the finding (the overview fills it in when it is empty).
    fails_in : tuple of str
        Where the claim was tested and does not hold: the names of those runs, pairs, items or sample groups
        (why, with the numbers, is in ``evidence``); empty when nowhere. A ``"supported"`` finding has none: a
        run that contradicts the claim makes it ``"supported only in"`` or worse, never ``"supported"``.
    rests_on : str
        What the verdict depends on beyond the runs themselves (a reconstruction of a lost part of the paper,
        an approximation, a project choice), in words; ``""`` when nothing. The overview states it beside the
        verdict.
    grade : str
        How the verdict was established, one of :data:`kkv_analysis.evidence.GRADES` (keyword only, required:
        every study states it). ``"not_checkable"`` exactly when the verdict is ``"not checkable"``.
    """

    claim_id: str
    verdict: str
    summary: str
    evidence: tuple[Evidence, ...] = ()
    scope: str = ""
    study: str = ""
    fails_in: tuple[str, ...] = ()
    rests_on: str = ""
    grade: str = field(kw_only=True)

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"Finding.verdict must be one of {VERDICTS}; got {self.verdict!r}")
        if (self.verdict == "supported only in") != bool(self.scope):
            raise ValueError(f"Finding.scope is given exactly when the verdict is 'supported only in'; "
                             f"got verdict {self.verdict!r} with scope {self.scope!r}")
        if self.verdict == "supported" and self.fails_in:
            raise ValueError(f"Finding.fails_in must be empty for a 'supported' finding (a run where the claim "
                             f"fails makes it 'supported only in' or worse); got {self.fails_in!r}")
        check_grade(self.grade, "Finding.grade")
        if (self.verdict == "not checkable") != (self.grade == "not_checkable"):
            raise ValueError(f"Finding.grade is 'not_checkable' exactly when the verdict is 'not checkable'; got "
                             f"verdict {self.verdict!r} with grade {self.grade!r}")


@dataclass(frozen=True)
class RunDiagnosis:
    """Why a simulated run stopped before its horizon: the simulation's named diagnosis code, the time [s]
    and the message (:class:`kkv_analysis.simulation.Diagnosis`, as the typed results keep it)."""

    code: str
    time: float
    message: str


@dataclass(frozen=True)
class Provenance:
    """What produced a result: code version, commit, Python, package versions and the study file's SHA-256
    (:func:`kkv_analysis.report.provenance`); the one record every study's typed result keeps."""

    project_version: str
    git_commit: str
    python: str
    config_sha256: str
    packages: dict[str, str]
    #: the simulation engine the study ran (``"compiled"`` or ``"interconnect"``, see
    #: :func:`kkv_analysis.simulation.simulate`); ``""`` in a result saved before the engine was recorded
    engine: str = ""

    @classmethod
    def of(cls, mapping: dict, engine: str = "") -> "Provenance":
        """From the mapping :func:`kkv_analysis.report.provenance` returns, and the engine the study ran."""
        return cls(str(mapping["project_version"]), str(mapping["git_commit"]), str(mapping["python"]),
                   str(mapping["config_sha256"]), {str(k): str(v) for k, v in mapping["packages"].items()},
                   engine=str(engine))


class StudyResult:
    """Base of every study's result dataclass.

    Subclasses are frozen dataclasses and set the class variables ``kind``
    (the study kind, as in ``[study].kind``) and ``schema_version``.
    """

    kind: ClassVar[str] = ""
    schema_version: ClassVar[int] = 1

    def findings(self) -> list[Finding]:
        """The paper's claims this result answers (none by default)."""
        return []

    def to_pandas(self):
        """The result as a pandas DataFrame; here (a study that defines no table of its own) one row per
        finding: the claim's id, the verdict, its scope, the evidence grade and the summary."""
        import pandas as pd

        return pd.DataFrame([{"claim": f.claim_id, "verdict": f.verdict, "scope": f.scope, "grade": f.grade,
                              "summary": f.summary} for f in self.findings()],
                            columns=["claim", "verdict", "scope", "grade", "summary"])

    def _repr_html_(self) -> str:
        """Jupyter's view of the result: its findings on the paper's claims (verdict, scope, grade, summary)."""
        from kkv_analysis.report.html import fragment, table_html

        rows = [[f.claim_id, f.verdict, f.scope, f.grade, f.summary] for f in self.findings()]
        return fragment(f"{self.kind} result", "", [table_html(["claim", "verdict", "scope", "grade", "summary"],
                                                               rows, "The paper's claims this result answers")])


def _json_fields(cls) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.metadata.get("json", True)]


def result_to_json(result: StudyResult) -> dict[str, Any]:
    """The JSON form of a typed result: its JSON fields, ``kind`` and ``schema_version``."""
    out = {f.name: to_jsonable(getattr(result, f.name)) for f in _json_fields(type(result))}
    for key in ("kind", "schema_version"):
        if key in out:
            raise ReportError(f"{type(result).__name__}: field name {key!r} is reserved for the JSON envelope")
    out["kind"] = type(result).kind
    out["schema_version"] = type(result).schema_version
    return out


def result_from_json(cls: type, data: Any, where: str = "$") -> Any:
    """Rebuild ``cls`` (a :class:`StudyResult` dataclass) from its JSON form.

    Raises
    ------
    ReportError
        The data is for another study kind or schema version, or a field is
        missing or of the wrong type; the message names the JSON path.
    """
    if not isinstance(data, dict):
        raise ResultFileError(f"{where}: a {cls.kind} result must be a JSON object; got {type(data).__name__}")
    if data.get("kind") != cls.kind:
        raise ResultFileError(f"{where}.kind: expected {cls.kind!r}; got {data.get('kind')!r}")
    if data.get("schema_version") != cls.schema_version:
        raise ResultFileError(f"{where}.schema_version: this version of kkv-analysis reads {cls.kind} results of "
                          f"schema version {cls.schema_version}; got {data.get('schema_version')!r} "
                          "(rerun the study to write a current one)")
    body = {k: v for k, v in data.items() if k not in ("kind", "schema_version")}
    return from_jsonable(cls, body, where)


def read_result_json(path: str | Path) -> dict[str, Any]:
    """The parsed JSON of a saved result, every failure a :class:`~kkv_analysis.errors.ResultFileError`
    naming the file.

    A result file is input like any other: its size is checked before it is read (at most
    :data:`~kkv_analysis.limits.MAX_RESULT_BYTES`; a FIFO or a device is refused, it could be endless), and
    after parsing its nesting (at most :data:`~kkv_analysis.limits.MAX_RESULT_DEPTH` levels: the renderers
    walk it) and its text (:func:`~kkv_analysis.report.text_checks.bad_text`).
    """
    from kkv_analysis.report.text_checks import bad_text

    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"result file not found: {path}") from None
    except OSError as exc:
        raise ResultFileError(f"result file {path} cannot be read: {exc.strerror or exc}") from None
    if not path.is_file():
        raise ResultFileError(f"result file {path} is not a regular file; give the <study>.json that 'kkv run' wrote")
    if st.st_size > MAX_RESULT_BYTES:
        raise ResultFileError(f"result file {path} has {st.st_size:,} bytes, beyond the limit of {MAX_RESULT_BYTES:,} "
                              "bytes of a study result; it is not a <study>.json that 'kkv run' wrote")
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_RESULT_BYTES + 1)
        if len(raw) > MAX_RESULT_BYTES:
            raise ResultFileError(f"result file {path} grew beyond {MAX_RESULT_BYTES:,} bytes while it was read")
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultFileError(f"result file {path} cannot be read: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultFileError(f"result file {path} is not valid JSON: {exc}") from None
    except RecursionError:
        raise ResultFileError(f"result file {path} is nested too deeply to be a study result") from None
    except ValueError as exc:  # an integer of more than 4300 digits (Python's int/str conversion limit)
        raise ResultFileError(f"result file {path} is not a study result: {exc}") from None
    if not isinstance(data, dict) or "kind" not in data:
        raise ResultFileError(f"result file {path} is not a kkv-analysis study result (no 'kind' key)")
    depth = _depth(data)
    if depth > MAX_RESULT_DEPTH:
        raise ResultFileError(f"result file {path} is nested {depth} levels deep, beyond the {MAX_RESULT_DEPTH} "
                              "levels of any study result")
    bad = bad_text(data, "$")
    if bad is not None:
        raise ResultFileError(f"result file {path}: {bad[0]} {bad[2]}; a result holds printable text only")
    return data


def _depth(data: Any) -> int:
    """The nesting depth of parsed JSON (iteratively: a deep file must not exhaust the stack here)."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        value, d = stack.pop()
        deepest = max(deepest, d)
        if d > MAX_RESULT_DEPTH:
            return d
        if isinstance(value, dict):
            stack.extend((v, d + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, d + 1) for v in value)
    return deepest


def _fail(where: str, expected: str, value: Any) -> ReportError:
    from kkv_analysis.parameters import shown

    text = shown(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return ResultFileError(f"{where}: expected {expected}; got {text}")


def from_jsonable(tp: Any, value: Any, where: str = "$") -> Any:
    """Decode JSON data ``value`` as type ``tp`` (see the module docstring for the rules)."""
    if tp is Any:
        return value
    if tp is None or tp is type(None):
        if value is not None:
            raise _fail(where, "null", value)
        return None
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return from_jsonable(arg, value, where)
            except ReportError:
                continue
        raise _fail(where, " or ".join(_name(a) for a in args), value)
    if origin is Literal:
        if value not in args:
            raise _fail(where, f"one of {list(args)}", value)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise _fail(where, "true or false", value)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(where, "an integer", value)
        if abs(value) > MAX_INT:  # no result counts beyond 64 bits; numpy and SQLite could not hold it
            raise _fail(where, f"an integer of at most 64 bits (|n| <= {MAX_INT})", value)
        return value
    if tp is float:
        if isinstance(value, str) and value in _NONFINITE:
            return _NONFINITE[value]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(where, "a number", value)
        try:
            return float(value)
        except OverflowError:  # an integer beyond the float range
            raise _fail(where, "a number within the float range", value) from None
    if tp is str:
        if not isinstance(value, str):
            raise _fail(where, "a string", value)
        return value
    if tp is np.ndarray:
        try:
            return np.array(_nonfinite_tree(value), dtype=float)
        except (TypeError, ValueError):
            raise _fail(where, "a numeric array", value) from None
    if origin in (list, tuple):
        if not isinstance(value, list):
            raise _fail(where, "an array", value)
        if origin is list:
            return [from_jsonable(args[0] if args else Any, v, f"{where}[{i}]") for i, v in enumerate(value)]
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(from_jsonable(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise _fail(where, f"an array of {len(args)} items", value)
        return tuple(from_jsonable(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value))) if args \
            else tuple(value)
    if origin is dict:
        if not isinstance(value, dict):
            raise _fail(where, "an object", value)
        kt, vt = args if args else (str, Any)
        out = {}
        for k, v in value.items():
            key = int(k) if kt is int else k
            out[key] = from_jsonable(vt, v, f"{where}.{k}")
        return out
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise _fail(where, f"an object ({tp.__name__})", value)
        hints = typing.get_type_hints(tp)
        kwargs = {}
        names = {f.name for f in _json_fields(tp)}
        unknown = sorted(set(value) - names)
        if unknown:
            raise ResultFileError(f"{where}: unknown key {unknown[0]!r} for {tp.__name__}; expected {sorted(names)}")
        for f in _json_fields(tp):
            if f.name not in value:
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                    raise ResultFileError(f"{where}: missing key {f.name!r} of {tp.__name__}")
                continue
            kwargs[f.name] = from_jsonable(hints[f.name], value[f.name], f"{where}.{f.name}")
        try:
            return tp(**kwargs)
        except (ValueError, TypeError, ArithmeticError, KeyError, IndexError) as exc:  # the type's own invariants
            raise ResultFileError(f"{where}: the values break the invariants of {tp.__name__}: {exc}") from None
    raise ResultFileError(f"{where}: type {tp!r} is not supported by kkv_analysis.report.typed")


def _nonfinite_tree(value: Any) -> Any:
    if isinstance(value, list):
        return [_nonfinite_tree(v) for v in value]
    if isinstance(value, str):
        if value in _NONFINITE:
            return _NONFINITE[value]
        raise ValueError(value)
    return value


def _name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp)


def no_json(default: Any = None, default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field kept out of the JSON (bulk data saved elsewhere, e.g. signal CSVs)."""
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata={"json": False}, compare=False, repr=False)
    return field(default=default, metadata={"json": False}, compare=False, repr=False)
