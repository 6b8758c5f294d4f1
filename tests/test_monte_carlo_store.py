"""The Monte Carlo sample store under damage, resume from any stored subset, and stream independence.

Every corruption class of issue 11 is made by hand on a real store (written by
a real run) and the study is run again: a damaged record must be reported by
index and recomputed, never used, so the final records equal those of an
undamaged run exactly; a file SQLite cannot read is a named error.
"""

from __future__ import annotations

import copy
import json
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from kkv_analysis.errors import ConfigError, StoreIntegrityError
from kkv_analysis.montecarlo.runner import dask_client
from kkv_analysis.studies import cluster_study
from kkv_analysis.montecarlo.sampling import flatten_values, sample_values
from kkv_analysis.montecarlo.store import SampleStore, record_digest
from kkv_analysis.report.jsonio import to_jsonable
from kkv_analysis.studies.monte_carlo import study as mc

MAPPING = {
    "study": {"kind": "monte_carlo", "seed": 3, "samples": 6, "engine": "interconnect", "chunk_size": 2, "workers": 2},
    "base": {"t_final": 0.1, "solver": {"output_dt": 0.01}},
    "distributions": {
        "plant.inertia_scale": {"dist": "uniform", "lo": 0.8, "hi": 1.2},
        "plant.disturbance_scale": {"dist": "uniform", "lo": 0.0, "hi": 3.0},
        "plant.delta_G": {"dist": "uniform", "lo": -0.05, "hi": 0.05, "mode": "add"},
        "initial.xi_deg": {"dist": "normal", "mean": 0.0, "std": 0.4, "lo": -0.8, "hi": 0.8, "mode": "add"},
    },
}


def _config(samples: int = 6):
    m = copy.deepcopy(MAPPING)
    m["study"]["samples"] = samples
    return mc.load(m, "store_test.toml")


def _canon(samples):
    """Canonical JSON of records: stored ones (dicts) or the typed samples of a result (in the store's form)."""
    return [json.dumps(to_jsonable(r.to_record() if hasattr(r, "to_record") else r), sort_keys=True) for r in samples]


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2, processes=False) as c:
        yield c


@pytest.fixture(scope="module")
def reference(client, tmp_path_factory):
    """A complete, undamaged store and the result of the run that wrote it."""
    out = tmp_path_factory.mktemp("reference")
    cfg = _config()
    res = mc.run(cfg, client=client, output_dir=out)
    assert [r.index for r in res.samples] == list(range(6)) and not res.missing
    return cfg, out, res


@pytest.fixture
def copy_of_store(reference, tmp_path):
    cfg, out, res = reference
    dst = tmp_path / "out"
    dst.mkdir()
    shutil.copy(mc.store_path(cfg, out), mc.store_path(cfg, dst))
    return cfg, dst, res


def _edit(path: Path, sql: str, args: tuple = ()) -> None:
    with sqlite3.connect(path) as db:
        db.execute(sql, args)
    db.close()


def _row(path: Path, idx: int) -> tuple[str, str, str]:
    with sqlite3.connect(path) as db:
        row = db.execute("SELECT outcome, record, digest FROM samples WHERE idx = ?", (idx,)).fetchone()
    db.close()
    return row


def _flip_digit(text: str) -> str:
    """The record with one digit of its first metric changed (a number silently wrong)."""
    key = '"max_error_deg": '
    k = text.index(key) + len(key)
    while not text[k].isdigit():
        k += 1
    return text[:k] + str((int(text[k]) + 1) % 10) + text[k + 1:]


def _drop_key(text: str) -> str:
    rec = json.loads(text)
    del rec["u_norm_peak"]
    return json.dumps(rec, sort_keys=True)


# each corruption: (name, how to damage sample 2's row given its record text, expected reason fragment)
CORRUPTIONS = [
    ("flipped digit", lambda t: (_flip_digit(t), None), "digest mismatch"),
    ("edited quote", lambda t: (t.replace('"outcome"', "'outcome\"", 1), None), "digest mismatch"),
    ("garbage in the record", lambda t: (t[:40] + "\x00\xff garbage \x07" + t[40:], None), "digest mismatch"),
    # a forger who also rewrites the digest still cannot drop a key or move a record
    ("missing key (digest rewritten)", lambda t: (_drop_key(t), "rehash"), "lacks the key 'u_norm_peak'"),
]


@pytest.mark.parametrize("name, damage, reason", CORRUPTIONS, ids=[c[0] for c in CORRUPTIONS])
def test_damaged_record_is_reported_and_recomputed_never_used(client, copy_of_store, name, damage, reason, capsys):
    cfg, out, ref = copy_of_store
    path = mc.store_path(cfg, out)
    _, text, _ = _row(path, 2)
    new_text, rehash = damage(text)
    digest = record_digest(2, new_text) if rehash else _row(path, 2)[2]
    _edit(path, "UPDATE samples SET record = ?, digest = ? WHERE idx = 2", (new_text, digest))
    with SampleStore(path, mc.fingerprint(mc.sample_task(cfg).identity())) as store:
        store.required = store.required | set(mc.RECORD_KEYS)
        sound = store.records()
        assert [r["index"] for r in sound] == [0, 1, 3, 4, 5]
        assert store.damaged == [{"index": 2, "reason": store.damaged[0]["reason"]}]
        assert reason in store.damaged[0]["reason"]
    res = mc.run(cfg, client=client, output_dir=out)
    assert [d["index"] for d in res.run_info.damaged] == [2]
    assert res.run_info.resumed == 5 and res.run_info.new == 1
    assert _canon(res.samples) == _canon(ref.samples)  # the recomputed sample, not the damaged one
    assert not res.missing
    assert "sample 2 is damaged" in capsys.readouterr().err
    assert any("1 damaged records in the store were discarded and recomputed (samples 2)" in line
               for line in mc.summary_lines(res))


def test_row_holding_another_samples_record(client, copy_of_store):
    # row 4 holds the record of sample 1 (with a digest valid for row 4): before the check this gave
    # "INCOMPLETE" forever and sample 1 listed twice
    cfg, out, ref = copy_of_store
    path = mc.store_path(cfg, out)
    outcome, text, _ = _row(path, 1)
    _edit(path, "UPDATE samples SET outcome = ?, record = ?, digest = ? WHERE idx = 4",
          (outcome, text, record_digest(4, text)))
    res = mc.run(cfg, client=client, output_dir=out)
    assert res.run_info.damaged == [{"index": 4, "reason": "row 4 holds the record of sample 1"}]
    assert [r.index for r in res.samples] == list(range(6))  # each once
    assert _canon(res.samples) == _canon(ref.samples) and not res.missing


def test_outcome_column_that_disagrees_with_the_record(client, copy_of_store):
    cfg, out, ref = copy_of_store
    path = mc.store_path(cfg, out)
    _edit(path, "UPDATE samples SET outcome = 'band_left' WHERE idx = 0")
    res = mc.run(cfg, client=client, output_dir=out)
    assert [d["index"] for d in res.run_info.damaged] == [0]
    assert "outcome column 'band_left'" in res.run_info.damaged[0]["reason"]
    assert _canon(res.samples) == _canon(ref.samples)


def test_garbage_in_the_pages_of_the_file_is_a_named_error(copy_of_store):
    # overwrite the second half of the file (b-tree pages) with garbage: SQLite cannot read it;
    # the study must stop with an error naming the file before reading or running anything
    cfg, out, _ = copy_of_store
    path = mc.store_path(cfg, out)
    data = bytearray(path.read_bytes())
    half = len(data) // 2
    data[half:] = bytes((37 * k + 11) % 256 for k in range(len(data) - half))
    path.write_bytes(bytes(data))
    with pytest.raises(StoreIntegrityError) as exc:
        mc.run(cfg, output_dir=out)
    msg = str(exc.value)
    assert str(path) in msg and "damaged" in msg and "start afresh" in msg


def test_file_that_is_no_store_is_a_config_error(tmp_path):
    path = tmp_path / "x.sqlite"
    path.write_text("this is not SQLite\n" * 100)
    with pytest.raises(ConfigError) as exc:
        SampleStore(path, "fp")
    assert str(path) in str(exc.value) and "not a Monte Carlo sample store" in str(exc.value)


def test_store_of_the_previous_format_is_refused_with_advice(tmp_path):
    path = tmp_path / "old.sqlite"
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        db.execute("CREATE TABLE samples (idx INTEGER PRIMARY KEY, outcome TEXT NOT NULL, record TEXT NOT NULL)")
        db.execute("INSERT INTO meta VALUES ('fingerprint', 'fp')")
    db.close()
    with pytest.raises(ConfigError) as exc:
        SampleStore(path, "fp")
    assert "older format" in str(exc.value) and "delete it" in str(exc.value)


# --------------------------------------------------------------------------- resume from any subset


@pytest.mark.parametrize("kept", [{1, 4}, {0}, {5}, {0, 2, 4}, set()], ids=str)
def test_resume_from_an_arbitrary_stored_subset(client, copy_of_store, kept):
    # a store holding {1, 4} must come back with 0, 2, 3, 5 computed: the stored samples need not be a prefix
    cfg, out, ref = copy_of_store
    path = mc.store_path(cfg, out)
    gone = sorted(set(range(6)) - kept)
    _edit(path, f"DELETE FROM samples WHERE idx IN ({','.join(map(str, gone))})")
    res = mc.run(cfg, client=client, output_dir=out)
    assert res.run_info.resumed == len(kept) and res.run_info.new == len(gone)
    assert [r.index for r in res.samples] == list(range(6)) and not res.missing
    assert _canon(res.samples) == _canon(ref.samples)


def test_pending_indices_are_the_complement_of_any_subset():
    assert mc.pending_indices(6, {1, 4}) == [0, 2, 3, 5]
    assert mc.pending_indices(6, set()) == list(range(6))
    assert mc.pending_indices(6, set(range(6))) == []
    assert mc.pending_indices(3, {5, 7}) == [0, 1, 2]  # stored samples beyond n do not count


# --------------------------------------------------------------------------- stream independence


NAMES = ["plant.inertia_scale[0]", "plant.inertia_scale[1]", "plant.disturbance_scale",
         "plant.delta_G[0][0]", "plant.delta_G[1][2]", "initial.xi_deg[0]", "initial.xi_deg[2]"]
N_DRAWS = 2000


def _largest_correlation(n: int = N_DRAWS) -> float:
    """max |r| over the pairs of NAMES in n samples, and of one parameter in consecutive samples."""
    cfg = mc.load(copy.deepcopy(MAPPING), "independence.toml")
    flat = [flatten_values(sample_values(cfg.distributions, 11, i)) for i in range(n)]
    draws = np.array([[f[k] for k in NAMES] for f in flat])
    r = np.corrcoef(draws, rowvar=False)[np.triu_indices(len(NAMES), 1)]
    lag = np.corrcoef(draws[:-1, 2], draws[1:, 2])[0, 1]
    return float(max(np.max(np.abs(r)), abs(lag)))


def test_distinct_parameters_are_independent_across_samples(monkeypatch):
    """Distinct parameters (and elements) of one sample come from independent streams.

    Under independence, the sample correlation r of N pairs of continuous
    draws with finite fourth moments satisfies sqrt(N - 1) r -> N(0, 1) (the
    variance of r is 1/(N - 1) to first order, whatever the marginals). With
    N = 2000 and P = 21 + 1 pairs (the 7 elements pairwise, and one parameter
    in consecutive samples), the family-wise false-alarm probability is held
    at 1e-4 by Bonferroni: each |r| must stay below z / sqrt(N - 1) with
    z = Phi^-1(1 - 1e-4 / (2 P)) (about 4.59, a threshold of about 0.103).
    A per-draw seed that drops the parameter path gives every parameter of a
    sample the same stream, so their first uniforms coincide and r = 1 for
    the uniform pairs: far outside, as the second half checks.
    """
    pairs = len(NAMES) * (len(NAMES) - 1) // 2 + 1
    threshold = stats.norm.isf(1e-4 / (2 * pairs)) / np.sqrt(N_DRAWS - 1)
    assert 0.10 < threshold < 0.11
    assert _largest_correlation() < threshold
    # the mutation of issue 18 (the path dropped from the per-draw seed) is caught
    from kkv_analysis.montecarlo import sampling

    monkeypatch.setattr(sampling, "sample_generator", lambda seed, index, path: np.random.default_rng([seed, index]))
    assert _largest_correlation(200) > 0.99


def test_damaged_store_through_the_cli_is_exit_1_with_the_file_named(copy_of_store, capsys, monkeypatch):
    from kkv_analysis.cli import main
    from tests.test_bad_input_catalogue import toml_doc

    cfg, out, _ = copy_of_store
    path = mc.store_path(cfg, out)
    data = bytearray(path.read_bytes())
    data[len(data) // 2:] = bytes(len(data) - len(data) // 2)  # zeros over the second half
    path.write_bytes(bytes(data))
    study = out.parent / "store_test.toml"
    study.write_text(toml_doc(MAPPING))

    def no_cluster(*a, **k):
        raise AssertionError("a cluster was started for a damaged store")

    monkeypatch.setattr(cluster_study, "dask_client", no_cluster)  # the skeleton every dask study starts its cluster by
    rc = main(["run", str(study), "--output", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "kkv: store error:" in err and str(path) in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == [path.name]  # no report, no staging folder left


def test_store_of_another_configuration_names_both_fingerprints(tmp_path):
    """The refusal shows the first 12 hex digits of the store's and of this study's fingerprint."""
    mine, other = "0123456789abcdef" * 4, "fedcba9876543210" * 4
    with SampleStore(tmp_path / "s.sqlite", mine):
        pass
    with pytest.raises(ConfigError) as exc:
        SampleStore(tmp_path / "s.sqlite", other)
    assert "(store 0123456789ab..., this study fedcba987654...)" in str(exc.value)
    with SampleStore(tmp_path / "s.sqlite", mine) as store:  # the same configuration opens it again
        assert store.done_indices() == set()
