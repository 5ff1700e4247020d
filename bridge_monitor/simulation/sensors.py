"""Sensor outputs of the monitoring vehicles, and measurement noise.

- accelerometer: specific force zddot + g (REP-145: +g at rest), z up;
- laser: range = H + z - u from the body to the road under the wheel (H: mounting
  height, the range at static equilibrium on a flat road), float32 like sensor_msgs/Range;
- tire counter: distance from the start marker, floored to whole counts.
"""

from __future__ import annotations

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
