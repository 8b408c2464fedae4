"""orchestrator node: the operator's language goal, capture -> reason -> sample -> select -> execute.

Serves ``/disco/language_grasp`` as a service (disco_msgs/srv/LanguageGrasp) and as an action
(disco_msgs/action/LanguageGrasp, feedback per stage). One goal at a time: a second one while a goal
runs gets ErrorCode.BUSY. Every stage has its own timeout (parameters); a stage that does not answer
in time ends the goal with ErrorCode.TIMEOUT naming the stage, one whose server dies mid-call
with SERVICE_UNAVAILABLE about a second later (ServerWatch), and the next goal starts afresh.
Publishes visualization_msgs/MarkerArray on ``/disco/markers`` (keyframes, candidate grasps as
gripper outlines, the chosen one highlighted, the target's box) and disco_msgs/CellStatus on
``/disco/status`` at every state change. The sampling rounds (which gamma next, when to stop) are
``disco_core.selection.resample_rounds``; a goal's ``GoalRun`` gives it the sample and plan calls
and keeps the messages, the stage feedback and the stage times.

Stop: cancelling the action goal, or calling ``/disco/stop`` (std_srvs/srv/Trigger, the
operator's stop button, for service- and action-started goals alike), ends the goal at the next
safe point with ErrorCode.CANCELLED: a capture/reason/sample call in flight is abandoned (its
answer is dropped), and while the executor plans or moves, its ``~/stop`` is called (planning ends,
the controller goals are cancelled, the arm holds where it is) and its answer awaited
(``stop_timeout``). ``/disco/stop`` with no goal running still stops the executor.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from disco_msgs.action import LanguageGrasp as LanguageGraspAction
from disco_msgs.msg import CellStatus, ErrorCode, GraspArray, Keyframe, StageTime
from disco_msgs.srv import Capture, ExecuteGrasp, LanguageGrasp as LanguageGraspSrv, ReasonKeyframes, SampleGrasps
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from disco_core.grasps.sampler import SAMPLING_MODES as MODES
from disco_core.markers import gripper_outline
from disco_core.selection import (ResamplePolicy, RoundCandidates, RoundPlan, SelectionConfig, contact_objects,
                                  resample_rounds, round_seed, select_candidates)
from disco_core.text import log_safe
from disco_ros import convert
from disco_ros import runtime as rt
from disco_ros.runtime.calls import GONE_GRACE_S


STAGES = ("capture", "reason", "sample", "select", "execute")


class GoalError(Exception):
    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = int(code)
        self.message = message


def _color(r, g, b, a=1.0):
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def marker_keyframes(keyframes) -> list:
    """disco_msgs/Keyframe list -> build_markers' (xyz, label, approach direction or None) list."""
    return [(convert.point_to_array(k.position), k.part,
             convert.point_to_array(k.direction) if k.type == Keyframe.TYPE_APPROACH else None) for k in keyframes]


def build_markers(keyframes, grasps, chosen_pose=None, chosen_width=0.0, target=None, frame_id="panda_link0",
                  stamp=None, max_grasps: int = 64):
    """visualization_msgs/MarkerArray: keyframes (spheres + labels), candidate gripper outlines,
    the chosen grasp (thick green), the target's box. A DELETEALL marker first clears old ones.

    keyframes: list of (xyz (3,), label, approach direction (3,) or None); grasps: list of (T (4, 4),
    width); chosen_pose: (4, 4) or None.
    """
    ms = []
    hdr = convert.make_header(frame_id)
    if stamp is not None:
        hdr.stamp = stamp

    def mk(ns, i, typ, scale, color):
        m = Marker(ns=ns, id=int(i), type=int(typ), action=0, frame_locked=False)
        m.header = hdr
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = scale
        m.color = color
        return m

    clear = Marker(action=3)
    clear.header = hdr
    ms.append(clear)
    for i, (p, label, direction) in enumerate(keyframes):
        if direction is not None:   # an approach keyframe: an arrow moving in along its direction
            a = mk("approach", i, 0, (0.006, 0.012, 0.02), _color(1.0, 0.5, 0.0))
            end = np.asarray(p, float)
            a.points = [convert.array_to_point(end - 0.12 * np.asarray(direction, float)), convert.array_to_point(end)]
            ms.append(a)
            continue
        s = mk("keyframes", i, 2, (0.02, 0.02, 0.02), _color(1.0, 0.2, 0.8))
        s.pose.position = convert.array_to_point(np.asarray(p, float))
        ms.append(s)
        t = mk("keyframe_labels", i, 9, (0.0, 0.0, 0.02), _color(1, 1, 1))
        t.pose.position = convert.array_to_point(np.asarray(p, float) + [0, 0, 0.03])
        t.text = f"{i}: {label}" if label else str(i)
        ms.append(t)

    def outline(ns, i, T, w, width_m, color):
        m = mk(ns, i, 5, (width_m, 0.0, 0.0), color)
        m.points = [convert.array_to_point(p) for seg in gripper_outline(T, w) for p in seg]
        return m

    for i, (T, w) in enumerate(grasps[:max_grasps]):
        shade = 0.3 + 0.6 * (1.0 - i / max(1, min(len(grasps), max_grasps)))
        ms.append(outline("candidates", i, T, w, 0.002, _color(0.2, 0.4, 1.0, shade)))
    if chosen_pose is not None:
        ms.append(outline("chosen", 0, chosen_pose, chosen_width, 0.006, _color(0.1, 1.0, 0.1)))
    if target is not None and target.box_size.x > 0:
        b = mk("target", 0, 1, (target.box_size.x, target.box_size.y, target.box_size.z), _color(1, 0.8, 0.1, 0.25))
        b.pose = target.box_pose
        ms.append(b)
    return MarkerArray(markers=ms)


# read once at start-up (read-only for `ros2 param set`): the stage services
START_PARAMETERS = {
    "capture_service": "/capture/capture",
    "reason_service": "/keyframe_reasoner/reason",
    "sample_service": "/grasp_sampler/sample_grasps",
    "execute_service": "/executor/execute_grasp",
    "executor_stop_service": "/executor/stop",
}
# the goal's operational bounds, also read once at start-up: no process on the domain may loosen them
BOUND_PARAMETERS = {
    "max_num_samples": 1024,
    "max_instruction_chars": 1000,
}
# re-read at every goal, so `ros2 param set /orchestrator ...` applies to the next one
GOAL_PARAMETERS = {
    "capture_timeout": 15.0,
    "reason_timeout": 60.0,
    "sample_timeout": 30.0,
    "execute_timeout": 120.0,
    "stop_timeout": 5.0,
    "default_mode": "disco",
    "default_num_samples": 32,
    "include_images": True,
    "capture_max_age": 5.0,
    "lift_height": 0.0,
    "max_candidates": 64,
    "selection_w_dkey": 0.5,
    "selection_w_approach": 0.2,
    "keyframe_tolerance": 0.05,
    "gamma_escalation": [1.0, 1.0],
    "gamma_relaxation": [1e-3],
    "max_sample_rounds": 3,
    "far_round_min_near_infeasible": 4,
    "far_round_near_radius": 0.02,
    "base_frame": "panda_link0",
}
# every numeric parameter's range (rclpy refuses a set outside it: docs/runtime.md)
PARAMETER_RANGES = {
    "max_num_samples": (1, 4096),
    "max_instruction_chars": (1, 100_000),
    "capture_timeout": (0.5, 600.0),
    "reason_timeout": (0.5, 600.0),
    "sample_timeout": (0.5, 600.0),
    "execute_timeout": (5.0, 600.0),      # a grasp and lift takes ~10 s; less would abandon every one
    "stop_timeout": (0.5, 60.0),
    "default_num_samples": (1, 4096),
    "capture_max_age": (0.0, 60.0),
    "lift_height": (0.0, 0.3),            # the executor's own bound on a request's lift
    "max_candidates": (1, 1024),
    "selection_w_dkey": (0.0, 100.0),
    "selection_w_approach": (0.0, 100.0),
    "keyframe_tolerance": (0.0, 1.0),
    "max_sample_rounds": (1, 20),
    "far_round_min_near_infeasible": (0, 1000),
    "far_round_near_radius": (0.0, 1.0),
}
# a stage's SUCCESS answer with a NaN/inf in it is this error instead (rt.guard_success); capture's
# snapshot is parsed where it is used
FINITE_ANSWER_CODES = {"reason": ErrorCode.INVALID_KEYFRAME, "sample": ErrorCode.MODEL_FAILURE,
                       "execute": ErrorCode.INTERNAL_ERROR}
STAGE_SERVICES = {"capture": Capture, "reason": ReasonKeyframes, "sample": SampleGrasps, "execute": ExecuteGrasp}


class ServerWatch:
    """Whether the server a stage request went to is gone: `alive()` (rt.reached_server_alive)
    false for longer than rt GONE_GRACE_S, polled at most every `period` s (it reads the graph)."""

    def __init__(self, alive, period: float = 0.1):
        self.alive, self.period = alive, period
        self.last, self.gone_since = -math.inf, None

    def gone(self, now: float) -> bool:
        if now - self.last >= self.period:
            self.last = now
            self.gone_since = None if self.alive() else (self.gone_since or now)
        return self.gone_since is not None and now - self.gone_since > GONE_GRACE_S


class OrchestratorNode(Node):
    def __init__(self):
        super().__init__("orchestrator")
        # one reentrant group: callbacks may block on nested calls, and the
        # MultiThreadedExecutor of rt.spin runs the responses meanwhile
        self.group = ReentrantCallbackGroup()
        start = rt.declare_parameters(self, START_PARAMETERS, read_only=True)
        self.bounds = rt.declare_parameters(self, BOUND_PARAMETERS, read_only=True, ranges=PARAMETER_RANGES)
        rt.declare_parameters(self, GOAL_PARAMETERS, ranges=PARAMETER_RANGES)
        self._read_parameters()
        self.names = {stage: start[f"{stage}_service"] for stage in STAGE_SERVICES}
        self.stage_clients = {stage: self.create_client(srv, self.names[stage], callback_group=self.group)
                              for stage, srv in STAGE_SERVICES.items()}
        self._busy = threading.Lock()
        self._stop = threading.Event()      # /disco/stop while a goal runs; cleared when a goal starts
        self._idle = threading.Event()
        self._idle.set()
        self._goal = {"instruction": "", "stage": "idle"}
        self.stop_client = self.create_client(Trigger, start["executor_stop_service"], callback_group=self.group)
        self.markers_pub = self.create_publisher(MarkerArray, "/disco/markers", 10)
        self.status_pub = self.create_publisher(CellStatus, "/disco/status", 10)
        self.create_service(LanguageGraspSrv, "/disco/language_grasp", self.on_service, callback_group=self.group)
        self.action = ActionServer(self, LanguageGraspAction, "/disco/language_grasp", self.on_action,
                                   cancel_callback=lambda gh: CancelResponse.ACCEPT, callback_group=self.group)
        self.create_service(Trigger, "/disco/stop", self.on_stop, callback_group=self.group)
        self.publish_status("idle", "", 0, "ready")
        self.get_logger().info("ready: /disco/language_grasp (service + action), /disco/stop")

    # ------------------------------------------------------------------------------ helpers
    def publish_status(self, state: str, instruction: str, code: int, message: str) -> None:
        msg = CellStatus(state=state, instruction=instruction, error_code=int(code), message=message)
        msg.header = convert.make_header(self.p["base_frame"])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)

    def stop_executor(self) -> tuple:
        """Call the executor's ~/stop: (answered, message)."""
        try:
            r = rt.call_service(self.stop_client, Trigger.Request(), timeout_sec=2.0)
            return bool(r.success), r.message
        except rt.RuntimeCallError as e:
            return False, f"{self.stop_client.srv_name} not answered: {e}"

    def call(self, stage: str, request, cancelled=None):
        """One stage's service call within its timeout. No server at all, or the server the request
        went to leaves mid-call (killed, crashed: ServerWatch, within ~1 s) -> SERVICE_UNAVAILABLE;
        a server that does not answer in time -> TIMEOUT.

        cancelled() (polled every 10 ms) true -> CANCELLED: a capture/reason/sample call is
        abandoned at once; the executor (select plans, execute moves) is told to stop and its
        answer awaited for up to `stop_timeout`, so the goal ends after the arm was stopped."""
        timeout = float(self.p[f"{stage}_timeout"])
        client, name = self.stage_clients[stage], self.names[stage]
        cancelled = cancelled or (lambda: False)
        t0 = time.monotonic()
        while not client.wait_for_service(timeout_sec=min(0.2, timeout)):
            if cancelled():
                raise GoalError(ErrorCode.CANCELLED, f"cancelled in stage '{stage}' (waiting for {name})")
            if time.monotonic() - t0 >= timeout:
                raise GoalError(ErrorCode.SERVICE_UNAVAILABLE, f"stage '{stage}': {name} not available "
                                f"(waited {timeout:.1f} s): is its node running?")
        watch = ServerWatch(rt.reached_server_alive(self, client))
        fut = client.call_async(request)
        t_cancel, t_stop, stop_msg = None, None, ""

        def drop():
            try:
                client.remove_pending_request(fut)
            except Exception:  # noqa: BLE001
                pass

        while not fut.done():
            now = time.monotonic()
            if cancelled():
                if stage not in ("select", "execute"):
                    drop()
                    raise GoalError(ErrorCode.CANCELLED, f"cancelled in stage '{stage}' ({name} call abandoned "
                                    f"after {now - t0:.1f} s)")
                t_cancel = t_cancel or now
                if t_stop is None or now - t_stop > 1.0:    # again while it runs: a stop may race its start
                    t_stop = now
                    _, stop_msg = self.stop_executor()
                if now - t_cancel > float(self.p["stop_timeout"]):
                    drop()
                    raise GoalError(ErrorCode.CANCELLED, f"cancelled in stage '{stage}'; the executor did not "
                                    f"answer within stop_timeout {self.p['stop_timeout']} s ({stop_msg})")
            elif now - t0 > timeout:
                drop()
                raise GoalError(ErrorCode.TIMEOUT, f"stage '{stage}' timed out after {timeout:.1f} s ({name}): "
                                f"no answer (the server is busy)")
            elif watch.gone(now) and not fut.done():
                drop()
                raise GoalError(ErrorCode.SERVICE_UNAVAILABLE, f"stage '{stage}': {name} went away during the "
                                f"call after {now - t0:.1f} s (its process ended or left the graph): no answer "
                                "will come")
            time.sleep(0.01)
        if fut.exception() is not None:
            raise GoalError(ErrorCode.INTERNAL_ERROR, f"stage '{stage}' failed ({name}): {fut.exception()!r}")
        resp = fut.result()
        if stage in FINITE_ANSWER_CODES:
            rt.guard_success(resp, FINITE_ANSWER_CODES[stage], f"{name}'s answer")
        if cancelled():
            detail = f": {resp.message}" if getattr(resp, "error_code", 0) == ErrorCode.CANCELLED else ""
            raise GoalError(ErrorCode.CANCELLED, f"cancelled in stage '{stage}'{detail}")
        return resp

    # ------------------------------------------------------------------------------ entry points
    def on_service(self, req, res):
        return self.run_goal(req, res, None)

    def on_action(self, goal_handle):
        res = LanguageGraspAction.Result()
        t0 = time.monotonic()

        def feedback(stage, detail):
            fb = LanguageGraspAction.Feedback(stage=stage, elapsed=time.monotonic() - t0, detail=detail)
            goal_handle.publish_feedback(fb)

        def cancelled():
            return bool(goal_handle.is_cancel_requested)

        self.run_goal(goal_handle.request, res, feedback, cancelled)
        if res.error_code == ErrorCode.CANCELLED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif res.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return res

    def _read_parameters(self) -> None:
        """Re-read at every goal, so `ros2 param set /orchestrator ...` applies to the next one
        (the service names are fixed when the node starts)."""
        self.p = {**rt.parameter_values(self, GOAL_PARAMETERS), **self.bounds}

    def on_stop(self, req, res):
        """/disco/stop: stop the running goal (service- or action-started) at its next safe point
        and the executor's motion; with no goal running, stop the executor anyway."""
        running = not self._idle.is_set()
        if running:
            self._stop.set()
            info = dict(self._goal)
        ok, msg = self.stop_executor()
        if not running:
            res.success = ok
            res.message = f"no goal running; executor: {msg}"
            self.get_logger().warning(f"/disco/stop: {res.message}")
            return res
        ended = self._idle.wait(float(self.p["stop_timeout"]) + 2.0)
        res.success = bool(ended)
        res.message = (f"stopped the goal '{log_safe(info['instruction'], 120)}' in stage '{info['stage']}'"
                       f"{'' if ended else ' (it has not ended yet)'}; executor: {msg}")
        self.get_logger().warning(f"/disco/stop: {res.message}")
        return res

    def run_goal(self, req, res, feedback=None, cancelled=None):
        if not self._busy.acquire(blocking=False):
            res.success, res.error_code = False, ErrorCode.BUSY
            res.message = "busy: another language goal is running"
            return res
        self._stop.clear()
        self._idle.clear()
        self._read_parameters()
        instruction = str(req.instruction)
        state = self._goal = {"instruction": instruction, "stage": "idle"}
        outer = cancelled or (lambda: False)

        def goal_cancelled():
            return self._stop.is_set() or bool(outer())

        try:
            GoalRun(self, req, res, feedback, goal_cancelled, state).run()
            rt.guard_success(res, ErrorCode.INTERNAL_ERROR, "the goal's result")
            res.success = res.error_code == ErrorCode.SUCCESS
        except GoalError as e:
            res.success, res.error_code, res.message = False, e.code, e.message
        except Exception as e:  # noqa: BLE001 - never crash the node
            self.get_logger().error(f"language goal failed in {state['stage']}: {e!r}")
            res.success, res.error_code = False, ErrorCode.INTERNAL_ERROR
            res.message = f"internal error in stage '{state['stage']}': {e!r}"
        finally:
            self._idle.set()
            self._busy.release()
        self.publish_status("done" if res.success else "error", instruction, res.error_code, res.message)
        self.get_logger().info(f"'{log_safe(instruction, 120)}': {'ok' if res.success else 'FAILED'} "
                               f"[{res.error_code}] {log_safe(res.message, 400)}")
        return res

    def publish_markers(self, keyframes, grasps, chosen, width, target):
        """/disco/markers (build_markers) of disco_msgs/Keyframe list, (T, width) grasps, the chosen
        pose or None; logged, never raised."""
        try:
            kf = marker_keyframes(keyframes)
            self.markers_pub.publish(build_markers(kf, grasps, chosen, width, target, self.p["base_frame"],
                                                   self.get_clock().now().to_msg()))
        except Exception as e:  # noqa: BLE001 - markers are for people; never fail a goal on them
            self.get_logger().warning(f"markers not published: {e!r}")


def check_goal(req, p: dict) -> tuple:
    """A LanguageGrasp request against the goal parameters `p` -> (instruction, mode, gamma,
    num_samples, seed); GoalError(INVALID_ARGUMENT) naming the field."""
    instruction = str(req.instruction).strip()
    if not instruction:
        raise GoalError(ErrorCode.INVALID_ARGUMENT, "instruction is empty")
    if len(instruction) > int(p["max_instruction_chars"]):
        raise GoalError(ErrorCode.INVALID_ARGUMENT, f"instruction: {len(instruction)} characters, more than "
                        f"max_instruction_chars {p['max_instruction_chars']}")
    mode = (req.mode or p["default_mode"]).strip().lower()
    if mode not in MODES:
        raise GoalError(ErrorCode.INVALID_ARGUMENT, f"mode '{req.mode}' is not one of {', '.join(MODES)}")
    gamma = float(req.gamma)
    if not np.isfinite(gamma):
        raise GoalError(ErrorCode.INVALID_ARGUMENT, "gamma is not finite")
    n = int(req.num_samples) or int(p["default_num_samples"])
    if n > int(p["max_num_samples"]):
        raise GoalError(ErrorCode.INVALID_ARGUMENT, f"num_samples {n} exceeds max_num_samples {p['max_num_samples']}")
    return instruction, mode, gamma, n, int(req.seed)


def resample_policy(p: dict) -> ResamplePolicy:
    """The goal parameters -> the gamma of each sampling round (disco_core.selection)."""
    return ResamplePolicy(list(p["gamma_escalation"]), list(p["gamma_relaxation"]), int(p["max_sample_rounds"]),
                          int(p["far_round_min_near_infeasible"]), float(p["far_round_near_radius"]))


def selection_config(p: dict) -> SelectionConfig:
    return SelectionConfig(w_dkey=float(p["selection_w_dkey"]), w_approach=float(p["selection_w_approach"]),
                           max_candidates=int(p["max_candidates"]))


@dataclass
class _Sampled:
    """A sampling round as the orchestrator keeps it (RoundCandidates.payload): the sampler's
    answer, its poses T (N, 4, 4) and widths W (N,), selection's order (indices into them, best
    first), the ranked candidates (messages) and selection's summary."""

    answer: object
    T: np.ndarray
    W: np.ndarray
    order: list
    ranked: list
    summary: str


class GoalRun:
    """One language goal: the request's checks, capture -> reason -> the sampling rounds
    (disco_core.selection.resample_rounds over this goal's sample and plan) -> execute, each stage
    with its status, feedback and time; the messages of every stage. Raises GoalError."""

    def __init__(self, node: "OrchestratorNode", req, res, feedback, cancelled, state: dict):
        self.node, self.p = node, node.p
        self.req, self.res = req, res
        self.feedback, self.cancelled = feedback, cancelled   # feedback(stage, detail) or None; cancelled()
        self.state = state                                     # the node's view of the goal: {"stage": ...}
        self.times = []
        self.select_t0 = 0.0       # the round's select stage starts in sample() and ends in plan()

    def run(self) -> None:
        self.instruction, self.mode, self.gamma, self.n, self.seed = check_goal(self.req, self.p)
        self.snap = self.capture()
        self.reason()
        self.target_scene()
        tol = float(self.p["keyframe_tolerance"])
        self.tolerance = tol if self.res.keyframes else math.inf
        # sample -> select (the executor plans IK + collisions, plan_only) in rounds whose gamma
        # ResamplePolicy picks; an explicit request gamma is used alone
        out = resample_rounds(resample_policy(self.p), self.sample, self.plan, self.gamma, self.tolerance,
                              log=self.node.get_logger().info)
        if not out.found:
            raise self.round_error(out.failure)
        self.execute(out)

    # ------------------------------------------------------------------ stages
    def call(self, stage: str, request):
        return self.node.call(stage, request, self.cancelled)

    def stage(self, name: str, detail: str = "") -> float:
        """Start stage `name`: CANCELLED if the goal was cancelled, else status + feedback; its start time."""
        if self.cancelled():
            raise GoalError(ErrorCode.CANCELLED, f"cancelled before stage '{name}'")
        self.state["stage"] = name
        self.node.publish_status(name, self.instruction, 0, detail)
        if self.feedback:
            self.feedback(name, detail)
        return time.monotonic()

    def done(self, name: str, t0: float) -> None:
        self.times.append(StageTime(stage=name, seconds=time.monotonic() - t0))
        self.res.stage_times = list(self.times)

    def capture(self):
        """The snapshot; stale or missing frames are retried until the stage's timeout (cameras
        may lag a moment)."""
        t0 = self.stage("capture")
        deadline = t0 + float(self.p["capture_timeout"])
        request = Capture.Request(max_age=float(self.p["capture_max_age"]),
                                  include_images=bool(self.p["include_images"]))
        while True:
            cap = self.call("capture", request)
            if cap.error_code not in (ErrorCode.STALE_CAMERA_DATA, ErrorCode.NO_CAMERA_DATA) or \
                    time.monotonic() + 0.5 > deadline or self.cancelled():
                break
            time.sleep(0.5)
        self.done("capture", t0)
        if self.cancelled():
            raise GoalError(ErrorCode.CANCELLED, "cancelled in stage 'capture'")
        if cap.error_code != ErrorCode.SUCCESS:
            raise GoalError(cap.error_code, f"capture: {cap.message}")
        return cap.snapshot

    def reason(self) -> None:
        """Target and keyframes into the result; the ids the instruction excludes into self.excluded."""
        res = self.res
        t0 = self.stage("reason", f"{len(self.snap.objects.objects)} objects")
        rea = self.call("reason", ReasonKeyframes.Request(instruction=self.instruction, snapshot=self.snap,
                                                          object_hint=""))
        self.done("reason", t0)
        res.reasoning, res.keyframes, res.target = rea.reasoning, list(rea.keyframes), rea.target
        if rea.error_code != ErrorCode.SUCCESS:
            raise GoalError(rea.error_code, f"reason: {rea.message}")
        target = rea.target
        # a second check behind the reasoner: never grasp what the instruction excludes
        self.excluded = {int(i): why for i, why in zip(rea.excluded_ids, list(rea.excluded_reasons) +
                                                       [""] * len(rea.excluded_ids))}
        if int(target.id) in self.excluded:
            raise GoalError(ErrorCode.NO_SUCH_OBJECT, f"reason: the target #{target.id} {target.label} is one "
                            f"the instruction excludes ({self.excluded[int(target.id)] or 'excluded'}): "
                            "not grasping it")

    def target_scene(self) -> None:
        """The target's cloud (the snapshot's object when the reasoner gave the id only) and every
        object's points, to tell which object a grasp would close on."""
        objects = list(self.snap.objects.objects)
        self.object_points = [convert.msg_to_cloud(o.cloud) for o in objects]
        self.excluded_index = np.array([int(o.id) in self.excluded for o in objects] + [False])  # [-1] = no object
        target = self.res.target
        self.cloud = target.cloud
        if self.cloud.width * self.cloud.height == 0:
            match = [o for o in objects if o.id == target.id]
            if match:
                self.cloud = match[0].cloud
                self.res.target = match[0]
        self.node.publish_markers(self.res.keyframes, [], None, 0.0, self.res.target)

    # ------------------------------------------------------------------ the rounds' callables
    def sample(self, round_index: int, gamma: float) -> RoundCandidates:
        """One sampling round, then selection (its select stage stays open for plan())."""
        res = self.res
        t0 = self.stage("sample", f"{self.n} samples, mode {self.mode}" + (f", gamma {gamma:g}" if gamma > 0 else ""))
        smp = self.call("sample", SampleGrasps.Request(object_cloud=self.cloud, keyframes=list(res.keyframes),
                                                       mode=self.mode, gamma=gamma, num_samples=self.n,
                                                       seed=round_seed(self.seed, round_index)))
        self.done("sample", t0)
        if smp.error_code != ErrorCode.SUCCESS:
            raise GoalError(smp.error_code, f"sample: {smp.message}")
        grasps = list(smp.grasps.grasps)
        res.candidates = smp.grasps
        if not grasps:
            raise GoalError(ErrorCode.NO_VALID_GRASP, "sample: the sampler returned no grasps")
        self.select_t0 = self.stage("select", f"{len(grasps)} candidates")
        T = np.stack([convert.pose_to_matrix(c.pose.pose) for c in grasps])
        W = np.array([c.width for c in grasps])
        on_excluded = self.excluded_index[contact_objects(T, self.object_points)] if self.excluded else None
        sel = select_candidates(T, W, np.array([c.score for c in grasps]),
                                np.array([c.keyframe_deviation for c in grasps]), float(self.snap.table_height),
                                selection_config(self.p), excluded=on_excluded)
        self.node.publish_markers(res.keyframes, [(T[i], W[i]) for i in sel.order], None, 0.0, res.target)
        if not sel.order:
            self.done("select", self.select_t0)
        ranked = [grasps[i] for i in sel.order]
        dk = [float(c.keyframe_deviation) if res.keyframes else math.inf for c in ranked]
        return RoundCandidates(dk, _Sampled(smp, T, W, list(sel.order), ranked, sel.summary()))

    def plan(self, cands: RoundCandidates, indices: list, within_tolerance: bool) -> RoundPlan:
        """The executor plans (plan_only) the round's ranked candidates `indices`."""
        if within_tolerance:
            t0 = self.stage("select", f"{len(indices)} candidates within {self.tolerance * 100:.0f} cm of the keyframe")
        else:
            t0 = self.select_t0
        sampled = cands.payload
        ranked = GraspArray(grasps=[sampled.ranked[k] for k in indices])
        ranked.header = sampled.answer.grasps.header
        request = ExecuteGrasp.Request(candidates=ranked, scene_cloud=self.snap.scene_cloud,
                                       table_height=float(self.snap.table_height),
                                       lift_height=float(self.p["lift_height"]), plan_only=True)
        answer = self.call("execute", request)
        self.done("select", t0)
        if answer.error_code != ErrorCode.SUCCESS:
            return RoundPlan(False, message=answer.message, payload=(answer, request))
        return RoundPlan(True, int(answer.chosen_index), float(answer.chosen.keyframe_deviation), answer.message,
                         payload=(answer, request))

    @staticmethod
    def round_error(failure) -> GoalError:
        """The last round's failure -> the goal's error."""
        if isinstance(failure, RoundPlan):
            answer, _ = failure.payload
            return GoalError(answer.error_code, f"select: {answer.message}")
        return GoalError(ErrorCode.NO_VALID_GRASP, f"select: no executable candidate ({failure.payload.summary})")

    # ------------------------------------------------------------------ execute
    def execute(self, out) -> None:
        """The best plan of the rounds: executed (req.execute) or reported; the result's message."""
        req, res = self.req, self.res
        sampled, (plan, request) = out.candidates.payload, out.plan.payload
        ranked = request.candidates
        order = [sampled.order[k] for k in out.indices]      # sampler indices of `ranked`'s candidates
        res.candidates = sampled.answer.grasps
        if req.execute:
            t0 = self.stage("execute", f"candidate {order[plan.chosen_index]}")
            request.plan_only = False
            request.candidates = GraspArray(grasps=[ranked.grasps[plan.chosen_index]] +
                                            [g for i, g in enumerate(ranked.grasps) if i != plan.chosen_index])
            request.candidates.header = ranked.header
            ex = self.call("execute", request)
            self.done("execute", t0)
        else:
            ex = plan
        if ex.chosen_index >= 0:
            res.chosen = ex.chosen
            Tc = convert.pose_to_matrix(ex.chosen.pose.pose)
            self.node.publish_markers(res.keyframes, [(sampled.T[i], sampled.W[i]) for i in order], Tc,
                                       ex.chosen.width, res.target)
        if ex.error_code != ErrorCode.SUCCESS:
            raise GoalError(ex.error_code, f"{'execute' if req.execute else 'select'}: {ex.message}")
        res.error_code = ErrorCode.SUCCESS
        part = ex.chosen.part or (res.keyframes[0].part if res.keyframes else "")
        verb = "grasped and lifted" if req.execute else "planned"
        res.message = (f"{verb} the {res.target.label or 'object'} (id {res.target.id})"
                       f"{' by the ' + part if part else ''}: {ex.message}")


def main(args=None):
    rt.spin_node(OrchestratorNode, args)


if __name__ == "__main__":
    main()
