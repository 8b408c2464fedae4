"""Shared by the `disco topic|service|node` commands: a short-lived hidden node, message <-> plain
data (YAML) conversion that works for both runtime backends, and name filters like ros2cli's.

Imports the runtime only inside functions (every CLI module is imported to build the parser).
"""
from __future__ import annotations

import contextlib
import os
import time
from typing import Any, Iterator

HIDDEN_PREFIX = "_"


def is_hidden(name: str) -> bool:
    """ros2cli's rule: a name with any token starting with '_' is hidden."""
    return any(tok.startswith(HIDDEN_PREFIX) for tok in name.strip("/").split("/") if tok)


@contextlib.contextmanager
def cli_node(kind: str, spin_time: float = 0.3) -> Iterator[Any]:
    """A hidden node ``_disco_<kind>_<pid>`` on the current domain; waits `spin_time` seconds for
    graph discovery before handing it out."""
    from disco_ros import runtime as rt

    rt.init(args=[])
    node = rt.Node(f"_disco_{kind}_{os.getpid()}", start_parameter_services=False)
    try:
        deadline = time.monotonic() + spin_time
        while time.monotonic() < deadline:
            rt.spin_once(node, timeout_sec=min(0.05, max(deadline - time.monotonic(), 0.0)))
        yield node
    finally:
        try:
            node.destroy_node()
        finally:
            rt.try_shutdown()


def names_and_types(node: Any, what: str, include_hidden: bool = False) -> list[tuple[str, list[str]]]:
    """Topics (``what='topic'``) or services of the graph, minus this CLI node's own entities."""
    if what == "topic":
        items = node.get_topic_names_and_types()
    else:
        items = node.get_service_names_and_types()
    own = _own_names(node, what)
    return [(n, list(t)) for n, t in items
            if n not in own and (include_hidden or not is_hidden(n))]


def print_names_and_types(what: str, args: Any, include_hidden: bool, count_only: bool) -> int:
    """Body of `disco topic list` / `disco service list`: names (with -t their types) or a count."""
    with cli_node(f"{what}_list", args.spin_time) as node:
        items = names_and_types(node, what, include_hidden)
    if count_only:
        print(len(items))
        return 0
    for name, types in items:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def message_from_yaml(command: str, what: str, type_name: str, values: str,
                      make: Any = lambda interface: interface()) -> tuple[Any, Any] | None:
    """(interface, message) with fields filled from a YAML mapping, as `ros2 topic pub` and
    `ros2 service call` take them; None after printing to stderr why it could not be built."""
    import sys

    import yaml

    from disco_ros import runtime as rt

    try:
        interface = rt.get_interface(type_name)
        data = yaml.safe_load(values)
        return interface, fill(make(interface), data if data is not None else {})
    except yaml.YAMLError as e:
        print(f"{command}: the values are not valid YAML: {e}", file=sys.stderr)
    except FieldError as e:
        print(f"{command}: bad {what} field: {e}", file=sys.stderr)
    except Exception as e:  # noqa: BLE001 - unknown type (InterfaceError) etc.
        print(f"{command}: {e}", file=sys.stderr)
    return None


def _own_names(node: Any, what: str) -> set[str]:
    """Names only this CLI node uses (our echo subscription, our client) - not shown."""
    get = getattr(node, "get_graph_entities", None)
    if get is None:  # rclpy: its own entities are listed like ros2cli's are; nothing to remove
        return set()
    me = node.get_name()
    kinds = ("MP", "MS") if what == "topic" else ("SS",)
    mine = {e.name for e in get() if e.kind in kinds and e.node == me}
    others = {e.name for e in get() if e.kind in kinds and e.node != me}
    return mine - others


def wait_for_type(node: Any, name: str, what: str, timeout: float) -> str | None:
    """The (first) type the graph announces for a topic/service, waiting up to `timeout` s."""
    from disco_ros import runtime as rt

    deadline = time.monotonic() + timeout
    while True:
        for n, types in (node.get_topic_names_and_types() if what == "topic"
                         else node.get_service_names_and_types()):
            if n == name and types:
                return types[0]
        if time.monotonic() >= deadline:
            return None
        rt.spin_once(node, timeout_sec=0.05)


def resolve(name: str) -> str:
    """CLI names are absolute: ``chatter`` -> ``/chatter``."""
    return name if name.startswith("/") else f"/{name}"


# ------------------------------------------------------------------------------------------------
# messages <-> plain data


def _is_msg(obj: Any) -> bool:
    return hasattr(obj, "__msgtype__") or hasattr(obj, "get_fields_and_field_types")


def _fields(msg: Any) -> list[str]:
    if hasattr(msg, "get_fields_and_field_types"):  # rclpy
        return list(msg.get_fields_and_field_types())
    import dataclasses

    if dataclasses.is_dataclass(msg):
        return [f.name for f in dataclasses.fields(msg)]
    return [k for k in vars(msg) if not k.startswith("_")]


def to_plain(msg: Any, *, truncate: int | None = 128, no_arr: bool = False) -> Any:
    """Message -> nested dicts/lists/scalars, as ``ros2 topic echo`` shows it.

    ``truncate``: sequences and strings longer than this are cut, with ``'...'`` appended;
    ``no_arr``: sequences are replaced by ``'<sequence type: N elements>'``-like text.
    """
    import numpy as np

    if _is_msg(msg):
        return {f: to_plain(getattr(msg, f), truncate=truncate, no_arr=no_arr) for f in _fields(msg)}
    if isinstance(msg, (bytes, bytearray, memoryview)):
        msg = np.frombuffer(bytes(msg), dtype=np.uint8)
    if isinstance(msg, np.ndarray) or isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        seq = msg.tolist() if hasattr(msg, "tolist") else list(msg)
        if no_arr:
            return f"<sequence: {len(seq)} elements>"
        cut = truncate is not None and len(seq) > truncate
        seq = seq[:truncate] if cut else seq
        out = [to_plain(x, truncate=truncate, no_arr=no_arr) for x in seq]
        return out + ["..."] if cut else out
    if isinstance(msg, np.generic):
        return msg.item()
    if isinstance(msg, str) and truncate is not None and len(msg) > truncate:
        return msg[:truncate] + "..."
    return msg


def to_yaml(msg: Any, **kw: Any) -> str:
    import yaml

    return yaml.safe_dump(to_plain(msg, **kw), sort_keys=False, default_flow_style=False,
                          width=100, allow_unicode=True)


class FieldError(ValueError):
    """A request/message value that doesn't fit the type; names the field path."""


def fill(msg: Any, data: Any, path: str = "") -> Any:
    """Set the fields of message instance `msg` from a YAML mapping (like ros2's
    set_message_fields); nested messages and sequences of messages included."""
    import numpy as np

    where = path or type(msg).__name__
    if data is None:
        return msg
    if not isinstance(data, dict):
        raise FieldError(f"{where}: expected a mapping of field values, got {data!r}")
    fields = _fields(msg)
    for key, val in data.items():
        if key not in fields:
            raise FieldError(f"{where}: no field {key!r}; fields: {', '.join(fields) or 'none'}")
        fpath = f"{path}.{key}" if path else key
        cur = getattr(msg, key)
        if _is_msg(cur):
            fill(cur, val, fpath)
            continue
        if isinstance(cur, np.ndarray):
            try:
                setattr(msg, key, np.asarray(val, dtype=cur.dtype).reshape(-1))
            except (TypeError, ValueError) as e:
                raise FieldError(f"{fpath}: {val!r} is not a sequence of {cur.dtype}: {e}") from None
            continue
        if isinstance(cur, list) or type(cur).__name__ == "array":
            if not isinstance(val, list):
                raise FieldError(f"{fpath}: expected a list, got {val!r}")
            elem = _element_class(msg, key)
            if elem is not None:
                items = []
                for i, v in enumerate(val):
                    items.append(fill(elem(), v, f"{fpath}[{i}]"))
                setattr(msg, key, items)
            else:
                setattr(msg, key, list(val))
            continue
        setattr(msg, key, _coerce(cur, val, fpath))
    return msg


def _coerce(cur: Any, val: Any, path: str) -> Any:
    if isinstance(cur, bool):
        if not isinstance(val, bool):
            raise FieldError(f"{path}: expected true/false, got {val!r}")
        return val
    if isinstance(cur, int):
        if isinstance(val, bool) or not isinstance(val, int):
            raise FieldError(f"{path}: expected an integer, got {val!r}")
        return val
    if isinstance(cur, float):
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise FieldError(f"{path}: expected a number, got {val!r}")
        return float(val)
    if isinstance(cur, str):
        if not isinstance(val, str):
            raise FieldError(f"{path}: expected a string, got {val!r}")
        return val
    return val


def _element_class(msg: Any, key: str) -> type | None:
    """Class of the elements of a sequence-of-messages field, or None for primitive sequences."""
    from disco_ros import runtime as rt

    if hasattr(msg, "get_fields_and_field_types"):  # 'sequence<pkg/Name>' or 'pkg/Name[3]'
        t = msg.get_fields_and_field_types()[key]
        inner = t[len("sequence<"):-1].split(",")[0] if t.startswith("sequence<") else t.split("[")[0]
        parts = inner.strip().split("/")
        if len(parts) == 2:  # rclpy: pkg/Name
            return rt.get_interface(f"{parts[0]}/msg/{parts[1]}")
        if len(parts) == 3:  # the zenoh backend: pkg/msg/Name
            return rt.get_interface(inner.strip())
        return None
    import dataclasses
    import re

    for f in dataclasses.fields(msg):
        if f.name == key:
            m = re.match(r"^list\[(\w+?)__(msg|srv|action)__(\w+)\]$", str(f.type))
            if m:
                return rt.get_interface(f"{m.group(1)}/{m.group(2)}/{m.group(3)}")
    return None


def node_endpoints(node: Any, fqn: str) -> dict[str, list[tuple[str, list[str]]]]:
    """Publishers, subscribers, service servers and clients of the node ``fqn`` (``/ns/name``)."""
    ns, _, name = fqn.rpartition("/")
    ns = ns or "/"
    if hasattr(node, "get_publisher_names_and_types_by_node"):  # rclpy
        return {
            "Publishers": node.get_publisher_names_and_types_by_node(name, ns),
            "Subscribers": node.get_subscriber_names_and_types_by_node(name, ns),
            "Service Servers": node.get_service_names_and_types_by_node(name, ns),
            "Service Clients": node.get_client_names_and_types_by_node(name, ns),
        }
    kinds = {"MP": "Publishers", "MS": "Subscribers", "SS": "Service Servers", "SC": "Service Clients"}
    out: dict[str, dict[str, set[str]]] = {v: {} for v in kinds.values()}
    for e in node.get_graph_entities():
        if e.kind in kinds and e.node == name and (e.namespace or "/") == ns:
            out[kinds[e.kind]].setdefault(e.name, set()).add(e.type)
    return {k: sorted((n, sorted(t)) for n, t in v.items()) for k, v in out.items()}


def topic_endpoints(node: Any, topic: str) -> tuple[list[Any], list[Any]]:
    """(publishers, subscriptions) of a topic as (node fqn, type) pairs."""
    def fqn(e) -> str:
        n = getattr(e, "node_name", None) or getattr(e, "node", "")
        ns = getattr(e, "node_namespace", None) or getattr(e, "namespace", "/") or "/"
        return f"{ns.rstrip('/')}/{n}"

    def typ(e) -> str:
        return getattr(e, "topic_type", None) or getattr(e, "type", "")

    pubs = [(fqn(e), typ(e)) for e in node.get_publishers_info_by_topic(topic)]
    subs = [(fqn(e), typ(e)) for e in node.get_subscriptions_info_by_topic(topic)]
    return pubs, subs
