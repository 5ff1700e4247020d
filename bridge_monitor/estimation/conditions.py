"""The conditions a pass was driven under, the range a learned baseline covers, and the check of one against
the other (core: no rclpy).

A learned baseline's MAC distribution holds for passes like its training passes. A pass driven faster,
with heavier trucks or on a colder bridge can give lower MACs on an intact bridge, so its MAC is not
evidence against that distribution. Three conditions are known:

- ``speed`` [m/s]: measured from the pass itself (``convoy_speed``: the monitoring vehicles' tire-count
  distance over the bridge against time), so it is always checked;
- ``temperature`` [degC] (of the bridge) and ``truck_mass`` [kg] (mean over the convoy's trucks): the
  convoy's sensors do not measure them; they are given (a simulation knows them, a user types them) or
  unknown. An unknown condition is not checked, and the check says so.

A baseline stores the (min, max) of each condition over its training passes (speed always, temperature
and truck mass when every training pass had them). A pass is inside when each known condition lies in
that range widened by ``TOLERANCES``: speed and truck mass by a fraction of the range's ends
([min (1 - 2 %), max (1 + 2 %)] for speed, 5 % for truck mass), temperature by 2 degC. A pass outside is
``undetermined`` with the reason, never ``deviates``: ``judge`` marks its Assessment, and ``evidence``
keeps such passes out of the multi-pass decision.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from bridge_monitor.errors import InputError

from .comparable import SAME_SPEED

#: Condition name -> (JSON key, unit, tolerance, tolerance kind: "relative" of the range's ends or "absolute").
TOLERANCES: dict[str, tuple[str, str, float, str]] = {
    "speed": ("speed_mps", "m/s", SAME_SPEED, "relative"),
    "temperature": ("temperature_c", "degC", 2.0, "absolute"),
    "truck_mass": ("truck_mass_kg", "kg", 0.05, "relative"),
}
NAMES = tuple(TOLERANCES)
#: How a value of each condition is printed.
FORMATS = {"speed": ".2f", "temperature": ".1f", "truck_mass": ".0f"}
#: The state of a valid pass outside its baseline's conditions.
OUTSIDE_STATE = "undetermined"


@dataclass(frozen=True)
class Conditions:
    """One pass's conditions; None where unknown.

    Attributes
    ----------
    speed : float or None
        Mean convoy speed over the bridge [m/s].
    temperature : float or None
        Bridge temperature [degC].
    truck_mass : float or None
        Mean mass of the convoy's trucks [kg].
    """

    speed: float | None = None
    temperature: float | None = None
    truck_mass: float | None = None

    def to_dict(self) -> dict:
        """{JSON key: value or None} for every condition."""
        return {TOLERANCES[n][0]: getattr(self, n) for n in NAMES}


def convoy_speed(pass_data) -> float | None:
    """Mean speed of the monitoring vehicles over the bridge [m/s], from their own tire counters.

    Each vehicle's speed is (d_exit - d_entry) / (t_exit - t_entry) over its first and last samples with
    ``bridge_start <= distance <= bridge_end``; the convoy's is the mean over the vehicles that have two
    such samples.

    Parameters
    ----------
    pass_data : PassData
        Stamps [s], distances [m] in the frame of ``bridge_start``.

    Returns
    -------
    float or None
        None when no vehicle has two samples on the bridge, or a vehicle's time span there is not positive.
    """
    speeds = []
    for rec in pass_data.vehicles:
        d = np.asarray(rec.distance, dtype=float)
        on = np.flatnonzero((d >= pass_data.bridge_start) & (d <= pass_data.bridge_end))
        if len(on) < 2:
            continue
        dt = float(rec.stamps[on[-1]] - rec.stamps[on[0]])
        if not dt > 0.0:
            return None
        speeds.append((d[on[-1]] - d[on[0]]) / dt)
    return float(np.mean(speeds)) if speeds else None


def pass_conditions(pass_data, temperature: float | None = None, truck_mass: float | None = None) -> Conditions:
    """The pass's measured speed (``convoy_speed``) with the given temperature [degC] and truck mass [kg]."""
    return Conditions(convoy_speed(pass_data), _known(temperature), _known(truck_mass))


def _known(v) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


@dataclass(frozen=True)
class Coverage:
    """The conditions a baseline was learned under: {condition name: (min, max)} over its training passes.

    A condition missing from ``ranges`` is not covered: a pass's value for it is not checked.
    """

    ranges: dict[str, tuple[float, float]]

    def bounds(self, name: str) -> tuple[float, float]:
        """The range of ``name`` widened by its tolerance (``TOLERANCES``), in its unit."""
        lo, hi = self.ranges[name]
        _, _, tol, kind = TOLERANCES[name]
        if kind == "relative":
            return lo - tol * abs(lo), hi + tol * abs(hi)
        return lo - tol, hi + tol

    def lines(self) -> list[str]:
        """One line per condition: the learned range and the accepted one, or that it is not checked."""
        out = []
        for name in NAMES:
            unit, tol, kind = TOLERANCES[name][1:]
            if name not in self.ranges:
                out.append(f"{name}: any (not known for every training pass: not checked)")
                continue
            (lo, hi), (a, b), f = self.ranges[name], self.bounds(name), FORMATS[name]
            widen = f"{tol:g} {unit}" if kind == "absolute" else f"{tol:.0%}"
            out.append(f"{name}: {lo:{f}}..{hi:{f}} {unit} learned; passes within {a:{f}}..{b:{f}} {unit} "
                       f"(+/- {widen}) are judged")
        return out

    def to_dict(self) -> dict:
        """JSON form: {JSON key: {min, max, tolerance, tolerance_kind}} for each covered condition."""
        out = {}
        for name, (lo, hi) in self.ranges.items():
            key, _, tol, kind = TOLERANCES[name]
            out[key] = {"min": lo, "max": hi, "tolerance": tol, "tolerance_kind": kind}
        return out

    @classmethod
    def from_dict(cls, doc, where: str) -> Coverage:
        """Read ``to_dict``'s form (the stored tolerance is the documented one; the rule is the code's).

        Raises
        ------
        InputError
            One line naming ``where`` and the key.
        """
        if not isinstance(doc, dict):
            raise InputError(f"{where}: conditions must be a mapping, got {doc!r}")
        keys = {TOLERANCES[n][0]: n for n in NAMES}
        ranges = {}
        for key, value in doc.items():
            if key not in keys:
                raise InputError(f"{where}: unknown condition conditions.{key} (known: {', '.join(keys)})")
            pair = [value.get(k) if isinstance(value, dict) else None for k in ("min", "max")]
            nums = [float(v) for v in pair if isinstance(v, (int, float)) and not isinstance(v, bool)]
            if len(nums) != 2 or not all(math.isfinite(v) for v in nums) or nums[0] > nums[1]:
                raise InputError(f"{where}: conditions.{key} needs finite numbers min <= max, got {value!r}")
            ranges[keys[key]] = (nums[0], nums[1])
        return cls(ranges)


def coverage_of(conditions) -> Coverage:
    """The range of each condition over training passes' Conditions; a condition unknown for any pass is left out.

    Parameters
    ----------
    conditions : iterable of Conditions

    Returns
    -------
    Coverage
    """
    conditions = list(conditions)
    ranges = {}
    for name in NAMES:
        values = [getattr(c, name) for c in conditions]
        if values and all(v is not None for v in values):
            ranges[name] = (float(min(values)), float(max(values)))
    return Coverage(ranges)


def check(coverage: Coverage | None, conditions: Conditions) -> dict:
    """What the check of a pass's conditions against a baseline's coverage found.

    Parameters
    ----------
    coverage : Coverage or None
        None: the baseline records no conditions (the sines, an assessment, an older learned baseline).
    conditions : Conditions

    Returns
    -------
    dict
        ``pass``: the pass's conditions (``Conditions.to_dict``); ``checked``: the names checked;
        ``not_checked``: {name: why}; ``outside``: one reason per condition outside the coverage
        ("speed 11.00 m/s outside the baseline's 9.80-10.20 m/s").
    """
    checked, not_checked, outside = [], {}, []
    for name in NAMES:
        value = getattr(conditions, name)
        if coverage is None:
            not_checked[name] = "the baseline records no conditions"
        elif value is None:
            not_checked[name] = "not known for this pass"
        elif name not in coverage.ranges:
            not_checked[name] = "the baseline does not record it"
        else:
            checked.append(name)
            lo, hi = coverage.bounds(name)
            if not lo <= value <= hi:
                unit, f = TOLERANCES[name][1], FORMATS[name]
                outside.append(f"{name} {value:{f}} {unit} outside the baseline's {lo:{f}}-{hi:{f}} {unit}")
    return {"pass": conditions.to_dict(), "checked": checked, "not_checked": not_checked, "outside": outside}


def judge(assessment, baseline, conditions: Conditions):
    """The Assessment with its conditions checked against ``baseline``'s (the one conditions check).

    Every place that gives a verdict on a pass calls this (``route_baselines.BridgeBaselines.assess``, through
    ``assessing.assessor.Assessor`` for ``assess``, the estimator node, the fleet and ``assess --route``).
    A valid pass outside the baseline's conditions becomes ``undetermined`` with the reason; its MAC is kept.
    When the baseline stores each healthy MAC's speed and the pass is judged by the baseline's learned
    threshold, that threshold becomes the one of the healthy MACs at a similar speed
    (``Baseline.threshold_at``, recorded as ``conditions["reference"]``); with too few of them the pass is
    ``undetermined`` with that reason. A pass judged by its frequency (``frequency["used"]``, the ``frequency``
    method) keeps its threshold: the MAC does not decide it. An invalid pass is returned as is.

    Parameters
    ----------
    assessment : Assessment
    baseline : Baseline or None
        None: the sines (no conditions).
    conditions : Conditions

    Returns
    -------
    Assessment
        A copy with ``conditions`` (``check``'s dict, plus ``reference`` when judged by speed), ``threshold``
        and, when outside, ``reason``.
    """
    if not assessment.valid:
        return assessment
    found = check(getattr(baseline, "conditions", None), conditions)
    threshold = assessment.threshold
    by_frequency = bool(assessment.frequency and assessment.frequency.get("used"))  # the MAC threshold is not used
    if (not found["outside"] and not by_frequency and conditions.speed is not None and baseline is not None
            and getattr(baseline, "healthy_speeds", None) is not None and threshold == baseline.threshold):
        threshold, found["reference"], why = baseline.threshold_at(conditions.speed)
        if why:
            found["outside"].append(why)
    reason = "; ".join(found["outside"]) or assessment.reason
    return dataclasses.replace(assessment, conditions=found, reason=reason, threshold=threshold)


def evidence(items) -> tuple[list, list[str]]:
    """The items that count as multi-pass evidence, and the reasons of those left out.

    An item whose ``state`` is ``undetermined`` because its pass lies outside its baseline's conditions
    (``judge``; an Assessment's ``outside_conditions``, a record's ``reason``, which such a pass always carries)
    is left out with its ``reason``; every other item (plain numbers, Assessments, records) is kept, also a pass
    that is ``undetermined`` only because the frequency cannot judge one pass alone against too few healthy f1
    (``modal_frequency.judge``: no reason, several passes decide).

    Parameters
    ----------
    items : iterable of Assessment, AssessmentRecord or float

    Returns
    -------
    (kept, reasons) : list and list of str
    """
    kept, reasons = [], []
    for item in items:
        outside = getattr(item, "outside_conditions", getattr(item, "reason", None) is not None)
        if getattr(item, "state", None) == OUTSIDE_STATE and outside:
            reasons.append(f"pass {getattr(item, 'sequence', '?')}: {item.reason}")
        else:
            kept.append(item)
    return kept, reasons


def excluded_reason(reasons: list[str], remaining: int) -> str | None:
    """One line for the passes ``evidence`` left out (None: none); says when none remain."""
    if not reasons:
        return None
    head = (f"all {len(reasons)} passes are outside the baseline's conditions" if remaining == 0
            else f"{len(reasons)} passes outside the baseline's conditions left out")
    return f"{head} ({reasons[0]}{'; ...' if len(reasons) > 1 else ''})"


def measured_speed(item) -> float | None:
    """The measured speed [m/s] of a pass: the one ``judge`` stored in an Assessment
    (``conditions["pass"]["speed_mps"]``), or a record's ``speed_mps``; None when not known (not checked, a
    plain number, a record from before speeds were recorded)."""
    c = getattr(item, "conditions", None)
    v = (c.get("pass") or {}).get("speed_mps") if isinstance(c, dict) else getattr(item, "speed_mps", None)
    return None if v is None else float(v)
