"""The robust-stability study (kind ``robust_stability``): loading, the verdict's rule at its thresholds, bad
input, the --quick run with its JSON round trip and report, and (slow) the resumable store."""

from __future__ import annotations

import json
import math
import shutil

import pytest

from kkv_analysis.errors import ConfigError
from kkv_analysis.report.typed import result_from_json, result_to_json
from kkv_analysis.studies import load_result, load_study
from kkv_analysis.studies.robust_stability.study import verdict_of
from kkv_analysis.studies.robust_stability.result import MemberRecord, PointResult

from conftest import REPO


def _point(label="p", lower=0.5, upper=0.8, status="analysed", grade="sampled"):
    member = (MemberRecord(upper, {}, {}, 1e-3, 10.0, "", {}) if math.isfinite(upper) else None)
    return PointResult(label, (10.0, 10.0, 0.0), status, "why" if status != "analysed" else "", None, None, None,
                       member, None, (), lower, upper, {"lower": grade, "upper": "counterexample"}, 0)


def test_the_repository_study_loads_the_box_and_the_envelope_corners():
    module, cfg, _ = load_study(REPO / "studies" / "robust_stability.toml")
    assert module.__name__ == "kkv_analysis.studies.robust_stability.study"
    assert [ref for _, ref in cfg.points] == [(10.0, 10.0, 0.0), (0.0, 10.0, -60.0), (0.0, 10.0, 60.0),
                                              (89.0, 10.0, -60.0), (89.0, 10.0, 60.0)]
    # the Monte Carlo box: 43 coordinates (monte_carlo.toml's [distributions], one per element)
    assert len(cfg.parameters) == 43
    inertia = next(p for p in cfg.parameters if p.name == "plant.inertia_scale[2]")
    assert (inertia.nominal, inertia.lo, inertia.hi) == (1.0, 0.8, 1.2)
    dg = next(p for p in cfg.parameters if p.name == "plant.delta_G[1][2]")
    assert (dg.nominal, dg.lo, dg.hi) == (0.0, -0.05, 0.05)  # mode "add" about the nominal 0


def _write(tmp_path, text):
    for name in ("monte_carlo.toml", "margins.toml"):
        shutil.copy(REPO / "studies" / name, tmp_path / name)
    p = tmp_path / "rs.toml"
    p.write_text(text)
    return p


def test_bad_study_files_are_named_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key 'sweeps'"):
        load_study(_write(tmp_path, '[study]\nkind = "robust_stability"\n[[sweeps]]\nname = "x"\n'))
    with pytest.raises(ConfigError, match=r"study.envelope_map = 'nope' is not a \[\[maps\]\] entry of margins.toml"):
        load_study(_write(tmp_path, '[study]\nkind = "robust_stability"\nenvelope_map = "nope"\n'))
    with pytest.raises(ConfigError, match=r"study.monte_carlo = .*missing.toml' is not a file"):
        load_study(_write(tmp_path, '[study]\nkind = "robust_stability"\nmonte_carlo = "missing.toml"\n'))
    with pytest.raises(Exception, match=r"study.envelope_points"):
        load_study(_write(tmp_path, '[study]\nkind = "robust_stability"\nenvelope_points = "edges"\n'))
    with pytest.raises(Exception, match=r"study.vertices"):
        load_study(_write(tmp_path, '[study]\nkind = "robust_stability"\nvertices = -1\n'))


def test_verdict_thresholds_just_inside_and_outside_the_box():
    # a verified unstable member at scale 1 is in the box (|delta| <= 1): not supported, by a counterexample
    v = verdict_of([_point(lower=0.5, upper=1.0)])
    assert (v.verdict, v.grade) == ("not supported", "counterexample")
    # just outside the box: no member of the box shown unstable; the proven part is the scope
    v = verdict_of([_point(lower=0.5, upper=1.0 + 1e-9)])
    assert (v.verdict, v.scope, v.grade) == ("supported only in", "50 % of the box", "sampled")
    # a lower bound of exactly 1 proves the whole box (every member with |delta| <= 1)
    v = verdict_of([_point(lower=1.0, upper=math.inf, grade="bounded")])
    assert (v.verdict, v.grade) == ("supported", "bounded")
    v = verdict_of([_point(lower=1.0 - 1e-9, upper=math.inf, grade="bounded")])
    assert v.verdict == "supported only in"
    # the least upper bound over the points decides; the weakest grade of the lower bounds is the claim's
    v = verdict_of([_point("a", 1.2, math.inf, grade="bounded"), _point("b", 1.1, 1.3, grade="sampled")])
    assert (v.verdict, v.grade) == ("supported", "sampled")
    assert verdict_of([_point(status="nominal_unstable", lower=math.nan, upper=math.nan)]).verdict == "refuted"
    assert verdict_of([_point(status="trim_failed", lower=math.nan, upper=math.nan)]).verdict == "not checkable"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    module, cfg, _ = load_study(REPO / "studies" / "robust_stability.toml")
    out = tmp_path_factory.mktemp("rs")
    return module, module.run(cfg, quick=True, output_dir=out), out


def test_quick_run_bounds_the_nominal_point_from_both_sides(quick):
    _, res, _ = quick
    p = res.nominal
    assert p.status == "analysed" and res.points == ()
    # the verified member: its own re-trimmed loop has a pole in the right half plane, and the stable member
    # found beside it along the same direction lies just below it
    assert p.member is not None and p.member.max_real_pole > 0 and p.upper == p.member.scale
    assert p.stable_below is not None and p.stable_below.max_real_pole < 0 and p.stable_below.scale < p.upper
    assert p.grades["upper"] == "counterexample"
    assert p.family.coverage_grade == "sampled" and p.grades["lower"] in ("sampled", "not_checkable")
    if math.isfinite(p.lower):  # the proven lower bound never exceeds a verified unstable member's scale
        assert p.lower <= p.upper
    assert [r.label for r in res.responses][0] == "nominal"
    assert res.provenance.engine == "compiled"  # the responses' engine, recorded (issue 27)
    f = res.findings()[0]
    assert f.claim_id == "sim.stability_robustness" and f.verdict == res.verdict.verdict
    assert getattr(f, "grade", res.verdict.grade) == res.verdict.grade  # carried once Finding has the field


def test_quick_whole_box_bound_is_checked_from_the_other_side(quick):
    """The whole box's lower bound (every parameter real, in input-scaled coordinates): its remainder covered at
    that scale, the LFT's own destabilising member unstable as a re-trimmed KKV loop, and (the smoke version of
    tests/test_kkv_whole_box.py's dense slow test) three vertices of the box scaled by the bound, re-trimmed and
    re-linearised, stable."""
    import numpy as np

    from kkv_analysis.linear.kkv_uncertain import member_linearisation, scaled_value

    module, res, _ = quick
    p = res.nominal
    assert p.family.box_route == "input_scaled" and p.family.box_channels[0] > 0
    assert p.grades["lower"] == "sampled" and 0.0 < p.box.lower == p.lower <= p.upper
    cov = p.box.verification["kkv_coverage_at_lower"]
    assert cov["scale"] == p.box.lower and cov["holds"] and cov["deviation_norm"] <= cov["block_bound_at_scale"]
    km = p.box.verification["kkv_member"]
    assert km["unstable"] and km["max_real_pole"] > 0 and km["scale"] >= p.box.lower
    _, cfg, _ = load_study(REPO / "studies" / "robust_stability.toml")
    kept = [q for q in cfg.parameters if q.name in {r.name for r in p.family.parameters}]
    rng = np.random.default_rng(2)
    for _ in range(3):
        d = rng.choice([-1.0, 1.0], size=len(kept)) * p.box.lower
        mem = member_linearisation(cfg.base, {q.name: scaled_value(q, float(x)) for q, x in zip(kept, d)},
                                   reference_deg=p.reference_deg, loops=False)
        assert np.max(np.linalg.eigvals(mem.A).real) < 0


def test_quick_result_round_trips_through_json_and_renders(quick, tmp_path):
    module, res, _ = quick
    data = json.loads(json.dumps(result_to_json(res), allow_nan=False))
    assert result_from_json(type(res), data) == res
    path = tmp_path / "robust_stability.json"
    path.write_text(json.dumps(data))
    assert load_result(path) == res
    pdf = module.render(res, tmp_path / "robust_stability.pdf")
    from pypdf import PdfReader

    text = " ".join(page.extract_text() for page in PdfReader(str(pdf)).pages[:1])
    assert "Bottom line" in text and f"{100 * res.nominal.upper:.3g} %" in text


@pytest.mark.slow
def test_an_interrupted_study_resumes_its_points_from_the_store(tmp_path):
    path = _write(tmp_path, '[study]\nkind = "robust_stability"\nvertices = 2\ninterior = 1\ndisk = false\n'
                            'lmi_time_limit_s = 1.0\nresponse_t_final = 5.0\nworkers = 1\n')
    module, cfg, _ = load_study(path)
    out = tmp_path / "out"
    first = module.run(cfg, output_dir=out)
    assert len(first.points) == 4 and first.run_info.resumed == 0
    second = module.run(cfg, output_dir=out)
    # the four envelope points come back from the store (the nominal point always runs again: its responses)
    assert second.run_info.resumed == 4
    assert second.points == first.points and second.verdict == first.verdict


@pytest.mark.parametrize(("states", "channels", "over"), [
    (46, 64, ()), (46, 65, ("channels",)), (96, 30, ()), (97, 30, ("states",)), (97, 65, ("channels", "states"))])
def test_an_analysis_over_the_size_limit_is_told_in_words_at_the_limit(states, channels, over):
    """The report's words for the proof's size limit (96 states, 64 channels: kkv_analysis.linear.uncertain's
    LFT_MAX_STATES and LFT_MAX_CHANNELS) name what is beyond it: nothing at the limit, each one just outside."""
    from kkv_analysis.studies.robust_stability.report import error_words

    words = error_words(f"ParameterError: usys: {states} states and {channels} uncertainty channels; the documented "
                        "limit is LFT_MAX_STATES = 96 states and LFT_MAX_CHANNELS = 64 channels")
    assert ("beyond the 64 the proof handles" in words) == ("channels" in over)
    assert ("beyond the 96 the proof handles" in words) == ("states" in over)
    assert words.endswith("so no bound was attempted for it") and "LFT_MAX" not in words
    other = error_words("ValueError: something else")
    assert "kept in the result's JSON" in other and "ValueError" not in other


def test_a_point_runs_on_one_blas_thread_and_gives_the_threads_back(monkeypatch):
    from threadpoolctl import threadpool_info, threadpool_limits

    import kkv_analysis.studies.robust_stability.study as rs

    def blas_threads():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    monkeypatch.setattr(rs, "_analyse_point", lambda job: (job, blas_threads()))
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        job, inside = rs.analyse_point("job")
        assert job == "job" and inside and set(inside) == {rs.POINT_BLAS_THREADS}
        assert blas_threads() == before  # restored when the point is done
