"""bridge_monitor/assessment and bridge_monitor/alarm over real DDS, and the history the estimator node keeps.

Live = offline: the record a probe receives equals the offline record of the same pass (simulate +
estimate + build_record), stamp included, and the history database holds the same record. A SIGKILLed
estimator loses at most the pass in flight, leaves a database that passes ``PRAGMA integrity_check``, and a
restarted one completes it without duplicates (the latched passes are re-estimated and recognised).
"""

from __future__ import annotations

import dataclasses
import re
import signal
import sqlite3
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from support.history import stored_records
from support.rosproc import start

from bridge_monitor.history import alarm_series, open_reader
from bridge_monitor.msgs import alarm_message, record_message
from bridge_monitor.records.record import build_record, crossing
from bridge_monitor.ros import demo
from bridge_monitor.ros.qos import result_qos

pytestmark = pytest.mark.ros


def _subscribe(probe, records, alarms):
    return [probe.create_subscription(JointState, "/bridge_monitor/assessment",
                                      lambda raw: records.append(record_message.from_cdr(raw)), result_qos(reader=True),
                                      raw=True),
            probe.create_subscription(DiagnosticArray, "/bridge_monitor/alarm",
                                      lambda raw: alarms.append(alarm_message.from_cdr(raw)), result_qos(reader=True),
                                      raw=True)]




@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_live_record_equals_offline_and_is_stored(probe, graph, offline, tmp_path, backend, request):
    db = str(tmp_path / "history.sqlite") if backend == "sqlite" else request.getfixturevalue("pg_url")
    records, alarms = [], []
    subs = _subscribe(probe, records, alarms)
    try:
        procs = [graph.start("sync"), graph.start("estimator", {"history": db, "bridge_id": "b20"}),
                 graph.start("simulator", {"scenario": "support_fixed", "passes": 3, "rate_factor": 0.0,
                                           "min_subscribers": 1})]
        assert probe.spin_until(lambda: len(records) == 3 and len(stored_records(db)) == 3, 90, procs[:2]), \
            graph.log_text()
        probe.spin_until(lambda: len(alarms) >= 2, 5)
    finally:
        for s in subs:
            probe.destroy_subscription(s)
    pd, a = offline("support_fixed")
    run = records[0].run_id  # the sync node's run (random at its start): the same for its three passes
    assert re.fullmatch(r"[0-9a-f]{16}", run) and {r.run_id for r in records} == {run}, records
    want = build_record(a, crossing(dataclasses.replace(pd, sequence=1, run_id=run), "b20"))
    assert records[0] == want  # every field, the exit stamp and the entry time included
    assert stored_records(db) == records
    # passes 2 and 3 are the same simulated pass later in the stream: same result, shifted stamps
    shift = records[1].exit_ns - want.exit_ns
    assert shift > 0 and records[1] == dataclasses.replace(want, sequence=2, entry_ns=want.entry_ns + shift,
                                                           exit_ns=want.exit_ns + shift)
    # alarm (sines: the t-test fallback): undetermined after one pass, deviates after two equal low MACs, then
    # no change on pass 3, so two messages and two logged changes
    assert [m["b20"]["state"] for m in alarms] == ["undetermined", "deviates"], alarms
    assert alarms[-1]["b20"]["sequence"] == "2" and alarms[-1]["b20"]["changed"] == "true"
    with open_reader(db) as h:
        assert [(x["state"], x["previous"], x["sequence"]) for x in h.alarms()] == [
            ("undetermined", None, 1), ("deviates", "undetermined", 2)]
        # the office's alarm, recomputed from the stored records alone, says what the node published
        assert alarm_series(h.records(), h.references())[0] == ["undetermined", "deviates", "deviates"]
    # over DDS and in the database the record carries the pass's f1 and the convoy's speed (10 m/s driven)
    assert records[0].f1_hz == a.frequencies_hz[0] and records[0].speed_mps == pytest.approx(10.0, rel=0.01)
    assert graph.log_text().count("-> deviates") == 1


def test_sigkilled_estimator_loses_at_most_the_pass_in_flight(probe, graph, tmp_path):
    db = tmp_path / "history.sqlite"
    records, alarms = [], []
    subs = _subscribe(probe, records, alarms)
    est = start(demo.node_command("estimator", {"history": str(db)}), tmp_path / "estimator_1.log")
    try:
        procs = [graph.start("sync"),
                 graph.start("simulator", {"scenario": "intact,support_fixed,stiffness_loss", "passes": 3,
                                           "rate_factor": 4.0, "min_subscribers": 1})]
        assert probe.spin_until(lambda: records, 90, [procs[0], est]), graph.log_text()
        est.send_signal(signal.SIGKILL)  # right after its first record was published: the commit is in flight
        assert est.wait(10) == -signal.SIGKILL
        received = list(records)
        stored = stored_records(db)
        assert stored == received[: len(stored)] and len(stored) >= len(received) - 1
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        conn.close()
        # let the simulator finish, then restart: the latched passes are re-estimated, each stored once
        assert probe.spin_until(lambda: procs[1].poll() is not None, 120), graph.log_text()
        log = tmp_path / "estimator_2.log"
        again = start(demo.node_command("estimator", {"history": str(db)}), log)
        try:
            assert probe.spin_until(lambda: len(stored_records(db)) == 3, 60, [again]), log.read_text()
            time.sleep(1.0)  # every latched pass has been seen by now; none may be stored twice
            final = stored_records(db)
            assert [r.sequence for r in final] == [1, 2, 3]
            assert final[: len(stored)] == stored
        finally:
            assert demo.stop([again]) == [0]
    finally:
        if est.poll() is None:
            est.kill()
        for s in subs:
            probe.destroy_subscription(s)
