"""``make demo``: the node graph over real DDS on localhost, checked against the offline core.

Five processes: ``sync``, ``estimator``, the web ``dashboard`` (its URL is printed; ``--hold`` keeps it
up after the check), a terminal dashboard (``bridge-monitor watch --json``) and the
``simulator``, which publishes the default convoy over the intact bridge, then ``support_fixed``,
then ``stiffness_loss`` (its ``scenario`` parameter takes the comma-separated list). The
dashboard prints one line per pass; the demo then checks that every MAC equals the offline core
(``simulate`` + ``estimate``) to 1e-9 and exits 0 (1 on a mismatch, 2 on a setup error).

It runs in a private ROS domain (ROS_DOMAIN_ID claimed with a lock file unless already set) with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The estimator keeps every pass in ``<logs>/history.sqlite``;
the demo prints ``bridge-monitor history`` of it at the end and checks that it holds the live MACs.
The helpers here (no rclpy) also start the graph for the tests and the benchmark.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Collection
from pathlib import Path
from typing import IO

SCENARIOS = ("intact", "support_fixed", "stiffness_loss")
MODULES = {
    "simulator": "bridge_monitor.ros.simulator_node",
    "sync": "bridge_monitor.ros.sync_node",
    "estimator": "bridge_monitor.ros.estimator_node",
    "dashboard": "bridge_monitor.ros.dashboard_node",
    "recorder": "bridge_monitor.ros.recorder_node",
    "bag_replay": "bridge_monitor.ros.bag_replay_node",
}
#: ROS domain IDs handed out on this machine (Fast DDS ports for IDs above ~101 overflow the Linux port range).
DOMAINS = range(1, 101)
_LOCK_DIR = Path(tempfile.gettempdir()) / f"bridge_monitor_ros_domains-{os.getuid()}"
_locks: list[IO[str]] = []  # the claimed domains' lock files, held open for the process's life


def claim_free_domain(exclude: Collection[int] = ()) -> int | None:
    """A domain ID in :data:`DOMAINS` that no other process on this machine holds, locked for this process's life.

    The search starts at a pid-derived ID; the lock is a ``flock`` on ``<tmp>/bridge_monitor_ros_domains-<uid>/
    <id>.lock``, shared by the demo, the benchmarks and every test session (and each of its xdist workers).
    IDs in ``exclude`` are never taken (e.g. a ROS_DOMAIN_ID the caller inherited, which its parent uses without
    a lock). Returns None when every ID is taken. Sets no environment variable.
    """
    _LOCK_DIR.mkdir(exist_ok=True)
    for k in range(len(DOMAINS)):
        domain = DOMAINS[(os.getpid() + k) % len(DOMAINS)]
        if domain in exclude:
            continue
        handle = open(_LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _locks.append(handle)
        return domain
    return None


def claim_domain() -> int:
    """Set ROS_DOMAIN_ID (kept if already set, else :func:`claim_free_domain`) and LOCALHOST discovery."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    preset = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if preset:
        return int(preset)
    domain = claim_free_domain()
    if domain is None:
        raise SystemExit(f"demo: error: no free ROS domain ID in {DOMAINS.start}..{DOMAINS.stop - 1}")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    return domain


def ros_value(v) -> str:
    """A Python value as a ``-p name:=value`` string (parsed as YAML by rcl)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(ros_value(x) if not isinstance(x, str) else json.dumps(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def node_command(exe: str, params: dict | None = None, namespace: str | None = None, params_file=None) -> list[str]:
    """One node process's command: ``python -m MODULE --ros-args [-r __ns:=/NS] [--params-file F]... -p k:=v...``.

    Parameters
    ----------
    exe : str
        A key of :data:`MODULES` (``sync``, ``estimator``, ...).
    params : dict, optional
        Parameter name -> Python value (written by :func:`ros_value`), after the files, so they win.
    namespace : str, optional
        The node's namespace.
    params_file : str or Path or sequence of them, optional
        Parameter files, in the order rcl reads them.
    """
    cmd = [sys.executable, "-m", MODULES[exe], "--ros-args"]
    if namespace:
        cmd += ["-r", f"__ns:=/{namespace.strip('/')}"]
    files = [] if params_file is None else [params_file] if isinstance(params_file, (str, Path)) else params_file
    for f in files:
        cmd += ["--params-file", str(f)]
    for k, v in (params or {}).items():
        cmd += ["-p", f"{k}:={ros_value(v)}"]
    return cmd


def start(cmd: list[str], log=None, **kw) -> subprocess.Popen:
    """Start a process that inherits the environment (domain, discovery range); its output into ``log``.

    Without a log, stdout goes to /dev/null and stderr to this process's, unless ``stdout``/``stderr`` say
    otherwise (further keywords go to ``subprocess.Popen``).
    """
    if log:
        kw = {"stdout": open(log, "w"), "stderr": subprocess.STDOUT} | kw
    return subprocess.Popen(cmd, **({"stdout": subprocess.DEVNULL} | kw))


DASHBOARD_URL = re.compile(r"dashboard at (http://\S+/)")


def dashboard_url(proc: subprocess.Popen, log: Path, timeout: float = 30.0) -> str | None:
    """The URL a dashboard node logs once it serves (None if it exits first or takes longer than timeout)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        m = DASHBOARD_URL.search(log.read_text()) if log.exists() else None
        if m:
            return m.group(1)
        time.sleep(0.1)
    return None


def stop(procs, timeout: float = 10.0) -> list[int]:
    """SIGINT every process, wait, SIGKILL what is left; returns the exit codes."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    codes = []
    for p in procs:
        try:
            codes.append(p.wait(timeout))
        except subprocess.TimeoutExpired:
            p.kill()
            codes.append(p.wait())
    return codes


def offline_macs(scenarios=SCENARIOS) -> list[dict]:
    """The offline core on the same scenarios: simulate + estimate (no DDS)."""
    from bridge_monitor.estimation import estimate
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    out = []
    for name in scenarios:
        sc = load_scenario(name)
        a = estimate(simulate(sc).pass_data, sc.estimator_config())
        out.append(
            {"scenario": name, "mac": [float(m) for m in a.mac],
             "mac_mean": None if a.mac_mean is None else float(a.mac_mean), "state": a.state}
        )
    return out


def fresh_history(logs: Path) -> Path:
    """The demo's history database in the log directory, emptied (a --logs directory may be reused)."""
    path = logs / "history.sqlite"
    for suffix in ("", "-wal", "-shm"):
        Path(f"{path}{suffix}").unlink(missing_ok=True)
    return path


def show_history(path: Path, live: list) -> bool:
    """Print ``bridge-monitor history`` of the demo's database; True when it holds the live passes' MACs."""
    from bridge_monitor.errors import BridgeMonitorError
    from bridge_monitor.history import HistoryReader

    print(f"demo: the passes are in the history database; bridge-monitor history {path}", flush=True)
    if subprocess.run([sys.executable, "-m", "bridge_monitor.cli", "history", str(path)]).returncode != 0:
        return False
    try:
        with HistoryReader(path) as db:
            stored = [r.mac_mean for r in db.records()]
    except BridgeMonitorError as exc:
        print(f"demo: history: {exc}", file=sys.stderr)
        return False
    if stored != [rec["mac_mean"] for rec in live]:
        print(f"demo: MISMATCH history MACs {stored}, live {[rec['mac_mean'] for rec in live]}", file=sys.stderr)
        return False
    return True


def hold_dashboard(web: subprocess.Popen, url: str | None, hold: bool) -> bool:
    """Keep the dashboard up until Ctrl-C with ``hold``, then stop it; False when it did not serve or exit 0."""
    if hold and url:
        print(f"demo: the dashboard stays up at {url}; Ctrl-C stops it", flush=True)
        try:
            web.wait()
        except KeyboardInterrupt:
            pass
    code = stop([web])[0]
    if url is None or code != 0:
        print(f"demo: the dashboard failed (exit status {code})", file=sys.stderr)
        return False
    return True


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m bridge_monitor.ros.demo", description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=2.0, help="simulator rate_factor (default 2 x real time)")
    ap.add_argument("--logs", default=None, help="directory for the nodes' logs (default: a temporary one)")
    ap.add_argument("--timeout", type=float, default=100.0, help="give up after this many seconds")
    ap.add_argument("--dashboard-port", type=int, default=0,
                    help="port of the dashboard's web page (default 0: a free one, printed)")
    ap.add_argument("--hold", action="store_true", help="keep the dashboard up after the check, until Ctrl-C")
    return ap.parse_args(argv)


def _start_graph(args, logs: Path, history: Path) -> tuple[list, subprocess.Popen, subprocess.Popen, subprocess.Popen]:
    """sync, estimator, dashboard, a ``watch --json`` of the passes and the simulator (started last)."""
    nodes = [start(node_command("sync"), logs / "sync.log"),
             start(node_command("estimator", {"history": str(history)}), logs / "estimator.log")]
    web = start(node_command("dashboard", {"history": str(history), "port": args.dashboard_port}),
                logs / "dashboard.log")
    dash = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bridge_monitor.cli",
            "watch",
            "--json",
            "--count",
            str(len(SCENARIOS)),
            "--timeout",
            str(args.timeout),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    sim = start(
        node_command(
            "simulator",
            {
                "scenario": ",".join(SCENARIOS),
                "passes": len(SCENARIOS),
                "rate_factor": float(args.rate),
                "min_subscribers": 1,
            },
        ),
        logs / "simulator.log",
    )
    return nodes, web, dash, sim


def _watch(dash: subprocess.Popen) -> list[dict]:
    """The pass lines of ``watch --json`` (records' lines left out), each printed as it comes."""
    live = []
    assert dash.stdout is not None, "_start_graph starts watch with stdout=PIPE"
    for line in dash.stdout:
        rec = json.loads(line)
        if rec.get("kind") == "record":  # the assessment records' lines (docs/security.md)
            continue
        live.append(rec)
        if rec["mac_mean"] is None:
            print(f"pass {rec['sequence']}  {rec['scenario']:15s}  {rec['state']}: {rec['reason']}", flush=True)
        else:
            per = " ".join(f"{m:.6f}" for m in rec["mac"])
            print(
                f"pass {rec['sequence']}  {rec['scenario']:15s}  MAC per mode [{per}]  mean "
                f"{rec['mac_mean']:.6f}  {rec['state']}",
                flush=True,
            )
    return live


def _compare(offline: list[dict], live: list[dict]) -> tuple[bool, float]:
    """(every live pass equals its offline one to 1e-9, the largest MAC difference)."""
    ok = len(live) == len(SCENARIOS)
    worst = 0.0
    for off, rec in zip(offline, live, strict=False):
        same = rec["scenario"] == off["scenario"] and rec["mac_mean"] is not None and len(rec["mac"]) == len(off["mac"])
        if same:
            diff = max(
                abs(a - b) for a, b in zip([rec["mac_mean"], *rec["mac"]], [off["mac_mean"], *off["mac"]], strict=True)
            )
            worst = max(worst, diff)
            same = diff <= 1e-9 and rec["state"] == off["state"]
        ok &= same
        if not same:
            print(f"demo: MISMATCH {off['scenario']}: live {rec}, offline {off}", file=sys.stderr)
    return ok, worst


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    if not 0 <= args.rate <= 100:
        print(f"demo: error: --rate must lie in [0, 100], got {args.rate}", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    domain = claim_domain()
    logs = Path(args.logs or tempfile.mkdtemp(prefix="bridge_monitor_demo_"))
    logs.mkdir(parents=True, exist_ok=True)
    print(f"demo: ROS_DOMAIN_ID={domain}, LOCALHOST discovery, logs in {logs}", flush=True)
    history = fresh_history(logs)
    nodes, web, dash, sim = _start_graph(args, logs, history)
    print("demo: offline core (simulate + estimate) for comparison ...", flush=True)
    offline = offline_macs()
    url = dashboard_url(web, logs / "dashboard.log")  # started meanwhile
    print(f"demo: dashboard at {url}" if url else f"demo: the dashboard did not start; see {logs / 'dashboard.log'}",
          flush=True)
    live: list[dict] = []
    try:
        live = _watch(dash)
        dash.wait(10)
    finally:
        codes = stop([sim, *nodes, dash])
    ok, worst = _compare(offline, live)
    if any(c != 0 for c in codes[:3]):
        ok = False
        print(f"demo: a node exited with status {codes[:3]} (simulator, sync, estimator); see {logs}", file=sys.stderr)
    ok &= show_history(history, live)
    took = time.monotonic() - t0
    ok &= hold_dashboard(web, url, args.hold)
    if ok:
        print(
            f"demo: OK: {len(live)} passes, live MACs equal the offline core (largest difference {worst:.1e}) "
            f"in {took:.1f} s",
            flush=True,
        )
        return 0
    print(f"demo: FAILED after {took:.1f} s ({len(live)} of {len(SCENARIOS)} passes seen)", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
