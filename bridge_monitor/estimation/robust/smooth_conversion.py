"""Step 3 by a smooth, regularised fit of each instant's differences (robust method, lever 2).

The paper interpolates the n_mov differences dy(t_k) with Lagrange polynomials through the fixed
points and the supports (Eqs. 15-21): the cluster of moving points is a few metres long, the
fixed points are L / (n + 1) apart, so N(t_k)^-1 extrapolates and amplifies errors by
kappa ~ 170-360 (1 m spacing). Here each instant's deflection difference is modelled as a smooth
function of x that vanishes at both supports,

    dy_i(t_k) ~ sum_{b=1..B} g_b(t_k) sin(b pi x_i(t_k) / L),

fitted by penalised least squares (curvature penalty, the integral of (d^2/dx^2)^2 is
(L / 2) sum (b pi / L)^4 g_b^2):

    g(t_k) = (S_k^T S_k + lam s_k P)^-1 S_k^T dy(t_k),   P = diag(b^4),   s_k = tr(S_k^T S_k) / B,

and evaluated at the fixed points: D(t_k) = S(x_hat) g(t_k). The operator per instant,
S(x_hat) (S_k^T S_k + lam s_k P)^-1 S_k^T, is noise-independent and precomputed, like N(t_k)^-1.
lam trades noise amplification against a bias towards smooth (low-order) shapes.
"""

from __future__ import annotations

import numpy as np

from .sweep_fit import sine_basis


def smooth_operators(moving: np.ndarray, fixed: np.ndarray, length: float, terms: int, lam: float) -> np.ndarray:
    """Operators mapping dy(t_k) (n_mov,) to the fitted smooth function at the fixed points.

    Parameters
    ----------
    moving : array (m, n_mov)
        Moving observation points x_i(t_k) [m].
    fixed : array (n_fix,)
        Fixed points [m].
    length : float
        Span L [m].
    terms : int
        Sine terms B.
    lam : float
        Curvature penalty relative to each instant's data scale (0: plain least squares, which
        needs B <= n_mov).

    Returns
    -------
    numpy.ndarray
        (m, n_fix, n_mov), applied like ``step3_fixed_points.apply_operators``.
    """
    s = sine_basis(np.asarray(moving, dtype=float), length, terms)  # (m, n, B)
    sts = np.matmul(s.transpose(0, 2, 1), s)
    scale = np.trace(sts, axis1=1, axis2=2) / terms
    pen = np.arange(1, terms + 1, dtype=float) ** 4
    sts = sts + lam * scale[:, None, None] * np.diag(pen)
    gain = np.linalg.solve(sts, s.transpose(0, 2, 1))  # (m, B, n)
    return np.matmul(sine_basis(np.asarray(fixed, dtype=float), length, terms), gain)


def noise_gain(ops: np.ndarray) -> np.ndarray:
    """Per instant, the rms amplification of white, unit-variance noise in dy: ||op_k||_F / sqrt(n_fix).

    Parameters
    ----------
    ops : ndarray, shape (m, n_fix, n_mov)

    Returns
    -------
    ndarray, shape (m,)
        Dimensionless.
    """
    return np.sqrt(np.einsum("kjs,kjs->k", ops, ops) / ops.shape[1])
