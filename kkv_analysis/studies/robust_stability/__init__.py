"""The robust-stability study.

Structured-uncertainty margins (mu, worst-case disk margins) of the linearised
loop (config, run in :mod:`.study`, result, report).
"""
