"""`bridge-monitor simulate` and `modes` end to end, including `--out` bags."""

import json

import numpy as np
import pytest
from support.cli import run_cli_process


def run(*args, check=True):
    proc = run_cli_process(*args, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_modes_json_matches_theory_at_the_quarter_points():
    out = json.loads(run("modes", "--json").stdout)
    assert out["positions_m"] == [7.5, 15.0, 22.5]
    f1 = (np.pi / 30) ** 2 * np.sqrt(1.56e10 / 3000) / (2 * np.pi)
    assert out["frequencies_hz"][0] == pytest.approx(f1, rel=1e-4)
    shape = np.array(out["mode_shapes"][0])
    np.testing.assert_allclose(shape / shape.max(), np.sin(np.pi * np.array(out["positions_m"]) / 30), atol=1e-6)


@pytest.mark.slow
def test_simulate_out_writes_the_same_bag_twice_and_refuses_to_overwrite(tmp_path):
    a, b = tmp_path / "a" / "bag", tmp_path / "b" / "bag"
    a.parent.mkdir()
    b.parent.mkdir()
    run("simulate", "--out", str(a))
    run("simulate", "--out", str(b), "--json")
    for fa in sorted(a.iterdir()):
        assert fa.read_bytes() == (b / fa.name).read_bytes(), fa.name
    again = run("simulate", "--out", str(a), check=False)
    assert again.returncode == 2 and "exists" in again.stderr and "Traceback" not in again.stderr
    bad = run("simulate", "--passes", "2", check=False)
    assert bad.returncode == 2 and "--passes" in bad.stderr


def test_simulate_json_summary():
    info = json.loads(run("simulate", "--json", "--set", "convoy.monitoring.count=5").stdout)
    assert info["vehicles"] == 5 and info["samples_per_vehicle"] == round(info["duration_s"] * 1000) + 1
    assert 0.5 < info["max_deflection_under_wheels_mm"] < 10
