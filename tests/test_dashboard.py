"""The dask dashboard of a local cluster: its address is printed and it answers (bokeh is in the test extra)."""

from __future__ import annotations

import re
import urllib.request

from kkv_analysis.montecarlo.runner import dask_client


def test_local_cluster_prints_a_dashboard_address_that_answers(capsys):
    with dask_client(workers=1, processes=False):
        err = capsys.readouterr().err
        m = re.search(r"kkv: running on a local dask cluster of 1 worker; dashboard: (http://127\.0\.0\.1:\d+/status)",
                      err)
        assert m, err
        with urllib.request.urlopen(m.group(1), timeout=30) as reply:
            assert reply.status == 200


def test_without_bokeh_the_message_says_how_to_get_the_dashboard(capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "bokeh" else real(name, *a))
    with dask_client(workers=1, processes=False):
        pass
    assert "no dashboard (pip install 'kkv-analysis[dashboard]' adds it)" in capsys.readouterr().err
