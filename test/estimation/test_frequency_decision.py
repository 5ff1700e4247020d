"""The multi-pass frequency decision: Ansari-Bradley scores of the pooled f1, its level and its power."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from bridge_monitor.estimation import modal_frequency as mf
from bridge_monitor.estimation.assessment import Assessment
from bridge_monitor.estimation.baseline import learn_baseline
from bridge_monitor.estimation.decision import (
    FREQUENCY_ALPHA,
    FREQUENCY_TEST_NAME,
    decide,
    decide_against,
    decide_frequency,
    pooled_depths,
)


def healthy_f1(rng, n):
    """A bimodal healthy f1 [Hz] like the loaded bridge's (two speed-dependent truck-coupling clusters)."""
    upper = rng.random(n) < 0.3
    return np.where(upper, rng.normal(4.1, 0.15, n), rng.normal(3.1, 0.25, n))


def test_scores_are_the_distance_of_each_pooled_rank_from_the_middle():
    # pooled [10, 1, 2, 3] has ranks [4, 1, 2, 3] and middle (4 + 1) / 2 = 2.5
    new, healthy = pooled_depths([10.0], [1.0, 2.0, 3.0])
    assert new.tolist() == [1.5] and healthy.tolist() == [1.5, 0.5, 0.5]


@pytest.mark.parametrize("scale", [1.3, 1.8])
def test_the_dispersion_test_is_close_to_scipys_exact_ansari_bradley(scale):
    # the same linear rank statistic; ours is its normal approximation with the tie correction, at half the
    # level (the Bonferroni share of the dispersion test: p doubled) when it is the smallest weighted p
    rng = np.random.default_rng(5)
    h, x = rng.normal(0, 1, 40), rng.normal(0, scale, 20)
    exact = stats.ansari(x, h, alternative="greater").pvalue
    d = decide_frequency(x, h, alpha=0.05)
    assert d.reference.endswith("dispersion") and d.p_value == pytest.approx(2 * exact, rel=0.5, abs=0.02)


def test_identical_distributions_deviate_at_the_level_over_fresh_references():
    # H0 true, a fresh 40-pass reference per set: the rate is at most alpha (Bonferroni: a little below it;
    # binomial band at 99.9 %), and at the family level 5e-4 at most 2 of 400 (expected 0.2; P(more) < 2e-3)
    rng = np.random.default_rng(21)
    sets = [(healthy_f1(rng, 20), healthy_f1(rng, 40)) for _ in range(400)]
    at_5 = sum(decide_frequency(x, h, alpha=0.05).state == "deviates" for x, h in sets)
    assert at_5 <= int(stats.binom.isf(5e-4, 400, 0.05)), at_5
    assert sum(decide_frequency(x, h).state == "deviates" for x, h in sets) <= 2


@pytest.mark.parametrize("shift, test", [(2.0, "raised"), (-2.0, "lowered")])
def test_a_2_hz_shift_of_20_passes_always_deviates(shift, test):
    # a seized support raises f1 by 2.24 Hz in the FE model; a lowered f1 deviates as well. A pure shift moves
    # the pooled middle, so the dispersion scores alone would miss it: the location tests catch it
    rng = np.random.default_rng(8)
    sets = [(healthy_f1(rng, 20) + shift, healthy_f1(rng, 40)) for _ in range(100)]
    got = [decide_frequency(x, h) for x, h in sets]
    assert {d.state for d in got} == {"deviates"} and all(d.reference.endswith(test) for d in got)
    alone = [decide(*(-s for s in pooled_depths(x, h)), FREQUENCY_ALPHA / 2).state for x, h in sets]
    assert "deviates" not in alone  # the dispersion scores alone miss every one of them


def test_passes_scattered_to_both_sides_deviate_by_their_dispersion():
    # the seized support read through the trucks: some passes below the healthy clusters, most above
    rng = np.random.default_rng(9)
    x = np.concatenate([rng.normal(2.3, 0.1, 7), rng.normal(6.0, 0.5, 13)])
    d = decide_frequency(x, healthy_f1(rng, 40))
    assert d.state == "deviates" and d.reference.endswith("dispersion")


def test_twenty_passes_cannot_be_called_consistent_at_the_family_level():
    # at alpha 5e-4, 20 new against 40 healthy passes have power < 0.8 against A = 0.71: undetermined
    rng = np.random.default_rng(2)
    d = decide_frequency(healthy_f1(rng, 20), healthy_f1(rng, 40))
    assert d.state == "undetermined" and d.alpha == FREQUENCY_ALPHA and d.power_at_minimal_effect < 0.8
    big = decide_frequency(healthy_f1(rng, 200), healthy_f1(rng, 400))
    assert big.state == "consistent" and big.power_at_minimal_effect >= 0.8


def test_decide_against_judges_the_f1_against_every_healthy_f1():
    rng = np.random.default_rng(4)
    train = healthy_f1(rng, 40)
    base = learn_baseline([Assessment(valid=True, mac_mean=0.99, positions_m=[7.5, 15.0, 22.5], sequence=k,
                                      mode_shapes=[[1.0, 0.7, 0.0], [0.0, 1.0, 0.3]], frequencies_hz=[f])
                           for k, f in enumerate(train)], 30.0, method="frequency")
    ref = base.frequency

    def passes(fs):
        return [Assessment(valid=True, mac_mean=0.5, frequencies_hz=[f], frequency=mf.judge([f], ref), sequence=k)
                for k, f in enumerate(fs)]

    seized = passes(healthy_f1(rng, 20) + 2.2)
    outside = Assessment(valid=True, mac_mean=0.5, frequencies_hz=[9.0], frequency=mf.judge([9.0], ref),
                         conditions={"outside": True}, reason="speed outside the baseline's", sequence=99)
    d = decide_against([*seized, outside, Assessment(valid=False, reason="no pass")], base)
    assert d.test == FREQUENCY_TEST_NAME and d.state == "deviates" and d.alpha == FREQUENCY_ALPHA
    assert d.reference_n == 40 and d.n == 20 and d.n_invalid == 1 and d.n_outside == 1 and "left out" in d.reason
    assert d.mean == pytest.approx(np.mean([a.frequencies_hz[0] for a in seized]))
    assert decide_against(seized, base, frequency_alpha=0.05).alpha == 0.05
