"""The recipes of ``docs/extending.md``, followed literally: a control method and a study kind added from outside
the package (a temporary package on ``sys.path``), each run end to end by ``kkv run``."""

from __future__ import annotations

import json
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest
from pypdf import PdfReader

from kkv_analysis.cli import main
from kkv_analysis.errors import ConfigError, ParameterError
from kkv_analysis.methods import METHODS
from kkv_analysis.scenario import InitialCondition, Scenario, scenario_from_mapping
from kkv_analysis.studies import STUDY_KINDS, keys, load_result, register_kind

REPO = Path(__file__).resolve().parents[1]


def _pdf_text(path: Path) -> str:
    return " ".join(" ".join((page.extract_text() or "").split()) for page in PdfReader(str(path)).pages)


@pytest.fixture
def on_path(tmp_path):
    """``tmp_path`` on ``sys.path``; the modules imported from it and what they registered are removed after."""
    sys.path.insert(0, str(tmp_path))
    before_modules, before_methods, before_kinds = set(sys.modules), dict(METHODS), dict(STUDY_KINDS)
    before_text, before_settings = dict(keys.KINDS_TEXT), dict(keys.SETTINGS_OF)
    yield tmp_path
    sys.path.remove(str(tmp_path))
    for name in set(sys.modules) - before_modules:
        if name.split(".")[0] in ("toy_method", "toy_study"):
            del sys.modules[name]
    for table, before in ((METHODS, before_methods), (STUDY_KINDS, before_kinds), (keys.KINDS_TEXT, before_text),
                          (keys.SETTINGS_OF, before_settings)):
        table.clear()
        table.update(before)


# ------------------------------------------------------------------------------------------- add a control method

#: Step 3 of the recipe for a method that reuses existing blocks (steps 1 and 2 skipped): the DOBC's blocks,
#: sections, kernel set and pack (step 4: "a method whose blocks are those of an existing kernel set reuses that
#: set"), with a gain rule of its own (an NDO twice as fast as the matched DOBC's) and its own report prose.
TOY_METHOD = '''
"""A toy method: the DOBC baseline with an observer twice as fast as its matched rule's."""

import dataclasses

from kkv_analysis.blocks.dobc import DOBCParams
from kkv_analysis.methods import METHODS, MethodProse, register
from kkv_analysis.report.typst_doc import rich

BASE = METHODS["dobc"]


def matched(scenario):
    """DOBC gains from the proposed law's; NDO bandwidth L = 2 (k_omega + 3/4)."""
    cp = scenario.controller
    return dataclasses.replace(scenario, dobc=DOBCParams.matched_to(cp),
                               ndo=dataclasses.replace(scenario.ndo, L=2.0 * (cp.k_omega + 0.75)))


TOY = register(dataclasses.replace(
    BASE, name="toy_fast_ndo", doc="the DOBC with a twice faster observer", matched=matched,
    prose=MethodProse(baseline=(rich("Toy fast observer: the DOBC law with its observer twice as fast."),),
                      rests_on=lambda rule: "the toy observer bandwidth of our own"),
))
'''

TOY_COMPARISON = '''
[study]
kind = "method_comparison"
title = "Toy comparison"
quick_t_final = 1.2
transient_s = 1.0
gain_rule = "matched"
engine = "compiled"

[base]
name = "base"
t_final = 1.2

[base.controller]
k_omega = 5.0

[base.actuator]
kind = "linear_plus_tanh"
a = 0.5

[[scenarios]]
name = "S1"

[[methods]]
name = "proposed"

[[methods]]
name = "toy"
[methods.overrides]
method = "toy_fast_ndo"
'''


def test_add_a_control_method_by_the_recipe(on_path):
    (on_path / "toy_method").mkdir()
    (on_path / "toy_method" / "__init__.py").write_text(textwrap.dedent(TOY_METHOD))
    study = on_path / "toy_comparison.toml"
    study.write_text(TOY_COMPARISON)
    # step 6 before step 5: the name is refused with the parameter, the value and the registered methods
    with pytest.raises(ParameterError, match=r"method must be one of 'proposed', 'dobc'; got 'toy_fast_ndo'"):
        Scenario(method="toy_fast_ndo")

    import toy_method  # noqa: F401  (step 5: importing the module registers the method)

    assert list(METHODS)[-1] == "toy_fast_ndo"
    assert scenario_from_mapping({"method": "toy_fast_ndo"}).method == "toy_fast_ndo"
    out = on_path / "out"
    assert main(["run", str(study), "--quick", "--output", str(out)]) == 0

    result = load_result(out / "toy_comparison-quick.json")
    runs = {r.method_name: r for r in result.runs}
    assert [r.method for r in result.runs] == ["proposed", "toy_fast_ndo"]
    assert all(r.success for r in result.runs)
    # the toy's own gain rule, from the file's k_omega = 5: L = 2 (5 + 3/4) = 11.5 1/s; the matched DOBC's
    # gains (DOBCParams.matched_to): k_omega + 3/4 = 5.75 for the inner loop
    assert runs["toy"].scenario["ndo"]["L"] == 11.5
    assert runs["toy"].scenario["dobc"]["k_omega"] == 5.75
    assert runs["proposed"].scenario["controller"]["k_omega"] == 5.0
    # the toy's prose in the report and in what the verdicts rest on; nothing of the DOBC's (not in the study)
    text = _pdf_text(out / "toy_comparison-quick.pdf")
    assert "Toy fast observer: the DOBC law with its observer twice as fast." in text
    assert "minus exactly its novel parts" not in text  # the DOBC baseline's paragraph
    saved = json.loads((out / "toy_comparison-quick.json").read_text())
    assert saved["study"]["gain_rule"] == "matched"
    from kkv_analysis.studies.method_comparison.result import rests_on

    assert "the toy observer bandwidth of our own and a precision margin of 5 %" in rests_on(result)


def test_an_old_study_key_names_its_new_name(tmp_path):
    mapping = tomllib.loads(TOY_COMPARISON.replace('gain_rule = "matched"', 'dobc_gain_rule = "matched"'))
    from kkv_analysis.studies.method_comparison import study

    with pytest.raises(ConfigError, match=r"key 'study.dobc_gain_rule' was renamed: write 'study.gain_rule'"):
        study.load(mapping, "old.toml")
    # just inside: the new key with the same value loads
    assert study.load(tomllib.loads(TOY_COMPARISON.replace("toy_fast_ndo", "dobc")), "new.toml").gain_rule == "matched"


# ------------------------------------------------------------------------------------------------ add a study kind

TOY_CONFIG = '''
"""Settings of the toy study (step 1)."""

from dataclasses import dataclass

from kkv_analysis.parameters import Validated, param


@dataclass(frozen=True)
class ToySettings(Validated):
    section = "study"
    kind: str = param("toy_peak", domain="choice", choices=("toy_peak",), doc="study kind")
    title: str = param("Toy peak error", domain="text", doc="report title")
    t_final: float = param(1.0, domain="positive", unit="s", doc="horizon of the run")
    quick_t_final: float = param(0.5, domain="positive", unit="s", doc="horizon of a --quick run")
'''

TOY_RESULT = '''
"""The toy study's typed result (step 2)."""

from dataclasses import dataclass
from typing import ClassVar

from kkv_analysis.report.typed import Provenance, StudyResult


@dataclass(frozen=True)
class ToyResult(StudyResult):
    kind: ClassVar[str] = "toy_peak"
    schema_version: ClassVar[int] = 1

    title: str
    t_final: float
    peak_error_deg: tuple[float, float, float]
    provenance: Provenance
'''

TOY_REPORT = '''
"""The toy study's PDF (step 3)."""

from kkv_analysis.report import Document


def render(result, path):
    doc = Document(result.title)
    doc.paragraph("Peak attitude error over " + format(result.t_final, "g") + " s: "
                  + ", ".join(format(e, ".4f") + " deg" for e in result.peak_error_deg) + ".")
    return doc.write_pdf(path)
'''

TOY_STUDY = '''
"""The toy study: the peak attitude error |xi - xi_d| of one compiled run (step 3)."""

import dataclasses
from dataclasses import dataclass

import numpy as np

from kkv_analysis.parameters import from_mapping
from kkv_analysis.report import provenance
from kkv_analysis.report.typed import Provenance
from kkv_analysis.scenario import InitialCondition, Scenario, scenario_from_mapping
from kkv_analysis.simulation import simulate
from kkv_analysis.studies.common import check_keys
from kkv_analysis.studies.protocol import StudyHooks

from .config import ToySettings
from .report import render
from .result import ToyResult

RESULT_TYPE = ToyResult
HOOKS = StudyHooks()


@dataclass(frozen=True)
class ToyConfig:
    settings: ToySettings
    base: Scenario
    raw: bytes


def load(mapping, source, raw=b""):
    check_keys(mapping, {"study", "base"}, "<top level>", source)
    settings = from_mapping(ToySettings, mapping["study"], source=source, prefix="study")
    return ToyConfig(settings, scenario_from_mapping(mapping.get("base", {}), source=source, prefix="base"), raw)


def run(config, *, quick=False, progress=None):
    t_final = config.settings.quick_t_final if quick else config.settings.t_final
    res = simulate(dataclasses.replace(config.base, t_final=t_final), engine="compiled")
    error = np.degrees(np.max(np.abs(res.signal("xi") - res.signal("xi_d")), axis=0))
    return ToyResult(config.settings.title, t_final, tuple(float(e) for e in error),
                     Provenance.of(provenance(config.raw), engine="compiled"))
'''

TOY_STUDY_FILE = '''
[study]
kind = "toy_peak"
title = "Toy peak error"
quick_t_final = 0.4

[base.initial]
xi_deg = [11.0, 9.5, 0.5]
'''


def test_add_a_study_kind_by_the_recipe(on_path):
    pkg = on_path / "toy_study"
    pkg.mkdir()
    (pkg / "__init__.py").write_text('"""A toy study kind."""\n')
    for name, text in (("config", TOY_CONFIG), ("result", TOY_RESULT), ("report", TOY_REPORT), ("study", TOY_STUDY)):
        (pkg / f"{name}.py").write_text(textwrap.dedent(text))
    study = on_path / "toy_peak.toml"
    study.write_text(TOY_STUDY_FILE)
    assert main(["run", str(study), "--quick", "--output", str(on_path / "before")]) != 0  # not registered yet

    from toy_study.config import ToySettings

    register_kind("toy_peak", "toy_study.study", "a toy: the peak attitude error of one run", settings=ToySettings)
    with pytest.raises(ConfigError, match="registered already"):
        register_kind("toy_peak", "toy_study.study", "again")
    out = on_path / "out"
    assert main(["run", str(study), "--quick", "--output", str(out)]) == 0

    result = load_result(out / "toy_peak-quick.json")
    assert result.kind == "toy_peak" and result.t_final == 0.4
    # the peak error of the same run reduced here: max over the samples of |xi - xi_d|, per axis, in degrees
    from kkv_analysis.simulation import simulate

    res = simulate(Scenario(t_final=0.4, initial=InitialCondition(xi_deg=(11.0, 9.5, 0.5))),
                   engine="compiled")
    expected = np.degrees(np.max(np.abs(res.signal("xi") - res.signal("xi_d")), axis=0))
    np.testing.assert_allclose(result.peak_error_deg, expected, rtol=0, atol=0)
    # the error at t = 0 bounds the peak from below: |xi(0) - xi_d(0)| of the file's initial attitude
    assert all(p >= abs(a - float(np.degrees(d))) - 1e-9 for p, a, d in
               zip(result.peak_error_deg, (11.0, 9.5, 0.5), res.signal("xi_d")[0]))
    text = _pdf_text(out / "toy_peak-quick.pdf")
    assert f"{result.peak_error_deg[0]:.4f} deg" in text
    # the key reference and the schema are generated from the declared settings
    rows = {k.key: k for k in keys.keys_of("toy_peak")}
    assert rows["study.quick_t_final"].unit == "s" and rows["study.quick_t_final"].default == "0.5"
    schema = keys.json_schema("toy_peak")
    assert schema["properties"]["study"]["properties"]["t_final"]["type"] == "number"
    # a key the settings do not declare is refused with its name
    study.write_text(TOY_STUDY_FILE.replace("quick_t_final = 0.4", "quick_t_final = 0.4\nhorizon = 2.0"))
    assert main(["run", str(study), "--quick", "--output", str(on_path / "bad")]) != 0
