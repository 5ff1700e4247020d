"""Run ids: a sync node's passes carry the run they belong to, through the pass message, the assessment
record, its message and the history, so that (run, sequence) names a pass across sync restarts."""

import dataclasses
import sqlite3

import numpy as np
import pytest
from support.history import to_version_1
from support.synth import synthetic_pass

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import estimate
from bridge_monitor.history.store import SCHEMA_VERSION, HistoryReader, HistoryWriter
from bridge_monitor.msgs import pass_message as pm
from bridge_monitor.msgs import record_message as rm
from bridge_monitor.msgs import sensors as m
from bridge_monitor.records.record import AssessmentRecord, build_record, crossing
from bridge_monitor.sync.passes import PassAssembler

RUN = "0123456789abcdef"


def _pass(**fields):
    return dataclasses.replace(synthetic_pass(vehicles=2, seed=3), sequence=4, **fields)


def test_the_assembler_puts_its_run_on_every_outcome():
    out = PassAssembler(4, 20.0, 30.0, run_id=RUN).feed(m.sensor_stream(synthetic_pass(seed=1), clock=False))
    assert [(o.ok, o.run_id, o.pass_data.run_id) for o in out] == [(True, RUN, RUN)]


@pytest.mark.parametrize("bridge", ["", "west"])
def test_pass_message_carries_the_run_and_keeps_the_old_bytes_without_one(bridge):
    with_run, without = _pass(bridge_id=bridge, run_id=RUN), _pass(bridge_id=bridge)
    back = pm.from_cdr(pm.to_cdr(with_run))
    assert (back.run_id, back.bridge_id, back.sequence) == (RUN, bridge, 4)
    dims, off, data = pm.encode(with_run)
    assert dims[-1] == ("run:" + RUN, 1, 1)
    old_dims, old_off, old_data = pm.encode(without)  # the message of before: no run dimension at all
    assert dims[:-1] == old_dims and off == old_off and np.array_equal(data, old_data, equal_nan=True)
    assert pm.decode(old_dims, old_off, old_data).run_id == ""


@pytest.mark.parametrize("label", ["run:", "run:a b", "run:" + "x" * 65])
def test_pass_message_refuses_a_bad_run_id(label):
    dims, off, data = pm.encode(_pass())
    with pytest.raises(InputError, match="run id") as exc:
        pm.decode([*dims, (label, 1, 1)], off, data)
    assert "\n" not in str(exc.value)


def test_a_run_dimension_before_the_bridge_one_is_refused():
    dims, off, data = pm.encode(_pass(bridge_id="west", run_id=RUN))
    with pytest.raises(InputError, match="not 3 dims"):
        pm.decode([*dims[:3], dims[4], dims[3]], off, data)


def make_record(run_id: str) -> AssessmentRecord:
    p = _pass(run_id=run_id)
    return build_record(estimate(p), crossing(p))


def test_record_and_its_message_carry_the_run():
    rec = make_record(RUN)
    assert rec.run_id == RUN and AssessmentRecord.from_dict(rec.to_dict()) == rec
    assert rm.from_cdr(rm.to_cdr(rec)) == rec
    old = make_record("")
    assert "run_id=" not in " ".join(rm.to_message(old).name)  # the message of before, name for name
    legacy = {k: v for k, v in old.to_dict().items() if k != "run_id"}  # a record stored before run ids
    assert AssessmentRecord.from_dict(legacy).run_id == ""
    with pytest.raises(InputError, match="run_id"):
        AssessmentRecord.from_dict(rec.to_dict() | {"run_id": "a\nb"})


def test_history_keeps_the_same_sequence_of_two_runs(tmp_path):
    """Before: a restarted sync node's pass 4 with the same stamps and MAC as the last run's was taken
    for the same record and not stored. Now (run, sequence) tells them apart."""
    a, b = make_record(RUN), make_record("fedcba9876543210")
    with HistoryWriter(tmp_path / "h.sqlite") as w:
        assert w.append(a) and w.append(b) and not w.append(a)
        assert w.records() == [a, b]


def _version_1_database(path, record: AssessmentRecord) -> None:
    """A history database as version 1 wrote it: no key_id, signature or run_id column, the old unique index."""
    with HistoryWriter(path) as w:
        w.append(record)
    to_version_1(path)


def test_a_version_1_history_is_read_as_it_is_and_upgraded_by_the_writer(tmp_path):
    path = tmp_path / "h.sqlite"
    old = dataclasses.replace(make_record(""), f1_hz=None, speed_mps=None)  # what version 1 could store
    _version_1_database(path, old)
    with HistoryReader(path) as r:
        assert r.records() == [old]
    with HistoryWriter(path) as w:  # upgrades in one transaction, keeping the record
        assert w.records() == [old] and w.append(make_record(RUN))
    conn = sqlite3.connect(path)
    assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 4
    conn.close()
    with HistoryReader(path) as r:
        assert [x.run_id for x in r.records()] == ["", RUN]
