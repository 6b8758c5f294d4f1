"""Issue 26's catalogue (friend of tests/test_bad_input_catalogue.py): input lost, names, machines, links.

Every CLI case is rejected with exit 2 before any work (each study's ``run`` replaced by one that fails the
test), names the key or path and the value, leaves no traceback and writes nothing; the files the case set
up are unchanged. Classes of the issue: 2 (the run's own inputs never written over), 4 (names checked in
bytes before any work; write errors after the work named, the previous outputs kept), 5 (``local_host`` and
``--scheduler`` the machine cannot honour), 7 (control characters in names and titles), 8 (settings that
must agree), 9 (links and planted records in the output folder).
"""

from __future__ import annotations

import errno
import json
import shutil
import types
from pathlib import Path

import pytest

from kkv_analysis.cli import main
from kkv_analysis.errors import OutputError, ReportError
from kkv_analysis.studies.protocol import StudyHooks
from kkv_analysis.studies.runner import run_study
from tests.test_bad_input_catalogue import _mc_file, _paper_file, hang_guard, no_study_runs, toml_doc  # noqa: F401

REPO = Path(__file__).resolve().parents[1]


def _snapshot(root: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() and not p.is_fifo() else None)
            for p in sorted(root.rglob("*"))}


def _reject(tmp_path: Path, capsys, argv: list[str], needles: list[str]) -> str:
    before = _snapshot(tmp_path)
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("kkv: error: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    assert _snapshot(tmp_path) == before  # nothing written, nothing replaced, nothing moved
    return err


STUDY_FILE_CASES = [
    # class 7: control characters in names and titles break the figures after all runs
    pytest.param(_paper_file(conditions=[{"name": "C1\u0000"}]), ["conditions[0].name", "U+0000"], id="NUL in a name"),
    pytest.param(_paper_file(study={"title": "T\u001b[31m"}), ["study.title", "U+001B"], id="ESC in a title"),
    pytest.param(_paper_file(conditions=[{"name": "C1\nC2"}]), ["conditions[0].name", "U+000A"],
                 id="line feed in a name"),
    pytest.param(_paper_file(conditions=[{"name": "C1", "description": "a\u0007b"}]),
                 ["conditions[0].description", "U+0007"], id="BEL in a description"),
    pytest.param(_paper_file(conditions=[{"name": "C1\u0085"}]), ["U+0085"], id="C1 control in a name"),
    pytest.param({"study": {"kind": "margins", "title": "M\u007f"}}, ["study.title", "U+007F"], id="DEL, margins"),
    # class 4: a name's file name beyond the file system's limit, in bytes (128 x 'é' = 256 bytes)
    pytest.param(_paper_file(conditions=[{"name": "é" * 119}]), ["run name", "256 bytes", "limit of 255"],
                 id="run name of 238 bytes"),
    # class 8: settings that must agree
    pytest.param(_paper_file(base={"t_final": 2.0, "solver": {"method": "RK4", "fixed_step": 2.5}}),
                 ["solver.fixed_step", "t_final = 2", "2.5"], id="RK4 fixed_step > horizon"),
    pytest.param(_paper_file(base={"t_final": 2.0, "solver": {"method": "RK4", "fixed_step": 0.01, "max_steps": 199}}),
                 ["solver.max_steps", "200 steps", "199"], id="RK4 step budget short of the horizon"),
    pytest.param(_paper_file(base={"t_final": 2.0}, study={"transient_s": 2.01, "quick_t_final": 3.0}),
                 ["study.transient_s", "t_final = 2", "2.01 s"], id="transient_s just beyond the horizon"),
    pytest.param(_paper_file(base={"t_final": 4.0}, study={"transient_s": 3.0}),
                 ["study.transient_s", "--quick horizon", "= 2 s", "3 s"], id="transient_s beyond the quick horizon"),
    pytest.param(_paper_file(base={"t_final": 4.0, "solver": {"method": "RK4", "fixed_step": 3.0}},
                             study={"transient_s": 0.5}),
                 ["--quick", "study.quick_t_final = 2", "solver.fixed_step"], id="RK4 step beyond the quick horizon"),
    pytest.param(_paper_file(base={"t_final": 2.0, "solver": {"method": "LSODA"}}, study={"engine": "compiled"}),
                 ["study.engine = 'compiled'", "solver.method", "'LSODA'"], id="compiled engine, scipy solver"),
    pytest.param({"study": {"kind": "method_comparison", "transient_s": 5.0}, "base": {"t_final": 3.0},
                  "scenarios": [{"name": "a"}], "methods": [{"name": "m"}]},
                 ["study.transient_s", "'a / m'"], id="comparison transient_s beyond the horizon"),
]


@pytest.mark.parametrize("mapping, needles", STUDY_FILE_CASES)
def test_bad_study_file(mapping, needles, tmp_path, capsys, hang_guard, no_study_runs):
    study = tmp_path / "case.toml"
    study.write_text(toml_doc(mapping), encoding="utf-8")
    _reject(tmp_path, capsys, ["run", str(study), "--quick", "--output", str(tmp_path / "out")], needles + ["case.toml"])


def _mc(tmp_path: Path, **study) -> Path:
    path = tmp_path / "mc.toml"
    path.write_text(toml_doc(_mc_file(study=study)))
    return path


@pytest.mark.parametrize("host, needles", [
    ("nosuchhost.invalid", ["study.local_host = 'nosuchhost.invalid'", "does not resolve"]),
    ("192.0.2.1", ["study.local_host = '192.0.2.1'", "not an address of this machine"]),  # TEST-NET-1, RFC 5737
    ("not a host", ["study.local_host", "'not a host'"]),
])
def test_local_host_the_machine_cannot_listen_on(host, needles, tmp_path, capsys, hang_guard, no_study_runs):
    _reject(tmp_path, capsys, ["run", str(_mc(tmp_path, local_host=host)), "--quick", "--output",
                               str(tmp_path / "out")], needles)


def test_transient_at_the_horizon_is_accepted():
    from kkv_analysis.studies.paper_reproduction import study as paper_reproduction

    # just inside: at the horizon one sample (t = t_final, on the output grid) is after the transient
    paper_reproduction.load(_paper_file(base={"t_final": 2.0}, study={"transient_s": 2.0}), "case.toml")


def test_local_host_of_this_machine_is_accepted():
    from kkv_analysis.montecarlo.runner import check_local_host

    for host in ("127.0.0.1", "localhost", "0.0.0.0"):
        assert check_local_host(host) == host


@pytest.mark.parametrize("study, address", [("monte_carlo.toml", "bogus"), ("margins.toml", "bogus"),
                                            ("worst_case.toml", "tcp://host:port"), ("overview.toml", "bogus")])
def test_malformed_scheduler_before_any_work(study, address, tmp_path, capsys, hang_guard, no_study_runs):
    for f in REPO.joinpath("studies").glob("*.toml"):
        shutil.copy(f, tmp_path / f.name)
    _reject(tmp_path, capsys, ["run", str(tmp_path / study), "--quick", "--output", str(tmp_path / "out"),
                               "--scheduler", address], ["--scheduler", repr(address)])


def test_malformed_scheduler_in_the_environment_before_any_work(tmp_path, capsys, monkeypatch, hang_guard,
                                                                  no_study_runs):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "bogus")
    shutil.copy(REPO / "studies" / "margins.toml", tmp_path / "margins.toml")
    _reject(tmp_path, capsys, ["run", str(tmp_path / "margins.toml"), "--quick", "--output", str(tmp_path / "out")],
            ["DASK_SCHEDULER_ADDRESS", "'bogus'"])


# --------------------------------------------------------------------------- class 2: the run's inputs


def test_study_named_like_its_result_run_into_its_own_folder(tmp_path, capsys, hang_guard, no_study_runs):
    study = tmp_path / "case.json"  # TOML content under the name of the run's JSON
    study.write_text(toml_doc(_paper_file()))
    _reject(tmp_path, capsys, ["run", str(study), "--output", str(tmp_path)], ["case.json", "a file it reads"])
    store = tmp_path / "mc.sqlite"  # a Monte Carlo study named like its own sample store
    store.write_text(toml_doc(_mc_file()))
    _reject(tmp_path, capsys, ["run", str(store), "--quick", "--output", str(tmp_path)], ["mc.sqlite", "a file it reads"])


def test_a_file_the_study_refers_to_is_never_written_over(tmp_path, capsys, hang_guard, no_study_runs):
    # the proof audit reads its trajectory study; here that file is named like the audit's own result
    shutil.copy(REPO / "studies" / "paper_reproduction.toml", tmp_path / "audit-quick.json")
    (tmp_path / "audit.toml").write_text('[study]\nkind = "proof_audit"\ntrajectories = "audit-quick.json"\n')
    _reject(tmp_path, capsys, ["run", str(tmp_path / "audit.toml"), "--quick", "--output", str(tmp_path)],
            ["audit-quick.json", "a file it reads"])


def test_overview_whose_studies_write_the_same_names(tmp_path, capsys, hang_guard, no_study_runs):
    for f in REPO.joinpath("studies").glob("*.toml"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "x").mkdir()
    shutil.copy(REPO / "studies" / "margins.toml", tmp_path / "x" / "paper_reproduction.toml")
    text = (tmp_path / "overview.toml").read_text().replace('margins = "margins.toml"',
                                                           'margins = "x/paper_reproduction.toml"')
    assert "x/paper_reproduction.toml" in text
    (tmp_path / "overview.toml").write_text(text)
    _reject(tmp_path, capsys, ["run", str(tmp_path / "overview.toml"), "--quick", "--output", str(tmp_path / "o")],
            ["studies.margins", "'paper_reproduction.pdf'", "studies.paper_reproduction"])


# --------------------------------------------------------------------------- class 4: names and write errors


def test_study_file_name_beyond_the_limit_before_any_work(tmp_path, capsys, hang_guard, no_study_runs):
    study = tmp_path / ("s" * 230 + ".toml")  # 234 bytes: fits, but '.<stem>-quick.manifest.json.<8>.tmp' does not
    study.write_text(toml_doc(_paper_file()))
    _reject(tmp_path, capsys, ["run", str(study), "--quick", "--output", str(tmp_path / "out")],
            ["bytes", "limit of 255", "rename it"])


def _toy_module(calls: list):
    """A study module of the protocol whose render and tables write small files (no simulation)."""
    mod = types.ModuleType("toy_study")

    def run(config, *, quick=False, progress=None):
        calls.append("run")
        return {"value": config, "runs": []}

    def render(result, path):
        Path(path).write_bytes(b"%PDF toy " + str(result["value"]).encode())

    mod.load, mod.run, mod.render = (lambda m, s, r=b"": m), run, render
    mod.HOOKS = StudyHooks()
    return mod


def test_full_disk_after_the_work_is_named_and_keeps_the_previous_outputs(tmp_path, monkeypatch):
    calls: list = []
    mod = _toy_module(calls)
    out = tmp_path / "out"
    run_study(mod, 1, tmp_path / "toy.toml", out, quick=False)
    before = _snapshot(out)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / ".toy.staging" / "toy.json"))

    import kkv_analysis.report.jsonio as jsonio
    import kkv_analysis.report.outputs as outputs

    for target, name in ((jsonio, "atomic_write_text"), (outputs, "atomic_write_text")):  # the JSON, the manifest
        with monkeypatch.context() as m:
            m.setattr(target, name, full)
            with pytest.raises(ReportError) as exc:
                run_study(mod, 2, tmp_path / "toy.toml", out, quick=False)
        assert "No space left on device" in str(exc.value) and "are kept as they were" in str(exc.value)
        assert _snapshot(out) == before  # the previous run's set, byte for byte; no staging folder left


def test_a_failed_move_after_the_commit_record_is_finished_by_the_next_run(tmp_path, monkeypatch):
    calls: list = []
    mod = _toy_module(calls)
    out = tmp_path / "out"
    run_study(mod, 1, tmp_path / "toy.toml", out, quick=False)
    import kkv_analysis.report.outputs as outputs

    real = outputs.os.replace
    moved = [0]

    def replace(src, dst):
        if ".staging" in str(src) and not str(src).endswith(".tmp"):  # a move of the set, not an atomic write
            moved[0] += 1
            if moved[0] == 2:  # the first file moved, then the disk fails
                raise OSError(errno.EIO, "Input/output error")
        return real(src, dst)

    with monkeypatch.context() as m:
        m.setattr(outputs.os, "replace", replace)
        with pytest.raises(ReportError, match="complete in .*finishes the move first"):
            run_study(mod, 2, tmp_path / "toy.toml", out, quick=False)
    assert (out / ".toy.staging" / "COMMIT").is_file()  # kept, not abandoned
    outputs.OutputSet(out, "toy").prepare()  # the next run rolls the set forward
    assert (out / "toy.json").read_text().find('"value": 2') >= 0 and (out / "toy.pdf").read_bytes().endswith(b"2")


# --------------------------------------------------------------------------- class 9: links and planted records


@pytest.mark.parametrize("suffix", ["", "-wal", "-shm"])
def test_store_link_out_of_the_folder_is_refused(suffix, tmp_path, capsys, hang_guard, no_study_runs):
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "elsewhere.sqlite"
    outside.write_bytes(b"someone else's file")
    (out / f"mc-quick.sqlite{suffix}").symlink_to(outside)
    _reject(tmp_path, capsys, ["run", str(_mc(tmp_path)), "--quick", "--output", str(out)],
            [f"mc-quick.sqlite{suffix} is a symbolic link", "outside the output folder"])
    assert outside.read_bytes() == b"someone else's file"


def test_store_link_inside_the_folder_is_followed(tmp_path):
    from kkv_analysis.report.outputs import OutputSet

    out = tmp_path / "out"
    out.mkdir()
    (out / "real.sqlite").write_bytes(b"")
    (out / "mc.sqlite").symlink_to(out / "real.sqlite")
    OutputSet(out, "mc", kept=["mc.sqlite"]).prepare()  # just inside: a link within the folder is the user's


@pytest.mark.parametrize("names", [["../evil.json"], ["/tmp/evil.json"], [".."], ["case.json", "other.json"],
                                   ["sub/case.json"], "case.json", [1]])
def test_planted_commit_record_is_refused(names, tmp_path, capsys, hang_guard, no_study_runs):
    study = tmp_path / "case.toml"
    study.write_text(toml_doc(_paper_file()))
    staging = tmp_path / "out" / ".case-quick.staging"
    staging.mkdir(parents=True)
    (staging / "COMMIT").write_text(json.dumps({"names": names}))
    (staging / "case.json").write_text("planted")
    _reject(tmp_path, capsys, ["run", str(study), "--quick", "--output", str(tmp_path / "out")],
            ["COMMIT is not a commit record this program writes", "nothing was moved"])


def test_staging_folder_that_is_a_link_is_refused(tmp_path, capsys, hang_guard, no_study_runs):
    study = tmp_path / "case.toml"
    study.write_text(toml_doc(_paper_file()))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "COMMIT").write_text(json.dumps({"names": ["case-quick.json"]}))
    (elsewhere / "case-quick.json").write_text("x")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / ".case-quick.staging").symlink_to(elsewhere)
    _reject(tmp_path, capsys, ["run", str(study), "--quick", "--output", str(tmp_path / "out")],
            [".case-quick.staging is a symbolic link"])


def test_file_name_limit_just_inside_and_just_outside():
    from kkv_analysis.errors import ParameterError
    from kkv_analysis.limits import NAME_MAX_BYTES, check_file_name, longest_file_name

    # the temporary '.<name>.XXXXXXXX.tmp' adds 14 bytes: a name of 241 bytes is the longest that fits in 255
    assert len(longest_file_name("a").encode()) == 1 + 14 and NAME_MAX_BYTES == 255
    check_file_name("a" * 241, "x")
    with pytest.raises(ParameterError, match="256 bytes"):
        check_file_name("a" * 242, "x")
    check_file_name("é" * 120 + "a", "x")  # 241 bytes in 121 characters: bytes count, not characters
    with pytest.raises(ParameterError, match="256 bytes"):
        check_file_name("é" * 121, "x")


def test_catalogue_of_issue_26_size():
    # every class has cases here or in its own test file (classes 1, 3, 6, 10: test_run_clock.py,
    # test_store_faults.py, test_hostile_results.py, test_kill_resume.py)
    assert len(STUDY_FILE_CASES) >= 14


# --------------------------------------------------------------------------- class 10: what the CLI says it wrote


def test_stores_written_are_listed_and_stores_left_alone_are_not(tmp_path):
    mod = types.ModuleType("toy_store_study")

    def run(config, *, quick=False, progress=None, output_dir=None):
        if config == "write":  # a resumable study commits its records into its store in the output folder
            with open(Path(output_dir) / "toy.sqlite", "ab") as f:
                f.write(b"record\n")
        return {"runs": []}

    mod.load, mod.run = (lambda m, s, r=b"": m), run
    mod.render = lambda result, path: Path(path).write_bytes(b"%PDF toy")
    mod.HOOKS = StudyHooks(run_takes_output_dir=True, store_names=lambda config: ["toy.sqlite", "toy-quick.sqlite"])
    out = tmp_path / "out"
    out.mkdir()
    (out / "toy-quick.sqlite").write_bytes(b"an earlier --quick run's store")
    _, written = run_study(mod, "write", tmp_path / "toy.toml", out, quick=False)
    names = sorted(p.name for p in written)
    assert "toy.sqlite" in names and "toy-quick.sqlite" not in names  # just inside / just outside: changed or not
    _, again = run_study(mod, "read only", tmp_path / "toy.toml", out, quick=False)
    assert "toy.sqlite" not in {p.name for p in again}  # a run that wrote nothing into its store does not list it


def test_overview_checks_each_studys_local_host_before_any_study_runs(tmp_path, capsys, hang_guard, no_study_runs):
    import kkv_analysis.studies.overview.study as overview

    for f in REPO.joinpath("studies").glob("*.toml"):
        shutil.copy(f, tmp_path / f.name)
    mc = tmp_path / "monte_carlo.toml"  # the last study the overview runs: its host is checked before the first
    mc.write_text(mc.read_text().replace("[study]\n", '[study]\nlocal_host = "192.0.2.1"\n', 1))
    import tomllib

    config = overview.load(tomllib.loads((tmp_path / "overview.toml").read_text()), "overview.toml",
                           directory=tmp_path)
    from kkv_analysis.errors import ParameterError

    with pytest.raises(ParameterError, match="study.local_host = '192.0.2.1'"):  # the real run; the studies' fail
        overview.run.__wrapped__(config, quick=True, output_dir=tmp_path / "o")
    assert not (tmp_path / "o").exists()
