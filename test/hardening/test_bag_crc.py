"""Bags carry MCAP CRCs: rosbags' writer leaves every CRC 0 ("none"), so a flipped bit in a chunk gave a
different MAC with exit 0. write_bag now fills the chunk, data-section and summary CRCs; the `mcap`
package (an independent reader) validates them, and this project's reader stops at a damaged chunk."""

import shutil
import struct
from pathlib import Path

import pytest
from backports import zstd
from mcap.stream_reader import StreamReader

from bridge_monitor.rosbag_io import read_bag_passes

ROOT = Path(__file__).resolve().parents[2]
BAGS = sorted(p.name for p in (ROOT / "bags").iterdir() if p.is_dir())


def _chunks(buf: bytes):
    """(record offset, uncompressed_crc, compressed data offset, compressed size) of each chunk."""
    pos = 8
    while pos + 9 <= len(buf):
        op, length = struct.unpack_from("<BQ", buf, pos)
        if op == 0x06:
            body = pos + 9
            (crc,) = struct.unpack_from("<I", buf, body + 24)
            (n,) = struct.unpack_from("<I", buf, body + 28)
            (csize,) = struct.unpack_from("<Q", buf, body + 32 + n)
            yield pos, crc, body + 40 + n, csize
        if op == 0x02:
            return
        pos += 9 + length


@pytest.mark.parametrize("name", BAGS)
def test_shipped_bags_have_crcs_the_mcap_package_validates(name):
    f = ROOT / "bags" / name / f"{name}.mcap"
    chunks = list(_chunks(f.read_bytes()))
    assert chunks and all(crc != 0 for _, crc, _, _ in chunks)
    records = list(StreamReader(str(f), validate_crcs=True).records)  # raises CRCValidationError on a mismatch
    data_end = [r for r in records if type(r).__name__ == "DataEnd"]
    assert len(data_end) == 1 and data_end[0].data_section_crc != 0


def _silent_flip(buf: bytes) -> tuple[int, int]:
    """A bit in the 3rd chunk's compressed data whose flip still decompresses, to other bytes."""
    _, _, start, size = list(_chunks(buf))[2]
    original = zstd.decompress(buf[start : start + size])
    for at in range(start + size // 2, start + size):
        for bit in range(8):
            b = bytearray(buf[start : start + size])
            b[at - start] ^= 1 << bit
            try:
                out = zstd.decompress(bytes(b))
            except zstd.ZstdError:
                continue
            if len(out) == len(original) and out != original:
                return at, bit
    raise AssertionError("no silent flip found")


def test_a_damaged_chunk_is_noticed(tmp_path):
    src = ROOT / "bags" / "intact"
    buf = (src / "intact.mcap").read_bytes()
    at, bit = _silent_flip(buf)
    bag = tmp_path / "bag"
    bag.mkdir()
    shutil.copy(src / "metadata.yaml", bag)
    b = bytearray(buf)
    b[at] ^= 1 << bit
    (bag / "intact.mcap").write_bytes(bytes(b))
    res = read_bag_passes(bag)
    assert res.stopped and "CRC mismatch" in res.stopped
    assert not res.passes  # the crossing is incomplete: refused, not assessed from damaged samples
