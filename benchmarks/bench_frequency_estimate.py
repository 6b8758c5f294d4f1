"""Benchmark: the cost of the margins study's frequency-response check at the nominal trim.

Measures, in one process and one run, the process CPU time of the nominal point's linear analysis
(:func:`kkv_analysis.linear.operating_point.analyse_operating_point` with the quick settings of
``studies/margins.toml``) and of the frequency-response check on the same point
(:func:`kkv_analysis.studies.margins.study.frequency_check_at_nominal`), in the quick and the full
configuration of ``[study.frequency_check]``, and prints each with its ratio to the linear analysis: what
the check adds to the nominal point.

Usage: ``python benchmarks/bench_frequency_estimate.py [--quick]`` (``--quick``: the quick configuration only)
"""

from __future__ import annotations

import argparse
import time
import tomllib
from pathlib import Path

from kkv_analysis.linear.operating_point import analyse_operating_point
from kkv_analysis.studies.margins import study

STUDY = Path(__file__).resolve().parents[1] / "studies" / "margins.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the quick configuration only")
    args = ap.parse_args()
    cfg = study.load(tomllib.loads(STUDY.read_text()), str(STUDY))
    c0 = time.process_time()
    nominal = analyse_operating_point(cfg.base, reference_deg=cfg.nominal_deg, settings=cfg.settings(True))
    c_lin = time.process_time() - c0
    print(f"FIGURE nominal point, linear analysis (quick settings): {c_lin:.2f} s CPU (reference)")
    for quick in (True,) if args.quick else (True, False):
        c0 = time.process_time()
        fc = study.frequency_check_at_nominal(cfg, nominal, quick)
        c = time.process_time() - c0
        omega, chans = cfg.frequency_check.selected(quick)
        runs = 2 * len(omega) * len(chans)
        print(f"FIGURE frequency check, {'quick' if quick else 'full'} ({runs} sine runs): {c:.2f} s CPU, "
              f"{c / c_lin:.1f}x the linear analysis, {c / runs:.2f} s a run (largest discrepancy "
              f"{100 * fc.max_relative_error:.3g} %)")


if __name__ == "__main__":
    main()
