"""Interface types for the Zenoh backend: rosbags typestore + repo .msg/.srv/.action files.

- Standard messages come from rosbags' ROS2_JAZZY typestore.
- ``disco_msgs/`` and ``disco_ros/interfaces/<pkg>/{msg,srv,action}`` are parsed here. rosbags has
  no .srv/.action parser and forces ``/msg/`` into parsed names, so each section is parsed as a
  message and renamed, the way rosidl generates them:

  * ``pkg/srv/X``    -> ``pkg/srv/X_Request``, ``pkg/srv/X_Response``, ``pkg/srv/X_Event`` and the
    service description ``pkg/srv/X`` (request_message, response_message, event_message) whose
    RIHS01 hash is the service type hash rmw_zenoh puts in key expressions;
  * ``pkg/action/X`` -> ``X_Goal``, ``X_Result``, ``X_Feedback``, the services ``X_SendGoal``
    (goal_id + goal / accepted + stamp) and ``X_GetResult`` (goal_id / status + result), and
    ``X_FeedbackMessage`` (goal_id + feedback).

- Message classes are subclasses of the rosbags dataclasses that accept keyword construction with
  rosidl-like defaults for every field (0, "", False, [], nested defaults, zero-filled numpy
  arrays for fixed numeric arrays, empty numpy arrays for numeric sequences). They are installed
  in the typestore, so deserialized messages are instances of the same classes.
"""
from __future__ import annotations

import os
import re
import threading
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

_LOCK = threading.RLock()
_STATE: dict[str, Any] = {}

NUMPY_DTYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8,
    "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
    "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
    "float32": np.float32, "float64": np.float64,
}

_REPO_ROOT = Path(__file__).resolve().parents[2]


class InterfaceError(LookupError):
    """Unknown or malformed interface name."""


def _interface_roots() -> list[tuple[str | None, Path]]:
    """(package name or None = one folder per package, path) of every interface root."""
    roots: list[tuple[str | None, Path]] = []
    for extra in os.environ.get("DISCO_INTERFACE_PATH", "").split(os.pathsep):
        if extra:
            roots.append((None, Path(extra)))
    disco_msgs = _REPO_ROOT / "disco_msgs"
    if disco_msgs.is_dir():
        roots.append(("disco_msgs", disco_msgs))
    roots.append((None, Path(__file__).resolve().parents[1] / "interfaces"))
    return roots


def _split_sections(text: str, n: int, path: Path) -> list[str]:
    parts = re.split(r"^---[ \t]*$", text, flags=re.M)
    if len(parts) != n:
        raise InterfaceError(f"{path}: expected {n} sections separated by '---', got {len(parts)}")
    return parts


def _parse_section(text: str, pkg: str, name: str, final: str) -> dict:
    """Parse one message section as pkg/msg/<name> and rename it to `final`."""
    tmp = f"{pkg}/msg/{name}"
    parsed = get_types_from_msg(text, tmp)
    consts, fields = parsed[tmp]
    if not fields:
        fields = [("structure_needs_at_least_one_member", (Nodetype.BASE, ("uint8", 0)))]
    out = {k: v for k, v in parsed.items() if k != tmp}
    out[final] = (consts, fields)
    return out


def _name(t: str) -> tuple:
    return (Nodetype.NAME, t)


def _service_types(pkg: str, kind: str, base: str, req: dict, res: dict) -> dict:
    """Types rosidl generates around a request/response pair (event + service description)."""
    out: dict = {}
    out.update(req)
    out.update(res)
    full = f"{pkg}/{kind}/{base}"
    out[f"{full}_Event"] = ([], [
        ("info", _name("service_msgs/msg/ServiceEventInfo")),
        ("request", (Nodetype.SEQUENCE, (_name(f"{full}_Request"), 1))),
        ("response", (Nodetype.SEQUENCE, (_name(f"{full}_Response"), 1))),
    ])
    out[full] = ([], [
        ("request_message", _name(f"{full}_Request")),
        ("response_message", _name(f"{full}_Response")),
        ("event_message", _name(f"{full}_Event")),
    ])
    return out


def _load_file(path: Path, pkg: str) -> tuple[dict, tuple[str, str, str]]:
    text = path.read_text()
    base, ext = path.stem, path.suffix
    if ext == ".msg":
        full = f"{pkg}/msg/{base}"
        return _parse_section(text, pkg, base, full), (pkg, "msg", base)
    if ext == ".srv":
        rq, rs = _split_sections(text, 2, path)
        full = f"{pkg}/srv/{base}"
        types = _service_types(pkg, "srv", base,
                               _parse_section(rq, pkg, f"{base}_Request", f"{full}_Request"),
                               _parse_section(rs, pkg, f"{base}_Response", f"{full}_Response"))
        return types, (pkg, "srv", base)
    if ext == ".action":
        g, r, f = _split_sections(text, 3, path)
        full = f"{pkg}/action/{base}"
        types: dict = {}
        types.update(_parse_section(g, pkg, f"{base}_Goal", f"{full}_Goal"))
        types.update(_parse_section(r, pkg, f"{base}_Result", f"{full}_Result"))
        types.update(_parse_section(f, pkg, f"{base}_Feedback", f"{full}_Feedback"))
        uuid = _name("unique_identifier_msgs/msg/UUID")
        types.update(_service_types(
            pkg, "action", f"{base}_SendGoal",
            {f"{full}_SendGoal_Request": ([], [("goal_id", uuid), ("goal", _name(f"{full}_Goal"))])},
            {f"{full}_SendGoal_Response": ([], [
                ("accepted", (Nodetype.BASE, ("bool", 0))),
                ("stamp", _name("builtin_interfaces/msg/Time"))])}))
        types.update(_service_types(
            pkg, "action", f"{base}_GetResult",
            {f"{full}_GetResult_Request": ([], [("goal_id", uuid)])},
            {f"{full}_GetResult_Response": ([], [
                ("status", (Nodetype.BASE, ("int8", 0))),
                ("result", _name(f"{full}_Result"))])}))
        types[f"{full}_FeedbackMessage"] = ([], [
            ("goal_id", uuid), ("feedback", _name(f"{full}_Feedback"))])
        return types, (pkg, "action", base)
    raise InterfaceError(f"{path}: unknown interface file type")


def _collect() -> tuple[dict, list[tuple[str, str, str]]]:
    types: dict = {}
    found: list[tuple[str, str, str]] = []
    for pkg, root in _interface_roots():
        if not root.is_dir():
            continue
        pkg_dirs = [(pkg, root)] if pkg else [(p.name, p) for p in sorted(root.iterdir()) if p.is_dir()]
        for pname, pdir in pkg_dirs:
            for kind, ext in (("msg", ".msg"), ("srv", ".srv"), ("action", ".action")):
                for f in sorted((pdir / kind).glob(f"*{ext}")):
                    t, key = _load_file(f, pname)
                    types.update(t)
                    found.append(key)
    return types, found


def _default_for(desc: tuple, store) -> Any:
    node, rest = desc
    if node == Nodetype.BASE:
        typ, _ = rest
        if typ == "string":
            return ""
        if typ == "bool":
            return False
        if typ.startswith("float"):
            return 0.0
        return 0
    if node == Nodetype.NAME:
        return store.types[rest]()
    sub, length = rest
    if node == Nodetype.ARRAY:
        if sub[0] == Nodetype.BASE:
            if sub[1][0] == "string":
                return [""] * length
            return np.zeros(length, dtype=NUMPY_DTYPES[sub[1][0]])
        return [store.types[sub[1]]() for _ in range(length)]
    # sequence
    if sub[0] == Nodetype.BASE and sub[1][0] != "string":
        return np.zeros(0, dtype=NUMPY_DTYPES[sub[1][0]])
    return []


def _make_class(typename: str, base: type, store) -> type:
    from rosbags.typesys.base import normalize_fieldname

    fielddefs = store.fielddefs[typename][1]
    names = [normalize_fieldname(n) for n, _ in fielddefs]
    descs = [d for _, d in fielddefs]
    n_fields = len(names)
    base_init = base.__init__
    index = {n: i for i, n in enumerate(names)}

    def __init__(self, *args, **kwargs):  # noqa: N807
        if len(args) == n_fields and not kwargs:  # fast path: deserializer
            base_init(self, *args)
            return
        if len(args) > n_fields:
            raise TypeError(f"{typename}: {len(args)} positional values for {n_fields} fields")
        values = list(args) + [None] * (n_fields - len(args))
        given = [True] * len(args) + [False] * (n_fields - len(args))
        for k, v in kwargs.items():
            i = index.get(k)
            if i is None:
                raise TypeError(f"{typename} has no field {k!r} (fields: {', '.join(names)})")
            values[i] = v
            given[i] = True
        for i in range(n_fields):
            if not given[i]:
                values[i] = _default_for(descs[i], store)
            else:
                values[i] = _coerce_value(values[i], descs[i], names[i], typename)
        base_init(self, *values)

    def __eq__(self, other):  # noqa: N807  (numpy fields: element-wise, not ambiguous truth)
        if getattr(other, "__msgtype__", None) != typename:
            return NotImplemented
        for n in names:
            a, b = getattr(self, n), getattr(other, n)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(np.asarray(a), np.asarray(b)):
                    return False
            elif a != b:
                return False
        return True

    short = typename.split("/")[-1]
    cls = type(short, (base,), {
        "__init__": __init__,
        "__eq__": __eq__,
        "__hash__": None,
        "__module__": f"disco_ros.runtime.types.{typename.split('/')[0]}",
        "__qualname__": short,
        "_fields_and_field_types": dict(zip(names, [_desc_str(d) for d in descs])),
        "get_fields_and_field_types": classmethod(lambda c: dict(c._fields_and_field_types)),
        "__slots__": (),
        "__typename__": typename,
    })
    for cname, _ctype, cval in store.fielddefs[typename][0]:
        setattr(cls, cname, cval)
    return cls


def _desc_str(desc: tuple) -> str:
    node, rest = desc
    if node == Nodetype.BASE:
        return rest[0] if not rest[1] else f"{rest[0]}<={rest[1]}"
    if node == Nodetype.NAME:
        return rest
    sub, n = rest
    inner = _desc_str(sub)
    if node == Nodetype.ARRAY:
        return f"{inner}[{n}]"
    return f"sequence<{inner}, {n}>" if n else f"sequence<{inner}>"


def _coerce_value(value: Any, desc: tuple, field: str, typename: str) -> Any:
    """Bring user values into the shape rosbags' serializer expects (numpy for numeric arrays)."""
    node, rest = desc
    if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        sub = rest[0]
        if sub[0] == Nodetype.BASE and sub[1][0] != "string":
            dt = NUMPY_DTYPES[sub[1][0]]
            if isinstance(value, (bytes, bytearray, memoryview)) and dt == np.uint8:
                value = np.frombuffer(value, dtype=np.uint8)
            if not (isinstance(value, np.ndarray) and value.dtype == dt and value.ndim == 1
                    and value.flags.c_contiguous):
                try:
                    value = np.ascontiguousarray(np.asarray(value).reshape(-1), dtype=dt)
                except (TypeError, ValueError) as exc:
                    raise TypeError(f"{typename}.{field}: cannot convert to {dt.__name__} array: {exc}") from exc
            if node == Nodetype.ARRAY and len(value) != rest[1]:
                raise ValueError(f"{typename}.{field}: expected {rest[1]} values, got {len(value)}")
            return value
        # rclpy's rule: any sequence but a str (a str would go out as one string per character)
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise TypeError(f"{typename}.{field}: expected a sequence, got {type(value).__name__}")
        if not isinstance(value, list):
            value = list(value)
        if sub[0] == Nodetype.BASE and not all(isinstance(v, str) for v in value):  # string items
            bad = next(v for v in value if not isinstance(v, str))
            raise TypeError(f"{typename}.{field}: expected str items, got {type(bad).__name__}")
        if node == Nodetype.ARRAY and len(value) != rest[1]:
            raise ValueError(f"{typename}.{field}: expected {rest[1]} values, got {len(value)}")
        return value
    if node == Nodetype.BASE:
        typ = rest[0]
        if typ == "string":
            if not isinstance(value, str):
                raise TypeError(f"{typename}.{field}: expected str, got {type(value).__name__}")
        elif typ == "bool":
            value = bool(value)
        elif typ.startswith("float"):
            value = float(value)
        else:
            if isinstance(value, float) and not value.is_integer():
                raise TypeError(f"{typename}.{field}: expected an integer, got {value!r}")
            value = int(value)
    return value


def prepare(msg: Any, typename: str, store) -> None:
    """Coerce fields assigned after construction (lists -> numpy, ints -> floats) in place."""
    for (name, desc) in store.fielddefs[typename][1]:
        node, rest = desc
        if node == Nodetype.NAME:
            sub = getattr(msg, name)
            if getattr(sub, "__msgtype__", None) != rest:
                raise TypeError(f"{typename}.{name}: expected {rest}, got {type(sub).__name__}")
            prepare(sub, rest, store)
        elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub = rest[0]
            val = getattr(msg, name)
            if sub[0] == Nodetype.NAME:
                if node == Nodetype.ARRAY and len(val) != rest[1]:
                    raise ValueError(f"{typename}.{name}: expected {rest[1]} items, got {len(val)}")
                for item in val:
                    if getattr(item, "__msgtype__", None) != sub[1]:
                        raise TypeError(f"{typename}.{name}[]: expected {sub[1]}, got {type(item).__name__}")
                    prepare(item, sub[1], store)
            else:
                new = _coerce_value(val, desc, name, typename)
                if new is not val:
                    setattr(msg, name, new)
        else:
            typ = rest[0]
            val = getattr(msg, name)
            if typ == "string":
                if not isinstance(val, str):
                    raise TypeError(f"{typename}.{name}: expected str, got {type(val).__name__}")
            elif typ.startswith("float"):
                if not isinstance(val, float):
                    setattr(msg, name, _coerce_value(val, desc, name, typename))
            elif typ == "bool":
                if not isinstance(val, bool):
                    setattr(msg, name, bool(val))
            elif not isinstance(val, int) or isinstance(val, bool):
                setattr(msg, name, _coerce_value(val, desc, name, typename))


class _Service:
    """rclpy-like service type: ``.Request``, ``.Response``, ``.Event``."""


class _Action:
    """rclpy-like action type: ``.Goal``, ``.Result``, ``.Feedback``, ``.Impl``."""


def _build() -> dict[str, Any]:
    store = get_typestore(Stores.ROS2_JAZZY)
    types, found = _collect()
    new = {k: v for k, v in types.items() if k not in store.fielddefs}
    store.register(new)
    # rosidl maps .msg `char` to IDL uint8 (type id 3) while rosbags hashes it as char (13): with
    # `char` left as is the service hashes (via service_msgs/ServiceEventInfo.client_gid) differ
    # from ROS 2's. Same bytes on the wire, so rewrite it everywhere.
    for name, (consts, fields) in list(store.fielddefs.items()):
        store.fielddefs[name] = (consts, [(n, _char_to_uint8(d)) for n, d in fields])
    # wrap every class (dependency order is irrelevant: defaults are built lazily)
    for name in list(store.types):
        store.types[name] = _make_class(name, store.types[name], store)
    store.cache.clear()
    interfaces: dict[str, Any] = {}
    for name in store.types:
        if "/msg/" in name:
            interfaces[name] = store.types[name]
    for pkg, kind, base in found:
        full = f"{pkg}/{kind}/{base}"
        if kind == "srv":
            interfaces[full] = _make_service(full, store)
        elif kind == "action":
            interfaces[full] = _make_action(full, store)
    return {"store": store, "interfaces": interfaces}


def _char_to_uint8(desc: tuple) -> tuple:
    node, rest = desc
    if node == Nodetype.BASE:
        return (node, ("uint8", rest[1])) if rest[0] == "char" else desc
    if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return (node, (_char_to_uint8(rest[0]), rest[1]))
    return desc


def _make_service(full: str, store) -> type:
    cls = type(full.split("/")[-1], (_Service,), {
        "Request": store.types[f"{full}_Request"],
        "Response": store.types[f"{full}_Response"],
        "Event": store.types[f"{full}_Event"],
        "__typename__": full,
        "__module__": f"disco_ros.runtime.types.{full.split('/')[0]}",
    })
    return cls


def _make_action(full: str, store) -> type:
    impl = type("Impl", (), {
        "SendGoalService": _make_service(f"{full}_SendGoal", store),
        "GetResultService": _make_service(f"{full}_GetResult", store),
        "FeedbackMessage": store.types[f"{full}_FeedbackMessage"],
        "GoalStatusMessage": store.types["action_msgs/msg/GoalStatusArray"],
    })
    return type(full.split("/")[-1], (_Action,), {
        "Goal": store.types[f"{full}_Goal"],
        "Result": store.types[f"{full}_Result"],
        "Feedback": store.types[f"{full}_Feedback"],
        "Impl": impl,
        "__typename__": full,
        "__module__": f"disco_ros.runtime.types.{full.split('/')[0]}",
    })


def _state() -> dict[str, Any]:
    if not _STATE:
        with _LOCK:
            if not _STATE:
                _STATE.update(_build())
    return _STATE


def typestore():
    return _state()["store"]


def get_interface(name: str) -> type:
    """Class for ``pkg/msg/Name``, ``pkg/srv/Name`` or ``pkg/action/Name`` (``pkg/Name``: msg)."""
    parts = name.strip("/").split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] not in ("msg", "srv", "action"):
        raise InterfaceError(f"interface name {name!r} is not of the form pkg/msg|srv|action/Name")
    full = "/".join(parts)
    interfaces = _state()["interfaces"]
    if full not in interfaces:
        near = sorted(k for k in interfaces if k.split("/")[0] == parts[0])[:12]
        hint = f" (known in {parts[0]}: {', '.join(near)})" if near else ""
        raise InterfaceError(f"unknown interface {full!r}{hint}")
    return interfaces[full]


def list_interfaces() -> list[str]:
    return sorted(_state()["interfaces"])


def type_name_of(obj_or_cls: Any) -> str:
    """ROS type name of a message/service/action class or instance."""
    t = getattr(obj_or_cls, "__typename__", None) or getattr(obj_or_cls, "__msgtype__", None)
    if not t:
        raise TypeError(f"{obj_or_cls!r} is not a runtime interface type")
    return t


def type_hash(typename: str) -> str:
    cache = _state().setdefault("hashes", {})
    h = cache.get(typename)
    if h is None:
        h = cache[typename] = typestore().hash_rihs01(typename)
    return h


def dds_type_name(typename: str) -> str:
    """``std_msgs/msg/String`` -> ``std_msgs::msg::dds_::String_`` (rmw_zenoh/DDS mangling)."""
    pkg, kind, base = typename.split("/")
    return f"{pkg}::{kind}::dds_::{base}_"


def ros_type_name(dds: str) -> str:
    """Inverse of dds_type_name."""
    parts = dds.split("::")
    if len(parts) == 4 and parts[2] == "dds_" and parts[3].endswith("_"):
        return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"
    return dds


def serialize(msg: Any, typename: str) -> bytes | memoryview:
    store = typestore()
    if getattr(msg, "__msgtype__", None) != typename:
        raise TypeError(f"expected a {typename} message, got {type(msg).__module__}.{type(msg).__name__}")
    prepare(msg, typename, store)
    return store.serialize_cdr(msg, typename)


def deserialize(data: bytes | bytearray | memoryview, typename: str) -> Any:
    return typestore().deserialize_cdr(data, typename)


def serialize_message(message: Any) -> bytes:
    """CDR bytes (with the 4-byte encapsulation header) of a message instance, as
    ``rclpy.serialization.serialize_message``: the bytes rmw_zenoh sends and rosbag2 stores.

    Raises TypeError when `message` is not a message instance or a field has the wrong type
    (the text names the field).
    """
    if isinstance(message, type) or getattr(message, "__msgtype__", None) is None:
        raise TypeError(f"serialize_message: expected a message instance, got {message!r}")
    return bytes(serialize(message, message.__msgtype__))


def deserialize_message(serialized_message: bytes | bytearray | memoryview, message_type: type) -> Any:
    """Instance of the message class `message_type` decoded from CDR bytes, as
    ``rclpy.serialization.deserialize_message``.

    Raises TypeError when `message_type` is not a message class, ValueError when the bytes do
    not decode as that type.
    """
    typename = getattr(message_type, "__msgtype__", None) if isinstance(message_type, type) else None
    if typename is None:
        raise TypeError(f"deserialize_message: message_type must be a message class, got {message_type!r}")
    try:
        return deserialize(serialized_message, typename)
    except Exception as exc:  # noqa: BLE001  (rosbags raises SerdeError, struct.error, IndexError...)
        raise ValueError(f"deserialize_message: {len(serialized_message)} bytes are not a valid "
                         f"{typename}: {exc}") from exc
