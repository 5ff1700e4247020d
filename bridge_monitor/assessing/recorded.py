"""The assessment records a bag carries, checked against the ones ``assess`` recomputes (core, no rclpy).

The recorder keeps ``bridge_monitor/assessment`` with the sensor topics, so a bag holds what the
estimator published while it was recorded. ``assess`` of the bag recomputes every pass; each recorded
record of the same crossing (same entry and exit stamps) is verified (``signing.Keyring``) and compared
field by field with the recomputed one. docs/security.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.msgs import record_message
from bridge_monitor.records.signing import Keyring, admitted

#: Fields compared (the baseline by its file's hash: the path may be written differently; the sequence is
#: the live sync node's count, which a recording started mid-run does not share).
COMPARED = ("bridge_id", "vehicle_ids", "method", "baseline_id", "threshold", "valid", "reason", "state", "mac_mean",
            "mac", "positions_m", "mode_shapes", "f1_hz", "speed_mps", "band_share")
#: Compared only when the recorded record has them: an estimator of an earlier version did not record them.
LATER = frozenset(("f1_hz", "speed_mps", "band_share"))
#: Numbers agree within this (live and offline decode the same bytes with the same core: they are equal).
TOLERANCE = 1e-9


@dataclass
class Recorded:
    """The records found in bags: by (entry_ns, exit_ns), and the messages that were not records."""

    records: dict = field(default_factory=dict)
    unreadable: list[str] = field(default_factory=list)
    topics: int = 0  # bags with at least one message on the topic (a recording without an estimator has none)

    def add_bag(self, path) -> None:
        from bridge_monitor.rosbag_io.reader import open_bag

        bag = open_bag(path)
        names = [t for t in bag.topics if t.lstrip("/") == record_message.TOPIC]
        if not names:
            return
        count = 0
        for t, _topic, _typ, data in bag.messages(topics=names):
            count += 1
            try:
                r = record_message.from_cdr(data)
            except BridgeMonitorError as exc:
                self.unreadable.append(f"{bag.path} t={t / 1e9:.3f}s: {exc}")
                continue
            self.records.setdefault((r.entry_ns, r.exit_ns), []).append(r)
        self.topics += count > 0


def _same(a, b) -> bool:
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=0.0, abs_tol=TOLERANCE)
    return a == b


def differences(recomputed, recorded) -> list[str]:
    """The compared fields in which two records of one crossing disagree."""
    return [k for k in COMPARED if not (k in LATER and getattr(recorded, k) is None)
            and not _same(getattr(recomputed, k), getattr(recorded, k))]


def check(recomputed, found: Recorded, keyring: Keyring) -> dict | None:
    """What the bag recorded for this crossing: None when the bag has no record topic, else
    {"status": "none" | "equal" | "different" | "not genuine", "verification", "differs", "text"}."""
    if not found.topics:
        return None
    candidates = found.records.get((recomputed.entry_ns, recomputed.exit_ns), [])
    if not candidates:
        return {"status": "none", "verification": None, "differs": [], "text": "no recorded record"}
    checked = [(keyring.verify(r), differences(recomputed, r)) for r in candidates]
    v, diff = min(checked, key=lambda c: (not c[0].genuine, len(c[1])))  # the best one speaks for the crossing
    status = ("different" if diff else "equal") if admitted(v, keyring) else "not genuine"
    text = f"recorded record {v.text}, " + (f"differs from the recomputed one in {', '.join(diff)}" if diff
                                            else "equal to the recomputed one")
    return {"status": status, "verification": v.to_dict(), "differs": diff, "text": text}


def problems(checks: list) -> list[str]:
    """One line per recorded record that is not genuine or disagrees with the recomputation."""
    return [c["text"] for c in checks if c is not None and c["status"] in ("not genuine", "different")]
