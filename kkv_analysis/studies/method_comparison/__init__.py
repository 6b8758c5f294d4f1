"""The method-comparison study.

The proposed law against its comparators (Sec. 4, Figs. 8-10): config and run
in :mod:`.study`, result, verdicts, report, figures.
"""
