"""Opt-in allocation tracing of a node process: tracemalloc snapshots diffed, written to a file (soak benchmark).

``BRIDGE_MONITOR_TRACEMALLOC=FILE`` (unset: nothing runs, nothing is imported) starts ``tracemalloc`` when the node
starts and a daemon thread that takes a snapshot at each of the seconds in
``BRIDGE_MONITOR_TRACEMALLOC_AT`` (default ``60,180``, counted from the start) and, after each snapshot past
the first, writes to ``FILE`` the allocation sites that grew most since the first one (the warm-up
point). Python allocations only: memory that C and C++ code (DDS, glibc arenas) takes with ``malloc`` is
invisible here and shows as RSS growth without a Python site.
"""

from __future__ import annotations

import os
import threading
import time

ENV_FILE = "BRIDGE_MONITOR_TRACEMALLOC"
ENV_AT = "BRIDGE_MONITOR_TRACEMALLOC_AT"
DEFAULT_AT = (60.0, 180.0)
TOP = 25  # sites written per diff


def parse_at(text: str | None) -> tuple[float, ...]:
    """Snapshot times [s] of ``BRIDGE_MONITOR_TRACEMALLOC_AT`` ("60,180"), ascending; at least two."""
    if not text:
        return DEFAULT_AT
    try:
        at = tuple(sorted(float(x) for x in text.split(",") if x.strip()))
    except ValueError:
        raise ValueError(f"{ENV_AT}: not a comma-separated list of seconds: {text!r}") from None
    if len(at) < 2 or at[0] < 0:
        raise ValueError(f"{ENV_AT}: needs two or more times >= 0 [s], got {text!r}")
    return at


def diff_lines(first, later, elapsed_s: float, top: int = TOP) -> list[str]:
    """The ``top`` allocation sites of ``later`` (a tracemalloc Snapshot) grown most since ``first``.

    One line per site: bytes grown, blocks grown, bytes now, and the site's file:line."""
    stats = later.compare_to(first, "lineno")
    total = sum(s.size_diff for s in stats)
    lines = [f"# {elapsed_s:.0f} s after the first snapshot: {total / 1024:+.1f} KiB traced in all"]
    for s in sorted(stats, key=lambda s: s.size_diff, reverse=True)[:top]:
        frame = s.traceback[0]
        lines.append(f"{s.size_diff / 1024:+10.1f} KiB {s.count_diff:+8d} blocks {s.size / 1024:10.1f} KiB  "
                     f"{frame.filename}:{frame.lineno}")
    return lines


def _trace(path: str, at: tuple[float, ...], t0: float) -> None:
    import tracemalloc

    first = None
    for when in at:
        time.sleep(max(0.0, t0 + when - time.monotonic()))
        snap = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(False, tracemalloc.__file__)])
        if first is None:
            first, first_at = snap, when
            continue
        with open(path, "a") as f:
            f.write("\n".join(diff_lines(first, snap, when - first_at)) + "\n")


def start_from_env(environ=os.environ) -> bool:
    """Start tracing when ``BRIDGE_MONITOR_TRACEMALLOC`` is set (see module docstring); True if started."""
    path = environ.get(ENV_FILE)
    if not path:
        return False
    import tracemalloc

    at = parse_at(environ.get(ENV_AT))
    tracemalloc.start(1)
    threading.Thread(target=_trace, args=(path, at, time.monotonic()), daemon=True, name="memtrace").start()
    return True
