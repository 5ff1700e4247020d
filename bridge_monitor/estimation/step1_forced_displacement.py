"""Step 1 (paper Eqs. 1-3): forced displacement u = delta + z from accelerometer and laser.

Sign conventions (docs/architecture.md): everything positive up. The accelerometer gives
specific force f = zddot + g; the laser gives range = H + z - u, so the relative
displacement of Eq. 3 is delta = u - z = H - range and u = delta + z.

Unknown initial body velocity and offset, and the unknown mounting height H (estimated
as the first range sample), leave u off by a + b t per vehicle; Step 2's Eq. 7
redistribution removes exactly that.
"""

from __future__ import annotations

import numpy as np


def newmark_displacement(acceleration: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Integrate acceleration twice with Eqs. 1-2 (Newmark beta=1/6, gamma=1/2), zero initial values.

    Parameters
    ----------
    acceleration : array_like, shape (..., n)
        zddot [m/s^2], integrated along the last axis.
    t : array_like, shape (n,)
        Sample times [s], increasing, possibly non-uniform.

    Returns
    -------
    ndarray, shape (..., n)
        Displacement z [m], z = zdot = 0 at the first sample. Vectorised with cumulative sums.
    """
    a = np.asarray(acceleration, dtype=float)
    dt = np.diff(np.asarray(t, dtype=float))
    # Eq. 2: zdot_k = zdot_{k-1} + (a_{k-1} + a_k) dt / 2
    zdot = np.zeros_like(a)
    np.cumsum(0.5 * (a[..., :-1] + a[..., 1:]) * dt, axis=-1, out=zdot[..., 1:])
    # Eq. 1: z_k = z_{k-1} + zdot_{k-1} dt + (2 a_{k-1} + a_k) dt^2 / 6
    z = np.zeros_like(a)
    inc = zdot[..., :-1] * dt + (2.0 * a[..., :-1] + a[..., 1:]) * (dt * dt / 6.0)
    np.cumsum(inc, axis=-1, out=z[..., 1:])
    return z


def forced_displacement(
    t: np.ndarray, specific_force: np.ndarray, laser_range: np.ndarray, gravity: float
) -> np.ndarray:
    """u(t_k) of Eq. 3 for one cropped vehicle record, up to an unknown a + b t.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Stamps [s].
    specific_force : ndarray, shape (n,)
        Accelerometer, zddot + g [m/s^2] (+g at rest).
    laser_range : ndarray, shape (n,)
        Range to the road [m]; H is taken as the first sample.
    gravity : float
        g [m/s^2].

    Returns
    -------
    ndarray, shape (n,)
        u = delta + z [m], positive up, with delta = H - range (Eq. 3) and z by Eqs. 1-2.
    """
    z = newmark_displacement(np.asarray(specific_force, dtype=float) - gravity, t)
    rng = np.asarray(laser_range, dtype=float)
    delta = rng[0] - rng  # H - range, H estimated as the first range sample
    return delta + z
