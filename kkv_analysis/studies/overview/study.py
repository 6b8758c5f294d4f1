"""Study ``overview``: every claim of the paper, a verdict with its evidence, and whether the design can be trusted.

Runs (or reuses) the six studies and gathers their findings
(:meth:`~kkv_analysis.report.typed.StudyResult.findings`) per claim of :mod:`kkv_analysis.studies.claims`.
Writes ``overview.pdf`` and ``overview.json``; the JSON's ``claims`` list holds ``id``, ``claim``,
``source``, ``verdict`` and ``evidence`` for each claim.

Study file keys (``studies/overview.toml``):

* ``[study]``: ``kind = "overview"``, ``title``, ``reuse`` (default true: a study whose ``<stem>.json`` in
  the output directory was written from the same study file bytes by the same code version is read back
  instead of run again; never on an uncommitted or unknown checkout, whose code the saved result may not
  come from).
* ``[studies]``: the six study files, relative to the overview file: ``paper_reproduction``,
  ``method_comparison``, ``proof_audit``, ``margins``, ``monte_carlo``, ``robust_stability``.

Each study that is run writes its own report and files into the output directory (``kkv run`` would
write the same), so the evidence can be looked up. Whether a study was run or reused is printed on the
console, not written into the overview: the overview's bytes depend only on the results.

How a claim's verdict is combined from the findings of the studies that answer it (:func:`combine`), every
run each study made weighed: ``refuted`` if any finding refutes it; else ``supported`` if every decided finding
supports it everywhere it was tested; else ``supported only in`` (where it holds, each place named by its
study) if it holds somewhere; else ``not supported``; ``not checkable`` only when no study could decide it. The
places where it was tested and does not hold are named beside the verdict (``fails_in``). A study that answers
a claim but gives no finding for it counts as ``not checkable``, and the evidence says so.

The claim's evidence grade (:mod:`kkv_analysis.evidence`) comes from its findings' grades: a refutation is as
strong as the strongest refuting finding (one suffices); any other decided verdict weighs every decided
finding, so it is as strong as the weakest of them; ``not_checkable`` when nothing decided it. The rule is the
same for every study kind (any kind registered in :mod:`kkv_analysis.studies.registry` whose result gives
findings): nothing here depends on which study a finding comes from.

A study whose own verdict words differ from the overview's exposes their mapping as ``TO_OVERVIEW`` (a dict,
e.g. the proof audit's ``fails`` to ``refuted``); the overview records it (``verdict_words``) and states it
once, in its method section.
"""

from __future__ import annotations

import dataclasses
import hashlib
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import ConfigError
from ...parameters import from_mapping
from ...report import provenance
from ...report.provenance import UNKNOWN
from ...evidence import GRADES, weakest
from ...report.typed import VERDICTS, Evidence, Finding
from ..claims import CLAIMS, Claim
from ..common import check_keys, read_toml
from .result import STUDY_NAMES, ClaimRow, OverviewResult, StudyUsed, VerdictWord
from ..protocol import StudyHooks
from .config import OverviewSettings

__all__ = ["OverviewConfig", "OverviewResult", "ClaimRow", "StudyUsed", "RESULT_TYPE", "load", "run", "render",
           "combine", "verdict_words", "STUDY_ORDER", "STUDY_NAMES", "VerdictWord"]

#: The six studies, in the order the overview runs them (the cheapest first).
STUDY_ORDER = ("paper_reproduction", "method_comparison", "proof_audit", "margins", "monte_carlo", "robust_stability")

_TOP_KEYS = {"study", "studies"}
_STUDY_KEYS = {f.name for f in dataclasses.fields(OverviewSettings)}


@dataclass(frozen=True)
class OverviewConfig:
    """Validated content of an overview study file."""

    title: str
    reuse: bool
    studies: tuple[tuple[str, Path], ...]  # (kind, path of the study file)
    source: str
    raw: bytes = b""


def load(mapping: Mapping[str, Any], source: str, raw: bytes = b"", directory: Path | None = None) -> OverviewConfig:
    """Validate a parsed overview file (strict keys; every study file must exist and be of its kind)."""
    check_keys(mapping, _TOP_KEYS, "<top level>", source)
    check_keys(mapping["study"], _STUDY_KEYS, "study", source)  # a renamed key is named with its new name
    st = from_mapping(OverviewSettings, mapping["study"], source=source, prefix="study")
    table = mapping.get("studies")
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: missing required table 'studies' (one study file per kind: "
                          f"{', '.join(STUDY_ORDER)})")
    check_keys(table, set(STUDY_ORDER), "studies", source)
    missing = [k for k in STUDY_ORDER if k not in table]
    if missing:
        raise ConfigError(f"{source}: missing required key 'studies.{missing[0]}' (the overview needs all six "
                          f"studies: {', '.join(STUDY_ORDER)})")
    base = Path(directory) if directory is not None else Path(".")
    studies = []
    for kind in STUDY_ORDER:
        value = table[kind]
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{source}: studies.{kind} must be the path of a study file (a string); got {value!r}")
        path = base / value
        if not path.exists():  # a value of the overview file, so a ConfigError naming the key (not a bare OSError)
            raise ConfigError(f"{source}: studies.{kind} = {value!r}: no such study file ({path}); expected the path "
                              f"of a {kind} study TOML, relative to the overview file's directory")
        inner = read_toml(path, f"studies.{kind} file")
        got = inner.get("study", {}).get("kind") if isinstance(inner.get("study"), Mapping) else None
        if got != kind:
            raise ConfigError(f"{source}: studies.{kind} = {value!r} is a study of kind {got!r}, not {kind!r}")
        studies.append((kind, path))
    check_output_names(studies, source)
    return OverviewConfig(title=st.title, reuse=st.reuse, studies=tuple(studies),
                          source=source, raw=raw)


def check_output_names(studies, source: str) -> None:
    """No two of the studies (nor the overview itself) write a file of the same name into the output folder.

    Each study writes ``<its stem>.json``, ``.pdf``, tables and stores into the one output directory; two study
    files of the same stem in different folders (``a/run.toml`` and ``b/run.toml``), or one named like the
    overview, would replace each other's files, and the overview would read another study's result as this
    one's evidence. Checked at load (each study file loaded and validated, before any work), for ``--quick``
    and full runs alike.

    Raises
    ------
    ConfigError
        Naming both keys and the file name they share.
    """
    import sys

    from ..registry import load_study
    from ..runner import output_names, output_stem

    own = Path(source).stem
    for quick in (False, True):
        owner: dict[str, str] = {name: "the overview itself" for name in
                                 output_names(sys.modules[__name__], None, output_stem(own + ".toml", quick))}
        for kind, path in studies:
            module, cfg, _ = load_study(path)
            for name in output_names(module, cfg, output_stem(path, quick)):
                if name in owner:
                    raise ConfigError(
                        f"{source}: studies.{kind} = {str(path)!r} would write {name!r}, as {owner[name]} does"
                        f"{' (--quick)' if quick else ''}: the files would replace each other; give the study "
                        "files different names")
                owner[name] = f"studies.{kind}"


RESULT_TYPE = OverviewResult

def _named(f: Finding, text: str) -> str:
    return f"{STUDY_NAMES.get(f.study, f.study.replace('_', ' '))}: {text}"


def combine(claim: Claim, findings: list[Finding], studies_with_results: set[str]) -> ClaimRow:
    """The claim's verdict and grade from the findings (rules in the module docstring); each finding names its
    study."""
    own = [f for f in findings if f.claim_id == claim.id]
    evidence: list[Evidence] = [e for f in own for e in f.evidence]
    for kind in claim.answered_by:
        if kind in studies_with_results and not any(f.study == kind for f in own):
            evidence.append(Evidence(kind, "—", "this study gives no finding on the claim"))
    decided = [f for f in own if f.verdict != "not checkable"]
    refuting = [f for f in decided if f.verdict == "refuted"]
    holding = [f for f in decided if f.verdict in ("supported", "supported only in")]
    scope = ""
    if not decided:
        verdict, grade = "not checkable", "not_checkable"
    elif refuting:
        verdict, grade = "refuted", min((f.grade for f in refuting), key=GRADES.index)
    else:
        grade = weakest(f.grade for f in decided)
        if len(holding) == len(decided) and all(f.verdict == "supported" for f in decided):
            verdict = "supported"
        elif holding:
            verdict = "supported only in"
            scope = "; ".join(_named(f, f.scope if f.scope else "wherever it tested") for f in holding)
        else:
            verdict = "not supported"
    # where it was tested and does not hold: the names the finding gives, else its verdict in words
    fails_in = tuple(_named(f, ", ".join(f.fails_in) or ("outside those" if f.verdict == "supported only in"
                                                           else f.verdict))
                     for f in decided if f.verdict != "supported")
    rests_on = tuple(dict.fromkeys(_named(f, f.rests_on) for f in decided if f.rests_on))
    return ClaimRow(id=claim.id, claim=claim.words, source=claim.source, verdict=verdict, scope=scope,
                    evidence=tuple(evidence), findings=tuple(own), grade=grade, fails_in=fails_in,
                    rests_on=rests_on)


def verdict_words(modules: Mapping[str, Any]) -> tuple[VerdictWord, ...]:
    """Every study's own verdict words (its module's ``TO_OVERVIEW``), with the overview word each becomes."""
    out = []
    for kind, module in modules.items():
        mapping = getattr(module, "TO_OVERVIEW", None) or {}
        for word, overview in mapping.items():
            if overview not in VERDICTS:
                raise ValueError(f"{kind}.TO_OVERVIEW[{word!r}] must be one of {VERDICTS}; got {overview!r}")
            out.append(VerdictWord(kind, word, overview))
    return tuple(out)


# ---------------------------------------------------------------------------
# run

def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _reusable(json_path: Path, raw: bytes, kind: str) -> bool:
    """Whether a saved result was written from these study-file bytes, by this code version, for ``kind``."""
    from ...errors import ReportError
    from ...report.typed import read_result_json

    if not json_path.is_file():
        return False
    try:
        data = read_result_json(json_path)  # a saved result is input: size, depth, digits checked (issue 26)
    except (OSError, ReportError):
        return False
    prov = data.get("provenance") if isinstance(data, dict) else None
    if data.get("kind") != kind or not isinstance(prov, dict):
        return False
    here = provenance(raw)
    commit = str(here.get("git_commit", ""))
    if commit.endswith(("-dirty", "-dirty?")) or commit == UNKNOWN:
        return False  # uncommitted or unknown code: the saved result may come from other code, so run again
    return all(prov.get(k) == here.get(k) for k in ("config_sha256", "git_commit", "project_version"))


def run(config: OverviewConfig, *, quick: bool = False, progress=None, output_dir: str | Path = "reports",
        scheduler: str | None = None) -> OverviewResult:
    """Run or reuse the six studies (their files go into ``output_dir``) and combine their findings per claim."""
    from ..registry import load_result, load_study  # the six studies (this module is not among them)
    from ..runner import check_machine, output_stem, run_study

    out = Path(output_dir)
    used: list[StudyUsed] = []
    findings: list[Finding] = []
    written: list[str] = []
    loaded = [(kind, path, *load_study(path)) for kind, path in config.studies]
    for _, _, module, cfg, _ in loaded:  # before any study runs: what the machine must honour for each
        check_machine(module, cfg, scheduler)
    modules: dict[str, Any] = {kind: module for kind, _, module, _, _ in loaded}
    for kind, path, module, cfg, raw in loaded:
        json_path = out / f"{output_stem(path, quick)}.json"
        if config.reuse and _reusable(json_path, raw, kind):
            print(f"kkv: overview: reusing {json_path} (same study file and code version)", file=sys.stderr)
        else:
            print(f"kkv: overview: running {path} ({'quick' if quick else 'full'})", file=sys.stderr)
            _, files = run_study(module, cfg, path, out, quick=quick, progress=progress, scheduler=scheduler)
            written.extend(p.name for p in files)
        result = load_result(json_path)  # the evidence is what the saved files say
        findings.extend(f if f.study else dataclasses.replace(f, study=kind) for f in result.findings())
        used.append(StudyUsed(kind=kind, study_file=path.name, result_file=json_path.name,
                              result_sha256=_sha256(json_path), quick=quick))
    have = {u.kind for u in used}
    rows = tuple(combine(c, findings, have) for c in CLAIMS)
    return OverviewResult(title=config.title, source=config.source, quick=quick, studies=tuple(used), claims=rows,
                          provenance=provenance(config.raw), verdict_words=verdict_words(modules),
                          also_written=tuple(written))


def summary_lines(result: OverviewResult) -> list[str]:
    """What the CLI prints at the end: the verdict counts."""
    counts = result.counts()
    return ["  claims: " + ", ".join(f"{n} {v}" for v, n in counts.items() if n)]


def render(result: OverviewResult, path: str | Path) -> Path:
    """Write ``overview.pdf`` (see :mod:`kkv_analysis.studies.overview.report`)."""
    from .report import render as _render

    return _render(result, path)


# the study protocol (kkv_analysis.studies.protocol): what this module offers beyond load, run and render
HOOKS = StudyHooks(load_takes_directory=True, run_takes_output_dir=True, run_takes_scheduler=True,
                   summary_lines=summary_lines)
