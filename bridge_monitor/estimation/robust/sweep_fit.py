"""Global reduced-rank fit of smooth mode shapes over the whole sweep (robust method, lever 2).

Replaces Step 3's pointwise inversion D(t_k) = N(t_k)^-1 dy(t_k) (Eqs. 19-21). The Step-2
differences are modelled at every moving point and instant at once (Eqs. 9-12 with the mode
shapes kept as continuous functions):

    dy_i(t_k) = sum_l phi_l(x_i(t_k)) h_l(t_k),   phi_l(x) = sum_b C_lb sin(b pi x / L),

with r shapes (r < n_mov, so that every instant over-determines its r coordinates h(t_k)) and
B sine terms (zero at both supports). The shapes are constant, so every instant of the sweep
informs the same r x B coefficients, and no fixed point needs to be inside the cluster of
moving points. The bilinear least-squares problem

    min_{C, H} sum_{i,k} (dy_i(t_k) - s(x_i(t_k))^T C^T h(t_k))^2 + lam sum_{l,b} b^4 C_lb^2

is solved by variable projection (Golub and Pereyra): for given C, H follows per instant from
r x r normal equations; C is updated by damped Gauss-Newton (Levenberg-Marquardt) steps on the
Schur complement of the joint normal equations, and its rows are orthonormalised after each
step (the problem only fixes the span of the shapes: C -> A C, H -> A^-T H leaves the model
unchanged). Alternating least squares was tried first: it needed > 200 iterations on exact
data. The penalty
is the curvature integral of phi (sum (b pi / L)^4 C_lb^2 up to a constant), relative to the
data's scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def sine_basis(x, length: float, count: int) -> np.ndarray:
    """sin(b pi x / L), b = 1..count, for every x; 0 off [0, L].

    Parameters
    ----------
    x : array_like, any shape
        Positions [m].
    length : float
        L [m].
    count : int
        Terms B.

    Returns
    -------
    ndarray, shape x.shape + (count,)
    """
    x = np.asarray(x, dtype=float)
    b = np.arange(1, count + 1)
    s = np.sin(np.pi * x[..., None] * b / length)
    return np.where(((x >= 0) & (x <= length))[..., None], s, 0.0)


@dataclass(frozen=True)
class SweepFit:
    """Result of ``fit_sweep``.

    Attributes
    ----------
    coef : ndarray, shape (r, B)
        Shape coefficients C on the sine basis, orthonormal rows.
    coords : ndarray, shape (r, m)
        Coordinates H per instant [m].
    iterations : int
    residual : float
        rms of dy - model [m].
    converged : bool
    """

    coef: np.ndarray
    coords: np.ndarray
    iterations: int
    residual: float  # rms of dy - model
    converged: bool

    def shapes_at(self, x, length: float) -> np.ndarray:
        """The fitted shape functions at positions x (k,) [m] on a span ``length`` [m]: shape (k, r)."""
        return sine_basis(x, length, self.coef.shape[1]) @ self.coef.T


def _coords(s: np.ndarray, y: np.ndarray, coef: np.ndarray):
    """Per instant, least squares of y[:, k] on the shapes at the moving points (the eliminated H).

    Returns (H (r, m), A (m, n, r), (A^T A)^-1 (m, r, r), with a tiny ridge)."""
    a = np.matmul(s.transpose(1, 0, 2), coef.T)  # (m, n, r)
    ata = np.matmul(a.transpose(0, 2, 1), a)
    ata = ata + 1e-12 * np.trace(ata, axis1=1, axis2=2).mean() * np.eye(coef.shape[0])
    inv = np.linalg.inv(ata)
    aty = np.matmul(a.transpose(0, 2, 1), y.T[:, :, None])  # (m, r, 1)
    return np.matmul(inv, aty)[..., 0].T, a, inv


def _orthonormal_rows(coef: np.ndarray) -> np.ndarray:
    q, _ = np.linalg.qr(coef.T)
    return q.T


def _objective(s, y, coef, lam, pen):
    coords, _, _ = _coords(s, y, coef)
    e = y - np.einsum("nmb,rb,rm->nm", s, coef, coords)
    return float(np.sum(e * e) + lam * np.sum(pen * coef.ravel() ** 2)), coords, e


def _gauss_newton_step(s, coords, a, inv, e, coef, lam, pen, mu):
    """Variable-projection Gauss-Newton step on C with H eliminated (Schur complement per instant)."""
    n, m, nb = s.shape
    r = coef.shape[0]
    # d(model_ik)/dC_lb = s_b(x_ik) h_l(t_k): (m, n, r*B)
    g = (s.transpose(1, 0, 2)[:, :, None, :] * coords.T[:, None, :, None]).reshape(m, n, r * nb)
    flat = g.reshape(m * n, r * nb)
    w = np.matmul(g.transpose(0, 2, 1), a)  # (m, rB, r)
    schur = flat.T @ flat - np.tensordot(np.matmul(w, inv), w, axes=([0, 2], [0, 2]))
    rhs = flat.T @ e.T.ravel() - lam * pen * coef.ravel()
    schur[np.diag_indices_from(schur)] += lam * pen + mu * (np.trace(schur) / len(rhs))
    return np.linalg.lstsq(schur, rhs, rcond=1e-12)[0].reshape(coef.shape)


def fit_sweep(y, x, length: float, rank: int, basis_count: int = 6, lam: float = 0.0,
              max_iter: int = 60, tol: float = 1e-8, init=None) -> SweepFit:
    """Fit r smooth shapes and their coordinates to Step-2 differences over a sweep.

    Parameters
    ----------
    y : array (n_mov, m)
        Step-2 differences dy_i(t_k) (after Eq. 7, optionally band-passed).
    x : array (n_mov, m)
        Moving observation points x_i(t_k) [m], bridge frame.
    length : float
        Span L [m].
    rank : int
        Number of shapes r; must be < n_mov for the shapes to be identifiable.
    basis_count : int
        Sine terms B per shape.
    lam : float
        Curvature penalty relative to the data (0: none).
    max_iter, tol :
        Levenberg-Marquardt stops when an accepted step lowers the objective by less than ``tol``
        of it, when no damped step lowers it, or after ``max_iter`` iterations.
    init : array (r, B), optional
        Starting coefficients; default the first r sines (C = [I 0]).

    Returns
    -------
    SweepFit
    """
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    n_mov = y.shape[0]
    if not 1 <= rank < n_mov:
        raise ValueError(f"rank must be in 1..{n_mov - 1} for {n_mov} moving points, got {rank}")
    if basis_count < rank:
        raise ValueError(f"basis_count {basis_count} < rank {rank}")
    s = sine_basis(x, length, basis_count)  # (n, m, B)
    coef = np.eye(rank, basis_count) if init is None else _orthonormal_rows(np.asarray(init, dtype=float))
    pen = np.tile(np.arange(1, basis_count + 1, dtype=float) ** 4 / basis_count ** 4, rank)
    lam = lam * float(np.sum(y * y)) / len(pen)
    obj, coords, e = _objective(s, y, coef, lam, pen)
    mu, converged, iterations = 1e-3, False, 0
    floor = 1e-16 * float(np.sum(y * y))  # exact data: the residual is at rounding level
    for iterations in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        _, a, inv = _coords(s, y, coef)
        step = _gauss_newton_step(s, coords, a, inv, e, coef, lam, pen, mu)
        trial = _orthonormal_rows(coef + step)
        obj_new, coords_new, e_new = _objective(s, y, trial, lam, pen)
        if obj_new <= obj:
            gain = obj - obj_new
            coef, obj, coords, e, mu = trial, obj_new, coords_new, e_new, max(mu / 10, 1e-9)
            if gain <= tol * obj or obj <= floor:
                converged = True
                break
        else:
            mu *= 10
            if mu > 1e4:  # no descent left: at a minimum to rounding
                converged = True
                break
    return SweepFit(coef, coords, iterations, float(np.sqrt(np.mean(e * e))), converged)
