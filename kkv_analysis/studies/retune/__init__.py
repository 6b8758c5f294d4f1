"""The retune study.

The gains searched for a better compromise, and the other studies run again
with them (config, run in :mod:`.study`, the re-runs, result, report).
"""
