"""Signed assessment records over real DDS (docs/security.md).

An estimator with ``signing_key`` publishes records signed with that key: the signature equals the one the
offline core's record gets with the same key (live = offline), a verifier with the key accepts them, and
``watch`` and the dashboard show "signed (key id)". Records a foreign rclpy publisher puts on
``bridge_monitor/assessment`` (a genuine record with its MAC changed, an unsigned one, one signed with another
key) show as FORGED / unsigned in ``watch`` and the dashboard, never in the trend, and never in the history.
A key file that others may read, a missing one or a FIFO stops the estimator with one line and exit code 2.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import subprocess
import sys
import urllib.request

import pytest
from sensor_msgs.msg import JointState
from support.dashboard import start_dashboard
from support.history import stored_records
from support.rosproc import start

from bridge_monitor.msgs import record_message
from bridge_monitor.records import signing
from bridge_monitor.records.record import build_record, crossing
from bridge_monitor.ros import demo
from bridge_monitor.ros.qos import result_qos

pytestmark = pytest.mark.ros
SECRET = b"signed-records-test-key-0123456789"
OTHER = b"a-peer-with-its-own-key-9876543210"


def _key_file(path, secret=SECRET, mode=0o600):
    path.write_bytes(secret)
    os.chmod(path, mode)
    return path


@contextlib.contextmanager
def _watching(key):
    """``bridge-monitor watch --json --verify-key KEY`` running (killed at the end if still running)."""
    cmd = [sys.executable, "-m", "bridge_monitor.cli", "watch", "--json", "--timeout", "60", "--verify-key", str(key)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield p
    finally:
        if p.poll() is None:
            p.kill()


def _watch_records(p: subprocess.Popen) -> list[dict]:
    p.send_signal(2)  # SIGINT: watch exits 0 and has flushed every line
    out, err = p.communicate(timeout=30)
    assert p.returncode == 0 and "Traceback" not in err, err
    return [r for r in map(json.loads, out.splitlines()) if r["kind"] == "record"]


def _snapshot(url: str) -> dict:
    with urllib.request.urlopen(url + "api/snapshot", timeout=10) as r:
        return json.loads(r.read())


def test_estimator_signs_and_verifiers_accept(probe, graph, offline, tmp_path):
    key_path, db = _key_file(tmp_path / "key"), tmp_path / "history.sqlite"
    key = signing.load_key(key_path)
    records = []
    sub = probe.create_subscription(JointState, "/bridge_monitor/assessment",
                                    lambda raw: records.append(record_message.from_cdr(raw)),
                                        result_qos(reader=True), raw=True)
    url = start_dashboard(graph, {"verify_keys": [str(key_path)]})
    try:
        with _watching(key_path) as watch:
            procs = [graph.start("sync", {"signing_key": str(key_path)}),  # the estimator takes only signed passes
                     graph.start("estimator", {"history": str(db), "signing_key": str(key_path)})]
            assert probe.spin_until(lambda: procs[1] and "records signed with key" in graph.log_text(), 30, procs)
            procs.append(graph.start("simulator", {"scenario": "intact", "passes": 1, "rate_factor": 0.0,
                                                   "min_subscribers": 1}))
            assert probe.spin_until(lambda: records and stored_records(db), 90, procs[:2]), graph.log_text()
            probe.spin_until(lambda: False, 1.0)  # the dashboard and watch have it by now
            seen = _watch_records(watch)
            snap = _snapshot(url)
    finally:
        probe.destroy_subscription(sub)
    pd, a = offline("intact")
    run = records[0].run_id  # the sync node's run, random per start
    assert len(run) == 16
    want = signing.sign(build_record(a, crossing(dataclasses.replace(pd, sequence=1, run_id=run))), key)
    assert records == [want]  # live = offline, signature (over the run id too) included
    assert signing.Keyring([key]).verify(records[0]).text == f"signed ({key.key_id})"
    assert stored_records(db) == [want]
    assert [(r["sequence"], r["verification"]["status"]) for r in seen] == [(1, "signed")], seen
    (bridge,) = snap["bridges"]
    assert bridge["latest"]["signature"] == f"signed ({key.key_id})" and bridge["trend"]["valid_passes"] == 1
    assert bridge["not_genuine"] == 0


def test_foreign_records_show_as_forged_and_never_enter_the_history(probe, graph, offline, tmp_path):
    key_path, db = _key_file(tmp_path / "key"), tmp_path / "history.sqlite"
    key, other = signing.load_key(key_path), signing.Key.from_secret(OTHER)
    pd, a = offline("intact")
    genuine = signing.sign(build_record(a, crossing(pd, "b9")), key)
    forged = [dataclasses.replace(genuine, mac_mean=0.41, state="deviates", sequence=11),  # MAC changed after signing
              dataclasses.replace(genuine, key_id=None, signature=None, sequence=12),  # unsigned
              signing.sign(dataclasses.replace(genuine, sequence=13, key_id=None, signature=None), other)]
    url = start_dashboard(graph, {"verify_keys": [str(key_path)], "history": str(db)})
    est = graph.start("estimator", {"history": str(db), "signing_key": str(key_path), "bridge_id": "b9"})
    pub = probe.create_publisher(JointState, "/bridge_monitor/assessment", result_qos())
    try:
        with _watching(key_path) as watch:
            assert probe.spin_until(lambda: pub.get_subscription_count() >= 2, 30, [est]), graph.log_text()
            probe.spin_until(lambda: False, 2.0)  # watch's subscription is matched too
            for r in forged:
                pub.publish(record_message.to_cdr(r))
                probe.spin_until(lambda: False, 0.5)
            seen = _watch_records(watch)
            snap = _snapshot(url)
    finally:
        probe.destroy_publisher(pub)
    assert [(r["sequence"], r["verification"]["status"]) for r in seen] == [
        (11, "forged"), (12, "unsigned"), (13, "unknown_key")], seen
    (bridge,) = snap["bridges"]
    assert bridge["not_genuine"] == 3 and bridge["trend"]["valid_passes"] == 0 and bridge["latest"] is None
    reasons = [r["reason"] for r in bridge["refused"]]
    assert reasons[0].startswith(f"FORGED (signature does not match key {key.key_id}): claims deviates, MAC 0.410000")
    assert reasons[1].startswith("unsigned: claims") and reasons[2].startswith(f"FORGED (unknown key {other.key_id})")
    assert stored_records(db) == []  # the estimator keeps only its own records; nothing arrived through the topic
    assert est.poll() is None


@pytest.mark.parametrize("make, reason", [
    (lambda p: _key_file(p, mode=0o644), "readable or writable by group or others (mode 0644); chmod 600 it"),
    (lambda p: p, "no such file"),
    (lambda p: os.mkfifo(p, 0o600) or p, "not a regular file"),
])
def test_bad_key_file_stops_the_estimator_with_one_line(tmp_path, make, reason):
    path = make(tmp_path / "key")
    r = subprocess.run(demo.node_command("estimator", {"signing_key": str(path)}), capture_output=True, text=True,
                       timeout=60)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0] == f"estimator: error: parameter signing_key: cannot read signing key {path}: {reason}"


def _recorder(out, log):
    return start(demo.node_command("recorder", {"bag": out, "scenario": "intact"}), log)


def _assess(bag, *args) -> tuple[int, dict, str]:
    r = subprocess.run([sys.executable, "-m", "bridge_monitor.cli", "assess", str(bag), "--json", *map(str, args)],
                       capture_output=True, text=True, timeout=300)
    return r.returncode, json.loads(r.stdout) if r.stdout.strip() else {}, r.stderr


def test_recorded_bag_carries_signed_records_that_assess_verifies(probe, graph, tmp_path):
    key_path = _key_file(tmp_path / "key")
    key = signing.load_key(key_path)
    records = []
    sub = probe.create_subscription(JointState, "/bridge_monitor/assessment",
                                    lambda raw: records.append(record_message.from_cdr(raw)),
                                        result_qos(reader=True), raw=True)
    out = tmp_path / "bag"
    rec = _recorder(out, tmp_path / "recorder.log")
    graph.procs.append(rec)
    graph.logs.append(tmp_path / "recorder.log")
    try:
        signed = {"signing_key": str(key_path)}
        procs = [graph.start("sync", signed), graph.start("estimator", signed), rec]
        procs.append(graph.start("simulator", {"scenario": "intact", "passes": 1, "rate_factor": 2.0,
                                               "min_subscribers": 2}))
        assert probe.spin_until(lambda: records, 120, procs[:3]), graph.log_text()
        probe.spin_until(lambda: False, 1.0)  # the recorder has the record too
        assert demo.stop([rec], timeout=20) == [0], graph.log_text()
    finally:
        probe.destroy_subscription(sub)
    from bridge_monitor.assessing.recorded import Recorded

    found = Recorded()
    found.add_bag(out)
    assert [r for rs in found.records.values() for r in rs] == records  # the bytes as published
    code, entry, err = _assess(out, "--verify-key", key_path)
    assert code == 0, err
    assert entry["recorded"]["status"] == "equal" and entry["recorded"]["verification"]["status"] == "signed"
    assert entry["mac_mean"] == records[0].mac_mean  # offline recomputation = live
    other = _key_file(tmp_path / "other", OTHER)
    code, entry, _ = _assess(out, "--verify-key", other)
    assert code == 2 and entry["recorded"]["status"] == "not genuine"
    assert entry["recorded"]["verification"]["text"] == f"FORGED (unknown key {key.key_id})"
    r = subprocess.run([sys.executable, "-m", "bridge_monitor.cli", "assess", str(out)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0 and f"recorded record signed ({key.key_id}), not verified: no key, equal to the " \
                                  "recomputed one" in r.stdout, r.stdout + r.stderr


def test_a_forged_alarm_does_not_flip_the_dashboard_badge(probe, graph, tmp_path):
    """A peer publishes an unsigned ``deviates`` alarm on ``bridge_monitor/alarm``: a dashboard with
    ``verify_keys`` lists it as refused and shows no alarm; the same state signed with the key is shown."""
    from diagnostic_msgs.msg import DiagnosticArray

    from bridge_monitor.history.alarm import AlarmChange
    from bridge_monitor.msgs import alarm_message

    key_path = _key_file(tmp_path / "key")
    key = signing.load_key(key_path)
    url = start_dashboard(graph, {"verify_keys": [str(key_path)]})
    change = AlarmChange("b9", "deviates", "consistent", 4, 4_000_000_000, {"test": "mean", "n": 4})
    pub = probe.create_publisher(DiagnosticArray, "/bridge_monitor/alarm", result_qos())
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 30), graph.log_text()
        pub.publish(alarm_message.to_cdr({"b9": change}, change))  # unsigned: any peer can do this
        assert probe.spin_until(lambda: _snapshot(url)["bridges"], 20), graph.log_text()
        (bridge,) = _snapshot(url)["bridges"]
        assert bridge["alarm"] is None and bridge["refused"][-1]["reason"] == "alarm unsigned: claims deviates"
        pub.publish(alarm_message.to_cdr({"b9": change}, change, key))
        assert probe.spin_until(lambda: (_snapshot(url)["bridges"][0]["alarm"] or {}).get("state") == "deviates",
                          20), graph.log_text()
    finally:
        probe.destroy_publisher(pub)


def test_a_foreign_pass_is_never_assessed_where_signing_is_on(probe, graph, offline, tmp_path):
    """Any peer can publish on ``bridge_monitor/pass``: an estimator with ``signing_key`` refuses a pass that is
    unsigned or signed by another key (an ERROR, no record, nothing it would sign as genuine) and assesses one
    its sync node signed with the same key."""
    from std_msgs.msg import Float64MultiArray

    from bridge_monitor.msgs import pass_message
    from bridge_monitor.ros.qos import pass_qos

    key_path = _key_file(tmp_path / "key")
    key, other = signing.load_key(key_path), signing.Key.from_secret(OTHER)
    pd, _ = offline("intact")
    records = []
    sub = probe.create_subscription(JointState, "/bridge_monitor/assessment",
                                    lambda raw: records.append(record_message.from_cdr(raw)),
                                        result_qos(reader=True), raw=True)
    pub = probe.create_publisher(Float64MultiArray, "/bridge_monitor/pass", pass_qos())
    est = graph.start("estimator", {"signing_key": str(key_path)})
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 30, [est]), graph.log_text()
        pub.publish(pass_message.to_cdr(dataclasses.replace(pd, sequence=21)))
        pub.publish(pass_message.to_cdr(dataclasses.replace(pd, sequence=22), other))
        assert probe.spin_until(lambda: graph.log_text().count("not from a sync node") >= 2, 30, [est]), (
            graph.log_text())
        pub.publish(pass_message.to_cdr(dataclasses.replace(pd, sequence=23), key))
        assert probe.spin_until(lambda: records, 30, [est]), graph.log_text()
    finally:
        probe.destroy_publisher(pub)
        probe.destroy_subscription(sub)
    assert [r.sequence for r in records] == [23]
    log = graph.log_text()
    assert "bad pass message: pass message: unsigned: not from a sync node" in log
    assert f"FORGED (unknown key {other.key_id})" in log
