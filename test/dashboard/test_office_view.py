"""The office view of a route in Debian's chromium: the dashboard's web server (in-process, no ROS) over a
state with a route of two bridges, one in alarm. The first page lists both by name in the route's order
with their alarm, last pass state and time and a small MAC trend; each opens its own view, whose trend
has a time axis in dates; a bridge not on the route is one line, on the page and at /api/bridge/ID."""

from __future__ import annotations

import dataclasses
import os
import urllib.error
import urllib.request
from datetime import datetime, timezone

import pytest
from support.browser import browser_page, require_chromium
from support.records import make_record

from bridge_monitor.dashboard.state import DashboardState, read_page
from bridge_monitor.dashboard.web import WebServer
from bridge_monitor.history import HistoryWriter
from bridge_monitor.route import Bridge, Route

pytestmark = pytest.mark.browser
DAY_NS = 86_400 * 10**9
START_NS = int(datetime(2026, 3, 2, 8, 0, tzinfo=timezone.utc).timestamp()) * 10**9  # a wall-clock stamp


def _record(bridge: str, k: int, mac: float):
    r = make_record(k + 1, mac, bridge=bridge)
    return dataclasses.replace(r, entry_ns=START_NS + k * DAY_NS, exit_ns=START_NS + k * DAY_NS + 5 * 10**9)


def _server(state, db) -> WebServer:
    """The dashboard's web server over ``state``, its stored records read from ``db`` as the node serves
    /api/records (read_page, then the state's rows)."""
    def page(bridge_id, before, limit):
        return state.records_page(bridge_id, *read_page(db, bridge_id, before, limit))

    return WebServer(lambda: state.snapshot(0.0), lambda: state.health(0.0), "127.0.0.1", 0,
                     bridge_view=state.bridge_view, records_page=page)


@pytest.fixture
def served(tmp_path):
    route = Route("ring_road", "route", (Bridge("B", "Canal bridge", 10.0, 30.0, 3),
                                         Bridge("A", "River crossing", 100.0, 30.0, 3)))
    state = DashboardState(route=route)
    db = tmp_path / "history.sqlite"
    with HistoryWriter(db) as w:
        for k in range(6):  # six days: A healthy, B falling below the threshold (0.985) from day 4 on
            for r in (_record("A", k, 0.995), _record("B", k, 0.995 if k < 3 else 0.95)):
                state.add_record(r)
                w.append(r)
        for k in range(6, 60):  # older passes of B in the store only (the dashboard's state has the newest)
            w.append(dataclasses.replace(_record("B", -k, 0.99), sequence=100 + k))
    state.set_alarms({"A": {"state": "consistent", "sequence": "6"}, "B": {"state": "deviates", "sequence": "6"}})
    web = _server(state, db)
    port = web.start()
    yield f"http://127.0.0.1:{port}/"
    web.stop()


def test_stored_records_are_paged_on_demand_and_a_bad_cursor_is_one_line(served):
    import json

    with urllib.request.urlopen(served + "api/records/B?limit=40") as r:
        first = json.loads(r.read())
    assert len(first["records"]) == 40 and first["records"][0]["sequence"] == 6
    with urllib.request.urlopen(served + f"api/records/B?limit=40&before={first['next']}") as r:
        rest = json.loads(r.read())
    assert len(rest["records"]) == 20 and rest["next"] is None
    times = [x["stamp"] for x in first["records"] + rest["records"]]
    assert times == sorted(times, reverse=True)
    for query, status, text in (("before=12x", 400, "400: before='12x': not a page cursor EXIT_NS:ID\n"),
                                ("limit=0", 400, "400: limit must be 1..500\n")):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(served + "api/records/B?" + query)
        assert err.value.code == status and err.value.read().decode() == text


def test_a_bridge_not_on_the_route_is_a_404_of_one_line(served):
    with urllib.request.urlopen(served + "api/bridge/A") as r:
        assert r.status == 200
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(served + "api/bridge/C")
    assert err.value.code == 404
    assert err.value.read().decode() == "404: route 'ring_road': no bridge with id 'C' (ids: B, A)\n"


def test_the_first_page_lists_the_route_and_each_bridge_opens_its_view(served, tmp_path):
    require_chromium()
    with browser_page(viewport={"width": 1300, "height": 900}) as page:
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(served)
        page.wait_for_selector('body[data-ready="1"]')
        rows = page.locator("#route-table tbody tr")
        assert rows.count() == 2
        assert page.locator("#route-name").inner_text() == "Route ring_road"
        names = [rows.nth(i).locator(".bridge-link").inner_text() for i in range(2)]
        assert names == ["Canal bridge", "River crossing"]
        canal, river = rows.nth(0), rows.nth(1)
        assert canal.locator(".row-alarm").inner_text() == "deviates" and river.locator(".row-alarm").inner_text() \
            == "consistent"
        assert canal.locator(".row-pass").inner_text() == "deviates" and river.locator(".row-pass").inner_text() \
            == "consistent"
        assert canal.locator(".row-time").inner_text() == "2026-03-07T08:00:05Z"  # the sixth day's exit
        assert canal.locator(".row-mac").inner_text() == "0.9500"
        assert canal.locator(".spark").get_attribute("data-points") == "6"
        assert page.locator("section.bridge:visible").count() == 0
        page.screenshot(path=os.environ.get("OFFICE_SCREENSHOT", str(tmp_path / "office.png")), full_page=True)

        canal.locator(".bridge-link").click()
        view = page.locator('section.bridge[data-bridge="B"]')
        view.wait_for(state="visible")
        assert page.locator("#overview").is_hidden() and page.locator("section.bridge:visible").count() == 1
        assert view.locator(".bridge-name").inner_text() == "Canal bridge"
        assert view.locator(".alarm-badge").inner_text() == "deviates"
        trend = view.locator(".trend")
        assert trend.get_attribute("data-points") == "6" and trend.get_attribute("data-axis") == "time"
        # the x axis' tick labels (drawn on the canvas; the page keeps their texts) are dates within the six days
        ticks = trend.get_attribute("data-ticks").split("|")
        days = {t.split("\n")[0] for t in ticks}
        assert len(ticks) >= 3 and days <= {f"2026-03-0{d}" for d in range(2, 8)} and len(days) >= 3, ticks
        # the stored records, a page of 50 at a time on demand: 6 + 54 of B in the store
        older = view.locator("button.older")
        older.click()
        page.wait_for_selector('section.bridge[data-bridge="B"] .stored[data-rows="50"]')
        first = view.locator(".stored tbody tr").first.locator("td").all_inner_texts()
        assert first[:4] == ["6", "2026-03-07T08:00:05Z", "deviates", "0.9500"]
        older.click()
        page.wait_for_selector('section.bridge[data-bridge="B"] .stored[data-rows="60"]')
        assert older.inner_text() == "no older records" and older.is_disabled()
        page.screenshot(path=os.environ.get("BRIDGE_SCREENSHOT", str(tmp_path / "bridge.png")), full_page=True)

        page.goto(served + "#bridge=C")
        page.wait_for_selector('body[data-view="missing"]')
        assert page.locator("#no-bridge").inner_text() == "no bridge with id 'C' on this route (ids: B, A)"
        page.goto(served + "#")
        page.wait_for_selector('body[data-view="overview"]')
    assert errors == []


def test_the_default_bridge_reads_as_a_name(tmp_path):
    require_chromium()
    state = DashboardState()
    state.add_record(make_record(1, 0.99, bridge="bridge"))
    web = WebServer(lambda: state.snapshot(0.0), lambda: state.health(0.0), "127.0.0.1", 0)
    url = f"http://127.0.0.1:{web.start()}/"
    try:
        with browser_page() as page:
            page.goto(url + "#bridge=bridge")
            page.wait_for_selector('body[data-view="bridge"]')
            assert page.locator("section.bridge .bridge-name").inner_text() == "Bridge"
            assert page.locator(".bridge-link").inner_text() == "Bridge"
            # a simulated pass's stream stamp is not a date: the axis says stream time
            assert page.locator("section.bridge .trend").get_attribute("data-axis") == "stream"
    finally:
        web.stop()


def test_the_bridge_view_shows_f1_and_speed_beside_the_mac_where_the_record_has_them(tmp_path):
    require_chromium()
    state = DashboardState()
    db = tmp_path / "history.sqlite"
    old = _record("A", 0, 0.995)  # as stored before records carried f1 and speed
    new = dataclasses.replace(_record("A", 1, 0.996), method="frequency", f1_hz=3.98125, speed_mps=10.04)
    plain = _record("B", 0, 0.99)
    with HistoryWriter(db) as w:
        for r in (old, new, plain):
            state.add_record(r)
            w.append(r)
    assert state.bridge_view("A")["latest"]["f1_hz"] == 3.98125 and state.bridge_view("B")["latest"]["f1_hz"] is None
    web = _server(state, db)
    url = f"http://127.0.0.1:{web.start()}/"
    try:
        with browser_page() as pg:
            pg.goto(url + "#bridge=A")
            view = pg.locator('section.bridge[data-bridge="A"]')
            view.wait_for(state="visible")
            assert view.locator(".latest-mac").inner_text() == "0.9960"
            assert view.locator(".f1-figure").is_visible() and view.locator(".latest-f1").inner_text() == "3.981"
            assert view.locator(".latest-speed").inner_text() == "10.04"
            view.locator("button.older").click()
            pg.wait_for_selector('section.bridge[data-bridge="A"] .stored[data-rows="2"]')
            rows = view.locator(".stored tbody tr")
            assert rows.nth(0).locator("td").all_inner_texts()[3:5] == ["0.9960", "3.981"]
            assert rows.nth(1).locator("td").all_inner_texts()[3:5] == ["0.9950", "–"]  # no f1 stored: a dash
            pg.goto(url + "#bridge=B")
            other = pg.locator('section.bridge[data-bridge="B"]')
            other.wait_for(state="visible")
            assert other.locator(".f1-figure").is_hidden() and other.locator(".speed-figure").is_hidden()
    finally:
        web.stop()
