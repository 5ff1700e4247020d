"""The estimator configuration: one schema (:data:`SCHEMA`) for its fields, checks, scenario keys and node parameters.

Every field of :class:`EstimatorConfig` is declared once as a :class:`~bridge_monitor.config_schema.Key`
(type, default, unit, range or choices, description). The dataclass takes its defaults from the
keys and its checks from :func:`~bridge_monitor.config_schema.coerce`; the scenario's
``estimation.<field>`` keys (``scenario.py``), the CLI's ``--estimation KEY=VALUE`` and the
estimator and sync nodes' parameters (``ros/estimation_params.py``) are generated from the same
keys. A new field is one annotated field in the dataclass whose default is ``_field(Key(...))``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from bridge_monitor.config_schema import Key, Refused, coerce, deprecation, suggestion
from bridge_monitor.errors import InputError
from bridge_monitor.pass_data import STANDARD_GRAVITY

from .assessment import DEFAULT_THRESHOLD
from .step2_roughness_cancellation import DRIFT_MODELS
from .synchronisation import FIT_EXTENSION_S, POSITION_METHODS, POSITION_SOLVERS

#: The field method's position frames (``field_frame``).
FIELD_FRAMES = ("convoy", "leader")


def _method_names() -> tuple[str, ...]:
    from . import methods

    return methods.names()


def _field(key: Key) -> Any:
    """A dataclass field declared by its key: the default, and the key as the field's metadata."""
    return field(default=key.default, metadata={"key": key})


def refusal(name: str, why: str) -> InputError:
    """The one-line error ``estimation config: KEY why``."""
    if why.startswith("expected "):
        why = "must be " + why.removeprefix("expected ")
    return InputError(f"estimation config: {name} {why}")


@dataclass(frozen=True)
class EstimatorConfig:
    """Estimator settings (SI), each field declared by its :class:`Key` (:data:`SCHEMA`). fixed_point_count
    None means n_ve - 1 (the paper's n_fix = n_mov). Values are checked and typed on construction (ints
    given for floats become floats); a bad one raises InputError ``estimation config: KEY ...``."""

    # Step 1 and the crop
    gravity: float = _field(Key(
        "gravity", float, STANDARD_GRAVITY, "m/s^2", "gravity removed from the specific force (Step 1)", 0, 100))
    integration_margin_m: float = _field(Key(
        "integration_margin_m", float, 1.0, "m", "crop beyond each bridge end, also the off-bridge drift-fit zone "
        "(Eq. 7); the sync node's margin must be >= it", 0, 100, low_inclusive=True))
    # Steps 2-4 (Eqs. 6-30)
    fixed_point_count: int | None = _field(Key(
        "fixed_point_count", int, None, "-", "fixed points n_fix (automatic: vehicle count - 1, the paper's "
        "n_fix = n_mov; the quarter points for 4 vehicles)", 1, 63, low_inclusive=True, optional=True,
        old_names=("fixed_points",), none_as=0))
    dummy_ends: bool = _field(Key(
        "dummy_ends", bool, True, "-", "add the supports as dummy fixed points with zero mode shape (Step 3)"))
    pairing: str = _field(Key(
        "pairing", str, "index", "-", "pair estimated and baseline modes by index or by best MAC",
        choices=("index", "best")))
    drift_model: str = _field(Key(
        "drift_model", str, "vehicle_clocks", "-", "Step 2 drift removal (Eq. 7): per-vehicle clock offsets "
        "or the leader's line", choices=DRIFT_MODELS))
    drift_velocity_limit: float | None = _field(Key(
        "drift_velocity_limit", float, None, "m/s", "vehicle_clocks: largest follower velocity error the tau "
        "column may fit, a larger fit falls back to the line (automatic: 2 m/s for field, off for paper and "
        "robust)", 0, math.inf, allow_inf=True, optional=True, none_as=0.0))
    threshold: float = _field(Key(
        "threshold", float, DEFAULT_THRESHOLD, "-", "mean MAC at or above this is 'consistent' (a learned "
        "baseline brings its own)", 0, 1, low_inclusive=True))
    # positions from the tire counts (synchronisation.py), the window, the method
    knot_spacing_s: float = _field(Key(
        "knot_spacing_s", float, 0.1, "s", "knot spacing of the position fit to the tire counts", 0, 60))
    position_method: str = _field(Key(
        "position_method", str, "auto", "-", "position fit to the tire counts: lsq, feasible (set membership) "
        "or auto (set membership for dithering counts >= 10 um that least squares does not fit)",
        choices=POSITION_METHODS))
    position_tail_s: float = _field(Key(
        "position_tail_s", float, FIT_EXTENSION_S, "s", "samples after each vehicle's crop that the set-membership "
        "position fit uses, so that its end effects fall outside the crop; 0: none, the sync node closes the "
        "window at the crop end and the MAC comes that much sooner (docs/estimation.md, 'Position-fit tail')",
        0, 60, low_inclusive=True))
    position_solver: str = _field(Key(
        "position_solver", str, "full", "-", "how the set-membership position fit solves its linear programme: "
        "full (one LP over every sample) or active_set (LPs over a growing subset of the samples, the same "
        "optimum to ~1e-12 m, 2-3x less CPU)", choices=POSITION_SOLVERS))
    vehicle_spacing_m: float | None = _field(Key(
        "vehicle_spacing_m", float, None, "m", "the convoy's spacing d between consecutive vehicles: with it each "
        "pass estimates every vehicle's clock offset and refuses one beyond the method's tolerance (automatic: "
        "unknown, no check; docs/vehicles.md, 'Clocks')", 0, 1000, optional=True, none_as=0.0))
    min_window_samples: int = _field(Key(
        "min_window_samples", int, 20, "-", "fewest samples in the window t_a..t_b", 3, 10**9, low_inclusive=True))
    method: str = _field(Key(
        "method", str, "paper", "-", "estimation method (estimation/methods/)", choices=_method_names))
    # missing samples (missing_samples.py): out-of-band laser ranges, clipped accelerometer samples
    laser_min_range: float = _field(Key(
        "laser_min_range", float, 0.0, "m", "laser ranges below this are missing samples", 0, 1000,
        low_inclusive=True))
    laser_max_range: float = _field(Key(
        "laser_max_range", float, 5.0, "m", "laser ranges above this are missing samples", 0, 1000))
    accel_range: float = _field(Key(
        "accel_range", float, 39.2266, "m/s^2", "accelerometer full scale: samples with |f| >= this are "
        "clipped or impossible, missing (default 4 g, beyond any body motion of a monitoring vehicle; inf: off)",
        0, math.inf, allow_inf=True))
    max_gap_s: float = _field(Key(
        "max_gap_s", float, 0.0025, "s", "longest time without a measurement a fill may bridge "
        "(docs/estimation.md, 'Missing samples')", 0, 60, low_inclusive=True))
    # the field method's scale estimate (field/method.py FieldConfig, docs/field_estimator.md)
    field_scale_max: float = _field(Key(
        "field_scale_max", float, 0.03, "-", "field: largest |distance scale error| of one vehicle (count ratios "
        "1 +- 2 field_scale_max are searched)", 0, 0.2))
    field_max_shift: float = _field(Key(
        "field_max_shift", float, 0.1, "m", "field: largest count-start shift between two vehicles searched",
        0, 10))
    field_frame: str = _field(Key(
        "field_frame", str, "convoy", "-", "field: positions in the convoy-mean frame or vehicle 1's counts",
        choices=FIELD_FRAMES))
    field_drift_model: str = _field(Key(
        "field_drift_model", str, "leader_line", "-", "field: Step 2 drift removal (Eq. 7) of its final stage, "
        "in place of drift_model (leader_line: the tau column of vehicle_clocks fits position errors)",
        choices=DRIFT_MODELS))
    field_quantum: float | None = _field(Key(
        "field_quantum", float, None, "m", "field: count step of the fine fit's bound (automatic: 0.02 m)",
        0, 1, high_exclusive=True, optional=True, none_as=0.0))

    def __post_init__(self):
        for key in SCHEMA:
            if key.path == "method":
                continue
            try:
                object.__setattr__(self, key.path, coerce(key, getattr(self, key.path)))
            except Refused as exc:
                raise refusal(key.path, str(exc)) from None
        if not isinstance(self.method, str):
            raise refusal("method", f"must be a method name, got {self.method!r}")
        from . import methods

        methods.get(self.method)  # InputError naming the known methods
        if not self.laser_min_range < self.laser_max_range:
            raise refusal("laser_min_range", f"must satisfy 0 <= laser_min_range < laser_max_range, got "
                          f"{self.laser_min_range!r} and {self.laser_max_range!r}")

    @classmethod
    def from_mapping(cls, values: Mapping | None) -> EstimatorConfig:
        """From a plain mapping (e.g. parsed JSON or YAML); unknown keys are an error naming the close one."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(KEYS))
        if unknown:
            raise InputError(f"estimation config: unknown key {unknown[0]!r}{suggestion(unknown[0], KEYS)} "
                             f"(known: {', '.join(sorted(KEYS))})")
        return cls(**values)

    def changed(self) -> dict[str, Any]:
        """The fields that differ from their defaults (what a scenario's ``estimation:`` section holds)."""
        return {k.path: getattr(self, k.path) for k in SCHEMA if getattr(self, k.path) != k.default}


#: One key per field, in field order (the dataclass above declares them). Node parameters take the field name
#: unless ``param`` says otherwise.
SCHEMA: tuple[Key, ...] = tuple(f.metadata["key"] for f in dataclasses.fields(EstimatorConfig))
KEYS: dict[str, Key] = {k.path: k for k in SCHEMA}

#: Node parameter name -> key (the field's name; an optional field's None is its ``none_as``, e.g. 0).
PARAMETERS: dict[str, Key] = {k.param_name: k for k in SCHEMA}
#: Former parameter name -> key: still accepted, with a deprecation line (``fixed_points``: ``fixed_point_count``).
OLD_PARAMETERS: dict[str, Key] = {old: k for k in SCHEMA for old in k.old_names}


def to_parameters(config: EstimatorConfig) -> dict[str, Any]:
    """The node parameters of a config (None as the key's ``none_as``), by parameter name."""
    out = {}
    for key in SCHEMA:
        value = getattr(config, key.path)
        out[key.param_name] = key.none_as if value is None else value
    return out


def from_parameters(values: Mapping[str, Any], warn: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The config fields of node parameters (a subset is fine); an unknown name is an InputError naming the
    close one. A former name (:data:`OLD_PARAMETERS`) is taken with ``warn(deprecation line)``; given with its
    new name too, it is an InputError."""
    out = {}
    for name, value in values.items():
        key = PARAMETERS.get(name)
        if key is None and name in OLD_PARAMETERS:
            key = OLD_PARAMETERS[name]
            if key.param_name in values:
                raise InputError(f"give {key.param_name} or its former name {name}, not both")
            if warn is not None:
                warn(deprecation(name, key.param_name))
        if key is None:
            raise InputError(f"unknown estimation parameter {name!r}{suggestion(name, PARAMETERS)}")
        out[key.path] = None if key.optional and value == key.none_as else value
    return out
