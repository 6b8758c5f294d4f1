"""The identity of the code that computes a stored record: a digest of the analysis sources.

A resumable study keeps its records in a store (:mod:`.store`, :mod:`.search`)
and, on a second run, reuses every record whose configuration it recognises.
The configuration alone is not enough: a record computed by an older
version of an analysis (a bound made tighter, a refinement made exact) is
not what the current code computes, and resuming from it would report the
old number as today's. So every store fingerprint also carries
:func:`analysis_code_digest`, and a store written by other analysis code is
refused with a message that says so (the store is kept, never deleted: the
user decides).

What counts as analysis code: every module of the package except the ones
that cannot change a stored record — the report package and the studies'
report, figure and re-render modules (they only draw what is stored; the
report package's record codecs, :data:`RECORD_CODECS`, stay in), the
command line, the console's progress and compile notices. An edit of a
caption therefore does not throw away an hour of Monte Carlo runs; an edit
of a block, an analysis, a study's run or its result type does.
"""

from __future__ import annotations

import functools
from pathlib import Path

from ..blocks.kernel import files_digest

__all__ = ["analysis_code_digest", "analysis_sources", "PRESENTATION_ONLY", "RECORD_CODECS"]

_PACKAGE = Path(__file__).resolve().parent.parent

#: Modules (relative to the package, ``*`` a study kind) that only present stored results or talk to the
#: console: excluded from the digest.
PRESENTATION_ONLY = (
    "report/*", "report/**/*", "cli.py", "__main__.py", "progress.py", "engine/notice.py",
    "studies/*/report.py", "studies/*/figures.py", "studies/*/rerun.py", "studies/figure_scales.py",
)

#: Modules of the report package that write or read the records themselves (the canonical JSON, the typed
#: results' round trip): kept in the digest although the rest of the package is not.
RECORD_CODECS = ("report/jsonio.py", "report/typed.py")


def analysis_sources(package: Path = _PACKAGE) -> list[Path]:
    """The package's ``.py`` files that can change a stored record, sorted (see :data:`PRESENTATION_ONLY`)."""
    return sorted(p for p in package.rglob("*.py")
                  if "__pycache__" not in p.parts
                  and (p.relative_to(package).as_posix() in RECORD_CODECS
                       or not any(p.relative_to(package).match(pattern) for pattern in PRESENTATION_ONLY)))


@functools.cache
def analysis_code_digest() -> str:
    """SHA-256 (hex) over the names and contents of :func:`analysis_sources` (computed once per process)."""
    return files_digest(analysis_sources(), _PACKAGE)
