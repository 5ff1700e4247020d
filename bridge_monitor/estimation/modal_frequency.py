"""Natural frequencies from the modal coordinate histories of Step 4 (beyond the paper).

The paper (Step 4, Eqs. 23-28) reads mode *shapes* from the SVD of D, the Step-3 fixed-point responses
(Eq. 22); its right singular vectors times the singular values are the modal coordinate histories. Their
frequency is not in the paper: this module estimates it. D is the difference of the bridge's deflection at
the same point, spacing / v apart (Step 2, Eq. 6), so the trucks' and vehicles' quasi-static deflection is
mostly cancelled and what remains is the bridge's free vibration plus the residual roughness, which is
broadband. A narrow spectral peak is much less hurt by a broadband residual than a shape is.

The window is short (the convoy on the bridge, T of about 2.7 s on 30 m at 10 m/s), so the Fourier bin
1 / T is about 0.37 Hz. A peak is located far more finely than a bin: the spectrum is zero-padded (which
interpolates the windowed spectrum, it adds no resolution) and the peak refined by a parabola through the
log-magnitudes of its three highest bins. Two modes closer than about 2 / T are not resolved; one mode's
frequency is found to a small fraction of a bin when it dominates the band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_monitor.errors import InputError

#: Default search band [Hz] for the first natural frequency: above the quasi-static crossing content
#: (v / 2L, 0.17 Hz on 30 m at 10 m/s, and its first harmonics; the robust method's band-pass starts at 2 Hz
#: too) and below the paper bridge's second mode (15.9 Hz).
DEFAULT_BAND_HZ = (2.0, 12.0)
#: Zero padding: the FFT length is at least this many times the record (and a power of two).
PAD = 16
#: The split of ``band_share`` that every Assessment's ``band_share`` uses [Hz]: between the paper bridge's
#: loaded intact f1 clusters (up to 4.3 Hz with its trucks) and its seized ones (5-9 Hz); a split inside the
#: upper healthy cluster (4 Hz) loses what the share gains (docs/field_estimator.md, "Target 2 by the energy
#: share"). Like ``DEFAULT_BAND_HZ`` it fits the paper's bridge.
SHARE_SPLIT_HZ = 4.5


def _uniform_step(times: np.ndarray) -> float:
    """The sampling step [s] of uniformly spaced instants; InputError when they are not."""
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size < 8:
        raise InputError(f"modal frequency: needs at least 8 instants, got {t.size}")
    step = np.diff(t)
    dt = float(np.median(step))
    if not dt > 0 or np.max(np.abs(step - dt)) > 1e-3 * dt + 1e-9:
        raise InputError("modal frequency: the instants are not uniformly spaced")
    return dt


def peak_frequency(x: np.ndarray, dt: float, band: tuple[float, float] = DEFAULT_BAND_HZ,
                   pad: int = PAD) -> float:
    """Frequency of the highest spectral peak of a record within a band.

    Hann window, mean removed, zero-padded FFT, parabolic refinement on the log magnitude.

    Parameters
    ----------
    x : ndarray, shape (m,)
        Record, uniformly sampled.
    dt : float
        Sampling step [s].
    band : (float, float)
        Search band [Hz], low < high.
    pad : int
        The FFT length is the next power of two of ``pad * m``.

    Returns
    -------
    float
        [Hz]; NaN when the band holds no bin or the record is zero.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    nfft = 1 << int(np.ceil(np.log2(max(pad, 1) * n)))
    return _refined_peak(np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n), nfft)), np.fft.rfftfreq(nfft, dt), band)


def summed_peak_frequency(d: np.ndarray, dt: float, band: tuple[float, float] = DEFAULT_BAND_HZ,
                          pad: int = PAD) -> float:
    """Frequency of the highest peak of the periodograms of D's rows summed, within a band.

    Needs no SVD: whichever fixed points carry the mode, their powers add (Hann window, each row's mean
    removed, zero-padded FFT, parabolic refinement on the log power).

    Parameters
    ----------
    d : ndarray, shape (n_fix, m)
        D of Eq. 22 [m], uniformly sampled in time.
    dt : float
        Sampling step [s].
    band : (float, float)
        Search band [Hz].
    pad : int
        As for ``peak_frequency``.

    Returns
    -------
    float
        [Hz]; NaN when the band holds no bin or D is zero.
    """
    d = np.atleast_2d(np.asarray(d, dtype=float))
    n = d.shape[1]
    nfft = 1 << int(np.ceil(np.log2(max(pad, 1) * n)))
    spec = np.sum(np.abs(np.fft.rfft((d - d.mean(axis=1, keepdims=True)) * np.hanning(n), nfft, axis=1)) ** 2,
                  axis=0)
    return _refined_peak(np.sqrt(spec), np.fft.rfftfreq(nfft, dt), band)


def band_share(x: np.ndarray, dt: float, split_hz: float, band: tuple[float, float] = DEFAULT_BAND_HZ,
               pad: int = PAD) -> float:
    """Share of a record's spectral energy in ``band`` that lies above ``split_hz`` (beyond the paper).

    Hann window, mean removed, zero-padded power spectrum (as ``peak_frequency``), summed over the bins in
    [band low, split] and (split, band high]. A seized support raises the first mode above the split while
    the trucks' coupled response stays below it: the share keeps both, where the highest peak keeps one bin
    (docs/field_estimator.md, "Target 2 by the energy share").

    Parameters
    ----------
    x : ndarray, shape (m,)
        Record, uniformly sampled (e.g. D's first modal coordinate history, ``modal_histories``).
    dt : float
        Sampling step [s].
    split_hz : float
        Inside the band [Hz].
    band, pad
        As for ``peak_frequency``.

    Returns
    -------
    float
        In [0, 1]; NaN when the band holds no energy.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    nfft = 1 << int(np.ceil(np.log2(max(pad, 1) * n)))
    power = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n), nfft)) ** 2
    f = np.fft.rfftfreq(nfft, dt)
    inside = (f >= band[0]) & (f <= band[1])
    total = float(np.sum(power[inside]))
    return float(np.sum(power[inside & (f > split_hz)]) / total) if total > 0 else float("nan")


def _refined_peak(spec: np.ndarray, f: np.ndarray, band: tuple[float, float]) -> float:
    """The highest bin of a magnitude spectrum within a band, refined by a parabola through log magnitudes."""
    inside = np.flatnonzero((f >= band[0]) & (f <= band[1]))
    if inside.size < 3 or not np.any(spec[inside] > 0):
        return float("nan")
    k = int(inside[np.argmax(spec[inside])])
    if k in (inside[0], inside[-1]):  # at the band's edge: no parabola
        return float(f[k])
    a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
    den = a - 2 * b + c
    shift = 0.5 * (a - c) / den if den < 0 else 0.0
    return float(f[k] + shift * (f[1] - f[0]))


def modal_histories(d: np.ndarray, n_modes: int) -> np.ndarray:
    """Modal coordinate histories of D: right singular vectors times singular values (Step 4, Eq. 23).

    Parameters
    ----------
    d : ndarray, shape (n_fix, m)
        D of Eq. 22 [m].
    n_modes : int
        How many (the largest singular values first).

    Returns
    -------
    ndarray, shape (n_modes, m)
        [m].
    """
    _, s, vt = np.linalg.svd(np.asarray(d, dtype=float), full_matrices=False)
    k = min(n_modes, s.size)
    return s[:k, None] * vt[:k]


def modal_frequencies(d: np.ndarray, times: np.ndarray, n_modes: int = 1,
                      band: tuple[float, float] = DEFAULT_BAND_HZ) -> list[float]:
    """Peak frequency of each of the first ``n_modes`` modal coordinate histories of D, in the band.

    Parameters
    ----------
    d : ndarray, shape (n_fix, m)
        D of Eq. 22 [m].
    times : ndarray, shape (m,)
        The instants of D's columns [s], uniformly spaced.
    n_modes : int
        Histories to read (the first is the strongest: mode 1 for a bridge like the paper's).
    band : (float, float)
        Search band [Hz].

    Returns
    -------
    list of float, length n_modes
        [Hz] (NaN where the band holds nothing).
    """
    dt = _uniform_step(times)
    return [peak_frequency(h, dt, band) for h in modal_histories(d, n_modes)]


def check_band(band) -> tuple[float, float]:
    """A valid search band [Hz] from user input; InputError naming the problem otherwise."""
    try:
        lo, hi = (float(v) for v in band)
    except (TypeError, ValueError):
        raise InputError(f"frequency band: expected [low, high] in Hz, got {band!r}") from None
    if not (0 <= lo < hi and np.isfinite(hi)):
        raise InputError(f"frequency band: expected 0 <= low < high in Hz, got {band!r}")
    return lo, hi


def _first_history(d: np.ndarray, times: np.ndarray | None) -> tuple[np.ndarray, float] | None:
    """D's first modal coordinate history (``modal_histories``) and its step [s]; None when D's instants are
    unknown, too few or not uniformly spaced."""
    if times is None:
        return None
    try:
        dt = _uniform_step(times)
    except InputError:
        return None
    return modal_histories(d, 1)[0], dt


def _frequencies_of(first: tuple[np.ndarray, float] | None, band: tuple[float, float]) -> list[float]:
    if first is None:
        return []
    f = peak_frequency(first[0], first[1], band)
    return [f] if np.isfinite(f) else []


def _share_of(first: tuple[np.ndarray, float] | None, split_hz: float, band: tuple[float, float]) -> float | None:
    if first is None:
        return None
    share = band_share(first[0], first[1], split_hz, band)
    return share if math.isfinite(share) else None


def pass_frequencies(d: np.ndarray, times: np.ndarray | None,
                     band: tuple[float, float] = DEFAULT_BAND_HZ) -> list[float]:
    """The frequencies an Assessment reports: [f1], the spectral peak of D's first modal coordinate history.

    The first right singular vector times its singular value (``modal_histories``, Step 4), Hann-windowed,
    zero-padded, peak in the band refined by a parabola (``peak_frequency``). Measured against the summed
    periodograms of D's rows and an ESPRIT fit on the target-1 world, this separated a seized support best
    (``bench/frequency_statistic.py``, docs/field_estimator.md, "The frequency statistic").

    Parameters
    ----------
    d : ndarray, shape (n_fix, m)
        D of Eq. 22 [m].
    times : ndarray, shape (m,) or None
        The instants of D's columns [s]; None or not uniform: no frequency (an empty list).
    band : (float, float)
        Search band [Hz].

    Returns
    -------
    list of float
        [f1] in Hz, or [] when D's instants are unknown, too few or not uniformly spaced.
    """
    return _frequencies_of(_first_history(d, times), band)


def pass_band_share(d: np.ndarray, times: np.ndarray | None, split_hz: float = SHARE_SPLIT_HZ,
                    band: tuple[float, float] = DEFAULT_BAND_HZ) -> float | None:
    """The energy share an Assessment reports (``band_share``): of D's first modal coordinate history
    (``modal_histories``), the share of its power in ``band`` above ``split_hz`` (``band_share``).

    Parameters
    ----------
    d : ndarray, shape (n_fix, m)
        D of Eq. 22 [m].
    times : ndarray, shape (m,) or None
        The instants of D's columns [s]; None or not uniform: no share.
    split_hz, band
        As for ``band_share``.

    Returns
    -------
    float or None
        In [0, 1]; None when D's instants are unknown, too few or not uniform, or the band holds no energy.
    """
    return _share_of(_first_history(d, times), split_hz, band)


def pass_statistics(d: np.ndarray, times: np.ndarray | None) -> tuple[list[float], float | None]:
    """Both statistics an Assessment reports, ``pass_frequencies`` and ``pass_band_share`` (default split and
    band), from one SVD of D."""
    first = _first_history(d, times)
    return _frequencies_of(first, DEFAULT_BAND_HZ), _share_of(first, SHARE_SPLIT_HZ, DEFAULT_BAND_HZ)


def share_fits(frequencies_hz) -> str | None:
    """Why the energy share cannot judge this bridge, or None when it can.

    The share counts the first mode's energy above ``SHARE_SPLIT_HZ``; it separates a raised first mode only
    when the healthy one lies below the split. When at least half of the healthy f1 lie at or above it (a
    stiffer or shorter bridge than the paper's), a seized support raises the share little: on a bridge with
    1.5x the paper's EI (healthy f1 median 4.7 Hz) it detected 0-15 of 100 seized sets of 20 passes
    (docs/field_estimator.md, "The share on other bridges"). Such a baseline keeps no shares, and several
    passes are decided by f1.
    """
    median = float(np.median(np.asarray(frequencies_hz, dtype=float)))
    if median < SHARE_SPLIT_HZ:
        return None
    return (f"the healthy f1 (median {median:.2f} Hz) does not lie below the energy share's split "
            f"({SHARE_SPLIT_HZ:g} Hz), so the share cannot show a raised first mode on this bridge: several "
            f"passes are decided by f1")


@dataclass(frozen=True)
class FrequencyReference:
    """The healthy distribution of f1 a learned baseline stores (the statistic beyond the paper).

    Attributes
    ----------
    center_hz : float
        Median f1 of the shape half of the healthy passes [Hz] (printed and stored; the single-pass verdict,
        ``judge``, ranks against ``frequencies_hz`` and uses no centre).
    deviations_hz : ndarray, shape (N,)
        |f1 - center| of the other half [Hz]: the held-out healthy distribution of the statistic.
    threshold_hz : float
        Order-statistic threshold of the deviations at ``false_alarm`` [Hz]: the single-pass rule before
        ``judge`` ranked against every healthy f1 (kept in the file, which older readers require).
    false_alarm : float
        The requested single-pass false-alarm rate, in (0, 1).
    frequencies_hz : ndarray, shape (N_all,)
        Every valid healthy pass's f1 [Hz]: what a pass is judged against alone (``judge``), and several
        together when the passes carry no energy share (``decision.decide_frequency``).
    shares : ndarray of shape (N_all,), or None
        Every valid healthy pass's energy share above ``SHARE_SPLIT_HZ`` (``pass_band_share``), in the order of
        ``frequencies_hz``: what several passes are judged against (``decision.decide_share``). None: a
        baseline learned before the share was recorded, a healthy pass without one, or healthy f1 that do not lie
        below the split (``share_fits``).
    """

    center_hz: float
    deviations_hz: np.ndarray
    threshold_hz: float
    false_alarm: float
    frequencies_hz: np.ndarray
    shares: np.ndarray | None = None

    def to_dict(self) -> dict:
        """JSON form (plain floats; ``shares`` only when there are)."""
        out = {"center_hz": self.center_hz, "deviations_hz": [float(v) for v in self.deviations_hz],
               "threshold_hz": self.threshold_hz, "false_alarm": self.false_alarm,
               "frequencies_hz": [float(v) for v in self.frequencies_hz]}
        return out | ({} if self.shares is None else {"shares": [float(v) for v in self.shares]})

    @classmethod
    def from_dict(cls, doc, where: str) -> FrequencyReference:
        """From ``to_dict``'s form; InputError naming ``where`` and the key otherwise."""
        if not isinstance(doc, dict):
            raise InputError(f"{where}: frequency must be a mapping, got {type(doc).__name__}")
        out: dict[str, float] = {}
        arrays: dict[str, np.ndarray] = {}
        for key in ("center_hz", "threshold_hz", "false_alarm"):
            v = doc.get(key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise InputError(f"{where}: frequency.{key} must be a finite number >= 0, got {v!r}")
            out[key] = float(v)
        if not 0 < out["false_alarm"] < 1:
            raise InputError(f"{where}: frequency.false_alarm must lie in (0, 1), got {out['false_alarm']!r}")
        for key in ("deviations_hz", "frequencies_hz"):
            try:
                arr = np.asarray(doc.get(key), dtype=float)
            except (TypeError, ValueError):
                arr = np.empty((0, 0))
            if arr.ndim != 1 or len(arr) < 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise InputError(f"{where}: frequency.{key} must be a non-empty list of finite numbers >= 0")
            arrays[key] = arr
        shares = None
        if doc.get("shares") is not None:
            try:
                shares = np.asarray(doc["shares"], dtype=float)
            except (TypeError, ValueError):
                shares = np.empty((0, 0))
            if (shares.shape != arrays["frequencies_hz"].shape or not np.all(np.isfinite(shares))
                    or np.any((shares < 0) | (shares > 1))):
                raise InputError(f"{where}: frequency.shares must be a list of numbers in [0, 1], one per "
                                 f"frequencies_hz")
        return cls(out["center_hz"], arrays["deviations_hz"], out["threshold_hz"], out["false_alarm"],
                   arrays["frequencies_hz"], shares)


#: The confidence over baselines with which the single-pass frequency rule keeps its false-alarm rate on the
#: one baseline it is learned from (``single_pass_extremes``).
SINGLE_PASS_CONFIDENCE = 0.95


def conformal_p_value(f1_hz: float, healthy_hz) -> float:
    """Conformal p-value of a raised f1 against every healthy f1 (no centre, no spread).

    ``p = (1 + #{h >= f1}) / (N + 1)``. For a new pass exchangeable with the N healthy ones, P(p <= a) <= a
    for every a, averaged over the healthy sample (marginally); ``single_pass_extremes`` says at which level
    one baseline keeps its rate. One-sided: the damage the frequency sees raises f1 (a seized support,
    +56 % in the FE model); a lowered f1 is left to the multi-pass decision's ``lowered`` test.

    Parameters
    ----------
    f1_hz : float
        The new pass's f1 [Hz].
    healthy_hz : array_like, shape (N,)
        Every healthy pass's f1 [Hz], N >= 1.

    Returns
    -------
    float
        In (0, 1].
    """
    h = np.asarray(healthy_hz, dtype=float)
    return (1 + int(np.sum(h >= f1_hz))) / (h.size + 1)


def single_pass_extremes(n: int, false_alarm: float, confidence: float = SINGLE_PASS_CONFIDENCE) -> int:
    """How many of the N healthy f1 a new f1 must lie above to deviate: L, 0 when none will do.

    A pass deviates when its f1 lies above the L-th largest healthy f1, h_(N+1-L). Given the baseline, that
    flags a fresh healthy pass with probability 1 - F(h_(N+1-L)) (F the healthy f1's distribution,
    continuous), a sum of L of the N + 1 uniform spacings: Beta(L, N + 1 - L). It exceeds ``false_alarm``
    with probability P(Binomial(N, false_alarm) <= L - 1) over baselines, whatever F is. L is the largest
    number for which that is <= 1 - ``confidence``, so the rate holds on one baseline with that confidence,
    not only on average over baselines (which the conformal level L / (N + 1) <= false_alarm gives alone).

    Parameters
    ----------
    n : int
        Healthy passes with an f1.
    false_alarm : float
        The requested single-pass false-alarm rate, in (0, 1).
    confidence : float
        In (0, 1).

    Returns
    -------
    int
        L >= 0; 0 when N is below ``minimum_single_pass_healthy``.
    """
    from scipy import stats  # lazily: the CLI's start-up imports this module

    lo = 0
    while lo < n and stats.binom.cdf(lo, n, false_alarm) <= 1.0 - confidence:
        lo += 1
    return lo


def minimum_single_pass_healthy(false_alarm: float, confidence: float = SINGLE_PASS_CONFIDENCE) -> int:
    """The fewest healthy f1 for which ``single_pass_extremes`` is at least 1: (1 - false_alarm)^N <= 1 -
    confidence."""
    return math.ceil(math.log(1.0 - confidence) / math.log(1.0 - false_alarm) - 1e-12)


def judge(frequencies_hz, reference: FrequencyReference | None) -> dict:
    """A pass's frequency verdict against a healthy reference (the Assessment's ``frequency`` field).

    The f1 is ranked against every healthy f1 (``conformal_p_value``); it deviates when it lies above the
    L-th largest healthy f1 (``single_pass_extremes`` at the reference's false-alarm rate and
    ``SINGLE_PASS_CONFIDENCE``), that is when p <= L / (N + 1). With too few healthy f1 for any L the pass is
    ``undetermined`` by itself (several passes still decide, ``decision.decide_frequency``).

    Parameters
    ----------
    frequencies_hz : list of float
        The pass's [f1] [Hz] (``pass_frequencies``; may be empty).
    reference : FrequencyReference or None

    Returns
    -------
    dict
        ``used`` (bool); when used: ``f1_hz`` [Hz], ``p_value``, ``level`` (L / (N + 1)), ``healthy_passes``
        (N), ``extremes`` (L), ``deviates`` and, when L >= 1, ``upper_hz`` (the healthy f1 a pass must lie
        above [Hz]), else ``undetermined`` (the reason); when not used, ``reason``.
    """
    if reference is None:
        return {"used": False, "reason": "the baseline stores no healthy frequency distribution (not learned, or "
                                         "learned before frequencies were recorded): the MAC decides"}
    if not frequencies_hz:
        return {"used": False, "reason": "no frequency could be read from this pass's D: the MAC decides"}
    f1 = float(frequencies_hz[0])
    h = np.sort(np.asarray(reference.frequencies_hz, dtype=float))
    n, alpha = h.size, reference.false_alarm
    lo = single_pass_extremes(n, alpha)
    p = conformal_p_value(f1, h)
    out = {"used": True, "f1_hz": f1, "p_value": p, "level": lo / (n + 1), "healthy_passes": n,
           "extremes": lo, "deviates": bool(lo and p <= lo / (n + 1))}
    if lo:
        return out | {"upper_hz": float(h[n - lo])}
    need = minimum_single_pass_healthy(alpha)
    return out | {"undetermined": f"{n} healthy f1 are too few for a single-pass frequency threshold that keeps "
                                  f"{alpha:g} false alarms on this baseline with {SINGLE_PASS_CONFIDENCE:g} "
                                  f"confidence (it takes {need}): one pass is undetermined, several decide"}


def single_pass_rule(reference: FrequencyReference) -> str:
    """What ``judge`` does with one pass against ``reference`` (printed by ``baseline build``)."""
    h = np.sort(np.asarray(reference.frequencies_hz, dtype=float))
    n, alpha = h.size, reference.false_alarm
    lo = single_pass_extremes(n, alpha)
    if not lo:
        return (f"undetermined: {n} healthy f1 are too few to keep {alpha:g} false alarms on this baseline with "
                f"{SINGLE_PASS_CONFIDENCE:g} confidence (it takes {minimum_single_pass_healthy(alpha)}); several "
                f"passes decide")
    return (f"deviates above {h[n - lo]:.3f} Hz (fewer than {lo} of the {n} healthy f1 at or above its f1: at "
            f"most {alpha:g} false alarms on this baseline with {SINGLE_PASS_CONFIDENCE:g} confidence)")
