"""Read rosbag2 bags (MCAP or sqlite3) with rosbags, and recover truncated MCAP files.

``open_bag(path)`` accepts a bag directory, a directory of storage files without
``metadata.yaml`` (a recorder that was killed), or a single ``.mcap`` / ``.db3`` file.
When rosbags cannot read an MCAP file (no footer: the file was cut short), a sequential
scan of its complete records recovers every message before the damage, and
``Bag.stopped`` says where reading stopped. Every failure is a one-line BagError.
"""

from __future__ import annotations

import re
import struct
from binascii import crc32
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

from backports import zstd
from rosbags.rosbag2 import Reader

import bridge_monitor.rosbag_io.errors as bag_errors
from bridge_monitor import safe_input
from bridge_monitor.errors import BridgeMonitorError, InputError
from bridge_monitor.msgs import sensors as msgs
from bridge_monitor.rosbag_io.mcap_check import MAX_CHUNK_BYTES, check_mcap

_STORAGE_SUFFIXES = (".mcap", ".db3")
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_VEHICLE_TOPIC = re.compile(r"^/?(?P<ns>(?:.*/)?)vehicle_(?P<i>[1-9][0-9]*)/(?P<kind>imu|laser|odom)$")


@dataclass
class Convoy:
    """The convoy found in a bag: its namespace and front-to-back vehicle topics."""

    namespace: str  # '' or 'ns/' (the prefix in front of vehicle_<i>/)
    vehicle_count: int
    topics: list[dict[str, str]]  # per vehicle: kind -> topic as recorded


@dataclass
class Bag:
    """An opened bag: topics, counts, custom metadata; iterate with ``messages()``."""

    path: Path
    files: list[Path]
    storage: str
    topics: dict[str, str]  # topic -> message type
    counts: dict[str, int]  # topic -> message count from the index (0 when unknown)
    custom: dict[str, str] = field(default_factory=dict)
    qos: dict[str, list] = field(default_factory=dict)  # topic -> offered rosbags Qos profiles
    #: None while every message could be read, else where and why reading stopped.
    stopped: str | None = None
    #: Set at opening when a storage file has no readable index (cut short); messages() then scans it.
    damaged: str | None = None
    #: MCAP files whose chunks do not overlap in time: read with the faster sequential scan
    #: (same order as rosbags: by time, file order for equal stamps).
    sequential: set = field(default_factory=set)
    start_ns: int = 0
    end_ns: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None):
        """Yield (log_time_ns, topic, msgtype, data) in time order; ``data`` is bytes or memoryview.

        A damaged storage file yields what is readable, then records the reason in
        ``self.stopped`` (no exception: the caller decides).
        """
        wanted = None if topics is None else set(topics)
        for f in self.files:
            yield from self._file_messages(f, wanted, start_ns)
            if self.stopped:
                return

    def _file_messages(self, f: Path, wanted, start_ns) -> Iterator[tuple[int, str, str, bytes]]:
        if f in self.sequential:
            scan = McapScan(f.read_bytes(), f.name)
            for t, topic, msgtype, data in scan.messages():
                if (wanted is None or topic in wanted) and (start_ns is None or t >= start_ns):
                    yield t, topic, msgtype, data
            self.stopped = scan.stopped
            return
        last = None
        try:
            reader = _open_reader(f)
        except Exception as exc:  # as in open_bag: damaged storage, read what the scan recovers
            if f.suffix != ".mcap":
                self.stopped = f"{f.name}: cannot read sqlite3 storage ({_one_line(exc)})"
                return
            yield from self._recover(f, wanted, start_ns)
            return
        try:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if not conns:
                return
            for conn, t, data in reader.messages(connections=conns, start=start_ns):
                last = t
                yield t, conn.topic, conn.msgtype, data
        except Exception as exc:  # rosbags raises several types on damaged data
            where = f"after t={last / 1e9:.9f} s" if last is not None else "before the first message"
            self.stopped = f"{f.name}: damaged storage, stopped {where} ({_one_line(exc)})"
        finally:
            reader.close()

    def _recover(self, f: Path, wanted, start_ns) -> Iterator[tuple[int, str, str, bytes]]:
        scan = McapScan(f.read_bytes(), f.name)
        for t, topic, msgtype, data in scan.messages():
            if (wanted is None or topic in wanted) and (start_ns is None or t >= start_ns):
                yield t, topic, msgtype, data
        self.stopped = scan.stopped or f"{f.name}: no MCAP summary (writer did not close), read to the end"

    def convoy(self, vehicle_count: int | None = None, topic_map: dict | None = None) -> Convoy:
        """The bag's convoy; MissingTopicsError / UnknownMessageTypeError / VehicleCountError (rosbag_io.errors).

        ``topic_map`` ((vehicle, kind) -> recorded topic, from ``parse_topic_map``) names the topics
        of a bag recorded under other names; the channels it leaves out keep ``vehicle_<i>/<kind>``."""
        if topic_map:
            return self._mapped_convoy(vehicle_count, topic_map)
        found: dict[str, dict[int, dict[str, str]]] = {}
        for topic, typ in self.topics.items():
            m = _VEHICLE_TOPIC.match(topic)
            if not m:
                continue
            kind = m["kind"]
            if typ != msgs.MSG_TYPES[kind]:
                raise bag_errors.UnknownMessageTypeError(
                    f"{self.path}: topic {topic} has type {typ}, expected {msgs.MSG_TYPES[kind]}"
                )
            found.setdefault(m["ns"], {}).setdefault(int(m["i"]), {})[kind] = topic
        if not found:
            raise bag_errors.MissingTopicsError(f"{self.path}: no vehicle_<i>/imu, laser or odom topics in the bag")
        if len(found) > 1:
            names = ", ".join(sorted(ns.rstrip("/") or "(root)" for ns in found))
            raise bag_errors.MissingTopicsError(f"{self.path}: topics of several convoys ({names}); expected one")
        ns, vehicles = next(iter(found.items()))
        n = max(vehicles)
        if vehicle_count is not None and n != vehicle_count:
            raise bag_errors.VehicleCountError(
                f"{self.path}: the bag has {n} vehicles, the parameters say {vehicle_count}")
        missing = [f"{ns}vehicle_{i}/{k}" for i in range(1, n + 1) for k in msgs.SENSOR_KINDS
                   if k not in vehicles.get(i, {})]  # fmt: skip
        if missing:
            raise bag_errors.MissingTopicsError(f"{self.path}: missing topics {', '.join(missing)}")
        return Convoy(ns, n, [vehicles[i] for i in range(1, n + 1)])


    def _mapped_convoy(self, vehicle_count: int | None, topic_map: dict) -> Convoy:
        n = vehicle_count or max([*(i for i, _ in topic_map), *self._default_vehicles()])
        beyond = sorted(i for i, _ in topic_map if i > n)
        if beyond:
            raise bag_errors.VehicleCountError(
                f"{self.path}: the topic map names vehicle {beyond[0]}, the convoy has {n}")
        topics, missing = [], []
        for i in range(1, n + 1):
            per = {}
            for kind in msgs.SENSOR_KINDS:
                want = topic_map.get((i, kind), f"vehicle_{i}/{kind}")
                found = self._topic(want)
                if found is None:
                    missing.append(want)
                    continue
                if self.topics[found] != msgs.MSG_TYPES[kind]:
                    raise bag_errors.UnknownMessageTypeError(
                        f"{self.path}: topic {found} has type {self.topics[found]}, "
                        f"expected {msgs.MSG_TYPES[kind]} for vehicle_{i}/{kind}")
                per[kind] = found
            topics.append(per)
        if missing:
            raise bag_errors.MissingTopicsError(f"{self.path}: missing topics {', '.join(missing)} "
                                     f"(the bag has {', '.join(sorted(self.topics)) or 'none'})")
        return Convoy("", n, topics)

    def _default_vehicles(self) -> list[int]:
        """Vehicle numbers of topics named ``[/]vehicle_<i>/<kind>`` (no namespace)."""
        return [int(m["i"]) for m in map(_VEHICLE_TOPIC.match, self.topics) if m and not m["ns"].strip("/")]

    def _topic(self, name: str) -> str | None:
        """The recorded topic called ``name``, with or without a leading '/'."""
        for t in (name, "/" + name.lstrip("/"), name.lstrip("/")):
            if t in self.topics:
                return t
        return None


_MAP_KEY = re.compile(r"^vehicle_(?P<i>[1-9][0-9]{0,1})/(?P<kind>imu|laser|odom)$")


def parse_topic_map(items) -> dict[tuple[int, str], str]:
    """``["vehicle_1/imu=/van1/imu", ...]`` -> {(1, "imu"): "/van1/imu"}; InputError (one line) when wrong."""
    out: dict[tuple[int, str], str] = {}
    for item in items or ():
        key, sep, topic = str(item).partition("=")
        m = _MAP_KEY.match(key.strip())
        topic = topic.strip()
        if not sep or m is None or not topic or any(c.isspace() for c in topic):
            raise InputError(f"--topic-map {item!r}: expected vehicle_<i>/<imu|laser|odom>=TOPIC, "
                             "e.g. vehicle_1/imu=/van1/imu")
        k = (int(m["i"]), m["kind"])
        if k in out:
            raise InputError(f"--topic-map: {key.strip()} is mapped twice")
        out[k] = topic
    return out


def bag_paths(path) -> list[Path]:
    """A bag (directory or storage file) -> [it]; a folder whose sub-folders are bags (each with a
    metadata.yaml) and that is no bag itself -> those sub-folders, sorted by name."""
    path = Path(path)
    if safe_input.path_kind(path) != "dir" or safe_input.path_kind(path / "metadata.yaml") != "missing":
        return [path]
    if any(p.suffix in _STORAGE_SUFFIXES for p in path.iterdir()):
        return [path]
    subs = sorted(p for p in path.iterdir() if safe_input.path_kind(p / "metadata.yaml") == "file")
    return subs or [path]


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _storage_files(path: Path) -> tuple[list[Path], str, dict[str, str]]:
    """-> storage files in order, storage id, custom metadata."""
    kind = safe_input.path_kind(path)
    if kind == "missing":
        raise bag_errors.BagNotFoundError(f"{path} does not exist")
    if kind == "other":
        raise bag_errors.NotABagError(f"cannot read bag {path}: not a regular file or directory")
    if kind == "file":
        if path.suffix not in _STORAGE_SUFFIXES:
            raise bag_errors.NotABagError(f"{path} is not a bag (expected a bag directory, a .mcap or a .db3 file)")
        return [path], "mcap" if path.suffix == ".mcap" else "sqlite3", {}
    meta = path / "metadata.yaml"
    if safe_input.path_kind(meta) == "missing":
        return _unlisted_files(path)
    text = safe_input.read_text(meta, "bag metadata", safe_input.SMALL_FILE_MAX)
    names, storage, custom, compression = _metadata_fields(meta, text)
    if storage not in ("mcap", "sqlite3"):
        raise bag_errors.NotABagError(f"{path}: storage {storage!r} is not supported (mcap or sqlite3)")
    if compression == "file":
        raise bag_errors.NotABagError(f"{path}: file-compressed bags are not supported; decompress it first")
    files = [path / n for n in names]
    missing = [f.name for f in files if safe_input.path_kind(f) == "missing"]
    if missing:
        raise bag_errors.CorruptBagError(f"{path}: storage files missing: {', '.join(missing)}")
    odd = [f.name for f in files if safe_input.path_kind(f) != "file"]
    if odd:
        raise bag_errors.CorruptBagError(f"cannot read bag {path}: storage {', '.join(odd)} not a regular file")
    return files, storage, custom


def _unlisted_files(path: Path) -> tuple[list[Path], str, dict[str, str]]:
    """Storage files of a directory without metadata.yaml (a recorder that was killed)."""
    files = sorted(p for p in path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
    # a recorder killed while writing leaves its open file in <bag>/<name>_<k>/
    files += sorted(p for p in path.glob("*/*") if p.suffix in _STORAGE_SUFFIXES and p.stem == p.parent.name)
    files = [p for p in files if safe_input.path_kind(p) == "file"]  # a FIFO named x.mcap is not storage
    if not files:
        raise bag_errors.NotABagError(f"{path} is not a bag (no metadata.yaml, .mcap or .db3 file)")
    if len({p.suffix for p in files}) > 1:
        raise bag_errors.NotABagError(f"{path} mixes .mcap and .db3 files and has no metadata.yaml")
    return files, "mcap" if files[0].suffix == ".mcap" else "sqlite3", {}


def _metadata_fields(meta: Path, text: str) -> tuple[list[str], str, dict[str, str], str]:
    """-> (storage file names, storage id, custom data, compression mode) of metadata.yaml's text.

    Every field is checked for its type (rosbag2 writes strings; a hostile file may hold lists,
    numbers or deep structures): bag_errors.CorruptBagError naming the field otherwise."""
    try:
        info = safe_input.yaml_load(text, "metadata", bounded=False)["rosbag2_bagfile_information"]
        names = info["relative_file_paths"]
        storage = info["storage_identifier"]
        custom = info.get("custom_data") or {}
        compression = info.get("compression_mode") or ""
    except (BridgeMonitorError, KeyError, TypeError, AttributeError, RecursionError, ValueError) as exc:
        # BridgeMonitorError: safe_input's one line (bad YAML, an alias, deep nesting, a date 2001-13-01)
        why = f"no key {exc}" if isinstance(exc, KeyError) else _one_line(exc).removeprefix("metadata: ")
        raise bag_errors.CorruptBagError(f"{meta}: unreadable bag metadata ({why})") from None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise bag_errors.CorruptBagError(f"{meta}: relative_file_paths must be a list of file names")
    if not isinstance(storage, str) or not isinstance(compression, str):
        raise bag_errors.CorruptBagError(f"{meta}: storage_identifier and compression_mode must be strings")
    if not isinstance(custom, dict) or not all(isinstance(v, (str, int, float)) for v in custom.values()):
        raise bag_errors.CorruptBagError(f"{meta}: custom_data must be a mapping of keys to strings")
    return [Path(n).name for n in names], storage, {str(k): str(v) for k, v in custom.items()}, compression.lower()


def _open_reader(f: Path) -> Reader:
    """rosbags Reader on one storage file, opened; an MCAP file's lengths are checked first (mcap_check)."""
    if f.suffix == ".mcap":
        check_mcap(f)
    reader = Reader(f)
    reader.open()
    return reader


def open_bag(path) -> Bag:
    """Open a bag for reading (see module doc). Raises BagError subclasses."""
    path = Path(path)
    files, storage, custom = _storage_files(path)
    topics: dict[str, str] = {}
    counts: dict[str, int] = {}
    qos: dict[str, list] = {}
    sequential: set[Path] = set()
    start, end = None, None
    stopped = None
    for f in files:
        try:
            if f.suffix == ".mcap":
                with f.open("rb") as fh:
                    if fh.read(8) != _MCAP_MAGIC:
                        raise bag_errors.CorruptBagError(f"{f}: not an MCAP file (bad magic)")
            reader = _open_reader(f)
        except bag_errors.CorruptBagError:
            raise
        except Exception as exc:  # rosbags raises many types on damaged files; lengths were bounds-checked
            if f.suffix != ".mcap":
                raise bag_errors.CorruptBagError(f"{f}: unreadable sqlite3 storage ({_one_line(exc)})") from None
            scan = McapScan(f.read_bytes(), f.name, index_only=True)
            if not scan.channels:
                why = _one_line(exc)
                raise bag_errors.CorruptBagError(
                    f"{f}: truncated or corrupt MCAP with no readable channel ({why})") from None
            for topic, typ in scan.channels.values():
                topics.setdefault(topic, typ)
                counts.setdefault(topic, 0)
            stopped = stopped or f"{f.name}: {_one_line(exc)}"
            continue
        try:
            for c in reader.connections:
                topics.setdefault(c.topic, c.msgtype)
                qos.setdefault(c.topic, list(getattr(c.ext, "offered_qos_profiles", None) or []))
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
            chunks = getattr(reader.storage, "chunks", None)
            if (
                f.suffix == ".mcap"
                and chunks
                and all(a.message_end_time <= b.message_start_time for a, b in pairwise(chunks))
            ):
                sequential.add(f)
            if reader.message_count:
                start = reader.start_time if start is None else min(start, reader.start_time)
                end = reader.end_time if end is None else max(end, reader.end_time)
        finally:
            reader.close()
    bag = Bag(path, files, storage, topics, counts, custom, qos, damaged=stopped, sequential=sequential)
    bag.start_ns, bag.end_ns = start or 0, end or 0
    return bag


class McapScan:
    """Sequential scan of an MCAP file's complete records (for files without summary/footer)."""

    def __init__(self, buf: bytes, name: str, index_only: bool = False):
        self.buf, self.name = buf, name
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str]] = {}
        self.stopped: str | None = None
        self.last_ns: int | None = None
        self._pos = 8  # the top-level record being read
        if index_only:
            for _ in self.messages(index_only=True):
                pass

    def messages(self, index_only: bool = False) -> Iterator[tuple[int, str, str, bytes]]:
        buf = self.buf
        if buf[:8] != _MCAP_MAGIC:
            self.stopped = f"{self.name}: not an MCAP file (bad magic)"
            return
        try:
            yield from self._records(memoryview(buf), 8, top=True, index_only=index_only)
        except (struct.error, UnicodeDecodeError, ValueError, IndexError) as exc:  # a field beyond its record
            self._stop(self._pos, True, f"malformed record ({_one_line(exc)})")

    def _records(self, buf: memoryview, pos: int, top: bool, index_only: bool):
        size = len(buf)
        while pos < size:
            if top:
                self._pos = pos
            if pos + 9 > size:
                return self._stop(pos, top, "record header cut short")
            op = buf[pos]
            (length,) = struct.unpack_from("<Q", buf, pos + 1)
            body = pos + 9
            if body + length > size:
                if op == 0x06 and top and not index_only:
                    yield from self._partial_chunk(buf[body:], pos)
                if not top:  # a chunk's own records must fit it: the chunk is damaged
                    return self._stop(self._pos, True, f"record 0x{op:02x} inside the chunk cut short")
                return self._stop(pos, top, f"record 0x{op:02x} cut short")
            rec = buf[body : body + length]
            if op == 0x03:
                sid, name = struct.unpack_from("<H", rec, 0)[0], _string(rec, 2)[0]
                self.schemas[sid] = name
            elif op == 0x04:
                cid, sid = struct.unpack_from("<HH", rec, 0)
                topic, _ = _string(rec, 4)
                self.channels[cid] = (topic, self.schemas.get(sid, ""))
            elif op == 0x05 and not index_only:
                cid, _seq, log_time = struct.unpack_from("<HIQ", rec, 0)
                if cid in self.channels:
                    topic, typ = self.channels[cid]
                    self.last_ns = log_time
                    yield log_time, topic, typ, bytes(rec[22:])
            elif op == 0x06:
                inner = self._chunk_records(rec, pos, index_only)
                if inner is None:
                    return None
                chunk = list(inner)
                if any(a[0] > b[0] for a, b in pairwise(chunk)):
                    chunk.sort(key=lambda m: m[0])  # stable: file order for equal stamps
                yield from chunk
            elif op in (0x02, 0x0F) and top:  # footer or data end: the data section is complete
                return None
            pos = body + length
        if top:
            self._stop(pos, top, "file ends without footer")
        return None

    def _chunk_records(self, rec: memoryview, pos: int, index_only: bool):
        usize, crc = struct.unpack_from("<QI", rec, 16)
        comp, off = _string(rec, 28)
        (clen,) = struct.unpack_from("<Q", rec, off)
        data = rec[off + 8 : off + 8 + clen]
        try:
            raw = _decompress(comp, bytes(data), usize)
        except Exception as exc:
            self._stop(pos, True, f"chunk does not decompress ({_one_line(exc)})")
            return None
        if crc and crc32(raw) != crc:  # MCAP: a CRC of 0 means none was written
            self._stop(pos, True, "chunk CRC mismatch (the chunk's bytes are damaged)")
            return None
        return self._records(memoryview(raw), 0, top=False, index_only=index_only)

    def _partial_chunk(self, rec: memoryview, pos: int):
        """Messages of a chunk cut short: decompress what is there and keep the complete records."""
        try:
            comp, off = _string(rec, 28)
            if comp != "zstd":
                return
            raw = zstd.ZstdDecompressor().decompress(bytes(rec[off + 8 :]), max_length=MAX_CHUNK_BYTES)
        except Exception:
            return
        yield from self._records(memoryview(raw), 0, top=False, index_only=False)

    def _stop(self, pos: int, top: bool, why: str):
        if top and self.stopped is None:
            at = f"; last message at t={self.last_ns / 1e9:.9f} s" if self.last_ns is not None else ""
            self.stopped = f"{self.name}: {why} at byte {pos} of {len(self.buf)}{at}"


def _string(buf: memoryview, off: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, off)
    return bytes(buf[off + 4 : off + 4 + n]).decode(), off + 4 + n


def _decompress(comp: str, data: bytes, usize: int) -> bytes:
    """A chunk's records: never more than ``usize`` (<= MAX_CHUNK_BYTES) bytes are produced."""
    if usize > MAX_CHUNK_BYTES:
        raise ValueError(f"chunk of {usize} bytes uncompressed, more than {MAX_CHUNK_BYTES}")
    if comp == "":
        raw, done = data, True
    elif comp == "zstd":
        d = zstd.ZstdDecompressor()
        raw = d.decompress(data, max_length=usize)
        done = d.eof
    elif comp == "lz4":
        import lz4.frame

        d = lz4.frame.LZ4FrameDecompressor()
        raw = d.decompress(data, max_length=usize)
        done = d.eof
    else:
        raise ValueError(f"unknown chunk compression {comp!r}")
    if len(raw) != usize or not done:
        raise ValueError(f"chunk decompresses to other than its {usize} bytes")
    return raw
