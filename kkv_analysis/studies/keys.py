"""The study-file reference: every key of every study kind with its type, unit, default, domain and meaning.

Scenario keys (``[base]`` and every ``overrides`` table) come straight from the parameter metadata the
reports use (:func:`kkv_analysis.parameters.param` on :class:`~kkv_analysis.scenario.Scenario`); so do the
``[study]`` keys of every kind, each of which declares its settings in :data:`SETTINGS_OF` (for example
:class:`~kkv_analysis.studies.monte_carlo.config.MonteCarloSettings`,
:class:`~kkv_analysis.studies.worst_case.config.WorstCaseSettings`). The tables outside ``[study]`` (a
scenario's runs, the margins study's sweeps) and the few plain fields of those settings (:data:`_PLAIN_FIELDS`)
are declared here once, and a test checks this catalogue against each study's own set of accepted keys and
against the defaults its ``load`` applies (so the two cannot drift apart).

Used by ``kkv keys KIND`` / ``kkv describe STUDY.toml``, by the generated reference page
``docs/study-keys.md`` (:func:`markdown`) and by the JSON Schema for editors (:func:`json_schema`).
"""

from __future__ import annotations

import dataclasses
import importlib
import typing
from dataclasses import dataclass
from typing import Any

from ..parameters import Validated, _domain_text
from .registry import STUDIES

__all__ = ["KeyDoc", "keys_of", "scenario_keys", "markdown", "json_schema", "KINDS_TEXT", "SETTINGS_OF",
           "settings_class"]


@dataclass(frozen=True)
class KeyDoc:
    """One key of a study file.

    Parameters
    ----------
    key : str
        Dotted path in the file (``study.transient_s``, ``base.controller.k_xi``,
        ``conditions[].overrides``).
    type : str
        ``number``, ``integer``, ``string``, ``boolean``, ``array of 3 numbers``, ``3×3 matrix``, ``table``,
        ``array of tables``.
    unit : str
        Physical unit ("" for none).
    default : str
        The default as TOML would write it, or ``"required"``.
    domain : str
        What values are accepted.
    doc : str
        Meaning, with the paper's equation where it has one.
    """

    key: str
    type: str
    unit: str
    default: str
    domain: str
    doc: str


#: One line per study kind (``kkv list``).
KINDS_TEXT = {
    "paper_reproduction": "the paper's simulation study (Sec. 4, Figs. 2–7) under three working conditions, and "
                          "the configuration as printed",
    "method_comparison": "the proposed law against the DOBC baseline and the law without adaptation (Figs. 8–10)",
    "proof_audit": "numerical audit of every lemma, assumption and step of the Lyapunov proof, with LMIs",
    "margins": "trim, linearisation and stability margins (classical, delay, disk, multi-loop) across the envelope",
    "monte_carlo": "Monte Carlo robustness over an uncertainty set, on dask (local by default)",
    "overview": "every claim of the paper with a verdict and its evidence, from the six studies",
    "worst_case": "worst case of the Monte Carlo uncertainty set by differential evolution on dask (band distance, "
                  "tracking error, disk margin, failing scale of the set), against sampling",
    "retune": "retuned observer and controller gains by NSGA-II on dask: the Pareto front of the input-output disk "
              "margin against the tracking error, under the margin thresholds, the band and a tracking limit",
    "robust_stability": "robust stability over the Monte Carlo uncertainty box: a proven lower bound on the "
                        "stability margin (mixed mu, every frequency), verified destabilising members of the "
                        "nonlinear loop, worst-case disk margins, on dask",
}


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return str(v)


def _type_of(meta: dict) -> str:
    d, shape = meta.get("domain", "finite"), tuple(meta.get("shape", ()))
    if d == "bool":
        return "boolean"
    if d in ("choice", "text"):
        return "string"
    if d == "int":
        return "integer"
    if shape == ():
        return "number"
    if len(shape) == 1:
        return f"array of {shape[0]} numbers"
    return "×".join(map(str, shape)) + " matrix"


def validated_keys(cls: type, prefix: str) -> list[KeyDoc]:
    """The keys of a :class:`~kkv_analysis.parameters.Validated` class, from its field metadata."""
    out: list[KeyDoc] = []
    hints = typing.get_type_hints(cls)
    inst = cls()
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}" if prefix else f.name
        value = getattr(inst, f.name)
        sub = hints.get(f.name)
        if isinstance(value, Validated) or (isinstance(sub, type) and issubclass(sub, Validated)):
            out.extend(validated_keys(type(value), key))
            continue
        meta = dict(f.metadata)
        if not meta:
            if key in _PLAIN_FIELDS:
                out.append(_PLAIN_FIELDS[key])
            continue
        has_default = f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        out.append(KeyDoc(key, _type_of(meta), meta.get("unit", ""), _toml(value) if has_default else "required",
                          _domain_text(meta) if meta.get("domain") else "", meta.get("doc", "")))
    return out


#: Fields validated by hand (no :func:`~kkv_analysis.parameters.param` metadata), documented here.
_PLAIN_FIELDS = {
    "study.sigmas": KeyDoc("study.sigmas", "array of numbers", "", "[0]", "each in [-2, 2]", "disk-margin skews σ"),
    **{f"study.thresholds.{name}": KeyDoc(f"study.thresholds.{name}", "number", unit, "(none)", "finite and > 0",
                                          f"{what} threshold; a threshold not given is not tested")
       for name, unit, what in (("gain_margin_db", "dB", "gain-margin"), ("phase_margin_deg", "deg", "phase-margin"),
                                ("delay_margin_s", "s", "delay-margin"), ("disk_alpha", "", "disk-margin α"))},
    "study.trajectories": KeyDoc(
        "study.trajectories", "string", "", "(none)", "path of a paper_reproduction study file, relative to this one",
        "the runs whose trajectories the along-trajectory checks use"),
    "study.margins.thresholds.delay_margin_s": KeyDoc(
        "study.margins.thresholds.delay_margin_s", "number", "s", "(none)", "finite and > 0 (optional)",
        "least delay margin per loop; without it the delay margins are tabulated but not tested"),
}


def scenario_keys(prefix: str) -> list[KeyDoc]:
    """Every scenario key under ``prefix`` (``base``, ``conditions[].overrides``, ...)."""
    from ..scenario import Scenario

    return validated_keys(Scenario, prefix)


def _k(key, type_, default, domain, doc, unit=""):
    return KeyDoc(key, type_, unit, default, domain, doc)



def _entries(table: str, what: str) -> list[KeyDoc]:
    return [
        _k(f"{table}", "array of tables", "[]", f"[[{table}]] entries", what),
        _k(f"{table}[].name", "string", "required", "unique; gives the run's file name", "run name"),
        _k(f"{table}[].description", "string", '""', "any text", "what the run is"),
        _k(f"{table}[].overrides", "table", "{}", "a partial scenario (the scenario keys below, under overrides)",
           "merged into [base] for this run"),
    ]


#: The keys outside ``[study]`` of the kinds whose ``[study]`` table is declared (:data:`SETTINGS_OF`).
_STUDY = {
    "paper_reproduction": [
        _k("base", "table", "required", "a scenario", "the scenario every run starts from"),
        *_entries("conditions", "working conditions (at least one)"),
        *_entries("variants", "the configuration as printed and each departure on its own"),
    ],
    "method_comparison": [
        _k("base", "table", "required", "a scenario", "the scenario every run starts from"),
        *_entries("scenarios", "scenarios (each run with every method)"),
        *_entries("methods", "control methods (each run in every scenario)"),
    ],
    "proof_audit": [
        _k("base", "table", "{}", "a scenario", "the scenario the audit checks"),
    ],
    "margins": [
        _k("study.frequency_check.omega", "array of numbers", "required", "1 to 64 numbers, each finite and > 0",
           "frequencies of the nonlinear loop's frequency-response check at the nominal trim (one sine run each "
           "per channel; the table is optional: without it no check runs)", "rad/s"),
        _k("study.frequency_check.quick_omega", "array of numbers", "(omega)", "1 to 64 numbers, each finite and > 0",
           "the check's frequencies in --quick", "rad/s"),
        _k("study.frequency_check.input_amplitude", "number", "required", "finite and > 0",
           "amplitude of the sine added to the plant input u", "u units"),
        _k("study.frequency_check.output_amplitude_deg", "number", "required", "finite and > 0",
           "amplitude of the sine added to the measured attitude", "deg"),
        _k("study.frequency_check.channels", "array of integers", "[0, 1, 2]", "distinct axes 0, 1, 2",
           "axes injected on (pitch, yaw, roll), at both points"),
        _k("study.frequency_check.quick_channels", "array of integers", "[0]", "distinct axes 0, 1, 2",
           "axes injected on in --quick"),
        _k("study.frequency_check.settle_periods", "integer", "3", "an integer in [0, 1000]",
           "periods of transient before the fit"),
        _k("study.frequency_check.fit_periods", "integer", "2", "an integer in [1, 1000]",
           "whole periods the Fourier fit spans"),
        _k("base", "table", "{}", "a scenario", "the scenario at the operating points"),
        _k("sweeps", "array of tables", "[]", "[[sweeps]] entries", "one-parameter sweeps"),
        _k("sweeps[].name", "string", "required", "unique", "sweep name"),
        _k("sweeps[].description", "string", '""', "any text", "what the sweep shows"),
        _k("sweeps[].parameter", "string", "required", "a scenario key, or 'pitch'/'yaw'/'roll' of the trim",
           "what is swept"),
        _k("sweeps[].values", "array of numbers or table", "required",
           "a non-empty list of finite numbers, or {start, stop, num} with num in [1, 1000]", "swept values"),
        _k("sweeps[].abscissa", "string", "(the parameter)", "any text", "x-axis label"),
        _k("sweeps[].quick_values", "integer", "(all)", "a positive integer", "values kept by --quick"),
        _k("maps", "array of tables", "[]", "[[maps]] entries", "two-parameter maps"),
        _k("maps[].name", "string", "required", "unique", "map name"),
        _k("maps[].description", "string", '""', "any text", "what the map shows"),
        _k("maps[].x", "table", "required", "parameter and values, as a sweep", "the map's x axis"),
        _k("maps[].y", "table", "required", "parameter and values, as a sweep", "the map's y axis"),
        _k("maps[].quick_values", "integer", "(all)", "a positive integer", "values per axis kept by --quick"),
        _k("alternatives", "array of tables", "[]", "[[alternatives]] entries", "other configurations analysed at "
           "the nominal point (e.g. the DOBC baseline)"),
        _k("alternatives[].name", "string", "required", "unique", "alternative name"),
        _k("alternatives[].description", "string", '""', "any text", "what it is"),
        _k("alternatives[].overrides", "table", "{}", "a partial scenario", "merged into [base]"),
    ],
    "monte_carlo": [
        _k("base", "table", "{}", "a scenario", "the nominal scenario every sample perturbs"),
        _k("distributions", "table", "required", "one table per uncertain scenario key",
           "the uncertainty set: distributions.<scenario key> = {dist, lo, hi | mean, std, mode, shared}"),
        _k("distributions.<key>.dist", "string", "required", "one of 'uniform', 'normal'", "distribution"),
        _k("distributions.<key>.lo", "number or array", "required for uniform", "<= hi", "lower bound"),
        _k("distributions.<key>.hi", "number or array", "required for uniform", ">= lo", "upper bound"),
        _k("distributions.<key>.mean", "number or array", "required for normal", "finite", "mean"),
        _k("distributions.<key>.std", "number or array", "required for normal", "finite and > 0",
           "standard deviation"),
        _k("distributions.<key>.mode", "string", '"set"', "one of 'set', 'add', 'scale'",
           "the draw replaces the nominal value, is added to it, or multiplies it"),
        _k("distributions.<key>.shared", "boolean", "false", "true or false",
           "one draw for every element of a vector or matrix"),
    ],
    "retune": [
        _k("gains", "array of tables", "required", "one table per decision variable",
           "the gains searched: [[gains]] parameter, lo, hi, scale"),
    ],
    "overview": [
        *[_k(f"studies.{k}", "string", "required", f"path of a {k} study file, relative to this one",
             f"the {k.replace('_', ' ')} study") for k in STUDIES],
    ],
}

#: The study kinds whose ``[study]`` table is exactly one :class:`~kkv_analysis.parameters.Validated` settings
#: class (the one validation style: the keys and the schema are generated from its fields): kind ->
#: ``"module:Class"``, imported on use. :func:`kkv_analysis.studies.register_kind` adds to it.
SETTINGS_OF: dict[str, str] = {
    "monte_carlo": "kkv_analysis.studies.monte_carlo.config:MonteCarloSettings",
    "retune": "kkv_analysis.studies.retune.config:RetuneSettings",
    "paper_reproduction": "kkv_analysis.studies.paper_reproduction.config:PaperSettings",
    "method_comparison": "kkv_analysis.studies.method_comparison.config:ComparisonSettings",
    "proof_audit": "kkv_analysis.studies.proof_audit.config:AuditSettings",
    "margins": "kkv_analysis.studies.margins.config:MarginsSettings",
    "overview": "kkv_analysis.studies.overview.config:OverviewSettings",
    "worst_case": "kkv_analysis.studies.worst_case.config:WorstCaseSettings",
    "robust_stability": "kkv_analysis.studies.robust_stability.config:RobustStabilitySettings",
}


#: The arrays of tables whose entries are declared as a dataclass of :func:`~kkv_analysis.parameters.param`
#: fields: kind -> (table, ``"module:Class"``), imported on use.
ENTRIES_OF: dict[str, tuple[str, str]] = {
    "retune": ("gains", "kkv_analysis.studies.retune.config:GainEntry"),
}


def settings_class(kind: str) -> type:
    """The settings class of ``kind`` (:data:`SETTINGS_OF`), imported."""
    module, _, name = SETTINGS_OF[kind].partition(":")
    cls = getattr(importlib.import_module(module), name, None)
    if not (isinstance(cls, type) and issubclass(cls, Validated)):
        raise TypeError(f"study kind {kind!r}: settings {SETTINGS_OF[kind]!r} is not a Validated class")
    return cls


#: Where each study kind takes a full or partial scenario.
_SCENARIO_AT = {
    "paper_reproduction": "base",
    "method_comparison": "base",
    "proof_audit": "base",
    "margins": "base",
    "monte_carlo": "base",
}


def keys_of(kind: str) -> list[KeyDoc]:
    """Every key of a study file of kind ``kind``: its own keys, then the scenario keys under ``base``.

    Raises
    ------
    ValueError
        An unknown kind (the message lists the kinds).
    """
    if kind not in KINDS_TEXT:
        raise ValueError(f"study kind must be one of {sorted(KINDS_TEXT)}; got {kind!r}")
    own = validated_keys(settings_class(kind), "study") if kind in SETTINGS_OF else []
    own += list(_STUDY.get(kind, ()))
    if kind in ENTRIES_OF:  # the entries of an array of tables, declared as a dataclass of param fields
        table, where = ENTRIES_OF[kind]
        module, _, name = where.partition(":")
        entry = getattr(importlib.import_module(module), name)
        own += [KeyDoc(f"{table}[].{f.name}", _type_of(dict(f.metadata)), f.metadata.get("unit", ""),
                       _toml(f.default) if f.default is not dataclasses.MISSING else "required",
                       _domain_text(dict(f.metadata)), f.metadata.get("doc", "")) for f in dataclasses.fields(entry)]
    at = _SCENARIO_AT.get(kind)
    return own + (scenario_keys(at) if at else [])


def markdown() -> str:
    """The reference page ``docs/study-keys.md`` (generated; a test keeps the committed copy current)."""
    lines = ["# Study-file keys", "",
             "Generated by `kkv keys --markdown` from the parameter metadata the reports use; do not edit.", ""]
    for kind, text in KINDS_TEXT.items():
        lines += [f"## `{kind}`", "", text[0].upper() + text[1:] + ".", "",
                  "| key | type | unit | default | domain | meaning |", "|---|---|---|---|---|---|"]
        for k in keys_of(kind):
            cells = [f"`{k.key}`", k.type, k.unit, f"`{k.default}`" if k.default not in ("required",) else "required",
                     k.domain, k.doc]
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _schema_of(k: KeyDoc) -> dict[str, Any]:
    s: dict[str, Any] = {"description": k.doc + (f" [{k.unit}]" if k.unit else "") + f" (domain: {k.domain})"}
    t = k.type
    if t == "number":
        s["type"] = "number"
    elif t == "integer":
        s["type"] = "integer"
    elif t == "string":
        s["type"] = "string"
    elif t == "boolean":
        s["type"] = "boolean"
    elif t.startswith("array of ") and t.endswith(" numbers") and t.split()[2].isdigit():
        n = int(t.split()[2])
        s.update(type="array", items={"type": "number"}, minItems=n, maxItems=n)
    elif t.endswith(" matrix"):
        r, c = (int(x) for x in t.split()[0].split("×"))
        s.update(type="array", minItems=r, maxItems=r,
                 items={"type": "array", "items": {"type": "number"}, "minItems": c, "maxItems": c})
    elif t == "table":
        s["type"] = "object"
    elif t == "array of tables":
        s.update(type="array", items={"type": "object"})
    elif t == "array of numbers or table":
        s["type"] = ["array", "object"]
    elif t.startswith("array"):
        s["type"] = "array"
    return s


def json_schema(kind: str) -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of a study file of kind ``kind``, for editors (e.g. Taplo / Even Better
    TOML). Nested tables come from the dotted keys; ``[]`` entries become array items; ``<key>`` entries
    (the Monte Carlo ``distributions`` table, whose keys are the scenario's) are left open."""
    root: dict[str, Any] = {"$schema": "https://json-schema.org/draft/2020-12/schema",
                            "title": f"kkv-analysis {kind} study file", "type": "object", "properties": {},
                            "additionalProperties": False}

    def node_for(parts: list[str]) -> dict[str, Any]:
        node = root
        for part in parts:
            if part.endswith("[]"):
                name = part[:-2]
                arr = node["properties"].setdefault(name, {"type": "array", "items": {"type": "object"}})
                arr.setdefault("items", {"type": "object"})
                node = arr["items"]
            else:
                node = node["properties"].setdefault(part, {"type": "object", "properties": {},
                                                            "additionalProperties": False})
            node.setdefault("properties", {})
        return node

    for k in keys_of(kind):
        if "<key>" in k.key:
            continue  # distributions.<scenario key>: a nested, open table (its keys are the scenario's)
        parts = k.key.split(".")
        parent = node_for(parts[:-1])
        last = parts[-1]
        if last.endswith("[]"):
            continue
        existing = parent["properties"].get(last)
        spec = _schema_of(k)
        if existing and existing.get("type") in ("object", "array") and spec.get("type") == existing.get("type"):
            existing["description"] = spec["description"]
        else:
            parent["properties"][last] = spec if not existing else {**existing, **spec}
        if k.default == "required":
            req = parent.setdefault("required", [])
            if last not in req:
                req.append(last)
    return root
