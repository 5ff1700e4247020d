"""The study framework alone, with small stand-in case functions: cache, pool, failures, CSV."""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from bridge_monitor import memo
from bridge_monitor.errors import InputError
from bridge_monitor.studies.output import flatten, write_csv
from bridge_monitor.studies.runner import Case, StudyError, run_cases

CALLS_FILE_ENV = "BM_STUDY_TEST_CALLS"


def square(x: float) -> list[dict]:
    """A stand-in case; appends a line to a file so the tests can count real executions (also in workers)."""
    with open(os.environ[CALLS_FILE_ENV], "a") as fh:
        fh.write(f"{x}\n")
    return [{"y": x * x, "shape": [[x, 1.0], [2.0, 3.0]]}]


def invalid_pass(x: float) -> list[dict]:
    raise InputError(f"vehicle 2, sample {int(x)}: stamp goes backwards")


def buggy(x: float) -> list[dict]:
    raise ZeroDivisionError("division by zero")


def many(n: int) -> list[dict]:
    return [{"i": i} for i in range(n)]


def numpy_result(x: float) -> list[dict]:
    return [{"f": np.float64(x) / 3, "i": np.int64(2), "a": np.arange(2.0), "inf": np.inf}]


def shared_square(x: float, member: str) -> list[dict]:
    """A stand-in for cases that share work: the square through the memo, each computation counted."""

    def compute():
        with open(os.environ[CALLS_FILE_ENV], "a") as fh:
            fh.write(f"{x}\n")
        return x * x

    return [{"y": memo.recall(memo.digest("square", x), compute), "member": member}]


def rendezvous(folder: str, task: int, member: int) -> list[dict]:
    """A task's first member waits (at most 60 s) until two tasks have started: only concurrent tasks meet."""
    Path(folder, f"{task}.{member}").touch()
    deadline = time.monotonic() + 60.0
    while member == 0 and len(list(Path(folder).glob("*.0"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    return [{"met": len(list(Path(folder).glob("*.0"))) >= 2}]


def _shared(n_x=4, share=True):
    """Two cases (members a and b) per x, sharing the square when ``share``."""
    return [Case("t", f"x={x}/{m}", shared_square, {"x": float(x), "member": m}, {"label": x},
                 share=f"x={x}" if share else "") for x in range(n_x) for m in "ab"]


def dies(x: float) -> list[dict]:
    os._exit(3)  # a worker killed by the OS, e.g. out of memory


@pytest.fixture
def calls(tmp_path, monkeypatch):
    path = tmp_path / "calls.txt"
    path.write_text("")
    monkeypatch.setenv(CALLS_FILE_ENV, str(path))
    return lambda: len(path.read_text().split())


def _cases(n=4):
    return [Case("t", f"x={x}", square, {"x": float(x)}, {"label": x}) for x in range(n)]


@pytest.mark.parametrize("jobs", [1, 2])
def test_second_run_comes_from_the_cache(tmp_path, calls, jobs):
    rows1, s1 = run_cases(_cases(), jobs=jobs, cache_dir=tmp_path / "cache", tag="t1")
    rows2, s2 = run_cases(_cases(), jobs=jobs, cache_dir=tmp_path / "cache", tag="t1")
    assert (s1.computed, s1.cached) == (4, 0)
    assert (s2.computed, s2.cached) == (0, 4)
    assert calls() == 4
    assert rows1 == rows2
    assert [r["y"] for r in rows1] == [0.0, 1.0, 4.0, 9.0]  # case order, whatever the completion order
    assert rows1[2]["label"] == 2 and rows1[2]["status"] == "ok"
    assert not list((tmp_path / "cache").glob("*.tmp")) and not list((tmp_path / "cache").glob(".*"))


def test_pool_and_serial_give_the_same_rows(tmp_path, calls):
    serial, _ = run_cases(_cases(6), jobs=1, cache_dir=None, tag="t")
    pooled, _ = run_cases(_cases(6), jobs=2, cache_dir=None, tag="t")
    assert serial == pooled


def test_a_new_code_tag_or_new_params_recompute(tmp_path, calls):
    run_cases(_cases(2), jobs=1, cache_dir=tmp_path, tag="t1")
    _, stats = run_cases(_cases(2), jobs=1, cache_dir=tmp_path, tag="t2")
    assert stats.computed == 2
    _, stats = run_cases(_cases(3), jobs=1, cache_dir=tmp_path, tag="t2")
    assert (stats.cached, stats.computed) == (2, 1)


@pytest.mark.parametrize("jobs", [1, 2])
def test_cases_that_share_work_do_it_once_and_give_the_rows_they_give_alone(tmp_path, calls, jobs):
    alone, s_alone = run_cases(_shared(share=False), jobs=jobs, cache_dir=None, tag="t")
    assert calls() == 8 and s_alone.computed == 8
    shared, s_shared = run_cases(_shared(), jobs=jobs, cache_dir=None, tag="t")
    assert calls() == 8 + 4 and (s_shared.total, s_shared.computed) == (8, 8)
    assert shared == alone
    assert [(r["case"], r["y"]) for r in shared][:3] == [("x=0/a", 0.0), ("x=0/b", 0.0), ("x=1/a", 1.0)]


def test_a_sharing_group_partly_cached_computes_only_its_missing_cases(tmp_path, calls):
    first, _ = run_cases(_shared(), jobs=2, cache_dir=tmp_path, tag="t")
    (tmp_path / f"{_shared()[3].key('t')}.json").unlink()  # x=1/b: as if killed before it finished
    again, stats = run_cases(_shared(), jobs=2, cache_dir=tmp_path, tag="t")
    assert (stats.cached, stats.computed) == (7, 1) and calls() == 4 + 1
    assert again == first
    assert _shared()[0].key("t") == _shared(share=False)[0].key("t")  # sharing is not part of the key


def test_tasks_of_shared_cases_still_run_in_parallel(tmp_path):
    folder = tmp_path / "met"
    folder.mkdir()
    cases = [Case("t", f"{task}/{member}", rendezvous, {"folder": str(folder), "task": task, "member": member},
                  share=f"task {task}") for task in range(2) for member in range(2)]
    t0 = time.monotonic()
    rows, _ = run_cases(cases, jobs=2, cache_dir=None, tag="t")
    assert [r["met"] for r in rows] == [True] * 4 and time.monotonic() - t0 < 50.0


def test_identical_cases_run_once_and_fan_out(tmp_path, calls):
    cases = [Case("a", "one", square, {"x": 3.0}), Case("b", "other", square, {"x": 3.0})]
    rows, stats = run_cases(cases, jobs=2, cache_dir=tmp_path, tag="t")
    assert calls() == 1 and stats.total == 1
    assert [(r["study"], r["case"], r["y"]) for r in rows] == [("a", "one", 9.0), ("b", "other", 9.0)]


def test_failing_cases_are_recorded_and_the_rest_goes_on(tmp_path, calls):
    cases = [
        Case("t", "ok", square, {"x": 2.0}),
        Case("t", "invalid", invalid_pass, {"x": 7.0}),
        Case("t", "bug", buggy, {"x": 1.0}),
    ]
    rows, stats = run_cases(cases, jobs=2, cache_dir=tmp_path, tag="t")
    by = {r["case"]: r for r in rows}
    assert by["ok"]["status"] == "ok" and by["ok"]["y"] == 4.0
    assert by["invalid"]["status"] == "failed"
    assert by["invalid"]["reason"] == "InputError: vehicle 2, sample 7: stamp goes backwards"
    assert by["bug"]["status"] == "failed" and by["bug"]["reason"].startswith("ZeroDivisionError: division by zero")
    assert stats.failed == 2
    # An expected failure (BridgeMonitorError) is cached; an unexpected exception is retried next time.
    _, again = run_cases(cases, jobs=1, cache_dir=tmp_path, tag="t")
    assert (again.cached, again.computed) == (2, 1)


def test_a_corrupt_cache_entry_is_recomputed(tmp_path, calls):
    run_cases(_cases(1), jobs=1, cache_dir=tmp_path, tag="t")
    (entry,) = tmp_path.glob("*.json")
    entry.write_text('{"status": "ok", "ro')  # what a torn write would leave without os.replace
    rows, stats = run_cases(_cases(1), jobs=1, cache_dir=tmp_path, tag="t")
    assert stats.computed == 1 and rows[0]["y"] == 0.0
    assert json.loads(entry.read_text())["status"] == "ok"


def test_a_case_may_return_several_rows(tmp_path):
    rows, _ = run_cases([Case("t", "m", many, {"n": 3})], jobs=1, cache_dir=None, tag="t")
    assert [r["i"] for r in rows] == [0, 1, 2]


def test_csv_flattens_lists_and_round_trips_floats(tmp_path):
    rows = [{"a": 0.1 + 0.2, "m": [1.0, 2.0], "s": [[1, 2], [3, 4]], "d": {"max": 5.0}}, {"a": 1.0, "z": "x"}]
    assert list(flatten(rows[0])) == ["a", "m_1", "m_2", "s_1_1", "s_1_2", "s_2_1", "s_2_2", "d.max"]
    write_csv(tmp_path / "x.csv", rows)
    with open(tmp_path / "x.csv") as fh:
        got = list(csv.DictReader(fh))
    assert float(got[0]["a"]) == 0.1 + 0.2  # exact, not rounded
    assert got[0]["s_2_1"] == "3" and got[1]["m_1"] == "" and got[1]["z"] == "x"


def test_numpy_results_are_plain_and_the_same_fresh_or_cached(tmp_path):
    cases = [Case("t", "np", numpy_result, {"x": 1.0})]
    fresh, _ = run_cases(cases, jobs=1, cache_dir=tmp_path, tag="t")
    cached, stats = run_cases(cases, jobs=1, cache_dir=tmp_path, tag="t")
    assert stats.cached == 1 and fresh == cached
    assert type(fresh[0]["f"]) is float and fresh[0]["f"] == 1.0 / 3 and fresh[0]["a"] == [0.0, 1.0]
    write_csv(tmp_path / "np.csv", fresh)
    assert "0.3333333333333333,2,0.0,1.0,inf" in (tmp_path / "np.csv").read_text()


def test_a_dead_worker_is_a_clear_error(tmp_path):
    cases = [Case("t", "dies", dies, {"x": 1.0}), Case("t", "dies2", dies, {"x": 2.0})]
    with pytest.raises(StudyError, match="worker process died"):
        run_cases(cases, jobs=2, cache_dir=tmp_path, tag="t")
