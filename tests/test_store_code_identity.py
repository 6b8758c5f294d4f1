"""A resumable study's store is bound to the analysis code that wrote it (montecarlo.code_identity).

A record computed by an older analysis (a bound made tighter) must not be resumed as today's number: the
fingerprint carries the digest of every module that can change a record, a store written by other code is
refused with a message naming the cause, and editing a presentation-only module (a caption) keeps the stores.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import kkv_analysis
from kkv_analysis.blocks.kernel import files_digest
from kkv_analysis.errors import ConfigError
from kkv_analysis.montecarlo import code_identity, search, store
from kkv_analysis.montecarlo.search import EvaluationStore, store_fingerprint
from kkv_analysis.montecarlo.store import SampleStore, fingerprint

PACKAGE = Path(kkv_analysis.__file__).resolve().parent


def _names(package: Path) -> set[str]:
    return {p.relative_to(package).as_posix() for p in code_identity.analysis_sources(package)}


def test_sources_hold_the_analysis_and_the_record_codecs_but_not_the_presentation():
    names = _names(PACKAGE)
    for analysis in ("blocks/plant.py", "linear/robust_quadratic.py", "engine/fused.py", "studies/margins/study.py",
                     "studies/margins/result.py", "montecarlo/store.py", "report/jsonio.py", "report/typed.py"):
        assert analysis in names, analysis
    for presentation in ("studies/margins/report.py", "studies/margins/figures.py", "report/typst_doc.py",
                         "cli.py", "engine/notice.py", "studies/retune/rerun.py", "studies/figure_scales.py"):
        assert presentation not in names, presentation


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "kkv_analysis"
    shutil.copytree(PACKAGE, root, ignore=shutil.ignore_patterns("__pycache__"))
    return root


def test_an_analysis_edit_changes_the_digest_and_a_caption_edit_does_not(tmp_path):
    root = _copy(tmp_path)
    before = files_digest(code_identity.analysis_sources(root), root)
    (root / "studies" / "margins" / "report.py").write_text("# a caption changed\n", encoding="utf-8")
    assert files_digest(code_identity.analysis_sources(root), root) == before
    with (root / "linear" / "robust_quadratic.py").open("a", encoding="utf-8") as fh:
        fh.write("\n# the bound made tighter\n")
    assert files_digest(code_identity.analysis_sources(root), root) != before


@pytest.fixture
def other_code(monkeypatch):
    """Switch the process's code digest to another value (as if the sources had been edited)."""
    def switch(value: str) -> None:
        for module in (code_identity, store, search):
            monkeypatch.setattr(module, "analysis_code_digest", lambda value=value: value)
    return switch


def test_the_fingerprints_carry_the_code_digest(other_code):
    identity = {"study": "x", "seed": 1}
    other_code("a" * 64)
    a, ea = fingerprint(identity), store_fingerprint(identity)
    other_code("b" * 64)
    assert fingerprint(identity) != a and store_fingerprint(identity) != ea
    other_code("a" * 64)
    assert fingerprint(identity) == a and store_fingerprint(identity) == ea


def test_a_sample_store_written_by_other_code_is_refused_and_kept(tmp_path, other_code):
    path = tmp_path / "s.sqlite"
    other_code("a" * 64)
    with SampleStore(path, fingerprint({"seed": 1}), study="t") as s:
        s.write([{"index": 0, "outcome": "ok", "value": 1.0}])
    with SampleStore(path, fingerprint({"seed": 1}), study="t") as s:  # the same code: resumed
        assert [r["index"] for r in s.records()] == [0]
    other_code("b" * 64)
    with pytest.raises(ConfigError, match="computed by other analysis code") as err:
        SampleStore(path, fingerprint({"seed": 1}), study="t")
    assert "aaaaaaaaaaaa" in str(err.value) and "bbbbbbbbbbbb" in str(err.value)
    assert path.exists()
    # the same code but another configuration keeps the configuration message
    other_code("a" * 64)
    with pytest.raises(ConfigError, match="different study configuration"):
        SampleStore(path, fingerprint({"seed": 2}), study="t")


def test_an_evaluation_store_written_by_other_code_is_refused(tmp_path, other_code):
    path = tmp_path / "e.sqlite"
    other_code("a" * 64)
    EvaluationStore(path, store_fingerprint({"seed": 1})).close()
    EvaluationStore(path, store_fingerprint({"seed": 1})).close()
    other_code("b" * 64)
    with pytest.raises(ConfigError, match="computed by other analysis code"):
        EvaluationStore(path, store_fingerprint({"seed": 1}))
    other_code("a" * 64)
    with pytest.raises(ConfigError, match="different configuration"):
        EvaluationStore(path, store_fingerprint({"seed": 2}))
