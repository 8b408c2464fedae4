"""grasp_sampler node as a separate process over Fast DDS: results and error codes."""
import os
import threading

import numpy as np
import pytest
import rclpy.node

from conftest import start_node_process

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def cell(tmp_path_factory, ros_domain):
    import torch

    from disco_core.diffusion.model import GraspDiffusionModel
    from disco_core.diffusion.schedule import Schedule
    from disco_core.grasps.sampler import GraspSampler

    torch.manual_seed(0)
    model_dir = str(tmp_path_factory.mktemp("model"))
    goal_dir = str(tmp_path_factory.mktemp("goal_model"))
    cfg = dict(schedule=dict(n_steps=20, kind="cosine"), n_points=64, rotation="zy")
    GraspSampler(GraspDiffusionModel(feat=32, width=64, depth=2), Schedule.make(20), cfg).save(model_dir)
    GraspSampler(GraspDiffusionModel(feat=32, width=64, depth=2, condition="goal"), Schedule.make(20), cfg).save(goal_dir)
    node = start_node_process("disco_ros.nodes.grasp_sampler", "--params-file",
                              os.path.join(ROOT, "config", "grasp_sampler.yaml"),
                              "-p", f"model_path:={model_dir}", "-p", f"goal_model_path:={goal_dir}", "-p", "torch_threads:=1",
                              env={"OMP_NUM_THREADS": "1"}, name="grasp_sampler")
    from disco_ros import runtime as rt

    if rclpy.ok():  # a context another module left open: start clean on the session router
        rt.shutdown()
    rt.init(args=[])
    client = rclpy.node.Node("grasp_sampler_test")
    threading.Thread(target=rt.spin, args=(client,), daemon=True).start()
    try:
        yield rt, client, node
    finally:
        client.destroy_node()
        rt.shutdown()
        node.stop()


def _cloud(n=300):
    rng = np.random.default_rng(0)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([0.5 + 0.04 * np.cos(phi), 0.1 + 0.04 * np.sin(phi), rng.uniform(0.0, 0.1, n)], 1)


def _call(rt, client, cloud, keyframes=(), **kw):
    from disco_ros import convert

    SG = rt.get_interface("disco_msgs/srv/SampleGrasps")
    cli = client.create_client(SG, "/grasp_sampler/sample_grasps")
    req = SG.Request(object_cloud=convert.cloud_to_msg(cloud, frame_id="panda_link0"),
                     keyframes=list(keyframes), **kw)
    try:
        return rt.call_service(cli, req, timeout_sec=30.0)
    except rt.ServiceTimeoutError:
        # A client created just now can send its request before the server has matched the
        # client's response reader; Fast DDS then drops the response (once in a clean-clone CI
        # run: the sampler answers in milliseconds, the call waited 60 s). A second unanswered
        # request still fails the test.
        return rt.call_service(cli, req, timeout_sec=30.0)


def _kf(rt, pos, mask=(True, True, True), part="rim", frame="panda_link0"):
    KF = rt.get_interface("disco_msgs/msg/Keyframe")
    P = rt.get_interface("geometry_msgs/msg/Point")
    k = KF(type=0, position=P(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])), axis_mask=list(mask), part=part)
    k.header.frame_id = frame
    return k


def test_sample_grasps_over_the_wire(cell):
    rt, client, proc = cell
    EC = rt.get_interface("disco_msgs/msg/ErrorCode")
    kf = _kf(rt, (0.52, 0.12, 0.09))
    res = _call(rt, client, _cloud(), [kf], mode="vanilla", num_samples=12, seed=4)
    assert res.error_code == EC.SUCCESS, res.message
    assert res.grasps.header.frame_id == "panda_link0" and len(res.grasps.grasps) == 12
    g = res.grasps.grasps
    scores = [c.score for c in g]
    assert scores == sorted(scores, reverse=True)                      # ranked best first
    assert all(c.pose.header.frame_id == "panda_link0" and c.part == "rim" for c in g)
    assert max(c.keyframe_deviation for c in g) < 1e-4                 # vanilla: on the keyframe
    p = g[0].pose.pose.position
    assert np.allclose([p.x, p.y, p.z], [0.52, 0.12, 0.09], atol=1e-4)
    assert all(0 < c.width <= 0.08 for c in g)
    res = _call(rt, client, _cloud(), [kf], mode="disco", num_samples=8, seed=4)
    assert res.error_code == EC.SUCCESS and len(res.grasps.grasps) == 8 and res.seconds > 0

    # bad input: error codes naming the field, never a crash
    cases = [
        (dict(cloud=np.zeros((0, 3))), EC.EMPTY_CLOUD, "object_cloud"),
        (dict(cloud=np.full((100, 3), np.nan)), EC.NAN_IN_INPUT, "object_cloud"),
        (dict(cloud=_cloud(10)), EC.BAD_OBJECT_CLOUD, "object_cloud"),
        (dict(cloud=_cloud(), keyframes=[_kf(rt, (5.0, 0, 0))]), EC.INVALID_KEYFRAME, "keyframes[0].position"),
        (dict(cloud=_cloud(), keyframes=[_kf(rt, (0.5, 0.1, 0.05), frame="world")]), EC.INVALID_KEYFRAME, "frame_id"),
        (dict(cloud=_cloud(), keyframes=[_kf(rt, (0.5, 0.1, 0.05), mask=(False, False, False))]), EC.INVALID_KEYFRAME,
         "axis_mask"),
        (dict(cloud=_cloud(), mode="bogus"), EC.INVALID_ARGUMENT, "mode"),
        (dict(cloud=_cloud(), num_samples=100000), EC.INVALID_ARGUMENT, "num_samples"),
        (dict(cloud=_cloud(), gamma=-1.0), EC.INVALID_ARGUMENT, "gamma"),
        (dict(cloud=_cloud(), gamma=float("nan")), EC.INVALID_ARGUMENT, "gamma"),
        (dict(cloud=_cloud(), keyframes=[_kf(rt, (float("nan"), 0.1, 0.05))]), EC.INVALID_KEYFRAME,
         "keyframes[0].position"),
    ]
    for kw, code, field in cases:
        cloud = kw.pop("cloud")
        kfs = kw.pop("keyframes", ())
        res = _call(rt, client, cloud, kfs, num_samples=kw.pop("num_samples", 4), **kw)
        assert res.error_code == code and field in res.message, (field, res.error_code, res.message)
    assert proc.alive()                                          # still serving
    res = _call(rt, client, _cloud(), [], mode="none", num_samples=4, seed=1)
    assert res.error_code == EC.SUCCESS and res.fallback_steps == 0


def _approach(rt, direction, frame="panda_link0"):
    KF = rt.get_interface("disco_msgs/msg/Keyframe")
    V = rt.get_interface("geometry_msgs/msg/Vector3")
    k = KF(type=KF.TYPE_APPROACH, direction=V(x=float(direction[0]), y=float(direction[1]), z=float(direction[2])))
    k.header.frame_id = frame
    return k


def test_approach_keyframes_over_the_wire(cell):
    """TYPE_APPROACH: a unit direction steers the TCP z; zero / NaN / non-unit directions answer
    INVALID_ARGUMENT naming keyframes[k].direction."""
    rt, client, proc = cell
    EC = rt.get_interface("disco_msgs/msg/ErrorCode")
    res = _call(rt, client, _cloud(), [_kf(rt, (0.52, 0.12, 0.09)), _approach(rt, (0.0, 0.0, -1.0))],
                mode="vanilla", num_samples=8, seed=2)
    assert res.error_code == EC.SUCCESS, res.message
    for c in res.grasps.grasps:
        q = c.pose.pose.orientation
        z_axis = [2 * (q.x * q.z + q.w * q.y), 2 * (q.y * q.z - q.w * q.x), 1 - 2 * (q.x * q.x + q.y * q.y)]
        assert np.allclose(z_axis, [0, 0, -1], atol=1e-4)                 # vanilla: on the asked approach
        assert c.keyframe_deviation < 1e-4 and c.part == "rim"
    for direction, why in (((0.0, 0.0, 0.0), "zero"), ((float("nan"), 0.0, 1.0), "finite"), ((0.0, 0.0, 3.0), "unit")):
        res = _call(rt, client, _cloud(), [_kf(rt, (0.52, 0.12, 0.09)), _approach(rt, direction)], num_samples=4)
        assert res.error_code == EC.INVALID_ARGUMENT, (direction, res.error_code, res.message)
        assert "keyframes[1].direction" in res.message and why in res.message, res.message
    assert proc.alive()


def test_goaldiff_mode_samples_the_goal_model_with_the_keyframe_as_goal(cell):
    """mode goaldiff (the paper's GoalDiff baseline): the goal-conditioned checkpoint, its goal the
    first position keyframe; no position keyframe is INVALID_KEYFRAME naming the need."""
    rt, client, proc = cell
    EC = rt.get_interface("disco_msgs/msg/ErrorCode")
    res = _call(rt, client, _cloud(), [_kf(rt, (0.52, 0.12, 0.09))], mode="goaldiff", num_samples=8, seed=1)
    assert res.error_code == EC.SUCCESS, res.message
    assert len(res.grasps.grasps) == 8 and "goaldiff" in res.message
    dev = [c.keyframe_deviation for c in res.grasps.grasps]
    assert all(np.isfinite(dev)) and max(dev) > 1e-3        # not inpainted: the goal only conditions it
    res = _call(rt, client, _cloud(), [], mode="goaldiff", num_samples=8, seed=1)
    assert res.error_code == EC.INVALID_KEYFRAME and "goal" in res.message
