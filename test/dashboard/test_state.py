"""The dashboard's state (bridge_monitor/dashboard/state.py), alone: trend decimation, records, shapes
against the baseline, refused passes, alarms and node staleness."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from support.records import POS, _sines, make_record

from bridge_monitor.dashboard.state import DashboardState, decimate, shapes_view, split_status_name


def test_decimate_keeps_every_point_that_fits_and_the_extremes_beyond():
    assert decimate(5, [1, 2, 3, 4, 5], 10) == [0, 1, 2, 3, 4]
    rng = np.random.default_rng(1)
    values = list(0.99 + 0.005 * rng.random(10_000))
    values[4321], values[77] = 0.5, 1.2  # one alarming pass and one outlier high
    idx = decimate(len(values), values, 2000)
    assert len(idx) <= 2000 and idx == sorted(set(idx))
    assert 4321 in idx and 77 in idx
    assert min(values[i] for i in idx) == min(values) and max(values[i] for i in idx) == max(values)


def test_records_make_the_trend_once_each_and_invalid_ones_are_refused():
    s = DashboardState()
    # the trend's x is the record's exit time in seconds since the epoch (make_record: seq s + 5 ns)
    assert s.add_record(make_record(1, 0.99))["point"] == [1.000000005, 0.99, 1]
    assert s.add_record(make_record(1, 0.99)) is None  # the latched topic repeats what the history gave
    ev = s.add_record(make_record(2, valid=False))
    assert "point" not in ev and ev["refused"]["reason"] == "vehicle_2: gap" and ev["refused"]["sequence"] == 2
    s.add_record(make_record(3, 0.97))
    view = s.snapshot(0.0)["bridges"][0]
    assert view["trend"]["x"] == [1.000000005, 3.000000005] and view["trend"]["mac"] == [0.99, 0.97]
    assert view["trend"]["records"] == 3
    assert view["latest"]["state"] == "deviates" and view["threshold"] == 0.985
    assert [r["sequence"] for r in view["refused"]] == [2]


def test_ten_thousand_records_give_a_bounded_snapshot_with_the_lowest_pass():
    s = DashboardState(trend_points=2000)
    for k in range(10_000):
        s.add_record(make_record(k, 0.5 if k == 6000 else 0.99 + (k % 7) * 1e-4))
    view = s.snapshot(0.0)["bridges"][0]["trend"]
    assert view["records"] == 10_000 and view["decimated"] and len(view["x"]) <= 2000
    assert 6000.000000005 in view["x"] and min(view["mac"]) == 0.5
    json.dumps(s.snapshot(0.0), allow_nan=False)


def test_shapes_are_aligned_to_the_sine_baseline_with_the_supports_as_zeros():
    # mode 2 estimated in anti-phase and at twice the scale: aligned, it is the baseline at the fixed points
    view = shapes_view(make_record(shapes=_sines((1.0, -2.0, 0.5))), np.array(_sines()).T)
    assert view["supports_m"] == [0.0, 30.0]
    for k, m in enumerate(view["modes"]):
        assert m["x"] == [0.0, *POS, 30.0] and m["estimate"][0] == 0.0 and m["estimate"][-1] == 0.0
        ref = np.array(_sines()[k]) / np.max(np.abs(_sines()[k]))
        np.testing.assert_allclose(m["estimate"][1:-1], ref, atol=1e-12)
        # the drawn sine passes through the baseline's points
        curve = dict(zip(m["baseline_x"], m["baseline"], strict=True))
        assert curve[0.0] == pytest.approx(0.0, abs=1e-12) and curve[15.0] == pytest.approx(ref[1], abs=1e-12)


def test_alarm_events_only_on_a_change():
    s = DashboardState()
    assert s.set_alarms({"b1": {"state": "undetermined", "sequence": "1"}})["alarms"]["b1"]["state"] == "undetermined"
    assert s.set_alarms({"b1": {"state": "undetermined", "sequence": "1"}}) is None
    s.add_stored_alarms([{"bridge_id": "b1", "state": "deviates", "sequence": 4, "detail": {"test": "t-test"}}])
    assert s.bridges["b1"].alarm == {"state": "deviates", "sequence": "4", "test": "t-test"}


def test_nodes_go_stale_after_silence_and_drops_are_listed_once():
    s = DashboardState(stale_after=5.0)
    s.heard("estimator: estimate", 0, "pass 1: consistent", now=100.0)
    assert not s.health(104.9)["nodes"][0]["stale"] and s.health(105.1)["nodes"][0]["stale"]
    assert s.add_drop("b1", "sync", "3", "vehicle_2: laser gap\nforged line") is not None
    assert s.add_drop("b1", "sync", "3", "vehicle_2: laser gap\nforged line") is None  # repeated status
    assert s.bridges["b1"].refused[0]["reason"] == "vehicle_2: laser gap forged line"
    assert split_status_name("g1/estimator: estimate") == ("/g1", "estimator", "estimate")
    assert split_status_name("sync: pass") == ("/", "sync", "pass")


def test_the_drops_remembered_are_bounded_and_the_recent_ones_still_shown_once():
    """A month of dropped passes must not grow the dashboard: only the last DROPS_KEPT keys are kept."""
    from bridge_monitor.dashboard.state import DROPS_KEPT, REFUSED_KEPT

    s = DashboardState()
    n = 3 * DROPS_KEPT
    for seq in range(1, n + 1):
        assert s.add_drop("b1", "sync", str(seq), "vehicle_1: fell silent") is not None
    assert len(s._drops) == DROPS_KEPT
    assert s.add_drop("b1", "sync", str(n), "vehicle_1: fell silent") is None  # its status repeated
    assert len(s.bridges["b1"].refused) == REFUSED_KEPT
    assert s.bridges["b1"].refused[-1]["sequence"] == str(n)


def test_a_record_of_another_bridge_gets_its_own_panel():
    s = DashboardState()
    s.add_record(make_record(1, bridge="north"))
    s.add_record(dataclasses.replace(make_record(1), bridge_id="south"))
    assert [b["bridge_id"] for b in s.snapshot(0.0)["bridges"]] == ["north", "south"]


def test_an_older_page_of_the_history_goes_before_and_leaves_the_newest_pass_latest():
    s = DashboardState()
    for seq in (5, 6):  # the first page: the newest records
        s.add_record(make_record(seq, 0.99))
    s.add_record(make_record(2, 0.97))  # then an older page
    view = s.snapshot(0.0)["bridges"][0]
    assert view["trend"]["sequence"] == [2, 5, 6] and view["trend"]["x"] == sorted(view["trend"]["x"])
    assert view["latest"]["sequence"] == 6 and view["latest"]["state"] == "consistent"
    assert view["trend"]["records"] == 3


class _Route:
    """A route as ``route.load_route`` gives it, reduced to what the state reads."""

    def __init__(self, *bridges):
        from bridge_monitor.route import Bridge, Route

        self.route = Route("ring", "route", tuple(Bridge(i, n, 100.0 * k, 30.0, 3) for k, (i, n) in enumerate(bridges)))


def test_the_route_lists_its_bridges_by_name_in_its_order_before_any_record():
    route = _Route(("south", "South viaduct"), ("A", "River crossing")).route
    s = DashboardState(route=route)
    s.add_record(make_record(1, bridge="other"))
    views = s.snapshot(0.0)["bridges"]
    assert [(v["bridge_id"], v["name"], v["on_route"]) for v in views] == [
        ("south", "South viaduct", True), ("A", "River crossing", True), ("other", "other", False)]
    assert views[0]["latest"] is None and views[0]["trend"]["records"] == 0
    assert s.snapshot(0.0)["route"] == "ring"


def test_the_default_bridge_reads_as_a_name():
    s = DashboardState()
    s.add_record(make_record(1, bridge="bridge"))  # records.DEFAULT_BRIDGE_ID: a pass without a route
    assert s.snapshot(0.0)["bridges"][0]["name"] == "Bridge"


def test_a_bridge_not_on_the_route_is_one_line():
    from bridge_monitor.errors import InputError

    s = DashboardState(route=_Route(("A", "River crossing"), ("B", "Canal")).route)
    assert s.bridge_view("B")["name"] == "Canal"
    with pytest.raises(InputError, match=r"^route 'ring': no bridge with id 'C' \(ids: A, B\)$"):
        s.bridge_view("C")
    with pytest.raises(InputError, match=r"^no bridge with id 'C' \(known: none\)$"):
        DashboardState().bridge_view("C")
