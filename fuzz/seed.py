"""Write the seed bag and the seed corpus from real inputs (run from the repo root).

    .venv/bin/python fuzz/seed.py

Seeds: the first pass of bags/intact (every 25th sample, so it stays small) as a pass message,
with and without a bridge id and an epoch stamp origin, and of its first 3 vehicles; the first
Imu/Range/Odometry messages of bags/intact; the record and the baseline (format 1, and format 2
learned from intact and intact_noise1) of the full pass's assessment; the seed bag (the intact
scenario's simulated run at 20 Hz, written by write_bag) for the MCAP and metadata targets, its
metadata.yaml then cut to the fields the reader uses (topics and scenario dropped: PyYAML takes
23 ms for the full 10 kB file, 1.8 ms for the cut one, so the bag target spends its time in the
MCAP); the shipped scenarios and config/route_example.yaml.
Corpus files are named ``seed-<what>``; inputs the fuzzer found are named ``crash-<what>``.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from bridge_monitor.estimation import estimate  # noqa: E402
from bridge_monitor.estimation.baseline import learn_baseline, save_baseline, save_learned_baseline  # noqa: E402
from bridge_monitor.msgs import pass_message, record_message  # noqa: E402
from bridge_monitor.msgs import sensors as messages  # noqa: E402
from bridge_monitor.pass_data import PassData, VehicleRecord  # noqa: E402
from bridge_monitor.records.record import build_record, crossing  # noqa: E402
from bridge_monitor.rosbag_io import open_bag, read_passes, write_bag  # noqa: E402
from bridge_monitor.simulation import simulate  # noqa: E402
from bridge_monitor.simulation.scenario import load_scenario  # noqa: E402
from fuzz.targets import CORPUS, SEED_BAG  # noqa: E402

EVERY = 25  # decimation of the real pass: 1 kHz -> 40 Hz
EVERY_BAG = 50  # the seed bag's: 20 Hz (at 10 Hz the sync logic calls a 1 m odometry step a jump)
EPOCH_NS = 1_765_000_000 * 10**9


def _decimated(p: PassData, every: int = EVERY) -> PassData:
    recs = tuple(VehicleRecord(*(getattr(v, f)[::every] for f in ("stamps", "specific_force", "laser_range",
                                                                     "distance", "speed"))) for v in p.vehicles)
    return dataclasses.replace(p, vehicles=recs)


def _put(target: str, name: str, data: bytes) -> None:
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / f"seed-{name}").write_bytes(data)


def _sensor_seeds(bag_dir: Path) -> None:
    bag = open_bag(bag_dir)
    wanted = {messages.vehicle_topics(i)[k]: k for i in (1, 4) for k in ("imu", "laser", "odom")}
    seen = set()
    for _t, topic, _typ, data in bag.messages(topics=wanted):
        if topic not in seen:
            seen.add(topic)
            target = {"imu": "imu", "laser": "range", "odom": "odom"}[wanted[topic]]
            _put(target, topic.replace("/", "_").strip("_"), bytes(data))
        if len(seen) == len(wanted):
            break
    _put("imu", "epoch", messages.encode_imu(EPOCH_NS + 123, 2, 9.81))
    _put("range", "epoch", messages.encode_range(EPOCH_NS + 123, 2, 0.3))
    _put("odom", "epoch", messages.encode_odom(EPOCH_NS + 123, 2, 12.5, 10.0))


def _pass_seeds(full: PassData) -> PassData:
    small = _decimated(full)
    _put("pass", "intact-every25", pass_message.to_cdr(small))
    _put("pass", "intact-every25-bridge-epoch",
         pass_message.to_cdr(dataclasses.replace(small, bridge_id="b1", stamp_origin_ns=EPOCH_NS, sequence=7)))
    _put("pass", "intact-3-vehicles", pass_message.to_cdr(dataclasses.replace(small, vehicles=small.vehicles[:3])))
    return small


def _record_and_baseline_seeds(full: PassData, small: PassData, noisy: PassData) -> None:
    a = estimate(full)
    _put("record", "intact", record_message.to_cdr(build_record(a, crossing(full))))
    refused = estimate(small)
    _put("record", "intact-every25", record_message.to_cdr(build_record(refused, crossing(small))))
    with tempfile.TemporaryDirectory() as tmp:
        save_baseline(a, Path(tmp) / "b1.json")
        _put("baseline", "format1", (Path(tmp) / "b1.json").read_bytes())
        b = estimate(noisy)
        learned = learn_baseline([a, b], full.bridge_length, false_alarm=0.5)
        learned = dataclasses.replace(learned, healthy_macs=np.array([a.mac_mean, b.mac_mean]))  # 1 held out is too few
        save_learned_baseline(learned, Path(tmp) / "b2.json")
        _put("baseline", "format2", (Path(tmp) / "b2.json").read_bytes())


def _bag_seeds() -> None:
    """The intact scenario's whole simulated run (beyond the crossing, so the sync logic completes it), decimated."""
    sc = load_scenario("intact")
    shutil.rmtree(SEED_BAG, ignore_errors=True)
    write_bag(SEED_BAG, sc, [_decimated(simulate(sc).pass_data, EVERY_BAG)])
    mcap = next(SEED_BAG.glob("*.mcap")).read_bytes()
    _put("mcap_scan", "seed-bag", mcap)
    _put("bag", "seed-bag", mcap)
    _put("bag", "seed-bag-cut", mcap[: len(mcap) * 2 // 3])
    full = (SEED_BAG / "metadata.yaml").read_bytes()
    _put("bag_metadata", "seed-bag", full)
    info = yaml.safe_load(full)["rosbag2_bagfile_information"]
    info.pop("topics_with_message_count")
    info["custom_data"].pop("bridge_monitor.scenario_yaml")
    small = yaml.safe_dump({"rosbag2_bagfile_information": info}).encode()
    (SEED_BAG / "metadata.yaml").write_bytes(small)
    _put("bag_metadata", "seed-bag-minimal", small)


def _later_target_seeds() -> None:
    """robust: the decimated pass; sqlite_bag: the .db3 of ``targets.sqlite_bag_dir()`` (vacuumed); history: a
    database holding the two seed records; dashboard: the seed records."""
    import sqlite3

    from bridge_monitor.history import HistoryWriter
    from fuzz.targets import sqlite_bag_dir

    _put("robust", "intact-every25", (CORPUS / "pass" / "seed-intact-every25").read_bytes())
    records = sorted((CORPUS / "record").glob("seed-*"))
    for f in records:
        _put("dashboard", f.name[len("seed-"):], f.read_bytes())
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "sq.db3"
        shutil.copy(next(sqlite_bag_dir().glob("*.db3")), db)
        conn = sqlite3.connect(db)
        conn.execute("VACUUM")
        conn.close()
        _put("sqlite_bag", "bag", db.read_bytes())
        path = Path(tmp) / "history.sqlite"
        with HistoryWriter(path) as h:
            for f in records:
                h.append(record_message.from_cdr(f.read_bytes()))
        _put("history", "two-records", path.read_bytes())


def _yaml_seeds() -> None:
    for f in sorted((ROOT / "bridge_monitor" / "scenarios").glob("*.yaml")):
        _put("scenario", f.stem, f.read_bytes())
    _put("route", "route_example", (ROOT / "config" / "route_example.yaml").read_bytes())


def main() -> None:
    for d in CORPUS.glob("*/seed-*"):
        d.unlink()
    full = read_passes(ROOT / "bags" / "intact")[0]
    noisy = read_passes(ROOT / "bags" / "intact_noise1")[0]
    _sensor_seeds(ROOT / "bags" / "intact")
    small = _pass_seeds(full)
    _record_and_baseline_seeds(full, small, noisy)
    _bag_seeds()
    _yaml_seeds()
    _later_target_seeds()
    total = sum(f.stat().st_size for f in CORPUS.rglob("*") if f.is_file())
    print(f"corpus: {sum(1 for f in CORPUS.rglob('*') if f.is_file())} files, {total} bytes")


if __name__ == "__main__":
    main()
