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


class SimulationTypeError(TypeError):
    """An argument of an API call has the wrong type (message names the argument, the value and what it takes)."""


class OutputError(ValueError):
    """The output location cannot take a study's files (found before any work; message names the path)."""


class StoreIntegrityError(RuntimeError):
    """A sample store is damaged beyond its records (the file itself); message names the file and what to do."""


class ClusterError(RuntimeError):
    """The dask cluster cannot do the work (no worker left for too long); what was done is kept."""


class BlockInterfaceError(ParameterError):
    """A user's block does not fit the loop's signal interface (message names the missing and extra signals)."""
