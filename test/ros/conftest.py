"""Fixtures for the ROS tests: one rclpy context in the test process, nodes as subprocesses.

The root conftest has set ROS_DOMAIN_ID / ROS_AUTOMATIC_DISCOVERY_RANGE in os.environ; the
subprocesses inherit them.
"""

from __future__ import annotations

import pytest
from support.rosproc import start

from bridge_monitor.ros import demo, runtime


@pytest.fixture(scope="session")
def probe():
    """The session's probe (support/rosutil.py) in rclpy's default context."""
    from support.rosutil import Probe

    p = Probe("test_probe", own_context=False)
    yield p
    p.close()


class Graph:
    """Node subprocesses with logs; ``close()`` stops them with SIGINT and checks they exit 0."""

    def __init__(self, tmp_path):
        self.tmp = tmp_path
        self.procs = []
        self.logs = []

    def start(self, exe, params=None, namespace=None, name=None):
        log = self.tmp / f"{name or exe}{'_' + namespace if namespace else ''}.log"
        p = start(demo.node_command(exe, params, namespace), log)
        self.procs.append(p)
        self.logs.append(log)
        return p

    def log_text(self) -> str:
        return "\n".join(f"--- {log.name}\n{log.read_text()}" for log in self.logs if log.exists())

    def tail(self, chars: int = 1500) -> str:
        """The last ``chars`` characters of each node's log (a failure message that shows every node)."""
        return "\n".join(f"--- {log.name}\n{log.read_text()[-chars:]}" for log in self.logs if log.exists())

    def close(self):
        # Longer than a node's own teardown bound (runtime.TEARDOWN_S, after which it dumps its threads' stacks
        # into its log and exits 1), so that a node that hangs on the way out says where. With demo.stop's 10 s
        # a sync node was killed silently after its test had passed, in a 3-worker CI run (exit -9, nothing in
        # its log after its last pass).
        codes = demo.stop(self.procs, timeout=runtime.TEARDOWN_S + 5.0)
        return codes


@pytest.fixture
def graph(tmp_path):
    g = Graph(tmp_path)
    yield g
    codes = g.close()
    assert all(c == 0 for c in codes), f"exit codes {codes}\n{g.log_text()}"


@pytest.fixture(scope="session")
def offline(sim):
    """``offline(name, overrides=())`` -> (PassData, Assessment): the offline core, from the session's cache."""
    return sim.assessed
