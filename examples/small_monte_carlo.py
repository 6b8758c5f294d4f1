"""A small Monte Carlo study (the --quick version of studies/monte_carlo.toml) and its samples as a DataFrame.

Runs the study's quick samples on a local dask cluster, writes the store into OUTPUT_DIR, then opens the
store read-only as a pandas DataFrame and summarises it.

Run: ``python examples/small_monte_carlo.py [OUTPUT_DIR]`` (created if missing; default ``reports/``, where
``kkv run`` writes).
"""

from __future__ import annotations

import sys
from pathlib import Path

from kkv_analysis.montecarlo.frame import read_samples
from kkv_analysis.studies import load_study
from kkv_analysis.studies.monte_carlo.study import store_path

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("reports")
    module, config, _ = load_study(REPO / "studies" / "monte_carlo.toml")
    module.run(config, quick=True, output_dir=out)

    df = read_samples(store_path(config, out, quick=True))
    print(f"{len(df)} samples; outcomes: {df.groupby('outcome').size().to_dict()}")
    print(df[["outcome", "max_error_deg", "band_distance_deg"]].describe())


if __name__ == "__main__":  # the dask workers are processes: the script must be importable without running
    main()
