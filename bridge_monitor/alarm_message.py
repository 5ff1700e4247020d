"""The ``bridge_monitor/alarm`` message: every bridge's alarm state as a diagnostic_msgs/DiagnosticArray (core).

Published (latched) once per alarm state change, ``history.alarm``. ``header.stamp`` = the exit time
of the pass that changed it; one DiagnosticStatus per bridge known so far (sorted by id):
``name`` = ``alarm``, ``hardware_id`` = the bridge id, ``level`` OK consistent / WARN undetermined /
ERROR deviates, ``message`` = the state, and key-values ``changed`` (``true`` for the bridge that
changed), ``previous``, ``sequence``, ``stamp_ns`` and the decision's detail (``test``, ``n``,
``n_invalid``, ``mean``, ``p_value`` or ``confidence``, ``baseline_id``). Floats use ``repr``.
"""

from __future__ import annotations

from bridge_monitor.errors import InputError
from bridge_monitor.messages import TYPESTORE

TOPIC = "bridge_monitor/alarm"
TYPE = "diagnostic_msgs/msg/DiagnosticArray"
LEVELS = {"consistent": 0, "undetermined": 1, "deviates": 2}


def _text(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def _status(change, changed: bool):
    T = TYPESTORE.types
    values = {"changed": changed, "previous": change.previous, "sequence": change.sequence,
              "stamp_ns": change.stamp_ns} | change.detail
    kvs = [T["diagnostic_msgs/msg/KeyValue"](key=k, value=_text(v)) for k, v in values.items()]
    return T["diagnostic_msgs/msg/DiagnosticStatus"](level=LEVELS[change.state], name="alarm",
                                                     message=change.state, hardware_id=change.bridge_id,
                                                     values=kvs)


def to_cdr(latest: dict, changed) -> bytes:
    """CDR bytes: ``latest`` maps bridge id -> its last AlarmChange; ``changed`` is the new one."""
    T = TYPESTORE.types
    sec, nsec = divmod(int(changed.stamp_ns), 1_000_000_000)
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id="")
    status = [_status(latest[b], b == changed.bridge_id) for b in sorted(latest)]
    return bytes(TYPESTORE.serialize_cdr(T[TYPE](header=header, status=status), TYPE))


def from_cdr(data) -> dict[str, dict]:
    """{bridge id: {"state", "level", key-values...}} of an alarm message."""
    try:
        msg = TYPESTORE.deserialize_cdr(bytes(data), TYPE)
    except Exception as exc:  # rosbags raises several kinds on truncated or garbage bytes
        raise InputError(f"alarm message: not a {TYPE} in CDR ({type(exc).__name__})") from None
    return {s.hardware_id: {"state": s.message, "level": int(s.level)}
            | {kv.key: kv.value for kv in s.values} for s in msg.status if s.name == "alarm"}
