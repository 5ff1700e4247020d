"""The sync node with a route file, over real DDS: two bridges on one route give two passes per convoy run,
each with its bridge id, bit for bit the offline RouteAssembler's; the estimator assesses them."""

import numpy as np
import pytest
import yaml
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState, Range
from std_msgs.msg import Float64, Float64MultiArray
from support.rosutil import publish_paced, sync_follower
from support.synth import synthetic_pass

from bridge_monitor.estimation import estimate
from bridge_monitor.msgs import pass_message as pm
from bridge_monitor.msgs import sensors as m
from bridge_monitor.ros import sync_node
from bridge_monitor.ros.qos import pass_qos, result_qos, sensor_qos
from bridge_monitor.route import parse_route
from bridge_monitor.sync.passes import shift_stamps
from bridge_monitor.sync.route_passes import RouteAssembler

pytestmark = pytest.mark.ros
_TYPES = {"imu": Imu, "laser": Range, "odom": Odometry}
ROUTE = {"name": "two_bridges", "bridges": [
    {"id": "west", "start": 10.0, "length": 15.0, "modes": 3},
    {"id": "river", "start": 40.0, "length": 30.0, "modes": 3}]}


def _same(a, b) -> bool:
    head = ("bridge_id", "sequence", "bridge_start", "bridge_length")
    return [getattr(a, k) for k in head] == [getattr(b, k) for k in head] and all(
        np.array_equal(getattr(x, f), getattr(y, f), equal_nan=True)
        for x, y in zip(a.vehicles, b.vehicles, strict=True)
        for f in ("stamps", "specific_force", "laser_range", "distance", "speed"))


def test_two_bridges_give_two_passes_per_run_with_their_ids(probe, graph, tmp_path):
    route_file = tmp_path / "route.yaml"
    route_file.write_text(yaml.safe_dump(ROUTE))
    p = synthetic_pass(bridge_start=40.0, seed=5)
    streams = [list(m.sensor_stream(q, clock=False)) for q in (p, shift_stamps(p, 20 * 10**9))]  # two convoy runs
    asm = RouteAssembler(4, parse_route(ROUTE, "test"))
    expected = [o.pass_data for s in streams for o in asm.feed(s)]
    assert [(x.bridge_id, x.sequence) for x in expected] == [("west", 1), ("river", 1), ("west", 2), ("river", 2)]
    assessed = [estimate(x) for x in expected]
    got, macs = [], []
    subs = [probe.create_subscription(Float64MultiArray, "/bridge_monitor/pass", lambda raw: got.append(
                pm.from_cdr(raw)), pass_qos(), raw=True),
            probe.create_subscription(Float64, "/bridge_monitor/mac", lambda x: macs.append(x.data),
                                      result_qos(reader=True))]
    pubs = {t: probe.create_publisher(_TYPES[k], "/" + t, sensor_qos("reliable"))
            for i in range(1, 5) for k, t in m.vehicle_topics(i).items()}
    follower = sync_follower(probe, pubs)
    try:
        procs = [graph.start("sync", {"route": str(route_file)}), graph.start("estimator")]
        assert probe.spin_until(lambda: all(x.get_subscription_count() for x in pubs.values()), 30, procs)
        for s in streams:  # the runs 3 s of wall time apart, as convoys are: lagging topics catch up
            probe.spin_until(lambda: False, 3.0)
            publish_paced(probe, pubs, s, 2.0, follower=follower)  # up to 2 x real time
        valid = [a.mac_mean for a in assessed if a.valid]
        assert probe.spin_until(lambda: len(got) >= 4 and len(macs) >= len(valid), 30, procs), graph.log_text()
        assert [(x.bridge_id, x.sequence) for x in got] == [("west", 1), ("river", 1), ("west", 2), ("river", 2)]
        assert all(_same(a, b) for a, b in zip(got, expected, strict=True))  # live = offline
        assert macs == valid and valid
        assert "bridge river pass 2: complete, published" in graph.log_text()
        assert "route 'two_bridges': west [10.0, 25.0] m, river [40.0, 70.0] m" in graph.log_text()
    finally:
        for x in subs:
            probe.destroy_subscription(x)
        for x in pubs.values():
            probe.destroy_publisher(x)
        follower.close()


SIM_ROUTE = {"name": "a_and_b", "bridges": [{"id": "A", "start": 20.0, "length": 30.0, "modes": 3},
                                            {"id": "B", "start": 80.0, "length": 30.0, "modes": 3}]}
SEIZED_B = ["road.bridges=[{id: B, start: 80, length: 30, damage: [{type: support_rotation_fixed, support: left}]}]"]


def test_simulated_road_with_two_bridges_gives_two_passes_per_run(probe, graph, tmp_path):
    """The simulator with ``road.bridges`` (B's left support seized), the sync node and the estimator with
    the matching route, B's baseline the shapes of its seized state (saved offline): each convoy run gives
    a pass of A, then of B, with their ids; A against the sines shows nothing, B against its own seized
    shapes is consistent; the estimator's MACs and records are the offline core's, bit for bit."""
    from bridge_monitor.estimation import load_baseline, save_baseline
    from bridge_monitor.msgs import record_message
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    res = simulate(load_scenario("intact", SEIZED_B))
    out = RouteAssembler(4, parse_route(SIM_ROUTE, "test")).feed(m.sensor_stream(res.pass_data, clock=False))
    assert [o.bridge_id for o in out] == ["A", "B"]
    seized = estimate(out[1].pass_data)
    assert seized.mac_mean < estimate(out[0].pass_data).mac_mean - 0.01  # against the sines B deviates
    save_baseline(seized, tmp_path / "B.json")
    tree = {**SIM_ROUTE, "bridges": [SIM_ROUTE["bridges"][0], {**SIM_ROUTE["bridges"][1], "baseline": "B.json"}]}
    route_file = tmp_path / "route.yaml"
    route_file.write_text(yaml.safe_dump(tree))
    b_base = load_baseline(tmp_path / "B.json")
    expected = [estimate(out[0].pass_data).mac_mean, estimate(out[1].pass_data, baseline=b_base).mac_mean]
    assert expected[1] > 0.9999  # its own shapes
    got, macs, records = [], [], []
    subs = [probe.create_subscription(Float64MultiArray, "/bridge_monitor/pass", lambda raw: got.append(
                pm.from_cdr(raw)), pass_qos(), raw=True),
            probe.create_subscription(Float64, "/bridge_monitor/mac", lambda x: macs.append(x.data),
                                      result_qos(reader=True)),
            probe.create_subscription(JointState, "/" + record_message.TOPIC, lambda raw: records.append(
                record_message.from_cdr(raw)), result_qos(reader=True), raw=True)]
    try:
        procs = [graph.start("sync", {"route": str(route_file)}), graph.start("estimator", {"route": str(route_file)})]
        graph.start("simulator", {"scenario": "intact", "set": SEIZED_B, "passes": 2, "rate_factor": 1.0,
                                  "pause_between_passes": 2.0, "min_subscribers": 1})  # exits when done
        assert probe.spin_until(lambda: len(got) >= 4 and len(records) >= 4 and len(macs) >= 4, 150, procs), \
            graph.tail()
        assert [(x.bridge_id, x.sequence) for x in got] == [("A", 1), ("B", 1), ("A", 2), ("B", 2)]
        assert macs == expected * 2
        assert [(r.bridge_id, r.state, r.baseline_id) for r in records] == [
            ("A", "consistent", None), ("B", "consistent", b_base.id)] * 2
        assert "bridge B baseline " + str(tmp_path / "B.json") in graph.log_text()
    finally:
        for x in subs:
            probe.destroy_subscription(x)


@pytest.mark.parametrize(("params", "needle"), [
    ({"route": "/nonexistent/route.yaml"}, "cannot read"),
    ({"route": "R", "bridge_start": 5.0}, "give either route or bridge_start/bridge_length"),
    ({"route": "R", "odom_frame": "map"}, "differs from the route's frame 'route'"),
])
def test_bad_route_parameters_exit_2_with_one_line(tmp_path, params, needle):
    import subprocess
    import sys

    route_file = tmp_path / "route.yaml"
    route_file.write_text(yaml.safe_dump(ROUTE))
    cmd = [sys.executable, "-m", "bridge_monitor.ros.sync_node", "--ros-args"]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={route_file if v == 'R' else v}"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert res.returncode == 2 and lines[-1].startswith("sync: error: ") and needle in lines[-1], res.stderr


def test_route_parameter_is_declared_read_only():
    spec = next(s for s in sync_node.SPECS if s.name == "route")
    assert spec.default == "" and spec.read_only
