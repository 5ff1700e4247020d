"""The per-bridge alarm: the multi-pass decision over each bridge's recent passes (core).

One low pass is no alarm. After every record, the bridge's last ``window`` records assessed against
the same baseline are decided together, from the records alone (the live estimator and a database's
records give the same decision):

- with a learned baseline (its healthy MACs are known, a ``Reference``): ``estimation.decision.decide_against``,
  against the healthy passes: when every valid record is of the ``frequency`` method with an f1 and the baseline
  stores a healthy f1 distribution, the records' energy shares against every healthy share (``decide_share``,
  when all of them and the baseline carry shares) or their f1 against every healthy f1 (``decide_frequency``),
  ``deviates`` at p < 5e-4; else the one-sided Mann-Whitney test of their MACs (``deviates`` at p < 0.05);
  ``consistent`` once the test has the power to see the minimal effect, else ``undetermined``;
- otherwise (sines, or a baseline of one assessment): the documented fallback
  ``estimation.statistics.summarise``, the one-sided t-test of the window's mean MAC against the
  threshold at 95 % (``undetermined`` below 2 valid passes or 95 % confidence).

Records of passes driven outside their baseline's conditions (state ``undetermined``, with their reason) are
left out of the evidence (``estimation.conditions.evidence``): the detail counts them (``n_outside``,
``reason``). A ``frequency``-method record that is ``undetermined`` without a reason (one pass against too few
healthy f1, ``modal_frequency.judge``) is evidence: its f1 counts.

When the baseline stores each healthy MAC's speed, the MAC test is against the healthy MACs of comparable
speed (``estimation.comparable``), at each record's measured speed (``speed_mps``). Records without a speed
(stored before records carried it) are compared with every healthy MAC only when those are all at one speed;
otherwise the decision is ``undetermined`` and its detail says why.

The alarm state of a bridge is that decision's state; an ``AlarmChange`` is returned only when it
differs from the bridge's previous state, so a change is logged and published once.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

from bridge_monitor.errors import InputError

#: Records per bridge the decision looks at (the most recent ones, valid or not).
ALARM_WINDOW = 10
MAX_WINDOW = 1000
MANN_WHITNEY = "mann-whitney against the learned baseline's healthy MACs"
T_TEST = "t-test of the mean MAC against the threshold (no learned baseline)"
FREQUENCY_TEST = ("f1 against the learned baseline's healthy f1 (dispersion, raised, lowered; Bonferroni at 5e-4: "
                  "estimation.decision.decide_frequency)")
SHARE_TEST = ("energy share above 4.5 Hz against the learned baseline's healthy shares (a raised share at 5e-4: "
              "estimation.decision.decide_share)")


@dataclass(frozen=True)
class Reference:
    """What the alarm judges one learned baseline's records against (``decision.decide_against`` reads it).

    Attributes
    ----------
    healthy_macs : tuple of float, length m
        The baseline's held-out healthy MACs.
    healthy_speeds : tuple of float, length m, or None
        Each healthy MAC's measured speed [m/s]; None: not stored (the MACs are pooled).
    frequency : FrequencyReference or None
        The healthy f1 distribution (``estimation.modal_frequency``); None: not learned.
    """

    healthy_macs: tuple[float, ...]
    healthy_speeds: tuple[float, ...] | None = None
    frequency: Any = field(default=None, compare=False)

    @classmethod
    def of(cls, value) -> Reference:
        """A Reference as it is, or one of a list of healthy MACs (pooled, no frequency)."""
        return value if isinstance(value, Reference) else cls(tuple(float(x) for x in value))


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


def evaluate(records, reference=None) -> dict:
    """The decision over ``records`` (one bridge, one baseline): state and what it rests on.

    ``reference``: the learned baseline's ``Reference`` (or a Baseline: the same three fields; or its healthy
    MACs alone, pooled); None: the t-test fallback. Each record's f1 and speed are its own (``f1_hz``,
    ``speed_mps``)."""
    from bridge_monitor.estimation.conditions import evidence, excluded_reason
    from bridge_monitor.estimation.decision import (  # scipy: not for --help
        FREQUENCY_TEST_NAME,
        SHARE_TEST_NAME,
        decide_against,
    )
    from bridge_monitor.estimation.statistics import summarise

    records = list(records)
    if reference is not None:
        reference = reference if hasattr(reference, "healthy_macs") else Reference.of(reference)
        d = decide_against(records, reference)
        label = {FREQUENCY_TEST_NAME: FREQUENCY_TEST, SHARE_TEST_NAME: SHARE_TEST}.get(d.test)
        by_frequency = label is not None
        out = {"state": d.state, "test": label or MANN_WHITNEY, "n": d.n,
               "n_invalid": d.n_invalid, "mean": d.mean, "p_value": d.p_value, "reference_n": d.reference_n}
        out |= {"n_outside": d.n_outside} if d.n_outside else {}
        out |= {"reference": d.reference} if reference.healthy_speeds is not None and not by_frequency else {}
        return out | ({"reason": d.reason} if d.reason else {})
    kept, left_out = evidence(records)  # passes outside the baseline's conditions are no evidence
    macs = [r.mac_mean for r in kept if r.valid]
    outside = {"n_outside": len(left_out), "reason": excluded_reason(left_out, len(macs))} if left_out else {}
    threshold = records[-1].threshold if records else None
    s = summarise(macs, records[-1].threshold) if records else None
    return {"state": s.state if s else "undetermined", "test": T_TEST, "n": len(macs),
            "n_invalid": len(kept) - len(macs), "mean": s.mean if s else None,
            "confidence": s.confidence if s else None, "threshold": threshold} | outside


def references_of(*baselines) -> dict[str, Reference]:
    """{baseline id: Reference} of the learned baselines among ``baselines`` (their healthy MACs, the speeds when
    a baseline stores them, the healthy f1 distribution when it has one); the sines (None) and baselines without
    healthy MACs give nothing."""
    out = {}
    for b in baselines:
        if b is None or getattr(b, "healthy_macs", None) is None:
            continue
        speeds = getattr(b, "healthy_speeds", None)
        speeds = None if speeds is None else tuple(float(x) for x in speeds)
        out[b.id] = Reference(tuple(float(x) for x in b.healthy_macs), speeds, getattr(b, "frequency", None))
    return out


class AlarmTracker:
    """Per-bridge windows of recent records and the last alarm state of each bridge."""

    def __init__(self, references: dict | None = None, window: int = ALARM_WINDOW):
        """``references``: {baseline id: ``Reference``, or a list of healthy MACs} of the learned baselines."""
        if isinstance(window, bool) or not isinstance(window, int) or not 1 <= window <= MAX_WINDOW:
            raise InputError(f"alarm window: expected a whole number of passes in 1..{MAX_WINDOW}, got {window!r}")
        self.references = {k: Reference.of(v) for k, v in (references or {}).items()}
        self.window = window
        self._recent: dict[str, deque] = {}
        self.states: dict[str, str] = {}

    def update(self, record) -> AlarmChange | None:
        """Add a record; the change of its bridge's alarm state, or None when the state stays."""
        recent = self._recent.setdefault(record.bridge_id, deque(maxlen=self.window))
        _push(recent, record)
        b = record.baseline_id
        detail = evaluate(recent, self.references.get(b)) | {"baseline_id": b, "window": self.window}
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
            _push(recent, r)
        self._recent[bridge_id] = recent
        if state is None:
            self.states.pop(bridge_id, None)
        else:
            self.states[bridge_id] = state


def _push(recent: deque, record) -> None:
    """Append the record; a record of another baseline than the last one's empties the window first."""
    if recent and recent[-1].baseline_id != record.baseline_id:
        recent.clear()  # another baseline: the earlier MACs are not comparable
    recent.append(record)


def alarm_series(records, references=None, window: int = ALARM_WINDOW) -> tuple[list[str], list[AlarmChange]]:
    """The alarm state after each record (in order) and the changes, as the estimator node computes them."""
    tracker = AlarmTracker(references, window)
    states, changes = [], []
    for r in records:
        change = tracker.update(r)
        if change is not None:
            changes.append(change)
        states.append(tracker.states[r.bridge_id])
    return states, changes
