"""On-disk store of Monte Carlo sample records (SQLite), written incrementally, tamper-evident.

Why SQLite: an open, documented format any tool reads, atomic transactions
(a chunk of records is committed whole or not at all, also when the process
is killed mid-write), and the sample index as ``PRIMARY KEY``, so a sample
cannot be stored twice by construction. Only the client process writes
(one writer); workers return records to it.

Layout::

    meta(key TEXT PRIMARY KEY, value TEXT)          -- 'fingerprint', 'format', 'study', 'code'
    samples(idx INTEGER PRIMARY KEY, outcome TEXT, record TEXT, digest TEXT)   -- record: JSON

The fingerprint is the SHA-256 of the canonical JSON of everything that
fixes a sample's record (base scenario, distributions, seed, engine,
metric settings, package version, and the digest of the analysis code,
:func:`~.code_identity.analysis_code_digest`; not the sample count, the chunk
size or the number of workers). Opening a store with another fingerprint is
an error that tells the user what to do: a resumed study never mixes samples
of two configurations, nor samples computed by other code (the ``code`` meta
entry lets the message say which of the two changed).

Integrity
---------
Each row carries ``digest``, the SHA-256 of ``"<idx>\n<record JSON>"`` (the
JSON exactly as stored: sorted keys). When records are read, a row is
*damaged*, and is neither returned nor used, when its digest does not match
(a flipped digit, an edited quote, garbage written into the record), its
JSON does not parse or is not an object, a required key is missing, or the
record's own ``index`` and ``outcome`` differ from the row's (a row holding
another sample's record). :meth:`SampleStore.records` returns the sound
records and lists the damaged ones (index and reason) in
:attr:`SampleStore.damaged`; :meth:`SampleStore.discard` deletes them so the
study recomputes them. A file SQLite itself cannot read (garbage in its
pages) is a :class:`~kkv_analysis.errors.StoreIntegrityError` naming the
file: nothing is read from it, and the study stops before any work. A sound
store that cannot be used now (a full disk, a read-only file or folder,
another process's lock) is a :class:`~kkv_analysis.errors.StoreAccessError`
that keeps the store and says how to continue (:mod:`.store_faults`).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Self

from ..errors import ConfigError, StoreIntegrityError
from ..report.jsonio import dumps
from .code_identity import analysis_code_digest
from .store_faults import connect, damaged_message, refuse_outside_link, store_fault

__all__ = ["STORE_FORMAT", "SampleStore", "fingerprint", "record_digest", "code_changed_message"]

#: Version of the store layout (part of the fingerprint). 2: the per-record digest.
STORE_FORMAT = "kkv-monte-carlo-store/2"


def fingerprint(identity: Mapping[str, Any]) -> str:
    """SHA-256 hex digest of the canonical (sorted-key) JSON of ``identity``, the package version and the
    analysis code's digest (:func:`~.code_identity.analysis_code_digest`)."""
    import kkv_analysis

    content = {"format": STORE_FORMAT, "kkv_analysis": kkv_analysis.__version__, "code": analysis_code_digest(),
               **identity}
    return hashlib.sha256(dumps(content).encode("utf-8")).hexdigest()


def code_changed_message(path: Path, records: str, code_row) -> str | None:
    """The refusal of a store whose ``code`` meta entry is not this code's digest (None: the code is the same,
    or the store predates the entry)."""
    if code_row is None or code_row[0] == analysis_code_digest():
        return None
    return (f"{path} holds {records} computed by other analysis code (kkv_analysis's sources changed since it was "
            f"written: code {code_row[0][:12]}..., now {analysis_code_digest()[:12]}...), so its records may differ "
            "from what this code computes: delete it to start afresh, or choose another --output directory")


def record_digest(idx: int, text: str) -> str:
    """The digest stored beside a record: SHA-256 of ``"<idx>\n<text>"`` (hex)."""
    return hashlib.sha256(f"{int(idx)}\n{text}".encode("utf-8")).hexdigest()


class SampleStore:
    """Records of one study, keyed by sample index; use as a context manager.

    Parameters
    ----------
    path : path-like
        The SQLite file (created with its directory if missing).
    fingerprint : str
        Identity of the study (:func:`fingerprint`); checked against the file's.
    study : str, optional
        Free text stored with a new file (e.g. the study file name).
    required : iterable of str, optional
        Keys every record must hold (besides ``index`` and ``outcome``); a
        stored record without one is damaged.
    records : str, optional
        What the records are, as the messages name them (``"samples"``; the
        margins study's store holds ``"points"``).

    Raises
    ------
    ConfigError
        The file exists but is not a sample store, or holds another study.
    StoreIntegrityError
        SQLite reports the file damaged (``PRAGMA quick_check``).
    StoreAccessError
        The store cannot be used now: full disk, read-only, locked (:mod:`.store_faults`); it is kept.
    """

    def __init__(self, path: str | Path, fingerprint: str, study: str = "", required: Iterable[str] = (),
                 records: str = "samples") -> None:
        self.path = Path(path)
        self.fingerprint = fingerprint
        self.required = frozenset(required) | {"index", "outcome"}
        self.read_only = False
        #: Damaged rows met by the last :meth:`records` call: ``{"index", "reason"}`` each.
        self.damaged: list[dict[str, Any]] = []
        self._records = records
        self._db = None
        refuse_outside_link(self.path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            existed = self.path.exists() and self.path.stat().st_size > 0
        except OSError as exc:
            raise store_fault(self.path, exc, records=records) from None
        try:
            self._db = connect(self.path)
            if existed:
                check = self._db.execute("PRAGMA quick_check").fetchall()
                if check != [("ok",)]:
                    raise StoreIntegrityError(self._damaged_file("; ".join(str(r[0]) for r in check[:3])))
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            with self._db:
                self._db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
                self._db.execute(
                    "CREATE TABLE IF NOT EXISTS samples (idx INTEGER PRIMARY KEY, outcome TEXT NOT NULL, "
                    "record TEXT NOT NULL, digest TEXT NOT NULL)"
                )
                row = self._db.execute("SELECT value FROM meta WHERE key = 'fingerprint'").fetchone()
                code = self._db.execute("SELECT value FROM meta WHERE key = 'code'").fetchone()
                if row is None:
                    self._db.executemany(
                        "INSERT INTO meta (key, value) VALUES (?, ?)",
                        [("fingerprint", fingerprint), ("format", STORE_FORMAT), ("study", study),
                         ("code", analysis_code_digest())],
                    )
                columns = [r[1] for r in self._db.execute("PRAGMA table_info(samples)")]
        except StoreIntegrityError:
            self._db.close()
            raise
        except sqlite3.DatabaseError as exc:
            if self._db is not None:
                self._db.close()
            fault = store_fault(self.path, exc, records=records)
            if fault is not None:
                raise fault from None
            if "malformed" in str(exc) or "corrupt" in str(exc):
                raise StoreIntegrityError(self._damaged_file(str(exc))) from None
            raise ConfigError(
                f"{self.path}: not a Monte Carlo sample store ({exc}); delete it or choose another --output directory"
            ) from None
        if row is not None and row[0] != fingerprint:
            self._db.close()
            raise ConfigError(code_changed_message(self.path, records, code) or (
                f"{self.path} holds {records} of a different study configuration (store {row[0][:12]}..., "
                f"this study {fingerprint[:12]}...): delete it to start afresh, or choose another --output directory"
            ))
        if "digest" not in columns:
            self._db.close()
            raise ConfigError(
                f"{self.path} is a sample store of an older format (no record digests): delete it to start afresh, "
                "or choose another --output directory"
            )

    @classmethod
    def open_read_only(cls, path: str | Path, required: Iterable[str] = ()) -> "SampleStore":
        """Open an existing store to read its records, whatever study it holds; nothing is ever written.

        The file is opened through SQLite's read-only mode (``mode=ro``), so a study writing to it at the
        same time is not disturbed and a damaged or foreign file is not touched. Records are checked as
        :meth:`records` always does (digests; damaged rows listed in :attr:`damaged`).

        Raises
        ------
        FileNotFoundError
            No such file.
        ConfigError
            Not a sample store.
        StoreIntegrityError
            SQLite reports the file damaged.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"sample store not found: {path}")
        self = cls.__new__(cls)
        self.path, self.required, self.read_only, self.damaged = path, frozenset(required) | {"index", "outcome"}, True, []
        self._records = "samples"
        try:
            self._db = connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
            check = self._db.execute("PRAGMA quick_check").fetchall()
            if check != [("ok",)]:
                self._db.close()
                raise StoreIntegrityError(self._damaged_file("; ".join(str(r[0]) for r in check[:3])))
            row = self._db.execute("SELECT value FROM meta WHERE key = 'fingerprint'").fetchone()
            self._db.execute("SELECT idx, outcome, record, digest FROM samples LIMIT 1").fetchall()
        except sqlite3.DatabaseError as exc:
            self._db.close()
            fault = store_fault(path, exc)
            if fault is not None:
                raise fault from None
            raise ConfigError(f"{path}: not a Monte Carlo sample store ({exc})") from None
        self.fingerprint = row[0] if row else ""
        return self

    def _writable(self) -> None:
        if self.read_only:
            raise PermissionError(f"{self.path}: opened read-only (SampleStore.open_read_only); nothing is written")

    def _damaged_file(self, detail: str) -> str:
        return damaged_message(self.path, detail)

    def _fault(self, exc: sqlite3.DatabaseError) -> Exception:
        """The error of a failed read or write: :func:`.store_faults.store_fault`'s, else damage."""
        fault = store_fault(self.path, exc, records=self._records)
        return fault if fault is not None else StoreIntegrityError(self._damaged_file(str(exc)))

    def _query(self, sql: str, args: tuple = ()) -> list[tuple]:
        try:
            return self._db.execute(sql, args).fetchall()
        except sqlite3.DatabaseError as exc:
            raise self._fault(exc) from None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    def done_indices(self) -> set[int]:
        """Indices of the samples stored (sound or damaged; :meth:`records` tells which)."""
        return {r[0] for r in self._query("SELECT idx FROM samples")}

    def write(self, records: Iterable[Mapping[str, Any]]) -> int:
        """Append records in one transaction; returns how many were new.

        A record whose index is already stored is ignored (a retried task
        that had in fact finished cannot duplicate a sample).
        """
        self._writable()
        rows = []
        for r in records:
            idx, text = int(r["index"]), json.dumps(r, sort_keys=True)
            rows.append((idx, str(r["outcome"]), text, record_digest(idx, text)))
        try:
            with self._db:
                before = self._db.total_changes
                self._db.executemany(
                    "INSERT OR IGNORE INTO samples (idx, outcome, record, digest) VALUES (?, ?, ?, ?)", rows
                )
                return self._db.total_changes - before
        except sqlite3.DatabaseError as exc:
            raise self._fault(exc) from None

    def _check_row(self, idx: Any, outcome: Any, text: Any, digest: Any) -> tuple[dict[str, Any] | None, str]:
        """The record of a row, or None and why it is damaged."""
        if not isinstance(idx, int) or not isinstance(text, str):
            return None, "row of the wrong types"
        if digest != record_digest(idx, text):
            return None, "digest mismatch (the record was changed after it was written)"
        try:
            rec = json.loads(text)
        except (ValueError, RecursionError):  # a crafted row: not JSON, too many digits, nested too deeply
            return None, "record is not valid JSON"
        if not isinstance(rec, dict):
            return None, "record is not a JSON object"
        missing = sorted(self.required - set(rec))
        if missing:
            return None, f"record lacks the key {missing[0]!r}"
        if rec["index"] != idx:
            return None, f"row {idx} holds the record of sample {rec['index']!r}"
        if rec["outcome"] != outcome:
            return None, f"outcome column {outcome!r} differs from the record's {rec['outcome']!r}"
        return rec, ""

    def records(self, limit: int | None = None) -> list[dict[str, Any]]:
        """The sound stored records by increasing index (only indices < ``limit`` if given).

        Damaged rows are left out and listed in :attr:`damaged` (index and reason).
        """
        sql = "SELECT idx, outcome, record, digest FROM samples"
        args: tuple = ()
        if limit is not None:
            sql, args = sql + " WHERE idx < ?", (int(limit),)
        out, self.damaged = [], []
        for idx, outcome, text, digest in self._query(sql + " ORDER BY idx", args):
            rec, why = self._check_row(idx, outcome, text, digest)
            if rec is None:
                self.damaged.append({"index": idx, "reason": why})
            else:
                out.append(rec)
        return out

    def discard(self, indices: Iterable[int]) -> int:
        """Delete the rows of ``indices`` (damaged records, to be recomputed); returns how many were deleted."""
        self._writable()
        rows = [(int(i),) for i in indices]
        try:
            with self._db:
                before = self._db.total_changes
                self._db.executemany("DELETE FROM samples WHERE idx = ?", rows)
                return self._db.total_changes - before
        except sqlite3.DatabaseError as exc:
            raise self._fault(exc) from None

    def __len__(self) -> int:
        return int(self._query("SELECT COUNT(*) FROM samples")[0][0])
