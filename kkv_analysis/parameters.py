"""Frozen, validated parameter dataclasses and their TOML loading.

Every block of the toolkit takes its values from a frozen dataclass built on
:class:`Validated`. Each field is declared with :func:`param`, which records
its shape, its domain, its unit and a one-line description (with the paper's
equation number where there is one). Validation happens on construction, so
an invalid object cannot exist; the same metadata feeds the configuration
tables of the reports, so what a report says about a parameter is what the
code checked.

Loading from a mapping (a parsed TOML table) is strict: unknown keys and
missing required keys are :class:`~kkv_analysis.errors.ConfigError` naming the
file and the dotted key path.

Why hand-written: the standard library gives frozen dataclasses but no
per-field domains or strict nested loading; pydantic would do both but adds a
heavy dependency and its own error format, while the rules here are a few
dozen lines and produce the error wording the project has fixed
(``plant.inertia[1] must be finite and > 0 [kg m^2]; got -0.5``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

import numpy as np

from .errors import ConfigError, ParameterError
from .limits import MAX_INT

__all__ = ["Validated", "param", "check_value", "from_mapping", "describe", "replace_path", "shown"]

_MISSING = dataclasses.MISSING


def param(
    default: Any = _MISSING,
    *,
    shape: tuple[int, ...] = (),
    domain: str = "finite",
    lo: float | None = None,
    hi: float | None = None,
    choices: tuple[str, ...] | None = None,
    unit: str = "",
    doc: str = "",
) -> Any:
    """Declare a validated field.

    Parameters
    ----------
    default : object, optional
        Default value; omitted means the key is required.
    shape : tuple of int
        ``()`` for a scalar, ``(3,)`` for a vector, ``(3, 3)`` for a matrix;
        ignored for ``domain="choice"``, ``"bool"`` and ``"int"``.
    domain : str
        ``"finite"``, ``"positive"`` (> 0), ``"nonneg"`` (>= 0), ``"range"``
        (``lo <= x <= hi``, either bound may be None), ``"open_range"``
        (``lo < x < hi``), ``"left_open"`` (``lo < x <= hi``), ``"right_open"``
        (``lo <= x < hi``), ``"int"`` (integer in ``[lo, hi]``, ``hi``
        defaulting to :data:`~kkv_analysis.limits.MAX_INT`), ``"choice"`` (one of
        ``choices``), ``"text"`` (non-empty string) or ``"bool"``.
    unit : str
        Physical unit shown in errors and reports.
    doc : str
        One-line description, citing the paper's equation where relevant.
    """
    meta = dict(shape=shape, domain=domain, lo=lo, hi=hi, choices=choices, unit=unit, doc=doc)
    if default is _MISSING:
        return field(metadata=meta)
    if isinstance(default, Validated):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def shown(value: Any, limit: int = 120) -> str:
    """``repr(value)`` for a message, shortened: a huge integer by its digits, a long text by its ends.

    ``repr`` of an integer of more than 4,300 digits raises ``ValueError`` in
    Python >= 3.11, and a 400-digit value buries the message; both are shown
    as ``<integer of 401 digits: 100000...000>``.
    """
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**30:
        digits = value.bit_length() * 0.30103
        try:
            text = str(value)
        except ValueError:
            return f"<integer of about {digits:.0f} digits>"
        return f"<integer of {len(text.lstrip('-'))} digits: {text[:8]}...{text[-3:]}>"
    try:
        text = repr(value)
    except (ValueError, RecursionError):
        return f"<{type(value).__name__} that cannot be shown>"
    if len(text) > limit:
        text = text[: limit // 2] + " ... " + text[-limit // 4:]
    return text


def _domain_text(meta: Mapping[str, Any]) -> str:
    d = meta["domain"]
    lo, hi = meta["lo"], meta["hi"]
    if d == "positive":
        return "finite and > 0"
    if d == "nonneg":
        return "finite and >= 0"
    if d == "range":
        parts = []
        if lo is not None:
            parts.append(f">= {lo:g}")
        if hi is not None:
            parts.append(f"<= {hi:g}")
        return "finite and " + " and ".join(parts)
    if d == "open_range":
        parts = []
        if lo is not None:
            parts.append(f"> {lo:g}")
        if hi is not None:
            parts.append(f"< {hi:g}")
        return "finite and " + " and ".join(parts)
    if d == "left_open":
        return f"a number in ({lo:g}, {hi:g}]"
    if d == "right_open":
        return f"a number in [{lo:g}, {hi:g})"
    if d == "int":
        upper = "2^63 - 1" if hi is None or hi == MAX_INT else f"{hi:,}"
        return f"an integer in [{lo:,}, {upper}]" if lo is not None else f"an integer <= {upper}"
    if d == "choice":
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    if d == "bool":
        return "true or false"
    if d == "text":
        return "a non-empty string"
    return "finite"


def _check_scalar(path: str, x: Any, meta: Mapping[str, Any]) -> float:
    unit = f" [{meta['unit']}]" if meta["unit"] else ""
    expected = _domain_text(meta)
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        what = expected if expected.startswith("a number") else f"a number, {expected}"
        raise ParameterError(f"{path} must be {what}{unit}; got {shown(x)}")
    try:
        v = float(x)
    except OverflowError:  # an integer beyond the float range (~1.8e308)
        raise ParameterError(f"{path} must be {expected}{unit}; got {shown(x)}") from None
    if not _in_domain(v, meta):
        raise ParameterError(f"{path} must be {expected}{unit}; got {shown(x)}")
    return v


def _convert(path: str, value: Any, meta: Mapping[str, Any]) -> Any:
    d = meta["domain"]
    if d == "text":
        if not isinstance(value, str) or not value.strip():
            raise ParameterError(f"{path} must be a non-empty string; got {shown(value)}")
        from .report.text_checks import bad_text  # L0, as this module

        bad = bad_text({"name": value})  # a text field is a one-line label (a run name, a host): no control characters
        if bad is not None:
            raise ParameterError(f"{path} must be printable text on one line; got {shown(value)}, which {bad[2]}")
        return value
    if d == "choice":
        if not isinstance(value, str) or value not in meta["choices"]:
            raise ParameterError(f"{path} must be {_domain_text(meta)}; got {shown(value)}")
        return value
    if d == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise ParameterError(f"{path} must be true or false; got {shown(value)}")
        return bool(value)
    if d == "int":
        upper = meta["hi"] if meta["hi"] is not None else MAX_INT
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or (
            meta["lo"] is not None and value < meta["lo"]
        ) or value > upper:
            raise ParameterError(f"{path} must be {_domain_text(meta)}; got {shown(value)}")
        return int(value)
    shape = meta["shape"]
    if shape == ():
        return _check_scalar(path, value, meta)
    fast = _plain_floats(value, shape, meta)
    if fast is not None:
        return fast
    arr = _object_array(value, len(shape))
    if arr is None or arr.shape != shape:
        raise ParameterError(
            f"{path} must have shape {shape} ({'x'.join(map(str, shape))} numbers); "
            f"got {shown(value)}"
        )
    flat = [
        _check_scalar(f"{path}[{']['.join(map(str, idx))}]", arr[idx], meta)
        for idx in np.ndindex(*shape)
    ]
    out = np.array(flat, dtype=float).reshape(shape)
    if len(shape) == 1:
        return tuple(float(v) for v in out)
    return tuple(tuple(float(v) for v in row) for row in out)


def _in_domain(v: float, meta: Mapping[str, Any]) -> bool:
    """``_check_scalar``'s domain test of a float."""
    if not math.isfinite(v):
        return False
    d, lo, hi = meta["domain"], meta["lo"], meta["hi"]
    if d == "positive":
        return v > 0
    if d == "nonneg":
        return v >= 0
    if d == "range":
        return (lo is None or v >= lo) and (hi is None or v <= hi)
    if d == "open_range":
        return (lo is None or v > lo) and (hi is None or v < hi)
    if d == "left_open":
        return lo < v <= hi
    if d == "right_open":
        return lo <= v < hi
    return True


def _plain_floats(value: Any, shape: tuple[int, ...], meta: Mapping[str, Any]) -> tuple | None:
    """What ``_convert`` returns for a vector or matrix of ``shape`` given as lists/tuples of Python floats,
    every one in its domain; None for anything else (which then takes the element-by-element path and its
    messages). A sampled scenario's tables are of this kind (a Monte Carlo chunk builds one per sample)."""
    if not isinstance(value, (list, tuple)) or len(value) != shape[0]:
        return None
    if len(shape) == 1:
        if all(type(x) is float and _in_domain(x, meta) for x in value):
            return tuple(value)
        return None
    if len(shape) == 2:
        n = shape[1]
        if all(isinstance(row, (list, tuple)) and len(row) == n and all(type(x) is float and _in_domain(x, meta)
                                                                          for x in row) for row in value):
            return tuple(tuple(row) for row in value)
    return None


def _object_array(value: Any, ndim: int) -> np.ndarray | None:
    """``value`` as an object array of at most ``ndim`` dimensions, or None if it is nested deeper or ragged.

    Only lists and tuples are descended into, and only ``ndim`` levels deep,
    so a value nested thousands of levels deep costs nothing and cannot
    exhaust the recursion limit.
    """
    def depth_ok(v: Any, level: int) -> bool:
        if not isinstance(v, (list, tuple)):
            return True
        if level == ndim:
            return False
        return all(depth_ok(e, level + 1) for e in v)

    if not depth_ok(value, 0):
        return None
    try:
        return np.asarray(value, dtype=object)
    except (ValueError, TypeError):
        return None


def check_value(path: str, value: Any, **spec: Any) -> Any:
    """Validate one loose value (not a dataclass field) with the rules of :func:`param`.

    ``spec`` takes the keywords of :func:`param` except ``default`` and ``doc``.
    """
    meta = dict(shape=(), domain="finite", lo=None, hi=None, choices=None, unit="")
    meta.update(spec)
    return _convert(path, value, meta)


@dataclass(frozen=True)
class Validated:
    """Base of every parameter dataclass: validates every field on construction.

    Subclasses set ``section`` (the dotted prefix used in messages, e.g.
    ``"plant"``) and may override :meth:`_check` for cross-field rules.
    """

    section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            meta = f.metadata
            value = getattr(self, f.name)
            path = f"{self.section}.{f.name}" if self.section else f.name
            nested = _nested_type(type(self), f.name)
            if nested is not None:
                if not isinstance(value, nested):
                    raise ParameterError(f"{path} must be a {nested.__name__}; got {shown(value)}")
                continue
            if not meta:
                continue
            object.__setattr__(self, f.name, _convert(path, value, meta))
        self._check()

    def _check(self) -> None:
        """Cross-field validation; raise ParameterError. Default: nothing."""

    def _fail(self, name: str, message: str) -> None:
        path = f"{self.section}.{name}" if self.section else name
        raise ParameterError(f"{path} {message}")

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (tuples as lists), suitable for TOML/JSON."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Validated):
                out[f.name] = v.to_dict()
            elif isinstance(v, tuple):
                out[f.name] = np.asarray(v).tolist()
            else:
                out[f.name] = v
        return out


@functools.lru_cache(maxsize=None)
def _type_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _nested_type(cls: type, name: str) -> type | None:
    t = _type_hints(cls).get(name)
    if isinstance(t, type) and issubclass(t, Validated):
        return t
    return None


def from_mapping(
    cls: type[Validated], mapping: Mapping[str, Any], *, source: str = "<dict>", prefix: str = ""
) -> Any:
    """Build ``cls`` from a (TOML) mapping, strictly.

    Parameters
    ----------
    cls : type
        A :class:`Validated` subclass.
    mapping : Mapping
        Parsed table. Nested tables build nested dataclasses.
    source : str
        File name used in error messages.
    prefix : str
        Dotted key path of ``mapping`` inside the file.

    Raises
    ------
    ConfigError
        Unknown key, missing required key, or a table where a value was
        expected (and vice versa).
    ParameterError
        A value outside its domain; the message names the file and key path.
    """
    if not isinstance(mapping, Mapping):
        where = prefix or "<top level>"
        raise ConfigError(f"{source}: '{where}' must be a table; got {shown(mapping)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        key = f"{prefix}.{unknown[0]}" if prefix else unknown[0]
        raise ConfigError(
            f"{source}: unknown key '{key}'; expected one of: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        path = f"{prefix}.{name}" if prefix else name
        if name not in mapping:
            if f.default is _MISSING and f.default_factory is _MISSING:
                raise ConfigError(f"{source}: missing required key '{path}'")
            continue
        sub = _nested_type(cls, name)
        if sub is not None:
            kwargs[name] = from_mapping(sub, mapping[name], source=source, prefix=path)
        else:
            if isinstance(mapping[name], Mapping):
                raise ConfigError(f"{source}: '{path}' must be a value, not a table")
            kwargs[name] = mapping[name]
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {_reprefix(str(exc), cls.section, prefix)}") from None


def _reprefix(message: str, section: str, prefix: str) -> str:
    """Replace a class's own section name by the key path used in the file."""
    if section and prefix and message.startswith(section + "."):
        return prefix + message[len(section):]
    if prefix and not section:
        return f"{prefix}.{message}"
    return message


def describe(obj: Validated, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """Rows ``(key, value, unit, description)`` for a report's configuration table."""
    rows: list[tuple[str, str, str, str]] = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f"{prefix}.{f.name}" if prefix else f.name
        if isinstance(v, Validated):
            rows.extend(describe(v, key))
            continue
        if isinstance(v, tuple):
            text = _format_nested(v)
        elif isinstance(v, float):
            text = f"{v:.6g}"
        else:
            text = str(v)
        rows.append((key, text, f.metadata.get("unit", ""), f.metadata.get("doc", "")))
    return rows


def _format_nested(v: Any) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(_format_nested(x) for x in v) + "]"
    return f"{v:.6g}"


def replace_path(obj: Validated, path: str, value: Any, *, _full: str | None = None) -> Any:
    """Return a copy of ``obj`` with the dotted field ``path`` set to ``value``.

    Used by sweeps and by working-condition overrides; the copy is validated.

    Raises
    ------
    ConfigError
        ``path`` does not name a field (the message gives the whole path).
    """
    full = _full or path
    head, _, rest = path.partition(".")
    if not isinstance(obj, Validated) or head not in {f.name for f in dataclasses.fields(obj)}:
        raise ConfigError(f"unknown parameter '{full}'")
    if rest:
        return dataclasses.replace(obj, **{head: replace_path(getattr(obj, head), rest, value, _full=full)})
    return dataclasses.replace(obj, **{head: value})
