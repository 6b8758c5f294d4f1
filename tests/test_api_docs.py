"""The API reference (``docs/api``, Sphinx + numpydoc) builds from the docstrings with warnings as errors.

The build writes only under pytest's tmp folder (doctrees included), one process (``-j 1``).
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
API = REPO / "docs" / "api"

pytest.importorskip("sphinx", reason="the test extras (pip install -e '.[test]') add sphinx")
pytest.importorskip("numpydoc", reason="the test extras add numpydoc")


def _build(src: Path, out: Path) -> str:
    """Build ``src`` as HTML into ``out`` with warnings as errors; returns what Sphinx printed on error."""
    import contextlib
    import io

    from sphinx.cmd.build import build_main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = build_main(["-W", "--keep-going", "-q", "-j", "1", "-E", "-b", "html", "-d", str(out / ".doctrees"),
                           str(src), str(out)])
    assert code == 0, err.getvalue()[-4000:]
    return err.getvalue()


def test_every_documented_name_exists():
    """Each ``automodule`` of the reference imports and has every member the page names (no build needed)."""
    pages = sorted(API.glob("*.rst"))
    assert {p.stem for p in pages} == {"index", "running", "studies", "margins"}
    found = 0
    for page in pages:
        for module, members in re.findall(r"\.\. automodule:: (\S+)\n   :members: ([^\n]+)", page.read_text()):
            mod = importlib.import_module(module)
            for name in (m.strip() for m in members.split(",")):
                assert getattr(mod, name, None) is not None, f"{page.name}: {module}.{name}"
                assert getattr(mod, name).__doc__, f"{module}.{name} has no docstring"
                found += 1
    assert found >= 30


def test_api_reference_builds_without_warnings(tmp_path):
    """The whole reference, as a user builds it (about 15 s on a loaded 2-core machine, 7 s of CPU)."""
    _build(API, tmp_path / "html")
    for page in ("index", "running", "studies", "margins"):
        assert (tmp_path / "html" / f"{page}.html").stat().st_size > 2_000
    assert "disk_margin" in (tmp_path / "html" / "margins.html").read_text()
    studies = (tmp_path / "html" / "studies.html").read_text()
    assert "write_comparison" in studies and "Raises" in studies  # numpydoc's sections, set
