"""The vehicle kit: launch/vehicle.launch.py and launch/office.launch.py, config/van_example.yaml.

``ros2 launch`` is not available here (launch and launch_ros are not on PyPI, docs/setup.md), so the launch
files are parsed and their nodes started as the launch would start them: the same executables with the same
parameter files in the same order. The vehicle graph is then fed a bag of van drivers' topics (bag_replay):
it assesses both bridges of the route with the robust method and records the drivers' topics."""

import ast
import signal
import time
from pathlib import Path

import pytest
import yaml
from support import foreign
from support.rosproc import start

from bridge_monitor.ros import dashboard_node, demo, estimator_node, recorder_node, sync_node

ROOT = Path(__file__).resolve().parents[2]
SPECS = {"sync": sync_node.SPECS, "estimator": estimator_node.SPECS, "recorder": recorder_node.SPECS,
         "dashboard": dashboard_node.SPECS}
RCLPY_DECLARED = {"use_sim_time"}
ROUTE = f"name: mill_road\nframe: {foreign.ROUTE_FRAME}\nbridges:\n" + "".join(
    f"  - {{id: {i}, start: {s}, length: 30.0, modes: 3}}\n" for i, s in (("A", 20.0), ("B", 80.0)))


def _nodes(launch: str) -> dict:
    """executable -> its Node call's keywords (AST), from a launch file."""
    tree = ast.parse((ROOT / "launch" / launch).read_text())
    calls = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", None) == "Node"]
    return {ast.literal_eval(k["executable"]): k for k in ({kw.arg: kw.value for kw in c.keywords} for c in calls)}


def _param_sources(kw) -> list:
    """A Node's parameters: names of variables (files) and the keys of literal dicts, in order."""
    out = []
    for item in kw["parameters"].elts:
        out.append(item.id if isinstance(item, ast.Name) else [ast.literal_eval(k) for k in item.keys])
    return out


def test_vehicle_launch_runs_sync_estimator_recorder_and_no_simulator():
    nodes = _nodes("vehicle.launch.py")
    setup = (ROOT / "setup.py").read_text()
    assert set(nodes) == {"sync", "estimator", "recorder"}
    for exe, kw in nodes.items():
        assert ast.literal_eval(kw["package"]) == "bridge_monitor"
        assert f'"{exe} = bridge_monitor.ros.{exe}_node:main"' in setup
    # estimation.yaml first, then the vehicle's file: its method wins for both nodes that estimate and cut
    assert _param_sources(nodes["sync"]) == _param_sources(nodes["estimator"]) == ["estimation", "params"]
    assert _param_sources(nodes["recorder"]) == ["params", ["bag"]]


def test_office_launch_runs_the_dashboard_with_declared_parameters():
    nodes = _nodes("office.launch.py")
    assert set(nodes) == {"dashboard"}
    (keys,) = _param_sources(nodes["dashboard"])
    assert set(keys) <= {s.name for s in dashboard_node.SPECS} | RCLPY_DECLARED


def test_van_example_names_only_declared_parameters_and_follows_the_method_rule():
    doc = yaml.safe_load((ROOT / "config" / "van_example.yaml").read_text())
    assert set(doc) == {"/**/sync", "/**/estimator", "/**/recorder"}
    from bridge_monitor.ros import estimation_params

    for section, params in doc.items():
        exe = section.removeprefix("/**/")
        declared = {s.name for s in SPECS[exe]} | RCLPY_DECLARED
        if exe == "estimator":
            declared |= set(estimation_params.names())
        values = params["ros__parameters"]
        assert set(values) <= declared, (exe, set(values) - declared)
        assert values["use_sim_time"] is False
    sync, est, rec = (doc[f"/**/{n}"]["ros__parameters"] for n in ("sync", "estimator", "recorder"))
    assert sync["method"] == est["method"] == "robust"  # README "Which method": real sensors
    assert all(sync[f"{k}_topic"] == rec[f"{k}_topic"] for k in ("imu", "laser", "odom"))


def _wait_for(log: Path, text: str, procs, timeout: float = 90.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in log.read_text():
            return
        assert all(p.poll() is None for p in procs), log.read_text()[-3000:]
        time.sleep(0.2)
    raise AssertionError(f"{text!r} not in {log}: {log.read_text()[-3000:]}")


def _stop(procs) -> list[int]:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    out = []
    for p in procs:
        try:
            out.append(p.wait(30))
        except Exception:
            p.kill()
            out.append(None)
    return out


def _records(path: Path) -> list:
    from bridge_monitor.history import HistoryReader

    if not path.exists():
        return []
    with HistoryReader(path) as history:
        return list(history.records())


@pytest.mark.ros
@pytest.mark.slow
def test_vehicle_graph_from_van_example_assesses_a_drivers_bag(tmp_path):
    """sync + estimator (estimation.yaml, then van_example.yaml) + recorder (van_example.yaml), as the vehicle
    launch starts them, with the route and paths of this machine: a replayed van-driver bag (their topic names,
    frames and rates) gives one robust assessment per bridge in the history, and the recorder stores the topics."""
    from bridge_monitor.rosbag_io import open_bag
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    run = simulate(load_scenario("intact", ["road.bridges=[{id: B, start: 80, length: 30}]", "sensors.noise=1e-4",
                                            *foreign.RATES]))
    bag = foreign.write_bag(tmp_path / "drivers", [foreign.van_stream(run)])
    route = tmp_path / "route.yaml"
    route.write_text(ROUTE)
    # the user's copy of the example, with this machine's paths (a -p override would lose to the file's
    # node-specific section: rclpy applies /**/sync after /**)
    van, estimation = tmp_path / "van.yaml", ROOT / "config" / "estimation.yaml"
    van.write_text((ROOT / "config" / "van_example.yaml").read_text()
                   .replace("/etc/bridge_monitor/route.yaml", str(route))
                   .replace("/var/lib/bridge_monitor/history.sqlite", str(tmp_path / "history.sqlite")))
    here: dict = {}
    logs = {e: tmp_path / f"{e}.log" for e in ("sync", "estimator", "recorder", "bag_replay")}
    procs = {
        "sync": start(demo.node_command("sync", here, params_file=[estimation, van]), logs["sync"]),
        "estimator": start(demo.node_command("estimator", here, params_file=[estimation, van]), logs["estimator"]),
        "recorder": start(demo.node_command("recorder", {"bag": tmp_path / "rec"}, params_file=van), logs["recorder"]),
    }
    try:
        _wait_for(logs["sync"], "over route 'mill_road'", procs.values())
        _wait_for(logs["estimator"], "method='robust'", procs.values())
        _wait_for(logs["recorder"], "recording 13 topics", procs.values())  # 4 x 3 sensors + assessments
        replay = start(demo.node_command("bag_replay", {"bag": bag, "wait_for_subscribers": 2}),
                            logs["bag_replay"])
        assert replay.wait(120) == 0, logs["bag_replay"].read_text()[-3000:]
        end = time.monotonic() + 60
        while len(_records(tmp_path / "history.sqlite")) < 2 and time.monotonic() < end:
            time.sleep(0.5)
    finally:
        codes = _stop(list(procs.values()))
    assert codes == [0, 0, 0], {e: x.read_text()[-2000:] for e, x in logs.items()}
    records = _records(tmp_path / "history.sqlite")
    assert [(r.bridge_id, r.valid) for r in records] == [("A", True), ("B", True)]
    assert all(r.method == "robust" and r.state == "consistent" for r in records), [r.to_dict() for r in records]
    recorded = {c for _, c, _, _ in open_bag(tmp_path / "rec").messages()}
    assert recorded >= {foreign.TOPICS[k].format(i=i) for i in range(1, 5) for k in foreign.TOPICS}


@pytest.mark.ros
def test_office_dashboard_starts_with_the_launch_parameters(tmp_path):
    """The office launch's one node with its parameters (port 0: a free one): it serves, SIGTERM ends it."""
    log = tmp_path / "dashboard.log"
    params = tmp_path / "office.yaml"  # the launch's defaults (an empty string cannot be given with -p)
    params.write_text(yaml.safe_dump({"/**/dashboard": {"ros__parameters": {
        "use_sim_time": False, "history": "", "route": "", "host": "127.0.0.1", "port": 0}}}))
    proc = start(demo.node_command("dashboard", params_file=params), log)
    try:
        assert demo.dashboard_url(proc, log, timeout=60), log.read_text()[-2000:]
    finally:
        codes = _stop([proc])
    assert codes == [0], log.read_text()[-2000:]
