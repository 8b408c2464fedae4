"""Fresh after reset (issue #13): a Capture sent the moment ResetScene answered never serves the
previous scene. sim_bridge + capture as their own processes (config/*.yaml); this process resets
the scene through the sim bridge's ResetScene service and captures at once, several times,
alternating between two scenes whose objects stand far apart. Each answer is either a snapshot
whose objects all stand where the new scene's do, or STALE_CAMERA_DATA / NO_CAMERA_DATA, after
which a retry (as the orchestrator's) gets the new scene.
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

SUCCESS, NO_DATA, STALE, NO_OBJECTS = 0, 10, 11, 14


def _far_apart_scenes(families=("hammer", "bottle"), min_gap=0.15):
    """Two (seed, spec JSON) whose objects' footprint centres are >= min_gap apart (no physics:
    the same draw the sim makes)."""
    import json

    from sim_bridge import SceneSpec
    from sim_bridge.scene import draw_objects

    def centre(seed, fam):
        o = draw_objects(seed, SceneSpec(families=[fam]))[0]
        return o.pose[:2, 3]

    for a in range(1, 40):
        for b in range(1, 40):
            if np.linalg.norm(centre(a, families[0]) - centre(b, families[1])) >= min_gap:
                return [(a, json.dumps({"families": [families[0]]})), (b, json.dumps({"families": [families[1]]}))]
    raise AssertionError("no two seeds with objects far enough apart")


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_capture_right_after_reset_serves_the_new_scene(ros_node, tmp_path):
    from disco_msgs.srv import Capture, GetGroundTruth, ResetScene

    from disco_ros import runtime as rt

    cell = Cell(tmp_path)
    cell.env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    scenes = _far_apart_scenes()
    try:
        cell.node("sim_bridge", "sim_bridge.node", param_file="config/sim_bridge.yaml", params=[f"seed:={scenes[0][0]}"])
        cell.node("capture", "disco_ros.nodes.capture", param_file="config/capture.yaml")
        cap = ros_node.create_client(Capture, "/capture/capture")
        reset = ros_node.create_client(ResetScene, "/sim_bridge/reset_scene")
        truth = ros_node.create_client(GetGroundTruth, "/sim_bridge/ground_truth")
        assert cap.wait_for_service(timeout_sec=120) and reset.wait_for_service(timeout_sec=120), cell.log("sim_bridge")[-2000:]

        def capture():
            return rt.call_service(cap, Capture.Request(max_age=1e9, include_images=False), timeout_sec=60)

        def until_success(deadline_s=90.0):
            t_end, seen = time.monotonic() + deadline_s, []
            while time.monotonic() < t_end:
                c = capture()
                if c.error_code == SUCCESS:
                    return c, seen
                assert c.error_code in (STALE, NO_DATA, NO_OBJECTS), (c.error_code, c.message)
                seen.append(c.message)
                time.sleep(0.3)
            raise AssertionError(("no snapshot after the reset", seen[-5:], cell.log("capture")[-2000:]))

        def assert_new_scene(c, gt, old_gt):
            objs = [(o.centroid.x, o.centroid.y) for o in c.snapshot.objects.objects]
            assert objs, c.message
            new = np.array([[g.pose.position.x, g.pose.position.y] for g in gt.objects])
            old = np.array([[g.pose.position.x, g.pose.position.y] for g in old_gt.objects])
            for xy in objs:
                d_new = np.min(np.linalg.norm(new - xy, axis=1))
                d_old = np.min(np.linalg.norm(old - xy, axis=1))
                assert d_new < d_old and d_new < 0.12, ("an object of the previous scene was served", xy, new, old)

        r = rt.call_service(reset, ResetScene.Request(seed=scenes[0][0], scene_spec=scenes[0][1]), timeout_sec=60)
        assert r.success, r.message
        until_success(180.0)
        old_gt = rt.call_service(truth, GetGroundTruth.Request(), timeout_sec=30)
        outcomes = []
        for k in range(4):
            seed, spec = scenes[(k + 1) % 2]
            r = rt.call_service(reset, ResetScene.Request(seed=seed, scene_spec=spec), timeout_sec=60)
            assert r.success, r.message
            c = capture()                         # at once: no sleep between the answer and the capture
            gt = rt.call_service(truth, GetGroundTruth.Request(), timeout_sec=30)
            outcomes.append(c.error_code)
            if c.error_code == SUCCESS:
                assert_new_scene(c, gt, old_gt)
            else:
                assert c.error_code in (STALE, NO_DATA), (c.error_code, c.message)
                c, _ = until_success()
                assert_new_scene(c, gt, old_gt)
            old_gt = gt
        assert all(o in (SUCCESS, STALE, NO_DATA) for o in outcomes), outcomes
    finally:
        cell.stop()
