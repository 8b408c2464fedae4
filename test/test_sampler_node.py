"""grasp_sampler node as a separate process over a real Zenoh router: results and error codes."""
import os
import socket
import subprocess
import sys
import threading

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROUTER = (
    "import sys, time, zenoh\n"
    "from disco_ros.runtime._zenoh import make_config\n"
    "c = make_config('router'); c.insert_json5('listen/endpoints', '[\"tcp/127.0.0.1:%d\"]' % int(sys.argv[1]))\n"
    "s = zenoh.open(c); print('UP', flush=True)\n"
    "while True: time.sleep(1)\n")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    import torch

    from disco_core.diffusion.model import GraspDiffusionModel
    from disco_core.diffusion.schedule import Schedule
    from disco_core.grasps.sampler import GraspSampler

    torch.manual_seed(0)
    model_dir = str(tmp_path_factory.mktemp("model"))
    GraspSampler(GraspDiffusionModel(feat=32, width=64, depth=2), Schedule.make(20),
                 dict(schedule=dict(n_steps=20, kind="cosine"), n_points=64)).save(model_dir)
    port = _free_port()
    env = dict(os.environ, ZENOH_CONFIG_OVERRIDE=f'connect/endpoints=["tcp/127.0.0.1:{port}"]', OMP_NUM_THREADS="1")
    router = subprocess.Popen([sys.executable, "-c", ROUTER, str(port)], env=env, stdout=subprocess.PIPE, text=True)
    assert router.stdout.readline().strip() == "UP"
    node = subprocess.Popen([sys.executable, "-m", "disco_ros.nodes.grasp_sampler", "--ros-args",
                             "--params-file", os.path.join(ROOT, "config", "grasp_sampler.yaml"),
                             "-p", f"model_path:={model_dir}", "-p", "torch_threads:=1"],
                            env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    old = os.environ.get("ZENOH_CONFIG_OVERRIDE")
    os.environ["ZENOH_CONFIG_OVERRIDE"] = env["ZENOH_CONFIG_OVERRIDE"]
    from disco_ros import runtime as rt

    rt.init(args=[])
    client = rt.Node("grasp_sampler_test")
    threading.Thread(target=rt.spin, args=(client,), daemon=True).start()
    try:
        yield rt, client, node
    finally:
        client.destroy_node()
        rt.shutdown()
        for p in (node, router):
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        if old is None:
            os.environ.pop("ZENOH_CONFIG_OVERRIDE", None)
        else:
            os.environ["ZENOH_CONFIG_OVERRIDE"] = old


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
    return rt.call_service(cli, req, timeout_sec=60.0)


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
    ]
    for kw, code, field in cases:
        cloud = kw.pop("cloud")
        kfs = kw.pop("keyframes", ())
        res = _call(rt, client, cloud, kfs, num_samples=kw.pop("num_samples", 4), **kw)
        assert res.error_code == code and field in res.message, (field, res.error_code, res.message)
    assert proc.poll() is None                                          # still serving
    res = _call(rt, client, _cloud(), [], mode="none", num_samples=4, seed=1)
    assert res.error_code == EC.SUCCESS and res.fallback_steps == 0
