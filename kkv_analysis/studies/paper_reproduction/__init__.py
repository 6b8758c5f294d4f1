"""The paper-reproduction study.

The paper's simulation (Sec. 4, Figs. 1-7) run and its claims checked (run in
:mod:`.study`, result, report).
"""
