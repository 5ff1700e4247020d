"""Reading a history one bounded page at a time (``Queries.records_page``), on SQLite and on PostgreSQL: every
record exactly once, newest first, also when records share an exit time, and the cursor ends the pages."""

from __future__ import annotations

import dataclasses

import pytest
from support.records import make_record

from bridge_monitor.history import open_reader, open_writer


def _stored(location) -> list:
    """23 records: exit times 1..20 s, three of them twice (another pass leaving at the same instant)."""
    records = [make_record(k, 0.99 - 1e-4 * k, bridge="A" if k % 2 else "B") for k in range(1, 21)]
    records += [dataclasses.replace(make_record(k, 0.9, bridge="C"), exit_ns=make_record(k).exit_ns)
                for k in (4, 9, 15)]
    with open_writer(location) as w:
        for r in records:
            assert w.append(r)
    return records


def _paged(location, size: int) -> tuple[list, int]:
    out, pages, cursor = [], 0, None
    with open_reader(location) as db:
        while True:
            page, cursor = db.records_page(size, cursor)
            assert len(page) <= size
            out += page
            pages += 1
            if cursor is None:
                return out, pages


@pytest.fixture(params=["sqlite", "postgresql"])
def location(request, tmp_path):
    return str(tmp_path / "h.sqlite") if request.param == "sqlite" else request.getfixturevalue("pg_url")


@pytest.mark.parametrize("size", [1, 5, 23, 100])
def test_pages_give_every_record_once_newest_first(location, size):
    stored = _stored(location)
    got, pages = _paged(location, size)
    with open_reader(location) as db:
        assert db.count() == len(stored) == 23
        in_time_order = db.records()
    assert got == in_time_order[::-1]  # the same records as the full read, newest first
    assert [r.exit_ns for r in got] == sorted((r.exit_ns for r in stored), reverse=True)
    # a full last page needs one more (empty) query to know it was the last
    assert pages == 23 // size + 1


def test_pages_of_one_bridge(location):
    stored = _stored(location)
    with open_reader(location) as db:
        first, cursor = db.records_page(4, bridge="C")
        assert [r.sequence for r in first] == [15, 9, 4] and cursor is None  # a short page: the last
        page, cursor = db.records_page(3, bridge="A")
        older, _ = db.records_page(3, cursor, bridge="A")
    a = sorted((r for r in stored if r.bridge_id == "A"), key=lambda r: r.exit_ns, reverse=True)
    assert page == a[:3] and older == a[3:6]
