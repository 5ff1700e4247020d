"""``assess --signing-key`` / ``--history`` and ``history --verify-key`` on real SQLite files; key errors exit 2."""

from __future__ import annotations

import json
import os
import sqlite3

import pytest
from support.cli import run_cli
from support.keys import OTHER, SECRET, key_file

from bridge_monitor.records import signing
from bridge_monitor.records.record import AssessmentRecord


@pytest.fixture(scope="module")
def signed_db(tmp_path_factory):
    """Three noisy intact passes, signed and stored by assess; the key file and the printed entries."""
    tmp = tmp_path_factory.mktemp("signed")
    key, db = key_file(tmp / "key"), tmp / "h.sqlite"
    code, out, err = run_cli("assess", "--simulate", "--passes", "3", "--set", "sensors.noise=0.002", "--json",
                             "--signing-key", key, "--history", db)
    assert code == 0, err
    return key, db, json.loads(out)["passes"]


def test_assess_signs_what_it_prints_and_stores(signed_db):
    key, db, entries = signed_db
    ring = signing.Keyring([signing.load_key(key)])
    kid = signing.load_key(key).key_id
    for e in entries:
        fields = {k: e[k] for k in AssessmentRecord.__dataclass_fields__}
        r = AssessmentRecord.from_dict(fields | {"format": e["format"]})
        assert r.key_id == kid and ring.verify(r).genuine
    code, out, _ = run_cli("history", db, "--verify-key", key, "--json")
    doc = json.loads(out)
    assert code == 0 and [v["status"] for v in doc["verification"]] == ["signed"] * 3
    assert [r["signature"] for r in doc["records"]] == [e["signature"] for e in entries]
    code, out, _ = run_cli("history", db)  # no key: the signature is shown, not trusted
    assert code == 0 and out.count(f"signed ({kid}), not verified: no key") == 3


def test_history_flags_a_tampered_row_and_leaves_it_out_of_the_alarm(signed_db, tmp_path):
    key, db, _ = signed_db
    copy = tmp_path / "tampered.sqlite"
    copy.write_bytes(db.read_bytes())
    conn = sqlite3.connect(copy)  # someone with write access to the file lowers one MAC
    conn.execute("UPDATE records SET mac_mean = 0.5, state = 'deviates' WHERE sequence = 1")
    conn.commit()
    conn.close()
    code, out, _ = run_cli("history", copy, "--verify-key", key, "--json")
    doc = json.loads(out)
    status = {r["sequence"]: v["status"] for r, v in zip(doc["records"], doc["verification"], strict=True)}
    assert code == 0 and status == {0: "signed", 1: "forged", 2: "signed"}
    code, out, _ = run_cli("history", copy, "--verify-key", key)
    forged = [x for x in out.splitlines() if "FORGED" in x]
    assert len(forged) == 1 and "pass 1 " in forged[0] and "alarm not counted" in forged[0]
    assert "1 not verified, not counted" in out
    other = key_file(tmp_path / "other", OTHER)
    code, out, _ = run_cli("history", db, "--verify-key", other)
    assert code == 0 and out.count("FORGED (unknown key") == 3


def test_unsigned_store_says_unsigned(tmp_path):
    db = tmp_path / "u.sqlite"
    assert run_cli("assess", "--simulate", "--history", db)[0] == 0
    key = key_file(tmp_path / "k")
    code, out, _ = run_cli("history", db)
    assert code == 0 and "  unsigned" in out
    code, out, _ = run_cli("history", db, "--verify-key", key)  # with a key, unsigned is not counted
    assert "alarm not counted  unsigned" in out and "the bridge (id 'bridge'): 1 records, alarm none" in out


@pytest.mark.parametrize("make, message", [
    (lambda p: key_file(p, SECRET, 0o644), "readable or writable by group or others (mode 0644)"),
    (lambda p: p, "no such file"),
    (lambda p: os.mkfifo(p, 0o600) or p, "not a regular file"),
])
@pytest.mark.parametrize("option", ["--signing-key", "--verify-key"])
def test_bad_key_files_are_one_line_exit_2(tmp_path, make, message, option):
    path = make(tmp_path / "key")
    code, _, err = run_cli("assess", "--simulate", option, path)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("bridge-monitor: error: cannot read "), err
    assert message in lines[0] and SECRET.decode() not in err
