"""Security-relevant parameters: read-only at run time, and unsafe start-up files refused before reading.

Before: any peer on the domain could set the estimator's threshold:=0.0 (damage hidden) or
baseline:=/dev/zero (1.5 GB read, MemoryError) or a FIFO (executor blocked), and the refusal text told
whether an unrelated file existed. Now a runtime change of threshold, baseline or bag_replay's bag is
refused with the same read-only reason whatever the value; at start-up a baseline that is not a regular
file of at most 16 MiB is refused in one line (exit 2) without being opened for reading."""

import os
from pathlib import Path

import pytest
from support.rosproc import start
from support.rosutil import Probe

from bridge_monitor.estimation import DEFAULT_THRESHOLD
from bridge_monitor.ros import demo

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def probe():
    p = Probe("trust_probe")
    yield p
    p.close()


def _unsafe_files(tmp_path) -> dict[str, tuple[str, str]]:
    """name -> (path, the words the one-line error must contain)."""
    fifo = tmp_path / "baseline.json"
    os.mkfifo(fifo)
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(16 * 2**20 + 1)  # sparse: 16 MiB + 1 byte
    secret = tmp_path / "secret.txt"
    secret.write_text("SECRET-TOKEN-4711 not json\n")
    return {
        "/dev/zero": ("/dev/zero", "not a regular file"),
        "fifo": (str(fifo), "not a regular file"),
        "directory": (str(tmp_path), "not a regular file"),
        "16 MiB + 1": (str(big), "larger than 16 MiB"),
        "missing": (str(tmp_path / "nope.json"), "no such file"),
        "not json": (str(secret), "not valid JSON"),
    }


def test_startup_refuses_unsafe_baselines_without_blocking(tmp_path):
    cases = _unsafe_files(tmp_path)
    procs = {
        name: start(demo.node_command("estimator", {"baseline": path}))
        for name, (path, _) in cases.items()
    }  # fmt: skip
    try:
        for name, p in procs.items():
            _, err = p.communicate(timeout=60)  # a FIFO used to block the node here forever
            lines = err.strip().splitlines()
            assert p.returncode == 2, (name, err)
            assert len(lines) == 1 and lines[0].startswith("estimator: error: ") and "baseline" in lines[0], err
            assert cases[name][1] in lines[0], (name, err)
            assert "SECRET" not in err and "Traceback" not in err
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()


def test_runtime_changes_of_security_parameters_refused(probe, tmp_path):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    log = tmp_path / "estimator.log"
    replay_log = tmp_path / "bag_replay.log"
    procs = [
        start(demo.node_command("estimator", namespace="trust"), log),
        start(demo.node_command("bag_replay", {"bag": ROOT / "bags" / "intact", "start_paused": True}, "trust"),
              replay_log),
    ]  # fmt: skip
    try:
        r = probe.set_params("trust/estimator", procs, threshold=0.0)
        assert not r.results[0].successful and "read-only" in r.results[0].reason
        reasons = set()
        for path in ("/dev/zero", str(fifo), "/etc/shadow", "/nonexistent/baseline.json", str(tmp_path)):
            res = probe.set_params("trust/estimator", procs, baseline=path).results[0]
            assert not res.successful and "read-only" in res.reason
            reasons.add(res.reason)
        assert len(reasons) == 1  # the same words whatever the path: no oracle for which files exist
        vals = probe.get_params("trust/estimator", ["threshold", "baseline"], procs)
        assert (vals[0].double_value, vals[1].string_value) == (DEFAULT_THRESHOLD, "sine")
        res = probe.set_params("trust/bag_replay", procs, bag="/dev/zero").results[0]
        assert not res.successful and "read-only" in res.reason
        assert all(p.poll() is None for p in procs)
    finally:
        codes = demo.stop(procs)
    assert codes == [0, 0], log.read_text() + replay_log.read_text()


def test_bag_replay_refuses_unsafe_bags_at_startup(tmp_path):
    fifo = tmp_path / "x.mcap"
    os.mkfifo(fifo)
    cases = {"/dev/zero": "/dev/zero", "fifo x.mcap": str(fifo)}
    procs = {
        name: start(demo.node_command("bag_replay", {"bag": path}))
        for name, path in cases.items()
    }  # fmt: skip
    try:
        for name, p in procs.items():
            _, err = p.communicate(timeout=60)  # a FIFO used to hang bag_replay here
            lines = err.strip().splitlines()
            assert p.returncode == 2 and len(lines) == 1, (name, err)
            assert lines[0].startswith("bag_replay: error: ") and "not a regular file or directory" in lines[0], err
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
