"""Parameters: --help, bad values refused at start-up (one line, exit 2) and at runtime (with a
reason), the YAML file and the launch file name only parameters and executables that exist."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from support.rosproc import start
from support.rosutil import publish_paced

from bridge_monitor.ros import dashboard_node, demo, estimator_node, simulator_node, sync_node

pytestmark = pytest.mark.ros  # node processes and parameter services over DDS


ROOT = Path(__file__).resolve().parents[2]
SPECS = {"simulator": simulator_node.SPECS, "sync": sync_node.SPECS, "estimator": estimator_node.SPECS,
         "dashboard": dashboard_node.SPECS}


@pytest.mark.parametrize("exe", sorted(SPECS))
def test_help(exe):
    r = subprocess.run([sys.executable, "-m", demo.MODULES[exe], "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith(f"usage: {exe}")
    for s in SPECS[exe]:
        assert f"  {s.name} (default" in r.stdout


BAD = [
    ("sync", {"margin": 0.5}, "margin"),
    ("sync", {"vehicle_count": 0}, "vehicle_count"),
    ("sync", {"timeout": "abc"}, "timeout"),
    ("sync", {"qos": "fast"}, "qos"),
    ("estimator", {"pairing": "foo"}, "pairing"),
    ("estimator", {"baseline": "/nonexistent/baseline.json"}, "baseline"),
    ("estimator", {"threshold": 1.5}, "threshold"),
    ("estimator", {"history": "/nonexistent/dir/history.sqlite"}, "history: no directory"),
    ("estimator", {"history": "/dev/null"}, "history /dev/null: not a regular file"),
    ("estimator", {"history": str(Path(__file__).resolve())}, "not an SQLite database"),
    ("estimator", {"history": "postgresql://bm:s3cret@127.0.0.1:54x2/db"}, "history postgresql://bm:***@127.0.0.1"),
    ("estimator", {"history": "postgresql://bm:s3cret@127.0.0.1:1/db"}, "history postgresql://bm:***@127.0.0.1:1/db: "
                                                                          "cannot connect"),
    ("simulator", {"scenario": "nope"}, "nope"),
    ("simulator", {"set": ["bogus.key=1"]}, "bogus.key"),
    ("simulator", {"rate_factor": -1.0}, "rate_factor"),
    ("simulator", {"scenario": "intact,nope"}, "nope"),
    ("dashboard", {"host": "example.org"}, "host must be an IP address"),
    ("dashboard", {"port": 70000}, "port"),
    ("dashboard", {"token": "two words"}, "token"),
    ("dashboard", {"foxglove": True, "token": "t0ken"}, "foxglove: the Foxglove server has no access control"),
    ("dashboard", {"history": "/dev/null"}, "history /dev/null: not a regular file"),
    ("dashboard", {"route": "/nonexistent/route.yaml"}, "cannot read route /nonexistent/route.yaml: no such file"),
    ("dashboard", {"history": str(Path(__file__).resolve())}, "not an SQLite database"),
    ("dashboard", {"history": "postgresql://bm:s3cret@127.0.0.1:1/db"}, "history postgresql://bm:***@127.0.0.1:1/db: "
                                                                          "cannot connect"),
]


def test_bad_parameters_refused_at_startup():
    procs = [
        start(demo.node_command(exe, params)) for exe, params, _ in BAD
    ]
    for (exe, params, word), p in zip(BAD, procs, strict=True):
        _, err = p.communicate(timeout=90)
        lines = err.strip().splitlines()
        assert p.returncode == 2, (exe, params, err)
        assert len(lines) == 1 and lines[0].startswith(f"{exe}: error: ") and word in lines[0], (exe, params, err)
        assert "Traceback" not in err and "s3cret" not in err  # a URL's password is never shown


def test_runtime_changes_validated(probe, graph):
    procs = [graph.start("sync", namespace="rt"), graph.start("estimator", namespace="rt"),
             graph.start("recorder", {"bag": str(graph.tmp / "rt_bag")}, namespace="rt"),
             graph.start("dashboard", {"port": 0}, namespace="rt")]
    r = probe.set_params("rt/sync", procs, margin=3.0).results
    assert not r[0].successful and "read-only" in r[0].reason
    r = probe.set_params("rt/sync", procs, timeout=-1.0).results
    assert not r[0].successful and "timeout" in r[0].reason
    r = probe.set_params("rt/sync", procs, timeout=2.5).results
    assert r[0].successful
    assert probe.get_params("rt/sync", ["timeout"], procs)[0].double_value == 2.5
    r = probe.set_params("rt/estimator", procs, pairing="foo").results
    assert not r[0].successful and "pairing" in r[0].reason
    r = probe.set_params("rt/estimator", procs, baseline="/nonexistent/baseline.json").results
    assert not r[0].successful and "baseline" in r[0].reason
    # every estimator setting, and the sync node's jump detection, is read-only: no peer may change a result
    for target, name, value in (("estimator", "pairing", "best"), ("estimator", "threshold", 0.9),
                                ("estimator", "fixed_point_count", 2), ("estimator", "dummy_ends", False),
                                ("sync", "max_odom_step", 50.0)):
        r = probe.set_params(f"rt/{target}", procs, **{name: value}).results
        assert not r[0].successful and "read-only" in r[0].reason, (name, r[0].reason)
    for target in ("sync", "estimator", "recorder", "dashboard"):  # the time source is fixed at start-up
        r = probe.set_params(f"rt/{target}", procs, use_sim_time=True).results
        assert not r[0].successful and "use_sim_time is fixed at start-up" in r[0].reason, r[0].reason
    assert "parameter timeout set to 2.5 at run time (was 1.0)" in graph.log_text()


def test_yaml_names_declared_parameters():
    doc = yaml.safe_load((ROOT / "config" / "bridge_monitor.yaml").read_text())
    assert set(doc) == {"/**/simulator", "/**/sync", "/**/estimator"}
    for key, section in doc.items():
        exe = key.rsplit("/", 1)[-1]
        declared = {s.name: s for s in SPECS[exe]}
        for name, value in section["ros__parameters"].items():
            if name == "use_sim_time":
                continue
            assert name in declared, (exe, name)
            assert declared[name].problem(value) is None, (exe, name, value)
            assert type(value) is type(declared[name].default), (exe, name)


def test_yaml_file_accepted_by_the_nodes(tmp_path):
    """Each node starts with --params-file (and a namespace); SIGTERM ends it with status 0."""
    import signal
    import time

    shipped = (ROOT / "config" / "bridge_monitor.yaml").read_text()
    assert "    margin: 1.0 " in shipped
    cfg = tmp_path / "bridge_monitor.yaml"  # the shipped file with one value changed, to see that it is applied
    cfg.write_text(shipped.replace("    margin: 1.0 ", "    margin: 1.25 "))
    logs = {exe: tmp_path / f"{exe}.log" for exe in ("sync", "estimator")}
    procs = [start(demo.node_command(exe, namespace="cfg", params_file=cfg), log) for exe, log in logs.items()]
    # Running once each has logged its start-up line (before: a fixed 6 s, which a loaded machine could spend
    # importing, so that SIGTERM came before the handlers were installed).
    started = {"sync": "margin 1.25 m", "estimator": "estimating with"}
    end = time.monotonic() + 90
    while time.monotonic() < end and not all(started[e] in log.read_text() for e, log in logs.items()):
        assert all(p.poll() is None for p in procs), {e: log.read_text()[-2000:] for e, log in logs.items()}
        time.sleep(0.1)
    assert all(started[e] in log.read_text() for e, log in logs.items()), {e: x.read_text() for e, x in logs.items()}
    for p in procs:
        assert p.poll() is None
        p.send_signal(signal.SIGTERM)
    assert [p.wait(20) for p in procs] == [0, 0]


def test_launch_file_names_existing_executables_and_parameters():
    tree = ast.parse((ROOT / "launch" / "bridge_monitor.launch.py").read_text())
    setup = (ROOT / "setup.py").read_text()
    nodes = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", None) == "Node"]
    assert len(nodes) == 4
    seen = set()
    for call in nodes:
        kw = {k.arg: k.value for k in call.keywords}
        assert ast.literal_eval(kw["package"]) == "bridge_monitor"
        exe = ast.literal_eval(kw["executable"])
        assert exe in SPECS and f'"{exe} = bridge_monitor.ros.{exe}_node:main"' in setup
        seen.add(exe)
        declared = {s.name for s in SPECS[exe]}
        for item in kw["parameters"].elts:
            if isinstance(item, ast.Dict):
                for k in item.keys:
                    assert ast.literal_eval(k) in declared, (exe, ast.literal_eval(k))
    assert seen == set(SPECS)


def _silent_vehicle_2_stream(pd, silence_ns):
    """The pass from vehicle 1 at 12 m to vehicle 4 at 57 m, with vehicle 2 silent for ``silence_ns`` from the
    middle of its window on while the others go on."""
    import numpy as np

    from bridge_monitor.msgs import sensors as m

    v1, v4 = pd.vehicles[0], pd.vehicles[-1]
    t0 = m.seconds_to_ns(v1.stamps[np.searchsorted(v1.distance, 12.0)])
    t1 = m.seconds_to_ns(v4.stamps[np.searchsorted(v4.distance, 57.0)])
    stream = [x for x in m.sensor_stream(pd, clock=False) if t0 <= x[0] <= t1]
    v2 = pd.vehicles[1]
    t_stop = int(m.seconds_to_ns(v2.stamps[np.searchsorted(v2.distance, pd.bridge_start + pd.bridge_length / 2)]))
    return [x for x in stream if not (x[1].startswith("vehicle_2/") and t_stop < x[0] < t_stop + silence_ns)]


@pytest.mark.xdist_group("live")  # paced in real time: load-sensitive
def test_timeout_changed_on_a_live_node_sets_the_silence_limit(probe, graph, offline):
    """The sync node starts with ``timeout`` 5 s, which is set to 1 s at run time; then vehicle 2 falls silent
    for 2 s in the middle of its window while the others go on in real time. Under 5 s the gap would be lost
    samples (the offline core on the same stream says so); under the new limit the pass is dropped for vehicle 2
    falling silent: once its samples come back with the 2 s gap, or on the node's clock after the delivery hold."""
    import re

    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, Range

    from bridge_monitor.msgs import sensors as m
    from bridge_monitor.ros.diagnostics import ERROR, level_of, values_of
    from bridge_monitor.ros.qos import diagnostics_qos, sensor_qos
    from bridge_monitor.sync.passes import PassAssembler

    pd, _ = offline("intact")
    stream = _silent_vehicle_2_stream(pd, 2_000_000_000)
    long_, short = (PassAssembler(4, pd.bridge_start, pd.bridge_length, timeout=t).feed(stream) for t in (5.0, 1.0))
    assert "fell silent" not in long_[0].reason and "lost" in long_[0].reason, long_
    assert short[0].reason.startswith("vehicle_2: fell silent"), short

    errors = []

    def on_diag(msg):
        errors.extend(values_of(st) for st in msg.status if st.name == "rtl/sync: pass" and level_of(st) == ERROR[0])

    types = {m.IMU_TYPE: Imu, m.RANGE_TYPE: Range, m.ODOM_TYPE: Odometry}
    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos())
    pubs = {topic: probe.create_publisher(types[m.MSG_TYPES[kind]], f"/rtl/{topic}", sensor_qos("reliable"))
            for i in range(1, 5) for kind, topic in m.vehicle_topics(i).items()}
    try:
        procs = [graph.start("sync", {"timeout": 5.0, "qos": "reliable"}, namespace="rtl")]
        r = probe.set_params("rtl/sync", procs, timeout=1.0).results
        assert r[0].successful, r[0].reason
        assert probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 30, procs)
        publish_paced(probe, pubs, stream, 1.0)  # real time
        assert probe.spin_until(lambda: errors, 20, procs), graph.tail()
        reason = errors[0]["reason"]
        assert errors[0]["vehicle"] == "vehicle_2" and reason.startswith("vehicle_2: fell silent"), reason
        quiet = re.search(r"no (?:\w+ )?message for (\d+\.\d+) s", reason)
        gap = re.search(r"lost between t=(\d+\.\d+) s and (\d+\.\d+) s", reason)
        silence = float(quiet.group(1)) if quiet else float(gap.group(2)) - float(gap.group(1))
        # a silence under the new 1 s limit (under the old 5 s the 2 s gap is lost samples, not a silence)
        assert 1.0 <= silence < 2.1, reason
        assert "parameter timeout set to 1.0 at run time (was 5.0)" in graph.log_text()
    finally:
        probe.destroy_subscription(sub)
        for p in pubs.values():
            probe.destroy_publisher(p)


def test_sync_parameters_map_onto_the_assembler_config():
    """Every sync parameter is an AssemblerConfig field of the same name with the same default, a frame of
    ``frames``, an estimator key, or one of the node's own; the defaults build the default config (but for the
    node's bounds, which offline is None: the bag bounds the input)."""
    import dataclasses

    from bridge_monitor.ros import estimation_params as EP
    from bridge_monitor.sync.config import AssemblerConfig

    fields = {f.name: f for f in dataclasses.fields(AssemblerConfig) if f.init}
    node_only = {"route", "diagnostics_period", "queue_depth", "qos", "signing_key", "imu_topic", "laser_topic",
                 "odom_topic", "imu_frame", "laser_frame", "odom_frame", "base_frame"}
    estimator = {s.name for s in EP.specs(used=EP.CROP_FIELDS)}
    defaults = {s.name: s.default for s in sync_node.SPECS}
    for name in defaults:
        assert name in fields or name in node_only or name in estimator, name
    cfg = AssemblerConfig.from_params(defaults)
    default = AssemblerConfig(4, 20.0, 30.0, max_rate=5000.0, max_window=120.0)
    assert cfg == default
    for name in set(defaults) & set(fields) - {"max_rate", "max_window"}:
        assert getattr(AssemblerConfig(4, 20.0, 30.0), name) == defaults[name], name


def test_spec_with_one_bound_is_refused_where_it_is_declared():
    from bridge_monitor.ros.params import Spec

    with pytest.raises(ValueError, match="rate: give both lo and hi"):
        Spec("rate", 1.0, "playback speed", 0.01)
    assert Spec("rate", 1.0, "playback speed", 0.01, 10.0).problem(20.0) == "rate must lie in [0.01, 10.0], got 20.0"
    assert Spec("name", "", "free text").problem("anything") is None  # no bounds: nothing to check
