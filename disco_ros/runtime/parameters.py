"""A node's parameters declared from one dict of defaults (with ranges for the numeric ones), and
read back by name."""
from __future__ import annotations

from typing import Any, Iterable, Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


def parameter_descriptor(name: str, default: Any, read_only: bool = False, value_range=None) -> ParameterDescriptor:
    """The ParameterDescriptor of one parameter: read-only or not, and for a number a range
    rclpy enforces on every set (``-p`` and params files at start-up, ``ros2 param set`` and any
    other process's ``set_parameters`` later), refusing a value outside it with a reason.

    value_range: None, or (lo, hi) inclusive, or (lo, hi, step); an int default gets an
    IntegerRange, a float default a FloatingPointRange (step 0: any value in between). A range on a
    non-number (string, bool, array: rclpy has no ranges for them) or a default outside its
    own range is a ValueError naming the parameter."""
    d = ParameterDescriptor(read_only=bool(read_only))
    if value_range is None:
        return d
    lo, hi, *step = value_range
    step = step[0] if step else 0
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        raise ValueError(f"parameter {name}: a range needs an int or float default, not {default!r}")
    if not lo <= default <= hi:
        raise ValueError(f"parameter {name}: default {default!r} is outside its range {lo}..{hi}")
    if isinstance(default, int):
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=int(step))]
    else:
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=float(step))]
    return d


def declare_parameters(node: Any, defaults: Mapping[str, Any], read_only: bool = False,
                       ranges: Mapping[str, tuple] | None = None) -> dict[str, Any]:
    """Declare each ``name: default`` of `defaults` on `node` (rclpy's ``declare_parameters``; the
    default's Python type is the parameter's type) and return ``{name: value}`` as params files
    and ``-p`` overrides left them.

    read_only: for the parameters a node reads once, at start-up: ``ros2 param set`` is then
    refused with a reason instead of storing a value the node would silently ignore. A node
    whose parameters are partly re-read (per request) declares two dicts, one call each.

    ranges: ``{name: (lo, hi)}`` (or ``(lo, hi, step)``) for numeric parameters
    (:func:`parameter_descriptor`); rclpy itself refuses a value outside, at start-up (the node
    does not start: ``InvalidParameterValueException`` naming it) and on every later set. Names
    in `ranges` that are not in `defaults` are ignored, so a node keeps one table of ranges for
    all its ``declare_parameters`` calls (test_parameter_ranges checks that no numeric parameter
    of a node is left without one)."""
    ranges = dict(ranges or {})
    # one descriptor per parameter: rclpy writes the parameter's name and type into it
    node.declare_parameters("", [(name, default, parameter_descriptor(name, default, read_only, ranges.get(name)))
                                 for name, default in defaults.items()])
    return parameter_values(node, defaults)


def parameter_values(node: Any, names: Iterable[str]) -> dict[str, Any]:
    """``{name: current value}`` of declared parameters (a node re-reads its per-request ones so
    that ``ros2 param set`` applies to the next request)."""
    return {name: node.get_parameter(name).value for name in names}


def declare_read_only(node: Any, name: str, value: Any, value_range=None) -> Any:
    """``declare_parameter`` for one parameter the node reads once, at start-up (see
    ``declare_parameters``): declared read-only, ``ros2 param set`` is refused; `value_range` as
    in :func:`parameter_descriptor`."""
    return node.declare_parameter(name, value, parameter_descriptor(name, value, True, value_range))
