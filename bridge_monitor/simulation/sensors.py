"""Sensor outputs of the monitoring vehicles, and measurement noise.

- accelerometer: specific force zddot + g (REP-145: +g at rest), z up;
- laser: range = H + z - u from the body to the road under the wheel (H: mounting
  height, the range at static equilibrium on a flat road), float32 like sensor_msgs/Range;
- tire counter: distance from the start marker, floored to whole counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bridge_monitor.pass_data import STANDARD_GRAVITY, PassData, VehicleRecord


def float32_round(values: np.ndarray) -> np.ndarray:
    """The float64 values a float32 message field carries."""
    return np.asarray(values, dtype=np.float32).astype(np.float64)


def quantise_distance(x: np.ndarray, resolution: float) -> np.ndarray:
    """Whole tire counts times the count length (a counter floors)."""
    return np.floor(np.asarray(x) / resolution + 1e-9) * resolution


def vehicle_record(stamps, body_acceleration, body, forced, position, speed, *, laser_height, resolution,
                   float32_range=True, gravity=STANDARD_GRAVITY) -> VehicleRecord:
    laser = laser_height + body - forced
    return VehicleRecord(
        stamps=np.asarray(stamps, dtype=float),
        specific_force=body_acceleration + gravity,
        laser_range=float32_round(laser) if float32_range else laser,
        distance=quantise_distance(position, resolution),
        speed=np.asarray(speed, dtype=float),
    )


def add_noise(pass_data: PassData, level: float, seed: int, float32_range: bool = True) -> PassData:
    """White Gaussian noise of ``level`` x each signal's standard deviation on the accelerometer
    and the laser of every vehicle (the paper's Sec. 3.2.3). Odometry is left exact."""
    if not 0 <= level <= 1:
        raise ValueError(f"noise level must be in [0, 1], got {level!r}")
    if level == 0:
        return pass_data
    rng = np.random.default_rng(seed)
    vehicles = []
    for v in pass_data.vehicles:
        acc = v.specific_force + rng.normal(0.0, level * np.std(v.specific_force), len(v))
        rng_ = v.laser_range + rng.normal(0.0, level * np.std(v.laser_range), len(v))
        vehicles.append(VehicleRecord(v.stamps, acc, float32_round(rng_) if float32_range else rng_, v.distance,
                                      v.speed))
    return PassData(tuple(vehicles), pass_data.bridge_start, pass_data.bridge_length, pass_data.sequence)


# --- datasheet sensor models (docs/simulation.md, "Sensor models") --------------------------------

#: Independent random stream per (vehicle, source): adding a source or a vehicle moves no other draw.
ACCEL_WHITE, ACCEL_WALK, LASER_WHITE, LASER_DROPOUT, WHEEL_SCALE = range(5)


def source_rng(seed: int, vehicle: int, source: int) -> np.random.Generator:
    """The generator of one noise source of one vehicle (0-based), spawned from ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(vehicle, source)))


def random_walk(stamps: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Standard Wiener process W at the stamps [s], W = 0 at the first stamp (Var W(t) = t - t0)."""
    t = np.asarray(stamps, dtype=float)
    steps = np.sqrt(np.diff(t)) * rng.standard_normal(len(t) - 1)
    return np.concatenate(([0.0], np.cumsum(steps)))


def quantise(values: np.ndarray, step: float) -> np.ndarray:
    """Round to the nearest multiple of ``step`` (an ADC's quantiser); ``step`` 0 is off."""
    return values if step == 0 else np.round(np.asarray(values) / step) * step


@dataclass(frozen=True)
class SensorModel:
    """Datasheet sensor errors, SI; every field 0 (``accel_range`` inf) is off.

    accel_noise_density [m/s^2/sqrt(Hz)], one-sided: white sigma = density * sqrt(rate / 2);
    accel_bias [m/s^2]; accel_bias_drift [m/s^2/sqrt(s)] (random walk); accel_range [m/s^2] full scale;
    laser_noise [m] sigma; laser_dropout: fraction of samples with no return (+inf); laser_resolution [m];
    wheel_circumference_error: sigma of each vehicle's distance scale error.
    """

    rate: float = 1000.0
    accel_noise_density: float = 0.0
    accel_bias: float = 0.0
    accel_bias_drift: float = 0.0
    accel_range: float = np.inf
    laser_noise: float = 0.0
    laser_dropout: float = 0.0
    laser_resolution: float = 0.0
    wheel_circumference_error: float = 0.0
    odometry_resolution: float = 0.001
    float32_range: bool = True

    @classmethod
    def from_scenario(cls, sc) -> SensorModel:
        """The model of a :class:`~bridge_monitor.scenario.Scenario`'s ``sensors`` section."""
        return cls(sc["sensors.rate"], sc["sensors.accelerometer.noise_density"], sc["sensors.accelerometer.bias"],
                   sc["sensors.accelerometer.bias_drift"], sc["sensors.accelerometer.range"],
                   sc["sensors.laser.noise"], sc["sensors.laser.dropout"], sc["sensors.laser.resolution"],
                   sc["sensors.odometry.wheel_circumference_error"], sc["sensors.odometry_resolution"],
                   sc["sensors.float32_range"])

    @property
    def accel_active(self) -> bool:
        return bool(self.accel_noise_density or self.accel_bias or self.accel_bias_drift
                    or np.isfinite(self.accel_range))

    @property
    def laser_active(self) -> bool:
        return bool(self.laser_noise or self.laser_dropout or self.laser_resolution)

    @property
    def active(self) -> bool:
        return self.accel_active or self.laser_active or bool(self.wheel_circumference_error)

    def accelerometer(self, stamps, specific_force, seed: int, vehicle: int) -> np.ndarray:
        """Specific force [m/s^2] + white noise + bias + drift * W(t), clipped to +-range."""
        f = np.asarray(specific_force, dtype=float)
        if self.accel_noise_density:
            sigma = self.accel_noise_density * np.sqrt(self.rate / 2)
            f = f + sigma * source_rng(seed, vehicle, ACCEL_WHITE).standard_normal(len(f))
        if self.accel_bias_drift:
            f = f + self.accel_bias_drift * random_walk(stamps, source_rng(seed, vehicle, ACCEL_WALK))
        if self.accel_bias:
            f = f + self.accel_bias
        return np.clip(f, -self.accel_range, self.accel_range) if np.isfinite(self.accel_range) else f

    def laser(self, laser_range, seed: int, vehicle: int) -> np.ndarray:
        """Range [m] + white noise, quantised, float32; dropped samples are +inf (REP-117: no return)."""
        r = np.asarray(laser_range, dtype=float)
        if self.laser_noise:
            r = r + self.laser_noise * source_rng(seed, vehicle, LASER_WHITE).standard_normal(len(r))
        r = quantise(r, self.laser_resolution)
        r = float32_round(r) if self.float32_range else r
        if self.laser_dropout:
            r = np.where(source_rng(seed, vehicle, LASER_DROPOUT).random(len(r)) < self.laser_dropout, np.inf, r)
        return r

    def wheel_scale(self, seed: int, vehicle: int) -> float:
        """1 + e, the vehicle's tire-count distance over true distance (e ~ N(0, sigma^2))."""
        return 1.0 + self.wheel_circumference_error * source_rng(seed, vehicle, WHEEL_SCALE).standard_normal()

    def apply(self, pass_data: PassData, true_position: np.ndarray, seed: int) -> PassData:
        """The pass as these sensors give it. ``true_position`` (n_ve, n) [m] is the exact route position at
        each sample, which the counter scales (around the start marker, x = 0) before it floors."""
        if not self.active:
            return pass_data
        vehicles = []
        for i, v in enumerate(pass_data.vehicles):
            acc = self.accelerometer(v.stamps, v.specific_force, seed, i) if self.accel_active else v.specific_force
            rng_ = self.laser(v.laser_range, seed, i) if self.laser_active else v.laser_range
            dist, speed = v.distance, v.speed
            if self.wheel_circumference_error:
                scale = self.wheel_scale(seed, i)
                dist = quantise_distance(np.asarray(true_position[i]) * scale, self.odometry_resolution)
                speed = v.speed * scale
            vehicles.append(VehicleRecord(v.stamps, acc, rng_, dist, speed))
        return PassData(tuple(vehicles), pass_data.bridge_start, pass_data.bridge_length, pass_data.sequence)
