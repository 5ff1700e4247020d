"""Rewrite a damaged bag (e.g. a recorder killed mid-pass) as a complete one, and say what was lost.

Everything the project's reader can recover (``open_bag``: closed files, and the complete chunks
of a file whose writer never closed it) is written unchanged to a new bag: MCAP, zstd, a
``metadata.yaml`` and CRCs, as ``write_bag`` writes them. The bag's custom data (bridge geometry,
scenario) comes from its ``metadata.yaml``, else from the ``custom_data.yaml`` the recorder
writes when it starts (its metadata.yaml appears only when a file is closed).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.errors import WriterError

from bridge_monitor import safe_input
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.msgs import sensors as msgs
from bridge_monitor.rosbag_io.errors import BagError, BagExistsError
from bridge_monitor.rosbag_io.reader import Bag, open_bag
from bridge_monitor.rosbag_io.writer import add_crcs, clock_qos, offered_qos

#: Written by the recorder at start: the custom data its metadata.yaml will hold.
CUSTOM_DATA_FILE = "custom_data.yaml"


@dataclass
class RepairReport:
    source: Path
    out: Path
    counts: dict[str, int] = field(default_factory=dict)  # topic -> messages written
    start_ns: int | None = None
    end_ns: int | None = None
    lost: str | None = None  # where and why reading stopped (None: nothing lost)
    custom_from: str = "none"  # metadata.yaml, custom_data.yaml or none

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    def summary(self) -> str:
        span = ""
        if self.start_ns is not None and self.end_ns is not None:
            span = f", t = {self.start_ns / 1e9:.3f} .. {self.end_ns / 1e9:.3f} s"
        head = f"{self.source} -> {self.out}: {self.messages} messages on {len(self.counts)} topics{span}"
        geometry = f"; custom data (bridge geometry) from {self.custom_from}"
        lost = f"; lost: everything after this point ({self.lost})" if self.lost else "; nothing lost"
        return head + geometry + lost


def read_custom_data(path: Path) -> dict[str, str]:
    """The recorder's ``custom_data.yaml`` (a mapping of strings); {} when absent."""
    f = path / CUSTOM_DATA_FILE
    if not path.is_dir() or safe_input.path_kind(f) == "missing":
        return {}
    try:
        data = safe_input.yaml_load(safe_input.read_text(f, "bag custom data"), "custom data", bounded=False)
    except (BridgeMonitorError, RecursionError) as exc:
        raise BagError(f"{f}: unreadable custom data ({str(exc).splitlines()[0].removeprefix('custom data: ')})") \
            from None
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise BagError(f"{f}: custom data must be a mapping of keys to strings")
    return {str(k): v for k, v in data.items()}


def write_custom_data(path: Path, custom: dict[str, str]) -> None:
    tmp = path / f"{CUSTOM_DATA_FILE}.tmp"
    tmp.write_text(safe_input.yaml_dump(dict(custom), sort_keys=True))
    tmp.replace(path / CUSTOM_DATA_FILE)


def _profile(bag: Bag, topic: str):
    recorded = bag.qos.get(topic)
    if recorded:
        return recorded
    return [clock_qos() if topic == msgs.CLOCK_TOPIC else offered_qos("reliable")]


def _copy(bag: Bag, writer: Writer, report: RepairReport) -> None:
    conns = {t: writer.add_connection(t, typ, typestore=msgs.TYPESTORE, offered_qos_profiles=_profile(bag, t))
             for t, typ in bag.topics.items()}  # fmt: skip
    for t, topic, _typ, data in bag.messages():
        writer.write(conns[topic], t, data if type(data) is bytes else bytes(data))
        report.counts[topic] = report.counts.get(topic, 0) + 1
        report.start_ns = t if report.start_ns is None else min(report.start_ns, t)
        report.end_ns = t if report.end_ns is None else max(report.end_ns, t)
    report.lost = bag.stopped


def repair_bag(source, out) -> RepairReport:
    """Write what is readable of the bag ``source`` to the new bag ``out``; BagError on failure."""
    source, out = Path(source), Path(out)
    if out.exists():
        raise BagExistsError(f"{out} exists already; not overwriting it")
    bag = open_bag(source)
    report = RepairReport(source, out)
    custom = dict(bag.custom)
    report.custom_from = "metadata.yaml" if custom else "none"
    if not custom:
        custom = read_custom_data(source)
        report.custom_from = CUSTOM_DATA_FILE if custom else "none"
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    for k, v in custom.items():
        writer.set_custom_data(k, v)
    try:
        writer.open()
    except WriterError as exc:
        raise BagError(f"cannot write bag {out}: {exc}") from None
    try:
        _copy(bag, writer, report)
    except BaseException:
        writer.abort()
        shutil.rmtree(out, ignore_errors=True)
        raise
    writer.close()
    for f in sorted(out.glob("*.mcap")):
        add_crcs(f)
    return report
