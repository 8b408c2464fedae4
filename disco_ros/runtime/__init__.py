"""One import gives node code what rclpy gives it: ``from disco_ros import runtime as rt``.

Backend: rclpy when it imports (a Jazzy workstation), else Zenoh in rmw_zenoh_cpp's wire format.
Force one with ``DISCO_RUNTIME=zenoh|rclpy``. ``rt.BACKEND`` says which is active.
See docs/runtime.md.
"""
from __future__ import annotations

import os as _os

from ._common import (  # noqa: F401  (backend-independent exceptions, used by both backends)
    GoalRejectedError,
    RuntimeCallError,
    ServiceCallFailedError,
    ServiceTimeoutError,
    ServiceUnavailableError,
)

_choice = _os.environ.get("DISCO_RUNTIME", "").strip().lower()
if _choice not in ("", "zenoh", "rclpy"):
    raise ImportError(f"DISCO_RUNTIME must be 'zenoh' or 'rclpy', got {_choice!r}")
if _choice == "":
    try:
        import rclpy as _rclpy  # noqa: F401

        _choice = "rclpy"
    except ImportError:
        _choice = "zenoh"

if _choice == "rclpy":
    from ._rclpy import *  # noqa: F401,F403
    from ._rclpy import BACKEND  # noqa: F401
else:
    from ._zenoh_api import *  # noqa: F401,F403
    from ._zenoh_api import BACKEND  # noqa: F401

from ._helpers import call_service, declare_read_only, run_action, spin_node  # noqa: E402,F401
