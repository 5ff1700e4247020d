"""Scenario schema: defaults (the paper's Tables 2-4), YAML loading, ``--set`` overrides, validation.

A scenario is a nested mapping. Every key is declared in :data:`SCHEMA` with its type,
default, unit and check; anything else is refused before any work starts with a
one-line :class:`~bridge_monitor.errors.ScenarioError` that names the key.
"""

from __future__ import annotations

import copy
import functools
import itertools
import math
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

from bridge_monitor.config_schema import Key, Refused, coerce, deprecation, suggestion, typed_inf
from bridge_monitor.errors import ScenarioError
from bridge_monitor.estimation import config as estimator_config
from bridge_monitor.safe_input import read_text_file, yaml_dump, yaml_load

NAMED_SCENARIOS = ("intact", "support_fixed", "stiffness_loss", "realistic", "realistic_support_fixed", "field",
                   "field_support_fixed")
ROAD_GRADES = ("EG", "GD", "ST")
NAMED_PROFILES = tuple(f"{g}{i}" for g in ROAD_GRADES for i in (1, 2, 3)) + ("smooth",)


def _k(path, kind, default, unit, doc, low=None, high=None, low_inclusive=False, **kw):
    return Key(path, kind, default, unit, doc, low, high, low_inclusive, **kw)


#: The world as the vehicles meet it (docs/simulation.md, "The 2-D road, tracks, laser and tire"): a 2-D road
#: surface, each vehicle's lateral track, laser texture and line width, tire footprint, odometry drift and slip.
#: All off by default (today's 1-D road), and omitted from to_yaml at default (WORLD_SECTIONS).
COHERENCE_MODELS = ("identical", "isotropic", "ammon_bormann")
#: (a, omega_p [rad/m], w, q) of the Ammon-Bormann coherence for major roads, as Project Chrono tabulates them
#: (docs/simulation.md, "The 2-D road": source and table).
AMMON_PRESETS = {"asphalt": (0.6, 0.73, 2.1, 0.45), "cement_concrete": (0.96, 0.96, 2.0, 0.47)}
RENAMED_KEYS = {"road.surface.ammon_bormann.p": "renamed omega_p, in rad/m as published (omega_p = 2 pi p)"}
MAX_LINE_WIDTH = 0.3  # m: a line laser across one wheel track, at most a tire's width
WORLD_KEYS: tuple[Key, ...] = (
    _k("road.surface.coherence", str, "identical", "-",
       "coherence between parallel tracks: identical (every track is the centre profile), isotropic "
       "(from the profile's PSD exponent) or ammon_bormann (a rational fit to measured roads)",
       choices=COHERENCE_MODELS),
    _k("road.surface.ammon_bormann.preset", str, "asphalt", "-",
       "published Ammon-Bormann parameter set (docs/simulation.md): asphalt or cement_concrete; a, omega_p, w, q "
       "left null take its values", choices=tuple(AMMON_PRESETS)),
    _k("road.surface.ammon_bormann.a", float, None, "-", "exponent of the track distance (null: the preset's)",
       0, 2, optional=True),
    _k("road.surface.ammon_bormann.omega_p", float, None, "rad/m",
       "scale of gamma = (1 + (Omega dy^a / omega_p)^w)^-q, Omega in rad/m, dy in m (null: the preset's)",
       0, 100, optional=True),
    _k("road.surface.ammon_bormann.w", float, None, "-", "inner exponent, a * w <= 2 (null: the preset's)",
       0, 4, optional=True),
    _k("road.surface.ammon_bormann.q", float, None, "-", "outer exponent (null: the preset's)", 0, 20,
       optional=True),
    _k("convoy.monitoring.lateral.offset", float, 0.0, "m",
       "sigma of each monitoring vehicle's lateral offset from the trucks' track, drawn per pass", 0, 2, True),
    _k("convoy.monitoring.lateral.wander", float, 0.0, "m",
       "sigma of each monitoring vehicle's lateral wander within a pass", 0, 1, True),
    _k("convoy.monitoring.lateral.wander_length", float, 50.0, "m",
       "correlation length of the wander along the road (exponential)", 0, 1e4),
    _k("convoy.trucks.lateral.offset", float, 0.0, "m",
       "sigma of each truck's lateral offset from the road's centre track, drawn per pass", 0, 2, True),
    _k("sensors.laser.texture.rms", float, 0.0, "m",
       "macrotexture rms the laser spot reads (the tire envelops it), drawn per pass", 0, 0.01, True),
    _k("sensors.laser.texture.correlation_length", float, 0.002, "m",
       "correlation length of the macrotexture (exponential)", 0, 0.1),
    _k("sensors.laser.line_width", float, 0.0, "m",
       f"a line laser averages the road across this width (0: a spot; at most {MAX_LINE_WIDTH:g} m, a tire's "
       "width)", 0, MAX_LINE_WIDTH, True),
    _k("sensors.tire.contact_length", float, 0.0, "m",
       "tire footprint: the tire feels the road averaged over this length (0: a point contact)", 0, 0.5, True),
    _k("sensors.odometry.scale_drift", float, 0.0, "-",
       "sigma of each vehicle's distance-scale change over a pass (linear in distance), drawn per pass",
       0, 0.01, True),
    _k("sensors.odometry.slip", float, 0.0, "-",
       "longitudinal slip per g of acceleration: counted speed v (1 + slip * a / g)", 0, 1, True),
)

#: A quarter-car monitoring vehicle (docs/simulation.md, "Quarter-car monitoring vehicles"): off (0 kg, today's
#: body on a massless axle) by default, omitted from to_yaml at default; the tire's values apply once mass > 0.
UNSPRUNG_KEYS: tuple[Key, ...] = (
    _k("convoy.monitoring.unsprung.mass", float, 0.0, "kg",
       "unsprung mass m_u (wheel, axle) of each monitoring vehicle on its tire (0: a massless axle, Table 2)",
       0, 1e4, True),
    _k("convoy.monitoring.unsprung.tire_stiffness", float, 2.0e5, "N/m",
       "tire vertical stiffness k_t between wheel and road (with unsprung.mass > 0)", 0, 1e10, True),
    _k("convoy.monitoring.unsprung.tire_damping", float, 0.0, "N*s/m",
       "tire vertical damping c_t between wheel and road (with unsprung.mass > 0)", 0, 1e8, True),
)

#: Passes that differ (docs/simulation.md, "Passes that differ"): each pass's speed, trucks and bridge
#: temperature drawn from its seed (``sensors.noise_seed``); every spread 0 by default (off), and a
#: temperature at the reference leaves EI as given.
PASS_KEYS: tuple[Key, ...] = (
    _k("passes.speed_spread", float, 0.0, "-",
       "each pass's mean speed is convoy.speed * (1 + u), u uniform in +-spread", 0, 0.5, True),
    _k("passes.truck_mass_spread", float, 0.0, "-",
       "relative sigma of each truck's mass (inertia scaled with it; normal, clipped at 3 sigma)", 0, 0.3, True),
    _k("passes.truck_axle_spread", float, 0.0, "m",
       "sigma of each truck's axle offset L1 = L2 (normal, clipped at 3 sigma)", 0, 5, True),
    _k("passes.temperature.mean", float, 20.0, "degC", "mean bridge temperature of the passes", -60, 80, True),
    _k("passes.temperature.spread", float, 0.0, "K",
       "each pass's bridge temperature is mean + u, u uniform in +-spread", 0, 60, True),
    _k("bridge.temperature.reference", float, 20.0, "degC", "temperature at which EI is bridge.flexural_rigidity",
       -60, 80, True),
    _k("bridge.temperature.coefficient", float, -3.0e-3, "1/K",
       "relative change of EI per kelvin, EI(T) = EI (1 + c (T - reference)) (concrete: -3e-3)", -0.05, 0.05, True),
    _k("bridge.bearing.onset", float, 0.0, "degC", "bearings start to stiffen below this temperature", -60, 80, True),
    _k("bridge.bearing.stiffness", float, 0.0, "N*m/rad/K",
       "rotational spring at each support per kelvin below the onset (0: pinned at every temperature)",
       0, 1e14, True),
)

#: Scalar keys. ``bridge.damage``, ``road.profile`` and ``name`` are checked separately.
SCHEMA: tuple[Key, ...] = (
    _k("bridge.length", float, 30.0, "m", "span L (Table 3)", 0, 1000),
    _k("bridge.mass_per_length", float, 3000.0, "kg/m", "rho*A (Table 3)", 0, 1e7),
    _k("bridge.flexural_rigidity", float, 1.56e10, "N*m^2", "EI (Table 3)", 0, 1e14),
    _k("bridge.elements", int, 300, "-", "Hermite beam elements (paper: 300 of 0.1 m)", 4, 5000, True),
    _k("bridge.modes", int, 5, "-", "modes kept in the modal superposition (Eq. 32; paper: 5)", 1, 20, True),
    _k("bridge.damping_ratio", float, 0.02, "-", "modal damping ratio of every mode (the paper gives none)",
       0, 0.5, True),
    _k("convoy.speed", float, 10.0, "m/s", "convoy speed v (Table 2)", 1, 30, True),
    _k("convoy.speed_variation.amplitude", float, 0.0, "-",
       "relative amplitude a of v(t) = v (1 + a sin(2 pi t / T))", 0, 0.2, True),
    _k("convoy.speed_variation.period", float, 2.0, "s", "period T of the speed variation", 0, 1e4),
    _k("convoy.monitoring.count", int, 4, "-", "monitoring vehicles n_ve (Table 2)", 2, 8, True),
    _k("convoy.monitoring.spacing", float, 1.0, "m", "distance d between monitoring vehicles (Table 2)", 0, 50),
    _k("convoy.monitoring.mass", float, 100.0, "kg", "sprung mass m_i (Table 2)", 0, 1e5),
    _k("convoy.monitoring.stiffness", float, 3950.0, "N/m", "suspension stiffness k_i (Table 2)", 0, 1e9),
    _k("convoy.monitoring.damping", float, 50.0, "N*s/m",
       "suspension damping c_i (Table 2; gives xi = 0.040, see docs/scenario.md)", 0, 1e8, True),
    *UNSPRUNG_KEYS,
    _k("convoy.trucks.enabled", bool, True, "-", "heavy trucks before and after the monitoring vehicles"),
    _k("convoy.trucks.mass", float, 10000.0, "kg", "truck mass m_s (Table 2)", 0, 1e6),
    _k("convoy.trucks.inertia", float, 90000.0, "kg*m^2", "truck pitch inertia I (Table 2)", 0, 1e8),
    _k("convoy.trucks.stiffness", float, 760000.0, "N/m", "suspension stiffness per axle k_s (Table 2)", 0, 1e10),
    _k("convoy.trucks.damping", float, 74000.0, "N*s/m", "suspension damping per axle c_s (Table 2)", 0, 1e9, True),
    _k("convoy.trucks.axle_offset", float, 3.0, "m", "L1 = L2, axle distance from the centroid (Table 2)", 0, 20),
    _k("convoy.trucks.gap", float, 5.5, "m",
       "D: truck's nearest axle to the nearest monitoring vehicle (Table 2)", 0, 100),
    _k("road.approach_length", float, 20.0, "m", "start marker (route x = 0) to the bridge start", 0, 1000, True),
    _k("road.exit_length", float, 2.0, "m",
       "the pass ends when the last axle is this far beyond the bridge end", 0, 1000, True),
    _k("sensors.rate", float, 1000.0, "Hz", "sample rate of every sensor", 0, 1e5),
    _k("sensors.noise", float, 0.0, "-", "white noise, fraction of each signal's standard deviation", 0, 1, True),
    _k("sensors.noise_seed", int, 0, "-", "seed of the measurement noise", 0, 2**63 - 1, True),
    _k("sensors.odometry_resolution", float, 0.001, "m", "tire-count quantisation step", 0, 1),
    _k("sensors.laser_height", float, 0.30, "m", "laser range at static equilibrium on a flat road", 0, 10),
    _k("sensors.float32_range", bool, True, "-",
       "round laser ranges to float32, as sensor_msgs/Range carries them"),
    _k("sensors.accelerometer.noise_density", float, 0.0, "m/s^2/sqrt(Hz)",
       "white noise density; sigma = density * sqrt(rate / 2)", 0, 10, True),
    _k("sensors.accelerometer.bias", float, 0.0, "m/s^2", "constant bias", -100, 100, True),
    _k("sensors.accelerometer.bias_drift", float, 0.0, "m/s^2/sqrt(s)",
       "random-walk bias: bias(t) = bias + drift * W(t)", 0, 10, True),
    _k("sensors.accelerometer.range", float, math.inf, "m/s^2",
       "full scale: samples clip to +-range (inf: off)", 0, math.inf, allow_inf=True),
    _k("sensors.laser.noise", float, 0.0, "m", "white noise sigma of the laser range", 0, 1, True),
    _k("sensors.laser.dropout", float, 0.0, "-",
       "fraction of samples with no return (Range = +inf, REP-117)", 0, 1, True, high_exclusive=True),
    _k("sensors.laser.resolution", float, 0.0, "m", "laser quantisation step (0: off)", 0, 1, True),
    _k("sensors.odometry.wheel_circumference_error", float, 0.0, "-",
       "sigma of the per-vehicle distance scale error (drawn from sensors.noise_seed)", 0, 0.1, True),
    _k("simulation.dt", float, 0.001, "s", "Newmark time step (paper: 1 ms)", 0, 0.1),
    *WORLD_KEYS,
    # sensor timing (sync helper)
    *(k for ch in ("imu", "laser", "odom") for k in (
        _k(f"sensors.timing.{ch}.rate", float, 0.0, "Hz", f"{ch} sample rate (0 = sensors.rate)", 0, 1e5, True),
        _k(f"sensors.timing.{ch}.offset", float, 0.0, "s", f"{ch} clock offset (stamps later by this)", -1, 1, True),
        _k(f"sensors.timing.{ch}.jitter", float, 0.0, "s", f"{ch} stamp jitter, uniform in +-this", 0, 0.1, True),
    )),
    _k("sensors.timing.seed", int, 0, "-", "seed of the stamp jitter", 0, 2**63 - 1, True),
    _k("sensors.timing.clock_vehicle", int, 0, "-", "the monitoring vehicle (1 = front) whose clock is off by "
       "sensors.timing.clock_offset (0: every clock agrees)", 0, 64, True),
    _k("sensors.timing.clock_offset", float, 0.0, "s", "clock error of sensors.timing.clock_vehicle: all its "
       "stamps later by this (docs/vehicles.md, 'Clocks')", 0, 1, True),
    *PASS_KEYS,
)
SCHEMA_BY_PATH = {k.path: k for k in SCHEMA}
#: The datasheet sensor models (all off by default), see docs/simulation.md.
#: Sections whose keys, when left at their "off" default, to_yaml omits (bags stay byte-identical).
DATASHEET_SECTIONS = ("sensors.accelerometer.", "sensors.laser.", "sensors.odometry.", "sensors.timing.",
                      "road.surface.", "convoy.monitoring.lateral.", "convoy.trucks.lateral.", "sensors.tire.",
                      "passes.", "bridge.temperature.", "bridge.bearing.", "convoy.monitoring.unsprung.")
SPECIAL_KEYS = ("name", "bridge.damage", "road.profile", "road.bridges")
#: Sensor models a real van has and the paper's simulation does not (README, "Which method").
REAL_SENSOR_SECTIONS = ("sensors.accelerometer.", "sensors.laser.", "sensors.odometry.", "sensors.timing.",
                        "sensors.tire.")
#: The largest per-vehicle circumference error ``robust`` holds up to (docs/vehicles.md: 5e-4 consistent, 2e-3 not).
CALIBRATED_WHEEL = 5e-4


def estimation_keys() -> dict[str, Key]:
    """The estimator's settings (estimation/config.py: its fields, then each method's own) as ``estimation.<name>``
    keys by path: ``estimation.knot_spacing_s``, ``estimation.robust.smoothing`` (in YAML a nested map). The tree
    keeps only those that differ from their defaults, so a scenario without the section has the tree, YAML and
    bags it had. A function: the methods' keys come from their declarations (entry points), found on first use."""
    return dict(_estimation_keys(tuple(estimator_config.setting_keys().values())))


@functools.lru_cache(maxsize=4)
def _estimation_keys(settings: tuple[Key, ...]) -> tuple[tuple[str, Key], ...]:
    return tuple((f"estimation.{k.path}", replace(k, path=f"estimation.{k.path}"))
                 for k in (*estimator_config.SCHEMA, *settings))

#: Input bounds: refused with a one-line error instead of exhausting time or memory.
MAX_DAMAGES = 100
MAX_ROAD_BRIDGES = 10  # further bridges along the road (road.bridges)
ROAD_BRIDGE_KEYS = {"id", "start", "length", "damage"}
MIN_REMAINING_EI = 0.01  # fraction of EI overlapping stiffness losses must leave
#: Newmark steps of one pass; each stores 760 B of response for the default convoy (1e6 steps: 0.76 GB).
MAX_STEPS = 1_000_000

DAMAGE_KEYS = {
    "support_rotation_fixed": {"type", "support"},
    "stiffness_loss": {"type", "position", "length", "reduction"},
}
CUSTOM_PROFILE_KEYS = {"alpha", "eta", "xi", "seed"}
SINE_PROFILE_KEYS = {"amplitude", "wavelength"}


def defaults() -> dict:
    """The default scenario: the paper's intact bridge, GD1 road, 4 vehicles at 10 m/s."""
    tree: dict = {"name": "intact"}
    for key in SCHEMA:
        _set_path(tree, key.path, key.default)
    _set_path(tree, "bridge.damage", [])
    _set_path(tree, "road.profile", "GD1")
    return tree


def _set_path(tree: dict, path: str, value) -> None:
    node = tree
    parts = path.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ScenarioError(f"{path}: '{p}' is not a mapping")
    node[parts[-1]] = value


def _drop_path(tree: dict, path: str) -> None:
    """Remove a leaf and the mappings it leaves empty."""
    head, _, leaf = path.rpartition(".")
    parent = _get_path(tree, head) if head else tree  # a top-level section (passes) may empty too
    del parent[leaf]
    if not parent and head:
        _drop_path(tree, head)


def _get_path(tree: Mapping, path: str):
    node: Any = tree
    for p in path.split("."):
        node = node[p]
    return node


def _flatten(tree: Mapping, prefix: str = "", estimation: Mapping | None = None) -> Iterable[tuple[str, Any]]:
    estimation = estimation_keys() if estimation is None else estimation
    for name, value in tree.items():
        path = f"{prefix}{name}"
        if path in SPECIAL_KEYS or path in SCHEMA_BY_PATH or path in estimation:
            yield path, value
        elif isinstance(value, Mapping):
            yield from _flatten(value, path + ".", estimation)
        else:
            yield path, value


def _merge(base: dict, update: Mapping, prefix: str = "") -> None:
    if not isinstance(update, Mapping):
        raise ScenarioError(f"{prefix.rstrip('.') or 'scenario'}: expected a mapping, got {type(update).__name__}")
    seen: set[str] = set()
    estimation = estimation_keys()
    for path, value in _flatten(update, prefix, estimation):
        new = _check_known(path, estimation)
        if new in seen:  # the same setting under its new and its former name (estimation.field_*)
            raise ScenarioError(f"{new}: given twice (also as its former name)")
        seen.add(new)
        _set_path(base, new, value)


def _check_known(path: str, estimation: Mapping[str, Key]) -> str:
    """The key's path (a former estimation key's new one, with a deprecation warning); ScenarioError if unknown.
    ``estimation``: :func:`estimation_keys`."""
    known = (*SCHEMA_BY_PATH, *SPECIAL_KEYS, *estimation)
    if path in known:
        return path
    for new in estimation.values():  # estimation.field_scale_max -> estimation.field.scale_max
        if path.removeprefix("estimation.") in new.old_names and path.startswith("estimation."):
            warnings.warn(deprecation(path, new.path), FutureWarning, stacklevel=2)
            return new.path
    if path in RENAMED_KEYS:
        raise ScenarioError(f"{path}: {RENAMED_KEYS[path]}")
    near = [k for k in known if k.startswith(path + ".")]
    if near:
        raise ScenarioError(f"{path}: expected a mapping with keys {', '.join(sorted(near))}")
    raise ScenarioError(f"{path}: unknown key{suggestion(path, known)}")


def _coerce(key: Key, value):
    """Type check with the usual YAML leniency: ints are accepted for floats, nothing else (config_schema.coerce)."""
    try:
        return coerce(key, value)
    except Refused as exc:
        raise ScenarioError(f"{key.path}: {exc}") from None


def _number(path: str, value, low=None, high=None, low_open=True, high_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{path}: expected a finite number, got {value!r}")
    if low is not None and (value < low or (low_open and value == low)):
        raise ScenarioError(f"{path}: must be {'>' if low_open else '>='} {low:g}, got {value!r}")
    if high is not None and (value > high or (high_open and value == high)):
        raise ScenarioError(f"{path}: must be {'<' if high_open else '<='} {high:g}, got {value!r}")
    return float(value)


def _check_damage(damage, length: float, key: str = "bridge.damage") -> list[dict]:
    if not isinstance(damage, list):
        raise ScenarioError(f"{key}: expected a list, got {type(damage).__name__}")
    if len(damage) > MAX_DAMAGES:
        raise ScenarioError(f"{key}: {len(damage)} damages, at most {MAX_DAMAGES}")
    out = []
    for i, item in enumerate(damage):
        where = f"{key}[{i}]"
        if not isinstance(item, Mapping) or "type" not in item:
            raise ScenarioError(f"{where}: expected a mapping with a 'type'")
        kind = item["type"]
        if kind not in DAMAGE_KEYS:
            raise ScenarioError(f"{where}.type: unknown damage {kind!r} (use {', '.join(DAMAGE_KEYS)})")
        extra = set(item) - DAMAGE_KEYS[kind]
        missing = DAMAGE_KEYS[kind] - set(item)
        if extra:
            raise ScenarioError(f"{where}.{sorted(extra)[0]}: unknown key for {kind}")
        if missing:
            raise ScenarioError(f"{where}.{sorted(missing)[0]}: missing for {kind}")
        if kind == "support_rotation_fixed":
            if item["support"] not in ("left", "right"):
                raise ScenarioError(f"{where}.support: expected left or right, got {item['support']!r}")
            out.append({"type": kind, "support": item["support"]})
        else:
            pos = _number(f"{where}.position", item["position"])
            seg = _number(f"{where}.length", item["length"], low=0)
            red = _number(f"{where}.reduction", item["reduction"], low=0, high=1, high_open=True)
            if pos - seg / 2 < 0 or pos + seg / 2 > length:
                raise ScenarioError(
                    f"{where}: stiffness loss [{pos - seg / 2:g}, {pos + seg / 2:g}] m lies outside "
                    f"the span [0, {length:g}] m"
                )
            out.append({"type": kind, "position": pos, "length": seg, "reduction": red})
    _check_remaining_stiffness(out)
    return out


def _check_road_bridges(items, main_end: float) -> list[dict]:
    """``road.bridges``: further bridges after the scenario's own, in order along the road, not overlapping;
    each {id, start, length, damage (optional)} with the beam properties of ``bridge.*``."""
    from bridge_monitor.pass_data import BRIDGE_ID

    if not isinstance(items, list) or len(items) > MAX_ROAD_BRIDGES:
        raise ScenarioError(f"road.bridges: expected a list of at most {MAX_ROAD_BRIDGES} bridges, got {items!r}"[:200])
    out, end, ids = [], main_end, set()
    for i, item in enumerate(items):
        where = f"road.bridges[{i}]"
        if not isinstance(item, Mapping) or not {"id", "start", "length"} <= set(item) <= ROAD_BRIDGE_KEYS:
            raise ScenarioError(f"{where}: expected a mapping with id, start, length and optionally damage")
        ident = item["id"]
        if not isinstance(ident, str) or not BRIDGE_ID.match(ident) or ident in ids:
            raise ScenarioError(f"{where}.id: {ident!r} is not a new id of 1..64 letters, digits, '_', '.', '-'")
        ids.add(ident)
        start = _number(f"{where}.start", item["start"], low=end, low_open=False)
        length = _number(f"{where}.length", item["length"], low=0, high=1000)
        damage = _check_damage(item.get("damage", []), length, f"{where}.damage")
        out.append({"id": ident, "start": start, "length": length, "damage": damage})
        end = start + length
    return out


def _check_remaining_stiffness(damage: list[dict]) -> None:
    """Overlapping stiffness losses multiply (beam.element_ei): refuse a product that leaves almost no EI."""
    losses = [d for d in damage if d["type"] == "stiffness_loss"]
    edges = sorted({e for d in losses for e in (d["position"] - d["length"] / 2, d["position"] + d["length"] / 2)})
    for a, b in itertools.pairwise(edges):
        x = 0.5 * (a + b)
        here = [1 - d["reduction"] for d in losses if abs(x - d["position"]) < d["length"] / 2]
        left = math.prod(here)
        if len(here) > 1 and left < MIN_REMAINING_EI:  # one loss alone may take any reduction < 1
            raise ScenarioError(
                f"bridge.damage: overlapping stiffness losses leave {left:.3g} of EI at x = {x:g} m "
                f"(at least {MIN_REMAINING_EI:g} must remain)"
            )


def _check_profile(profile):
    if isinstance(profile, str):
        if profile not in NAMED_PROFILES:
            raise ScenarioError(
                f"road.profile: unknown profile {profile!r} (use {', '.join(NAMED_PROFILES)} or a mapping)"
            )
        return profile
    if isinstance(profile, Mapping):
        keys = set(profile)
        if keys == CUSTOM_PROFILE_KEYS:
            return {
                "alpha": _number("road.profile.alpha", profile["alpha"], low=0),
                "eta": _number("road.profile.eta", profile["eta"], low=0),
                "xi": _number("road.profile.xi", profile["xi"], low=0, high=10),
                "seed": int(_number("road.profile.seed", profile["seed"], low=0, low_open=False)),
            }
        if keys == SINE_PROFILE_KEYS:
            return {
                "amplitude": _number("road.profile.amplitude", profile["amplitude"], low=0, low_open=False),
                "wavelength": _number("road.profile.wavelength", profile["wavelength"], low=0),
            }
        raise ScenarioError(
            "road.profile: a custom profile needs exactly {alpha, eta, xi, seed} or {amplitude, wavelength}, "
            f"got {{{', '.join(sorted(map(str, keys)))}}}"
        )
    raise ScenarioError(f"road.profile: expected a name or a mapping, got {profile!r}")


class Scenario:
    """A validated scenario. ``sc['convoy.speed']`` reads a dotted key."""

    def __init__(self, tree: Mapping):
        self._tree = _validate(copy.deepcopy(dict(tree)))

    def __getitem__(self, path: str):
        try:
            return _get_path(self._tree, path)
        except KeyError:
            keys = estimation_keys()
            if path in keys:
                return keys[path].default  # the tree holds only the changed estimation keys
            raise

    def estimator_config(self):
        """The :class:`~bridge_monitor.estimation.EstimatorConfig` of the scenario's ``estimation:`` section
        (the defaults without one)."""
        from bridge_monitor.estimation import EstimatorConfig

        return EstimatorConfig.from_mapping(self._tree.get("estimation", {}))

    @property
    def name(self) -> str:
        return self._tree["name"]

    @property
    def ammon_bormann(self) -> tuple[float, float, float, float]:
        """(a, omega_p [rad/m], w, q) of the Ammon-Bormann coherence: the preset's values where a key is null."""
        return ammon_parameters(self._tree["road"]["surface"]["ammon_bormann"])

    def to_dict(self) -> dict:
        return copy.deepcopy(self._tree)

    def to_yaml(self) -> str:
        """YAML of the scenario; datasheet sensor keys left at their "off" default are omitted, so the
        text (and every bag's metadata) is what it was before those keys existed."""
        tree = self.to_dict()
        for key in SCHEMA:
            if key.path.startswith(DATASHEET_SECTIONS) and _get_path(tree, key.path) == key.default:
                _drop_path(tree, key.path)
        return yaml_dump(tree)

    def with_overrides(self, overrides: Iterable[str] | Mapping) -> Scenario:
        tree = self.to_dict()
        _apply_overrides(tree, overrides)
        return Scenario(tree)

    def __eq__(self, other) -> bool:
        return isinstance(other, Scenario) and self._tree == other._tree

    def __repr__(self) -> str:
        return f"Scenario({self.name!r})"

    # Derived geometry -------------------------------------------------------------------
    @property
    def bridge_start(self) -> float:
        return self["road.approach_length"]

    @property
    def road_bridges(self) -> list[dict]:
        """Further bridges after the scenario's own (``road.bridges``; [] for one bridge)."""
        return copy.deepcopy(self._tree["road"].get("bridges", []))

    @property
    def road_end(self) -> float:
        """Route position of the last bridge's end."""
        return road_end(self._tree)

    @property
    def sample_stride(self) -> int:
        """Integration steps per sensor sample."""
        return round(1.0 / (self["sensors.rate"] * self["simulation.dt"]))

    def method_for_sensors(self) -> tuple[str, str]:
        """(estimation method, why): the method that works with this scenario's sensors (README, "Which
        method"). The paper's sensors (ideal, or its relative ``sensors.noise``) keep ``paper``; any
        datasheet sensor model or sensor timing selects ``robust``; tire counts that are not calibrated
        distance wheels (circumference error above :data:`CALIBRATED_WHEEL`, scale drift or slip) ``field``."""
        real = [k.path for k in SCHEMA if k.path.startswith(REAL_SENSOR_SECTIONS) and self[k.path] != k.default]
        if self["sensors.odometry_resolution"] != SCHEMA_BY_PATH["sensors.odometry_resolution"].default:
            real.append("sensors.odometry_resolution")
        if not real:
            return "paper", "the paper's sensors"
        wheel = self["sensors.odometry.wheel_circumference_error"]
        if wheel > CALIBRATED_WHEEL or self["sensors.odometry.scale_drift"] or self["sensors.odometry.slip"]:
            return "field", "tire counts that are not calibrated distance wheels"
        return "robust", f"real sensors ({real[0]}{' ...' if len(real) > 1 else ''})"


def _validate(tree: dict) -> dict:
    full = defaults()
    _merge(full, {k: v for k, v in tree.items()})
    for key in SCHEMA:
        _set_path(full, key.path, _coerce(key, _get_path(full, key.path)))
    if not isinstance(full["name"], str) or not full["name"]:
        raise ScenarioError(f"name: expected a non-empty string, got {full['name']!r}")
    _check_estimation(full)
    full["bridge"]["damage"] = _check_damage(full["bridge"]["damage"], full["bridge"]["length"])
    full["road"]["profile"] = _check_profile(full["road"]["profile"])
    main_end = full["road"]["approach_length"] + full["bridge"]["length"]
    if full["road"].get("bridges"):  # absent or empty: the one bridge (the tree is then as before)
        full["road"]["bridges"] = _check_road_bridges(full["road"]["bridges"], main_end)
    else:
        full["road"].pop("bridges", None)
    dt, rate = full["simulation"]["dt"], full["sensors"]["rate"]
    ratio = 1.0 / (rate * dt)
    if ratio < 1 - 1e-9:
        raise ScenarioError(
            f"simulation.dt: {dt:g} s is too large for sensors.rate {rate:g} Hz (dt must be <= 1/rate = {1 / rate:g} s)"
        )
    if abs(ratio - round(ratio)) > 1e-6:
        raise ScenarioError(f"simulation.dt: 1/(sensors.rate * dt) = {ratio:g} must be a whole number of steps")
    if round(dt * 1e9) != dt * 1e9 and abs(round(dt * 1e9) - dt * 1e9) > 1e-3:
        raise ScenarioError(f"simulation.dt: {dt!r} s is not a whole number of nanoseconds")
    _check_passes(full)
    _check_step_count(full)
    _check_world(full)
    _check_unsprung(full)
    front = _convoy_front_offset(full)
    drawn = front + 2 * TRUCK_DRAW_CLIP * _truck_axle_spread(full)  # the longest front truck a pass may draw
    approach = full["road"]["approach_length"]
    if front > approach + 1e-12:
        raise ScenarioError(
            f"road.approach_length: the convoy does not fit the road: its front axle starts {front:g} m past the "
            f"start marker, beyond the bridge start at {approach:g} m (shorten the convoy or lengthen the approach)"
        )
    if drawn > approach + 1e-12:
        raise ScenarioError(
            f"passes.truck_axle_spread: a {TRUCK_DRAW_CLIP:g} sigma front truck starts {drawn:g} m past the start "
            f"marker, beyond the bridge start at {approach:g} m (lower the spread or lengthen road.approach_length)"
        )
    return full


def ammon_parameters(section: Mapping) -> tuple[float, float, float, float]:
    """(a, omega_p, w, q) of a ``road.surface.ammon_bormann`` section: each key left null takes its preset's."""
    preset = AMMON_PRESETS[section["preset"]]
    a, omega_p, w, q = (p if section[k] is None else section[k]
                        for k, p in zip(("a", "omega_p", "w", "q"), preset, strict=True))
    return a, omega_p, w, q


def _check_world(tree: Mapping) -> None:
    """Rules over several world keys (each key's own range is in WORLD_KEYS)."""
    a, _, w, _ = ammon_parameters(tree["road"]["surface"]["ammon_bormann"])
    if a * w > 2:
        raise ScenarioError(
            f"road.surface.ammon_bormann.a: a * w = {a * w:g} > 2 is not a valid coherence "
            "(the model is a generalised Cauchy function of the track distance, valid for a * w <= 2)"
        )


#: Newmark with beta = 1/6 is stable for omega dt < sqrt(12); every mode (the bridge's, checked by
#: ``simulator.check_stability``, and a quarter car's wheel hop, checked here) keeps this margin below it.
STABLE_OMEGA_DT = 0.9 * math.sqrt(12.0)


def _check_unsprung(tree: Mapping) -> None:
    """A quarter car needs a tire, and a wheel-hop mode the time step resolves stably."""
    mon, dt = tree["convoy"]["monitoring"], tree["simulation"]["dt"]
    m_u, k_t = mon["unsprung"]["mass"], mon["unsprung"]["tire_stiffness"]
    if m_u == 0:
        return
    if k_t == 0:
        raise ScenarioError(
            f"convoy.monitoring.unsprung.tire_stiffness: 0 N/m leaves an unsprung mass of {m_u:g} kg without "
            "support (give the tire's stiffness, e.g. 2e5, or set convoy.monitoring.unsprung.mass=0)"
        )
    # the sum of the quarter car's two eigenvalues w^2 bounds the wheel hop's from above
    w2 = (mon["stiffness"] + k_t) / m_u + mon["stiffness"] / mon["mass"]
    if math.sqrt(w2) * dt > STABLE_OMEGA_DT:
        raise ScenarioError(
            f"convoy.monitoring.unsprung.mass: {m_u:g} kg on a {k_t:g} N/m tire hops at up to "
            f"{math.sqrt(w2) / (2 * math.pi):.0f} Hz, too fast for simulation.dt {dt:g} s (Newmark beta = 1/6 "
            f"needs dt < {STABLE_OMEGA_DT / math.sqrt(w2):.3g} s); raise the mass or lower simulation.dt"
        )


def _check_estimation(tree: dict) -> None:
    """The ``estimation:`` section checked key by key, then as a whole (EstimatorConfig); default values dropped."""
    section = tree.pop("estimation", None)
    if not section:
        return
    keys = estimation_keys()
    values = {path.removeprefix("estimation."): _coerce(keys[path], value)
              for path, value in _flatten(section, "estimation.", keys)}  # each path known (_merge checked it)
    from bridge_monitor.errors import InputError
    from bridge_monitor.estimation import EstimatorConfig

    try:
        config = EstimatorConfig.from_mapping(values)
    except InputError as exc:  # a rule over several keys (laser_min_range < laser_max_range)
        raise ScenarioError(str(exc)) from None
    for name, value in config.changed().items():  # fields in schema order, then the methods' settings by name
        _set_path(tree, f"estimation.{name}", value)


#: Per-pass truck draws are normal, clipped at this many sigma (so a mass or an axle offset stays bounded).
TRUCK_DRAW_CLIP = 3.0


def _truck_axle_spread(tree: Mapping) -> float:
    return tree["passes"]["truck_axle_spread"] if tree["convoy"]["trucks"]["enabled"] else 0.0


def temperature_factor(tree: Mapping, temperature: float) -> float:
    """EI(T) / EI = 1 + c (T - T_ref) (``bridge.temperature.*``) at ``temperature`` [degC]."""
    t = tree["bridge"]["temperature"]
    return 1.0 + t["coefficient"] * (temperature - t["reference"])


def _check_passes(tree: Mapping) -> None:
    """The per-pass draws (``passes.*``) must keep every pass inside the schema: speed, trucks, EI."""
    passes, conv = tree["passes"], tree["convoy"]
    spread, v = passes["speed_spread"], conv["speed"]
    low, high = SCHEMA_BY_PATH["convoy.speed"].low, SCHEMA_BY_PATH["convoy.speed"].high
    if not (low <= v * (1 - spread) and v * (1 + spread) <= high):
        raise ScenarioError(
            f"passes.speed_spread: {spread:g} takes convoy.speed {v:g} m/s to [{v * (1 - spread):g}, "
            f"{v * (1 + spread):g}] m/s, outside [{low:g}, {high:g}]"
        )
    sigma, offset = _truck_axle_spread(tree), conv["trucks"]["axle_offset"]
    if TRUCK_DRAW_CLIP * sigma >= offset:
        raise ScenarioError(
            f"passes.truck_axle_spread: {TRUCK_DRAW_CLIP:g} sigma = {TRUCK_DRAW_CLIP * sigma:g} m must stay below "
            f"convoy.trucks.axle_offset {offset:g} m"
        )
    temp = passes["temperature"]
    for t in (temp["mean"] - temp["spread"], temp["mean"] + temp["spread"]):
        if temperature_factor(tree, t) <= MIN_REMAINING_EI:
            key = "passes.temperature.spread" if temp["spread"] else "passes.temperature.mean"
            raise ScenarioError(
                f"{key}: at {t:g} degC EI(T) = EI (1 + c (T - reference)) = {temperature_factor(tree, t):.3g} EI "
                f"(bridge.temperature.coefficient {tree['bridge']['temperature']['coefficient']:g} 1/K); "
                f"at least {MIN_REMAINING_EI:g} must remain"
            )


def _check_step_count(tree: Mapping) -> None:
    """Refuse a time step that would need more than MAX_STEPS integration steps for one pass."""
    road, conv = tree["road"], tree["convoy"]
    travel = road_end(tree) + road["exit_length"]
    if conv["trucks"]["enabled"]:
        travel += conv["trucks"]["gap"] + 2 * conv["trucks"]["axle_offset"]
    slowest = conv["speed"] * (1 - tree["passes"]["speed_spread"]) * (1 - conv["speed_variation"]["amplitude"])
    steps = travel / slowest / tree["simulation"]["dt"]
    if steps > MAX_STEPS:
        raise ScenarioError(
            f"simulation.dt: {tree['simulation']['dt']:g} s needs ~{steps:.3g} integration steps for one pass "
            f"(at most {MAX_STEPS:g}); use a larger time step"
        )


def road_end(tree: Mapping) -> float:
    """Route position of the last bridge's end (the scenario's bridge, or the last of ``road.bridges``)."""
    extra = tree["road"].get("bridges") or []
    if extra:
        return extra[-1]["start"] + extra[-1]["length"]
    return tree["road"]["approach_length"] + tree["bridge"]["length"]


def _convoy_front_offset(tree: Mapping) -> float:
    """Route position of the front axle at t = 0 (the last monitoring vehicle starts at x = 0)."""
    mon = tree["convoy"]["monitoring"]
    trucks = tree["convoy"]["trucks"]
    front = (mon["count"] - 1) * mon["spacing"]
    if trucks["enabled"]:
        front += trucks["gap"] + 2 * trucks["axle_offset"]
    return front


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with the value read as YAML 1.2 (``bridge.damage=[{type: ...}]`` works)."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. --set convoy.speed=12")
    path, raw = text.split("=", 1)
    path = path.strip()
    if not path:
        raise ScenarioError(f"--set {text!r}: empty key (expected KEY=VALUE)")
    value = yaml_load(raw, path) if raw.strip() else ""
    key = SCHEMA_BY_PATH.get(path) or estimation_keys().get(path)
    return path, typed_inf(key, value)  # ``--set sensors.accelerometer.range=inf``


def _apply_overrides(tree: dict, overrides: Iterable[str] | Mapping | None) -> None:
    if not overrides:
        return
    items = overrides.items() if isinstance(overrides, Mapping) else (parse_override(o) for o in overrides)
    estimation = estimation_keys()
    for path, value in items:
        _set_path(tree, _check_known(path, estimation), value)


def scenario_path(name: str) -> Path | None:
    """The file of a named scenario shipped with the package, or None."""
    if name in NAMED_SCENARIOS:
        return Path(str(resources.files("bridge_monitor.simulation") / "scenarios" / f"{name}.yaml"))
    return None


def load_scenario(
    source: str | Path | Mapping | None = None, overrides: Iterable[str] | Mapping | None = None
) -> Scenario:
    """A named scenario (:data:`NAMED_SCENARIOS`), a YAML 1.2 file or a mapping; ScenarioError on bad input."""
    if source is None:
        source = "intact"
    if isinstance(source, Mapping):
        tree = dict(source)
    else:
        path = scenario_path(str(source)) or Path(source)
        if not path.exists():
            raise ScenarioError(
                f"scenario {str(source)!r}: no such named scenario ({', '.join(NAMED_SCENARIOS)}) or file"
            )
        tree = yaml_load(read_text_file(path, "scenario"), f"scenario {str(path)!r}")
        tree = {} if tree is None else tree
        if not isinstance(tree, dict):
            raise ScenarioError(f"scenario {str(path)!r}: expected a mapping at the top level")
        tree.setdefault("name", path.stem)
    _apply_overrides(tree, overrides)
    return Scenario(tree)
