"""Interface type names <-> generated rosidl classes (what rosidl_runtime_py.utilities does).

rosidl_runtime_py is not published on PyPI, and the CLI, the bag tools and the tests name types
as strings (``"sensor_msgs/msg/PointCloud2"``), so the lookup is written here once.
"""
from __future__ import annotations

import importlib
from typing import Any

KINDS = ("msg", "srv", "action")


def get_interface(name: str) -> Any:
    """``"pkg/msg/Name"`` (also ``pkg/srv/...``, ``pkg/action/...``, or ``pkg/Name`` for a
    message) -> the generated Python class. Raises LookupError naming what is missing."""
    parts = str(name).strip("/").split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] not in KINDS or not all(parts):
        raise LookupError(f"interface name {name!r}: expected 'pkg/msg/Name', 'pkg/srv/Name' or "
                          f"'pkg/action/Name'")
    pkg, kind, typ = parts
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
    except ImportError as e:
        raise LookupError(f"unknown interface {name!r}: no Python package {pkg}.{kind} "
                          f"(is {pkg} built and installed?)") from e
    cls = getattr(module, typ, None)
    if cls is None:
        raise LookupError(f"unknown interface {name!r}: {pkg}.{kind} has no {typ}")
    return cls


def interface_name(cls_or_msg: Any) -> str:
    """The generated class (or an instance) -> ``"pkg/msg/Name"``."""
    cls = cls_or_msg if isinstance(cls_or_msg, type) else type(cls_or_msg)
    pkg, kind = cls.__module__.split(".")[:2]
    return f"{pkg}/{kind}/{cls.__name__}"
