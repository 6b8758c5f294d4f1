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

from pathlib import Path

from ..blocks.kernel import drop_stale_cache, files_digest

__all__ = ["source_digest", "invalidate_stale"]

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
    return files_digest(_sources(), _PACKAGE)


def invalidate_stale(dispatchers) -> list[Path]:
    """Delete the cache files of ``dispatchers`` if the engine's sources changed since they were written.

    Returns the deleted paths (empty when the cache is current or absent);
    the stamp is kept per module beside its cache
    (:func:`~kkv_analysis.blocks.kernel.drop_stale_cache`).
    """
    digest = source_digest()
    return [f for d in dispatchers for f in drop_stale_cache(d, digest)]
