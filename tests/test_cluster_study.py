"""The resumable dask studies' run skeleton (kkv_analysis.studies.cluster_study), on toy points in this
process (one worker: no cluster is started, so these run in well under a second each).

The studies' own resume tests (tests/test_margins_store.py, tests/test_monte_carlo_store.py,
tests/test_kill_resume.py) run the skeleton end to end; these pin its parts: the store names, the store a
failed run leaves (none when it stored nothing, the records when it stored some), the nominal point in this
process, the points read back instead of run again, and the console line that names where the work ran.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kkv_analysis.errors import ParameterError
from kkv_analysis.montecarlo.store import SampleStore, fingerprint
from kkv_analysis.studies.cluster_study import (
    ClusterStudy,
    PointStore,
    note,
    run_nominal_and_points,
    store_file,
    store_files,
)


def test_store_names_follow_the_study_file_and_the_quick_flag():
    assert store_file("studies/margins.toml", "/out") == Path("/out/margins.sqlite")
    assert store_file("margins.toml", "/out", quick=True) == Path("/out/margins-quick.sqlite")
    assert store_file("wc.toml", "o", quick=True, suffix="-mc") == Path("o/wc-quick-mc.sqlite")
    assert store_files("wc.toml", ("", "-mc")) == ["wc.sqlite", "wc-mc.sqlite", "wc-quick.sqlite", "wc-quick-mc.sqlite"]
    assert store_files("a.toml") == ["a.sqlite", "a-quick.sqlite"]


def _opener(p: Path) -> SampleStore:
    return SampleStore(p, fingerprint({"toy": 1}), study="toy.toml", required=("key",), records="points")


def _record(i: int) -> dict:
    return {"index": i, "outcome": "completed", "key": f"k{i}"}


def test_a_failed_run_removes_the_store_it_created_while_empty(tmp_path):
    path = tmp_path / "toy.sqlite"
    with pytest.raises(RuntimeError, match="boom"), ClusterStudy(output_dir=tmp_path) as session:
        session.open(path, _opener)
        assert path.exists()
        raise RuntimeError("boom")
    assert not path.exists() and not list(tmp_path.iterdir())  # nor its -wal and -shm files


def test_a_failed_run_keeps_a_store_with_records_and_a_store_it_did_not_create(tmp_path):
    path = tmp_path / "toy.sqlite"
    with pytest.raises(KeyboardInterrupt), ClusterStudy(output_dir=tmp_path) as session:
        session.open(path, _opener).write([_record(0)])
        raise KeyboardInterrupt  # an interrupt is a failure too: one stored record is kept
    with _opener(path) as store:
        assert len(store) == 1
        store.discard([0])
    with pytest.raises(RuntimeError), ClusterStudy(output_dir=tmp_path) as session:
        session.open(path, _opener)  # empty, but made by an earlier run: not this run's to delete
        raise RuntimeError("boom")
    assert path.exists()


def test_a_run_that_succeeds_keeps_even_an_empty_store(tmp_path):
    path = tmp_path / "toy.sqlite"
    with ClusterStudy(output_dir=tmp_path) as session:
        session.open(path, _opener)
    assert path.exists()


def test_without_an_output_directory_the_stores_live_in_a_temporary_one_removed_after(tmp_path):
    with ClusterStudy(output_dir=None, temp_prefix="kkv-toy-") as session:
        where = session.directory
        assert where.is_dir() and where.name.startswith("kkv-toy-") and where != Path(".")
        session.open(session.path("toy.toml"), _opener)
        assert (where / "toy.sqlite").exists()
    assert not where.exists()


def test_a_malformed_scheduler_address_is_named_before_any_store_exists(tmp_path):
    with pytest.raises(ParameterError, match="--scheduler"):
        with ClusterStudy(output_dir=tmp_path, scheduler="not an address") as session:
            session.open(tmp_path / "toy.sqlite", _opener)
    assert not list(tmp_path.iterdir())


def test_where_names_the_local_cluster_or_the_scheduler(monkeypatch):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    with ClusterStudy(output_dir=".", workers=3) as session:
        assert session.local and session.where == "LocalCluster(3 workers x 1 thread, processes)"
    with ClusterStudy(output_dir=".", workers=1, processes=False) as session:
        assert session.where == "LocalCluster(1 workers x 1 thread, threads)"
    with ClusterStudy(output_dir=".", scheduler="tcp://127.0.0.1:8786") as session:
        assert not session.local and session.where == "tcp://127.0.0.1:8786"

    class Given:
        class scheduler:
            address = "inproc://given"

    given = Given()
    with ClusterStudy(output_dir=".", client=given) as session:
        assert not session.local and session.where == "given client (inproc://given)"
        with session.client() as c:
            assert c is given  # a given client is used as it is, not closed


def test_note_reaches_a_progress_object_with_a_note_method_only():
    lines = []

    class Progress:
        def note(self, text):
            lines.append(text)

    note(Progress(), "one")
    note(None, "two")
    note(object(), "three")
    assert lines == ["one"]


def _square(job):
    return {"label": job, "value": job * job}


def _store(tmp_path, jobs):
    keys = [f"key-{j}" for j in jobs]
    return PointStore(path=tmp_path / "toy.sqlite", identity={"toy": keys}, source="toy.toml", required=("key", "point"),
                      keys=keys, encode=lambda i, k, r: {"index": i, "outcome": "completed", "key": k,
                                                         "point": json.dumps(r)},
                      decode=lambda rec: json.loads(rec["point"]))


def test_points_run_in_order_the_nominal_first_and_resume_from_the_store(tmp_path):
    jobs, labels = [1, 2, 3, 4], ["nominal", "a", "b", "c"]
    seen = []

    def counted(job):
        seen.append(job)
        return _square(job)

    calls = []
    first = run_nominal_and_points(counted, jobs, labels, workers=1, store=_store(tmp_path, jobs),
                                   progress=lambda *a: calls.append(a))
    assert first.nominal == _square(1) and first.rest == [_square(j) for j in (2, 3, 4)]
    assert first.resumed == 0 and first.nominal_s >= 0 and seen == [1, 2, 3, 4]
    # the nominal point is told before and after, each other point before and after (shifted by one)
    assert calls[:2] == [("nominal", 0, 4, 0.0, 1.0), ("nominal", 0, 4, 1.0, 1.0)]
    assert calls[2:] == [("a", 1, 4, 0.0, 1.0), ("a", 1, 4, 1.0, 1.0), ("b", 2, 4, 0.0, 1.0),
                         ("b", 2, 4, 1.0, 1.0), ("c", 3, 4, 0.0, 1.0), ("c", 3, 4, 1.0, 1.0)]
    seen.clear()
    again = run_nominal_and_points(counted, jobs, labels, workers=1, store=_store(tmp_path, jobs))
    assert again.rest == first.rest and again.resumed == 3 and seen == [1]  # only the nominal point runs again


def test_points_without_a_store_all_run_and_a_failed_nominal_point_leaves_no_store(tmp_path):
    out = run_nominal_and_points(_square, [5, 6], ["n", "x"], workers=1)
    assert out.nominal == _square(5) and out.rest == [_square(6)] and out.resumed == 0

    def fails(job):
        raise ValueError("no trim")

    with pytest.raises(ValueError, match="no trim"):
        run_nominal_and_points(fails, [1, 2], ["n", "x"], workers=1, store=_store(tmp_path, [1, 2]))
    assert not (tmp_path / "toy.sqlite").exists()


def test_a_nominal_analysis_of_its_own_is_used_for_the_first_job_only(tmp_path):
    out = run_nominal_and_points(_square, [2, 3], ["n", "x"], workers=1, nominal=lambda j: {"nominal": j})
    assert out.nominal == {"nominal": 2} and out.rest == [_square(3)]


# ------------------------------------------------------------------ the per-point jobs (studies/point_jobs.py)

def test_the_cli_progress_object_hears_once_per_finished_point():
    from kkv_analysis.studies.point_jobs import point_progress

    heard = []

    class Cli:
        def points(self, label, done, total, rate):
            heard.append((label, done, total, rate > 0))

    cb = point_progress(Cli(), 3)
    cb("a", 0, 3, 0.0, 1.0)  # before the point: nothing
    assert heard == []
    cb("a", 0, 3, 1.0, 1.0)  # after it: one line, the count of points done so far
    cb("b", 1, 3, 0.0, 1.0)
    cb("b", 1, 3, 1.0, 1.0)
    assert heard == [("a", 1, 3, True), ("b", 2, 3, True)]
    assert point_progress(None, 3) is None
    plain = lambda *a: None  # noqa: E731 -- a plain callback is handed through as it is
    assert point_progress(plain, 3) is plain


def test_a_damaged_record_is_reported_deleted_and_its_point_runs_again(tmp_path, capsys):
    import sqlite3

    from kkv_analysis.studies.point_jobs import discard_damaged

    jobs, labels = [1, 2, 3], ["n", "a", "b"]
    spec = _store(tmp_path, jobs)
    run_nominal_and_points(_square, jobs, labels, workers=1, store=spec)
    with sqlite3.connect(spec.path) as db:  # point 2's digest no longer matches its record
        db.execute("UPDATE samples SET digest = '0' WHERE idx = 2")
    with SampleStore(spec.path, fingerprint(dict(spec.identity)), required=spec.required, records="points") as store:
        assert [r["index"] for r in store.records()] == [1]
        assert [d["index"] for d in discard_damaged(store, "point")] == [2]
        assert len(store) == 1  # deleted, so that its point is written again
    assert "toy.sqlite: point 2 is damaged" in capsys.readouterr().err
    seen = []
    again = run_nominal_and_points(lambda j: seen.append(j) or _square(j), jobs, labels, workers=1, store=spec)
    assert again.rest == [_square(2), _square(3)] and again.resumed == 1 and seen == [1, 3]
    with SampleStore(spec.path, fingerprint(dict(spec.identity)), required=spec.required, records="points") as store:
        assert len(store.records()) == 2 and not store.damaged


def test_a_stored_record_of_another_key_is_not_used(tmp_path):
    from kkv_analysis.studies.point_jobs import run_stored

    jobs, labels = [1, 2], ["n", "a"]
    spec = _store(tmp_path, jobs)
    with _opener(tmp_path / "other.sqlite") as store:
        # index 1 stored under a key sorting after this run's key ("key-2"): another point's record, run again
        store.write([{"index": 1, "outcome": "completed", "key": "zzz", "point": json.dumps({"value": -1})}])
        ran = []
        out, resumed = run_stored(store, spec.keys, jobs, labels, encode=spec.encode, decode=spec.decode,
                                  run=lambda js, ls, prog, sink: [ran.extend(js) or _square(j) for j in js])
    assert out == [_square(2)] and resumed == 0 and ran == [2]

