"""The dashboard in a real browser over the real graph (simulator, sync, estimator with a history file).

Asserted from the DOM of the page opened with its token: the latest MAC to 4 decimals equals the offline
assessment of the same pass, the last pass's state badge equals it too, the alarm badge equals the alarm
the history core decides over the stored records, the trend has one point per valid pass, a pass with
injected laser dropouts is listed as refused with the offline core's reason, and the sync node
shows stale once it is stopped. A screenshot is saved (``DASHBOARD_SCREENSHOT=docs/img/dashboard.png``
writes the one in the docs).
"""

from __future__ import annotations

import os
import re
import signal

import pytest
from support.browser import browser_page, require_chromium
from support.dashboard import start_dashboard

from bridge_monitor.history import HistoryReader, alarm_series

pytestmark = [pytest.mark.ros, pytest.mark.browser]
PASSES = 3
TOKEN = "browser-token"


def stored_records(db):
    try:
        with HistoryReader(db) as h:
            return h.records()
    except Exception:  # not created yet
        return []


def _unindexed(reason: str) -> str:
    return re.sub(r"sample \d+", "sample #", reason)


def test_page_shows_the_live_graph(graph, offline, tmp_path):
    require_chromium()
    db = tmp_path / "history.sqlite"
    graph.start("sync")
    graph.start("estimator", {"history": str(db)})
    url = start_dashboard(graph, {"history": str(db), "stale_after": 2.0, "token": TOKEN})
    fault = tmp_path / "dropout.yaml"  # the intact scenario with 30 % laser dropouts: the estimator refuses it
    fault.write_text("name: dropout\nbridge:\n  damage: []\nsensors:\n  laser:\n    dropout: 0.3\n")
    graph.start("simulator", {"scenario": f"intact,{fault},intact,intact", "passes": PASSES + 1, "rate_factor": 0.0,
                              "min_subscribers": 1})
    _, a = offline("intact")
    _, refused = offline(str(fault))
    assert not refused.valid
    with browser_page(viewport={"width": 1300, "height": 900}) as page:
        console = []
        page.on("console", lambda m: console.append(m.text))
        page.on("pageerror", lambda e: console.append(f"page error: {e} {e.stack}"))
        page.on("response", lambda r: console.append(f"{r.status} {r.url}") if r.status != 200 else None)
        page.goto(url + f"?token={TOKEN}#bridge=bridge")  # its files and WebSocket then carry the token too
        panel = page.locator('section.bridge[data-bridge="bridge"]')
        try:
            page.wait_for_selector(f'section.bridge .trend[data-points="{PASSES}"]', timeout=90_000)
        except Exception:
            page.screenshot(path=str(tmp_path / "failed.png"), full_page=True)
            raise AssertionError(f"trend never had {PASSES} points; console: {console}\n{graph.log_text()}") from None
        page.wait_for_function("document.querySelector('.alarm-badge').dataset.state !== 'none'", timeout=10_000)
        records = stored_records(db)
        alarm = alarm_series(records)[0][-1]
        assert len(records) == PASSES + 1
        assert panel.locator(".refused tbody tr").count() == 1
        # the same gap of the same vehicle; the sample index counts from the start of the pass the sync node cut
        seq, reason = panel.locator(".refused tbody tr td").all_inner_texts()[::3]
        assert seq == "2" and _unindexed(reason) == _unindexed(refused.reason), reason
        assert panel.locator(".latest-mac").inner_text() == f"{a.mac_mean:.4f}"
        assert panel.locator(".pass-badge").inner_text() == a.state
        assert panel.locator(".sig-badge").inner_text() == "unsigned"  # no signing_key: the default
        assert panel.locator(".alarm-badge").inner_text() == alarm
        assert panel.locator(".trend-count").inner_text().startswith(f"{PASSES + 1} records, {PASSES} points")
        assert panel.locator(".mode-mac").all_inner_texts() == [f"{m:.4f}" for m in a.mac]
        assert panel.locator(".shapes .uplot").count() == len(a.mac)
        sync = page.locator('#health tr[data-node="sync: pass"]')
        assert sync.get_attribute("data-stale") == "false"
        page.screenshot(path=os.environ.get("DASHBOARD_SCREENSHOT", str(tmp_path / "dashboard.png")), full_page=True)
        graph.procs[0].send_signal(signal.SIGINT)  # the sync node goes quiet
        page.wait_for_selector('#health tr[data-node="sync: pass"][data-stale="true"]', timeout=15_000)
    assert "no valid token" not in graph.log_text()
