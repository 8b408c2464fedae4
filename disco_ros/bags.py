"""rosbag2 (MCAP) reading and writing for `disco record`, `disco replay` and `disco play`.

Writing goes through rosbags (`Writer(..., version=9, storage_plugin=MCAP)`) with the runtime's
typestore, so our own types (disco_msgs, control_msgs) carry their definitions in the bag.

Reading is a small streaming MCAP scanner of our own rather than rosbags' Reader, because a
truncated or corrupt bag must still yield every message before the damage and then a clear error
naming the byte offset and the message count (rosbags only says "File end magic is invalid").
It checks record lengths, chunk CRCs (when written) and decompresses zstd/lz4 chunks.

    for m in read_messages("run.mcap"):        # or the rosbag2 directory
        m.topic, m.typename, m.log_time, m.data (CDR bytes), m.offset
    # raises BagError("... truncated at byte 81234 (after 57 messages, last t=...)") at the damage
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F


class BagError(ValueError):
    """The bag cannot be read (fully); the message names the file, byte offset and message count."""


@dataclass
class BagMessage:
    topic: str
    typename: str
    log_time: int      # ns
    data: bytes        # CDR
    offset: int        # byte offset of the record (in the file, or of its chunk)
    index: int         # 0-based message index in the bag


def mcap_path(path: str | os.PathLike) -> Path:
    """The .mcap file of a bag given as a file or as a rosbag2 directory."""
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.mcap"))
        if not files:
            raise BagError(f"{p}: no .mcap file in the bag directory")
        if len(files) > 1:
            raise BagError(f"{p}: split bags ({len(files)} files) are not supported")
        return files[0]
    if not p.exists():
        raise BagError(f"{p}: no such bag")
    return p


def _str(buf: memoryview, i: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, i)
    if i + 4 + n > len(buf):
        raise ValueError("string runs past its record")
    return bytes(buf[i + 4:i + 4 + n]).decode("utf-8"), i + 4 + n


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        try:
            from compression import zstd  # Python 3.14
        except ImportError:
            from backports import zstd  # noqa: PLC0415
        return zstd.decompress(data)
    if kind == "lz4":
        import lz4.frame  # noqa: PLC0415
        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression '{kind}'")


class _Scanner:
    def __init__(self, path: Path):
        self.path = path
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str]] = {}
        self.count = 0
        self.last_time = None

    def where(self) -> str:
        last = f", last log time {self.last_time} ns" if self.last_time is not None else ""
        return f"after {self.count} messages{last}"

    def records(self, buf: memoryview, base: int, outer: bool) -> Iterator[BagMessage]:
        i = 0
        n = len(buf)
        while i < n:
            if i + 9 > n:
                raise BagError(f"{self.path}: truncated at byte {base + n}: record header at byte {base + i} "
                               f"is incomplete ({self.where()})")
            op = buf[i]
            (ln,) = struct.unpack_from("<Q", buf, i + 1)
            start = i + 9
            if start + ln > n:
                if op == OP_CHUNK and outer:   # keep the complete messages of a cut, uncompressed chunk
                    yield from self._partial_chunk(buf[start:], base + i)
                raise BagError(f"{self.path}: truncated at byte {base + n}: record (opcode 0x{op:02x}) at byte "
                               f"{base + i} needs {ln} bytes, {n - start} left ({self.where()})")
            body = buf[start:start + ln]
            try:
                if op == OP_SCHEMA:
                    (sid,) = struct.unpack_from("<H", body, 0)
                    name, _ = _str(body, 2)
                    self.schemas[sid] = name
                elif op == OP_CHANNEL:
                    cid, sid = struct.unpack_from("<HH", body, 0)
                    topic, _ = _str(body, 4)
                    self.channels[cid] = (topic, self.schemas.get(sid, ""))
                elif op == OP_MESSAGE:
                    cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", body, 0)
                    if cid not in self.channels:
                        raise ValueError(f"message on unknown channel {cid}")
                    topic, typ = self.channels[cid]
                    msg = BagMessage(topic, typ, int(log_time), bytes(body[22:]), base + i, self.count)
                    self.count += 1
                    self.last_time = msg.log_time
                    yield msg
                elif op == OP_CHUNK and outer:
                    _t0, _t1, usize, crc = struct.unpack_from("<QQQI", body, 0)
                    comp, j = _str(body, 28)
                    (rlen,) = struct.unpack_from("<Q", body, j)
                    recs = bytes(body[j + 8:j + 8 + rlen])
                    if len(recs) != rlen:
                        raise ValueError("chunk records run past the chunk")
                    data = _decompress(comp, recs, usize)
                    if crc and zlib.crc32(data) != crc:
                        raise ValueError("chunk CRC mismatch (corrupt data)")
                    yield from self.records(memoryview(data), base + i, outer=False)
                elif op == OP_FOOTER and outer:
                    return
            except BagError:
                raise
            except (ValueError, struct.error, UnicodeDecodeError) as e:
                raise BagError(f"{self.path}: corrupt record (opcode 0x{op:02x}) at byte {base + i}: {e} "
                               f"({self.where()})") from e
            i = start + ln
        if outer:
            raise BagError(f"{self.path}: truncated at byte {base + n}: the file ends without a footer ({self.where()})")


    def _partial_chunk(self, body: memoryview, base: int) -> Iterator[BagMessage]:
        try:
            comp, j = _str(body, 28)
        except (ValueError, struct.error):
            return
        if comp != "" or len(body) < j + 8:
            return
        recs = body[j + 8:]
        i = 0
        while i + 9 <= len(recs):
            (ln,) = struct.unpack_from("<Q", recs, i + 1)
            if i + 9 + ln > len(recs):
                break
            i += 9 + ln
        try:
            yield from self.records(recs[:i], base, outer=False)
        except BagError:
            return


def read_messages(path: str | os.PathLike, topics: set | None = None) -> Iterator[BagMessage]:
    """Stream every message of an MCAP bag in file order; BagError at the first damage."""
    p = mcap_path(path)
    raw = p.read_bytes()
    if len(raw) < len(MAGIC) or raw[:8] != MAGIC:
        raise BagError(f"{p}: not an MCAP file (bad magic at byte 0)")
    sc = _Scanner(p)
    for m in sc.records(memoryview(raw)[8:], 8, outer=True):
        if topics is None or m.topic in topics:
            yield m


def bag_topics(path) -> dict:
    """{topic: typename} from the bag's channels (scans the whole file)."""
    out = {}
    for m in read_messages(path):
        out.setdefault(m.topic, m.typename)
    return out


class BagWriter:
    """rosbag2 MCAP writer over rosbags with the runtime's typestore.

        with BagWriter("out_dir") as w:
            w.write("/topic", "pkg/msg/Type", t_ns, cdr_bytes)      # or w.write_msg(topic, msg, t_ns)
    """

    def __init__(self, path: str | os.PathLike, overwrite: bool = False):
        import shutil  # noqa: PLC0415

        from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: PLC0415

        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise BagError(f"{self.path}: already exists (pass --overwrite)")
            shutil.rmtree(self.path) if self.path.is_dir() else self.path.unlink()
        self._w = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._conns: dict = {}

    def __enter__(self):
        self._w.open()
        return self

    def __exit__(self, *exc):
        self._w.close()
        return False

    def _conn(self, topic: str, typename: str, latched: bool = False):
        key = (topic, typename)
        if key not in self._conns:
            from disco_ros.runtime import _types  # noqa: PLC0415

            kw = {"offered_qos_profiles": _latched_qos()} if latched else {}
            self._conns[key] = self._w.add_connection(topic, typename, typestore=_types.typestore(), **kw)
        return self._conns[key]

    def write(self, topic: str, typename: str, t_ns: int, data: bytes, latched: bool = False) -> None:
        self._w.write(self._conn(topic, typename, latched), int(t_ns), bytes(data))

    def write_msg(self, topic: str, msg, t_ns: int, latched: bool = False) -> None:
        from disco_ros.runtime import _types  # noqa: PLC0415

        typ = _types.type_name_of(msg)
        self.write(topic, typ, t_ns, _types.serialize(msg, typ), latched)


def _latched_qos():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    inf = QosTime(2147483647, 4294967295)
    return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, inf, inf,
                QosLiveliness.AUTOMATIC, inf, False)]


def deserialize(m: BagMessage):
    from disco_ros.runtime import _types  # noqa: PLC0415

    try:
        return _types.deserialize(m.data, m.typename)
    except Exception as e:  # noqa: BLE001
        raise BagError(f"message {m.index} on {m.topic} ({m.typename}) at byte {m.offset} does not "
                       f"deserialize: {e}") from e
