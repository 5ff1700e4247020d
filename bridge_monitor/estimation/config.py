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
import importlib.util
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


def _method_names() -> tuple[str, ...]:
    from . import methods

    return methods.names()


def setting_keys() -> dict[str, Key]:
    """``"<method>.<key>"`` -> Key of every declared method's own settings (``methods.setting_keys``)."""
    from . import methods

    return methods.setting_keys()


def all_keys() -> dict[str, Key]:
    """Every estimator setting by its name: the fields' (:data:`KEYS`), then the methods' (``robust.smoothing``)."""
    return KEYS | setting_keys()


def _old_names() -> dict[str, Key]:
    """Former name -> the key it now is (``fixed_points``, ``field_scale_max``)."""
    return {old: k for k in all_keys().values() for old in k.old_names}


def flatten(values: Mapping, warn: Callable[[str], None] | None = None, what: str = "estimator setting"
            ) -> dict[str, Any]:
    """Settings by name from a mapping as people write it: a method's settings flat (``robust.smoothing``) or
    nested (``robust: {smoothing: ...}``), former names taken with ``warn(deprecation line)``. An unknown name
    is an InputError ``unknown <what> 'x' (did you mean ...)``; a name given twice (also as its former
    name) is one too."""
    known, old = all_keys(), _old_names()
    out: dict[str, Any] = {}
    for name, value in values.items():
        name = str(name)
        if isinstance(value, Mapping) and name not in known:
            inner = flatten({f"{name}.{k}": v for k, v in value.items()}, warn, what)
            items = list(inner.items())
        elif name in known:
            items = [(name, value)]
        elif name in old:
            new = old[name].path
            if warn is not None:
                warn(deprecation(name, new))
            items = [(new, value)]
        else:
            raise InputError(f"unknown {what} {name!r}{suggestion(name, known)}")
        for path, v in items:
            if path in out:
                former = [o for o, k in old.items() if k.path == path]
                raise InputError(f"give {path} or its former name {former[0]}, not both" if former
                                 else f"{path} given twice")
            out[path] = v
    return out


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
        "full (one LP over every sample), active_set (LPs over a growing subset of the samples, the same "
        "optimum where it is unique) or warm (that subset grown in one HiGHS model re-solved from its last basis; "
        "needs highspy; docs/estimation.md, 'Position-fit tail and solver')", choices=POSITION_SOLVERS))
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
    # each method's own settings (its declaration's Keys, estimation/methods/): ("<method>.<key>", value) pairs
    # that differ from their defaults, sorted; given as a mapping or pairs, checked and typed on construction
    settings: tuple[tuple[str, Any], ...] | Mapping[str, Any] = field(default=())  # a tuple once built

    def __post_init__(self):
        for key in SCHEMA:
            if key.path == "method":
                continue
            try:
                object.__setattr__(self, key.path, coerce(key, getattr(self, key.path)))
            except Refused as exc:
                raise refusal(key.path, str(exc)) from None
        object.__setattr__(self, "settings", _settings(self.settings))
        if not isinstance(self.method, str):
            raise refusal("method", f"must be a method name, got {self.method!r}")
        from . import methods

        methods.get(self.method)  # InputError naming the known methods
        if self.position_solver == "warm" and importlib.util.find_spec("highspy") is None:
            raise refusal("position_solver", "'warm' needs the highspy package (pip install highspy)")
        if not self.laser_min_range < self.laser_max_range:
            raise refusal("laser_min_range", f"must satisfy 0 <= laser_min_range < laser_max_range, got "
                          f"{self.laser_min_range!r} and {self.laser_max_range!r}")

    @classmethod
    def from_mapping(cls, values: Mapping | None, warn: Callable[[str], None] | None = None) -> EstimatorConfig:
        """From a plain mapping of settings by name (parsed JSON or YAML, :meth:`changed`, :func:`from_parameters`;
        a method's settings flat or nested, see :func:`flatten`); an unknown name is an error naming the close one."""
        try:
            flat = flatten(values or {}, warn)
        except InputError as exc:
            raise InputError(f"estimation config: {exc}") from None
        fields = {k: v for k, v in flat.items() if k in KEYS}
        return cls(**fields, settings={k: v for k, v in flat.items() if k not in KEYS})

    def changed(self) -> dict[str, Any]:
        """The settings that differ from their defaults, by name (methods' as ``robust.smoothing``)."""
        return {k.path: getattr(self, k.path) for k in SCHEMA if getattr(self, k.path) != k.default} | dict(
            self.settings)

    def with_settings(self, values: Mapping[str, Any]) -> EstimatorConfig:
        """This configuration with some methods' settings changed (``{"field.drift_model": "vehicle_clocks"}``)."""
        return dataclasses.replace(self, settings=dict(self.settings) | dict(values))

    def setting(self, name: str) -> Any:
        """The value of a method's setting ``"<method>.<key>"`` (its default unless set)."""
        return dict(self.settings).get(name, setting_keys()[name].default)

    def settings_of(self, method: str) -> dict[str, Any]:
        """Every setting of one method by its bare name (``{"smoothing": 0.003, ...}``), defaults filled in."""
        given = dict(self.settings)
        return {k.path.partition(".")[2]: given.get(k.path, k.default) for k in setting_keys().values()
                if k.path.partition(".")[0] == method}

    def foreign_settings(self) -> str | None:
        """Why the settings given do not fit the method (one of another method's is set), or None.

        The core keeps any method's settings (a study runs several methods on one scenario); the CLI and the
        nodes refuse with this line, since a setting that the chosen method never reads is a mistake."""
        for name in dict(self.settings):
            owner = name.partition(".")[0]
            if owner != self.method:
                return (f"{name} is a setting of method {owner}, but the method is {self.method}: select method "
                        f"{owner} or drop the setting")
        return None


def _settings(given) -> tuple[tuple[str, Any], ...]:
    """The methods' settings (a mapping or pairs) checked and typed, those at their defaults dropped, sorted."""
    from . import methods

    pairs = list(given.items()) if isinstance(given, Mapping) else list(given)
    keys = setting_keys()
    out = {}
    for name, value in pairs:
        key = keys.get(name)
        if key is None:
            raise refusal(str(name), f"is no method's setting{suggestion(str(name), keys)}")
        try:
            value = coerce(key, value)
        except Refused as exc:
            raise refusal(name, str(exc)) from None
        if value != key.default:
            out[name] = value
    for method in {name.partition(".")[0] for name in keys}:
        for low, high in methods.get(method).increasing:
            a, b = (out.get(f"{method}.{n}", keys[f"{method}.{n}"].default) for n in (low, high))
            if not a < b:
                raise refusal(f"{method}.{low}", f"must be < {method}.{high}, got {a!r} and {b!r}")
    return tuple(sorted(out.items()))


#: One key per field but ``settings``, in field order (the dataclass above declares them); node parameters take the
#: field name. The methods' own keys: :func:`setting_keys`.
SCHEMA: tuple[Key, ...] = tuple(f.metadata["key"] for f in dataclasses.fields(EstimatorConfig) if "key" in f.metadata)
KEYS: dict[str, Key] = {k.path: k for k in SCHEMA}


def to_parameters(config: EstimatorConfig) -> dict[str, Any]:
    """The node parameters of a config, every method's settings included (None as the key's ``none_as``), by
    parameter name (``robust.smoothing`` for a method's)."""
    out = {}
    for key in SCHEMA:
        value = getattr(config, key.path)
        out[key.param_name] = key.none_as if value is None else value
    for name, key in setting_keys().items():
        value = config.setting(name)
        out[key.param_name] = key.none_as if value is None else value
    return out


def from_parameters(values: Mapping[str, Any], warn: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The settings of node parameters by name (a subset is fine; for :meth:`EstimatorConfig.from_mapping`), an
    optional key's ``none_as`` as None; an unknown name is an InputError naming the close one. A former name
    (``Key.old_names``) is taken with ``warn(deprecation line)``; given with its new name too, it is an InputError."""
    flat, keys = flatten(values, warn, "estimation parameter"), all_keys()
    return {name: None if keys[name].optional and value == keys[name].none_as else value
            for name, value in flat.items()}
