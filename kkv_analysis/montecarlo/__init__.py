"""Monte Carlo robustness study machinery: sampling, tasks, store, dask runner, statistics.

* :mod:`.sampling` -- seeded per-parameter distributions, reproducible sample
  by sample whatever the number of workers;
* :mod:`.task` -- one sample (build, simulate, score, and its stability
  margins when selected) and a chunk of them, the function a dask task runs;
* :mod:`.margins` -- the ``[study.margins]`` table and one sample's margin
  analysis (trim, linearise, measure);
* :mod:`.store` -- the SQLite store written incrementally (resume, no
  duplicates);
* :mod:`.runner` -- the dask.distributed client and the submit/collect loop;
* :mod:`.analysis` -- outcome counts, metric distributions, worst samples,
  Spearman sensitivity, and the statistics of the per-sample margins.

The study itself (TOML loading, run, report) is
:mod:`kkv_analysis.studies.monte_carlo.study`.
"""

from .sampling import ParameterDistribution, parse_distributions, sample_values
from .store import SampleStore, fingerprint
from .task import SampleTask, run_chunk, run_sample

__all__ = [
    "ParameterDistribution",
    "SampleStore",
    "SampleTask",
    "fingerprint",
    "parse_distributions",
    "run_chunk",
    "run_sample",
    "sample_values",
]
