"""Per-vehicle distance scale from the road profile: a follower's tire-count scale relative to its leader.

A vehicle's tire counts are ``c = s p`` (true route position ``p`` from the start marker, where every
counter starts, times the vehicle's circumference scale ``s``), so at one road point two vehicles'
counts obey ``c_l = rho c_f + shift`` with ``rho = s_l / s_f`` and ``shift`` a count-start error of
the order of a count. Both vehicles measure the same road in their Step-1 forced displacement
``u = w + r``, so ``rho`` and ``shift`` are the parameters that best superpose the two measured
profiles: this module finds them by maximising the normalised cross-correlation

    rho_hat, shift_hat = argmax  sum_g  a_l(g) a_f((g - shift) / rho)  /  sqrt(E_l E_f)

over a grid of ratios and shifts, where ``a`` is ``u`` band-passed in space on a uniform position
grid ``g`` (``alignment.grid_profiles``) and ``E`` the two overlap energies. The ratio grid is
fine enough that between neighbouring ratios the lag changes by at most 1/8 of the shortest wave
in the band over the record, so the true peak is never missed; a parabola through the peak and
its neighbours refines both parameters. The result starts the sub-millimetre fit
(``alignment.align_follower``: offset + scale by Gauss-Newton, its decision rule), which only
accepts corrections within a count bound of a few centimetres: a 1 % scale error over the 50 m
from the start marker is 0.5 m, far outside it, hence this stage (docs/field_estimator.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..methods.field import SETTINGS
from ..robust.alignment import grid_profiles

#: Spatial band of the coarse search [cycle/m]: longer waves than the fine fit's 3..12, so that the
#: ratio grid can be coarser; above the first mode's deflection (0.27..0.50 cycle/m at 8..15 m/s), and
#: the roughness dominates the second mode's that reaches into it (docs/field_estimator.md).
COARSE_BAND = (1.5, 6.0)
#: Position grid of the coarse search [m]: 6 cycle/m sampled 8 times.
COARSE_GRID_STEP = 0.02
_DEFAULTS = {k.path: k.default for k in SETTINGS}
#: Default largest |scale error| of one vehicle (3 sigma of a 1 % tire), the setting ``field.scale_max``.
DEFAULT_SCALE_MAX = _DEFAULTS["scale_max"]
#: Default largest count-start shift between two vehicles [m] (counters start at the marker: a few counts).
DEFAULT_MAX_SHIFT = _DEFAULTS["max_shift"]


@dataclass(frozen=True)
class ScaleFit:
    """A follower's counts mapped onto its leader's: ``x_lead = ratio * x_foll + shift`` at one road point.

    Attributes
    ----------
    ratio : float
        s_lead / s_foll [-] (1.0 when not used).
    shift : float
        [m] (0.0 when not used).
    correlation : float
        Normalised cross-correlation at the peak (0..1).
    used : bool
        False when the search found no trustworthy peak; ``reason`` says why.
    reason : str
    """

    ratio: float
    shift: float
    correlation: float
    used: bool
    reason: str = ""

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Follower positions in the leader's frame [m] (a copy of ``x`` when not used)."""
        x = np.asarray(x, dtype=float)
        return self.ratio * x + self.shift if self.used else x.copy()


def _parabola(y0: float, y1: float, y2: float) -> float:
    """Sub-sample offset (-0.5..0.5) of the vertex of the parabola through three equally spaced values."""
    den = y0 - 2.0 * y1 + y2
    return float(np.clip(0.5 * (y0 - y2) / den, -0.5, 0.5)) if den < 0 else 0.0


def scale_search(x_lead, u_lead, x_foll, u_foll, *, scale_max: float = DEFAULT_SCALE_MAX,
                 max_shift: float = DEFAULT_MAX_SHIFT, band=COARSE_BAND, grid_step: float = COARSE_GRID_STEP,
                 min_correlation: float = 0.5, min_overlap: float = 4.0) -> ScaleFit:
    """The follower's count ratio and shift relative to its leader, by profile cross-correlation.

    Parameters
    ----------
    x_lead, u_lead, x_foll, u_foll : ndarray, shape (n,)
        Count-fit positions in the route frame (0 at the start marker, where the counters start) [m]
        and Step-1 forced displacements [m] of leader and follower; NaN samples are ignored.
    scale_max : float
        Largest |scale error| of one vehicle [-]: ratios 1 +- 2 scale_max are searched.
    max_shift : float
        Largest |shift| searched [m].
    band : (float, float)
        Spatial band of the comparison [cycle/m].
    grid_step : float
        Position grid [m].
    min_correlation : float
        Smallest accepted peak correlation.
    min_overlap : float
        Smallest weighted overlap of the two profiles at the peak [m].

    Returns
    -------
    ScaleFit
    """
    xl, ul, xf, uf = (np.asarray(a, dtype=float).ravel() for a in (x_lead, u_lead, x_foll, u_foll))
    if not (np.isfinite(xl).any() and np.isfinite(xf).any()):
        return ScaleFit(1.0, 0.0, math.nan, False, "no finite positions")
    h = float(grid_step)
    reach = 2.0 * scale_max * float(np.nanmax(np.abs(np.concatenate([xl, xf])))) + max_shift
    grid, al, wl, af, wf = grid_profiles(xl, ul, xf, uf, h, reach + h, band)
    g = grid.x
    span = float(np.ptp(xf[np.isfinite(xf)]))
    step = 1.0 / (8.0 * band[1] * max(span, 1.0))  # lag change <= 1/8 shortest wave over the record
    ratios = 1.0 + step * np.arange(-math.ceil(2.0 * scale_max / step), math.ceil(2.0 * scale_max / step) + 1)
    shifts = h * np.arange(-math.ceil(max_shift / h), math.ceil(max_shift / h) + 1)
    parts = _pieces(g, al * wl, wl, af * wf, wf, round(reach / h), _piece_length(band, scale_max, h))
    if parts is None:
        return ScaleFit(1.0, 0.0, math.nan, False, "no piece of the profiles overlaps")
    centres, num, el, ef = parts
    # lag of piece p for (ratio, shift_j), in grid steps: (ratio - 1) x_p / h + j - J (+ reach, the table's 0);
    # shifts are whole grid steps, so each (ratio, piece) reads one contiguous run of 2J + 2 lags
    J = shifts.size // 2
    base = (ratios[:, None] - 1.0) * centres[None, :] / h + round(reach / h) - J
    k0 = np.clip(np.floor(base).astype(int), 0, num.shape[1] - shifts.size - 1)
    frac = np.clip(base - k0, 0.0, 1.0)[:, None, :]
    rows = np.arange(centres.size)[None, :]

    def at(table):  # (n_r, n_s): sum over pieces of the table linearly interpolated at each piece's lag
        run = np.lib.stride_tricks.sliding_window_view(table, shifts.size + 1, axis=1)[rows, k0]  # (n_r, n_p, .)
        return ((1.0 - frac) @ run[..., :-1] + frac @ run[..., 1:])[:, 0, :]

    den = np.sqrt(np.clip(at(el), 0.0, None) * np.clip(at(ef), 0.0, None))
    rho = np.where(den > 0, at(num) / np.where(den > 0, den, 1.0), 0.0)
    i, j = np.unravel_index(int(np.argmax(rho)), rho.shape)
    peak = float(rho[i, j])
    overlap = float(np.sum(wl * wf)) * h
    if overlap < min_overlap:
        return ScaleFit(1.0, 0.0, peak, False, f"profiles overlap over {overlap:.2f} m < {min_overlap} m")
    if peak < min_correlation:
        return ScaleFit(1.0, 0.0, peak, False, f"scale search: correlation {peak:.2f} < {min_correlation}")
    if i in (0, ratios.size - 1) or j in (0, shifts.size - 1):
        return ScaleFit(1.0, 0.0, peak, False, "scale search: correlation peak at the edge of the searched "
                        f"scales (+-{2 * scale_max:g}) or shifts (+-{max_shift:g} m)")
    di = _parabola(rho[i - 1, j], rho[i, j], rho[i + 1, j])
    dj = _parabola(rho[i, j - 1], rho[i, j], rho[i, j + 1])
    ratio = float(ratios[i] + di * step)
    # the follower's point g / ratio is the leader's g + shift, i.e. x_lead = ratio x_foll + shift
    return ScaleFit(ratio, float(shifts[j] + dj * h), peak, True)


def _piece_length(band, scale_max: float, h: float) -> int:
    """Grid points per piece: within a piece the lag may change by a quarter of the shortest wave at the
    largest ratio searched (so each piece's correlation is a shifted copy of the profile's), at least 0.5 m."""
    return max(round(0.5 / h), math.floor(1.0 / (4.0 * band[1] * 2.0 * scale_max * h)))


def _pieces(g, a_l, w_l, a_f, w_f, reach: int, length: int):
    """Per piece of the follower's grid: its centre [m] and, at lags -reach..reach grid steps, the
    correlation sum a_l(i + lag) a_f(i) and the overlap energies sum a_l^2 w_f and sum w_l a_f^2 (by FFT).

    Returns None when no piece holds follower data; else (centres (n_p,), num, el, ef (n_p, 2 reach + 1)).
    """
    n = g.size
    starts = np.arange(0, n - length + 1, length)
    starts = starts[np.add.reduceat(w_f, starts)[:starts.size] > 0] if starts.size else starts
    if starts.size == 0:
        return None
    width = length + 2 * reach
    nfft = 1 << math.ceil(math.log2(width + length))
    idx = starts[:, None] + np.arange(width)[None, :] - reach  # leader windows around each piece
    inside = (idx >= 0) & (idx < n)
    idx = np.clip(idx, 0, n - 1)

    def lead(v):
        return np.where(inside, v[idx], 0.0)

    fidx = starts[:, None] + np.arange(length)[None, :]
    fa, fw = a_f[fidx], w_f[fidx]

    def corr(p, q):  # sum_i p(i + lag) q(i), lag = -reach..reach, rows batched
        c = np.fft.irfft(np.fft.rfft(p, nfft, axis=1) * np.conj(np.fft.rfft(q, nfft, axis=1)), nfft, axis=1)
        return c[:, :2 * reach + 1]

    la = lead(a_l)
    num = corr(la, fa)
    el = corr(la * la, fw)
    ef = corr(lead(w_l), fa * fa)
    centres = g[starts] + 0.5 * (length - 1) * (g[1] - g[0])
    return centres, num, el, ef


def convoy_frame(ratios) -> float:
    """The leader's own scale s_1 under the convoy-mean assumption (the vehicles' log scales sum to zero).

    Parameters
    ----------
    ratios : sequence of float, length n_ve
        Each vehicle's count scale relative to vehicle 1, s_1 / s_v (1.0 for vehicle 1).

    Returns
    -------
    float
        s_1 = (prod_v s_1 / s_v)^(1/n_ve): divide leader-frame positions by it for the convoy-mean frame.
    """
    r = np.asarray(ratios, dtype=float)
    return float(np.exp(np.mean(np.log(r))))
