"""sim_bridge node over the runtime: another process drives the arm and gripper and reads state.

The node runs as a separate process on a real Zenoh router (test/conftest.py fixtures).
"""
import sys
import threading
import time

import numpy as np
import pytest
import rclpy.action
import rclpy.node
import rclpy.qos
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration as Dur
from control_msgs.action import FollowJointTrajectory as FJT, GripperCommand as GC
from control_msgs.msg import JointTolerance as JT
from disco_msgs.srv import GetGroundTruth as GT, ResetScene as Reset, SetSimRate as Rate
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo as Info, Image, JointState as JS
from tf2_msgs.msg import TFMessage as TF
from trajectory_msgs.msg import JointTrajectoryPoint as P

from conftest import NodeProcess


@pytest.fixture(scope="module")
def cell(ros_domain):
    node = NodeProcess([sys.executable, "-m", "sim_bridge.node"],
                       ["-p", "seed:=4", "-p", "camera_rate:=1.0", "-p", "cameras:=[top]",
                        "-p", "depth_noise:=false", "-p", "realtime:=false", "-p", "action_result_timeout:=2.0"],
                       env={"MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}, name="sim_bridge")
    from disco_ros import runtime as rt

    rt.init(args=[])
    client = rclpy.node.Node("sim_node_test")
    threading.Thread(target=rt.spin, args=(client,), daemon=True).start()
    try:
        assert node.wait_for_output("ready", timeout=60), node.output()
        yield rt, client, node
    finally:
        client.destroy_node()
        rt.shutdown()
        rc = node.stop()
    assert rc == 0, f"sim_bridge exited {rc} on SIGINT:\n{node.output()[-3000:]}"


class Latest:
    def __init__(self):
        self.msg, self.ev = None, threading.Event()

    def __call__(self, msg):
        self.msg = msg
        self.ev.set()


def _joint_states(node, timeout: float = 60.0):
    """A Latest() fed by /joint_states, and the arm's 7 joint positions from its first message."""
    js = Latest()
    node.create_subscription(JS, "/joint_states", js, 10)
    assert js.ev.wait(timeout), "no /joint_states"
    return js, np.asarray(js.msg.position, float)[:7]


def _fk(q):
    import pinocchio as pin

    from disco_core.robot_description import panda_description

    d = panda_description()
    m = pin.buildModelFromUrdf(d.urdf)
    data = m.createData()
    pin.framesForwardKinematics(m, data, np.concatenate([q, [0.04, 0.04]]))
    return data.oMf[m.getFrameId(d.tcp_frame)].translation.copy()


def test_arm_tracks_a_trajectory_goal_from_another_process_to_1mm(cell):
    rt, node, proc = cell
    js, q0 = _joint_states(node)
    target = q0 + np.array([0.4, 0.3, -0.3, 0.35, 0.3, -0.3, 0.5])
    mid = 0.5 * (q0 + target)
    names = [f"panda_joint{i}" for i in range(1, 8)]
    goal = FJT.Goal()
    goal.trajectory.joint_names = names
    goal.trajectory.points = [P(positions=mid, time_from_start=Dur(sec=1, nanosec=0)),
                              P(positions=target, time_from_start=Dur(sec=2, nanosec=0))]
    goal.goal_tolerance = [JT(name=n, position=2e-4) for n in names]   # rad
    client = rclpy.action.ActionClient(node, FJT, "/panda_arm_controller/follow_joint_trajectory")
    status, result = rt.run_action(client, goal, timeout_sec=120)
    assert status == GoalStatus.STATUS_SUCCEEDED and result.error_code == 0, result.error_string
    js.ev.clear()
    assert js.ev.wait(10)
    q = np.asarray(js.msg.position, float)[:7]
    err = np.linalg.norm(_fk(q) - _fk(target))
    assert err < 1e-3, f"TCP {1e3 * err:.2f} mm from the goal"

    # a goal outside the joint limits, and one too fast, are refused like a real controller would:
    # INVALID_GOAL with an error_string naming the point and joint
    bad = FJT.Goal()
    bad.trajectory.joint_names = names
    far = target.copy()
    far[3] = 0.5   # joint 4 upper limit is -0.0698
    bad.trajectory.points = [P(positions=far, time_from_start=Dur(sec=2, nanosec=0))]
    status, result = rt.run_action(client, bad, timeout_sec=30)
    assert status == GoalStatus.STATUS_ABORTED and result.error_code == FJT.Result.INVALID_GOAL
    assert "points[0]" in result.error_string and "panda_joint4" in result.error_string, result.error_string
    fast = FJT.Goal()
    fast.trajectory.joint_names = names
    fast.trajectory.points = [P(positions=q0, time_from_start=Dur(sec=0, nanosec=100_000_000))]
    status, result = rt.run_action(client, fast, timeout_sec=30)
    assert status == GoalStatus.STATUS_ABORTED and result.error_code == FJT.Result.INVALID_GOAL
    assert "rad/s" in result.error_string, result.error_string


def test_a_goal_below_the_table_is_refused_by_the_controller(cell):
    """The controller's own limits (sim_bridge parameters: table 0.0 + margin 0.0, TCP box),
    behind the executor's: a goal sent straight to the controller that takes the TCP 3 cm into
    the table is refused with INVALID_GOAL naming the point and the TCP height; the arm stays."""
    from disco_core.kinematics import PandaKinematics

    rt, node, proc = cell
    js, q0 = _joint_states(node)
    kin = PandaKinematics(with_geometry=False)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])            # top-down
    pts = []
    for z in (0.20, -0.03):
        T[:3, 3] = [0.5, 0.0, z]
        r = kin.ik(T, pts[-1] if pts else q0, rng=np.random.default_rng(0))
        assert r.success
        pts.append(r.q)
    goal = FJT.Goal()
    goal.trajectory.joint_names = list(kin.joint_names)
    goal.trajectory.points = [P(positions=pts[0], time_from_start=Dur(sec=6, nanosec=0)),
                              P(positions=pts[1], time_from_start=Dur(sec=9, nanosec=0))]
    client = rclpy.action.ActionClient(node, FJT, "/panda_arm_controller/follow_joint_trajectory")
    status, result = rt.run_action(client, goal, timeout_sec=60)
    assert status == GoalStatus.STATUS_ABORTED and result.error_code == FJT.Result.INVALID_GOAL
    msg = result.error_string
    # the fingers reach the table a moment before the TCP does: the whole-arm check names them
    assert "trajectory.points[" in msg and ("reaches the table" in msg or "TCP z" in msg), msg
    js.ev.clear()
    assert js.ev.wait(10)
    assert np.max(np.abs(np.asarray(js.msg.position, float)[:7] - q0)) < 1e-3     # nothing moved
    assert "INVALID_GOAL" in proc.output()


class Recorder:
    """Every /joint_states message: (sim stamp s, arm positions (7,))."""

    def __init__(self):
        self.lock, self.rows = threading.Lock(), []

    def __call__(self, msg):
        with self.lock:
            self.rows.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                              np.asarray(msg.position, float)[:7].copy()))

    def wait_span(self, since: float, span: float, timeout: float = 60.0) -> list:
        """The rows stamped from `since` on, once they cover `span` s of sim time."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                rows = [r for r in self.rows if r[0] >= since]
            if rows and rows[-1][0] - rows[0][0] >= span:
                return rows
            time.sleep(0.02)
        raise AssertionError(f"/joint_states covered less than {span} s of sim time after {since}")


def test_a_goal_with_the_wrist_in_the_table_is_refused_and_the_arm_stays(cell):
    """Issue #25's attack through the action server: the TCP 10 cm above the table (pointing up),
    the wrist 11 cm below it, positions-only from the current state. The TCP-only check let it
    run until the arm jammed; the whole-arm check refuses it before any motion (INVALID_GOAL
    naming the link, the time and the depth, logged) and /joint_states stay still."""
    from disco_core.kinematics import PandaKinematics

    rt, node, proc = cell
    rec = Recorder()
    node.create_subscription(JS, "/joint_states", rec, 50)
    rows = rec.wait_span(0.0, 0.0)
    t_start, q0 = rows[-1]
    kin = PandaKinematics(with_geometry=False)
    T = np.eye(4)
    T[:3, 3] = [0.45, 0.0, 0.10]                       # rotation identity: the approach axis up
    r = kin.ik(T, q0, rng=np.random.default_rng(0), restarts=40)
    assert r.success and kin.fk(r.q, "panda_link7")[2, 3] < -0.10
    goal = FJT.Goal()
    goal.trajectory.joint_names = list(kin.joint_names)
    goal.trajectory.points = [P(positions=r.q, time_from_start=Dur(sec=8, nanosec=0))]
    client = rclpy.action.ActionClient(node, FJT, "/panda_arm_controller/follow_joint_trajectory")
    status, result = rt.run_action(client, goal, timeout_sec=60)
    msg = result.error_string
    assert status == GoalStatus.STATUS_ABORTED and result.error_code == FJT.Result.INVALID_GOAL, msg
    assert "reaches the table" in msg and "whole-arm check" in msg and "deepest" in msg, msg
    assert msg.startswith("t = ") and any(f"panda_{x}" in msg for x in ("link5", "link6", "link7", "hand")), msg
    with rec.lock:
        t_result = rec.rows[-1][0]
    rows = rec.wait_span(t_start, (t_result - t_start) + 1.0)     # until 1 s of sim time after the answer
    moved = max(np.max(np.abs(q - q0)) for _, q in rows)
    assert moved < 1e-3, f"the arm moved {moved:.4f} rad"
    assert proc.wait_for_output("whole-arm check", timeout=10), proc.output()[-2000:]


def test_a_finished_goal_is_forgotten_after_action_result_timeout(cell):
    """The action servers keep a finished goal (request and result) only action_result_timeout
    (here 2 s): with rclpy's default, 900 s, every trajectory of the last 15 minutes stayed in
    the simulator's memory (+36 MB over a 200-goal soak)."""
    rt, node, proc = cell
    client = rclpy.action.ActionClient(node, GC, "/panda_gripper/gripper_action")
    assert client.wait_for_server(timeout_sec=60)
    g = GC.Goal()
    g.command.position, g.command.max_effort = 0.02, 30.0
    fut = client.send_goal_async(g)
    t0 = time.monotonic()
    while not fut.done() and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    handle = fut.result()
    assert handle.accepted

    def result_status():
        f = handle.get_result_async()
        t = time.monotonic()
        while not f.done() and time.monotonic() - t < 60:
            time.sleep(0.05)
        return f.result().status

    assert result_status() == GoalStatus.STATUS_SUCCEEDED      # finished, and still kept
    time.sleep(5.0)                                            # past the 2 s (+ the expiry timer)
    assert result_status() == GoalStatus.STATUS_UNKNOWN        # forgotten: nothing left to grow


def test_gripper_services_and_camera_topics(cell):
    rt, node, proc = cell
    g = GC.Goal()
    g.command.position, g.command.max_effort = 0.01, 30.0
    status, res = rt.run_action(rclpy.action.ActionClient(node, GC, "/panda_gripper/gripper_action"), g, timeout_sec=60)
    assert status == GoalStatus.STATUS_SUCCEEDED and res.reached_goal and abs(res.position - 0.01) < 2e-3

    reset = node.create_client(Reset, "/sim_bridge/reset_scene")
    r = rt.call_service(reset, Reset.Request(seed=3, scene_spec='{"families": ["mug", "bottle"], "num_objects": 2}'),
                        timeout_sec=60)
    assert r.success and list(np.asarray(r.object_ids)) == [1, 2], r.message
    bad = rt.call_service(reset, Reset.Request(seed=3, scene_spec='{"num_objects": 9}'), timeout_sec=30)
    assert not bad.success and "num_objects" in bad.message
    gt = rt.call_service(node.create_client(GT, "/sim_bridge/ground_truth"), GT.Request(), timeout_sec=30)
    assert [o.family for o in gt.objects] == ["mug", "bottle"] and gt.table_height == 0.0
    assert list(gt.objects[0].part_names) == ["rim", "handle", "body", "bottom"]
    assert len(gt.objects[0].part_centroids) == 4

    rate = node.create_client(Rate, "/sim_bridge/set_rate")
    r = rt.call_service(rate, Rate.Request(realtime=True, rate=0.0), timeout_sec=30)
    assert not r.success and "rate" in r.message
    assert rt.call_service(rate, Rate.Request(realtime=False), timeout_sec=30).success

    img, info, depth, tfs, tf = Latest(), Latest(), Latest(), Latest(), Latest()
    node.create_subscription(TF, "/tf", tf, 10)
    node.create_subscription(Image, "/top/color/image_raw", img, rclpy.qos.qos_profile_sensor_data)
    node.create_subscription(Image, "/top/aligned_depth_to_color/image_raw", depth, rclpy.qos.qos_profile_sensor_data)
    node.create_subscription(Info, "/top/color/camera_info", info, rclpy.qos.qos_profile_sensor_data)
    node.create_subscription(TF, "/tf_static", tfs, rclpy.qos.QoSProfile(depth=1, durability=rclpy.qos.DurabilityPolicy.TRANSIENT_LOCAL))
    for e in (img, info, depth, tfs, tf):
        assert e.ev.wait(60)
    assert (img.msg.width, img.msg.height, img.msg.encoding) == (640, 480, "rgb8")
    assert depth.msg.encoding == "16UC1" and img.msg.header.frame_id == "top_color_optical_frame"
    assert abs(np.asarray(info.msg.k)[0] - 615.0) < 1e-6
    assert "top_color_optical_frame" in [t.child_frame_id for t in tfs.msg.transforms]
    assert tfs.msg.transforms[0].header.frame_id == "panda_link0"
    tcp = [t for t in tf.msg.transforms if t.child_frame_id == "panda_hand_tcp"][0]
    assert tcp.header.frame_id == "panda_hand" and abs(tcp.transform.translation.z - 0.1034) < 1e-9


def test_a_canceled_trajectory_stops_the_arm_short_of_its_goal(cell):
    rt, node, proc = cell
    assert rt.call_service(node.create_client(Rate, "/sim_bridge/set_rate"), Rate.Request(realtime=True, rate=1.0),
                           timeout_sec=30).success
    js, q0 = _joint_states(node)
    target = q0.copy()
    target[0] += 1.0
    goal = FJT.Goal()
    goal.trajectory.joint_names = [f"panda_joint{i}" for i in range(1, 8)]
    goal.trajectory.points = [P(positions=target, time_from_start=Dur(sec=60, nanosec=0))]
    client = rclpy.action.ActionClient(node, FJT, "/panda_arm_controller/follow_joint_trajectory")
    assert client.wait_for_server(timeout_sec=30)
    fut = client.send_goal_async(goal)
    deadline = time.monotonic() + 30
    while not fut.done() and time.monotonic() < deadline:
        time.sleep(0.02)
    handle = fut.result()
    assert handle.accepted
    time.sleep(0.5)
    handle.cancel_goal_async()
    res = handle.get_result_async()
    deadline = time.monotonic() + 30
    while not res.done() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert res.done() and int(res.result().status) == GoalStatus.STATUS_CANCELED
    time.sleep(0.3)
    js.ev.clear()
    assert js.ev.wait(10)
    q1 = np.asarray(js.msg.position, float)[0]
    time.sleep(0.5)
    js.ev.clear()
    assert js.ev.wait(10)
    q2 = np.asarray(js.msg.position, float)[0]
    assert abs(q2 - target[0]) > 0.5 and abs(q2 - q1) < 1e-3   # stopped, far from the goal


def test_clock_keeps_running_forward_across_a_scene_reset(cell):
    """A reset builds a new MjData (t ~ 0); /clock and stamps must not jump back, or nodes on
    use_sim_time would keep the previous scene's later-stamped frames as the newest."""
    from disco_ros.convert import ns_from_stamp

    rt, node, proc = cell
    clock = Latest()
    node.create_subscription(Clock, "/clock", clock, 10)
    assert clock.ev.wait(60)
    time.sleep(0.5)
    before = ns_from_stamp(clock.msg.clock)
    r = rt.call_service(node.create_client(Reset, "/sim_bridge/reset_scene"), Reset.Request(seed=5, scene_spec=""),
                        timeout_sec=60)
    assert r.success, r.message
    clock.ev.clear()
    assert clock.ev.wait(30)
    assert ns_from_stamp(clock.msg.clock) > before
    # the reset is announced (latched) with the new scene's first time, so capture drops older frames
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Header

    announced = Latest()
    node.create_subscription(Header, "/sim_bridge/scene_reset", announced,
                             QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert announced.ev.wait(30)
    assert before < ns_from_stamp(announced.msg.stamp) <= ns_from_stamp(clock.msg.clock) + 10**9
