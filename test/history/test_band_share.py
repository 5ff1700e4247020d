"""Schema 4 of the history (records' energy share above 4.5 Hz): the share travels with the record (dict, wire
message, signature, SQLite and PostgreSQL), a version-3 database migrates in place, and the alarm decided by
the shares from the database equals the live one."""

from __future__ import annotations

import dataclasses
import sqlite3

import numpy as np
import pytest
from support.history import to_version_3
from support.keys import SECRET

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import Assessment
from bridge_monitor.estimation import modal_frequency as mf
from bridge_monitor.estimation.baseline import learn_baseline
from bridge_monitor.estimation.decision import SHARE_TEST_NAME, decide_against
from bridge_monitor.history import (
    SCHEMA_VERSION,
    AlarmTracker,
    History,
    alarm_series,
    open_reader,
    open_writer,
    references_of,
)
from bridge_monitor.history.alarm import SHARE_TEST
from bridge_monitor.msgs import record_message
from bridge_monitor.records import signing
from bridge_monitor.records.record import AssessmentRecord, Crossing, build_record

KEY = signing.Key.from_secret(SECRET)
RING = signing.Keyring([KEY])
POS = [7.5, 15.0, 22.5]
SHAPES = [[1.0, 0.7, 0.0], [0.0, 1.0, 0.3]]


@pytest.fixture(scope="module")
def raised():
    """A frequency baseline of 60 healthy passes (f1 near 4 Hz, shares 0.2-0.6) and 10 signed records whose f1
    is as healthy but whose share is raised (0.75-0.85): the share decides, f1 would not."""
    rng = np.random.default_rng(11)
    runs = [Assessment(valid=True, mac_mean=1.0, positions_m=POS, sequence=k, method="frequency",
                       mode_shapes=SHAPES, frequencies_hz=[4.0 + 0.05 * np.sin(k)], band_share=float(sh))
            for k, sh in enumerate(rng.uniform(0.2, 0.6, 60))]
    base = dataclasses.replace(learn_baseline(runs, 30.0, method="frequency"), id="5a5a5a5a5a5a5a5a",
                               source="5a5a5a5a5a5a5a5a.json")
    out = []
    for k, sh in enumerate(rng.uniform(0.75, 0.85, 10)):
        a = Assessment(valid=True, mac_mean=1.0, mac=[1.0, 1.0], positions_m=POS, mode_shapes=SHAPES, threshold=0.5,
                       sequence=k + 1, method="frequency", frequencies_hz=[4.0], band_share=float(sh),
                       frequency=mf.judge([4.0], base.frequency))
        where = Crossing("b1", k + 1, ("vehicle_1", "vehicle_2"), (k + 1) * 10**9, (k + 1) * 10**9 + 5 * 10**8,
                         speed_mps=10.0)
        out.append((a, signing.sign(build_record(a, where, base), KEY)))
    return base, out


def test_the_share_travels_with_the_record_and_is_signed(raised):
    _, judged = raised
    a, rec = judged[0]
    assert rec.band_share == a.band_share and 0.75 <= rec.band_share <= 0.85
    assert AssessmentRecord.from_dict(rec.to_dict()) == rec
    assert record_message.from_cdr(record_message.to_cdr(rec)) == rec  # bit for bit over the wire
    assert RING.verify(rec).genuine
    assert not RING.verify(dataclasses.replace(rec, band_share=0.5)).genuine  # the share is signed
    assert not RING.verify(dataclasses.replace(rec, band_share=None)).genuine
    for bad in (1.5, -0.1):
        with pytest.raises(InputError, match="band_share"):
            AssessmentRecord.from_dict(rec.to_dict() | {"band_share": bad})


@pytest.mark.parametrize("kind", ["sqlite", "postgresql"])
def test_records_alarm_by_the_share_live_and_from_the_database_alike(raised, kind, tmp_path, request):
    base, judged = raised
    records = [r for _, r in judged]
    d = decide_against([a for a, _ in judged], base)
    assert d.test == SHARE_TEST_NAME and d.state == "deviates"
    tracker = AlarmTracker(references_of(base))  # the estimator node's alarm
    changes = [c for c in map(tracker.update, records) if c is not None]
    assert tracker.states["b1"] == "deviates" and changes[-1].detail["test"] == SHARE_TEST
    url = str(tmp_path / "h.sqlite") if kind == "sqlite" else request.getfixturevalue("pg_url")
    with History(url, base) as h:
        kept = [c for c in map(h.keep, records) if c is not None]
    assert [c.to_dict() for c in kept] == [c.to_dict() for c in changes]
    with open_reader(url) as db:
        back, refs = db.records(), db.references()
    assert back == records and all(RING.verify(r).genuine for r in back)
    assert np.array_equal(refs[base.id].frequency.shares, base.frequency.shares)
    states, recomputed = alarm_series(back, refs)
    assert states[-1] == "deviates" and [c.to_dict() for c in recomputed] == [c.to_dict() for c in changes]


def test_a_version_3_sqlite_history_is_read_as_it_is_and_upgraded_in_place(raised, tmp_path):
    _, judged = raised
    path = tmp_path / "v3.sqlite"
    first, later = judged[0][1], judged[1][1]
    with open_writer(path) as w:
        w.append(dataclasses.replace(first, band_share=None, key_id=None, signature=None))
    to_version_3(path)  # what a version-3 writer left: no band_share column
    with open_reader(path) as db:
        (old,) = db.records()
    assert old.band_share is None and old.f1_hz == first.f1_hz
    assert sqlite3.connect(path).execute("PRAGMA user_version").fetchone()[0] == 3  # a reader changes nothing
    with open_writer(path) as w:
        assert w.append(later)
    assert sqlite3.connect(path).execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 4
    with open_reader(path) as db:
        assert db.records() == [old, later] and RING.verify(db.records()[1]).genuine


def test_the_alarm_label_names_the_split_the_product_uses():
    # history.alarm keeps numpy and scipy out of its import (the command line's --help): its label is text
    assert f"above {mf.SHARE_SPLIT_HZ:g} Hz" in SHARE_TEST and f"above {mf.SHARE_SPLIT_HZ:g} Hz" in SHARE_TEST_NAME
