"""The registry of the studies that answer the paper's claims, and the loaders that dispatch on it.

:data:`STUDIES` maps each study kind to the module implementing it, by name
(imported on first use). The overview study, which runs and combines these
six, is not in it: it is registered by the package
(:data:`kkv_analysis.studies.STUDY_KINDS`), whose :func:`~kkv_analysis.studies.load_study`,
:func:`~kkv_analysis.studies.load_result` and :func:`~kkv_analysis.studies.study_module`
are these functions with every kind. So the overview imports this module and
this module never names the overview: no import cycle.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ConfigError, SimulationTypeError
from ..parameters import shown
from .common import read_toml, recording_reads
from .protocol import hooks_of
from ..report.text_checks import bad_text

__all__ = ["STUDIES", "input_files", "load_result", "load_study", "render_saved", "study_module"]

#: id(config) -> (config, the files its load read): :func:`input_files` (the config is kept alive with them).
_INPUTS: dict[int, tuple[Any, tuple[Path, ...]]] = {}
_INPUTS_KEPT = 64  # the configurations of the last loads (a process loads a handful)

#: The six studies, kind -> module (the overview combines their findings).
STUDIES = {
    "paper_reproduction": "kkv_analysis.studies.paper_reproduction.study",
    "monte_carlo": "kkv_analysis.studies.monte_carlo.study",
    "method_comparison": "kkv_analysis.studies.method_comparison.study",
    "proof_audit": "kkv_analysis.studies.proof_audit.study",
    "margins": "kkv_analysis.studies.margins.study",
    "robust_stability": "kkv_analysis.studies.robust_stability.study",
}


def study_module(kind: Any, source: str = "<study>", kinds: Mapping[str, str] = STUDIES):
    """The module implementing study ``kind`` (``source``: the file name for the message; ``kinds``: the
    registry, kind -> module name)."""
    if not isinstance(kind, str) or kind not in kinds:
        raise ConfigError(f"{source}: study.kind must be one of {sorted(kinds)}; got {shown(kind)}")
    return importlib.import_module(kinds[kind])


def load_study(path: str | Path, kinds: Mapping[str, str] = STUDIES) -> tuple[Any, Any, bytes]:
    """Read and validate a study file (of one of the ``kinds``).

    Returns
    -------
    (module, config, raw_bytes)
    """
    if not isinstance(path, (str, os.PathLike)) or (isinstance(path, str) and not path):
        raise SimulationTypeError(f"load_study: path must be the path of a study file (str or Path); got {shown(path)}")
    path = Path(path)
    with recording_reads() as files:
        mapping = read_toml(path)
        raw = path.read_bytes()
        study = mapping.get("study")
        if not isinstance(study, dict) or "kind" not in study:
            raise ConfigError(f"{path.name}: missing required key 'study.kind'")
        module = study_module(study["kind"], path.name, kinds)
        bad = bad_text(mapping)  # control characters break a later stage (the figures): refused here
        if bad is not None:
            raise ConfigError(f"{path.name}: {bad[0]} = {shown(bad[1])} {bad[2]}; names, titles and texts must "
                              "be printable (a label one line)")
        # a study that refers to other files (the proof audit's trajectory study) reads them relative to this one
        extra = {"directory": path.parent} if hooks_of(module).load_takes_directory else {}
        config = module.load(mapping, path.name, raw, **extra)
    while len(_INPUTS) >= _INPUTS_KEPT:
        del _INPUTS[next(iter(_INPUTS))]
    _INPUTS[id(config)] = (config, tuple(dict.fromkeys(files)))
    return module, config, raw


def input_files(config: Any) -> tuple[Path, ...]:
    """The files :func:`load_study` read to build ``config`` (the study file first); empty for a config
    built otherwise."""
    entry = _INPUTS.get(id(config))
    return entry[1] if entry is not None and entry[0] is config else ()


def load_result(path: str | Path, kinds: Mapping[str, str] = STUDIES):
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
    from ..errors import ResultFileError
    from ..report.typed import read_result_json, result_from_json

    path = Path(path)
    data = read_result_json(path)
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in kinds:
        raise ResultFileError(f"{path}: 'kind' must be one of {sorted(kinds)}; got {shown(kind)}")
    module = study_module(kind, path.name, kinds)
    result_type = getattr(module, "RESULT_TYPE", None)
    if result_type is None:
        raise ResultFileError(f"{path}: {kind} results cannot be loaded back yet (the study has no typed result)")
    result = result_from_json(result_type, data, str(path.name))
    read_signals = hooks_of(module).read_signals
    if read_signals is not None:
        result = read_signals(result, path)
    return result


def render_saved(path: str | Path, pdf: str | Path | None = None, kinds: Mapping[str, str] = STUDIES) -> Path:
    """Render the PDF of a saved result again (``kkv render``); returns the PDF's path.

    The result file is input: :func:`load_result` refuses what it cannot read back, the PDF may not be
    the result file itself (a result named ``x.pdf`` rendered beside itself) nor too long a name, and a
    result whose values the report cannot draw (a renderer's ``ValueError``, ``TypeError``, ... on a file
    that was edited after ``kkv run`` wrote and rendered it, or markup typst cannot compile) is a
    :class:`~kkv_analysis.errors.ResultFileError` naming the file. Only a PDF that cannot be written
    (``OSError``) stays a :class:`~kkv_analysis.errors.ReportError`.
    """
    from ..errors import ParameterError, ReportError, ResultFileError
    from ..limits import check_file_name

    path = Path(path)
    result = load_result(path, kinds)
    module = study_module(result.kind, path.name, kinds)
    target = Path(pdf) if pdf is not None else path.with_suffix(".pdf")
    try:
        check_file_name(target.name, f"--pdf {target}")
    except ParameterError as exc:
        raise ResultFileError(str(exc)) from None
    if target.resolve() == path.resolve() or (target.exists() and os.path.samefile(target, path)):
        raise ResultFileError(f"--pdf {target} is the result file itself; give another name for the PDF")
    try:
        module.render(result, target)
    except (OSError, ResultFileError, MemoryError):
        raise
    except ReportError as exc:
        if isinstance(exc.__cause__, OSError):  # the PDF could not be written: not the file's fault
            raise
        raise _undrawable(path, exc) from None
    except Exception as exc:  # noqa: BLE001 -- whatever a renderer raises on values kkv run never wrote
        raise _undrawable(path, exc) from None
    return target


def _undrawable(path: Path, exc: Exception):
    from ..errors import ResultFileError

    return ResultFileError(
        f"result file {path}: its values cannot be drawn ({type(exc).__name__}: {shown(str(exc), 200)}); it is not "
        "a result this version wrote unchanged (kkv run renders every result it writes)")
