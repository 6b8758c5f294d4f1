"""The README's and docs/recipes.md's code blocks, run as a reader would, and their commands parsed.

Every ``python`` block runs as written, except the two that their own tests run (the certifier's,
``tests/test_audit_certify.py``, and the robust-stability example's, ``tests/test_robust_stability.py``);
the printed results the blocks claim in their comments are checked against values derived here. Every
``kkv ...`` line of a ``bash`` block must parse with the CLI's own parser (the command and its options exist).
"""

from __future__ import annotations

import math
import re
import shlex
from pathlib import Path

import pytest

from kkv_analysis.cli import build_parser

REPO = Path(__file__).resolve().parents[1]
RUN_ELSEWHERE = ("### Proving your own statements", "### Robust stability of your own uncertain loop")


def _blocks(path: Path, lang: str) -> list[tuple[str, str]]:
    """(heading, code) of every ```lang block of ``path``, in order."""
    text = path.read_text(encoding="utf-8")
    fences = [m.span() for m in re.finditer(r"^```.*?^```", text, re.M | re.S)]
    # a heading is a markdown line outside every fenced block (a python comment in a block is not one)
    heads = [(m.start(), m.group(0)) for m in re.finditer(r"^#+ .*$", text, re.M)
             if not any(a <= m.start() < b for a, b in fences)]
    out = []
    for m in re.finditer(rf"```{lang}\n(.*?)```", text, re.S):
        head = [h for pos, h in heads if pos < m.start()][-1]
        out.append((head, m.group(1)))
    return out


def test_every_kkv_command_in_the_docs_parses():
    parser = build_parser()
    seen = 0
    for path in (REPO / "README.md", REPO / "docs" / "recipes.md"):
        for _, code in _blocks(path, "bash"):
            for line in code.splitlines():
                line = line.split("#", 1)[0]
                for part in line.split("&&"):
                    words = shlex.split(part)
                    if words[:1] == ["kkv"]:
                        parser.parse_args(words[1:])  # SystemExit(2) on an unknown command or option
                        seen += 1
    assert seen >= 5  # kkv run in the README's two blocks; run, run and compare in the recipes


def test_readme_python_blocks_run_and_print_what_they_say(monkeypatch):
    monkeypatch.chdir(REPO)
    blocks = [(h, c) for h, c in _blocks(REPO / "README.md", "python") if not h.startswith(RUN_ELSEWHERE)]
    assert [h for h, _ in blocks] == ["## What this is", "## What this is", "### Your own controller",
                                      "### The margin functions on your own loops"]
    ns: dict = {}  # one session, as a reader runs them (the second block goes on from the first)
    spaces = []
    for _, code in blocks:
        exec(compile(code, "README.md", "exec"), ns)
        spaces.append(dict(ns))
    first, second, own, margins = spaces
    assert first["res"].outcome == "completed 5 s" and first["res"].engine == "compiled"
    assert first["res"].signal("xi").shape == (501, 3)  # 5 s at the default output_dt of 10 ms
    assert second["res"].outcome == "completed 30 s" and len(second["res"].t) == 3001
    assert own["run"].outcome == "completed 10 s" and own["run"].engine == "interconnect"  # a user block
    # PD on the double integrator, L = (K_D s + K_P) / s^2: |L(j w_c)| = 1 at w_c^2 = (K_D^2 + sqrt(K_D^4 + 4 K_P^2))
    # / 2, PM = atan(K_D w_c / K_P) (the block's comment: 81.02 deg)
    wc = math.sqrt((25 + math.sqrt(625 + 64)) / 2)
    pm = math.degrees(math.atan(5 * wc / 4))
    assert own["point"].status == "stable"
    assert own["point"].input["classical"][0]["phase_margins_deg"] == pytest.approx([pm], abs=1e-3)
    assert round(pm, 2) == 81.02
    assert margins["d"].alpha == pytest.approx(0.0998, abs=5e-5)  # the block's comment


def test_recipes_python_blocks_run_in_order(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(REPO)
    ns: dict = {}
    for _, code in _blocks(REPO / "docs" / "recipes.md", "python"):
        exec(compile(code, "recipes.md", "exec"), ns)
    assert [(s.key, s.values) for s in ns["cmp"].settings] == [("controller.k_xi", ("5.0", "8.0"))]
    assert len(ns["df"]) == 2 * 3 and "iae_deg_s change [deg s]" in ns["df"].columns
    assert ns["res"].engine == "compiled" and len(ns["fig"].axes) == 2
    assert ns["res"].signal("xi_deg[0]")[:3] == pytest.approx([10.0, 10.2456, 10.4036], abs=1e-4)
    plt.close("all")


def test_the_readme_points_to_the_docs():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    for target in ("docs/study-keys.md", "docs/design.md", "docs/recipes.md", "docs/api"):
        assert target in text, target
        assert (REPO / target).exists(), target
