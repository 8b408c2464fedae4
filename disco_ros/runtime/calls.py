"""Helpers shared by both backends: ``call_service``, ``run_action`` and ``spin_node``.

They only use the rclpy-compatible client API (wait_for_service / call_async / add_done_callback,
wait_for_server / send_goal_async / get_result_async / cancel_goal_async), so they work on the
rclpy backend too as long as an executor spins the node in another thread (rt.spin does).
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable

from ._common import GoalRejectedError, ServiceTimeoutError, ServiceUnavailableError

DEFAULT_SERVER_WAIT_S = 10.0


def _wait(future: Any, timeout: float | None) -> bool:
    if future.done():
        return True
    ev = threading.Event()
    future.add_done_callback(lambda _f: ev.set())
    return ev.wait(timeout)


def _name(client: Any) -> str:
    return getattr(client, "srv_name", None) or getattr(client, "resolved_name", None) or "?"


def spin_node(node_type: Callable[[], Any], args: list[str] | None = None) -> None:
    """The whole ``main()`` of a node process, written once instead of in every node::

        rt.init(args=args); node = node_type()
        try: rt.spin(node)          # until Ctrl-C / SIGTERM
        finally: node.destroy_node(); rt.shutdown()

    rt.shutdown() also runs when the node's constructor raises (the error propagates).
    """
    from . import init, shutdown, spin  # the active backend's

    init(args=args)
    try:
        node = node_type()
        try:
            spin(node)
        finally:
            node.destroy_node()
    finally:
        shutdown()


def call_service(client: Any, request: Any, timeout_sec: float | None = 5.0) -> Any:
    """Call a service and return its response.

    Raises ServiceUnavailableError if no server appears within `timeout_sec`,
    ServiceTimeoutError if the server does not answer within the rest of it, and
    ServiceCallFailedError if the server answered with an error. All subclass RuntimeCallError.
    """
    t0 = time.monotonic()
    if not client.wait_for_service(timeout_sec=timeout_sec):
        raise ServiceUnavailableError(
            f"service {_name(client)} is not available (waited {timeout_sec} s): is its node running?")
    future = client.call_async(request)
    left = None if timeout_sec is None else max(0.0, timeout_sec - (time.monotonic() - t0))
    if not _wait(future, left):
        if hasattr(client, "remove_pending_request"):
            try:
                client.remove_pending_request(future)
            except Exception:  # noqa: BLE001
                pass
        raise ServiceTimeoutError(f"service {_name(client)} did not answer within {timeout_sec} s")
    return future.result()


def run_action(client: Any, goal: Any, feedback_callback: Callable | None = None,
               timeout_sec: float | None = None) -> tuple[int, Any]:
    """Send `goal`, wait for the result: returns (GoalStatus status, Result).

    feedback_callback receives the FeedbackMessage (``msg.feedback`` is the Feedback), as in rclpy.
    Raises ServiceUnavailableError (no server within timeout_sec, or 10 s when None),
    GoalRejectedError, and ServiceTimeoutError after canceling the goal when timeout_sec passes.
    """
    t0 = time.monotonic()

    def left() -> float | None:
        return None if timeout_sec is None else max(0.0, timeout_sec - (time.monotonic() - t0))

    wait = DEFAULT_SERVER_WAIT_S if timeout_sec is None else timeout_sec
    name = getattr(client, "action_name", None) or getattr(client, "_action_name", "?")
    if not client.wait_for_server(timeout_sec=wait):
        raise ServiceUnavailableError(f"action server {name} is not available (waited {wait} s)")
    gfut = client.send_goal_async(goal, feedback_callback=feedback_callback)
    if not _wait(gfut, left()):
        raise ServiceTimeoutError(f"action server {name} did not answer the goal within {timeout_sec} s")
    handle = gfut.result()
    if not handle.accepted:
        raise GoalRejectedError(f"action server {name} rejected the goal")
    rfut = handle.get_result_async()
    if not _wait(rfut, left()):
        try:
            handle.cancel_goal_async()
        except Exception:  # noqa: BLE001
            pass
        raise ServiceTimeoutError(f"action {name} did not finish within {timeout_sec} s (cancel sent)")
    resp = rfut.result()
    return int(resp.status), resp.result


def declare_read_only(node: Any, name: str, value: Any) -> Any:
    """declare_parameter for a parameter the node reads once, when it starts: declared with
    ParameterDescriptor(read_only=True), so `ros2 param set` is refused with a reason instead of
    storing a value the node would silently ignore. Overrides (params files, -p) still apply."""
    from . import ParameterDescriptor

    return node.declare_parameter(name, value, ParameterDescriptor(read_only=True))
