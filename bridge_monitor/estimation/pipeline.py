"""Steps 1-4 for one pass: ``estimate(pass_data, config, baseline) -> Assessment``.

``Estimator(config, baseline).prepare(pass)`` does the noise-independent work once (validation
of stamps and counts, positions, crossings, the window, N(t_k)^-1); ``.run(pass)`` then costs
only Steps 1, 2 and 4 on the accelerometer and laser signals. For a pass with the same
stamps and distances as the prepared one the result equals ``estimate()``; for any other
pass ``run`` prepares afresh.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from bridge_monitor.pass_data import PassData, ns_to_seconds

from . import methods
from .assessment import Assessment
from .baseline import Baseline, sine_baseline
from .config import EstimatorConfig
from .missing_samples import MissingSampleError, fill_missing
from .step1_forced_displacement import forced_displacement
from .step2_roughness_cancellation import drift_operator
from .step3_fixed_points import apply_operators, conversion_operators, fixed_points
from .step4_mode_shapes import correlation_degree, generalised_coordinates, mac_matrix, mode_shapes, pair_modes
from .synchronisation import (
    crop_slice,
    crossing_time,
    exit_extension_needed,
    fit_crop,
    position_spline,
)

SIGNALS = ("stamps", "specific_force", "laser_range", "distance")


class _Invalid(Exception):
    """Internal: the pass cannot be assessed; the message is the Assessment's reason."""


def _first(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def validate_signals(pass_data: PassData, names=SIGNALS) -> None:
    """NaN/inf, stamps that do not increase, counts that decrease. Raises _Invalid naming vehicle and sample."""
    for v, rec in enumerate(pass_data.vehicles, start=1):
        for name in names:
            arr = np.asarray(getattr(rec, name), dtype=float)
            bad = ~np.isfinite(arr)
            if bad.any():
                k = _first(bad)
                raise _Invalid(f"vehicle {v}, sample {k}: {name} is {arr[k]}")
        if "stamps" in names:
            t = np.asarray(rec.stamps, dtype=float)
            back = np.diff(t) <= 0
            if back.any():
                k = _first(back) + 1
                what = "repeats" if t[k] == t[k - 1] else "goes backwards"
                raise _Invalid(f"vehicle {v}, sample {k}: stamp {what} ({t[k - 1]:.9f} s -> {t[k]:.9f} s)")
        if "distance" in names:
            d = np.asarray(rec.distance, dtype=float)
            back = np.diff(d) < 0
            if back.any():
                k = _first(back) + 1
                raise _Invalid(f"vehicle {v}, sample {k}: distance goes backwards ({d[k - 1]:.4f} m -> {d[k]:.4f} m)")


@dataclass
class _Vehicle:
    sl: slice  # cropped samples of the original record
    t: np.ndarray  # stamps [s]
    x: np.ndarray  # reconstructed position, bridge frame [m]
    t_in: float  # crossing of x = 0
    t_out: float  # crossing of x = L
    eval_x: np.ndarray | None = None  # positions at which U_v is needed: [as leader..., as follower...]


@dataclass
class PreparedPass:
    """The noise-independent part of a pass (positions, window, N(t_k)^-1)."""

    stamps: tuple  # original stamps and distances, to recognise the same pass
    distances: tuple
    vehicles: list
    grid: np.ndarray  # common leader-clock times t_a..t_b (vehicle 1's stamps) [s], relative to ref_s
    moving: np.ndarray  # (m, n_mov) moving observation points x_i(t_k) [m]
    pair_x: list  # per pair: leader positions [grid (m), drift-fit points]
    drift: list  # per pair: DriftOperator
    ops: np.ndarray  # (m, n_fix, n_mov) N(t_k)^-1 blocks
    kappa: np.ndarray  # (m,) Eq. 40
    fixed: np.ndarray  # fixed points [m]
    bridge_start: float
    length: float
    baseline: Baseline
    window: dict
    sequence: int
    ref_s: float = 0.0  # the pass's stamp of relative time 0 [s]


@dataclass
class Intermediates:
    """What Steps 1-4 computed, for tests and diagnostics."""

    grid: np.ndarray  # (m,)
    moving: np.ndarray  # (m, n_mov)
    dy: np.ndarray  # (n_mov, m) Step 2 after Eq. 7
    d: np.ndarray  # (n_fix, m) Eq. 22
    kappa: np.ndarray  # (m,)
    fixed: np.ndarray
    filled: int = 0  # missing samples interpolated (missing_samples.py)


class Estimator:
    """Steps 1-4 with a fixed config and baseline (None: sines at the pass's fixed points)."""

    def __init__(self, config: EstimatorConfig | None = None, baseline: Baseline | None = None):
        self.config = config or EstimatorConfig()
        self.baseline = baseline
        self._prepared: PreparedPass | None = None

    # -- noise-independent work -------------------------------------------------------------
    def prepare(self, pass_data: PassData) -> PreparedPass | Assessment:
        """Prepare a pass; returns an invalid Assessment instead when it cannot be assessed."""
        try:
            self._prepared = self._prepare(self._fill(pass_data)[0])
        except (_Invalid, MissingSampleError) as exc:
            self._prepared = None
            return self._invalid(pass_data, exc)
        return self._prepared

    def _fill(self, pass_data: PassData) -> tuple[PassData, int]:
        """Missing samples filled (missing_samples.py); gaps count only among the cropped samples."""
        return fill_missing(pass_data, self.config, crop_bounds(self.config, pass_data.bridge_start,
                                                                pass_data.bridge_length))

    def _invalid(self, pass_data: PassData, exc: Exception) -> Assessment:
        return Assessment.invalid(str(exc), sequence=pass_data.sequence, vehicles=pass_data.vehicle_count,
                                  threshold=self.config.threshold, baseline=self._baseline_name(),
                                  method=self.config.method)

    def _baseline_name(self) -> str:
        return self.baseline.source if self.baseline is not None else "sine"

    def _prepare(self, given: PassData) -> PreparedPass:
        cfg = self.config
        p = given
        n_ve = p.vehicle_count
        if n_ve < 3:
            raise _Invalid(f"need at least 3 vehicles, got {n_ve}")
        length = float(p.bridge_length)
        start = float(p.bridge_start)
        if not (math.isfinite(length) and length > 0 and math.isfinite(start)):
            raise _Invalid(f"bridge_start {p.bridge_start} and bridge_length {p.bridge_length} must be finite, L > 0")
        validate_signals(p)
        end = start + length
        lo, hi = crop_bounds(cfg, start, length)
        # Times relative to vehicle 1's first cropped sample: the same sample on every path (validated first).
        first = crop_slice(p.vehicles[0].distance, lo, hi)
        ref_ns, p = relative_clock(p, round(float(p.vehicles[0].stamps[first.start]) * 1e9))
        entry_idx = []
        for v, rec in enumerate(p.vehicles, start=1):
            d = np.asarray(rec.distance, dtype=float)
            if len(d) < 4:
                raise _Invalid(f"vehicle {v}: only {len(d)} samples")
            if d[-1] < start or d[0] > end:
                raise _Invalid(
                    f"vehicle {v} never crosses the bridge: its distance spans {d[0]:.3f}..{d[-1]:.3f} m, "
                    f"the bridge {start:.3f}..{end:.3f} m"
                )
            if d[0] > start:
                raise _Invalid(f"vehicle {v}, sample 0: pass too short: record starts at {d[0]:.3f} m, "
                               f"after the bridge entry at {start:.3f} m")
            if d[-1] < end:
                raise _Invalid(f"vehicle {v}, sample {len(d) - 1}: pass too short: record ends at {d[-1]:.3f} m, "
                               f"before the bridge exit at {end:.3f} m")
            entry_idx.append(int(np.searchsorted(d, start, side="left")))
        for v in range(1, n_ve):
            t_lead = float(p.vehicles[v - 1].stamps[entry_idx[v - 1]])
            k = entry_idx[v]
            t_foll = float(p.vehicles[v].stamps[k])
            if t_foll <= t_lead:
                raise _Invalid(
                    f"vehicle {v + 1}, sample {k}: vehicles in the wrong order: vehicle {v + 1} reaches the bridge at "
                    f"t = {t_foll:.3f} s, not after vehicle {v} (t = {t_lead:.3f} s); vehicle 1 must lead"
                )
        n_mov = n_ve - 1
        n_fix = cfg.fixed_point_count or n_mov
        if n_fix > n_mov:
            raise _Invalid(f"{n_fix} fixed points need at least {n_fix + 1} vehicles, got {n_ve}")
        fixed = fixed_points(length, n_fix)
        baseline = self.baseline if self.baseline is not None else sine_baseline(fixed, length, n_fix)
        why = baseline.mismatch(fixed, n_fix)
        if why:
            raise _Invalid(why)

        # positions and crossings
        vehicles, methods = [], []
        for v, rec in enumerate(p.vehicles, start=1):
            sl = crop_slice(rec.distance, lo, hi)
            t = np.asarray(rec.stamps[sl], dtype=float)
            try:
                x, how = fit_crop(rec.stamps, rec.distance, sl, cfg.knot_spacing_s, cfg.position_method)
                x = x - start
            except ValueError as exc:
                raise _Invalid(f"vehicle {v}: cannot fit a position to the tire counts ({exc})") from exc
            back = np.diff(x) <= 0
            if back.any():
                k = sl.start + _first(back) + 1
                raise _Invalid(f"vehicle {v}, sample {k}: reconstructed position does not increase (vehicle stopped?)")
            vehicles.append(_Vehicle(sl, t, x, crossing_time(t, x, 0.0), crossing_time(t, x, length)))
            methods.append(how)

        # window (leader clock): last moving point (vehicle n_mov) reaches x_hat_1 .. vehicle 1 reaches x_hat_n
        t_a = crossing_time(vehicles[n_mov - 1].t, vehicles[n_mov - 1].x, fixed[0])
        t_b = crossing_time(vehicles[0].t, vehicles[0].x, fixed[-1])
        t1 = vehicles[0].t
        sel = (t1 >= t_a) & (t1 <= t_b)
        m = int(sel.sum())
        if t_b <= t_a or m < cfg.min_window_samples:
            raise _Invalid(
                f"pass too short for the window: vehicle {n_mov} reaches {fixed[0]:.3f} m at t = {t_a:.3f} s and "
                f"vehicle 1 reaches {fixed[-1]:.3f} m at t = {t_b:.3f} s, {m} samples (need {cfg.min_window_samples})"
            )
        grid = t1[sel]
        moving = np.empty((m, n_mov))
        for i in range(n_mov):
            veh = vehicles[i]
            moving[:, i] = veh.x[sel] if i == 0 else np.interp(grid, veh.t, veh.x)
        # Step 2 evaluation points and drift removal (Eq. 7), per pair
        margin = cfg.integration_margin_m
        pair_x, drift = [], []
        for i in range(n_mov):
            lead, foll = vehicles[i], vehicles[i + 1]
            fit_x, fit_t = np.array([0.0, length]), np.array([lead.t_in, lead.t_out])
            if cfg.drift_model == "vehicle_clocks":
                off = ((lead.x >= -margin) & (lead.x < 0.0)) | ((lead.x > length) & (lead.x <= length + margin))
                off &= (lead.x >= foll.x[0]) & (lead.x <= foll.x[-1])  # where the follower has data
                fit_x, fit_t = np.concatenate([fit_x, lead.x[off]]), np.concatenate([fit_t, lead.t[off]])
            pair_x.append(np.concatenate([moving[:, i], fit_x]))
            drift.append(drift_operator(grid, np.interp(moving[:, i], foll.x, foll.t), fit_t,
                                        np.interp(fit_x, foll.x, foll.t), lead.t_in, lead.t_out, cfg.drift_model))
        for v, veh in enumerate(vehicles):
            parts = []
            if v < n_mov:
                parts.append(pair_x[v])
            if v > 0:
                parts.append(pair_x[v - 1])
            veh.eval_x = np.concatenate(parts)
        ops, kappa = conversion_operators(moving, fixed, length, cfg.dummy_ends)
        taus = [
            crossing_time(vehicles[i + 1].t, vehicles[i + 1].x, 0.5 * length)
            - crossing_time(vehicles[i].t, vehicles[i].x, 0.5 * length)
            for i in range(n_mov)
        ]
        ref_s = ref_ns / 1e9
        window = {
            "t_a": float(grid[0]) + ref_s,
            "t_b": float(grid[-1]) + ref_s,
            "samples": m,
            "clock": "vehicle 1 (leader clock, Eq. 6)",
            "tau_s": float(np.mean(taus)),
            "tau_per_pair_s": [float(x) for x in taus],
            "position_fit": methods,
        }
        return PreparedPass(
            stamps=tuple(rec.stamps for rec in given.vehicles),
            distances=tuple(rec.distance for rec in given.vehicles),
            vehicles=vehicles,
            grid=grid,
            ref_s=ref_s,
            moving=moving,
            pair_x=pair_x,
            drift=drift,
            ops=ops,
            kappa=kappa,
            fixed=fixed,
            bridge_start=p.bridge_start,
            length=length,
            baseline=baseline,
            window=window,
            sequence=p.sequence,
        )

    def _same_pass(self, p: PassData) -> bool:
        pp = self._prepared
        if pp is None or p.vehicle_count != len(pp.vehicles):
            return False
        if p.bridge_start != pp.bridge_start or p.bridge_length != pp.length:
            return False
        return all(
            (a.stamps is s or np.array_equal(a.stamps, s)) and (a.distance is d or np.array_equal(a.distance, d))
            for a, s, d in zip(p.vehicles, pp.stamps, pp.distances, strict=True)
        )

    # -- per-realisation work ---------------------------------------------------------------
    def ready(self, pass_data: PassData, prepared=None) -> tuple[PassData, int] | Assessment:
        """The pass with missing samples filled and its signals validated, prepared (unless ``prepared``
        says it already is), and the number of filled samples; or an invalid Assessment. Every method's
        per-realisation path starts here."""
        try:
            pass_data, filled = self._fill(pass_data)
        except MissingSampleError as exc:
            return self._invalid(pass_data, exc)
        if not (self._same_pass(pass_data) if prepared is None else prepared):
            result = self.prepare(pass_data)
            if isinstance(result, Assessment):
                return result
        try:
            validate_signals(pass_data, ("specific_force", "laser_range"))
        except _Invalid as exc:
            return self._invalid(pass_data, exc)
        return pass_data, filled

    def intermediates(self, pass_data: PassData) -> Intermediates | Assessment:
        """Steps 1-3 results (or an invalid Assessment). Missing samples are filled first (missing_samples.py)."""
        ready = self.ready(pass_data)
        if isinstance(ready, Assessment):
            return ready
        pass_data, filled = ready
        pp = self._prepared
        assert pp is not None, "ready() prepares the pass"
        n_mov = len(pp.vehicles) - 1
        m = len(pp.grid)
        values = []
        for v, (rec, veh) in enumerate(zip(pass_data.vehicles, pp.vehicles, strict=True), start=1):
            with np.errstate(over="ignore", invalid="ignore"):  # finite but absurd signals overflow: checked below
                u = forced_displacement(veh.t, rec.specific_force[veh.sl], rec.laser_range[veh.sl],
                                        self.config.gravity)
            if not np.isfinite(u).all():
                peak = float(np.max(np.abs(rec.specific_force[veh.sl])))
                return self._invalid(pass_data, _Invalid(f"vehicle {v}: the forced displacement (Step 1) overflows; "
                                                         f"specific force reaches {peak:.3g} m/s^2"))
            values.append(position_spline(veh.x, u)(veh.eval_x))  # U_v at [leader points, follower points]
        dy = np.empty((n_mov, m))
        for i in range(n_mov):
            n_i = len(pp.pair_x[i])
            lead = values[i][:n_i]
            foll = values[i + 1][-n_i:]
            e = lead - foll  # Eq. 6
            dy[i] = pp.drift[i].remove(e[:m], e[m:])  # Eq. 7
        d = apply_operators(pp.ops, dy)
        return Intermediates(pp.grid + pp.ref_s, pp.moving, dy, d, pp.kappa, pp.fixed, filled)

    def run(self, pass_data: PassData) -> Assessment:
        """Steps 1-4 on a pass (reusing the prepared work when the stamps and counts are the same)."""
        inter = self.intermediates(pass_data)
        if isinstance(inter, Assessment):
            return inter
        pp = self._prepared
        assert pp is not None, "intermediates() prepares the pass"
        window = {**pp.window, "missing_samples_filled": inter.filled}
        return assess_d(inter.d, pp.baseline, self.config, inter.kappa, window, pass_data.sequence,
                        pass_data.vehicle_count)


def crop_bounds(config: EstimatorConfig, bridge_start: float, bridge_length: float) -> tuple[float, float]:
    """Route positions [m] between which the estimator crops each record (plus one sample each side)."""
    end = float(bridge_start) + float(bridge_length)
    return float(bridge_start) - config.integration_margin_m, end + config.integration_margin_m


def needs_exit_extension(config: EstimatorConfig, bridge_start: float, bridge_length: float,
                         lead_stamps_ns, lead_distance, stamps_ns, distance) -> bool:
    """Whether the estimator fits a vehicle's positions over samples after its crop end (fit_crop).

    ``stamps_ns``/``distance`` hold the vehicle's samples up to at least its crop end, ``lead_*`` vehicle
    1's up to at least its crop start; only those decide, on the estimator's own clock (relative_clock), so
    the sync node gets the answer the estimator will.
    """
    lo, hi = crop_bounds(config, bridge_start, bridge_length)
    lead_ns = np.asarray(lead_stamps_ns, dtype=np.int64)
    ref = int(lead_ns[crop_slice(lead_distance, lo, hi).start])
    t = ns_to_seconds(np.asarray(stamps_ns, dtype=np.int64) - ref)
    d = np.asarray(distance, dtype=float)
    return exit_extension_needed(t, d, crop_slice(d, lo, hi), config.knot_spacing_s, config.position_method)


def relative_clock(p: PassData, ref: int) -> tuple[int, PassData]:
    """The pass with stamps relative to ``ref`` [ns], exactly: seconds from integer nanoseconds.

    With a reference sample chosen by position, every path (direct, DDS, bag) sees bit-identical
    times whatever the pass's absolute start and length, so live and offline results agree
    exactly. Returns (ref, pass).
    """
    ns = [np.round(np.asarray(rec.stamps, dtype=float) * 1e9).astype(np.int64) for rec in p.vehicles]
    vehicles = tuple(
        dataclasses.replace(rec, stamps=ns_to_seconds(n - ref)) for rec, n in zip(p.vehicles, ns, strict=True)
    )
    return ref, dataclasses.replace(p, vehicles=vehicles)


def assess_d(d, baseline: Baseline, config: EstimatorConfig, kappa=None, window=None, sequence=0, vehicles=0):
    """Step 4 (Eqs. 22-30, 41) on a D matrix (n_fix x m) against a baseline."""
    n_modes = baseline.mode_count
    shapes, sv = mode_shapes(d, n_modes)
    macs = mac_matrix(shapes, baseline.shapes)  # (estimated, baseline)
    order = pair_modes(macs, config.pairing)
    per_mode = macs[order, np.arange(n_modes)]
    q = generalised_coordinates(d, baseline.shapes)
    kappa = np.asarray(kappa if kappa is not None else [np.nan])
    return Assessment(
        valid=True,
        mac_mean=float(np.mean(per_mode)),  # Eq. 29
        mac=[float(v) for v in per_mode],
        positions_m=[float(v) for v in baseline.positions_m],
        mode_shapes=[[float(v) for v in shapes[:, j]] for j in order],
        singular_values=[float(v) for v in sv],
        condition_number={"max": float(np.max(kappa)), "median": float(np.median(kappa))},
        baseline=baseline.source,
        threshold=config.threshold,
        correlation_degree=correlation_degree(q) if d.shape[1] > 1 else None,
        pairing=[int(j) + 1 for j in order],
        window=dict(window or {}),
        sequence=int(sequence),
        vehicles=int(vehicles),
        method=config.method,
    )


def estimate(
    pass_data: PassData, config: EstimatorConfig | None = None, baseline: Baseline | None = None
) -> Assessment:
    """Steps 1-4 of the configured method on one pass (``paper`` by default).

    Invalid input gives ``Assessment(valid=False, reason=...)``, never a MAC.
    """
    return methods.create(config, baseline).run(pass_data)
