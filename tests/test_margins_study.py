"""The margins study: loading, the envelope logic, the CLI smoke run (PDF + JSON + CSV)."""

from __future__ import annotations

import csv
import json
import math
import tomllib
from pathlib import Path

import pypdf
import pytest

from kkv_analysis.cli import main
from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.linear.operating_point import WORST_KEYS
from kkv_analysis.studies import load_study
from kkv_analysis.studies.margins import study as study

REPO = Path(__file__).resolve().parents[1]

SMALL = """
[study]
kind = "margins"
title = "small margins study"
sigmas = [0.0, 1.0]
workers = {workers}
nominal_deg = [10.0, 10.0, 0.0]
[study.frequency]
min = 1e-3
max = 1e3
points = 81
quick_points = 41
[study.frequency_check]
omega = [10.0, 40.0]
quick_omega = [40.0]
input_amplitude = 1e-4
output_amplitude_deg = 0.005
[study.thresholds]
disk_alpha = 0.2
gain_margin_db = 2.0

[[sweeps]]
name = "observer k_d"
parameter = "observer.k_d"
values = [0.1, 1.0, 3.0]
quick_values = 3

[[sweeps]]
name = "pitch"
parameter = "reference.pitch_deg"
values = {{start = 0.0, stop = 80.0, num = 2}}

[[sweeps]]
name = "slope"
parameter = "actuator.a"
abscissa = "dg_du"
values = [0.0, 2.0]

[[alternatives]]
name = "dobc"
overrides = {{ method = "dobc" }}

[[maps]]
name = "k_d and roll"
x = {{parameter = "observer.k_d", values = [0.1, 1.0]}}
y = {{parameter = "reference.roll_deg", values = [0.0, 30.0]}}
"""


def _load(text: str, name: str = "m.toml"):
    return study.load(tomllib.loads(text), name)


def test_repository_study_file_loads():
    module, cfg, _ = load_study(REPO / "studies" / "margins.toml")
    assert module is study
    assert cfg.frequency[2] >= 121 and 0.0 in cfg.sigmas
    names = {s.name for s in cfg.sweeps}
    assert {"pitch", "yaw", "roll", "outer-loop gain", "inner-loop gain", "integral-law gain", "actuator slope"} <= names
    assert {"reference.pitch_deg", "reference.yaw_deg", "reference.roll_deg", "controller.k_xi", "controller.k_omega",
            "controller.k_3", "actuator.a", "observer.k_d"} <= {s.parameter for s in cfg.sweeps}
    pitch = next(s for s in cfg.sweeps if s.parameter == "reference.pitch_deg")
    assert max(pitch.values) >= 85.0 and min(pitch.values) == 0.0
    assert cfg.thresholds == {"gain_margin_db": 6.0, "phase_margin_deg": 45.0, "disk_alpha": 0.5,
                              "delay_margin_s": 0.005}


@pytest.mark.parametrize("edit, error, match", [
    (lambda t: t.replace('title = "small margins study"', 'title = "x"\ncolour = 1'), ConfigError, "study.colour"),
    (lambda t: t.replace("values = [0.1, 1.0, 3.0]", "values = [0.1, -1.0]"), ParameterError,
     r"sweeps\[0\] \(observer.k_d = -1\).*k_d"),
    (lambda t: t.replace('parameter = "observer.k_d"', 'parameter = "reference.offset_deg"'), ParameterError,
     "trim reference is constant"),
    (lambda t: t.replace('parameter = "observer.k_d"', 'parameter = "observer.nonsense"'), ConfigError, "nonsense"),
    (lambda t: t.replace("values = [0.1, 1.0, 3.0]", 'values = "many"'), ParameterError, "non-empty list"),
    (lambda t: t.replace("values = {start = 0.0, stop = 80.0, num = 2}", "values = {start = 0.0, stop = 95.0, num = 2}"),
     ParameterError, r"\|pitch\| < 90"),
    (lambda t: t.replace('name = "pitch"', 'name = "observer k_d"'), ConfigError, "unique"),
    (lambda t: t.replace("disk_alpha = 0.2", "disk_alpha = -0.2"), ParameterError, "study.thresholds.disk_alpha"),
    (lambda t: t.replace("sigmas = [0.0, 1.0]", "sigmas = [0.0, 7.0]"), ParameterError, r"sigmas.*\[-2, 2\]"),
    (lambda t: t.replace("workers = 1", "workers = 0"), ParameterError, "study.workers"),
    (lambda t: t.replace("points = 81", "points = 2"), ParameterError, "study.frequency.points"),
    (lambda t: t.replace("quick_omega = [40.0]", "quick_omega = [-40.0]"), ParameterError,
     r"study.frequency_check.quick_omega\[0\]"),
    (lambda t: t.replace("quick_omega = [40.0]", "channels = [0, 3]"), ParameterError,
     "study.frequency_check.channels.*0, 1, 2"),
    (lambda t: t.replace("input_amplitude = 1e-4", ""), ConfigError, "study.frequency_check.input_amplitude"),
    (lambda t: t.replace("quick_omega = [40.0]", "colour = 1"), ConfigError, "study.frequency_check.colour"),
    (lambda t: t.replace("output_amplitude_deg = 0.005", "output_amplitude_deg = 0"), ParameterError,
     "study.frequency_check.output_amplitude_deg"),
    (lambda t: t.replace('abscissa = "dg_du"', 'abscissa = "slope"'), ParameterError, "abscissa"),
    (lambda t: t.replace('overrides = { method = "dobc" }', 'overrides = { method = "dobc", dobc = { k_3 = 3.0 } }'),
     ConfigError, "gain_rule = 'matched'"),
    (lambda t: t.replace('overrides = { method = "dobc" }', 'overrides = { method = "pid" }'), ParameterError, "pid"),
    (lambda t: t.replace('y = {parameter = "reference.roll_deg"', 'y = {parameter = "observer.k_d"'), ConfigError,
     "x and y must be different"),
    (lambda t: t.replace('y = {parameter = "reference.roll_deg", values = [0.0, 30.0]}', ''), ConfigError,
     r"missing key 'maps\[0\].y'"),
    (lambda t: t.replace("values = [0.1, 1.0]}", "values = [0.1, 0.0, -3.0]}"), ParameterError,
     r"maps\[0\] \(observer.k_d = -3, reference.roll_deg = 0\)"),
])
def test_bad_study_files_name_key_value_and_domain(edit, error, match):
    with pytest.raises(error, match=match):
        _load(edit(SMALL.format(workers=1)))


def test_envelope_logic_on_constructed_values():
    worst = {k: 1.0 for k in WORST_KEYS}
    th = {"disk_alpha": 0.5, "gain_margin_db": 6.0}
    crit = study.criteria_of(worst, th)
    # gain margins (1 dB) fail 6 dB, disk margins (1.0) pass 0.5, phase and delay are not thresholded
    assert {k for k, ok in crit.items() if not ok} == {"gain_margin_db_input", "gain_margin_db_output"}
    assert not any(k.startswith(("phase", "delay")) for k in crit)
    assert study.criteria_of({**worst, "disk_alpha_input_output": None}, th) is None
    assert study.envelope_intervals([0, 1, 2, 3, 4, 5], [False, True, True, False, True, False]) == [(1, 2), (4, 4)]
    assert study.envelope_intervals([0, 1], [True, True]) == [(0, 1)]
    assert study.envelope_intervals([0, 1], [False, False]) == []


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("margins")
    path = out / "small.toml"
    path.write_text(SMALL.format(workers=2))  # the pool path
    assert main(["run", str(path), "--quick", "--output", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def run_pdf_pages(small_run) -> list[str]:
    """The text of each page of the small run's PDF, extracted once (pypdf takes seconds per extraction); the
    PDF of ``kkv render`` of the saved JSON has the same bytes (asserted where a test reads it through this)."""
    return _pdf_text(small_run / "small-quick.pdf")


def test_quick_run_writes_pdf_json_and_csv(small_run, run_pdf_pages):
    out = small_run
    text = "".join(run_pdf_pages)
    assert "Findings" in text and "Envelope" in text and "Sweep: observer k_d" in text
    res = json.loads((out / "small-quick.json").read_text())
    assert res["study"]["quick"] and res["settings"]["sigmas"] == [0.0]  # --quick: balanced skew only
    assert res["settings"]["frequency"]["points"] == 41
    sweeps = {s["name"]: s for s in res["sweeps"]}
    assert [p["value"] for p in sweeps["observer k_d"]["points"]] == [0.1, 1.0, 3.0]
    for rec in [res["nominal"]] + [p for s in res["sweeps"] for p in s["points"]]:
        # per operating point: trim residual, nominal stability, every margin with its frequency
        assert rec["status"] == "stable" and rec["trim"]["residual_inf"] < 1e-9
        assert rec["max_real_pole"] < 0
        for c in rec["input"]["classical"] + rec["output"]["classical"]:
            for key, freq in (("gain_margin_upper", "gain_margin_upper_frequency"),
                              ("gain_margin_lower", "gain_margin_lower_frequency"),
                              ("phase_margin_deg", "phase_margin_frequency"),
                              ("delay_margin_s", "delay_margin_frequency")):
                assert c[key] is not None and freq in c
        for d in rec["input"]["disk"]["sigma=0"]["loop_at_a_time"] + [rec["output"]["disk"]["sigma=0"]["multi_loop"]]:
            assert d["alpha"] > 0 and d["frequency"] is not None
        assert rec["input_output"]["sigma=0"]["alpha"] > 0
        # the envelope flag is exactly "every thresholded criterion holds"
        crit = study.criteria_of(rec["worst"], res["thresholds"])
        assert rec["in_envelope"] == all(crit.values())
        assert rec["failing"] == [k for k, ok in crit.items() if not ok]
        assert {c["margin"]: c["holds"] for c in rec["criteria"]} == crit  # one criterion record per threshold
        assert all(c["value"] == rec["worst"][c["margin"]] for c in rec["criteria"])
    kd = sweeps["observer k_d"]
    inside = [p["in_envelope"] for p in kd["points"]]
    assert any(inside) and not all(inside)  # the thresholds cut this sweep: the envelope is not vacuous
    assert kd["envelope"] == [list(iv) for iv in study.envelope_intervals([p["x"] for p in kd["points"]], inside)]
    # the slope sweep is plotted against the slope measured at trim
    slope = sweeps["slope"]
    assert slope["abscissa"] == "dg_du"
    for p in slope["points"]:
        assert p["x"] == pytest.approx(min(p["trim"]["dg_du"]))
    # the map: every (x, y) pair; its (k_d = 1, roll = 0) point is the sweep's k_d = 1 point (same scenario)
    m = res["maps"][0]
    assert m["x_values"] == [0.1, 1.0] and m["y_values"] == [0.0, 30.0] and len(m["points"]) == 4
    assert m["inside"] == sum(p["in_envelope"] for p in m["points"])
    same = next(p for p in m["points"] if p["x"] == 1.0 and p["y"] == 0.0)
    assert same["reference_deg"] == [10.0, 10.0, 0.0]
    for k in WORST_KEYS:
        assert same["worst"][k] == pytest.approx(sweeps["observer k_d"]["points"][1]["worst"][k], rel=1e-12)
    rolled = next(p for p in m["points"] if p["y"] == 30.0)
    assert rolled["reference_deg"] == [10.0, 10.0, 30.0]
    # the alternative: the DOBC at the nominal attitude, with the matched gains
    alt = res["alternatives"][0]
    assert alt["method"] == "dobc" and alt["record"]["status"] == "stable"
    assert alt["record"]["reference_deg"] == [10.0, 10.0, 0.0]
    assert alt["record"]["worst"]["disk_alpha_multi_input"] != res["nominal"]["worst"]["disk_alpha_multi_input"]
    rows = list(csv.DictReader((out / "small-quick-points.csv").open()))
    assert len(rows) == 1 + 3 + 2 + 2 + 4 + 1
    assert rows[0]["sweep"] == "nominal" and float(rows[0]["trim_residual"]) < 1e-9
    assert all(math.isfinite(float(r["disk_alpha_input_output"])) for r in rows)


@pytest.fixture(scope="module")
def serial_result():
    """The small study run in this process (workers = 1): the typed result itself, not its files."""
    return study.run(_load(SMALL.format(workers=1)), quick=True)


TINY = """
[study]
kind = "margins"
title = "tiny margins study"
workers = 1
nominal_deg = [10.0, 10.0, 0.0]
[study.frequency]
min = 1e-3
max = 1e3
points = 41
quick_points = 21

[[sweeps]]
name = "observer k_d"
parameter = "observer.k_d"
values = [0.3, 3.0]
"""


def _public(result, tmp_path, name: str) -> dict:
    """The result as its JSON file says it (wall times are not in it)."""
    from kkv_analysis.report import write_json
    from kkv_analysis.studies.runner import public_json

    path = tmp_path / f"{name}.json"
    write_json(path, public_json(result))
    return json.loads(path.read_text())


def _records(res: dict) -> dict:
    return {k: res[k] for k in ("nominal", "sweeps", "maps", "alternatives", "settings", "thresholds")}


def test_the_local_cluster_run_gives_the_serial_run_records_exactly(small_run, serial_result, tmp_path):
    """workers = 2 runs the points on a local dask cluster (the CLI run); every record, every margin and its
    frequency, is the serial run's to the last bit."""
    pooled = json.loads((small_run / "small-quick.json").read_text())
    assert _records(pooled) == _records(_public(serial_result, tmp_path, "serial"))


def test_an_existing_scheduler_runs_the_points(tmp_path):
    """``scheduler=`` (``kkv run --scheduler``): the points run on that cluster, even with workers = 1, and the
    records are those of the run in this process."""
    from distributed import Client, LocalCluster

    cfg = _load(TINY)
    serial = study.run(cfg, quick=True)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        remote = study.run(cfg, quick=True, scheduler=cluster.scheduler.address)
        ran = client.run_on_scheduler(lambda dask_scheduler: sorted(dask_scheduler.task_prefixes))
    assert "analyse_remote" in ran  # (dask drops the leading underscore) the sweep's two points were tasks of that scheduler
    assert _records(_public(remote, tmp_path, "remote")) == _records(_public(serial, tmp_path, "serial"))


def test_a_malformed_scheduler_address_is_a_named_error():
    with pytest.raises(ParameterError, match="--scheduler"):
        study.run(_load(TINY), quick=True, scheduler="not an address!")


def test_serial_and_pool_runs_agree(small_run, serial_result):
    pooled = json.loads((small_run / "small-quick.json").read_text())
    serial = serial_result
    assert isinstance(serial, study.RESULT_TYPE)
    assert len(pooled["sweeps"]) == len(serial.sweeps)
    for a, b in zip(pooled["sweeps"], serial.sweeps):
        assert len(a["points"]) == len(b.points)
        for pa, pb in zip(a["points"], b.points):
            for k in WORST_KEYS:
                assert pa["worst"][k] == pytest.approx(pb.worst[k], rel=1e-12), (a["name"], k)


def test_json_round_trip_gives_the_same_result_and_the_same_pdf_bytes(serial_result, small_run, rendered_again,
                                                                      run_pdf_pages, tmp_path):
    # the contract: load_result of the written JSON equals the result (every record, NaN fields included), and
    # rendering the loaded result gives the bytes of rendering the original (the nominal figures are drawn
    # from the models saved in the JSON). The rendering half reuses the two renders the module already makes:
    # the CLI run's PDF (rendered from the run's own result) and ``kkv render`` of its saved JSON alone; the
    # serial result is that run's, record for record (the local-cluster test below)
    from kkv_analysis.studies.runner import public_json
    from kkv_analysis.report import write_json
    from kkv_analysis.studies import load_result

    path = tmp_path / "small.json"
    write_json(path, public_json(serial_result))
    loaded = load_result(path)
    assert type(loaded) is study.RESULT_TYPE
    assert loaded == serial_result
    assert loaded.nominal_models is not None and loaded.nominal_models == serial_result.nominal_models
    assert loaded.timings is None and serial_result.timings is not None  # wall times stay out of the JSON
    assert rendered_again.read_bytes() == (small_run / "small-quick.pdf").read_bytes()
    assert "Bode plots" in "".join(run_pdf_pages)  # the text of those bytes
    # the frequency-response check at the nominal trim: in the result, through the JSON, and in the report
    fc = serial_result.frequency_check
    assert fc is not None and loaded.frequency_check == fc
    assert fc.omega == (40.0,) and [(lp.point, lp.channel) for lp in fc.loops] == [("input", 0), ("output", 0)]
    assert 0.0 < fc.max_relative_error < 0.1 and fc.describes  # at 40 rad/s the loop is linear to 0.3 %
    assert "Frequency response of the nonlinear loop" in "".join(run_pdf_pages)


@pytest.fixture(scope="module")
def rendered_again(small_run, tmp_path_factory):
    """``kkv render`` of the small run's saved JSON (the JSON alone, through the CLI): the PDF's path."""
    pdf = tmp_path_factory.mktemp("again") / "again.pdf"
    assert main(["render", str(small_run / "small-quick.json"), "--pdf", str(pdf)]) == 0
    return pdf


def test_kkv_render_of_the_saved_json_writes_the_run_pdf_bytes(small_run, rendered_again):
    # rendered again from its JSON, the report has the bytes of the run's (so two renders agree, and the run's
    # render used nothing the JSON does not hold)
    assert rendered_again.read_bytes() == (small_run / "small-quick.pdf").read_bytes()


def test_nominal_models_rebuild_the_loops_of_the_analysis(serial_result):
    # the saved models give back the loop the margins were measured on: the input disk margin recomputed from
    # them (an independent call of the margin function on the rebuilt loop) is the record's
    import numpy as np

    from kkv_analysis.linear import margins as mg

    models = serial_result.nominal_models
    L_i, L_o = models.loops()
    w = np.asarray(serial_result.settings.frequency.values)
    assert mg.disk_margin(L_i, loop="mimo", omega=w).alpha == pytest.approx(
        serial_result.nominal.input.balanced().multi_loop.alpha, rel=1e-9)
    assert mg.disk_margin(L_o, loop="mimo", omega=w).alpha == pytest.approx(
        serial_result.nominal.output.balanced().multi_loop.alpha, rel=1e-9)
    assert len(models.poles()) == serial_result.nominal.n_poles
    assert np.max(models.poles().real) == serial_result.nominal.max_real_pole


def test_nominal_gang_of_four_norms_bound_the_grids_peaks(serial_result, run_pdf_pages):
    # the computed H-infinity norms are sups: never below the grid's peaks of sigma_max(S) and sigma_max(T)
    # (the record's SigmaData, which a coarse grid can put far below the resonance), and met by an independent
    # dense evaluation of sigma_max((I + L(jw))^-1) from the saved loops around each peak; the report shows them
    import numpy as np

    g = serial_result.nominal_models.norms
    nom = serial_result.nominal
    L_i, L_o = serial_result.nominal_models.loops()
    for name, rec, L in (("S_i", nom.input, L_i), ("S_o", nom.output, L_o)):
        n = g.norm(name)
        assert n.norm >= rec.peak_sigma_S * (1 - 1e-12)
        w = np.linspace(0.995 * n.peak_frequency, 1.005 * n.peak_frequency, 20_001)
        Lj = np.moveaxis(np.asarray(L(1j * w)), -1, 0)
        S = np.linalg.inv(np.eye(L.ninputs)[None] + Lj)
        dense = np.linalg.svd(S, compute_uv=False)[:, 0].max()
        assert dense <= n.norm * (1 + 1e-9) and dense == pytest.approx(n.norm, rel=1e-5)
    assert g.norm("T_o").norm >= nom.output.peak_sigma_T * (1 - 1e-12)
    assert any("The gang of four at the nominal point" in page for page in run_pdf_pages)




@pytest.mark.slow
def test_full_repository_study(tmp_path):
    # the full study: every point of every sweep, map and alternative, three skews, 241 frequencies
    assert main(["run", str(REPO / "studies" / "margins.toml"), "--output", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "margins.json").read_text())  # a full run's outputs have no -quick suffix
    _, cfg, _ = load_study(REPO / "studies" / "margins.toml")
    assert res["settings"]["sigmas"] == [0.0, 1.0, -1.0] and res["settings"]["frequency"]["points"] == 241
    assert [len(s["points"]) for s in res["sweeps"]] == [len(s.values) for s in cfg.sweeps]
    assert [len(m["points"]) for m in res["maps"]] == [len(m.x_values) * len(m.y_values) for m in cfg.maps]
    every = [res["nominal"]] + [p for s in res["sweeps"] for p in s["points"]] + [
        p for m in res["maps"] for p in m["points"]] + [a["record"] for a in res["alternatives"]]
    for rec in every:
        assert rec["status"] in ("stable", "unstable", "trim_failed")
        if rec["status"] == "stable":
            assert rec["trim"]["residual_inf"] < 1e-9 and rec["pole_check"]["input"]["passed"]
            assert set(rec["input"]["disk"]) == {"sigma=0", "sigma=1", "sigma=-1"}
        else:
            assert rec["diagnosis"] and all(v is None for v in rec["worst"].values())
    rows = list(csv.DictReader((tmp_path / "margins-points.csv").open()))
    assert len(rows) == len(every)


def test_report_renders_from_the_saved_json(small_run, rendered_again, run_pdf_pages):
    # the JSON alone makes the report, and its statements do not depend on the key order a JSON round trip
    # imposes (the mode's blocks are ranked by share)
    assert rendered_again.read_bytes() == (small_run / "small-quick.pdf").read_bytes()
    text = "".join(run_pdf_pages)  # the text of those bytes
    assert "participation factors lie in observer" in text
    assert "(observer)" in text  # the alternatives table's mode column


def test_nominal_models_cross_check_from_the_mat_file(small_run):
    # rebuild the loop from the exported matrices alone (scipy.io.loadmat), with the documented sign:
    # the negative-feedback controller is C = -K, L_i = C P. Its closed-loop poles must be those of the
    # linearised loop the study analysed, and its input disk margin the study's.
    import control
    import numpy as np
    from scipy.io import loadmat

    from kkv_analysis.linear import margins as mg

    m = loadmat(small_run / "small-quick-nominal-lti.mat")
    P = control.ss(m["P_A"], m["P_B"], m["P_C"], m["P_D"])
    K = control.ss(m["K_A"], m["K_B"], m["K_C"], m["K_D"])
    assert P.ninputs == 3 and P.noutputs == 6 and K.ninputs == 6 and K.noutputs == 3
    assert [str(np.ravel(x)[0]) for x in np.ravel(m["P_inputs"])] == ["u[0]", "u[1]", "u[2]"]  # cell array
    Li = (-K) * P
    res = json.loads((small_run / "small-quick.json").read_text())
    nom = res["nominal"]
    assert np.all(mg.closed_loop_poles(Li).real < 0) and len(mg.closed_loop_poles(Li)) == nom["n_poles"]
    w = np.logspace(-3, 3, 41)
    assert mg.disk_margin(Li, loop="mimo", omega=w).alpha == pytest.approx(
        nom["input"]["disk"]["sigma=0"]["multi_loop"]["alpha"], rel=1e-9)


def _pdf_text(path) -> list[str]:
    return [p.extract_text() for p in pypdf.PdfReader(path).pages]


def test_report_page_one_is_the_bottom_line_and_the_verdict_table(small_run, run_pdf_pages):
    # page 1: the bottom line with the nominal numbers (as the JSON has them, formatted as the report formats
    # numbers) and one verdict row per reduced margin; the thresholds and verdicts are the study's own
    from kkv_analysis.report import fmt
    from kkv_analysis.studies.margins.report import CRITERIA_TEXT

    res = json.loads((small_run / "small-quick.json").read_text())
    page1 = " ".join(run_pdf_pages[0].split())
    tight = page1.replace(" ", "")  # text extraction drops the spaces inside math
    w = res["nominal"]["worst"]
    assert "Bottom line" in page1
    assert f"={fmt(float(w['gain_margin_db_input']), 3)}dB" in tight
    assert f"={fmt(float(w['phase_margin_deg_input']), 3)}°" in tight
    for key, (text, _, _) in CRITERIA_TEXT.items():
        assert text in page1
    n_fail = page1.count("fails")
    nl = res.get("nonlinear_delay")  # the nonlinear delay margin's row fails when the loop is lost below the threshold
    th_delay = res["thresholds"].get("delay_margin_s")
    nl_fails = int(nl is not None and th_delay is not None and nl["holds_at_s"] < th_delay)
    assert n_fail == len(res["nominal"]["failing"]) + page1.count('"fails"') + nl_fails  # the caption quotes it once


def test_largest_sample_period_beside_twice_the_delay_margin(small_run, run_pdf_pages, serial_result):
    # the sampled observer and law (hardware.sample_period_s) bisected on the nonlinear delay margin's run; its
    # linear estimate is twice the linear delay margin (a ZOH's mean delay T / 2), searched up to 4 times that
    res = json.loads((small_run / "small-quick.json").read_text())
    nl, sp = res["nonlinear_delay"], res["largest_sample_period"]
    assert sp["linear_s"] == 2.0 * nl["linear_s"] and sp["upper_s"] == 4.0 * sp["linear_s"]
    assert sp["fails_at_s"] is not None and 0.0 < sp["fails_at_s"] - sp["holds_at_s"] <= sp["tolerance_s"] == 1e-4
    page1 = " ".join(run_pdf_pages[0].split())
    assert "largest sample period of the observer and the law" in page1
    assert serial_result.largest_sample_period is not None  # and the round trip test compares the typed records
    ev = [e for f in serial_result.findings() for e in f.evidence if "largest sample period" in e.item]
    assert len(ev) == 1 and "sample period of" in ev[0].text


def test_report_has_no_raw_values_or_timings(small_run, run_pdf_pages):
    # no Python literals, raw non-finite numbers, plain-text operators or "see the JSON" in the PDF; no wall times
    # in the PDF or the JSON (that the saved JSON renders to the run's bytes: the kkv render test above)
    import re

    text = " ".join(run_pdf_pages)
    for raw in ("nan", "inf", "None", "True", "False", "+-", ">=", "see the JSON", "wall time", "time per point"):
        assert not re.search(r"(?<![A-Za-z_])" + re.escape(raw) + r"(?![A-Za-z_])", text), raw
    # no raw keys or state names (snake_case or dotted ids): the only ones are the names the study file gives
    # (a sweep called "observer k_d", a map "k_d and roll"), the study file's name and "e.g."
    # the configuration section lists the study file's own keys on purpose (what a user writes in the TOML)
    start = text.rindex("How every operating point was analysed")
    end = text.rindex("Reconstructions and deviations from the paper")
    assert start < end
    names = (text[:start] + text[end:]).replace("observer k_d", "").replace("k_d and roll", "")
    ids = set(re.findall(r"\b[A-Za-z]+(?:_[A-Za-z0-9]+)+\b|\b[A-Za-z]+\.[A-Za-z_]+\b", names))
    assert ids <= {"e.g", "small.toml"}, ids
    src = (small_run / "small-quick.json").read_text()
    assert not re.search(r'"(elapsed_s|wall_s|timings_s|point_s_mean|point_s_max|timings)"', src)


@pytest.mark.parametrize("factor, meets", [(1.0, True), (1.0 + 1e-9, True), (1.0 - 1e-9, False)])
def test_criteria_every_thresholded_margin_and_the_threshold_itself(factor, meets):
    """A margin *meets* its threshold when it is at least the threshold (the envelope of the module docstring).

    Thresholds for gain and disk margins only: phase and delay margins (which come between them in
    WORST_KEYS) are skipped, and every key after them is still judged. The gain margins are well above
    6 dB; the five disk margins sit at factor * 0.5: at the threshold and just above they meet it, just
    below they do not.
    """
    th = {"gain_margin_db": 6.0, "disk_alpha": 0.5}
    worst = {k: (10.0 if k.startswith("gain") else 3.0 if k.startswith(("phase", "delay")) else 0.5 * factor)
             for k in WORST_KEYS}
    crit = study.criteria_of(worst, th)
    gain = {"gain_margin_db_input", "gain_margin_db_output"}
    disk = {"disk_alpha_lat_input", "disk_alpha_lat_output", "disk_alpha_multi_input", "disk_alpha_multi_output",
            "disk_alpha_input_output"}
    assert set(crit) == gain | disk
    assert crit == {k: (True if k in gain else meets) for k in gain | disk}


def test_to_pandas_has_the_rows_of_the_points_csv(small_run):
    import csv

    from kkv_analysis.studies import load_result

    df = load_result(small_run / "small-quick.json").to_pandas()
    rows = list(csv.DictReader((small_run / "small-quick-points.csv").open()))
    assert len(df) == len(rows) == 1 + 3 + 2 + 2 + 4 + 1
    assert list(df["sweep"]) == [r["sweep"] for r in rows]
    assert df.loc[0, "sweep"] == "nominal"
    for k in ("disk_alpha_input_output", "gain_margin_db_input"):
        assert df[k].tolist() == pytest.approx([float(r[k]) for r in rows], rel=1e-9)
