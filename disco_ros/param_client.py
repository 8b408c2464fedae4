"""Shared client side of `disco param ...`: calls of a node's standard parameter services
(rcl_interfaces/srv/ListParameters, GetParameters, SetParameters, ...), as `ros2 param` makes them,
and parameter values as `ros2 param` prints them (rclpy.parameter does the conversions)."""
from __future__ import annotations

import sys
from typing import Any

# <node>/<service> -> rcl_interfaces/srv/<type>: the services every rclpy/rclcpp node serves
SERVICE_TYPES = {
    "list_parameters": "ListParameters",
    "get_parameters": "GetParameters",
    "set_parameters": "SetParameters",
    "set_parameters_atomically": "SetParametersAtomically",
    "describe_parameters": "DescribeParameters",
    "get_parameter_types": "GetParameterTypes",
}

# `ros2 param get` labels, by rcl_interfaces/msg/ParameterType value
_LABELS = {1: "Boolean value is:", 2: "Integer value is:", 3: "Double value is:",
           4: "String value is:", 5: "Byte values are:", 6: "Boolean values are:",
           7: "Integer values are:", 8: "Double values are:", 9: "String values are:"}


def call_param_service(node: Any, target: str, service: str, fill, timeout: float, command: str) -> Any:
    """Call `<target>/<service>` with a request `fill` completes: the response, or None after
    printing why not (no such node within `timeout` s, no answer)."""
    import rcl_interfaces.srv

    from disco_ros import runtime as rt
    from disco_ros.introspect import resolve

    srv = getattr(rcl_interfaces.srv, SERVICE_TYPES[service])
    name = f"{resolve(target).rstrip('/')}/{service}"
    client = node.create_client(srv, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            print(f"{command}: node {resolve(target)} not found (no {name} within {timeout:g} s)",
                  file=sys.stderr)
            return None
        req = srv.Request()
        fill(req)
        try:
            return rt.call_service(client, req, timeout_sec=timeout)
        except rt.RuntimeCallError as e:
            print(f"{command}: {e}", file=sys.stderr)
            return None
    finally:
        node.destroy_client(client)


def python_value(value_msg: Any) -> Any:
    """rcl_interfaces/msg/ParameterValue -> bool/int/float/str or a list of them (None: not set)."""
    from rclpy.parameter import parameter_value_to_python

    v = parameter_value_to_python(value_msg)
    if isinstance(v, list):
        v = [x[0] if isinstance(x, bytes) and len(x) == 1 else x for x in v]
        v = [x.item() if hasattr(x, "item") else x for x in v]
    return v


def get_line(value_msg: Any) -> str | None:
    """``Double value is: 0.05`` as `ros2 param get` prints it; None when not set."""
    label = _LABELS.get(int(value_msg.type))
    return None if label is None else f"{label} {python_value(value_msg)}"


def add_node_argument(p) -> None:
    p.add_argument("node_name", help="e.g. /grasp_sampler")
    p.add_argument("--timeout", type=float, default=10.0,
                   help="seconds to wait for the node's parameter services and for each answer "
                        "(default 10; returns as soon as they are there)")
