"""A node's parameters declared from one dict of defaults, and read back by name."""
from __future__ import annotations

from typing import Any, Iterable, Mapping

from rcl_interfaces.msg import ParameterDescriptor


def declare_parameters(node: Any, defaults: Mapping[str, Any], read_only: bool = False) -> dict[str, Any]:
    """Declare each ``name: default`` of `defaults` on `node` (rclpy's ``declare_parameters``; the
    default's Python type is the parameter's type) and return ``{name: value}`` as params files
    and ``-p`` overrides left them.

    read_only: for the parameters a node reads once, at start-up: ``ros2 param set`` is then
    refused with a reason instead of storing a value the node would silently ignore. A node
    whose parameters are partly re-read (per request) declares two dicts, one call each."""
    # one descriptor per parameter: rclpy writes the parameter's name and type into it
    node.declare_parameters("", [(name, default, ParameterDescriptor(read_only=bool(read_only)))
                                 for name, default in defaults.items()])
    return parameter_values(node, defaults)


def parameter_values(node: Any, names: Iterable[str]) -> dict[str, Any]:
    """``{name: current value}`` of declared parameters (a node re-reads its per-request ones so
    that ``ros2 param set`` applies to the next request)."""
    return {name: node.get_parameter(name).value for name in names}


def declare_read_only(node: Any, name: str, value: Any) -> Any:
    """``declare_parameter`` for one parameter the node reads once, at start-up (see
    ``declare_parameters``): declared read-only, ``ros2 param set`` is refused."""
    return node.declare_parameter(name, value, ParameterDescriptor(read_only=True))
