"""Atomic file writes: a reader sees the old file or the new one, never a mix.

The data go to a temporary file in the *same* directory as the target (so the
final :func:`os.replace` is a rename within one file system, which POSIX and
Windows both perform atomically), are flushed and ``fsync``-ed, and only then
replace the target. On any exception -- including ``KeyboardInterrupt`` -- the
temporary file is removed and the target is left exactly as it was.

This is hand-written rather than taken from a library because it is twenty
lines, the behaviour on failure is the point of the function and must be
tested here, and the project avoids dependencies for such small things.

The temporary file is created by :func:`tempfile.mkstemp`, which uses mode
``0o600``; before the rename it is given the mode an ordinary ``open()`` would
have produced (``0o666`` minus the process umask), so reports stay readable by
the group/others as the user expects. The umask is read once, at import.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_bytes", "atomic_write_text"]


def _read_umask() -> int:
    # os.umask can only be read by setting it; do it once, at import time,
    # when no other thread of ours can be creating files.
    current = os.umask(0o022)
    os.umask(current)
    return current


_FILE_MODE = 0o666 & ~_read_umask()


def _fsync_directory(directory: Path) -> None:
    """Persist the rename itself (POSIX only; best effort, never raises)."""
    if os.name != "posix":
        return
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file. Its parent directory is created if missing.
    data : bytes, bytearray or memoryview
        The complete new content of the file.

    Returns
    -------
    pathlib.Path
        The target path.

    Raises
    ------
    TypeError
        If ``data`` is not bytes-like (nothing is left on disk).
    OSError
        If the directory cannot be created or the file cannot be written or
        renamed; the target is untouched and no temporary file remains.

    Notes
    -----
    The temporary file is named ``.<name>.<random>.tmp`` in the target's
    directory, so an interrupted process (``kill -9``, power loss) can at
    worst leave such a hidden file behind, never a truncated target.
    """
    target = Path(path)
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(
            f"atomic_write_bytes({str(target)!r}): data must be bytes-like, "
            f"got {type(data).__name__}"
        )
    directory = target.parent
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        dir=directory, prefix=f".{target.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, _FILE_MODE)
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    _fsync_directory(directory)
    return target


def atomic_write_text(
    path: str | os.PathLike[str], text: str, encoding: str = "utf-8"
) -> Path:
    """Write ``text`` to ``path`` atomically, encoded as ``encoding``.

    No newline translation is done: the bytes written are exactly
    ``text.encode(encoding)``, so output is identical on every platform.

    Parameters
    ----------
    path : str or os.PathLike
        Target file. Its parent directory is created if missing.
    text : str
        The complete new content of the file.
    encoding : str, optional
        Text encoding, ``"utf-8"`` by default.

    Returns
    -------
    pathlib.Path
        The target path.

    Raises
    ------
    TypeError
        If ``text`` is not a ``str``.
    UnicodeEncodeError
        If ``text`` cannot be encoded (raised before anything is written).
    OSError
        As for :func:`atomic_write_bytes`.
    """
    if not isinstance(text, str):
        raise TypeError(
            f"atomic_write_text({str(path)!r}): text must be str, "
            f"got {type(text).__name__}"
        )
    return atomic_write_bytes(path, text.encode(encoding))
