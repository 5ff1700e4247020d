"""Write passes as a rosbag2 bag: MCAP, metadata version 9, zstd chunk compression.

The bag holds exactly the simulator node's message sequence (``messages.sensor_stream``),
the offered QoS profiles and, in the custom metadata, the scenario YAML and the convoy's
geometry, so a bag describes itself. Output is deterministic: the same passes give the same
bytes (rosbags writes no wall-clock time; chunks are cut at fixed sizes).
"""

from __future__ import annotations

import shutil
import struct
from binascii import crc32
from pathlib import Path

from backports import zstd
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.errors import WriterError

from bridge_monitor import safe_input
from bridge_monitor.msgs import qos_table
from bridge_monitor.msgs import sensors as msgs
from bridge_monitor.pass_data import PassData
from bridge_monitor.rosbag_io.errors import BagError, BagExistsError
from bridge_monitor.sync.passes import crossing_bounds_ns, shift_stamps

#: Custom metadata keys (all values are strings, as rosbag2 requires).
KEY_PREFIX = "bridge_monitor."
KEY_FORMAT = KEY_PREFIX + "format"
KEY_SCENARIO = KEY_PREFIX + "scenario_yaml"
KEY_VEHICLES = KEY_PREFIX + "vehicle_count"
KEY_PASSES = KEY_PREFIX + "pass_count"
KEY_BRIDGE_START = KEY_PREFIX + "bridge_start"
KEY_BRIDGE_LENGTH = KEY_PREFIX + "bridge_length"
KEY_PASS_STARTS = KEY_PREFIX + "pass_start_ns"
FORMAT_VERSION = "1"

#: Gap between consecutive passes when a later pass's stamps do not follow the previous one's.
PASS_GAP_NS = 1_000_000_000
#: History depths of the offered sensor and /clock QoS (the graph's, bridge_monitor.msgs.qos_table).
SENSOR_QOS_DEPTH = qos_table.SENSOR.depth
CLOCK_QOS_DEPTH = qos_table.CLOCK.depth

_INFINITE = QosTime(9223372036, 854775807)  # rmw's "infinite" duration as recorded by rosbag2


def offered_qos(profile: str = "reliable", depth: int = SENSOR_QOS_DEPTH) -> Qos:
    """The QoS the simulator offers, in rosbags form: ``reliable`` (default) or ``sensor_data``."""
    if profile not in ("reliable", "sensor_data"):
        raise BagError(f"unknown QoS profile {profile!r} (use 'reliable' or 'sensor_data')")
    rel = QosReliability.RELIABLE if profile == "reliable" else QosReliability.BEST_EFFORT
    return Qos(QosHistory.KEEP_LAST, depth, rel, QosDurability.VOLATILE, _INFINITE, _INFINITE,
               QosLiveliness.AUTOMATIC, _INFINITE, False)  # fmt: skip


def result_qos() -> Qos:
    """A result topic (``bridge_monitor/assessment``) as the estimator offers it: reliable, transient local,
    keep last 1 (qos_table.RESULT)."""
    q = qos_table.RESULT
    durability = QosDurability.TRANSIENT_LOCAL if q.latched else QosDurability.VOLATILE
    return Qos(QosHistory.KEEP_LAST, q.depth, QosReliability.RELIABLE, durability, _INFINITE,
               _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)  # fmt: skip


def clock_qos() -> Qos:
    """/clock as the simulator node offers it (reliable, keep last 10)."""
    return offered_qos("reliable", depth=CLOCK_QOS_DEPTH)


def scenario_text(scenario) -> str:
    """Scenario object (``to_yaml``), dict, YAML text or None -> YAML text for the metadata."""
    if scenario is None:
        return ""
    if isinstance(scenario, str):
        return scenario
    if hasattr(scenario, "to_yaml"):
        return scenario.to_yaml()
    if isinstance(scenario, dict):
        return safe_input.yaml_dump(scenario, sort_keys=True)
    raise BagError(f"cannot store a scenario of type {type(scenario).__name__} in a bag")


def pass_offsets(passes: list[PassData]) -> list[int]:
    """Integer ns added to each pass's stamps so that the passes follow each other in time."""
    offsets, end = [], None
    for p in passes:
        first, last = crossing_bounds_ns(p)
        off = 0 if end is None or first > end else end + PASS_GAP_NS - first
        offsets.append(off)
        end = last + off
    return offsets


def _check_passes(passes: list[PassData]) -> int:
    """The convoy size of ``passes``, which must all have it and be on the same bridge."""
    if not passes:
        raise BagError("no passes to write")
    n = passes[0].vehicle_count
    if n < 1:
        raise BagError("a pass without vehicles cannot be written")
    for k, p in enumerate(passes, start=1):
        if p.vehicle_count != n:
            raise BagError(f"pass {k} has {p.vehicle_count} vehicles, pass 1 has {n}")
        if (p.bridge_start, p.bridge_length) != (passes[0].bridge_start, passes[0].bridge_length):
            raise BagError(f"pass {k} is on another bridge than pass 1")
    return n


def _make_room(path: Path, overwrite: bool) -> None:
    if path.exists():
        if not overwrite:
            raise BagExistsError(f"{path} exists already; not overwriting it")
        if not (path / "metadata.yaml").is_file() and any(path.iterdir()):
            raise BagExistsError(f"{path} exists and is not a bag; not overwriting it")
        shutil.rmtree(path)


def _set_metadata(writer: Writer, scenario, passes: list[PassData], offsets: list[int]) -> None:
    writer.set_custom_data(KEY_FORMAT, FORMAT_VERSION)
    writer.set_custom_data(KEY_SCENARIO, scenario_text(scenario))
    writer.set_custom_data(KEY_VEHICLES, str(passes[0].vehicle_count))
    writer.set_custom_data(KEY_PASSES, str(len(passes)))
    writer.set_custom_data(KEY_BRIDGE_START, repr(float(passes[0].bridge_start)))
    writer.set_custom_data(KEY_BRIDGE_LENGTH, repr(float(passes[0].bridge_length)))
    starts = [crossing_bounds_ns(p)[0] + off for p, off in zip(passes, offsets, strict=True)]
    writer.set_custom_data(KEY_PASS_STARTS, ",".join(map(str, starts)))


def _write_messages(writer: Writer, passes: list[PassData], offsets: list[int], clock: bool,
                    qos_profile: str) -> None:
    """The connections (/clock first, then each vehicle's topics) and every pass's sensor stream."""
    conns = {}
    sensor = offered_qos(qos_profile)
    if clock:
        conns[msgs.CLOCK_TOPIC] = writer.add_connection(
            msgs.CLOCK_TOPIC, msgs.CLOCK_TYPE, typestore=msgs.TYPESTORE, offered_qos_profiles=[clock_qos()]
        )
    for i in range(1, passes[0].vehicle_count + 1):
        for kind, topic in msgs.vehicle_topics(i).items():
            conns[topic] = writer.add_connection(
                topic, msgs.MSG_TYPES[kind], typestore=msgs.TYPESTORE, offered_qos_profiles=[sensor]
            )
    for p, off in zip(passes, offsets, strict=True):
        for stamp, topic, _typ, data in msgs.sensor_stream(shift_stamps(p, off) if off else p, clock=clock):
            writer.write(conns[topic], stamp, data)


def write_bag(
    path,
    scenario,
    passes: list[PassData],
    *,
    clock: bool = True,
    qos_profile: str = "reliable",
    storage: str = "mcap",
    overwrite: bool = False,
) -> Path:
    """Write ``passes`` (front-to-back vehicles, same convoy and bridge) to a new bag at ``path``.

    Later passes whose stamps do not follow the previous pass are shifted to start
    ``PASS_GAP_NS`` after it. ``storage`` 'sqlite3' is for tests of the readers only.
    Returns the bag directory. Raises BagError / BagExistsError with a one-line message.
    """
    path = Path(path)
    passes = list(passes)
    _check_passes(passes)
    _make_room(path, overwrite)
    offsets = pass_offsets(passes)
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise BagError(f"unknown storage {storage!r} (use 'mcap' or 'sqlite3')")

    writer = Writer(path, version=9, storage_plugin=plugin)
    if plugin == StoragePlugin.MCAP:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    _set_metadata(writer, scenario, passes, offsets)
    try:
        writer.open()
    except WriterError as exc:
        raise BagError(f"cannot write bag {path}: {exc}") from None
    try:
        _write_messages(writer, passes, offsets, clock, qos_profile)
    except BaseException:
        writer.abort()
        shutil.rmtree(path, ignore_errors=True)
        raise
    writer.close()
    if plugin == StoragePlugin.MCAP:
        for f in sorted(path.glob("*.mcap")):
            add_crcs(f)
    return path


def add_crcs(path) -> None:
    """Fill in the CRC fields that rosbags' MCAP writer leaves 0 (MCAP spec: 0 = no CRC).

    Each chunk's ``uncompressed_crc`` (CRC-32 of its decompressed records), the DataEnd record's
    ``data_section_crc`` (every byte before the DataEnd record, magic included) and the footer's
    ``summary_crc`` (summary section start through the footer's ``summary_offset_start``). Only those
    4-byte fields change: the messages, the index and the file size stay as written. Readers that
    check CRCs (this project's scan, rosbags, the ``mcap`` package) then notice damaged chunks.
    """
    buf = bytearray(Path(path).read_bytes())
    pos = 8
    while pos + 9 <= len(buf):
        op, length = struct.unpack_from("<BQ", buf, pos)
        body = pos + 9
        if op == 0x06:  # chunk: start, end, uncompressed_size (u64), uncompressed_crc (u32), compression, data
            (n,) = struct.unpack_from("<I", buf, body + 28)
            compression = bytes(buf[body + 32 : body + 32 + n]).decode()
            (csize,) = struct.unpack_from("<Q", buf, body + 32 + n)
            data = bytes(buf[body + 40 + n : body + 40 + n + csize])
            raw = zstd.decompress(data) if compression == "zstd" else data
            struct.pack_into("<I", buf, body + 24, crc32(raw))
        elif op == 0x0F:  # data end
            struct.pack_into("<I", buf, body, crc32(buf[:pos]))
        elif op == 0x02:  # footer: summary_start, summary_offset_start, summary_crc
            (summary_start,) = struct.unpack_from("<Q", buf, body)
            crc = crc32(buf[summary_start : body + 16]) if summary_start else 0
            struct.pack_into("<I", buf, body + 16, crc)
            break
        pos = body + length
    Path(path).write_bytes(bytes(buf))
