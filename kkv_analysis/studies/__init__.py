"""Studies: a TOML file in ``studies/`` + ``run(config) -> result`` + ``render(result, dir)``.

:func:`load_study` reads a study file and dispatches on ``[study].kind`` to
the module that implements it. Each study module exposes

* ``load(mapping, source, raw) -> config`` (strict validation),
* ``run(config, *, quick=False, progress=None) -> dict`` (plain data); a
  study may take further keywords, which the CLI passes when ``run``
  declares them: ``output_dir`` (the CLI's ``--output``, e.g. for a
  resumable store) and ``scheduler`` (``--scheduler``, a dask address),
* ``render(result, pdf_path)`` (the PDF; the CLI writes the JSON beside it),
* optionally ``write_signals(result, dir)`` (with ``_signals`` in the
  result), ``write_tables(result, out_dir, stem)`` (extra CSV files) and
  ``summary_lines(result)`` (what the CLI prints at the end).
"""

from __future__ import annotations

import importlib
import inspect
import tomllib
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["STUDY_KINDS", "load_study", "study_module"]

STUDY_KINDS = {
    "paper_reproduction": "kkv_analysis.studies.paper_reproduction",
    "monte_carlo": "kkv_analysis.studies.monte_carlo",
    "method_comparison": "kkv_analysis.studies.method_comparison",
    "proof_audit": "kkv_analysis.studies.proof_audit",
    "margins": "kkv_analysis.studies.margins",
}


def study_module(kind: str):
    """The module implementing study ``kind``."""
    if kind not in STUDY_KINDS:
        raise ConfigError(f"[study].kind must be one of {sorted(STUDY_KINDS)}; got {kind!r}")
    return importlib.import_module(STUDY_KINDS[kind])


def load_study(path: str | Path) -> tuple[Any, Any, bytes]:
    """Read and validate a study file.

    Returns
    -------
    (module, config, raw_bytes)
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"study file not found: {path}")
    raw = path.read_bytes()
    try:
        mapping = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path.name}: not valid TOML: {exc}") from None
    study = mapping.get("study")
    if not isinstance(study, dict) or "kind" not in study:
        raise ConfigError(f"{path.name}: missing required key 'study.kind'")
    module = study_module(study["kind"])
    # a study that refers to other files (the proof audit's trajectory study) reads them relative to this one
    extra = {"directory": path.parent} if "directory" in inspect.signature(module.load).parameters else {}
    return module, module.load(mapping, path.name, raw, **extra), raw
