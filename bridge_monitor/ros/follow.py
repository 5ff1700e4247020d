"""A publisher that keeps within the sync node's queues (``bag_replay`` and the simulator, parameter ``follow``).

``Follower`` feeds a ``pacing.Backlog`` from the followed node's per-topic ``received_<kind>`` counts in
/diagnostics; the publisher counts what it sends into ``sent[slot]`` and calls ``keep_up`` now and then, which
waits while a topic is more than ``follow_limit`` messages behind (docs/bags.md, "Replay into a slow sync node").
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterable

from bridge_monitor.ros import params as P
from bridge_monitor.ros.diagnostics import received_counts
from bridge_monitor.ros.pacing import KINDS, Backlog
from bridge_monitor.ros.qos import diagnostics_qos

#: A vehicle sensor topic (any namespace); group 2 is the vehicle, group 3 the kind.
SENSOR_TOPIC = re.compile(r"(^|/)vehicle_([1-9][0-9]*)/(imu|laser|odom)$")


def specs(what: str, behind: str = "") -> list[P.Spec]:
    """The ``follow`` parameters of a node that publishes ``what`` (``playing``, ``publishing``); ``behind``: what a
    relative name is resolved behind, after the namespace (`` behind remap_prefix``)."""
    return [
        P.Spec("follow", "sync", f"the sync node to keep up with, named as in its /diagnostics: {what} waits while "
               "it has taken follow_limit fewer messages of a topic than were published (a slow reader loses "
               f"nothing); a relative name is resolved in this node's namespace{behind}; none = pace by wall time only",
               read_only=True),
        P.Spec("follow_limit", 4000, "messages of one topic the followed node may be behind (keep it under half its "
               "queue_depth)", 100, 10_000_000, read_only=True),
        P.Spec("follow_timeout", 30.0, f"longest wait [s] for the followed node; then {what} goes on by wall time "
               "only", 0.1, 3600.0, read_only=True),
    ]  # fmt: skip


def slots(topics: Iterable[str]) -> dict[str, int]:
    """Each vehicle sensor topic of ``topics`` -> its ``Backlog`` slot (other topics are left out)."""
    found = {t: m for t in topics if (m := SENSOR_TOPIC.search(t))}
    return {t: Backlog.slot(int(m.group(2)), m.group(3)) for t, m in found.items()}


class Follower:
    """The followed node's backlog, from its /diagnostics; ``sent`` is the publisher's count per slot."""

    def __init__(self, node, name: str, limit: int, timeout: float, slot_of: dict[str, int]):
        from diagnostic_msgs.msg import DiagnosticArray

        self.node, self.name, self.timeout, self.slot_of = node, name, timeout, slot_of
        self.backlog = backlog = Backlog(limit, max(slot_of.values()) // len(KINDS))
        self.sent = backlog.sent
        self.active = True  # False once the node stayed behind for ``timeout``

        def on_diagnostics(msg) -> None:
            for vehicle, kind, received in received_counts(msg, name):
                backlog.report(vehicle, kind, received)

        self.sub = node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, diagnostics_qos())

    @classmethod
    def of(cls, node, p: dict, slot_of: dict[str, int], prefix: str = "") -> Follower | None:
        """The follower the parameters ``p`` ask for (None: ``follow`` none, or no vehicle sensor topic); a relative
        name is resolved in the node's namespace behind ``prefix``."""
        name = p["follow"].strip()
        if name.lower() in ("", "none") or not slot_of:
            return None
        if not name.startswith("/"):
            name = "/".join(x for x in (node.get_namespace().strip("/"), prefix.strip("/"), name) if x)
        return cls(node, name.strip("/"), p["follow_limit"], p["follow_timeout"], slot_of)

    def new_round(self) -> None:
        self.backlog.waited_s, self.backlog.most = 0.0, 0

    def keep_up(self, wait: Callable[[float], None], stopped: Callable[[], bool]) -> bool:
        """Wait (``wait(seconds)`` serves the node's events) while the followed node is over the limit, until it
        is back to half of it; after ``timeout`` stop following and say so. Returns whether it waited (the caller
        re-anchors its pace, so that the stream does not rush)."""
        b = self.backlog
        if not self.active or not b.over():
            return False
        t0 = time.monotonic()
        while not b.caught_up() and not stopped():
            if time.monotonic() - t0 > self.timeout:
                self.node.get_logger().warning(
                    f"{self.name} is still {b.behind()} messages of a topic behind after {self.timeout:g} s: "
                    "going on by wall time only (it may lose samples)")
                self.active = False
                break
            wait(0.02)
        b.waited_s += time.monotonic() - t0
        return True

    def close(self) -> None:
        """Stop listening to the followed node (its node lives on)."""
        self.node.destroy_subscription(self.sub)

    def summary(self) -> str:
        """For a round's log line."""
        b = self.backlog
        return f"{b.waited_s:.2f} s of it waiting for {self.name}, at most {b.most} messages of a topic ahead of it"
