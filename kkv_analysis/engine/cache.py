"""Keep numba's on-disk cache of the engine in step with the kernels it inlines.

The engine's functions are compiled with ``cache=True`` so that a new
process (a test run, a Dask worker) loads machine code in well under a
second instead of compiling again. numba invalidates a cached
function only when *its own* source file changes, but the fused right-hand
side inlines kernels from ``kkv_analysis/blocks/*.py`` and
``kkv_analysis/integrators.py``: after an edit there, numba would silently
load machine code built from the old kernels (a known numba limitation;
see the "Cache invalidation" notes of numba's caching documentation).

:func:`invalidate_stale` closes that gap: it hashes every source file the
engine depends on and, when the hash differs from the one recorded beside
the cache, deletes the engine's cache files there before anything is loaded.
It asks each dispatcher where numba keeps its cache, so it works for the
in-tree ``__pycache__`` and for the user-wide cache directory alike.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["source_digest", "invalidate_stale", "STAMP_NAME"]

STAMP_NAME = "kkv_engine_sources.sha256"
_PACKAGE = Path(__file__).resolve().parent.parent


#: Engine modules that compile nothing and give the machine code no constant: the console notice and this
#: module. An edit of them (a notice's wording) must not throw away a minute of compiled code.
NOT_COMPILED = ("notice.py", "cache.py")


def _sources() -> list[Path]:
    files = sorted((_PACKAGE / "blocks").glob("*.py")) + sorted(
        p for p in (_PACKAGE / "engine").glob("*.py") if p.name not in NOT_COMPILED)
    # the method packages' records name the kernel set bound to each pack class at compile time
    files += sorted((_PACKAGE / "methods").rglob("*.py"))
    # closed_loop.py (loop layouts) and stops.py (monitor codes) give constants frozen into the machine code
    return [*files, _PACKAGE / "integrators.py", _PACKAGE / "closed_loop.py", _PACKAGE / "stops.py"]


def source_digest() -> str:
    """sha256 over the names and contents of every source file the compiled engine depends on."""
    h = hashlib.sha256()
    for path in _sources():
        h.update(path.relative_to(_PACKAGE).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def invalidate_stale(dispatchers) -> list[Path]:
    """Delete the cache files of ``dispatchers`` if the engine's sources changed since they were written.

    Returns the deleted paths (empty when the cache is current or absent).
    A cache directory that cannot be written is left alone: numba then
    compiles in memory.
    """
    digest = source_digest()
    removed: list[Path] = []
    by_dir: dict[Path, set[str]] = {}
    for d in dispatchers:
        cache = getattr(d, "_cache", None)
        path = getattr(cache, "_cache_path", None)
        if path is None:
            continue
        stem = Path(d.py_func.__code__.co_filename).stem
        by_dir.setdefault(Path(path), set()).add(stem)
    for directory, stems in by_dir.items():
        stamp = directory / STAMP_NAME
        try:
            if stamp.is_file() and stamp.read_text().strip() == digest:
                continue
            if directory.is_dir():
                for f in directory.iterdir():
                    if f.suffix in (".nbi", ".nbc") and f.name.split(".")[0] in stems:
                        f.unlink(missing_ok=True)
                        removed.append(f)
            directory.mkdir(parents=True, exist_ok=True)
            tmp = directory / f".{STAMP_NAME}.{os.getpid()}"
            tmp.write_text(digest + "\n")
            os.replace(tmp, stamp)
        except OSError:
            continue
    return removed
