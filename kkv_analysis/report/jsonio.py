"""Deterministic JSON output for study results.

Every study writes a JSON file beside its PDF. The file must be byte-identical
for identical inputs and always valid JSON (RFC 8259), which the standard
:mod:`json` module does not guarantee on its own: it writes ``NaN`` and
``Infinity`` (not JSON) and rejects numpy scalars, arrays, tuples-as-keys,
dataclasses and paths. :func:`to_jsonable` therefore converts a result to
plain Python first, with these documented rules:

==============================  ==========================================
input                           output
==============================  ==========================================
``None``, ``bool``, ``str``     unchanged
``int``, numpy integer          ``int``
``float``, numpy floating       ``float``; non-finite values become the
                                *strings* ``"nan"``, ``"inf"``, ``"-inf"``
numpy ``bool_``                 ``bool``
numpy ``ndarray``               nested lists (0-d arrays: a scalar)
``list``, ``tuple``             list
``set``, ``frozenset``          list sorted by the elements' canonical JSON
mapping                         ``dict``; keys must be ``str`` or integers
                                (integers become decimal strings)
dataclass instance              :func:`dataclasses.asdict`, then converted
``pathlib.PurePath``            ``str(path)``
anything else                   :class:`TypeError` naming where it is
==============================  ==========================================

:func:`write_json` then serialises with ``sort_keys=True``, ``indent=2``,
ASCII-only output, a trailing newline and ``allow_nan=False`` -- so a
non-finite float that slipped past the conversion raises instead of producing
invalid JSON -- and writes atomically (:mod:`kkv_analysis.report.atomic`).

A reader must therefore treat the strings ``"nan"``, ``"inf"`` and ``"-inf"``
in a numeric field as the corresponding floats (``float("nan")`` etc. parse
them directly).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from kkv_analysis.errors import ReportError
from kkv_analysis.report.atomic import atomic_write_text

__all__ = ["to_jsonable", "write_json", "dumps"]


def _float(value: float) -> float | str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def _key(key: Any, where: str) -> str:
    if isinstance(key, str):
        return key
    if isinstance(key, (bool, np.bool_)):
        raise TypeError(f"{where}: mapping key {key!r} is a bool; use str keys")
    if isinstance(key, (int, np.integer)):
        return str(int(key))
    raise TypeError(
        f"{where}: mapping key {key!r} of type {type(key).__name__} is not "
        "str or int"
    )


def _convert(obj: Any, where: str) -> Any:
    # Order matters: bool before int (bool is an int), np.bool_ separately.
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _float(float(obj))
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "c":
            raise TypeError(
                f"{where}: complex array is not JSON; store real and imaginary "
                "parts explicitly"
            )
        if obj.ndim == 0:
            return _convert(obj.item(), where)
        return [_convert(item, f"{where}[{i}]") for i, item in enumerate(obj)]
    if isinstance(obj, PurePath):
        return str(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _convert(dataclasses.asdict(obj), where)
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for key, value in obj.items():
            skey = _key(key, where)
            if skey in out:
                raise ValueError(
                    f"{where}: keys {key!r} and {skey!r} collide after "
                    "conversion to str"
                )
            out[skey] = _convert(value, f"{where}.{skey}")
        return out
    if isinstance(obj, (list, tuple)):
        return [_convert(item, f"{where}[{i}]") for i, item in enumerate(obj)]
    if isinstance(obj, (set, frozenset)):
        items = [_convert(item, f"{where}{{}}") for item in obj]
        return sorted(items, key=lambda x: json.dumps(x, sort_keys=True))
    raise TypeError(
        f"{where}: object of type {type(obj).__module__}.{type(obj).__qualname__} "
        "is not JSON-serialisable (see kkv_analysis.report.jsonio for the "
        "supported types)"
    )


def to_jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON-compatible Python values.

    Parameters
    ----------
    obj : object
        A result: nested mappings, sequences, numpy values, dataclasses,
        paths (see the module docstring for the full table of rules).

    Returns
    -------
    object
        Built only from ``dict`` (str keys), ``list``, ``str``, ``int``,
        finite ``float``, ``bool`` and ``None``. Non-finite floats are the
        strings ``"nan"``, ``"inf"`` and ``"-inf"``.

    Raises
    ------
    TypeError
        For an unsupported type (including complex numbers); the message
        gives its location, e.g. ``$.runs[2].error``.
    ValueError
        If two mapping keys become the same string (``1`` and ``"1"``).
    """
    return _convert(obj, "$")


def dumps(obj: Any) -> str:
    """Serialise ``obj`` exactly as :func:`write_json` writes it.

    Parameters
    ----------
    obj : object
        Anything accepted by :func:`to_jsonable`.

    Returns
    -------
    str
        Sorted-key, 2-space-indented, ASCII-only JSON with a trailing newline.
    """
    return (
        json.dumps(
            to_jsonable(obj),
            sort_keys=True,
            indent=2,
            ensure_ascii=True,
            allow_nan=False,
        )
        + "\n"
    )


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as deterministic JSON to ``path``, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; the parent directory is created if missing.
    data : object
        Anything accepted by :func:`to_jsonable`.

    Returns
    -------
    pathlib.Path
        The target path.

    Raises
    ------
    TypeError, ValueError
        If ``data`` cannot be converted (nothing is written).
    kkv_analysis.errors.ReportError
        If the file cannot be written; the target is untouched and no
        temporary file remains.
    """
    text = dumps(data)
    try:
        return atomic_write_text(path, text, encoding="ascii")
    except OSError as exc:
        raise ReportError(f"could not write JSON report {str(path)!r}: {exc}") from exc
