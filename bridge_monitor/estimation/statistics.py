"""Statistics of the averaged MAC over several passes, and a state with its confidence.

For n valid passes with mean MAC m and sample standard deviation s, the standard error is
se = s / sqrt(n) and t = (m - threshold) / se. The state is the side of the threshold the
mean lies on ('consistent' if m >= threshold, else 'deviates'); its confidence is the
one-sided t-test confidence T_{n-1}(|t|), i.e. 1 - p of the test of "the true mean lies on
the other side of the threshold". 'undetermined' is reported while that confidence is below
the requested level (default 0.95) or fewer than 2 valid passes exist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .assessment import DEFAULT_THRESHOLD


@dataclass(frozen=True)
class Summary:
    """Statistics of the valid passes' averaged MACs (dimensionless) against a fixed threshold (``summarise``)."""

    n: int  # valid passes
    n_invalid: int
    mean: float | None
    std: float | None  # sample standard deviation (ddof=1)
    ci_low: float | None  # two-sided t confidence interval of the mean at `level`
    ci_high: float | None
    level: float
    threshold: float
    state: str  # consistent | deviates | undetermined
    confidence: float | None  # one-sided t-test confidence of the side of the threshold

    def to_dict(self) -> dict:
        """Every field, by name (JSON-ready)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def mac_values(assessments) -> tuple[np.ndarray, int]:
    """The mean MACs of the valid Assessments (plain numbers are taken as they are), and the invalid count.

    Parameters
    ----------
    assessments : iterable of Assessment or float

    Returns
    -------
    (values, n_invalid) : ndarray of shape (n,) and int
    """
    values, n_invalid = [], 0
    for a in assessments:
        if isinstance(a, (int, float, np.floating)):
            values.append(float(a))
        elif a.valid:
            values.append(float(a.mac_mean))
        else:
            n_invalid += 1
    return np.asarray(values, dtype=float), n_invalid


def summarise(assessments, threshold: float = DEFAULT_THRESHOLD, level: float = 0.95) -> Summary:
    """Summarise Assessments (invalid ones are counted, not used) or plain mean-MAC values.

    Parameters
    ----------
    assessments : iterable of Assessment or float
    threshold : float
        On the averaged MAC, in [0, 1].
    level : float
        Confidence level of the interval and of the state, in (0, 1).

    Returns
    -------
    Summary
        Mean, sample std (ddof=1), two-sided t interval; state ``consistent`` / ``deviates`` when the
        one-sided t confidence of the threshold's side reaches ``level``, else ``undetermined``.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    x, n_invalid = mac_values(assessments)
    n = len(x)
    if n == 0:
        return Summary(0, n_invalid, None, None, None, None, level, threshold, "undetermined", None)
    mean = float(np.mean(x))
    side = "consistent" if mean >= threshold else "deviates"
    if n < 2:
        return Summary(n, n_invalid, mean, None, None, None, level, threshold, "undetermined", None)
    std = float(np.std(x, ddof=1))
    se = std / math.sqrt(n)
    if se == 0.0:
        conf = 1.0 if mean != threshold else 0.5
        return Summary(n, n_invalid, mean, std, mean, mean, level, threshold, side if conf >= level else
                       "undetermined", conf)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * se
    conf = float(stats.t.cdf(abs(mean - threshold) / se, n - 1))
    state = side if conf >= level else "undetermined"
    return Summary(n, n_invalid, mean, std, mean - half, mean + half, level, threshold, state, conf)
