"""The paper study end to end through the CLI (--quick), and its report."""

from __future__ import annotations

import json
from pathlib import Path

import pypdf
import pytest

from kkv_analysis.cli import main

STUDY = "studies/paper_reproduction.toml"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One ``kkv run --quick`` of the paper study: its folder (no test writes into it) and its stderr."""
    import contextlib
    import io

    repo = Path(__file__).resolve().parents[1]
    out = tmp_path_factory.mktemp("run0")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["run", str(repo / STUDY), "--quick", "--output", str(out)]) == 0
    return out, err.getvalue()


@pytest.fixture(scope="module")
def quick_reports(quick_run, tmp_path_factory):
    """The quick run's folder, and a second run into another folder (for determinism; ``-m slow`` only: the
    default run compares every file of a second paper quick run in tests/test_repository_studies.py)."""
    repo = Path(__file__).resolve().parents[1]
    out = tmp_path_factory.mktemp("run1")
    assert main(["run", str(repo / STUDY), "--quick", "--output", str(out)]) == 0
    return [quick_run[0], out]


def test_cli_writes_pdf_json_and_signals(quick_run):
    out = quick_run[0]
    assert (out / "paper_reproduction-quick.pdf").stat().st_size > 10_000
    data = json.loads((out / "paper_reproduction-quick.json").read_text())
    assert data["study"]["quick"] is True
    names = [r["name"] for r in data["runs"]]
    assert len(names) == 6 and names[0] == "C1 nominal"
    for r in data["runs"]:
        assert r["outcome"]
        assert r["group"] in ("condition", "variant")
        assert len(r["metrics"]["max_error_deg"]) == 3
    conds = [r for r in data["runs"] if r["group"] == "condition"]
    assert all(r["success"] for r in conds)
    v1 = next(r for r in data["runs"] if r["name"].startswith("V1"))
    assert v1["diagnosis"]["code"] == "actuator_not_invertible"
    assert {v["id"] for v in data["verdicts"]} >= {"constraint", "error_2deg", "disturbance", "tracking", "as_printed"}
    csvs = sorted((out / "paper_reproduction-quick-signals").glob("*.csv"))
    assert len(csvs) == 6
    header = csvs[0].read_text().splitlines()[0].split(",")
    # the names SimulationResult.signal takes, each with its unit (issue 33)
    assert header[:4] == ["t [s]", "xi_deg[0] [deg]", "xi_deg[1] [deg]", "xi_deg[2] [deg]"]


def test_report_text_and_pages(quick_run):
    reader = pypdf.PdfReader(quick_run[0] / "paper_reproduction-quick.pdf")
    text = "\n".join(p.extract_text() for p in reader.pages)
    flat = " ".join(text.split())
    for needle in (
        "Reproduction of the simulation study",
        "Verdict on the claims",
        "Reconstructions and deviations from the paper",
        "Provenance",
        "config sha256",
        "C3 strong disturbance",
        "asked for an acceleration the actuator map cannot produce",  # V1's diagnosis, in words (issue 27)
        "cf. Fig. 2",
        "cf. Fig. 7",
    ):
        assert needle in flat, needle
    # summary, verdict, metrics, 7 figures, variants, configuration, reconstructions, provenance
    assert len(reader.pages) >= 10


@pytest.mark.slow
def test_report_is_byte_deterministic(quick_reports):
    a, b = quick_reports
    assert (a / "paper_reproduction-quick.pdf").read_bytes() == (b / "paper_reproduction-quick.pdf").read_bytes()
    assert (a / "paper_reproduction-quick.json").read_bytes() == (b / "paper_reproduction-quick.json").read_bytes()


def test_result_loads_back_typed_and_renders_to_the_same_bytes(quick_run, tmp_path):
    from kkv_analysis.report.jsonio import dumps
    from kkv_analysis.report.typed import result_to_json
    from kkv_analysis.studies import load_result
    from kkv_analysis.studies.paper_reproduction.study import PaperResult

    src = quick_run[0] / "paper_reproduction-quick.json"
    result = load_result(src)
    assert isinstance(result, PaperResult) and result.study.quick is True
    assert dumps(result_to_json(result)) == src.read_text()  # nothing lost or changed on the way back
    assert set(result.signals) == {r.name for r in result.runs}
    assert main(["render", str(src), "--pdf", str(tmp_path / "again.pdf")]) == 0
    assert (tmp_path / "again.pdf").read_bytes() == (quick_run[0] / "paper_reproduction-quick.pdf").read_bytes()
    # the CLI's last lines list every file written by the run
    out, err = quick_run
    err = err.splitlines()
    listed = [line.strip() for line in err[err.index(next(x for x in err if x.startswith("kkv: finished"))) + 1:]]
    assert sorted(listed) == sorted(p.name for p in out.iterdir())


def test_render_of_a_file_that_is_not_a_result_is_a_clear_error(tmp_path, capsys):
    # a result file is input: one that cannot be read back is bad input, exit 2 (issue 26, class 6)
    bad = tmp_path / "x.json"
    bad.write_text('{"a": 1}')
    assert main(["render", str(bad)]) == 2
    assert "is not a kkv-analysis study result (no 'kind' key)" in capsys.readouterr().err
    bad.write_text('{"kind": "paper_reproduction", "schema_version": 99}')
    assert main(["render", str(bad)]) == 2
    # the paper result's schema is version 2 (its verdicts weigh every run since issue 27)
    assert "schema version 2; got 99" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "none.json")]) == 2
    assert "result file not found" in capsys.readouterr().err


def test_cli_bad_input(tmp_path, capsys, repo):
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "study file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    text = (repo / STUDY).read_text().replace("natural_frequency = 3.0", "natural_frequency = -3.0")
    bad.write_text(text)
    assert main(["run", str(bad), "--quick", "--output", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: base.reference.natural_frequency must be finite and > 0 [rad/s]; got -3.0" in err
    assert not (tmp_path / "out").exists()  # nothing half-written


def test_cli_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "run" in out
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    assert "--quick" in out and "--output" in out


def test_console_script_declared_and_installed(repo):
    """The ``kkv`` entry point, from pyproject.toml and from the installed metadata (not from PATH)."""
    import importlib.metadata
    import tomllib

    from kkv_analysis import cli

    declared = tomllib.loads((repo / "pyproject.toml").read_text())["project"]["scripts"]
    assert declared == {"kkv": "kkv_analysis.cli:main"}
    (ep,) = [e for e in importlib.metadata.entry_points(group="console_scripts") if e.name == "kkv"]
    assert ep.value == "kkv_analysis.cli:main"
    assert ep.load() is cli.main


def test_count_progress_prints_once_per_decile_and_names_the_last_point():
    import io

    from kkv_analysis.cli import _Progress

    buf = io.StringIO()
    progress = _Progress(buf)  # a StringIO is no terminal: one line per decile
    for k in range(1, 21):
        progress.points(f"pitch = {k}", k, 20, 2.0)
    lines = buf.getvalue().splitlines()
    assert len(lines) == 11 and lines[-1] == "[100 %] points 20/20, 2.00/s, last: pitch = 20"
    assert lines[0].startswith("[  5 %] points 1/20")
