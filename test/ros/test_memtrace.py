"""The soak benchmark's opt-in allocation tracing (bridge_monitor.ros.memtrace): off unless asked, its
snapshot times checked, and a diff that names the site that grew."""

from __future__ import annotations

import tracemalloc

import pytest

from bridge_monitor.ros import memtrace


def test_off_without_the_variable():
    assert memtrace.start_from_env({}) is False
    assert memtrace.start_from_env({memtrace.ENV_FILE: ""}) is False


@pytest.mark.parametrize("text, want", [(None, memtrace.DEFAULT_AT), ("", memtrace.DEFAULT_AT),
                                        ("180, 60", (60.0, 180.0)), ("0,30,90", (0.0, 30.0, 90.0))])
def test_snapshot_times(text, want):
    assert memtrace.parse_at(text) == want


@pytest.mark.parametrize("text", ["60", "a,b", "-1,5"])
def test_bad_snapshot_times_are_one_line_naming_the_variable(text):
    with pytest.raises(ValueError, match=memtrace.ENV_AT):
        memtrace.parse_at(text)


_KEPT: list[bytes] = []


def _grow(n: int) -> None:
    for _ in range(n):
        _KEPT.append(bytes(1000))  # the growing site


def test_the_diff_names_the_growing_site_first_with_its_size():
    tracemalloc.start(1)
    try:
        first = tracemalloc.take_snapshot()
        _grow(200)
        later = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
        _KEPT.clear()
    lines = memtrace.diff_lines(first, later, 10.0, top=3)
    assert lines[0].startswith("# 10 s after the first snapshot")
    site = f"{__file__}:{_grow.__code__.co_firstlineno + 2}"
    assert lines[1].endswith(site), lines
    grown_kib = float(lines[1].split()[0])
    assert 200 * 1000 / 1024 <= grown_kib < 1.2 * 200 * 1033 / 1024  # 200 objects of 1000 B plus their headers
