"""Judging new passes against healthy MACs of comparable speed (estimation/comparable.py): the single-pass
threshold, the multi-pass decision, the alarm, and baseline files with and without each MAC's speed.

The baselines here are constructed: healthy MACs 1 - c(v) q at evenly spaced quantiles q, with a deficit
scale c(v) chosen per speed, so which set of passes is lower than which is known by construction."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy import stats
from support.records import make_record

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import Assessment, decide, load_baseline
from bridge_monitor.estimation.baseline import Baseline, order_statistic_threshold, save_learned_baseline
from bridge_monitor.estimation.comparable import MIN_REFERENCE, decision_sides, speed_bands
from bridge_monitor.estimation.conditions import Conditions, judge
from bridge_monitor.history.alarm import Reference, alarm_series

POS = (7.5, 15.0, 22.5)


def _deficits(scale: float, n: int) -> np.ndarray:
    """1 - MAC at the n evenly spaced quantiles (k + 1/2) / n of a uniform deficit on [0, scale]."""
    return scale * (np.arange(n) + 0.5) / n


def _baseline(groups) -> Baseline:
    """A learned baseline whose healthy MACs are ``groups``: [(speed m/s, deficit scale, count), ...]."""
    macs = np.concatenate([1.0 - _deficits(c, n) for _, c, n in groups])
    speeds = [v for v, _, n in groups for _ in range(n)]
    threshold, _ = order_statistic_threshold(macs, 0.05)
    shapes = np.sin(np.outer(POS, [1, 2, 3]) * math.pi / 30.0)
    return Baseline(np.array(POS), shapes, "learned", macs, threshold, 0.05, 30.0, "paper", "b1",
                    healthy_conditions=tuple(Conditions(v) for v in speeds))


def _passes(speed: float, scale: float, n: int) -> list[Assessment]:
    """n passes at ``speed`` whose MACs are 1 - _deficits(scale, n), judged as conditions.judge does."""
    return [Assessment(valid=True, mac_mean=float(m), mac=[float(m)] * 3, positions_m=list(POS), sequence=k,
                       conditions={"pass": Conditions(speed).to_dict(), "checked": ["speed"], "not_checked": {},
                                   "outside": []})
            for k, m in enumerate(1.0 - _deficits(scale, n))]


#: Healthy MACs at 9, 10 and 11 m/s: the two slower speeds give deficits up to 1e-4, 11 m/s up to 6e-4.
SPEED_DEPENDENT = [(9.0, 1e-4, 20), (10.0, 1e-4, 20), (11.0, 6e-4, 20)]


def test_pooled_says_deviates_where_the_speed_aware_decision_does_not():
    base = _baseline(SPEED_DEPENDENT)
    new = _passes(10.5, 4e-4, 30)  # deficits up to 4e-4: between the 10 and the 11 m/s passes
    pooled = decide(new, base.healthy_macs)
    assert pooled.state == "deviates" and pooled.reference.startswith("pooled")
    aware = decide(new, base.healthy_macs, healthy_speeds=base.healthy_speeds)
    # the faster side (11 m/s, deficits up to 6e-4) is not higher than the new passes: p is its test's
    sides = decision_sides(base.healthy_speeds, [10.5])
    assert [len(r.index) for r in sides] == [20, 20] and aware.state != "deviates"
    faster = base.healthy_macs[sides[1].index]
    x = [a.mac_mean for a in new]
    assert aware.p_value == pytest.approx(stats.mannwhitneyu(x, faster, alternative="less").pvalue)
    assert "slower side: 20 of 60" in aware.reference and "faster side: 20 of 60" in aware.reference


def test_a_real_shift_is_still_detected():
    base = _baseline(SPEED_DEPENDENT)
    seized = _passes(10.5, 5e-3, 30)  # deficits up to 5e-3: below every healthy MAC of either side
    d = decide(seized, base.healthy_macs, healthy_speeds=base.healthy_speeds)
    assert d.state == "deviates" and d.p_value < 1e-6


def test_false_alarm_rate_holds_between_two_training_speeds():
    # H0 of the speed-aware test: at 10.5 m/s the healthy MAC lies between the 10 and 11 m/s ones. Random
    # sets drawn so: the rate of 'deviates' must stay at or below alpha; the pooled test's does not.
    rng = np.random.default_rng(5)
    speeds = np.repeat([9.0, 10.0, 11.0], 20)
    hits = {"pooled": 0, "aware": 0}
    trials = 300
    for _ in range(trials):
        healthy = 1.0 - np.concatenate([rng.uniform(0, 1e-4, 40), rng.uniform(0, 6e-4, 20)])
        new = [float(v) for v in 1.0 - rng.uniform(0, 4e-4, 30)]
        hits["pooled"] += decide(new, healthy).state == "deviates"
        aware = decide(new, healthy, healthy_speeds=speeds, speeds=[10.5] * 30)
        hits["aware"] += aware.state == "deviates"
    assert hits["aware"] <= stats.binom.isf(0.001, trials, 0.05), hits
    assert hits["pooled"] > trials / 2, hits


def test_too_few_comparable_healthy_macs_is_undetermined_with_the_reason():
    base = _baseline([(8.5, 1e-4, 20), (10.0, 1e-4, 3), (11.5, 1e-4, 20)])
    d = decide(_passes(10.0, 1e-4, 30), base.healthy_macs, healthy_speeds=base.healthy_speeds)
    assert d.state == "undetermined" and d.p_value is None
    assert "only 3 healthy MACs at 9.00-11.00 m/s (both sides)" in d.reason and str(MIN_REFERENCE) in d.reason
    # one pass at 10 m/s: 3 healthy MACs within 10 % (9-11 m/s), a 5 % threshold needs 19: undetermined
    a = judge(dataclasses.replace(_passes(10.0, 0.0, 1)[0], threshold=base.threshold), base, Conditions(10.0))
    assert a.state == "undetermined" and "only 3 healthy MACs within 10% of 10.00 m/s" in a.reason
    assert "needs 19" in a.reason


def test_a_pass_judged_by_its_frequency_needs_no_comparable_healthy_macs():
    base = _baseline([(8.5, 1e-4, 20), (10.0, 1e-4, 3), (11.5, 1e-4, 20)])  # 3 near 10 m/s: too few for a MAC
    a = dataclasses.replace(_passes(10.0, 0.0, 1)[0], threshold=base.threshold,
                            frequency={"used": True, "f1_hz": 3.9, "center_hz": 4.0, "deviation_hz": 0.1,
                                       "threshold_hz": 0.5, "deviates": False})
    got = judge(a, base, Conditions(10.0))
    assert got.state == "consistent" and "reference" not in got.conditions and got.threshold == base.threshold


def test_single_pass_threshold_is_the_order_statistic_of_the_healthy_macs_near_its_speed():
    base = _baseline(SPEED_DEPENDENT)
    a = dataclasses.replace(_passes(10.5, 0.0, 1)[0], threshold=base.threshold)
    got = judge(a, base, Conditions(10.5))
    near = base.healthy_macs[20:]  # 9.45-11.55 m/s: the 10 and 11 m/s MACs
    k = math.floor(0.05 * (len(near) + 1))
    assert got.threshold == np.sort(near)[k - 1] and got.conditions["reference"]["healthy_macs"] == 40
    # a threshold the user gave (not the baseline's) is kept
    assert judge(dataclasses.replace(a, threshold=0.9), base, Conditions(10.5)).threshold == 0.9


def test_one_speed_baseline_judges_as_the_pooled_one():
    rng = np.random.default_rng(2)
    macs = 1.0 - rng.uniform(0, 1e-3, 30)
    speeds = 10.03 + 0.01 * rng.uniform(size=30)  # what one convoy speed measures
    base = dataclasses.replace(_baseline([(10.0, 1e-3, 30)]), healthy_macs=macs,
                               healthy_conditions=tuple(Conditions(float(v)) for v in speeds))
    new = _passes(10.03, 1.5e-3, 12)
    pooled = decide(new, macs)
    aware = decide(new, macs, healthy_speeds=base.healthy_speeds)
    assert (aware.state, aware.p_value, aware.reference_n) == (pooled.state, pooled.p_value, 30)
    assert base.threshold_at(10.03)[0] == order_statistic_threshold(macs, 0.05)[0]
    # records carry no speed: one speed needs none; several speeds make the decision undetermined
    assert decide([a.mac_mean for a in new], macs, healthy_speeds=speeds).p_value == pooled.p_value
    multi = _baseline(SPEED_DEPENDENT)
    d = decide([0.9999] * 5, multi.healthy_macs, healthy_speeds=multi.healthy_speeds)
    assert d.state == "undetermined" and "speeds are not known" in d.reason


def test_the_alarm_judges_by_the_speed_each_record_carries():
    base = _baseline(SPEED_DEPENDENT)
    pooled = {"b1": list(base.healthy_macs)}
    aware = {"b1": Reference(tuple(base.healthy_macs), tuple(base.healthy_speeds))}
    records = [dataclasses.replace(make_record(seq=k, mac=a.mac_mean), baseline_id="b1")
               for k, a in enumerate(_passes(10.5, 4e-4, 10))]
    assert all(r.speed_mps is None for r in records)  # as stored before records carried their speed
    states = {name: alarm_series([dataclasses.replace(r, speed_mps=speed) for r in records], refs)
              for name, refs, speed in (("pooled", pooled, 10.5), ("aware", aware, 10.5), ("blind", aware, None))}
    assert states["pooled"][0][-1] == "deviates" and states["aware"][0][-1] != "deviates"
    assert states["blind"][0][-1] == "undetermined" and "speeds are not known" in states["blind"][1][0].detail["reason"]


def test_healthy_conditions_round_trip_and_an_older_file_loads_pooled(tmp_path):
    base = _baseline(SPEED_DEPENDENT)
    save_learned_baseline(base, tmp_path / "b.json")
    back = load_baseline(tmp_path / "b.json")
    assert np.array_equal(back.healthy_speeds, base.healthy_speeds)
    doc = json.loads((tmp_path / "b.json").read_text())
    del doc["healthy_conditions"]  # as written before the key existed
    (tmp_path / "old.json").write_text(json.dumps(doc))
    old = load_baseline(tmp_path / "old.json")
    assert old.healthy_conditions is None and old.healthy_speeds is None
    d = decide(_passes(10.5, 4e-4, 30), old.healthy_macs, healthy_speeds=old.healthy_speeds)
    assert d.state == "deviates" and "the baseline records no speed per healthy MAC" in d.reference


@pytest.mark.parametrize("bad, key", [([{"speed_mps": "fast"}] * 60, "healthy_conditions[0].speed_mps"),
                                      ([{"speed_mps": 10.0}] * 3, "healthy_conditions must be a list of 60"),
                                      ([{"speed": 10.0}] * 60, "healthy_conditions[0] must be a mapping")])
def test_a_bad_healthy_conditions_entry_is_one_line_naming_it(tmp_path, bad, key):
    save_learned_baseline(_baseline(SPEED_DEPENDENT), tmp_path / "b.json")
    doc = json.loads((tmp_path / "b.json").read_text()) | {"healthy_conditions": bad}
    (tmp_path / "b.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="^baseline .*" + key.replace("[", r"\[").replace("]", r"\]")):
        load_baseline(tmp_path / "b.json")


def test_speed_bands_group_the_training_speeds():
    bands = speed_bands([11.01, 9.02, 10.03, 9.03, 11.0, 10.04])
    assert [sorted(b.tolist()) for b in bands] == [[1, 3], [2, 5], [0, 4]]


def test_learn_baseline_keeps_each_held_out_pass_conditions_in_order():
    from bridge_monitor.estimation import learn_baseline
    from bridge_monitor.estimation.baseline import sine_baseline

    rng = np.random.default_rng(1)
    sines = sine_baseline(POS, 30.0).shapes
    passes = [Assessment(valid=True, mac_mean=0.99, mac=[0.99] * 3, positions_m=list(POS), sequence=k,
                         mode_shapes=[list((sines + 0.01 * rng.standard_normal(sines.shape))[:, j]) for j in range(3)])
              for k in range(41)]
    passes[5] = Assessment.invalid("vehicle 2: gap", sequence=5)  # skipped: the valid ones are split in turn
    speeds = [9.0 + 0.05 * k for k in range(41)]
    base = learn_baseline(passes, 30.0, 0.05, conditions=[Conditions(v, 20.0) for v in speeds])
    valid_speeds = [v for k, v in enumerate(speeds) if k != 5]
    assert list(base.healthy_speeds) == valid_speeds[1::2]  # the odd (held-out) half, in order
    assert all(c.temperature == 20.0 and c.truck_mass is None for c in base.healthy_conditions)
