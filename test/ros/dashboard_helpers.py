"""Starting the dashboard node in a test graph and finding its URL (it logs it; port 0 picks a free one)."""

from __future__ import annotations

import re
import time

URL = re.compile(r"dashboard at (http://\S+/)")


def start_dashboard(graph, params: dict, timeout: float = 30.0) -> str:
    """Start ``dashboard`` with ``params`` (port 0 unless given) and return its URL once it serves."""
    p = graph.start("dashboard", {"port": 0} | params)
    log = graph.logs[-1]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = URL.search(log.read_text()) if log.exists() else None
        if m:
            return m.group(1)
        if p.poll() is not None:
            raise AssertionError(f"dashboard exited with {p.returncode}\n{graph.log_text()}")
        time.sleep(0.1)
    raise AssertionError(f"dashboard did not log its URL within {timeout} s\n{graph.log_text()}")
