"""Reading what a live graph stored in its history database; making an SQLite history of version 1 or 3."""

from __future__ import annotations

import sqlite3

from bridge_monitor.history import open_reader

#: What a version-3 writer left, from a database of the current version: no band_share column (version 4).
TO_VERSION_3 = """BEGIN; ALTER TABLE records DROP COLUMN band_share; PRAGMA user_version = 3; COMMIT;"""
#: What a version-1 writer left, from a database of the current version: no key_id, signature or run_id column
#: (version 2), no f1_hz or speed_mps column and no baselines' healthy_speeds or frequency (version 3), no
#: band_share column (version 4), and the old unique index.
TO_VERSION_1 = """BEGIN; DROP INDEX records_same; ALTER TABLE records DROP COLUMN run_id;
    ALTER TABLE records DROP COLUMN key_id; ALTER TABLE records DROP COLUMN signature;
    ALTER TABLE records DROP COLUMN f1_hz; ALTER TABLE records DROP COLUMN speed_mps;
    ALTER TABLE records DROP COLUMN band_share;
    ALTER TABLE baselines DROP COLUMN healthy_speeds; ALTER TABLE baselines DROP COLUMN frequency;
    CREATE UNIQUE INDEX records_same ON records (bridge_id, entry_ns, exit_ns, sequence, method, baseline,
        IFNULL(baseline_id, ''), IFNULL(mac_mean, -1.0), IFNULL(reason, ''));
    PRAGMA user_version = 1; COMMIT;"""


def to_version_1(path) -> None:
    """Make the SQLite history at ``path`` what a version-1 writer left (``TO_VERSION_1``)."""
    conn = sqlite3.connect(path)
    conn.executescript(TO_VERSION_1)
    conn.close()


def to_version_3(path) -> None:
    """Make the SQLite history at ``path`` what a version-3 writer left (``TO_VERSION_3``)."""
    conn = sqlite3.connect(path)
    conn.executescript(TO_VERSION_3)
    conn.close()


def stored_records(path) -> list:
    """The records at ``path`` (an SQLite file or a PostgreSQL URL); none while it is not created yet."""
    try:
        with open_reader(path) as db:
            return db.records()
    except Exception:  # not created yet
        return []
