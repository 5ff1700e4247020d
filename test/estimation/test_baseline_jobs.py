"""`baseline build --jobs N`: worker processes give the same baseline as one process, the default is one per core,
and a bad N is one line."""

from __future__ import annotations

import re

import pytest

from bridge_monitor.cli import main

#: A varying speed, so every pass has its own set-membership position fits (and the workers real work).
ARGS = ["baseline", "build", "--simulate", "--set", "sensors.noise=0.01",
        "--set", "convoy.speed_variation.amplitude=0.02", "--passes", "12", "--false-alarm", "0.25"]


def test_jobs_give_the_same_baseline(tmp_path, monkeypatch):
    from bridge_monitor.cli import baseline as cli_baseline

    monkeypatch.setattr(cli_baseline, "POOL_FROM_S", 0.0)  # workers however cheap the passes
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    assert main([*ARGS, "--jobs", "1", "--out", str(one)]) == 0
    assert main([*ARGS, "--jobs", "2", "--out", str(two)]) == 0
    a, b = one.read_text(), two.read_text()
    assert a != "" and _strip(a) == _strip(b)


def test_the_default_is_a_worker_per_core(monkeypatch, tmp_path):
    """Without --jobs the passes go to as many workers as the process may use cores (as `study` and `design`)."""
    import os

    from bridge_monitor import workers
    from bridge_monitor.cli import baseline as cli_baseline

    assert workers.default_jobs() == len(os.sched_getaffinity(0))
    monkeypatch.setattr(workers, "default_jobs", lambda: 3)
    seen = []
    real = cli_baseline.estimate_all

    def spy(estimator, passes, total, desc="estimating", jobs=1):
        seen.append(jobs)
        return real(estimator, passes, total, desc, 1)

    monkeypatch.setattr(cli_baseline, "estimate_all", spy)
    args = [a if a != "12" else "6" for a in ARGS]
    assert main([*args, "--out", str(tmp_path / "b.json")]) == 0
    assert seen == [3]


def test_cheap_passes_stay_in_this_process_and_dear_ones_go_to_workers(tmp_path, monkeypatch):
    import concurrent.futures

    from bridge_monitor.cli import baseline as cli_baseline

    def no_pool(*args, **kwargs):
        raise AssertionError("a worker pool was started")

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", no_pool)
    args = [a if a != "12" else "6" for a in ARGS]
    monkeypatch.setattr(cli_baseline, "POOL_FROM_S", 1e9)
    assert main([*args, "--jobs", "2", "--out", str(tmp_path / "a.json")]) == 0
    monkeypatch.setattr(cli_baseline, "POOL_FROM_S", 0.0)
    with pytest.raises(AssertionError, match="a worker pool was started"):
        main([*args, "--jobs", "2", "--out", str(tmp_path / "b.json")])


class _Twice:
    """A stand-in estimator: what estimate_all hands out and collects, without a pass to estimate."""

    def run(self, p):
        return 2 * p


@pytest.mark.parametrize("count", [0, 1, 2, 3, 7])
def test_estimate_all_keeps_the_order_for_any_count_in_or_out_of_workers(monkeypatch, count):
    from bridge_monitor.cli import baseline as cli_baseline

    for cost in (0.0, 1e9):  # every pass to workers, none
        monkeypatch.setattr(cli_baseline, "POOL_FROM_S", cost)
        assert cli_baseline.estimate_all(_Twice(), iter(range(count)), count, jobs=2) == [2 * k for k in range(count)]


def _strip(text: str) -> str:
    """The baseline file without its creation time (the one field that differs between two builds)."""
    return re.sub(r'"created_utc": "[^"]*"', "", text)


def test_bad_jobs_is_one_line(tmp_path, capsys):
    assert main([*ARGS, "--jobs", "0", "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["bridge-monitor: error: --jobs must be a positive integer, got 0"]
