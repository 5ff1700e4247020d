"""The field method: the robust method with every vehicle's distance scale estimated in every pass.

``FieldEstimator`` has ``pipeline.Estimator``'s interface and returns the same ``Assessment``. Per pass:

1. the paper's position synchronisation and Step 1 (``pipeline.Estimator``) on a crop widened by the
   largest scale error over the distance from the start marker, so that a vehicle whose counts run
   ``scale_max`` fast or slow still covers the bridge and its drift-fit margins once corrected;
2. for each follower k = 2..n, against vehicle k-1's corrected positions: the count ratio and shift
   that superpose the two road profiles (``scale.scale_search``), then the sub-millimetre offset +
   scale (+ spline) fit (``robust.alignment.align_follower``): on the counts themselves, with the robust
   method's fusion rule, when the coarse answer moves them by no more than a count step; otherwise on
   the coarsely corrected positions, always used when valid (they are no counts to fall back on);
3. optionally (``frame='convoy'``, the default) every position divided by the leader's own scale
   under the convoy-mean assumption (``scale.convoy_frame``), which takes the leader's scale error
   out to 1/sqrt(n) of it instead of leaving it whole;
4. the robust method (``robust.method.RobustEstimator``, its own alignment off) on the crop with
   those positions as the vehicles' distances.

Equations and measurements: docs/field_estimator.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from bridge_monitor.config_schema import Refused, coerce
from bridge_monitor.errors import InputError
from bridge_monitor.pass_data import PassData

from ..assessment import Assessment
from ..baseline import Baseline
from ..config import EstimatorConfig, setting_keys
from ..pipeline import Estimator, PreparedPass
from ..robust.alignment import DEFAULT_QUANTUM, align_follower
from ..robust.method import RobustConfig, RobustEstimator
from ..stages import Unassessable
from ..step2_roughness_cancellation import PLAUSIBLE_VELOCITY_ERROR
from .scale import DEFAULT_MAX_SHIFT, DEFAULT_SCALE_MAX, convoy_frame, scale_search

#: The FieldConfig attributes: the method's settings ``field.<name>`` (methods/field.py: checks and defaults).
CONFIG_KEYS = ("scale_max", "max_shift", "frame", "quantum")


@dataclass(frozen=True)
class FieldConfig:
    """Settings of the per-vehicle scale estimate (SI): the method's settings ``field.*``
    (:meth:`from_config`), checked by the same keys.

    Attributes
    ----------
    scale_max : float
        Largest |distance scale error| of one vehicle [-]; count ratios 1 +- 2 scale_max are searched.
    max_shift : float
        Largest count-start shift between two vehicles [m].
    frame : str
        ``convoy``: positions in the frame whose vehicles' log scales average to zero; ``leader``: in
        vehicle 1's count frame (its own scale error stays).
    quantum : float or None
        Count step [m] for the fine fit's bound (None: the alignment's default, 2 cm).
    """

    scale_max: float = DEFAULT_SCALE_MAX
    max_shift: float = DEFAULT_MAX_SHIFT
    frame: str = "convoy"
    quantum: float | None = None

    def __post_init__(self):
        keys = setting_keys()
        for name in CONFIG_KEYS:
            try:
                object.__setattr__(self, name, coerce(keys[f"field.{name}"], getattr(self, name)))
            except Refused as exc:
                why = str(exc)
                raise InputError(f"field config: {name} {'must be ' + why[9:] if why.startswith('expected ') else why}"
                                 ) from None

    @classmethod
    def from_config(cls, config: EstimatorConfig) -> FieldConfig:
        """The ``field.*`` settings of an estimator configuration."""
        own = config.settings_of("field")
        return cls(**{name: own[name] for name in CONFIG_KEYS})


@dataclass(frozen=True)
class Located:
    """The convoy's positions after the scale estimate.

    Attributes
    ----------
    x : tuple of ndarray, length n_ve
        Corrected route positions of each vehicle's cropped samples [m].
    ratio : tuple of float, length n_ve
        Each vehicle's fitted count scale relative to vehicle 1, s_1 / s_v (1.0 for vehicle 1).
    leader_scale : float
        Vehicle 1's own scale the positions were divided by (1.0 in the leader frame).
    reasons : tuple of str, length n_ve - 1
        Per follower, why the coarse search or the fine fit was not used ("" when both were).
    """

    x: tuple[np.ndarray, ...]
    ratio: tuple[float, ...]
    leader_scale: float
    reasons: tuple[str, ...]


def locate(ts, xs, us, field: FieldConfig | None = None) -> Located:
    """Every vehicle's positions corrected for its distance scale, from the road each one measured.

    Parameters
    ----------
    ts, xs, us : sequences of ndarray, length n_ve
        Per vehicle, front to back: stamps [s], count-fit route positions (0 at the start marker) [m] and
        Step-1 forced displacements [m] of the same samples.
    field : FieldConfig, optional

    Returns
    -------
    Located
    """
    field = field or FieldConfig()
    quantum = DEFAULT_QUANTUM if field.quantum is None else field.quantum
    ref = np.asarray(xs[0], dtype=float)
    out, ratios, reasons = [ref], [1.0], []
    for k in range(1, len(xs)):
        x_k = np.asarray(xs[k], dtype=float)
        coarse = scale_search(ref, us[k - 1], x_k, us[k], scale_max=field.scale_max, max_shift=field.max_shift)
        moved = coarse.apply(x_k)
        if not np.nanmax(np.abs(moved - x_k), initial=0.0) > quantum:
            # counts within a count step of the road's coarse answer: the robust method's fusion with them
            fine = align_follower(ts[k - 1], ref, us[k - 1], ts[k], x_k, us[k], quantum=field.quantum)
        else:  # the coarse positions are no counts: the fine fit replaces them whenever it is valid
            fine = align_follower(ts[k - 1], ref, us[k - 1], ts[k], moved, us[k], quantum=field.quantum,
                                  min_significance=0.0)
        ok = np.isfinite(x_k) & np.isfinite(fine.x)
        ratios.append(float(np.polyfit(x_k[ok], fine.x[ok], 1)[0]) if ok.sum() > 1 else 1.0)
        reasons.append("; ".join(r for r in (coarse.reason, fine.reason) if r))
        out.append(fine.x)
        ref = fine.x
    s1 = convoy_frame(ratios) if field.frame == "convoy" else 1.0
    return Located(tuple(x / s1 for x in out), tuple(ratios), s1, tuple(reasons))


class FieldEstimator:
    """The field method (docs/field_estimator.md): ``pipeline.Estimator``'s interface, the same ``Assessment``.

    Parameters
    ----------
    config : EstimatorConfig, optional
        The paper method's settings; default ``EstimatorConfig()``.
    baseline : Baseline, optional
        Shapes at the paper's fixed points; None: sines.
    robust : RobustConfig, optional
        The robust levers of the final assessment (its own ``align`` is replaced by this method's).
    field : FieldConfig, optional
        The scale estimate's settings; default ``FieldConfig.from_config(config)`` (the ``field.*`` settings).

    The final robust stage removes the Eq. 7 drift with the setting ``field.drift_model`` (default
    ``leader_line``) in place of ``config.drift_model``: the vehicle_clocks tau column is computed from
    positions whose errors (field's sub-millimetre corrections, 1 cm counts) make it noise at constant
    speed, and its fit carries the noise at the fit points onto the bridge, a tail of low MACs
    (docs/field_estimator.md). With ``field.drift_model=vehicle_clocks`` the fit's velocity limit is
    ``drift_velocity_limit``, PLAUSIBLE_VELOCITY_ERROR (2 m/s) unless the configuration sets it. Both are
    ``window["drift_model"]`` and ``window["drift_velocity_limit"]`` of the Assessment.
    """

    def __init__(self, config: EstimatorConfig | None = None, baseline: Baseline | None = None,
                 robust: RobustConfig | None = None, field: FieldConfig | None = None):
        self.config = config or EstimatorConfig()
        self.baseline = baseline
        self.field = field or FieldConfig.from_config(self.config)
        self.robust = dataclasses.replace(robust or RobustConfig(), align=False)
        limit = self.config.drift_velocity_limit
        self.drift_velocity_limit = PLAUSIBLE_VELOCITY_ERROR if limit is None else limit
        self.drift_model = self.config.setting("field.drift_model")
        final = dataclasses.replace(self.config, drift_model=self.drift_model,
                                    drift_velocity_limit=self.drift_velocity_limit)
        self._final = RobustEstimator(final, baseline, self.robust)
        self._wide: Estimator | None = None

    def _wide_estimator(self, pass_data: PassData) -> Estimator:
        """The paper's estimator on the crop widened by scale_max x the distance to its far end."""
        cfg = self.config
        far = abs(float(pass_data.bridge_start)) + float(pass_data.bridge_length) + cfg.integration_margin_m
        margin = cfg.integration_margin_m + self.field.scale_max * (far if math.isfinite(far) else 0.0)
        if self._wide is None or self._wide.config.integration_margin_m != margin:
            self._wide = Estimator(dataclasses.replace(cfg, integration_margin_m=margin), self.baseline)
        return self._wide

    def prepare(self, pass_data: PassData) -> PreparedPass | Assessment:
        """The noise-independent part: the paper's preparation on the widened crop (positions from the counts).

        Parameters
        ----------
        pass_data : PassData

        Returns
        -------
        PreparedPass or Assessment
            An invalid Assessment when the pass cannot be assessed.
        """
        return self._wide_estimator(pass_data).prepare(pass_data)

    def run(self, pass_data: PassData) -> Assessment:
        """Assess a pass: Step 1 on the widened crop, the scale estimate (``locate``), then the robust method.

        Parameters
        ----------
        pass_data : PassData

        Returns
        -------
        Assessment
            Its ``window`` adds ``method: "field"``, ``scale_ratio`` (s_1 / s_v per vehicle),
            ``leader_scale``, ``scale_reasons``, ``drift_model`` and ``drift_velocity_limit`` [m/s] (Eq. 7 as used).
        """
        wide = self._wide_estimator(pass_data)
        ready = wide.ready(pass_data)  # prepares unless the same stamps and counts were prepared
        if isinstance(ready, Assessment):
            return ready
        filled_pass, filled = ready
        pp = wide._prepared
        if pp is None:  # ready() returns an Assessment whenever the preparation failed
            raise AssertionError("field: the widened crop is not prepared")
        try:
            forced = wide.step1(filled_pass, pp)
        except Unassessable as exc:
            return wide._invalid(filled_pass, exc)
        start = float(pp.sync.bridge_start)
        found = locate([v.t for v in pp.vehicles], [v.x + start for v in pp.vehicles], list(forced.u), self.field)
        records = tuple(dataclasses.replace(rec.slice(v.sl), distance=np.maximum.accumulate(x))
                        for rec, v, x in zip(filled_pass.vehicles, pp.vehicles, found.x, strict=True))
        a = self._final.run(dataclasses.replace(filled_pass, vehicles=records))
        if not a.valid:
            return a
        return dataclasses.replace(a, window={**a.window, "method": "field", "scale_ratio": list(found.ratio),
                                              "leader_scale": found.leader_scale,
                                              "scale_reasons": list(found.reasons), "missing_samples_filled": filled,
                                              "drift_model": self.drift_model,
                                              "drift_velocity_limit": self.drift_velocity_limit})
