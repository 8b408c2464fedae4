"""capture against a stranger on the domain (issue #25), sim_bridge + capture as their own
processes (config/*.yaml): a latched /tf_static moving every camera 6 cm is ignored and logged,
and the next capture still puts the objects where the simulator has them; a scene reset stamped
1000 s ahead of capture's clock is ignored and logged, one stamped 1000 s ahead of the frames
(behind capture's clock) cannot hold them back, and capture goes on answering SUCCESS;
~/reload_calibration reloads the file and says what changed.
"""
from __future__ import annotations

import os
import time

import numpy as np
import pytest

pytest.importorskip("mujoco")

from _cell_procs import Cell  # noqa: E402
from test_bags import ros_node  # noqa: E402,F401  (the module's spinning observer node)

pytestmark = pytest.mark.slow

SUCCESS, NO_DATA, STALE = 0, 10, 11


def _wait_for(cond, timeout_s: float, what: str):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if cond():
            return
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def _latched(node, typ, topic):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return node.create_publisher(typ, topic, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                                         reliability=ReliabilityPolicy.RELIABLE))


def _spoofed_cameras(shift_y: float):
    """A /tf_static moving every calibrated camera by shift_y (m) along base y."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    from disco_core.perception.calibration import load_calibration
    from disco_ros import convert

    tfs = []
    for child, e in load_calibration(os.path.join(os.path.dirname(__file__), "..", "config", "calibration",
                                                  "sim.yaml")).items():
        T = e.T.copy()
        T[1, 3] += shift_y
        tfs.append(TransformStamped(header=convert.make_header(e.parent, 0), child_frame_id=child,
                                    transform=convert.matrix_to_transform(T)))
    return TFMessage(transforms=tfs)


def test_spoofed_calibration_and_resets_leave_capture_right(ros_node, tmp_path):
    from disco_msgs.srv import Capture, GetGroundTruth
    from std_msgs.msg import Header
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage

    from disco_ros import convert
    from disco_ros import runtime as rt

    cell = Cell(tmp_path)
    cell.env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    pubs = []
    try:
        cell.node("sim_bridge", "sim_bridge.node", param_file="config/sim_bridge.yaml",
                  params=["seed:=3", "scene_spec:='{\"families\": [\"bottle\", \"mug\"], \"num_objects\": 2}'"])
        cell.node("capture", "disco_ros.nodes.capture", param_file="config/capture.yaml")
        cap = ros_node.create_client(Capture, "/capture/capture")
        truth = ros_node.create_client(GetGroundTruth, "/sim_bridge/ground_truth")
        reload_cal = ros_node.create_client(Trigger, "/capture/reload_calibration")
        assert cap.wait_for_service(timeout_sec=180) and truth.wait_for_service(timeout_sec=180), \
            cell.log("capture")[-2000:] + cell.log("sim_bridge")[-2000:]

        def until_success(deadline_s):
            t_end, seen = time.monotonic() + deadline_s, []
            while time.monotonic() < t_end:
                c = rt.call_service(cap, Capture.Request(max_age=1e9, include_images=False), timeout_sec=60)
                if c.error_code == SUCCESS:
                    return c
                assert c.error_code in (STALE, NO_DATA), (c.error_code, c.message)
                seen.append(c.message)
                time.sleep(0.3)
            raise AssertionError(("no snapshot", seen[-3:], cell.log("capture")[-3000:]))

        def assert_where_the_sim_has_them(c):
            gt = rt.call_service(truth, GetGroundTruth.Request(), timeout_sec=30)
            true_xy = np.array([[g.pose.position.x, g.pose.position.y] for g in gt.objects])
            for o in c.snapshot.objects.objects:
                d = np.min(np.linalg.norm(true_xy - [o.centroid.x, o.centroid.y], axis=1))
                assert d < 0.03, ("an object is off where the simulator has it", d, c.message)

        first = until_success(240.0)
        assert first.snapshot.objects.objects, first.message
        assert "not filtered" not in first.message, first.message     # /joint_states reached the self-filter
        assert_where_the_sim_has_them(first)

        # 1. a stranger's latched /tf_static moving every camera 6 cm
        spoof = _latched(ros_node, TFMessage, "/tf_static")
        pubs.append(spoof)
        spoof.publish(_spoofed_cameras(0.06))
        _wait_for(lambda: cell.log("capture").count("/tf_static: ignored") >= 3, 60, "capture to log the spoof")
        c = until_success(60.0)
        assert_where_the_sim_has_them(c)
        spoof.publish(_spoofed_cameras(0.06))                          # again: logged once per source and frame
        c = until_success(60.0)
        assert cell.log("capture").count("/tf_static: ignored") == 3, cell.log("capture")[-3000:]

        # 2a. a reset stamped 1000 s ahead of capture's clock (wall time: no use_sim_time here)
        reset = _latched(ros_node, Header, "/sim_bridge/scene_reset")
        pubs.append(reset)
        ahead = time.time_ns() + 1000 * 1_000_000_000
        reset.publish(convert.make_header("", ahead))
        _wait_for(lambda: "scene reset stamped" in cell.log("capture"), 60, "capture to log the future reset")
        assert "ignored" in cell.log("capture").split("scene reset stamped", 1)[1][:200]
        c = until_success(30.0)
        assert_where_the_sim_has_them(c)
        # 2b. one 1000 s ahead of the frames' stamps (sim time), behind capture's clock
        frame_ns = c.snapshot.header.stamp.sec * 1_000_000_000 + c.snapshot.header.stamp.nanosec
        reset.publish(convert.make_header("", frame_ns + 1000 * 1_000_000_000))
        c = until_success(30.0)
        assert_where_the_sim_has_them(c)

        # 3. a calibration change is an explicit act: the reload says what changed (nothing here)
        assert reload_cal.wait_for_service(timeout_sec=30)
        r = rt.call_service(reload_cal, Trigger.Request(), timeout_sec=30)
        assert r.success and r.message.endswith("no change"), r.message
    finally:
        for p in pubs:
            ros_node.destroy_publisher(p)
        cell.stop()
