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

The six studies that answer the paper's claims are registered in
:mod:`kkv_analysis.studies.registry` (which the overview study, combining
them, uses); this package adds the overview, the worst-case and the retune study to
:data:`STUDY_KINDS`.

``kkv run`` (:func:`kkv_analysis.studies.runner.run_study`) checks the output
location before any work and writes the files of one run into a staging
folder replaced as a unit (:mod:`kkv_analysis.report.outputs`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..parameters import Validated, shown
from . import keys, registry
from .common import read_toml

__all__ = ["STUDY_KINDS", "load_result", "load_study", "read_toml", "register_kind", "render_saved", "study_module"]

#: Every study kind, kind -> module: the six of :data:`~kkv_analysis.studies.registry.STUDIES`, the overview and
#: the worst-case study (which searches the Monte Carlo study's uncertainty set) and the retune study (which searches
#: the gains); neither answers a claim of its own.
STUDY_KINDS = {**registry.STUDIES, "overview": "kkv_analysis.studies.overview.study",
               "worst_case": "kkv_analysis.studies.worst_case.study", "retune": "kkv_analysis.studies.retune.study"}


def register_kind(kind: str, module: str, text: str, settings: type | None = None) -> None:
    """Add a study kind (``docs/extending.md``, "Add a study kind").

    Parameters
    ----------
    kind : str
        The ``[study].kind`` value of its files (a new identifier).
    module : str
        The dotted name of its study module (``load``, ``run``, ``render``, ``RESULT_TYPE``, ``HOOKS``),
        imported on first use.
    text : str
        One line for ``kkv list`` and the key reference.
    settings : type, optional
        Its ``[study]`` settings, a :class:`~kkv_analysis.parameters.Validated` class with ``section = "study"``:
        the key reference and the JSON schema are generated from it.
    """
    if not isinstance(kind, str) or not kind.isidentifier():
        raise ConfigError(f"register_kind: kind must be an identifier (str); got {shown(kind)}")
    if kind in STUDY_KINDS:
        raise ConfigError(f"register_kind: a study kind {kind!r} is registered already ({STUDY_KINDS[kind]})")
    if not isinstance(module, str) or not all(p.isidentifier() for p in module.split(".")):
        raise ConfigError(f"register_kind: module must be a dotted module name (str); got {shown(module)}")
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"register_kind: text must be a non-empty line (str); got {shown(text)}")
    if settings is not None and not (isinstance(settings, type) and issubclass(settings, Validated)
                                     and getattr(settings, "section", None) == "study"):
        raise ConfigError(f"register_kind: settings must be a Validated class with section 'study'; got "
                          f"{shown(settings)}")
    STUDY_KINDS[kind] = module
    keys.KINDS_TEXT[kind] = text
    if settings is not None:
        keys.SETTINGS_OF[kind] = f"{settings.__module__}:{settings.__qualname__}"


def study_module(kind: Any, source: str = "<study>"):
    """The module implementing study ``kind`` (``source``: the file name for the message)."""
    return registry.study_module(kind, source, STUDY_KINDS)


def load_study(path: str | Path) -> tuple[Any, Any, bytes]:
    """Read and validate a study file of any kind (:func:`kkv_analysis.studies.registry.load_study`).

    Returns
    -------
    (module, config, raw_bytes)
    """
    return registry.load_study(path, STUDY_KINDS)


def load_result(path: str | Path):
    """The typed result of a study run of any kind, read back from the ``<study>.json`` that ``kkv run`` wrote
    (:func:`kkv_analysis.studies.registry.load_result`)."""
    return registry.load_result(path, STUDY_KINDS)


def render_saved(path: str | Path, pdf: str | Path | None = None) -> Path:
    """The PDF of a saved result of any kind, rendered again (:func:`kkv_analysis.studies.registry.render_saved`)."""
    return registry.render_saved(path, pdf, STUDY_KINDS)
