"""Scenario schema: defaults (the paper's Tables 2-4), YAML loading, ``--set`` overrides, validation.

A scenario is a nested mapping. Every key is declared in :data:`SCHEMA` with its type,
default, unit and check; anything else is refused before any work starts with a
one-line :class:`~bridge_monitor.errors.ScenarioError` that names the key.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from bridge_monitor.errors import ScenarioError

NAMED_SCENARIOS = ("intact", "support_fixed", "stiffness_loss")
ROAD_GRADES = ("EG", "GD", "ST")
NAMED_PROFILES = tuple(f"{g}{i}" for g in ROAD_GRADES for i in (1, 2, 3)) + ("smooth",)


@dataclass(frozen=True)
class Key:
    """One scalar scenario key: dotted path, type, default, unit, description and range."""

    path: str
    kind: type
    default: Any
    unit: str
    doc: str
    low: float | None = None  # exclusive unless low_inclusive
    high: float | None = None  # inclusive
    low_inclusive: bool = False


def _k(path, kind, default, unit, doc, low=None, high=None, low_inclusive=False):
    return Key(path, kind, default, unit, doc, low, high, low_inclusive)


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
       "suspension damping c_i (Table 2; gives xi = 0.040, see README)", 0, 1e8, True),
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
    _k("simulation.dt", float, 0.001, "s", "Newmark time step (paper: 1 ms)", 0, 0.1),
    # sensor timing (sync helper)
    *(k for ch in ("imu", "laser", "odom") for k in (
        _k(f"sensors.timing.{ch}.rate", float, 0.0, "Hz", f"{ch} sample rate (0 = sensors.rate)", 0, 1e5, True),
        _k(f"sensors.timing.{ch}.offset", float, 0.0, "s", f"{ch} clock offset (stamps later by this)", -1, 1, True),
        _k(f"sensors.timing.{ch}.jitter", float, 0.0, "s", f"{ch} stamp jitter, uniform in +-this", 0, 0.1, True),
    )),
    _k("sensors.timing.seed", int, 0, "-", "seed of the stamp jitter", 0, 2**63 - 1, True),
)
SCHEMA_BY_PATH = {k.path: k for k in SCHEMA}
SPECIAL_KEYS = ("name", "bridge.damage", "road.profile")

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


def _get_path(tree: Mapping, path: str):
    node: Any = tree
    for p in path.split("."):
        node = node[p]
    return node


def _flatten(tree: Mapping, prefix: str = "") -> Iterable[tuple[str, Any]]:
    for name, value in tree.items():
        path = f"{prefix}{name}"
        if path in SPECIAL_KEYS or path in SCHEMA_BY_PATH:
            yield path, value
        elif isinstance(value, Mapping):
            yield from _flatten(value, path + ".")
        else:
            yield path, value


def _merge(base: dict, update: Mapping, prefix: str = "") -> None:
    if not isinstance(update, Mapping):
        raise ScenarioError(f"{prefix.rstrip('.') or 'scenario'}: expected a mapping, got {type(update).__name__}")
    for path, value in _flatten(update, prefix):
        _check_known(path)
        _set_path(base, path, value)


def _check_known(path: str) -> None:
    if path in SCHEMA_BY_PATH or path in SPECIAL_KEYS:
        return
    near = [k for k in (*SCHEMA_BY_PATH, *SPECIAL_KEYS) if k.startswith(path + ".")]
    if near:
        raise ScenarioError(f"{path}: expected a mapping with keys {', '.join(sorted(near))}")
    raise ScenarioError(f"{path}: unknown key")


def _coerce(key: Key, value):
    """Type check with the usual YAML leniency: ints are accepted for floats, nothing else."""
    if key.kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{key.path}: expected true or false, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key.path}: expected a number ({key.unit}), got {value!r}")
    if key.kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ScenarioError(f"{key.path}: expected a whole number, got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(f"{key.path}: expected a finite number, got {value!r}")
    if key.low is not None and (value < key.low or (value == key.low and not key.low_inclusive)):
        op = ">=" if key.low_inclusive else ">"
        raise ScenarioError(f"{key.path}: must be {op} {key.low:g} {key.unit}, got {value!r}")
    if key.high is not None and value > key.high:
        raise ScenarioError(f"{key.path}: must be <= {key.high:g} {key.unit}, got {value!r}")
    return value


def _number(path: str, value, low=None, high=None, low_open=True, high_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{path}: expected a finite number, got {value!r}")
    if low is not None and (value < low or (low_open and value == low)):
        raise ScenarioError(f"{path}: must be {'>' if low_open else '>='} {low:g}, got {value!r}")
    if high is not None and (value > high or (high_open and value == high)):
        raise ScenarioError(f"{path}: must be {'<' if high_open else '<='} {high:g}, got {value!r}")
    return float(value)


def _check_damage(damage, length: float) -> list[dict]:
    if not isinstance(damage, list):
        raise ScenarioError(f"bridge.damage: expected a list, got {type(damage).__name__}")
    out = []
    for i, item in enumerate(damage):
        where = f"bridge.damage[{i}]"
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
    return out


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
        return _get_path(self._tree, path)

    @property
    def name(self) -> str:
        return self._tree["name"]

    def to_dict(self) -> dict:
        return copy.deepcopy(self._tree)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self._tree, sort_keys=False)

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
    def sample_stride(self) -> int:
        """Integration steps per sensor sample."""
        return round(1.0 / (self["sensors.rate"] * self["simulation.dt"]))


def _validate(tree: dict) -> dict:
    full = defaults()
    _merge(full, {k: v for k, v in tree.items()})
    for key in SCHEMA:
        _set_path(full, key.path, _coerce(key, _get_path(full, key.path)))
    if not isinstance(full["name"], str) or not full["name"]:
        raise ScenarioError(f"name: expected a non-empty string, got {full['name']!r}")
    full["bridge"]["damage"] = _check_damage(full["bridge"]["damage"], full["bridge"]["length"])
    full["road"]["profile"] = _check_profile(full["road"]["profile"])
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
    front = _convoy_front_offset(full)
    approach = full["road"]["approach_length"]
    if front > approach + 1e-12:
        raise ScenarioError(
            f"road.approach_length: the convoy does not fit the road: its front axle starts {front:g} m past the "
            f"start marker, beyond the bridge start at {approach:g} m (shorten the convoy or lengthen the approach)"
        )
    return full


def _convoy_front_offset(tree: Mapping) -> float:
    """Route position of the front axle at t = 0 (the last monitoring vehicle starts at x = 0)."""
    mon = tree["convoy"]["monitoring"]
    trucks = tree["convoy"]["trucks"]
    front = (mon["count"] - 1) * mon["spacing"]
    if trucks["enabled"]:
        front += trucks["gap"] + 2 * trucks["axle_offset"]
    return front


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with the value read as YAML (``bridge.damage=[{type: ...}]`` works)."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected key=value")
    path, raw = text.split("=", 1)
    path = path.strip()
    if not path:
        raise ScenarioError(f"--set {text!r}: empty key")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: cannot parse value {raw!r}: {str(exc).splitlines()[0]}") from None
    if path in SCHEMA_BY_PATH and SCHEMA_BY_PATH[path].kind is float and isinstance(value, str):
        try:  # YAML 1.1 reads 1e-6 (no dot) as a string
            value = float(raw)
        except ValueError:
            raise ScenarioError(f"{path}: expected a number, got {raw!r}") from None
    return path, value


def _apply_overrides(tree: dict, overrides: Iterable[str] | Mapping | None) -> None:
    if not overrides:
        return
    items = overrides.items() if isinstance(overrides, Mapping) else (parse_override(o) for o in overrides)
    for path, value in items:
        _check_known(path)
        _set_path(tree, path, value)


def scenario_path(name: str) -> Path | None:
    """The file of a named scenario shipped with the package, or None."""
    if name in NAMED_SCENARIOS:
        return Path(str(resources.files("bridge_monitor") / "scenarios" / f"{name}.yaml"))
    return None


def load_scenario(
    source: str | Path | Mapping | None = None, overrides: Iterable[str] | Mapping | None = None
) -> Scenario:
    """A named scenario (``intact``, ``support_fixed``, ``stiffness_loss``), a YAML path or a mapping."""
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
        try:
            tree = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ScenarioError(f"scenario {str(path)!r}: cannot read: {str(exc).splitlines()[0]}") from None
        if not isinstance(tree, dict):
            raise ScenarioError(f"scenario {str(path)!r}: expected a mapping at the top level")
        tree.setdefault("name", path.stem)
    _apply_overrides(tree, overrides)
    return Scenario(tree)


def schema_table() -> list[tuple[str, str, str, str]]:
    """(key, default, unit, description) rows for the README."""
    rows = [("name", "'intact'", "-", "scenario name, carried into reports and bags")]
    for k in SCHEMA:
        rows.append((k.path, repr(k.default), k.unit, k.doc))
    rows.append(("bridge.damage", "[]", "-", "list of damages, see below"))
    rows.append(("road.profile", "'GD1'", "-", "EG1..ST3, smooth, {alpha, eta, xi, seed} or {amplitude, wavelength}"))
    return rows

