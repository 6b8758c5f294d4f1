"""HTML for Jupyter: a result's tables and figures as one fragment (the ``_repr_html_`` of the typed results).

Plain HTML with every text escaped; figures inline as SVG (:func:`~kkv_analysis.report.figures.figure_svg`),
so a notebook shows them without pyplot or a backend. Rich text (lists mixing strings and
:class:`~kkv_analysis.report.typst_doc.Math`) is set as its plain characters.
"""

from __future__ import annotations

import html as _html
from collections.abc import Iterable, Sequence
from typing import Any

from kkv_analysis.report.typst_doc import fmt

__all__ = ["fragment", "plain", "table_html"]


def plain(x: Any) -> str:
    """A cell or a piece of rich text as plain, unescaped text (numbers by :func:`fmt`)."""
    if isinstance(x, (list, tuple)):
        return "".join(plain(p) for p in x)
    return x if isinstance(x, str) else fmt(x)


def table_html(headers: Sequence[Any], rows: Iterable[Sequence[Any]], caption: str = "") -> str:
    """An HTML table with a header row (and a caption above it when given), every cell escaped."""
    head = "".join(f"<th>{_html.escape(plain(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{_html.escape(plain(c))}</td>" for c in r) + "</tr>" for r in rows)
    cap = f"<caption>{_html.escape(caption)}</caption>" if caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def fragment(title: str, lead: Any = "", tables: Sequence[str] = (), figures: Sequence[bytes] = ()) -> str:
    """One result as HTML: a title, a lead paragraph (the bottom line), tables (from :func:`table_html`) and
    SVG figures (bytes) inline."""
    parts = [f"<h4>{_html.escape(title)}</h4>"]
    if lead:
        parts.append(f"<p>{_html.escape(plain(lead))}</p>")
    parts.extend(tables)
    parts.extend(svg.decode("utf-8") for svg in figures)
    return "<div>" + "\n".join(parts) + "</div>"
