"""``bridge-monitor history``: list the stored assessments, the alarm state per bridge, and plot the MAC trend."""

from __future__ import annotations

import math
from datetime import datetime, timezone

from bridge_monitor.cli.common import add_verify_key_argument, keyring_from_args, print_json
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.history.alarm import ALARM_WINDOW, MAX_WINDOW
from bridge_monitor.records.record import bridge_name, stamp_text


def register(sub) -> None:
    p = sub.add_parser("history", help="list stored assessments and the alarm state per bridge; plot the MAC trend",
                       description="Reads a history database written by the estimator node (history parameter) "
                                   "or by 'assess --history'. docs/history.md.")
    p.add_argument("file", metavar="FILE|URL", help="history database: an SQLite file or a PostgreSQL URL "
                                                    "(postgresql://user@host:port/db)")
    p.add_argument("--bridge", metavar="ID", help="only this bridge")
    p.add_argument("--since", metavar="T", help="only passes that left the bridge at or after T: an ISO 8601 date "
                                                "or time (UTC unless it gives a zone) or stamp seconds, e.g. 12.5")
    p.add_argument("--json", action="store_true", help="print the records, the alarm changes and states as JSON")
    p.add_argument("--alarm-window", type=int, metavar="N",
                   help="passes per bridge the alarm decides over (default: the window of the bridge's logged "
                        f"alarms, as the node used it, else {ALARM_WINDOW})")
    p.add_argument("--plot", metavar="FILE.png", help="draw the MAC trend per bridge with threshold and alarm band")
    add_verify_key_argument(p, "the stored records (with a key, the alarm and the plot count only those that "
                               "verify)")
    p.set_defaults(func=run)


def parse_since(text: str) -> int:
    """--since as integer ns: stamp seconds (a number >= 0) or an ISO 8601 date/time."""
    try:
        seconds = float(text)
    except ValueError:
        seconds = None
    if seconds is not None:
        if not (math.isfinite(seconds) and seconds >= 0):
            raise BridgeMonitorError(f"--since {text!r}: give stamp seconds >= 0 or an ISO 8601 date/time")
        return round(seconds * 1e9)
    try:
        t = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise BridgeMonitorError(f"--since {text!r} is neither stamp seconds nor an ISO 8601 date/time "
                                 "(e.g. 2026-05-01 or 2026-05-01T08:00:00Z)") from None
    if t.tzinfo is None:
        t = t.replace(tzinfo=timezone.utc)
    return round(t.timestamp()) * 10**9 + t.microsecond * 1000


def _line(r, alarm: str, verification) -> str:
    mac = "-" if r.mac_mean is None else f"{r.mac_mean:.6f}"
    tail = f"  {r.reason}" if not r.valid else ""
    return (f"{stamp_text(r.exit_ns):>22}  {r.bridge_id:<12} pass {r.sequence:<5} {r.state:<10} MAC {mac:>8}  "
            f"threshold {r.threshold:.4f}  alarm {alarm}  {verification.text}{tail}")


#: The alarm column of a record the verifier does not admit (it is not part of the alarm).
NOT_COUNTED = "not counted"


def _by_bridge(records, references, admitted, logged, window: int | None) -> dict:
    """Per bridge: its records, the alarm state after each (NOT_COUNTED for the records not admitted) and the
    changes; the alarm is decided over the admitted records only, with ``window`` or the logged one."""
    from bridge_monitor.history.alarm import alarm_series

    out = {}
    for bridge in sorted({r.bridge_id for r in records}):
        mine = [r for r in records if r.bridge_id == bridge]
        counted = [r for r in mine if admitted(r)]
        size = _logged_window(logged, bridge) if window is None else window
        states, changes = alarm_series(counted, references, size)
        it = iter(states)
        out[bridge] = (mine, [next(it) if admitted(r) else NOT_COUNTED for r in mine], changes,
                       states[-1] if states else "none")
    return out


def _logged_window(logged, bridge: str) -> int:
    """The window of the bridge's last logged alarm change (the one the node decided with), else the default."""
    windows = [a["detail"].get("window") for a in logged
               if a["bridge_id"] == bridge and isinstance(a.get("detail"), dict)]
    windows = [w for w in windows if isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WINDOW]
    return windows[-1] if windows else ALARM_WINDOW


def run(args) -> int:
    from bridge_monitor.history.location import open_reader, redact
    from bridge_monitor.records.signing import admitted

    since = parse_since(args.since) if args.since is not None else None
    keyring = keyring_from_args(args)
    with open_reader(args.file) as db:
        # the alarm needs the window before --since: decide over every record, then filter
        records = db.records(args.bridge)
        references, logged = db.references(), db.alarms(args.bridge, since)
        every_logged = db.alarms(args.bridge, None) if since is not None else logged
    checked = {id(r): keyring.verify(r) for r in records}
    groups = _by_bridge(records, references, lambda r: admitted(checked[id(r)], keyring), every_logged,
                        args.alarm_window)
    keep = (lambda r: True) if since is None else (lambda r: r.exit_ns >= since)
    if args.plot:
        from bridge_monitor.history.plot import plot_trend

        pairs = {b: [(r, s) for r, s in zip(rs, st, strict=True) if keep(r) and s != NOT_COUNTED]
                 for b, (rs, st, _, _) in groups.items()}
        shown = {b: ([r for r, _ in ps], [s for _, s in ps]) for b, ps in pairs.items()}
        shown = {b: v for b, v in shown.items() if v[0]}
        if not shown:
            raise BridgeMonitorError(f"history {redact(args.file)}: no records to plot")
        plot_trend(shown, args.plot)
    if args.json:
        print_json(_json(groups, keep, logged, checked))
        return 0
    for bridge, (rs, states, _, last) in groups.items():
        mine = [(r, s) for r, s in zip(rs, states, strict=True) if keep(r)]
        flagged = sum(s == NOT_COUNTED for s in states)
        extra = f"; {flagged} not verified, not counted" if flagged else ""
        print(f"{bridge_name(bridge)}: {len(mine)} records, alarm {last} ({len(rs)} passes in the database{extra})")
        for r, s in mine:
            print("  " + _line(r, s, checked[id(r)]))
    if not groups:
        print(f"history {redact(args.file)}: no records")
    return 0


def _json(groups, keep, logged, checked) -> dict:
    from bridge_monitor.history.store import SCHEMA_VERSION

    records = sorted((r for rs, _, _, _ in groups.values() for r in rs if keep(r)), key=lambda r: r.exit_ns)
    return {
        "schema_version": SCHEMA_VERSION,
        "records": [r.to_dict() for r in records],
        "verification": [checked[id(r)].to_dict() for r in records],  # one per record, in the same order
        "alarm": {b: {"state": last, "changes": [c.to_dict() for c in ch]}
                  for b, (_, _, ch, last) in groups.items()},
        "logged_alarms": logged,
    }
