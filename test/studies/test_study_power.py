"""Sample sizes of the two-sample t-test against published power tables."""

from __future__ import annotations

import pytest

from bridge_monitor.studies.power import implied_sigma, normal_approximation, samples_per_group, t_test_power
from bridge_monitor.studies.runner import StudyError


@pytest.mark.parametrize(("effect", "n"), [(0.5, 64), (0.8, 26), (1.0, 17), (0.2, 394)])
def test_matches_the_standard_table_at_alpha_005_power_08(effect, n):
    # Cohen (1988) / G*Power, two-sided two-sample t-test, alpha 0.05, power 0.8: n per group.
    assert samples_per_group(effect * 0.1, 0.1) == n


def test_the_answer_is_the_smallest_n_reaching_the_power():
    n = samples_per_group(0.03, 0.05)
    assert t_test_power(n, 0.6) >= 0.8 > t_test_power(n - 1, 0.6)


def test_normal_approximation_and_its_inverse():
    assert normal_approximation(0.05, 0.1) == pytest.approx(2 * (1.959964 + 0.841621) ** 2 * 4, rel=1e-5)
    assert normal_approximation(0.01, implied_sigma(287, 0.01)) == pytest.approx(287)


@pytest.mark.parametrize(("delta", "sigma"), [(0.0, 0.1), (0.1, 0.0), (-0.1, 0.1), (float("nan"), 0.1)])
def test_bad_input_is_refused(delta, sigma):
    with pytest.raises(StudyError):
        samples_per_group(delta, sigma)
