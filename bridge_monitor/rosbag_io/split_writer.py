"""A bag directory written file by file (the recorder's storage; no rclpy).

Each file is written by rosbags as ``<name>_<k>/<name>_<k>.mcap`` (MCAP, zstd chunks, metadata v9)
while it is open; ``close_current`` adds the CRCs rosbags leaves at 0, moves the file up into the
bag directory and rewrites the bag's one ``metadata.yaml`` (rosbag2's multi-file layout) for every
closed file. The custom data (bridge geometry, format) is written first to ``custom_data.yaml``,
so it survives a kill before the first file is closed.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter

from bridge_monitor import safe_input
from bridge_monitor.msgs import sensors as messages
from bridge_monitor.rosbag_io import writer as bagw
from bridge_monitor.rosbag_io.repair import write_custom_data


class BagFiles:
    """A bag directory written file by file; ``metadata.yaml`` always lists the closed files."""

    def __init__(self, path: Path, custom: dict[str, str], topics: list[tuple[str, str, Qos]]):
        self.path, self.custom, self.topics = path, custom, topics
        self.name = path.name
        self.index = -1
        self.closed: list[dict] = []  # metadata of the closed files
        self.writer: Writer | None = None  # the open file's (open_next)
        self.conns: dict[str, Connection] = {}
        self.first_ns: int | None = None
        self.count = 0
        path.mkdir(parents=True)
        write_custom_data(path, custom)  # the geometry survives a kill before the first metadata.yaml

    def open_next(self) -> None:
        self.index += 1
        w = Writer(self.path / f"{self.name}_{self.index}", version=9, storage_plugin=StoragePlugin.MCAP)
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in self.custom.items():
            w.set_custom_data(k, v)
        w.open()
        self.conns = {
            topic: w.add_connection(topic, typ, typestore=messages.TYPESTORE, offered_qos_profiles=[q])
            for topic, typ, q in self.topics
        }
        self.writer, self.first_ns, self.count = w, None, 0

    def write(self, topic: str, t: int, data: bytes) -> None:
        assert self.writer is not None, "BagFiles: open_next() before write()"
        if self.first_ns is None:
            self.first_ns = t
        self.writer.write(self.conns[topic], t, data)
        self.count += 1

    def size(self) -> int:
        storage = self.writer.storage if self.writer else None
        return storage.bio.tell() if isinstance(storage, McapWriter) else 0  # open_next writes MCAP only

    def close_current(self) -> None:
        w, self.writer = self.writer, None
        if w is None:
            return
        w.close()
        sub = self.path / f"{self.name}_{self.index}"
        bagw.add_crcs(sub / f"{sub.name}.mcap")  # rosbags writes every CRC as 0
        meta = safe_input.yaml_load((sub / "metadata.yaml").read_text(), "metadata", bounded=False)[
            "rosbag2_bagfile_information"]
        (sub / f"{sub.name}.mcap").replace(self.path / f"{sub.name}.mcap")
        shutil.rmtree(sub)
        self.closed.append(meta)
        self._write_metadata()

    def _write_metadata(self) -> None:
        """One metadata.yaml for every closed file (rosbag2's multi-file layout)."""
        if not self.closed:
            return
        info = dict(self.closed[0])
        starts = [m["starting_time"]["nanoseconds_since_epoch"] for m in self.closed]
        ends = [s + m["duration"]["nanoseconds"] for s, m in zip(starts, self.closed, strict=True)]
        info["relative_file_paths"] = [m["relative_file_paths"][0] for m in self.closed]
        info["files"] = [m["files"][0] for m in self.closed]
        info["starting_time"] = {"nanoseconds_since_epoch": min(starts)}
        info["duration"] = {"nanoseconds": max(ends) - min(starts)}
        info["message_count"] = sum(m["message_count"] for m in self.closed)
        counts: dict[str, int] = {}
        for m in self.closed:
            for t in m["topics_with_message_count"]:
                counts[t["topic_metadata"]["name"]] = counts.get(t["topic_metadata"]["name"], 0) + t["message_count"]
        topics = []
        for t in self.closed[0]["topics_with_message_count"]:
            topics.append({**t, "message_count": counts[t["topic_metadata"]["name"]]})
        info["topics_with_message_count"] = topics
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(safe_input.yaml_dump({"rosbag2_bagfile_information": info}, sort_keys=True))
        tmp.replace(self.path / "metadata.yaml")
