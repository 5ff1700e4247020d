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

Reference. When the baseline stores each healthy MAC's speed, the new passes are tested against the healthy
MACs of comparable speed (``comparable.decision_sides``): a slower and a faster side, each needing
``comparable.MIN_REFERENCE`` MACs (else ``undetermined`` with that reason), and ``deviates`` only when the
test against each side says so (intersection-union: p is the larger of the two). ``reference`` says which
MACs were used; a baseline without speeds is pooled, and ``reference`` says that too.

Frequency (beyond the paper). For passes the ``frequency`` method judged, ``decide_against`` calls
``decide_frequency``: the passes' f1 against every healthy f1 of the baseline, three Mann-Whitney tests
(dispersion by Ansari-Bradley scores of the pooled sample, a raised f1, a lowered f1), Bonferroni-combined,
at ``FREQUENCY_ALPHA`` = 5e-4 (5 % family-wise over 100 sets judged against one baseline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

from . import comparable
from .conditions import evidence, excluded_reason, measured_speed
from .modal_frequency import SHARE_SPLIT_HZ, share_fits
from .statistics import mac_values

ALPHA = 0.05
POWER = 0.8
#: Smallest effect A = P(new < healthy) the decision must not miss with probability >= POWER.
MINIMAL_EFFECT = 0.71
#: The frequency decision's level: 5 % family-wise over 100 sets of passes judged against one baseline
#: (Bonferroni, 0.05 / 100): an intact bridge is called ``deviates`` in none of 100 sets with probability >= 95 %.
FREQUENCY_ALPHA = 0.05 / 100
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
    reason: str | None = None  # why passes were left out, or why no reference could be used (None: neither)
    reference: str | None = None  # which healthy MACs the passes were tested against (comparable.py)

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
           minimal_effect: float = MINIMAL_EFFECT, healthy_speeds=None, speeds=None) -> Decision:
    """The multi-pass state of Assessments (or mean-MAC values) against the healthy MAC distribution.

    With ``healthy_speeds`` the new passes are tested against the healthy MACs of comparable speed only
    (``comparable.decision_sides``: a slower and a faster side, ``deviates`` only when both say so; the
    larger p-value is reported). Without it every healthy MAC is the reference (pooled), and the Decision's
    ``reference`` says so.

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
    healthy_speeds : array_like, shape (m,), optional
        The measured speed [m/s] of each healthy MAC (``Baseline.healthy_speeds``); None: pooled.
    speeds : array_like, shape (n,), optional
        The valid new passes' speeds [m/s], in order; default: each Assessment's measured speed
        (``conditions["pass"]["speed_mps"]``, set by ``conditions.judge``).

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
    if speeds is None:
        speeds = [measured_speed(a) for a in kept if isinstance(a, (int, float, np.floating)) or a.valid]
    sides, note, problem = _references(m, healthy_speeds, speeds)
    if problem:
        return Decision("undetermined", None, n, n_invalid, m, float(np.mean(x)), None, minimal_effect, None, None,
                        alpha, power, n_outside=n_out, reason="; ".join(r for r in (why, problem) if r),
                        reference=note)
    tests = [_test(x, ref[index], alpha, power, minimal_effect) for index in sides]
    chosen = max(range(len(tests)), key=lambda i: tests[i][0])  # the least favourable side: the larger p
    p, effect = tests[chosen][0], tests[chosen][1]
    pw = min(t[2] for t in tests)  # the sides share the new passes: the IUT's power is near the smaller one
    further: int | None
    if p < alpha:
        state, further = "deviates", 0
    else:
        state = "consistent" if pw >= power else "undetermined"
        needs = [t[3] for t in tests]
        further = None if any(v is None for v in needs) else max(max(v - n, 0) for v in needs if v is not None)
    return Decision(state, p, n, n_invalid, len(sides[chosen]), float(np.mean(x)), effect, minimal_effect, pw, further,
                    alpha, power, n_outside=n_out, reason=why, reference=note)


def _references(m: int, healthy_speeds, speeds) -> tuple[list[np.ndarray], str, str | None]:
    """(index arrays of the healthy MACs to test against, what they are, why none can be used or None)."""
    everything = [np.arange(m)]
    if healthy_speeds is None:
        return everything, f"pooled: all {m} healthy MACs (the baseline records no speed per healthy MAC)", None
    hs = np.asarray(healthy_speeds, dtype=float)
    span = f"{hs.min():.2f}-{hs.max():.2f} m/s"
    if any(v is None for v in speeds):
        if comparable.one_speed(hs):
            return everything, f"all {m} healthy MACs, at one speed ({span}): the passes' speeds are not needed", None
        return everything, "", (f"the passes' speeds are not known and the baseline's healthy MACs span {span}: "
                                "no comparable reference")
    sides = comparable.decision_sides(hs, np.asarray(speeds, dtype=float))
    note = "; ".join(r.describe(m) for r in sides)
    for r in sides:  # a side of every healthy MAC is the pooled reference, with no minimum as before
        if len(r.index) < min(comparable.MIN_REFERENCE, m):
            lo, hi = float(np.min(speeds)), float(np.max(speeds))
            return everything, note, (f"only {len(r.index)} healthy MACs at {r.low:.2f}-{r.high:.2f} m/s ({r.label}) "
                                      f"for passes at {lo:.2f}-{hi:.2f} m/s; the decision needs "
                                      f"{comparable.MIN_REFERENCE}")
    return [r.index for r in sides], note, None


def _test(x: np.ndarray, ref: np.ndarray, alpha: float, power: float, minimal_effect: float):
    """(p, effect A, power at the minimal effect, passes needed or None) of the one-sided test of x against ref."""
    n, m = len(x), len(ref)
    res = stats.mannwhitneyu(x, ref, alternative="less")
    effect = 1.0 - float(res.statistic) / (n * m)
    return float(res.pvalue), effect, mwu_power(m, n, minimal_effect, alpha), passes_needed(m, effect, alpha, power)


def frequency_f1(item, reference) -> float | None:
    """f1 [Hz] of a pass judged by its frequency, else None (the MAC judges it).

    An Assessment carries its verdict (``frequency["used"]``: the ``frequency`` method against a baseline with a
    healthy f1 distribution, ``modal_frequency.judge``). A record carries only f1: it is judged by its frequency
    when it is of the ``frequency`` method, has an f1 and ``reference`` is given.

    Parameters
    ----------
    item : Assessment or AssessmentRecord
    reference : FrequencyReference or None
        The baseline's healthy f1 distribution.
    """
    verdict = getattr(item, "frequency", None)
    if isinstance(verdict, dict):
        return float(verdict["f1_hz"]) if verdict.get("used") else None
    f1 = getattr(item, "f1_hz", None)
    if reference is None or f1 is None or getattr(item, "method", None) != "frequency":
        return None
    return float(f1)


def pooled_depths(new, healthy) -> tuple[np.ndarray, np.ndarray]:
    """How far out each value lies in the pooled sample: |rank - (N + n + 1) / 2| (mid-ranks for ties).

    The scores of the Ansari-Bradley test of dispersion: a value in either tail of the pooled sample scores
    high, one near its median low. They need no centre estimated from the healthy passes alone, so a
    bimodal healthy distribution (whose median jumps between its modes from one sample to the next) costs
    nothing, and every healthy value is used.

    Parameters
    ----------
    new : array_like, shape (n,)
        The new passes' values (f1 [Hz]).
    healthy : array_like, shape (N,)
        The healthy reference's values, same unit.

    Returns
    -------
    (new_scores, healthy_scores) : ndarray of shape (n,) and (N,)
        Dimensionless ranks' distances from the pooled middle.
    """
    x, h = np.asarray(new, dtype=float).ravel(), np.asarray(healthy, dtype=float).ravel()
    ranks = stats.rankdata(np.concatenate([x, h]))
    depth = np.abs(ranks - (ranks.size + 1) / 2.0)
    return depth[:x.size], depth[x.size:]


#: The frequency decision's three tests and the share of its level each gets (Bonferroni: the shares add to 1).
FREQUENCY_TESTS = (("dispersion", 0.5), ("raised", 0.25), ("lowered", 0.25))


def decide_frequency(f1_hz, healthy_f1_hz, alpha: float = FREQUENCY_ALPHA, power: float = POWER,
                     minimal_effect: float = MINIMAL_EFFECT) -> Decision:
    """The multi-pass state of new passes' f1 against a baseline's healthy f1 (beyond the paper).

    H0: the new f1 and the healthy f1 are exchangeable. Three one-sided Mann-Whitney tests, Bonferroni-combined
    (``FREQUENCY_TESTS``: p = min(2 p_dispersion, 4 p_raised, 4 p_lowered), ``deviates`` when p < ``alpha``):
    - dispersion: the new passes lie farther out in the pooled sample, above or below (Ansari-Bradley scores,
      ``pooled_depths``): a seized support read through the trucks scatters f1 to both sides of the healthy
      clusters;
    - raised / lowered: the new f1 are stochastically larger / smaller (a pure shift, which moves the pooled
      middle and hides from the dispersion scores).
    The healthy sample is every valid training pass's f1, so its own sampling error is carried by the tests:
    the false alarm is at most ``alpha`` over baselines and new sets together. ``alpha`` defaults to
    ``FREQUENCY_ALPHA``, a family-wise rate for 100 sets judged against one baseline. The effect A and the
    passes needed are those of the test with the smallest weighted p (``reference`` names it; the passes
    needed are the dispersion test's unless it says ``deviates``); ``consistent`` needs every test's power at
    its share of alpha against ``minimal_effect`` to reach ``power``. ``mean`` is the new passes' mean f1 [Hz].

    Parameters
    ----------
    f1_hz : array_like, shape (n,)
        The new passes' f1 [Hz].
    healthy_f1_hz : array_like, shape (N,)
        The baseline's healthy f1 [Hz] (``FrequencyReference.frequencies_hz``).
    alpha, power, minimal_effect : float
        As for ``decide``.

    Returns
    -------
    Decision
        ``p_value`` is the combined p.
    """
    x, h = np.asarray(f1_hz, dtype=float).ravel(), np.asarray(healthy_f1_hz, dtype=float).ravel()
    new, healthy = pooled_depths(x, h)
    scores = {"dispersion": (-new, -healthy), "raised": (-x, -h), "lowered": (x, h)}  # decide: lower is worse
    share = dict(FREQUENCY_TESTS)
    each = {name: decide(*scores[name], alpha * share[name], power, minimal_effect) for name in share}
    note = f"all {h.size} healthy f1 of the baseline, ranked with the new passes'"
    if any(d.p_value is None for d in each.values()):
        return replace(each["dispersion"], alpha=alpha, mean=None, test=FREQUENCY_TEST_NAME, reference=note)
    weighted = {name: min(1.0, d.p_value / share[name]) for name, d in each.items()}  # type: ignore[operator]
    best = min(weighted, key=lambda k: weighted[k])
    p, pw = weighted[best], min(d.power_at_minimal_effect or 0.0 for d in each.values())
    state = "deviates" if p < alpha else "consistent" if pw >= power else "undetermined"
    return replace(each[best], state=state, p_value=p, mean=float(np.mean(x)), power_at_minimal_effect=pw,
                   further_passes=0 if state == "deviates" else each["dispersion"].further_passes, alpha=alpha,
                   test=FREQUENCY_TEST_NAME, reference=f"{note}; smallest weighted p: {best}")


def decide_against(assessments, baseline, alpha: float = ALPHA, power: float = POWER,
                   minimal_effect: float = MINIMAL_EFFECT, frequency_alpha: float = FREQUENCY_ALPHA) -> Decision:
    """``decide`` on the statistic that judged the passes: the frequency or the MAC (beyond the paper).

    When every valid pass is judged by its frequency (``frequency_f1``: an Assessment with a used frequency
    verdict, or a record of the ``frequency`` method with an f1, against a baseline with a healthy f1
    distribution), ``decide_frequency`` judges the f1 of the passes that count as evidence against every healthy
    f1 of the baseline at ``frequency_alpha``; passes outside the baseline's conditions are left out and counted
    as for the MACs. Otherwise ``decide`` on the MACs at ``alpha`` (by speed when the baseline stores each
    healthy MAC's speed; each pass's speed is ``conditions.measured_speed``). The live alarm and the alarm
    recomputed from stored records both decide here (``history.alarm.evaluate``).

    Parameters
    ----------
    assessments : iterable of Assessment or AssessmentRecord
    baseline : Baseline or history.alarm.Reference
        A learned baseline: ``healthy_macs``, ``healthy_speeds`` (or None) and ``frequency`` (or None).
    alpha, power, minimal_effect : float
        As for ``decide``.
    frequency_alpha : float
        The frequency decision's level (``FREQUENCY_ALPHA``: 5 % family-wise over 100 sets).

    Returns
    -------
    Decision
    """
    def judged(a) -> bool:  # a valid pass (plain numbers are MACs)
        return not isinstance(a, (int, float, np.floating)) and a.valid

    items = list(assessments)
    ref = baseline.frequency
    valid = [a for a in items if judged(a)]
    plain = any(isinstance(a, (int, float, np.floating)) for a in items)  # MACs given as numbers: the MACs decide
    f1 = {id(a): v for a in valid if (v := frequency_f1(a, ref)) is not None}
    if ref is None or not valid or plain or len(f1) < len(valid):
        return decide(items, baseline.healthy_macs, alpha, power, minimal_effect,
                      healthy_speeds=baseline.healthy_speeds)
    kept, left_out = evidence(items)
    used = [f1[id(a)] for a in kept if judged(a)]
    shares = [getattr(a, "band_share", None) for a in kept if judged(a)]
    if (ref.shares is not None and used and all(v is not None for v in shares)
            and share_fits(ref.frequencies_hz) is None):  # a baseline stored before share_fits was checked
        d = decide_share(shares, ref.shares, frequency_alpha, power, minimal_effect)
    else:
        d = decide_frequency(used, ref.frequencies_hz, frequency_alpha, power, minimal_effect)
    n_invalid = sum(1 for a in kept if not a.valid)
    return replace(d, n_invalid=n_invalid, n_outside=len(left_out), reason=excluded_reason(left_out, len(used)))


def decide_share(shares, healthy_shares, alpha: float = FREQUENCY_ALPHA, power: float = POWER,
                 minimal_effect: float = MINIMAL_EFFECT) -> Decision:
    """The multi-pass state of new passes' energy shares against a baseline's healthy shares (beyond the paper).

    H0: the new and the healthy shares (``Assessment.band_share``: the first modal history's energy above
    ``modal_frequency.SHARE_SPLIT_HZ``) are exchangeable. One one-sided Mann-Whitney test that the new shares
    are raised (``decide`` on the negated shares: lower is worse), ``deviates`` when p < ``alpha``. A seized
    support raises the first mode above the split; a pass whose highest peak stays below it (the trucks' coupled
    response) still carries the raised mode's energy, so the share has no lower side to test, where f1 has
    (``decide_frequency``). Measured on the target-2 world (σ = 10 cm): 86-96 of 100 seized sets of 20 passes
    against four 60-pass references, 0 of 1200 intact sets (docs/field_estimator.md, "Target 2 by the energy
    share"). ``mean`` is the new passes' mean share; ``test`` is ``SHARE_TEST_NAME``.
    """
    x, h = np.asarray(shares, dtype=float).ravel(), np.asarray(healthy_shares, dtype=float).ravel()
    d = decide(-x, -h, alpha, power, minimal_effect)
    return replace(d, mean=float(np.mean(x)) if x.size else None, alpha=alpha, test=SHARE_TEST_NAME,
                   reference=f"all {h.size} healthy energy shares above {SHARE_SPLIT_HZ:g} Hz of the baseline, "
                             "ranked with the new passes' (a raised share)")


SHARE_TEST_NAME = (f"energy share above {SHARE_SPLIT_HZ:g} Hz against the healthy shares: a one-sided "
                   "Mann-Whitney test of a raised share")
FREQUENCY_TEST_NAME = ("f1 against the healthy f1: one-sided Mann-Whitney tests of dispersion (Ansari-Bradley "
                       "scores), of a raised and of a lowered f1, Bonferroni-combined")
