"""Road profiles against the target PSD of Eq. 39 (Table 4)."""

import itertools

import numpy as np
import pytest
from scipy.signal import welch

from bridge_monitor.simulation.road import GRADES, make_profile, psd


@pytest.mark.parametrize("name", ["EG1", "GD2", "ST3"])
def test_profile_psd_matches_eq39_within_25_percent(name):
    step = 0.01
    x = np.arange(-150.0, 1800.0, step)
    r = make_profile(name, x[0], x[-1]).elevation(x)
    f, s = welch(r, fs=1 / step, nperseg=2**14)
    target = psd(f, *GRADES[name[:2]])
    edges = np.geomspace(0.05, 5.0, 13)
    for lo, hi in itertools.pairwise(edges):
        band = (f >= lo) & (f < hi)
        ratio = np.mean(s[band]) / np.mean(target[band])
        assert 0.75 <= ratio <= 1.25, f"{name}: PSD ratio {ratio:.3f} in {lo:.3f}-{hi:.3f} cycle/m"


def test_gd_units_match_iso_class_b_value():
    # Table 4's units (docs/measured_facts.md): GD at 0.1 cycle/m gives 0.93 cm^2/(cycle/m) = 93e-6 m^3.
    assert psd(0.1, *GRADES["GD"]) == pytest.approx(93e-6, rel=0.01)


def test_same_seed_same_profile_wherever_the_window_is():
    x = np.linspace(10.0, 60.0, 5001)
    a = make_profile("GD1", 0.0, 100.0).elevation(x)
    b = make_profile("GD1", -80.0, 70.0).elevation(x)
    np.testing.assert_allclose(a, b, atol=1e-12)
    c = make_profile({"alpha": 0.003, "eta": 0.02, "xi": 2.5, "seed": 1}, 0.0, 100.0).elevation(x)
    d = make_profile({"alpha": 0.003, "eta": 0.02, "xi": 2.5, "seed": 2}, 0.0, 100.0).elevation(x)
    assert np.std(c - d) > 1e-3


def test_named_profiles_differ_and_grades_rank_by_roughness():
    x = np.arange(-100.0, 500.0, 0.01)
    # Table 4's grades rank by their short-wave content (GD has the largest long waves: eta = 0.02).
    slope = {n: np.std(make_profile(n, x[0], x[-1]).slope(x)) for n in ("EG1", "EG2", "GD1", "ST1")}
    assert slope["EG1"] != slope["EG2"]
    assert slope["EG1"] < slope["GD1"] < slope["ST1"]


def test_smooth_and_sine_roads():
    x = np.linspace(0, 10, 101)
    assert np.all(make_profile("smooth", 0, 10).elevation(x) == 0)
    sine = make_profile({"amplitude": 0.01, "wavelength": 5.0}, 0, 10)
    np.testing.assert_allclose(sine.elevation(x), 0.01 * np.sin(2 * np.pi * x / 5))
    np.testing.assert_allclose(sine.slope(x), 0.01 * 2 * np.pi / 5 * np.cos(2 * np.pi * x / 5))
