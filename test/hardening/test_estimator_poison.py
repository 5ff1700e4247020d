"""A poisoned, latched bridge_monitor/pass must not kill the estimator (real rclpy over DDS).

Before the fix, a vehicle of 0 samples or a NaN/inf sequence made the estimator exit 1 with a traceback,
and because the pass topic is TRANSIENT_LOCAL every restarted estimator received it again and died.
Now each is refused with one ERROR diagnostic, the good pass published after them is assessed with the
offline core's MAC, and a restarted estimator (which gets the whole latched history again) lives too."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64, Float64MultiArray
from support.poison import POISONED
from support.rosproc import start
from support.rosutil import Probe
from support.synth import synthetic_pass

from bridge_monitor.estimation import estimate
from bridge_monitor.msgs import pass_message as pm
from bridge_monitor.ros import demo
from bridge_monitor.ros.diagnostics import ERROR, level_of, values_of
from bridge_monitor.ros.qos import diagnostics_qos, pass_qos, result_qos
from bridge_monitor.sync.passes import shift_stamps

pytestmark = pytest.mark.ros
NS = "poison"
ISSUE_CRASHES = ("vehicle of 0 samples", "sequence NaN", "sequence inf")


@pytest.fixture
def probe():
    p = Probe("poison_probe")
    yield p
    p.close()


def test_poisoned_latched_pass_then_good_pass(probe, tmp_path):
    node = probe.node
    good = shift_stamps(synthetic_pass(vehicles=4), 0, sequence=5)
    expected = estimate(good).mac_mean
    macs, refused = [], []

    def on_diag(msg):
        for st in msg.status:
            if st.name == f"{NS}/estimator: estimate" and level_of(st) == ERROR[0]:
                refused.append(values_of(st)["reason"])

    node.create_subscription(Float64, f"/{NS}/bridge_monitor/mac", lambda m: macs.append(m.data),
                             result_qos(reader=True))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos())
    pub = node.create_publisher(Float64MultiArray, f"/{NS}/bridge_monitor/pass", pass_qos())
    for name in ISSUE_CRASHES:
        pub.publish(POISONED[name])  # latched: delivered to every estimator that starts later
    logs = []
    for run in (1, 2):  # the second start is the restart that used to die again
        logs.append(tmp_path / f"estimator_{run}.log")
        proc = start(demo.node_command("estimator", namespace=NS), logs[-1])
        try:
            refused.clear()
            assert probe.spin_until(lambda: len(refused) >= len(ISSUE_CRASHES), 60, [proc]), logs[-1].read_text()
            if run == 1:
                pub.publish(pm.to_cdr(good))
            n = len(macs)
            assert probe.spin_until(lambda n=n: len(macs) > n, 60, [proc]), logs[-1].read_text()
            assert macs[-1] == expected
            assert proc.poll() is None
        finally:
            codes = demo.stop([proc])
        text = logs[-1].read_text()
        assert codes == [0], text
        assert "Traceback" not in text
        assert sum("bad pass message" in line for line in text.splitlines()) == len(ISSUE_CRASHES), text
    assert any("no samples" in r for r in refused) and any("sequence" in r for r in refused)
