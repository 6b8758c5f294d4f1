"""Catalogue of bad study files and API calls (issue 11): every one a clear, named error before any work.

Most cases are generated from the parameter metadata: every validated field
of every parameter dataclass a study file reaches (the scenario under
``[base]``; the Monte Carlo ``[study]`` settings and their margins table)
gets values outside its domain, derived from the field's declared domain
(``positive`` -> 0 and -1, ``range`` -> just beyond each bound, ``int`` ->
lo - 1 and hi + 1, ``choice`` -> a word not among the choices, a vector ->
one bad element and the wrong length, ...). The rest are the hand-written
examples of the issue (sizes that exhaust memory or time, values of the
wrong type, unreadable files, colliding names, API calls).

Each CLI case asserts: exit code 2, a message on stderr that names the key
and the value received, no traceback, nothing written, and the study never
started (its ``run`` is replaced by one that fails the test). Each case runs
under a hang guard (an alarm far above the milliseconds validation takes):
it turns a hang of the kind of class 1 into a failure instead of a stuck
suite; it is not a speed measurement.
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
from pathlib import Path

import pytest

from kkv_analysis.cli import main
from kkv_analysis.errors import ConfigError, OutputError, ParameterError, SimulationTypeError
from kkv_analysis.limits import MAX_INT
from kkv_analysis.montecarlo.margins import MonteCarloMargins
from kkv_analysis.parameters import Validated, _nested_type, replace_path
from kkv_analysis.scenario import Scenario
from kkv_analysis.studies import STUDY_KINDS
from kkv_analysis.studies.monte_carlo.study import MonteCarloSettings
from kkv_analysis.studies.retune.config import GainEntry, RetuneSettings
from kkv_analysis.studies.worst_case.config import WorstCaseSettings
from tests.toml_literals import toml_value

HANG_GUARD_S = 60


# --------------------------------------------------------------------------- TOML writing


def toml_doc(mapping: dict, prefix: str = "") -> str:
    """A nested dict as a TOML document (tables as [headers], lists of dicts as [[arrays of tables]])."""
    lines, tables, arrays = [], [], []
    for k, v in mapping.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{json.dumps(str(k))} = {toml_value(v)}")
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in tables:
        name = f"{prefix}.{k}" if prefix else k
        out += f"\n[{name}]\n" + toml_doc(v, name)
    for k, items in arrays:
        name = f"{prefix}.{k}" if prefix else k
        for item in items:
            out += f"\n[[{name}]]\n" + toml_doc(item, name)
    return out


# --------------------------------------------------------------------------- cases from the metadata


def out_of_domain(meta, default) -> list[tuple[object, str]]:
    """Values outside a field's declared domain, each with the text the message must show for it."""
    d, lo, hi, shape = meta["domain"], meta["lo"], meta["hi"], meta["shape"]
    if d == "choice":
        return [("not-a-choice", "'not-a-choice'"), (3, "3")]
    if d == "text":
        return [("", "''"), (7, "7")]
    if d == "bool":
        return [("yes", "'yes'")]
    if d == "int":
        upper = hi if hi is not None else MAX_INT
        return [(int(lo) - 1, str(int(lo) - 1)), (int(upper) + 1, str(int(upper) + 1)), (1.5, "1.5")]
    def just_beyond(bound, sign):
        return [] if bound is None else [(float(bound) + sign, repr(float(bound) + sign))]

    def at(bound):
        return [] if bound is None else [(float(bound), repr(float(bound)))]

    if d == "finite":
        scalars = [(math.nan, "nan"), (math.inf, "inf")]
    elif d == "positive":
        scalars = [(0.0, "0.0"), (-1.0, "-1.0"), (math.nan, "nan")]
    elif d == "nonneg":
        scalars = [(-1.0, "-1.0"), (math.inf, "inf")]
    elif d == "range":  # inclusive bounds: one unit beyond each
        scalars = just_beyond(lo, -1.0) + just_beyond(hi, 1.0) + [(math.nan, "nan")]
    elif d == "open_range":  # exclusive bounds: the bound itself is outside
        scalars = at(lo) + at(hi)
    else:
        raise AssertionError(f"no out-of-domain values for domain {d!r}: extend the catalogue")
    if shape == ():
        return scalars + [("1.0", "'1.0'")]
    # one bad element (the message names it, e.g. [0] or [0][0]) and a wrong shape
    out = []
    for bad, text in scalars[:2]:
        value = [list(row) for row in default] if len(shape) == 2 else list(default)
        if len(shape) == 2:
            value[0][0] = bad
        else:
            value[0] = bad
        out.append((value, text))
    out.append(([1.0, 2.0], "[1.0, 2.0]"))
    return out


def _fields(cls: type[Validated], path: str):
    """(dotted path, field metadata, default) of every validated leaf field reachable from ``cls``."""
    for f in dataclasses.fields(cls):
        sub = _nested_type(cls, f.name)
        key = f"{path}.{f.name}" if path else f.name
        if sub is not None:
            yield from _fields(sub, key)
        elif f.metadata and "domain" in f.metadata:
            default = f.default if f.default is not dataclasses.MISSING else None
            yield key, f.metadata, default


def _set(mapping: dict, dotted: str, value) -> dict:
    node = mapping
    *heads, last = dotted.split(".")
    for h in heads:
        node = node.setdefault(h, {})
    node[last] = value
    return mapping


def _paper_file(base: dict | None = None, study: dict | None = None, **top) -> dict:
    return {"study": {"kind": "paper_reproduction", **(study or {})}, "base": base or {"t_final": 2.0},
            "conditions": top.pop("conditions", [{"name": "C1"}]), **top}


def _mc_file(study: dict | None = None, distributions: dict | None = None) -> dict:
    return {"study": {"kind": "monte_carlo", **(study or {})}, "base": {"t_final": 0.5},
            "distributions": distributions or {"plant.inertia_scale": {"dist": "uniform", "lo": 0.9, "hi": 1.1}}}


def _message_key(key: str, meta, value) -> str:
    """The key path the message names: the element for a vector with one bad element, else the key."""
    if meta["shape"] and isinstance(value, list) and len(value) == meta["shape"][0]:
        return key + ("[0][0]" if len(meta["shape"]) == 2 else "[0]")
    return key


def generated_cases():
    cases = []
    for key, meta, default in _fields(Scenario, ""):
        for value, text in out_of_domain(meta, default):
            file = _paper_file(base=_set({"t_final": 2.0}, key, value))
            cases.append(pytest.param(file, ["base." + _message_key(key, meta, value), text],
                                      id=f"base.{key}={text}"))
    for cls, prefix in ((MonteCarloSettings, "study"), (MonteCarloMargins, "study.margins")):
        for key, meta, default in _fields(cls, ""):
            if cls is MonteCarloSettings and key.startswith("margins."):
                continue  # reached through MonteCarloMargins below
            for value, text in out_of_domain(meta, default):
                study = _set({}, key, value)
                if prefix == "study.margins":
                    study = {"margins": study}
                file = _mc_file(study=study)
                cases.append(pytest.param(file, [f"{prefix}." + _message_key(key, meta, value), text],
                                          id=f"{prefix}.{key}={text}"))
    for key, meta, default in _fields(WorstCaseSettings, ""):  # rejected before its Monte Carlo file is read
        for value, text in out_of_domain(meta, default):
            file = {"study": {"kind": "worst_case", **_set({}, key, value)}}
            cases.append(pytest.param(file, ["study." + _message_key(key, meta, value), text],
                                      id=f"worst_case study.{key}={text}"))
    gain = {"parameter": "observer.k_d", "lo": 0.05, "hi": 5.0}
    for key, meta, default in _fields(RetuneSettings, ""):  # rejected before its margins and paper files are read
        for value, text in out_of_domain(meta, default):
            file = {"study": {"kind": "retune", **_set({}, key, value)}, "gains": [gain]}
            cases.append(pytest.param(file, ["study." + _message_key(key, meta, value), text],
                                      id=f"retune study.{key}={text}"))
    for key, meta, default in _fields(GainEntry, ""):
        for value, text in out_of_domain(meta, default):
            file = {"study": {"kind": "retune"}, "gains": [{**gain, key: value}]}
            cases.append(pytest.param(file, ["gains[0]." + key, text], id=f"retune gains[0].{key}={text}"))
    return cases


GENERATED = generated_cases()


# --------------------------------------------------------------------------- hand-written cases

DEEP = "[" * 3000 + "]" * 3000
BIG = int("1" + "0" * 400)

HAND = [
    # class 1 and 2: sizes that would hang before the clock starts or exhaust memory
    pytest.param(_paper_file(base={"reference": {"period_s": [1e-9, 15.0, 10.0]}}),
                 ["base.reference.period_s", "1e-09", "exceeds the limit of 100,000"], id="breakpoints period 1e-9"),
    pytest.param(_paper_file(base={"t_final": 1e9, "solver": {"output_dt": 1e4}}),
                 ["base.reference.period_s", "t_final = 1e+09"], id="breakpoints t_final 1e9"),
    pytest.param(_paper_file(base={"t_final": 1e9}), ["base.solver.output_dt", "t_final = 1e+09", "GiB"],
                 id="output samples t_final 1e9"),
    pytest.param(_paper_file(base={"t_final": 30.0, "solver": {"output_dt": 1e-12}}),
                 ["base.solver.output_dt", "1e-12", "GiB"], id="output samples dt 1e-12"),
    pytest.param(_mc_file(study={"quick_samples": 10_000_000_000}), ["study.quick_samples", "10000000000"],
                 id="quick_samples 1e10"),
    pytest.param(_mc_file(study={"samples": 10_000_000_000}), ["study.samples", "10000000000"], id="samples 1e10"),
    pytest.param(_paper_file(base={"controller": {"rbf": {"n_nodes": 100_000_000}}}),
                 ["base.controller.rbf.n_nodes", "100000000"], id="rbf nodes 1e8"),
    # class 6: values of the wrong type or size
    pytest.param({"study": {"kind": ["paper_reproduction"]}}, ["study.kind", "['paper_reproduction']"], id="kind list"),
    pytest.param({"study": {"kind": {"a": 1}}}, ["study.kind", "{'a': 1}"], id="kind table"),
    pytest.param({"study": {"kind": "nope"}}, ["study.kind", "'nope'"], id="kind unknown"),
    pytest.param({"study": {}}, ["study.kind"], id="kind missing"),
    pytest.param(_paper_file(base={"t_final": BIG}), ["base.t_final", "<integer of 401 digits"], id="400-digit int"),
    pytest.param(_paper_file(base={"solver": {"max_steps": MAX_INT + 1}}),
                 ["base.solver.max_steps", str(MAX_INT + 1)], id="int beyond int64"),
    pytest.param(_paper_file(base={"plant": {"inertia": [[1.0], 0.5, 0.2]}}), ["base.plant.inertia", "[[1.0], 0.5, 0.2]"],
                 id="nested element"),
    pytest.param(_paper_file(base={"plant": 5}), ["base.plant", "5"], id="value for a table"),
    pytest.param(_paper_file(base={"plant": {"inertia": {"a": 1.0}}}), ["base.plant.inertia"], id="table for a value"),
    pytest.param(_paper_file(base={"bogus": 1}), ["base.bogus"], id="unknown base key"),
    pytest.param(_paper_file(bogus=1), ["bogus"], id="unknown top-level key"),
    pytest.param({"study": {"kind": "paper_reproduction"}, "base": {}, "conditions": []}, ["[[conditions]]"],
                 id="no condition"),
    pytest.param({"study": {"kind": "paper_reproduction"}, "base": {}, "conditions": 5}, ["conditions", "array"],
                 id="conditions not an array"),
    pytest.param(_paper_file(conditions=[{"description": "x"}]), ["conditions[0].name"], id="condition without name"),
    pytest.param(_paper_file(base={"initial": {"xi_deg": [30.0, 10.0, 1.0]}}), ["base.initial.xi_deg[0]", "30"],
                 id="initial outside the band"),
    pytest.param(_paper_file(study={"quick_t_final": -1.0}), ["study.quick_t_final", "-1.0"], id="paper quick_t_final"),
    pytest.param(_paper_file(study={"transient_s": 0}), ["study.transient_s", "0"], id="paper transient_s"),
    pytest.param(_paper_file(study={"engine": "fast"}), ["study.engine", "'fast'"], id="paper engine"),
    pytest.param(_paper_file(study={"steady_error_fraction": 2.0}), ["study.steady_error_fraction", "2.0"],
                 id="paper steady fraction"),
    pytest.param(_paper_file(study={"bogus": 1}), ["study.bogus"], id="paper unknown study key"),
    # class 9: names that collide after sanitising
    pytest.param(_paper_file(conditions=[{"name": "C1 nominal"}, {"name": "C1_nominal"}]), ["'C1 nominal'", "'C1_nominal'"],
                 id="names collide"),
    pytest.param(_paper_file(conditions=[{"name": "..."}]), ["'...'", "no letter or digit"], id="name without letters"),
    pytest.param(_paper_file(conditions=[{"name": "C1"}, {"name": "C1"}]), ["'C1'", "unique"], id="names repeated"),
    pytest.param(_paper_file(conditions=[{"name": ["C1"]}]), ["conditions[0]", "['C1']"], id="name a list"),
    # Monte Carlo distributions
    pytest.param(_mc_file(distributions={"plant.inertia_scale": {"dist": "uniform", "lo": 1.2, "hi": 0.8}}),
                 ["distributions.plant.inertia_scale.lo", "lo = 1.2"], id="dist lo > hi"),
    pytest.param(_mc_file(distributions={"plant.nope": {"dist": "uniform", "lo": 0.0, "hi": 1.0}}),
                 ["distributions.plant.nope"], id="dist unknown parameter"),
    pytest.param(_mc_file(distributions={"plant.inertia_scale": {"dist": "normal", "mean": 1.0, "std": 0.0}}),
                 ["distributions.plant.inertia_scale.std", "0.0"], id="dist std 0"),
    pytest.param(_mc_file(distributions={"plant.inertia_scale": {"dist": "beta", "lo": 0.0, "hi": 1.0}}),
                 ["distributions.plant.inertia_scale.dist", "'beta'"], id="dist kind"),
    pytest.param(_mc_file(distributions={"plant.inertia_scale": 5}), ["distributions.plant.inertia_scale", "5"],
                 id="dist not a table"),
    pytest.param(_mc_file(distributions={"method": {"dist": "uniform", "lo": 0.0, "hi": 1.0}}),
                 ["method", "choice-valued"], id="dist of a choice"),
    # other studies' hand-validated settings
    pytest.param({"study": {"kind": "proof_audit", "grid": 1}}, ["study.grid", "1"], id="audit grid"),
    pytest.param({"study": {"kind": "proof_audit", "trajectories": 5}}, ["study.trajectories", "5"],
                 id="audit trajectories not a path"),
    pytest.param({"study": {"kind": "proof_audit", "trajectories": "nope.toml"}}, ["study.trajectories", "'nope.toml'",
                 "no such file"], id="audit trajectories missing"),
    pytest.param({"study": {"kind": "method_comparison", "precision_margin": 1.5}, "base": {},
                  "scenarios": [{"name": "a"}], "methods": [{"name": "m"}]},
                 ["study.precision_margin", "1.5"], id="comparison precision margin"),
    pytest.param({"study": {"kind": "method_comparison"}, "base": {}, "scenarios": [{"name": ["a"]}],
                  "methods": [{"name": "m"}]}, ["scenarios[0].name", "['a']"], id="comparison name a list"),
    pytest.param({"study": {"kind": "margins", "frequency": {"points": 2}}}, ["study.frequency.points", "2"],
                 id="margins frequency points"),
    *[pytest.param({"study": {"kind": "margins", **study}}, needles, id=f"margins {needles[0]}") for study, needles in [
        ({"frequency": {"quick_points": 100_001}}, ["study.frequency.quick_points", "100001"]),
        ({"frequency": {"min": -1.0}}, ["study.frequency.min", "-1.0"]),
        ({"frequency": {"bogus": 1}}, ["study.frequency.bogus"]),
        ({"nominal_deg": [95.0, 0.0, 0.0]}, ["study.nominal_deg", "95"]),
        ({"nominal_deg": [1.0, 2.0]}, ["study.nominal_deg", "[1.0, 2.0]"]),
        ({"disturbance": "gusty"}, ["study.disturbance", "'gusty'"]),
        ({"trim_tol": 0.0}, ["study.trim_tol", "0.0"]),
        ({"sigmas": ["a"]}, ["study.sigmas", "['a']"]),
        ({"sigmas": [5.0]}, ["sigma", "5"]),
        ({"refine": "yes"}, ["study.refine", "'yes'"]),
        ({"thresholds": {"gain_margin_db": -6.0}}, ["study.thresholds.gain_margin_db", "-6.0"]),
        ({"thresholds": {"bogus": 1.0}}, ["study.thresholds.bogus"]),
        ({"gain_rule": "twice"}, ["study.gain_rule", "'twice'"]),
        ({"workers": 257}, ["study.workers", "257"]),
    ]],
    *[pytest.param({"study": {"kind": "method_comparison", **study}, "base": {}, "scenarios": [{"name": "a"}],
                    "methods": [{"name": "m"}]}, needles, id=f"comparison {needles[0]}") for study, needles in [
        ({"quick_t_final": 0.0}, ["study.quick_t_final", "0.0"]),
        ({"transient_s": -1.0}, ["study.transient_s", "-1.0"]),
        ({"settling_tolerance_deg": "x"}, ["study.settling_tolerance_deg", "'x'"]),
        ({"gain_rule": "twice"}, ["study.gain_rule", "'twice'"]),
        ({"precision_margin": -0.1}, ["study.precision_margin", "-0.1"]),
        ({"bogus": 1}, ["study.bogus"]),
    ]],
    pytest.param({"study": {"kind": "proof_audit", "quick_t_final": -2.0}}, ["study.quick_t_final", "-2.0"],
                 id="audit quick_t_final"),
    pytest.param({"study": {"kind": "proof_audit", "grid": 21}}, ["study.grid", "21"], id="audit grid 21"),
    pytest.param({"study": {"kind": "proof_audit", "bogus": 1}}, ["study.bogus"], id="audit unknown key"),
    pytest.param({"study": {"kind": "margins", "frequency": {"min": 10.0, "max": 1.0}}},
                 ["study.frequency.max", "1.0"], id="margins frequency order"),
    pytest.param({"study": {"kind": "margins", "workers": 0}}, ["study.workers", "0"], id="margins workers"),
    pytest.param({"study": {"kind": "margins"}, "maps": [{"name": "m",
                  "x": {"parameter": "controller.k_xi", "values": {"start": 1.0, "stop": 2.0, "num": 1000}},
                  "y": {"parameter": "controller.k_omega", "values": {"start": 1.0, "stop": 2.0, "num": 1000}}}]},
                 ["maps[0].x.values", "1000 x 1000", "exceeds the limit of 10,000"], id="margins map 1e6 points"),
    pytest.param({"study": {"kind": "margins"}, "sweeps": [
        {"name": f"s{k}", "parameter": "controller.k_xi", "values": {"start": 1.0, "stop": 2.0, "num": 1000}}
        for k in range(25)]}, ["sweeps and maps", "25 sweeps (25,000 points)", "= 25,000 exceeds the limit of 20,000"],
        id="margins 25 sweeps of 1000"),
    pytest.param({"study": {"kind": "margins"}, "sweeps": [{"name": "s", "parameter": "controller.k_xi",
                  "values": {"start": 1.0, "stop": BIG, "num": 3}}]},
                 ["sweeps[0].values.start/stop", "must be numbers"], id="margins sweep 400-digit stop"),
    # the retune study's gains: each a named error before its margins and paper files are read
    pytest.param({"study": {"kind": "retune"}, "gains": [{"parameter": "observer.nope", "lo": 1.0, "hi": 2.0}]},
                 ["gains[0].parameter = 'observer.nope'", "unknown parameter"], id="retune unknown gain"),
    pytest.param({"study": {"kind": "retune"}, "gains": [{"parameter": "plant.inertia", "lo": 1.0, "hi": 2.0}]},
                 ["gains[0].parameter = 'plant.inertia'", "a gain must be a scalar"], id="retune vector gain"),
    pytest.param({"study": {"kind": "retune"}, "gains": [{"parameter": "observer.k_d", "lo": 2.0, "hi": 1.0}]},
                 ["gains[0].lo must be < hi (= 1)", "got 2"], id="retune lo above hi"),
    pytest.param({"study": {"kind": "retune"}, "gains": [{"parameter": "observer.k_d", "lo": 0.0, "hi": 1.0}]},
                 ["gains[0].lo must be > 0 on a log scale", "got 0"], id="retune log lo 0"),
    pytest.param({"study": {"kind": "retune"}, "gains": [{"parameter": "controller.k_xi", "lo": -1.0, "hi": 1.0,
                                                          "scale": "linear"}]},
                 ["gains[0].lo must lie in the domain of controller.k_xi", "(0, inf]", "got -1.0"],
                 id="retune lo outside the domain"),
    pytest.param({"study": {"kind": "retune"}, "gains": []}, ["'gains' must be a non-empty array of tables"],
                 id="retune no gains"),
    pytest.param({"study": {"kind": "retune"}, "gains": [{"parameter": "observer.k_d", "lo": 0.01, "hi": 1.0}] * 2},
                 ["'observer.k_d' is given twice"], id="retune gain twice"),
]


# --------------------------------------------------------------------------- the harness


@pytest.fixture
def hang_guard():
    """Fail (not hang) if a case takes more than HANG_GUARD_S seconds (validation takes milliseconds)."""

    def alarm(signum, frame):
        raise AssertionError(f"the case did not end within {HANG_GUARD_S} s (a hang before any budget starts)")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(HANG_GUARD_S)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@pytest.fixture
def no_study_runs(monkeypatch):
    """Replace every study's ``run`` by one that fails the test: validation must end the case first."""
    import functools
    import importlib

    for name in STUDY_KINDS.values():
        mod = importlib.import_module(name)

        @functools.wraps(mod.run)  # keeps the signature: the CLI passes what run declares
        def forbidden(*a, **k):
            raise AssertionError("the study started before the bad input was rejected")

        monkeypatch.setattr(mod, "run", forbidden)


def _run_cli(tmp_path: Path, study: Path, capsys) -> tuple[int, str, Path]:
    out = tmp_path / "out"
    rc = main(["run", str(study), "--quick", "--output", str(out)])
    return rc, capsys.readouterr().err, out


def _assert_clean_rejection(rc: int, err: str, out: Path, needles: list[str], tmp_path: Path, before: set) -> None:
    assert rc == 2, err
    assert err.startswith("kkv: error: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    assert not out.exists()
    assert {p for p in tmp_path.rglob("*")} == before  # nothing written


@pytest.mark.parametrize("mapping, needles", GENERATED + HAND)
def test_bad_study_file_is_exit_2_naming_key_and_value(mapping, needles, tmp_path, capsys, hang_guard, no_study_runs):
    study = tmp_path / "case.toml"
    study.write_text(toml_doc(mapping))
    before = set(tmp_path.rglob("*"))
    rc, err, out = _run_cli(tmp_path, study, capsys)
    _assert_clean_rejection(rc, err, out, needles + ["case.toml"], tmp_path, before)


def _write_raw(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


FILE_CASES = [
    pytest.param(lambda d: _write_raw(d, "case.toml", b"[study\nkind = 1"), ["case.toml", "not valid TOML"], id="not TOML"),
    pytest.param(lambda d: _write_raw(d, "case.toml", b'[study]\nkind = "paper_reproduction"\n\xff\xfe'),
                 ["case.toml", "not UTF-8"], id="not UTF-8"),
    pytest.param(lambda d: _write_raw(d, "case.toml", f"a = {DEEP}\n".encode()), ["case.toml", "nested too deeply"],
                 id="nested arrays"),
    pytest.param(lambda d: _write_raw(d, "case.toml", ("a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n").encode()),
                 ["case.toml", "nested too deeply"], id="nested tables"),
    pytest.param(lambda d: _write_raw(d, "case.toml", ("t = 1" + "0" * 5000 + "\n").encode()),
                 ["case.toml", "not valid TOML", "4300 digits"], id="5000-digit int"),
    pytest.param(lambda d: (d / "dir.toml").mkdir() or d / "dir.toml", ["dir.toml", "is a directory"],
                 id="study file is a directory"),
    pytest.param(lambda d: d / "missing.toml", ["missing.toml", "not found"], id="study file missing"),
    pytest.param(lambda d: (_write_raw(d, "traj.toml", b"\xff\xfe\x00"),
                            _write_raw(d, "case.toml", b'[study]\nkind = "proof_audit"\ntrajectories = "traj.toml"\n'))[1],
                 ["case.toml", "study.trajectories", "'traj.toml'", "not UTF-8"], id="trajectories not UTF-8"),
    pytest.param(lambda d: (_write_raw(d, "traj.toml", b"this is [not toml"),
                            _write_raw(d, "case.toml", b'[study]\nkind = "proof_audit"\ntrajectories = "traj.toml"\n'))[1],
                 ["case.toml", "study.trajectories", "'traj.toml'", "not valid TOML"], id="trajectories not TOML"),
    pytest.param(lambda d: ((d / "traj").mkdir(),
                            _write_raw(d, "case.toml", b'[study]\nkind = "proof_audit"\ntrajectories = "traj"\n'))[1],
                 ["case.toml", "study.trajectories", "'traj'", "is a directory"], id="trajectories a directory"),
]


@pytest.mark.parametrize("make, needles", FILE_CASES)
def test_unreadable_study_file_is_exit_2_naming_it(make, needles, tmp_path, capsys, hang_guard, no_study_runs):
    study = make(tmp_path)
    before = set(tmp_path.rglob("*"))
    rc, err, out = _run_cli(tmp_path, study, capsys)
    _assert_clean_rejection(rc, err, out, needles, tmp_path, before)


def test_bad_scheduler_is_exit_2_before_a_store_exists(tmp_path, capsys, hang_guard, no_study_runs, repo):
    before = set(tmp_path.rglob("*"))
    out = tmp_path / "out"
    rc = main(["run", str(repo / "studies" / "monte_carlo.toml"), "--quick", "--output", str(out),
               "--scheduler", "not an address"])
    _assert_clean_rejection(rc, capsys.readouterr().err, out, ["--scheduler", "'not an address'"], tmp_path, before)


# --------------------------------------------------------------------------- API calls


def _scenario():
    return Scenario(t_final=0.1)


API_CASES = [
    pytest.param(lambda: _sim("x"), SimulationTypeError, ["scenario", "'x'"], id="simulate('x')"),
    pytest.param(lambda: _sim(None), SimulationTypeError, ["scenario", "None"], id="simulate(None)"),
    pytest.param(lambda: _sim(_scenario(), loop="x"), SimulationTypeError, ["loop", "'x'"], id="loop='x'"),
    pytest.param(lambda: _sim(_scenario(), progress=5), SimulationTypeError, ["progress", "5"], id="progress=5"),
    pytest.param(lambda: _sim(_scenario(), engine="fast"), ParameterError, ["engine", "'fast'"], id="engine='fast'"),
    pytest.param(lambda: _sim(_scenario(), engine=["compiled"]), ParameterError, ["engine", "['compiled']"],
                 id="engine list"),
    pytest.param(lambda: Scenario(t_final="x"), ParameterError, ["t_final", "'x'"], id="Scenario(t_final='x')"),
    pytest.param(lambda: Scenario(plant=5), ParameterError, ["plant", "5"], id="Scenario(plant=5)"),
    pytest.param(lambda: Scenario(t_final=BIG), ParameterError, ["t_final", "401 digits"], id="Scenario(t_final=10**400)"),
    pytest.param(lambda: replace_path(_scenario(), "plant.nope", 1.0), ConfigError, ["plant.nope"], id="replace_path"),
    pytest.param(lambda: _reference().breakpoints(1e12), ParameterError, ["reference.period_s", "t_final = 1e+12"],
                 id="breakpoints(1e12)"),
    pytest.param(lambda: _mc_run_bad_scheduler(), ParameterError, ["--scheduler", "'not an address'"],
                 id="monte_carlo.run(scheduler=...)"),
    pytest.param(lambda: _output_on_a_file(), OutputError, ["is a file"], id="OutputSet on a file"),
    pytest.param(lambda: _build("x"), SimulationTypeError, ["build_closed_loop", "'x'"], id="build_closed_loop('x')"),
    pytest.param(lambda: _mc().run("x"), SimulationTypeError, ["config", "'x'"], id="monte_carlo.run('x')"),
    pytest.param(lambda: _mc().run(_mc().load(_mc_file(), "api.toml"), progress=5), SimulationTypeError,
                 ["progress", "5"], id="monte_carlo.run(progress=5)"),
    pytest.param(lambda: _load(5), SimulationTypeError, ["load_study", "5"], id="load_study(5)"),
    pytest.param(lambda: _load(None), SimulationTypeError, ["load_study", "None"], id="load_study(None)"),
]


def _sim(*a, **k):
    from kkv_analysis.simulation import simulate

    return simulate(*a, **k)


def _build(x):
    from kkv_analysis.closed_loop import build_closed_loop

    return build_closed_loop(x)


def _mc():
    from kkv_analysis.studies.monte_carlo import study as monte_carlo

    return monte_carlo


def _load(x):
    from kkv_analysis.studies import load_study

    return load_study(x)


def _reference():
    from kkv_analysis.blocks.reference import ReferenceParams

    return ReferenceParams()


_TMP: list[Path] = []


def _mc_run_bad_scheduler():
    from kkv_analysis.studies.monte_carlo import study as mc

    cfg = mc.load(_mc_file(), "api.toml")
    mc.run(cfg, scheduler="not an address", output_dir=_TMP[0] / "out")


def _output_on_a_file():
    from kkv_analysis.report.outputs import OutputSet

    f = _TMP[0] / "a_file"
    f.write_text("x")
    OutputSet(f, "s").prepare()


@pytest.mark.parametrize("call, exc_type, needles", API_CASES)
def test_bad_api_call_is_a_named_error(call, exc_type, needles, tmp_path, hang_guard):
    _TMP[:] = [tmp_path]
    with pytest.raises(exc_type) as exc:
        call()
    for needle in needles:
        assert needle in str(exc.value), (needle, str(exc.value))
    assert not (tmp_path / "out").exists()  # nothing written (no store left behind)


def test_catalogue_size():
    # the issue asks for at least 100 cases, most generated from the metadata
    total = len(GENERATED) + len(HAND) + len(FILE_CASES) + len(API_CASES) + 1  # + the --scheduler case
    assert len(GENERATED) >= 100 and total >= 150, (len(GENERATED), total)
