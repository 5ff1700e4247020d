"""Dashboard page load with a long history: N records (default 10 000) in a history database, the
dashboard node reading it, headless Debian chromium opening the page.

    nice -n 10 .venv/bin/python bench/dashboard_load.py [--records 10000] [--loads 5] [--bulk] [--postgres]
        [--history-page 2000] [--compare]

Prints the time to store the records (one transaction each, as the estimator stores them; ``--bulk``: all
in one transaction, only to build a large history quickly), the dashboard's start-up until it logs its URL
(it serves once the newest ``history_page`` records are read), the time until it has read every record
(the older pages, in the background), the snapshot's size, and per page load the time from navigation to
the first snapshot drawn (``body data-ready``, set after the trend and shapes are rendered), with the
median. Each load is a fresh page. ``--postgres``: the history on a private PostgreSQL server started for
the run (``test/support/postgres.py``: initdb in a temporary directory, a free port; fsync on).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import re
import statistics
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

URL = re.compile(r"dashboard at (http://\S+/)")
ALL_READ = re.compile(r"every record read|history \S+: \d+ records\n")
ARGS = ["--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def _records(n: int):
    from bridge_monitor.estimation import estimate
    from bridge_monitor.records.record import build_record, crossing
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    pd = simulate(load_scenario("intact")).pass_data
    rec = build_record(estimate(pd), crossing(pd))
    step = 60 * 10**9  # one pass a minute
    for k in range(n):
        mac = rec.mac_mean - 0.004 * ((k * 7919) % 13) / 13  # varied, a few below the threshold
        yield dataclasses.replace(rec, sequence=k + 1, mac_mean=mac, entry_ns=rec.entry_ns + k * step,
                                  exit_ns=rec.exit_ns + k * step,
                                  state="consistent" if mac >= rec.threshold else "deviates")


def _store(location: str, n: int, bulk: bool) -> float:
    """Store ``n`` records; the seconds it took."""
    from bridge_monitor.history import open_writer
    from bridge_monitor.history.store import INSERT_RECORD, to_row

    t = time.perf_counter()
    with open_writer(location) as w:  # creates the tables
        if not bulk:
            for r in _records(n):
                w.append(r)
    if bulk:
        sql, rows = f"INSERT INTO {INSERT_RECORD}", [to_row(r) for r in _records(n)]
        if location.startswith("postgresql://"):
            import psycopg

            with psycopg.connect(location) as conn, conn.cursor() as cur:
                cur.executemany(sql.replace("?", "%s"), rows)
        else:
            import sqlite3

            conn = sqlite3.connect(location)
            with conn:
                conn.executemany(sql, rows)
            conn.close()
    return time.perf_counter() - t


def _wait(log: Path, p, pattern: re.Pattern, timeout: float = 1800.0) -> re.Match:
    end = time.monotonic() + timeout
    while not (m := pattern.search(log.read_text())):
        if p.poll() is not None or time.monotonic() > end:
            sys.exit(f"dashboard exited or timed out: {log.read_text()}")
        time.sleep(0.05)
    return m


def _start(location: str, log: Path, page: int):
    from bridge_monitor.ros import demo

    demo.claim_domain()
    t = time.perf_counter()
    p = demo.start(demo.node_command("dashboard", {"port": 0, "history": location, "history_page": page}), log)
    url = _wait(log, p, URL).group(1)
    served = time.perf_counter() - t
    _wait(log, p, ALL_READ)
    return p, url, served, time.perf_counter() - t


def _loads(url: str, count: int) -> list[float]:
    from playwright.sync_api import sync_playwright

    times = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        for _ in range(count):
            page = browser.new_page(viewport={"width": 1300, "height": 900})
            t = time.perf_counter()
            page.goto(url)
            page.wait_for_selector('body[data-ready="1"]', timeout=60_000)
            times.append(time.perf_counter() - t)
            points = page.locator(".trend").first.get_attribute("data-points") if page.locator(".trend").count() else 0
            page.close()
        browser.close()
    print(f"trend points drawn: {points}")
    return times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=10_000)
    ap.add_argument("--loads", type=int, default=5)
    ap.add_argument("--bulk", action="store_true", help="store the records in one transaction")
    ap.add_argument("--postgres", action="store_true", help="the history on a private PostgreSQL server")
    ap.add_argument("--history-page", type=int, default=2000, help="the dashboard's history_page")
    ap.add_argument("--compare", action="store_true", help="then start it again reading every record before it "
                    "serves (history_page = --records, at most 100000: the start-up without paging)")
    a = ap.parse_args()
    if not Path("/usr/bin/chromium").exists():
        print("dashboard_load: skipped, no /usr/bin/chromium (apt-get install chromium)")
        return 0
    from bridge_monitor.ros import demo

    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        if a.postgres:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
            from support.postgres import Server, bindir

            server = Server(bindir(), durable=True)
            stack.callback(server.stop)
            server.start()
            location = server.database()
        else:
            location = str(Path(tmp) / "history.sqlite")
        took = _store(location, a.records, a.bulk)
        size = "" if a.postgres else f" ({Path(location).stat().st_size / 1e6:.1f} MB)"
        how = "in one transaction" if a.bulk else "one transaction each"
        print(f"stored {a.records} records ({how}) in {took:.1f} s{size}")
        p, url, started, everything = _start(location, Path(tmp) / "dashboard.log", a.history_page)
        try:
            print(f"dashboard served in {started:.2f} s (history_page {a.history_page}); "
                  f"every record read in {everything:.2f} s")
            with urllib.request.urlopen(url + "api/snapshot") as r:
                print(f"snapshot: {len(r.read()) / 1e3:.0f} kB")
            times = _loads(url, a.loads)
        finally:
            demo.stop([p])
        if a.compare:
            whole = min(a.records, 100_000)
            p, url, started, everything = _start(location, Path(tmp) / "dashboard2.log", whole)
            demo.stop([p])
            print(f"without paging (history_page {whole}): served in {started:.2f} s")
    print("page loads [s]: " + " ".join(f"{t:.3f}" for t in times) + f"; median {statistics.median(times):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
