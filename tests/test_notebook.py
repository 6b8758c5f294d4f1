"""The notebook example runs headless from top to bottom (nbclient) and shows what it says it shows."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK = REPO / "examples" / "change_a_gain.ipynb"

nbformat = pytest.importorskip("nbformat", reason="the test extras (pip install -e '.[test]') add nbformat")
nbclient = pytest.importorskip("nbclient", reason="the test extras add nbclient")


def test_change_a_gain_notebook_runs_and_displays_its_results(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(REPO)}}
                            ).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    # stdout only: on a cold numba cache the kernel also writes the compile notice on stderr
    text = lambda c: "".join(o.get("text", "") for o in c.outputs if o.get("name") == "stdout")  # noqa: E731
    assert text(code[0]).strip() == "compiled completed 30 s"
    assert any("image/png" in o.get("data", {}) for o in code[1].outputs)  # the figure of res.plot
    html = lambda c: "".join(o.get("data", {}).get("text/html", "") for o in c.outputs)  # noqa: E731
    assert "<table" in html(code[2]) and "<svg" in html(code[2])  # the paper result's view
    assert "controller.k_xi 5.0 → 8.0" in html(code[4]) and "<svg" in html(code[4])  # the comparison's view
    assert "iae_deg_s change" in html(code[5])
