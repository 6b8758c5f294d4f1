"""The overview's PDF: can the design of Ning et al. (2023) be trusted, and under what conditions?

Page 1: the answer in two sentences (:func:`answer`, computed from the verdicts and their grades), the table
of every claim with its verdict, its evidence grade and where it holds and fails, and one figure of the
claims against the evidence (:func:`evidence_figure`: which study answers which claim, with what verdict and
grade). Then the method (how a verdict and its grade are combined, the grades, the one mapping from each
study's own verdict words to the overview's), what the verdicts rest on, one section per claim (the paper's
words, each study's finding and its evidence), the studies behind the overview and the provenance.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle

from ...evidence import GRADE_MEANINGS, GRADES
from ...report import Document, figure_svg
from ...report.typed import VERDICTS
from ...report.typst_doc import rich
from ..claims import claim as claim_of
from ..common import short_places
from .result import STUDY_NAMES, ClaimRow, OverviewResult

__all__ = ["render", "answer", "evidence_figure", "VERDICT_MEANINGS"]

_MARK = {"supported": "✓ supported", "supported only in": "◐ supported only in", "not supported": "✗ not supported",
         "refuted": "✗✗ refuted", "not checkable": "? not checkable"}

#: What each overview verdict means (stated once, in the method section).
VERDICT_MEANINGS = {
    "supported": "every study that decides the claim finds it holding in every run, sample or item it tested",
    "supported only in": "it holds in some of the runs, samples or items that test it and not in the others "
                         "(both are named)",
    "not supported": "it holds in none of them, or the numbers do not decide it either way",
    "refuted": "a study finds the statement, or a step of its argument, violated at a point it names",
    "not checkable": "no study can decide it by numbers",
}

#: Colours of the verdicts in the figure (colour-blind safe: blue holds, orange in part, red fails, grey open).
_COLOUR = {"supported": "#3b75af", "supported only in": "#f0a33a", "not supported": "#d1495b",
           "refuted": "#8c1c2b", "not checkable": "#c8c8c8"}


def _label(row: ClaimRow) -> str:
    return claim_of(row.id).label or row.id


def _study(kind: str) -> str:
    return STUDY_NAMES.get(kind, kind.replace("_", " "))


def _join(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def answer(result: OverviewResult) -> list[Any]:
    """The answer to the title's question in two sentences, from the verdicts and grades alone: how many
    claims hold where they were tested, which do not, and the central qualification (the strongest grade
    any verdict reaches, and that the verdicts rest on choices named under the table)."""
    counts = result.counts()
    by = {v: [r for r in result.claims if r.verdict == v] for v in VERDICTS}
    n = len(result.claims)
    text: list[Any] = []
    if result.quick:
        text.append("Quick smoke run: every study was cut short, so most claims cannot be decided here; run the "
                    "full overview for the answer. ")
    bad = by["refuted"] + by["not supported"]
    lead = ("Not as the paper states it" if bad else "Only in part" if by["supported only in"]
            else "Yes, wherever it was tested" if by["supported"] else "This overview cannot tell")
    text.append(f"{lead}: of the paper's {n} claims we check, {counts['supported']} hold wherever the studies "
                f"tested them, {counts['supported only in']} only in some of the runs that test them, "
                f"{counts['not supported']} are not supported and {counts['refuted']} are refuted"
                + (f" ({_join([_label(r) for r in by['refuted']])})" if by["refuted"] else "")
                + f"; {counts['not checkable']} cannot be decided by numbers. ")
    decided = [r.grade for r in result.claims if r.grade != "not_checkable"]
    if decided:
        best = min(decided, key=GRADES.index)
        central = _central(result)
        text.append(f"No verdict is stronger than {_grade(best)} evidence ({GRADE_MEANINGS[best]})"
                    + (f", and the verdicts rest on choices of ours named under the table; above all, the verdict "
                       f"on {central[0]} rests on {central[1]}" if central else "") + ".")
    return rich(*text)


def _grade(grade: str) -> str:
    return grade.replace("_", " ")


def _grade_cell(grade: str) -> str:
    """A grade on at most two short lines, to fit a cell of the evidence figure ("counter-" / "example")."""
    return "counter-\nexample" if grade == "counterexample" else _grade(grade).replace(" ", "\n")


def _central(result: OverviewResult) -> tuple[str, str] | None:
    """The central qualification (the claim's label, and the qualification in words without its study): what the most severely judged claim that rests on
    a choice of ours rests on (its first finding's qualification; claims in their order break ties), since a
    verdict against the paper matters most where it depends on a choice the paper did not make."""
    order = ("refuted", "not supported", "supported only in", "supported")
    rows = sorted((r for r in result.claims if r.rests_on and r.verdict in order),
                  key=lambda r: order.index(r.verdict))
    return (_label(rows[0]), rows[0].rests_on[0].split(": ", 1)[-1]) if rows else None


def _few(names: tuple[str, ...], keep: int = 3) -> str:
    """Names shortened to their codes, the first ``keep`` of a longer list and how many there are in all."""
    short = [short_places(n) for n in names]
    return ", ".join(short) if len(short) <= keep + 1 else ", ".join(short[:keep]) + f" and {len(short) - keep} more"


def _where(row: ClaimRow) -> str:
    """Where the claim holds and where it fails, short, for the page-1 table (the claim's section has all)."""
    if row.verdict == "not checkable":
        return "no study could decide it"
    decided = [f for f in row.findings if f.verdict != "not checkable"]
    holds = [f"{_study(f.study)}: " + (short_places(f.scope) if f.scope else "everywhere it tested")
             for f in decided if f.verdict in ("supported", "supported only in")]
    fails = [f"{_study(f.study)}: " + (_few(f.fails_in) if f.fails_in else f.verdict)
             for f in decided if f.verdict != "supported"]
    parts = (["holds: " + "; ".join(holds)] if holds else []) + (["fails: " + "; ".join(fails)] if fails else [])
    return ". ".join(parts)


def _rests(result: OverviewResult) -> list[str]:
    """Every distinct qualification the verdicts rest on (one that another extends is left out)."""
    texts = list(dict.fromkeys(t for r in result.claims for t in r.rests_on))
    return [t for t in texts if not any(o != t and o.startswith(t) for o in texts)]


def evidence_figure(result: OverviewResult) -> Figure:
    """Claims (rows) against the studies that answer them (columns): each cell coloured by that study's
    verdict on the claim, with the grade of its evidence written in the cell; blank where a study gives no
    finding on the claim."""
    kinds = [u.kind for u in result.studies] or sorted({f.study for r in result.claims for f in r.findings})
    rows = list(result.claims)
    fig = Figure(figsize=(7.0, 0.24 * len(rows) + 1.1), layout="constrained")
    ax = fig.add_subplot()
    for i, r in enumerate(rows):
        for j, kind in enumerate(kinds):
            fs = [f for f in r.findings if f.study == kind]
            if not fs:
                continue
            f = fs[0]
            ax.add_patch(Rectangle(
                (j + 0.04, i + 0.06), 0.92, 0.88, color=_COLOUR[f.verdict], lw=0))
            dark = f.verdict in ("refuted", "supported", "not supported")
            ax.text(j + 0.5, i + 0.5, _grade_cell(f.grade), ha="center", va="center", fontsize=7,
                    linespacing=0.9,
                    color="white" if dark else "black")
    ax.set_xlim(0, len(kinds))
    ax.set_ylim(len(rows), 0)
    ax.set_xticks([j + 0.5 for j in range(len(kinds))], [_study(k).replace(" ", "\n", 1) for k in kinds],
                  fontsize=6.5)  # six columns: "reproduction" and "comparison" side by side must not touch
    ax.xaxis.tick_top()
    ax.set_yticks([i + 0.5 for i in range(len(rows))],
                  [f"{_label(r)} ({_MARK[r.verdict].split(' ', 1)[0]})" for r in rows], fontsize=8.5)
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)
    handles = [Patch(color=_COLOUR[v], label=v) for v in VERDICTS]
    fig.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=8, frameon=False,
               handlelength=1.2, columnspacing=1.0)
    return fig


def _trust_paragraphs(result: OverviewResult) -> list[str]:
    """The answer, claim group by claim group (simulation, comparison, design and proof)."""
    groups = (("sim.", "The simulation claims (Sec. 4)"), ("cmp.", "The comparison claims (Sec. 4, Figs. 8–10)"),
              ("design.", "The design claims (Sec. 1 and 3)"), ("proof.", "The proof (Sec. 3, Theorem 1)"))
    out = []
    for prefix, title in groups:
        rows = [r for r in result.claims if r.id.startswith(prefix)]
        if not rows:
            continue
        parts = [f"{_label(r)}: {r.verdict} ({_grade(r.grade)})" for r in rows]
        body = "; ".join(parts)
        out.append(f"{title}: {body[0].upper()}{body[1:]}.")
    return out


def _method(doc: Document, result: OverviewResult) -> None:
    doc.heading("Method: how a verdict and its grade are reached")
    doc.paragraph("Each study answers some of the paper's claims with a finding: a verdict in the words below, the "
                  "runs, samples or items where the claim holds and where it fails, the evidence (a measurement "
                  "with its number and unit), what the finding rests on and the grade of its evidence. A claim's "
                  "verdict weighs every finding on it, the paper's configuration as printed and every variant "
                  "included: refuted if any study refutes it; else supported if every study that decides it finds "
                  "it holding everywhere it was tested; else supported only in the places where it holds, if there "
                  "are any (the places where it fails are named beside them); else not supported. It is not "
                  "checkable only when no study can decide it; a quick run's findings are not checkable.")
    doc.table(["overview verdict", "meaning"], [[_MARK[v], VERDICT_MEANINGS[v]] for v in VERDICTS],
              caption="The overview's verdicts", align="left", widths=["10em", "1fr"])
    if result.verdict_words:
        doc.paragraph("Every study but those listed here states its findings in the overview's words. The ones "
                      "with words of their own map them to the overview's by one table each, the same for every "
                      "claim:")
        doc.table(["study", "its verdict", "overview verdict"],
                  [[_study(w.study), w.word, _MARK[w.overview]] for w in result.verdict_words],
                  caption="The one mapping from a study's own verdict words to the overview's", align="left")
    doc.paragraph("The grade says how a verdict was established, in one vocabulary for every study. A refutation "
                  "is as strong as the strongest finding that refutes the claim (one suffices); every other verdict "
                  "weighs all the findings that decide it, so it is as strong as the weakest of them.")
    doc.table(["grade", "meaning"], [[_grade(g), GRADE_MEANINGS[g]] for g in GRADES],
              caption="The evidence grades, strongest first", align="left", widths=["8em", "1fr"])


def render(result: OverviewResult, path: str | Path) -> Path:
    """Write the overview's PDF report to ``path`` (atomically)."""
    doc = Document(result.title, subtitle="kkv-analysis overview of Ning et al. (2023)"
                   + (" (quick smoke run)" if result.quick else ""))
    doc.callout(answer(result), title="Can this design be trusted?")
    doc.table(["claim (where the paper makes it)", "verdict", "grade", "where it holds and where it fails"],
              [[f"{_label(r)} ({r.source})", _MARK[r.verdict], _grade(r.grade), _where(r)] for r in result.claims],
              widths=["11em", "6.5em", "8em", "1fr"],
              caption="Every claim we check: its verdict (✓ supported, ◐ supported only in the places named, ✗ not "
                      "supported, ✗✗ refuted, ? not checkable by numbers), the grade of its evidence and the runs, "
                      "samples or proof steps where it holds and where it fails or is not decided (C, V and S are the "
                      "studies' working conditions, variants of the configuration as printed and scenarios; each "
                      "claim's section names them all)",
              align="left", keep_together=False)
    doc.figure(figure_svg(evidence_figure(result)),
               caption="The claims against the evidence: one column per study, a cell where the study answers the "
                       "claim, coloured by its verdict, with the grade of its evidence written in it; the claim's "
                       "combined verdict is the mark beside its name. Read across a row to see which studies a "
                       "verdict rests on and whether they agree.")
    rests = _rests(result)
    if rests:
        doc.paragraph("What the verdicts rest on besides the runs themselves:")
        doc.bullets([t[0].upper() + t[1:] + "." for t in rests])
    doc.outline()

    _method(doc, result)

    doc.heading("The answer, claim group by claim group")
    for para in _trust_paragraphs(result):
        doc.paragraph(para)

    doc.heading("The claims one by one")
    for r in result.claims:
        doc.heading(f"{_label(r).capitalize()}", level=2)
        doc.paragraph(f"The paper ({r.source}): “{r.claim}”. Verdict: {_MARK[r.verdict]}"
                      + (f", in {r.scope}" if r.scope else "") + f"; evidence grade: {_grade(r.grade)}.")
        if r.fails_in:
            doc.paragraph("Where it was tested and does not hold, or is not decided: " + "; ".join(r.fails_in) + ".")
        if r.rests_on:
            doc.paragraph("It rests on: " + "; ".join(r.rests_on) + ".")
        if r.findings:
            doc.bullets([f"{_study(f.study)}: {f.verdict}" + (f" ({f.scope})" if f.scope else "")
                         + f", {_grade(f.grade)}. {f.summary}" for f in r.findings])
        if r.evidence:
            doc.table(["study", "item", "measurement"],
                      [[_study(e.study), e.item, e.text] for e in r.evidence],
                      caption=f"Evidence on “{_label(r)}”", align="left", widths=["7em", "10em", "1fr"])

    doc.heading("Studies behind the overview")
    doc.paragraph("Each study's report and result file were written into the same folder as this overview; the "
                  "evidence above is read from those files, whose SHA-256 is listed here.")
    doc.table(["study", "study file", "result file", "result SHA-256"],
              [[_study(u.kind), u.study_file, u.result_file, u.result_sha256[:16] + "…"] for u in result.studies],
              caption="The studies (the full digests are in the overview's result file)", align="left")

    doc.heading("Provenance")
    prov = result.provenance
    pairs = [("project version", prov.get("project_version", "")), ("git commit", prov.get("git_commit", "")),
             ("python", prov.get("python", "")), ("overview file", result.source),
             ("config SHA-256", str(prov.get("config_sha256", ""))[:32] + "…")]
    doc.key_values(pairs, caption="Provenance")
    return doc.write_pdf(path)
