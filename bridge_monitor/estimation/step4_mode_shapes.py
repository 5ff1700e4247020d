"""Step 4 (paper Eqs. 22-30): mode shapes by SVD of D, MAC (Eq. 29), correlation degree F (Eq. 41)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment


def normalise_columns(u: np.ndarray) -> np.ndarray:
    """Eq. 25: divide each column by its largest-magnitude element, which becomes +1."""
    u = np.asarray(u, dtype=float)
    idx = np.argmax(np.abs(u), axis=0)
    scale = u[idx, np.arange(u.shape[1])]
    return u / scale


def mode_shapes(d: np.ndarray, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 23-26: the first n_modes left singular vectors of D, normalised; and all singular values."""
    u, s, _ = np.linalg.svd(np.asarray(d, dtype=float), full_matrices=False)
    return normalise_columns(u[:, :n_modes]), s


def mac_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC of every column of a against every column of b (Eq. 29's summand): shape (a_cols, b_cols)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    num = (a.T @ b) ** 2
    den = np.outer(np.sum(a * a, axis=0), np.sum(b * b, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    return np.where(den > 0, out, 0.0)


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """MAC of two shape vectors."""
    return float(mac_matrix(np.reshape(a, (-1, 1)), np.reshape(b, (-1, 1)))[0, 0])


def pair_modes(macs: np.ndarray, pairing: str) -> np.ndarray:
    """Estimated column paired with each baseline mode: 'index' (the paper: l with l) or 'best' (assignment)."""
    n = macs.shape[1]
    if pairing == "index":
        return np.arange(n)
    if pairing == "best":
        rows, cols = linear_sum_assignment(macs, maximize=True)
        order = np.empty(n, dtype=int)
        order[cols] = rows
        return order
    raise ValueError(f"unknown pairing {pairing!r} (use 'index' or 'best')")


def correlation_degree(q: np.ndarray) -> float:
    """Eq. 41: F = sum(log diag M) - log det M with M the covariance matrix of the rows of q (n_modes x m).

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
    """Least-squares Delta q (n_modes x m) with D ~ shapes @ Delta q (Eq. 28)."""
    return np.linalg.lstsq(np.asarray(shapes, dtype=float), np.asarray(d, dtype=float), rcond=None)[0]
