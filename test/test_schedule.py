"""The xdist order (support/schedule.py): long indivisible work first, modules together, set-up-bound ones whole."""

from __future__ import annotations

from support import schedule

IDS = ["a.py::t1", "a.py::t2", "b.py::t1", "c.py::t1", "c.py::t2", "d.py::t1"]


def test_the_longest_unit_goes_first_and_a_module_stays_together_in_file_order():
    durations = {"a.py::t2": (0.0, 5.0), "b.py::t1": (0.0, 1.0), "c.py::t1": (0.0, 30.0), "d.py::t1": (0.0, 2.0)}
    got = [IDS[i] for i in schedule.order(IDS, [None] * len(IDS), durations)]
    # c (its slowest test 30 s) then a (5 s, t1 unknown but kept before t2), d (2 s), b (1 s)
    assert got == ["c.py::t1", "c.py::t2", "a.py::t1", "a.py::t2", "d.py::t1", "b.py::t1"]


def test_a_group_weighs_its_summed_time_across_modules():
    durations = {i: (0.0, 4.0) for i in IDS}
    groups = [None, None, "live", None, None, "live"]  # b and d together: 8 s, more than any module's 4 s test
    got = [IDS[i] for i in schedule.order(IDS, groups, durations)]
    assert got[:2] == ["b.py::t1", "d.py::t1"] and got[2:] == ["a.py::t1", "a.py::t2", "c.py::t1", "c.py::t2"]


def test_unknown_tests_keep_the_collection_order():
    assert schedule.order(IDS, [None] * len(IDS), {}) == list(range(len(IDS)))


def test_set_up_bound_modules_run_whole_and_others_split():
    durations = {
        "fix.py::t1": (20.0, 22.0), "fix.py::t2": (0.0, 1.0),  # 20 of 23 s set-up: whole on one worker
        "calls.py::t1": (6.0, 30.0), "calls.py::t2": (0.0, 30.0),  # 6 of 60 s set-up: split
        "tiny.py::t1": (1.0, 1.5),  # set-up bound but too small to matter
    }
    assert schedule.groups(durations) == {"fix.py": "module:fix.py"}


def test_durations_text_of_pytest_is_read_per_phase(tmp_path):
    text = """============ slowest 3 durations ============
12.50s call     test/x.py::test_a[p-1]
3.00s setup    test/x.py::test_a[p-1]
0.25s teardown test/y.py::test_b
"""
    got = schedule.from_durations_text(text)
    assert got == {"test/x.py::test_a[p-1]": (3.0, 15.5), "test/y.py::test_b": (0.0, 0.25)}
    path = tmp_path / "d.json"
    schedule.write(got, path)
    schedule.write({"test/z.py::t": (0.0, 9.0), "test/y.py::test_b": (0.0, 0.1)}, path)  # merged; b now too short
    assert schedule.load(path) == {"test/x.py::test_a[p-1]": (3.0, 15.5), "test/z.py::t": (0.0, 9.0)}
