"""The history store on a PostgreSQL server (psycopg 3, core): the SQLite store's schema, many writers at once.

The tables, columns, schema versions and upgrades of ``store.py``, its DDL translated to PostgreSQL's types
(``translate``; version 3, versions 1 and 2 upgraded in place by the first writer in one transaction), the
version in the one-row table ``history_schema``. Every record is one
transaction (``BEGIN`` ... ``COMMIT``); the same assessment of the same crossing is kept once (the same
unique index, ``INSERT ... ON CONFLICT DO NOTHING``), so any number of writers, several vans' estimators or
office imports, may write at once and a retried insert never duplicates. A writer that loses its
connection (a server restart) reconnects and retries the statement for up to ``sum(RETRY_DELAYS)`` s.
Messages name the URL without its password (``location.redact``).
"""

from __future__ import annotations

import time
from typing import Any
from urllib.parse import urlsplit

from .location import redact
from .store import (
    BAGS_SQL,
    SCHEMA_SQL,
    SCHEMA_VERSION,
    UPGRADABLE,
    UPGRADES,
    VERSIONS_TEXT,
    Closing,
    Queries,
    Writing,
    error,
    not_written_yet,
)

#: Seconds between a writer's reconnection attempts after the server went away (then it gives up).
RETRY_DELAYS = (0.5, 1.0, 2.0, 4.0, 8.0)
CONNECT_TIMEOUT_S = 10
#: Key of the advisory lock that serialises schema creation and upgrades between writers starting together.
_SCHEMA_LOCK = 0x6272_6964_6765  # "bridge"


def translate(sqlite_sql: str) -> str:
    """The SQLite store's DDL with PostgreSQL's types, so both backends have one schema: 64-bit integers, doubles,
    identity ids, ``COALESCE`` for ``IFNULL``."""
    for old, new in (("INTEGER PRIMARY KEY AUTOINCREMENT", "BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY"),
                     (" INTEGER", " BIGINT"), (" REAL", " DOUBLE PRECISION"), ("IFNULL(", "COALESCE(")):
        sqlite_sql = sqlite_sql.replace(old, new)
    return sqlite_sql


#: The schema version lives in a one-row table (SQLite's ``PRAGMA user_version``).
_SCHEMA = f"""CREATE TABLE history_schema (version INTEGER NOT NULL);
INSERT INTO history_schema (version) VALUES ({SCHEMA_VERSION});
{translate(SCHEMA_SQL)}"""
_UPGRADES = {v: f"""{translate(script)}
UPDATE history_schema SET version = {SCHEMA_VERSION};""" for v, script in UPGRADES.items()}
_BAGS_SCHEMA = translate(BAGS_SQL)


def _psycopg(shown: str):
    try:
        import psycopg
    except ImportError:
        raise error(shown, "a PostgreSQL history needs psycopg 3, which is not installed "
                           "(pip install 'psycopg[binary]')") from None
    return psycopg


def _text(exc: BaseException, url: str) -> str:
    """An exception as one bounded line, never holding the URL's password."""
    text = " ".join(str(exc).split())
    password = urlsplit(url).password
    return (text.replace(password, "***") if password else text)[:300]


def _schema_version(conn, shown) -> int:
    """The schema version (0: a database without tables); InputError for a database that is no history."""
    tables = {r["table_name"] for r in conn.execute(
        "SELECT table_name FROM information_schema.tables WHERE table_schema = current_schema()")}
    if not tables:
        return 0
    versions = [r["version"] for r in conn.execute("SELECT version FROM history_schema")] \
        if "history_schema" in tables else []
    if len(versions) != 1 or versions[0] not in (SCHEMA_VERSION, *UPGRADABLE) \
            or not {"records", "baselines", "alarms"} <= tables:
        found = f"schema version {versions[0]}" if len(versions) == 1 else "no schema version"
        raise error(shown, f"{found} with tables {sorted(tables)}: not a history database of version "
                           f"{VERSIONS_TEXT}")
    return versions[0]


class _Postgres(Queries, Closing):
    """A connection to the server (``self._conn``: psycopg, autocommit, rows as dicts) and the shared queries."""

    #: Reconnection attempts after a lost connection (the reader: none).
    retry_delays: tuple[float, ...] = ()

    def __init__(self, url: str):
        self.url = url
        self.path = redact(url)  # what messages show
        self._psycopg = _psycopg(self.path)
        self._conn: Any = None
        try:
            self._conn = self._open()
        except self._psycopg.Error as exc:
            raise error(self.path, f"cannot connect ({_text(exc, self.url)})") from None

    def _open(self):
        from psycopg.rows import dict_row

        return self._psycopg.connect(self.url, autocommit=True, row_factory=dict_row,
                                     connect_timeout=CONNECT_TIMEOUT_S, application_name="bridge_monitor")

    def _run(self, work, what: str):
        """``work(conn)``; after a lost connection, reconnect and run it again (``retry_delays``)."""
        lost = None
        for delay in (None, *self.retry_delays):
            if delay is not None:
                time.sleep(delay)
            try:
                if self._conn is None or self._conn.closed:
                    self._conn = None
                    self._conn = self._open()
                return work(self._conn)
            except self._psycopg.OperationalError as exc:
                if self._conn is not None and not self._conn.closed:  # connected: a real failure, no retry
                    raise error(self.path, f"{what} failed ({_text(exc, self.url)})") from None
                lost = _text(exc, self.url)  # the connection is gone or refused: try again on a new one
            except self._psycopg.Error as exc:
                raise error(self.path, f"{what} failed ({_text(exc, self.url)})") from None
        raise error(self.path, f"{what} failed: connection lost ({lost})")

    def _query(self, sql: str, values=()) -> list:
        return self._run(lambda c: c.execute(sql.replace("?", "%s"), values).fetchall(), "query")

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None


class PostgresWriter(Writing, _Postgres):
    """A writer of a history on a PostgreSQL server (tables created or upgraded when needed). Any number of
    writers may write the same database at once. Use as a context manager."""

    retry_delays = RETRY_DELAYS

    def __init__(self, url: str, keyring=None):
        """``url``: ``postgresql://user@host:port/db``. ``keyring`` (``signing.Keyring``): when it holds keys,
        only records it verifies are stored."""
        super().__init__(url)
        self.keyring = keyring
        try:
            self._run(self._prepare, "schema set-up")
        except BaseException:
            self.close()
            raise

    def _prepare(self, conn) -> None:
        """Create the tables (a new database) or upgrade an older version, once, whoever starts at the same time."""
        with conn.transaction():
            conn.execute("SELECT pg_advisory_xact_lock(%s)", (_SCHEMA_LOCK,))
            version = _schema_version(conn, self.path)
            if version != SCHEMA_VERSION:
                conn.execute(_SCHEMA if version == 0 else _UPGRADES[version])
            conn.execute(_BAGS_SCHEMA)

    def _commit(self, sql: str, values: tuple) -> int:
        """One statement (``?`` placeholders) in one transaction; the rows it changed."""
        def work(conn):
            with conn.transaction():
                return conn.execute(sql.replace("?", "%s"), values).rowcount
        return self._run(work, "write")


class PostgresReader(_Postgres):
    """Read-only access (every transaction read-only) to a history on a PostgreSQL server."""

    def __init__(self, url: str):
        super().__init__(url)
        try:
            self._run(lambda c: c.execute("SET SESSION CHARACTERISTICS AS TRANSACTION READ ONLY"), "set-up")
            if self._run(lambda c: _schema_version(c, self.path), "query") == 0:
                raise not_written_yet(self.path, "an empty database, not a history database (a writer creates the "
                                                 "tables)")
        except BaseException:
            self.close()
            raise
