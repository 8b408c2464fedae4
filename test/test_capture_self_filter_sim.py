"""The arm over the table is no object (issue #25), sim_bridge + two capture processes: the arm is
driven (FollowJointTrajectory, from this process) to hold the open hand 10 cm above the table,
15 cm beside the bottle, as after a failed grasp. The capture with the self-filter (config/
capture.yaml) reports no object at the hand and the bottle where the simulator has it; a second
capture with ``self_filter:=false`` (today's behaviour) reports an object at the hand.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np
import pytest

pytest.importorskip("mujoco")

from _cell_procs import Cell  # noqa: E402
from test_bags import ros_node  # noqa: E402,F401  (the module's spinning observer node)

pytestmark = pytest.mark.slow

SUCCESS = 0


def _raw_params(tmp_path):
    """config/capture.yaml for a node named capture_raw, with the self-filter off."""
    import yaml

    from _cell_procs import ROOT

    p = yaml.safe_load((ROOT / "config" / "capture.yaml").read_text())["capture"]
    p["ros__parameters"]["self_filter"] = False
    out = tmp_path / "capture_raw.yaml"
    out.write_text(yaml.safe_dump({"capture_raw": p}))
    return out


def _hand_beside(obj_xy, kin):
    """(7,) arm joints with the TCP 10 cm above the table, 15 cm from obj_xy along y, fingers down."""
    side = -1.0 if obj_xy[1] > 0 else 1.0
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [obj_xy[0], obj_xy[1] + side * 0.15, 0.10]
    ik = kin.ik(T)
    assert ik.success, ik
    return ik.q, T[:3, 3]


def test_the_hand_over_the_table_is_no_object(ros_node, tmp_path):
    from builtin_interfaces.msg import Duration
    from control_msgs.action import FollowJointTrajectory
    from disco_msgs.srv import Capture, GetGroundTruth
    from rclpy.action import ActionClient
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectoryPoint

    from disco_core.kinematics import PandaKinematics
    from disco_ros import runtime as rt

    cell = Cell(tmp_path)
    cell.env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    latest = {}
    ros_node.create_subscription(JointState, "/joint_states", lambda m: latest.update(zip(m.name, m.position)), 10)
    try:
        cell.node("sim_bridge", "sim_bridge.node", param_file="config/sim_bridge.yaml",
                  params=["seed:=5", "scene_spec:='{\"families\": [\"bottle\"]}'"])
        cell.node("capture", "disco_ros.nodes.capture", param_file="config/capture.yaml")
        cell.start("capture_raw", [sys.executable, "-c", "import sys; from disco_ros.nodes.capture import main; "
                                   "sys.exit(main())", "--ros-args", "-r", "__node:=capture_raw",
                                   "--params-file", str(_raw_params(tmp_path))])
        kin = PandaKinematics(with_geometry=False)
        truth = ros_node.create_client(GetGroundTruth, "/sim_bridge/ground_truth")
        assert truth.wait_for_service(timeout_sec=180), cell.log("sim_bridge")[-2000:]
        gt = rt.call_service(truth, GetGroundTruth.Request(), timeout_sec=30)
        bottle = np.array([gt.objects[0].pose.position.x, gt.objects[0].pose.position.y])
        q, tcp = _hand_beside(bottle, kin)

        arm = ActionClient(ros_node, FollowJointTrajectory, "/panda_arm_controller/follow_joint_trajectory")
        goal = FollowJointTrajectory.Goal()
        goal.trajectory.joint_names = list(kin.joint_names)
        goal.trajectory.points = [JointTrajectoryPoint(positions=[float(v) for v in q],
                                                       time_from_start=Duration(sec=8))]
        status, result = rt.run_action(arm, goal, timeout_sec=180)
        assert result.error_code == 0, (status, result.error_string)
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end and not all(abs(latest.get(j, 9.0) - v) < 2e-3
                                                   for j, v in zip(kin.joint_names, q)):
            time.sleep(0.2)
        assert all(abs(latest[j] - v) < 2e-3 for j, v in zip(kin.joint_names, q)), latest
        moved = time.monotonic()

        def fresh_capture(service):
            cli = ros_node.create_client(Capture, service)
            assert cli.wait_for_service(timeout_sec=180), cell.log("capture")[-2000:]
            t_end, last = time.monotonic() + 90, None
            while time.monotonic() < t_end:
                # frames that arrived after the arm stopped (max_age: seconds since their arrival)
                c = rt.call_service(cli, Capture.Request(max_age=max(0.5, time.monotonic() - moved - 0.5)),
                                    timeout_sec=60)
                if c.error_code == SUCCESS and time.monotonic() - moved > 2.0:
                    return c
                last = c.message
                time.sleep(0.5)
            raise AssertionError((service, last))

        def near_hand(c, r):
            return [(o.label, o.color) for o in c.snapshot.objects.objects
                    if np.hypot(o.centroid.x - tcp[0], o.centroid.y - tcp[1]) < r]

        raw = fresh_capture("/capture_raw/capture")
        assert near_hand(raw, 0.06), ("the control capture saw no object at the hand", raw.message)
        c = fresh_capture("/capture/capture")
        assert not near_hand(c, 0.08), (near_hand(c, 0.08), c.message)
        objs = [(o.centroid.x, o.centroid.y) for o in c.snapshot.objects.objects]
        assert len(objs) == 1 and np.hypot(objs[0][0] - bottle[0], objs[0][1] - bottle[1]) < 0.05, c.message
    finally:
        cell.stop()
