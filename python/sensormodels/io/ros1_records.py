"""A reader of ROS1 bag records that does not need the bag's index.

A ROS1 bag (format 2.0, and the older ``#ROSRECORD V1.2``) is a sequence of records, each a
length-prefixed header of ``name=value`` fields and a length-prefixed data block. ``rosbags``
reads a 2.0 bag through its index, and refuses bags whose index is not standard (the demo bag of
``laser_scan_matcher`` declares index records 20 bytes an entry for 12-byte entries). This reader
walks the records instead: chunks (op 0x05) and the connection (0x07) and message (0x02) records
in them; index data records (0x04) are skipped by their entry count, not their declared length.
It also reads 1.2 bags, whose message records carry topic and type in their own headers.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from ..errors import FileFormatError

OP_MESSAGE_DEF = 0x01
OP_MESSAGE = 0x02
OP_BAG_HEADER = 0x03
OP_INDEX = 0x04
OP_CHUNK = 0x05
OP_CHUNK_INFO = 0x06
OP_CONNECTION = 0x07
#: Bytes per index entry: version 0 (1.2: time + 64-bit offset), version 1 (2.0: time + 32-bit).
INDEX_ENTRY_BYTES = {0: 16, 1: 12}


@dataclass(frozen=True)
class RawMessage:
    """One serialised message with its topic, type and receive time (ns)."""

    topic: str
    msgtype: str
    time_ns: int
    data: bytes


def _records(
    buf: bytes, pos: int, end: int, path: Path
) -> Iterator[tuple[dict[str, bytes], int, int]]:
    """(header fields, data start, data end) of each record in ``buf[pos:end]``."""
    while pos < end:
        if pos + 4 > end:
            raise FileFormatError(path, f"truncated record header length at byte {pos}")
        (hlen,) = struct.unpack_from("<I", buf, pos)
        header_end = pos + 4 + hlen
        if header_end + 4 > end:
            raise FileFormatError(
                path, f"record at byte {pos} runs past the end ({hlen}-byte header)"
            )
        fields = _fields(buf[pos + 4 : header_end], pos, path)
        (dlen,) = struct.unpack_from("<I", buf, header_end)
        data_start = header_end + 4
        op = fields.get("op", b"\xff")[0]
        if op == OP_INDEX:
            # Trust the entry count over the declared length (see the module docs).
            version = struct.unpack("<I", fields["ver"])[0]
            count = struct.unpack("<I", fields["count"])[0]
            dlen = count * INDEX_ENTRY_BYTES.get(version, dlen // max(count, 1))
        if data_start + dlen > end:
            raise FileFormatError(
                path, f"record at byte {pos} declares {dlen} data bytes past the end"
            )
        yield fields, data_start, data_start + dlen
        pos = data_start + dlen


def _fields(header: bytes, pos: int, path: Path) -> dict[str, bytes]:
    fields: dict[str, bytes] = {}
    i = 0
    while i < len(header):
        (flen,) = struct.unpack_from("<I", header, i)
        name, sep, value = header[i + 4 : i + 4 + flen].partition(b"=")
        if not sep:
            raise FileFormatError(path, f"record header at byte {pos} has a field without '='")
        fields[name.decode()] = value
        i += 4 + flen
    return fields


def _time_ns(fields: dict[str, bytes]) -> int:
    if "time" in fields:
        sec, nsec = struct.unpack("<II", fields["time"])
    else:
        sec, nsec = struct.unpack("<I", fields["sec"])[0], struct.unpack("<I", fields["nsec"])[0]
    return sec * 1_000_000_000 + nsec


def read_raw_messages(path: str | Path) -> Iterator[RawMessage]:
    """Every message of a ROS1 bag (2.0 or 1.2), in file order, without using its index; a
    malformed record is a :class:`FileFormatError` naming the file."""
    path = Path(path)
    try:
        yield from _read(path)
    except FileFormatError:  # (a ValueError: not to be wrapped again)
        raise
    except KeyError as exc:
        raise FileFormatError(path, f"a record lacks its {exc.args[0]!r} field") from None
    except (struct.error, IndexError, UnicodeDecodeError, ValueError, OSError, EOFError) as exc:
        why = f"{type(exc).__name__}: {exc}"
        raise FileFormatError(path, f"malformed record ({why})") from None


def _read(path: Path) -> Iterator[RawMessage]:
    buf = path.read_bytes()
    magic, _, _ = buf[:32].partition(b"\n")
    pos = len(magic) + 1
    if magic == b"#ROSBAG V2.0":
        yield from _read_v20(buf, pos, path)
    elif magic == b"#ROSRECORD V1.2":
        yield from _read_v12(buf, pos, path)
    else:
        raise FileFormatError(path, f"not a ROS1 bag: magic {magic[:20]!r}")


def _read_v20(buf: bytes, pos: int, path: Path) -> Iterator[RawMessage]:
    connections: dict[int, tuple[str, str]] = {}
    for fields, start, end in _records(buf, pos, len(buf), path):
        if fields["op"][0] != OP_CHUNK:
            continue
        compression = fields["compression"].decode()
        chunk = _decompress(buf[start:end], compression, path)
        for f, s, e in _records(chunk, 0, len(chunk), path):
            op = f["op"][0]
            if op == OP_CONNECTION:
                conn = struct.unpack("<I", f["conn"])[0]
                inner = _fields(chunk[s:e], s, path)
                connections[conn] = (f["topic"].decode(), inner["type"].decode())
            elif op == OP_MESSAGE:
                conn = struct.unpack("<I", f["conn"])[0]
                if conn not in connections:
                    raise FileFormatError(path, f"message of unknown connection {conn} in a chunk")
                topic, msgtype = connections[conn]
                yield RawMessage(topic, msgtype, _time_ns(f), chunk[s:e])


def _read_v12(buf: bytes, pos: int, path: Path) -> Iterator[RawMessage]:
    first = next(_records(buf, pos, len(buf), path))[0]
    index_pos = struct.unpack("<Q", first["index_pos"])[0] if "index_pos" in first else len(buf)
    # Messages lie between the file header and the index; the index is not needed.
    for fields, start, end in _records(buf, pos, index_pos or len(buf), path):
        if fields["op"][0] == OP_MESSAGE:
            yield RawMessage(
                fields["topic"].decode(), fields["type"].decode(), _time_ns(fields), buf[start:end]
            )


def _decompress(data: bytes, compression: str, path: Path) -> bytes:
    if compression == "none":
        return data
    if compression == "bz2":
        return bz2.decompress(data)
    if compression == "lz4":
        import lz4.frame  # rosbags depends on lz4

        return bytes(lz4.frame.decompress(data))
    raise FileFormatError(path, f"chunk compression {compression!r}: expected none, bz2 or lz4")
