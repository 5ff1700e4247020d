"""The estimator or the sync node SIGKILLed mid-pass (a crash) and started again: the next passes are
assessed with the offline core's MAC. A restarted estimator also gets the passes the sync node
published while it was dead (bridge_monitor/pass is TRANSIENT_LOCAL, depth 10), so none is lost.
A restarted sync node joins the stream mid-crossing: that crossing is skipped, the next ones are
assembled; its pass sequence starts again at 1 (docs/reliability.md)."""

import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from support.rosproc import start

from bridge_monitor.ros import demo
from bridge_monitor.ros.diagnostics import values_of
from bridge_monitor.ros.qos import diagnostics_qos

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PASSES = 6


class Estimates:
    """The estimator's ``estimate`` statuses on /diagnostics, each with its arrival time."""

    def __init__(self, node):
        self.items = []
        self.sub = node.create_subscription(DiagnosticArray, "/diagnostics", self._on, diagnostics_qos())

    def _on(self, msg):
        now = time.monotonic()
        for st in msg.status:
            vals = values_of(st)
            if st.name == "estimator: estimate" and "sequence" in vals:  # not the start-up status
                self.items.append((now, vals))

    def after(self, t: float) -> list[dict]:
        return [v for at, v in self.items if at > t]


# One fresh-clone CI run lost pass 2 here: the restarted estimator assessed the latched passes 1 and 2 before this
# probe's /diagnostics subscription had matched it, and repeated only its last status (fixed: it repeats the last
# passes' statuses; test_estimator_late_listener.py reproduces the race deterministically).
@pytest.mark.parametrize("victim", ["estimator", "sync"])
def test_killed_node_restarted_assesses_the_next_passes(probe, tmp_path, offline, victim):
    est = Estimates(probe)
    procs = {n: start(demo.node_command(n), tmp_path / f"{n}.log") for n in ("sync", "estimator")}
    params = {"scenario": "intact", "passes": PASSES, "rate_factor": 2.0, "pause_between_passes": 0.0,
              "min_subscribers": 1}  # fmt: skip
    procs["simulator"] = start(demo.node_command("simulator", params), tmp_path / "simulator.log")
    want = offline("intact")[1].mac_mean
    try:
        assert probe.spin_until(lambda: est.items, 90, list(procs.values())), "no first estimate"
        probe.spin_until(lambda: False, 1.2)  # into the second pass
        procs[victim].send_signal(signal.SIGKILL)
        assert procs[victim].wait(10) == -signal.SIGKILL
        restarted = time.monotonic()
        procs[victim] = start(demo.node_command(victim), tmp_path / f"{victim}_2.log")
        done = lambda: procs["simulator"].poll() is not None and len(est.after(restarted)) >= 2  # noqa: E731
        assert probe.spin_until(done, 120), est.items
        probe.spin_until(lambda: False, 3.0)  # the last pass
    finally:
        codes = demo.stop(list(procs.values()))
    later = est.after(restarted)
    assert len(later) >= 2 and all(v["state"] == "consistent" for v in later), later
    assert all(float(v["mac_mean"]) == pytest.approx(want, abs=1e-9) for v in later)
    if victim == "estimator":  # none lost: the latched passes are assessed by the new estimator
        assert {int(v["sequence"]) for _, v in est.items} == set(range(1, PASSES + 1)), est.items
    assert codes == [0, 0, 0], codes
    probe.destroy_subscription(est.sub)
