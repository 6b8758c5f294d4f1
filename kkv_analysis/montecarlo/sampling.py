"""Seeded distributions over scenario parameters, reproducible sample by sample.

A study file's ``[distributions]`` table names scenario parameters by their
dotted path (``plant.inertia_scale``, ``initial.xi_deg``, ...) and gives each
a distribution. Either spelling works (and they may be mixed)::

    [distributions]
    "plant.inertia_scale" = { dist = "uniform", lo = 0.8, hi = 1.2 }

    [distributions.plant]
    delta_G = { dist = "uniform", lo = -0.05, hi = 0.05, mode = "add" }

Keys of one entry
-----------------
``dist``
    ``"uniform"`` (``lo``, ``hi`` required, ``lo <= hi``; ``lo = hi`` holds
    an element fixed) or ``"normal"`` (``mean``, ``std > 0`` required;
    optional ``lo`` and/or ``hi`` truncate it, ``lo < hi``).
``lo``, ``hi``, ``mean``, ``std``
    A number (the same for every element) or an array of the parameter's
    shape (one per element, e.g. a 3x3 table for a matrix).
``mode``
    How the draw ``x`` becomes the parameter value: ``"set"`` (value = x,
    default), ``"add"`` (value = nominal + x, e.g. "nominal + uniform
    perturbation of each element") or ``"scale"`` (value = nominal * x);
    the nominal value is the ``[base]`` scenario's.
``shared``
    ``false`` (default): every element is drawn independently. ``true``: one
    draw for all elements (fully correlated; each element through its own
    ``lo``/``hi``/``mean``/``std``).

Reproducibility
---------------
Draws use inverse-transform sampling: standard uniforms ``q`` from a
generator of their own, mapped through the quantile function of the
distribution (:mod:`scipy.stats` ``truncnorm.ppf`` for the normal). The
generator of parameter ``p`` in sample ``i`` is
``numpy.random.default_rng([seed, i, crc32(p)])``, so the value of ``p`` in
sample ``i`` depends on nothing but the seed, ``i``, ``p`` and ``p``'s own
entry: not on the number of workers, the order in which samples run, the
chunking, nor on which other parameters are sampled.

A sampled value outside the parameter's domain (say a negative inertia
scale) is *not* rejected here: the scenario built from it fails validation,
and the study records that sample as invalid with the message.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from ..errors import ConfigError, ParameterError
from ..parameters import Validated, _nested_type, check_value, from_mapping
from ..scenario import Scenario, apply_overrides, scenario_from_mapping

__all__ = [
    "DIST_KINDS",
    "MODES",
    "ParameterDistribution",
    "element_names",
    "flatten_values",
    "parse_distributions",
    "sample_generator",
    "sample_values",
    "sample_values_many",
    "scenario_for_sample",
    "value_domain",
    "domain_of",
]

DIST_KINDS = ("uniform", "normal")
MODES = ("set", "add", "scale")
_SPEC_KEYS = ("dist", "lo", "hi", "mean", "std", "mode", "shared")
_REAL_DOMAINS = ("finite", "positive", "nonneg", "range", "open_range")


@dataclass(frozen=True)
class ParameterDistribution:
    """The distribution of one scenario parameter (validated by :func:`parse_distributions`).

    Attributes
    ----------
    path : str
        Dotted path of the parameter in a :class:`~kkv_analysis.scenario.Scenario`.
    dist : {"uniform", "normal"}
    mode : {"set", "add", "scale"}
    shared : bool
        One draw for all elements instead of one per element.
    shape : tuple of int
        Shape of the parameter (``()`` scalar, ``(3,)``, ``(3, 3)``).
    nominal : tuple of float
        The base scenario's value, flattened (row-major).
    lo, hi, mean, std : tuple of float or None
        Distribution parameters per element (flattened, broadcast from a
        scalar); ``None`` when not given. Infinite ``lo``/``hi`` mean "not
        truncated" for the normal.
    unit : str
        Unit of the parameter (for reports).
    """

    path: str
    dist: str
    mode: str
    shared: bool
    shape: tuple[int, ...]
    nominal: tuple[float, ...]
    lo: tuple[float, ...] | None
    hi: tuple[float, ...] | None
    mean: tuple[float, ...] | None = None
    std: tuple[float, ...] | None = None
    unit: str = ""

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=int))

    def quantile(self, q: np.ndarray, repeat: int = 1) -> np.ndarray:
        """The draw ``x`` for standard uniforms ``q`` (flat, one per element; ``repeat`` values of the
        parameter one after the other)."""
        if self.dist == "uniform":
            lo, hi = np.tile(np.asarray(self.lo), repeat), np.tile(np.asarray(self.hi), repeat)
            return lo + q * (hi - lo)
        mean, std = np.tile(np.asarray(self.mean), repeat), np.tile(np.asarray(self.std), repeat)
        lo = np.tile(np.asarray(self.lo), repeat) if self.lo is not None else np.full(self.size * repeat, -np.inf)
        hi = np.tile(np.asarray(self.hi), repeat) if self.hi is not None else np.full(self.size * repeat, np.inf)
        return stats.truncnorm.ppf(q, (lo - mean) / std, (hi - mean) / std, loc=mean, scale=std)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One value of the parameter (array of :attr:`shape`; a 0-d array for a scalar)."""
        return self.sample_many([rng])[0]

    def sample_many(self, rngs: list[np.random.Generator]) -> list[np.ndarray]:
        """One value per generator, as :meth:`sample` draws it from each, mapped in one vectorised call.

        The quantile function, the mode and the reshape act element by
        element, so each value is the one :meth:`sample` gives for its
        generator alone (``tests/test_monte_carlo_batch.py`` checks it).
        """
        n = len(rngs)
        if n == 0:
            return []
        q = np.stack([rng.random(1 if self.shared else self.size) for rng in rngs])
        q = np.broadcast_to(q, (n, self.size)).reshape(n * self.size)
        x = self.quantile(q, repeat=n)
        nominal = np.tile(np.asarray(self.nominal), n)
        if self.mode == "add":
            x = nominal + x
        elif self.mode == "scale":
            x = nominal * x
        x = np.asarray(x, dtype=float).reshape((n, *self.shape))
        return [x[k] for k in range(n)]

    def describe(self) -> dict[str, Any]:
        """Plain data (JSON) of the entry: what the study file said, resolved."""
        out: dict[str, Any] = {"path": self.path, "dist": self.dist, "mode": self.mode, "shared": self.shared,
                               "shape": list(self.shape), "unit": self.unit, "nominal": list(self.nominal)}
        for key in ("lo", "hi", "mean", "std"):
            v = getattr(self, key)
            if v is not None:
                out[key] = [x if math.isfinite(x) else str(x) for x in v]
        return out

    def text(self) -> str:
        """One line for a report, e.g. ``uniform [0.8, 1.2], per element, value = nominal * x``."""

        def compact(v: tuple[float, ...]) -> str:
            return f"{v[0]:.6g}" if len(set(v)) == 1 else "[" + ", ".join(f"{x:.4g}" for x in v) + "]"

        if self.dist == "uniform":
            body = f"uniform [{compact(self.lo)}, {compact(self.hi)}]"
        else:
            body = f"normal(mean {compact(self.mean)}, std {compact(self.std)})"
            if self.lo is not None or self.hi is not None:
                lo = compact(self.lo) if self.lo is not None else "-inf"
                hi = compact(self.hi) if self.hi is not None else "inf"
                body += f" truncated to [{lo}, {hi}]"
        if self.size > 1:
            body += ", one draw for all elements" if self.shared else ", per element"
        how = {"set": "value = x", "add": "value = nominal + x", "scale": "value = nominal * x"}[self.mode]
        return f"{body}; {how}"


def _field_meta(path: str) -> Mapping[str, Any]:
    """Metadata of the scenario field at dotted ``path`` (ConfigError if none)."""
    cls: type = Scenario
    parts = path.split(".")
    for k, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        where = ".".join(parts[:k]) or "a scenario"
        if part not in fields:
            raise ConfigError(f"unknown parameter '{path}'; {where} has: {', '.join(sorted(fields))}")
        nested = _nested_type(cls, part)
        if k == len(parts) - 1:
            if nested is not None:
                raise ConfigError(f"'{path}' is a table, not a parameter; name one of its fields, e.g. '{path}.{dataclasses.fields(nested)[0].name}'")
            meta = fields[part].metadata
            if meta.get("domain") not in _REAL_DOMAINS:
                raise ConfigError(f"parameter '{path}' is {meta.get('domain')}-valued; only real-valued parameters can be sampled")
            return meta
        if nested is None:
            raise ConfigError(f"unknown parameter '{path}'; '{'.'.join(parts[:k + 1])}' is a value, not a table")
        cls = nested
    raise ConfigError(f"unknown parameter '{path}'")  # pragma: no cover - empty path caught by the caller


def value_domain(path: str) -> tuple[float, float, bool]:
    """The domain of the scenario parameter at ``path``: ``(lo, hi, open)``, ``open`` when ``lo`` is excluded
    (a ``positive`` parameter: ``(0, inf, True)``; ``finite``: ``(-inf, inf, False)``).

    Raises
    ------
    ConfigError
        Not a real-valued scenario parameter.
    """
    return domain_of(_field_meta(path))


def domain_of(meta: Mapping[str, Any]) -> tuple[float, float, bool]:
    """:func:`value_domain` from a parameter's metadata (its ``domain``, ``lo``, ``hi``)."""
    d, lo, hi = meta["domain"], meta.get("lo"), meta.get("hi")
    if d == "positive":
        return 0.0, math.inf, True
    if d == "nonneg":
        return 0.0, math.inf, False
    if d in ("range", "open_range"):
        return (-math.inf if lo is None else float(lo)), (math.inf if hi is None else float(hi)), d == "open_range"
    return -math.inf, math.inf, False


def _nominal(base: Validated, path: str) -> np.ndarray:
    obj: Any = base
    for part in path.split("."):
        obj = getattr(obj, part)
    return np.asarray(obj, dtype=float)


def _walk(table: Mapping[str, Any], prefix: str, source: str, out: dict[str, Mapping[str, Any]]) -> None:
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and "dist" in value:
            if path in out:
                raise ConfigError(f"{source}: distributions.{path} is given twice")
            out[path] = value
        elif isinstance(value, Mapping):
            _walk(value, path, source, out)
        else:
            raise ConfigError(
                f"{source}: distributions.{path} must be a table such as "
                f"{{ dist = \"uniform\", lo = ..., hi = ... }}; got {value!r}"
            )


def _per_element(value: Any, where: str, shape: tuple[int, ...], **spec: Any) -> tuple[float, ...]:
    """A number or an array of ``shape``, validated and flattened (broadcast)."""
    size = int(np.prod(shape, dtype=int))
    if shape == () or not isinstance(value, (list, tuple)):
        return (float(check_value(where, value, **spec)),) * size
    arr = np.asarray(check_value(where, value, shape=shape, **spec), dtype=float)
    return tuple(float(x) for x in arr.ravel())


def _parse_one(path: str, spec: Mapping[str, Any], base: Scenario, source: str) -> ParameterDistribution:
    where = f"distributions.{path}"
    try:
        meta = _field_meta(path)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {where}: {exc}") from None
    unknown = sorted(set(spec) - set(_SPEC_KEYS))
    if unknown:
        raise ConfigError(f"{source}: unknown key '{where}.{unknown[0]}'; expected one of: {', '.join(_SPEC_KEYS)}")
    shape = tuple(meta["shape"])
    try:
        dist = check_value(f"{where}.dist", spec["dist"], domain="choice", choices=DIST_KINDS)
        mode = check_value(f"{where}.mode", spec.get("mode", "set"), domain="choice", choices=MODES)
        shared = check_value(f"{where}.shared", spec.get("shared", False), domain="bool")
        needed = ("lo", "hi") if dist == "uniform" else ("mean", "std")
        allowed = ("lo", "hi") if dist == "uniform" else ("mean", "std", "lo", "hi")
        for key in needed:
            if key not in spec:
                raise ConfigError(f"{source}: missing required key '{where}.{key}' (dist = {dist!r} needs {', '.join(needed)})")
        for key in ("lo", "hi", "mean", "std"):
            if key in spec and key not in allowed:
                raise ConfigError(f"{source}: '{where}.{key}' does not apply to dist = {dist!r} (it takes {', '.join(allowed)})")
        vals: dict[str, tuple[float, ...] | None] = {}
        for key in ("lo", "hi", "mean"):
            vals[key] = _per_element(spec[key], f"{where}.{key}", shape) if key in spec else None
        vals["std"] = _per_element(spec["std"], f"{where}.std", shape, domain="positive") if "std" in spec else None
        lo, hi = vals["lo"], vals["hi"]
        if lo is not None and hi is not None:
            strict = dist == "normal"
            for k, (a, b) in enumerate(zip(lo, hi)):
                if (a >= b) if strict else (a > b):
                    idx = "" if shape == () else "[" + "][".join(map(str, np.unravel_index(k, shape))) + "]"
                    rel = "<" if strict else "<="
                    raise ParameterError(f"{where}.lo{idx} must be {rel} {where}.hi{idx}; got lo = {a:g}, hi = {b:g}")
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None
    nominal = _nominal(base, path)
    return ParameterDistribution(
        path=path, dist=dist, mode=mode, shared=shared, shape=shape,
        nominal=tuple(float(x) for x in nominal.ravel()),
        lo=vals["lo"], hi=vals["hi"], mean=vals["mean"], std=vals["std"], unit=meta.get("unit", ""),
    )


def parse_distributions(table: Any, base: Scenario, source: str) -> tuple[ParameterDistribution, ...]:
    """Validate a ``[distributions]`` table against the base scenario.

    Parameters
    ----------
    table : Mapping
        The parsed table (dotted keys and nested tables both accepted).
    base : Scenario
        The validated ``[base]`` scenario (nominal values for ``add``/``scale``).
    source : str
        File name used in messages.

    Returns
    -------
    tuple of ParameterDistribution
        Sorted by path.

    Raises
    ------
    ConfigError
        Not a table, unknown parameter or key, missing key, key that does not
        apply to the distribution.
    ParameterError
        A value outside its domain (``std <= 0``, ``lo > hi``, a wrong shape,
        a non-number), naming the file, the dotted key and the value.
    """
    if not isinstance(table, Mapping) or not table:
        raise ConfigError(f"{source}: 'distributions' must be a non-empty table of parameter distributions; got {table!r}")
    specs: dict[str, Mapping[str, Any]] = {}
    _walk(table, "", source, specs)
    return tuple(_parse_one(path, specs[path], base, source) for path in sorted(specs))


def sample_generator(seed: int, index: int, path: str) -> np.random.Generator:
    """The generator of parameter ``path`` in sample ``index`` (see the module notes)."""
    return np.random.default_rng([int(seed), int(index), zlib.crc32(path.encode("utf-8"))])


def sample_values(distributions: tuple[ParameterDistribution, ...], seed: int, index: int) -> dict[str, np.ndarray]:
    """The sampled value of every parameter in sample ``index``, keyed by path."""
    return {d.path: d.sample(sample_generator(seed, index, d.path)) for d in distributions}


def sample_values_many(distributions: tuple[ParameterDistribution, ...], seed: int,
                       indices: list[int]) -> list[dict[str, np.ndarray]]:
    """:func:`sample_values` of every sample in ``indices`` (the same values), each distribution mapped once."""
    per_path = {d.path: d.sample_many([sample_generator(seed, i, d.path) for i in indices]) for d in distributions}
    return [{path: per_path[path][k] for path in per_path} for k in range(len(indices))]


def element_names(path: str, shape: tuple[int, ...]) -> list[str]:
    """Names of the elements of a parameter: ``p``, ``p[0]``, ``p[0][1]`` (row-major)."""
    if shape == ():
        return [path]
    return [path + "".join(f"[{i}]" for i in idx) for idx in np.ndindex(*shape)]


def flatten_values(values: Mapping[str, np.ndarray]) -> dict[str, float]:
    """``{element name: value}`` of sampled values (names as :func:`element_names`)."""
    out: dict[str, float] = {}
    for path, v in values.items():
        v = np.asarray(v, dtype=float)
        out.update(zip(element_names(path, v.shape), (float(x) for x in v.ravel())))
    return out


def _nested(values: Mapping[str, np.ndarray]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for path, v in values.items():
        *heads, last = path.split(".")
        node = out
        for h in heads:
            node = node.setdefault(h, {})
        node[last] = np.asarray(v).tolist()
    return out


def _overlay(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``apply_overrides(base, over)`` without its deep copy: new tables along ``over``'s paths, ``base``'s
    values shared (``from_mapping`` reads a table and never changes it)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _overlay(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def scenario_for_sample(base_mapping: Mapping[str, Any], values: Mapping[str, np.ndarray], index: int,
                        *, label: str | None = None, base: Scenario | None = None) -> Scenario:
    """The validated scenario of sample ``index``: ``[base]`` with the sampled values.

    ``label`` (default ``"sample <index>"``) names the scenario and starts
    the messages: the worst-case search applies its parameter vectors with
    this same function under labels of its own.

    ``base``, when given, is the validated scenario of ``base_mapping``
    (``base.to_dict() == base_mapping``): only the sections the values change
    (``plant``, ``initial``, ...) are then built and validated again, from
    ``base_mapping`` merged with the values, and the others are ``base``'s own
    (frozen) objects. The scenario, and the message of an invalid one, are
    the same as without ``base`` (``from_mapping`` of the whole merged table
    builds each section from its table in field order, then the scenario:
    equal sections, the same first error); values for a top-level field
    (not a section) take that path.

    Raises
    ------
    ParameterError, ConfigError
        The sampled values make an invalid scenario; the message starts with
        ``sample <index>:`` (or the label) and names the parameter, its value and its domain.
    """
    name = f"sample {index}" if label is None else label
    overrides = _nested(values)
    sections = {k: _nested_type(Scenario, k) for k in overrides}
    if base is not None and all(t is not None and isinstance(overrides[k], Mapping) and isinstance(base_mapping.get(k), Mapping)
                                for k, t in sections.items()):
        changed = {}
        for f in dataclasses.fields(Scenario):  # from_mapping's order
            if f.name in overrides:
                table = _overlay(base_mapping[f.name], overrides[f.name])
                changed[f.name] = from_mapping(sections[f.name], table, source=name, prefix=f.name)
        try:
            return dataclasses.replace(base, name=name, **changed)
        except ParameterError as exc:  # as from_mapping words an error of the scenario itself
            raise ParameterError(f"{name}: {exc}") from None
    merged = apply_overrides(base_mapping, overrides)
    merged["name"] = name
    return scenario_from_mapping(merged, source=name)
