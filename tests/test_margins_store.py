"""The margins study's resumable store: an interrupted run resumes, another configuration is refused."""

from __future__ import annotations

import sqlite3
import tomllib

import pytest

from kkv_analysis.errors import ConfigError
from kkv_analysis.report.jsonio import dumps
from kkv_analysis.report.typed import result_to_json
from kkv_analysis.studies.margins import study as study

TINY = """
[study]
kind = "margins"
title = "tiny margins study"
sigmas = [0.0]
workers = 1
refine = false
nominal_deg = [10.0, 10.0, 0.0]
[study.frequency]
min = 1e-2
max = 1e2
points = 21
quick_points = 21

[[sweeps]]
name = "pitch"
parameter = "reference.pitch_deg"
values = [0.0, 40.0]
"""


def _config(text: str = TINY):
    return study.load(tomllib.loads(text), "tiny.toml")


def _json(result) -> str:
    result = result.__class__(**{**result.__dict__, "timings": None})  # wall times are console-only
    return dumps(result_to_json(result))


@pytest.fixture(scope="module")
def fresh():
    """The tiny study without a store: the reference every stored run must equal."""
    return _json(study.run(_config(), quick=True))


def test_a_stored_run_equals_a_plain_one_and_resumes_without_work(fresh, tmp_path, monkeypatch):
    first = study.run(_config(), quick=True, output_dir=tmp_path)
    assert _json(first) == fresh
    path = study.store_path(_config(), tmp_path, quick=True)
    assert path.name == "tiny-quick.sqlite" and path.name in study.store_names(_config())
    with sqlite3.connect(path) as db:
        assert db.execute("SELECT COUNT(*) FROM samples").fetchone()[0] == 2  # the sweep's points, not the nominal
    calls = []
    real = study._analyse
    monkeypatch.setattr(study, "_analyse", lambda job: calls.append(job) or real(job))
    again = study.run(_config(), quick=True, output_dir=tmp_path)
    assert len(calls) == 1  # the nominal point only (its linear models are drawn)
    assert _json(again) == fresh


def test_an_interrupted_run_resumes_with_the_missing_points(fresh, tmp_path, monkeypatch):
    real = study._analyse
    calls = []

    def flaky(job):
        calls.append(job)
        if len(calls) == 3:  # nominal, the first sweep point, then the interrupt
            raise KeyboardInterrupt
        return real(job)

    monkeypatch.setattr(study, "_analyse", flaky)
    with pytest.raises(KeyboardInterrupt):
        study.run(_config(), quick=True, output_dir=tmp_path)
    with sqlite3.connect(study.store_path(_config(), tmp_path, quick=True)) as db:
        assert db.execute("SELECT idx FROM samples").fetchall() == [(1,)]
    calls.clear()
    monkeypatch.setattr(study, "_analyse", lambda job: calls.append(job) or real(job))
    resumed = study.run(_config(), quick=True, output_dir=tmp_path)
    assert len(calls) == 2  # the nominal point and the point not stored
    assert _json(resumed) == fresh


def test_a_store_of_another_configuration_is_refused_before_any_work(tmp_path, monkeypatch):
    study.run(_config(), quick=True, output_dir=tmp_path)
    monkeypatch.setattr(study, "_analyse", lambda job: pytest.fail("a point ran"))
    for edit in (lambda t: t.replace("points = 21\nquick_points = 21", "points = 21\nquick_points = 23"),
                 lambda t: t.replace("[0.0, 40.0]", "[0.0, 45.0]")):
        with pytest.raises(ConfigError, match="holds points of a different study configuration"):
            study.run(_config(edit(TINY)), quick=True, output_dir=tmp_path)


def test_an_interrupt_before_any_point_leaves_no_store(tmp_path, monkeypatch):
    real = study._analyse
    calls = []

    def stop(job):
        calls.append(job)
        if len(calls) == 1:  # the nominal point
            raise KeyboardInterrupt
        return real(job)

    monkeypatch.setattr(study, "_analyse", stop)
    with pytest.raises(KeyboardInterrupt):
        study.run(_config(), quick=True, output_dir=tmp_path)
    assert not study.store_path(_config(), tmp_path, quick=True).exists()
