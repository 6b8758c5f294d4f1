"""Monte Carlo samples as a DataFrame, from a store opened read-only."""

from __future__ import annotations

import hashlib
import math

import pytest

from kkv_analysis.errors import ConfigError
from kkv_analysis.montecarlo.frame import open_samples, read_samples, samples_frame
from kkv_analysis.montecarlo.store import SampleStore
from kkv_analysis.montecarlo.task import METRIC_COLUMNS, RECORD_KEYS


def _record(i, outcome="completed", margins=None):
    rec = {k: float(i) + 0.5 for k in METRIC_COLUMNS}
    rec["diagnosis_time_s"] = None
    rec.update(index=i, outcome=outcome, message="" if outcome == "completed" else "band_left at t = 1 s",
               wall_s=0.01, params={"plant.inertia_scale": [1.0 + i, 1.0, 1.0], "actuator.a": 0.5 * i},
               margins=margins)
    assert set(rec) == set(RECORD_KEYS)
    return rec


@pytest.fixture
def store_file(tmp_path):
    path = tmp_path / "mc.sqlite"
    with SampleStore(path, "fp", study="t.toml", required=RECORD_KEYS) as store:
        store.write([_record(3, "band_left"), _record(0, margins={"gain_margin_db": "inf", "disk_alpha": 0.2}),
                     _record(1)])
    return path


def test_frame_has_one_row_per_sample_with_parameters_and_margins_flattened(store_file):
    df = read_samples(store_file)
    assert list(df.index) == [0, 1, 3]
    assert df.loc[3, "outcome"] == "band_left" and df.loc[3, "message"].startswith("band_left")
    assert df.loc[1, "param.plant.inertia_scale[0]"] == 2.0 and df.loc[3, "param.actuator.a"] == 1.5
    assert df.loc[0, "margin.gain_margin_db"] == math.inf and df.loc[0, "margin.disk_alpha"] == 0.2
    assert math.isnan(df.loc[1, "margin.disk_alpha"])  # no margins for that sample
    assert math.isnan(df.loc[0, "diagnosis_time_s"])
    assert df.loc[3, "max_error_deg"] == 3.5
    assert df.groupby("outcome").size().to_dict() == {"band_left": 1, "completed": 2}


def test_read_only_open_never_writes(store_file):
    before = hashlib.sha256(store_file.read_bytes()).hexdigest()
    with open_samples(store_file) as store:
        assert store.fingerprint == "fp" and len(store.records()) == 3
        with pytest.raises(PermissionError, match="opened read-only"):
            store.write([_record(7)])
        with pytest.raises(PermissionError, match="opened read-only"):
            store.discard([0])
    assert hashlib.sha256(store_file.read_bytes()).hexdigest() == before


def test_read_only_open_of_a_missing_or_foreign_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="sample store not found"):
        open_samples(tmp_path / "none.sqlite")
    other = tmp_path / "other.sqlite"
    import sqlite3

    with sqlite3.connect(other) as db:
        db.execute("CREATE TABLE t (x)")
    with pytest.raises(ConfigError, match="not a Monte Carlo sample store"):
        open_samples(other)


def test_empty_frame_keeps_its_columns():
    df = samples_frame([])
    assert df.empty and "outcome" in df.columns and df.index.name == "index"
