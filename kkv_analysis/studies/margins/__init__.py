"""The margins study.

Classical, disk and delay margins of the linearised loop over the flight
envelope (config and run in :mod:`.study`, result, report, figures).
"""
