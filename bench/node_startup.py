"""CPU a node process spends importing its module, before it spins (issue 23: every graph start pays it).

    .venv/bin/python bench/node_startup.py [--repeat 5]

Per module: the least user + system CPU [s] of ``python -c "import MODULE"`` over ``--repeat`` fresh
interpreters (the least is the cost without interference on a shared machine), and whether scipy came in. The
floors in the same run: an empty interpreter, rclpy with the message packages the nodes use, and scipy.optimize.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys

CASES = {
    "empty interpreter": "pass",
    "rclpy + sensor/nav/diagnostic msgs":
        "import rclpy, rclpy.node, sensor_msgs.msg, nav_msgs.msg, diagnostic_msgs.msg",
    "scipy.optimize": "import scipy.optimize",
    **{f"bridge_monitor.ros.{n}": f"import bridge_monitor.ros.{n}" for n in (
        "sync_node", "estimator_node", "simulator_node", "bag_replay_node", "recorder_node", "dashboard_node")},
}
REPORT = "import json, sys; print(json.dumps(any(m == 'scipy' or m.startswith('scipy.') for m in sys.modules)))"


def cpu_of(code: str) -> tuple[float, bool]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", f"{code}\n{REPORT}"], capture_output=True, text=True, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, json.loads(out.stdout.splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"| import | least CPU of {args.repeat} [s] | scipy imported |\n|---|---|---|")
    for name, code in CASES.items():
        runs = [cpu_of(code) for _ in range(args.repeat)]
        print(f"| {name} | {min(c for c, _ in runs):.2f} | {'yes' if runs[0][1] else 'no'} |", flush=True)


if __name__ == "__main__":
    main()
