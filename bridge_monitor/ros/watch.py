"""A terminal dashboard: subscribes to ``/diagnostics`` of one graph and prints
one line per pass (scenario, MAC per mode, mean, state) or per dropped pass (vehicle, reason).

It also prints one ``record`` line per ``bridge_monitor/assessment`` record with its verification
(``signing.Keyring``): "signed (key id)", "unsigned" or "FORGED (...)". /diagnostics is open to any
peer; a signed record is what a verifier can trust (docs/security.md). Record lines do not count
towards ``count``.

Used by ``bridge-monitor watch`` and by the demo's fourth process. /diagnostics is shared by all
graphs on a domain; statuses are kept when their node's namespace equals ``namespace``.
"""

from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.msgs import record_message
from bridge_monitor.records.record import stamp_text
from bridge_monitor.records.signing import Keyring
from bridge_monitor.ros.diagnostics import ERROR, level_of, values_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos


def _node_namespace(status_name: str) -> tuple[str, str]:
    """'g1/estimator: estimate' -> ('/g1', 'estimator')."""
    path = status_name.split(": ", 1)[0]
    ns, _, node = path.rpartition("/")
    return "/" + ns.strip("/"), node


def normalise_namespace(ns: str) -> str:
    return "/" + ns.strip("/")


#: Longest value text shown; /diagnostics is open to any peer, so its strings are bounded and made one line.
_MAX_TEXT = 200
#: Sequence numbers remembered (seen lines, scenario names): a peer publishing endless new numbers
#: must not grow the dashboard's memory without bound.
_MAX_REMEMBERED = 10_000


def clean_text(text) -> str:
    """A peer's string as one printable line of at most ``_MAX_TEXT`` characters (no forged extra lines)."""
    t = "".join(c if c.isprintable() else " " for c in str(text))
    return t if len(t) <= _MAX_TEXT else t[:_MAX_TEXT] + "..."


def parse_int(text) -> int | None:
    try:
        return int(text)
    except (TypeError, ValueError):
        return None


def parse_float(text) -> float | None:
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def show_value(text, fmt: str) -> str:
    """``text`` formatted as a number, or shown as what it is: ``?'text'`` when it does not parse."""
    v = parse_float(text)
    return format(v, fmt) if v is not None else f"?{clean_text(text)!r}"


def _mode_number(key: str) -> int:
    n = parse_int(key.rsplit("_", 1)[1])
    return n if n is not None else 1 << 30  # unparsable mode keys sort last


def _sequence_key(text):
    """The dedupe / scenario key of a status's ``sequence``: its integer, else its cleaned text."""
    n = parse_int(text)
    return n if n is not None else clean_text(text)


def _unparsed(vals: dict, key, numbers: dict) -> dict[str, str]:
    """Fields that should be numbers but are not, as cleaned text (shown, never dropped)."""
    out = {} if isinstance(key, int) else {"sequence": clean_text(vals["sequence"])}
    out |= {clean_text(k): clean_text(vals[k]) for k, v in numbers.items() if v is None}
    return out


def _run(vals: dict) -> str:
    """The sync node's run named by a status ('' when it names none: nodes before run ids)."""
    return clean_text(vals.get("run_id", ""))


def missing_before(last: int | None, sequence) -> tuple[int, int] | None:
    """Pass sequences are consecutive, so a result for ``sequence`` after ``last`` (the highest seen)
    means ``last + 1 .. sequence - 1`` never arrived (lost on the link, or dropped where this dashboard
    cannot see the reason): that range, or None."""
    if last is None or not isinstance(sequence, int) or sequence <= last + 1:
        return None
    return last + 1, sequence - 1


def _remember(store: dict, key, value) -> None:
    store[key] = value
    while len(store) > _MAX_REMEMBERED:
        del store[next(iter(store))]


def record_line(rec, verification, as_json: bool) -> str:
    """The printed line of an assessment record and its verification."""
    if as_json:
        return json.dumps({"kind": "record", "bridge_id": clean_text(rec.bridge_id), "sequence": rec.sequence,
                           "state": rec.state, "mac_mean": rec.mac_mean, "mac": list(rec.mac),
                           "stamp_ns": rec.exit_ns, "verification": verification.to_dict(),
                           "wall_time": time.time()})  # fmt: skip
    mac = "-" if rec.mac_mean is None else f"{rec.mac_mean:.6f}"
    return (f"record {clean_text(rec.bridge_id)} pass {rec.sequence}  {stamp_text(rec.exit_ns)}  {rec.state}  "
            f"MAC {mac}  {verification.text}")


class WatchNode(Node):
    def __init__(self, namespace: str = "/", as_json: bool = False, out=None, keyring=None):
        ns = normalise_namespace(namespace)
        super().__init__("watch", namespace=ns)
        self.ns = ns
        self.as_json = as_json
        self.out = out or sys.stdout
        self.scenarios: dict = {}  # sequence key -> scenario name
        self.lines = 0
        self.last_sequence: int | None = None  # highest pass sequence printed in the current run (gaps reported)
        self.run_id: str | None = None  # the sync node's run of the last line ("" from nodes without run ids)
        self._runs: dict = {}  # run id -> highest sequence printed in it
        self._seen: dict = {}  # (kind, run id, sequence key) -> None, oldest first
        self._pending: list[tuple[float, str, object, dict]] = []  # lines waiting for their scenario name
        self.create_timer(0.2, self._flush)
        self.keyring = keyring if keyring is not None else Keyring()
        self.records: list = []  # (record, verification) of the last records, for tests and tools
        self.create_subscription(JointState, record_message.TOPIC, self._on_record, result_qos(reader=True), raw=True)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, diagnostics_qos())

    def _on_record(self, raw: bytes) -> None:
        try:
            rec = record_message.from_cdr(raw)
        except BridgeMonitorError as exc:
            line = (json.dumps({"kind": "bad_record", "reason": clean_text(exc), "wall_time": time.time()})
                    if self.as_json else f"record ?  unreadable: {clean_text(exc)}")
            print(line, file=self.out, flush=True)
            return
        v = self.keyring.verify(rec)
        self.records.append((rec, v))
        del self.records[:-_MAX_REMEMBERED]
        print(record_line(rec, v, self.as_json), file=self.out, flush=True)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            ns, _ = _node_namespace(st.name)
            if ns != self.ns:
                continue
            task = st.name.split(": ", 1)[-1]
            vals = values_of(st)
            if task == "pass" and "scenario" in vals and "sequence" in vals:
                _remember(self.scenarios, _sequence_key(vals["sequence"]), clean_text(vals["scenario"]))
            elif task == "estimate" and "sequence" in vals:
                self._line("estimate", st, vals)
            elif task == "pass" and level_of(st) == level_of_error() and "reason" in vals and "sequence" in vals:
                self._line("dropped", st, vals)

    def _line(self, kind: str, st, vals: dict) -> None:
        key = (kind, _run(vals), _sequence_key(vals["sequence"]))
        if key in self._seen:  # the nodes repeat their last status periodically; a restarted sync starts a run
            return
        _remember(self._seen, key, None)
        if len(self._pending) < _MAX_REMEMBERED:
            self._pending.append((time.monotonic(), kind, st, vals))
        self._flush()

    def _flush(self) -> None:
        """Print pending lines once the simulator named their scenario (or after 2 s without)."""
        now = time.monotonic()
        while self._pending:
            t, kind, st, vals = self._pending[0]
            if _sequence_key(vals["sequence"]) not in self.scenarios and now - t < 2.0:
                return
            self._pending.pop(0)
            self._print(kind, st, vals)

    def _record(self, kind: str, st, vals: dict) -> dict:
        """The printed line's fields; values that do not parse are None in numbers and kept in ``unparsed``."""
        key = _sequence_key(vals["sequence"])
        mode_keys = sorted((k for k in vals if k.startswith("mac_mode_")), key=_mode_number)
        numbers = {k: parse_float(vals[k]) for k in [*mode_keys, "mac_mean"] if k in vals and vals[k] != ""}
        return {
            "kind": kind,
            "sequence": key if isinstance(key, int) else None,
            "run_id": _run(vals),
            "scenario": self.scenarios.get(key, "?"),
            "state": clean_text(vals.get("state", "dropped")),
            "mac": [numbers[k] for k in mode_keys if k in numbers],
            "mac_mean": numbers.get("mac_mean"),
            "reason": clean_text(vals.get("reason", "")),
            "vehicle": clean_text(vals.get("vehicle", "")),
            "wall_time": time.time(),
            "level": level_of(st),
            "unparsed": _unparsed(vals, key, numbers),
        }

    def _report_gap(self, sequence, run: str) -> None:
        """Print one ``missing`` line for the pass sequences of ``run`` skipped before ``sequence``. Each run
        numbers its passes from 1, so a new run after another one misses the passes before its first line."""
        if run != self.run_id:
            self.last_sequence = self._runs.get(run, None if self.run_id is None else 0)
            self.run_id = run
        gap = missing_before(self.last_sequence, sequence)
        if isinstance(sequence, int):
            self.last_sequence = max(sequence, self.last_sequence if self.last_sequence is not None else sequence)
            _remember(self._runs, run, self.last_sequence)
        if gap is None:
            return
        first, end = gap
        if self.as_json:
            line = json.dumps({"kind": "missing", "first": first, "last": end, "count": end - first + 1,
                               "run_id": run, "wall_time": time.time()})  # fmt: skip
        else:
            span = f"{first}" if first == end else f"{first}-{end}"
            line = f"pass {span}  MISSING  no result received ({end - first + 1} pass(es))"
        print(line, file=self.out, flush=True)

    def _print(self, kind: str, st, vals: dict) -> None:
        rec = self._record(kind, st, vals)
        self._report_gap(rec["sequence"], rec["run_id"])
        seq = f"{rec['sequence']:3d}" if rec["sequence"] is not None else f"?{clean_text(vals['sequence'])!r}"
        scenario = rec["scenario"]
        self.lines += 1
        if self.as_json:
            line = json.dumps(rec)
        elif kind == "dropped":
            line = f"pass {seq}  {scenario:16s}  DROPPED  {rec['reason']}"
        elif "mac_mean" not in vals or vals["mac_mean"] == "":
            line = f"pass {seq}  {scenario:16s}  {rec['state']}: {rec['reason']}"
        else:
            modes = sorted((k for k in vals if k.startswith("mac_mode_")), key=_mode_number)
            per = " ".join(show_value(vals[k], ".6f") for k in modes)
            line = f"pass {seq}  {scenario:16s}  MAC per mode [{per}]  mean {show_value(vals['mac_mean'], '.6f')}  "
            line += rec["state"]
        print(line, file=self.out, flush=True)


def level_of_error() -> int:
    return ERROR[0] if isinstance(ERROR, (bytes, bytearray)) else int(ERROR)


def _until(count: int, timeout: float):
    """The watch loop: until ``count`` pass lines (0 = forever), ``timeout`` s (0 = none) or a signal;
    exit code 1 when the timeout expired first."""

    def spin(node: WatchNode, runner) -> int:
        end = time.monotonic() + timeout if timeout > 0 else None
        while not runner.stopped and not (count and node.lines >= count):
            if end is not None and time.monotonic() > end:
                return 1
            runner.spin_for(0.1)
        return 0

    return spin


def run(namespace: str = "/", count: int = 0, timeout: float = 0.0, as_json: bool = False, keyring=None) -> int:
    """Watch until ``count`` pass lines (0 = forever), ``timeout`` s (0 = none), or SIGINT/SIGTERM.
    Returns 0, or 1 when the timeout expired before ``count`` lines."""
    from bridge_monitor.ros.runtime import run_main

    exe = "bridge-monitor"
    make = lambda: WatchNode(namespace, as_json, keyring=keyring)  # noqa: E731
    return run_main(exe, make, None, [exe], spin=_until(count, timeout))
