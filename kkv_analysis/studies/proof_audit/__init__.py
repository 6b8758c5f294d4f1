"""The proof-audit study.

The paper's assumptions, lemmas and theorem audited (config, run, result and
report in :mod:`.study`).
"""
