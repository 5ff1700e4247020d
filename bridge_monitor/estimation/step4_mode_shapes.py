"""Step 4 (paper Eqs. 22-30): mode shapes by SVD of D, MAC (Eq. 29), correlation degree F (Eq. 41)."""

from __future__ import annotations

import numpy as np


def normalise_columns(u: np.ndarray) -> np.ndarray:
    """Eq. 25: divide each column by its largest-magnitude element, which becomes +1.

    Parameters
    ----------
    u : array_like, shape (n, k)
        Shapes, one per column.

    Returns
    -------
    ndarray, shape (n, k)
        Dimensionless, max |u[:, j]| = u[argmax, j] = 1.
    """
    u = np.asarray(u, dtype=float)
    idx = np.argmax(np.abs(u), axis=0)
    scale = u[idx, np.arange(u.shape[1])]
    return u / scale


def mode_shapes(d: np.ndarray, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 23-26: the first n_modes left singular vectors of D, normalised; and all singular values.

    Parameters
    ----------
    d : array_like, shape (n_fix, m)
        D of Eq. 22 [m].
    n_modes : int
        Shapes to keep (<= n_fix).

    Returns
    -------
    (shapes, sv) : ndarray of shape (n_fix, n_modes) and ndarray of shape (min(n_fix, m),)
        Shapes normalised by Eq. 25 (dimensionless), singular values in decreasing order [m].
    """
    u, s, _ = np.linalg.svd(np.asarray(d, dtype=float), full_matrices=False)
    return normalise_columns(u[:, :n_modes]), s


def mac_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC of every column of a against every column of b (Eq. 29's summand).

    Parameters
    ----------
    a : array_like, shape (n, k_a)
    b : array_like, shape (n, k_b)
        Shapes at the same n points, one per column (any scale).

    Returns
    -------
    ndarray, shape (k_a, k_b)
        MAC in [0, 1]; 0 where a column is zero.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    num = (a.T @ b) ** 2
    den = np.outer(np.sum(a * a, axis=0), np.sum(b * b, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    return np.where(den > 0, out, 0.0)


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """MAC of two shape vectors ``a`` and ``b`` of the same length n: a float in [0, 1]."""
    return float(mac_matrix(np.reshape(a, (-1, 1)), np.reshape(b, (-1, 1)))[0, 0])


def pair_modes(macs: np.ndarray, pairing: str) -> np.ndarray:
    """Estimated column paired with each baseline mode: 'index' (the paper: l with l) or 'best' (assignment).

    Parameters
    ----------
    macs : ndarray, shape (k_est, k_base)
        ``mac_matrix(estimated, baseline)``.
    pairing : str
        ``index`` or ``best`` (the assignment maximising the summed MAC).

    Returns
    -------
    ndarray of int, shape (k_base,)
        The estimated column for each baseline mode.
    """
    n = macs.shape[1]
    if pairing == "index":
        return np.arange(n)
    if pairing == "best":
        from scipy.optimize import linear_sum_assignment  # here: the sync and replay nodes import this module

        rows, cols = linear_sum_assignment(macs, maximize=True)
        order = np.empty(n, dtype=int)
        order[cols] = rows
        return order
    raise ValueError(f"unknown pairing {pairing!r} (use 'index' or 'best')")


def correlation_degree(q: np.ndarray) -> float:
    """Eq. 41: F = sum(log diag M) - log det M with M the covariance matrix of the rows of q.

    Parameters
    ----------
    q : array_like, shape (n_modes, m)
        Generalised coordinates Delta q, one series per row, m >= 2.

    Returns
    -------
    float
        F >= 0 (Hadamard), 0 iff M is diagonal (uncorrelated series); inf when M is singular.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[1] < 2:
        raise ValueError("correlation_degree needs at least 2 samples per series")
    m = np.atleast_2d(np.cov(q))
    diag = np.diag(m)
    if np.any(diag <= 0):
        return float("inf")
    sign, logdet = np.linalg.slogdet(m)
    if sign <= 0:
        return float("inf")
    return float(max(np.sum(np.log(diag)) - logdet, 0.0))


def generalised_coordinates(d: np.ndarray, shapes: np.ndarray) -> np.ndarray:
    """Least-squares Delta q with D ~ shapes @ Delta q (Eq. 28).

    Parameters
    ----------
    d : array_like, shape (n_fix, m)
        D [m].
    shapes : array_like, shape (n_fix, n_modes)
        Mode shapes at the fixed points.

    Returns
    -------
    ndarray, shape (n_modes, m)
        Delta q, in D's unit per unit of shape.
    """
    return np.linalg.lstsq(np.asarray(shapes, dtype=float), np.asarray(d, dtype=float), rcond=None)[0]
