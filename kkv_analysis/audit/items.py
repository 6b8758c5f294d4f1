"""The record of one audit item, and the comparison helpers every check uses.

A verdict is one of :data:`VERDICTS`:

* ``holds``: the claim is true on everything tested, with the margin stated;
* ``fails``: a counterexample was found (given in the evidence);
* ``holds only on a region``: true on a stated region, false outside it;
* ``inconclusive``: the numbers do not decide (e.g. a solver error near a
  feasibility boundary), with the reason;
* ``not numerically checkable``: a statement numbers cannot test (e.g. about
  limits or about unknown functions), with the reason.

Beside its verdict every item carries an evidence grade (:mod:`kkv_analysis.evidence`): how the verdict was
established; :data:`GRADES_FOR_VERDICT` lists the grades each verdict admits.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..evidence import GRADES, check_grade

__all__ = [
    "FAILS",
    "GRADES_FOR_VERDICT",
    "HOLDS",
    "INCONCLUSIVE",
    "REGION",
    "UNCHECKABLE",
    "VERDICTS",
    "AuditItem",
    "Curve",
    "Panel",
    "Plot",
    "Row",
    "check_inequality",
    "compare_sides",
    "identity_rows",
    "inequality_rows",
    "num",
    "reference",
]

HOLDS = "holds"
FAILS = "fails"
REGION = "holds only on a region"
INCONCLUSIVE = "inconclusive"
UNCHECKABLE = "not numerically checkable"
VERDICTS = (HOLDS, FAILS, REGION, INCONCLUSIVE, UNCHECKABLE)

#: The grades each verdict admits. ``holds`` needs evidence that a claim holds (never ``searched`` or
#: ``counterexample``); ``fails`` evidence that it fails (never ``proven``); ``holds only on a region`` rests on
#: both halves (its grade is the weaker of the two); ``not numerically checkable`` is ``not_checkable``.
GRADES_FOR_VERDICT: dict[str, tuple[str, ...]] = {
    HOLDS: ("proven", "bounded", "sampled", "simulated"),
    FAILS: ("counterexample", "bounded", "searched", "sampled", "simulated"),
    REGION: ("proven", "counterexample", "bounded", "searched", "sampled", "simulated"),
    INCONCLUSIVE: ("bounded", "searched", "sampled", "simulated"),
    UNCHECKABLE: ("not_checkable",),
}
assert all(set(g) <= set(GRADES) for g in GRADES_FOR_VERDICT.values())

#: At most this many rows in an item's curated evidence table (the bulk stays in the JSON).
MAX_ROWS = 8


@dataclass(frozen=True)
class Row:
    """One row of an item's curated evidence table.

    Text fields may carry typst math between ``$`` signs (``"$lambda_min (Q)$"``); the report sets
    the rest as plain text.

    Attributes
    ----------
    label : str
        What the number is, in words.
    value : str
        The number with its unit (formatted by :func:`num`).
    reference : str
        What it is compared with: the threshold, the paper's value, or ``""``.
    """

    label: str
    value: str
    reference: str = ""


@dataclass(frozen=True)
class Curve:
    """One line (or marker set, or filled area) of a figure panel; labels in matplotlib mathtext.

    ``style`` is a matplotlib format (``"-"``, ``"--"``, ``":"``, ``"o"``, ``"x"``) or ``"fill"`` (the area
    between ``y`` and zero, shaded).
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    label: str = ""
    style: str = "-"
    color: str = "C0"

    def __post_init__(self) -> None:
        if len(self.x) != len(self.y):
            raise ValueError(f"Curve {self.label!r}: x has {len(self.x)} points, y has {len(self.y)}")


@dataclass(frozen=True)
class Panel:
    """One axes of a figure: its curves, axis labels (mathtext, with units) and scales."""

    curves: tuple[Curve, ...]
    xlabel: str
    ylabel: str
    xscale: str = "linear"
    yscale: str = "linear"
    #: the linear range of a ``"symlog"`` y axis
    linthresh: float = 1e-3
    legend: str = "best"


@dataclass(frozen=True)
class Plot:
    """The data of an item's figure (drawn by the report, saved in the JSON so it can be drawn again).

    ``caption`` says what the figure shows and what to look at (typst math between ``$`` signs);
    ``height`` is the height of one panel in inches (the width is the text width).
    """

    panels: tuple[Panel, ...]
    caption: str
    height: float = 2.6


@dataclass(frozen=True)
class AuditItem:
    """One audited statement of the paper.

    Text fields (``title``, ``claim``, ``method``, ``summary``, ``region`` and the rows) may carry typst
    math between ``$`` signs, in the paper's symbols; everything else in them is plain text.

    Attributes
    ----------
    id : str
        Names the paper's number: ``lemma1``, ``eq12``, ``eq24-26``, ``assumption3``, ``theorem1``, ...
        (:func:`reference` gives the reader's form, "Lemma 1", "(24)–(26)").
    claim : str
        What the paper says (the statement audited).
    method : str
        How it was checked (so the reader can repeat it).
    verdict : str
        One of :data:`VERDICTS`.
    evidence : dict
        All numbers (JSON-able): margins, the worst case found and where, solver and version, ...; kept in
        the JSON, not printed.
    summary : str
        The finding, one or two sentences, for the verdict table.
    title : str
        A few words naming the statement ("$Q$ of (30) positive definite").
    rows : tuple of Row
        The curated evidence table the report prints (1 to :data:`MAX_ROWS` rows).
    region : str
        Where the statement holds, in plain words: required for ``holds only on a region``; allowed for
        ``fails`` when the failure is confined (e.g. to the points where a derivative vanishes); else ``""``.
    headline : str
        The finding as one plain-text sentence (Unicode symbols, no markup) with the deciding number
        and its unit, for the overview of the paper's claims; ``""`` for items no claim rests on.
    plot : Plot, optional
        The figure's data.
    grade : str
        How the verdict was established, one of :data:`kkv_analysis.evidence.GRADES` (required; the grades
        a verdict admits are :data:`GRADES_FOR_VERDICT`). A ``proven`` or ``counterexample`` item records
        its exact or interval argument in ``evidence["rigorous"]``: what was proved, over which region, by
        which method (the certifiers of :mod:`kkv_analysis.audit.certifiers`).
    """

    id: str
    claim: str
    method: str
    verdict: str
    evidence: dict[str, Any] = field(default_factory=dict)
    summary: str = ""
    title: str = ""
    rows: tuple[Row, ...] = ()
    region: str = ""
    headline: str = ""
    plot: Plot | None = None
    grade: str = ""

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"AuditItem {self.id!r}: verdict must be one of {VERDICTS}; got {self.verdict!r}")
        check_grade(self.grade, f"AuditItem {self.id!r}: grade")
        if self.grade not in GRADES_FOR_VERDICT[self.verdict]:
            raise ValueError(f"AuditItem {self.id!r}: a {self.verdict!r} verdict admits the grades "
                             f"{list(GRADES_FOR_VERDICT[self.verdict])}; got {self.grade!r}")
        if self.grade in ("proven", "counterexample") and not self.evidence.get("rigorous"):
            raise ValueError(f"AuditItem {self.id!r}: grade {self.grade!r} needs its exact or interval argument "
                             "in evidence['rigorous'] (what was proved, over which region, by which method)")
        if (self.verdict == REGION and not self.region) or (self.region and self.verdict not in (REGION, FAILS)):
            raise ValueError(f"AuditItem {self.id!r}: region is required for {REGION!r}, allowed for {FAILS!r} "
                             f"(where the statement still holds) and not allowed otherwise; got verdict "
                             f"{self.verdict!r} with region {self.region!r}")
        if len(self.rows) > MAX_ROWS:
            raise ValueError(f"AuditItem {self.id!r}: at most {MAX_ROWS} evidence rows; got {len(self.rows)}")
        if "$" in self.region or "$" in self.headline:
            raise ValueError(f"AuditItem {self.id!r}: region and headline are plain text (no $ math)")
        for text in (self.title, self.claim, self.method, self.summary,
                     *(t for r in self.rows for t in (r.label, r.value, r.reference))):
            if text.count("$") % 2:
                raise ValueError(f"AuditItem {self.id!r}: unbalanced $ (math) in {text!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "claim": self.claim, "method": self.method, "verdict": self.verdict,
                "grade": self.grade, "summary": self.summary, "evidence": self.evidence}


_REFERENCE = (
    (re.compile(r"^eq(\d+)-(\d+)$"), lambda m: f"({m[1]})\u2013({m[2]})"),
    (re.compile(r"^eq(\d+)$"), lambda m: f"({m[1]})"),
    (re.compile(r"^eq(\d+)-decay$"), lambda m: f"({m[1]}), decay rate"),
    (re.compile(r"^eq(\d+)-recomputed$"), lambda m: f"({m[1]}), recomputed"),
    (re.compile(r"^eq(\d+)-sos$"), lambda m: f"({m[1]}) on a region"),
    (re.compile(r"^eq(\d+)-trajectories$"), lambda m: f"({m[1]}) along runs"),
    (re.compile(r"^(lemma|assumption|theorem)(\d+)$"), lambda m: f"{m[1].capitalize()} {m[2]}"),
    (re.compile(r"^sec(\d+)-actuator$"), lambda m: f"Sec. {m[1]}, g(u)"),
)


def reference(item_id: str) -> str:
    """The paper's number of an item as a reader writes it: ``eq24-26`` -> "(24)–(26)", ``lemma1`` -> "Lemma 1"."""
    for pattern, form in _REFERENCE:
        m = pattern.match(item_id)
        if m:
            return form(m)
    return item_id


def num(x: Any, digits: int = 4, unit: str = "") -> str:
    """A number for a row or a finding, as typst math between ``$`` signs, with its unit.

    ``digits`` significant digits; ``1.4e-13`` is set as :math:`1.4 \\cdot 10^{-13}`; NaN as "—" (no number),
    infinities as ∞; integers exactly. ``unit`` is typst math too (``"rad/s"`` is set upright).
    """
    if isinstance(x, (bool, np.bool_)):
        raise TypeError(f"num: a truth value is not a number; got {x!r}")
    if isinstance(x, (int, np.integer)):
        text = str(int(x))
    else:
        v = float(x)
        if math.isnan(v):
            return "\u2014"
        if math.isinf(v):
            text = "oo" if v > 0 else "-oo"
        else:
            text = f"{v:.{digits}g}"
            m = re.fullmatch(r"(-?[0-9.]+)e([+-])0*([0-9]+)", text)
            if m:
                mant, sign, exp = m.groups()
                power = f"10^({'-' if sign == '-' else ''}{exp})"
                text = power if mant == "1" else (f"-{power}" if mant == "-1" else f"{mant} dot {power}")
    if unit:
        text += f' "{unit}"'
    return f"${text}$"


def _tolist(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, dict):
        return {k: _tolist(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_tolist(v) for v in x]
    return x


def compare_sides(
    lhs: Callable[[dict], np.ndarray],
    rhs: Callable[[dict], np.ndarray],
    samples: Iterable[dict],
    *,
    rtol: float = 1e-9,
    atol: float = 1e-12,
) -> dict[str, Any]:
    """Evaluate two expressions of the same quantity at many samples and compare them.

    Returns the largest absolute and relative difference, the sample where the
    relative difference is largest (``worst``), how many samples were
    evaluated, and ``equal``: whether every difference is within
    ``atol + rtol * max(|lhs|, |rhs|)`` (round-off only).
    """
    worst, worst_rel, max_abs_diff, n, equal = None, -1.0, 0.0, 0, True
    for s in samples:
        a = np.atleast_1d(np.asarray(lhs(s), dtype=float))
        b = np.atleast_1d(np.asarray(rhs(s), dtype=float))
        d = np.abs(a - b)
        scale = np.maximum(np.abs(a), np.abs(b))
        rel = float(np.max(d / np.maximum(scale, 1e-300))) if d.size else 0.0
        max_abs_diff = max(max_abs_diff, float(np.max(d)) if d.size else 0.0)
        if np.any(d > atol + rtol * scale):
            equal = False
        if rel > worst_rel:
            worst_rel, worst = rel, {k: _tolist(v) for k, v in s.items()}
        n += 1
    return {"samples": n, "max_abs_diff": max_abs_diff, "max_rel_diff": max(worst_rel, 0.0), "equal": equal,
            "worst_sample": worst}


def check_inequality(margin: Callable[[dict], float], samples: Iterable[dict], *, tol: float = 0.0) -> dict[str, Any]:
    """Check ``margin(sample) >= -tol`` (the inequality's slack) at every sample.

    Returns the least slack found, the sample where it occurs, the number of
    violations and of samples, and ``holds``.
    """
    least, where, bad, n = np.inf, None, 0, 0
    for s in samples:
        m = float(margin(s))
        if not np.isfinite(m):
            m = -np.inf
        if m < least:
            least, where = m, {k: _tolist(v) for k, v in s.items()}
        bad += m < -tol
        n += 1
    return {"samples": n, "least_slack": least, "worst_sample": where, "violations": int(bad), "holds": bad == 0}


def identity_rows(cmp: dict[str, Any], *, lhs: str = "left side", rhs: str = "right side",
                  unit: str = "", rtol: float = 1e-9) -> tuple[Row, ...]:
    """The curated rows of a :func:`compare_sides` result: samples, largest differences, the round-off test."""
    return (
        Row(f"samples where {lhs} and {rhs} are compared", num(cmp["samples"])),
        Row("largest absolute difference", num(cmp["max_abs_diff"], 2, unit)),
        Row("largest relative difference", num(cmp["max_rel_diff"], 2),
            "round-off level " + num(rtol, 2) + (": equal" if cmp["equal"] else ": not equal")),
    )


def inequality_rows(chk: dict[str, Any], *, unit: str = "", what: str = "slack (right side minus left side)"
                    ) -> tuple[Row, ...]:
    """The curated rows of a :func:`check_inequality` result: samples, least slack, violations."""
    return (
        Row("samples", num(chk["samples"])),
        Row(f"least {what}", num(chk["least_slack"], 4, unit), "$>= 0$ to hold"),
        Row("samples that violate it", num(chk["violations"]), "0 to hold"),
    )
