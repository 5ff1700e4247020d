"""The robust method: the paper's stages (stages.py) with its own Step 2 grid and Step 3.

``RobustEstimator`` has ``pipeline.Estimator``'s interface and returns the same ``Assessment``.
Per pass it composes
1. the paper's position synchronisation and Step 2 / 3 operators (``Estimator.prepare``), plus its
   own Step 2 plan (``_sweep_geometry``): the paper's Eq. 7 fit points, on vehicle 1's clock over
   every sample where all pairs have data (the crop +-1 m), not only the paper's window;
2. the paper's Step 1 (``stages.step1``);
3. Step 2: the paper's ``stages.step2`` on that plan, set to the true value 0 where a pair's
   leader is off the bridge, band-passed (``bandpass.py``), zero phase;
4. Step 3: a penalised smooth (sine-series) fit at each instant over the whole bridge
   (``smooth_conversion.py``) instead of N(t_k)^-1 (Eq. 21), applied by the paper's ``stages.step3``;
   ``conversion='sweep'`` is the global reduced-rank fit (``sweep_fit.py``), measured worse;
5. the paper's Step 4 (``stages.step4``: SVD, Eq. 25 normalisation, MAC) on that D.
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

from bridge_monitor import memo
from bridge_monitor.errors import InputError
from bridge_monitor.pass_data import PassData

from .. import stages
from ..assessment import Assessment
from ..baseline import Baseline
from ..config import EstimatorConfig
from ..methods.robust import CONVERSIONS, WINDOWS
from ..pipeline import Estimator, PreparedPass
from ..stages import ConversionPlan, DifferencePlan, Differences, FixedPointResponses, ForcedDisplacements, Unassessable
from ..step4_mode_shapes import correlation_degree, generalised_coordinates
from .alignment import align_convoy
from .bandpass import bandpass_rows, design
from .smooth_conversion import smooth_operators
from .sweep_fit import fit_sweep, sine_basis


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
    def from_settings(cls, settings: dict) -> RobustConfig:
        """From the method's settings (``EstimatorConfig.settings_of("robust")``, checked by their keys in
        ``methods/robust.py``): ``bandpass``, ``band_low_hz`` and ``band_high_hz`` become ``band_hz``."""
        values = dict(settings)
        band = (values.pop("band_low_hz"), values.pop("band_high_hz"))
        return cls(band_hz=band if values.pop("bandpass") else None, **values)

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
    """Noise-independent geometry of the extended Step 2 and of the robust Step 3."""

    plan: DifferencePlan  # Step 2 on the extended grid plan.grid (M,): vehicle 1's crop stamps [s, relative]
    moving: np.ndarray  # (n_mov, M) leader positions x_i(t_k) [m]
    off_bridge: np.ndarray  # (n_mov, M) leader off [0, L]: dy is 0 there
    paper: np.ndarray  # (M,) bool, the paper's window t_a..t_b
    sweep: np.ndarray  # (M,) bool, all moving points on [0, L]
    rate_hz: float
    smooth: ConversionPlan | None = None  # smooth conversion: operators (m', n_fix, n_mov) on the fit samples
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
        The robust levers; default: the configuration's ``robust.*`` settings (``RobustConfig()`` unless set).
    """

    def __init__(self, config: EstimatorConfig | None = None, baseline: Baseline | None = None,
                 robust: RobustConfig | None = None):
        self.config = config or EstimatorConfig()
        self.baseline = baseline
        self.robust = robust or RobustConfig.from_settings(self.config.settings_of("robust"))
        self._paper = Estimator(self.config, baseline)
        self._sweep: _Sweep | None = None
        self._aligned: RobustEstimator | None = None  # assesses the aligned passes (align=True)

    def prepare(self, pass_data: PassData) -> PreparedPass | Assessment:
        """Validate and prepare a pass: the paper's prepare, plus the extended Step 2 plan and Step 3 operators.

        Parameters
        ----------
        pass_data : PassData

        Returns
        -------
        PreparedPass or Assessment
            An invalid Assessment when the pass (or this configuration on it) cannot be assessed.
        """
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
            ops = smooth_operators(sw.moving[:, idx].T, pp.sync.fixed, pp.length, self._terms(pp), rc.smoothing)
            sw.smooth = ConversionPlan(ops, pp.conversion.kappa, pp.sync.fixed)  # kappa: the paper's, reported
        return pp

    def _terms(self, pp: PreparedPass) -> int:
        return self.robust.sine_terms or len(pp.sync.fixed) + 1

    def _unusable(self, pp: PreparedPass, samples: int) -> str | None:
        """Why this configuration cannot assess this pass (None when it can)."""
        rc, n_mov = self.robust, len(pp.vehicles) - 1
        if samples < self.config.min_window_samples:
            return (f"robust: {samples} samples with every moving point on the bridge in the {rc.window} window "
                    f"(need {self.config.min_window_samples})")
        if rc.conversion == "smooth" and rc.smoothing == 0 and self._terms(pp) > n_mov:
            return f"robust: sine_terms {self._terms(pp)} > {n_mov} moving points needs smoothing > 0"
        if rc.conversion == "sweep" and (rc.rank or min(n_mov - 1, len(pp.sync.fixed))) >= n_mov:
            return f"robust: the sweep fit needs rank < {n_mov} (the moving points)"
        return None

    def _window(self) -> np.ndarray:
        """Samples of the extended grid that Step 3 uses: the whole bridge or the paper's window."""
        sw = self._geometry()
        return sw.sweep if self.robust.window == "bridge" else sw.paper

    def _geometry(self) -> _Sweep:
        """The prepared pass's extended-grid geometry (``prepare`` sets it before any step runs)."""
        assert self._sweep is not None, "RobustEstimator: prepare() a valid pass before its steps"
        return self._sweep

    def _prepared(self) -> PreparedPass:
        """The paper estimator's prepared pass (set by ``prepare`` together with the geometry)."""
        pp = self._paper._prepared
        assert pp is not None, "RobustEstimator: prepare() a valid pass before its steps"
        return pp

    def run(self, pass_data: PassData) -> Assessment:
        """Assess a pass as ``Estimator.run`` does (the prepared work reused for the same stamps and counts):
        the paper's Step 1, this method's Steps 2 and 3, the paper's Step 4; or align first (``align``)."""
        if self._sweep is None or not self._paper._same_pass(pass_data):
            pp = self.prepare(pass_data)
            if isinstance(pp, Assessment):
                return pp
        ready = self._paper.ready(pass_data, prepared=True)  # missing samples filled, signals validated
        if isinstance(ready, Assessment):
            return ready
        pass_data, filled = ready
        prepared = self._prepared()
        try:
            forced = self._paper.step1(pass_data, prepared)  # the paper's Step 1
            self._paper.check_clocks(prepared, forced)
            if self.robust.align:
                return self._run_aligned(pass_data, forced)
            responses, coords = self.step3(self.step2(forced, prepared), prepared)
        except Unassessable as exc:
            return self._paper._invalid(pass_data, exc)
        return self.step4(responses, coords, prepared, pass_data, filled)

    def _run_aligned(self, pass_data: PassData, forced: ForcedDisplacements) -> Assessment:
        """Lever 3: refine the followers' count positions by their road profiles (``align_convoy``), then
        assess the crop with those positions as sub-count 'counts'. The positions depend on the signals,
        so this prepares once per realisation (on a second estimator; the count fit stays prepared). Inside
        ``memo.sharing()`` the alignment of the same inputs is done once (the ``frequency`` method runs
        robust's stages on the same pass)."""
        pp = self._prepared()
        start = float(pp.sync.bridge_start)
        ts, xs, us = [v.t for v in pp.vehicles], [v.x + start for v in pp.vehicles], list(forced.u)
        found = memo.recall(memo.digest("align_convoy", len(ts), *ts, *xs, *us), lambda: align_convoy(ts, xs, us))
        xs = [pp.vehicles[0].x + start] + [al.x for al in found]
        records = tuple(dataclasses.replace(rec.slice(v.sl), distance=np.maximum.accumulate(x))
                        for rec, v, x in zip(pass_data.vehicles, pp.vehicles, xs, strict=True))
        if self._aligned is None:
            self._aligned = RobustEstimator(self.config, self.baseline, dataclasses.replace(self.robust, align=False))
        a = self._aligned.run(dataclasses.replace(pass_data, vehicles=records))
        used = [al.used for al in found]
        return dataclasses.replace(a, window={**a.window, "alignment_used": used})

    def step2(self, forced: ForcedDisplacements, pp: PreparedPass) -> Differences:
        """Step 2: the paper's Eqs. 5-7 (``stages.step2``) on the extended grid, zero off the bridge, band-passed.

        Parameters
        ----------
        forced : ForcedDisplacements
            The paper's Step 1.
        pp : PreparedPass
            This estimator's prepared pass.

        Returns
        -------
        Differences
            dy (n_mov, M) [m] on the extended grid (M samples).
        """
        sw = self._geometry()
        dy = stages.step2(forced, pp.sync, sw.plan).dy
        band = self.robust.band_hz
        if band is not None:
            assert sw.sos is not None, "prepare() designs the band-pass whenever band_hz is set"
            dy[sw.off_bridge] = 0.0
            dy = bandpass_rows(dy, sw.sos, round(self.robust.pad_s * sw.rate_hz))
        return Differences(sw.plan.grid, dy)

    def step3(self, differences: Differences, pp: PreparedPass) -> tuple[FixedPointResponses, np.ndarray | None]:
        """Step 3: D at the paper's fixed points, and the fitted coordinates (sweep conversion only).

        Parameters
        ----------
        differences : Differences
            dy (n_mov, M) on the extended grid.
        pp : PreparedPass

        Returns
        -------
        (responses, coords) : FixedPointResponses and ndarray of shape (r, m') or None
            D (n_fix, m') on the samples the conversion uses; ``coords`` are the sweep fit's
            generalised coordinates (D has rank r < n_fix).
        """
        sw = self._geometry()
        rc = self.robust
        dy = differences.dy
        if rc.conversion == "pointwise":  # the paper's Step 3 on the paper's window (Eq. 21)
            return stages.step3(Differences(differences.grid[sw.paper], dy[:, sw.paper]), pp.conversion), None
        idx = sw.fit_idx
        assert idx is not None, "prepare() picks the fit samples of every valid pass"
        if rc.conversion == "smooth":
            assert sw.smooth is not None, "prepare() builds the smooth operators for conversion='smooth'"
            return stages.step3(Differences(differences.grid[idx], dy[:, idx]), sw.smooth), None
        n_mov, fixed = len(pp.vehicles) - 1, pp.sync.fixed
        rank = rc.rank or min(n_mov - 1, len(fixed))
        fit = fit_sweep(dy[:, idx], sw.moving[:, idx], pp.length, rank, rc.basis_count, rc.curvature_penalty)
        phi = sine_basis(fixed, pp.length, rc.basis_count) @ fit.coef.T  # (n_fix, r)
        return FixedPointResponses(phi @ fit.coords, pp.conversion.kappa, fixed, differences.grid[idx]), fit.coords

    def step4(self, responses: FixedPointResponses, coords: np.ndarray | None, pp: PreparedPass,
              pass_data: PassData, filled: int) -> Assessment:
        """Step 4: the paper's (``stages.step4``); with a reduced-rank D, F (Eq. 41) of the fitted modes.

        Parameters
        ----------
        responses : FixedPointResponses
        coords : ndarray of shape (r, m') or None
            The sweep fit's coordinates (``step3``).
        pp : PreparedPass
        pass_data : PassData
        filled : int
            Missing samples filled.

        Returns
        -------
        Assessment
        """
        rc = self.robust
        d = responses.d
        window = {**pp.window, "method": "robust", "conversion": rc.conversion, "band_hz": rc.band_hz,
                  "fit_samples": int(d.shape[1]), "missing_samples_filled": filled}
        a = stages.step4(responses, pp.baseline, self.config, window, pass_data.sequence, pass_data.vehicle_count)
        if coords is not None:  # D has rank r < n_fix: F of the fitted modes' coordinates (Eq. 41)
            q = generalised_coordinates(d, pp.baseline.shapes[:, :coords.shape[0]])
            a = dataclasses.replace(a, correlation_degree=correlation_degree(q) if q.shape[0] > 1 else 0.0)
        return a


def _sweep_geometry(pp: PreparedPass, config: EstimatorConfig) -> _Sweep:
    """The extended Step 2 plan (the paper's drift-fit points, every sample where all pairs have data) and the
    sweep window for a prepared pass."""
    sync = pp.sync
    veh = sync.vehicles
    n_mov = len(veh) - 1
    t1 = veh[0].t
    moving = np.stack([np.interp(t1, veh[i].t, veh[i].x, left=np.nan, right=np.nan) for i in range(n_mov)])
    ok = np.all(np.isfinite(moving), axis=0)
    for i in range(n_mov):  # the follower must have data where its leader is
        ok &= (moving[i] >= veh[i + 1].x[0]) & (moving[i] <= veh[i + 1].x[-1])
    grid, moving = t1[ok], moving[:, ok]
    pairs = []
    for i in range(n_mov):
        lead, foll = veh[i], veh[i + 1]
        fit_x = pp.differences.fit_x(i)  # the paper's drift-fit points (crossings, off-bridge samples)
        fit_t = np.interp(fit_x, lead.x, lead.t)
        fit_t[:2] = lead.t_in, lead.t_out
        pairs.append(stages.pair_drift(grid, moving[i], lead, foll, fit_x, fit_t, config.drift_model,
                                       config.drift_velocity_limit))
    plan = DifferencePlan.from_pairs(grid, [x for x, _ in pairs], [op for _, op in pairs])
    off = (moving < 0.0) | (moving > sync.length)
    paper = (grid >= sync.grid[0]) & (grid <= sync.grid[-1])
    if int(paper.sum()) != len(sync.grid):
        raise AssertionError("the extended grid must contain the paper's window")
    sweep = np.all(~off, axis=0)
    rate = 1.0 / float(np.median(np.diff(grid)))
    return _Sweep(plan, moving, off, paper, sweep, rate)
