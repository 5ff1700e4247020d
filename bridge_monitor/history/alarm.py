"""The per-bridge alarm: the multi-pass decision over each bridge's recent passes (core).

One low pass is no alarm. After every record, the bridge's last ``window`` records assessed against
the same baseline are decided together:

- with a learned baseline (its healthy MACs are known): ``estimation.decision.decide``, the one-sided
  Mann-Whitney test against the healthy MACs (``deviates`` at p < 0.05, ``consistent`` once the test
  has the power to see the minimal effect, else ``undetermined``);
- otherwise (sines, or a baseline of one assessment): the documented fallback
  ``estimation.statistics.summarise``, the one-sided t-test of the window's mean MAC against the
  threshold at 95 % (``undetermined`` below 2 valid passes or 95 % confidence).

Records of passes driven outside their baseline's conditions (state ``undetermined``) are left out of
the evidence (``estimation.conditions.evidence``): the detail counts them (``n_outside``, ``reason``).

When the baseline stores each healthy MAC's speed (``healthy_speeds_of``), the test is against the healthy
MACs of comparable speed (``estimation.comparable``), which needs each pass's measured speed: a record
does not carry it, so ``AlarmTracker.update`` takes it beside the record (the estimator node and
``assess --store`` give it). Records whose speed is not known (read back from a database, the fleet's)
are compared with every healthy MAC only when those are all at one speed; otherwise the decision is
``undetermined`` and its detail says why.

The alarm state of a bridge is that decision's state; an ``AlarmChange`` is returned only when it
differs from the bridge's previous state, so a change is logged and published once.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from bridge_monitor.errors import InputError

#: Records per bridge the decision looks at (the most recent ones, valid or not).
ALARM_WINDOW = 10
MAX_WINDOW = 1000
MANN_WHITNEY = "mann-whitney against the learned baseline's healthy MACs"
T_TEST = "t-test of the mean MAC against the threshold (no learned baseline)"


@dataclass(frozen=True)
class AlarmChange:
    bridge_id: str
    state: str  # consistent | deviates | undetermined
    previous: str | None  # None: the bridge's first state
    sequence: int  # the pass that changed it
    stamp_ns: int  # that pass's exit time
    detail: dict = field(default_factory=dict)  # test, n, n_invalid, mean, p_value or confidence, baseline_id, window

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def evaluate(records, healthy_macs=None, healthy_speeds=None, speeds=None) -> dict:
    """The decision over ``records`` (one bridge, one baseline): state and what it rests on.

    ``healthy_speeds``: the speed [m/s] of each healthy MAC (None: pooled); ``speeds``: each record's
    measured speed [m/s] or None, in order (None: none known)."""
    from bridge_monitor.estimation.conditions import evidence, excluded_reason
    from bridge_monitor.estimation.decision import decide  # scipy.stats: not for `bridge-monitor history --help`
    from bridge_monitor.estimation.statistics import summarise

    records = list(records)
    speed = dict(zip(map(id, records), speeds if speeds is not None else [None] * len(records), strict=True))
    kept, left_out = evidence(records)  # passes outside the baseline's conditions are no evidence
    macs = [r.mac_mean for r in kept if r.valid]
    n_invalid = len(kept) - len(macs)
    outside = {"n_outside": len(left_out), "reason": excluded_reason(left_out, len(macs))} if left_out else {}
    if healthy_macs is not None:
        d = decide(macs, healthy_macs, healthy_speeds=healthy_speeds,
                   speeds=[speed[id(r)] for r in kept if r.valid])
        by_speed = {} if healthy_speeds is None else {"reference": d.reference}
        if d.reason:  # no comparable reference (decide was given numbers: nothing left out there)
            by_speed["reason"] = "; ".join(str(r) for r in (outside.get("reason"), d.reason) if r)
        return {"state": d.state, "test": MANN_WHITNEY, "n": d.n, "n_invalid": n_invalid, "mean": d.mean,
                "p_value": d.p_value, "reference_n": d.reference_n} | outside | by_speed
    threshold = records[-1].threshold if records else None
    s = summarise(macs, records[-1].threshold) if records else None
    return {"state": s.state if s else "undetermined", "test": T_TEST, "n": len(macs), "n_invalid": n_invalid,
            "mean": s.mean if s else None, "confidence": s.confidence if s else None, "threshold": threshold} | outside


def healthy_macs_of(baseline) -> dict:
    """{baseline id: healthy MACs} of a learned baseline; {} for the sines or a baseline without them."""
    if baseline is None or baseline.healthy_macs is None:
        return {}
    return {baseline.id: [float(x) for x in baseline.healthy_macs]}


def healthy_speeds_of(baseline) -> dict:
    """{baseline id: the speed [m/s] of each healthy MAC} of a learned baseline that stores them; else {}."""
    speeds = getattr(baseline, "healthy_speeds", None)
    return {} if speeds is None else {baseline.id: [float(x) for x in speeds]}


class AlarmTracker:
    """Per-bridge windows of recent records and the last alarm state of each bridge."""

    def __init__(self, healthy_macs: dict | None = None, window: int = ALARM_WINDOW,
                 healthy_speeds: dict | None = None):
        if isinstance(window, bool) or not isinstance(window, int) or not 1 <= window <= MAX_WINDOW:
            raise InputError(f"alarm window: expected a whole number of passes in 1..{MAX_WINDOW}, got {window!r}")
        self.healthy_macs = dict(healthy_macs or {})  # baseline id -> healthy MACs of a learned baseline
        self.healthy_speeds = dict(healthy_speeds or {})  # baseline id -> each healthy MAC's speed [m/s]
        self.window = window
        self._recent: dict[str, deque] = {}
        self.states: dict[str, str] = {}

    def update(self, record, speed: float | None = None) -> AlarmChange | None:
        """Add a record (and its pass's measured speed [m/s], None: not known); the change of its bridge's alarm
        state, or None when the state stays."""
        recent = self._recent.setdefault(record.bridge_id, deque(maxlen=self.window))
        _push(recent, (record, speed))
        b = record.baseline_id
        detail = evaluate([r for r, _ in recent], self.healthy_macs.get(b), self.healthy_speeds.get(b),
                          [v for _, v in recent]) | {"baseline_id": b, "window": self.window}
        previous = self.states.get(record.bridge_id)
        if detail["state"] == previous:
            return None
        self.states[record.bridge_id] = detail["state"]
        return AlarmChange(record.bridge_id, detail["state"], previous, record.sequence, record.stamp_ns, detail)

    def resume(self, bridge_id: str, records, state: str | None) -> None:
        """Make ``records`` (oldest first) the bridge's window and ``state`` its last alarm state (None: none
        yet): what a database shared with other writers holds when this one stores its next record."""
        recent: deque = deque(maxlen=self.window)
        for r in records:
            _push(recent, (r, None))
        self._recent[bridge_id] = recent
        if state is None:
            self.states.pop(bridge_id, None)
        else:
            self.states[bridge_id] = state


def _push(recent: deque, item: tuple) -> None:
    """Append (record, speed); a record of another baseline than the last one's empties the window first."""
    if recent and recent[-1][0].baseline_id != item[0].baseline_id:
        recent.clear()  # another baseline: the earlier MACs are not comparable
    recent.append(item)


def alarm_series(records, healthy_macs=None, window: int = ALARM_WINDOW,
                 healthy_speeds=None) -> tuple[list[str], list[AlarmChange]]:
    """The alarm state after each record (in order) and the changes, as the estimator node computes them
    (the records' speeds are not known: see the module docstring)."""
    tracker = AlarmTracker(healthy_macs, window, healthy_speeds)
    states, changes = [], []
    for r in records:
        change = tracker.update(r)
        if change is not None:
            changes.append(change)
        states.append(tracker.states[r.bridge_id])
    return states, changes
