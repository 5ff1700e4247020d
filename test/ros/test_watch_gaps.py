"""`watch` reports the pass sequences that never arrived (they are consecutive, so a gap is a loss)."""

import io
import json

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from bridge_monitor.ros.watch import WatchNode, missing_before


def test_missing_before_is_the_range_between_the_highest_seen_and_the_new_one():
    assert missing_before(None, 7) is None  # nothing seen yet: no gap to know of
    assert missing_before(5, 6) is None and missing_before(5, 5) is None and missing_before(9, 3) is None
    assert missing_before(5, 9) == (6, 8)
    assert missing_before(5, "abc") is None


def _estimate(seq: int) -> DiagnosticArray:
    values = {"sequence": str(seq), "state": "consistent", "mac_mean": "0.99", "mac_mode_1": "0.99"}
    st = DiagnosticStatus(name="estimator: estimate", level=DiagnosticStatus.OK, message="x",
                          values=[KeyValue(key=k, value=v) for k, v in values.items()])  # fmt: skip
    return DiagnosticArray(status=[st])


@pytest.mark.ros
@pytest.mark.parametrize("as_json", [True, False])
def test_watch_prints_one_missing_line_per_gap(probe, as_json):
    out = io.StringIO()
    node = WatchNode("/", as_json=as_json, out=out)
    try:
        for seq in (1, 2, 2, 6, 7, 9):  # 2 repeated (a periodic status), 3-5 and 8 lost
            node._on_diag(_estimate(seq))
            node.scenarios[seq] = "intact"
            node._flush()
    finally:
        node.destroy_node()
    lines = out.getvalue().splitlines()
    if as_json:
        recs = [json.loads(x) for x in lines]
        assert [r.get("sequence", (r.get("first"), r.get("last"))) for r in recs] == [1, 2, (3, 5), 6, 7, (8, 8), 9]
        assert [r["count"] for r in recs if r["kind"] == "missing"] == [3, 1]
    else:
        assert [x for x in lines if "MISSING" in x] == ["pass 3-5  MISSING  no result received (3 pass(es))",
                                                         "pass 8  MISSING  no result received (1 pass(es))"]


def _run_estimate(run: str, seq: int) -> DiagnosticArray:
    arr = _estimate(seq)
    arr.status[0].values.append(KeyValue(key="run_id", value=run))
    return arr


@pytest.mark.ros
def test_watch_counts_missing_passes_per_run(probe):
    """A restarted sync node numbers its passes from 1 in a new run: watch prints them (before, they were
    hidden as seen, and a gap of thousands could be reported), and the passes missing at the start of the
    new run are reported as that run's."""
    out = io.StringIO()
    node = WatchNode("/", as_json=True, out=out)
    try:
        for run, seq in (("aaaa", 1), ("aaaa", 2), ("aaaa", 3), ("bbbb", 1), ("bbbb", 2), ("bbbb", 2),
                         ("cccc", 3), ("cccc", 4), ("aaaa", 3)):  # a repeated status of the first run
            node._on_diag(_run_estimate(run, seq))
            node.scenarios[seq] = "intact"
            node._flush()
    finally:
        node.destroy_node()
    recs = [json.loads(x) for x in out.getvalue().splitlines()]
    got = [(r["run_id"], r.get("sequence", (r.get("first"), r.get("last")))) for r in recs]
    assert got == [("aaaa", 1), ("aaaa", 2), ("aaaa", 3), ("bbbb", 1), ("bbbb", 2), ("cccc", (1, 2)), ("cccc", 3),
                   ("cccc", 4)]
