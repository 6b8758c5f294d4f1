"""The overview study.

Every claim-answering study run and their findings combined (run in
:mod:`.study`, result, report).
"""
