"""The other studies run again with the retuned gains as their base, beside the same studies with the paper's.

Each study file's ``[base]`` (the Monte Carlo study's, for the worst-case study) gets the retuned gains merged
into it (:func:`kkv_analysis.scenario.apply_overrides`); its own ``load`` validates the result, so the studies
run exactly as their files say with only the gains changed. Each is run twice, with the paper's gains (the file
as it is) and with the retuned ones, and a few headline numbers of each are returned as
:class:`~.result.RerunRow`:

* the paper study: each condition's post-transient error and least band distance;
* the comparison: each scenario's post-transient error of the proposed law and of the DOBC baseline (with the
  ``matched`` gain rule of that study the baseline's gains follow the retuned ones);
* the Monte Carlo study: the band-violation rate, the least band distance, the median input-output disk margin
  and the fraction of analysed samples meeting every threshold;
* the worst-case study: each objective's worst value;
* the proof audit's recomputed certificate of (68) (:func:`kkv_analysis.audit.theorem.theorem_items`): the
  certified rate and the recomputed gamma on the operating grid.
"""

from __future__ import annotations

import copy
import math
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...scenario import apply_overrides
from ..cluster_study import note
from ..common import read_toml
from .result import RerunRow

__all__ = ["rerun_studies", "with_gains"]


def with_gains(mapping: Mapping[str, Any], gains: Mapping[str, float]) -> dict[str, Any]:
    """A copy of a study file's mapping with ``gains`` ({dotted path: value}) merged into its ``[base]``."""
    nested: dict[str, Any] = {}
    for path, v in gains.items():
        *heads, last = path.split(".")
        node = nested
        for h in heads:
            node = node.setdefault(h, {})
        node[last] = float(v)
    out = copy.deepcopy(dict(mapping))
    out["base"] = apply_overrides(dict(out.get("base", {})), nested)
    return out


def _max(values: Any) -> float | None:
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return max(vals) if vals else None


def _paper_rows(config, gains, quick: bool, progress: Any) -> list[RerunRow]:
    from ..paper_reproduction import study as pr

    folder = Path(config.directory)
    name = config.settings.paper
    mapping = read_toml(folder / name)
    rows: dict[str, dict[str, Any]] = {}
    for label, m in (("paper", mapping), ("retuned", with_gains(mapping, gains))):
        res = pr.run(pr.load(m, name), quick=quick)
        for r in res.runs:
            if r.group != "condition":
                continue
            rows.setdefault(r.name, {})[label] = (_max(r.metrics.max_error_after_transient_deg),
                                                  min(r.metrics.band_distance_deg), r.outcome)
    note(progress, "kkv: re-run: the paper study's conditions")
    out = []
    for cond, v in rows.items():
        (pe, pb, po), (re_, rb, ro) = v["paper"], v["retuned"]
        out.append(RerunRow("paper study", f"{cond}: largest error after the transient", "deg", pe, re_, "lower",
                            f"{po} / {ro}"))
        out.append(RerunRow("paper study", f"{cond}: least distance to the band edge", "deg", pb, rb, "higher",
                            ""))
    return out


def _comparison_rows(config, gains, quick: bool, progress: Any) -> list[RerunRow]:
    from ..method_comparison import study as mcmp

    folder = Path(config.directory)
    name = config.settings.rerun.method_comparison
    mapping = read_toml(folder / name)
    vals: dict[tuple[str, str], dict[str, float | None]] = {}
    for label, m in (("paper", mapping), ("retuned", with_gains(mapping, gains))):
        res = mcmp.run(mcmp.load(m, name), quick=quick)
        for r in res.runs:
            vals.setdefault((r.scenario_name, r.method_name), {})[label] = _max(r.metrics.max_error_after_transient_deg)
    note(progress, "kkv: re-run: the comparison against the DOBC baseline")
    return [RerunRow("method comparison", f"{scen}, {meth}: largest error after the transient", "deg",
                     v.get("paper"), v.get("retuned"), "lower", "") for (scen, meth), v in vals.items()]


def _mc_numbers(res) -> dict[str, float | None]:
    bv = res.band_violation
    least = res.metric_stats("band_distance_deg").min if any(
        m.metric == "band_distance_deg" for m in res.metrics) else None
    out: dict[str, float | None] = {"rate": bv.rate, "least": least, "alpha": None, "all": None}
    if res.margins is not None:
        out["alpha"] = res.margins.stats("disk_alpha_input_output").median
        out["all"] = res.margins.every_threshold.fraction
    return out


def _monte_carlo_rows(config, gains, quick: bool, progress: Any, scheduler, client, processes) -> list[RerunRow]:
    from ..monte_carlo import study as mc

    folder = Path(config.directory)
    name = config.settings.rerun.monte_carlo
    mapping = read_toml(folder / name)
    got = {}
    for label, m in (("paper", mapping), ("retuned", with_gains(mapping, gains))):
        with tempfile.TemporaryDirectory(prefix="kkv-retune-mc-") as tmp:
            res = mc.run(mc.load(m, name), quick=quick, scheduler=scheduler, output_dir=tmp, client=client,
                         processes=processes)
        got[label] = (_mc_numbers(res), res.study.samples)
    note(progress, "kkv: re-run: the Monte Carlo study")
    (p, n), (r, _) = got["paper"], got["retuned"]
    sampled = f"{n} samples"
    return [RerunRow("Monte Carlo", "band-violation rate", "", p["rate"], r["rate"], "lower", sampled),
            RerunRow("Monte Carlo", "least distance to the band edge", "deg", p["least"], r["least"], "higher", sampled),
            RerunRow("Monte Carlo", "median input-output disk margin α", "", p["alpha"], r["alpha"], "higher",
                     "samples with margins"),
            RerunRow("Monte Carlo", "fraction of analysed samples meeting every threshold", "", p["all"], r["all"],
                     "higher", "samples with margins")]


def _worst_case_rows(config, gains, quick: bool, progress: Any, scheduler, client, processes) -> list[RerunRow]:
    from ..monte_carlo import study as mc
    from ..worst_case import study as wc
    from ...parameters import from_mapping
    from ..worst_case.config import WorstCaseSettings

    folder = Path(config.directory)
    name = config.settings.rerun.worst_case
    wmap = read_toml(folder / name)
    settings = from_mapping(WorstCaseSettings, wmap["study"], source=name, prefix="study")
    mc_name = settings.monte_carlo
    mc_map = read_toml((folder / name).parent / mc_name)  # relative to the worst-case file
    got = {}
    for label, m in (("paper", mc_map), ("retuned", with_gains(mc_map, gains))):
        cfg = wc.WorstCaseConfig(settings=settings, monte_carlo=mc.load(m, mc_name), source=name)
        with tempfile.TemporaryDirectory(prefix="kkv-retune-wc-") as tmp:
            res = wc.run(cfg, quick=quick, scheduler=scheduler, output_dir=tmp, client=client, processes=processes)
        got[label] = res
    note(progress, "kkv: re-run: the worst-case study")
    rows = []
    for o in got["paper"].objectives:
        r = got["retuned"].objective(o.name)
        rows.append(RerunRow("worst case", o.label, o.unit, o.worst_value, r.worst_value,
                             "lower" if o.sense == "max" else "higher", f"{o.evaluations} evaluations"))
    sp, sr = got["paper"].scale, got["retuned"].scale
    if sp is not None and sr is not None:
        rows.append(RerunRow("worst case", "smallest failing scale of the plant box", "", sp.smallest_failing_scale,
                             sr.smallest_failing_scale, "higher", f"none found up to {sp.max_scale:g} is shown as —"))
    return rows


def _audit_rows(config, gains, progress: Any) -> list[RerunRow]:
    from ...audit import theorem
    from ..proof_audit import study as pa

    folder = Path(config.directory)
    name = config.settings.rerun.proof_audit
    mapping = read_toml(folder / name)
    got = {}
    for label, m in (("paper", mapping), ("retuned", with_gains(mapping, gains))):
        cfg = pa.load(m, name, directory=(folder / name).parent)  # its trajectory study is relative to it
        items = {it.id: it for it in theorem.theorem_items(cfg.base, grid=cfg.grid)}
        rec = items["eq68-recomputed"]
        lmi = rec.evidence.get("lmi", {})
        alpha = lmi.get("value") if isinstance(lmi, Mapping) else None
        got[label] = (rec.evidence.get("gamma_recomputed"), None if alpha is None else 2.0 * float(alpha),
                      rec.verdict, items["eq68"].evidence.get("gamma_with_sym_Q"))
    note(progress, "kkv: re-run: the proof audit's recomputed certificate of (68)")
    (pg, pa2, pv, pp), (rg, ra2, rv, rp) = got["paper"], got["retuned"]
    return [RerunRow("proof audit", "recomputed gamma of (68) on the operating grid", "1/s", pg, rg, "higher",
                     f"verdict {pv} / {rv}"),
            RerunRow("proof audit", "certified rate 2 alpha of e0..e3", "1/s", pa2, ra2, "higher", ""),
            RerunRow("proof audit", "gamma of (68) as printed (with sym(Q))", "1/s", pp, rp, "higher", "")]


def rerun_studies(config, gains: Mapping[str, float], *, quick: bool, progress: Any = None,
                  scheduler: str | None = None, client: Any = None, processes: bool = True,
                  quick_short: bool | None = None) -> list[RerunRow]:
    """The side-by-side rows of every study named in ``[study.rerun]`` (module notes).

    ``quick`` chooses the quick versions of the Monte Carlo and worst-case studies; ``quick_short`` (default:
    ``quick``) that of the paper study and the comparison. Those two take seconds at full length (30 s
    runs), and their post-transient errors mean little over the 2 s of a quick run, so the retune study runs
    them in full unless it is itself run ``--quick``.
    """
    r = config.settings.rerun
    short = quick if quick_short is None else quick_short
    rows = _paper_rows(config, gains, short, progress)
    if r.method_comparison:
        rows += _comparison_rows(config, gains, short, progress)
    if r.monte_carlo:
        rows += _monte_carlo_rows(config, gains, quick, progress, scheduler, client, processes)
    if r.worst_case:
        rows += _worst_case_rows(config, gains, quick, progress, scheduler, client, processes)
    if r.proof_audit:
        rows += _audit_rows(config, gains, progress)
    return rows
