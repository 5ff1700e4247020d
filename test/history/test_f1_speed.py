"""Schema 3 of the history (records' f1 and speed, baselines' speeds and f1 distribution): databases written by
the code before it (test/history/fixtures, made by commit 26f2347's code) migrate in place, on SQLite and on
PostgreSQL; and the alarm decided from the database equals the live one, by f1 and by speed."""

from __future__ import annotations

import dataclasses
import json
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from support.cli import run_cli
from support.keys import SECRET

from bridge_monitor.estimation import Assessment
from bridge_monitor.estimation import modal_frequency as mf
from bridge_monitor.estimation.baseline import learn_baseline
from bridge_monitor.estimation.conditions import Conditions
from bridge_monitor.estimation.decision import FREQUENCY_TEST_NAME, decide_against
from bridge_monitor.history import (
    SCHEMA_VERSION,
    AlarmTracker,
    History,
    alarm_series,
    evaluate,
    open_reader,
    open_writer,
    references_of,
)
from bridge_monitor.history.alarm import FREQUENCY_TEST, MANN_WHITNEY, Reference
from bridge_monitor.records import signing
from bridge_monitor.records.record import Crossing, build_record

FIXTURES = Path(__file__).resolve().parent / "fixtures"
RING = signing.Keyring([signing.Key.from_secret(SECRET)])
POS = [7.5, 15.0, 22.5]
SHAPES = [[1.0, 0.7, 0.0], [0.0, 1.0, 0.3]]
OLD_BASELINE = "0123456789abcdef"  # the learned baseline's id in the fixtures


def _learned(freqs, speeds, method="frequency", macs=None, baseline_id="f1f1f1f1f1f1f1f1"):
    """A learned baseline of healthy passes with these f1 [Hz] and speeds [m/s] (and MACs: their shapes' scale)."""
    runs = [Assessment(valid=True, mac_mean=1.0, positions_m=POS, sequence=k, method=method,
                       mode_shapes=[[s * (1.0 - (0.0 if macs is None else macs[k])) if j == 1 else s
                                     for j, s in enumerate(shape)] for shape in SHAPES],
                       frequencies_hz=[f]) for k, f in enumerate(freqs)]
    base = learn_baseline(runs, 30.0, method=method, conditions=[Conditions(float(v)) for v in speeds])
    return dataclasses.replace(base, id=baseline_id, source=f"{baseline_id}.json")


def _records(base, f1s, macs, speed, method="frequency"):
    """Records of passes as the estimator makes them: f1 and MAC, judged by the frequency method's rule."""
    out = []
    for k, (f, m) in enumerate(zip(f1s, macs, strict=True)):
        a = Assessment(valid=True, mac_mean=float(m), mac=[float(m)] * 2, positions_m=POS, mode_shapes=SHAPES,
                       threshold=0.5, sequence=k + 1, method=method, frequencies_hz=[float(f)],
                       frequency=mf.judge([float(f)], base.frequency) if method == "frequency" else None)
        where = Crossing("b1", k + 1, ("vehicle_1", "vehicle_2"), (k + 1) * 10**9, (k + 1) * 10**9 + 5 * 10**8,
                         speed_mps=speed)
        out.append((a, build_record(a, where, base)))
    return out


@pytest.fixture(scope="module")
def seized():
    """A frequency baseline (f1 near 4 Hz at 10 m/s) and 10 records of a seized support: f1 6.2 Hz, MAC as healthy."""
    base = _learned(4.0 + 0.05 * np.sin(np.arange(40)), [10.0] * 40)
    return base, _records(base, [6.2] * 10, [1.0] * 10, 10.0)


def _open(kind: str, tmp_path, request) -> str:
    return str(tmp_path / "h.sqlite") if kind == "sqlite" else request.getfixturevalue("pg_url")


def _live(records, base):
    """The estimator node's alarm without a history: AlarmTracker over its baselines' references."""
    tracker = AlarmTracker(references_of(base))
    changes = [c for c in map(tracker.update, records) if c is not None]
    return tracker.states["b1"], changes


@pytest.mark.parametrize("kind", ["sqlite", "postgresql"])
def test_frequency_records_alarm_by_f1_live_and_from_the_database_alike(seized, kind, tmp_path, request):
    base, judged = seized
    records = [r for _, r in judged]
    assert all(r.f1_hz == 6.2 and r.speed_mps == 10.0 for r in records)
    # 40 healthy f1 are too few to judge one pass at 5 % on this baseline (modal_frequency.judge needs 59):
    # each record says undetermined, without a reason, and still counts as evidence for several passes
    assert all(r.state == "undetermined" and r.reason is None for r in records)
    state, changes = _live(records, base)
    # the rule of decision.decide_against on the Assessments themselves: all 10 deviations (2.2 Hz) exceed the 20
    # healthy ones (<= 0.1 Hz), so the one-sided rank test's p is tiny; the MACs equal the healthy ones
    d = decide_against([a for a, _ in judged], base)
    assert d.test == FREQUENCY_TEST_NAME and d.state == "deviates" and d.p_value < 1e-5
    assert state == "deviates" and changes[-1].detail["test"] == FREQUENCY_TEST
    last = evaluate(records, references_of(base)[base.id])  # the records' decision over all 10
    assert (last["state"], last["p_value"], last["mean"], last["n"]) == (d.state, d.p_value, d.mean, 10)
    mac_only = Reference(tuple(base.healthy_macs))  # what the alarm said before: the MAC alone
    assert alarm_series(records, {base.id: mac_only})[0][-1] != "deviates"
    url = _open(kind, tmp_path, request)
    with History(url, base) as h:  # as the estimator node and assess --history keep them
        kept = [c for c in map(h.keep, records) if c is not None]
    assert [c.to_dict() for c in kept] == [c.to_dict() for c in changes]
    with open_reader(url) as db:  # what the office reads: records, references and the logged changes
        back, refs, logged = db.records(), db.references(), db.alarms()
    assert back == records and refs[base.id].frequency.center_hz == base.frequency.center_hz
    states, recomputed = alarm_series(back, refs)
    assert states[-1] == state and [c.to_dict() for c in recomputed] == [c.to_dict() for c in changes]
    assert [a["detail"] for a in logged] == [json.loads(json.dumps(c.detail)) for c in changes]
    if kind == "sqlite":  # the office's command line decides the same
        code, out, _ = run_cli("history", url, "--json")
        assert code == 0 and json.loads(out)["alarm"]["b1"]["state"] == "deviates"


def test_a_window_with_a_record_without_f1_is_decided_by_the_macs(seized):
    base, judged = seized
    records = [r for _, r in judged]
    mixed = records[:-1] + [dataclasses.replace(records[-1], f1_hz=None)]  # e.g. stored before f1 was recorded
    detail = alarm_series(mixed, references_of(base))[1][-1].detail
    assert detail["test"] == MANN_WHITNEY and detail["state"] != "deviates"
    other = [dataclasses.replace(r, method="robust") for r in records]  # f1 is recorded, the MAC judges robust
    assert alarm_series(other, references_of(base))[1][-1].detail["test"] == MANN_WHITNEY


@pytest.mark.parametrize("kind", ["sqlite", "postgresql"])
def test_speed_aware_references_are_used_from_the_database(kind, tmp_path, request):
    # healthy MACs at 9, 10 and 11 m/s, the 11 m/s ones lower (a faster convoy reads lower MACs on an intact
    # bridge); intact passes at 10.5 m/s have MACs between the 10 and 11 m/s ones
    deficits = np.concatenate([np.linspace(1e-5, 1e-4, 40), np.linspace(1e-5, 1e-4, 40), np.linspace(1e-4, 6e-4, 40)])
    speeds = [9.0] * 40 + [10.0] * 40 + [11.0] * 40
    base = _learned([4.0] * 120, speeds, method="robust", macs=deficits, baseline_id="5eed5eed5eed5eed")
    assert base.healthy_speeds is not None and len(set(base.healthy_speeds)) == 3
    held = np.sort(1.0 - np.asarray(base.healthy_macs))
    macs = 1.0 - np.linspace(held[len(held) // 3], held[-len(held) // 3], 10)  # the middle of the healthy range
    records = [r for _, r in _records(base, [4.0] * 10, macs, 10.5, method="robust")]
    _, changes = _live(records, base)
    url = _open(kind, tmp_path, request)
    with History(url, base) as h:
        for r in records:
            h.keep(r)
    with open_reader(url) as db:
        back, refs = db.records(), db.references()
    assert refs[base.id].healthy_speeds == tuple(base.healthy_speeds)
    _, recomputed = alarm_series(back, refs)
    assert [c.to_dict() for c in recomputed] == [c.to_dict() for c in changes]
    assert "10.5" not in str(changes[-1].detail.get("reason")) and "not known" not in changes[-1].detail["reference"]
    # the same records without their speed (as stored before records carried it): no comparable reference
    blind = alarm_series([dataclasses.replace(r, speed_mps=None) for r in back], refs)[1][-1].detail
    assert blind["state"] == "undetermined" and "speeds are not known" in blind["reason"]


def test_a_version_2_sqlite_history_is_read_as_it_is_and_upgraded_in_place(tmp_path, seized):
    path = tmp_path / "v2.sqlite"
    shutil.copy(FIXTURES / "history_v2.sqlite", path)
    with open_reader(path) as db:
        old, logged, refs = db.records(), db.alarms(), db.references()
    assert len(old) == 3 and all(r.f1_hz is None and r.speed_mps is None for r in old)
    assert all(RING.verify(r).genuine for r in old)  # signed by the code before f1 and speed
    assert refs[OLD_BASELINE].healthy_speeds is None and refs[OLD_BASELINE].frequency is None
    # the alarm recomputed from the old records equals the one the old code logged
    assert [{k: v for k, v in c.to_dict().items()} for c in alarm_series(old, refs)[1]] == logged
    assert sqlite3.connect(path).execute("PRAGMA user_version").fetchone()[0] == 2  # a reader changes nothing
    new = seized[1][0][1]
    with open_writer(path) as w:
        assert w.records() == old and w.append(new)
    conn = sqlite3.connect(path)
    assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert {"f1_hz", "speed_mps", "band_share"} <= {r[1] for r in conn.execute("PRAGMA table_info(records)")}
    conn.close()
    with open_reader(path) as db:
        assert db.records() == sorted([*old, new], key=lambda r: r.exit_ns) and db.alarms() == logged
        assert all(RING.verify(r).genuine for r in db.records() if r in old)


def test_an_upgraded_baseline_row_gets_its_speeds_and_frequency_from_the_next_writer(tmp_path):
    path = tmp_path / "v2.sqlite"
    shutil.copy(FIXTURES / "history_v2.sqlite", path)
    stored = (0.9985, 0.999, 0.9995, 0.9992, 0.9988)  # the fixture's row: the same file, so the same MACs
    base = dataclasses.replace(_learned(4.0 + 0.05 * np.sin(np.arange(40)), [10.0] * 40, baseline_id=OLD_BASELINE),
                               healthy_macs=np.array(stored),
                               healthy_conditions=tuple(Conditions(v) for v in (9.0, 11.0, 9.0, 11.0, 10.0)))
    with History(path, base):
        pass
    with open_reader(path) as db:
        ref = db.references()[OLD_BASELINE]
    assert ref.healthy_macs == stored and ref.healthy_speeds == (9.0, 11.0, 9.0, 11.0, 10.0)
    assert np.array_equal(ref.frequency.deviations_hz, base.frequency.deviations_hz)


def test_a_version_2_postgresql_history_is_upgraded_in_place(postgres, pg_url, seized):
    postgres.psql((FIXTURES / "history_v2_postgres.sql").read_text(), pg_url)
    with open_reader(pg_url) as db:
        old, logged = db.records(), db.alarms()
    assert len(old) == 3 and all(r.f1_hz is None and RING.verify(r).genuine for r in old)
    assert postgres.psql("SELECT version FROM history_schema", pg_url) == "2"
    new = seized[1][0][1]
    with open_writer(pg_url) as w:
        assert w.append(new)
    assert postgres.psql("SELECT version FROM history_schema", pg_url) == str(SCHEMA_VERSION)
    with open_reader(pg_url) as db:
        assert db.records() == sorted([*old, new], key=lambda r: r.exit_ns) and db.alarms() == logged
        assert all(RING.verify(r).genuine for r in db.records() if r in old)


def test_a_malformed_stored_reference_is_one_line_naming_the_baseline(tmp_path, seized):
    path = tmp_path / "h.sqlite"
    with History(path, seized[0]):
        pass
    conn = sqlite3.connect(path)
    conn.execute("UPDATE baselines SET healthy_speeds = '[1.0]'")
    conn.commit()
    conn.close()
    with open_reader(path) as db, pytest.raises(Exception, match="baseline f1f1f1f1f1f1f1f1: healthy_speeds must hold"):
        db.references()


def test_references_of_merges_learned_baselines_and_skips_the_sines(seized):
    base, _ = seized
    other = dataclasses.replace(base, id="other", healthy_macs=np.array([0.99, 0.98]), healthy_conditions=None)
    refs = references_of(base, None, other)
    assert sorted(refs) == sorted([base.id, "other"]) and references_of(None) == {} and references_of() == {}
    assert refs["other"] == Reference((0.99, 0.98), None, other.frequency)
    assert refs[base.id] == references_of(base)[base.id]
