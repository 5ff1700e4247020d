"""The history on a real PostgreSQL server (history/postgres.py): what psql sees, many writers at once, a killed
writer, a server restart, the schema upgrade, refusals; the location helpers (history/location.py) without one."""

from __future__ import annotations

import dataclasses
import pickle
import signal
import subprocess
import sys
import time

import pytest
from support.keys import key_file

from bridge_monitor.errors import InputError
from bridge_monitor.history import SCHEMA_VERSION, History, is_url, open_reader, open_writer, redact
from bridge_monitor.history.location import check_location
from bridge_monitor.records.record import build_record, crossing
from bridge_monitor.records.signing import Keyring, sign


@pytest.fixture(scope="module")
def record(passes):
    pd, a = passes("intact")
    return build_record(a, crossing(pd))


def _copies(record, n, bridge="bridge", start=0):
    """``n`` records like ``record``, one second apart, each with its own MAC."""
    return [dataclasses.replace(record, bridge_id=bridge, sequence=k, mac_mean=record.mac_mean - 1e-6 * k,
                                entry_ns=record.entry_ns + k * 10**9, exit_ns=record.exit_ns + k * 10**9)
            for k in range(start, start + n)]


def test_round_trip_and_what_psql_sees(postgres, pg_url, record):
    recs = _copies(record, 2) + _copies(record, 1, bridge="north")
    with open_writer(pg_url) as w:
        assert all(w.append(r) for r in recs)
        assert not w.append(recs[0])  # the same assessment of the same crossing is kept once
    with open_reader(pg_url) as r:
        assert r.records() == sorted(recs, key=lambda x: x.exit_ns)  # every field back, bit for bit
        assert r.records(bridge="north") == recs[2:]
        assert r.records(since_ns=recs[1].exit_ns) == [recs[1]]
    assert postgres.psql("SELECT count(*) FROM records", pg_url) == "3"
    assert postgres.psql("SELECT version FROM history_schema", pg_url) == str(SCHEMA_VERSION)
    # the server's own text of the double is the shortest round trip: Python's repr of the same value
    assert postgres.psql("SELECT mac_mean FROM records WHERE bridge_id = 'north'", pg_url) == repr(recs[2].mac_mean)
    assert postgres.psql("SELECT indexname FROM pg_indexes WHERE tablename = 'records' ORDER BY 1", pg_url).split() \
        == ["records_bridge_time", "records_pkey", "records_same", "records_time"]


def test_same_tables_and_columns_as_sqlite(postgres, pg_url, tmp_path):
    import sqlite3

    open_writer(pg_url).close()
    open_writer(tmp_path / "h.sqlite").close()
    conn = sqlite3.connect(tmp_path / "h.sqlite")
    for table in ("records", "baselines", "alarms", "bags"):
        lite = [r[1] for r in conn.execute(f"PRAGMA table_info({table})")]
        pg = postgres.psql(f"SELECT column_name FROM information_schema.columns WHERE table_name = '{table}' "
                           "ORDER BY ordinal_position", pg_url).split()
        assert pg == lite, table
    conn.close()


_WRITER = """
import pickle, sys, time
from bridge_monitor.history import open_writer
url, recs, start = pickle.loads(sys.stdin.buffer.read())
with open_writer(url) as w:
    time.sleep(max(0.0, start - time.time()))  # every writer connected: all begin together
    print(sum(w.append(r) for r in recs))
"""


def test_four_concurrent_writers_lose_and_duplicate_nothing(postgres, pg_url, record):
    """4 processes x 200 records each, started together; 20 of each writer's records are also written by every
    other writer (as two vans' estimators might both import one crossing): each stored exactly once."""
    shared = _copies(record, 20, bridge="shared")
    own = [_copies(record, 180, bridge=f"van{i}") for i in range(4)]
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=False) for _ in range(4)]
    start = time.time() + 4
    for p, mine in zip(procs, own, strict=True):
        p.stdin.write(pickle.dumps((pg_url, mine + shared, start)))
        p.stdin.close()
    stored = [int(p.stdout.read()) for p in procs]
    assert [p.wait(timeout=120) for p in procs] == [0] * 4
    assert sum(stored) == 4 * 180 + 20  # each shared record counted by the one writer that stored it
    assert postgres.psql("SELECT count(*) FROM records", pg_url) == str(4 * 180 + 20)
    per_bridge = "SELECT bridge_id || ':' || count(*) FROM records GROUP BY bridge_id ORDER BY bridge_id"
    assert postgres.psql(per_bridge, pg_url).split() == ["shared:20", "van0:180", "van1:180", "van2:180", "van3:180"]
    with open_reader(pg_url) as r:
        assert r.records(bridge="van2") == own[2]
    # they did write at the same time: the last writer to begin began before the first one ended
    assert postgres.psql("SELECT max(lo) < min(hi) FROM (SELECT min(stored_at) lo, max(stored_at) hi FROM records "
                         "WHERE bridge_id LIKE 'van%' GROUP BY bridge_id) t", pg_url) == "t"


def test_killed_writer_leaves_what_it_committed(postgres, pg_url, record):
    """A writer SIGKILLed inside an open transaction: the server keeps the records committed before, nothing of
    the one in flight."""
    code = """
import os, pickle, signal, sys
from bridge_monitor.history import open_writer
url, recs = pickle.loads(sys.stdin.buffer.read())
w = open_writer(url)
for r in recs[:3]:
    w.append(r)
w._conn.execute("BEGIN")
w._conn.execute("DELETE FROM records")  # uncommitted: must not survive
os.kill(os.getpid(), signal.SIGKILL)
"""
    recs = _copies(record, 4)
    p = subprocess.run([sys.executable, "-c", code], input=pickle.dumps((pg_url, recs)), timeout=60)
    assert p.returncode == -signal.SIGKILL
    for _ in range(50):  # the server notices the closed socket and rolls the transaction back
        if postgres.psql("SELECT count(*) FROM pg_stat_activity WHERE application_name = 'bridge_monitor'",
                         pg_url) == "0":
            break
        time.sleep(0.1)
    assert postgres.psql("SELECT count(*) FROM records", pg_url) == "3"
    with open_writer(pg_url) as w:  # a restarted writer stores the rest; the first three are recognised
        assert [w.append(r) for r in recs] == [False, False, False, True]


def test_writer_reconnects_after_a_server_restart(postgres, pg_url, record):
    recs = _copies(record, 3)
    with History(pg_url) as h:
        h.keep(recs[0])
        postgres.restart()  # every connection is cut
        h.keep(recs[1])
        h.keep(recs[1])  # and retried keeps stay idempotent
        h.keep(recs[2])
    assert postgres.psql("SELECT string_agg(sequence::text, ',' ORDER BY id) FROM records", pg_url) == "0,1,2"


def test_writers_of_one_bridge_decide_its_alarm_together(postgres, pg_url, record):
    """Two vans' writers, one bridge, low passes in turn (sines: the t-test fallback): each decides over both
    vans' passes and the state the other logged, so the changes are logged once, as the office's recomputation
    over every record gives them."""
    from bridge_monitor.history import alarm_series

    low = [dataclasses.replace(r, mac_mean=0.95, state="deviates") for r in _copies(record, 3)]
    with History(pg_url) as a, History(pg_url) as b:
        first, second, third = a.keep(low[0]), b.keep(low[1]), a.keep(low[2])
    assert (first.state, second.previous, second.state, third) == ("undetermined", "undetermined", "deviates", None)
    assert postgres.psql("SELECT string_agg(state, ',' ORDER BY id) FROM alarms", pg_url) == "undetermined,deviates"
    with open_reader(pg_url) as r:
        _, changes = alarm_series(r.records())
    assert [(c.state, c.sequence) for c in changes] == [("undetermined", 0), ("deviates", 1)]


def test_a_server_gone_for_good_is_one_line_after_the_retries(record, monkeypatch):
    from support.postgres import Server, bindir

    from bridge_monitor.history.postgres import PostgresWriter

    monkeypatch.setattr(PostgresWriter, "retry_delays", (0.1, 0.2))
    own = Server(bindir())  # a server of its own: this test stops it
    own.start()
    try:
        w = open_writer(own.url())
        assert w.append(record)
        own.halt()
        t = time.monotonic()
        with pytest.raises(InputError, match="write failed: connection lost") as e:
            w.append(dataclasses.replace(record, sequence=9))
        assert time.monotonic() - t < 5 and "\n" not in str(e.value)
        w.close()
    finally:
        own.stop()


def test_version_1_is_read_and_upgraded(postgres, pg_url, record):
    with open_writer(pg_url) as w:
        w.append(dataclasses.replace(record, run_id="00000000000000aa"))
    # make it a version-1 database: no signature, run-id, f1 or speed columns, the index without the run id
    postgres.psql("DROP INDEX records_same; ALTER TABLE records DROP COLUMN key_id, DROP COLUMN signature, "
                  "DROP COLUMN run_id, DROP COLUMN f1_hz, DROP COLUMN speed_mps, DROP COLUMN band_share; "
                  "ALTER TABLE baselines DROP COLUMN healthy_speeds, DROP COLUMN frequency; "
                  "CREATE UNIQUE INDEX records_same ON records (bridge_id, entry_ns, exit_ns, sequence, method, "
                  "baseline, COALESCE(baseline_id, ''), COALESCE(mac_mean, -1.0), COALESCE(reason, '')); "
                  "UPDATE history_schema SET version = 1", pg_url)
    with open_reader(pg_url) as r:
        (old,) = r.records()
    assert old.run_id == "" and old.signature is None and old.mac_mean == record.mac_mean
    assert old.f1_hz is None and old.speed_mps is None
    assert postgres.psql("SELECT version FROM history_schema", pg_url) == "1"  # a reader changes nothing
    with open_writer(pg_url) as w:
        assert w.append(dataclasses.replace(record, run_id="00000000000000bb"))
    assert postgres.psql("SELECT version FROM history_schema", pg_url) == str(SCHEMA_VERSION)
    assert postgres.psql("SELECT string_agg(run_id, ',' ORDER BY id) FROM records", pg_url) == ",00000000000000bb"


def test_signatures_verified_on_write_and_read(pg_url, record, tmp_path):
    from bridge_monitor.records.signing import load_key

    key = load_key(key_file(tmp_path / "k.key"))
    ring = Keyring([key])
    with open_writer(pg_url, ring) as w:
        with pytest.raises(InputError, match="refused"):
            w.append(record)  # unsigned
        assert w.append(sign(record, key))
    with open_reader(pg_url) as r:
        (back,) = r.records()
    assert ring.verify(back).genuine


@pytest.mark.parametrize("sql, message", [
    ("CREATE TABLE history_schema (version INTEGER); INSERT INTO history_schema VALUES (5); "
     "CREATE TABLE records (id INT); CREATE TABLE baselines (id INT); CREATE TABLE alarms (id INT)",
     "schema version 5 with tables"),
    ("CREATE TABLE orders (id INT)", "no schema version with tables \\['orders'\\]"),
])
def test_other_databases_are_refused_with_one_line(postgres, pg_url, sql, message):
    postgres.psql(sql, pg_url)
    for opener in (open_writer, open_reader):
        with pytest.raises(InputError, match=message) as e:
            opener(pg_url)
        assert "\n" not in str(e.value)
    assert postgres.psql("SELECT count(*) FROM information_schema.tables WHERE table_schema = 'public'",
                         pg_url) in ("1", "4")  # nothing created


def test_empty_database_is_no_history_to_read(pg_url):
    with pytest.raises(InputError, match="empty database"):
        open_reader(pg_url)


def test_refused_connection_is_one_line_without_the_password(postgres):
    url = postgres.url("nothing", password="s3cret").replace(str(postgres.port), "1")  # nothing listens on 1
    with pytest.raises(InputError, match="cannot connect") as e:
        open_writer(url)
    text = str(e.value)
    assert "s3cret" not in text and "bm:***@127.0.0.1:1/nothing" in text and "\n" not in text


def test_cli_stores_and_lists_a_postgresql_history(pg_url, capsys):
    from bridge_monitor.cli import main

    assert main(["assess", "--simulate", "--history", pg_url, "--bridge-id", "b1"]) == 0
    capsys.readouterr()
    assert main(["history", pg_url]) == 0
    out = capsys.readouterr().out
    assert "bridge b1: 1 records" in out and "pass 0" in out


# ---- without a server ----

def test_location_kinds_and_redaction():
    assert is_url("postgresql://u@h:5432/db") and is_url("postgres://h/db")
    assert not is_url("history.sqlite") and not is_url("postgresql.sqlite") and not is_url(None)
    assert redact("postgresql://u:pw@h:5432/db") == "postgresql://u:***@h:5432/db"
    assert redact("postgresql://u@h/db?sslmode=require&password=pw") == "postgresql://u@h/db?sslmode=require&password=***"
    assert redact("postgresql://h:5432/db") == "postgresql://h:5432/db"
    assert redact("/tmp/h.sqlite") == "/tmp/h.sqlite"


@pytest.mark.parametrize("value, problem", [
    ("", None), ("h.sqlite", None), ("postgresql://u@h:5432/db", None),
    ("postgresql://u@h:54x2/db", "history postgresql://u@h:54x2/db: not a PostgreSQL URL"),
    ("postgresql://u:pw@h:5432", "history postgresql://u:***@h:5432: name the database"),
    ("postgresql://u@h/d b", "no spaces"),
])
def test_parameter_check(value, problem):
    got = check_location(value)
    assert (got is None) if problem is None else (problem in got and "pw" not in got)


def test_without_psycopg_a_url_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "psycopg", None)  # import psycopg raises ImportError
    with pytest.raises(InputError, match=r"history postgresql://u:\*\*\*@h/db: .*needs psycopg 3"):
        open_writer("postgresql://u:pw@h/db")
