"""executor node: IK, collision checks and execution of the first feasible grasp candidate.

Serves ``~/execute_grasp`` (disco_msgs/srv/ExecuteGrasp). For each candidate (ranked) it plans with
`disco_core.kinematics.GraspPlanner` (pre-grasp backed off along the approach axis, DLS IK with
restarts, coal collisions against the table and the scene cloud, time parametrisation within the
Panda's limits, safety filter); the first feasible one is executed:

    open gripper (GripperCommand)  ->  FollowJointTrajectory current -> pre-grasp -> grasp
    -> close gripper (max_effort)   ->  FollowJointTrajectory grasp -> lift
    -> success iff the fingers stopped on something (width > empty_width) and still hold it after the lift

A plan_only request keeps its plan: an execute request right after it whose first candidate is
the planned one, from the same joint state (within ``plan_reuse_tolerance``), runs that plan
instead of planning again, so motion starts as soon as the orchestrator has chosen.

Any failure after motion started opens the gripper (and, with ``retreat_on_failure``, nothing
else moves: the arm stays where it stopped). Action names are parameters so a franka_ros2 /
ros2_control cell plugs in by configuration (config/executor.yaml).

Safety geometry is the executor's own: the table (``table_height``, ``table_margin``), the TCP
workspace box and the joint, velocity and acceleration limits come from its read-only parameters.
A request's ``table_height`` can only tighten them: the effective table is max(parameter,
request); a request more than CLAMP_NOTE_TOLERANCE lower is clamped and the response message says
so. A scene cloud whose points are all non-finite is INVALID_ARGUMENT (no scene is no obstacle),
and no SUCCESS answer carries a non-finite number (rt.guard_success).

The joint state is read on demand (`JointStateReader`): the /joint_states subscription is never
run by the executor (50 Hz of Python callbacks cost ~0.1-0.2 of a core on the cores that plan),
and each read takes the messages queued since the last one and keeps the newest with the arm's
joints. Its age is the time since DDS received it, so a state older than
``joint_state_timeout`` is refused for execution as before, however long it sat in the queue.

``~/stop`` (std_srvs/srv/Trigger): stop now. Planning ends before the next candidate, the
FollowJointTrajectory / GripperCommand goals in flight are cancelled on the controllers (which hold
the arm where it is), nothing else is commanded (the gripper is not opened), and the running
``~/execute_grasp`` answers ErrorCode.CANCELLED. The same stop happens when the supervisor
(``supervisor_node``) that requested an execution disappears mid-motion (watch_supervisor).
"""
from __future__ import annotations

import threading
import time

import numpy as np

from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory as FJT, GripperCommand
from control_msgs.msg import JointTolerance
from disco_msgs.msg import ErrorCode, GraspCandidate
from disco_msgs.srv import ExecuteGrasp
from rclpy.action import ActionClient
from rclpy.callback_groups import CallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from disco_ros import convert
from disco_ros import runtime as rt


PLAN_ERRORS = {"unreachable": "UNREACHABLE", "collision": "IN_COLLISION", "rejected": "TRAJECTORY_REJECTED",
               "invalid": "INVALID_ARGUMENT"}


def trajectory_to_msg(traj, joint_names, stamp=None) -> "JointTrajectory":
    """disco_core Trajectory -> trajectory_msgs/JointTrajectory (time_from_start from traj.t)."""
    pts = []
    for i in range(len(traj.t)):
        ns = int(round(float(traj.t[i]) * 1e9))
        pts.append(JointTrajectoryPoint(
            positions=np.asarray(traj.q[i], dtype=float), velocities=np.asarray(traj.qd[i], dtype=float),
            accelerations=np.asarray(traj.qdd[i], dtype=float), effort=np.zeros(0),
            time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
    msg = JointTrajectory(joint_names=list(joint_names), points=pts)
    if stamp is not None:
        msg.header.stamp = stamp
    return msg


def msg_to_arrays(msg):
    """trajectory_msgs/JointTrajectory -> t (N,), q (N, n), qd (N, n) or None, qdd (N, n) or None."""
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    q = np.array([np.asarray(p.positions, dtype=float) for p in msg.points])
    qd = [np.asarray(p.velocities, dtype=float) for p in msg.points]
    qdd = [np.asarray(p.accelerations, dtype=float) for p in msg.points]
    qd = np.array(qd) if qd and all(len(v) for v in qd) else None
    qdd = np.array(qdd) if qdd and all(len(v) for v in qdd) else None
    return t, q, qd, qdd


class _ReadOnDemand(CallbackGroup):
    """A callback group no executor waits on or runs (`Executor.can_execute` is false): the
    node takes its subscriptions' messages itself, when it needs them."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class JointStateReader:
    """The newest sensor_msgs/JointState carrying the arm's joints, read when asked.

    The subscription (KEEP_LAST `depth`) is in a `_ReadOnDemand` group, so the executor never
    wakes for it; DDS keeps the last `depth` messages. `latest()` takes all of them in order and
    keeps the newest that names every arm joint (a gripper-only message, like franka_gripper's,
    is skipped as before). The age is measured from DDS's reception time (wall clock, the
    message info's received_timestamp), so a message that waited in the queue is as old as it
    is; where the middleware gives no reception time, from the header stamp on the node's clock.
    """

    def __init__(self, node, topic: str, arm_joints, finger_joints, depth: int = 10, wall_ns=time.time_ns):
        self.node, self.arm, self.fingers, self.wall_ns = node, list(arm_joints), list(finger_joints), wall_ns
        self.sub = node.create_subscription(JointState, topic, lambda msg: None, depth,
                                            callback_group=_ReadOnDemand())
        self._lock = threading.Lock()
        self._q, self._width, self._received_ns, self._stamp_ns = None, None, 0, 0

    def _take(self) -> None:
        while True:
            with self.sub.handle:
                r = self.sub.handle.take_message(JointState, False)
            if r is None:
                return
            msg, info = r
            names = list(msg.name)
            pos = np.asarray(msg.position, dtype=float)
            try:
                q = np.array([pos[names.index(j)] for j in self.arm])
            except (ValueError, IndexError):
                continue  # a joint_states message without the arm joints (e.g. the gripper's own)
            fingers = [pos[names.index(f)] for f in self.fingers if f in names]
            self._q = q
            if fingers:
                self._width = float(np.sum(fingers)) if len(fingers) == 2 else 2.0 * float(fingers[0])
            self._received_ns = int(info.get("received_timestamp", 0) or 0)
            self._stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def latest(self):
        """(q (J,) or None, finger width or None, age in s or None) of the newest arm state."""
        with self._lock:
            self._take()
            if self._q is None:
                return None, self._width, None
            if self._received_ns > 0:
                age = (self.wall_ns() - self._received_ns) * 1e-9
            else:
                age = (self.node.get_clock().now().nanoseconds - self._stamp_ns) * 1e-9
            return self._q.copy(), self._width, age


class Stopped(Exception):
    """~/stop was called while planning or executing."""


class ControllerRejected(RuntimeError):
    """The controller refused a trajectory (FollowJointTrajectory INVALID_GOAL: its own limits)."""


# all read once at start (the safety limits among them): read-only for `ros2 param set`
PARAMETERS = {
    "arm_action": "/panda_arm_controller/follow_joint_trajectory",
    "gripper_action": "/panda_gripper/gripper_action",
    "joint_states_topic": "/joint_states",
    "base_frame": "panda_link0",
    "pregrasp_distance": 0.10,
    "lift_height": 0.10,
    "velocity_scale": 0.3,
    "acceleration_scale": 0.3,
    "trajectory_dt": 0.05,
    "time_parametrization": "toppra",   # toppra (time-optimal along the path) | trapezoid
    "plan_reuse_tolerance": 1e-3,       # rad; a plan_only plan is executed as is from within this
    "collision_margin": 0.003,
    "cloud_resolution": 0.005,
    "workspace_min": [0.0, -0.7, 0.0],
    "workspace_max": [0.9, 0.7, 0.9],
    "table_height": 0.0,                # m, z of the table top in base_frame; a request may only raise it
    "table_margin": 0.0,                # m, the TCP stays >= table_height + table_margin (links: collision_margin)
    "max_candidates": 64,
    "ik_restarts": 12,
    "gripper_max_effort": 70.0,         # N; the Franka Hand holds 70 N continuous
    "gripper_position_per_width": 0.5,  # GripperCommand position = k * width (franka_gripper, sim: per finger = 0.5)
    "empty_width": 0.004,               # m; closed narrower than this = nothing in the hand
    "server_timeout": 5.0,
    "motion_timeout_margin": 10.0,      # s beyond the trajectory duration
    "gripper_timeout": 10.0,
    "joint_state_timeout": 2.0,
    "goal_tolerance": 0.005,            # rad per joint at the end of each trajectory (0: controller default)
    "goal_time_tolerance": 2.0,         # s allowed after the end to settle (0: controller default)
    "seed": 0,
    "supervisor_node": "/orchestrator",  # an execution it requested stops when this node's process ends ("": off)
}
# m: a request's table_height this little below the executor's own is its own table (no note)
CLAMP_NOTE_TOLERANCE = 0.005
# every numeric parameter's range (rclpy refuses a value outside it, at start-up too: docs/runtime.md)
PARAMETER_RANGES = {
    "pregrasp_distance": (0.0, 0.3),
    "lift_height": (0.0, 0.3),
    "velocity_scale": (0.01, 1.0),
    "acceleration_scale": (0.01, 1.0),
    "trajectory_dt": (0.001, 0.5),
    "plan_reuse_tolerance": (0.0, 0.1),
    "collision_margin": (0.0, 0.1),
    "cloud_resolution": (0.001, 0.1),
    "table_height": (-1.0, 2.0),
    "table_margin": (0.0, 0.2),
    "max_candidates": (1, 1024),
    "ik_restarts": (0, 1000),
    "gripper_max_effort": (0.0, 140.0),      # the Franka Hand: 70 N continuous, 140 N peak
    "gripper_position_per_width": (0.1, 2.0),
    "empty_width": (0.0, 0.08),
    "server_timeout": (0.1, 120.0),
    "motion_timeout_margin": (0.0, 120.0),
    "gripper_timeout": (0.1, 120.0),
    "joint_state_timeout": (0.05, 60.0),
    "goal_tolerance": (0.0, 0.5),
    "goal_time_tolerance": (0.0, 60.0),
    "seed": (-2**63, 2**63 - 1),
}


def planner_config(p: dict):
    """The node's planning parameters -> disco_core's PlannerConfig; ValueError naming
    time_parametrization when it is not a known method."""
    from disco_core.kinematics import PlannerConfig
    from disco_core.kinematics.timing import METHODS

    cfg = PlannerConfig(pregrasp_distance=float(p["pregrasp_distance"]), lift_height=float(p["lift_height"]),
                        vel_scale=float(p["velocity_scale"]), acc_scale=float(p["acceleration_scale"]),
                        dt=float(p["trajectory_dt"]), collision_margin=float(p["collision_margin"]),
                        ik_restarts=int(p["ik_restarts"]), timing=str(p["time_parametrization"]),
                        workspace_lo=tuple(float(x) for x in p["workspace_min"]),
                        workspace_hi=tuple(float(x) for x in p["workspace_max"]))
    if cfg.timing not in METHODS:
        raise ValueError(f"parameter time_parametrization: '{cfg.timing}' is not one of {', '.join(METHODS)}")
    return cfg


class ExecutorNode(Node):
    def __init__(self):
        super().__init__("executor")
        # one reentrant group: callbacks may block on nested calls, and the
        # MultiThreadedExecutor of rt.spin runs the responses meanwhile
        self.group = ReentrantCallbackGroup()
        self.p = rt.declare_parameters(self, PARAMETERS, read_only=True, ranges=PARAMETER_RANGES)
        self._build_planner(self.p)
        self._last_plan = None                 # (key, q_start, GraspPlan) of the last plan_only success
        self._lock = threading.Lock()          # one execution at a time
        self._stop = threading.Event()         # set by ~/stop; cleared when an execute_grasp starts
        self._active_lock = threading.Lock()
        self._active = {}                      # what -> ClientGoalHandle of the goals in flight
        self.joint_states = JointStateReader(self, self.p["joint_states_topic"], self.kin.joint_names,
                                             self.kin.desc.finger_joints)
        self.arm = ActionClient(self, FJT, self.p["arm_action"], callback_group=self.group)
        self.gripper = ActionClient(self, GripperCommand, self.p["gripper_action"], callback_group=self.group)
        self.create_service(ExecuteGrasp, "~/execute_grasp", self.on_execute, callback_group=self.group)
        self.execute_name = self.resolve_service_name("~/execute_grasp")
        self.create_service(Trigger, "~/stop", self.on_stop, callback_group=self.group)
        self.get_logger().info(f"ready: arm '{self.p['arm_action']}', gripper '{self.p['gripper_action']}'")

    def _build_planner(self, p: dict) -> None:
        """The Panda's kinematics, its collision checker, the grasp planner and the safety limits."""
        from disco_core.kinematics import CollisionChecker, GraspPlanner, PandaKinematics, SafetyLimits

        self.kin = PandaKinematics()
        cfg = planner_config(p)
        cc = CollisionChecker(self.kin, margin=cfg.collision_margin, resolution=float(p["cloud_resolution"]))
        self.planner = GraspPlanner(self.kin, cc, cfg)
        self.limits = SafetyLimits.for_panda(self.kin, cfg.workspace_lo, cfg.workspace_hi,
                                             table_height=float(p["table_height"]),
                                             table_margin=float(p["table_margin"]))
        self.planner.limits = self.limits
        if cfg.timing == "toppra":             # its first import takes seconds: not in the first goal
            import toppra.algorithm  # noqa: F401

    # ------------------------------------------------------------------------------ state
    def current_state(self):
        """(q (7,) of a joint state younger than joint_state_timeout, else None; finger width)."""
        q, width, age = self.joint_states.latest()
        fresh = q is not None and abs(age) < float(self.p["joint_state_timeout"])
        return (q if fresh else None), width

    def wait_state(self, timeout: float):
        t0 = time.monotonic()
        while True:
            q, w = self.current_state()
            if q is not None or time.monotonic() - t0 > timeout:
                return q, w
            time.sleep(0.02)

    # ------------------------------------------------------------------------------ service
    def on_stop(self, req, res):
        """Cancel the controller goals in flight and make the running execute_grasp end CANCELLED."""
        res.success = True
        res.message = self.halt()
        self.get_logger().warning(f"stop: {res.message}")
        return res

    def halt(self) -> str:
        """Stop now (~/stop, or the supervisor gone): the running execute_grasp ends CANCELLED, the
        controller goals in flight are cancelled (the arm holds), the gripper is left as it is.
        Returns what was cancelled."""
        self._stop.set()
        with self._active_lock:
            active = dict(self._active)
        futs = {}
        for what, h in active.items():
            try:
                futs[what] = h.cancel_goal_async()
            except Exception as e:  # noqa: BLE001
                self.get_logger().error(f"stop: cancelling the {what} goal failed: {e!r}")
        t0 = time.monotonic()
        while futs and not all(f.done() for f in futs.values()) and time.monotonic() - t0 < 2.0:
            time.sleep(0.01)
        busy = self._lock.locked()
        if futs:
            return "cancelled " + ", ".join(
                f"{w} goal ({'acknowledged' if f.done() else 'no answer within 2 s'})" for w, f in futs.items())
        return "no controller goal in flight" + ("; planning stops" if busy else "; executor idle")

    def supervisor_clients(self) -> frozenset:
        """Gids of the supervisor node's (``supervisor_node``) clients of ~/execute_grasp in the graph."""
        want = str(self.p["supervisor_node"])
        if not want:
            return frozenset()
        ns, _, name = want.rpartition("/")
        infos = self.get_publishers_info_by_topic(f"rq{self.execute_name}Request", no_mangle=True)
        return frozenset(bytes(i.endpoint_gid) for i in infos
                         if i.node_name == name and (i.node_namespace.rstrip("/") == ns.rstrip("/")))

    def watch_supervisor(self, done: threading.Event) -> None:
        """While an execution runs (until `done`): when every client of the supervisor that was
        there at its start has left the graph, or its process on this host has ended (a kill -9 is
        seen at once, before the DDS lease), halt: the arm stops where it is, the gripper stays."""
        host = rt.own_host_id(self)
        clients = self.supervisor_clients()
        if not clients:
            return                         # not started by the supervisor (a test, a tool): nothing to watch
        while not done.wait(0.05):
            if not rt.live_endpoints(clients & self.supervisor_clients(), host):
                self.get_logger().error(f"supervisor {self.p['supervisor_node']} is gone mid-execution: stopping "
                                        f"the arm ({self.halt()})")
                return

    def on_execute(self, req, res):
        res.chosen_index = -1
        if not self._lock.acquire(blocking=False):
            res.error_code, res.message = ErrorCode.BUSY, "executor is already executing a grasp"
            return res
        self._stop.clear()
        try:
            return rt.guard_success(self._execute(req, res), ErrorCode.INTERNAL_ERROR, "execute_grasp")
        except Stopped as e:
            res.error_code, res.message = ErrorCode.CANCELLED, f"stopped: {e}"
            self.get_logger().warning(res.message)
            return res
        except Exception as e:  # noqa: BLE001 - never crash the node; report
            self.get_logger().error(f"execute_grasp failed: {e!r}")
            res.error_code, res.message = ErrorCode.INTERNAL_ERROR, f"internal error: {e!r}"
            return res
        finally:
            self._lock.release()

    def _parse(self, req):
        cands = list(req.candidates.grasps)
        if not cands:
            raise ValueError("candidates.grasps is empty")
        base = self.p["base_frame"]
        poses, widths = [], []
        for i, c in enumerate(cands):
            fid = c.pose.header.frame_id or req.candidates.header.frame_id
            if fid and fid != base:
                raise ValueError(f"candidates.grasps[{i}].pose.header.frame_id is '{fid}', expected '{base}'")
            T = convert.pose_to_matrix(c.pose.pose)
            if not np.all(np.isfinite(T)):
                raise ValueError(f"candidates.grasps[{i}].pose is not finite")
            if not np.isfinite(c.width) or c.width < 0 or c.width > self.kin.desc.max_width + 1e-6:
                raise ValueError(f"candidates.grasps[{i}].width {c.width} outside 0..{self.kin.desc.max_width}")
            poses.append(T)
            widths.append(float(c.width))
        cloud = None
        if req.scene_cloud.width * req.scene_cloud.height > 0:
            try:
                cloud = convert.msg_to_cloud(req.scene_cloud)
            except convert.ConversionError as e:
                raise ValueError(f"scene_cloud: {e}") from e
            finite = np.all(np.isfinite(cloud), axis=1)
            if len(cloud) and not finite.any():   # no obstacle known at all: planning would see an empty scene
                raise ValueError(f"scene_cloud: all {len(cloud)} points are non-finite (NaN/inf): no scene to plan in")
            cloud = cloud[finite]
        if not np.isfinite(req.table_height):
            raise ValueError("table_height is not finite")
        from disco_core.kinematics import tighten_limits
        eff, notes = tighten_limits(self.limits, table_height=self._table_request(float(req.table_height)))
        if not np.isfinite(req.lift_height) or req.lift_height < 0 or req.lift_height > 0.3:
            raise ValueError(f"lift_height {req.lift_height} outside 0..0.3 m")
        return cands, poses, widths, cloud, eff, notes

    def _table_request(self, table_height: float) -> float:
        """The request's table height, raised to the executor's own when it is below it by no more
        than CLAMP_NOTE_TOLERANCE: capture's table fit lands a millimetre or two either side of
        the table, and a note on every goal would teach operators to ignore the notes. Farther
        below, tighten_limits clamps it and the response says so."""
        own = self.limits.table_height
        if own is not None and own - CLAMP_NOTE_TOLERANCE <= table_height < own:
            return float(own)
        return table_height

    def _execute(self, req, res):
        try:
            cands, poses, widths, cloud, eff, notes = self._parse(req)
        except ValueError as e:
            res.error_code, res.message = ErrorCode.INVALID_ARGUMENT, str(e)
            return res
        if notes:
            self.get_logger().warning("request clamped to the executor's limits: " + "; ".join(notes))
        try:
            self._plan_and_run(req, res, cands, poses, widths, cloud, eff)
        finally:
            if notes:
                res.message = f"{res.message} [clamped: {'; '.join(notes)}]"
        return res

    def _plan_and_run(self, req, res, cands, poses, widths, cloud, eff):
        q0, _ = self.wait_state(0.5 if req.plan_only else float(self.p["joint_state_timeout"]))
        if q0 is None:
            if not req.plan_only:
                res.error_code = ErrorCode.EXECUTION_FAILED
                res.message = "no recent /joint_states: cannot start from the robot's current state"
                return res
            q0 = self.kin.home.copy()
        if not self.kin.within_limits(q0, 1e-3):
            res.error_code, res.message = ErrorCode.EXECUTION_FAILED, f"current state {q0.round(3).tolist()} is outside joint limits"
            return res
        q0 = np.clip(q0, self.kin.lower, self.kin.upper)
        counts, first_err = {}, None
        t0 = time.monotonic()
        key = self._plan_key(poses[0], widths[0], eff, req.lift_height, cloud)
        last, self._last_plan = self._last_plan, None          # a kept plan is used once at most
        reused = (not req.plan_only and last is not None and last[0] == key
                  and np.max(np.abs(last[1] - q0)) <= float(self.p["plan_reuse_tolerance"]))
        if reused:
            plan, res.chosen_index = last[2], 0                # planned moments ago from this very state
        else:
            plan, res.chosen_index, counts, first_err = self._first_feasible(poses, widths, q0, cloud, eff,
                                                                             float(req.lift_height))
        tried = sum(counts.values()) + (1 if plan else 0)
        summary = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
        if plan is None:
            worst = max(counts, key=lambda k: counts[k]) if counts else "unreachable"
            res.error_code = getattr(ErrorCode, PLAN_ERRORS.get(worst, "UNREACHABLE"))
            res.message = (f"none of {tried} candidates is feasible ({summary}); first: {first_err.message}"
                           if first_err else "no candidates")
            return res
        if reused:
            plan.message += " [the plan of the preceding plan_only request]"
        self.get_logger().info(f"candidate {res.chosen_index} feasible after {tried} tried "
                               f"({time.monotonic() - t0:.2f} s; {summary or 'none rejected'}): {plan.message}")
        chosen = cands[res.chosen_index]
        if plan.flipped:  # the hand turned 180 deg about its approach axis: same grasp, report the executed pose
            chosen = GraspCandidate(pose=chosen.pose, width=chosen.width, score=chosen.score,
                                    keyframe_deviation=chosen.keyframe_deviation, part=chosen.part)
            chosen.pose.pose = convert.matrix_to_pose(plan.T_grasp)
        res.chosen = chosen
        res.trajectory = trajectory_to_msg(plan.full(), self.kin.joint_names)
        if req.plan_only:
            self._last_plan = (self._plan_key(poses[res.chosen_index], widths[res.chosen_index], eff,
                                              req.lift_height, cloud), q0.copy(), plan)
            res.error_code, res.message = ErrorCode.SUCCESS, f"planned (not executed): {plan.message}"
            return res
        return self._run(plan, res, eff)

    def _first_feasible(self, poses, widths, q0, cloud, eff, lift_height: float):
        """Plan the candidates in rank order (at most max_candidates) up to the first feasible one
        -> (plan or None, its index or -1, {error: count} of the infeasible ones, the first of
        those or None). Stopped when ~/stop was called before a candidate."""
        rng = np.random.default_rng(int(self.p["seed"]))
        counts, first_err = {}, None
        for i, (T, w) in enumerate(zip(poses, widths)):
            if i >= int(self.p["max_candidates"]):
                break
            if self._stop.is_set():
                raise Stopped(f"planning ended after {i} candidates")
            p = self.planner.plan(T, w, q0, cloud, float(eff.table_height), rng=rng, lift_height=lift_height,
                                  limits=eff)
            if p.ok:
                return p, i, counts, first_err
            counts[p.error] = counts.get(p.error, 0) + 1
            first_err = first_err or p
        return None, -1, counts, first_err

    @staticmethod
    def _plan_key(T, width, eff, lift_height, cloud) -> tuple:
        """What a plan depends on besides the start state: grasp, width, limits, lift, scene."""
        scene = (0,) if cloud is None else (len(cloud), float(np.sum(cloud)))
        return (np.round(T, 9).tobytes(), round(float(width), 9), float(eff.table_height), float(lift_height), scene)

    # ------------------------------------------------------------------------------ motion
    def _action(self, client, goal, timeout: float, what: str):
        """rt.run_action that ~/stop can interrupt: the goal handle is kept while the goal runs, so
        on_stop can cancel it on the controller; then Stopped is raised here (after the
        controller answered the cancel, or 2 s). Returns (GoalStatus, Result)."""
        if self._stop.is_set():
            raise Stopped(f"before the {what} goal was sent")
        if not client.wait_for_server(timeout_sec=min(timeout, float(self.p["server_timeout"]))):
            raise rt.ServiceUnavailableError(f"{what} action server not available")
        t0 = time.monotonic()
        gfut = client.send_goal_async(goal)
        while not gfut.done():
            if time.monotonic() - t0 > timeout:
                raise rt.ServiceTimeoutError(f"{what} action server did not answer the goal within {timeout:.1f} s")
            time.sleep(0.005)
        handle = gfut.result()
        if not handle.accepted:
            raise rt.GoalRejectedError(f"{what} goal rejected by the controller")
        with self._active_lock:
            self._active[what] = handle
        try:
            rfut = handle.get_result_async()
            if self._stop.is_set():    # stop arrived between send and registration: cancel here
                handle.cancel_goal_async()
            while not rfut.done():
                if self._stop.is_set():
                    t1 = time.monotonic()
                    while not rfut.done() and time.monotonic() - t1 < 2.0:
                        time.sleep(0.005)
                    st = int(rfut.result().status) if rfut.done() else None
                    raise Stopped(f"{what} goal cancelled on the controller"
                                  + (f" (status {st})" if st is not None else " (no result within 2 s)"))
                if time.monotonic() - t0 > timeout:
                    handle.cancel_goal_async()
                    raise rt.ServiceTimeoutError(f"{what} did not finish within {timeout:.1f} s (cancel sent)")
                time.sleep(0.005)
        finally:
            with self._active_lock:
                self._active.pop(what, None)
        resp = rfut.result()
        if self._stop.is_set():
            raise Stopped(f"{what} goal ended while stopping")
        return int(resp.status), resp.result

    def _gripper(self, width: float, effort: float):
        goal = GripperCommand.Goal()
        goal.command.position = float(width) * float(self.p["gripper_position_per_width"])
        goal.command.max_effort = float(effort)
        return self._action(self.gripper, goal, float(self.p["gripper_timeout"]), "gripper")

    def _send(self, traj, what: str, limits=None):
        from disco_core.kinematics import assert_safe
        limits = self.limits if limits is None else limits
        assert_safe(traj.t, traj.q, traj.qd, traj.qdd, limits, self.kin.fk)   # last check before it leaves
        goal = FJT.Goal()
        goal.trajectory = trajectory_to_msg(traj, self.kin.joint_names)
        tol = float(self.p["goal_tolerance"])
        if tol > 0:   # a held object sags the arm a little under the controller's tight default
            goal.goal_tolerance = [JointTolerance(name=j, position=tol, velocity=0.0, acceleration=0.0) for j in self.kin.joint_names]
        gtt = float(self.p["goal_time_tolerance"])
        if gtt > 0:
            ns = int(gtt * 1e9)
            goal.goal_time_tolerance = Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        timeout = traj.duration + float(self.p["motion_timeout_margin"])
        status, result = self._action(self.arm, goal, timeout, f"arm ({what})")
        if status != GoalStatus.STATUS_SUCCEEDED or (result is not None and result.error_code != 0):
            err = "" if result is None else f" error_code {result.error_code} '{result.error_string}'"
            if result is not None and result.error_code == FJT.Result.INVALID_GOAL:
                raise ControllerRejected(f"{what} trajectory refused by the controller: status {status}{err}")
            raise RuntimeError(f"{what} trajectory not executed: status {status}{err}")

    def _open_safely(self) -> None:
        try:
            self._gripper(self.kin.desc.max_width, float(self.p["gripper_max_effort"]))
        except Exception as e:  # noqa: BLE001
            self.get_logger().error(f"could not open the gripper after a failure: {e!r}")

    def _run(self, plan, res, eff=None):
        st = float(self.p["server_timeout"])
        for client, name in ((self.arm, "arm"), (self.gripper, "gripper")):
            if not client.wait_for_server(timeout_sec=st):
                res.error_code = ErrorCode.SERVICE_UNAVAILABLE
                res.message = f"{name} action server not available after {st:.1f} s"
                return res
        q_now, _ = self.current_state()
        if q_now is not None and np.max(np.abs(q_now - plan.approach.q[0])) > 0.05:
            res.error_code = ErrorCode.EXECUTION_FAILED
            res.message = "the robot moved since planning (start state differs by > 0.05 rad); not executing"
            return res
        done = threading.Event()
        threading.Thread(target=self.watch_supervisor, args=(done,), daemon=True).start()
        try:
            return self._move(plan, res, eff)
        finally:
            done.set()

    def _move(self, plan, res, eff):
        """Open, approach, close, lift; the answer in `res` (Stopped raised through)."""
        effort = float(self.p["gripper_max_effort"])
        moved = False
        try:
            status, _ = self._gripper(plan.open_width, effort)
            if status != GoalStatus.STATUS_SUCCEEDED:
                raise RuntimeError(f"gripper open failed: status {status}")
            moved = True
            self._send(plan.approach, "approach", eff)
            status, gres = self._gripper(0.0, effort)
            if status not in (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_ABORTED):  # ABORTED when stalled on an object is normal for some drivers
                raise RuntimeError(f"gripper close failed: status {status}")
            closed_w = float(gres.position) / float(self.p["gripper_position_per_width"]) if gres is not None else 0.0
            self._send(plan.lift, "lift", eff)
            time.sleep(0.3)
            _, w = self.current_state()
            width_after = w if w is not None else closed_w
        except Stopped:
            raise                  # hold everything: no gripper opening after a stop
        except rt.RuntimeCallError as e:
            if moved:
                self._open_safely()
            res.error_code = ErrorCode.TIMEOUT if isinstance(e, rt.ServiceTimeoutError) else ErrorCode.EXECUTION_FAILED
            res.message = f"execution aborted: {e}"
            return res
        except Exception as e:  # noqa: BLE001 - includes SafetyViolation
            if moved:
                self._open_safely()
            from disco_core.kinematics import SafetyViolation
            res.error_code = (ErrorCode.TRAJECTORY_REJECTED if isinstance(e, (SafetyViolation, ControllerRejected))
                              else ErrorCode.EXECUTION_FAILED)
            res.message = f"execution aborted: {e}"
            return res
        res.gripper_width = float(width_after)
        empty = float(self.p["empty_width"])
        res.lifted = bool(closed_w > empty and width_after > empty)
        if res.lifted:
            res.error_code = ErrorCode.SUCCESS
            res.message = f"grasped and lifted (gripper width {width_after * 1000:.1f} mm; {plan.message})"
        else:
            self._open_safely()
            res.error_code = ErrorCode.GRASP_NOT_HELD
            res.message = (f"gripper closed to {closed_w * 1000:.1f} mm, {width_after * 1000:.1f} mm after the lift: "
                           "nothing held; gripper opened")
        return res


def main(args=None):
    rt.spin_node(ExecutorNode, args)


if __name__ == "__main__":
    main()
