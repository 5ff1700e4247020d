"""The node runtime (bridge_monitor.ros.runtime) as the executables use it: a parameter a node does not
declare (a typo, from -p or a params file) and a malformed --ros-args section are refused at start-up
with one line and exit code 2; rclpy's own parameters are accepted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import pytest
from support.rosproc import start

pytestmark = pytest.mark.ros  # node processes: rclpy.init, DDS participants

#: (module, executable name, typo, the declared parameter difflib should suggest)
TYPOS = [
    ("simulator_node", "simulator", "rate_facter", "rate_factor"),
    ("sync_node", "sync", "bridge_lenght", "bridge_length"),
    ("estimator_node", "estimator", "treshold", "threshold"),
    ("bag_replay_node", "bag_replay", "start_ofset", "start_offset"),
    ("recorder_node", "recorder", "vehicle_cont", "vehicle_count"),
    ("dashboard_node", "dashboard", "prot", "port"),
]


def _node(module: str, *ros_args: str) -> subprocess.Popen:
    # PYTHONFAULTHANDLER: a node that hangs is sent SIGABRT by _refused and prints where it was
    return start([sys.executable, "-m", f"bridge_monitor.ros.{module}", "--ros-args", *ros_args],
                 env=os.environ | {"PYTHONFAULTHANDLER": "1"})


def _started(p: subprocess.Popen, needle: str, timeout: float) -> str | None:
    """Read ``p``'s stderr until a line holds ``needle``; that line, or None after ``timeout`` s or at exit."""
    found: list[str] = []
    seen = threading.Event()

    def read():
        for line in p.stderr:
            if needle in line:
                found.append(line)
                break
        seen.set()

    threading.Thread(target=read, daemon=True).start()
    seen.wait(timeout)
    return found[0] if found else None


def _refused(p: subprocess.Popen) -> str:
    """The one stderr line of a process that must exit 2 without a traceback."""
    try:
        _, err = p.communicate(timeout=90)
    except subprocess.TimeoutExpired:  # once in a loaded run (a bag_replay node); where it hung goes to the message
        p.send_signal(signal.SIGABRT)
        _, err = p.communicate(timeout=30)
        raise AssertionError(f"{p.args} did not exit within 90 s; its stacks on SIGABRT:\n{err}") from None
    lines = err.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "Traceback" not in err, (p.args, p.returncode, err)
    return lines[0]


def test_every_node_refuses_a_misspelt_parameter_and_names_the_declared_one():
    procs = [_node(module, "-p", f"{typo}:=1") for module, _, typo, _ in TYPOS]
    for (_, exe, typo, right), p in zip(TYPOS, procs, strict=True):
        line = _refused(p)
        assert line.startswith(f"{exe}: error: unknown parameter {typo} (did you mean {right}?): "), line


def test_a_parameter_like_no_declared_one_is_named_without_a_suggestion_and_several_are_listed():
    one = _refused(_node("sync_node", "-p", "zzz:=1"))
    assert one == "sync: error: unknown parameter zzz: sync does not declare it (--help lists its parameters)"
    two = _refused(_node("sync_node", "-p", "zzz:=1", "-p", "margn:=2.0"))
    assert two.startswith("sync: error: unknown parameters margn (did you mean margin?), zzz: ")


def test_a_misspelt_parameter_in_a_params_file_is_refused(tmp_path):
    cfg = tmp_path / "p.yaml"
    cfg.write_text("/**/sync:\n  ros__parameters:\n    bridge_lenght: 40.0\n")
    line = _refused(_node("sync_node", "--params-file", str(cfg)))
    assert line.startswith("sync: error: unknown parameter bridge_lenght (did you mean bridge_length?)")


def test_a_section_for_another_node_is_not_this_nodes_business(tmp_path):
    """Only the overrides rcl matched to this node count: another node's section, or -p estimator:x."""
    cfg = tmp_path / "p.yaml"
    cfg.write_text("/**/estimator:\n  ros__parameters:\n    bridge_lenght: 40.0\n")
    p = _node("sync_node", "--params-file", str(cfg), "-p", "estimator:margn:=1.0",
              "-p", "use_sim_time:=true", "-p", "qos_overrides./clock.subscription.depth:=5")  # fmt: skip
    try:  # its start-up line comes after the parameter check (a refusal would have exited first)
        line = _started(p, "assembling crossings", 90)
        assert line is not None and p.poll() is None, (p.poll(), line)
    finally:
        p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 0, err


@pytest.mark.parametrize(("args", "needle"), [
    (["-p"], "Couldn't parse trailing -p flag"),
    (["--params-file", "/nonexistent/p.yaml"], "Couldn't parse params file"),
])  # fmt: skip
def test_a_malformed_ros_args_section_is_one_line(args, needle):
    line = _refused(_node("sync_node", *args))
    assert line.startswith("sync: error: bad --ros-args: ") and needle in line, line


@pytest.mark.parametrize("args", [["-p", "bridge_length:=40"], ["extra"], ["-p", "x:=1", "--ros-args", "-p", "y:=2"]])
def test_arguments_before_ros_args_are_refused_not_ignored(args):
    """rcl passes arguments outside --ros-args by unread: `sync -p bridge_length:=40` would run with 30 m."""
    p = start([sys.executable, "-m", "bridge_monitor.ros.sync_node", *args])
    line = _refused(p)
    assert line == (f"sync: error: unexpected argument {args[0]!r}: parameters and remappings go after --ros-args "
                    "(e.g. sync --ros-args -p name:=value); --help lists the parameters"), line


@pytest.mark.parametrize("executor", ["events", "single"])
def test_spinning_in_slices_keeps_no_memory_per_slice(probe, executor):
    """Runner.spin_for is called about a thousand times a second by the simulator's pacing: each call must leave
    nothing behind. rclpy's EventsExecutor kept one block (about 24 B) per spin_until_future_complete call, and
    the SingleThreadedExecutor a done-callback on the Runner's never-done future per call (about 500 B)."""
    import tracemalloc

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    from bridge_monitor.ros.runtime import Runner

    ex = EventsExecutor() if executor == "events" else SingleThreadedExecutor()
    runner = Runner(ex)
    calls = 3000
    tracemalloc.start()
    try:
        for _ in range(100):  # first-call allocations
            runner.spin_for(0.0001)
        before = tracemalloc.take_snapshot()
        for _ in range(calls):
            runner.spin_for(0.0001)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
        ex.shutdown()
    own = tracemalloc.Filter(False, tracemalloc.__file__)
    grown = sum(s.size_diff for s in after.filter_traces([own]).compare_to(before.filter_traces([own]), "filename"))
    assert grown / calls < 4.0, f"{grown / calls:.1f} bytes kept per spin_for call"


@pytest.mark.parametrize("executor", ["events", "single"])
def test_a_spinning_node_stops_on_a_signal(executor):
    """Runner.spin_for returns to Python after each event or slice, so the Python signal handlers see the signal
    (the stop itself, teardown included, took 8 s at load average 28: the bound is generous)."""
    import os
    import time

    env = dict(os.environ, BRIDGE_MONITOR_EXECUTOR=executor)
    procs = [subprocess.Popen([sys.executable, "-m", "bridge_monitor.ros.sync_node"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for _ in _SIGNALS]
    for p in procs:
        assert _started(p, "assembling crossings", 90) is not None, p.args
    for p, sig in zip(procs, _SIGNALS, strict=True):
        t = time.monotonic()
        p.send_signal(sig)
        assert p.wait(60) == 0, (sig, p.returncode, time.monotonic() - t)


_SIGNALS = (signal.SIGINT, signal.SIGTERM)
