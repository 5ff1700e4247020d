"""Bounds check of an MCAP file before any reader allocates from its length fields (core).

rosbags' reader trusts the lengths in a file: a record that says it is 2**62 bytes long gives a
MemoryError, a chunk index that points outside the file a traceback, a zstd chunk may expand to any
size. ``check_mcap(path)`` walks the top-level records by seeking (it reads record headers, the
summary records and each chunk's compressed bytes, never more than one record at a time) and
raises ``McapBoundsError`` unless every length fits the file, every chunk declares at most
``MAX_CHUNK_BYTES`` uncompressed and (zstd) holds exactly one frame of exactly that size, and every
chunk index agrees with the chunk it points at. Record layouts follow the MCAP specification
(https://mcap.dev/spec): opcode u8, length u64, body.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

from backports import zstd

MAGIC = b"\x89MCAP0\r\n"
#: Largest uncompressed chunk accepted (rosbags cuts chunks at 1 MiB, ros2 bag's MCAP plugin at 768 KiB).
MAX_CHUNK_BYTES = 256 << 20
#: Largest summary record read whole (schemas, channels, chunk indexes, statistics).
_MAX_SUMMARY_RECORD = 16 << 20
_COMPRESSIONS = ("", "zstd", "lz4")


class McapBoundsError(ValueError):
    """A length field of the MCAP file does not fit the file (one line, names the byte offset)."""


@dataclass(frozen=True)
class _Chunk:
    record_length: int  # opcode + length + body
    compressed_size: int
    uncompressed_size: int


def _fail(pos: int, why: str) -> McapBoundsError:
    return McapBoundsError(f"record at byte {pos}: {why}")


def _string_at(body: bytes, off: int, pos: int) -> tuple[str, int]:
    if off + 4 > len(body):
        raise _fail(pos, "string length beyond its record")
    (n,) = struct.unpack_from("<I", body, off)
    if off + 4 + n > len(body):
        raise _fail(pos, f"string of {n} bytes beyond its record")
    try:
        return body[off + 4 : off + 4 + n].decode(), off + 4 + n
    except UnicodeDecodeError:
        raise _fail(pos, "string is not UTF-8") from None


def _check_frames(data: bytes, compression: str, usize: int, pos: int) -> None:
    """The compressed bytes hold exactly one frame that declares exactly ``usize`` bytes."""
    if compression == "zstd":
        try:
            info, size = zstd.get_frame_info(data), zstd.get_frame_size(data)
        except zstd.ZstdError as exc:
            raise _fail(pos, f"chunk is not one zstd frame ({exc})") from None
        if size != len(data) or info.decompressed_size != usize:
            got = f"zstd frame of {info.decompressed_size} bytes ({size} of {len(data)} compressed)"
            raise _fail(pos, f"{got}, the chunk says {usize}")
    elif compression == "lz4":
        import lz4.frame

        try:
            content = lz4.frame.get_frame_info(data).get("content_size")
        except RuntimeError as exc:
            raise _fail(pos, f"chunk is not an lz4 frame ({exc})") from None
        if content != usize:
            raise _fail(pos, f"lz4 frame declares {content} bytes, chunk says {usize}")
    elif len(data) != usize:
        raise _fail(pos, f"uncompressed chunk of {len(data)} bytes says {usize}")


def _chunk(fh, pos: int, length: int) -> _Chunk:
    if length < 40:
        raise _fail(pos, f"chunk record of {length} bytes is too short")
    head = fh.read(min(length, 40 + 1024))
    _start, _end, usize, _crc = struct.unpack_from("<QQQI", head, 0)
    compression, off = _string_at(head, 28, pos)
    if compression not in _COMPRESSIONS:
        raise _fail(pos, f"unknown chunk compression {compression!r}")
    if off + 8 > len(head):
        raise _fail(pos, "chunk header beyond its record")
    (csize,) = struct.unpack_from("<Q", head, off)
    if off + 8 + csize > length:
        raise _fail(pos, f"chunk data of {csize} bytes beyond its record of {length}")
    if usize > MAX_CHUNK_BYTES:
        raise _fail(pos, f"chunk of {usize} bytes uncompressed, more than {MAX_CHUNK_BYTES}")
    fh.seek(pos + 9 + off + 8)
    _check_frames(fh.read(csize), compression, usize, pos)
    return _Chunk(9 + length, csize, usize)


def _chunk_index(body: bytes, pos: int, size: int, chunks: dict[int, _Chunk]) -> None:
    if len(body) < 36:
        raise _fail(pos, "chunk index too short")
    _s, _e, start, clen, maplen = struct.unpack_from("<QQQQI", body, 0)
    off = 36 + maplen
    if off + 8 > len(body):
        raise _fail(pos, "chunk index offsets beyond its record")
    for k in range(36, off - 9, 10):
        (at,) = struct.unpack_from("<Q", body, k + 2)
        if at >= size:
            raise _fail(pos, f"message index offset {at} beyond the file ({size} bytes)")
    _compression, off = _string_at(body, off + 8, pos)
    if off + 16 > len(body):
        raise _fail(pos, "chunk index sizes beyond its record")
    csize, usize = struct.unpack_from("<QQ", body, off)
    if chunks.get(start) != _Chunk(clen, csize, usize):
        raise _fail(pos, f"chunk index for byte {start} does not match a chunk there")


def check_mcap(path) -> None:
    """Raise McapBoundsError unless every length in the MCAP file at ``path`` fits (see module doc).

    Parameters
    ----------
    path : str or os.PathLike
        A regular file (the caller has checked that: a FIFO would block here).
    """
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if fh.read(8) != MAGIC:
            raise McapBoundsError("not an MCAP file (bad magic)")
        pos, chunks, indexes = 8, {}, []
        while True:
            if pos + 9 > size:
                raise _fail(pos, "file ends without footer")
            fh.seek(pos)
            op, length = struct.unpack("<BQ", fh.read(9))
            if pos + 9 + length > size:
                raise _fail(pos, f"record 0x{op:02x} of {length} bytes beyond the file ({size} bytes)")
            if op == 0x06:
                chunks[pos] = _chunk(fh, pos, length)
            elif op in (0x08, 0x02):
                if length > _MAX_SUMMARY_RECORD:
                    raise _fail(pos, f"record 0x{op:02x} of {length} bytes")
                body = fh.read(length)
                if op == 0x08:
                    indexes.append((pos, body))
                else:
                    _footer(body, pos, size, fh)
                    break
            pos += 9 + length
    for at, body in indexes:
        _chunk_index(body, at, size, chunks)


def _footer(body: bytes, pos: int, size: int, fh) -> None:
    if len(body) < 20:
        raise _fail(pos, "footer too short")
    summary_start, offset_start, _crc = struct.unpack_from("<QQI", body, 0)
    if summary_start > pos or offset_start > pos:
        raise _fail(pos, f"footer points beyond itself (summary at {summary_start}, offsets at {offset_start})")
    fh.seek(pos + 9 + len(body))
    if fh.read(8) != MAGIC or pos + 9 + len(body) + 8 != size:
        raise _fail(pos, "no closing magic right after the footer")
