"""A study's outputs: the location checked before any work, the set replaced as a unit, no temporaries left."""

from __future__ import annotations

import hashlib
import json
import os

import pytest

from kkv_analysis.cli import main
from kkv_analysis.errors import OutputError
from kkv_analysis.report import outputs as outputs_mod
from kkv_analysis.report.outputs import OutputSet

STEM = "study"


def _stage(out, tag: str, signals=("a", "b")) -> OutputSet:
    """An output set with a PDF, a JSON and a signals folder whose contents say which run wrote them."""
    s = OutputSet(out, STEM, files=[f"{STEM}.pdf", f"{STEM}.json"], folders=[f"{STEM}-signals"])
    s.prepare()
    s.path(f"{STEM}.pdf").write_text(f"pdf of {tag}")
    s.path(f"{STEM}.json").write_text(f"json of {tag}")
    sig = s.path(f"{STEM}-signals")
    sig.mkdir()
    for name in signals:
        (sig / f"{name}.csv").write_text(f"{name} of {tag}")
    return s


def _contents(out) -> dict[str, str]:
    return {str(p.relative_to(out)): p.read_text() for p in sorted(out.rglob("*")) if p.is_file()}


def test_set_is_replaced_whole_with_a_manifest_and_no_hidden_files(tmp_path):
    out = tmp_path / "out"
    _stage(out, "old", signals=("a", "b", "stale")).commit()
    _stage(out, "new").commit()
    got = _contents(out)
    assert got.pop(f"{STEM}.manifest.json")
    assert got == {f"{STEM}-signals/a.csv": "a of new", f"{STEM}-signals/b.csv": "b of new",
                   f"{STEM}.json": "json of new", f"{STEM}.pdf": "pdf of new"}  # the old run's stale CSV is gone
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
    manifest = json.loads((out / f"{STEM}.manifest.json").read_text())
    assert manifest["files"][f"{STEM}.pdf"] == hashlib.sha256(b"pdf of new").hexdigest()
    assert manifest["files"][f"{STEM}.json"] == hashlib.sha256(b"json of new").hexdigest()


def test_crash_between_two_replacements_is_rolled_forward(tmp_path, monkeypatch):
    # the process dies after the PDF was moved and before the JSON: before the fix the directory then held the
    # new PDF beside the old JSON; now the next run of the study completes the new set first
    out = tmp_path / "out"
    _stage(out, "old").commit()
    new = _stage(out, "new")
    real = os.replace
    moves = []

    def dying_replace(src, dst):
        if len(moves) == 2:  # the signals folder and ... -- the third move does not happen
            raise KeyboardInterrupt  # stands for SIGKILL: nothing after it runs
        moves.append(dst)
        real(src, dst)

    monkeypatch.setattr(outputs_mod.os, "replace", dying_replace)
    with pytest.raises(KeyboardInterrupt):
        new.commit()
    monkeypatch.setattr(outputs_mod.os, "replace", real)
    half = _contents(out)
    assert any("new" in v for v in half.values()) and any("old" in v for v in half.values())  # mixed on disk now
    OutputSet(out, STEM).prepare()  # the next run's first step
    got = _contents(out)
    assert {k: v for k, v in got.items() if not k.endswith("manifest.json")} == {
        f"{STEM}-signals/a.csv": "a of new", f"{STEM}-signals/b.csv": "b of new",
        f"{STEM}.json": "json of new", f"{STEM}.pdf": "pdf of new"}
    manifest = json.loads(got[f"{STEM}.manifest.json"])
    assert manifest["files"][f"{STEM}.json"] == hashlib.sha256(b"json of new").hexdigest()


def test_stale_temporaries_of_the_sets_files_are_removed(tmp_path):
    # a full-size temporary left by an atomic write killed in the output directory itself (the old layout)
    out = tmp_path / "out"
    _stage(out, "old").commit()
    stale = out / f".{STEM}.pdf.abc123.tmp"
    stale.write_bytes(b"\0" * 100_000)
    other = out / ".someone-else.pdf.abc123.tmp"
    other.write_bytes(b"x")
    OutputSet(out, STEM, files=[f"{STEM}.pdf", f"{STEM}.json"]).prepare()
    assert not stale.exists() and other.exists()  # only the set's own temporaries


def test_crash_before_the_commit_leaves_the_old_set_and_no_temporaries(tmp_path):
    out = tmp_path / "out"
    _stage(out, "old").commit()
    before = _contents(out)
    s = _stage(out, "new")
    (s.staging / ".study.pdf.x1y2.tmp").write_bytes(b"\0" * 100_000)  # a full-size temporary of a killed write
    # the process dies here (no commit); the next run removes the staging folder and its temporaries
    OutputSet(out, STEM).prepare()
    OutputSet(out, STEM).abandon()
    assert _contents(out) == before
    assert sorted(p.name for p in out.iterdir()) == [f"{STEM}-signals", f"{STEM}.json", f"{STEM}.manifest.json",
                                                     f"{STEM}.pdf"]


# --------------------------------------------------------------------------- the location, before any work


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if the study starts computing (the checks must come first)."""
    from kkv_analysis.studies.paper_reproduction import study as paper_reproduction

    def forbidden(*a, **k):
        raise AssertionError("the study ran before its output location was checked")

    monkeypatch.setattr(paper_reproduction, "run", forbidden)


def _bad_location_cases(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    clash = tmp_path / "clash"
    clash.mkdir()
    (clash / "paper_reproduction-quick-signals").write_text("a file where the signals folder goes")
    dir_clash = tmp_path / "dir_clash"
    (dir_clash / "paper_reproduction-quick.pdf").mkdir(parents=True)
    return {
        "output is a file": (a_file, "is a file, not a directory"),
        "parent is a file": (a_file / "sub", "cannot be created"),
        "file named like the signals folder": (clash, "is a file, but the study writes a folder of that name"),
        "folder named like the PDF": (dir_clash, "is a directory, but the study writes a file of that name"),
        "unwritable (/sys)": (tmp_path.root + "sys/kkv-test-output", "cannot be created"),
        "impossible (NUL byte)": (str(tmp_path / "a\0b"), "cannot be created"),
        "impossible (name too long)": (tmp_path / ("x" * 300), "cannot be created"),
    }


@pytest.mark.parametrize("case", ["output is a file", "parent is a file", "file named like the signals folder",
                                  "folder named like the PDF", "unwritable (/sys)", "impossible (NUL byte)",
                                  "impossible (name too long)"])
def test_bad_output_location_is_exit_2_before_any_work(tmp_path, capsys, repo, no_work, case):
    out, needle = _bad_location_cases(tmp_path)[case]
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    rc = main(["run", str(repo / "studies" / "paper_reproduction.toml"), "--quick", "--output", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert needle in err and "Traceback" not in err
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before  # nothing written


def test_output_error_names_the_path():
    with pytest.raises(OutputError) as exc:
        OutputSet("/sys/kkv-test-output", STEM).prepare()
    assert "/sys/kkv-test-output" in str(exc.value)
