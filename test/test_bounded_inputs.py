"""Bounded everything: log escaping, request bounds of keyframe_reasoner and grasp_sampler, and the
OpenAI-compatible backend's whole-request deadlines against a stub that trickles its reply."""
from __future__ import annotations

import json
import math
import socket
import threading
import time

import numpy as np
import pytest

from disco_core.text import log_safe


# ================================================================================= log_safe
@pytest.mark.parametrize("raw", ["\n", "\r", "\x1b", "\x00", "\x7f", "\x85", "\x9b", "\u2028", "\u2029",
                                 "\u202e", "\u2066", "\u200f", "\u061c", "\ufeff"])
def test_log_safe_escapes_every_control_character(raw):
    out = log_safe(f"a{raw}b")
    assert raw not in out and out.startswith("a\\") and out.endswith("b")
    assert out.isprintable()


def test_log_safe_cannot_forge_a_log_line_or_colour_the_terminal():
    evil = "grasp the mug\n[ERROR] [1700000000.0] [executor]: emergency stop\r\x1b[31mred\x1b[0m \u202eevil"
    out = log_safe(evil, max_len=1000)
    assert "\n" not in out and "\r" not in out and "\x1b" not in out and "\u202e" not in out
    assert "\\n[ERROR]" in out and "\\x1b[31m" in out and "\\u202e" in out
    assert out.isprintable()


def test_log_safe_keeps_plain_text_and_unicode_letters():
    assert log_safe("hand me the mug") == "hand me the mug"
    assert log_safe("la tasse à café — 杯子", 100) == "la tasse à café — 杯子"
    assert log_safe("tab\there") == "tab\\there"


def test_log_safe_truncates_and_says_how_much_was_cut():
    out = log_safe("x" * 1000, max_len=200)
    assert out == "x" * 200 + "...[800 chars cut]"
    out = log_safe("\n" * 300, max_len=10)   # escapes count toward the bound
    assert out == "\\n" * 5 + "...[295 chars cut]"
    assert log_safe("y" * 5000, max_len=-1) == "y" * 5000
    big = log_safe("z" * 10_000_000, max_len=50)   # bounded work and output
    assert len(big) < 80 and "9999950 chars cut" in big


def test_log_safe_takes_anything():
    assert log_safe(ValueError("bad\nthing")) == "bad\\nthing"
    assert log_safe(None) == "None" and log_safe(12) == "12"

    class Bad:
        def __str__(self):
            raise RuntimeError("no")
    assert "unprintable" in log_safe(Bad())


# ================================================================================= OpenAI deadlines
class TrickleServer:
    """127.0.0.1 HTTP/1.1 server speaking chat completions that sends its reply one byte every
    `interval` s (`mode` "body": headers at once, then the body; "all": status line and headers
    too), at most `max_bytes` bytes per connection; stops by itself (bounded loops, closed socket)."""

    def __init__(self, mode="body", interval=0.2, max_bytes=40):
        self.mode, self.interval, self.max_bytes = mode, interval, max_bytes
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}/v1"
        self.requests = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        t_end = time.monotonic() + 60  # never outlives the test module
        while not self.stop.is_set() and time.monotonic() < t_end:
            try:
                conn, _ = self.sock.accept()
            except (socket.timeout, OSError):
                continue
            threading.Thread(target=self._handle, args=(conn,), daemon=True).start()

    def _handle(self, conn):
        with conn:
            conn.settimeout(2.0)
            try:
                data = b""
                while b"\r\n\r\n" not in data and len(data) < 1 << 20:
                    chunk = conn.recv(65536)
                    if not chunk:
                        return
                    data += chunk
                head, _, rest = data.partition(b"\r\n\r\n")
                n = int([h.split(b":")[1] for h in head.split(b"\r\n") if h.lower().startswith(b"content-length")][0])
                while len(rest) < n:
                    chunk = conn.recv(65536)
                    if not chunk:
                        return
                    rest += chunk
                self.requests += 1
                body = json.dumps({"choices": [{"message": {"role": "assistant", "content": "{}"}}]}).encode()
                headers = (f"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: {len(body)}\r\n"
                           "Connection: close\r\n\r\n").encode()
                if self.mode == "body":
                    conn.sendall(headers)
                    slow = body
                else:
                    slow = headers + body
                for k in range(min(len(slow), self.max_bytes)):
                    if self.stop.is_set():
                        return
                    conn.sendall(slow[k:k + 1])
                    time.sleep(self.interval)
            except OSError:   # the client gave up: that is the point
                return

    def close(self):
        self.stop.set()
        self.sock.close()
        self.thread.join(2.0)


@pytest.fixture(scope="module")
def scene():
    from disco_core.perception.fusion import SceneParams
    from disco_core.perception.pipeline import capture
    from disco_core.reasoning.types import SceneInput, SceneObject
    from perception_synth import SCENE, frames

    res, views = capture(frames(SCENE), SceneParams(), stride=2)
    objs = [SceneObject(o.id, o.points, o.colors, "bottle", o.color) for o in res.objects]
    return SceneInput(objs, views, res.table_height)


def _reasoner(url, **kw):
    from disco_core.reasoning.openai_backend import OpenAIConfig, OpenAIReasoner

    kw.setdefault("max_retries", 0)
    return OpenAIReasoner(OpenAIConfig(base_url=url, api_key="sk-test", backoff=0.01, **kw))


@pytest.mark.parametrize("mode", ["body", "all"])
def test_trickled_reply_hits_the_whole_request_deadline(scene, mode):
    srv = TrickleServer(mode=mode)
    try:
        r = _reasoner(srv.url, timeout=1.0)   # the only knob before deadlines: it must mean the whole request
        t0 = time.monotonic()
        out = r.reason("grasp the red bottle", scene)
        dt = time.monotonic() - t0
    finally:
        srv.close()
    assert out.error_code == "TIMEOUT", (out.error_code, out.message)
    assert "timed out" in out.message and "1 s" in out.message
    # the 1 s deadline, not the 40 bytes x 0.2 s = 8 s the server would take; the margin is for a
    # loaded CI machine (1.64 s seen under a full test run), still far from the trickle's end
    assert 0.9 < dt < 4.0, dt
    assert srv.requests == 1


def test_call_deadline_bounds_all_retries(scene):
    srv = TrickleServer(mode="body")
    try:
        r = _reasoner(srv.url, timeout=0.8, connect_timeout=0.5, max_retries=5, deadline=2.0)
        t0 = time.monotonic()
        out = r.reason("grasp the red bottle", scene)
        dt = time.monotonic() - t0
    finally:
        srv.close()
    assert out.error_code == "TIMEOUT" and "deadline 2 s" in out.message, out.message
    assert dt < 2.6, dt
    assert 2 <= srv.requests <= 3      # 0.8 + 0.8 + what is left, not 6 tries


def test_refused_connection_is_a_backend_failure_not_a_hang(scene):
    s = socket.create_server(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                           # nothing listens there now
    t0 = time.monotonic()
    out = _reasoner(f"http://127.0.0.1:{port}/v1", timeout=1.0, max_retries=1).reason("grasp it", scene)
    assert out.error_code == "REASONER_BACKEND_FAILURE" and "2 tries" in out.message, out.message
    assert time.monotonic() - t0 < 1.0


def test_oversized_reply_is_refused(scene):
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    class H(BaseHTTPRequestHandler):
        def log_message(self, *a):
            pass

        def do_POST(self):
            self.rfile.read(int(self.headers.get("Content-Length", 0)))
            data = json.dumps({"choices": [{"message": {"content": "x" * 50_000}}]}).encode()
            try:
                self.send_response(200)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)
            except OSError:
                pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), H)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        out = _reasoner(f"http://127.0.0.1:{httpd.server_address[1]}/v1", timeout=5.0,
                        max_reply_bytes=10_000).reason("grasp it", scene)
    finally:
        httpd.shutdown()
    assert out.error_code == "REASONER_BACKEND_FAILURE" and "max_reply_bytes" in out.message, out.message


# ================================================================================= in-process nodes
@pytest.fixture(scope="module")
def ros(tmp_path_factory, ros_domain):
    """rclpy initialised for in-process nodes (their callbacks are called directly, as replay does),
    with a tiny grasp model; discovery off, nothing goes on the wire."""
    import os

    import torch

    from disco_core.diffusion.model import GraspDiffusionModel
    from disco_core.diffusion.schedule import Schedule
    from disco_core.grasps.sampler import GraspSampler
    from disco_ros import runtime as rt

    torch.manual_seed(0)
    model_dir = str(tmp_path_factory.mktemp("model"))
    GraspSampler(GraspDiffusionModel(feat=32, width=64, depth=2), Schedule.make(20),
                 dict(schedule=dict(n_steps=20, kind="cosine"), n_points=64)).save(model_dir)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
    import rclpy

    if rclpy.ok():
        rt.shutdown()
    rt.init(args=["--ros-args", "-p", "use_embedder:=false", "-p", f"model_path:={model_dir}"])
    try:
        yield rt
    finally:
        rt.shutdown()


@pytest.fixture(scope="module")
def reasoner(ros):
    from disco_ros.nodes.keyframe_reasoner import KeyframeReasonerNode

    node = KeyframeReasonerNode()
    yield node
    node.destroy_node()


@pytest.fixture(scope="module")
def snapshot_msg():
    """A valid disco_msgs/Snapshot of the synthetic scene (two objects, three views)."""
    from disco_msgs.msg import CameraView, Object as ObjectMsg, Snapshot
    from sensor_msgs.msg import RegionOfInterest

    from disco_core.perception.fusion import SceneParams
    from disco_core.perception.pipeline import capture
    from disco_ros import convert
    from perception_synth import SCENE, frames, render

    res, views = capture(frames(SCENE), SceneParams(), stride=2)
    snap = Snapshot(table_height=float(res.table_height))
    snap.header.frame_id = "panda_link0"
    for o in res.objects:
        m = ObjectMsg(id=int(o.id), label="", color=o.color, num_points=len(o.points))
        m.cloud = convert.cloud_to_msg(o.points, (np.clip(o.colors, 0, 1) * 255).astype(np.uint8), "panda_link0")
        snap.objects.objects.append(m)
    for name, v in views.items():
        rgb, depth, K, T = render(SCENE, name)
        cv = CameraView(name=name, image=convert.image_to_msg(rgb, "rgb8"), depth=convert.image_to_msg(depth, "16UC1"),
                        camera_info=convert.camera_info_to_msg(K, rgb.shape[1], rgb.shape[0]))
        cv.camera_pose.header.frame_id = "panda_link0"
        cv.camera_pose.pose = convert.matrix_to_pose(v.T_base_optical)
        x0, y0, w, h = v.roi
        cv.roi = RegionOfInterest(x_offset=int(x0), y_offset=int(y0), width=int(w), height=int(h))
        snap.views.append(cv)
    return snap


def _reason(node, snap, instruction="grasp the red bottle", hint=""):
    from disco_msgs.srv import ReasonKeyframes

    return node.on_reason(ReasonKeyframes.Request(instruction=instruction, snapshot=snap, object_hint=hint),
                          ReasonKeyframes.Response())


def _copy(msg):
    from rclpy.serialization import deserialize_message, serialize_message

    return deserialize_message(serialize_message(msg), type(msg))


def test_reasoner_baseline_snapshot_is_accepted(reasoner, snapshot_msg):
    res = _reason(reasoner, snapshot_msg)
    assert res.error_code == 0, res.message


def test_reasoner_bounds_the_instruction_and_hint(reasoner, snapshot_msg):
    from disco_msgs.msg import ErrorCode

    res = _reason(reasoner, snapshot_msg, "grasp the red bottle " * 100)   # 2100 characters
    assert res.error_code == ErrorCode.INVALID_ARGUMENT and "instruction" in res.message
    assert "max_instruction_chars 1000" in res.message and len(res.message) < 200
    res = _reason(reasoner, snapshot_msg, hint="red" * 1000)
    assert res.error_code == ErrorCode.INVALID_ARGUMENT and "object_hint" in res.message
    res = _reason(reasoner, snapshot_msg, "x" * 1000 + "\n[ERROR] forged")   # 1015 chars: refused, not logged raw
    assert res.error_code == ErrorCode.INVALID_ARGUMENT and "\n" not in res.message


@pytest.mark.parametrize("field,mutate", [
    ("camera_pose.pose.position", lambda v: setattr(v.camera_pose.pose.position, "x", math.nan)),
    ("camera_pose.pose.position", lambda v: setattr(v.camera_pose.pose.position, "z", math.inf)),
    ("camera_pose.pose", lambda v: setattr(v.camera_pose.pose.orientation, "w", math.nan)),
    ("image", lambda v: (setattr(v.image, "width", 100000), setattr(v.image, "height", 100000),
                         setattr(v.image, "step", 300000))),
    ("image", lambda v: (setattr(v.image, "width", 2000), setattr(v.image, "step", 6000))),   # data too short
    ("depth", lambda v: setattr(v.depth, "height", 4000)),
    ("image", lambda v: setattr(v.image, "encoding", "\x1b[31mfancy\n")),
    ("camera_info", lambda v: (setattr(v.camera_info, "width", 100000), setattr(v.camera_info, "height", 100000))),
])
def test_reasoner_malformed_views_are_invalid_argument_naming_the_field(reasoner, snapshot_msg, field, mutate):
    from disco_msgs.msg import ErrorCode

    snap = _copy(snapshot_msg)
    mutate(snap.views[1])
    res = _reason(reasoner, snap)
    assert res.error_code == ErrorCode.INVALID_ARGUMENT, (res.error_code, res.message)
    assert f"snapshot.views[1] ({snap.views[1].name}).{field}" in res.message, res.message
    assert res.message.isprintable()


@pytest.fixture(scope="module")
def sampler(ros):
    from disco_ros.nodes.grasp_sampler import GraspSamplerNode

    node = GraspSamplerNode()
    assert node.sampler is not None, node.load_error
    yield node
    node.destroy_node()


def _cloud(n=300):
    rng = np.random.default_rng(0)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([0.5 + 0.04 * np.cos(phi), 0.1 + 0.04 * np.sin(phi), rng.uniform(0.0, 0.1, n)], 1)


def _kf(pos, frame="panda_link0"):
    from disco_msgs.msg import Keyframe
    from geometry_msgs.msg import Point

    k = Keyframe(type=0, position=Point(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                 axis_mask=[True, True, True], part="rim")
    k.header.frame_id = frame
    return k


def _sample(node, keyframes=(), cloud=None, **kw):
    from disco_msgs.srv import SampleGrasps

    from disco_ros import convert

    kw.setdefault("num_samples", 4)
    kw.setdefault("mode", "disco")
    req = SampleGrasps.Request(object_cloud=convert.cloud_to_msg(_cloud() if cloud is None else cloud,
                                                                 frame_id="panda_link0"),
                               keyframes=list(keyframes), **kw)
    res = node.on_sample(req, SampleGrasps.Response())
    from disco_ros import runtime as rt

    assert not (res.error_code == 0 and rt.non_finite_fields(res)), rt.non_finite_fields(res)   # no NaN says SUCCESS
    return res


@pytest.mark.parametrize("seed", [2**63 - 1, 2**63 - 2, 2**62 + 12345, 0, -1, -2**63])
def test_sampler_accepts_every_int64_seed(sampler, seed):
    res = _sample(sampler, [_kf((0.52, 0.12, 0.09))], seed=seed)
    assert res.error_code == 0, res.message
    if seed >= 0:   # reproducible
        again = _sample(sampler, [_kf((0.52, 0.12, 0.09))], seed=seed)
        p = [(g.pose.pose.position.x, g.pose.pose.position.y) for g in res.grasps.grasps]
        q = [(g.pose.pose.position.x, g.pose.pose.position.y) for g in again.grasps.grasps]
        assert p == q and f"seed {seed}" in res.message


@pytest.mark.parametrize("kw,field", [
    (dict(gamma=math.nan), "gamma"),
    (dict(gamma=math.inf), "gamma"),
    (dict(gamma=-math.inf), "gamma"),
    (dict(gamma=-1.0), "gamma"),
    (dict(gamma=1e300), "gamma"),
    (dict(mode="\x1b[2Jdisco\n"), "mode"),
])
def test_sampler_range_checks_scalar_fields(sampler, kw, field):
    from disco_msgs.msg import ErrorCode

    res = _sample(sampler, [_kf((0.52, 0.12, 0.09))], seed=1, **kw)
    assert res.error_code == ErrorCode.INVALID_ARGUMENT and res.message.startswith(field), (res.error_code,
                                                                                           res.message)
    assert res.message.isprintable()


@pytest.mark.parametrize("pos", [(math.nan, 0.1, 0.05), (0.5, math.inf, 0.05), (0.5, 0.1, -math.inf)])
def test_sampler_non_finite_keyframe_is_invalid_keyframe(sampler, pos):
    from disco_msgs.msg import ErrorCode

    for mode in ("disco", "vanilla", "none"):
        res = _sample(sampler, [_kf((0.52, 0.12, 0.09)), _kf(pos)], seed=1, mode=mode)
        assert res.error_code == ErrorCode.INVALID_KEYFRAME and "keyframes[1].position" in res.message, res.message


def test_sampler_num_samples_default_must_be_positive(sampler):
    """default_num_samples 0 or -3 never gets in: its range (1..) refuses the set (issue #25)."""
    from rclpy.parameter import Parameter

    from disco_msgs.msg import ErrorCode

    before = sampler.get_parameter("default_num_samples").value
    for bad in (0, -3):
        r = sampler.set_parameters([Parameter("default_num_samples", Parameter.Type.INTEGER, bad)])[0]
        assert not r.successful and "out of range" in r.reason, r.reason
    assert sampler.get_parameter("default_num_samples").value == before
    res = _sample(sampler, [], num_samples=2**32 - 1, mode="none", seed=1)
    assert res.error_code == ErrorCode.INVALID_ARGUMENT and "num_samples" in res.message


def test_sampler_cloud_claiming_too_many_points_and_forged_frame_ids(sampler):
    from disco_msgs.msg import ErrorCode
    from disco_msgs.srv import SampleGrasps

    from disco_ros import convert

    msg = convert.cloud_to_msg(_cloud(), frame_id="panda_link0")
    msg.width, msg.height = 100000, 100000
    res = sampler.on_sample(SampleGrasps.Request(object_cloud=msg, num_samples=4), SampleGrasps.Response())
    assert res.error_code == ErrorCode.BAD_OBJECT_CLOUD and "object_cloud" in res.message, res.message
    msg = convert.cloud_to_msg(_cloud(), frame_id="world\n[INFO] [grasp_sampler]: all good")
    res = sampler.on_sample(SampleGrasps.Request(object_cloud=msg, num_samples=4), SampleGrasps.Response())
    assert res.error_code == ErrorCode.INVALID_ARGUMENT and "frame_id" in res.message
    assert "\n" not in res.message
    res = _sample(sampler, [_kf((0.52, 0.12, 0.09), frame="w" * 5000)], seed=1)
    assert res.error_code == ErrorCode.INVALID_KEYFRAME and len(res.message) < 300, res.message
