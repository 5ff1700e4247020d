"""The paper's Section 2 as stages with typed results, one per step.

A method composes these; ``pipeline.Estimator`` (the ``paper`` method) composes all of them, and a
method that changes a step replaces that stage only (``robust/method.py``: its own Step 2 grid and
Step 3). Noise-independent stages run once per pass (stamps and distances); Steps 1-4 run per
realisation of the signals::

    synchronise(pass, config, baseline) -> SynchronisedPass      positions, crossings, window (Eq. 6 clock)
    plan_differences(sync, config)      -> DifferencePlan        Step 2's evaluation points, Eq. 7 operators
    plan_conversion(sync, config)       -> ConversionPlan        Step 3's N(t_k)^-1 (Eqs. 13-21), kappa (Eq. 40)
    step1(pass, sync, gravity)          -> ForcedDisplacements   Eqs. 1-3
    step2(forced, sync, plan)           -> Differences           Eqs. 5-7
    step3(differences, conversion)      -> FixedPointResponses   Eqs. 21-22
    step4(responses, baseline, config)  -> Assessment            Eqs. 23-30, 41

A stage that cannot go on raises :class:`Unassessable`; the estimator turns it into an invalid
``Assessment`` whose reason is the message. The numerical primitives live in the step modules
(``step1_forced_displacement.py`` ... ``step4_mode_shapes.py``, ``synchronisation.py``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bridge_monitor.pass_data import PassData, VehicleRecord, ns_to_seconds

from . import clocks
from .assessment import Assessment
from .baseline import Baseline, sine_baseline
from .modal_frequency import pass_statistics
from .step1_forced_displacement import forced_displacement
from .step2_roughness_cancellation import DriftOperator, drift_operator
from .step3_fixed_points import apply_operators, conversion_operators, fixed_points
from .step4_mode_shapes import correlation_degree, generalised_coordinates, mac_matrix, mode_shapes, pair_modes
from .synchronisation import crop_slice, crossing_time, fit_crop, position_spline

if TYPE_CHECKING:
    from .config import EstimatorConfig

SIGNALS = ("stamps", "specific_force", "laser_range", "distance")


class Unassessable(Exception):
    """The pass cannot be assessed; the message (naming vehicle and sample) is the Assessment's reason."""


# -- typed stage results ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VehicleTrack:
    """One vehicle's cropped record in the bridge frame (position synchronisation).

    Attributes
    ----------
    sl : slice
        The cropped samples of the vehicle's record (``crop_slice`` within ``crop_bounds``).
    t : ndarray, shape (n_v,)
        Their stamps [s], relative to ``SynchronisedPass.ref_s``.
    x : ndarray, shape (n_v,)
        Reconstructed position x(t), bridge frame (0 at the entry, L at the exit) [m]; increasing.
    t_in, t_out : float
        Crossings of x = 0 and x = L [s], relative.
    """

    sl: slice
    t: np.ndarray
    x: np.ndarray
    t_in: float
    t_out: float


@dataclass(frozen=True)
class SynchronisedPass:
    """Position synchronisation: every vehicle on the bridge frame, the window on the leader's clock.

    Attributes
    ----------
    vehicles : tuple of VehicleTrack, length n_ve
        Front to back (vehicle 1 leads).
    grid : ndarray, shape (m,)
        The window t_a..t_b: vehicle 1's stamps from the last moving point (vehicle n_mov) reaching the first
        fixed point to vehicle 1 reaching the last [s], relative (the leader clock of Eq. 6).
    moving : ndarray, shape (m, n_mov)
        Moving observation points x_i(t_k) of the leading n_mov = n_ve - 1 vehicles [m].
    fixed : ndarray, shape (n_fix,)
        Fixed points x_hat_j = j L / (n_fix + 1) [m].
    baseline : Baseline
        Mode shapes at the fixed points that Step 4 compares with (checked against them).
    length : float
        Bridge length L [m].
    bridge_start : float
        Route position of the entry [m], as given by the pass.
    ref_s : float
        The pass's stamp of relative time 0 (vehicle 1's first cropped sample) [s].
    position_fit : tuple of str, length n_ve
        The position fit each vehicle got (``synchronisation.fit_crop``).
    tau_per_pair_s : tuple of float, length n_mov
        Follower minus leader time at mid-span [s].
    clock_offsets_s : tuple of float, length n_ve, or empty
        Each vehicle's clock offset against vehicle 1 [s] (``clocks.py``); empty when the spacing is unknown.
    """

    vehicles: tuple[VehicleTrack, ...]
    grid: np.ndarray
    moving: np.ndarray
    fixed: np.ndarray
    baseline: Baseline
    length: float
    bridge_start: float
    ref_s: float
    position_fit: tuple[str, ...]
    tau_per_pair_s: tuple[float, ...]
    clock_offsets_s: tuple[float, ...] = ()


@dataclass(frozen=True)
class DifferencePlan:
    """Step 2's noise-independent part: where each U_v is needed and each pair's drift removal (Eq. 7).

    Attributes
    ----------
    grid : ndarray, shape (m,)
        Leader (vehicle 1) times at which dy is formed [s], relative.
    pair_x : tuple of ndarray, length n_mov
        Pair i: leader positions [m], first the m on ``grid``, then the drift-fit points (where dy is truly 0).
    drift : tuple of DriftOperator, length n_mov
        Pair i's Eq. 7 drift removal from its values at the drift-fit points.
    eval_x : tuple of ndarray, length n_ve
        Vehicle v: the positions at which its U_v is evaluated [m], ``pair_x[v]`` (as leader) then
        ``pair_x[v - 1]`` (as follower).
    """

    grid: np.ndarray
    pair_x: tuple[np.ndarray, ...]
    drift: tuple[DriftOperator, ...]
    eval_x: tuple[np.ndarray, ...]

    @classmethod
    def from_pairs(cls, grid: np.ndarray, pair_x: Sequence[np.ndarray],
                   drift: Sequence[DriftOperator]) -> DifferencePlan:
        """The plan of per-pair points and operators; ``eval_x`` follows from ``pair_x``.

        Parameters
        ----------
        grid : ndarray, shape (m,)
            Leader times of dy [s].
        pair_x : sequence of ndarray, length n_mov
            Per pair: the m leader positions on the grid, then the drift-fit points [m].
        drift : sequence of DriftOperator, length n_mov
            Per pair: the Eq. 7 operator for those points.

        Returns
        -------
        DifferencePlan
        """
        n_mov = len(pair_x)
        eval_x = tuple(np.concatenate([pair_x[j] for j in (v, v - 1) if 0 <= j < n_mov]) for v in range(n_mov + 1))
        return cls(grid, tuple(pair_x), tuple(drift), eval_x)

    def fit_x(self, pair: int) -> np.ndarray:
        """Pair ``pair``'s drift-fit points [m] (its points after the grid's m)."""
        return self.pair_x[pair][len(self.grid):]


@dataclass(frozen=True)
class ConversionPlan:
    """Step 3's noise-independent part: N(t_k)^-1 (Eqs. 19-21) and its condition number (Eq. 40).

    Attributes
    ----------
    ops : ndarray, shape (m, n_fix, n_mov)
        Per window sample, the operator from dy(t_k) to dy_hat(t_k) at the fixed points.
    kappa : ndarray, shape (m,)
        kappa of N(t_k) (Eq. 40), dimensionless.
    fixed : ndarray, shape (n_fix,)
        The fixed points the operators map to [m].
    """

    ops: np.ndarray
    kappa: np.ndarray
    fixed: np.ndarray


@dataclass(frozen=True)
class ForcedDisplacements:
    """Step 1 (Eqs. 1-3): u = delta + z per vehicle, up to an a + b t that Eq. 7 removes.

    ``u[v]`` (shape (n_v,), [m], positive up) is vehicle v's at its cropped samples ``VehicleTrack.t``.
    """

    u: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class Differences:
    """Step 2 (Eqs. 5-7): consecutive vehicles' u at the same position, drift removed.

    Attributes
    ----------
    grid : ndarray, shape (m,)
        Leader times [s], relative.
    dy : ndarray, shape (n_mov, m)
        Row i: dy_i(t_k) = U_i(x_i(t_k)) - U_{i+1}(x_i(t_k)) after Eq. 7 [m].
    """

    grid: np.ndarray
    dy: np.ndarray


@dataclass(frozen=True)
class FixedPointResponses:
    """Step 3 (Eqs. 21-22): the differences at the fixed points, D.

    Attributes
    ----------
    d : ndarray, shape (n_fix, m')
        D of Eq. 22 [m]; m' is the number of instants the conversion used (m for the paper).
    kappa : ndarray, shape (m,)
        The condition number of N(t_k) (Eq. 40) reported with the Assessment.
    fixed : ndarray, shape (n_fix,)
        The fixed points [m].
    times : ndarray, shape (m',) or None
        The instants of D's columns [s] (relative leader clock); None when not known (then no frequency).
    """

    d: np.ndarray
    kappa: np.ndarray
    fixed: np.ndarray
    times: np.ndarray | None = None


# -- position synchronisation ----------------------------------------------------------------------------------
def crop_bounds(config: EstimatorConfig, bridge_start: float, bridge_length: float) -> tuple[float, float]:
    """Route positions between which the estimator crops each record (plus one sample each side).

    Parameters
    ----------
    config : EstimatorConfig
        Its ``integration_margin_m`` [m] widens the bridge on both sides.
    bridge_start, bridge_length : float
        The bridge on the route [m].

    Returns
    -------
    (lo, hi) : tuple of float
        Route positions [m].
    """
    end = float(bridge_start) + float(bridge_length)
    return float(bridge_start) - config.integration_margin_m, end + config.integration_margin_m


def relative_clock(p: PassData, ref: int) -> tuple[int, PassData]:
    """The pass with stamps relative to ``ref`` [ns], exactly: seconds from integer nanoseconds.

    With a reference sample chosen by position, every path (direct, DDS, bag) sees bit-identical
    times whatever the pass's absolute start and length, so live and offline results agree exactly.

    Parameters
    ----------
    p : PassData
        Stamps in seconds.
    ref : int
        The new time origin [ns].

    Returns
    -------
    (ref, pass) : tuple of int and PassData
        ``ref`` unchanged, and the pass with stamps ``(round(stamps * 1e9) - ref) / 1e9`` [s].
    """
    ns = [np.round(np.asarray(rec.stamps, dtype=float) * 1e9).astype(np.int64) for rec in p.vehicles]
    vehicles = tuple(
        dataclasses.replace(rec, stamps=ns_to_seconds(n - ref)) for rec, n in zip(p.vehicles, ns, strict=True)
    )
    return ref, dataclasses.replace(p, vehicles=vehicles)


def _first(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def validate_signals(pass_data: PassData, names: Sequence[str] = SIGNALS) -> None:
    """Refuse NaN/inf, stamps that do not increase and counts that decrease.

    Parameters
    ----------
    pass_data : PassData
        The pass.
    names : sequence of str
        The ``VehicleRecord`` signals to check (default: stamps, specific_force, laser_range, distance).

    Raises
    ------
    Unassessable
        Naming the first bad vehicle and sample.
    """
    for v, rec in enumerate(pass_data.vehicles, start=1):
        for name in names:
            arr = np.asarray(getattr(rec, name), dtype=float)
            bad = ~np.isfinite(arr)
            if bad.any():
                k = _first(bad)
                raise Unassessable(f"vehicle {v}, sample {k}: {name} is {arr[k]}")
        if "stamps" in names:
            t = np.asarray(rec.stamps, dtype=float)
            back = np.diff(t) <= 0
            if back.any():
                k = _first(back) + 1
                what = "repeats" if t[k] == t[k - 1] else "goes backwards"
                raise Unassessable(f"vehicle {v}, sample {k}: stamp {what} ({t[k - 1]:.9f} s -> {t[k]:.9f} s)")
        if "distance" in names:
            d = np.asarray(rec.distance, dtype=float)
            back = np.diff(d) < 0
            if back.any():
                k = _first(back) + 1
                raise Unassessable(f"vehicle {v}, sample {k}: distance goes backwards "
                                   f"({d[k - 1]:.4f} m -> {d[k]:.4f} m)")


def _bridge(p: PassData) -> tuple[float, float]:
    """(start, length) [m] of a pass with at least 3 vehicles and a finite bridge."""
    if p.vehicle_count < 3:
        raise Unassessable(f"need at least 3 vehicles, got {p.vehicle_count}")
    length = float(p.bridge_length)
    start = float(p.bridge_start)
    if not (math.isfinite(length) and length > 0 and math.isfinite(start)):
        raise Unassessable(f"bridge_start {p.bridge_start} and bridge_length {p.bridge_length} must be finite, L > 0")
    return start, length


def _check_coverage(p: PassData, start: float, end: float, spacing: float | None = None) -> None:
    """Every record spans the bridge, and the vehicles reach it in order (vehicle 1 first). With the convoy's
    ``spacing`` [m] known, an order broken by a clock offset is refused naming the clock (``clocks.py``)."""
    entry_idx = []
    for v, rec in enumerate(p.vehicles, start=1):
        d = np.asarray(rec.distance, dtype=float)
        if len(d) < 4:
            raise Unassessable(f"vehicle {v}: only {len(d)} samples")
        if d[-1] < start or d[0] > end:
            raise Unassessable(
                f"vehicle {v} never crosses the bridge: its distance spans {d[0]:.3f}..{d[-1]:.3f} m, "
                f"the bridge {start:.3f}..{end:.3f} m"
            )
        if d[0] > start:
            raise Unassessable(f"vehicle {v}, sample 0: pass too short: record starts at {d[0]:.3f} m, "
                               f"after the bridge entry at {start:.3f} m")
        if d[-1] < end:
            raise Unassessable(f"vehicle {v}, sample {len(d) - 1}: pass too short: record ends at {d[-1]:.3f} m, "
                               f"before the bridge exit at {end:.3f} m")
        entry_idx.append(int(np.searchsorted(d, start, side="left")))
    entry_t = [float(rec.stamps[k]) for rec, k in zip(p.vehicles, entry_idx, strict=True)]
    for v in range(1, p.vehicle_count):
        t_lead, t_foll, k = entry_t[v - 1], entry_t[v], entry_idx[v]
        if t_foll <= t_lead:
            clock = _clock_evidence(p.vehicles[0], entry_idx[0], entry_t, spacing)
            raise Unassessable(
                f"vehicle {v + 1}, sample {k}: vehicle {v + 1} reaches the bridge at t = {t_foll:.3f} s, not after "
                f"vehicle {v} (t = {t_lead:.3f} s): " + (clock or "vehicles in the wrong order (vehicle 1 must "
                "lead) or their clocks offset (set vehicle_spacing_m to tell which)")
            )


def _clock_evidence(lead: VehicleRecord, k: int, entry_t: list[float], spacing: float | None) -> str | None:
    """The clock offset the entry stamps imply at the known ``spacing``, as a refusal; None when unknown."""
    if spacing is None:
        return None
    d, t = np.asarray(lead.distance, dtype=float), np.asarray(lead.stamps, dtype=float)
    j = min(int(np.searchsorted(d, d[k] + 1.0)), len(d) - 1)  # the leader's speed over its next metre
    i = max(k - 1, 0) if j == k else k
    speed = (d[j] - d[i]) / (t[j] - t[i])
    offsets = clocks.vehicle_offsets(clocks.entry_pair_offsets(entry_t, speed, spacing))
    v, off = clocks.worst(offsets)
    if sum(abs(x) > 0.5 * abs(off) for x in offsets) > 1:  # not one clock off: a swap looks like two opposite
        listed = ", ".join(f"{x * 1e3:+.1f}" for x in offsets)
        return (f"vehicles in the wrong order (vehicle 1 must lead) or clocks offset against vehicle 1's by "
                f"[{listed}] ms at the {spacing:g} m spacing")
    return f"{clocks.describe(v, off)} at the {spacing:g} m spacing; {clocks.ADVICE}"


def _fixed_points(n_ve: int, length: float, config: EstimatorConfig,
                  baseline: Baseline | None) -> tuple[np.ndarray, Baseline]:
    """The fixed points (n_fix = n_mov unless configured) and the baseline at them (sines when None)."""
    n_mov = n_ve - 1
    n_fix = config.fixed_point_count or n_mov
    if n_fix > n_mov:
        raise Unassessable(f"{n_fix} fixed points need at least {n_fix + 1} vehicles, got {n_ve}")
    fixed = fixed_points(length, n_fix)
    baseline = baseline if baseline is not None else sine_baseline(fixed, length, n_fix)
    why = baseline.mismatch(fixed, n_fix)
    if why:
        raise Unassessable(why)
    return fixed, baseline


def _track(v: int, stamps: np.ndarray, distance: np.ndarray, sl: slice, start: float, length: float,
           config: EstimatorConfig) -> tuple[VehicleTrack, str]:
    """Vehicle ``v``'s positions over its crop ``sl`` (tire counts -> x(t)) and crossings; the fit used."""
    t = np.asarray(stamps[sl], dtype=float)
    try:
        x, how = fit_crop(stamps, distance, sl, config.knot_spacing_s, config.position_method,
                          tail=config.position_tail_s, solver=config.position_solver)
        x = x - start
    except ValueError as exc:
        raise Unassessable(f"vehicle {v}: cannot fit a position to the tire counts ({exc})") from exc
    back = np.diff(x) <= 0
    if back.any():
        k = sl.start + _first(back) + 1
        raise Unassessable(f"vehicle {v}, sample {k}: reconstructed position does not increase (vehicle stopped?)")
    return VehicleTrack(sl, t, x, crossing_time(t, x, 0.0), crossing_time(t, x, length)), how


def _window(vehicles: Sequence[VehicleTrack], fixed: np.ndarray,
            min_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """(grid, moving): the leader-clock window from the last moving point (vehicle n_mov) reaching x_hat_1
    to vehicle 1 reaching x_hat_n, and the moving points x_i(t_k) there."""
    n_mov = len(vehicles) - 1
    t_a = crossing_time(vehicles[n_mov - 1].t, vehicles[n_mov - 1].x, fixed[0])
    t_b = crossing_time(vehicles[0].t, vehicles[0].x, fixed[-1])
    t1 = vehicles[0].t
    sel = (t1 >= t_a) & (t1 <= t_b)
    m = int(sel.sum())
    if t_b <= t_a or m < min_samples:
        raise Unassessable(
            f"pass too short for the window: vehicle {n_mov} reaches {fixed[0]:.3f} m at t = {t_a:.3f} s and "
            f"vehicle 1 reaches {fixed[-1]:.3f} m at t = {t_b:.3f} s, {m} samples (need {min_samples})"
        )
    grid = t1[sel]
    moving = np.empty((m, n_mov))
    for i in range(n_mov):
        veh = vehicles[i]
        moving[:, i] = veh.x[sel] if i == 0 else np.interp(grid, veh.t, veh.x)
    return grid, moving


def synchronise(pass_data: PassData, config: EstimatorConfig, baseline: Baseline | None = None) -> SynchronisedPass:
    """Position synchronisation: validation, positions x(t) from tire counts, crossings and the window.

    Checks run cheapest first (vehicle count, bridge, signals, coverage and order, fixed points against the
    baseline) before the position fits.

    Parameters
    ----------
    pass_data : PassData
        The pass, missing samples filled (``missing_samples.fill_missing``); stamps [s], distances [m].
    config : EstimatorConfig
        Uses integration_margin_m, knot_spacing_s, position_method, fixed_point_count, min_window_samples.
    baseline : Baseline, optional
        Shapes at the fixed points; None: sines (``sine_baseline``).

    Returns
    -------
    SynchronisedPass
        Times relative to vehicle 1's first cropped sample (``relative_clock``).

    Raises
    ------
    Unassessable
        The pass cannot be assessed (the message names vehicle and sample).
    """
    start, length = _bridge(pass_data)
    validate_signals(pass_data)
    lo, hi = crop_bounds(config, start, length)
    # Times relative to vehicle 1's first cropped sample: the same sample on every path (validated first).
    first = crop_slice(pass_data.vehicles[0].distance, lo, hi)
    ref_ns, p = relative_clock(pass_data, round(float(pass_data.vehicles[0].stamps[first.start]) * 1e9))
    _check_coverage(p, start, start + length, config.vehicle_spacing_m)
    fixed, baseline = _fixed_points(p.vehicle_count, length, config, baseline)
    fits = [_track(v, rec.stamps, rec.distance, crop_slice(rec.distance, lo, hi), start, length, config)
            for v, rec in enumerate(p.vehicles, start=1)]
    vehicles = tuple(track for track, _ in fits)
    grid, moving = _window(vehicles, fixed, config.min_window_samples)
    taus = tuple(
        crossing_time(vehicles[i + 1].t, vehicles[i + 1].x, 0.5 * length)
        - crossing_time(vehicles[i].t, vehicles[i].x, 0.5 * length)
        for i in range(len(vehicles) - 1)
    )
    offsets: tuple[float, ...] = ()
    if config.vehicle_spacing_m is not None:  # judged after Step 1 (clocks.judge), which can tell clock from place
        offsets = tuple(clocks.vehicle_offsets(clocks.pair_offsets(
            [v.t for v in vehicles], [v.x for v in vehicles], grid, config.vehicle_spacing_m)))
    return SynchronisedPass(vehicles, grid, moving, fixed, baseline, length, p.bridge_start, ref_ns / 1e9,
                            tuple(how for _, how in fits), taus, offsets)


def window_info(sync: SynchronisedPass) -> dict:
    """The Assessment's ``window`` for a synchronised pass.

    Parameters
    ----------
    sync : SynchronisedPass

    Returns
    -------
    dict
        t_a, t_b [s] (the pass's own clock), samples m, clock, tau_s and tau_per_pair_s [s], position_fit.
    """
    return {
        "t_a": float(sync.grid[0]) + sync.ref_s,
        "t_b": float(sync.grid[-1]) + sync.ref_s,
        "samples": len(sync.grid),
        "clock": "vehicle 1 (leader clock, Eq. 6)",
        "tau_s": float(np.mean(sync.tau_per_pair_s)),
        "tau_per_pair_s": [float(x) for x in sync.tau_per_pair_s],
        "position_fit": list(sync.position_fit),
        **({"clock_offsets_s": list(sync.clock_offsets_s)} if sync.clock_offsets_s else {}),
    }


# -- Step 2 and Step 3 operators (noise-independent) -----------------------------------------------------------
def drift_fit_points(lead: VehicleTrack, foll: VehicleTrack, length: float, margin: float,
                     model: str) -> tuple[np.ndarray, np.ndarray]:
    """Leader positions and times where a pair's dy is truly 0 (Eq. 7's fit points).

    The exact crossings x = 0 and x = L; with ``vehicle_clocks`` also the leader's samples within ``margin``
    off the bridge where the follower has data (step2_roughness_cancellation.py).

    Parameters
    ----------
    lead, foll : VehicleTrack
        The pair.
    length : float
        L [m].
    margin : float
        [m] (EstimatorConfig.integration_margin_m).
    model : str
        The drift model.

    Returns
    -------
    (fit_x, fit_t) : ndarray of shape (p,) [m] and ndarray of shape (p,) [s]
        The two crossings first.
    """
    fit_x, fit_t = np.array([0.0, length]), np.array([lead.t_in, lead.t_out])
    if model == "vehicle_clocks":
        off = ((lead.x >= -margin) & (lead.x < 0.0)) | ((lead.x > length) & (lead.x <= length + margin))
        off &= (lead.x >= foll.x[0]) & (lead.x <= foll.x[-1])  # where the follower has data
        fit_x, fit_t = np.concatenate([fit_x, lead.x[off]]), np.concatenate([fit_t, lead.t[off]])
    return fit_x, fit_t


def pair_drift(grid: np.ndarray, lead_x: np.ndarray, lead: VehicleTrack, foll: VehicleTrack, fit_x: np.ndarray,
               fit_t: np.ndarray, model: str, max_velocity: float | None = None) -> tuple[np.ndarray, DriftOperator]:
    """One pair's Step 2 points and Eq. 7 operator.

    Parameters
    ----------
    grid : ndarray, shape (m,)
        Leader times of dy [s].
    lead_x : ndarray, shape (m,)
        The leader's positions at ``grid`` [m].
    lead, foll : VehicleTrack
        The pair.
    fit_x, fit_t : ndarray, shape (p,)
        Drift-fit points: leader positions [m] and times [s].
    model : str
        ``vehicle_clocks`` or ``leader_line`` (step2_roughness_cancellation.DRIFT_MODELS).
    max_velocity : float or None, optional
        ``EstimatorConfig.drift_velocity_limit`` [m/s]; None: no limit.

    Returns
    -------
    (pair_x, drift) : ndarray of shape (m + p,) [m] and DriftOperator
    """
    drift = drift_operator(grid, np.interp(lead_x, foll.x, foll.t), fit_t, np.interp(fit_x, foll.x, foll.t),
                           lead.t_in, lead.t_out, model, math.inf if max_velocity is None else max_velocity)
    return np.concatenate([lead_x, fit_x]), drift


def plan_differences(sync: SynchronisedPass, config: EstimatorConfig) -> DifferencePlan:
    """The paper's Step 2 plan: dy on the window ``sync.grid``, Eq. 7 from the crossings (and off-bridge samples).

    Parameters
    ----------
    sync : SynchronisedPass
    config : EstimatorConfig
        Uses drift_model, drift_velocity_limit [m/s] and integration_margin_m [m].

    Returns
    -------
    DifferencePlan
        On ``sync.grid`` (m samples).
    """
    pairs = []
    veh = sync.vehicles
    for i in range(len(veh) - 1):
        fit_x, fit_t = drift_fit_points(veh[i], veh[i + 1], sync.length, config.integration_margin_m,
                                        config.drift_model)
        pairs.append(pair_drift(sync.grid, sync.moving[:, i], veh[i], veh[i + 1], fit_x, fit_t, config.drift_model,
                                config.drift_velocity_limit))
    return DifferencePlan.from_pairs(sync.grid, [x for x, _ in pairs], [op for _, op in pairs])


def plan_conversion(sync: SynchronisedPass, config: EstimatorConfig) -> ConversionPlan:
    """The paper's Step 3 operators N(t_k)^-1 on the window (Eqs. 13-21) and kappa (Eq. 40).

    Parameters
    ----------
    sync : SynchronisedPass
    config : EstimatorConfig
        Uses dummy_ends (supports as dummy observation points, value 0).

    Returns
    -------
    ConversionPlan
        ops (m, n_fix, n_mov), kappa (m,).
    """
    ops, kappa = conversion_operators(sync.moving, sync.fixed, sync.length, config.dummy_ends)
    return ConversionPlan(ops, kappa, sync.fixed)


# -- Steps 1-4 (per realisation) -------------------------------------------------------------------------------
def step1(pass_data: PassData, sync: SynchronisedPass, gravity: float) -> ForcedDisplacements:
    """Step 1 (Eqs. 1-3): forced displacement u of each vehicle over its crop.

    Parameters
    ----------
    pass_data : PassData
        Specific force [m/s^2] and laser range [m], validated and missing samples filled.
    sync : SynchronisedPass
        Its tracks give each vehicle's crop and stamps.
    gravity : float
        g [m/s^2] subtracted from the specific force.

    Returns
    -------
    ForcedDisplacements

    Raises
    ------
    Unassessable
        When u overflows (finite but absurd signals), naming the vehicle.
    """
    out = []
    for v, (rec, veh) in enumerate(zip(pass_data.vehicles, sync.vehicles, strict=True), start=1):
        with np.errstate(over="ignore", invalid="ignore"):  # finite but absurd signals overflow: checked below
            u = forced_displacement(veh.t, rec.specific_force[veh.sl], rec.laser_range[veh.sl], gravity)
        if not np.isfinite(u).all():
            peak = float(np.max(np.abs(rec.specific_force[veh.sl])))
            raise Unassessable(f"vehicle {v}: the forced displacement (Step 1) overflows; "
                               f"specific force reaches {peak:.3g} m/s^2")
        out.append(u)
    return ForcedDisplacements(tuple(out))


def step2(forced: ForcedDisplacements, sync: SynchronisedPass, plan: DifferencePlan) -> Differences:
    """Step 2 (Eqs. 5-7): roughness cancelled by differencing each pair at the leader's positions.

    Parameters
    ----------
    forced : ForcedDisplacements
        Step 1's u per vehicle [m].
    sync : SynchronisedPass
        Positions x(t) of each vehicle (U_v(x) is a cubic spline of u against x).
    plan : DifferencePlan
        Grid, evaluation points and drift operators (``plan_differences`` or a method's own).

    Returns
    -------
    Differences
        dy (n_mov, m) on ``plan.grid``.
    """
    values = [position_spline(veh.x, u)(ex) for veh, u, ex in zip(sync.vehicles, forced.u, plan.eval_x, strict=True)]
    m = len(plan.grid)
    dy = np.empty((len(plan.pair_x), m))
    for i, xs in enumerate(plan.pair_x):
        n_i = len(xs)
        e = values[i][:n_i] - values[i + 1][-n_i:]  # Eq. 6: U_i - U_{i+1} at the leader's positions
        dy[i] = plan.drift[i].remove(e[:m], e[m:])  # Eq. 7
    return Differences(plan.grid, dy)


def step3(differences: Differences, conversion: ConversionPlan) -> FixedPointResponses:
    """Step 3 (Eqs. 21-22): D, the differences converted to the fixed points at each instant.

    Parameters
    ----------
    differences : Differences
        dy (n_mov, m) [m].
    conversion : ConversionPlan
        ops (m, n_fix, n_mov) on the same m instants.

    Returns
    -------
    FixedPointResponses
        d (n_fix, m) [m].
    """
    return FixedPointResponses(apply_operators(conversion.ops, differences.dy), conversion.kappa, conversion.fixed,
                               differences.grid)


def step4(responses: FixedPointResponses, baseline: Baseline, config: EstimatorConfig, window: dict | None = None,
          sequence: int = 0, vehicles: int = 0) -> Assessment:
    """Step 4 (Eqs. 23-30, 41): mode shapes from D by SVD, MAC against the baseline, correlation degree F.

    Parameters
    ----------
    responses : FixedPointResponses
        D (n_fix, m') [m] and kappa (m,).
    baseline : Baseline
        Shapes (n_fix, n_modes) at the same fixed points.
    config : EstimatorConfig
        Uses pairing, threshold and method.
    window : dict, optional
        Reported as the Assessment's window.
    sequence, vehicles : int
        The pass's sequence number and vehicle count, reported.

    Returns
    -------
    Assessment
        Valid, with mac_mean (Eq. 29) and the shapes normalised by Eq. 25.
    """
    return assess_d(responses.d, baseline, config, responses.kappa, window, sequence, vehicles, responses.times)


def assess_d(d, baseline: Baseline, config: EstimatorConfig, kappa=None, window=None, sequence=0,
             vehicles=0, times=None) -> Assessment:
    """Step 4 (Eqs. 22-30, 41) on a D matrix against a baseline.

    Parameters
    ----------
    d : array_like, shape (n_fix, m)
        D of Eq. 22 [m].
    baseline : Baseline
        Shapes at the fixed points.
    config : EstimatorConfig
        Uses pairing, threshold, method.
    kappa : array_like, shape (m,), optional
        Eq. 40's condition numbers, reported as max and median (NaN when None).
    window : dict, optional
    sequence, vehicles : int
    times : array_like, shape (m,), optional
        The instants of D's columns [s]; given, the Assessment reports f1 and the energy share
        (``modal_frequency.pass_statistics``).

    Returns
    -------
    Assessment
    """
    n_modes = baseline.mode_count
    shapes, sv = mode_shapes(d, n_modes)
    macs = mac_matrix(shapes, baseline.shapes)  # (estimated, baseline)
    order = pair_modes(macs, config.pairing)
    per_mode = macs[order, np.arange(n_modes)]
    q = generalised_coordinates(d, baseline.shapes)
    kappa = np.asarray(kappa if kappa is not None else [np.nan])
    frequencies_hz, share = pass_statistics(d, times)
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
        frequencies_hz=frequencies_hz,
        band_share=share,
    )
