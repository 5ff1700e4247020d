"""Sample size of a two-sided two-sample t-test (equal group sizes, pooled σ).

For a mean difference Δ and a common standard deviation σ (effect size d = Δ/σ), the power with
n passes per state is P(|T| > t_{1-α/2, 2n-2}) with T noncentral t, df = 2n - 2, noncentrality
d·sqrt(n/2). We return the smallest n whose power reaches the target. The normal approximation
n ≈ 2 (z_{1-α/2} + z_{power})² σ² / Δ² is the starting point of the search.
"""

from __future__ import annotations

import math

from scipy import stats

from bridge_monitor.studies.runner import StudyError

ALPHA = 0.05
POWER = 0.8


def t_test_power(n: int, effect: float, alpha: float = ALPHA) -> float:
    """Power of the two-sided two-sample t-test with n per group and effect size Δ/σ."""
    df = 2 * n - 2
    nc = effect * math.sqrt(n / 2.0)
    t_crit = stats.t.ppf(1.0 - alpha / 2.0, df)
    return float(stats.nct.sf(t_crit, df, nc) + stats.nct.cdf(-t_crit, df, nc))


def normal_approximation(delta: float, sigma: float, alpha: float = ALPHA, power: float = POWER) -> float:
    """n ≈ 2 (z_{1-α/2} + z_{power})² σ² / Δ² (not rounded)."""
    z = stats.norm.ppf(1.0 - alpha / 2.0) + stats.norm.ppf(power)
    return 2.0 * z**2 * sigma**2 / delta**2


def samples_per_group(delta: float, sigma: float, alpha: float = ALPHA, power: float = POWER) -> int:
    """Smallest n per state for which the t-test detects a mean difference ``delta`` with ``power``."""
    if not (delta > 0 and sigma > 0 and math.isfinite(delta) and math.isfinite(sigma)):
        raise StudyError(f"power analysis needs a positive difference and σ, got Δ={delta}, σ={sigma}")
    if not (0 < alpha < 1 and 0 < power < 1):
        raise StudyError(f"power analysis needs 0 < α, power < 1, got α={alpha}, power={power}")
    effect = delta / sigma
    n = max(2, int(normal_approximation(delta, sigma, alpha, power)) - 2)
    while t_test_power(n, effect, alpha) < power:  # the t-test needs slightly more than the normal bound
        n += 1
    return n


def implied_sigma(n: int, delta: float, alpha: float = ALPHA, power: float = POWER) -> float:
    """The σ for which the normal approximation gives n passes per state at difference Δ."""
    z = stats.norm.ppf(1.0 - alpha / 2.0) + stats.norm.ppf(power)
    return delta * math.sqrt(n / 2.0) / z
