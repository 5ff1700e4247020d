"""The healthy MACs comparable with new passes by speed: the references of the single-pass threshold and of
the multi-pass decision (core: no rclpy).

An intact bridge's MAC depends on the convoy's speed, so new passes are judged against the healthy
(held-out) MACs of training passes driven at a similar speed, when the baseline stores each held-out
MAC's speed (``Baseline.healthy_speeds``). Two references, both in relative speed:

- the single-pass threshold of a pass at speed v is the order statistic (``order_statistic_threshold``)
  of the healthy MACs at speeds within v (1 +/- ``SPEED_WINDOW``); with fewer than the threshold
  needs (``minimum_passes``: 19 at 5 %), there is no threshold and the pass is ``undetermined``;
- the multi-pass decision over passes with speeds v_lo..v_hi tests them against two sides: the slower
  side, healthy MACs at v_lo (1 - ``SPEED_WINDOW``)..v_hi (1 + ``SAME_SPEED``), and the faster side,
  v_lo (1 - ``SAME_SPEED``)..v_hi (1 + ``SPEED_WINDOW``), and says ``deviates`` only when the new MACs
  are lower than both (an intersection-union test: its level is alpha when the healthy MAC between two
  training speeds lies within the range of the two, whichever way it depends on speed). A side with
  fewer than ``MIN_REFERENCE`` healthy MACs makes the decision ``undetermined`` with that reason (unless it
  holds every healthy MAC: that is the pooled reference, judged as before).

``SAME_SPEED`` is also the speed tolerance of the conditions check (``conditions.TOLERANCES``): speeds that close
count as the same speed. With every healthy MAC at one speed (a baseline of one convoy speed) both sides
and the threshold's window hold every healthy MAC, and the verdicts are those of the pooled baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Half-width of the speed window of comparable healthy MACs, relative to the new pass's speed.
SPEED_WINDOW = 0.10
#: Relative speed difference that counts as the same speed (also the conditions check's speed tolerance).
SAME_SPEED = 0.02
#: Fewest healthy MACs a side of the multi-pass decision needs (with 10, the test's power against the
#: minimal effect tends to 0.74 as new passes are added: fewer leaves it nearly blind).
MIN_REFERENCE = 10


@dataclass(frozen=True)
class Reference:
    """A set of comparable healthy MACs: which ones, and the speeds it was chosen for.

    Attributes
    ----------
    index : ndarray of int, shape (k,)
        Indices into the baseline's healthy MACs.
    low, high : float
        The speed range [m/s] a healthy MAC had to lie in.
    label : str
        What it is, for a reason or a summary ("slower side", "within 10 % of 10.50 m/s").
    """

    index: np.ndarray
    low: float
    high: float
    label: str

    def describe(self, total: int) -> str:
        """``<label>: k of N healthy MACs at low-high m/s``."""
        return f"{self.label}: {len(self.index)} of {total} healthy MACs at {self.low:.2f}-{self.high:.2f} m/s"


def _within(speeds: np.ndarray, low: float, high: float, label: str) -> Reference:
    return Reference(np.flatnonzero((speeds >= low) & (speeds <= high)), low, high, label)


def threshold_reference(healthy_speeds, speed: float) -> Reference:
    """The healthy MACs comparable with one pass at ``speed`` [m/s]: speeds within ``SPEED_WINDOW`` of it.

    Parameters
    ----------
    healthy_speeds : array_like, shape (N,)
        The speed [m/s] of each healthy MAC.
    speed : float
        The pass's measured speed [m/s].

    Returns
    -------
    Reference
    """
    s = np.asarray(healthy_speeds, dtype=float)
    return _within(s, speed * (1.0 - SPEED_WINDOW), speed * (1.0 + SPEED_WINDOW),
                   f"within {SPEED_WINDOW:.0%} of {speed:.2f} m/s")


def decision_sides(healthy_speeds, speeds) -> list[Reference]:
    """The slower and the faster side for new passes at ``speeds`` [m/s]; one when both hold the same MACs.

    Parameters
    ----------
    healthy_speeds : array_like, shape (N,)
        The speed [m/s] of each healthy MAC.
    speeds : array_like, shape (n,), n >= 1
        The new passes' measured speeds [m/s].

    Returns
    -------
    list of Reference
        [slower, faster], or [both] when they select the same healthy MACs.
    """
    s = np.asarray(healthy_speeds, dtype=float)
    lo, hi = float(np.min(speeds)), float(np.max(speeds))
    slower = _within(s, lo * (1.0 - SPEED_WINDOW), hi * (1.0 + SAME_SPEED), "slower side")
    faster = _within(s, lo * (1.0 - SAME_SPEED), hi * (1.0 + SPEED_WINDOW), "faster side")
    if np.array_equal(slower.index, faster.index):
        return [Reference(slower.index, slower.low, faster.high, "both sides")]
    return [slower, faster]


def one_speed(healthy_speeds) -> bool:
    """Whether every healthy MAC is at one speed (max <= min (1 + ``SAME_SPEED``)): passes whose speeds are not
    known (records) but which the conditions check accepted are then compared with all of them."""
    s = np.asarray(healthy_speeds, dtype=float)
    return bool(len(s)) and float(np.max(s)) <= float(np.min(s)) * (1.0 + SAME_SPEED)


def speed_bands(healthy_speeds, width: float = 2.0 * SAME_SPEED) -> list[np.ndarray]:
    """The healthy MACs grouped by speed for a report: from the slowest, each band holds the speeds up to
    (1 + ``width``) times its first one.

    Parameters
    ----------
    healthy_speeds : array_like, shape (N,)
        [m/s].
    width : float
        Relative width of a band.

    Returns
    -------
    list of ndarray of int
        Indices of each band's healthy MACs, slowest band first.
    """
    s = np.asarray(healthy_speeds, dtype=float)
    order = np.argsort(s, kind="stable")
    bands: list[list[int]] = []
    start = -np.inf
    for i in order:
        if s[i] > start * (1.0 + width):
            bands.append([])
            start = s[i]
        bands[-1].append(int(i))
    return [np.array(b, dtype=int) for b in bands]


def band_report(healthy_macs, healthy_speeds, threshold_at) -> list[dict]:
    """Per speed band (``speed_bands``) what a pass at its median speed is judged against.

    Parameters
    ----------
    healthy_macs, healthy_speeds : array_like, shape (N,)
        Healthy MACs and their speeds [m/s].
    threshold_at : callable
        ``Baseline.threshold_at``: speed -> (threshold, reference dict, reason or None).

    Returns
    -------
    list of dict
        ``speed_min_mps``, ``speed_max_mps``, ``healthy_macs`` (count), ``median_mac``, ``threshold`` (None:
        none at that speed), ``threshold_reason``, and ``decision_sides`` (count of each side of
        ``decision_sides`` for passes at the band's median speed).
    """
    macs, speeds = np.asarray(healthy_macs, dtype=float), np.asarray(healthy_speeds, dtype=float)
    out = []
    for band in speed_bands(speeds):
        v = float(np.median(speeds[band]))
        threshold, _, why = threshold_at(v)
        out.append({"speed_min_mps": float(speeds[band].min()), "speed_max_mps": float(speeds[band].max()),
                    "healthy_macs": len(band), "median_mac": float(np.median(macs[band])),
                    "threshold": None if why else threshold, "threshold_reason": why,
                    "decision_sides": [len(r.index) for r in decision_sides(speeds, [v])]})
    return out
