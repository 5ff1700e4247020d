"""Zero-phase band-pass of the Step-2 differences (robust method, lever 1).

Double integration (Step 1) turns white accelerometer noise of one-sided density S_a into a
displacement random walk of density S_a / (2 pi f)^4, so the noise in dy_i(t) is steep at low
frequency, while the bridge's dynamic response sits at its modal frequencies (about 4, 16 and
36 Hz on the paper's bridge). A Butterworth band-pass applied forwards and backwards
(``scipy.signal.sosfiltfilt``) keeps that band without phase shift, so the time alignment of
the pairs (Eq. 6) is untouched; its magnitude response is |H(f)|^2 of the single pass.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt, sosfreqz


def design(low_hz: float, high_hz: float, rate_hz: float, order: int = 4) -> np.ndarray:
    """Second-order sections of a Butterworth band-pass [low_hz, high_hz] at ``rate_hz``.

    ``high_hz`` at or above the Nyquist frequency gives a high-pass; ``low_hz`` <= 0 a low-pass.

    Parameters
    ----------
    low_hz, high_hz : float
        Band edges [Hz].
    rate_hz : float
        Sample rate [Hz].
    order : int
        Butterworth order of the single pass.

    Returns
    -------
    numpy.ndarray
        ``sos`` array (n_sections, 6) for ``scipy.signal.sosfiltfilt``.
    """
    nyq = 0.5 * rate_hz
    if low_hz <= 0 and high_hz >= nyq:
        raise ValueError(f"band {low_hz}..{high_hz} Hz at {rate_hz} Hz passes everything")
    if high_hz >= nyq:
        return butter(order, low_hz, btype="highpass", fs=rate_hz, output="sos")
    if low_hz <= 0:
        return butter(order, high_hz, btype="lowpass", fs=rate_hz, output="sos")
    if not low_hz < high_hz:
        raise ValueError(f"band edges must satisfy low < high, got {low_hz} and {high_hz} Hz")
    return butter(order, [low_hz, high_hz], btype="bandpass", fs=rate_hz, output="sos")


def zero_phase_magnitude(sos: np.ndarray, freqs_hz, rate_hz: float) -> np.ndarray:
    """Magnitude response of the forward-backward filter, |H(f)|^2, at ``freqs_hz``.

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
    freqs_hz : array_like, shape (k,)
        [Hz].
    rate_hz : float
        [Hz].

    Returns
    -------
    ndarray, shape (k,)
        Dimensionless gain.
    """
    _, h = sosfreqz(sos, worN=np.asarray(freqs_hz, dtype=float), fs=rate_hz)
    return np.abs(h) ** 2


def bandpass_rows(y: np.ndarray, sos: np.ndarray, pad: int) -> np.ndarray:
    """Filter each row of ``y`` (n, m) forwards and backwards, after ``pad`` zeros on each side.

    Zero padding (not the default odd extension) is used because the rows are Step-2 differences
    that are truly 0 off the bridge (w = 0 there, roughness cancels); the padding is cut off again.

    Parameters
    ----------
    y : array_like, shape (n, m)
        Rows sampled at the filter's rate (e.g. dy [m]).
    sos : ndarray, shape (n_sections, 6)
        From ``design``.
    pad : int
        Zeros on each side [samples].

    Returns
    -------
    ndarray, shape (n, m)
    """
    y = np.atleast_2d(np.asarray(y, dtype=float))
    padded = np.pad(y, ((0, 0), (pad, pad)))
    return sosfiltfilt(sos, padded, axis=1, padtype=None)[:, pad:pad + y.shape[1]]
