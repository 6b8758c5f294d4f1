"""The study protocol: what a study module offers, declared once by the module, never probed.

A study is one module and one TOML file. The module defines ``load``, ``run``
and ``render`` (the required part, :class:`StudyModule`) and declares in
``HOOKS`` (a :class:`StudyHooks`) which optional keywords its ``load`` and
``run`` take and which optional functions it has. The runner, the registry
and the CLI read ``HOOKS``; before, they probed modules with
``inspect.signature`` and ``hasattr``, so a renamed keyword or a helper
function that happened to carry a hook's name changed what a run did
silently. ``tests/test_study_protocol.py`` checks every registered study's
declaration against its functions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Protocol, runtime_checkable

from ..errors import ConfigError

__all__ = ["StudyHooks", "StudyModule", "hooks_of"]


@runtime_checkable
class StudyModule(Protocol):
    """The required part of a study module (a module object satisfies it by its functions)."""

    def load(self, mapping: Any, source: str, raw: bytes = b"", **kw: Any) -> Any: ...

    def run(self, config: Any, *, quick: bool = False, progress: Any = None, **kw: Any) -> Any: ...

    def render(self, result: Any, path: Any) -> Any: ...


@dataclass(frozen=True)
class StudyHooks:
    """The optional part of a study module.

    Attributes
    ----------
    load_takes_directory : bool
        ``load(..., directory=)``: the study reads other files relative to its own.
    run_takes_output_dir, run_takes_scheduler : bool
        ``run(..., output_dir=)`` (a store or other studies' files beside the report) and
        ``run(..., scheduler=)`` (runs on dask; ``kkv run --scheduler``).
    table_names, write_tables : callable or None
        ``table_names(stem)``: the CSV tables a run writes; ``write_tables(result, folder, stem)``.
    write_signals, read_signals : callable or None
        ``write_signals(result, folder)``: sampled signals as CSV; ``read_signals(result, json_path)``
        reads them back when a saved result is loaded.
    store_names : callable or None
        ``store_names(config)``: files of a resumable store kept across runs.
    summary_lines : callable or None
        ``summary_lines(result)``: the console's lines after a run.
    """

    load_takes_directory: bool = False
    run_takes_output_dir: bool = False
    run_takes_scheduler: bool = False
    table_names: Callable[[str], Any] | None = None
    write_tables: Callable[..., Any] | None = None
    write_signals: Callable[..., Any] | None = None
    read_signals: Callable[..., Any] | None = None
    store_names: Callable[[Any], Any] | None = None
    summary_lines: Callable[[Any], Any] | None = None


def hooks_of(module: ModuleType) -> StudyHooks:
    """The declared hooks of a study module (a ``ConfigError`` naming the module when it declares none)."""
    hooks = getattr(module, "HOOKS", None)
    if not isinstance(hooks, StudyHooks) or not isinstance(module, StudyModule):
        raise ConfigError(
            f"study module {getattr(module, '__name__', module)!r} does not follow the study protocol: it must "
            f"define load, run and render and declare HOOKS = StudyHooks(...) (kkv_analysis.studies.protocol)"
        )
    return hooks
