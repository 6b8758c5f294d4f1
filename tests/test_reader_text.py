"""Reader text of the reports (issue 27): no code identifiers or ASCII math, and the engine stated is the one run.

Every PDF's text is scanned for the patterns of ``tests/reader_text_forbidden.txt`` (kept beside this file:
snake_case and CONSTANT identifiers, dotted keys, Python literals, carets, ``**``, ``<=``, spelled Greek letters,
``(∂g)/(∂u)``), and the engine a report states in its provenance table is the engine its result's provenance
records. The default run scans reports drawn from constructed results (the paper study, the comparison, the
overview and the robust-stability study); the slow test runs every study of the overview ``--quick`` and scans all
six PDFs.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pypdf
import pytest

from kkv_analysis.studies.common import ENGINE_WORDS

FORBIDDEN_FILE = Path(__file__).with_name("reader_text_forbidden.txt")


def forbidden_patterns() -> list[tuple[str, re.Pattern]]:
    """The (name, pattern) pairs of the list beside this file (``#`` lines are comments)."""
    out = []
    for line in FORBIDDEN_FILE.read_text(encoding="utf-8").splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        name, pattern = line.split("\t")
        out.append((name, re.compile(pattern)))
    return out


def pdf_text(path: Path) -> str:
    return " ".join(" ".join((p.extract_text() or "").split()) for p in pypdf.PdfReader(path).pages)


def offences(text: str) -> dict[str, list[str]]:
    """Every forbidden pattern found in ``text``, with the matches (empty when the text is clean)."""
    found = {}
    for name, rx in forbidden_patterns():
        hits = sorted({m.group(0) for m in rx.finditer(text)})
        if hits:
            found[name] = hits
    return found


def stated_engine(text: str) -> str:
    """The engine a report's provenance table names (the words of :data:`ENGINE_WORDS`), as its key."""
    bare = re.sub(r"\s+", "", text)  # a table cell may wrap the words anywhere
    hits = [k for k, words in ENGINE_WORDS.items() if re.sub(r"\s+", "", f"simulation engine {words}") in bare]
    assert len(hits) == 1, f"expected one stated engine, found {hits}"
    return hits[0]


@pytest.mark.parametrize(("text", "name"), [
    ("the run stopped with band_left at 5 s", "snake_case identifier"),
    ("at most limits.MAX_RBF_NODES nodes", "constant name"),
    ("inertia in kg m^2", "caret power"),
    ("the constant Delta G", "spelled Greek letter"),
    ("where (∂g)/(∂u) vanishes", "bracketed quotient"),
    ("holds: True", "Python literal"),
    ("a value <= 1", "ASCII comparison"),
])
def test_each_pattern_catches_its_class(text, name):
    assert name in offences(text)


@pytest.mark.parametrize("text", [
    "every drawn value is in monte_carlo-samples.csv and the study file is proof_audit.toml",
    "the inertia in kg·m², the constant ΔG, where ∂g/∂u vanishes, a value ≤ 1, the partial derivatives",
])
def test_clean_reader_text_passes(text):
    assert offences(text) == {}


@pytest.fixture(scope="module")
def constructed_pdfs(tmp_path_factory):
    """Three reports drawn from constructed results (no simulation), each with the engine its provenance records."""
    from kkv_analysis.scenario import Scenario
    from kkv_analysis.studies.method_comparison import report as comparison_report
    from kkv_analysis.studies.overview import study as overview
    from kkv_analysis.studies.paper_reproduction import report as paper_report
    from tests.paper_results import make_result, make_run
    from tests.test_comparison_report import reviewer_case
    from tests.test_overview import _result
    from tests.test_report_bottom_lines import _with_signals

    tmp = tmp_path_factory.mktemp("reader")
    scen = Scenario().to_dict()
    paper = make_result(make_run("C1 nominal"), make_run("V2 raw square waves only", group="variant", success=False))
    paper = dataclasses.replace(paper, runs=tuple(dataclasses.replace(r, scenario=scen) for r in paper.runs),
                                provenance=dataclasses.replace(paper.provenance, engine="interconnect"))
    cmp = reviewer_case()
    cmp = dataclasses.replace(cmp, provenance=dataclasses.replace(cmp.provenance, engine="compiled"))
    return {
        "paper": (paper_report.render(_with_signals(paper), tmp / "paper.pdf"), "interconnect"),
        "comparison": (comparison_report.render(cmp, tmp / "comparison.pdf"), "compiled"),
        "overview": (overview.render(_result(["supported only in"] * 15), tmp / "overview.pdf"), None),
    }


@pytest.mark.parametrize("which", ["paper", "comparison", "overview"])
def test_constructed_reports_have_clean_reader_text(constructed_pdfs, which):
    pdf, _ = constructed_pdfs[which]
    assert offences(pdf_text(pdf)) == {}


@pytest.mark.parametrize("which", ["paper", "comparison"])
def test_the_engine_a_report_states_is_its_provenance_engine(constructed_pdfs, which):
    pdf, engine = constructed_pdfs[which]
    assert stated_engine(pdf_text(pdf)) == engine


@pytest.mark.slow
def test_every_quick_report_has_clean_reader_text_and_states_its_engine(repo, tmp_path):
    """All six reports of the overview at ``--quick`` (each study's smoke version): clean text, and each
    simulating study's stated engine is the one its JSON's provenance records."""
    from kkv_analysis.studies import load_study
    from kkv_analysis.studies.runner import run_study

    module, cfg, _ = load_study(repo / "studies" / "overview.toml")
    run_study(module, cfg, repo / "studies" / "overview.toml", tmp_path, quick=True)
    pdfs = sorted(tmp_path.glob("*.pdf"))
    assert len(pdfs) == 6, [p.name for p in pdfs]
    for pdf in pdfs:
        text = pdf_text(pdf)
        assert offences(text) == {}, pdf.name
        data = json.loads(pdf.with_suffix(".json").read_text(encoding="utf-8"))
        if data["kind"] != "overview":
            assert stated_engine(text) == data["provenance"]["engine"], pdf.name


def robust_stability_case(corners_too: bool = True):
    """A robust-stability result built as the ``--quick`` run ends (no analysis run): both lower-bound analyses
    stopped (the whole box's LFT over the proof's size limit, the exact sub-box over its time limit: the messages
    :func:`kkv_analysis.linear.robust._check_size` and :mod:`kkv_analysis.studies.time_limit` write), a verified
    member, the disk margins stopped likewise, every kind of parameter the box holds (indexed, scalar, with a unit
    with a power) and every reason an entry is left out."""
    from kkv_analysis.report.typed import Provenance
    from kkv_analysis.studies.robust_stability import result as R

    size = ("ParameterError: usys: {} states and {} uncertainty channels; the documented limit is LFT_MAX_STATES = "
            "96 states and LFT_MAX_CHANNELS = 64 channels")
    params = (R.ParameterRecord("plant.chi_eta_gain", "1/s", 1.0, 0.0, 3.0, "exact"),
              R.ParameterRecord("plant.delta_G[0][1]", "-", 0.0, -0.05, 0.05, "exact"),
              R.ParameterRecord("plant.delta_h_omega[2][2]", "1/s", 0.0, -0.2, 0.2, "exact"),
              R.ParameterRecord("plant.delta_h_xi[0][1]", "rad/s^2", 0.0, -0.5, 0.5, "trim_coupled"),
              R.ParameterRecord("plant.disturbance_scale", "-", 1.0, 0.0, 3.0, "trim_coupled"),
              R.ParameterRecord("plant.eta_decay", "1/s", 3.0, 1.0, 5.0, "exact"),
              R.ParameterRecord("plant.inertia_scale[1]", "-", 1.0, 0.8, 1.2, "trim_coupled"))
    reasons = {"initial.omega[0]": "the trim starts at rest at the reference (trim_scenario replaces the initial "
                                   "state), so neither the operating point nor its Jacobian depends on it",
               "initial.xi_deg[2]": "the trim starts at rest at the reference (trim_scenario replaces the initial "
                                    "state), so neither the operating point nor its Jacobian depends on it",
               "plant.chi_xi_gain": "trim_scenario sets c_xi = 0 (the time-varying term c_xi xi sin(w_chi t) of chi)",
               "plant.disturbance_phase[1]": "trim_scenario sets the sine amplitude of d0 to 0: its phase has no "
                                             "effect"}
    family = R.FamilyRecord(62, 46, params, reasons, float("nan"), 12, 8, 0.0, 5190.0, 10773.0, 12, 45, 10972.0,
                            0.00697, 10.0, 6.35e-7, "sampled", -0.0255, 33)
    names = [q.name for q in params]
    member = R.MemberRecord(0.59375, {k: 1.1 for k in names}, {k: 0.59 for k in names}, 2.36e-5, 10.07, "",
                            {"plant.inertia_scale[1]": 0.0225, "plant.delta_h_omega[2][2]": -0.00475,
                             "plant.disturbance_scale": 0.001})
    below = R.MemberRecord(0.5934, {}, {}, -9.3e-6, 10.07, "", {})

    def bound(family_name, error):
        return R.BoundRecord(family_name, float("nan"), float("nan"), float("nan"), "not_analysed", "", {}, None, (),
                             (), "not_checkable", error)

    def disk(loop, channels):
        return R.DiskRecord(loop, "box", float("nan"), float("nan"), float("nan"), 0.087, float("nan"), {},
                            "not_analysed", "", "not_checkable", size.format(62, channels))

    point = R.PointResult(
        "nominal", (10.0, 10.0, 0.0), "analysed", "", family, bound("box", size.format(46, 68)),
        bound("exact", "TimeLimitExceeded: robust_stability of the exact family at nominal: no result within its "
                       "time limit of 2 s (stopped)"),
        member, below, (disk("input", 82), disk("output", 85)), float("nan"), 0.59375,
        {"lower": "not_checkable", "lower_exact": "not_checkable", "upper": "counterexample"}, 22)
    t = tuple(float(k) for k in range(1, 31))
    responses = tuple(R.TimeResponse(label, scale, pole, 10.07, 1.0, t, tuple(0.1 * 0.8 ** k for k in range(30)),
                                     tuple(0.5 * 0.8 ** k for k in range(30)), "completed 30 s")
                      for label, scale, pole in (("nominal", 0.0, -0.0255),
                                                 ("destabilising member (scale 0.594)", 0.59375, 2.36e-5)))
    study = R.StudyInfo("Robust stability of the KKV attitude loop over the uncertainty box", "robust_stability.toml",
                        "monte_carlo.toml", "margins.toml", True, "constant", 3.0, 8, 4, 29, 6, 12, 30.0,
                        "robust_stability-quick.sqlite")
    prov = Provenance("0.1.0", "0" * 40, "3.11.7", "0" * 64, {"control": "0.10.2"}, engine="compiled")
    verdict = R.RobustnessVerdict("not supported", "", "counterexample", "a member at 59.4 % is unstable", ())
    # two envelope corners that were not analysed, with the diagnoses analyse_point writes
    unstable_family = dataclasses.replace(family, nominal_max_real_pole=0.0123)
    empty = {"family": None, "box": None, "exact": None, "member": None, "stable_below": None, "disk": (),
             "lower": float("nan"), "upper": float("nan"), "grades": {}, "search_evaluations": 0}
    corners = (R.PointResult("corner 1", (0.0, 10.0, -60.0), "trim_failed",
                             "SimulationError: trim_operating_point did not converge", **empty),
               R.PointResult("corner 2", (0.0, 10.0, 60.0), "nominal_unstable",
                             "the nominal linearised loop has a pole with real part 0.0123 1/s >= 0: no stability "
                             "margin", **{**empty, "family": unstable_family}))
    return R.RobustStabilityResult(study=study, provenance=prov, nominal=point, points=corners if corners_too else (),
                                   responses=responses, verdict=verdict)


def test_robust_stability_report_has_clean_reader_text(tmp_path):
    """The robust-stability report names the parameters in words with their symbols, and says in words why an
    analysis gave no bound (the exact error text is in the JSON only)."""
    from kkv_analysis.studies.robust_stability import report as robust_stability_report

    res = robust_stability_case()
    text = pdf_text(robust_stability_report.render(res, tmp_path / "robust_stability.pdf"))
    assert offences(text) == {}
    assert stated_engine(text) == res.provenance.engine == "compiled"
    # the reasons in words: over the proof's 64 channels (whole box), over its 2 s time limit (exact sub-box)
    assert "68 uncertainty channels, beyond the 64 the proof handles" in text
    assert "time limit of 2 s" in text
    assert "ParameterError" not in text and "TimeLimitExceeded" not in text


def test_robust_stability_report_of_an_unstable_nominal_point_says_why_in_words(tmp_path):
    """No point analysed (the nominal loop itself unstable): page 1 says so in words, with the pole typeset."""
    from kkv_analysis.studies.robust_stability import report as robust_stability_report

    res = robust_stability_case()
    res = dataclasses.replace(res, nominal=res.points[1], points=(), responses=())
    text = pdf_text(robust_stability_report.render(res, tmp_path / "robust_stability.pdf"))
    assert offences(text) == {}
    assert "the nominal linearised loop is unstable there" in text and ">=" not in text


def test_robust_stability_report_of_a_finished_bound_names_its_method_in_words(tmp_path):
    """An exact sub-box analysed to the end: its method is told in words, not by the analysis' own text (which
    names its code, e.g. UncertainSystem.at), and its μ bounds are drawn."""
    from kkv_analysis.studies.robust_stability import report as robust_stability_report
    from kkv_analysis.studies.robust_stability.result import BoundRecord

    res = robust_stability_case(corners_too=False)
    method = ("lower: mixed-mu upper bound with D-G scalings covering every frequency (generalised-KYP intervals "
              "or a verified sweep with a rigorous Lipschitz bound, cvxpy + Clarabel), each certificate re-checked "
              "in exact rational arithmetic (FLINT); upper: search over the real parameters' directions (vertices, "
              "Nelder-Mead), the member rebuilt by UncertainSystem.at and proven unstable by an exact Routh array")
    exact = BoundRecord("exact", 0.4, 0.7, 10.0, "undecided", method, {}, {"method": "kyp"},
                        ((0.0, 5.0, 1.5), (5.0, float("inf"), 2.5)), ((1.0, 1.2), (10.0, 1.4)), "bounded")
    res = dataclasses.replace(res, nominal=dataclasses.replace(res.nominal, exact=exact))
    text = pdf_text(robust_stability_report.render(res, tmp_path / "robust_stability.pdf"))
    assert offences(text) == {}
    assert "UncertainSystem" not in text and "generalised-KYP LMI on each frequency interval" in text
    assert "40 % of the exact sub-box is proven stable" in text  # 1 / 2.5 of the highest step
