"""No answer says SUCCESS with a NaN or an infinity in it: a walk over a response's numbers.

A float NaN in a keyframe, a pose or a trajectory point travels on as a number the next node
trusts (a grasp planned "5 cm inside the bottle", a keyframe at NaN height); a node checks its
answer before it says SUCCESS (``guard_success``) and a client checks what it received.
"""
from __future__ import annotations

import array
import math
from typing import Any

import numpy as np

MAX_REPORTED = 5


def non_finite_fields(msg: Any, prefix: str = "", limit: int = MAX_REPORTED) -> list[str]:
    """Paths ("chosen.pose.pose.position.x", "trajectory.points[3].velocities[2]") of the float
    fields of the ROS message `msg` (nested messages, arrays and sequences walked) that are NaN or
    infinite, at most `limit`; [] when all are finite. Byte and integer fields are skipped (a
    PointCloud2's data is bytes: its points are checked where they are parsed)."""
    out: list[str] = []
    _walk(msg, prefix, out, limit)
    return out


def _walk(value: Any, path: str, out: list, limit: int) -> None:
    if len(out) >= limit:
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            out.append(path or "value")
    elif isinstance(value, array.array):        # rosidl's unbounded float sequences
        if value.typecode in "fd":
            _walk(np.frombuffer(value, dtype=np.float32 if value.typecode == "f" else np.float64), path, out, limit)
    elif isinstance(value, np.ndarray):         # rosidl's fixed-size arrays
        if value.dtype.kind == "f":
            for i in np.flatnonzero(~np.isfinite(value))[:limit - len(out)]:
                out.append(f"{path}[{int(i)}]")
        elif value.dtype == object:
            for i, v in enumerate(value):
                _walk(v, f"{path}[{i}]", out, limit)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _walk(v, f"{path}[{i}]", out, limit)
    elif hasattr(value, "get_fields_and_field_types"):
        for name in value.get_fields_and_field_types():
            _walk(getattr(value, name), f"{path}.{name}" if path else name, out, limit)


def guard_success(res: Any, error_code: int, what: str = "answer") -> Any:
    """A response `res` with ``error_code`` 0 (SUCCESS) and a non-finite number anywhere becomes
    `error_code` (a node's INTERNAL_ERROR, say), its message naming the fields; returned."""
    if int(getattr(res, "error_code", -1)) != 0:
        return res
    bad = non_finite_fields(res)
    if bad:
        res.error_code = int(error_code)
        res.message = f"{what} not sent as SUCCESS: non-finite numbers in {', '.join(bad)}"
        if hasattr(res, "success"):
            res.success = False
    return res
