"""Monte Carlo samples as a pandas DataFrame: from a sample store (read-only) or from a list of records.

One row per sample, indexed by the sample index; the columns are ``outcome``, ``message``, ``wall_s``, the
metric columns of :data:`~kkv_analysis.montecarlo.task.METRIC_COLUMNS`, the sampled parameters as
``param.<scenario key>`` (a vector or matrix parameter as ``param.<key>[i]`` / ``[i][j]``) and, for the
samples that have them, the stability margins as ``margin.<name>``. ``None`` becomes NaN in numeric columns.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .store import SampleStore
from .task import METRIC_COLUMNS, RECORD_KEYS

__all__ = ["samples_frame", "read_samples", "open_samples"]


def _flat(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            _flat(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _flat(f"{prefix}[{i}]", v, out)
    else:
        out[prefix] = np.nan if value is None else value


def _number(v: Any) -> Any:
    if v is None:
        return np.nan
    if isinstance(v, str) and v in ("nan", "inf", "-inf"):
        return float(v)
    return v


def samples_frame(records: Iterable[Mapping[str, Any]]):
    """A DataFrame of sample records (as the store keeps them), one row per sample, sorted by index."""
    import pandas as pd

    rows = []
    for r in records:
        row: dict[str, Any] = {"index": int(r["index"]), "outcome": r["outcome"], "message": r.get("message", ""),
                               "wall_s": r.get("wall_s")}
        for k in METRIC_COLUMNS:
            row[k] = _number(r.get(k))
        _flat("param", r.get("params") or {}, row)
        margins = r.get("margins")
        if isinstance(margins, Mapping):
            flat: dict[str, Any] = {}
            _flat("margin", margins, flat)
            row.update({k: _number(v) for k, v in flat.items()})
        rows.append(row)
    frame = pd.DataFrame(rows)
    if frame.empty:
        return pd.DataFrame(columns=["outcome", "message", "wall_s", *METRIC_COLUMNS]).rename_axis("index")
    return frame.set_index("index").sort_index()


def open_samples(path: str | Path) -> SampleStore:
    """The sample store at ``path``, opened read-only (:meth:`SampleStore.open_read_only`)."""
    return SampleStore.open_read_only(path, required=RECORD_KEYS)


def read_samples(path: str | Path):
    """The samples of the store at ``path`` as a DataFrame (read-only; damaged rows left out).

    Example
    -------
    >>> df = read_samples("reports/monte_carlo.sqlite")  # doctest: +SKIP
    >>> df.groupby("outcome").size()  # doctest: +SKIP
    """
    with open_samples(path) as store:
        return samples_frame(store.records())
