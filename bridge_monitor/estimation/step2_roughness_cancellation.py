"""Step 2 (paper Eqs. 5-7): roughness cancellation by differencing consecutive vehicles at one position.

Pair i = (leader i, follower i+1), in the leader's clock (Eq. 6): at leader time t_k,
    dy_i(t_k) = U_i(x_i(t_k)) - U_{i+1}(x_i(t_k)) = u_i(t_k) - u_{i+1}(t_f(t_k)),
where U_v(x) is vehicle v's forced displacement as a cubic spline of its own position and
t_f(t_k) is when the follower is where the leader was at t_k. Both terms carry r(x_i(t_k)).

Integration drift (Eq. 7). Step 1 leaves each vehicle's u off by a_v + b_v t in its OWN clock
(unknown initial offset and velocity), so dy_i carries alpha + beta t_k + gamma t_f(t_k).
- ``leader_line`` (the paper's Eq. 7 literally): the straight line in leader time through the
  values at the leader's exact entry (x = 0) and exit (x = L), where the true dy is 0. Exact
  only when t_f - t_k = tau is constant (constant speed).
- ``vehicle_clocks`` (default): alpha + beta t_k + gamma t_f(t_k) fitted by least squares to dy
  where it is truly 0: at the exact crossings and at the leader's samples off the bridge
  (x in [-margin, 0) and (L, L + margin]; r cancels and w = 0 there). Exact for any speed
  profile; it reduces to the leader line when tau is constant (the gamma column is dropped
  when tau varies by less than TAU_TOLERANCE, where it is indistinguishable from beta).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DRIFT_MODELS = ("vehicle_clocks", "leader_line")

#: Below this spread of tau [s] over the pass, gamma t_f is not separable from beta t_k.
TAU_TOLERANCE = 1e-5


def redistribute(dy: np.ndarray, t: np.ndarray, t_in: float, t_out: float, e_in: float, e_out: float) -> np.ndarray:
    """Eq. 7: subtract the line through (t_in, e_in) and (t_out, e_out) so that dy(t_in) = dy(t_out) = 0."""
    return dy - (e_in + (e_out - e_in) * (np.asarray(t) - t_in) / (t_out - t_in))


@dataclass(frozen=True)
class DriftOperator:
    """Maps dy at the fit points (where the truth is 0) to the drift on the grid: grid @ (coef @ e_fit)."""

    grid: np.ndarray  # (m, p) drift basis on the grid
    coef: np.ndarray  # (p, n_fit) least-squares solution operator

    def remove(self, dy_grid: np.ndarray, e_fit: np.ndarray) -> np.ndarray:
        return dy_grid - self.grid @ (self.coef @ e_fit)


def drift_operator(
    t_grid: np.ndarray, tf_grid: np.ndarray, t_fit: np.ndarray, tf_fit: np.ndarray, t_in: float, t_out: float,
    model: str,
) -> DriftOperator:
    """Build the drift removal for one pair. t_*: leader times; tf_*: follower times at the same positions."""
    if model not in DRIFT_MODELS:
        raise ValueError(f"unknown drift model {model!r} (use {' or '.join(DRIFT_MODELS)})")
    span = t_out - t_in

    def basis(t, tf, use_tau, tau0, tau_scale):
        cols = [np.ones_like(t), (t - t_in) / span]
        if use_tau:
            cols.append(((tf - t) - tau0) / tau_scale)
        return np.stack(cols, axis=1)

    tau_fit = tf_fit - t_fit
    tau_all = np.concatenate([tau_fit, tf_grid - t_grid])
    spread = float(np.ptp(tau_all))
    use_tau = model == "vehicle_clocks" and spread > TAU_TOLERANCE
    tau0 = float(np.mean(tau_fit))
    a_fit = basis(t_fit, tf_fit, use_tau, tau0, spread or 1.0)
    a_grid = basis(t_grid, tf_grid, use_tau, tau0, spread or 1.0)
    return DriftOperator(a_grid, np.linalg.pinv(a_fit))
