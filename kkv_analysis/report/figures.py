"""Deterministic SVG from matplotlib figures.

The studies build their figures as :class:`matplotlib.figure.Figure`
objects, never through :mod:`matplotlib.pyplot`, and save them as SVG (which
typst embeds as vector graphics) with matplotlib's SVG renderer: no GUI
backend is involved, so studies run on headless machines, and importing the
package does not switch a user's backend (a notebook keeps its own). A
pyplot figure passed in still works; it is closed after saving.

matplotlib's SVG output is not byte-reproducible by default: it writes the
current date into the metadata and derives element ids (clip paths, glyph
definitions) from a random salt. :func:`figure_svg` removes the date
(``metadata={"Date": None}``) and fixes ``svg.hashsalt`` and ``svg.id``
inside an :func:`matplotlib.rc_context`, so identical figures give identical
bytes. ``svg.fonttype = "path"`` draws text as outlines, so the PDF does not
depend on which fonts typst can find (matplotlib's bundled DejaVu Sans is
used unless the caller's style says otherwise). The metadata keeps
matplotlib's "Creator" string, which contains its version: bytes are
identical for identical software versions, as the provenance record states.

A report's figures are independent of each other and matplotlib holds the
GIL while it lays out and draws them (threads would not help), so
:func:`figures_svg` draws a list of them in forked worker processes, one
figure per task, and returns their bytes in order: the same bytes as drawing
them one after the other. :func:`page_points` thins a long series to what a
printed figure can show (the saved JSON and CSV keep every sample).
"""

from __future__ import annotations

import io
import multiprocessing
import os
from collections.abc import Callable, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure

__all__ = ["figure_svg", "figures_svg", "page_points", "SVG_HASHSALT", "PAGE_POINTS"]

#: Fixed salt for matplotlib's SVG element ids.
SVG_HASHSALT = "kkv-analysis"

_SVG_RC = {
    "svg.hashsalt": SVG_HASHSALT,
    "svg.fonttype": "path",
    "svg.id": None,
}


def figure_svg(fig: Figure) -> bytes:
    """Render ``fig`` to deterministic SVG bytes and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure. A pyplot figure is closed (released from
        :mod:`matplotlib.pyplot`) afterwards, also when saving fails, so
        callers making many figures do not accumulate them.

    Returns
    -------
    bytes
        UTF-8 SVG document, identical for identical figures and software
        versions.

    Raises
    ------
    TypeError
        If ``fig`` is not a matplotlib Figure.
    """
    if not isinstance(fig, Figure):
        raise TypeError(f"figure_svg: expected a matplotlib Figure, got {type(fig).__name__}")
    buffer = io.BytesIO()
    try:
        with matplotlib.rc_context(_SVG_RC):
            fig.savefig(buffer, format="svg", metadata={"Date": None})
    finally:
        import sys

        pyplot = sys.modules.get("matplotlib.pyplot")  # only a figure pyplot made needs releasing
        if pyplot is not None:
            pyplot.close(fig)
    return buffer.getvalue()


#: The most points a series keeps in a figure (:func:`page_points`): a 7 in wide panel printed at 300 dpi
#: is about 2100 dots wide, and a min/max pair per 3 dots keeps every visible peak.
PAGE_POINTS = 1400

#: The builders :func:`figures_svg` hands to its forked workers (a fork inherits them: closures and
#: lambdas need no pickling); set only while a pool is drawing.
_BUILDERS: Sequence[Callable[[], Figure]] = ()


def _draw(index: int) -> bytes:
    return figure_svg(_BUILDERS[index]())


def _workers(requested: int | None, tasks: int) -> int:
    if requested is not None:
        return max(1, min(int(requested), tasks))
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cpus = os.cpu_count() or 1
    env = os.environ.get("KKV_FIGURE_WORKERS")
    if env is not None:
        try:
            cpus = int(env)
        except ValueError:
            raise ValueError(f"KKV_FIGURE_WORKERS must be a whole number of processes, got {env!r}") from None
    return max(1, min(cpus, tasks))


def figures_svg(builders: Sequence[Callable[[], Figure]], workers: int | None = None) -> list[bytes]:
    """Build and render several figures, in parallel where it helps; their SVG bytes in the builders' order.

    Parameters
    ----------
    builders : sequence of callables
        Each ``builder()`` returns one :class:`~matplotlib.figure.Figure` (drawn by :func:`figure_svg`).
    workers : int, optional
        Processes to draw in (default: the CPUs this process may use, or ``$KKV_FIGURE_WORKERS``; at most
        one per figure). With one, or where ``fork`` is not available, the figures are drawn here in turn.

    Returns
    -------
    list of bytes
        ``[figure_svg(b()) for b in builders]``, byte for byte (:func:`figure_svg` is deterministic).

    Notes
    -----
    The workers are forked, so they share this process's imported matplotlib and the builders' data
    without pickling; an exception in a builder is raised here, as in a serial loop.
    """
    global _BUILDERS
    n = _workers(workers, len(builders))
    if n <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        return [figure_svg(b()) for b in builders]
    from concurrent.futures import ProcessPoolExecutor

    _BUILDERS = builders
    try:
        with ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_draw, range(len(builders))))
    finally:
        _BUILDERS = ()


def page_points(t: np.ndarray, *series: np.ndarray, max_points: int = PAGE_POINTS):
    """``t`` and ``series`` thinned to at most ``max_points`` samples for drawing, every peak kept.

    The samples are cut into consecutive buckets of equal length; each bucket keeps its first sample and
    the samples where each series (each column of a 2-D one) is least and greatest, so that a spike one
    sample wide is still drawn at its height. The last sample is kept. Series that already fit are returned
    as they are. NaN samples are never chosen as an extreme (a bucket of NaN keeps only its first sample).

    Parameters
    ----------
    t : array, shape (n,)
        The sample times.
    *series : arrays, shape (n,) or (n, k)
        Values at those times.
    max_points : int
        The most samples kept (at least 8).

    Returns
    -------
    tuple of arrays
        ``(t_kept, *series_kept)``: the same samples, in time order, of every array.
    """
    if max_points < 8:
        raise ValueError(f"page_points: max_points must be at least 8, got {max_points}")
    t = np.asarray(t)
    n = len(t)
    if n <= max_points:
        return (t, *series)
    columns = [np.asarray(y, dtype=float).reshape(n, -1) for y in series]
    k = sum(c.shape[1] for c in columns)
    buckets = max(1, (max_points - 1) // (1 + 2 * k))
    size = -(-n // buckets)  # ceil: every sample in one bucket
    starts = np.arange(0, n, size)
    keep = [starts, [n - 1]]
    pad = len(starts) * size - n
    for c in columns:
        for col in c.T:
            low = np.concatenate([np.where(np.isnan(col), np.inf, col), np.full(pad, np.inf)]).reshape(-1, size)
            high = np.concatenate([np.where(np.isnan(col), -np.inf, col), np.full(pad, -np.inf)]).reshape(-1, size)
            keep += [starts + np.argmin(low, axis=1), starts + np.argmax(high, axis=1)]
    idx = np.unique(np.concatenate(keep))
    idx = idx[idx < n]
    return (t[idx], *(np.asarray(y)[idx] for y in series))
