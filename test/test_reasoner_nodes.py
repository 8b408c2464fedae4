"""capture + keyframe_reasoner as real processes over a real Zenoh router, fed by the sim_bridge node.

sim_bridge publishes the three RGB-D cameras and TF; capture fuses and segments them; the reasoner
turns instructions into keyframes. Ground truth (sim_bridge ~/ground_truth) is read only here, to judge.
"""
import os
import threading
import time

import numpy as np
import pytest
import rclpy.node

from conftest import start_node_process

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIM_PARAMS = """sim_bridge:
  ros__parameters:
    seed: 11
    scene_spec: '{"families": ["mug", "bottle"], "num_objects": 2, "colors": ["red", "blue"]}'
    cameras: [front, left, top]
    camera_rate: 1.0
    depth_noise: true
    realtime: true
"""


@pytest.fixture(scope="module")
def cell(tmp_path_factory, ros_domain):
    env = {"MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}
    params = tmp_path_factory.mktemp("cell") / "sim.yaml"
    params.write_text(SIM_PARAMS)
    procs = [
        start_node_process("sim_bridge.node", "--params-file", str(params), env=env),
        start_node_process("disco_ros.nodes.capture", "--params-file", os.path.join(ROOT, "config/capture.yaml"),
                           env=env),
        start_node_process("disco_ros.nodes.capture", "-r", "__node:=capture_nocam", "-p", "cameras:=[side]",
                           env=env, name="capture_nocam"),
        start_node_process("disco_ros.nodes.keyframe_reasoner", "--params-file",
                           os.path.join(ROOT, "config/keyframe_reasoner.yaml"), env=env),
    ]
    from disco_ros import runtime as rt

    if rclpy.ok():  # a context another module left open: start clean on the session router
        rt.shutdown()
    rt.init(args=[])
    client = rclpy.node.Node("reasoner_node_test")
    threading.Thread(target=rt.spin, args=(client,), daemon=True).start()
    try:
        yield rt, client
    finally:
        client.destroy_node()
        rt.shutdown()
        for p in reversed(procs):
            p.stop()


def _call(rt, node, srv, name, req, timeout=60.0):
    cli = node.create_client(srv, name)
    assert cli.wait_for_service(timeout_sec=90.0), f"{name} did not come up"
    return rt.call_service(cli, req, timeout_sec=timeout)


@pytest.fixture(scope="module")
def snapshot(cell):
    rt, node = cell
    Capture = rt.get_interface("disco_msgs/srv/Capture")
    deadline = time.time() + 240
    while True:
        res = _call(rt, node, Capture, "/capture/capture", Capture.Request(max_age=0.0, include_images=True))
        if res.error_code == 0 or time.time() > deadline:
            break
        time.sleep(1.0)  # cameras not all received yet
    assert res.error_code == 0, res.message
    return res


def test_capture_snapshot_has_objects_views_and_rois(cell, snapshot):
    rt, node = cell
    snap = snapshot.snapshot
    objs = snap.objects.objects
    assert len(objs) == 2
    assert sorted((o.color, o.label) for o in objs) == [("blue", "bottle"), ("red", "mug")]
    assert abs(snap.table_height) < 0.005
    assert sorted(v.name for v in snap.views) == ["front", "left", "top"]
    for v in snap.views:
        assert v.image.width == 640 and v.depth.encoding == "16UC1" and v.roi.width > 0
    assert snap.scene_cloud.width > 1000


def test_reasoner_keyframe_on_the_mug_handle(cell, snapshot):
    rt, node = cell
    Reason = rt.get_interface("disco_msgs/srv/ReasonKeyframes")
    GT = rt.get_interface("disco_msgs/srv/GetGroundTruth")
    res = _call(rt, node, Reason, "/keyframe_reasoner/reason",
                Reason.Request(instruction="hold the red cup by its handle", snapshot=snapshot.snapshot))
    assert res.error_code == 0, res.message
    assert res.backend == "offline" and res.target.label == "mug" and len(res.keyframes) == 1
    kf = res.keyframes[0]
    assert kf.part == "handle" and kf.header.frame_id == "panda_link0" and list(kf.axis_mask) == [True] * 3
    assert "handle" in res.reasoning and 0 < res.confidence <= 1
    gt = _call(rt, node, GT, "/sim_bridge/ground_truth", GT.Request())
    mug = next(o for o in gt.objects if o.family == "mug")
    i = list(mug.part_names).index("handle")
    c = mug.part_centroids[i]
    p = kf.position
    assert np.linalg.norm([p.x - c.x, p.y - c.y, p.z - c.z]) < 0.03


def test_reasoner_errors(cell, snapshot):
    rt, node = cell
    Reason = rt.get_interface("disco_msgs/srv/ReasonKeyframes")
    EC = rt.get_interface("disco_msgs/msg/ErrorCode")
    res = _call(rt, node, Reason, "/keyframe_reasoner/reason",
                Reason.Request(instruction="grasp the yellow mug", snapshot=snapshot.snapshot))
    assert res.error_code == EC.NO_SUCH_OBJECT and len(res.keyframes) == 0 and "yellow mug" in res.message
    res = _call(rt, node, Reason, "/keyframe_reasoner/reason",
                Reason.Request(instruction="", snapshot=snapshot.snapshot))
    assert res.error_code == EC.INVALID_ARGUMENT and "instruction" in res.message
    res = _call(rt, node, Reason, "/keyframe_reasoner/reason",
                Reason.Request(instruction="grasp the mug", snapshot=Reason.Request().snapshot))
    assert res.error_code == EC.NO_OBJECTS


def test_stale_frames_are_an_error(cell, snapshot):
    rt, node = cell
    Capture = rt.get_interface("disco_msgs/srv/Capture")
    EC = rt.get_interface("disco_msgs/msg/ErrorCode")
    res = _call(rt, node, Capture, "/capture/capture", Capture.Request(max_age=1e-4))
    assert res.error_code == EC.STALE_CAMERA_DATA and "old" in res.message


def test_capture_without_camera_data_is_an_error(cell):
    rt, node = cell
    Capture = rt.get_interface("disco_msgs/srv/Capture")
    EC = rt.get_interface("disco_msgs/msg/ErrorCode")
    res = _call(rt, node, Capture, "/capture_nocam/capture", Capture.Request())
    assert res.error_code == EC.NO_CAMERA_DATA and "side" in res.message
