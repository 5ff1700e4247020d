"""Multi-pass decision against a learned baseline: one-sided Mann-Whitney U test of the MACs.

Test. H0: the new passes' averaged MACs have the distribution of the baseline's healthy
(held-out) MACs; H1: they are stochastically smaller. The Mann-Whitney U test is used
because MACs are bounded by 1 and skewed: a rank test needs no distribution, and it gives the
same answer on MAC, 1 - MAC or logit(MAC). scipy's ``mannwhitneyu`` (exact for small samples
without ties, else the normal approximation with tie and continuity corrections).

Effect size: A = P(new MAC < healthy MAC) (probability of superiority, Vargha-Delaney),
estimated as 1 - U / (n m). 0.5 means no difference.

Power (Noether's approximation for the one-sided test with m healthy and n new passes):
    power = Phi((A - 1/2) sqrt(12 m n / (m + n + 1)) - z_{1-alpha}).

States (alpha = 0.05, power 0.8 by default):
- ``deviates``      p < alpha. Under H0 this happens with probability alpha (the decision's
                    false-alarm rate), whatever the MAC distribution.
- ``consistent``    p >= alpha and the test had power >= 0.8 against the minimal effect
                    A_min = 0.71 (a "large" effect: Cohen's d = 0.8 between normal groups).
- ``undetermined``  otherwise (too few passes to rule out the minimal effect), or no valid pass.

Passes driven outside the conditions the baseline was learned under (``conditions.judge``: state
``undetermined``) are not evidence: they are left out and counted (``n_outside``, ``reason``); when
none remain the decision is ``undetermined`` with that reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .conditions import evidence, excluded_reason
from .statistics import mac_values

ALPHA = 0.05
POWER = 0.8
#: Smallest effect A = P(new < healthy) the decision must not miss with probability >= POWER.
MINIMAL_EFFECT = 0.71
TEST_NAME = "Mann-Whitney U, one-sided (new MACs stochastically smaller than the healthy ones)"


@dataclass(frozen=True)
class Decision:
    """The multi-pass state of ``decide`` and the test behind it (fields as in the module docstring).

    MACs (``mean``) and the effect A are dimensionless; ``p_value`` is the one-sided test's; ``further_passes``
    is how many more passes give power ``power`` at the current effect (None: unreachable).
    """

    state: str  # consistent | deviates | undetermined
    p_value: float | None
    n: int  # valid new passes
    n_invalid: int
    reference_n: int  # healthy MACs in the baseline
    mean: float | None  # mean MAC of the valid new passes
    effect: float | None  # estimated A = P(new MAC < healthy MAC)
    minimal_effect: float
    power_at_minimal_effect: float | None
    further_passes: int | None  # more passes for power POWER at the current effect; None: unreachable
    alpha: float
    power: float
    test: str = TEST_NAME
    n_outside: int = 0  # valid passes left out: outside the baseline's conditions
    reason: str | None = None  # why passes were left out (None: none were)

    def to_dict(self) -> dict:
        """Every field, by name (JSON-ready)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def mwu_power(m: int, n: int, effect: float, alpha: float = ALPHA) -> float:
    """Noether's approximate power of the one-sided Mann-Whitney test.

    Parameters
    ----------
    m, n : int
        Healthy and new passes.
    effect : float
        A = P(new MAC < healthy MAC), in [0, 1].
    alpha : float
        Significance level.

    Returns
    -------
    float
        Power in [0, 1] (0 when m or n is 0).
    """
    if m < 1 or n < 1:
        return 0.0
    z = (effect - 0.5) * math.sqrt(12.0 * m * n / (m + n + 1.0)) - stats.norm.ppf(1.0 - alpha)
    return float(stats.norm.cdf(z))


def passes_needed(m: int, effect: float, alpha: float = ALPHA, power: float = POWER) -> int | None:
    """Fewest new passes n with mwu_power(m, n, effect) >= power.

    Parameters
    ----------
    m : int
        Healthy passes.
    effect : float
        A, in (0.5, 1] for a finite answer.
    alpha, power : float

    Returns
    -------
    int or None
        None if no n suffices (m too small, or effect <= 0.5).
    """
    if not effect > 0.5:
        return None
    c = stats.norm.ppf(1.0 - alpha) + stats.norm.ppf(power)
    r = c * c / (12.0 * (effect - 0.5) ** 2)  # need m n / (m + n + 1) >= r
    if m <= r:
        return None
    n = max(1, math.ceil(r * (m + 1) / (m - r)) - 1)
    while mwu_power(m, n, effect, alpha) < power:
        n += 1
    return n


def decide(assessments, healthy_macs, alpha: float = ALPHA, power: float = POWER,
           minimal_effect: float = MINIMAL_EFFECT) -> Decision:
    """The multi-pass state of Assessments (or mean-MAC values) against the healthy MAC distribution.

    Parameters
    ----------
    assessments : iterable of Assessment or float
        New passes (invalid ones are counted, not used).
    healthy_macs : array_like, shape (m,)
        The learned baseline's held-out MACs.
    alpha, power : float
        Significance level and wanted power, in (0, 1).
    minimal_effect : float
        A_min in (0.5, 1).

    Returns
    -------
    Decision
    """
    if not (0.0 < alpha < 1.0 and 0.0 < power < 1.0 and 0.5 < minimal_effect < 1.0):
        raise ValueError(f"need 0 < alpha, power < 1 and 0.5 < minimal_effect < 1, got {alpha}, {power}, "
                         f"{minimal_effect}")
    kept, left_out = evidence(assessments)
    x, n_invalid = mac_values(kept)
    ref = np.asarray(healthy_macs, dtype=float)
    n, m = len(x), len(ref)
    n_out, why = len(left_out), excluded_reason(left_out, n)
    if n == 0 or m == 0:
        return Decision("undetermined", None, n, n_invalid, m, None, None, minimal_effect, None, None, alpha, power,
                        n_outside=n_out, reason=why)
    res = stats.mannwhitneyu(x, ref, alternative="less")
    p = float(res.pvalue)
    effect = 1.0 - float(res.statistic) / (n * m)
    pw = mwu_power(m, n, minimal_effect, alpha)
    further: int | None
    if p < alpha:
        state, further = "deviates", 0
    else:
        state = "consistent" if pw >= power else "undetermined"
        need = passes_needed(m, effect, alpha, power)
        further = None if need is None else max(need - n, 0)
    return Decision(state, p, n, n_invalid, m, float(np.mean(x)), effect, minimal_effect, pw, further, alpha, power,
                    n_outside=n_out, reason=why)


def decide_against(assessments, baseline, alpha: float = ALPHA, power: float = POWER,
                   minimal_effect: float = MINIMAL_EFFECT) -> Decision:
    """``decide`` on the statistic that judged the passes: the frequency or the MAC (beyond the paper).

    When every valid pass carries a used frequency verdict (the ``frequency`` method against a baseline with
    a healthy f1 distribution), the same one-sided Mann-Whitney test runs on -|f1 - healthy median| against
    the baseline's held-out healthy -deviations (a larger deviation is worse, as a lower MAC is); ``mean``
    is then the mean of -deviation [Hz] and ``test`` says so. Otherwise ``decide`` on the MACs.

    Parameters
    ----------
    assessments : iterable of Assessment
    baseline : Baseline
        A learned baseline (``healthy_macs`` set).
    alpha, power, minimal_effect : float
        As for ``decide``.

    Returns
    -------
    Decision
    """
    import dataclasses

    items = list(assessments)
    valid = [a for a in items if not isinstance(a, (int, float, np.floating)) and a.valid]
    ref = getattr(baseline, "frequency", None)
    if ref is None or not valid or not all(a.frequency and a.frequency.get("used") for a in valid):
        return decide(items, baseline.healthy_macs, alpha, power, minimal_effect)
    ids = {id(a) for a in valid}
    as_scores = [dataclasses.replace(a, mac_mean=-a.frequency["deviation_hz"]) if id(a) in ids else a for a in items]
    d = decide(as_scores, -np.asarray(ref.deviations_hz, dtype=float), alpha, power, minimal_effect)
    return dataclasses.replace(d, test=FREQUENCY_TEST_NAME)


FREQUENCY_TEST_NAME = ("Mann-Whitney U, one-sided (new passes' |f1 - healthy median| stochastically larger than "
                       "the healthy ones)")
