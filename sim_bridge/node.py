"""`sim_bridge` node: the MuJoCo cell behind the same topics and actions as the real drivers.

Publishes (realsense2_camera / ros2_control / robot_state_publisher layout):
  /<cam>/color/image_raw (rgb8), /<cam>/color/camera_info,
  /<cam>/aligned_depth_to_color/image_raw (16UC1 mm), /<cam>/aligned_depth_to_color/camera_info
  /joint_states, /tf (Panda links), /tf_static (panda_link0 -> <cam>_color_optical_frame), /clock
Actions: FollowJointTrajectory (param `arm_action`, default
  /panda_arm_controller/follow_joint_trajectory), GripperCommand (param `gripper_action`, default
  /panda_gripper/gripper_action; command.position = per-finger opening in m = width / 2 like
  franka_gripper, command.max_effort = grasp force in N, <= 0 -> 70 N continuous).
Services: ~/reset_scene (disco_msgs/ResetScene), ~/ground_truth (GetGroundTruth),
  ~/set_rate (SetSimRate).
Controller-side limits: every FollowJointTrajectory goal, from anyone, is checked as it will be
interpolated before the arm moves: joint positions, velocities and accelerations exactly (the
Panda's URDF / datasheet limits x velocity_scale / acceleration_scale, SafetyLimits.for_panda),
the TCP against the workspace box and table_height + table_margin, and every link and the hand
(the executor's coal geometry, CollisionChecker.plane_clearance) swept by conservative advancement
against the table and the link box (sim_bridge.controller.check_path_limits). A goal that fails is
accepted and at once aborted with FollowJointTrajectory.Result.INVALID_GOAL and an error_string
naming the point or time, the joint or link and the value or distance, and logged; the
trajectory running meanwhile is not disturbed. A cancelled trajectory
brakes to rest (`stop_trajectory`, ~0.1 s from 0.3 vmax) and holds there; a cancelled gripper goal
holds the fingers' commanded opening.
Physics runs in its own thread (dt 2 ms); cameras render in another from state snapshots.
Parameters: see config/sim_bridge.yaml.

At rest (realtime only): when the physics inputs (actuator controls and force ranges) have not
changed and the state has come to rest (sim_bridge.controller.RestDetector: over the last second
of sim time no coordinate moved more than 5e-5 and nothing crept), further mj_step calls would
only reproduce that state, so the loop stops calling mj_step and advances data.time as mj_step
does, in the same 10 ms loops. /clock, /joint_states and /tf keep their rates and stamps (the same
sim time at the same wall time), so nodes on /clock notice nothing; the state they report is the
rest state. Stepping resumes in the very loop where an input changes (a trajectory or gripper
goal, a cancel, a new force). A new scene (start-up, ~/reset_scene) runs its physics as fast as
it goes, under the same controls, until it is at rest (at most RESET_REST_S = 3 s of sim time,
~0.1 s of CPU) before it goes live and the reset answers; the sim time it took is not published
(/clock goes on 1 ms after the old scene's last time, as before). With realtime off (as fast as
possible) the loop always steps: skipping would only make sim time race. The cameras reuse their
noise-free renders (and the depth noise's masks) while no step has changed the state, and draw
fresh depth noise for every frame.
"""
from __future__ import annotations

import threading
import time
from types import SimpleNamespace
from typing import NamedTuple

import mujoco
import numpy as np

import rclpy
from control_msgs.action import FollowJointTrajectory as FJT, GripperCommand
from disco_msgs.msg import GroundTruthObject
from disco_msgs.srv import GetGroundTruth, ResetScene, SetSimRate
from geometry_msgs.msg import TransformStamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectoryPoint

from disco_core.geometry import invert_transform
from disco_ros import convert
from disco_ros import runtime as rt

from .build import ARM_KP, ARM_KV, FINGER_SPEED, GRIP_FORCE, GRIP_FORCE_PEAK
from .controller import ArmClearance, RestDetector, Trajectory, check_path_limits, validate_trajectory
from .scene import SceneSpec, make_scene


SUBSTEPS = 5  # mj_step calls per loop: commands and /joint_states work at 10 ms of sim time
RESET_REST_S = 3.0  # s of physics at most, after the scene's settle_time, for a new scene to come to rest
KV_OVER_KP = np.divide(ARM_KV, ARM_KP)  # (7,) velocity feed-forward through the arm's position servos

TF_LINKS = ("panda_link1", "panda_link2", "panda_link3", "panda_link4", "panda_link5", "panda_link6",
            "panda_link7", "panda_link8", "panda_hand", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger")


STOP_ACC_FRACTION = 0.5  # a cancelled trajectory brakes at this fraction of the datasheet accelerations


def stop_trajectory(q, qd):
    """Controller-side stop: from the commanded state (q (7,), qd (7,)) to rest at constant
    deceleration (STOP_ACC_FRACTION of the Panda's datasheet limits, at least 50 ms), then hold.
    A cubic Hermite from (q, qd) to (q + qd tau / 2, 0). An abrupt hold (ctrl = current position)
    instead saturates the wrist servo and leaves MuJoCo reporting a phantom joint-7 velocity."""
    from disco_core.kinematics import PANDA_ACC_LIMITS

    q, qd = np.asarray(q, float), np.asarray(qd, float)
    tau = max(0.05, float(np.max(np.abs(qd) / (STOP_ACC_FRACTION * PANDA_ACC_LIMITS))))
    from .controller import PANDA_LOWER, PANDA_UPPER

    q_end = np.clip(q + qd * tau / 2, PANDA_LOWER, PANDA_UPPER)
    return Trajectory(np.array([0.0, tau]), np.stack([q, q_end]), np.stack([qd, np.zeros_like(qd)]))


class Tick(NamedTuple):
    """What one physics loop (SimBridge.tick) produced: the sim time reached, its stamp, whether
    mj_step ran, the messages due (None when not), new MuJoCo warnings and the pacing."""
    t: float
    stamp_ns: int
    stepped: bool
    joint_states: JointState | None
    tf: TFMessage | None
    clock: Clock | None
    warnings: list
    realtime: bool
    rate: float
    wall0: float
    sim0: float


def _dur(d) -> float:
    return float(d.sec) + 1e-9 * float(d.nanosec)


class SimBridge(Node):
    def __init__(self):
        super().__init__("sim_bridge")
        # one reentrant group: callbacks may block on nested calls, and the
        # MultiThreadedExecutor of rt.spin runs the responses meanwhile
        self.group = ReentrantCallbackGroup()
        # read once at start: read-only for `ros2 param set`
        P = lambda name, value: rt.declare_read_only(self, name, value)  # noqa: E731
        P("seed", 0)
        P("scene_spec", "")
        P("cameras", ["front", "left", "top"])
        P("camera_rate", 2.0)          # Hz of sim time; 0 = no images
        P("depth_noise", True)
        P("joint_state_rate", 50.0)
        P("clock_rate", 10.0)          # Hz of sim time for /clock (<= joint_state_rate; see config/sim_bridge.yaml)
        P("tf_rate", 10.0)             # Hz of sim time for the Panda links' /tf (<= joint_state_rate)
        P("realtime", True)
        P("rate", 1.0)
        P("action_result_timeout", 30.0)   # s a finished arm/gripper goal is kept (see config/sim_bridge.yaml)
        P("arm_action", "/panda_arm_controller/follow_joint_trajectory")
        P("gripper_action", "/panda_gripper/gripper_action")
        P("goal_tolerance", 0.0005)    # rad, default per-joint goal tolerance
        P("goal_time_tolerance", 1.0)  # s of sim time allowed after the end to settle
        P("workspace_min", [-0.3, -0.85, -0.05])   # m, TCP box in panda_link0
        P("workspace_max", [1.0, 0.85, 1.2])
        P("table_height", 0.0)         # m, table top z; the TCP stays >= table_height + table_margin
        P("table_margin", 0.0)
        P("check_step", 0.01)          # s of trajectory time between interpolated TCP checks
        P("velocity_scale", 1.0)       # of the URDF joint velocity limits the controller allows
        P("acceleration_scale", 1.0)   # of the datasheet joint acceleration limits the controller allows
        P("arm_clearance", 0.0)        # m every link and the hand keep from the table and the link box
        P("link_box_min", [-0.5, -0.95, -0.05])   # m, box every link and the hand stay inside
        P("link_box_max", [1.05, 0.95, 1.3])
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        self.realtime, self.rate = bool(g("realtime")), float(g("rate"))
        self.cam_names = list(g("cameras"))
        self.camera_rate, self.depth_noise = float(g("camera_rate")), bool(g("depth_noise"))
        self.js_period = 1.0 / max(1e-3, float(g("joint_state_rate")))
        self.clock_period = max(self.js_period, 1.0 / max(1e-3, float(g("clock_rate"))))
        self.tf_period = max(self.js_period, 1.0 / max(1e-3, float(g("tf_rate"))))
        self.js_period_ns, self.clock_period_ns, self.tf_period_ns = (
            int(round(x * 1e9)) for x in (self.js_period, self.clock_period, self.tf_period))
        self.goal_tol, self.goal_time_tol = float(g("goal_tolerance")), float(g("goal_time_tolerance"))
        self._init_limits(g)
        self._fk_lock = threading.Lock()     # pinocchio Data is not shared between threads
        self.lock = threading.RLock()
        self.data, self.clock_offset_ns = None, 0  # set by _build
        self.generation = 0
        self.state_version = 0     # bumped by every loop that steps the physics (camera renders key on it)
        self.rest = RestDetector()
        self._pub = SimpleNamespace(gen=-1, pace=-1, next_js=0, next_clock=0, next_tf=0, seen=None,
                                    wall0=0.0, sim0=0.0)   # the physics loop's own bookkeeping (ns)
        self.pace_gen = 0          # bumped by ~/set_rate: the real-time pacing restarts from now
        self._build(int(g("seed")), SceneSpec.from_json(str(g("scene_spec"))))
        self.traj_t0, self.traj_id = 0.0, 0

        sensor = qos_profile_sensor_data
        self.pub_js = self.create_publisher(JointState, "/joint_states", 10)
        self.pub_tf = self.create_publisher(TFMessage, "/tf", 10)
        static_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_tf_static = self.create_publisher(TFMessage, "/tf_static", static_qos)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        # latched: a capture node that starts later still learns when the current scene began
        self.pub_scene_reset = self.create_publisher(
            Header, "~/scene_reset", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.cam_pubs = {}
        for c in self.cam_names:
            if c not in self.scene.cameras:
                raise ValueError(f"cameras: unknown camera {c!r}; expected from {tuple(self.scene.cameras)}")
            self.cam_pubs[c] = dict(
                rgb=self.create_publisher(Image, f"/{c}/color/image_raw", sensor),
                info=self.create_publisher(CameraInfo, f"/{c}/color/camera_info", sensor),
                depth=self.create_publisher(Image, f"/{c}/aligned_depth_to_color/image_raw", sensor),
                dinfo=self.create_publisher(CameraInfo, f"/{c}/aligned_depth_to_color/camera_info", sensor))
        self.create_service(ResetScene, "~/reset_scene", self.on_reset, callback_group=self.group)
        self.create_service(GetGroundTruth, "~/ground_truth", self.on_ground_truth, callback_group=self.group)
        self.create_service(SetSimRate, "~/set_rate", self.on_set_rate, callback_group=self.group)
        keep = float(g("action_result_timeout"))
        self.arm_server = ActionServer(self, FJT, str(g("arm_action")), self.execute_trajectory,
                                       goal_callback=self.on_trajectory_goal,
                                       cancel_callback=lambda gh: CancelResponse.ACCEPT,
                                       callback_group=self.group, result_timeout=keep)
        self.grip_server = ActionServer(self, GripperCommand, str(g("gripper_action")), self.execute_gripper,
                                        goal_callback=self.on_gripper_goal,
                                        cancel_callback=lambda gh: CancelResponse.ACCEPT,
                                        callback_group=self.group, result_timeout=keep)
        self._publish_static()
        self.running = True
        self.physics = threading.Thread(target=self._physics_loop, name="sim_physics", daemon=True)
        self.physics.start()
        self.cam_thread = None
        if self.camera_rate > 0 and self.cam_names:
            self.cam_thread = threading.Thread(target=self._camera_loop, name="sim_cameras", daemon=True)
            self.cam_thread.start()
        self.get_logger().info(f"ready: {len(self.scene.objects)} objects {[o.family for o in self.scene.objects]}, "
                               f"cameras {self.cam_names} at {self.camera_rate} Hz, realtime={self.realtime}")

    def _init_limits(self, g) -> None:
        """The controller's limits (read-only parameters) and the whole-arm geometry."""
        from disco_core.kinematics import CollisionChecker, PandaKinematics, SafetyLimits
        from disco_core.kinematics.collision import workspace_planes
        self.kin = PandaKinematics()       # the same URDF MuJoCo loads, with the executor's coal geometry
        box = [float(x) for x in g("workspace_min")], [float(x) for x in g("workspace_max")]
        try:
            self.limits = SafetyLimits.for_panda(self.kin, *box, table_height=float(g("table_height")),
                                                 table_margin=float(g("table_margin")),
                                                 vel_scale=float(g("velocity_scale")),
                                                 acc_scale=float(g("acceleration_scale")))
        except ValueError as e:     # name the parameters, not the function's arguments
            raise ValueError(f"parameters velocity_scale / acceleration_scale: {e}") from e
        self.check_step = float(g("check_step"))
        self.collision = CollisionChecker(self.kin, margin=0.0)
        self.planes = workspace_planes(self.collision, float(g("table_height")), [float(x) for x in g("link_box_min")],
                                       [float(x) for x in g("link_box_max")], box_name="the link box")
        self.reach = self.collision.joint_reach()
        self.arm_clearance = float(g("arm_clearance"))

    def _arm_check(self, finger_width: float) -> ArmClearance:
        """The whole-arm sweep for a goal, the fingers at their opening now. A gripper goal that
        runs meanwhile is not part of the check; FINGER_SPEED in the speed bound is a margin for
        fingers still settling, not a proof for them."""
        return ArmClearance(lambda q: self.collision.plane_clearance(q, finger_width, self.planes), self.reach,
                            min_clearance=self.arm_clearance, extra_speed=FINGER_SPEED)

    # ------------------------------------------------------------------ scene
    def _build(self, seed: int, spec: SceneSpec) -> None:
        scene = make_scene(seed, spec)
        # Settled until at rest (at most RESET_REST_S more of physics, as fast as it runs, under the
        # loop's own controls) before it goes live: the new scene starts with no physics to step and
        # one render per camera, instead of a second of both at full cost after every reset.
        grip, rest = scene.gripper_width(), RestDetector()
        for _ in range(int(round(RESET_REST_S / (SUBSTEPS * scene.model.opt.timestep)))):
            rest.advance(scene.model, scene.data, self._controls(scene, None, 0.0, grip), SUBSTEPS)
            if rest.resting:
                break
        with self.lock:
            # /clock never runs backwards across a reset (the new MjData starts near t = 0): nodes
            # with use_sim_time would otherwise keep the old scene's later-stamped frames as newest.
            old_ns = self.sim_ns() if self.data is not None else 0
            self.clock_offset_ns = old_ns + 1_000_000 - int(round(scene.data.time * 1e9))
            self.scene = scene
            self.model, self.data = scene.model, scene.data
            self.snapshot = mujoco.MjData(scene.model)
            self.traj = None
            self.grip_target = grip
            self.generation += 1
            self.rest = rest
            m, desc = scene.model, scene.desc
            self._js_names = list(desc.arm_joints) + list(desc.finger_joints)
            self._js_qadr = np.concatenate([scene.arm_qadr, scene.finger_qadr])
            self._js_dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in self._js_names])
            self._tf_bodies = [(m.body(link).id, int(m.body_parentid[m.body(link).id])) for link in TF_LINKS]
            self._tf_cache = (None, None)   # (state key, [(parent, child, Transform)])

    def sim_ns(self) -> int:
        """Published simulation time (ns): MuJoCo's time plus the offset that keeps it monotonic."""
        return self.clock_offset_ns + int(round(self.data.time * 1e9))

    # ------------------------------------------------------------------ physics thread
    def _physics_loop(self) -> None:
        while self.running and rclpy.ok():
            k = self.tick()
            if k.warnings:
                self.get_logger().warning(f"MuJoCo warnings at t={k.t:.3f} s: {k.warnings}")
            if k.joint_states is not None:
                self.pub_js.publish(k.joint_states)
            if k.tf is not None:
                self.pub_tf.publish(k.tf)
            if k.clock is not None:
                self.pub_clock.publish(k.clock)
            if k.realtime:
                ahead = (k.t - k.sim0) / max(k.rate, 1e-6) - (time.monotonic() - k.wall0)
                if ahead > 0:
                    time.sleep(ahead)
            else:
                time.sleep(0)  # let other threads in

    def tick(self) -> "Tick":
        """One loop of the physics thread, under the lock: controls, SUBSTEPS mj_steps (or, at
        rest, the time they would take), and the messages due at the new time."""
        p = self._pub
        with self.lock:
            m, d = self.model, self.data
            if p.gen != self.generation or p.pace != self.pace_gen:
                if p.gen != self.generation:   # a new scene: everything is due at its first loop
                    p.next_js = p.next_clock = p.next_tf = self.sim_ns()
                    p.seen = np.zeros_like(d.warning.number)
                p.gen, p.pace = self.generation, self.pace_gen
                p.wall0, p.sim0 = time.monotonic(), d.time
            inputs = self._controls(self.scene, self.traj, self.traj_t0, self.grip_target)
            stepped = self.rest.advance(m, d, inputs, SUBSTEPS, allow_rest=self.realtime)
            if stepped:
                self.state_version += 1
            t = d.time
            ns = self.sim_ns()        # whole ns: the rates below keep their periods exactly
            js = tf = clock = None
            new = []
            if ns >= p.next_js:
                p.next_js = ns + self.js_period_ns
                js = self._joint_state_msg(ns)
                counts = d.warning.number.copy()
                new = [mujoco.mjtWarning(i).name for i in np.flatnonzero(counts > p.seen)]
                p.seen = counts
                if ns >= p.next_tf:
                    p.next_tf = ns + self.tf_period_ns
                    tf = self._tf_msg(ns)
                if ns >= p.next_clock:
                    p.next_clock = ns + self.clock_period_ns
                    clock = Clock(clock=convert.stamp_from_ns(ns))
            return Tick(t, ns, stepped, js, tf, clock, new, self.realtime, self.rate, p.wall0, p.sim0)

    @staticmethod
    def _controls(scene, traj, traj_t0: float, grip_target: float) -> np.ndarray:
        """Write one loop's controls into scene.data.ctrl (the trajectory's setpoint with velocity
        feed-forward, the gripper's rate-limited opening); returns the physics inputs (ctrl and
        force ranges) for RestDetector."""
        m, d = scene.model, scene.data
        if traj is not None:
            q, qd = traj.sample(d.time - traj_t0)
            d.ctrl[scene.arm_act] = q + KV_OVER_KP * qd
        # the Franka Hand's fingers move at most 0.05 m/s each (0.1 m/s in width)
        c = d.ctrl[scene.grip_act]
        step = 2 * FINGER_SPEED * SUBSTEPS * m.opt.timestep
        d.ctrl[scene.grip_act] = c + np.clip(grip_target - c, -step, step)
        return np.concatenate([d.ctrl, m.actuator_forcerange.ravel()])

    def _joint_state_msg(self, stamp_ns: int) -> JointState:
        """/joint_states of the current state (under self.lock)."""
        s, d = self.scene, self.data
        eff = np.empty(len(self._js_names))
        eff[:7] = d.actuator_force[s.arm_act]
        eff[7:] = 0.5 * d.actuator_force[s.grip_act]
        return JointState(header=convert.make_header("", stamp_ns), name=self._js_names,
                          position=d.qpos[self._js_qadr], velocity=d.qvel[self._js_dadr], effort=eff)

    def _tf_msg(self, stamp_ns: int) -> TFMessage:
        """/tf of the Panda links (under self.lock); the transforms are computed again only when
        the physics stepped since the last message."""
        key = (self.generation, self.state_version)
        if self._tf_cache[0] != key:
            s, m = self.scene, self.model
            rel = []
            for b, p in self._tf_bodies:
                T = invert_transform(s.body_id_pose(p)) @ s.body_id_pose(b)
                rel.append((m.body(p).name, m.body(b).name, convert.matrix_to_transform(T)))
            self._tf_cache = (key, rel)
        return TFMessage(transforms=[TransformStamped(header=convert.make_header(parent, stamp_ns), child_frame_id=child,
                                                      transform=tr) for parent, child, tr in self._tf_cache[1]])

    def _publish_static(self) -> None:
        tfs = []
        for c in self.cam_names:
            T = self.scene.camera_pose(c)
            tfs.append(TransformStamped(header=convert.make_header("panda_link0", 0),
                                        child_frame_id=self.scene.cameras[c].frame_id,
                                        transform=convert.matrix_to_transform(T)))
        self.pub_tf_static.publish(TFMessage(transforms=tfs))

    # ------------------------------------------------------------------ camera thread
    def _camera_loop(self) -> None:
        next_t, gen, scene, rendered = 0.0, -1, None, None
        renders = {c: {} for c in self.cam_names}   # per camera: noise-free renders of state `rendered`
        while self.running and rclpy.ok():
            with self.lock:
                t = self.data.time
                if gen != self.generation:
                    if scene is not None:
                        scene.close()
                        rt.release_freed_memory()   # the old scene's model, data and renderers
                    gen, scene, next_t = self.generation, self.scene, t
                due = t >= next_t
                if due:
                    state = (self.generation, self.state_version)
                    if state != rendered:        # the physics stepped since: render this state afresh
                        snap = self.snapshot
                        mujoco.mj_copyData(snap, self.model, self.data)
                        for r in renders.values():
                            r.clear()
                        rendered = state
                    stamp = self.sim_ns()
                    next_t = t + 1.0 / self.camera_rate
            if not due:
                time.sleep(0.005)
                continue
            for c in self.cam_names:
                f = scene.render_rgbd(c, noise=self.depth_noise, data=snap, renders=renders[c])
                cfg = scene.cameras[c]
                pubs = self.cam_pubs[c]
                info = convert.camera_info_to_msg(f.K, cfg.width, cfg.height, f.frame_id, stamp)
                pubs["rgb"].publish(convert.image_to_msg(f.rgb, "rgb8", f.frame_id, stamp))
                pubs["info"].publish(info)
                pubs["depth"].publish(convert.image_to_msg(f.depth_mm, "16UC1", f.frame_id, stamp))
                pubs["dinfo"].publish(info)
        if scene is not None:
            scene.close()

    # ------------------------------------------------------------------ arm action
    def _validate(self, goal):
        tr = goal.trajectory
        times = [_dur(p.time_from_start) for p in tr.points]
        pos = [np.asarray(p.positions, float) for p in tr.points]
        vel = [np.asarray(p.velocities, float) for p in tr.points]
        with self.lock:
            q_now = self.scene.arm_q()
            width = float(self.scene.gripper_width())
        joints = list(self.scene.desc.arm_joints)
        traj, err = validate_trajectory(list(tr.joint_names), times, pos, vel, q_now, joints,
                                        lower=self.limits.lower, upper=self.limits.upper, vmax=self.limits.vmax)
        if traj is None:
            return None, err
        with self._fk_lock:
            err = check_path_limits(traj, self.kin.fk, self.limits, joints, self.check_step,
                                    goal_offset=1 if times and times[0] > 0 else 0, arm=self._arm_check(width))
        return (None, err) if err else (traj, "")

    def on_trajectory_goal(self, goal):
        # Every goal is accepted and checked in execute_trajectory, so that a refused one gets
        # INVALID_GOAL and an error_string naming the violation (a rejection carries no reason).
        return GoalResponse.ACCEPT

    def execute_trajectory(self, gh):
        try:
            return self._execute_trajectory(gh)
        finally:   # a goal's points and interpolation arrays were freed in this executor thread's arena
            rt.release_freed_memory()

    def _execute_trajectory(self, gh):
        res = FJT.Result()
        traj, err = self._validate(gh.request)  # against the state at start
        if traj is None:
            self.get_logger().warning(f"FollowJointTrajectory goal refused (INVALID_GOAL): {err}")
            res.error_code, res.error_string = FJT.Result.INVALID_GOAL, err
            gh.abort()
            return res
        tol = np.full(7, self.goal_tol)
        for gt in gh.request.goal_tolerance:
            if gt.name in self.scene.desc.arm_joints and gt.position > 0:
                tol[self.scene.desc.arm_joints.index(gt.name)] = gt.position
        gtt = _dur(gh.request.goal_time_tolerance) or self.goal_time_tol
        with self.lock:
            self.traj_id += 1
            my_id = self.traj_id
            self.traj, self.traj_t0 = traj, self.data.time
            t0 = self.traj_t0
        names = list(self.scene.desc.arm_joints)
        last_fb = 0.0
        while True:
            time.sleep(0.01)
            with self.lock:
                superseded = self.traj_id != my_id
                t = self.data.time - t0
                q = self.scene.arm_q()
                q_des, _ = traj.sample(t)
            if superseded:
                res.error_code, res.error_string = FJT.Result.INVALID_GOAL, "preempted by a newer goal"
                gh.abort()
                return res
            if gh.is_cancel_requested:
                with self.lock:
                    if self.traj_id == my_id:    # still ours: brake to rest and hold
                        self.traj = stop_trajectory(*traj.sample(self.data.time - t0))
                        self.traj_t0 = self.data.time
                gh.canceled()
                res.error_string = "canceled: braking to rest, holding position"
                return res
            if time.monotonic() - last_fb > 0.1:
                last_fb = time.monotonic()
                gh.publish_feedback(FJT.Feedback(joint_names=names, desired=JointTrajectoryPoint(positions=q_des),
                                                 actual=JointTrajectoryPoint(positions=q),
                                                 error=JointTrajectoryPoint(positions=q_des - q)))
            if t >= traj.duration:
                err = np.abs(q - traj.q[-1])
                if np.all(err <= tol):
                    res.error_code = FJT.Result.SUCCESSFUL
                    gh.succeed()
                    return res
                if t > traj.duration + gtt:
                    j = int(np.argmax(err / tol))
                    res.error_code = FJT.Result.GOAL_TOLERANCE_VIOLATED
                    res.error_string = f"{names[j]} off by {err[j]:.4f} rad after goal_time_tolerance {gtt} s"
                    gh.abort()
                    return res

    # ------------------------------------------------------------------ gripper action
    def on_gripper_goal(self, goal):
        p, f = float(goal.command.position), float(goal.command.max_effort)
        p_max = self.scene.desc.max_width / 2
        if not (np.isfinite(p) and 0.0 <= p <= p_max + 1e-6) or not np.isfinite(f) or f > GRIP_FORCE_PEAK:
            self.get_logger().warning(f"GripperCommand rejected: command.position {p} must be in [0, {p_max:g}] m "
                                      f"(per finger), command.max_effort {f} <= {GRIP_FORCE_PEAK:g} N")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def execute_gripper(self, gh):
        p, f = float(gh.request.command.position), float(gh.request.command.max_effort)
        force = GRIP_FORCE if f <= 0 else f
        with self.lock:
            self.model.actuator_forcerange[self.scene.grip_act] = (-force, force)
            self.grip_target = 2 * p
            t0 = self.data.time
        still, last_w = 0, None
        res = GripperCommand.Result()
        while True:
            time.sleep(0.01)
            with self.lock:
                w = self.scene.gripper_width()
                t = self.data.time - t0
                eff = abs(float(self.data.actuator_force[self.scene.grip_act]))
            if gh.is_cancel_requested:
                with self.lock:    # hold the fingers' commanded opening (keeps squeezing a held object)
                    self.grip_target = float(self.data.ctrl[self.scene.grip_act])
                gh.canceled()
                return res
            still = still + 1 if last_w is not None and abs(w - last_w) < 1e-5 else 0
            last_w = w
            if (t > 0.1 and still >= 5) or t > 3.0:
                break
            gh.publish_feedback(GripperCommand.Feedback(position=w / 2, effort=eff))
        res.position, res.effort = w / 2, eff
        res.reached_goal = abs(w - 2 * p) < 0.002
        res.stalled = not res.reached_goal
        gh.succeed()
        return res

    # ------------------------------------------------------------------ services
    def on_reset(self, req, res):
        try:
            spec = SceneSpec.from_json(req.scene_spec)
            self._build(int(req.seed), spec)
        except (ValueError, TypeError, RuntimeError) as e:
            res.success, res.message = False, str(e)
            return res
        res.success = True
        res.object_ids = np.array([o.id for o in self.scene.objects], np.uint32)
        res.message = ", ".join(f"{o.id}: {o.color} {o.family}" for o in self.scene.objects)
        self._publish_static()
        with self.lock:   # the new scene's first time: capture drops every frame stamped before it
            first_ns = self.sim_ns()
        self.pub_scene_reset.publish(convert.make_header("panda_link0", first_ns))
        return res

    def on_ground_truth(self, req, res):
        with self.lock:
            gts = self.scene.ground_truth()
            res.table_height = float(self.scene.table_height)
        res.objects = [GroundTruthObject(id=g.id, family=g.family, color=g.color, pose=convert.matrix_to_pose(g.T_base_obj),
                                         mass=float(g.mass), part_names=list(g.part_names),
                                         part_centroids=[convert.array_to_point(g.part_centroids[p])
                                                         for p in g.part_names])
                       for g in gts]
        return res

    def on_set_rate(self, req, res):
        rate = float(req.rate)
        if req.realtime and not (np.isfinite(rate) and rate > 0):
            res.success, res.message = False, f"rate: must be > 0 when realtime, got {req.rate}"
            return res
        with self.lock:
            self.realtime = bool(req.realtime)
            self.rate = rate if req.realtime else self.rate
            self.pace_gen += 1
        res.success = True
        res.message = f"realtime x{self.rate}" if self.realtime else "as fast as possible"
        return res

    def destroy_node(self):
        self.running = False
        for th in (self.physics, self.cam_thread):
            if th is not None:
                th.join(timeout=2.0)
        super().destroy_node()


def main(args=None):
    rt.spin_node(SimBridge, args)


if __name__ == "__main__":
    main()
