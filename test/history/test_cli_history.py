"""``assess --history`` and ``bridge-monitor history``: the stored records are the assess JSON; bad input exits 2."""

from __future__ import annotations

import json

import pytest
from support.cli import run_cli

from bridge_monitor.history import HistoryReader
from bridge_monitor.records.record import FORMAT, AssessmentRecord


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """Two assess --history runs into one database: intact (3 passes, noise) and support_fixed (1 pass)."""
    path = tmp_path_factory.mktemp("h") / "history.sqlite"
    outputs = []
    for argv in (["--passes", "3", "--set", "sensors.noise=0.002", "--bridge-id", "b1"],
                 ["--scenario", "support_fixed", "--bridge-id", "b2"]):
        code, out, err = run_cli("assess", "--simulate", "--json", "--history", path, *argv)
        assert code == 0, err
        outputs.append(json.loads(out))
    return path, outputs


def _record_fields(entry: dict) -> dict:
    return {k: entry[k] for k in AssessmentRecord.__dataclass_fields__} | {"format": entry["format"],
                                                                          "stamp_ns": entry["stamp_ns"]}


def test_assess_json_carries_the_record_and_keeps_todays_keys(stored):
    _, (multi, single) = stored
    for entry in [*multi["passes"], single]:
        assert entry["format"] == FORMAT and entry["stamp_ns"] == entry["exit_ns"] > entry["entry_ns"]
        for key in ("valid", "state", "mac_mean", "mac", "positions_m", "mode_shapes", "baseline", "threshold",
                    "sequence", "vehicles", "method", "baseline_id", "threshold_source", "window"):
            assert key in entry
        AssessmentRecord.from_dict(_record_fields(entry))  # a complete, valid record
    assert [e["bridge_id"] for e in multi["passes"]] == ["b1"] * 3 and single["bridge_id"] == "b2"


def test_history_json_equals_the_assess_json(stored):
    path, (multi, single) = stored
    code, out, _ = run_cli("history", str(path), "--json")
    assert code == 0
    doc = json.loads(out)
    want = sorted([_record_fields(e) for e in [*multi["passes"], single]], key=lambda d: (d["exit_ns"]))
    got = sorted(doc["records"], key=lambda d: d["exit_ns"])
    assert sorted(got, key=json.dumps) == sorted(want, key=json.dumps)
    assert set(doc["alarm"]) == {"b1", "b2"}


def test_history_filters_and_text(stored):
    path, (_, single) = stored
    code, out, _ = run_cli("history", str(path), "--bridge", "b2", "--json")
    assert code == 0 and [r["bridge_id"] for r in json.loads(out)["records"]] == ["b2"]
    late = single["exit_ns"] / 1e9 + 1.0  # every pass left the bridge before this stamp
    code, out, _ = run_cli("history", str(path), "--since", str(late), "--json")
    assert code == 0 and json.loads(out)["records"] == []
    code, out, _ = run_cli("history", str(path), "--since", "1970-01-01T00:00:00Z", "--json")
    assert len(json.loads(out)["records"]) == 4
    code, out, _ = run_cli("history", str(path))
    assert code == 0 and "bridge b1: 3 records" in out and "bridge b2: 1 records" in out


def test_history_plot(stored, tmp_path):
    path, _ = stored
    png = tmp_path / "trend.png"
    code, _, _ = run_cli("history", str(path), "--plot", str(png))
    from PIL import Image

    assert code == 0
    with Image.open(png) as im:
        assert im.size[0] == 1260 and im.size[1] > 600  # two bridges, one panel each


def test_store_twice_adds_nothing(stored):
    path, _ = stored
    before = len(HistoryReader(path).records())
    code, _, _ = run_cli("assess", "--simulate", "--scenario", "support_fixed", "--bridge-id", "b2",
                               "--history", str(path))
    assert code == 0 and len(HistoryReader(path).records()) == before


@pytest.mark.parametrize("argv, message", [
    (["history", "{tmp}/missing.sqlite"], "no such file"),
    (["history", "{tmp}/text.sqlite"], "not an SQLite database"),
    (["history", "{tmp}/corrupt.sqlite"], "not a readable history database"),
    (["history", "{db}", "--since", "yesterday-ish"], "--since 'yesterday-ish' is neither"),
    (["history", "{db}", "--since", "-3"], "--since '-3'"),
    (["assess", "--simulate", "--history", "{tmp}/text.sqlite"], "not an SQLite database"),
    (["assess", "--simulate", "--history", "{tmp}/nodir/h.sqlite"], "cannot open for writing"),
])
def test_bad_input_is_one_line_exit_2(stored, tmp_path, argv, message):
    (tmp_path / "text.sqlite").write_text("bridge,mac\nb1,0.99\n")
    (tmp_path / "corrupt.sqlite").write_bytes(b"SQLite format 3\x00" + bytes(range(256)) * 16)
    argv = [a.format(tmp=tmp_path, db=stored[0]) for a in argv]
    code, _, err = run_cli(*argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("bridge-monitor: error: ") and message in lines[0], err


def test_history_names_the_default_bridge_once(tmp_path):
    """Records stored without a bridge id carry the default id "bridge": the text says so, not "bridge bridge"."""
    path = tmp_path / "h.sqlite"
    code, out, err = run_cli("assess", "--simulate", "--json", "--history", path)
    assert code == 0, err
    assert json.loads(out)["bridge_id"] == "bridge"
    code, out, _ = run_cli("history", str(path))
    assert code == 0 and "bridge bridge" not in out
    assert out.startswith("the bridge (id 'bridge'): 1 records, alarm ")
