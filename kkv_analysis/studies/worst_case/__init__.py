"""The worst-case study.

The Monte Carlo study's uncertainty set searched for its worst member (config,
run in :mod:`.study`, result, report).
"""
