"""Exception types of kkv-analysis.

Every error subclasses a builtin so callers can catch it generically, and its
message says what, where, the value received and the domain expected.
"""


class ParameterError(ValueError):
    """A parameter is outside its domain (message names path, value, domain)."""


class ConfigError(ValueError):
    """A study/scenario file is malformed: unknown or missing key, bad type."""


class ReportError(RuntimeError):
    """A report could not be written; no partial file is left behind."""


class SimulationError(RuntimeError):
    """A simulation could not be set up (not a diagnosis of a run)."""
