"""What the dashboard shows, kept per bridge (core, no rclpy): the MAC trend, the latest shapes against
the baseline, the alarm state, the refused passes and the nodes' health.

Every method returns JSON-ready dicts: ``snapshot()`` is what a page gets when it connects, and
``add_record`` / ``set_alarms`` / ``add_drop`` return the event to push to the pages already open
(None when nothing changed). Times for staleness are passed in (``now``, monotonic seconds).

Every record is verified (``signing.Keyring``, the dashboard's ``verify_keys``) and shows its status:
"signed (key id)", "unsigned" or "FORGED (...)". With keys, only records that verify enter the trend,
the latest pass and the shapes; the others are listed among the refused passes with their status.
Without keys (the default) every record is shown, unsigned ones as "unsigned". docs/security.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bridge_monitor.errors import BridgeMonitorError, InputError
from bridge_monitor.estimation.baseline import load_baseline, sine_baseline
from bridge_monitor.estimation.plot import aligned, sine_curve
from bridge_monitor.msgs.alarm_message import admitted_states
from bridge_monitor.records.record import DEFAULT_BRIDGE_ID, EPOCH_STAMPS_NS, AssessmentRecord, stamp_text
from bridge_monitor.records.signing import Keyring, admitted

#: Trend points sent to a page per bridge; beyond it the history is decimated (min and max per bucket).
TREND_POINTS = 2000
#: Refused passes kept per bridge (newest last).
REFUSED_KEPT = 50
#: Dropped passes remembered to show each once: the sync node repeats a drop's status every second until
#: its next pass, so only the latest matter; a bound keeps a dashboard that runs for months from growing.
DROPS_KEPT = 1000
#: Points of the drawn sine baseline curve.
CURVE_POINTS = 61
#: Longest text taken from a peer (reasons, messages).
MAX_TEXT = 300


def clean(text) -> str:
    """A peer's string as one printable line of bounded length."""
    t = "".join(c if c.isprintable() else " " for c in str(text))
    return t if len(t) <= MAX_TEXT else t[:MAX_TEXT] + "..."


def decimate(n: int, values: list[float], budget: int) -> list[int]:
    """Indices of at most ``budget`` of ``values`` (n of them): all when they fit, else the minimum and the
    maximum of each of budget/2 consecutive buckets, in order, so no low MAC disappears from the trend."""
    if n <= budget:
        return list(range(n))
    buckets = max(1, budget // 2)
    size = math.ceil(n / buckets)
    out = []
    for start in range(0, n, size):
        chunk = values[start:start + size]
        lo = start + min(range(len(chunk)), key=chunk.__getitem__)
        hi = start + max(range(len(chunk)), key=chunk.__getitem__)
        out += sorted({lo, hi})
    return out


def split_status_name(name: str) -> tuple[str, str, str]:
    """'g1/estimator: estimate' -> ('/g1', 'estimator', 'estimate') (docs/ros.md: node name, then task)."""
    path, _, task = name.partition(": ")
    ns, _, node = path.rpartition("/")
    return "/" + ns.strip("/"), node, task


def _key(r: AssessmentRecord) -> tuple:
    """The same assessment of the same crossing (as the history store's unique index), with the same signature
    (a forged copy seen first must not hide the genuine record)."""
    return (r.run_id, r.bridge_id, r.sequence, r.entry_ns, r.exit_ns, r.method, r.baseline, r.baseline_id,
            r.mac_mean, r.reason, r.key_id, r.signature)


def _span(positions) -> float:
    """Bridge length from equally spaced interior fixed points j L / (n + 1)."""
    return float(positions[-1] + positions[0])


class Baselines:
    """The baseline shapes of a record: the sines, or its baseline file (read once; None when unreadable)."""

    def __init__(self):
        self._files: dict = {}

    def shapes(self, r: AssessmentRecord) -> np.ndarray | None:
        pos = np.asarray(r.positions_m, dtype=float)
        if r.baseline == "sine":
            return sine_baseline(pos, _span(pos), len(r.mac)).shapes
        if r.baseline not in self._files:
            try:
                self._files[r.baseline] = load_baseline(r.baseline)
            except BridgeMonitorError:
                self._files[r.baseline] = None
        b = self._files[r.baseline]
        return None if b is None or b.mismatch(pos, len(r.mac)) else b.shapes


def _finite(x) -> bool:
    """Every number in a view (nested dicts and lists) finite: what ``json.dumps(allow_nan=False)`` takes."""
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values())
    if isinstance(x, (list, tuple)):
        return all(_finite(v) for v in x)
    return not isinstance(x, float) or math.isfinite(x)


def shapes_view(r: AssessmentRecord, base: np.ndarray | None) -> dict:
    """The latest shapes for drawing: per mode the estimate at the supports (known zeros) and the fixed
    points, its sign and scale aligned to the baseline, and the baseline (a sine curve, or its points).

    A record whose positions make a number of the view non-finite (e.g. fixed points near 1e308 m: the span
    overflows) is drawn without the baseline, or without its shapes, never with a NaN that the WebSocket's
    JSON cannot carry (found by the ``dashboard`` fuzz target)."""
    with np.errstate(all="ignore"):
        view = _shapes_view(r, base)
        if not _finite(view) and base is not None:
            view = _shapes_view(r, None)
    if _finite(view):
        return view
    return {"positions_m": [], "span_m": 0.0, "supports_m": [], "modes": [],
            "unshown": "the record's positions or shapes give non-finite values"}


def _shapes_view(r: AssessmentRecord, base: np.ndarray | None) -> dict:
    pos = [float(x) for x in r.positions_m]
    span = _span(pos)
    ends = [0.0, *pos, span]
    modes = []
    for k, est in enumerate(r.mode_shapes):
        ref = aligned(base[:, k], base[:, k]) if base is not None else np.asarray(est)
        mode = {"mode": k + 1, "mac": r.mac[k], "x": ends,
                "estimate": [0.0, *[float(v) for v in aligned(est, ref)], 0.0]}
        if base is not None and r.baseline == "sine":
            xs = np.linspace(0.0, span, CURVE_POINTS)
            mode |= {"baseline_x": [float(x) for x in xs],
                     "baseline": [float(v) for v in sine_curve(ref, pos, span, k + 1, xs)]}
        elif base is not None:
            mode |= {"baseline_x": ends, "baseline": [0.0, *[float(v) for v in ref], 0.0]}
        modes.append(mode)
    return {"positions_m": pos, "span_m": span, "supports_m": [0.0, span], "modes": modes}


def display_name(bridge_id: str, route_name: str = "") -> str:
    """What the page calls a bridge: its name on the route, else its id; the default id of a pass without a
    route (``DEFAULT_BRIDGE_ID``) reads as "Bridge", not "bridge bridge"."""
    if route_name:
        return route_name
    return "Bridge" if bridge_id == DEFAULT_BRIDGE_ID else bridge_id


def seconds(exit_ns: int) -> float:
    """A record's exit time as the trend's x value: seconds since the epoch (what the page's time axis takes)."""
    return exit_ns / 1e9


@dataclass
class BridgeState:
    bridge_id: str
    name: str = ""  # the route's name of the bridge ('' when none)
    on_route: bool = False  # listed in the dashboard's route
    count: int = 0  # records seen (valid or not)
    exit_ns: list[int] = field(default_factory=list)  # exit time of each valid pass, ascending
    mac: list[float] = field(default_factory=list)
    sequence: list[int] = field(default_factory=list)
    threshold: float | None = None
    latest: dict | None = None  # the newest record's summary (by exit time)
    latest_ns: int | None = None  # its exit time
    shapes: dict | None = None  # the newest valid record's shapes
    shapes_ns: int | None = None  # its exit time
    alarm: dict | None = None
    refused: list[dict] = field(default_factory=list)
    not_genuine: int = 0  # records that did not verify (listed among the refused)

    @property
    def name_shown(self) -> str:
        return display_name(self.bridge_id, self.name)

    unsorted: bool = False  # a pass older than the last one came (an older page of the history)

    def insert(self, exit_ns: int, mac: float, sequence: int) -> None:
        """Add a valid pass; the passes are put in time order when the trend is next asked for (once, not at
        each of 100 000 inserts at the front)."""
        self.unsorted = self.unsorted or (bool(self.exit_ns) and exit_ns < self.exit_ns[-1])
        self.exit_ns.append(exit_ns)
        self.mac.append(mac)
        self.sequence.append(sequence)

    def _in_time_order(self) -> None:
        """Sort the passes by exit time; passes of the same exit time stay in the order they came."""
        if self.unsorted:
            order = sorted(range(len(self.exit_ns)), key=self.exit_ns.__getitem__)
            self.exit_ns = [self.exit_ns[i] for i in order]
            self.mac = [self.mac[i] for i in order]
            self.sequence = [self.sequence[i] for i in order]
            self.unsorted = False

    def trend(self, budget: int) -> dict:
        """The MAC of every valid pass against its exit time [s since the epoch], decimated to ``budget``."""
        self._in_time_order()
        idx = decimate(len(self.mac), self.mac, budget)
        return {"x": [seconds(self.exit_ns[i]) for i in idx], "mac": [self.mac[i] for i in idx],
                "sequence": [self.sequence[i] for i in idx], "valid_passes": len(self.mac),
                "records": self.count, "decimated": len(idx) < len(self.mac),
                # dates (UTC) when every stamp is a wall-clock one, else stream seconds (simulated time)
                "epoch": bool(self.exit_ns) and self.exit_ns[0] >= EPOCH_STAMPS_NS}

    def view(self, budget: int) -> dict:
        return {"bridge_id": self.bridge_id, "name": self.name_shown,
                "on_route": self.on_route, "threshold": self.threshold, "latest": self.latest,
                "shapes": self.shapes, "alarm": self.alarm, "refused": self.refused, "trend": self.trend(budget),
                "not_genuine": self.not_genuine}


def _summary(r: AssessmentRecord, verification) -> dict:
    return {"sequence": r.sequence, "state": r.state, "valid": r.valid, "mac_mean": r.mac_mean, "mac": list(r.mac),
            "threshold": r.threshold, "reason": r.reason, "stamp": stamp_text(r.exit_ns), "method": r.method,
            "baseline": r.baseline, "signature": verification.text, "signature_status": verification.status,
            "f1_hz": r.f1_hz, "speed_mps": r.speed_mps}


#: Most records one on-demand page of a bridge's records may hold.
MAX_RECORDS_PAGE = 500


def cursor_text(cursor: tuple[int, int] | None) -> str | None:
    """A history page cursor (exit time [ns], storage id) as the page passes it back ("EXIT_NS:ID")."""
    return None if cursor is None else f"{cursor[0]}:{cursor[1]}"


def parse_cursor(text: str) -> tuple[int, int] | None:
    """The cursor of ``cursor_text`` ('' : the newest page); InputError (one line) for anything else."""
    if not text:
        return None
    ns, _, rid = text.partition(":")
    if not (ns.isdigit() and rid.isdigit()):
        raise InputError(f"before={clean(text)[:80]!r}: not a page cursor EXIT_NS:ID")
    return int(ns), int(rid)


def read_page(location, bridge_id: str, before: str, limit: int) -> tuple[list[AssessmentRecord],
                                                                         tuple[int, int] | None]:
    """One page of a bridge's stored records from the history at ``location`` (newest first, older than the
    cursor text ``before``; '' = the newest) and the next page's cursor: one bounded query."""
    from bridge_monitor.history.location import open_reader

    cursor = parse_cursor(before)
    with open_reader(location) as db:
        return db.records_page(limit, cursor, bridge_id)


def _stamp(text) -> int:
    """An alarm's ``stamp_ns`` key-value as an integer (-1 when it is not one: a peer may send anything)."""
    try:
        return int(str(text))
    except ValueError:
        return -1


def _refusal(sequence, reason: str, source: str, stamp: str = "") -> dict:
    return {"sequence": sequence, "reason": clean(reason), "source": source, "stamp": stamp}


class DashboardState:
    """Everything the page shows. ``trend_points`` bounds the trend sent per bridge."""

    def __init__(self, trend_points: int = TREND_POINTS, stale_after: float = 5.0, keyring: Keyring | None = None,
                 route=None):
        """``route`` (``route.Route``): its bridges are listed (in its order, with their names) before any record."""
        self.keyring = keyring if keyring is not None else Keyring()
        self.route = route
        self.trend_points = trend_points
        self.stale_after = stale_after
        self.bridges: dict[str, BridgeState] = {}
        self.nodes: dict[str, dict] = {}  # status name -> last status and when it came
        self._seen: set = set()
        self._drops: dict = {}  # the last DROPS_KEPT drops' keys, oldest first (an ordered set)
        self._baselines = Baselines()
        for b in route.bridges if route is not None else ():
            self.bridges[b.id] = BridgeState(b.id, name=b.name, on_route=True)

    def bridge(self, bridge_id: str) -> BridgeState:
        if bridge_id not in self.bridges:
            self.bridges[bridge_id] = BridgeState(bridge_id)
        return self.bridges[bridge_id]

    def admits(self, r: AssessmentRecord) -> bool:
        """Whether a record counts as a result here (``signing.admitted``)."""
        return admitted(self.keyring.verify(r), self.keyring)

    def add_record(self, r: AssessmentRecord) -> dict | None:
        """A pass's record (from the history or the topic); None when already shown."""
        if _key(r) in self._seen:
            return None
        self._seen.add(_key(r))
        v = self.keyring.verify(r)
        if not admitted(v, self.keyring):
            return self._not_genuine(r, v)
        b = self.bridge(r.bridge_id)
        b.count += 1
        if b.latest_ns is None or r.exit_ns >= b.latest_ns:  # an older page of the history leaves the newest
            b.threshold = r.threshold
            b.latest, b.latest_ns = _summary(r, v), r.exit_ns
        event: dict = {"type": "record", "bridge_id": r.bridge_id, "name": b.name_shown, "latest": b.latest,
                       "threshold": b.threshold, "records": b.count}
        if r.valid:
            assert r.mac_mean is not None, "AssessmentRecord refuses a valid record without mac_mean"
            b.insert(r.exit_ns, float(r.mac_mean), r.sequence)
            if b.shapes_ns is None or r.exit_ns >= b.shapes_ns:  # shapes only of the newest: not of every page
                b.shapes, b.shapes_ns = shapes_view(r, self._baselines.shapes(r)), r.exit_ns
            event |= {"point": [seconds(r.exit_ns), float(r.mac_mean), r.sequence], "shapes": b.shapes}
        else:
            event["refused"] = self._refuse(b, _refusal(r.sequence, r.reason or "", "estimator",
                                                         stamp_text(r.exit_ns)))
        return event

    def _not_genuine(self, r: AssessmentRecord, v) -> dict:
        """A record that does not verify: listed as refused with what it claims, nowhere else."""
        mac = "-" if r.mac_mean is None else f"{r.mac_mean:.6f}"
        b = self.bridge(clean(r.bridge_id))
        b.not_genuine += 1
        entry = self._refuse(b, _refusal(r.sequence, f"{v.text}: claims {r.state}, MAC {mac}", "verifier",
                                         stamp_text(r.exit_ns)))
        return {"type": "refused", "bridge_id": b.bridge_id, "name": b.name_shown, "refused": entry,
                "not_genuine": b.not_genuine}

    def _refuse(self, b: BridgeState, entry: dict) -> dict:
        b.refused.append(entry)
        del b.refused[:-REFUSED_KEPT]
        return entry

    def add_drop(self, bridge_id: str, node: str, sequence, reason: str, run_id: str = "") -> dict | None:
        """A pass the sync node dropped (its /diagnostics ERROR status), shown once (per run: a restarted
        sync node numbers its passes from 1 again)."""
        key = (clean(run_id), bridge_id, node, clean(sequence), clean(reason))
        if key in self._drops:
            return None
        self._drops[key] = None
        if len(self._drops) > DROPS_KEPT:
            del self._drops[next(iter(self._drops))]
        b = self.bridge(bridge_id)
        entry = self._refuse(b, _refusal(clean(sequence), reason, node))
        return {"type": "refused", "bridge_id": bridge_id, "name": b.name_shown, "refused": entry}

    def receive_alarms(self, alarms: dict[str, dict]) -> tuple[list[dict], dict[str, dict]]:
        """An alarm message's states (``alarm_message.from_cdr``) from the topic: with ``verify_keys`` only the
        statuses signed by one of them count (``alarm_message.admitted_states``); the others are listed as
        refused, like records that do not verify. A status older than the one shown (a replayed message) is
        ignored. Returns (the events to push, the states that counted)."""
        kept, refused = admitted_states(alarms, self.keyring)
        events = [self._alarm_refused(bridge_id, alarms[bridge_id], why) for bridge_id, why in refused.items()]
        current = {bridge_id: a for bridge_id, a in kept.items() if not self._older(bridge_id, a)}
        change = self.set_alarms(current)
        return events + ([change] if change else []), current

    def _older(self, bridge_id: str, a: dict) -> bool:
        b = self.bridges.get(clean(bridge_id))
        shown = None if b is None or b.alarm is None else b.alarm.get("stamp_ns")
        new = a.get("stamp_ns")
        return shown is not None and new is not None and _stamp(new) < _stamp(shown)

    def _alarm_refused(self, bridge_id: str, a: dict, why: str) -> dict:
        b = self.bridge(clean(bridge_id))
        b.not_genuine += 1
        entry = self._refuse(b, _refusal(clean(a.get("sequence", "")), f"alarm {why}: claims {clean(a.get('state'))}",
                                         "verifier"))
        return {"type": "refused", "bridge_id": b.bridge_id, "name": b.name_shown, "refused": entry,
                "not_genuine": b.not_genuine}

    def set_alarms(self, alarms: dict[str, dict]) -> dict | None:
        """The states to show ({bridge: {"state", "sequence", ...}}); None when nothing changed."""
        changed = {}
        for bridge_id, a in alarms.items():
            view = {"state": clean(a.get("state", "")), "sequence": clean(a.get("sequence", "")),
                    "test": clean(a.get("test", ""))}
            if "stamp_ns" in a:
                view["stamp_ns"] = clean(a["stamp_ns"])
            b = self.bridge(clean(bridge_id))
            if b.alarm != view:
                b.alarm = changed[b.bridge_id] = view
        return {"type": "alarm", "alarms": changed} if changed else None

    def add_stored_alarms(self, alarms: list[dict]) -> None:
        """The history store's alarm changes (in time order): the last one per bridge counts."""
        for a in alarms:
            self.set_alarms({a["bridge_id"]: {"state": a["state"], "sequence": a["sequence"],
                                              "test": a["detail"].get("test", "")}})

    def heard(self, name: str, level: int, message: str, now: float) -> None:
        """A /diagnostics status of a node of this graph."""
        self.nodes[clean(name)] = {"level": int(level), "message": clean(message), "at": now}

    def health(self, now: float) -> dict:
        nodes = [{"name": name, "level": s["level"], "message": s["message"], "age_s": round(now - s["at"], 1),
                  "stale": now - s["at"] > self.stale_after} for name, s in sorted(self.nodes.items())]
        return {"type": "health", "stale_after_s": self.stale_after, "nodes": nodes}

    def order(self) -> list[str]:
        """The bridges as listed: the route's in its order, then any other (records of bridges not on it) by id."""
        on_route = [b for b, v in self.bridges.items() if v.on_route]  # entered first, in the route's order
        return on_route + sorted(b for b, v in self.bridges.items() if not v.on_route)

    def snapshot(self, now: float) -> dict:
        return {"type": "snapshot", "trend_points": self.trend_points,
                "route": None if self.route is None else self.route.name,
                "bridges": [self.bridges[b].view(self.trend_points) for b in self.order()],
                "health": self.health(now)}

    def records_page(self, bridge_id: str, records: list[AssessmentRecord], cursor: tuple[int, int] | None) -> dict:
        """An on-demand page of a bridge's stored records (newest first) as the page lists them, each with its
        signature status; ``next``: the cursor of the older page (None: none)."""
        return {"bridge_id": bridge_id, "records": [_summary(r, self.keyring.verify(r)) for r in records],
                "next": cursor_text(cursor)}

    def bridge_view(self, bridge_id: str) -> dict:
        """One bridge's view; InputError (one line) when it is neither on the route nor has any record."""
        if bridge_id not in self.bridges:
            if self.route is not None:
                self.route.bridge(bridge_id)  # raises: the route's one line with its ids
            raise InputError(f"no bridge with id {bridge_id!r} (known: {', '.join(self.order()) or 'none'})")
        return self.bridges[bridge_id].view(self.trend_points)
