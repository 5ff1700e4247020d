"""The node graph over real DDS: simulator, sync and estimator as subprocesses, a plain rclpy subscriber."""

import pytest
from support.collect import Collect

from bridge_monitor.ros.diagnostics import level_of, values_of

pytestmark = pytest.mark.ros




def test_live_mac_equals_offline_core(probe, graph, offline):
    pd, a = offline("intact")
    c = Collect(probe)
    try:
        procs = [
            graph.start("sync"),
            graph.start("estimator"),
            graph.start("simulator", {"scenario": "intact", "rate_factor": 0.0, "min_subscribers": 1}),
        ]
        assert probe.spin_until(
            lambda: c.mac and c.shapes and c.positions and c.per_mode and c.estimates("estimator: estimate"),
            60,
            procs[:2],
        ), graph.log_text()
        assert abs(c.mac[0] - a.mac_mean) <= 1e-9, (c.mac[0], a.mac_mean)
        assert c.per_mode[0].layout.dim[0].label == "mode"
        assert (
            all(abs(x - y) <= 1e-9 for x, y in zip(c.per_mode[0].data, a.mac, strict=True))
            and len(c.per_mode[0].data) == 3
        )
        shapes = c.shapes[0]
        assert [(d.label, d.size, d.stride) for d in shapes.layout.dim] == [("mode", 3, 9), ("point", 3, 3)]
        flat = [x for row in a.mode_shapes for x in row]
        assert all(abs(x - y) <= 1e-9 for x, y in zip(shapes.data, flat, strict=True))
        assert list(c.positions[0].data) == pytest.approx(a.positions_m, abs=1e-12)
        st = c.estimates("estimator: estimate")[0]
        vals = values_of(st)
        assert level_of(st) == 0 and vals["state"] == "consistent" and vals["sequence"] == "1"
        for key in ("mac_mean", "mac_mode_1", "mac_mode_3", "condition_number_max", "vehicles", "passes"):
            assert key in vals
        assert float(vals["mac_mean"]) == c.mac[0] and vals["vehicles"] == "4"
        # the sync node's per-vehicle report: everything received, nothing lost
        want = str(3 * len(pd.vehicles[3]))
        rx = lambda: any(values_of(s)["received"] == want for s in c.statuses("sync: vehicle_4"))  # noqa: E731
        assert probe.spin_until(rx, 5)
        v4 = values_of(c.statuses("sync: vehicle_4")[-1])
        assert v4["lost"] == "0" and v4["late"] == "0" and v4["duplicate"] == "0"
    finally:
        c.close()


def test_two_namespaces_two_bridges_no_cross_talk(probe, graph, offline):
    """Graph /a: intact bridge at 20 m; graph /b: support_fixed bridge at 25 m, same domain."""
    over_b = ["road.approach_length=25"]
    _, a = offline("intact")
    _, b = offline("support_fixed", over_b)
    ca, cb = Collect(probe, "a"), Collect(probe, "b")
    try:
        procs = [
            graph.start("sync", namespace="a"),
            graph.start("estimator", namespace="a"),
            graph.start("sync", {"bridge_start": 25.0}, namespace="b"),
            graph.start("estimator", namespace="b"),
        ]
        graph.start("simulator", {"scenario": "intact", "rate_factor": 0.0, "min_subscribers": 1}, namespace="a")
        graph.start(
            "simulator",
            {"scenario": "support_fixed", "set": over_b, "rate_factor": 0.0, "min_subscribers": 1},
            namespace="b",
        )
        assert probe.spin_until(lambda: ca.mac and cb.mac, 90, procs), graph.log_text()
        probe.spin_until(lambda: False, 1.0)  # anything extra would show up now
        assert len(ca.mac) == 1 and len(cb.mac) == 1
        assert abs(ca.mac[0] - a.mac_mean) <= 1e-9 and abs(cb.mac[0] - b.mac_mean) <= 1e-9
        assert abs(a.mac_mean - b.mac_mean) > 1e-3  # the two bridges are distinguishable
        sa = ca.estimates("a/estimator: estimate")
        sb = cb.estimates("b/estimator: estimate")
        assert sa and sb and values_of(sa[0])["state"] == "consistent" and values_of(sb[0])["state"] == "deviates"
        assert not ca.estimates("estimator: estimate")  # nothing from an un-namespaced graph
    finally:
        ca.close()
        cb.close()
