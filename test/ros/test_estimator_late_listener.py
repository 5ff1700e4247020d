"""A /diagnostics listener that matches the estimator after it assessed the latched passes still sees every
pass's status (real rclpy over DDS).

The cause of the restarted-estimator race (``test_killed_nodes.py[estimator]`` once saw sequences {1, 3, 4, 5,
6}): a restarted estimator gets the latched passes as soon as the sync node's publisher matches it, assesses
them and publishes their statuses on /diagnostics, which is VOLATILE; a listener in another process whose
subscription matched the new estimator later lost them, and the estimator repeated only its last status.
Here the listener subscribes deterministically after all three passes were assessed: before the fix it saw
only pass 3's status."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64, Float64MultiArray
from support.rosproc import start
from support.synth import synthetic_pass

from bridge_monitor.msgs import pass_message as pm
from bridge_monitor.ros import demo
from bridge_monitor.ros.diagnostics import values_of
from bridge_monitor.ros.qos import diagnostics_qos, pass_qos, result_qos
from bridge_monitor.sync.passes import shift_stamps

pytestmark = pytest.mark.ros
NS = "late"


def test_a_late_listener_sees_the_status_of_every_latched_pass(probe, tmp_path):
    node = probe
    pub = node.create_publisher(Float64MultiArray, f"/{NS}/bridge_monitor/pass", pass_qos())
    for seq in (1, 2, 3):  # latched, as the sync node's passes published while the estimator was down
        pub.publish(pm.to_cdr(shift_stamps(synthetic_pass(vehicles=4, seed=seq), seq * 10**10, sequence=seq)))
    macs: list[float] = []
    node.create_subscription(Float64, f"/{NS}/bridge_monitor/mac", lambda m: macs.append(m.data),
                             result_qos(reader=True))
    log = tmp_path / "estimator.log"
    proc = start(demo.node_command("estimator", namespace=NS), log)
    try:
        assert probe.spin_until(lambda: len(macs) >= 3, 60, [proc]), log.read_text()
        seen: set[int] = set()

        def on_diag(msg):
            seen.update(int(values_of(st)["sequence"]) for st in msg.status
                        if st.name == f"{NS}/estimator: estimate" and "sequence" in values_of(st))

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos())  # after all three
        probe.spin_until(lambda: seen == {1, 2, 3}, 10, [proc])
        assert seen == {1, 2, 3}, seen
    finally:
        codes = demo.stop([proc])
    assert codes == [0], log.read_text()
