"""Shared by the `disco topic|service|node|param` commands: a short-lived hidden rclpy node that
waits for DDS discovery, message <-> plain data (YAML) conversion for rclpy messages (what
rosidl_runtime_py's message_to_ordereddict / set_message_fields do; that package is not on PyPI),
and name filters like ros2cli's.

Imports rclpy only inside functions (every CLI module is imported to build the parser).
"""
from __future__ import annotations

import contextlib
import os
import threading
import time
from typing import Any, Callable, Iterator

HIDDEN_PREFIX = "_"
POLL_S = 0.05
# How long the graph must stay unchanged before a list command trusts it (DDS discovery of
# endpoints trails the discovery of their participant by a few ms to a few 100 ms under load).
QUIET_S = 0.5
DEFAULT_SPIN_TIME = 5.0


def is_hidden(name: str) -> bool:
    """ros2cli's rule: a name with any token starting with '_' is hidden (also /x/_action/...)."""
    return any(tok.startswith(HIDDEN_PREFIX) for tok in name.strip("/").split("/") if tok)


def add_spin_time_argument(p, what: str = "the graph") -> None:
    p.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                   help=f"at most this many seconds to wait for DDS discovery of {what} "
                        f"(default {DEFAULT_SPIN_TIME:g}; returns as soon as it is there)")


@contextlib.contextmanager
def cli_node(kind: str) -> Iterator[Any]:
    """A hidden rclpy node ``_disco_cli_<kind>_<pid>`` on the current ROS_DOMAIN_ID, spun by an
    executor in a background thread (service responses, subscriptions). rclpy is initialised
    (with the cell's Fast DDS profile) and shut down here unless it already was initialised."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from disco_ros import runtime as rt

    owns_context = not rclpy.ok()
    rt.init(args=[])
    try:
        node = Node(f"_disco_cli_{kind}_{os.getpid()}", start_parameter_services=False,
                    enable_rosout=False, parameter_overrides=[
                        Parameter("start_type_description_service", value=False)])
        executor = SingleThreadedExecutor()
        thread = threading.Thread(target=rt.spin, args=(node, executor), daemon=True,
                                  name=f"spin-{node.get_name()}")
        thread.start()
        try:
            yield node
        finally:
            executor.shutdown(timeout_sec=1.0)
            thread.join(2.0)
            node.destroy_node()
    finally:
        if owns_context:
            rt.shutdown()


# ------------------------------------------------------------------------------------------------
# waiting for discovery


def interrupted() -> bool:
    """True once rclpy was shut down: rclpy's SIGINT/SIGTERM handler does that on Ctrl-C (it
    does not always reach the main thread as a KeyboardInterrupt), so every CLI loop checks it."""
    import rclpy

    return not rclpy.ok()


def _check_interrupt() -> None:
    if interrupted():
        raise KeyboardInterrupt


def wait_for(probe: Callable[[], Any], timeout: float) -> Any:
    """Poll ``probe()`` every 50 ms until it returns something truthy (returned) or `timeout`
    seconds pass (the last falsy result is returned)."""
    deadline = time.monotonic() + max(timeout, 0.0)
    while True:
        got = probe()
        if got or time.monotonic() >= deadline:
            return got
        _check_interrupt()
        time.sleep(POLL_S)


def settle(snapshot: Callable[[], Any], timeout: float, quiet: float = QUIET_S,
           ready: Callable[[Any], bool] = bool) -> Any:
    """Poll ``snapshot()`` until it is `ready` and has not changed for `quiet` seconds, or until
    `timeout` seconds pass; the last snapshot. Fast when the graph is complete, patient under load."""
    start = time.monotonic()
    last = snapshot()
    since = start
    while True:
        now = time.monotonic()
        if now - start >= timeout or (ready(last) and now - since >= quiet):
            return last
        _check_interrupt()
        time.sleep(POLL_S)
        cur = snapshot()
        if cur != last:
            last, since = cur, time.monotonic()


def node_fqns(node: Any) -> set[str]:
    """Fully qualified names of the nodes in the graph, this CLI node excluded."""
    me = node.get_fully_qualified_name()
    return {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()} - {me}


def graph_snapshot(node: Any) -> tuple:
    """Everything a list command prints, for `settle`: nodes, topics, services (with types)."""
    def norm(items):
        return tuple(sorted((n, tuple(sorted(t))) for n, t in items))

    return (tuple(sorted(node_fqns(node))), norm(node.get_topic_names_and_types()),
            norm(node.get_service_names_and_types()))


def settled_graph(node: Any, spin_time: float) -> tuple:
    """The graph once a visible (not hidden) node is seen and nothing changed for QUIET_S (or
    spin_time). Hidden nodes don't count: tools' nodes (another CLI, a test probe) live in their
    own participants, which can be discovered long before the cell's."""
    return settle(lambda: graph_snapshot(node), spin_time, ready=lambda s: any(not is_hidden(n) for n in s[0]))


def names_and_types(node: Any, what: str, include_hidden: bool = False) -> list[tuple[str, list[str]]]:
    """Topics (``what='topic'``) or services of the graph."""
    items = node.get_topic_names_and_types() if what == "topic" else node.get_service_names_and_types()
    return sorted((n, list(t)) for n, t in items if include_hidden or not is_hidden(n))


def print_names_and_types(what: str, args: Any, include_hidden: bool, count_only: bool) -> int:
    """Body of `disco topic list` / `disco service list`: names (with -t their types) or a count."""
    with cli_node(f"{what}_list") as node:
        settled_graph(node, args.spin_time)
        items = names_and_types(node, what, include_hidden)
    if count_only:
        print(len(items))
        return 0
    for name, types in items:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def wait_for_type(node: Any, name: str, what: str, timeout: float) -> str | None:
    """The (first) type the graph announces for a topic/service, waiting up to `timeout` s."""
    def probe():
        items = node.get_topic_names_and_types() if what == "topic" else node.get_service_names_and_types()
        return next((types[0] for n, types in items if n == name and types), None)

    return wait_for(probe, timeout)


def resolve(name: str) -> str:
    """CLI names are absolute: ``chatter`` -> ``/chatter``."""
    return name if name.startswith("/") else f"/{name}"


def split_fqn(fqn: str) -> tuple[str, str]:
    """``/ns/name`` -> (``name``, ``/ns``); ``/name`` -> (``name``, ``/``)."""
    ns, _, name = resolve(fqn).rpartition("/")
    return name, ns or "/"


def node_endpoints(node: Any, fqn: str) -> dict[str, list[tuple[str, list[str]]]]:
    """What ``ros2 node info`` shows of node ``fqn``, in its order: Subscribers, Publishers,
    Service Servers, Service Clients, Action Servers, Action Clients (each sorted (name, types))."""
    from rclpy.action import graph as action_graph
    from rclpy.node import NodeNameNonExistentError

    name, ns = split_fqn(fqn)
    calls = {
        "Subscribers": node.get_subscriber_names_and_types_by_node,
        "Publishers": node.get_publisher_names_and_types_by_node,
        "Service Servers": node.get_service_names_and_types_by_node,
        "Service Clients": node.get_client_names_and_types_by_node,
        "Action Servers": lambda n, s: action_graph.get_action_server_names_and_types_by_node(node, n, s),
        "Action Clients": lambda n, s: action_graph.get_action_client_names_and_types_by_node(node, n, s),
    }
    out = {}
    for title, call in calls.items():
        try:
            items = call(name, ns)
        except (NodeNameNonExistentError, RuntimeError):  # gone (or not yet) in the graph cache
            items = []
        out[title] = sorted((n, sorted(t)) for n, t in items)
    return out


def topic_endpoints(node: Any, topic: str) -> tuple[list[Any], list[Any]]:
    """(publishers, subscriptions) of a topic as rclpy TopicEndpointInfo, this CLI node's excluded."""
    me = split_fqn(node.get_fully_qualified_name())

    def others(infos):
        return [e for e in infos if (e.node_name, e.node_namespace) != me]

    return (others(node.get_publishers_info_by_topic(topic)),
            others(node.get_subscriptions_info_by_topic(topic)))


def message_from_yaml(command: str, what: str, type_name: str, values: str,
                      make: Any = lambda interface: interface()) -> tuple[Any, Any] | None:
    """(interface, message) with fields filled from a YAML mapping, as `ros2 topic pub` and
    `ros2 service call` take them; None after printing to stderr why it could not be built."""
    import sys

    import yaml

    from disco_ros import runtime as rt

    try:
        interface = rt.get_interface(type_name)
    except LookupError as e:
        print(f"{command}: {e}", file=sys.stderr)
        return None
    try:
        data = yaml.safe_load(values)
        return interface, fill(make(interface), data if data is not None else {})
    except yaml.YAMLError as e:
        print(f"{command}: the values are not valid YAML: {e}", file=sys.stderr)
    except FieldError as e:
        print(f"{command}: bad {what} field: {e}", file=sys.stderr)
    except (AttributeError, TypeError) as e:  # e.g. a service type given where a message is due
        print(f"{command}: {type_name} cannot be built: {e}", file=sys.stderr)
    return None


# ------------------------------------------------------------------------------------------------
# messages <-> plain data (rclpy generated messages: get_fields_and_field_types() + SLOT_TYPES)


def _is_msg(obj: Any) -> bool:
    return hasattr(obj, "get_fields_and_field_types") and hasattr(obj, "SLOT_TYPES")


def _slots(msg: Any) -> dict[str, Any]:
    """field name -> rosidl_parser.definition type (both lists follow __slots__ order)."""
    return dict(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES))


def _plain_scalar(x: Any) -> Any:
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, (bytes, bytearray)) and len(x) == 1:  # an octet element
        return x[0]
    return x


def to_plain(msg: Any, *, truncate: int | None = 128, no_arr: bool = False) -> Any:
    """Message -> nested dicts/lists/scalars, as ``ros2 topic echo`` shows it.

    Numeric sequences (array.array), fixed arrays (numpy) and octet sequences (lists of bytes)
    become lists of Python numbers. ``truncate``: sequences and strings longer than this are cut,
    with ``'...'`` appended; ``no_arr``: sequences are replaced by ``'<sequence: N elements>'``.
    """
    import array

    import numpy as np

    if _is_msg(msg):
        return {f: to_plain(getattr(msg, f), truncate=truncate, no_arr=no_arr)
                for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray, memoryview)) and len(msg) != 1:
        msg = list(bytes(msg))
    if isinstance(msg, (np.ndarray, array.array, list, tuple)):
        seq = msg.tolist() if isinstance(msg, (np.ndarray, array.array)) else list(msg)
        if no_arr:
            return f"<sequence: {len(seq)} elements>"
        cut = truncate is not None and len(seq) > truncate
        seq = seq[:truncate] if cut else seq
        out = [to_plain(x, truncate=truncate, no_arr=no_arr) for x in seq]
        return out + ["..."] if cut else out
    if isinstance(msg, str) and truncate is not None and len(msg) > truncate:
        return msg[:truncate] + "..."
    return _plain_scalar(msg)


def to_yaml(msg: Any, **kw: Any) -> str:
    import yaml

    return yaml.safe_dump(to_plain(msg, **kw), sort_keys=False, default_flow_style=False,
                          width=100, allow_unicode=True)


class FieldError(ValueError):
    """A request/message value that doesn't fit the type; names the field path."""


_INT_BITS = {"int8": 8, "int16": 16, "int32": 32, "int64": 64, "short": 16, "long": 32,
             "long long": 64}


def _int_range(typename: str) -> tuple[int, int] | None:
    t = typename.replace("unsigned ", "u") if typename.startswith("unsigned ") else typename
    if t in ("octet", "char", "uint8"):  # ROS 2 'char' and 'byte' are 8-bit unsigned
        return 0, 255
    if t.startswith("u") and t[1:] in _INT_BITS:
        return 0, 2 ** _INT_BITS[t[1:]] - 1
    if t in _INT_BITS:
        bits = _INT_BITS[t]
        return -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    return None


def _coerce_basic(typ: Any, val: Any, path: str) -> Any:
    """A YAML scalar -> the Python value rclpy accepts for a field of rosidl type `typ`."""
    from rosidl_parser import definition as d

    if isinstance(typ, d.AbstractGenericString):
        if not isinstance(val, str):
            raise FieldError(f"{path}: expected a string, got {val!r}")
        return val
    name = getattr(typ, "typename", "")
    if name == "boolean":
        if not isinstance(val, bool):
            raise FieldError(f"{path}: expected true/false, got {val!r}")
        return val
    if name in d.FLOATING_POINT_TYPES:
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise FieldError(f"{path}: expected a number, got {val!r}")
        return float(val)
    if name == "wchar":
        if not isinstance(val, str) or len(val) != 1:
            raise FieldError(f"{path}: expected one character, got {val!r}")
        return val
    rng = _int_range(name)
    if rng is not None:
        if isinstance(val, bool) or not isinstance(val, int):
            raise FieldError(f"{path}: expected an integer, got {val!r}")
        if not rng[0] <= val <= rng[1]:
            raise FieldError(f"{path}: {val} is out of range for {name} [{rng[0]}, {rng[1]}]")
        return bytes([val]) if name == "octet" else val
    return val


def _element_class(typ: Any) -> type | None:
    """Generated class of a NamespacedType (``geometry_msgs/msg/Pose``), else None."""
    from rosidl_parser import definition as d

    from disco_ros import runtime as rt

    if isinstance(typ, d.NamespacedType):
        return rt.get_interface("/".join([*typ.namespaces, typ.name]))
    return None


def fill(msg: Any, data: Any, path: str = "") -> Any:
    """Set the fields of message instance `msg` from a YAML mapping (like rosidl_runtime_py's
    set_message_fields): nested messages, sequences / fixed arrays of messages and of numbers.
    Raises FieldError naming the field path (``poses[0].position.x: expected a number``)."""
    from rosidl_parser import definition as d

    where = path or type(msg).__name__
    if data is None:
        return msg
    if not isinstance(data, dict):
        raise FieldError(f"{where}: expected a mapping of field values, got {data!r}")
    slots = _slots(msg)
    for key, val in data.items():
        if key not in slots:
            raise FieldError(f"{where}: no field {key!r}; fields: {', '.join(slots) or 'none'}")
        fpath = f"{path}.{key}" if path else key
        typ = slots[key]
        if isinstance(typ, d.NamespacedType):
            fill(getattr(msg, key), val, fpath)
            continue
        if isinstance(typ, d.AbstractNestedType):
            if not isinstance(val, list):
                raise FieldError(f"{fpath}: expected a list, got {val!r}")
            if isinstance(typ, d.Array) and len(val) != typ.size:
                raise FieldError(f"{fpath}: expected {typ.size} elements, got {len(val)}")
            if isinstance(typ, d.BoundedSequence) and len(val) > typ.maximum_size:
                raise FieldError(f"{fpath}: at most {typ.maximum_size} elements, got {len(val)}")
            elem = _element_class(typ.value_type)
            if elem is not None:
                value = [fill(elem(), v, f"{fpath}[{i}]") for i, v in enumerate(val)]
            else:
                value = [_coerce_basic(typ.value_type, v, f"{fpath}[{i}]") for i, v in enumerate(val)]
        else:
            value = _coerce_basic(typ, val, fpath)
        try:
            setattr(msg, key, value)
        except (AssertionError, TypeError, ValueError) as e:  # rclpy's own checks (string bounds...)
            raise FieldError(f"{fpath}: {e}") from None
    return msg
