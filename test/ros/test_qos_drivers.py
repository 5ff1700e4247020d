"""Sensor QoS as real drivers offer it, over real DDS: IMU and laser drivers publish best effort (sensor-data
QoS), which a reliable subscription never receives from. The sync node's default ``qos:=auto`` matches them;
an explicit ``qos:=reliable`` names the incompatible publishers in /diagnostics instead of reporting
``received 0`` in silence."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64

from bridge_monitor.ros.diagnostics import ERROR, level_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos

pytestmark = pytest.mark.ros


# Best effort is lossy by design: one fresh-clone CI run (of three with this test) lost one laser sample while the
# other xdist worker's live tests loaded the cores, and the sync node dropped the pass naming it ("1 laser
# sample(s) lost between ..."), never a wrong MAC. Rerun (pytest -ra lists it); a consistent failure fails.
@pytest.mark.flaky(reruns=2)
def test_best_effort_drivers_reach_the_default_sync_node(probe, graph, offline):
    """The simulator publishing best effort, the sync node at its defaults: the pass arrives and its MAC is the
    offline core's (a lost sample would drop the pass, so equality also says none was lost at real time)."""
    _, expected = offline("intact")
    macs = []
    sub = probe.create_subscription(Float64, "/bridge_monitor/mac", lambda x: macs.append(x.data),
                                    result_qos(reader=True))
    try:
        procs = [graph.start("sync"), graph.start("estimator"),
                 graph.start("simulator", {"scenario": "intact", "qos": "sensor_data", "rate_factor": 1.0,
                                           "min_subscribers": 1})]
        assert probe.spin_until(lambda: macs, 90, procs[:2]), graph.log_text()  # the simulator ends after its pass
        assert macs == [expected.mac_mean]
        assert "subscribed best effort" in graph.log_text()
    finally:
        probe.destroy_subscription(sub)


def test_an_incompatible_publisher_is_named_in_diagnostics(probe, graph):
    errors = []

    def on_diag(msg):
        errors.extend(st.message for st in msg.status
                      if st.name == "sync: vehicle_1" and level_of(st) == ERROR[0])

    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos())
    try:
        procs = [graph.start("sync", {"qos": "reliable", "diagnostics_period": 0.2}),
                 graph.start("simulator", {"scenario": "intact", "qos": "sensor_data", "rate_factor": 1.0,
                                           "min_subscribers": 0})]
        assert probe.spin_until(lambda: errors, 60, procs[:1]), graph.log_text()  # the simulator may end first
        assert "incompatible QoS (RELIABILITY)" in errors[0] and "qos:=auto" in errors[0], errors[0]
    finally:
        probe.destroy_subscription(sub)
