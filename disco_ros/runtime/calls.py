"""Blocking service and action calls with one timeout, from a node that another thread spins.

rclpy's ``Client.call()`` blocks forever when the server is gone and says nothing about why a call
failed; a goal pipeline (the orchestrator, the CLI) needs to tell "no such server", "no answer in
time" and "rejected" apart and put the right error code in its response. These helpers use only
rclpy's public client API (``wait_for_service`` / ``call_async`` / ``remove_pending_request``,
``wait_for_server`` / ``send_goal_async`` / ``get_result_async`` / ``cancel_goal_async``) and
block on the future with a ``threading.Event``, so they need an executor spinning the node in
another thread (``rt.spin``, ``rt.background_spin``, or a MultiThreadedExecutor with a reentrant
callback group for the client when called from inside a callback).
"""
from __future__ import annotations

import os
import threading
import time
from typing import Any, Callable

import rclpy


class RuntimeCallError(RuntimeError):
    """A service or action call failed (base class)."""


class ServiceUnavailableError(RuntimeCallError, TimeoutError):
    """No server for the service/action appeared within the timeout."""


class ServiceTimeoutError(RuntimeCallError, TimeoutError):
    """The server did not answer within the timeout."""


class ServiceCallFailedError(RuntimeCallError):
    """The call completed with an exception instead of a response."""


class GoalRejectedError(RuntimeCallError):
    """The action server rejected the goal."""


DEFAULT_SERVER_WAIT_S = 10.0
# A server that has left the graph for this long during a call is gone (killed, crashed): waiting
# out the rest of the timeout would only delay the error. DDS notices a killed process when its
# participant's lease expires (Fast DDS default: 20 s), a cleanly stopped one at once.
GONE_GRACE_S = 1.0


def service_servers(node: Any, client: Any) -> frozenset:
    """The servers a call from `client` reaches now: the endpoint gids (bytes) of its service's
    request readers, from `node`'s graph cache (empty when none is known).

    rmw_fastrtps (and rmw_cyclonedds) carry a service's requests on the DDS topic
    ``rq<service name>Request``; rclpy lists its readers only with ``no_mangle=True``."""
    name = getattr(getattr(client, "handle", None), "service_name", None) or client.srv_name
    info = node.get_subscriptions_info_by_topic(f"rq{name}Request", no_mangle=True)
    return frozenset(bytes(i.endpoint_gid) for i in info)


FASTDDS_VENDOR = b"\x01\x0f"


def _host_and_pid(gid: bytes) -> tuple:
    """(host id (2 bytes), low 16 bits of the process id) of a Fast DDS endpoint gid, else (None, None).

    A Fast DDS 2.x GUID prefix is vendor (2 bytes) | host id (2) | process id, low 16 bits, little
    endian (2) | random (2) | participant id (4); rmw_fastrtps gives it as the endpoint gid."""
    gid = bytes(gid)
    if len(gid) < 8 or gid[:2] != FASTDDS_VENDOR:
        return None, None
    return gid[2:4], int.from_bytes(gid[4:6], "little")


def own_host_id(node: Any) -> bytes | None:
    """This process's Fast DDS host id, from `node`'s own /rosout writer (None when not found)."""
    for info in node.get_publishers_info_by_topic("/rosout"):
        if info.node_name == node.get_name() and info.node_namespace == node.get_namespace():
            return _host_and_pid(info.endpoint_gid)[0]
    return None


def _pids16() -> set:
    """Low 16 bits of the pid of every process this one can see (/proc)."""
    try:
        return {int(d) & 0xFFFF for d in os.listdir("/proc") if d.isdigit()}
    except OSError:
        return set()


def endpoint_process_gone(gid: bytes, host_id: bytes | None, pids16: set | None = None) -> bool:
    """True when the endpoint `gid` belongs to a process on this host (`host_id`, own_host_id)
    that has ended: no process has its pid. DDS keeps a killed process's endpoints in the graph
    until its participant's lease ends (20 s); on the same host the process table says at once.
    Only ever true for a process that is gone (a pid that merely shares the low 16 bits counts as
    alive, and then the lease decides); false for another host or another middleware."""
    host, pid16 = _host_and_pid(gid)
    if host is None or host_id is None or host != host_id:
        return False
    return pid16 not in (_pids16() if pids16 is None else pids16)


def live_endpoints(gids, host_id: bytes | None) -> frozenset:
    """The gids of `gids` whose process is not known to be gone (endpoint_process_gone)."""
    pids16 = _pids16() if host_id is not None else set()
    return frozenset(g for g in gids if not endpoint_process_gone(g, host_id, pids16))


def reached_server_alive(node: Any, client: Any) -> Callable[[], bool]:
    """A liveness test for a call about to be sent: true while one of the servers in the graph
    *now* (the ones the request goes to) is still there.

    Why not ``client.service_is_ready()``: a server killed and respawned before DDS noticed (its
    participant's lease, 20 s by default) leaves a dead reader and a new one in the graph. A
    request sent then reaches only the dead one (requests are volatile: a reader matched later
    never gets it), and the new server keeps ``service_is_ready()`` true, so the call would wait
    out its whole timeout. Tracking the endpoints it was sent to, the call ends as soon as those
    have all left, and the caller can send it again to the new server.

    A server process on this host that has ended counts as gone at once, before DDS drops it
    (endpoint_process_gone): a ``kill -9`` is noticed within GONE_GRACE_S, not the 20 s lease."""
    host_id = own_host_id(node)
    in_graph = service_servers(node, client)
    if not in_graph:       # graph not readable this way (another rmw): the plain readiness test
        return client.service_is_ready
    sent_to = live_endpoints(in_graph, host_id)
    return lambda: bool(live_endpoints(sent_to & service_servers(node, client), host_id))


class _ServerGone(Exception):
    pass


def _wait(future: Any, timeout: float | None, alive: Callable[[], bool] | None = None) -> bool:
    """Block until `future` is done or `timeout` seconds pass; True if done.

    rclpy runs done-callbacks as executor tasks, so the event is only a fast wake-up: the loop
    re-checks ``done()`` every 50 ms in case the spinning executor stopped before running it, and
    gives up once rclpy is shut down (Ctrl-C), when no answer can arrive any more. `alive()`
    false for GONE_GRACE_S raises _ServerGone."""
    if future.done():
        return True
    ev = threading.Event()
    future.add_done_callback(lambda _f: ev.set())
    deadline = None if timeout is None else time.monotonic() + timeout
    gone_since = None
    while not future.done():
        if not rclpy.ok():
            return future.done()
        if alive is not None:
            if alive():
                gone_since = None
            elif gone_since is None:
                gone_since = time.monotonic()
            elif time.monotonic() - gone_since > GONE_GRACE_S and not future.done():
                raise _ServerGone()
        slice_s = 0.05 if deadline is None else min(0.05, deadline - time.monotonic())
        if slice_s <= 0:
            return future.done()
        ev.wait(slice_s)
    return True


def _name(client: Any) -> str:
    return getattr(client, "srv_name", None) or getattr(client, "resolved_name", None) or "?"


def call_service(client: Any, request: Any, timeout_sec: float | None = 5.0, node: Any = None) -> Any:
    """Call a service and return its response.

    Raises ServiceUnavailableError if no server appears within `timeout_sec` or the server leaves
    the graph during the call, ServiceTimeoutError if the server does not answer within the rest
    of it, and ServiceCallFailedError if the call completed with an exception. All subclass
    RuntimeCallError.

    node: the node that created `client`. With it, "the server left" means the servers the
    request was sent to left, even when a respawned one took their place
    (:func:`reached_server_alive`); without it, that no server is ready any more.
    """
    t0 = time.monotonic()
    if not client.wait_for_service(timeout_sec=timeout_sec):
        raise ServiceUnavailableError(
            f"service {_name(client)} is not available (waited {timeout_sec} s): is its node running?")
    alive = client.service_is_ready if node is None else reached_server_alive(node, client)
    future = client.call_async(request)
    left = None if timeout_sec is None else max(0.0, timeout_sec - (time.monotonic() - t0))

    def drop():
        try:
            client.remove_pending_request(future)
        except Exception:  # noqa: BLE001 - already answered or removed
            pass

    try:
        done = _wait(future, left, alive=alive)
    except _ServerGone:
        drop()
        raise ServiceUnavailableError(f"service {_name(client)} went away during the call, after "
                                      f"{time.monotonic() - t0:.1f} s (its node stopped or restarted?)") from None
    if not done:
        drop()
        raise ServiceTimeoutError(f"service {_name(client)} did not answer within {timeout_sec} s")
    if future.exception() is not None:
        raise ServiceCallFailedError(f"service {_name(client)} failed: {future.exception()!r}")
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
