"""rosbag_io: writing, reading, recovery and one-line errors on real rosbag2 files."""

import hashlib
import shutil

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from bridge_monitor.estimation import EstimatorConfig, estimate
from bridge_monitor.msgs import sensors as m
from bridge_monitor.pass_data import PassData, VehicleRecord, ns_to_seconds
from bridge_monitor.rosbag_io import (
    BagError,
    BagExistsError,
    BagNotFoundError,
    CorruptBagError,
    MissingTopicsError,
    NotABagError,
    UnknownMessageTypeError,
    VehicleCountError,
    open_bag,
    read_bag_passes,
    read_passes,
    write_bag,
)
from bridge_monitor.rosbag_io import writer as w
from bridge_monitor.simulation.scenario import load_scenario


@pytest.fixture(scope="module")
def intact(sim):
    """The intact scenario and its pass (from the session's cache)."""
    return load_scenario("intact", overrides=[]), sim("intact").pass_data


@pytest.fixture(scope="module")
def bag(intact, tmp_path_factory):
    sc, pd = intact
    return write_bag(tmp_path_factory.mktemp("b") / "intact", sc, [pd])


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_bag_layout_metadata_and_qos(bag, intact):
    sc, pd = intact
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["custom_data"][w.KEY_SCENARIO] == sc.to_yaml()
    assert info["custom_data"][w.KEY_VEHICLES] == str(pd.vehicle_count)
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == {"/clock"} | {t for i in range(1, 5) for t in m.vehicle_topics(i).values()}
    assert topics["vehicle_1/imu"]["message_count"] == len(pd.vehicles[0])
    qos = topics["vehicle_2/laser"]["topic_metadata"]["offered_qos_profiles"][0]
    assert (qos["reliability"], qos["history"], qos["depth"]) == ("reliable", "keep_last", w.SENSOR_QOS_DEPTH)
    with Reader(bag) as r:  # rosbags itself reads it; chunks are zstd-compressed
        assert r.message_count == 13 * len(pd.vehicles[0])
        assert r.storage.storages[0].chunks[0].compression == "zstd"


def test_messages_are_the_sensor_stream_in_order(bag, intact):
    _, pd = intact
    expected = list(m.sensor_stream(pd))
    got = list(open_bag(bag).messages())
    assert len(got) == len(expected)
    assert all(g[0] == e[0] and g[1] == e[1] and bytes(g[3]) == e[3] for g, e in zip(got, expected, strict=True))
    b = open_bag(bag)
    b.sequential.clear()  # the rosbags path gives the same sequence
    assert [(x[0], x[1]) for x in b.messages()] == [(e[0], e[1]) for e in expected]


def test_deterministic_bytes(intact, tmp_path):
    sc, pd = intact
    a = write_bag(tmp_path / "a" / "bag", sc, [pd])
    b = write_bag(tmp_path / "b" / "bag", sc, [pd])
    assert _sha(a / "bag.mcap") == _sha(b / "bag.mcap")
    assert _sha(a / "metadata.yaml") == _sha(b / "metadata.yaml")
    with pytest.raises(BagExistsError):
        write_bag(a, sc, [pd])


def test_offline_passes_equal_direct(bag, intact):
    _, pd = intact
    passes = read_passes(bag, vehicle_count=4)
    assert len(passes) == 1
    got = estimate(passes[0], EstimatorConfig(), None).to_dict()["mac"]
    ref = estimate(pd, EstimatorConfig(), None).to_dict()["mac"]
    assert np.allclose(got, ref, rtol=0, atol=1e-9)  # the bag pass is the sync window of the full record


@pytest.mark.slow
def test_two_passes_are_shifted_and_both_read(intact, tmp_path):
    sc, pd = intact
    bag = write_bag(tmp_path / "two", sc, [pd, pd])
    starts = [int(x) for x in open_bag(bag).custom[w.KEY_PASS_STARTS].split(",")]
    assert starts[1] > starts[0]
    res = read_bag_passes(bag)
    assert len(res.passes) == 2 and not res.refused
    macs = [estimate(p, EstimatorConfig(), None).mac_mean for p in res.passes]
    assert macs[0] == pytest.approx(macs[1], abs=1e-9)


def test_sqlite3_bags_are_read(intact, tmp_path):
    sc, pd = intact
    bag = write_bag(tmp_path / "sq", sc, [pd], storage="sqlite3")
    assert (bag / "sq.db3").is_file()
    assert len(read_passes(bag)) == 1


def test_truncated_bag_reads_what_is_there_and_refuses_the_pass(bag, tmp_path):
    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    f = cut / "intact.mcap"
    data = f.read_bytes()
    f.write_bytes(data[: len(data) * 6 // 10])
    b = open_bag(cut)
    assert b.damaged
    msgs = list(b.messages())
    assert 0 < len(msgs) < open_bag(bag).message_count
    assert "byte" in b.stopped and "last message at t=" in b.stopped
    res = read_bag_passes(cut)
    assert not res.passes and len(res.refused) == 1
    assert "incomplete" in res.refused[0].reason
    warnings = []
    with pytest.raises(BagError, match="no complete pass"):
        read_passes(cut, warn=warnings.append)
    assert any("damaged" in x for x in warnings) and any("refused" in x for x in warnings)


def test_recorder_style_bag_without_metadata_is_read(bag, tmp_path):
    d = tmp_path / "nometa"
    d.mkdir()
    data = (bag / "intact.mcap").read_bytes()
    (d / "x_0.mcap").write_bytes(data[: len(data) // 2])
    b = open_bag(d)
    assert len(list(b.messages())) > 0 and b.stopped


def _one_line(exc):
    text = str(exc)
    assert text and "\n" not in text
    return text


def test_bad_input_errors(bag, tmp_path):
    with pytest.raises(BagNotFoundError) as e:
        open_bag(tmp_path / "nope")
    assert "does not exist" in _one_line(e.value)
    (tmp_path / "empty").mkdir()
    with pytest.raises(NotABagError) as e:
        open_bag(tmp_path / "empty")
    _one_line(e.value)
    (tmp_path / "t.txt").write_text("x")
    with pytest.raises(NotABagError):
        open_bag(tmp_path / "t.txt")
    junk = tmp_path / "junk"
    shutil.copytree(bag, junk)
    (junk / "intact.mcap").write_bytes(b"this is not an mcap file at all")
    with pytest.raises(CorruptBagError) as e:
        open_bag(junk)
    assert "bad magic" in _one_line(e.value)
    head = tmp_path / "head"
    shutil.copytree(bag, head)
    (head / "intact.mcap").write_bytes((bag / "intact.mcap").read_bytes()[:20])
    with pytest.raises(CorruptBagError):
        open_bag(head)
    meta = tmp_path / "meta"
    shutil.copytree(bag, meta)
    (meta / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    with pytest.raises(CorruptBagError):
        open_bag(meta)
    with pytest.raises(VehicleCountError) as e:
        read_passes(bag, vehicle_count=5)
    assert "4 vehicles" in _one_line(e.value)


def _write_raw(path, topics):
    """A bag with arbitrary (topic, type) connections and one message each."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as wr:
        for topic, typ in topics:
            c = wr.add_connection(topic, typ, typestore=m.TYPESTORE)
            msg = m.TYPESTORE.types[typ]() if typ == "std_msgs/msg/Empty" else None
            data = m.encode_clock(1) if msg is None else m.TYPESTORE.serialize_cdr(msg, typ)
            wr.write(c, 1, data)
    return path


def test_missing_topics_and_wrong_types(tmp_path):
    b = _write_raw(tmp_path / "only_clock", [("/clock", m.CLOCK_TYPE)])
    with pytest.raises(MissingTopicsError, match="no vehicle"):
        open_bag(b).convoy()
    b = _write_raw(tmp_path / "partial", [("vehicle_1/imu", m.IMU_TYPE), ("vehicle_1/odom", m.ODOM_TYPE)])
    with pytest.raises(MissingTopicsError, match="vehicle_1/laser"):
        open_bag(b).convoy()
    b = _write_raw(tmp_path / "wrongtype", [("vehicle_1/imu", "std_msgs/msg/Empty")])
    with pytest.raises(UnknownMessageTypeError, match="std_msgs/msg/Empty"):
        open_bag(b).convoy()


def test_hand_made_pass_needs_geometry(tmp_path):
    ns = np.arange(10) * 1_000_000
    rec = VehicleRecord(ns_to_seconds(ns), np.full(10, 9.8), np.full(10, 0.5), np.arange(10) * 0.01, np.ones(10))
    bag = write_bag(tmp_path / "g", None, [PassData((rec,), 20.0, 30.0)])
    res = read_bag_passes(bag)  # geometry from the metadata; the vehicle never reaches the bridge
    assert not res.passes and not res.refused
