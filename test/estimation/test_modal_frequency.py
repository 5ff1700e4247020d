"""The first natural frequency read from D (``modal_frequency``), its healthy reference, the ``frequency`` method."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import EstimatorConfig, learn_baseline, load_baseline, methods
from bridge_monitor.estimation import modal_frequency as mf
from bridge_monitor.estimation.assessment import Assessment
from bridge_monitor.estimation.baseline import learn_frequency_reference, save_learned_baseline
from bridge_monitor.estimation.decision import FREQUENCY_ALPHA, FREQUENCY_TEST_NAME, SHARE_TEST_NAME, decide_against

#: A convoy crossing: 2.7 s at 250 Hz (the robust method's thinned Step 3).
DT, T = 0.004, 2.7


def _record(f, phase=0.3, quasi=0.3, noise=0.0, seed=0):
    """A 2 % damped sinusoid at f [Hz] plus a quasi-static half-sine over the crossing and white noise."""
    t = np.arange(0, T, DT)
    x = np.sin(2 * np.pi * f * t + phase) * np.exp(-0.02 * 2 * np.pi * f * t) + quasi * np.sin(np.pi * t / T)
    return t, x + noise * np.random.default_rng(seed).normal(size=t.size)


@pytest.mark.parametrize("f", [3.0, 3.98, 6.22, 9.5])
def test_a_known_sinusoid_is_found_to_a_small_fraction_of_a_bin(f):
    # the Fourier bin is 1 / T = 0.37 Hz; Hann + zero padding + a parabola on the log magnitude locate one
    # dominant peak to a few hundredths of a bin (the tolerance: a tenth of a bin, 0.037 Hz)
    t, x = _record(f)
    assert mf.peak_frequency(x, DT) == pytest.approx(f, abs=0.1 / T)
    d = np.vstack([x, -2 * x, 0.5 * x])  # the same mode at three fixed points
    assert mf.summed_peak_frequency(d, DT) == pytest.approx(f, abs=0.1 / T)
    assert mf.pass_frequencies(d, t) == [pytest.approx(f, abs=0.1 / T)]


def test_broadband_noise_moves_the_peak_little():
    # white noise at 30 % of the sinusoid's amplitude per sample: spread over 125 Hz, little of it near the peak
    hits = [mf.peak_frequency(_record(4.0, noise=0.3, seed=s)[1], DT) for s in range(20)]
    assert np.max(np.abs(np.array(hits) - 4.0)) < 0.1


def test_the_band_excludes_what_lies_outside_it():
    t, x = _record(4.0)
    x = x + 3 * np.sin(2 * np.pi * 15.0 * t)  # a stronger mode 2 above the band
    assert mf.peak_frequency(x, DT) == pytest.approx(4.0, abs=0.05)
    assert mf.peak_frequency(x, DT, band=(10.0, 20.0)) == pytest.approx(15.0, abs=0.05)
    assert np.isnan(mf.peak_frequency(np.zeros_like(x), DT))


def test_the_band_share_splits_two_modes_by_their_energies():
    # two sinusoids a decade of bins apart: each one's energy lies on its side of the split, so the share above
    # is a^2 / (a^2 + b^2) of their amplitudes (Parseval; the Hann leakage across 2 Hz is far below 1 %)
    t = np.arange(0, T, DT)
    for a, b in ((1.0, 1.0), (1.0, 2.0), (0.5, 0.0)):
        x = b * np.sin(2 * np.pi * 3.3 * t) + a * np.sin(2 * np.pi * 7.0 * t + 0.4)
        assert mf.band_share(x, DT, 5.0) == pytest.approx(a**2 / (a**2 + b**2), abs=0.01)
    x = np.sin(2 * np.pi * 7.0 * t) + 5 * np.sin(2 * np.pi * 15.0 * t)  # outside the band: not counted
    assert mf.band_share(x, DT, 5.0) == pytest.approx(1.0, abs=0.01)
    assert np.isnan(mf.band_share(np.zeros_like(t), DT, 5.0))


def test_unknown_or_irregular_instants_give_no_frequency():
    t, x = _record(4.0)
    assert mf.pass_frequencies(x[None], None) == []
    t2 = t.copy()
    t2[10] += DT / 2
    assert mf.pass_frequencies(x[None], t2) == []
    with pytest.raises(InputError, match="uniformly"):
        mf.modal_frequencies(x[None], t2)
    assert mf.modal_frequencies(x[None], t) == [pytest.approx(4.0, abs=0.05)]
    assert mf.pass_statistics(x[None], t2) == ([], None)


def test_both_statistics_from_one_svd_equal_each_read_alone():
    # a rank-2 D: a 3.3 Hz and a 7 Hz modal history on two shapes; the first history holds both (the larger
    # singular value), so f1 is 3.3 Hz and the share above 4.5 Hz is the 7 Hz part's energy share
    t = np.arange(0, T, DT)
    pos = np.linspace(0.1, 0.9, 9)
    d = (np.outer(np.sin(np.pi * pos), 2 * np.sin(2 * np.pi * 3.3 * t) + np.sin(2 * np.pi * 7.0 * t))
         + 0.01 * np.outer(np.sin(2 * np.pi * pos), np.sin(2 * np.pi * 5.0 * t)))
    f, share = mf.pass_statistics(d, t)
    assert f == mf.pass_frequencies(d, t) == [pytest.approx(3.3, abs=0.05)]
    assert share == mf.pass_band_share(d, t) == pytest.approx(1 / 5, abs=0.01)


def test_the_simulated_intact_bridge_gives_the_closed_form_f1(sim):
    # the paper's bridge without trucks: f1 = pi / (2 L^2) sqrt(EI / m) = 3.98 Hz for 30 m, 1.56e10 N m^2,
    # 3000 kg/m. Tolerance 3 %: the four 100 kg vehicles on the 45 t modal mass lower the coupled f1 by up to
    # ~0.4 %, and the 2.8 s robust window (bin 0.36 Hz, 9 % of f1) leaves a peak bias of a fraction of a bin
    res = sim("intact", "convoy.trucks.enabled=false")
    sc = res.scenario
    ei, mass = sc["bridge.flexural_rigidity"], sc["bridge.mass_per_length"]
    closed = np.pi / (2 * sc["bridge.length"] ** 2) * np.sqrt(ei / mass)
    assert closed == pytest.approx(3.98, abs=0.005)
    assert res.modes.frequencies_hz[0] == pytest.approx(closed, rel=2e-3)  # the simulator's FE modes
    a = methods.create(EstimatorConfig(method="robust")).run(res.pass_data)
    assert a.frequencies_hz[0] == pytest.approx(closed, rel=0.03)
    seized = sim("support_fixed", "convoy.trucks.enabled=false")
    b = methods.create(EstimatorConfig(method="robust")).run(seized.pass_data)
    assert b.frequencies_hz[0] == pytest.approx(seized.modes.frequencies_hz[0], rel=0.03)  # 6.22 Hz, fixed-pinned
    # the energy share above 4.5 Hz: most of the intact history's energy lies at its f1 below the split, most of
    # the seized one's at its raised f1 above it
    assert a.band_share < 0.5 < b.band_share


def test_the_reference_is_an_upper_order_statistic_of_held_out_deviations():
    f = np.concatenate([np.full(20, 4.0), 4.0 + np.arange(1, 21) * 0.01])  # even passes 4.0 .. odd passes spread
    rng = np.random.default_rng(1)
    order = rng.permutation(40)
    ref = learn_frequency_reference(f[order], 0.05)
    assert ref is not None
    dev = np.sort(ref.deviations_hz)
    assert ref.threshold_hz == dev[-1]  # k = floor(0.05 * 21) = 1: the largest of 20 held-out deviations
    assert learn_frequency_reference([4.0, np.nan] * 20, 0.05) is None  # a pass without a frequency
    assert learn_frequency_reference([4.0] * 10, 0.05) is None  # 5 held out: no 5 % order statistic


def test_the_verdict_and_its_reasons():
    rng = np.random.default_rng(3)
    healthy = np.concatenate([rng.normal(3.1, 0.2, 150), rng.normal(4.1, 0.15, 50)])  # bimodal, as with trucks
    ref = mf.FrequencyReference(4.0, np.array([0.1, 0.2]), 0.2, 0.05, healthy)
    h = np.sort(healthy)
    assert mf.single_pass_extremes(200, 0.05) == 5  # P(Bin(200, 0.05) <= 4) = 0.026 <= 0.05 < P(.. <= 5) = 0.062
    v = mf.judge([h[-1] + 2.0], ref)
    assert v == {"used": True, "f1_hz": h[-1] + 2.0, "p_value": pytest.approx(1 / 201),
                 "level": pytest.approx(5 / 201), "healthy_passes": 200, "extremes": 5, "deviates": True,
                 "upper_hz": h[-5]}
    assert mf.judge([(h[-5] + h[-6]) / 2], ref)["deviates"] is False  # 5 healthy above it: p = 6 / 201
    assert mf.judge([(h[-5] + h[-4]) / 2], ref)["deviates"] is True  # 4 above: p = 5 / 201
    assert mf.judge([h[0] - 0.5], ref)["deviates"] is False  # one-sided: a lowered f1 is left to several passes
    assert mf.judge([3.6], ref)["deviates"] is False  # between the clusters: no centre, no band around one
    assert mf.judge([h[0] - 0.5], ref)["p_value"] == 1.0
    assert "no healthy frequency" in mf.judge([6.2], None)["reason"]
    assert "no frequency could be read" in mf.judge([], ref)["reason"]
    a = Assessment(valid=True, mac_mean=0.999, threshold=0.99, frequency=mf.judge([6.2], ref))
    assert a.state == "deviates"  # the frequency decides, whatever the MAC
    assert dataclasses.replace(a, frequency=mf.judge([6.2], None)).state == "consistent"  # the MAC decides
    few = mf.judge([6.2], dataclasses.replace(ref, frequencies_hz=healthy[:40]))
    assert few["used"] and not few["deviates"] and "it takes 59" in few["undetermined"]
    assert dataclasses.replace(a, frequency=few).state == "undetermined"
    assert "above" in mf.single_pass_rule(ref) and "it takes 59" in mf.single_pass_rule(
        dataclasses.replace(ref, frequencies_hz=healthy[:40]))


def test_the_fewest_healthy_passes_for_one_pass_is_a_binomial_tail():
    # L = 1 needs P(Bin(N, 0.05) = 0) = 0.95^N <= 1 - 0.95, first at N = 59; L = 2 needs
    # 0.95^N + N 0.05 0.95^(N-1) <= 0.05, first at N = 93
    assert 0.95 ** 59 <= 0.05 < 0.95 ** 58
    assert mf.minimum_single_pass_healthy(0.05) == 59

    def tail(n):
        return 0.95 ** n + n * 0.05 * 0.95 ** (n - 1)
    assert tail(93) <= 0.05 < tail(92)
    assert [mf.single_pass_extremes(n, 0.05) for n in (40, 58, 59, 92, 93, 120)] == [0, 0, 1, 1, 2, 2]


def _mixture(rng, size):
    """A bimodal, heavy-tailed f1 [Hz] (two clusters and a 10 % upper tail, as the loaded bridge reads)."""
    which = rng.random(size)
    return np.where(which < 0.6, rng.normal(3.1, 0.25, size),
                    np.where(which < 0.9, rng.normal(4.1, 0.15, size), 5.0 + rng.exponential(1.0, size)))


def test_the_conformal_p_value_keeps_alpha_over_many_seeded_draws():
    # for a fresh pass exchangeable with 40 healthy ones, p <= 0.05 means above the 2nd largest of the 40
    # (p = (1 + #above) / 41 <= 0.05): exactly 2 / 41 = 0.0488 of fresh passes, whatever the distribution;
    # 20 000 draws: binomial sd 0.0015
    rng = np.random.default_rng(11)
    draws = 20_000
    flagged = 0
    for _ in range(draws):
        x = _mixture(rng, 41)
        flagged += mf.conformal_p_value(x[0], x[1:]) <= 0.05
    margin = 3 * np.sqrt(0.05 * 0.95 / draws)
    assert flagged / draws <= 0.05 + margin
    assert flagged / draws == pytest.approx(2 / 41, abs=margin)
    # the seized support's f1 (6.2 Hz in the FE model) against 40 healthy ones about 4.0 Hz: every one flagged
    shifted = [mf.conformal_p_value(f, rng.normal(4.0, 0.2, 40)) for f in rng.normal(6.2, 0.2, 200)]
    assert np.all(np.array(shifted) == 1 / 41)


def test_the_single_pass_rule_keeps_its_rate_on_one_baseline_with_its_confidence():
    # the rate a baseline of N gives is 1 - F(h_(N+1-L)); over 4000 baselines of 120 from a normal (F known)
    # the share above 0.05 must be P(Bin(120, 0.05) <= 1) = 0.95^120 + 6 0.95^119 = 0.0155 for L = 2
    # (<= 1 - 0.95), while the conformal level alone (L = floor(0.05 * 121) = 6) exceeds 0.075 on
    # P(Bin(120, 0.075) <= 5) = 0.11 of the baselines
    from scipy import special

    def survival(x):
        return 0.5 * (1 - special.erf((x - 4.0) / (0.3 * np.sqrt(2))))

    rng = np.random.default_rng(5)
    h = np.sort(rng.normal(4.0, 0.3, (4000, 120)), axis=1)
    lo = mf.single_pass_extremes(120, 0.05)
    assert lo == 2
    rate = survival(h[:, -lo])
    margin = 3 * np.sqrt(0.0155 * 0.9845 / 4000)
    assert np.mean(rate > 0.05) == pytest.approx(0.95 ** 120 + 6 * 0.95 ** 119, abs=margin)
    assert np.mean(rate > 0.05) <= 0.05
    assert np.mean(rate) == pytest.approx(2 / 121, abs=0.001)  # mean of Beta(2, 119)
    wide = survival(h[:, -6])
    assert np.mean(wide) == pytest.approx(6 / 121, abs=0.002)  # the conformal promise: on average
    assert np.mean(wide > 0.075) > 0.08  # but not on one baseline


def _learned(freqs, shares=None):
    shapes = [[1.0, 0.7, 0.0], [0.0, 1.0, 0.3]]
    shares = [None] * len(freqs) if shares is None else shares
    runs = [Assessment(valid=True, mac_mean=1.0 - 0.001 * k, positions_m=[7.5, 15.0, 22.5], sequence=k,
                       mode_shapes=shapes, frequencies_hz=[f], band_share=sh)
            for k, (f, sh) in enumerate(zip(freqs, shares, strict=True))]
    return runs, learn_baseline(runs, 30.0, method="frequency")


def test_the_baseline_file_keeps_the_frequency_and_old_files_load_without(tmp_path):
    freqs = 4.0 + 0.05 * np.sin(np.arange(40))
    _, base = _learned(freqs)
    assert base.frequency is not None and base.frequency.center_hz == pytest.approx(4.0, abs=0.05)
    path = tmp_path / "b.json"
    save_learned_baseline(base, path)
    back = load_baseline(path)
    assert back.frequency == dataclasses.replace(back.frequency)  # a FrequencyReference, not a dict in info
    assert back.frequency.threshold_hz == base.frequency.threshold_hz
    assert np.array_equal(back.frequency.deviations_hz, base.frequency.deviations_hz)
    doc = json.loads(path.read_text())
    del doc["frequency"]  # a file learned before frequencies were recorded
    path.write_text(json.dumps(doc))
    assert load_baseline(path).frequency is None
    doc["frequency"] = {"center_hz": "4", "deviations_hz": [0.1], "threshold_hz": 0.1, "false_alarm": 0.05,
                        "frequencies_hz": [4.0]}
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"frequency\.center_hz"):
        load_baseline(path)


def test_the_multi_pass_decision_uses_the_frequency_when_it_judged():
    freqs = 4.0 + 0.05 * np.sin(np.arange(40))
    _, base = _learned(freqs)
    ref = base.frequency

    def passes(fs, mac=1.0):
        return [Assessment(valid=True, mac_mean=mac, threshold=0.9, frequencies_hz=[f],
                           frequency=mf.judge([f], ref)) for f in fs]

    healthy = decide_against(passes(4.0 + 0.05 * np.sin(np.arange(40, 60)), mac=0.5), base)
    assert healthy.state != "deviates" and healthy.test == FREQUENCY_TEST_NAME  # low MACs ignored: f1 decides
    seized = decide_against(passes(np.full(10, 6.2)), base)
    assert seized.state == "deviates" and seized.p_value < 1e-3
    plain = [Assessment(valid=True, mac_mean=0.5) for _ in range(10)]  # no frequency verdict: the MACs decide
    assert decide_against(plain, base).state == "deviates"
    assert decide_against(plain, base).test != FREQUENCY_TEST_NAME


def test_the_multi_pass_decision_uses_the_share_when_every_pass_and_the_baseline_carry_one():
    rng = np.random.default_rng(4)
    freqs = 4.0 + 0.05 * np.sin(np.arange(60))
    _, base = _learned(freqs, list(rng.uniform(0.2, 0.6, 60)))
    ref = base.frequency
    assert ref.shares is not None and ref.shares.shape == ref.frequencies_hz.shape

    def passes(fs, shares):
        return [Assessment(valid=True, mac_mean=1.0, threshold=0.9, frequencies_hz=[f], band_share=sh,
                           frequency=mf.judge([f], ref)) for f, sh in zip(fs, shares, strict=True)]

    # f1 unchanged but the share raised (a seized mode's energy beside a low peak): only the share sees it
    raised = decide_against(passes(np.full(20, 4.0), rng.uniform(0.7, 0.9, 20)), base)
    assert raised.test == SHARE_TEST_NAME and raised.state == "deviates" and raised.p_value < FREQUENCY_ALPHA
    assert "energy shares" in raised.reference and raised.mean == pytest.approx(0.8, abs=0.05)
    healthy = decide_against(passes(np.full(20, 4.0), rng.uniform(0.2, 0.6, 20)), base)
    assert healthy.test == SHARE_TEST_NAME and healthy.state != "deviates"
    # one pass without a share, or a baseline learned before shares: the f1 decision, as before
    mixed = passes(np.full(20, 4.0), [*rng.uniform(0.7, 0.9, 19), None])
    assert decide_against(mixed, base).test == FREQUENCY_TEST_NAME
    _, old = _learned(freqs)
    assert old.frequency.shares is None
    assert decide_against(passes(np.full(20, 4.0), rng.uniform(0.7, 0.9, 20)), old).test == FREQUENCY_TEST_NAME
    # a file stored with shares whose healthy f1 lie above the split (before share_fits was checked): by f1
    stiff = dataclasses.replace(base, frequency=dataclasses.replace(ref, frequencies_hz=ref.frequencies_hz + 1.0))
    assert decide_against(passes(np.full(20, 5.0), rng.uniform(0.7, 0.9, 20)), stiff).test == FREQUENCY_TEST_NAME


def test_the_baseline_keeps_the_healthy_shares_and_refuses_bad_ones(tmp_path):
    freqs = 4.0 + 0.05 * np.sin(np.arange(40))
    _, base = _learned(freqs, list(np.linspace(0.1, 0.5, 40)))
    path = tmp_path / "b.json"
    save_learned_baseline(base, path)
    back = load_baseline(path)
    assert np.array_equal(back.frequency.shares, base.frequency.shares)
    _, partial = _learned(freqs, [*np.linspace(0.1, 0.5, 39), None])  # one pass without a share: none kept
    assert partial.frequency.shares is None
    # a stiffer bridge: half its healthy f1 at or above the split, where the share cannot rise with a seized
    # support (docs/field_estimator.md, "The share on other bridges"): no shares kept, and the reason
    stiff = mf.SHARE_SPLIT_HZ + 0.2 + 0.05 * np.sin(np.arange(40))
    _, high = _learned(stiff, list(np.linspace(0.1, 0.5, 40)))
    assert high.frequency is not None and high.frequency.shares is None
    assert "does not lie below the energy share's split" in mf.share_fits(stiff)
    assert mf.share_fits(freqs) is None
    doc = json.loads(path.read_text())
    for bad in ([0.5] * 39, [1.5] * 40, ["x"] * 40):
        doc["frequency"]["shares"] = bad
        path.write_text(json.dumps(doc))
        with pytest.raises(InputError, match=r"frequency\.shares"):
            load_baseline(path)


def test_f1_separates_a_seized_support_at_2_cm_lateral_offset():
    # each monitoring vehicle 2 cm off its neighbours' line (isotropic road): the MAC is near chance there
    # (docs/field.md), while the seized support raises f1 from 3.98 to 6.22 Hz in the FE model
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario
    from bridge_monitor.studies.bound import lateral_overrides

    est = methods.create(EstimatorConfig(method="robust"))
    f1 = {}
    for state in ("intact", "support_fixed"):
        res = simulate(load_scenario(state, lateral_overrides(0.02)))
        f1[state] = np.array([est.run(res.result_for_seed(7_000 + k).pass_data).frequencies_hz[0] for k in range(4)])
    assert np.median(f1["support_fixed"]) - np.median(f1["intact"]) > 1.5
    assert np.sum(f1["support_fixed"] > f1["intact"].max()) >= 3


def test_baseline_build_says_what_decides_several_passes(tmp_path, capsys):
    from bridge_monitor.cli.baseline import _print_summary, _summary

    freqs = 4.0 + 0.05 * np.sin(np.arange(40))
    for f, shares, said in ((freqs, list(np.linspace(0.1, 0.5, 40)), "several passes by their energy share"),
                            (freqs, None, "several passes by their f1 (a healthy pass without an energy share)"),
                            (freqs + 1.0, list(np.linspace(0.1, 0.5, 40)), "does not lie below the energy share")):
        _, base = _learned(f, shares)
        _print_summary(_summary(base, tmp_path / "b.json", "id", 40, 0, 0.0), base)
        assert said in capsys.readouterr().out
