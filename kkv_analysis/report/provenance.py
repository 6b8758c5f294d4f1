"""Provenance record embedded in every report.

A report must say which code, which dependencies and which configuration
produced it, and must be byte-identical when those are identical. The record
therefore contains versions, the git commit and a hash of the configuration
file -- and deliberately *no* date, time, host name, user name or path, which
would change between otherwise identical runs.

The git commit is read by running ``git`` in the directory of the installed
``kkv_analysis`` package (an editable install or a source checkout gives the
project's commit; a wheel installed in ``site-packages`` usually gives
``"unknown"``). ``git status`` is run with ``GIT_OPTIONAL_LOCKS=0`` so that
producing a report never takes the index lock and cannot disturb a
concurrent ``git commit``. Any failure -- git missing, not a repository, no
commit yet, a timeout -- yields ``"unknown"``; this function never raises
because of git.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["provenance", "TRACKED_PACKAGES", "UNKNOWN", "NOT_INSTALLED"]

#: Distributions whose versions are recorded (``"not installed"`` if absent).
TRACKED_PACKAGES: tuple[str, ...] = (
    "numpy",
    "scipy",
    "control",
    "cvxpy",
    "clarabel",
    "matplotlib",
    "typst",
    "slycot",
)

#: Value of ``git_commit`` when it cannot be determined.
UNKNOWN = "unknown"
#: Value of a package version when the package is not installed.
NOT_INSTALLED = "not installed"

_GIT_TIMEOUT_S = 5


def _package_dir() -> Path:
    import kkv_analysis

    return Path(kkv_analysis.__file__).resolve().parent


def _git(args: list[str], cwd: Path) -> str | None:
    """Run ``git <args>`` in ``cwd``; stdout stripped, or None on any failure."""
    env = dict(os.environ)
    env["GIT_OPTIONAL_LOCKS"] = "0"  # read-only: never write .git/index.lock
    env["LC_ALL"] = "C"
    try:
        done = subprocess.run(
            ["git", *args],
            cwd=cwd,
            env=env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=_GIT_TIMEOUT_S,
            check=False,
        )
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
    if done.returncode != 0:
        return None
    return done.stdout.strip()


def _git_commit() -> str:
    try:
        cwd = _package_dir()
    except Exception:  # pragma: no cover - package always importable here
        return UNKNOWN
    commit = _git(["rev-parse", "HEAD"], cwd)
    if not commit:
        return UNKNOWN
    status = _git(["status", "--porcelain", "--untracked-files=no"], cwd)
    if status is None:
        # Commit is known but cleanliness is not: do not claim "clean".
        return f"{commit}-dirty?"
    return f"{commit}-dirty" if status else commit


def _project_version() -> str:
    try:
        return version("kkv-analysis")
    except PackageNotFoundError:
        import kkv_analysis

        return str(kkv_analysis.__version__)


def _package_version(name: str) -> str:
    try:
        return version(name)
    except PackageNotFoundError:
        return NOT_INSTALLED


def provenance(config_bytes: bytes) -> dict:
    """Describe the code, environment and configuration behind a report.

    Parameters
    ----------
    config_bytes : bytes
        The raw bytes of the study's configuration file (hash them as read,
        not a re-serialisation, so the hash matches ``sha256sum``).

    Returns
    -------
    dict
        ``project_version`` : str
            Version of the ``kkv-analysis`` distribution (falls back to
            ``kkv_analysis.__version__``).
        ``git_commit`` : str
            ``git rev-parse HEAD`` of the checkout containing the package,
            suffixed ``-dirty`` if tracked files are modified, ``-dirty?`` if
            the status could not be read, or ``"unknown"``.
        ``python`` : str
            :func:`platform.python_version`.
        ``packages`` : dict of str to str
            Version of each of :data:`TRACKED_PACKAGES`, or
            ``"not installed"``.
        ``config_sha256`` : str
            Lower-case hex SHA-256 of ``config_bytes``.

    Raises
    ------
    TypeError
        If ``config_bytes`` is not bytes-like.

    Notes
    -----
    No dates, host names or paths are included, so identical inputs give an
    identical record (and hence identical report bytes).
    """
    if not isinstance(config_bytes, (bytes, bytearray, memoryview)):
        raise TypeError(
            f"provenance: config_bytes must be bytes, got {type(config_bytes).__name__}"
        )
    return {
        "project_version": _project_version(),
        "git_commit": _git_commit(),
        "python": platform.python_version(),
        "packages": {name: _package_version(name) for name in TRACKED_PACKAGES},
        "config_sha256": hashlib.sha256(bytes(config_bytes)).hexdigest(),
    }
