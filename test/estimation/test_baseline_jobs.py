"""`baseline build --jobs N`: worker processes give the same baseline as one process; a bad N is one line."""

from __future__ import annotations

import re

from bridge_monitor.cli import main

#: A varying speed, so every pass has its own set-membership position fits (and the workers real work).
ARGS = ["baseline", "build", "--simulate", "--set", "sensors.noise=0.01",
        "--set", "convoy.speed_variation.amplitude=0.02", "--passes", "12", "--false-alarm", "0.25"]


def test_jobs_give_the_same_baseline(tmp_path):
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    assert main([*ARGS, "--out", str(one)]) == 0
    assert main([*ARGS, "--jobs", "2", "--out", str(two)]) == 0
    a, b = one.read_text(), two.read_text()
    assert a != "" and _strip(a) == _strip(b)


def _strip(text: str) -> str:
    """The baseline file without its creation time (the one field that differs between two builds)."""
    return re.sub(r'"created_utc": "[^"]*"', "", text)


def test_bad_jobs_is_one_line(tmp_path, capsys):
    assert main([*ARGS, "--jobs", "0", "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["bridge-monitor: error: --jobs must be a positive integer, got 0"]
