"""From a van's recordings to the office's alarm, on bags that carry no project metadata (docs/vehicles.md,
"From recordings to an alarm"): a route file, healthy runs recorded with the van drivers' topic names, frames
and rates, ``baseline build --route --out-dir``, ``route --update --set-baselines``, ``assess --route --history``
of new runs, ``history`` and its alarm. Also every refusal on the way is one line that writes nothing."""

import json

import numpy as np
import pytest
from support import foreign
from support.cli import run_cli

from bridge_monitor.estimation import EstimatorConfig, estimate
from bridge_monitor.estimation.baseline import load_baseline
from bridge_monitor.route import load_route
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.sync.route_passes import RouteAssembler

pytestmark = pytest.mark.slow  # the recordings: 16 convoy runs emulated and written (~20 s), read back (~2 s a run)

#: The paper's bridge A at 20..50 m, a second bridge B at 80..110 m (B's left support seized in the damaged runs).
ROAD = "road.bridges=[{id: B, start: 80, length: 30%s}]"
SEIZED = ", damage: [{type: support_rotation_fixed, support: left}]"
#: 0.01 % relative noise: passes that differ, few enough that single passes separate (robust method).
WORLD = ["sensors.noise=1e-4", *foreign.RATES]
RUN_NS = 20 * 10**9  # a convoy run every 20 s (each run ~12.4 s)
HEALTHY_SEEDS = range(1, 9)
NEW = [("intact", 21), *(("seized", s) for s in (22, 23, 24, 25, 26))]
ROUTE = f"""# the road as the vans measure it: metres from the start marker, the drivers' odometry frame
name: mill_road
frame: {foreign.ROUTE_FRAME}
bridges:
  - id: A
    name: Mill stream culvert
    start: 20.0
    length: 30.0
    modes: 3
  - id: B
    name: River crossing
    start: 80.0
    length: 30.0
    modes: 3
"""
BAG_OPTS = [*foreign.topic_map(), *foreign.FRAME_ARGS, "--method", "robust"]
#: 8 healthy passes hold out 4 MACs: the lowest is the threshold at a 25 % false-alarm rate (a real baseline
#: wants 200 passes for 5 %, docs/detection.md); enough to show the plumbing, and B's seized runs lie far below.
FALSE_ALARM = ["--false-alarm", "0.25"]


def _results(damage: str):
    return simulate(load_scenario("intact", [ROAD % damage, *WORLD]))


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The route file, two healthy recordings (MCAP and sqlite3, four runs each) and one new recording."""
    d = tmp_path_factory.mktemp("van")
    (d / "route.yaml").write_text(ROUTE)
    healthy, seized = _results(""), _results(SEIZED)
    runs = [healthy.result_for_seed(s) for s in HEALTHY_SEEDS]
    foreign.write_bag(d / "healthy_1", [foreign.van_stream(r, k * RUN_NS) for k, r in enumerate(runs[:4])])
    foreign.write_bag(d / "healthy_2", [foreign.van_stream(r, k * RUN_NS) for k, r in enumerate(runs[4:])],
                      storage="sqlite3")
    foreign.write_bag(d / "one", [foreign.van_stream(runs[0])])
    new = [(healthy if state == "intact" else seized).result_for_seed(s) for state, s in NEW]
    foreign.write_bag(d / "new", [foreign.van_stream(r, k * RUN_NS) for k, r in enumerate(new)])
    return {"dir": d, "new": new}


@pytest.fixture(scope="module")
def built(world):
    """Step 1: one baseline per bridge from the healthy recordings (no metadata: the route places the bridges)."""
    d = world["dir"]
    code, _, _ = run_cli("baseline", "build", d / "healthy_1", d / "healthy_2", "--route", d / "route.yaml",
                         *BAG_OPTS, *FALSE_ALARM, "--out-dir", d / "baselines", "--json")
    return code



def test_from_healthy_recordings_to_the_alarm(world, built):
    d = world["dir"]
    # 1. (the fixture `built`) one baseline per bridge, from 8 healthy crossings each
    assert built == 0
    doc = json.loads((d / "baselines" / "B.json").read_text())
    assert doc["bridge_id"] == "B" and len(doc["healthy_macs"]) == 4 and doc["false_alarm"] == 0.25
    base = {i: load_baseline(d / "baselines" / f"{i}.json") for i in "AB"}
    assert all(b.method == "robust" and b.bridge_length == 30.0 and b.mode_count == 3 for b in base.values())
    assert base["B"].info["bridge_id"] == "B" and base["B"].info["route"] == "mill_road"
    # 2. the route file names them (relative to it), and reads back
    code, out, err = run_cli("route", "--update", d / "route.yaml", "--set-baselines", d / "baselines")
    assert code == 0, err
    assert 'baseline: "baselines/B.json"' in (d / "route.yaml").read_text()
    route = load_route(d / "route.yaml")
    assert [b.baseline for b in route.bridges] == [d / "baselines" / "A.json", d / "baselines" / "B.json"]
    # 3. new runs assessed against them, kept in the history
    code, out, err = run_cli("assess", d / "new", "--route", d / "route.yaml", *BAG_OPTS,
                          "--history", d / "history.sqlite", "--json")
    assert code == 0, err
    (grp,) = json.loads(out)["bags"]
    got = {b["id"]: b["assessments"] for b in grp["bridges"]}
    assert [a["crossing"] for a in got["A"]] == [1, 2, 3, 4, 5, 6] == [a["crossing"] for a in got["B"]]
    # the truth: A is intact in every run, B's support is seized from the second run on. Every seized run
    # deviates; an intact run may too, at the baseline's false-alarm rate (25 %), which the alarm absorbs
    assert [a["state"] for a in got["B"][1:]] == ["deviates"] * 5
    assert max(a["mac_mean"] for a in got["B"][1:]) < min(a["mac_mean"] for a in got["A"]) - 0.01
    # the same states and MACs as the simulated runs' own passes cut and judged in memory
    for bridge in "AB":
        judged = [_judge_in_memory(r, route, bridge, base[bridge]) for r in world["new"]]
        assert [a.state for a in judged] == [a["state"] for a in got[bridge]]
        assert np.allclose([a.mac_mean for a in judged], [a["mac_mean"] for a in got[bridge]], rtol=0, atol=1e-9)
    # 4. the office: the history raises the alarm for B only
    code, out, err = run_cli("history", d / "history.sqlite", "--json")
    assert code == 0, err
    alarm = json.loads(out)["alarm"]
    assert alarm["A"]["state"] != "deviates" and alarm["B"]["state"] == "deviates", alarm


def _judge_in_memory(result, route, bridge, baseline):
    import dataclasses

    from bridge_monitor.simulation.sensor_timing import emulate, timed_stream

    # the project's own names and frames (the simulator node's stream), so the route frame is 'route'
    own = dataclasses.replace(route, frame="route")
    out = RouteAssembler(4, own).feed(timed_stream(emulate(result), clock=False))
    (p,) = [o.pass_data for o in out if o.bridge_id == bridge]
    return estimate(p, EstimatorConfig(method="robust", threshold=baseline.threshold), baseline)


@pytest.mark.parametrize(("argv", "needle"), [
    (["--bridge", "C", "--out", "{d}/x.json"], "route 'mill_road': no bridge with id 'C' (ids: A, B)"),
    (["--out", "{d}/x.json"], "route 'mill_road' has 2 bridges (A, B): give --bridge ID, or --out-dir DIR"),
    (["--out", "{d}/x.json", "--out-dir", "{d}/bl"], "give --out FILE.json (one bridge) or --out-dir DIR"),
    (["--out-dir", "{d}/bl", "--simulate"], "--simulate and --passes do not apply"),
])
def test_baseline_build_route_bad_input_is_one_line_and_writes_nothing(world, argv, needle):
    d = world["dir"]
    argv = [a.format(d=d) for a in argv]
    code, _, err = run_cli("baseline", "build", d / "new", "--route", d / "route.yaml", *BAG_OPTS, *argv)
    assert code == 2 and err.startswith("bridge-monitor: error: ") and needle in err and err.count("\n") == 1, err
    assert not (d / "x.json").exists() and not (d / "bl").exists()


def test_a_bridge_the_bags_never_cross_is_one_line_and_nothing_written(world, tmp_path):
    d = world["dir"]
    route = tmp_path / "far.yaml"
    route.write_text(ROUTE + "  - id: C\n    start: 500.0\n    length: 20.0\n    modes: 3\n")
    code, _, err = run_cli("baseline", "build", d / "one", "--route", route, *BAG_OPTS, "--out-dir",
                        tmp_path / "bl")
    assert code == 2 and "no complete crossing of bridge C of route 'mill_road' in" in err and err.count("\n") == 1
    assert not (tmp_path / "bl").exists()  # A and B were learned, but nothing is written


def test_set_baselines_checks_every_file_against_its_bridge(world, built, tmp_path):
    import shutil

    d = world["dir"]
    route = tmp_path / "route.yaml"
    route.write_text(ROUTE.replace("length: 30.0\n    modes: 3\n  - id: B", "length: 25.0\n    modes: 3\n  - id: B"))
    bl = tmp_path / "bl"
    bl.mkdir()
    shutil.copy(d / "baselines" / "A.json", bl / "A.json")
    before = route.read_text()
    code, _, err = run_cli("route", "--update", route, "--set-baselines", bl)
    assert code == 2 and "cannot be bridge A's: it was built for a 30 m bridge, the route's is 25 m" in err, err
    assert route.read_text() == before  # nothing half-written
    code, _, err = run_cli("route", "--update", route, "--set-baselines", tmp_path / "empty")
    assert code == 2 and "not a folder" in err
    code, _, err = run_cli("route", "--set-baselines", bl)
    assert code == 2 and "--set-baselines DIR and --update FILE go together" in err
