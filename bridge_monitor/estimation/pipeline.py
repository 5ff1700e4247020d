"""The ``paper`` method: the paper's stages (stages.py) composed; ``estimate(pass, config, baseline) -> Assessment``.

``Estimator(config, baseline).prepare(pass)`` runs the noise-independent stages once (missing
samples, validation, position synchronisation, Step 2's drift operators, Step 3's N(t_k)^-1);
``.run(pass)`` then costs only Steps 1-4 on the accelerometer and laser signals. For a pass with
the same stamps and distances as the prepared one the result equals ``estimate()``; for any other
pass ``run`` prepares afresh. Each stage is a method of ``Estimator`` (``synchronise``,
``plan_differences``, ``plan_conversion``, ``step1`` ... ``step4``) calling its function in
stages.py, so a method that changes one step overrides that one (docs/architecture.md,
"Estimation stages").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bridge_monitor.pass_data import PassData, ns_to_seconds

from . import clocks, methods, stages
from .assessment import Assessment
from .baseline import Baseline
from .config import EstimatorConfig
from .missing_samples import MissingSampleError, fill_missing
from .stages import (
    SIGNALS,
    ConversionPlan,
    DifferencePlan,
    Differences,
    FixedPointResponses,
    ForcedDisplacements,
    SynchronisedPass,
    Unassessable,
    VehicleTrack,
    assess_d,
    crop_bounds,
    relative_clock,
    validate_signals,
)
from .synchronisation import crop_slice, exit_extension_needed

__all__ = ["SIGNALS", "Estimator", "EstimatorConfig", "Intermediates", "PreparedPass", "assess_d", "crop_bounds",
           "estimate", "needs_exit_extension", "relative_clock", "validate_signals"]

_Invalid = Unassessable  # the name this module used before stages.py


@dataclass(frozen=True)
class PreparedPass:
    """The noise-independent stages of one pass, kept by the estimator to run realisations on.

    Attributes
    ----------
    sync : SynchronisedPass
        Position synchronisation (positions, crossings, window, fixed points, baseline).
    differences : DifferencePlan
        Step 2's evaluation points and Eq. 7 operators.
    conversion : ConversionPlan
        Step 3's N(t_k)^-1 (m, n_fix, n_mov) and kappa (m,).
    window : dict
        The Assessment's window (``stages.window_info``).
    stamps, distances : tuple of ndarray, length n_ve
        The given pass's stamps [s] and distances [m], to recognise the same pass.
    sequence : int
        The pass's sequence number.
    """

    sync: SynchronisedPass
    differences: DifferencePlan
    conversion: ConversionPlan
    window: dict
    stamps: tuple
    distances: tuple
    sequence: int

    @property
    def vehicles(self) -> tuple[VehicleTrack, ...]:
        """``sync.vehicles``: the n_ve tracks."""
        return self.sync.vehicles

    @property
    def baseline(self) -> Baseline:
        """``sync.baseline``."""
        return self.sync.baseline

    @property
    def length(self) -> float:
        """``sync.length``: L [m]."""
        return self.sync.length

    @property
    def ref_s(self) -> float:
        """``sync.ref_s``: stamp of relative time 0 [s]."""
        return self.sync.ref_s


@dataclass
class Intermediates:
    """What Steps 1-3 computed, for tests and diagnostics.

    Attributes
    ----------
    grid : ndarray, shape (m,)
        Leader-clock times of the window [s], absolute (the pass's own stamps).
    moving : ndarray, shape (m, n_mov)
        Moving observation points x_i(t_k) [m].
    dy : ndarray, shape (n_mov, m)
        Step 2 after Eq. 7 [m].
    d : ndarray, shape (n_fix, m)
        D of Eq. 22 [m].
    kappa : ndarray, shape (m,)
        Eq. 40.
    fixed : ndarray, shape (n_fix,)
        Fixed points [m].
    filled : int
        Missing samples interpolated (missing_samples.py).
    """

    grid: np.ndarray
    moving: np.ndarray
    dy: np.ndarray
    d: np.ndarray
    kappa: np.ndarray
    fixed: np.ndarray
    filled: int = 0


class Estimator:
    """The ``paper`` method: the stages of stages.py composed, with a fixed config and baseline.

    Parameters
    ----------
    config : EstimatorConfig, optional
        Default ``EstimatorConfig()``.
    baseline : Baseline, optional
        Shapes at the fixed points; None: sines at the pass's fixed points.

    Each stage is a method below; a method that changes a step subclasses this and overrides that
    stage (its result type stays the same), keeping the caching and the invalid-pass handling.
    """

    def __init__(self, config: EstimatorConfig | None = None, baseline: Baseline | None = None):
        self.config = config or EstimatorConfig()
        self.baseline = baseline
        self._prepared: PreparedPass | None = None

    # -- the paper's stages (stages.py); override the ones a method changes -------------------------
    def synchronise(self, pass_data: PassData) -> SynchronisedPass:
        """Position synchronisation and the window (``stages.synchronise``)."""
        return stages.synchronise(pass_data, self.config, self.baseline)

    def plan_differences(self, sync: SynchronisedPass) -> DifferencePlan:
        """Step 2's noise-independent part (``stages.plan_differences``)."""
        return stages.plan_differences(sync, self.config)

    def plan_conversion(self, sync: SynchronisedPass) -> ConversionPlan:
        """Step 3's operators (``stages.plan_conversion``)."""
        return stages.plan_conversion(sync, self.config)

    def step1(self, pass_data: PassData, prepared: PreparedPass) -> ForcedDisplacements:
        """Step 1, Eqs. 1-3 (``stages.step1``)."""
        return stages.step1(pass_data, prepared.sync, self.config.gravity)

    def step2(self, forced: ForcedDisplacements, prepared: PreparedPass) -> Differences:
        """Step 2, Eqs. 5-7 (``stages.step2``)."""
        return stages.step2(forced, prepared.sync, prepared.differences)

    def step3(self, differences: Differences, prepared: PreparedPass) -> FixedPointResponses:
        """Step 3, Eqs. 21-22 (``stages.step3``)."""
        return stages.step3(differences, prepared.conversion)

    def step4(self, responses: FixedPointResponses, prepared: PreparedPass, pass_data: PassData,
              filled: int) -> Assessment:
        """Step 4, Eqs. 23-30, 41 (``stages.step4``); the window records the filled samples."""
        window = {**prepared.window, "missing_samples_filled": filled}
        return stages.step4(responses, prepared.baseline, self.config, window, pass_data.sequence,
                            pass_data.vehicle_count)

    # -- noise-independent work -------------------------------------------------------------
    def prepare(self, pass_data: PassData) -> PreparedPass | Assessment:
        """Prepare a pass once (missing samples, synchronisation, Step 2 and 3 operators).

        Parameters
        ----------
        pass_data : PassData
            Its stamps and distances decide everything prepared; its signals are only validated.

        Returns
        -------
        PreparedPass or Assessment
            An invalid Assessment instead when the pass cannot be assessed.
        """
        try:
            self._prepared = self._prepare(self._fill(pass_data)[0])
        except (Unassessable, MissingSampleError) as exc:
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
        sync = self.synchronise(given)
        return PreparedPass(
            sync=sync,
            differences=self.plan_differences(sync),
            conversion=self.plan_conversion(sync),
            window=stages.window_info(sync),
            stamps=tuple(rec.stamps for rec in given.vehicles),
            distances=tuple(rec.distance for rec in given.vehicles),
            sequence=given.sequence,
        )

    def _same_pass(self, p: PassData) -> bool:
        pp = self._prepared
        if pp is None or p.vehicle_count != len(pp.vehicles):
            return False
        if p.bridge_start != pp.sync.bridge_start or p.bridge_length != pp.length:
            return False
        return all(
            (a.stamps is s or np.array_equal(a.stamps, s)) and (a.distance is d or np.array_equal(a.distance, d))
            for a, s, d in zip(p.vehicles, pp.stamps, pp.distances, strict=True)
        )

    # -- per-realisation work ---------------------------------------------------------------
    def ready(self, pass_data: PassData, prepared=None) -> tuple[PassData, int] | Assessment:
        """The pass with missing samples filled and its signals validated, prepared (unless ``prepared``
        says it already is), and the number of filled samples; or an invalid Assessment. Every method's
        per-realisation path starts here.

        Parameters
        ----------
        pass_data : PassData
        prepared : bool, optional
            None: prepare unless the stamps and distances are the prepared pass's; True: do not prepare.

        Returns
        -------
        (pass_data, filled) or Assessment
            The filled pass and the samples filled in the crops, or an invalid Assessment.
        """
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
        except Unassessable as exc:
            return self._invalid(pass_data, exc)
        return pass_data, filled

    def _steps(self, pass_data: PassData) -> tuple[PreparedPass, Differences, FixedPointResponses, int] | Assessment:
        """Steps 1-3 on a pass (prepared if it is not), or an invalid Assessment."""
        ready = self.ready(pass_data)
        if isinstance(ready, Assessment):
            return ready
        pass_data, filled = ready
        pp = self._prepared
        assert pp is not None, "ready() prepares the pass"
        try:
            forced = self.step1(pass_data, pp)
            self.check_clocks(pp, forced)
            differences = self.step2(forced, pp)
            return pp, differences, self.step3(differences, pp), filled
        except Unassessable as exc:
            return self._invalid(pass_data, exc)

    def check_clocks(self, pp: PreparedPass, forced: ForcedDisplacements) -> None:
        """Refuse (``Unassessable``) a pass whose clocks or places are beyond the method's tolerance
        (``clocks.judge``; only with ``vehicle_spacing_m`` set)."""
        if self.config.vehicle_spacing_m is None:
            return
        why = clocks.judge(pp.sync, forced.u, self.config.method, self.config.vehicle_spacing_m)
        if why:
            raise Unassessable(why)

    def intermediates(self, pass_data: PassData) -> Intermediates | Assessment:
        """Steps 1-3 results (or an invalid Assessment). Missing samples are filled first (missing_samples.py).

        Parameters
        ----------
        pass_data : PassData
            A realisation of the prepared pass (same stamps and distances), or any pass: prepared afresh.

        Returns
        -------
        Intermediates or Assessment
        """
        got = self._steps(pass_data)
        if isinstance(got, Assessment):
            return got
        pp, differences, responses, filled = got
        return Intermediates(differences.grid + pp.ref_s, pp.sync.moving, differences.dy, responses.d,
                             responses.kappa, responses.fixed, filled)

    def run(self, pass_data: PassData) -> Assessment:
        """Steps 1-4 on a pass (reusing the prepared work when the stamps and counts are the same).

        Parameters
        ----------
        pass_data : PassData
            As for ``intermediates``.

        Returns
        -------
        Assessment
            Invalid (with a reason) when the pass cannot be assessed.
        """
        got = self._steps(pass_data)
        if isinstance(got, Assessment):
            return got
        pp, _, responses, filled = got
        try:
            return self.step4(responses, pp, pass_data, filled)
        except Unassessable as exc:
            return self._invalid(pass_data, exc)


def needs_exit_extension(config: EstimatorConfig, bridge_start: float, bridge_length: float,
                         lead_stamps_ns, lead_distance, stamps_ns, distance) -> bool:
    """Whether the estimator fits a vehicle's positions over samples after its crop end (fit_crop).

    ``stamps_ns``/``distance`` hold the vehicle's samples up to at least its crop end, ``lead_*`` vehicle
    1's up to at least its crop start; only those decide, on the estimator's own clock (relative_clock), so
    the sync node gets the answer the estimator will.

    Parameters
    ----------
    config : EstimatorConfig
    bridge_start, bridge_length : float
        The bridge [m].
    lead_stamps_ns, lead_distance : array_like, shape (n_1,)
        Vehicle 1's stamps [ns] and distances [m].
    stamps_ns, distance : array_like, shape (n,)
        The vehicle's stamps [ns] and distances [m].

    Returns
    -------
    bool
    """
    lo, hi = crop_bounds(config, bridge_start, bridge_length)
    lead_ns = np.asarray(lead_stamps_ns, dtype=np.int64)
    ref = int(lead_ns[crop_slice(lead_distance, lo, hi).start])
    t = ns_to_seconds(np.asarray(stamps_ns, dtype=np.int64) - ref)
    d = np.asarray(distance, dtype=float)
    return exit_extension_needed(t, d, crop_slice(d, lo, hi), config.knot_spacing_s, config.position_method,
                                 tail=config.position_tail_s)


def estimate(
    pass_data: PassData, config: EstimatorConfig | None = None, baseline: Baseline | None = None
) -> Assessment:
    """Steps 1-4 of the configured method on one pass (``paper`` by default).

    Invalid input gives ``Assessment(valid=False, reason=...)``, never a MAC.

    Parameters
    ----------
    pass_data : PassData
    config : EstimatorConfig, optional
        ``config.method`` selects the method (``methods.create``).
    baseline : Baseline, optional
        None: sines at the fixed points.

    Returns
    -------
    Assessment
    """
    return methods.create(config, baseline).run(pass_data)
