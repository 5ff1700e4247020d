"""Each pytest-xdist worker runs on a ROS domain of its own (test/conftest.py), even when ROS_DOMAIN_ID is set."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PROBE_ENV = "BRIDGE_MONITOR_DOMAIN_PROBE"


@pytest.mark.skipif(PROBE_ENV not in os.environ, reason="run by test_xdist_workers_claim_distinct_domains")
def test_probe_writes_this_workers_domain(ros_domain_id):
    out = Path(os.environ[PROBE_ENV]) / f"{os.environ.get('PYTEST_XDIST_WORKER', 'serial')}.txt"
    out.write_text(f"{ros_domain_id} {os.environ['ROS_DOMAIN_ID']} {os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}")


def test_xdist_workers_claim_distinct_domains(tmp_path):
    env = os.environ | {PROBE_ENV: str(tmp_path), "ROS_DOMAIN_ID": "7"}  # a preset ID: both workers would take it
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "2", "--dist", "each",
           f"{Path(__file__).relative_to(REPO)}::test_probe_writes_this_workers_domain"]
    out = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    seen = {f.stem: f.read_text().split() for f in tmp_path.glob("*.txt")}
    assert sorted(seen) == ["gw0", "gw1"], seen
    domains = {int(v[0]) for v in seen.values()}
    assert len(domains) == 2 and 7 not in domains, seen
    assert all(v[0] == v[1] and v[2] == "LOCALHOST" for v in seen.values()), seen


def test_a_claim_skips_the_excluded_id_where_its_search_starts(tmp_path, monkeypatch):
    """The search starts at a pid-derived ID; one the caller inherited (its parent's, unlocked) is never taken."""
    from bridge_monitor.ros import demo

    monkeypatch.setattr(demo, "_LOCK_DIR", tmp_path)
    monkeypatch.setattr(demo, "_locks", [])
    start = demo.DOMAINS.index(7)
    monkeypatch.setattr(demo.os, "getpid", lambda: start)  # the search starts at ID 7
    try:
        assert demo.claim_free_domain(exclude={7}) == 8
        assert demo.claim_free_domain() == 7  # unexcluded, the start itself (free in this lock directory)
        assert demo.claim_free_domain(exclude={7}) == 9  # 8 is held now
    finally:
        for handle in demo._locks:
            handle.close()
