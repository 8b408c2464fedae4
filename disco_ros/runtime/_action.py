"""Actions on the Zenoh backend, mapped onto services and topics exactly as rcl_action does.

For an action ``/a`` of type ``pkg/action/X``:
- ``/a/_action/send_goal``   service ``pkg/action/X_SendGoal``  (goal_id + goal -> accepted + stamp)
- ``/a/_action/cancel_goal`` service ``action_msgs/srv/CancelGoal``
- ``/a/_action/get_result``  service ``pkg/action/X_GetResult`` (goal_id -> status + result); the
  server answers when the goal reaches a terminal state
- ``/a/_action/feedback``    topic   ``pkg/action/X_FeedbackMessage`` (goal_id + feedback)
- ``/a/_action/status``      topic   ``action_msgs/msg/GoalStatusArray`` (transient local, depth 1)
"""
from __future__ import annotations

import enum
import threading
import time
import traceback
import uuid as _uuid
from typing import Any, Callable

from . import _types
from ._common import Future, QoSProfile, Time, qos_profile_action_status_default
from ._zenoh import Client, Publisher, Service, Subscription, _matching


class GoalResponse(enum.IntEnum):
    REJECT = 1
    ACCEPT = 2


class CancelResponse(enum.IntEnum):
    REJECT = 1
    ACCEPT = 2


class GoalStatus:
    """action_msgs/msg/GoalStatus constants."""

    STATUS_UNKNOWN = 0
    STATUS_ACCEPTED = 1
    STATUS_EXECUTING = 2
    STATUS_CANCELING = 3
    STATUS_SUCCEEDED = 4
    STATUS_CANCELED = 5
    STATUS_ABORTED = 6


# Every rcl action client subscribes to feedback before it sends a goal, but its subscription may
# not have reached this process yet when execution starts: the first feedback waits this long
# for Zenoh to route the feedback topic to a subscriber, instead of being dropped.
_FEEDBACK_MATCH_WAIT_S = 1.0

_TERMINAL = (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_CANCELED, GoalStatus.STATUS_ABORTED)
_ERROR_NONE, _ERROR_REJECTED, _ERROR_UNKNOWN_GOAL_ID, _ERROR_GOAL_TERMINATED = 0, 1, 2, 3


def _iface(name: str):
    return _types.get_interface(name)


def _stamp(ns: int):
    """builtin_interfaces/msg/Time of integer nanoseconds."""
    return Time(nanoseconds=ns).to_msg()


def _uuid_msg(raw: bytes):
    import numpy as np

    return _iface("unique_identifier_msgs/msg/UUID")(uuid=np.frombuffer(raw, dtype=np.uint8).copy())


class ServerGoalHandle:
    def __init__(self, server: "ActionServer", goal_id: bytes, request: Any, stamp_ns: int):
        self._server = server
        self._id = goal_id
        self.request = request
        self._stamp_ns = stamp_ns
        self._status = GoalStatus.STATUS_ACCEPTED
        self._cancel_requested = False
        self._feedback_sent = False
        self._lock = threading.Lock()

    @property
    def goal_id(self):
        return _uuid_msg(self._id)

    @property
    def status(self) -> int:
        return self._status

    @property
    def is_active(self) -> bool:
        return self._status in (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING,
                                GoalStatus.STATUS_CANCELING)

    @property
    def is_executing(self) -> bool:
        return self._status == GoalStatus.STATUS_EXECUTING

    @property
    def is_cancel_requested(self) -> bool:
        return self._cancel_requested

    def _set(self, status: int) -> None:
        with self._lock:
            if self._status in _TERMINAL:
                raise RuntimeError(f"goal already terminated with status {self._status}")
            self._status = status
        self._server._publish_status()

    def execute(self, execute_callback: Callable | None = None) -> None:
        self._server._start_execute(self, execute_callback)

    def publish_feedback(self, feedback: Any) -> None:
        msg = self._server._type.Impl.FeedbackMessage(goal_id=_uuid_msg(self._id), feedback=feedback)
        pub = self._server._feedback_pub
        if not self._feedback_sent:
            self._feedback_sent = True
            deadline = time.monotonic() + _FEEDBACK_MATCH_WAIT_S
            while _matching(pub._zpub) is False and time.monotonic() < deadline:
                time.sleep(0.005)
        pub.publish(msg)

    def succeed(self) -> None:
        self._set(GoalStatus.STATUS_SUCCEEDED)

    def abort(self) -> None:
        self._set(GoalStatus.STATUS_ABORTED)

    def canceled(self) -> None:
        self._set(GoalStatus.STATUS_CANCELED)

    def destroy(self) -> None:
        pass


class ActionServer:
    def __init__(self, node, action_type, action_name: str, execute_callback: Callable, *,
                 callback_group: Any = None, goal_callback: Callable | None = None,
                 handle_accepted_callback: Callable | None = None,
                 cancel_callback: Callable | None = None, result_timeout: float = 900.0, **_kw: Any):
        self._node = node
        self._type = action_type
        self._name = node.resolve_topic_name(action_name)
        self._execute_cb = execute_callback
        self._goal_cb = goal_callback or (lambda goal: GoalResponse.ACCEPT)
        self._accepted_cb = handle_accepted_callback or (lambda gh: gh.execute())
        self._cancel_cb = cancel_callback or (lambda gh: CancelResponse.REJECT)  # rclpy default
        self._result_timeout = result_timeout
        self._goals: dict[bytes, ServerGoalHandle] = {}
        self._results: dict[bytes, tuple[int, Any, float]] = {}
        self._waiting: dict[bytes, list] = {}
        self._lock = threading.RLock()
        impl = action_type.Impl
        base = f"{self._name}/_action"
        self._send_srv = Service(node, impl.SendGoalService, f"{base}/send_goal", None,
                                 QoSProfile(depth=10), raw_handler=self._on_send_goal)
        self._cancel_srv = Service(node, _iface("action_msgs/srv/CancelGoal"), f"{base}/cancel_goal", None,
                                   QoSProfile(depth=10), raw_handler=self._on_cancel)
        self._result_srv = Service(node, impl.GetResultService, f"{base}/get_result", None,
                                   QoSProfile(depth=10), raw_handler=self._on_get_result)
        self._feedback_pub = Publisher(node, impl.FeedbackMessage, f"{base}/feedback", QoSProfile(depth=10))
        self._status_pub = Publisher(node, impl.GoalStatusMessage, f"{base}/status",
                                     qos_profile_action_status_default)
        self._entities = [self._send_srv, self._cancel_srv, self._result_srv, self._feedback_pub, self._status_pub]
        node._entities.extend(self._entities)
        if not hasattr(node, "_actions"):
            node._actions = []
        node._actions.append(self)

    # services ------------------------------------------------------------------------------------
    def _on_send_goal(self, request, responder) -> None:
        gid = bytes(request.goal_id.uuid)
        resp_t = self._type.Impl.SendGoalService.Response
        try:
            accepted = self._goal_cb(request.goal) == GoalResponse.ACCEPT
        except Exception:  # noqa: BLE001
            self._node.get_logger().error(f"goal callback of {self._name} raised:\n{traceback.format_exc()}")
            accepted = False
        now = time.time_ns()
        stamp = _stamp(now)
        if not accepted:
            responder.reply(_types.serialize(resp_t(accepted=False, stamp=stamp), self._send_srv._res_type))
            return
        handle = ServerGoalHandle(self, gid, request.goal, now)
        with self._lock:
            self._goals[gid] = handle
        responder.reply(_types.serialize(resp_t(accepted=True, stamp=stamp), self._send_srv._res_type))
        self._publish_status()
        try:
            self._accepted_cb(handle)
        except Exception:  # noqa: BLE001
            self._node.get_logger().error(f"accepted callback of {self._name} raised:\n{traceback.format_exc()}")

    def _start_execute(self, handle: ServerGoalHandle, execute_callback: Callable | None) -> None:
        cb = execute_callback or self._execute_cb

        def run() -> None:
            result = None
            try:
                handle._set(GoalStatus.STATUS_EXECUTING) if handle.status == GoalStatus.STATUS_ACCEPTED else None
                result = cb(handle)
            except Exception:  # noqa: BLE001
                self._node.get_logger().error(f"execute callback of {self._name} raised:\n{traceback.format_exc()}")
            if result is None:
                result = self._type.Result()
            if handle.is_active:
                self._node.get_logger().warn(
                    f"goal of {self._name} finished without succeed()/abort()/canceled(): aborting it")
                try:
                    handle.abort()
                except RuntimeError:
                    pass
            self._finish(handle, result)

        threading.Thread(target=run, name=f"action-{self._name}", daemon=True).start()

    def _finish(self, handle: ServerGoalHandle, result: Any) -> None:
        resp_t = self._type.Impl.GetResultService.Response
        with self._lock:
            self._results[handle._id] = (handle.status, result, time.monotonic())
            waiting = self._waiting.pop(handle._id, [])
        for responder in waiting:
            self._reply_result(responder, resp_t(status=handle.status, result=result))
        self._expire()

    def _reply_result(self, responder, resp) -> None:
        try:
            responder.reply(_types.serialize(resp, self._result_srv._res_type))
        except Exception as exc:  # noqa: BLE001
            self._node.get_logger().error(f"cannot send result of {self._name}: {exc}")
            responder.reply_err(f"cannot serialize result: {exc}")

    def _on_get_result(self, request, responder) -> None:
        gid = bytes(request.goal_id.uuid)
        resp_t = self._type.Impl.GetResultService.Response
        with self._lock:
            if gid in self._results:
                status, result, _ = self._results[gid]
            elif gid in self._goals:
                self._waiting.setdefault(gid, []).append(responder)
                return
            else:
                status, result = GoalStatus.STATUS_UNKNOWN, self._type.Result()
        self._reply_result(responder, resp_t(status=status, result=result))

    def _on_cancel(self, request, responder) -> None:
        cancel_t = _iface("action_msgs/srv/CancelGoal")
        gid = bytes(request.goal_info.goal_id.uuid)
        st = request.goal_info.stamp
        stamp_ns = st.sec * 10**9 + st.nanosec
        zero = gid == bytes(16)
        with self._lock:
            goals = list(self._goals.values())
        selected = []
        for h in goals:
            if (zero and stamp_ns == 0) or (not zero and h._id == gid) or (stamp_ns and h._stamp_ns <= stamp_ns):
                selected.append(h)
        canceling = []
        for h in selected:
            if not h.is_active:
                continue
            try:
                ok = self._cancel_cb(h) == CancelResponse.ACCEPT
            except Exception:  # noqa: BLE001
                self._node.get_logger().error(f"cancel callback of {self._name} raised:\n{traceback.format_exc()}")
                ok = False
            if ok:
                h._cancel_requested = True
                if h.status != GoalStatus.STATUS_CANCELING:
                    try:
                        h._set(GoalStatus.STATUS_CANCELING)
                    except RuntimeError:
                        continue
                canceling.append(_iface("action_msgs/msg/GoalInfo")(goal_id=_uuid_msg(h._id),
                                                                    stamp=_stamp(h._stamp_ns)))
        if canceling:
            code = _ERROR_NONE
        elif not zero and not any(h._id == gid for h in goals):
            code = _ERROR_UNKNOWN_GOAL_ID
        elif selected and all(not h.is_active for h in selected):
            code = _ERROR_GOAL_TERMINATED
        else:
            code = _ERROR_REJECTED
        resp = cancel_t.Response(return_code=code, goals_canceling=canceling)
        responder.reply(_types.serialize(resp, "action_msgs/srv/CancelGoal_Response"))

    # status ------------------------------------------------------------------------------------------
    def _publish_status(self) -> None:
        GS = _iface("action_msgs/msg/GoalStatus")
        GI = _iface("action_msgs/msg/GoalInfo")
        with self._lock:
            items = [GS(goal_info=GI(goal_id=_uuid_msg(h._id), stamp=_stamp(h._stamp_ns)), status=h.status)
                     for h in self._goals.values()]
        try:
            self._status_pub.publish(self._type.Impl.GoalStatusMessage(status_list=items))
        except Exception:  # noqa: BLE001
            pass

    def _expire(self) -> None:
        now = time.monotonic()
        with self._lock:
            for gid, (_s, _r, t) in list(self._results.items()):
                if now - t > self._result_timeout:
                    self._results.pop(gid, None)
                    self._goals.pop(gid, None)

    def destroy(self) -> None:
        for e in self._entities:
            e.destroy()


class ClientGoalHandle:
    def __init__(self, client: "ActionClient", goal_id: bytes, accepted: bool, stamp):
        self._client = client
        self._id = goal_id
        self.accepted = accepted
        self.stamp = stamp
        self.status = GoalStatus.STATUS_ACCEPTED if accepted else GoalStatus.STATUS_UNKNOWN

    @property
    def goal_id(self):
        return _uuid_msg(self._id)

    def get_result_async(self) -> Future:
        return self._client._get_result_async(self)

    def cancel_goal_async(self) -> Future:
        return self._client._cancel_goal_async(self)

    def get_result(self):  # blocking convenience
        fut = self.get_result_async()
        fut.wait()
        return fut.result()


class ActionClient:
    def __init__(self, node, action_type, action_name: str, **_kw: Any):
        self._node = node
        self._type = action_type
        self._name = node.resolve_topic_name(action_name)
        impl = action_type.Impl
        base = f"{self._name}/_action"
        self._send = Client(node, impl.SendGoalService, f"{base}/send_goal", QoSProfile(depth=10))
        self._cancel = Client(node, _iface("action_msgs/srv/CancelGoal"), f"{base}/cancel_goal", QoSProfile(depth=10))
        self._result = Client(node, impl.GetResultService, f"{base}/get_result", QoSProfile(depth=10))
        self._feedback_cbs: dict[bytes, Callable] = {}
        self._handles: dict[bytes, ClientGoalHandle] = {}
        self._fb_sub = Subscription(node, impl.FeedbackMessage, f"{base}/feedback", self._on_feedback,
                                    QoSProfile(depth=10), direct=True)
        self._st_sub = Subscription(node, impl.GoalStatusMessage, f"{base}/status", self._on_status,
                                    qos_profile_action_status_default, direct=True)
        self._entities = [self._send, self._cancel, self._result, self._fb_sub, self._st_sub]
        node._entities.extend(self._entities)
        if not hasattr(node, "_actions"):
            node._actions = []
        node._actions.append(self)

    @property
    def action_name(self) -> str:
        return self._name

    def _on_feedback(self, msg) -> None:
        cb = self._feedback_cbs.get(bytes(msg.goal_id.uuid))
        if cb is not None:
            try:
                cb(msg)
            except Exception:  # noqa: BLE001
                self._node.get_logger().error(f"feedback callback of {self._name} raised:\n{traceback.format_exc()}")

    def _on_status(self, msg) -> None:
        for st in msg.status_list:
            h = self._handles.get(bytes(st.goal_info.goal_id.uuid))
            if h is not None:
                h.status = st.status

    def server_is_ready(self) -> bool:
        return self._send.service_is_ready() and self._cancel.service_is_ready() and self._result.service_is_ready()

    def wait_for_server(self, timeout_sec: float | None = None) -> bool:
        t0 = time.monotonic()
        for c in (self._send, self._cancel, self._result):
            left = None if timeout_sec is None else max(0.0, timeout_sec - (time.monotonic() - t0))
            if not c.wait_for_service(left):
                return False
        return True

    def send_goal_async(self, goal, feedback_callback: Callable | None = None, goal_uuid=None) -> Future:
        gid = bytes(goal_uuid.uuid) if goal_uuid is not None else _uuid.uuid4().bytes
        if feedback_callback is not None:
            self._feedback_cbs[gid] = feedback_callback
        req = self._type.Impl.SendGoalService.Request(goal_id=_uuid_msg(gid), goal=goal)
        inner = self._send.call_async(req)
        out = Future()

        def done(f: Future) -> None:
            exc = f.exception()
            if exc is not None:
                self._feedback_cbs.pop(gid, None)
                out.set_exception(exc)
                return
            resp = f.result()
            handle = ClientGoalHandle(self, gid, bool(resp.accepted), resp.stamp)
            if handle.accepted:
                self._handles[gid] = handle
            else:
                self._feedback_cbs.pop(gid, None)
            out.set_result(handle)

        inner.add_done_callback(done)
        return out

    def send_goal(self, goal, feedback_callback: Callable | None = None, goal_uuid=None):
        fut = self.send_goal_async(goal, feedback_callback, goal_uuid)
        fut.wait()
        handle = fut.result()
        if not handle.accepted:
            return None
        return handle.get_result()

    def _get_result_async(self, handle: ClientGoalHandle) -> Future:
        req = self._type.Impl.GetResultService.Request(goal_id=_uuid_msg(handle._id))
        fut = self._result.call_async(req)

        def done(f: Future) -> None:
            if f.exception() is None:
                handle.status = f.result().status
            self._feedback_cbs.pop(handle._id, None)

        fut.add_done_callback(done)
        return fut

    def _cancel_goal_async(self, handle: ClientGoalHandle) -> Future:
        req = _iface("action_msgs/srv/CancelGoal").Request(
            goal_info=_iface("action_msgs/msg/GoalInfo")(goal_id=_uuid_msg(handle._id), stamp=_stamp(0)))
        return self._cancel.call_async(req)

    def destroy(self) -> None:
        for e in self._entities:
            e.destroy()


__all__ = ["ActionClient", "ActionServer", "CancelResponse", "ClientGoalHandle", "GoalResponse",
           "GoalStatus", "ServerGoalHandle"]
