"""The comparison of saved runs (``kkv compare``).

Two or more saved paper-reproduction results set side by side: the settings
that differ, every metric and verdict, and overlaid signals (compared in
:mod:`.study`, result, report, figures). It is a command on saved results,
not a study kind: it has no TOML of its own.
"""
