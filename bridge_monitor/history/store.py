"""The history store: every AssessmentRecord in an SQLite database (stdlib sqlite3, core).

WAL journal, ``synchronous=FULL``, one writer (an exclusive ``flock`` on the database file, held
while the writer is open), and every record committed in its own transaction: a process killed
at any instant leaves the database readable with every record committed before the kill.
``PRAGMA user_version`` holds the schema version (4); a database of another version is refused, except
versions 1 (before signatures and run ids), 2 (before records carried f1 and speed) and 3 (before they carried
the energy share), which the writer upgrades in place in one transaction (version 1 -> 2: ``key_id``,
``signature`` and ``run_id`` columns, unsigned and '' for the records it has; 2 -> 3: ``f1_hz`` and
``speed_mps`` columns of the records, null for those it has, and the baselines' ``healthy_speeds`` and
``frequency``; 3 -> 4: the records' ``band_share`` column, null for those it has) and a reader reads as it is.
Readers open the file read-only (``mode=ro``). A writer given a ``Keyring`` refuses every record that does
not verify under it (docs/security.md). docs/history.md describes the tables. The record <->
row mapping and the queries (``Queries``) are shared with the PostgreSQL backend (``postgres.py``).
"""

from __future__ import annotations

import fcntl
import json
import os
import sqlite3
import stat
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TypeVar
from urllib.parse import quote

from bridge_monitor.errors import InputError
from bridge_monitor.records.record import FORMAT, AssessmentRecord

from .alarm import Reference

SCHEMA_VERSION = 4
#: Versions a writer upgrades: 1 (no key_id, signature or run_id columns), 2 (no f1_hz, speed_mps columns),
#: 3 (no band_share column).
UPGRADABLE = (1, 2, 3)
_SQLITE_MAGIC = b"SQLite format 3\x00"

_SAME_INDEX = """CREATE UNIQUE INDEX records_same ON records (run_id, bridge_id, entry_ns, exit_ns, sequence, method,
    baseline, IFNULL(baseline_id, ''), IFNULL(mac_mean, -1.0), IFNULL(reason, ''));"""
#: Version 1 -> 2: signature columns and the run id (every record stored before has none: unsigned, ''), and
#: the uniqueness that includes the run id.
UPGRADE_SQL = f"""ALTER TABLE records ADD COLUMN key_id TEXT;
ALTER TABLE records ADD COLUMN signature TEXT;
ALTER TABLE records ADD COLUMN run_id TEXT NOT NULL DEFAULT '';
DROP INDEX records_same;
{_SAME_INDEX}"""
#: Version 2 -> 3: each record's f1 [Hz] and convoy speed [m/s] (null for the records stored before), and each
#: learned baseline's healthy speeds and f1 distribution (null: pooled, no frequency; filled by its next writer).
UPGRADE_V3_SQL = """ALTER TABLE records ADD COLUMN f1_hz REAL;
ALTER TABLE records ADD COLUMN speed_mps REAL;
ALTER TABLE baselines ADD COLUMN healthy_speeds TEXT;
ALTER TABLE baselines ADD COLUMN frequency TEXT;"""
#: Version 3 -> 4: each record's energy share above 4.5 Hz (null for the records stored before; a learned
#: baseline's healthy shares live in its ``frequency`` text, which older writers stored without them).
UPGRADE_V4_SQL = """ALTER TABLE records ADD COLUMN band_share REAL;"""
#: The upgrade script of each upgradable version to SCHEMA_VERSION.
UPGRADES = {1: f"{UPGRADE_SQL}\n{UPGRADE_V3_SQL}\n{UPGRADE_V4_SQL}", 2: f"{UPGRADE_V3_SQL}\n{UPGRADE_V4_SQL}",
            3: UPGRADE_V4_SQL}
#: The schema (SQLite's types; ``postgres.py`` translates it for PostgreSQL).
SCHEMA_SQL = f"""
CREATE TABLE records (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    bridge_id TEXT NOT NULL,
    sequence INTEGER NOT NULL,
    entry_ns INTEGER NOT NULL,
    exit_ns INTEGER NOT NULL,
    vehicle_ids TEXT NOT NULL,
    method TEXT NOT NULL,
    baseline TEXT NOT NULL,
    baseline_id TEXT,
    threshold REAL NOT NULL,
    valid INTEGER NOT NULL,
    reason TEXT,
    state TEXT NOT NULL,
    mac_mean REAL,
    mac TEXT NOT NULL,
    positions_m TEXT NOT NULL,
    mode_shapes TEXT NOT NULL,
    stored_at TEXT NOT NULL,
    key_id TEXT,
    signature TEXT,
    run_id TEXT NOT NULL DEFAULT '',
    f1_hz REAL,
    speed_mps REAL,
    band_share REAL
);
CREATE INDEX records_bridge_time ON records (bridge_id, exit_ns);
CREATE INDEX records_time ON records (exit_ns);
{_SAME_INDEX}
CREATE TABLE baselines (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    threshold REAL,
    healthy_macs TEXT,
    healthy_speeds TEXT,
    frequency TEXT
);
CREATE TABLE alarms (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    bridge_id TEXT NOT NULL,
    stamp_ns INTEGER NOT NULL,
    sequence INTEGER NOT NULL,
    state TEXT NOT NULL,
    previous TEXT,
    detail TEXT NOT NULL
);
CREATE INDEX alarms_bridge_time ON alarms (bridge_id, stamp_ns);
"""
#: Bags whose records are all stored (``assess --jobs/--dask --history``: resume skips them). Added to any
#: version-1 database by its writer; readers and older writers ignore it.
BAGS_SQL = """
CREATE TABLE IF NOT EXISTS bags (
    identity TEXT NOT NULL,
    settings TEXT NOT NULL,
    path TEXT NOT NULL,
    records INTEGER NOT NULL,
    stored_at TEXT NOT NULL,
    PRIMARY KEY (identity, settings)
);
"""
#: Record fields stored as JSON text (lists); the others are columns of their own type.
JSON_FIELDS = ("vehicle_ids", "mac", "positions_m", "mode_shapes")
FIELDS = ("bridge_id", "sequence", "entry_ns", "exit_ns", "vehicle_ids", "method", "baseline", "baseline_id",
           "threshold", "valid", "reason", "state", "mac_mean", "mac", "positions_m", "mode_shapes", "key_id",
           "signature", "run_id", "f1_hz", "speed_mps", "band_share")
#: The column list and ``?`` placeholders of a new ``records`` row (values: ``to_row``).
INSERT_RECORD = (f"records ({', '.join(FIELDS + ('stored_at',))}) "
                 f"VALUES ({', '.join('?' * (len(FIELDS) + 1))})")


def error(path, what: str) -> InputError:
    """The one-line error of a history database (``path``: its path or its URL without a password)."""
    return InputError(f"history {path}: {what}")


class NotWrittenYet(InputError):
    """A reader found a history that no writer has created yet: an empty file or an empty database (a reader
    started before the first writer, e.g. the dashboard before the estimator, may wait for one)."""


def not_written_yet(path, what: str) -> NotWrittenYet:
    return NotWrittenYet(f"history {path}: {what}")


#: What reading a damaged database file raises: sqlite's errors, and text that is not UTF-8 (a damaged table name
#: or column; sqlite3 decodes TEXT values when it fetches them). Found by the ``history`` fuzz target.
DB_ERRORS = (sqlite3.Error, UnicodeDecodeError)


def _db_error(path, exc: Exception) -> InputError:
    return error(path, f"not a readable history database ({' '.join(str(exc).split())})")


def _check_header(fd: int, path) -> None:
    """An existing file must be empty (a new database) or start with the SQLite magic string."""
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        raise error(path, "not a regular file")
    if st.st_size and os.pread(fd, len(_SQLITE_MAGIC), 0) != _SQLITE_MAGIC:
        raise error(path, "not an SQLite database")


def _check_schema(conn: sqlite3.Connection, path) -> int:
    """The schema version (0: an empty new database); InputError for any other database."""
    version = conn.execute("PRAGMA user_version").fetchone()[0]
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if version == 0 and not tables:
        return 0
    if version not in (SCHEMA_VERSION, *UPGRADABLE) or not {"records", "baselines", "alarms"} <= tables:
        raise error(path, f"schema version {version} with tables {sorted(tables)}: not a history database "
                           f"of version {VERSIONS_TEXT}")
    return version


#: The versions a writer opens, for messages: "1, 2 or 3".
VERSIONS_TEXT = f"{', '.join(map(str, UPGRADABLE))} or {SCHEMA_VERSION}"


def refuse_unverified(keyring, record: AssessmentRecord, path) -> None:
    """InputError when ``keyring`` holds keys and the record does not verify under them."""
    if keyring:
        v = keyring.verify(record)
        if not v.genuine:
            raise error(path, f"record of bridge {record.bridge_id} pass {record.sequence} refused: {v.text}")


def to_row(record: AssessmentRecord) -> tuple:
    """The values of :data:`INSERT_RECORD` for a record (lists as JSON text, ``valid`` as 0/1)."""
    d = record.to_dict()
    d["valid"] = int(record.valid)
    for k in JSON_FIELDS:
        d[k] = json.dumps(d[k], allow_nan=False)
    return tuple(d[k] for k in FIELDS) + (now(),)


def _column(row, key: str):
    """A row's value of ``key``; None when the table has no such column (a database of an older version)."""
    return row[key] if key in row.keys() else None


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def from_row(row, path) -> AssessmentRecord:
    """The record of one ``records`` row (a mapping with ``keys()``: sqlite3.Row or a dict); InputError when
    a field is malformed."""
    # a version-1 database has no key_id, signature or run_id, a version-2 one no f1_hz or speed_mps, a
    # version-3 one no band_share (the record's defaults apply)
    d: dict[str, Any] = {k: row[k] for k in FIELDS if k in row.keys()}
    missing = [k for k in (*JSON_FIELDS, "valid") if k not in d]
    if missing:  # a damaged schema (found by the history fuzz target: a KeyError before)
        raise error(path, f"records table has no column {missing[0]!r}: not a readable history database")
    try:
        for k in JSON_FIELDS:
            d[k] = json.loads(d[k])
    except (TypeError, ValueError):
        raise error(path, f"record {row['id'] if 'id' in row.keys() else '?'}: a list field is not JSON") from None
    d["valid"] = bool(d["valid"]) if d["valid"] in (0, 1) else d["valid"]
    rid = row["id"] if "id" in row.keys() else "?"
    return AssessmentRecord.from_dict(d | {"format": FORMAT}, f"history {path}: record {rid}")


_C = TypeVar("_C", bound="Closing")


class Closing:
    """A context manager whose ``with`` block ends in ``close()`` (the writer, the reader, ``History``)."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self: _C) -> _C:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Queries:
    """Reading a history database (``self._conn``, ``self.path``); shared by the writer and the reader."""

    _conn: sqlite3.Connection | Any  # None once closed
    path: Path | str

    def _query(self, sql: str, values=()) -> list:
        """Rows of one query (``?`` placeholders) as mappings of column name to value."""
        try:
            self._conn.row_factory = sqlite3.Row
            return self._conn.execute(sql, values).fetchall()
        except DB_ERRORS as exc:
            raise _db_error(self.path, exc) from None

    def records(self, bridge: str | None = None, since_ns: int | None = None) -> list[AssessmentRecord]:
        """Records in time order (exit time, then storage order), optionally of one bridge and from a time."""
        where, values = filters(bridge, since_ns, "exit_ns")
        rows = self._query(f"SELECT * FROM records{where} ORDER BY exit_ns, id", values)
        return [from_row(r, self.path) for r in rows]

    def count(self) -> int:
        """How many records the history holds."""
        return int(self._query("SELECT COUNT(*) AS n FROM records")[0]["n"])

    def records_page(self, limit: int, before: tuple[int, int] | None = None, bridge: str | None = None
                     ) -> tuple[list[AssessmentRecord], tuple[int, int] | None]:
        """At most ``limit`` records (of ``bridge``, or all), newest first (exit time, then storage order,
        descending), older than the cursor ``before`` (None: from the newest); and the cursor of the next page
        (None: no more). A bounded query on the exit-time indexes, so a long history is read a page at a time."""
        clauses: list[str] = [] if bridge is None else ["bridge_id = ?"]
        values: list[Any] = [] if bridge is None else [bridge]
        if before is not None:
            clauses.append("(exit_ns < ? OR (exit_ns = ? AND id < ?))")
            values += [int(before[0]), int(before[0]), int(before[1])]
        where = " WHERE " + " AND ".join(clauses) if clauses else ""
        rows = self._query(f"SELECT * FROM records{where} ORDER BY exit_ns DESC, id DESC LIMIT ?",
                           (*values, int(limit)))
        cursor = (int(rows[-1]["exit_ns"]), int(rows[-1]["id"])) if len(rows) == limit else None
        return [from_row(r, self.path) for r in rows], cursor

    def alarms(self, bridge: str | None = None, since_ns: int | None = None) -> list[dict]:
        where, values = filters(bridge, since_ns, "stamp_ns")
        rows = self._query(f"SELECT * FROM alarms{where} ORDER BY stamp_ns, id", values)
        return [{k: r[k] for k in ("bridge_id", "stamp_ns", "sequence", "state", "previous")}
                | {"detail": json.loads(r["detail"])} for r in rows]

    def latest(self, bridge: str, until_ns: int, count: int) -> list[AssessmentRecord]:
        """The bridge's last ``count`` records that left it at or before ``until_ns``, in time order."""
        rows = self._query("SELECT * FROM (SELECT * FROM records WHERE bridge_id = ? AND exit_ns <= ? "
                           "ORDER BY exit_ns DESC, id DESC LIMIT ?) AS last ORDER BY exit_ns, id",
                           (bridge, int(until_ns), int(count)))
        return [from_row(r, self.path) for r in rows]

    def last_alarm_state(self, bridge: str) -> str | None:
        """The state of the bridge's last logged alarm change (None: none logged)."""
        rows = self._query("SELECT state FROM alarms WHERE bridge_id = ? ORDER BY id DESC LIMIT 1", (bridge,))
        return rows[0]["state"] if rows else None

    def references(self) -> dict[str, Reference]:
        """What the alarm judges each learned baseline's records against (``alarm.Reference``), by baseline id:
        its healthy MACs, their speeds and its healthy f1 distribution where stored (a database of an older
        version has neither: pooled MACs). InputError naming the baseline when a stored value is malformed."""
        from bridge_monitor.estimation.modal_frequency import FrequencyReference

        out = {}
        for r in self._query("SELECT * FROM baselines WHERE healthy_macs IS NOT NULL"):
            where = f"history {self.path}: baseline {r['id']}"
            try:
                macs = json.loads(r["healthy_macs"])
                speeds, freq = (None if _column(r, k) is None else json.loads(r[k])
                                for k in ("healthy_speeds", "frequency"))
                ref = Reference(tuple(float(x) for x in macs), None if speeds is None else
                                tuple(float(x) for x in speeds))
            except (TypeError, ValueError, RecursionError):  # RecursionError: JSON nested beyond the stack
                raise InputError(f"{where}: healthy_macs or healthy_speeds is not a JSON list of numbers") from None
            if ref.healthy_speeds is not None and len(ref.healthy_speeds) != len(ref.healthy_macs):
                raise InputError(f"{where}: healthy_speeds must hold one speed per healthy MAC")
            out[r["id"]] = Reference(ref.healthy_macs, ref.healthy_speeds,
                                     None if freq is None else FrequencyReference.from_dict(freq, where))
        return out


class Writing(Queries):
    """What a writer stores, in SQL that SQLite (3.24 and later) and PostgreSQL both accept (``?`` placeholders),
    through the backend's ``_commit`` (one statement in one transaction) and ``_query``."""

    keyring: Any

    def _commit(self, sql: str, values: tuple) -> int:
        raise NotImplementedError

    def append(self, record: AssessmentRecord) -> bool:
        """Store a record; False (nothing stored) when the same assessment of the same crossing is there
        already: same run, bridge, times, sequence, method, baseline and result (a restarted estimator
        re-estimates the latched passes; simulated passes that share stamps differ in their MAC)."""
        refuse_unverified(self.keyring, record, self.path)
        return self._commit(f"INSERT INTO {INSERT_RECORD} ON CONFLICT DO NOTHING", to_row(record)) == 1

    def stored_bags(self, settings: str) -> set[str]:
        """Identities of the bags marked stored under ``settings`` (``mark_bag``)."""
        return {r["identity"] for r in self._query("SELECT identity FROM bags WHERE settings = ?", (settings,))}

    def mark_bag(self, identity: str, settings: str, path: str, records: int) -> None:
        """Note that every record of the bag ``identity`` assessed under ``settings`` is stored."""
        self._commit("INSERT INTO bags (identity, settings, path, records, stored_at) VALUES (?, ?, ?, ?, ?) "
                     "ON CONFLICT (identity, settings) DO UPDATE SET path = excluded.path, "
                     "records = excluded.records, stored_at = excluded.stored_at",
                     (identity, settings, str(path), int(records), now()))

    def add_baseline(self, baseline) -> None:
        """Keep a baseline's threshold and healthy MACs, their speeds and its healthy f1 distribution (a learned
        one's), so the alarm can be recomputed from the database; a row stored before those were (an upgraded
        database) gets them."""
        if baseline is None or baseline.id is None:
            return
        speeds = getattr(baseline, "healthy_speeds", None)
        freq = getattr(baseline, "frequency", None)
        values = (None if v is None else json.dumps([float(x) for x in v], allow_nan=False)
                  for v in (baseline.healthy_macs, speeds))
        self._commit("INSERT INTO baselines (id, name, threshold, healthy_macs, healthy_speeds, frequency) "
                     "VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT (id) DO UPDATE SET "
                     "healthy_speeds = COALESCE(baselines.healthy_speeds, excluded.healthy_speeds), "
                     "frequency = COALESCE(baselines.frequency, excluded.frequency)",
                     (baseline.id, str(baseline.source), baseline.threshold, *values,
                      None if freq is None else json.dumps(freq.to_dict(), allow_nan=False)))

    def add_alarm(self, change) -> None:
        """Log an alarm state change (``alarm.AlarmChange``)."""
        self._commit("INSERT INTO alarms (bridge_id, stamp_ns, sequence, state, previous, detail) "
                     "VALUES (?, ?, ?, ?, ?, ?)", (change.bridge_id, change.stamp_ns, change.sequence,
                                                    change.state, change.previous,
                                                    json.dumps(change.detail, allow_nan=False)))


class HistoryWriter(Writing, Closing):
    """The one writer of a history database (created when missing). Use as a context manager."""

    def __init__(self, path, keyring=None):
        """``keyring`` (``signing.Keyring``): when it holds keys, only records it verifies are stored."""
        self.path = os.fspath(path)
        self.keyring = keyring
        try:
            self._lock = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise error(path, f"cannot open for writing ({exc.strerror})") from None
        try:
            _check_header(self._lock, path)
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._lock)
            raise error(path, "in use by another writer") from None
        except BaseException:
            os.close(self._lock)
            raise
        try:
            self._conn = self._connect()
        except BaseException:
            os.close(self._lock)
            raise

    def _connect(self) -> sqlite3.Connection:
        try:
            conn = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
            if conn.execute("PRAGMA journal_mode = WAL").fetchone()[0].lower() != "wal":
                raise error(self.path, "cannot use WAL mode")
            conn.execute("PRAGMA synchronous = FULL")
            conn.execute("PRAGMA busy_timeout = 5000")
            version = _check_schema(conn, self.path)
            if version != SCHEMA_VERSION:
                script = SCHEMA_SQL if version == 0 else UPGRADES[version]
                conn.executescript(f"BEGIN IMMEDIATE; {script} PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;")
            conn.executescript(f"BEGIN IMMEDIATE; {BAGS_SQL} COMMIT;")
        except DB_ERRORS as exc:
            raise _db_error(self.path, exc) from None
        return conn

    def _commit(self, sql: str, values: tuple) -> int:
        """One statement in one transaction: it is in the file or not at all. Returns the rows changed."""
        try:
            with self._conn:
                self._conn.execute("BEGIN IMMEDIATE")
                return self._conn.execute(sql, values).rowcount
        except DB_ERRORS as exc:
            raise error(self.path, f"write failed ({' '.join(str(exc).split())})") from None

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
            os.close(self._lock)  # after the connection: closing a descriptor drops SQLite's POSIX locks


class HistoryReader(Queries, Closing):
    """Read-only access to a history database; every error is one InputError line."""

    def __init__(self, path):
        self.path = os.fspath(path)
        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
        except FileNotFoundError:
            raise error(path, "no such file") from None
        except OSError as exc:
            raise error(path, f"cannot open ({exc.strerror})") from None
        try:
            _check_header(fd, path)
            if os.fstat(fd).st_size == 0:
                raise not_written_yet(path, "empty file, not a history database")
        finally:
            os.close(fd)
        try:
            self._conn = sqlite3.connect(f"file:{quote(os.path.abspath(self.path))}?mode=ro", uri=True)
            self._conn.row_factory = sqlite3.Row
            _check_schema(self._conn, path)
        except DB_ERRORS as exc:
            raise _db_error(path, exc) from None

    def integrity(self) -> str:
        """``PRAGMA integrity_check``: 'ok' for a sound file."""
        return "; ".join(r[0] for r in self._query("PRAGMA integrity_check"))

    def close(self) -> None:
        self._conn.close()



def filters(bridge, since_ns, time_column: str) -> tuple[str, list]:
    """The WHERE clause (``?`` placeholders) and its values for an optional bridge and start time [ns]."""
    clauses, values = [], []
    if bridge is not None:
        clauses.append("bridge_id = ?")
        values.append(bridge)
    if since_ns is not None:
        clauses.append(f"{time_column} >= ?")
        values.append(int(since_ns))
    return (" WHERE " + " AND ".join(clauses) if clauses else ""), values
