"""The study-file reference (kkv keys / describe / list / --version): complete, current and true to each loader."""

from __future__ import annotations

import json
import tomllib

import jsonschema
import pytest

from kkv_analysis.cli import main
from kkv_analysis.studies import STUDY_KINDS, load_study, study_module
from kkv_analysis.studies.common import flatten
from kkv_analysis.studies.keys import KINDS_TEXT, json_schema, keys_of, markdown

KINDS = sorted(STUDY_KINDS)


def test_every_kind_is_documented():
    assert set(KINDS_TEXT) == set(STUDY_KINDS)


@pytest.mark.parametrize("kind", [k for k in KINDS if k not in ("monte_carlo", "overview")])
def test_catalogue_names_exactly_the_keys_each_loader_accepts(kind):
    module = study_module(kind)
    keys = [k.key for k in keys_of(kind)]
    top = {k.split(".")[0].removesuffix("[]") for k in keys}
    assert top == module._TOP_KEYS
    study = {k.split(".")[1] for k in keys if k.startswith("study.")}
    assert study == module._STUDY_KEYS


def test_catalogue_names_the_margins_nested_tables():
    from kkv_analysis.studies.margins import study as margins

    keys = [k.key for k in keys_of("margins")]
    assert {k.split(".")[2] for k in keys if k.startswith("study.frequency.")} == margins._FREQ_KEYS
    assert {k.split(".")[2] for k in keys if k.startswith("study.thresholds.")} == margins._THRESHOLD_KEYS
    assert {k.split(".")[1] for k in keys if k.startswith("sweeps[].")} == margins._SWEEP_KEYS
    assert {k.split(".")[1] for k in keys if k.startswith("maps[].")} == margins._MAP_KEYS
    assert {k.split(".")[1] for k in keys if k.startswith("alternatives[].")} == margins._ALTERNATIVE_KEYS


MINIMAL = {
    "paper_reproduction": {"study": {"kind": "paper_reproduction"}, "base": {}, "conditions": [{"name": "C"}]},
    "method_comparison": {"study": {"kind": "method_comparison"}, "base": {}, "scenarios": [{"name": "S"}],
                          "methods": [{"name": "M"}]},
    "proof_audit": {"study": {"kind": "proof_audit"}},
}
ATTRIBUTE = {"study.quick_t_final": "quick_t_final", "study.transient_s": "transient_s",
             "study.steady_error_fraction": "steady_error_fraction", "study.engine": "engine",
             "study.title": "title", "study.settling_tolerance_deg": "settling_tolerance_deg",
             "study.precision_margin": "precision_margin", "study.gain_rule": "gain_rule",
             "study.grid": "grid"}


@pytest.mark.parametrize("kind", sorted(MINIMAL))
def test_documented_defaults_are_the_loaders_defaults(kind):
    config = study_module(kind).load(MINIMAL[kind], f"{kind}.toml")
    checked = 0
    for k in keys_of(kind):
        if k.key in ATTRIBUTE:
            assert getattr(config, ATTRIBUTE[k.key]) == tomllib.loads(f"x = {k.default}")["x"], k.key
            checked += 1
    assert checked >= 3


def test_scenario_and_monte_carlo_keys_come_from_the_parameter_metadata():
    from kkv_analysis.scenario import Scenario

    rows = {k.key: k for k in keys_of("monte_carlo")}
    assert rows["study.samples"].default == "1000" and rows["study.samples"].type == "integer"
    kxi = rows["base.controller.k_xi"]
    assert kxi.type == "number" and "(25)" in kxi.doc
    assert float(kxi.default) == Scenario().controller.k_xi
    assert rows["base.plant.inertia_scale"].type == "array of 3 numbers"


def test_reference_page_and_schemas_in_the_repository_are_current(repo):
    assert (repo / "docs" / "study-keys.md").read_text() == markdown() + "\n"
    for kind in KINDS:
        committed = json.loads((repo / "docs" / "schemas" / f"{kind}.schema.json").read_text())
        assert committed == json_schema(kind), kind


@pytest.mark.parametrize("name", ["paper_reproduction", "method_comparison", "proof_audit", "margins",
                                  "monte_carlo", "overview", "worst_case", "retune"])
def test_shipped_study_files_validate_against_their_schema_and_a_typo_does_not(repo, name):
    data = tomllib.loads((repo / "studies" / f"{name}.toml").read_text())
    schema = json_schema(data["study"]["kind"])
    jsonschema.validate(data, schema)
    data["study"]["trasient_s"] = 1.0  # a typo of a key
    with pytest.raises(jsonschema.ValidationError, match="trasient_s"):
        jsonschema.validate(data, schema)


def test_every_key_a_shipped_file_sets_is_documented(repo):
    for path in sorted((repo / "studies").glob("*.toml")):
        data = tomllib.loads(path.read_text())
        kind = data["study"]["kind"]
        documented = {k.key for k in keys_of(kind)}
        for key, _ in flatten({k: v for k, v in data.items() if not isinstance(v, list)}):
            if key.startswith("distributions."):
                continue  # distributions.<scenario key>.<spec key>
            assert key in documented, (path.name, key)


def test_cli_verbs(capsys, repo):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("kkv-analysis ")
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert all(kind in out for kind in KINDS) and "paper_reproduction.toml" in out
    assert main(["keys", "margins"]) == 0
    assert "study.thresholds.disk_alpha" in capsys.readouterr().out
    assert main(["keys", "nope"]) == 2
    assert "KIND must be one of" in capsys.readouterr().err
    assert main(["keys", "overview", "--schema"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "kkv-analysis overview study file"
    assert main(["describe", str(repo / "studies" / "paper_reproduction.toml")]) == 0
    out = capsys.readouterr().out
    assert "a paper_reproduction study" in out and "base.controller.k_xi" in out


def test_describe_of_a_bad_file_is_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nkind = "paper_reproduction"\ntransient = 1\n')
    assert main(["describe", str(bad)]) == 2
    assert "unknown key 'study.transient'" in capsys.readouterr().err
    assert load_study  # the loader is what describe runs first
