"""The nodes that never estimate import no scipy at start-up, and the estimator no optimiser.

Each node process imports its module before it can spin; the sync node, the bag replay node, the recorder and
the dashboard work on messages, windows, bags and records, and scipy (0.3-0.6 s of CPU a process here:
bench/node_startup.py) would only slow every start of a vehicle graph, a restart after a crash and every live
test. Fails when a module-level scipy import comes back into one of their paths (it came through the Step-4
pairing's linear_sum_assignment).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros  # imports rclpy (no DDS traffic)


@pytest.mark.parametrize("node", ["sync_node", "bag_replay_node", "recorder_node", "dashboard_node"])
def test_a_node_that_never_estimates_imports_no_scipy(node):
    probe = (f"import json, sys; import bridge_monitor.ros.{node}; "
             "print(json.dumps(sorted(m for m in sys.modules if m == 'scipy' or m.startswith('scipy.'))))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == []


def test_the_estimator_node_imports_no_optimiser():
    probe = ("import json, sys; import bridge_monitor.ros.estimator_node; "
             "print(json.dumps(sorted(m for m in sys.modules if m.startswith(('scipy.optimize', 'scipy.stats')))))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == []
