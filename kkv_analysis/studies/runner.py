"""Run one study end to end and write its files: the core of ``kkv run``, shared with the overview study.

:func:`run_study` checks the output location before any work, runs the study, renders its PDF, writes its
JSON and tables into a staging folder and replaces the previous run's files as a unit
(:mod:`kkv_analysis.report.outputs`). ``--quick`` files carry ``-quick`` in their names, so a smoke run never
replaces a full one (:func:`output_stem`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .protocol import hooks_of

__all__ = ["output_set", "output_stem", "public_json", "has_signals", "run_study", "study_extras"]


def output_stem(study_path: str | Path, quick: bool) -> str:
    """The stem of a study run's files: the study file's stem, plus ``-quick`` for a ``--quick`` run."""
    return Path(study_path).stem + ("-quick" if quick else "")


def output_set(module, config, out_dir: Path, stem: str):
    """The :class:`~kkv_analysis.report.outputs.OutputSet` of one study run: the names it will write, by kind."""
    from ..report.outputs import OutputSet

    hooks = hooks_of(module)
    files = [f"{stem}.pdf", f"{stem}.json"]
    if hooks.table_names is not None:
        files += list(hooks.table_names(stem))
    folders = [f"{stem}-signals"] if hooks.write_signals is not None else []
    kept = list(hooks.store_names(config)) if hooks.store_names is not None else []
    return OutputSet(out_dir, stem, files=files, folders=folders, kept=kept)


def public_json(result):
    """The JSON form of a study result: a typed result's :func:`~kkv_analysis.report.typed.result_to_json`,
    or (for a study still returning plain data) its keys not starting with ``_``."""
    from ..report.jsonio import to_jsonable
    from ..report.typed import StudyResult, result_to_json

    if isinstance(result, StudyResult):
        return result_to_json(result)
    return to_jsonable({k: v for k, v in result.items() if not k.startswith("_")})


def has_signals(result) -> bool:
    """Whether a result carries sampled signals to write as CSV (``signals`` of a typed result, ``_signals``)."""
    if isinstance(result, dict):
        return "_signals" in result
    return bool(getattr(result, "signals", None))


def study_extras(module, out_dir: Path, scheduler: str | None) -> dict[str, Any]:
    """The keywords among ``output_dir`` and ``scheduler`` that the study declares its ``run`` takes, with values."""
    hooks = hooks_of(module)
    extra: dict[str, Any] = {"output_dir": out_dir} if hooks.run_takes_output_dir else {}
    if scheduler is not None and hooks.run_takes_scheduler:
        extra["scheduler"] = scheduler
    return extra


def run_study(module, config, study_path: str | Path, out_dir: str | Path, *, quick: bool, progress=None,
              scheduler: str | None = None) -> tuple[Any, list[Path]]:
    """Run a loaded study and write its files; returns ``(result, written paths)``.

    Nothing is left half-written: on any failure (or an interrupt) the staging folder is abandoned and the
    previous run's files stay as they were.
    """
    from ..report import write_json

    out_dir = Path(out_dir)
    stem = output_stem(study_path, quick)
    outputs = output_set(module, config, out_dir, stem)
    outputs.prepare()  # before any work: the location is usable, a crashed earlier run is rolled forward
    try:
        result = module.run(config, quick=quick, progress=progress, **study_extras(module, out_dir, scheduler))
        public = public_json(result)  # fails before writing anything if the result cannot be saved
        module.render(result, outputs.path(f"{stem}.pdf"))
        write_json(outputs.path(f"{stem}.json"), public)
        hooks = hooks_of(module)
        if hooks.write_signals is not None and has_signals(result):
            hooks.write_signals(result, outputs.path(f"{stem}-signals"))
        if hooks.write_tables is not None:
            hooks.write_tables(result, outputs.staging, stem)
        written = outputs.commit()
    except BaseException:
        outputs.abandon()
        raise
    return result, written
