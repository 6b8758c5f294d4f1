"""Studies: a TOML file in ``studies/`` + ``run(config) -> result`` + ``render(result, pdf)``.

:func:`load_study` reads a study file and dispatches on ``[study].kind`` to
the module that implements it; :func:`load_result` reads a saved result back.
Each study module exposes

* ``load(mapping, source, raw) -> config`` (strict validation),
* ``RESULT_TYPE``: the study's typed result, a frozen dataclass deriving from
  :class:`~kkv_analysis.report.typed.StudyResult` (one JSON round trip,
  schema-versioned; ``findings()`` answers the paper's claims of
  :mod:`kkv_analysis.studies.claims`),
* ``run(config, *, quick=False, progress=None) -> RESULT_TYPE``; a study may
  take further keywords, which the CLI passes when ``run`` declares them:
  ``output_dir`` (the CLI's ``--output``, e.g. for a resumable store) and
  ``scheduler`` (``--scheduler``, a dask address),
* ``render(result, pdf_path)`` (the PDF; the CLI writes the JSON beside it),
* optionally ``write_signals(result, dir)`` and ``read_signals(result,
  json_path)`` (sampled signals as CSV beside the JSON, and back),
  ``write_tables(result, out_dir, stem)`` (extra CSV files),
  ``table_names(stem)`` (the files ``write_tables`` writes, checked by the CLI
  before any work), ``store_names(config)`` (files the study keeps in the
  output directory itself, e.g. a sample store) and ``summary_lines(result)``
  (what the CLI prints at the end).

``kkv run`` (:func:`kkv_analysis.studies.runner.run_study`) checks the output
location before any work and writes the files of one run into a staging
folder replaced as a unit (:mod:`kkv_analysis.report.outputs`).
"""

from __future__ import annotations

import importlib
import inspect
import os
import tomllib
from pathlib import Path
from typing import Any

from ..errors import ConfigError, SimulationTypeError
from ..parameters import shown

__all__ = ["STUDY_KINDS", "load_result", "load_study", "read_toml", "study_module"]

STUDY_KINDS = {
    "paper_reproduction": "kkv_analysis.studies.paper_reproduction",
    "monte_carlo": "kkv_analysis.studies.monte_carlo",
    "method_comparison": "kkv_analysis.studies.method_comparison",
    "proof_audit": "kkv_analysis.studies.proof_audit",
    "margins": "kkv_analysis.studies.margins",
    "overview": "kkv_analysis.studies.overview",
}


def study_module(kind: Any, source: str = "<study>"):
    """The module implementing study ``kind`` (``source``: the file name for the message)."""
    if not isinstance(kind, str) or kind not in STUDY_KINDS:
        raise ConfigError(f"{source}: study.kind must be one of {sorted(STUDY_KINDS)}; got {shown(kind)}")
    return importlib.import_module(STUDY_KINDS[kind])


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


def load_study(path: str | Path) -> tuple[Any, Any, bytes]:
    """Read and validate a study file.

    Returns
    -------
    (module, config, raw_bytes)
    """
    if not isinstance(path, (str, os.PathLike)) or (isinstance(path, str) and not path):
        raise SimulationTypeError(f"load_study: path must be the path of a study file (str or Path); got {shown(path)}")
    path = Path(path)
    mapping = read_toml(path)
    raw = path.read_bytes()
    study = mapping.get("study")
    if not isinstance(study, dict) or "kind" not in study:
        raise ConfigError(f"{path.name}: missing required key 'study.kind'")
    module = study_module(study["kind"], path.name)
    # a study that refers to other files (the proof audit's trajectory study) reads them relative to this one
    extra = {"directory": path.parent} if "directory" in inspect.signature(module.load).parameters else {}
    return module, module.load(mapping, path.name, raw, **extra), raw


def load_result(path: str | Path):
    """The typed result of a study run, read back from the ``<study>.json`` that ``kkv run`` wrote.

    The study module's ``RESULT_TYPE`` decodes it
    (:func:`~kkv_analysis.report.typed.result_from_json`); a study that keeps
    bulk data beside the JSON (the sampled signals of ``<study>-signals/``)
    reads it back with its ``read_signals(result, json_path)``.

    Raises
    ------
    FileNotFoundError
        No such file.
    ReportError
        Not a study result, a study kind this version does not know, a
        schema version it does not read, or a malformed field (the message
        names the JSON path).
    """
    from ..errors import ReportError
    from ..report.typed import read_result_json, result_from_json

    path = Path(path)
    data = read_result_json(path)
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in STUDY_KINDS:
        raise ReportError(f"{path}: 'kind' must be one of {sorted(STUDY_KINDS)}; got {shown(kind)}")
    module = study_module(kind, path.name)
    result_type = getattr(module, "RESULT_TYPE", None)
    if result_type is None:
        raise ReportError(f"{path}: {kind} results cannot be loaded back yet (the study has no typed result)")
    result = result_from_json(result_type, data, str(path.name))
    if hasattr(module, "read_signals"):
        result = module.read_signals(result, path)
    return result
