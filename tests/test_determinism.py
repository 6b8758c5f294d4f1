"""Every quick study, and the overview built on them, gives the same bytes run to run.

The overview's quick run writes the five quick studies' files into one folder; each study is then run
again on its own into a second folder, and every file must be byte-identical (PDF, JSON, CSV tables and
signals). The overview is then built again from the second folder and must equal the first too. Nothing
of a run's timing or location may reach a report or its JSON.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kkv_analysis.cli import main

REPO = Path(__file__).resolve().parents[1]
STUDIES = ("paper_reproduction", "method_comparison", "proof_audit", "margins", "monte_carlo")


def _files(folder: Path) -> dict[str, bytes]:
    """Every file a run leaves, by path relative to ``folder`` (the sample stores and manifests excluded:
    a store is a resumable cache and a manifest names the run's files by digest, which the outputs
    already compare)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.name.endswith((".sqlite", ".sqlite-wal", ".sqlite-shm", ".manifest.json"))}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, overview_quick_run):
    first = overview_quick_run  # the session's overview run (conftest.py): no test writes into it
    second = tmp_path_factory.mktemp("second")
    for name in STUDIES:
        assert main(["run", str(REPO / "studies" / f"{name}.toml"), "--quick", "--output", str(second)]) in (0, 1)
    assert main(["run", str(REPO / "studies" / "overview.toml"), "--quick", "--output", str(second)]) == 0
    return first, second


@pytest.mark.parametrize("name", [*STUDIES, "overview"])
def test_quick_study_files_are_byte_identical_run_to_run(runs, name):
    first, second = runs
    a = {k: v for k, v in _files(first).items() if k.startswith(f"{name}-quick")}
    b = {k: v for k, v in _files(second).items() if k.startswith(f"{name}-quick")}
    assert a and set(a) == set(b)
    assert {f"{name}-quick.pdf", f"{name}-quick.json"} <= set(a)
    differ = sorted(k for k in a if a[k] != b[k])
    assert not differ, differ


def test_overview_json_lists_every_claim_with_evidence(runs):
    from kkv_analysis.studies.claims import CLAIMS

    data = json.loads((runs[0] / "overview-quick.json").read_text())
    assert [c["id"] for c in data["claims"]] == [c.id for c in CLAIMS]
    for c in data["claims"]:
        assert c["claim"] and c["source"] and c["verdict"] and c["evidence"], c["id"]
    # every study answered at least one claim
    studies = {e["study"] for c in data["claims"] for e in c["evidence"]}
    assert set(STUDIES) <= studies
