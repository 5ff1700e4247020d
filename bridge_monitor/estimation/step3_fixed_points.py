"""Step 3 (paper Eqs. 13-21): conversion from moving to fixed observation points.

N_s(x) are Lagrange base functions (Eq. 15) on the nodes: the fixed points x_hat_j, plus the
supports x = 0 and x = L when ``dummy_ends`` is on (their dummy observations are always 0, so
the end values are 0). N(t_k) (Eq. 19) has N[k, i, s] = N_s(x_i(t_k)); D's columns are
N(t_k)^-1 dy(t_k) (Eqs. 21-22). The condition number is Eq. 40's kappa of N(t_k).
"""

from __future__ import annotations

import numpy as np


def fixed_points(length: float, count: int) -> np.ndarray:
    """Equally spaced interior points j L / (count + 1), j = 1..count (the quarter points for 3).

    Parameters
    ----------
    length : float
        Bridge length L [m].
    count : int
        n_fix.

    Returns
    -------
    ndarray, shape (count,)
        Positions [m].
    """
    return length * np.arange(1, count + 1) / (count + 1)


def lagrange_matrix(x: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Eq. 15: the Lagrange base functions on ``nodes`` at every x.

    Parameters
    ----------
    x : array_like, any shape
        Positions [m].
    nodes : array_like, shape (n,)
        Distinct node positions [m].

    Returns
    -------
    ndarray, shape x.shape + (n,)
        [..., s] = N_s(x), dimensionless.
    """
    x = np.asarray(x, dtype=float)
    nodes = np.asarray(nodes, dtype=float)
    diffs = x[..., None] - nodes  # x - x_l
    cols = []
    for s, xs in enumerate(nodes):
        others = np.delete(np.arange(len(nodes)), s)
        cols.append(np.prod(diffs[..., others], axis=-1) / np.prod(xs - nodes[others]))
    return np.stack(cols, axis=-1)


def basis_nodes(fixed: np.ndarray, length: float, dummy_ends: bool) -> np.ndarray:
    """The Lagrange nodes [m]: the fixed points (n_fix,), with 0 and L around them when ``dummy_ends``."""
    return np.concatenate([[0.0], fixed, [length]]) if dummy_ends else np.asarray(fixed, dtype=float)


def n_matrices(moving: np.ndarray, fixed: np.ndarray, length: float, dummy_ends: bool) -> np.ndarray:
    """N(t_k) of Eq. 19 for moving positions.

    Parameters
    ----------
    moving : array_like, shape (m, n_mov)
        Moving observation points x_i(t_k) [m].
    fixed : ndarray, shape (n_fix,)
        Fixed points [m].
    length : float
        L [m].
    dummy_ends : bool
        Add the supports as dummy observation and node points.

    Returns
    -------
    ndarray, shape (m, rows, cols)
        rows = n_mov (+ 2), cols = n_fix (+ 2) with dummy ends, whose first and last rows are the dummy
        observation points x = 0 and x = L.
    """
    moving = np.asarray(moving, dtype=float)
    if dummy_ends:
        m = moving.shape[0]
        moving = np.concatenate([np.zeros((m, 1)), moving, np.full((m, 1), float(length))], axis=1)
    return lagrange_matrix(moving, basis_nodes(fixed, length, dummy_ends))


def conversion_operators(
    moving: np.ndarray, fixed: np.ndarray, length: float, dummy_ends: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Operators mapping dy(t_k) (n_mov,) to dy_hat(t_k) at the fixed points (Eq. 21), and kappa per k.

    Square N is inverted, otherwise its pseudo-inverse (least squares) is used. With dummy ends only
    the block acting on the real observations and giving the interior fixed points is kept (the
    dummy observations are 0).

    Parameters
    ----------
    moving : ndarray, shape (m, n_mov)
        x_i(t_k) [m].
    fixed : ndarray, shape (n_fix,)
        Fixed points [m].
    length : float
        L [m].
    dummy_ends : bool
        Supports as dummy points.

    Returns
    -------
    (ops, kappa) : ndarray of shape (m, n_fix, n_mov) and ndarray of shape (m,)
        N(t_k)^-1 blocks (dimensionless) and Eq. 40's condition number of N(t_k).
    """
    n = n_matrices(moving, fixed, length, dummy_ends)
    # Eq. 40: sigma_max / sigma_min; the squared singular values are the eigenvalues of N^T N
    ev = np.linalg.eigvalsh(np.einsum("kis,kir->ksr", n, n))
    kappa = np.sqrt(ev[:, -1] / ev[:, 0])
    if n.shape[1] != n.shape[2]:
        inv = np.linalg.pinv(n)
        return (inv[:, 1:-1, 1:-1] if dummy_ends else inv), kappa
    if dummy_ends:
        # N = [[1, 0, 0], [c, B, e], [0, 0, 1]] (dummy rows are unit vectors), so the block of N^-1 that maps
        # the real observations to the interior fixed points is B^-1
        return np.linalg.inv(n[:, 1:-1, 1:-1]), kappa
    return np.linalg.inv(n), kappa


def apply_operators(ops: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """D of Eq. 22: columns ops[k] @ dy[:, k].

    Parameters
    ----------
    ops : ndarray, shape (m, n_fix, n_mov)
        Per-instant conversion operators.
    dy : ndarray, shape (n_mov, m)
        Differences at the moving points [m].

    Returns
    -------
    ndarray, shape (n_fix, m)
        Differences at the fixed points [m].
    """
    return np.einsum("kjs,sk->jk", ops, dy)
