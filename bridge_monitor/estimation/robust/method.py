"""The robust method: the paper's Steps 1, 2 and 4 around a band-passed, global Step 3.

``RobustEstimator`` has ``pipeline.Estimator``'s interface and returns the same ``Assessment``.
Per pass it
1. reuses the paper's validation, positions, crossings and drift model (``Estimator.prepare``);
2. computes the Step-2 differences (Eqs. 5-7) on vehicle 1's clock over every sample where all
   pairs have data (the crop +-1 m), not only the paper's window, and sets them to their true
   value 0 where a pair's leader is off the bridge;
3. band-passes them (``bandpass.py``), zero phase;
4. converts them to the paper's fixed points by a penalised smooth (sine-series) fit at each
   instant over the whole bridge (``smooth_conversion.py``) instead of N(t_k)^-1 (Eq. 21);
   ``conversion='sweep'`` is the global reduced-rank fit (``sweep_fit.py``), measured worse;
5. Step 4 (SVD, Eq. 25 normalisation, MAC) as the paper, on that D.
``RobustConfig`` switches each lever off for the ablation (``band_hz=None``;
``conversion='pointwise'`` is the paper's Step 3 on the paper's window); ``align=True`` adds the
road-profile alignment (``alignment.py``) of the followers. Equations and measurements:
docs/robust.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bridge_monitor.errors import InputError
from bridge_monitor.pass_data import PassData

from ..assessment import Assessment
from ..baseline import Baseline
from ..pipeline import Estimator, EstimatorConfig, PreparedPass, assess_d
from ..step1_forced_displacement import forced_displacement
from ..step2_roughness_cancellation import drift_operator
from ..step3_fixed_points import apply_operators
from ..step4_mode_shapes import correlation_degree, generalised_coordinates
from ..synchronisation import position_spline
from .alignment import align_convoy
from .bandpass import bandpass_rows, design
from .smooth_conversion import smooth_operators
from .sweep_fit import fit_sweep, sine_basis

CONVERSIONS = ("smooth", "pointwise", "sweep")
WINDOWS = ("bridge", "paper")


@dataclass(frozen=True)
class RobustConfig:
    """Settings of the robust levers (SI). ``band_hz`` None: no band-pass."""

    band_hz: tuple[float, float] | None = (2.0, 60.0)
    filter_order: int = 4
    pad_s: float = 1.0  # zeros on each side before filtering (the true dy off the bridge)
    conversion: str = "smooth"
    sine_terms: int | None = None  # smooth conversion: B; None: n_fix + 1
    smoothing: float = 3e-3  # smooth conversion: curvature penalty lam (docs/robust.md: 1e-3, 1e-2 measured worse)
    rank: int | None = None  # sweep fit: shapes fitted; None: min(n_mov - 1, n_fix)
    basis_count: int = 6  # sweep fit: sine terms
    curvature_penalty: float = 0.0  # sweep fit
    window: str = "bridge"  # sweep fit over 'bridge' (all moving points on [0, L]) or the 'paper' window
    decimate_hz: float | None = 250.0  # Step 3 on samples thinned to about this rate (band-passed only)
    align: bool = True  # road-profile alignment of the followers (alignment.py) before Step 2, per pass

    def __post_init__(self):
        def bad(key, why):
            raise InputError(f"robust config: {key} {why}, got {getattr(self, key)!r}")

        def number(v):
            return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)

        def count(v):
            return not isinstance(v, bool) and isinstance(v, int) and v >= 1

        band = self.band_hz
        if band is not None and not (isinstance(band, (tuple, list)) and len(band) == 2
                                     and all(number(v) for v in band) and 0 <= band[0] < band[1]):
            bad("band_hz", "must be null or [low, high] in Hz with 0 <= low < high")
        for key in ("pad_s", "smoothing", "curvature_penalty"):
            if not number(getattr(self, key)) or getattr(self, key) < 0:
                bad(key, "must be a finite number >= 0")
        for key in ("filter_order", "basis_count"):
            if not count(getattr(self, key)):
                bad(key, "must be a positive integer")
        for key in ("sine_terms", "rank"):
            if getattr(self, key) is not None and not count(getattr(self, key)):
                bad(key, "must be null or a positive integer")
        if self.decimate_hz is not None and not (number(self.decimate_hz) and self.decimate_hz > 0):
            bad("decimate_hz", "must be null or a number > 0")
        if self.conversion not in CONVERSIONS:
            bad("conversion", f"must be one of {', '.join(CONVERSIONS)}")
        if self.window not in WINDOWS:
            bad("window", f"must be one of {', '.join(WINDOWS)}")
        if not isinstance(self.align, bool):
            bad("align", "must be true or false")

    @classmethod
    def from_mapping(cls, values: dict | None) -> RobustConfig:
        """From a plain dict (e.g. a YAML section); unknown keys are an InputError naming the key."""
        names = sorted(f.name for f in dataclasses.fields(cls))
        kwargs: dict[str, Any] = {}
        for key, value in sorted((values or {}).items()):
            if key not in names:
                raise InputError(f"robust config: unknown key {key!r} (known: {', '.join(names)})")
            kwargs[key] = tuple(value) if key == "band_hz" and isinstance(value, list) else value  # YAML lists
        return cls(**kwargs)


@dataclass
class _Sweep:
    """Noise-independent geometry of the extended Step 2 and of the sweep fit."""

    grid: np.ndarray  # (M,) vehicle 1's crop stamps where every pair has data [s, relative]
    moving: np.ndarray  # (n_mov, M) leader positions x_i(t_k) [m]
    eval_x: list  # per vehicle: positions where U_v is needed [as leader, as follower]
    pair_len: list  # per pair: number of evaluation points (grid + drift-fit points)
    drift: list  # per pair: DriftOperator on the extended grid
    off_bridge: np.ndarray  # (n_mov, M) leader off [0, L]: dy is 0 there
    paper: np.ndarray  # (M,) bool, the paper's window t_a..t_b
    sweep: np.ndarray  # (M,) bool, all moving points on [0, L]
    rate_hz: float
    smooth_ops: np.ndarray | None = None  # (m, n_fix, n_mov) on the fit window, smooth conversion
    fit_idx: np.ndarray | None = None  # samples of the extended grid Step 3 uses (window, thinned)
    sos: np.ndarray | None = None  # band-pass sections


class RobustEstimator:
    """The robust method (docs/robust.md): ``pipeline.Estimator``'s interface, the same ``Assessment``.

    Parameters
    ----------
    config : EstimatorConfig, optional
        The paper method's settings (validation, positions, drift model, Step 4); default ``EstimatorConfig()``.
    baseline : Baseline, optional
        Shapes at the paper's fixed points; None: sines.
    robust : RobustConfig, optional
        The robust levers; default ``RobustConfig()``.
    """

    def __init__(self, config: EstimatorConfig | None = None, baseline: Baseline | None = None,
                 robust: RobustConfig | None = None):
        self.config = config or EstimatorConfig()
        self.baseline = baseline
        self.robust = robust or RobustConfig()
        self._paper = Estimator(self.config, baseline)
        self._sweep: _Sweep | None = None
        self._aligned: RobustEstimator | None = None  # assesses the aligned passes (align=True)

    def prepare(self, pass_data: PassData) -> PreparedPass | Assessment:
        """Validate and prepare a pass (the paper's prepare, plus the sweep geometry)."""
        pp = self._paper.prepare(pass_data)
        if isinstance(pp, Assessment):
            self._sweep = None
            return pp
        sw = self._sweep = _sweep_geometry(pp, self.config)
        rc = self.robust
        idx = np.flatnonzero(self._window())
        if rc.band_hz is not None:
            sw.sos = design(rc.band_hz[0], rc.band_hz[1], sw.rate_hz, rc.filter_order)
            if rc.decimate_hz:  # band-limited: thinning keeps the SVD's energies (and costs a quarter)
                idx = idx[::max(1, int(sw.rate_hz // rc.decimate_hz))]
        sw.fit_idx = idx
        why = self._unusable(pp, len(idx))
        if why:
            self._sweep = None
            return Assessment.invalid(why, sequence=pass_data.sequence, vehicles=pass_data.vehicle_count,
                                      threshold=self.config.threshold, baseline=pp.baseline.source,
                                      method=self.config.method)
        if rc.conversion == "smooth":
            sw.smooth_ops = smooth_operators(sw.moving[:, idx].T, pp.fixed, pp.length, self._terms(pp),
                                             rc.smoothing)
        return pp

    def _terms(self, pp: PreparedPass) -> int:
        return self.robust.sine_terms or len(pp.fixed) + 1

    def _unusable(self, pp: PreparedPass, samples: int) -> str | None:
        """Why this configuration cannot assess this pass (None when it can)."""
        rc, n_mov = self.robust, len(pp.vehicles) - 1
        if samples < self.config.min_window_samples:
            return (f"robust: {samples} samples with every moving point on the bridge in the {rc.window} window "
                    f"(need {self.config.min_window_samples})")
        if rc.conversion == "smooth" and rc.smoothing == 0 and self._terms(pp) > n_mov:
            return f"robust: sine_terms {self._terms(pp)} > {n_mov} moving points needs smoothing > 0"
        if rc.conversion == "sweep" and (rc.rank or min(n_mov - 1, len(pp.fixed))) >= n_mov:
            return f"robust: the sweep fit needs rank < {n_mov} (the moving points)"
        return None

    def _window(self) -> np.ndarray:
        """Samples of the extended grid that Step 3 uses: the whole bridge or the paper's window."""
        return self._sweep.sweep if self.robust.window == "bridge" else self._sweep.paper

    def run(self, pass_data: PassData) -> Assessment:
        """Assess a pass; reuses the prepared work when stamps and counts are the prepared pass's."""
        if self._sweep is None or not self._paper._same_pass(pass_data):
            pp = self.prepare(pass_data)
            if isinstance(pp, Assessment):
                return pp
        ready = self._paper.ready(pass_data, prepared=True)  # missing samples filled, signals validated
        if isinstance(ready, Assessment):
            return ready
        pass_data, filled = ready
        pp = self._paper._prepared
        if self.robust.align:
            return self._run_aligned(pass_data)
        dy = self.differences(pass_data)
        d, coords = self._convert(pp, dy)
        rc = self.robust
        window = {**pp.window, "method": "robust", "conversion": rc.conversion, "band_hz": rc.band_hz,
                  "fit_samples": int(d.shape[1]), "missing_samples_filled": filled}
        a = assess_d(d, pp.baseline, self.config, pp.kappa, window, pass_data.sequence, pass_data.vehicle_count)
        if coords is not None:  # D has rank r < n_fix: F of the fitted modes' coordinates (Eq. 41)
            q = generalised_coordinates(d, pp.baseline.shapes[:, :coords.shape[0]])
            a = dataclasses.replace(a, correlation_degree=correlation_degree(q) if q.shape[0] > 1 else 0.0)
        return a

    def _run_aligned(self, pass_data: PassData) -> Assessment:
        """Lever 3: refine the followers' count positions by their road profiles (``align_convoy``), then
        assess the crop with those positions as sub-count 'counts'. The positions depend on the signals,
        so this prepares once per realisation (on a second estimator; the count fit stays prepared)."""
        pp = self._paper._prepared
        us = [forced_displacement(v.t, rec.specific_force[v.sl], rec.laser_range[v.sl], self.config.gravity)
              for rec, v in zip(pass_data.vehicles, pp.vehicles, strict=True)]
        start = float(pp.bridge_start)
        found = align_convoy([v.t for v in pp.vehicles], [v.x + start for v in pp.vehicles], us)
        xs = [pp.vehicles[0].x + start] + [al.x for al in found]
        records = tuple(dataclasses.replace(rec.slice(v.sl), distance=np.maximum.accumulate(x))
                        for rec, v, x in zip(pass_data.vehicles, pp.vehicles, xs, strict=True))
        if self._aligned is None:
            self._aligned = RobustEstimator(self.config, self.baseline, dataclasses.replace(self.robust, align=False))
        a = self._aligned.run(dataclasses.replace(pass_data, vehicles=records))
        used = [al.used for al in found]
        return dataclasses.replace(a, window={**a.window, "alignment_used": used})

    def differences(self, pass_data: PassData) -> np.ndarray:
        """Step 2 (Eqs. 5-7) on the extended grid, zero off the bridge, band-passed: (n_mov, M)."""
        sw = self._sweep
        pp = self._paper._prepared
        values = []
        for rec, veh, ex in zip(pass_data.vehicles, pp.vehicles, sw.eval_x, strict=True):
            u = forced_displacement(veh.t, rec.specific_force[veh.sl], rec.laser_range[veh.sl], self.config.gravity)
            values.append(position_spline(veh.x, u)(ex))
        n_mov, big_m = sw.moving.shape
        dy = np.empty((n_mov, big_m))
        for i in range(n_mov):
            n_i = sw.pair_len[i]
            e = values[i][:n_i] - values[i + 1][-n_i:]  # Eq. 6
            dy[i] = sw.drift[i].remove(e[:big_m], e[big_m:])  # Eq. 7
        band = self.robust.band_hz
        if band is not None:
            dy[sw.off_bridge] = 0.0
            dy = bandpass_rows(dy, sw.sos, round(self.robust.pad_s * sw.rate_hz))
        return dy

    def _convert(self, pp: PreparedPass, dy: np.ndarray):
        """Step 3: D (n_fix, m) and the fitted coordinates (None for the pointwise conversion)."""
        sw = self._sweep
        rc = self.robust
        if rc.conversion == "pointwise":
            return apply_operators(pp.ops, dy[:, sw.paper]), None  # Eq. 21 as the paper
        idx = sw.fit_idx
        if rc.conversion == "smooth":
            return apply_operators(sw.smooth_ops, dy[:, idx]), None
        n_mov, n_fix = len(pp.vehicles) - 1, len(pp.fixed)
        rank = rc.rank or min(n_mov - 1, n_fix)
        fit = fit_sweep(dy[:, idx], sw.moving[:, idx], pp.length, rank, rc.basis_count, rc.curvature_penalty)
        phi = sine_basis(pp.fixed, pp.length, rc.basis_count) @ fit.coef.T  # (n_fix, r)
        return phi @ fit.coords, fit.coords


def _sweep_geometry(pp: PreparedPass, config: EstimatorConfig) -> _Sweep:
    """Extended Step-2 grid, per-pair drift operators and the sweep window for a prepared pass."""
    veh = pp.vehicles
    n_mov = len(veh) - 1
    t1 = veh[0].t
    moving = np.stack([np.interp(t1, veh[i].t, veh[i].x, left=np.nan, right=np.nan) for i in range(n_mov)])
    ok = np.all(np.isfinite(moving), axis=0)
    for i in range(n_mov):  # the follower must have data where its leader is
        ok &= (moving[i] >= veh[i + 1].x[0]) & (moving[i] <= veh[i + 1].x[-1])
    grid, moving = t1[ok], moving[:, ok]
    pair_x, drift = [], []
    for i in range(n_mov):
        lead, foll = veh[i], veh[i + 1]
        fit_x = pp.pair_x[i][len(pp.grid):]  # the paper's drift-fit points (crossings, off-bridge samples)
        fit_t = np.interp(fit_x, lead.x, lead.t)
        fit_t[:2] = lead.t_in, lead.t_out
        xs = np.concatenate([moving[i], fit_x])
        drift.append(drift_operator(grid, np.interp(moving[i], foll.x, foll.t), fit_t,
                                    np.interp(fit_x, foll.x, foll.t), lead.t_in, lead.t_out, config.drift_model))
        pair_x.append(xs)
    # vehicle v: its points as the leader of pair v first, then as the follower of pair v - 1
    eval_x = [np.concatenate([pair_x[j] for j in (v, v - 1) if 0 <= j < n_mov]) for v in range(n_mov + 1)]
    pair_len = [len(xs) for xs in pair_x]
    length = pp.length
    off = (moving < 0.0) | (moving > length)
    paper = (grid >= pp.grid[0]) & (grid <= pp.grid[-1])
    if int(paper.sum()) != len(pp.grid):
        raise AssertionError("the extended grid must contain the paper's window")
    sweep = np.all(~off, axis=0)
    rate = 1.0 / float(np.median(np.diff(grid)))
    return _Sweep(grid, moving, eval_x, pair_len, drift, off, paper, sweep, rate)
