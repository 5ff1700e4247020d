"""Missing samples: laser no-returns and out-of-band ranges, clipped accelerometer samples.

A laser gives +inf when nothing returns and -inf when the target is too close (REP-117); a range
outside the sensor's plausible band, or an accelerometer sample at or beyond its full scale (a
saturated MEMS part reads its full scale, not the acceleration), is not a measurement either. Such
samples are *missing*: each run of them is replaced by linear interpolation in time between its
valid neighbours when the run leaves at most ``max_gap_s`` without a measurement, and the pass is
refused otherwise. NaN is not a missing sample: it stays invalid (``validate_signals``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bridge_monitor.pass_data import PassData

from .synchronisation import crop_slice


class MissingSampleError(ValueError):
    """A run of missing samples too long to bridge; the message names vehicle, sample and gap."""


def laser_missing(laser_range: np.ndarray, min_range: float, max_range: float) -> np.ndarray:
    """Mask of laser samples that are not measurements: +-inf or outside [min_range, max_range] (NaN: not).

    Parameters
    ----------
    laser_range : ndarray, shape (n,)
        [m].
    min_range, max_range : float
        The sensor's band [m].

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    r = np.asarray(laser_range, dtype=float)
    return np.isinf(r) | (r < min_range) | (r > max_range)


def accel_missing(specific_force: np.ndarray, full_scale: float) -> np.ndarray:
    """Mask of accelerometer samples at or beyond +-full_scale (inf: none; NaN: not missing).

    Parameters
    ----------
    specific_force : ndarray, shape (n,)
        [m/s^2].
    full_scale : float
        [m/s^2]; inf: no clipping.

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    f = np.asarray(specific_force, dtype=float)
    if not np.isfinite(full_scale):
        return np.zeros(f.shape, dtype=bool)
    return np.abs(f) >= full_scale


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last index (inclusive) of every run of True."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1


def fill_gaps(stamps: np.ndarray, values: np.ndarray, missing: np.ndarray, max_gap_s: float,
              vehicle: int = 1, name: str = "signal", used: slice | None = None) -> np.ndarray:
    """``values`` with the ``missing`` samples linearly interpolated in time.

    Parameters
    ----------
    stamps : (n,) sample times [s], increasing.
    values : (n,) signal; NaN samples are left as they are (invalid, not missing).
    missing : (n,) bool mask of missing samples.
    max_gap_s : longest time without a measurement that may be bridged [s]: for a run of missing
        samples, from the valid sample before it to the valid sample after it (to the first stamp, or
        the last stamp of ``used``, at an end, where the nearest valid value is held).
    vehicle, name : the vehicle (1-based) and signal the error message names.
    used : the samples the estimate uses (default all); runs outside it are filled without a check,
        and the samples after it are not used to fill those in it.

    Raises
    ------
    MissingSampleError
        For the first run in ``used`` longer than ``max_gap_s``, or when no sample is valid.
    """
    t = np.asarray(stamps, dtype=float)
    v = np.asarray(values, dtype=float)
    valid = ~missing & ~np.isnan(v)
    if not valid.any():
        raise MissingSampleError(f"vehicle {vehicle}: {name} has no valid sample in {len(v)}")
    n = len(v)
    lo, hi, _ = (used or slice(0, n)).indices(n)
    for a, b in zip(*_runs(missing), strict=True):
        if b < lo or a >= hi:
            continue
        gap = t[min(b + 1, hi - 1)] - t[max(a - 1, 0)]  # the end of `used` counts as the record's end
        if gap > max_gap_s:
            raise MissingSampleError(
                f"vehicle {vehicle}, sample {a}: {name} missing for {b - a + 1} sample(s), a gap of {gap:.4f} s "
                f"(max_gap_s = {max_gap_s:g} s can be bridged)"
            )
    # Up to the end of `used`, fill from samples up to there only: a record that ends there (the sync
    # node's window at a constant speed) then gives the same values as the full record.
    out = v.copy()
    upto = np.arange(n) < hi
    head, known = missing & upto, valid & upto
    if not known.any():
        known = valid
    out[head] = np.interp(t[head], t[known], v[known])
    tail = missing & ~upto
    out[tail] = np.interp(t[tail], t[valid], v[valid])
    return out


def fill_missing(pass_data: PassData, config, bounds: tuple[float, float] | None = None) -> tuple[PassData, int]:
    """The pass with every vehicle's missing laser and accelerometer samples filled, and their count.

    Only gaps among the samples Steps 1-4 use (``crop_slice``) can refuse the pass, and only those are
    counted, so a full record and the sync node's window of it give the same answer. A pass without
    missing samples is returned as the same object, so the estimate of such a pass does not change in
    any bit.

    Parameters
    ----------
    pass_data : PassData
    config : EstimatorConfig
        Uses laser_min_range, laser_max_range [m], accel_range [m/s^2], max_gap_s [s].
    bounds : (float, float), optional
        Route positions [m] of the estimator's crop (``stages.crop_bounds``); None: every sample.

    Returns
    -------
    (pass_data, count) : PassData and int
        Samples filled within the crops.

    Raises
    ------
    MissingSampleError
        A gap longer than max_gap_s, naming vehicle, sample and gap.
    """
    vehicles, filled, count = [], False, 0
    for i, rec in enumerate(pass_data.vehicles, start=1):
        used = crop_slice(rec.distance, *bounds) if bounds is not None else slice(0, len(rec))
        changes = {}
        for name, mask in (
            ("specific_force", accel_missing(rec.specific_force, config.accel_range)),
            ("laser_range", laser_missing(rec.laser_range, config.laser_min_range, config.laser_max_range)),
        ):
            if mask.any():
                changes[name] = fill_gaps(rec.stamps, getattr(rec, name), mask, config.max_gap_s, i, name, used)
                count += int(mask[used].sum())
        vehicles.append(dataclasses.replace(rec, **changes) if changes else rec)
        filled = filled or bool(changes)
    if not filled:
        return pass_data, 0
    return dataclasses.replace(pass_data, vehicles=tuple(vehicles)), count
