"""The dask side of the Monte Carlo study under faults: no worker left, a malformed address, the bound interface."""

from __future__ import annotations

import threading
import time

import pytest

from kkv_analysis.cli import main
from kkv_analysis.errors import ClusterError, ParameterError
from kkv_analysis.montecarlo.runner import check_scheduler_address, dask_client, run_pending
from kkv_analysis.montecarlo.store import SampleStore


def fake_chunk(task, indices):
    """A chunk that takes a little time and returns minimal records (the store needs index and outcome)."""
    time.sleep(0.2)
    return [{"index": i, "outcome": "completed", "message": ""} for i in indices]


def test_no_worker_at_all_ends_with_a_named_error_after_the_wait(tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as cluster, Client(cluster) as client, \
            SampleStore(tmp_path / "s.sqlite", "fp") as store:
        t0 = time.perf_counter()
        with pytest.raises(ClusterError) as exc:
            run_pending(client, None, list(range(4)), store, chunk_size=2, chunk_fn=fake_chunk,
                        worker_wait_s=1.0, poll_s=0.1)
        waited = time.perf_counter() - t0
        assert len(store) == 0
    msg = str(exc.value)
    assert "no worker for 1 s (study.worker_wait_s)" in msg and "0 of 4 samples" in msg and "resume" in msg
    assert waited >= 1.0  # it did wait the configured time (an upper bound would be a wall-time assert)


def test_every_worker_killed_mid_study_keeps_what_was_done(tmp_path):
    # the workers disappear after the first chunk is stored: the client must not wait forever
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster) as client, SampleStore(tmp_path / "s.sqlite", "fp") as store:
        killed = threading.Event()

        def progress(done, total, failed, rate):
            if done > 0 and not killed.is_set():
                killed.set()
                cluster.scale(0)

        with pytest.raises(ClusterError) as exc:
            run_pending(client, None, list(range(20)), store, chunk_size=2, chunk_fn=fake_chunk, progress=progress,
                        worker_wait_s=1.5, poll_s=0.1)
        kept = store.records()
    assert killed.is_set()
    assert 2 <= len(kept) < 20 and [r["index"] for r in kept] == sorted(r["index"] for r in kept)
    assert f"{len(kept)} of 20 samples are in the store" in str(exc.value)


def test_worker_wait_is_a_validated_setting():
    from tests.test_monte_carlo import make_config

    assert make_config(study={"worker_wait_s": 5.0}).settings.worker_wait_s == 5.0
    with pytest.raises(ParameterError) as exc:
        make_config(study={"worker_wait_s": 0.0})
    assert "study.worker_wait_s must be finite and > 0 [s]; got 0.0" in str(exc.value)


@pytest.mark.parametrize("good", ["tcp://host:8786", "host:8786", "tls://10.0.0.1:1", "tcp://[::1]:8786",
                                  "tcp://scheduler", "inproc://abc", "ws://a-b.c:65535"])
def test_well_formed_addresses_pass(good):
    assert check_scheduler_address(good) == good


@pytest.mark.parametrize("bad", ["not an address", "tcp://", "ftp://host:1", "tcp://host:0", "tcp://host:65536",
                                 "tcp://host:port", "tcp://-host:1", "", 5])
def test_malformed_addresses_are_named_errors(bad):
    with pytest.raises(ParameterError) as exc:
        check_scheduler_address(bad)
    assert "--scheduler must be an address such as tcp://host:8786" in str(exc.value)
    assert repr(bad) in str(exc.value)


def test_cli_malformed_scheduler_is_exit_2_and_leaves_nothing(tmp_path, capsys, repo):
    out = tmp_path / "out"
    rc = main(["run", str(repo / "studies" / "monte_carlo.toml"), "--quick", "--output", str(out),
               "--scheduler", "not an address"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "--scheduler must be an address such as tcp://host:8786" in err and "'not an address'" in err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def test_local_cluster_listens_on_the_loopback_interface_only():
    with dask_client(workers=1, processes=True) as client:
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
        assert "127.0.0.1" in client.dashboard_link
        workers = client.scheduler_info(n_workers=-1)["workers"]
        assert workers and all(addr.startswith("tcp://127.0.0.1:") for addr in workers)


def test_unreachable_scheduler_leaves_no_store_behind(tmp_path, monkeypatch):
    # a well-formed address nobody listens on: a named error, and the store this run created is removed
    from kkv_analysis.errors import ConfigError
    from kkv_analysis.montecarlo import runner
    from kkv_analysis.studies.monte_carlo import study as mc
    from tests.test_monte_carlo import make_config

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 1)
    out = tmp_path / "out"
    with pytest.raises(ConfigError, match="cannot reach the dask scheduler at 'tcp://127.0.0.1:1'"):
        mc.run(make_config(), scheduler="tcp://127.0.0.1:1", output_dir=out)
    assert not out.exists() or list(out.iterdir()) == []


def test_store_with_samples_is_kept_when_the_scheduler_is_unreachable(tmp_path, monkeypatch):
    # a store that already holds samples is never removed by a failing run
    from kkv_analysis.errors import ConfigError
    from kkv_analysis.montecarlo import runner
    from kkv_analysis.studies.monte_carlo import study as mc
    from tests.test_monte_carlo import make_config

    cfg = make_config()
    out = tmp_path / "out"
    with SampleStore(mc.store_path(cfg, out), mc.fingerprint(mc.sample_task(cfg).identity())) as store:
        store.write([{"index": 0, "outcome": "completed"}])
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 1)
    with pytest.raises(ConfigError):
        mc.run(cfg, scheduler="tcp://127.0.0.1:1", output_dir=out)
    assert mc.store_path(cfg, out).exists()
