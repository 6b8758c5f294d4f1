"""``kkv compare`` on two real paper-study runs that differ in one gain, its typed result, and the CLI's details.

The two runs are ``kkv run --quick`` of a one-condition paper study (C1 of studies/paper_reproduction.toml,
cut to 1 s): A with the paper's k_ξ = 5 (Sec. 4), B with k_ξ = 8. Every expected value is read from the two
result files with the ``json`` module (not through the code under test) or built by hand.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pypdf
import pytest

from kkv_analysis.cli import _key_lines, main
from kkv_analysis.errors import ParameterError, ResultFileError
from kkv_analysis.report.typed import result_to_json
from kkv_analysis.studies.run_comparison.study import compare, default_labels, load_comparison
from kkv_analysis.studies.run_comparison.result import RELATIVE_CHANGE_FLOOR, MetricChange

REPO = Path(__file__).resolve().parents[1]

STUDY = """
[study]
kind = "paper_reproduction"
title = "{title}"
quick_t_final = 1.0

[base]
name = "base"
t_final = 6.0

[base.actuator]
kind = "linear_plus_tanh"
a = 0.5

[base.reference]
prefilter = "second_order"
natural_frequency = 3.0
damping = 1.0

[base.initial]
xi_deg = [10.0, 10.0, 1.0]
omega = [0.5, 0.5, 0.5]
u_mode = "consistent"

[base.controller]
k_xi = {k_xi}

[[conditions]]
name = "C1 nominal"
description = "the paper's disturbance and unmodelled dynamics; k_xi = {k_xi}"
"""


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """Two quick runs through ``kkv run`` (A: k_ξ = 5, B: k_ξ = 8) and their comparison through ``kkv compare``."""
    root = tmp_path_factory.mktemp("compare")
    paths = []
    for label, k_xi in (("a", 5.0), ("b", 8.0)):
        study = root / f"{label}.toml"
        study.write_text(STUDY.format(title=f"gain {label}", k_xi=k_xi))
        assert main(["--quiet", "run", str(study), "--quick", "--output", str(root / label)]) == 0
        paths.append(root / label / f"{label}-quick.json")
    out = root / "cmp"
    assert main(["--quiet", "compare", str(paths[0]), str(paths[1]), "--output", str(out)]) == 0
    return paths, out


def _metrics(path: Path) -> dict:
    return json.loads(path.read_text())["runs"][0]


def test_compare_writes_a_pdf_and_a_json_that_reads_back(two_runs):
    paths, out = two_runs
    assert sorted(p.name for p in out.iterdir()) == ["comparison.json", "comparison.manifest.json", "comparison.pdf"]
    saved = load_comparison(out / "comparison.json")
    again = compare(paths)
    assert result_to_json(saved) == result_to_json(again)
    assert saved.labels == ("a-quick", "b-quick")
    assert set(saved.signals) == {"a-quick", "b-quick"}  # read back from the inputs' signal CSVs
    page1 = pypdf.PdfReader(out / "comparison.pdf").pages[0].extract_text()
    assert "Bottom line" in page1 and "controller.k_xi" in page1 and "5.0 → 8.0" in page1
    text = "".join(p.extract_text() for p in pypdf.PdfReader(out / "comparison.pdf").pages)
    assert "Metrics" in text and "IAE" in text and "Signals overlaid" in text


def test_the_one_changed_gain_is_the_only_setting_that_differs(two_runs):
    cmp = compare(two_runs[0])
    assert [(s.run, s.key, s.values) for s in cmp.settings] == [("every run", "controller.k_xi", ("5.0", "8.0"))]


def test_every_metric_is_each_files_value_and_its_change(two_runs):
    paths, _ = two_runs
    a, b = _metrics(paths[0]), _metrics(paths[1])
    cmp = compare(paths)
    axes = ("θ", "ψ", "γ")
    for field in ("max_error_deg", "max_error_after_transient_deg", "iae_deg_s", "band_distance_deg"):
        for k, sym in enumerate(axes):
            m = next(m for m in cmp.metrics if m.metric == field and m.axis == sym)
            assert m.values == (a["metrics"][field][k], b["metrics"][field][k])
            assert m.change(1) == b["metrics"][field][k] - a["metrics"][field][k]
    peak = next(m for m in cmp.metrics if m.metric == "u_norm_peak")
    assert peak.values == (a["metrics"]["u_norm_peak"], b["metrics"]["u_norm_peak"]) and peak.unit == "rad/s^2"
    # a stiffer attitude gain k_xi of (25) moves the tracking: the errors' IAE differs on every axis
    assert all(m.changed(1) for m in cmp.metrics if m.metric == "iae_deg_s")


def test_a_run_compared_with_a_copy_of_itself_changes_nothing(two_runs, tmp_path):
    paths, _ = two_runs
    copy = tmp_path / "same"
    shutil.copytree(paths[0].parent, copy)
    cmp = compare([paths[0], copy / paths[0].name])
    assert cmp.settings == () and cmp.changed_metrics(1) == []
    assert not any(v.changed for v in cmp.verdicts)
    assert cmp.labels == ("a", "same")  # equal stems: the folders name them


def test_to_pandas_is_one_row_per_input_run_and_axis(two_runs):
    paths, _ = two_runs
    df = compare(paths).to_pandas()
    assert len(df) == 2 * 1 * 3
    assert sorted(zip(df["input"], df["axis"])) == sorted((i, a) for i in ("a-quick", "b-quick") for a in "θψγ")
    a = _metrics(paths[0])
    row = df[(df["input"] == "a-quick") & (df["axis"] == "ψ")].iloc[0]
    assert row["max_error_deg [deg]"] == a["metrics"]["max_error_deg"][1]
    assert row["u_norm_peak [rad/s^2]"] == a["metrics"]["u_norm_peak"]
    assert row["outcome"] == a["outcome"]


def test_paper_result_to_pandas_and_html(two_runs):
    from kkv_analysis.studies import load_result

    paths, _ = two_runs
    res = load_result(paths[0])
    df = res.to_pandas()
    a = _metrics(paths[0])
    assert len(df) == 3 and list(df["axis"]) == ["θ", "ψ", "γ"]
    assert list(df["iae [deg s]"]) == a["metrics"]["iae_deg_s"]
    html = res._repr_html_()
    assert html.count("<table") == 2 and "<svg" in html and "C1 nominal" in html
    cmp_html = compare(paths)._repr_html_()
    assert "<svg" in cmp_html and "controller.k_xi" in cmp_html


@pytest.mark.parametrize(("values", "changed"), [
    ((1.0, 1.0 + 0.5 * RELATIVE_CHANGE_FLOOR), False), ((1.0, 1.0 + 2 * RELATIVE_CHANGE_FLOOR), True),
    ((0.0, 0.5 * RELATIVE_CHANGE_FLOOR), False), ((0.0, 2 * RELATIVE_CHANGE_FLOOR), True),
    ((math.nan, math.nan), False), ((1.0, math.nan), True),
])
def test_the_change_threshold_just_inside_and_outside(values, changed):
    assert MetricChange("r", "θ", "iae_deg_s", "IAE", "deg s", values).changed(1) is changed


def test_bad_inputs_are_named(two_runs, tmp_path, capsys):
    paths, out = two_runs
    with pytest.raises(ParameterError, match="at least two result files"):
        compare([paths[0]])
    with pytest.raises(ParameterError, match="same result file is given twice"):
        compare([paths[0], paths[0]])
    with pytest.raises(ParameterError, match="labels must give one name per result"):
        compare(paths, ["only one"])
    with pytest.raises(ResultFileError, match="'kind' must be one of"):
        compare([paths[0], out / "comparison.json"])  # a comparison is not a study result
    assert main(["compare", str(paths[0]), str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in capsys.readouterr().err
    assert default_labels([Path("x/r.json"), Path("y/r.json")]) == ["x", "y"]


def test_cli_details(capsys, repo):
    with pytest.raises(SystemExit) as exc:
        main(["-V"])
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("kkv-analysis ")
    assert main(["keys"]) == 0  # no kind: the kinds are listed
    listed = capsys.readouterr().out
    assert "paper_reproduction" in listed and "robust_stability" in listed
    run = subprocess.run([sys.executable, "-m", "kkv_analysis", "--version"], capture_output=True, text=True,
                         cwd=repo, timeout=120)
    assert run.returncode == 0 and run.stdout.startswith("kkv-analysis ")


def test_key_tables_fit_the_terminal_or_run_wide(monkeypatch, capsys):
    from kkv_analysis.studies.keys import keys_of

    rows = keys_of("margins")
    for width in (80, 120):
        lines = _key_lines(rows, width=width)
        assert max(len(x) for x in lines) <= width
    assert len(_key_lines(rows, width=None)) == len(rows) + 1  # --wide: one line per key
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["keys", "margins"]) == 0
    assert max(len(x) for x in capsys.readouterr().out.splitlines()) <= 80
    assert main(["keys", "margins", "--wide"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == len(rows) + 1
    # too narrow for the columns beside the longest key: one record per key, nothing cut, within the width
    from kkv_analysis.studies.keys import KINDS_TEXT

    monte = keys_of("monte_carlo")
    records = _key_lines(monte, width=60)
    assert max(len(x) for x in records) <= 60 and all(k.key in records for k in monte)
    assert main(["describe", str(REPO / "studies" / "margins.toml")]) == 0
    assert max(len(x) for x in capsys.readouterr().out.splitlines()) <= 80
    assert len(KINDS_TEXT) >= 6


def test_signal_csv_columns_are_signal_names_with_units(two_runs):
    """Every column of a run's signal CSV is ``<name> [<unit>]`` and ``res.signal(<name>)`` of the same scenario,
    simulated again here, gives that column (to the CSV's 9 significant digits)."""
    import csv

    import numpy as np

    from kkv_analysis.runs import signal_unit
    from kkv_analysis.scenario import scenario_from_mapping
    from kkv_analysis.simulation import simulate

    paths, _ = two_runs
    record = _metrics(paths[0])
    res = simulate(scenario_from_mapping(record["scenario"], source="test"), engine="compiled")
    with open(paths[0].with_name("a-quick-signals") / "c1_nominal.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    assert len(header) == body.shape[1] > 20
    for j, column in enumerate(header):
        name, unit = column.rsplit(" [", 1)
        assert unit == signal_unit(name) + "]" and unit != "]"
        assert np.allclose(res.signal(name), body[:, j], rtol=1e-8, atol=1e-12), name
    assert {h.rsplit(" [", 1)[1] for h in header} >= {"s]", "deg]", "rad/s]", "rad/s^2]", "1]"}


def test_plot_draws_the_signals_asked_for(short_scenario):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from kkv_analysis.simulation import simulate

    res = simulate(short_scenario, engine="compiled")
    fig = res.plot(["xi_deg", ("omega[0]", "u_norm")])
    top, bottom = fig.axes
    assert [ln.get_label() for ln in top.lines] == ["xi_deg[0]", "xi_deg[1]", "xi_deg[2]"]
    assert [ln.get_label() for ln in bottom.lines] == ["omega[0]", "u_norm"]
    assert top.get_ylabel() == "[deg]" and bottom.get_ylabel() == "[rad/s, rad/s^2]"
    assert fig.get_size_inches()[1] == pytest.approx(2 * 2.0 + 0.6)
    plt.close(fig)
    with pytest.raises(KeyError, match="no signal named 'nope'"):
        res.plot(["nope"])
    tr = res.to_timeresponse(signals=["xi", "xi_d"])
    assert tr.output_labels == ["xi[0]", "xi[1]", "xi[2]", "xi_d[0]", "xi_d[1]", "xi_d[2]"]
    assert len(res.to_timeresponse().output_labels) == len(res.output_names)


def test_a_verdict_changes_only_where_both_inputs_judge_it():
    from kkv_analysis.studies.run_comparison.result import VerdictChange

    same = VerdictChange("c", "claim", ("supported", "supported"), ("r1", "r2"), ((True, True), (True, None)))
    assert not same.changed  # r2 is absent from the second input: nothing to compare there
    holds = VerdictChange("c", "claim", ("supported", "supported"), ("r1",), ((True, False),))
    text = VerdictChange("c", "claim", ("supported", "not supported"), ("r1",), ((None, None),))
    assert holds.changed and text.changed


def test_kkv_render_draws_a_saved_comparison_again(two_runs, tmp_path):
    _, out = two_runs
    pdf = tmp_path / "again.pdf"
    assert main(["--quiet", "render", str(out / "comparison.json"), "--pdf", str(pdf)]) == 0
    text = pypdf.PdfReader(pdf).pages[0].extract_text()
    assert "Bottom line" in text and "controller.k_xi" in text
    assert main(["render", str(out / "comparison.json"), "--pdf", str(out / "comparison.json")]) == 2


def test_the_bottom_line_names_changed_claims_by_their_row_of_table_1():
    """The bottom line names the claims that moved by their row in the verdict table (a reader sees rows, not
    the claims' identifiers): one, two and three rows, written out here."""
    from kkv_analysis.studies.run_comparison.result import _claim_numbers

    assert _claim_numbers([2]) == "claim 2"
    assert _claim_numbers([2, 5]) == "claims 2 and 5"
    assert _claim_numbers([1, 2, 5]) == "claims 1, 2 and 5"
