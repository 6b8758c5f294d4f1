"""The overview's PDF: can the design of Ning et al. (2023) be trusted, and under what conditions?

Page 1: the answer, computed from the combined verdicts (:func:`answer`), and the table of every claim with
its verdict. Then one section per claim (the paper's words, where it makes them, each study's finding and
its evidence), the combination rule, the studies behind the overview and the provenance.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..report import Document
from ..report.typed import VERDICTS
from ..report.typst_doc import rich
from .claims import claim as claim_of
from .overview_result import STUDY_NAMES, ClaimRow, OverviewResult

__all__ = ["render", "answer"]

_MARK = {"supported": "✓ supported", "supported only in": "◐ supported only in", "not supported": "✗ not supported",
         "refuted": "✗✗ refuted", "not checkable": "? not checkable"}


def _label(row: ClaimRow) -> str:
    return claim_of(row.id).label or row.id


def _verdict_text(row: ClaimRow) -> str:
    return _MARK[row.verdict]


def _join(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _deciding(row: ClaimRow) -> str:
    """The summary of the finding that decided the row (the first of the row's verdict), else of the first."""
    hit = next((f for f in row.findings if f.verdict == row.verdict), row.findings[0] if row.findings else None)
    if hit is None:
        return "no study gave a finding"
    return f"{STUDY_NAMES.get(hit.study, hit.study)}: {hit.summary.rstrip('.')}"


def answer(result: OverviewResult) -> list[Any]:
    """The answer to "can this design be trusted, and under what conditions?", from the verdicts alone."""
    counts = result.counts()
    by = {v: [r for r in result.claims if r.verdict == v] for v in VERDICTS}
    n = len(result.claims)
    text: list[Any] = []
    if result.quick:
        text.append("Quick smoke run: every study was cut short, so most claims cannot be decided here; run the "
                    "full overview for the answer. ")
    text.append(f"Of the paper's {n} claims we check, {counts['supported']} are supported, "
                f"{counts['supported only in']} only under some conditions, {counts['not supported']} are not "
                f"supported, {counts['refuted']} are refuted and {counts['not checkable']} cannot be decided by "
                "numbers. ")
    if by["supported"]:
        text.append("What holds: " + _join([_label(r) for r in by["supported"]]) + ". ")
    if by["supported only in"]:
        text.append("Only under conditions (the table names them): " + _join([_label(r) for r in by["supported only in"]])
                    + ". ")
    bad = by["refuted"] + by["not supported"]
    if bad:
        text.append("What does not hold: " + "; ".join(f"{_label(r)} ({r.verdict})" for r in bad)
                    + ". The table gives the deciding evidence of each.")
    return rich(*text)


def _trust_paragraphs(result: OverviewResult) -> list[str]:
    """The one-page answer, claim group by claim group (simulation, comparison, design and proof)."""
    groups = (("sim.", "The simulation claims (Sec. 4)"), ("cmp.", "The comparison claims (Sec. 4, Figs. 8–10)"),
              ("design.", "The design claims (Sec. 1 and 3)"), ("proof.", "The proof (Sec. 3, Theorem 1)"))
    out = []
    for prefix, title in groups:
        rows = [r for r in result.claims if r.id.startswith(prefix)]
        if not rows:
            continue
        parts = [f"{_label(r)}: {r.verdict}" + (f" ({r.scope})" if r.scope else "") + f" — {_deciding(r)}"
                 for r in rows]
        out.append(f"{title}. " + "; ".join(parts) + ".")
    return out


def render(result: OverviewResult, path: str | Path) -> Path:
    """Write the overview's PDF report to ``path`` (atomically)."""
    doc = Document(result.title, subtitle="kkv-analysis overview of Ning et al. (2023)"
                   + (" (quick smoke run)" if result.quick else ""))
    doc.callout(answer(result), title="Can this design be trusted?")
    doc.table(["claim", "where the paper makes it", "verdict", "deciding evidence"],
              [[_label(r), r.source, _verdict_text(r),
                _deciding(r) + (f". Holds only in: {r.scope}" if r.scope else "")] for r in result.claims],
              widths=["8.5em", "7em", "6.5em", "1fr"],
              caption="Every claim of the paper we check, with its verdict (✓ supported, ◐ supported only in the "
                      "conditions named, ✗ not supported, ✗✗ refuted, ? not checkable by numbers)",
              align="left", keep_together=False)
    doc.outline()

    doc.heading("The answer, claim group by claim group")
    for para in _trust_paragraphs(result):
        doc.paragraph(para)
    doc.paragraph("A verdict combines the findings of every study that answers the claim: refuted if any study "
                  "refutes it; else not supported if any study does not support it; else supported only in the "
                  "named conditions if any study supports it only there; else supported if any study supports it; "
                  "not checkable only when no study can decide it. A quick run's findings are not checkable.")

    doc.heading("The claims one by one")
    for r in result.claims:
        doc.heading(f"{_label(r).capitalize()}", level=2)
        doc.paragraph(f"The paper ({r.source}): “{r.claim}”. Verdict: {_verdict_text(r)}"
                      + (f", in {r.scope}." if r.scope else "."))
        if r.findings:
            doc.bullets([f"{STUDY_NAMES.get(f.study, f.study)}: {f.verdict}"
                         + (f" ({f.scope})" if f.scope else "") + f". {f.summary}" for f in r.findings])
        if r.evidence:
            doc.table(["study", "item", "measurement"],
                      [[STUDY_NAMES.get(e.study, e.study), e.item, e.text] for e in r.evidence],
                      caption=f"Evidence on “{_label(r)}”", align="left")

    doc.heading("Studies behind the overview")
    doc.paragraph("Each study's report and JSON were written into the same folder as this overview; the evidence "
                  "above is read from those files, whose SHA-256 is listed here.")
    doc.table(["study", "study file", "result file", "result SHA-256"],
              [[STUDY_NAMES[u.kind], u.study_file, u.result_file, u.result_sha256[:16] + "…"]
               for u in result.studies],
              caption="The five studies (the full digests are in overview.json)", align="left")

    doc.heading("Provenance")
    prov = result.provenance
    pairs = [("project version", prov.get("project_version", "")), ("git commit", prov.get("git_commit", "")),
             ("python", prov.get("python", "")), ("overview file", result.source),
             ("config SHA-256", str(prov.get("config_sha256", ""))[:32] + "…")]
    doc.key_values(pairs, caption="Provenance")
    return doc.write_pdf(path)
