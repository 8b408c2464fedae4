"""A server that dies mid-call is noticed at once (issue #25), with `kill -9`, not a clean stop:

- the orchestrator's stage whose server process is killed (the reasoner mid-reason, the executor
  mid-execute) ends the goal with SERVICE_UNAVAILABLE within a few seconds of the kill, not after
  the stage timeout (60 s / 120 s before): rt.reached_server_alive sees the process gone on this
  host before the DDS lease (20 s) drops it from the graph;
- the executor, executing for the orchestrator, stops the arm when the orchestrator's process is
  killed: the controller goal is cancelled, /joint_states holds still within 1 s, the gripper is
  not commanded again.

The stage servers, the controller and the killed "orchestrator" are stand-ins in processes of
their own (this file is their program: ``python test/test_dead_servers.py <role> [stage]``).
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import time

import numpy as np
import pytest

HERE = os.path.abspath(__file__)
HOME = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]


def _grasp(xyz):
    from disco_msgs.msg import GraspCandidate

    from disco_ros import convert

    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])       # straight down
    T[:3, 3] = xyz
    g = GraspCandidate(width=0.04, score=1.0, part="body")
    g.pose.header.frame_id = "panda_link0"
    g.pose.pose = convert.matrix_to_pose(T)
    return g


# ------------------------------------------------------------------------------------- roles
def stages_role(block: str) -> None:
    """The four stage services with canned answers; the `block` stage ('reason', or 'execute' for
    an execute that is not plan_only) prints BLOCKED and never answers."""
    import rclpy.node
    from disco_msgs.msg import ErrorCode, GraspArray, Object
    from disco_msgs.srv import Capture, ExecuteGrasp, ReasonKeyframes, SampleGrasps
    from rclpy.callback_groups import ReentrantCallbackGroup

    from disco_ros import runtime as rt

    def hang():
        print(f"BLOCKED {block}", flush=True)
        threading.Event().wait()

    class Stages(rclpy.node.Node):
        def __init__(self):
            super().__init__("stand_in_stages")
            g = ReentrantCallbackGroup()

            def capture(req, res):
                res.error_code = ErrorCode.SUCCESS
                res.snapshot.header.frame_id = "panda_link0"
                return res

            def reason(req, res):
                if block == "reason":
                    hang()
                res.error_code, res.target = ErrorCode.SUCCESS, Object(id=0, label="bottle")
                return res

            def sample(req, res):
                res.grasps = GraspArray(grasps=[_grasp([0.5, 0.0, 0.1])])
                res.grasps.header.frame_id = "panda_link0"
                res.error_code = ErrorCode.SUCCESS
                return res

            def execute(req, res):
                if block == "execute" and not req.plan_only:
                    hang()
                res.error_code, res.chosen_index, res.chosen = ErrorCode.SUCCESS, 0, req.candidates.grasps[0]
                return res

            for typ, name, cb in ((Capture, "/capture/capture", capture),
                                  (ReasonKeyframes, "/keyframe_reasoner/reason", reason),
                                  (SampleGrasps, "/grasp_sampler/sample_grasps", sample),
                                  (ExecuteGrasp, "/executor/execute_grasp", execute)):
                self.create_service(typ, name, cb, callback_group=g)
            print("READY", flush=True)

    rt.spin_node(Stages, args=[])


def controller_role() -> None:
    """FollowJointTrajectory in real time that honours a cancel (holds where it is, as
    sim_bridge and ros2_control do), a gripper, /joint_states at 50 Hz; prints MOVING, CANCELLED
    and GRIPPER lines."""
    from control_msgs.action import FollowJointTrajectory as FJT
    from control_msgs.action import GripperCommand as GC
    from rclpy.action import ActionServer, CancelResponse
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from disco_ros import runtime as rt

    names = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]

    class Controller(Node):
        def __init__(self):
            super().__init__("stand_in_controller")
            g = ReentrantCallbackGroup()
            self.q, self.w, self.lock = list(HOME), 0.08, threading.Lock()
            self.pub = self.create_publisher(JointState, "/joint_states", 10)
            ActionServer(self, FJT, "/panda_arm_controller/follow_joint_trajectory", self.on_fjt,
                         cancel_callback=lambda gh: CancelResponse.ACCEPT, callback_group=g)
            ActionServer(self, GC, "/panda_gripper/gripper_action", self.on_grip, callback_group=g)
            self.create_timer(0.02, self.tick, callback_group=g)
            print("READY", flush=True)

        def tick(self):
            with self.lock:
                q, w = list(self.q), self.w
            msg = JointState(name=names, position=[float(v) for v in q] + [w / 2, w / 2])
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(msg)

        def on_fjt(self, gh):
            pts = [list(p.positions) for p in gh.request.trajectory.points]
            ts = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in gh.request.trajectory.points]
            print(f"MOVING {ts[-1]:.2f} s", flush=True)
            t0 = time.time()
            for t, p in zip(ts, pts):
                while time.time() - t0 < t:
                    if gh.is_cancel_requested:
                        print("CANCELLED", flush=True)
                        gh.canceled()
                        return FJT.Result()
                    time.sleep(0.005)
                with self.lock:
                    self.q = [float(v) for v in p]
            gh.succeed()
            return FJT.Result()

        def on_grip(self, gh):
            target = 2.0 * float(gh.request.command.position)
            print(f"GRIPPER {target:.3f}", flush=True)
            with self.lock:
                self.w = target
            gh.succeed()
            return GC.Result(position=target / 2, reached_goal=True)

    rt.spin_node(Controller, args=[])


def supervisor_role() -> None:
    """A node named orchestrator that asks the executor to execute one grasp and waits."""
    import rclpy.node
    from disco_msgs.srv import ExecuteGrasp

    from disco_ros import runtime as rt

    rt.init(args=[])
    node = rclpy.node.Node("orchestrator")
    rt.background_spin(node)
    cli = node.create_client(ExecuteGrasp, "/executor/execute_grasp")
    req = ExecuteGrasp.Request(plan_only=False)
    req.candidates.grasps = [_grasp([0.45, 0.1, 0.12])]
    print("CALLING", flush=True)
    print(rt.call_service(cli, req, timeout_sec=300, node=node).message, flush=True)


# ------------------------------------------------------------------------------------- tests
@pytest.fixture(scope="module")
def client_node(ros_domain):
    from conftest import spun_client_node

    with spun_client_node("dead_servers_test") as node:
        yield node


def _kill_when(proc, text: str, timeout: float = 240) -> float:
    assert proc.wait_for_output(text, timeout), proc.output()[-3000:]
    os.kill(proc.proc.pid, signal.SIGKILL)
    proc.proc.wait(10)
    return time.monotonic()


@pytest.mark.parametrize("stage", ["reason", "execute"])
def test_a_stage_server_killed_mid_call_ends_the_goal_within_seconds(start_node, client_node, stage):
    """Before: the goal waited out reason_timeout (60 s) / execute_timeout (120 s)."""
    from disco_msgs.msg import ErrorCode
    from disco_msgs.srv import LanguageGrasp

    from disco_ros import runtime as rt

    orch = start_node("disco_ros.nodes.orchestrator", "-p", "reason_timeout:=120.0", "-p", "execute_timeout:=120.0",
                      name="orchestrator")
    stages = start_node(HERE, args=["stages", stage], name="stages")
    assert stages.wait_for_output("READY", 120), stages.output()
    cli = client_node.create_client(LanguageGrasp, "/disco/language_grasp")
    answer = {}

    def goal():
        req = LanguageGrasp.Request(instruction="pick up the bottle", execute=True)
        answer["res"] = rt.call_service(cli, req, timeout_sec=300, node=client_node)
        answer["t"] = time.monotonic()

    t = threading.Thread(target=goal, daemon=True)
    t.start()
    killed = _kill_when(stages, f"BLOCKED {stage}")
    t.join(120)
    assert "res" in answer, orch.output()[-3000:]
    res, took = answer["res"], answer["t"] - killed
    print(f"{stage} server killed: coded answer {took:.2f} s after the kill")
    assert res.error_code == ErrorCode.SERVICE_UNAVAILABLE and f"stage '{stage}'" in res.message, res.message
    assert "went away" in res.message, res.message
    assert took < 5.0, (took, res.message)     # ~1 s (GONE_GRACE_S) + a loaded machine's scheduling


def test_the_executor_stops_the_arm_when_the_orchestrator_is_killed_mid_execute(start_node, client_node):
    """Before: the executor finished the grasp and lift with no supervisor."""
    from sensor_msgs.msg import JointState

    ctrl = start_node(HERE, args=["controller"], name="controller")
    assert ctrl.wait_for_output("READY", 120), ctrl.output()
    execu = start_node("disco_ros.nodes.executor", "--params-file", "config/executor.yaml",
                       "-p", "velocity_scale:=0.1", name="executor")
    states = []
    client_node.create_subscription(JointState, "/joint_states",
                                    lambda m: states.append((time.monotonic(), np.array(m.position[:7]))), 10)
    sup = start_node(HERE, args=["supervisor"], name="supervisor")
    assert ctrl.wait_for_output("MOVING", 240), execu.output()[-3000:] + sup.output()[-2000:]
    gripper_lines = ctrl.output().count("GRIPPER")
    killed = _kill_when(sup, "CALLING")
    assert ctrl.wait_for_output("CANCELLED", 10), execu.output()[-3000:]
    deadline = killed + 1.0
    t_end = deadline + 1.5
    while time.monotonic() < t_end:
        time.sleep(0.05)
    after = [q for t, q in list(states) if t >= deadline]
    assert len(after) > 10, len(after)
    moved = float(np.max(np.abs(np.array(after) - after[0])))
    assert moved < 1e-6, f"the arm still moved {moved:.4f} rad more than 1 s after the orchestrator's kill"
    assert not np.allclose(after[0], HOME, atol=1e-3), "the arm never moved: the test proves nothing"
    assert ctrl.output().count("GRIPPER") == gripper_lines, "the gripper was commanded after the kill"
    assert "supervisor /orchestrator is gone" in execu.output(), execu.output()[-3000:]


if __name__ == "__main__":
    role = sys.argv[1]
    if role == "stages":
        stages_role(sys.argv[2])
    elif role == "controller":
        controller_role()
    else:
        supervisor_role()
