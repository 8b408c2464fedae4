"""rosbag2 (MCAP) reading and writing for `disco record`, `disco replay` and `disco play`.

Writing goes through rosbags (`Writer(..., version=9, storage_plugin=MCAP)`). Each connection
carries the type hash rosidl generated for the interface (RIHS01, read from the installed type
description ``share/<pkg>/<kind>/<Name>.json``, the same hash rclpy/Fast DDS announce for the
topic) and its message definition in ros2msg form (the installed ``.msg`` files of the type and of
every type it references; ros2idl from the ``.idl`` files where a ``.msg`` is missing).
Messages are CDR bytes as rclpy serialises them (``rclpy.serialization``).

Reading is a small streaming MCAP scanner of our own rather than rosbags' Reader, because a
truncated or corrupt bag must still yield every message before the damage and then a clear error
naming the byte offset and the message count (rosbags only says "File end magic is invalid").
It checks record lengths, chunk CRCs (when written) and decompresses zstd/lz4 chunks. It reads any
rosbag2 MCAP bag, including those written before the move to rclpy (same layout, same CDR).

    for m in read_messages("run.mcap"):        # or the rosbag2 directory
        m.topic, m.typename, m.log_time, m.data (CDR bytes), m.offset
    # raises BagError("... truncated at byte 81234 (after 57 messages, last t=...)") at the damage
"""
from __future__ import annotations

import functools
import json
import os
import struct
import sys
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


# ------------------------------------------------------------------------------------------ types
def _share_dir(pkg: str) -> Path:
    """share/<pkg> in the ament prefixes (AMENT_PREFIX_PATH, else this interpreter's prefix, where
    the ros-jazzy wheels and our CMake-built interface packages install)."""
    prefixes = [x for x in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if x]
    prefixes += [sys.prefix, sys.base_prefix]
    for prefix in prefixes:
        d = Path(prefix) / "share" / pkg
        if d.is_dir():
            return d
    raise BagError(f"interface package {pkg!r} is not installed (no share/{pkg} in {prefixes})")


def _split_type(typename: str) -> tuple[str, str, str]:
    parts = typename.strip("/").split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise BagError(f"type name {typename!r}: expected 'pkg/msg/Name'")
    return parts[0], parts[1], parts[2]


@functools.lru_cache(maxsize=None)
def type_description(typename: str) -> dict:
    """The type description rosidl generated for `typename` (share/<pkg>/<kind>/<Name>.json)."""
    pkg, kind, name = _split_type(typename)
    f = _share_dir(pkg) / kind / f"{name}.json"
    if not f.exists():
        raise BagError(f"{typename}: no type description {f} (is {pkg} built with rosidl for Jazzy?)")
    return json.loads(f.read_text())


@functools.lru_cache(maxsize=None)
def type_hash(typename: str) -> str:
    """The RIHS01 type hash rosidl generated for `typename` ("RIHS01_<64 hex>")."""
    full = "/".join(_split_type(typename))
    for h in type_description(full).get("type_hashes", []):
        if h.get("type_name") == full:
            return h["hash_string"]
    raise BagError(f"{full}: its type description names no hash for it")


def _referenced_types(typename: str) -> list[str]:
    desc = type_description("/".join(_split_type(typename)))["type_description_msg"]
    return [d["type_name"] for d in desc.get("referenced_type_descriptions", [])]


@functools.lru_cache(maxsize=None)
def message_definition(typename: str) -> str:
    """The rosbag2 message definition of `typename`: its .msg text, then every referenced type's
    after a ``====...`` + ``MSG: pkg/Name`` line (as rosbag2 writes it); ros2idl when a .msg
    file is missing."""
    full = "/".join(_split_type(typename))
    types = [full] + _referenced_types(full)
    files = []
    for t in types:
        pkg, kind, name = _split_type(t)
        files.append((t, pkg, name, _share_dir(pkg) / kind / f"{name}.msg", _share_dir(pkg) / kind / f"{name}.idl"))
    if all(f[3].exists() for f in files):
        parts = [files[0][3].read_text().rstrip("\n")]
        for t, pkg, name, msg, _idl in files[1:]:
            parts.append(f"{'=' * 80}\nMSG: {pkg}/{name}\n{msg.read_text().rstrip(chr(10))}")
        return "\n".join(parts) + "\n"
    missing = [str(f[4]) for f in files if not f[4].exists()]
    if missing:
        raise BagError(f"{full}: no .msg or .idl definition for {missing}")
    return "\n".join(f"{'=' * 80}\nIDL: {t}\n{idl.read_text()}" for t, _p, _n, _m, idl in files)


class BagWriter:
    """rosbag2 MCAP writer over rosbags; connections carry rosidl's type hash and definition.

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

    def add_topic(self, topic: str, typename: str, latched: bool = False):
        """Register a connection (type hash + definition); write() does it on first use."""
        key = (topic, typename)
        if key not in self._conns:
            typename = "/".join(_split_type(typename))
            kw = {"offered_qos_profiles": _latched_qos()} if latched else {}
            self._conns[key] = self._w.add_connection(topic, typename, msgdef=message_definition(typename),
                                                      rihs01=type_hash(typename), **kw)
        return self._conns[key]

    def write(self, topic: str, typename: str, t_ns: int, data: bytes, latched: bool = False) -> None:
        self._w.write(self.add_topic(topic, typename, latched), int(t_ns), bytes(data))

    def write_msg(self, topic: str, msg, t_ns: int, latched: bool = False) -> None:
        from rclpy.serialization import serialize_message  # noqa: PLC0415

        from disco_ros.runtime import interface_name  # noqa: PLC0415

        self.write(topic, interface_name(msg), t_ns, serialize_message(msg), latched)


def _latched_qos():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    inf = QosTime(2147483647, 4294967295)
    return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, inf, inf,
                QosLiveliness.AUTOMATIC, inf, False)]


def bag_connections(path: str | os.PathLike) -> dict:
    """{topic: {"type", "type_description_hash", "message_count", "qos"}} from the bag's
    metadata.yaml (a rosbag2 directory; what rosbag2 and rosbags check a bag's types against)."""
    import yaml  # noqa: PLC0415

    p = Path(path)
    meta = (p if p.is_dir() else p.parent) / "metadata.yaml"
    if not meta.exists():
        raise BagError(f"{p}: no metadata.yaml")
    info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
    out = {}
    for t in info.get("topics_with_message_count", []):
        md = t["topic_metadata"]
        out[md["name"]] = {"type": md["type"], "type_description_hash": md.get("type_description_hash", ""),
                           "message_count": t.get("message_count", 0),
                           "qos": md.get("offered_qos_profiles", "")}
    return out


def deserialize(m: BagMessage):
    """The bag message as an instance of the generated rosidl class of its type."""
    from rclpy.serialization import deserialize_message  # noqa: PLC0415

    from disco_ros.runtime import get_interface  # noqa: PLC0415

    try:
        return deserialize_message(bytes(m.data), get_interface(m.typename))
    except Exception as e:  # noqa: BLE001
        raise BagError(f"message {m.index} on {m.topic} ({m.typename}) at byte {m.offset} does not "
                       f"deserialize: {e}") from e
