"""Node processes for the live tests (one way to start them), and the raw-subscriber probe process (real DDS)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from bridge_monitor.ros import demo

PY = sys.executable
PROBE = Path(__file__).with_name("probe.py")


def start(cmd: list[str], log: Path | None = None, **kw) -> subprocess.Popen:
    """Start a node (any process) in its own process group: output into ``log`` (stderr with it) or to pipes (text).

    The one way the tests start a node: ``start(demo.node_command(exe, params, namespace), log)``; it
    inherits this session's ROS domain and discovery range.
    """
    if log is None:
        kw = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True} | kw
    return demo.start(cmd, log, start_new_session=True, **kw)


def crowd(pid: int, loops: int = 3) -> list[subprocess.Popen]:
    """Pin process ``pid`` (every thread) to the last CPU and start ``loops`` busy loops there (the caller kills
    them; each ends by itself after 300 s should the caller die first): a node that gets a fraction of a core,
    with no stop long enough for DDS to drop what it cannot take (SIGSTOP would)."""
    cpu = max(os.sched_getaffinity(0))
    for tid in os.listdir(f"/proc/{pid}/task"):
        os.sched_setaffinity(int(tid), {cpu})
    busy = (f"import os, time; os.sched_setaffinity(0, {{{cpu}}}); end = time.monotonic() + 300\n"
            "while time.monotonic() < end: pass")
    return [subprocess.Popen([PY, "-c", busy]) for _ in range(loops)]


def throttle(pid: int, share: float = 0.25, period: float = 0.003) -> subprocess.Popen:
    """Let process ``pid`` run ``share`` of each ``period`` s and stop it (SIGSTOP) for the rest, from a small
    controller process (end it with :func:`unthrottle`; it ends by itself after 300 s or when ``pid`` is gone):
    a node starved to a fraction of the wall clock, like :func:`crowd`, but without taking a CPU from the tests
    that run beside it. Each stop is short (2.25 ms by default): stops of 9 ms already overflow the transport
    now and then, and the reliable repairs that follow slow the stream ninefold."""
    on, off = share * period, (1.0 - share) * period
    loop = (f"import os, signal, sys, time\n"
            f"signal.signal(signal.SIGTERM, lambda *a: (os.kill({pid}, signal.SIGCONT), sys.exit(0)))\n"
            f"end = time.monotonic() + 300\n"
            f"try:\n"
            f"    while time.monotonic() < end:\n"
            f"        os.kill({pid}, signal.SIGSTOP); time.sleep({off})\n"
            f"        os.kill({pid}, signal.SIGCONT); time.sleep({on})\n"
            f"except ProcessLookupError:\n"
            f"    pass\n"
            f"finally:\n"
            f"    try: os.kill({pid}, signal.SIGCONT)\n"
            f"    except ProcessLookupError: pass\n")
    return subprocess.Popen([PY, "-c", loop])


def unthrottle(ctl: subprocess.Popen, pid: int) -> None:
    """End a :func:`throttle` controller and leave ``pid`` running."""
    ctl.terminate()
    try:
        ctl.wait(timeout=5)
    except subprocess.TimeoutExpired:
        ctl.kill()
        ctl.wait()
    try:
        os.kill(pid, signal.SIGCONT)
    except ProcessLookupError:
        pass


def start_node(exe: str, /, log: Path | None = None, **params) -> subprocess.Popen:
    """:func:`start` of node ``exe`` (a key of ``demo.MODULES``) with parameters ``params`` (``-p k:=v``)."""
    return start(demo.node_command(exe, params), log)


def run_node(exe: str, /, timeout: float = 60.0, **params) -> subprocess.CompletedProcess:
    """Run node ``exe`` to its end; its exit code and output."""
    p = start_node(exe, **params)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill(p)
        raise
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def stop(p: subprocess.Popen, sig=signal.SIGINT, timeout: float = 20.0) -> tuple[int, str, str]:
    """Send ``sig`` and wait; kills the process if it does not end in ``timeout`` s."""
    if p.poll() is None:
        p.send_signal(sig)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill(p)
        out, err = p.communicate()
    return p.returncode, out, err


def kill(p: subprocess.Popen) -> None:
    if p.poll() is None:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()


class Probe:
    """Raw subscriber process (probe.py); ``status()`` is its newest report."""

    def __init__(self, topics: dict[str, str], services=(), sent: dict[str, str] | None = None):
        args = [f"{t}={typ}" for t, typ in topics.items()] + [f"{s}=std_srvs/srv/Trigger" for s in services]
        args += [f"sent:{t}={typ}" for t, typ in (sent or {}).items()]  # each message's send time (``sends``)
        self.p = subprocess.Popen([PY, str(PROBE), *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.DEVNULL, text=True, start_new_session=True)  # fmt: skip
        self._status = {"topics": {}, "values": {}}
        self._calls: list[dict] = []
        self._lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            try:
                d = json.loads(line)
            except ValueError:
                continue
            with self._lock:
                if "call" in d:
                    self._calls.append(d)
                else:
                    self._status = d

    def status(self) -> dict:
        with self._lock:
            return self._status

    def count(self, topic: str) -> int:
        s = self.status()["topics"].get(topic)
        return s[0] if s else 0

    def wait(self, pred, timeout: float = 30.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred(self):
                return True
            time.sleep(0.05)
        return False

    def call(self, service: str, timeout: float = 20.0) -> dict:
        return self._ask(f"call {service}", service, timeout)

    def sends(self, topic: str, timeout: float = 20.0) -> tuple[list[int], list[float]]:
        """Each message's stamp [ns] and the publisher's send time [s] (its DDS source timestamp, system clock) on
        ``topic``, a topic given as ``sent`` (the first 20 000): when the sender sent it, however late the probe
        took it."""
        d = self._ask(f"sends {topic}", topic, timeout)
        return d["ns"], d["sent"]

    def _ask(self, line: str, what: str, timeout: float) -> dict:
        with self._lock:
            n = len(self._calls)
        self.p.stdin.write(f"{line}\n")
        self.p.stdin.flush()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if len(self._calls) > n:
                    return self._calls[n]
            time.sleep(0.02)
        raise TimeoutError(what)

    def close(self):
        if self.p.poll() is None:
            try:
                self.p.stdin.write("quit\n")
                self.p.stdin.flush()
                self.p.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                pass
        kill(self.p)


def last_line(text: str) -> str:
    lines = [x for x in text.strip().splitlines() if x.strip()]
    return lines[-1] if lines else ""
