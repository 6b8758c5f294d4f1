"""The Monte Carlo study.

The closed loop over sampled uncertainty, resumable on a dask cluster (config,
run in :mod:`.study`, result, report, figures).
"""
