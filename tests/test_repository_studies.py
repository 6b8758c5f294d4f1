"""The repository's study files, quick: each runs, its files read back, and the bytes are the same run to run.

One ``kkv run studies/overview.toml --quick`` (the session fixture ``overview_quick_run`` of tests/conftest.py,
made once per test run and shared with the other modules that read a repository quick study) writes the five
quick studies' files into one folder. The smoke tests of the studies read them there. For determinism each study
is then run again on its own into a second folder, and every file must be byte-identical (PDF, JSON, CSV
tables and signals); the overview is then built again from the second folder and must equal the first too.
The default run repeats the three studies without a dask cluster (``RERUN_BY_DEFAULT``); ``-m slow`` repeats
all five.
Nothing of a run's timing or location may reach a report or its JSON.

These tests share one module so that the second runs are made once whatever the test processes
(``--dist loadfile`` keeps a module in one pytest-xdist worker, which computes its module fixtures once).
"""

from __future__ import annotations

import json
from pathlib import Path

import pypdf
import pytest

from kkv_analysis.audit.items import VERDICTS
from kkv_analysis.cli import main
from kkv_analysis.studies.method_comparison import study as method_comparison

REPO = Path(__file__).resolve().parents[1]
STUDIES = ("paper_reproduction", "method_comparison", "proof_audit", "margins", "monte_carlo")


def _files(folder: Path) -> dict[str, bytes]:
    """Every file a run leaves, by path relative to ``folder`` (the sample stores and manifests excluded:
    a store is a resumable cache and a manifest names the run's files by digest, which the outputs
    already compare)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.name.endswith((".sqlite", ".sqlite-wal", ".sqlite-shm", ".manifest.json"))}


#: The studies run again for the byte comparison in the default test run; the margins and Monte Carlo quick
#: studies (each a local dask cluster, most of this module's time) are run again only under ``-m slow``.
#: Their own modules check run-to-run determinism in the default run: the local-cluster margins run equals the
#: serial one record for record (test_margins_study), and one and two worker processes give the same Monte
#: Carlo samples (test_monte_carlo).
RERUN_BY_DEFAULT = ("paper_reproduction", "method_comparison", "proof_audit")
RERUN_SLOW = tuple(n for n in STUDIES if n not in RERUN_BY_DEFAULT)


def _run_again(first: Path, second: Path, names) -> tuple[Path, Path]:
    """Run the studies ``names`` again into ``second``, copy the other studies' quick files from ``first``
    (the overview reads them there instead of running them), then build the overview again in ``second``."""
    import shutil

    for name in STUDIES:
        if name in names:
            assert main(["run", str(REPO / "studies" / f"{name}.toml"), "--quick", "--output", str(second)]) in (0, 1)
            continue
        for p in first.glob(f"{name}-quick*"):
            (shutil.copytree if p.is_dir() else shutil.copy2)(p, second / p.name)
    assert main(["run", str(REPO / "studies" / "overview.toml"), "--quick", "--output", str(second)]) == 0
    return first, second


@pytest.fixture(scope="module")
def runs(tmp_path_factory, overview_quick_run):
    return _run_again(overview_quick_run, tmp_path_factory.mktemp("second"), RERUN_BY_DEFAULT)


@pytest.fixture(scope="module")
def runs_all(tmp_path_factory, overview_quick_run):
    return _run_again(overview_quick_run, tmp_path_factory.mktemp("second-all"), STUDIES)


def _same_files(runs, name):
    first, second = runs
    a = {k: v for k, v in _files(first).items() if k.startswith(f"{name}-quick")}
    b = {k: v for k, v in _files(second).items() if k.startswith(f"{name}-quick")}
    assert a and set(a) == set(b)
    assert {f"{name}-quick.pdf", f"{name}-quick.json"} <= set(a)
    differ = sorted(k for k in a if a[k] != b[k])
    assert not differ, differ


@pytest.mark.parametrize("name", [*RERUN_BY_DEFAULT, "overview"])
def test_quick_study_files_are_byte_identical_run_to_run(runs, name):
    _same_files(runs, name)


@pytest.mark.slow
@pytest.mark.parametrize("name", [*STUDIES, "overview"])
def test_every_quick_study_is_byte_identical_run_to_run(runs_all, name):
    _same_files(runs_all, name)


def test_overview_json_lists_every_claim_with_evidence(runs):
    from kkv_analysis.studies.claims import CLAIMS

    data = json.loads((runs[0] / "overview-quick.json").read_text())
    assert [c["id"] for c in data["claims"]] == [c.id for c in CLAIMS]
    for c in data["claims"]:
        assert c["claim"] and c["source"] and c["verdict"] and c["evidence"], c["id"]
    # every study answered at least one claim
    studies = {e["study"] for c in data["claims"] for e in c["evidence"]}
    assert set(STUDIES) <= studies


# ---------------------------------------------------------------- each study's quick smoke test, on the first run


def test_proof_audit_quick_end_to_end(tmp_path, overview_quick_run):
    from kkv_analysis.report.jsonio import dumps
    from kkv_analysis.report.typed import result_to_json
    from kkv_analysis.studies import load_result
    from kkv_analysis.studies.proof_audit import study as pa

    out = overview_quick_run
    result = json.loads((out / "proof_audit-quick.json").read_text())
    assert result["kind"] == "proof_audit" and result["schema_version"] == 2
    ids = [it["id"] for it in result["items"]]
    for required in ("lemma1", "lemma2", "lemma3", "lemma4", "lemma5", "eq12", "assumption1", "assumption2",
                     "assumption3", "eq24-26", "eq30", "eq68", "theorem1", "eq67-trajectories"):
        assert required in ids
    assert len(ids) == len(set(ids))
    for it in result["items"]:
        assert set(it) >= {"id", "claim", "method", "verdict", "evidence", "rows", "title"}
        assert it["verdict"] in VERDICTS and 1 <= len(it["rows"]) <= 8 and it["title"]
    pdf = out / "proof_audit-quick.pdf"
    text = pypdf.PdfReader(pdf).pages[0].extract_text()
    # page 1: the bottom line, then the verdict table with what fails first
    assert "Bottom line" in text and "Every audited item, what fails first" in text
    assert "Theorem 1" in text
    first_row = text.split("item verdict grade finding", 1)[1]
    # the first item listed is a failing one: its verdict comes before any "holds"
    assert "fails" in first_row and "holds" not in first_row.split("fails", 1)[0]
    assert "wall_s" not in (out / "proof_audit-quick.json").read_text()
    # every item graded; page 1 counts the grades; every proven/counterexample rests on recorded arguments
    from tests.test_audit_grades import assert_audit_grades

    assert_audit_grades(result, text)
    # the saved JSON is the whole result: loaded back it is equal, and renders to the same bytes
    loaded = load_result(out / "proof_audit-quick.json")
    assert isinstance(loaded, pa.ProofAuditResult)
    assert json.loads(dumps(result_to_json(loaded))) == result
    again = tmp_path / "again.pdf"
    pa.render(loaded, again)
    assert again.read_bytes() == pdf.read_bytes()
    # the whole report reads as a document: no raw keys, Python literals, non-finite numbers or JSON pointers
    from tests.test_audit_report import assert_clean_text

    assert_clean_text(pdf)


def test_margins_quick_smoke(overview_quick_run):
    tmp_path = overview_quick_run
    res = json.loads((tmp_path / "margins-quick.json").read_text())
    assert res["nominal"]["status"] == "stable"
    assert len(res["sweeps"]) >= 7 and all(s["points"] for s in res["sweeps"])
    assert res["maps"] and all(m["points"] for m in res["maps"])
    assert (tmp_path / "margins-quick.pdf").stat().st_size > 10_000


def test_method_comparison_quick_end_to_end(tmp_path, overview_quick_run):
    out = overview_quick_run
    pdf = out / "method_comparison-quick.pdf"
    text = " ".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages)
    assert "Bottom line" in text and "Verdict matrix" in text and "DOBC" in text
    result = json.loads((out / "method_comparison-quick.json").read_text())
    assert len(result["runs"]) == 12 and {v["id"] for v in result["verdicts"]} == {
        "precision", "constraint_only_proposed", "suppression"}
    for r in result["runs"]:
        m = r["metrics"]
        assert len(m["settling_s"]) == 3 and len(m["band_violation_count"]) == 3 and len(m["v_peak"]) == 3
    assert (out / "method_comparison-quick-signals").is_dir()
    # the saved JSON and signals give the result back: same JSON, byte-identical PDF
    from kkv_analysis.report.jsonio import dumps
    from kkv_analysis.report.typed import result_to_json
    from kkv_analysis.studies import load_result

    loaded = load_result(out / "method_comparison-quick.json")
    assert dumps(result_to_json(loaded)) == (out / "method_comparison-quick.json").read_text()
    assert method_comparison.render(loaded, tmp_path / "again.pdf").read_bytes() == pdf.read_bytes()
