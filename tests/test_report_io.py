"""Tests of atomic writes, deterministic JSON and the provenance record."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

import kkv_analysis
from kkv_analysis.errors import ReportError
from kkv_analysis.report import (
    atomic_write_bytes,
    atomic_write_text,
    provenance,
    to_jsonable,
    write_json,
)

# The package re-exports the function ``provenance``, which shadows the
# submodule attribute of the same name; fetch the module itself.
provenance_module = importlib.import_module("kkv_analysis.report.provenance")


# ---------------------------------------------------------------- atomic
def test_atomic_write_creates_parent_and_leaves_no_temp(tmp_path):
    target = tmp_path / "deep" / "er" / "out.bin"
    assert atomic_write_bytes(target, b"\x00\x01payload") == target
    assert target.read_bytes() == b"\x00\x01payload"
    assert os.listdir(target.parent) == ["out.bin"]
    atomic_write_text(target, "tëxt\r\nline\n")
    assert target.read_bytes() == "tëxt\r\nline\n".encode("utf-8")  # no newline translation
    assert os.listdir(target.parent) == ["out.bin"]


def test_atomic_write_mode_follows_umask(tmp_path):
    target = atomic_write_bytes(tmp_path / "f", b"x")
    reference = tmp_path / "g"
    reference.write_bytes(b"x")
    assert target.stat().st_mode & 0o777 == reference.stat().st_mode & 0o777


@pytest.mark.parametrize("bad", ["a str", 123, None])
def test_atomic_write_wrong_type(tmp_path, bad):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(TypeError):
        atomic_write_bytes(target, bad)
    with pytest.raises(TypeError):
        atomic_write_text(target, b"bytes, not text")
    assert target.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["out.bin"]


def test_atomic_write_failing_replace(tmp_path, monkeypatch):
    target = tmp_path / "out.txt"
    target.write_text("old")

    def boom(src, dst):
        assert Path(src).exists()  # the temp file was fully written
        raise OSError("simulated rename failure")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="simulated"):
        atomic_write_text(target, "new")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["out.txt"]


def test_atomic_write_failing_write_removes_temp(tmp_path, monkeypatch):
    real_fsync = os.fsync

    def boom(fd):
        raise KeyboardInterrupt  # even BaseException cleans up

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_bytes(tmp_path / "x.bin", b"data")
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert os.listdir(tmp_path) == []


def test_atomic_write_onto_directory_fails_cleanly(tmp_path):
    (tmp_path / "adir").mkdir()
    with pytest.raises(OSError):
        atomic_write_bytes(tmp_path / "adir", b"x")
    assert os.listdir(tmp_path) == ["adir"]
    assert os.listdir(tmp_path / "adir") == []


# ------------------------------------------------------------------ JSON
@dataclasses.dataclass
class _Inner:
    gains: np.ndarray
    label: str


@dataclasses.dataclass
class _Result:
    name: str
    inner: _Inner
    values: tuple
    path: Path


def _payload():
    return {
        "z_last": 1,
        "a_first": {
            "array": np.arange(6, dtype=np.int32).reshape(2, 3),
            "floats": np.array([0.5, np.nan, np.inf, -np.inf]),
            "scalar_f": np.float64(2.5),
            "scalar_f32": np.float32(0.25),
            "scalar_i": np.int64(-7),
            "scalar_b": np.bool_(True),
            "zero_d": np.array(3.0),
        },
        "nonfinite": [float("nan"), float("inf"), -float("inf")],
        "result": _Result(
            name="study",
            inner=_Inner(gains=np.array([1.0, 2.0]), label="x_d"),
            values=(1, 2.0, "three"),
            path=Path("studies") / "a.toml",
        ),
        7: "int key",
        "nested": [[{"deep": (np.int8(1),)}]],
        "set": {3, 1, 2},
        "none": None,
    }


def test_to_jsonable_conversion():
    data = to_jsonable(_payload())
    assert data["a_first"]["array"] == [[0, 1, 2], [3, 4, 5]]
    assert data["a_first"]["floats"] == [0.5, "nan", "inf", "-inf"]
    assert data["a_first"]["scalar_f"] == 2.5 and type(data["a_first"]["scalar_f"]) is float
    assert data["a_first"]["scalar_f32"] == 0.25
    assert data["a_first"]["scalar_i"] == -7 and type(data["a_first"]["scalar_i"]) is int
    assert data["a_first"]["scalar_b"] is True
    assert data["a_first"]["zero_d"] == 3.0
    assert data["nonfinite"] == ["nan", "inf", "-inf"]
    assert data["result"] == {
        "name": "study",
        "inner": {"gains": [1.0, 2.0], "label": "x_d"},
        "values": [1, 2.0, "three"],
        "path": str(Path("studies") / "a.toml"),
    }
    assert data["7"] == "int key"
    assert data["nested"] == [[{"deep": [1]}]]
    assert data["set"] == [1, 2, 3]


def test_write_json_deterministic_and_round_trips(tmp_path):
    first = write_json(tmp_path / "a" / "result.json", _payload())
    second = write_json(tmp_path / "b.json", _payload())
    raw = first.read_bytes()
    assert raw == second.read_bytes()
    assert raw.endswith(b"}\n") and not raw.endswith(b"\n\n")
    raw.decode("ascii")  # ASCII only
    text = raw.decode()
    for token in ("NaN", "Infinity"):
        assert token not in text
    loaded = json.loads(text)
    assert loaded == to_jsonable(_payload())
    assert list(loaded) == sorted(loaded)  # sort_keys
    assert '\n  "7": "int key"' in text  # indent=2
    assert os.listdir(tmp_path / "a") == ["result.json"]


def test_write_json_rejects_unsupported(tmp_path):
    target = tmp_path / "bad.json"
    with pytest.raises(TypeError, match=r"\$\.outer\.thing"):
        write_json(target, {"outer": {"thing": object()}})
    with pytest.raises(TypeError, match="complex"):
        write_json(target, np.array([1 + 2j]))
    with pytest.raises(TypeError):
        write_json(target, {(1, 2): "tuple key"})
    with pytest.raises(ValueError, match="collide"):
        write_json(target, {1: "a", "1": "b"})
    assert not target.exists()


def test_write_json_os_error_is_report_error(tmp_path):
    (tmp_path / "adir").mkdir()
    with pytest.raises(ReportError, match="adir"):
        write_json(tmp_path / "adir", {"a": 1})


# ------------------------------------------------------------ provenance
_DATE_LIKE = re.compile(
    r"\d{4}-\d{2}-\d{2}|\d{2}:\d{2}(:\d{2})?|\b(19|20)\d{2}[01]\d[0-3]\d\b"
)


def _strings(obj):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield k
            yield from _strings(v)
    else:
        yield obj


def test_provenance_keys_and_hash():
    config = b'[study]\nname = "x_d"\n'
    record = provenance(config)
    assert set(record) == {"project_version", "git_commit", "python", "packages", "config_sha256"}
    assert record["config_sha256"] == hashlib.sha256(config).hexdigest()
    assert record["project_version"] == kkv_analysis.__version__
    assert set(record["packages"]) == {
        "numpy", "scipy", "control", "cvxpy", "clarabel", "matplotlib", "typst", "slycot"
    }
    assert record["packages"]["numpy"] == np.__version__
    assert all(isinstance(v, str) and v for v in record["packages"].values())
    commit = record["git_commit"]
    assert commit == "unknown" or re.fullmatch(r"[0-9a-f]{40,64}(-dirty\??)?", commit)
    for value in _strings(record):
        assert isinstance(value, str)
        assert not _DATE_LIKE.search(value), value
    assert provenance(config) == record  # deterministic
    json.dumps(record, allow_nan=False)


def test_provenance_git_failure_is_unknown(monkeypatch):
    monkeypatch.setattr(provenance_module, "_git", lambda args, cwd: None)
    assert provenance(b"")["git_commit"] == "unknown"


def test_provenance_git_missing(monkeypatch):
    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(provenance_module.subprocess, "run", no_git)
    assert provenance(b"x")["git_commit"] == "unknown"


def test_provenance_dirty_suffix(monkeypatch):
    answers = {"rev-parse": "a" * 40, "status": " M kkv_analysis/x.py"}
    monkeypatch.setattr(provenance_module, "_git", lambda args, cwd: answers[args[0]])
    assert provenance(b"")["git_commit"] == "a" * 40 + "-dirty"
    answers["status"] = ""
    assert provenance(b"")["git_commit"] == "a" * 40


def test_provenance_missing_package(monkeypatch):
    monkeypatch.setattr(provenance_module, "TRACKED_PACKAGES", ("numpy", "no-such-dist-kkv"))
    packages = provenance(b"")["packages"]
    assert packages["no-such-dist-kkv"] == "not installed"


def test_provenance_rejects_text():
    with pytest.raises(TypeError):
        provenance("not bytes")
