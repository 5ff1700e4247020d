"""A recorder SIGKILLed mid-pass (a power cut): the bag is readable up to its last complete chunk by this
project's reader and by the ``mcap`` package, ``bridge-monitor bag repair`` rewrites it as a complete bag
(metadata.yaml, CRCs) and says what was lost, and ``assess`` gives the first pass's MAC from it. Before:
no metadata.yaml, the ``mcap`` reader failed on the file and ``assess`` refused ("no bridge geometry")."""

import json
import signal
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader
from support.cli import run_cli_process
from support.rosproc import kill, start_node, stop

from bridge_monitor.rosbag_io import open_bag

GOLDEN = json.loads((Path(__file__).with_name("golden.json")).read_text())
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _stream_messages(f: Path, validate: bool) -> tuple[int, list[int], str | None]:
    """Messages the ``mcap`` package's StreamReader reads before the file ends or breaks, and the chunk CRCs."""
    n, why = 0, None
    try:
        for rec in StreamReader(str(f), validate_crcs=validate).records:
            n += isinstance(rec, Message)
    except Exception as exc:  # the unfinished chunk at the end of a killed file
        why = f"{type(exc).__name__}: {exc}"
    crcs = []
    try:
        crcs = [r.uncompressed_crc for r in StreamReader(str(f), emit_chunks=True).records if isinstance(r, Chunk)]
    except Exception:
        pass
    return n, crcs, why


@pytest.fixture(scope="module")
def killed_bag(tmp_path_factory):
    """Recorder of the intact scenario, SIGKILLed while the simulator publishes the second pass."""
    bag = tmp_path_factory.mktemp("killed") / "rec"
    rec = start_node("recorder", bag=str(bag), vehicle_count=4, scenario="intact")
    sim = None
    try:
        sim = start_node("simulator", scenario="intact", passes=2, rate_factor=1.0, min_subscribers=1)
        open_file = bag / "rec_0" / "rec_0.mcap"
        end = time.monotonic() + 90
        while time.monotonic() < end and not (open_file.exists() and open_file.stat().st_size > 3_500_000):
            time.sleep(0.05)  # one pass is about 2.6 MB: this is inside the second one
        assert open_file.exists() and open_file.stat().st_size > 3_500_000, stop(rec)[2]
        rec.send_signal(signal.SIGKILL)
        rec.wait(10)
    finally:
        kill(rec)
        if sim is not None:
            kill(sim)
    return bag


def test_killed_bag_is_readable_to_its_last_chunk_by_both_readers(killed_bag):
    assert not (killed_bag / "metadata.yaml").exists()
    b = open_bag(killed_bag)
    ours = sum(1 for _ in b.messages())
    assert b.stopped and ours > 76_212  # the first pass (76 212 messages) and part of the second
    theirs, _, why = _stream_messages(b.files[0], validate=False)
    assert theirs == ours and why is not None  # same messages; then the unfinished chunk


def test_bag_repair_writes_a_complete_bag_and_says_what_was_lost(killed_bag, tmp_path):
    out = tmp_path / "repaired"
    r = run_cli_process("bag", "repair", str(killed_bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    ours = sum(1 for _ in open_bag(killed_bag).messages())
    assert f": {ours} messages on 13 topics" in r.stdout and "lost: everything after" in r.stdout, r.stdout
    assert "custom data (bridge geometry) from custom_data.yaml" in r.stdout
    rep = open_bag(out)
    assert (out / "metadata.yaml").is_file() and rep.stopped is None and rep.message_count == ours
    f = rep.files[0]
    with open(f, "rb") as fh:  # the summary and footer are there: the indexed reader works
        assert sum(1 for _ in make_reader(fh).iter_messages()) == ours
    n, crcs, why = _stream_messages(f, validate=True)
    assert why is None and n == ours and crcs and all(crcs)  # every chunk has a CRC, and it matches
    again = run_cli_process("bag", "repair", str(out), "--out", str(tmp_path / "again"))
    assert again.returncode == 0 and "nothing lost" in again.stdout, again.stdout


def test_assess_works_on_the_repaired_bag(killed_bag, tmp_path):
    out = tmp_path / "repaired"
    assert run_cli_process("bag", "repair", str(killed_bag), "--out", str(out)).returncode == 0
    r = run_cli_process("assess", str(out), "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    entries = doc.get("assessments", [doc])
    assert entries[0]["mac_mean"] == pytest.approx(GOLDEN["intact"]["mac_mean"], abs=1e-9), r.stdout


def test_bag_repair_errors_are_one_line(tmp_path):
    r = run_cli_process("bag", "repair", str(tmp_path / "nope"))
    assert r.returncode == 2 and r.stderr.startswith("bridge-monitor: error: ") and r.stderr.count("\n") == 1
    (tmp_path / "exists").mkdir()
    r = run_cli_process("bag", "repair", "bags/intact", "--out", str(tmp_path / "exists"))
    assert r.returncode == 2 and "exists already" in r.stderr, r.stderr
