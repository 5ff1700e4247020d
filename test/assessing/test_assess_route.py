"""Routes: the route file, bridge ids on passes (core and message), several bridges cut from one stream,
and ``assess BAG --route`` on bags written without this project's metadata (as ``ros2 bag record``)."""

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from support.cli import run_cli

from bridge_monitor.cli import main
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation import EstimatorConfig, estimate
from bridge_monitor.msgs import pass_message as pm
from bridge_monitor.msgs import sensors as m
from bridge_monitor.rosbag_io import read_bag_passes
from bridge_monitor.route import load_route, parse_route
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.sync.passes import PassAssembler
from bridge_monitor.sync.route_passes import RouteAssembler

ROOT = Path(__file__).resolve().parents[2]
#: Bridge at 40..70 m; the road from the start marker to it is rigid, and a route may also call a stretch
#: of it a bridge: "west" at 10..25 m, crossed before "river", the simulated beam.
LONG = ["road.approach_length=40"]
TWO = {"name": "two", "bridges": [{"id": "west", "start": 10.0, "length": 15.0, "modes": 3},
                                  {"id": "river", "name": "River", "start": 40.0, "length": 30.0, "modes": 3}]}


@pytest.fixture(scope="module")
def intact():
    return simulate(load_scenario("intact")).pass_data


@pytest.fixture(scope="module")
def van_bag(intact, tmp_path_factory):
    return _record_like(tmp_path_factory.mktemp("van") / "van_run", [intact], _van)


@pytest.fixture(scope="module")
def long_road():
    return simulate(load_scenario("intact", overrides=LONG)).pass_data


def _write_route(path, tree):
    import yaml

    path.write_text(yaml.safe_dump(tree))
    return path


def _record_like(path, passes, rename, imu_frame=None):
    """A bag as ``ros2 bag record`` writes it: only the sensor topics (renamed), no bridge_monitor metadata."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as wr:
        conns = {}
        for p in passes:
            for t, topic, typ, data in m.sensor_stream(p, clock=False):
                name = rename(topic)
                if imu_frame and typ == m.IMU_TYPE:
                    msg = m.TYPESTORE.deserialize_cdr(data, typ)
                    msg.header.frame_id = imu_frame
                    data = m.TYPESTORE.serialize_cdr(msg, typ)
                if name not in conns:
                    conns[name] = wr.add_connection(name, typ, typestore=m.TYPESTORE)
                wr.write(conns[name], t, data)
    return path


def _van(topic):  # vehicle_2/laser -> /van2/laser
    veh, kind = topic.split("/")
    return f"/van{veh.split('_')[1]}/{kind}"


VAN_MAP = [f"vehicle_{i}/{k}=/van{i}/{k}" for i in range(1, 5) for k in m.SENSOR_KINDS]


# --- the route file ---------------------------------------------------------------------------------
def test_example_route_loads():
    r = load_route(ROOT / "config" / "route_example.yaml")
    assert r.name == "example_road" and r.frame == "route"
    assert [(b.id, b.start, b.length, b.modes, b.baseline) for b in r.bridges] == [
        ("A", 20.0, 30.0, 3, None), ("B", 120.0, 30.0, 3, None)]
    assert r.bridge("B").end == 150.0


def test_baseline_path_is_relative_to_the_route_file(tmp_path):
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "a.json").write_text("{}")
    tree = {"name": "r", "bridges": [{"id": "A", "start": 0, "length": 10, "modes": 2, "baseline": "b/a.json"}]}
    r = load_route(_write_route(tmp_path / "r.yaml", tree))
    assert r.bridges[0].baseline == tmp_path / "b" / "a.json" and r.bridges[0].name == "A"


def _bridge(**kw):
    return {"id": "A", "start": 0.0, "length": 10.0, "modes": 3} | kw


@pytest.mark.parametrize(("tree", "needle"), [
    ([], "expected a mapping"),
    ({"bridges": [_bridge()]}, "name: expected one line of text"),
    ({"name": "r", "bridges": []}, "bridges must be a list of 1..100"),
    ({"name": "r", "bridges": [_bridge()], "speed": 3}, "unknown key 'speed'"),
    ({"name": "r", "bridges": [_bridge(id="a b")]}, "bridges[0].id: 'a b' is not an id"),
    ({"name": "r", "bridges": [_bridge(), _bridge(start=20)]}, "bridge id 'A' appears twice"),
    ({"name": "r", "bridges": [_bridge(), _bridge(id="B", start=5)]}, "bridges A [0, 10] m and B [5, 15] m overlap"),
    ({"name": "r", "bridges": [_bridge(length=0)]}, "length: expected a number in [0.001, 10000] m, got 0"),
    ({"name": "r", "bridges": [_bridge(start=float("nan"))]}, "start: expected a number"),
    ({"name": "r", "bridges": [_bridge(modes=2.5)]}, "modes: expected a whole number in 1..20"),
    ({"name": "r", "bridges": [_bridge(modes=True)]}, "modes: expected a whole number"),
    ({"name": "r", "bridges": [_bridge(baseline="nope.json")]}, "baseline: "),
    ({"name": "r", "frame": "a frame", "bridges": [_bridge()]}, "is not a frame id"),
])
def test_bad_routes_give_one_line(tmp_path, tree, needle):
    with pytest.raises(BridgeMonitorError) as e:
        load_route(_write_route(tmp_path / "r.yaml", tree))
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_route_yaml_is_the_safe_scenario_yaml(tmp_path):
    f = tmp_path / "r.yaml"
    f.write_text("name: r\nbridges:\n  - &b {id: A, start: 0, length: 10, modes: 3}\n  - *b\n")
    with pytest.raises(BridgeMonitorError, match="aliases"):
        load_route(f)
    f.write_text("name: r\nname: s\nbridges: []\n")
    with pytest.raises(BridgeMonitorError, match="duplicate"):
        load_route(f)


# --- the bridge id on passes ----------------------------------------------------------------------
def test_pass_message_carries_the_bridge_id(intact):
    import dataclasses

    p = dataclasses.replace(intact, bridge_id="river-2.b")
    dims, _, _ = pm.encode(p)
    assert dims[3] == ("bridge:river-2.b", 1, 1)
    back = pm.from_cdr(pm.to_cdr(p))
    assert back.bridge_id == "river-2.b"
    assert all(np.array_equal(a.stamps, b.stamps) for a, b in zip(back.vehicles, p.vehicles, strict=True))
    old = pm.from_cdr(pm.to_cdr(intact))  # the only bridge: the three-dimension message of before
    assert len(pm.encode(intact)[0]) == 3 and old.bridge_id == ""
    assert estimate(back).mac_mean == estimate(intact).mac_mean  # the estimator reads both


def test_pass_message_refuses_a_bad_bridge_dimension(intact):
    dims, off, data = pm.encode(intact)
    with pytest.raises(BridgeMonitorError, match="bridge id 'a b'"):
        pm.decode([*dims, ("bridge:a b", 1, 1)], off, data)
    with pytest.raises(BridgeMonitorError, match="not 3 dims"):
        pm.decode([*dims, ("bridge:A", 2, 1)], off, data)
    import dataclasses

    with pytest.raises(BridgeMonitorError, match="bridge id"):
        pm.validate_decoded(dataclasses.replace(intact, bridge_id="x" * 65))


# --- several bridges from one stream ----------------------------------------------------------------
def _same(a, b):
    return all(np.array_equal(getattr(x, f), getattr(y, f), equal_nan=True)
               for x, y in zip(a.vehicles, b.vehicles, strict=True)
               for f in ("stamps", "specific_force", "laser_range", "distance", "speed"))


def test_route_assembler_cuts_each_bridge_as_a_single_bridge_assembler(long_road):
    route = parse_route(TWO, "test")
    stream = list(m.sensor_stream(long_road, clock=False))
    out = RouteAssembler(4, route).feed(stream)
    assert [(o.bridge_id, o.sequence, o.ok) for o in out] == [("west", 1, True), ("river", 1, True)], out
    for o, b in zip(out, route.bridges, strict=True):
        single = PassAssembler(4, b.start, b.length).feed(stream)
        assert len(single) == 1 and _same(o.pass_data, single[0].pass_data)  # live = offline, per bridge
        assert (o.pass_data.bridge_start, o.pass_data.bridge_length, o.pass_data.bridge_id) == (b.start, b.length,
                                                                                                 b.id)


@pytest.mark.slow
def test_route_assembler_two_runs_and_a_foreign_frame(long_road):
    from bridge_monitor.sync.passes import shift_stamps

    route = parse_route(TWO | {"frame": "map"}, "test")
    asm = RouteAssembler(4, route)
    runs = [long_road, shift_stamps(long_road, 20 * 10**9)]
    out = [o for p in runs for o in asm.feed(m.sensor_stream(p, clock=False))]
    # the odometry is on frame 'route', not the route file's 'map': no sample places a vehicle on the route
    assert out == [] and [s.bad_frame for s in asm.stats()] == [2 * len(long_road.vehicles[0])] * 4
    asm = RouteAssembler(4, parse_route(TWO, "test"))
    out = [o for p in runs for o in asm.feed(m.sensor_stream(p, clock=False))]
    assert [(o.bridge_id, o.sequence, o.ok) for o in out] == [("west", 1, True), ("river", 1, True),
                                                               ("west", 2, True), ("river", 2, True)]
    assert asm.passes_ok == 4 and asm.stats()[0].received == 2 * 3 * len(long_road.vehicles[0])


# --- assess any bag ---------------------------------------------------------------------------------
def _assess_json(capsys, *argv):
    code, out, err = run_cli("assess", *argv, "--json")
    return code, json.loads(out) if out else None, err


def test_assess_a_recorded_bag_without_metadata_equals_the_simulation(tmp_path, capsys, intact, van_bag):
    """The issue's done-when: topics renamed, no bridge_monitor metadata, --route and --topic-map: the
    assessment equals the simulated pass's (the bag pass is the sync window of the full record)."""
    bag = van_bag
    route = _write_route(tmp_path / "r.yaml", {"name": "r", "bridges": [_bridge(id="main", start=20, length=30)]})
    ref = estimate(intact, EstimatorConfig(), None).to_dict()
    for path in (bag, bag / "van_run.mcap"):  # the bag folder and the .mcap file itself
        code, doc, err = _assess_json(capsys, path, "--route", route, "--topic-map", *VAN_MAP)
        assert code == 0, err
        (grp,) = doc["bags"]
        assert grp["bag"] == str(path) and grp["vehicles"] == 4
        (br,) = grp["bridges"]
        (a,) = br["assessments"]
        assert (br["id"], a["bag"], a["bridge_id"], a["crossing"]) == ("main", str(path), "main", 1)
        assert a["crossing_start_ns"] < a["crossing_end_ns"]
        assert np.allclose(a["mac"], ref["mac"], rtol=0, atol=1e-9)
        assert a["mac_mean"] == pytest.approx(ref["mac_mean"], abs=1e-9)
        assert np.allclose(a["mode_shapes"], ref["mode_shapes"], rtol=0, atol=1e-9)


@pytest.mark.slow
def test_assess_with_the_vans_frame_ids(tmp_path, capsys, intact):
    bag = _record_like(tmp_path / "framed", [intact], _van, imu_frame="imu_link")
    route = _write_route(tmp_path / "r.yaml", {"name": "r", "bridges": [_bridge(start=20, length=30)]})
    code, _, err = _assess_json(capsys, bag, "--route", route, "--topic-map", *VAN_MAP)
    assert code == 2 and "samples on unexpected frame ids (see --frame" in err and "no complete crossing" in err
    code, doc, err = _assess_json(capsys, bag, "--route", route, "--topic-map", *VAN_MAP, "--frame", "imu=imu_link")
    assert code == 0, err
    mac = doc["bags"][0]["bridges"][0]["assessments"][0]["mac_mean"]
    assert mac == pytest.approx(estimate(intact).mac_mean, abs=1e-9)


@pytest.mark.slow
def test_assess_a_folder_of_bags_grouped_per_bag_and_bridge(tmp_path, capsys, long_road):
    from bridge_monitor.sync.passes import shift_stamps

    folder = tmp_path / "fleet"
    folder.mkdir()
    _record_like(folder / "run_a", [long_road], lambda t: "/" + t)  # ros2 bag record's absolute names
    _record_like(folder / "run_b", [long_road, shift_stamps(long_road, 20 * 10**9)], _van)
    route = _write_route(tmp_path / "two.yaml", TWO)
    # run_a keeps the default names: the map names only run_b's topics, which run_a lacks
    code, _, err = _assess_json(capsys, folder, "--route", route, "--topic-map", *VAN_MAP)
    assert code == 2 and "missing topics /van1/imu" in err and err.count("\n") == 1
    code, doc, err = _assess_json(capsys, folder / "run_a", "--route", route, "--vehicle-count", "4")
    assert code == 0, err
    per = {b["id"]: [a["mac_mean"] for a in b["assessments"]] for b in doc["bags"][0]["bridges"]}
    expected = {b.id: [estimate(p).mac_mean for p in read_bag_passes(folder / "run_a", route=parse_route(TWO, "t"))
                       .passes if p.bridge_id == b.id] for b in parse_route(TWO, "t").bridges}
    assert per == expected and len(per["river"]) == 1
    code, doc, err = _assess_json(capsys, folder / "run_b", "--route", route, "--topic-map", *VAN_MAP)
    assert code == 0, err
    (grp,) = doc["bags"]
    got = [(a["bridge_id"], a["crossing"]) for b in grp["bridges"] for a in b["assessments"]]
    assert got == [("west", 1), ("west", 2), ("river", 1), ("river", 2)]
    river = grp["bridges"][1]
    assert river["assessments"][0]["mac_mean"] == pytest.approx(per["river"][0], abs=1e-12)
    assert river["summary"]["n"] == 2


@pytest.mark.slow
def test_assess_folder_lists_each_bag(tmp_path, capsys, intact):
    folder = tmp_path / "fleet"
    folder.mkdir()
    for name in ("b2", "b1"):
        _record_like(folder / name, [intact], _van)
    route = _write_route(tmp_path / "r.yaml", {"name": "r", "bridges": [_bridge(id="main", start=20, length=30)]})
    code, doc, err = _assess_json(capsys, folder, "--route", route, "--topic-map", *VAN_MAP)
    assert code == 0, err
    assert [g["bag"] for g in doc["bags"]] == [str(folder / "b1"), str(folder / "b2")]
    macs = [g["bridges"][0]["assessments"][0]["mac_mean"] for g in doc["bags"]]
    assert macs[0] == macs[1] == pytest.approx(estimate(intact).mac_mean, abs=1e-9)
    capsys.readouterr()
    assert main(["assess", str(folder), "--route", str(route), "--topic-map", *VAN_MAP]) == 0
    text = capsys.readouterr().out
    assert f"bag {folder / 'b1'} (route r, 1 bridges)" in text and "  bridge main (main, 20..50 m)" in text


@pytest.mark.parametrize(("argv", "needle"), [
    (["--topic-map", "vehicle_1/imu=/x"], "--vehicle-count, --topic-map and --frame need --route"),
    (["--route", "R", "--frame", "gps=x"], "expected imu|laser|base=TEMPLATE"),
    (["--route", "R", "--frame", "imu={j}", "--topic-map", *VAN_MAP], "frames.imu: '{j}' is not a frame id template"),
    (["--route", "R", "--topic-map", "imu=/x"], "expected vehicle_<i>/<imu|laser|odom>=TOPIC"),
    (["--route", "R", "--topic-map", "vehicle_1/imu=/x", "vehicle_1/imu=/y"], "mapped twice"),
    (["--route", "R", "--vehicle-count", "0"], "--vehicle-count must be in 1..64"),
    (["--route", "R", "--plot", "x.png"], "--plot is not used with --route"),
    (["--route", "R", "--baseline", "b.json"], "the route gives each bridge's baseline"),
    (["--route", "R", "--vehicle-count", "4", "--topic-map", "vehicle_5/imu=/van1/imu"], "vehicle 5, the convoy has 4"),
    (["--route", "R", "--vehicle-count", "1", "--topic-map", "vehicle_1/imu=/van1/imu"],
     "missing topics vehicle_1/laser"),
    (["--route", "R"], "no vehicle_<i>/imu, laser or odom topics"),
])
def test_assess_route_bad_input_one_line(tmp_path, capsys, van_bag, argv, needle):
    bag = van_bag
    route = _write_route(tmp_path / "r.yaml", {"name": "r", "bridges": [_bridge(start=20, length=30)]})
    argv = [str(route) if a == "R" else a for a in argv]
    capsys.readouterr()
    assert main(["assess", str(bag), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bridge-monitor: error: ") and needle in err and err.count("\n") == 1, err


def test_assess_route_checks_the_expected_mode_count(tmp_path, capsys, intact):
    bag = _record_like(tmp_path / "bag", [intact], lambda t: t)
    route = _write_route(tmp_path / "r.yaml", {"name": "r", "bridges": [_bridge(start=20, length=30, modes=2)]})
    capsys.readouterr()
    assert main(["assess", str(bag), "--route", str(route)]) == 2
    err = capsys.readouterr().err
    assert "bridge A: the route expects 2 modes" in err and "gives 3" in err


@pytest.mark.slow
def test_a_bad_crossing_is_invalid_and_the_bags_other_crossings_still_count(tmp_path, capsys, long_road):
    """A crossing the route refuses (river: 2 modes expected, the pass gives 3) is an invalid assessment
    with the reason, as the estimator node makes it; west's crossing of the same bag is assessed and
    stored. ``assess --route`` and the fleet (``--jobs 1``) give the same records."""
    from bridge_monitor.history import HistoryReader

    bag = _record_like(tmp_path / "run", [long_road], _van)
    route = _write_route(tmp_path / "bad.yaml", {"name": "two", "bridges": [
        TWO["bridges"][0], TWO["bridges"][1] | {"modes": 2}]})
    opts = ("--route", route, "--topic-map", *VAN_MAP)
    code, doc, err = _assess_json(capsys, bag, *opts, "--history", tmp_path / "h.sqlite")
    assert code == 2, err
    single = {a["bridge_id"]: a for b in doc["bags"][0]["bridges"] for a in b["assessments"]}
    assert single["west"]["valid"] and 0 < single["west"]["mac_mean"] <= 1
    assert not single["river"]["valid"] and single["river"].get("mac_mean") is None
    assert "bridge river: the route expects 2 modes, the pass gives 3" in single["river"]["reason"]
    with HistoryReader(tmp_path / "h.sqlite") as history:
        assert {r.bridge_id: r.valid for r in history.records()} == {"west": True, "river": False}
    code, fleet_doc, err = _assess_json(capsys, bag, *opts, "--jobs", "1")
    assert code == 2 and "1 of 2 passes invalid" in err and "the route expects 2 modes" in err
    (res,) = fleet_doc["bags"]
    assert res["status"] == "assessed"
    pooled = {a["bridge_id"]: a for b in res["bridges"] for a in b["assessments"]}
    assert set(pooled) == {"west", "river"}
    for bridge, rec in pooled.items():
        assert {k: single[bridge][k] for k in rec} == rec


def test_assess_route_store_keeps_each_bridges_records(tmp_path, capsys, long_road):
    """--history with --route: every crossing's record goes into the history under its own bridge id, and the
    stored record is the one the JSON prints."""
    from bridge_monitor.history import HistoryReader
    from bridge_monitor.records.record import FORMAT

    bag = _record_like(tmp_path / "run", [long_road], _van)
    route = _write_route(tmp_path / "two.yaml", TWO)
    store = tmp_path / "history.sqlite"
    code, doc, err = _assess_json(capsys, bag, "--route", route, "--topic-map", *VAN_MAP, "--history", store)
    assert code == 0, err
    printed = {a["bridge_id"]: a for b in doc["bags"][0]["bridges"] for a in b["assessments"]}
    assert set(printed) == {"west", "river"}
    with HistoryReader(store) as history:
        stored = {r.bridge_id: r.to_dict() for r in history.records()}
    assert set(stored) == set(printed)
    for bridge, rec in stored.items():
        assert rec["format"] == FORMAT
        assert {k: printed[bridge][k] for k in rec} == rec
