"""Shipped bags: golden MACs offline and live (bag_replay -> sync -> estimator over DDS), the
recorder round trip with the simulator node, and a second reader (mcap + mcap-ros2-support)."""

import collections
import json
import signal
from pathlib import Path

import pytest
from support.rosproc import Probe, kill, run_node, start_node, stop

from bridge_monitor.estimation import EstimatorConfig, estimate
from bridge_monitor.msgs import sensors as m
from bridge_monitor.rosbag_io import open_bag, read_passes
from bridge_monitor.rosbag_io import writer as w

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / "bags"
GOLDEN = json.loads((Path(__file__).with_name("golden.json")).read_text())
NAMES = sorted(GOLDEN)
MAC = "bridge_monitor/mac"


def _offline(bag):
    passes = read_passes(bag)
    return [estimate(p, EstimatorConfig(), None).mac_mean for p in passes]


def test_shipped_bags_exist_and_fit_20_mb():
    total = sum(p.stat().st_size for name in NAMES for p in (BAGS / name).iterdir())
    assert total <= 20e6
    assert set(NAMES) == {"intact", "support_fixed", "stiffness_loss", "intact_noise1"}


@pytest.mark.parametrize("name", NAMES)
def test_offline_assess_equals_golden(name):
    macs = _offline(BAGS / name)
    assert len(macs) == GOLDEN[name]["passes"] == 1
    assert macs[0] == pytest.approx(GOLDEN[name]["mac_mean"], abs=1e-9)


def _graph(bag_path, probe_topics, replay, **replay_params):
    """sync + estimator + probe; ``replay`` starts the sensor source; returns the published MAC."""
    b = open_bag(bag_path)
    geometry = {
        "vehicle_count": int(b.custom[w.KEY_VEHICLES]),
        "bridge_start": float(b.custom[w.KEY_BRIDGE_START]),
        "bridge_length": float(b.custom[w.KEY_BRIDGE_LENGTH]),
    }
    procs = [start_node("sync", **geometry), start_node("estimator")]
    probe = Probe({MAC: "std_msgs/msg/Float64", **probe_topics})
    try:
        src = replay(**replay_params)
        got = probe.wait(lambda p: MAC in p.status()["values"], timeout=90)
        stop(src, signal.SIGINT, timeout=60)
        errors = [stop(p)[2] for p in procs]
        assert got, f"no MAC received: probe {probe.status()}; sync/estimator stderr: {errors}"
        return probe.status()["values"][MAC], probe
    finally:
        for p in procs:
            kill(p)
        probe.close()


def _replayed_mac(bag):
    """The MAC of ``bag`` replayed at 2x into sync + estimator."""
    mac, _ = _graph(
        bag,
        {"/clock": m.CLOCK_TYPE},
        lambda **kw: start_node("bag_replay", **kw),
        bag=str(bag),
        rate=2.0,
        wait_for_subscribers=1,  # the sync node on every sensor topic, the probe on /clock
        delay=3.0,  # and time for sync -> estimator discovery (bridge_monitor/pass is volatile)
        linger=1.0,
    )
    return mac


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.parametrize("name", NAMES)
def test_replay_through_sync_and_estimator_equals_golden_and_offline(name):
    bag = BAGS / name
    mac = _replayed_mac(bag)
    assert mac == pytest.approx(GOLDEN[name]["mac_mean"], abs=1e-9)
    assert mac == pytest.approx(_offline(bag)[0], abs=1e-9)


@pytest.mark.slow
@pytest.mark.ros
def test_round_trip_simulator_recorder_replay(tmp_path):
    out = tmp_path / "recorded"
    rec = start_node("recorder", bag=str(out), vehicle_count=4, scenario="intact")
    try:
        res = run_node("simulator", timeout=120, scenario="intact", passes=1, rate_factor=1.0, min_subscribers=1)
        assert res.returncode == 0, res.stderr
        rc, _out, err = stop(rec, signal.SIGINT)
        assert rc == 0, err
    finally:
        kill(rec)
    recorded, direct = open_bag(out), open_bag(BAGS / "intact")
    for i in range(1, 5):
        for t in m.vehicle_topics(i).values():
            assert recorded.counts[t] == direct.counts[t]  # nothing lost
    assert _offline(out)[0] == pytest.approx(GOLDEN["intact"]["mac_mean"], abs=1e-9)
    mac = _replayed_mac(out)
    assert mac == pytest.approx(GOLDEN["intact"]["mac_mean"], abs=1e-9)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.slow
def test_mcap_package_decodes_every_message(name):
    """A reader that is not rosbags: mcap + mcap-ros2-support decode every message."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = open_bag(BAGS / name)
    counts, types = collections.Counter(), {}
    values = []
    with open(bag.files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            types[channel.topic] = schema.name
            if channel.topic == "vehicle_1/imu" and len(values) < 5:
                values.append((message.log_time, ros_msg.linear_acceleration.z, ros_msg.header.frame_id))
    assert dict(counts) == bag.counts
    assert types == bag.topics
    ours = [(t, m.decode_imu(d)[2], m.decode_imu(d)[1]) for t, _, _, d in bag.messages(topics=["vehicle_1/imu"])][:5]
    assert values == ours


#: Largest difference of a regenerated IMU value from the shipped one [m/s^2]. The simulation's linear algebra
#: (BLAS kernels chosen by the CPU) rounds differently on other processors: on an AMD EPYC the shipped bags'
#: specific forces come back within 2.2e-12 m/s^2 (last bits of ~10 m/s^2), every other byte identical.
IMU_ROUNDING = 1e-9


@pytest.mark.slow
def test_shipped_bags_regenerate(tmp_path):
    """The generation script reproduces every shipped bag: the metadata byte for byte, every message's stamp,
    topic and type, the laser and odometry messages byte for byte, the IMU values to rounding; and writing is
    deterministic (the same bag twice gives the same bytes)."""
    import filecmp
    import sys

    sys.path.insert(0, str(BAGS))
    try:
        import generate
    finally:
        sys.path.remove(str(BAGS))
    for name in NAMES:
        new = generate.generate(name, tmp_path / name)
        assert filecmp.cmp(BAGS / name / "metadata.yaml", new / "metadata.yaml", shallow=False), name
        shipped, fresh = list(open_bag(BAGS / name).messages()), list(open_bag(new).messages())
        assert [r[:3] for r in shipped] == [r[:3] for r in fresh], name
        worst = 0.0
        for (_, topic, _, a), (_, _, _, b) in zip(shipped, fresh, strict=True):
            if topic.endswith("/imu"):
                (ta, fa, va), (tb, fb, vb) = m.decode_imu(a), m.decode_imu(b)
                assert (ta, fa) == (tb, fb)
                worst = max(worst, abs(va - vb))
            else:
                assert bytes(a) == bytes(b), (name, topic)
        assert worst <= IMU_ROUNDING, (name, worst)
    again = generate.generate(NAMES[0], tmp_path / "again" / NAMES[0])
    first = tmp_path / NAMES[0]
    assert all(filecmp.cmp(first / f.name, f, shallow=False) for f in again.iterdir())
