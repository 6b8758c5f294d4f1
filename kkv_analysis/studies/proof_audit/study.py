"""Study: the numerical audit of the stability proof (Lemmas 1-5, Assumptions 1-3, (24)-(68), Theorem 1).

Every item is an :class:`~kkv_analysis.audit.items.AuditItem`: the paper's
number as its id, the statement, the method, the verdict, the finding, a short
curated evidence table (the rows each check writes beside the numbers it
computes) and, for some, the data of a figure; every other number stays in the
item's ``evidence`` (the JSON). :func:`run` returns a
:class:`ProofAuditResult`, :func:`render` writes the report from it alone (so
``kkv render`` rebuilds it from the saved JSON), and
:meth:`ProofAuditResult.findings` answers the paper's claims in the overview's
vocabulary (:func:`claim_findings` documents the mapping).

Study file keys (``studies/proof_audit.toml``):

* ``[study]``: ``kind = "proof_audit"``, ``title``, ``trajectories`` (a
  paper-reproduction study file, relative to this one, whose working
  conditions are simulated for the trajectory check), ``quick_t_final``
  (horizon of those runs with ``--quick``, s), ``grid`` (points per
  dimension of the operating-region grid of the recomputed certificate).
* ``[base]``: the scenario whose gains and functions are audited (the
  paper's Sec. 4 values by default).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from ...audit import assumptions, decrease, derivations, lemmas, theorem, trajectory
from ...audit.items import (
    FAILS,
    HOLDS,
    INCONCLUSIVE,
    REGION,
    UNCHECKABLE,
    VERDICTS,
    AuditItem,
    Plot,
    Row,
    num,
    reference,
)
from ...errors import ConfigError, ParameterError
from ...evidence import GRADE_MEANINGS, GRADES, check_grade, weakest
from ...parameters import from_mapping, shown
from ...report import Document, figure_svg, fmt, provenance
from ...report.typed import Evidence, Finding, Provenance, StudyResult
from ...report.typst_doc import Math, escape, mnum, rich
from ...scenario import Scenario, scenario_from_mapping
from ..common import check_keys, engine_row, read_toml, shortened
from ..protocol import StudyHooks
from .config import AuditSettings

__all__ = [
    "RESULT_TYPE",
    "AuditConfig",
    "ProofAuditResult",
    "Provenance",
    "audit_items",
    "with_proof_chain",
    "certified_chain",
    "bottom_line",
    "claim_findings",
    "grade_sentence",
    "draw_plot",
    "load",
    "render",
    "run",
    "summary_lines",
]

_TOP_KEYS = {"study", "base"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(AuditSettings)}


@dataclass(frozen=True)
class AuditConfig:
    title: str
    base: Scenario
    trajectory_runs: tuple[tuple[str, Scenario], ...]
    quick_t_final: float
    grid: int
    source: str
    raw: bytes = b""


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"", *, directory: Path | None = None) -> AuditConfig:
    """Validate a parsed study file; the trajectory study is read relative to ``directory``."""
    check_keys(mapping, _TOP_KEYS, "<top level>", source)
    check_keys(mapping["study"], _STUDY_KEYS, "study", source)  # a renamed key is named with its new name
    st = from_mapping(AuditSettings, mapping["study"], source=source, prefix="study")
    base = scenario_from_mapping(mapping.get("base", {}), source=source, prefix="base")
    runs: list[tuple[str, Scenario]] = []
    ref = st.trajectories
    if ref is not None:
        from ..paper_reproduction import study as paper_reproduction

        if not isinstance(ref, str) or not ref.strip():
            raise ParameterError(f"{source}: study.trajectories must be the path of a study file; got {shown(ref)}")
        path = (directory or Path(".")) / ref
        try:
            mapping_t = read_toml(path, what="study.trajectories file")
        except FileNotFoundError:
            raise ConfigError(f"{source}: study.trajectories = {ref!r}: no such file {path}") from None
        except ConfigError as exc:
            raise ConfigError(f"{source}: study.trajectories = {ref!r}: {exc}") from None
        cfg = paper_reproduction.load(mapping_t, path.name)
        runs = [(r.name, r.scenario) for r in cfg.runs if r.group == "condition"]
    return AuditConfig(
        title=st.title, base=base, trajectory_runs=tuple(runs), quick_t_final=st.quick_t_final, grid=st.grid,
        source=source, raw=raw,
    )


def _call(fn: Callable, scenario: Scenario) -> AuditItem | list[AuditItem]:
    return fn(scenario) if inspect.signature(fn).parameters else fn()


def audit_items(config: AuditConfig, *, quick: bool = False,
                progress: Callable[[str, int, int, float, float], None] | None = None) -> list[AuditItem]:
    """Every audit item, in the order of the paper."""
    s = config.base
    steps: list[tuple[str, Callable[[], list[AuditItem]]]] = []
    # paper order: the model (1)-(8) and Assumptions 1-3 ((9), (10)), then Lemmas 1-5 ((11)-(16))
    for fn in assumptions.ASSUMPTION_CHECKS:
        steps.append((fn.__name__, lambda fn=fn: _call(fn, s)))
    for fn in lemmas.LEMMA_CHECKS:
        steps.append((fn.__name__, lambda fn=fn: _call(fn, s)))
    for fn in derivations.ALL_DERIVATION_CHECKS:
        steps.append((fn.__name__, lambda fn=fn: fn()))
    steps.append(("theorem", lambda: theorem.theorem_items(s, grid=config.grid)))
    c = s.controller
    steps.append(("decrease on a region", lambda: decrease.decrease_item(
        c.k_xi, c.k_xi0, c.k_omega, c.k_3, float(min(s.reference.band)))))
    items: list[AuditItem] = []
    total = len(steps) + (1 if config.trajectory_runs else 0)
    for k, (name, step) in enumerate(steps):
        got = step()
        items.extend(got if isinstance(got, list) else [got])
        _item_done(progress, name, k + 1, total)
    items = with_proof_chain(items)
    runs = list(config.trajectory_runs)
    if runs:
        if quick:
            runs = [(n, shortened(r, config.quick_t_final)) for n, r in runs]
        by_id = {it.id: it for it in items}
        rec = by_id.get("eq68-recomputed")
        gamma = rec.evidence.get("gamma_recomputed") if rec is not None else None
        printed = by_id["eq68"].evidence["gamma_with_sym_Q"] if "eq68" in by_id else 0.0
        items.append(trajectory.trajectory_item(
            runs, gamma=gamma if gamma is not None else printed,
            gamma_label="item (68), recomputed" if gamma is not None else "as printed",
        ))
        _item_done(progress, "along the trajectories", total, total)
    return items


#: The links of the proof of Theorem 1 in the paper's order (the items that audit them).
PROOF_CHAIN = ("eq24", "eq24-26", "eq28-30", "eq30", "eq31-33", "eq34", "eq38-42", "eq43", "eq44-45", "eq49-56",
               "eq50-51", "lemma4", "eq53-55", "eq60-65", "eq66-67", "eq68", "lemma5")


def with_proof_chain(items: list[AuditItem]) -> list[AuditItem]:
    """Theorem 1's item with the proof as a chain: each link's verdict and grade, and the first link that breaks.

    The conclusion needs every link; a link that fails breaks the chain for every approximation-error budget
    (no bound on the network error can restore a missing term or a zero rate), and a link that holds only on a
    region restricts the conclusion to that region. Items missing from a partial run are left out.
    """
    by_id = {it.id: it for it in items}
    thm = by_id.get("theorem1")
    links = [by_id[i] for i in PROOF_CHAIN if i in by_id]
    if thm is None or not links:
        return items
    chain = [{"link": reference(it.id), "verdict": it.verdict, "grade": it.grade} for it in links]
    broken = [it for it in links if it.verdict == FAILS]
    regions = [reference(it.id) for it in links if it.verdict == REGION]
    summary = {"links": chain, "breaks_first_at": reference(broken[0].id) if broken else None,
               "broken_links": [reference(it.id) for it in broken], "restricted_by": regions,
               "largest_approximation_error_budget": None if broken else "not computed",
               "reading": ("a failing link breaks the chain whatever the budget E on the approximation error: the "
                           "conclusion does not follow for any E") if broken else
                          "no link fails; the budget E for which the chain closes is not computed by this audit"}
    row = Row("the proof's chain breaks first at", reference(broken[0].id) if broken else "no link",
              ("then " + ", ".join(reference(it.id) for it in broken[1:]) + "; for every budget $E$")
              if len(broken) > 1 else "")
    rows = (*thm.rows, row)
    repair = certified_chain(by_id.get("eq67-sos"))
    if repair is not None:
        summary["certified_chain"] = repair
        rows = (*rows, Row("with the SOS certificate for (66)–(68): budget $E$, region",
                           f"{num(repair['budget'], 3)}, $|y - y_d| <= {repair['s_max']:g} b$",
                           f"one axis; grade {repair['grade']}"))
    new = dataclasses.replace(thm, evidence=dict(thm.evidence, proof_chain=summary), rows=rows)
    return [new if it is thm else it for it in items]


def certified_chain(item: AuditItem | None) -> dict[str, Any] | None:
    """The chain repaired where it breaks: (66)-(68) replaced by the exactly checked SOS certificate of
    ``eq67-sos``, stated in the paper's terms (``None`` when the item is missing or certified no region).

    For every initial error state of one axis in the certificate's ellipsoid (which contains the ball of the
    stated radius) and every perturbation ``w = (w1, w2)`` of the ``e1`` and ``e2`` channels (the adaptive error;
    the approximation error with the estimation errors and the term ``G' omega`` that (43) drops) of size
    ``|w| <= E``, the ellipsoid is invariant, so the output stays in ``|y - y_d| <= b tanh(r1) < b``: the band.
    ``E`` is the largest budget over the regions proved (each at its largest rate proved, with its ``P``). The
    statement is conditional on ``|w| <= E`` along the run: bounding the lumped signals is left open.
    """
    if item is None or item.evidence.get("largest_budget") is None:
        return None
    s_best = item.evidence["largest_budget_region_s"]
    cert = next(r for r in item.evidence["regions"] if r["s_max"] == s_best)
    return {"budget": item.evidence["largest_budget"], "s_max": s_best, "ball_radius": cert["ball_radius"],
            "grade": next(r["grade"] for r in item.evidence["rigorous"] if r.get("s_max") == s_best),
            "model": item.evidence["model"],
            "statement": (f"for every initial error state (e₀, e₁, e₂, e₃) of one axis in the ellipsoid xᵀPx ≤ 1 "
                          f"(it contains the ball of radius {cert['ball_radius']:.3g}) and every perturbation "
                          f"w = (w₁, w₂) of the e₁ and e₂ channels with |w| ≤ E = "
                          f"{item.evidence['largest_budget']:.3g} (w₁ in 1/s: the adaptive error; w₂ in rad/s²: the "
                          "approximation error with the estimation errors and the term G' omega that (43) drops), "
                          "the output "
                          f"stays within {s_best:g} b of its command: in the band"),
            "link_replaced": ["(30)", "(66)–(67)", "(68)", "(43): its missing G' omega is part of w"],
            "still_open": ["the attitude coupling through G (one axis at level attitude)",
                           "bounds on the lumped signals w along the closed loop (the budget E is what they must "
                           "meet)"]}


def _item_done(progress: Any, name: str, done: int, total: int) -> None:
    """Report a finished audit step: ``progress.items(label, done, total)`` (the CLI's progress), else the
    plain ``progress(name, k, n, t, t_final)`` callable with the step counted as finished."""
    if progress is None:
        return
    import re

    label = name.removeprefix("check_")
    label = re.sub(r"^eq(\d+)_(\d+)", r"(\1)–(\2)", label)
    label = re.sub(r"^eq(\d+)", r"(\1)", label).replace("_", " ")
    if hasattr(progress, "items"):
        progress.items(label, done, total)
    else:
        progress(label, done - 1, total, 1.0, 1.0)


#: The study kind's result.
@dataclass(frozen=True)
class ProofAuditResult(StudyResult):
    """The audit's result: every item, in the order of the paper.

    Attributes
    ----------
    title, source : str
        The study's title and file name.
    quick : bool
        Whether the trajectory runs were the ``--quick`` short ones.
    items : tuple of AuditItem
        Every audited statement (the bulk numbers of each in its ``evidence``).
    provenance : Provenance
    quick_t_final : float or None
        The horizon of the trajectory runs of a ``--quick`` run [s]; ``None`` for the full horizon.
    grid : int or None
        Points per dimension of the recomputed certificate's operating grid.
    counts : dict of str to int
        Items per verdict (derived from ``items``, kept in the JSON for its readers).
    grade_counts : dict of str to int
        Items per evidence grade (:data:`kkv_analysis.evidence.GRADES`), derived from ``items`` the same way.
    """

    kind: ClassVar[str] = "proof_audit"
    #: 2: every item carries its evidence ``grade`` (and ``evidence["rigorous"]``), the result its ``grade_counts``
    schema_version: ClassVar[int] = 2
    title: str
    source: str
    quick: bool
    items: tuple[AuditItem, ...]
    provenance: Provenance
    quick_t_final: float | None = None
    #: points per dimension of the operating grid of the recomputed certificate (``[study].grid``)
    grid: int | None = None
    #: How many items carry each verdict (every verdict, zero included); filled from the items when not given,
    #: and checked against them when it is (a saved JSON whose counts disagree with its items is refused).
    counts: dict[str, int] = field(default_factory=dict)
    #: How many items carry each evidence grade (every grade, zero included); filled and checked like ``counts``.
    grade_counts: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        ids = [it.id for it in self.items]
        if len(ids) != len(set(ids)):
            raise ValueError(f"ProofAuditResult: item ids must be unique; got {ids}")
        counted = {v: sum(it.verdict == v for it in self.items) for v in VERDICTS}
        if not self.counts:
            object.__setattr__(self, "counts", counted)
        elif dict(self.counts) != counted:
            raise ValueError(f"ProofAuditResult.counts must match the items' verdicts {counted}; got {self.counts}")
        graded = {g: sum(it.grade == g for it in self.items) for g in GRADES}
        if not self.grade_counts:
            object.__setattr__(self, "grade_counts", graded)
        elif dict(self.grade_counts) != graded:
            raise ValueError(f"ProofAuditResult.grade_counts must match the items' grades {graded}; "
                             f"got {self.grade_counts}")

    def item(self, item_id: str) -> AuditItem | None:
        """The item with this id, or ``None``."""
        return next((it for it in self.items if it.id == item_id), None)

    def findings(self) -> list[Finding]:
        """The paper's claims the audit answers, in the overview's vocabulary (see :func:`claim_findings`)."""
        return claim_findings(self)


RESULT_TYPE = ProofAuditResult


def run(config: AuditConfig, *, quick: bool = False,
        progress: Callable[[str, int, int, float, float], None] | None = None) -> ProofAuditResult:
    """Run the audit and return its typed result (the wall time goes to the console, never into the result)."""
    items = audit_items(config, quick=quick, progress=progress)
    prov = provenance(config.raw)
    return ProofAuditResult(
        title=config.title, source=config.source, quick=quick, items=tuple(items),
        provenance=Provenance.of(prov, engine=trajectory.ENGINE),
        quick_t_final=config.quick_t_final if quick and config.trajectory_runs else None, grid=config.grid,
    )


# ------------------------------------------------------------------------------------------------ findings

#: The audit's verdicts in the overview's words (:data:`kkv_analysis.report.typed.VERDICTS`).
TO_OVERVIEW = {HOLDS: "supported", REGION: "supported only in", FAILS: "refuted",
               INCONCLUSIVE: "not supported", UNCHECKABLE: "not checkable"}

#: The items each claim of the paper rests on (the first ones decide; the rest are supporting evidence).
CLAIM_ITEMS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "design.mapping": (("eq24", "eq24-26"), ()),
    "design.indirect_control": (("eq60-65", "sec4-actuator"), ()),
    "proof.assumptions": (("assumption1", "assumption2", "assumption3"), ()),
    "proof.q_matrix": (("eq30",), ("eq30-decay",)),
    "proof.gamma": (("eq68",), ("eq68-recomputed", "eq67-sos", "eq67-trajectories")),
    "proof.theorem1": (("theorem1",), ("lemma5",)),  # (67) along the runs is the decay claim's evidence, once
}


def combine(verdicts: list[str]) -> str:
    """One audit verdict for a claim resting on several items: the most severe of theirs.

    Any ``fails`` gives ``fails``; else any ``inconclusive`` gives ``inconclusive``; else any ``holds only on
    a region`` gives that; else ``holds`` if any item holds, and ``not numerically checkable`` only when no
    item could be checked at all.
    """
    for v in (FAILS, INCONCLUSIVE, REGION, HOLDS):
        if v in verdicts:
            return v
    return UNCHECKABLE


def claim_findings(result: ProofAuditResult) -> list[Finding]:
    """One :class:`~kkv_analysis.report.typed.Finding` per claim of :data:`CLAIM_ITEMS` whose items are present.

    The summary is the deciding items' plain-text headlines (the ones whose verdict decided), joined into one
    sentence; the evidence lists every deciding and supporting item with its verdict and headline.

    The mapping from the audit's verdicts (:data:`TO_OVERVIEW`):

    * ``holds`` ⇒ *supported*;
    * ``holds only on a region`` ⇒ *supported only in* the region, in words (the items' ``region``, joined);
    * ``fails`` (a counterexample was found) ⇒ *refuted*;
    * ``inconclusive`` (the numbers do not decide) ⇒ *not supported*: nothing refutes it, nothing supports it;
    * ``not numerically checkable`` ⇒ *not checkable*.

    The mapping is the same for every claim (the overview states it once, in its method section). Several
    items are combined by :func:`combine` (the most severe); where the claim is not supported everywhere,
    ``fails_in`` names the items that fail, hold only on a region or are inconclusive.

    Grade: an item's own ``grade`` where the audit gives one; else ``not_checkable`` for an item numbers
    cannot test and ``sampled`` for the others (their checks are floating-point evaluations at grid and
    random points, not enclosures). A claim's grade is the weakest of the items at its verdict.

    A claim whose deciding items are all missing from the result (a partial run) gets no finding.
    """
    out: list[Finding] = []
    for claim_id, (deciding_ids, support_ids) in CLAIM_ITEMS.items():
        deciding = [it for i in deciding_ids if (it := result.item(i)) is not None]
        if not deciding:
            continue
        support = [it for i in support_ids if (it := result.item(i)) is not None]
        evidence = tuple(Evidence("proof_audit", reference(it.id), f"{it.verdict}: {_headline(it)}")
                         for it in (*deciding, *support))
        verdict = combine([it.verdict for it in deciding])
        overview = TO_OVERVIEW[verdict]
        scope = ""
        if overview == "supported only in":
            scoped = [it for it in deciding if it.region and it.verdict == REGION]
            scope = "; ".join((f"{reference(it.id)}: " if len(scoped) > 1 else "") + it.region for it in scoped)
        failing = [it for it in deciding if it.verdict in (FAILS, INCONCLUSIVE, REGION)] if overview != "supported" \
            else []
        fails_in = tuple(reference(it.id) for it in failing)
        deciding_now = [it for it in deciding if it.verdict == verdict] or deciding
        summary = _sentence("; ".join(_labelled(it) for it in deciding_now))
        # the items at the claim's verdict decide it (never an uncheckable one unless all are)
        grade = "not_checkable" if overview == "not checkable" else weakest(item_grade(it) for it in deciding_now)
        out.append(Finding(claim_id=claim_id, verdict=overview, summary=summary, evidence=evidence, scope=scope,
                           fails_in=fails_in, grade=grade))
    return out


def item_grade(it: AuditItem) -> str:
    """The evidence grade of one audit item: its own ``grade`` when the audit records one, else
    ``not_checkable`` for an item numbers cannot test and ``sampled`` for the rest (floating-point checks
    at grid and random points; no item is called ``proven`` without an enclosure that says so)."""
    own = getattr(it, "grade", None)
    if own:
        return check_grade(own, f"audit item {it.id!r} grade")
    return "not_checkable" if it.verdict == UNCHECKABLE else "sampled"


def _headline(it: AuditItem) -> str:
    if not it.headline:
        raise ValueError(f"audit item {it.id!r} decides a claim of the paper but has no plain-text headline")
    return it.headline


def _labelled(it: AuditItem) -> str:
    """An item's headline without its final stop, opened by the item's paper number unless it names it first."""
    text = _headline(it).strip().rstrip(".")
    ref = reference(it.id)
    return text if text.startswith(ref) else f"{ref}: {text[0].lower() + text[1:] if text[1:2].islower() else text}"


def _sentence(text: str) -> str:
    text = text.strip()
    return text if text.endswith(".") else text + "."


# ------------------------------------------------------------------------------------------------ report

#: Verdicts in the order a reader needs them: what breaks the proof first, then what holds only in part.
SEVERITY = (FAILS, REGION, INCONCLUSIVE, HOLDS, UNCHECKABLE)
assert set(SEVERITY) == set(VERDICTS)


def as_rich(text: str) -> Any:
    """Typst rich text from an item's text: the pieces between ``$`` signs are math, the rest plain text
    (a text without math stays a plain string)."""
    text = str(text)
    if "$" not in text:
        return text
    parts = text.split("$")
    return rich(*[Math(p) if k % 2 else p for k, p in enumerate(parts) if p])


def _pieces(text: str) -> list[Any]:
    got = as_rich(text)
    return got if isinstance(got, list) else [got]


def _heading(doc: Document, text: str, level: int = 2) -> None:
    """A numbered heading whose text may carry math between ``$`` signs (set as math, the rest escaped)."""
    parts = " ".join(str(text).split()).split("$")
    body = "".join(f"${p}$" if k % 2 else escape(p) for k, p in enumerate(parts))
    doc.markup(f"#heading(level: {level})[{body}]")


def bottom_line(result: ProofAuditResult) -> list[Any]:
    """The audit in two or three sentences, from the verdicts: the counts, the theorem's verdict, what fails."""
    counts = result.counts
    text: list[Any] = [
        f"Of the {len(result.items)} statements of the proof that numbers can test or rule on, "
        + ", ".join(f"{n} {v}" for v in SEVERITY if (n := counts.get(v, 0))) + ". ",
        grade_sentence(result) + " "]
    thm = result.item("theorem1")
    if thm is not None:
        summary = thm.summary.strip()
        if summary.lower().startswith(thm.verdict + ":"):  # a summary may open with its verdict
            summary = summary[len(thm.verdict) + 1:].strip()
        if summary[1:2].islower():  # it continues the sentence after the colon
            summary = summary[0].lower() + summary[1:]
        text += [f"Theorem 1 (bounded signals, tracking errors converging to zero) {thm.verdict}: ",
                 *as_rich(summary), "" if summary.endswith(".") else ".", " "]
        repair = thm.evidence.get("proof_chain", {}).get("certified_chain")
        if repair:
            text += ["Repaired where it breaks, with (66)–(68) replaced by a sum-of-squares certificate checked "
                     f"exactly ({repair['grade']}), the chain closes for one axis at level attitude: for every "
                     "initial error state in the certificate's ellipsoid and every perturbation ",
                     Math("w = (w_1, w_2)"),
                     " of the ", Math("e_1"), " and ", Math("e_2"), " channels (the adaptive error; the approximation "
                     "error, the estimation errors and the term (43) drops) with ",
                     Math(f"|w| <= E = {mnum(repair['budget'], 3)}"), " (", Math("w_1"), " in 1/s, ", Math("w_2"),
                     " in rad/s²), the output stays within ",
                     Math(f"{mnum(repair['s_max'], 3)} b"), " of the command, inside the band. "]
    failing = [reference(it.id) for it in result.items if it.verdict == FAILS and it.id != "theorem1"]
    if failing:
        text.append("Failing steps: " + ", ".join(failing) + " (table below).")
    return rich(*text)


#: How page 1 names each grade's count.
GRADE_WORDS = {
    "proven": "proven by exact or interval arithmetic over the stated region",
    "counterexample": "decided by a counterexample re-evaluated exactly or in high precision",
    "bounded": "resting on a rigorous bound with a stated gap or on a floating-point check with a margin",
    "searched": "resting on a search",
    "sampled": "checked on samples only",
    "simulated": "read off simulated runs",
    "not_checkable": "not checkable by numbers",
}


def grade_sentence(result: ProofAuditResult) -> str:
    """Page 1's count of the items per evidence grade, strongest first."""
    parts = [f"{n} {GRADE_WORDS[g]}" for g in GRADES if (n := result.grade_counts.get(g, 0))]
    return "By how each verdict was established: " + "; ".join(parts) + "."


#: The items whose rate is read as a time constant, and the evidence key of that rate (the certified one on the
#: whole region first, where it was proved).
RATE_KEYS = {"eq68": ("gamma_with_sym_Q",), "eq68-recomputed": ("gamma_recomputed_whole_region", "gamma_recomputed")}


def trajectory_horizon(result: ProofAuditResult) -> float | None:
    """The horizon of the audit's trajectory runs [s] (the longest, from the evidence of their item), or None."""
    traj = result.item("eq67-trajectories")
    runs = traj.evidence.get("runs") if traj is not None else None
    ends = [float(v["t_final"]) for v in (runs or {}).values() if isinstance(v, Mapping) and "t_final" in v]
    return max(ends) if ends else None


def rate_reading(result: ProofAuditResult, item: AuditItem) -> list[Any]:
    """A decay rate of (68) in plain words: ``1/γ`` as a time constant against the trajectory runs' horizon ``T``,
    and ``exp(-γ T)``, the least share of ``V(0)`` the bound ``V(t) <= V(0) exp(-γ t) + …`` of (67) lets remain
    at the end (the perturbation terms aside). Empty for an item without such a rate."""
    keys = RATE_KEYS.get(item.id, ())
    gamma = next((item.evidence[k] for k in keys if isinstance(item.evidence.get(k), (int, float))), None)
    if gamma is None or not math.isfinite(gamma):
        return []
    horizon = trajectory_horizon(result)
    if gamma <= 0:
        return rich("Read as a time constant: with ", Math(f"gamma = {mnum(gamma, 3)} \"1/s\""), " there is "
                    "none; (67) then guarantees no decay of ", Math("V"), " at all, over any horizon.")
    tau = 1.0 / gamma
    text = rich("Read as a time constant: ", Math(f"1 slash gamma = {mnum(tau, 3)} \"s\""))
    if horizon is not None and horizon > 0:
        text += rich(f", {fmt(tau / horizon, 3)} times the {fmt(horizon, 3)} s horizon of the trajectory runs"
                     + (" (the quick run's)" if result.quick else "") + "; over that horizon the certified bound "
                     "only guarantees that ", Math("V"), " falls to at most ", Math(f"exp(-gamma T) = {mnum(math.exp(-gamma * horizon), 3)}"),
                     " of its initial value (the perturbation terms aside)",
                     ": within the horizon it certifies a bound, not a visible decay" if tau > horizon else "")
    return text + ["."]


def draw_plot(plot: Plot):
    """The matplotlib figure of an item's :class:`~kkv_analysis.audit.items.Plot` (one row per panel)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.3, plot.height * len(plot.panels) + 0.3))
    axes = fig.subplots(len(plot.panels), 1, squeeze=False)[:, 0]
    for ax, panel in zip(axes, plot.panels):
        for c in panel.curves:
            if c.style == "fill":
                ax.fill_between(c.x, c.y, color=c.color, alpha=0.35, lw=0, label=c.label or None)
            else:
                ax.plot(c.x, c.y, c.style, color=c.color, lw=1.1, ms=5, label=c.label or None)
        ax.set_xlabel(panel.xlabel)
        ax.set_ylabel(panel.ylabel)
        ax.set_xscale(panel.xscale)
        if panel.yscale == "symlog":
            ax.set_yscale("symlog", linthresh=panel.linthresh)
        else:
            ax.set_yscale(panel.yscale)
        ax.grid(alpha=0.3)
        if any(c.label for c in panel.curves):
            ax.legend(fontsize=7.5, loc=panel.legend)
    fig.tight_layout()
    return fig


def _verdict_rows(result: ProofAuditResult) -> list[list[Any]]:
    ordered = sorted(result.items, key=lambda it: SEVERITY.index(it.verdict))
    return [[as_rich(f"{reference(it.id)}: {it.title}"), it.verdict, it.grade.replace("_", " "), as_rich(it.summary)]
            for it in ordered]


def _sha(text: str) -> str:
    """A long hex digest in groups of 16, so that it wraps inside the table."""
    return " ".join(text[k:k + 16] for k in range(0, len(text), 16))


def render(result: ProofAuditResult, path: str | Path) -> Path:
    """Write the audit's PDF report (opening with the bottom line and the verdict table) to ``path``."""
    quick = result.quick
    doc = Document(result.title, subtitle="kkv-analysis proof audit" + (" (quick smoke run)" if quick else ""))
    doc.callout(bottom_line(result))
    doc.table(["item", "verdict", "grade", "finding"], _verdict_rows(result), widths=["8em", "5.6em", "8em", "1fr"],
              keep_together=False,
              caption="Every audited item, what fails first: the statement of the paper (by its number), the "
                      "verdict, how it was established (the evidence grade: proven and counterexample are exact or "
                      "interval arguments, kept in the JSON) and the finding behind it; each item's section gives "
                      "the method and the evidence",
              align=["left", "left", "left", "left"])
    doc.page_break()
    doc.outline()
    doc.page_break()
    doc.heading("Results")
    doc.paragraph(rich(
        "One section per statement, in the order of the paper: what the paper states, the verdict, the finding "
        "and a short table of the numbers that decide it (every other number, the worst samples and the solver "
        "details, is in the result's JSON file). Symbols are the paper's; ", Math("tilde(x) = hat(x) - x"),
        " is an estimate's error."))
    fig_no = 0
    for it in result.items:
        _heading(doc, f"{reference(it.id)}: {it.title}")
        doc.paragraph(rich("Statement. ", *_pieces(it.claim)))
        where = ([f" (on {it.region})"] if it.verdict == REGION else
                 [f" (it still holds for {it.region})"] if it.region else [])
        doc.paragraph(rich("Verdict: ", it.verdict, *where, f" (evidence: {it.grade.replace('_', ' ')}). ",
                           *_pieces(it.summary)))
        reading = rate_reading(result, it)
        if reading:
            doc.paragraph(rich(*reading))
        if it.rows:
            with_ref = any(r.reference for r in it.rows)
            heads = ["quantity", "value", "compared with"] if with_ref else ["quantity", "value"]
            rows = [[as_rich(r.label), as_rich(r.value), *([as_rich(r.reference)] if with_ref else [])]
                    for r in it.rows]
            doc.markup("#block(breakable: false)[")  # a short table stays on one page with its caption
            doc.table(heads, rows, caption=rich("Evidence of ", reference(it.id)),
                      align=["left", "right", "left"][:len(heads)],
                      widths=["1.4fr", "auto", "1fr"] if len(heads) == 3 else ["1fr", "auto"])
            doc.markup("]")
        if it.plot is not None:
            fig_no += 1
            doc.figure(figure_svg(draw_plot(it.plot)), as_rich(it.plot.caption))
    doc.heading("Method")
    doc.paragraph(
        "Every statement is checked with numbers that can refute it: identities of the derivation are evaluated on "
        "both sides at random samples of states, estimates and references (a difference beyond round-off refutes "
        "them); inequalities are evaluated at random samples and at the worst case found by root-finding or "
        "optimisation, just inside and just outside any threshold; matrix conditions are decided by linear matrix "
        "inequalities (cvxpy), counted as proof only when the solver reports an optimal solution and an independent "
        "eigenvalue check of the returned matrices passes with margin. The verdicts: holds (true on everything "
        "tested, with the margin stated), fails (a counterexample was found), holds only on a region (true on a "
        "stated region, false outside it), inconclusive (the numbers do not decide, with the reason), not "
        "numerically checkable (a statement about limits or unknown functions).")
    doc.paragraph(
        "Each verdict carries an evidence grade saying how it was established. Identities of the derivation are "
        "checked exactly: both sides written from the paper as sympy expressions (independently of the numerical "
        "kernels) and their difference simplified to zero, or a rational point exhibited where it is not zero "
        "(evaluated to 50 digits). Inequalities of the lemmas and assumptions are certified over their stated "
        "boxes by interval branch-and-bound on arb balls (python-flint), with the constants the paper prints "
        "taken as exact decimals; the root-found constants (the maximiser of Lemma 1, the boundary of Lemma 4) "
        "are enclosed by interval Newton. The LMI certificates found by the solver are checked in exact rational "
        "arithmetic (an LDLᵀ factorisation of P and of every LMI matrix, every float taken exactly), and the "
        "common certificate of (68) also between its grid points (the LMI matrix enclosed over cells of the "
        "operating region and decided by an interval LDLᵀ). The decrease condition of (67) on a region is a "
        "sum-of-squares certificate: the solver's Gram matrices taken exactly, projected onto the polynomial "
        "identity and decided by an exact LDLᵀ, the band map's non-polynomial Jacobian enclosed by arb over the "
        "region. Every proven or counterexample verdict records that "
        "argument in the result's JSON (the item's evidence, key rigorous).")
    doc.key_values([(g.replace("_", " "), GRADE_MEANINGS[g]) for g in GRADES], caption="The evidence grades")
    doc.heading("Methods per item", level=2)
    for it in result.items:
        doc.paragraph(rich(f"{reference(it.id)}. ", *_pieces(it.method)))
    doc.heading("Configuration")
    conf: list[tuple[Any, Any]] = [("study file", result.source),
                                   ("audited gains and functions", "the paper's Sec. 4 values")]
    traj = result.item("eq67-trajectories")
    if traj is not None:
        conf.append(("trajectory runs", "the working conditions of the paper-reproduction study, "
                     + (f"shortened to {fmt(result.quick_t_final)} s (quick smoke run)" if quick and
                        result.quick_t_final is not None else "over their full horizon")))
    if result.grid is not None:
        conf.append(("operating grid of the recomputed certificate",
                     f"{result.grid} band positions × {result.grid} pitch angles × roll −30°, 0°, 30° "
                     f"({3 * result.grid ** 2} points)"))
    doc.key_values(conf, caption="What was audited")
    doc.heading("Reconstructions and deviations")
    doc.bullets([
        rich("The observer (46) of the paper is lost (an image); the trajectory check simulates this toolkit's "
             "reconstructed super-twisting observer, whose estimation error ", Math("tilde(d)"), " enters the "
             "computable part of ", Math("epsilon_f"), "."),
        ("Table 1 (the uncertainty of the three working conditions) is lost; the trajectory check simulates this "
         "toolkit's own working conditions C1–C3, not the paper's."),
        rich("Along the trajectories, the ideal network weights ", Math("Theta^*"), " do not exist as numbers for "
             "this plant; ", Math("Theta^* = 0"), " is used in ", Math("V"), " of (66)."),
        rich("The plant integrates the physical Euler equations (the gyroscopic term ", Math("-omega times J omega"),
             "); the paper's (5) has the opposite sign (item (5))."),
    ])
    doc.heading("Provenance")
    prov = result.provenance
    pairs = [("project version", prov.project_version), ("git commit", prov.git_commit), ("python", prov.python),
             ("study file", result.source), ("study file sha256", _sha(prov.config_sha256)), engine_row(prov)]
    pairs += [(k, v) for k, v in sorted(prov.packages.items())]
    doc.key_values(pairs, caption="Provenance (the LMI solver and its version for each LMI are in the JSON "
                                  "with the items (30), (30) decay rate and (68) recomputed)")
    return doc.write_pdf(path)


def summary_lines(result: ProofAuditResult) -> list[str]:
    """What the CLI prints at the end: the verdict counts and the failing items."""
    counts = result.counts
    lines = ["  " + ", ".join(f"{n} {v}" for v in SEVERITY if (n := counts[v])),
             "  evidence: " + ", ".join(f"{n} {g.replace('_', ' ')}" for g in GRADES
                                        if (n := result.grade_counts.get(g, 0)))]
    lines += [f"  {reference(it.id)}: {it.verdict}" for it in result.items if it.verdict == FAILS]
    return lines


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(load_takes_directory=True, summary_lines=summary_lines)
