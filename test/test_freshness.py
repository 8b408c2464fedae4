"""Camera freshness heals itself: clock jumps back, future-stamped bursts, scene resets.

Unit level: disco_core.perception.sync.ApproximateSync. Node level: the capture node as its own
process (use_sim_time) fed by this file run as a script,

    python test/test_freshness.py feeder CONTROL.json

an rclpy publisher of /clock, three synthetic RGB-D cameras (test/perception_synth.py), their
camera_info and /tf_static, whose clock and stamps the test steers through CONTROL.json.
"""
from __future__ import annotations

import json
import math
import os
import sys
import threading
import time

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


# ================================================================================= unit level
def _sync(**kw):
    from disco_core.perception.sync import ApproximateSync

    return ApproximateSync(["a/color", "a/depth", "b/color"], slop=0.02, queue_size=5, **kw)


def _push_set(s, t, now=None, tag=None):
    return [s.push(st, t, (tag, t), now) for st in s.streams]


def test_stamps_jumping_back_reset_the_buffers():
    s = _sync()
    for t in range(100, 106):
        _push_set(s, t + 0.5)
    assert s.latest().stamp == 105.5
    _push_set(s, 0.1, tag="new")             # simulator restarted: its stamps start again near 0
    got = s.latest()
    assert got is not None and got.stamp == pytest.approx(0.1)
    assert all(item[0] == "new" for item in got.items.values())
    assert s.resets == 1 and "jumped back" in s.last_reset
    _push_set(s, 0.3, tag="new")
    assert s.latest().stamp == pytest.approx(0.3) and s.resets == 1


def test_bag_replay_loop_does_not_serve_the_first_pass():
    s = _sync()
    for loop in range(3):
        for k in range(20):
            _push_set(s, 10.0 + 0.1 * k, tag=loop)
        got = s.latest()
        assert got.stamp == pytest.approx(11.9)
        assert {item[0] for item in got.items.values()} == {loop}
    assert s.resets == 2


def test_node_clock_jumping_back_empties_the_buffers():
    s = _sync()
    for t in (50.0, 50.5, 51.0):
        _push_set(s, t, now=t + 0.01)
    assert s.latest().stamp == 51.0
    assert s.observe_clock(0.2) is True     # /clock restarted, no new frames yet
    assert s.latest() is None and sorted(s.missing()) == sorted(s.streams)
    assert "clock jumped back" in s.last_reset
    assert s.observe_clock(0.3) is False     # moving forward again is no jump
    _push_set(s, 0.25, now=0.3)
    assert s.latest().stamp == 0.25


def test_small_clock_jitter_is_no_jump():
    s = _sync(jump_threshold=1.0)
    _push_set(s, 10.0, now=10.0)
    s.observe_clock(9.5)                     # 0.5 s back: below the threshold
    s.push("a/color", 9.8, None, 9.6)        # a late frame, 0.2 s behind the stream's newest
    assert s.resets == 0 and s.latest() is not None


def test_future_stamped_frames_are_dropped_and_counted():
    from disco_core.perception.sync import ACCEPTED, DROPPED_FUTURE

    s = _sync(max_future=1.0)
    _push_set(s, 20.0, now=20.0, tag="ok")
    for k in range(10):                      # a burst stamped 1000 s ahead
        assert set(_push_set(s, 1020.0 + k, now=20.1 + 0.01 * k)) == {DROPPED_FUTURE}
    assert s.dropped_future == 30 and "30 future-stamped" in s.dropped_summary()
    assert s.latest().stamp == 20.0          # the burst never entered a buffer
    assert set(_push_set(s, 20.5, now=20.0)) == {ACCEPTED}   # within the tolerance
    assert s.latest().stamp == 20.5 and s.resets == 0


def test_future_burst_without_a_clock_heals_through_the_jump_rule():
    s = _sync()                              # max_future off, no clock: stamps only
    _push_set(s, 20.0)
    for k in range(5):
        _push_set(s, 1e6 + k, tag="future")
    for k in range(3):
        _push_set(s, 21.0 + 0.1 * k, tag="ok")
    got = s.latest()
    assert got.stamp == pytest.approx(21.2) and {i[0] for i in got.items.values()} == {"ok"}


def test_scene_reset_makes_older_frames_stale():
    from disco_core.perception.sync import ACCEPTED, DROPPED_BEFORE_RESET

    s = _sync()
    for t in (5.0, 5.2, 5.4):
        _push_set(s, t)
    s.reset(since=5.3)
    assert s.latest().stamp == 5.4 and all(len(q) == 1 for q in s.queues.values())
    s2 = _sync()
    for t in (5.0, 5.2):
        _push_set(s2, t)
    s2.reset(since=5.3)
    assert s2.latest() is None and sorted(s2.missing()) == sorted(s2.streams)
    assert set(_push_set(s2, 5.25)) == {DROPPED_BEFORE_RESET}   # rendered before the reset, arrived after
    assert set(_push_set(s2, 5.35)) == {ACCEPTED}
    assert s2.latest().stamp == 5.35 and s2.dropped_before_reset == 3
    _push_set(s2, 0.1)                       # then the simulator restarts: the floor goes too
    assert s2.latest().stamp == 0.1


def test_non_finite_stamps_are_dropped():
    s = _sync()
    assert s.push("a/color", math.nan, None) == "invalid"
    assert s.push("a/color", math.inf, None) == "invalid"
    assert s.missing() == s.streams and s.dropped_invalid == 2


# ================================================================================= node level
def feeder(control_path: str) -> int:
    """rclpy node: /clock at 20 Hz, three cameras at 5 Hz, /tf_static; steered by control_path:
    {"epoch": k, "t0": s} restarts the clock at t0 on a new epoch; "pause": no camera frames;
    a new "burst": "future" seconds of frames stamped 1000 s ahead; a new "scene_reset": publish one
    std_msgs/Header at the current sim time on /sim_bridge/scene_reset (acknowledged in CONTROL.json.ack)."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import TransformStamped
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import Header
    from tf2_msgs.msg import TFMessage

    sys.path.insert(0, HERE)
    import perception_synth as ps
    from disco_ros import convert
    from disco_ros import runtime as rt

    views = {c: ps.render(ps.SCENE, c) for c in ps.CAMS}

    class Feeder(Node):
        def __init__(self):
            super().__init__("freshness_feeder")
            latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                 reliability=ReliabilityPolicy.RELIABLE)
            self.pub_clock = self.create_publisher(Clock, "/clock", 10)
            self.pub_tf = self.create_publisher(TFMessage, "/tf_static", latched)
            self.pub_reset = self.create_publisher(Header, "/sim_bridge/scene_reset", QoSProfile(
                depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE))
            self.pubs = {c: (self.create_publisher(Image, f"/{c}/color/image_raw", qos_profile_sensor_data),
                             self.create_publisher(Image, f"/{c}/aligned_depth_to_color/image_raw",
                                                   qos_profile_sensor_data),
                             self.create_publisher(CameraInfo, f"/{c}/color/camera_info", qos_profile_sensor_data))
                         for c in views}
            tfs = []
            for c, (_, _, _, T) in views.items():
                t = TransformStamped()
                t.header.frame_id, t.child_frame_id = "panda_link0", f"{c}_color_optical_frame"
                t.transform = convert.matrix_to_transform(T)
                tfs.append(t)
            self.pub_tf.publish(TFMessage(transforms=tfs))
            self.epoch, self.base, self.start = -1, 100.0, time.monotonic()
            self.future_until, self.reset_epoch, self.burst, self.tick_n = 0.0, -1, 0, 0
            self.create_timer(0.05, self.tick)

        def control(self) -> dict:
            try:
                with open(control_path) as f:
                    return json.load(f)
            except (OSError, ValueError):
                return {}

        def tick(self):
            c = self.control()
            if int(c.get("epoch", 0)) != self.epoch:
                self.epoch = int(c.get("epoch", 0))
                self.base, self.start = float(c.get("t0", 100.0)), time.monotonic()
            if int(c.get("burst", 0)) != self.burst:
                self.burst = int(c.get("burst", 0))
                self.future_until = time.monotonic() + float(c.get("future", 1.0))
            sim = self.base + (time.monotonic() - self.start)
            ns = int(sim * 1e9)
            self.pub_clock.publish(Clock(clock=convert.stamp_from_ns(ns)))
            if int(c.get("scene_reset", -1)) != self.reset_epoch:
                self.reset_epoch = int(c.get("scene_reset", -1))
                self.pub_reset.publish(convert.make_header("panda_link0", ns))
                with open(control_path + ".ack", "w") as f:
                    json.dump({"scene_reset_stamp": sim}, f)
            self.tick_n += 1
            if c.get("pause") or self.tick_n % 4:
                return
            stamp_ns = ns + (int(1000e9) if time.monotonic() < self.future_until else 0)
            for cam, (rgb, depth, K, _) in views.items():
                frame = f"{cam}_color_optical_frame"
                pc, pd, pi = self.pubs[cam]
                pc.publish(convert.image_to_msg(rgb, "rgb8", frame, stamp_ns))
                pd.publish(convert.image_to_msg(depth, "16UC1", frame, stamp_ns))
                pi.publish(convert.camera_info_to_msg(K, ps.W, ps.H, frame, stamp_ns))

    rt.spin_node(Feeder, args=[])
    return 0


class Control:
    def __init__(self, path):
        self.path = str(path)
        self.state = {"epoch": 0, "t0": 100.0}
        self.write()

    def write(self, **kw):
        self.state.update(kw)
        tmp = self.path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(self.state, f)
        os.replace(tmp, self.path)


@pytest.fixture(scope="module")
def fed_capture(tmp_path_factory, ros_domain):
    import rclpy.node

    from conftest import start_node_process
    from disco_ros import runtime as rt

    control = Control(tmp_path_factory.mktemp("freshness") / "control.json")
    env = {"OMP_NUM_THREADS": "1"}
    feed = start_node_process(os.path.join(HERE, "test_freshness.py"), args=["feeder", control.path], env=env,
                              name="freshness_feeder")
    cap = start_node_process("disco_ros.nodes.capture", "-p", "use_sim_time:=true", "-p", "stride:=1",
                             "-p", "label_objects:=false", env=env, name="capture")
    if rclpy.ok():
        rt.shutdown()
    rt.init(args=[])
    client = rclpy.node.Node("freshness_test")
    threading.Thread(target=rt.spin, args=(client,), daemon=True).start()
    Capture = rt.get_interface("disco_msgs/srv/Capture")
    cli = client.create_client(Capture, "/capture/capture")
    assert cli.wait_for_service(timeout_sec=90.0), cap.output()[-3000:]

    def call(max_age=1.5):
        return rt.call_service(cli, Capture.Request(max_age=max_age), timeout_sec=30.0)

    try:
        yield call, control, cap, feed
    finally:
        client.destroy_node()
        rt.shutdown()
        cap.stop()
        feed.stop()


def _stamp(res) -> float:
    s = res.snapshot.header.stamp
    return s.sec + s.nanosec * 1e-9


def _until(call, pred, timeout):
    """Call Capture until pred(res); returns (res, [(code, stamp)] seen on the way)."""
    seen = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        res = call()
        seen.append((res.error_code, round(_stamp(res), 2), res.message[:120]))
        if pred(res):
            return res, seen
        time.sleep(0.25)
    return None, seen


def test_capture_recovers_from_clock_jump_and_future_burst_without_restart(fed_capture):
    call, control, cap, feed = fed_capture
    pid = cap.proc.pid
    ok = lambda res: res.error_code == 0  # noqa: E731
    res, seen = _until(call, ok, 90.0)
    assert res is not None, (seen[-5:], cap.output()[-3000:])
    assert _stamp(res) >= 100.0 and len(res.snapshot.objects.objects) == 2

    def new_timeline(t0, since):   # a stamp the feeder's clock, restarted at t0 at `since`, can have made
        return lambda r: ok(r) and t0 <= _stamp(r) <= t0 + (time.monotonic() - since) + 0.5

    # 1. the simulator restarts: /clock and the stamps start again at 0
    t1 = time.monotonic()
    control.write(epoch=1, t0=0.0)
    fresh = new_timeline(0.0, t1)
    res, seen = _until(call, fresh, 20.0)
    assert res is not None, ("never served fresh frames after the clock jumped back", seen[-8:])
    assert "reset" in res.message, res.message            # the buffer reset is reported
    assert cap.alive() and cap.proc.pid == pid             # no restart
    res = call()
    assert fresh(res), res.message

    # 2. a burst of frames stamped 1000 s in the future does not stick
    control.write(burst=1, future=1.5)
    time.sleep(1.0)
    res, seen = _until(call, lambda r: fresh(r) and "future" in r.message, 20.0)
    assert res is not None, ("future-stamped frames stuck", seen[-8:])
    assert not any(code == 0 and st > 500 for code, st, _ in seen), seen   # never served
    time.sleep(1.0)
    res = call()
    assert fresh(res), res.message

    # 3. the clock jumps back while no frames arrive: the old frames are stale, not served
    control.write(pause=True)
    time.sleep(0.5)
    t3 = time.monotonic()
    control.write(epoch=3, t0=0.0)
    time.sleep(1.0)
    res = call(max_age=100.0)                              # age alone would still accept them
    assert res.error_code == 11, (res.error_code, res.message)   # STALE_CAMERA_DATA
    assert "reset" in res.message, res.message
    control.write(pause=False)
    res, seen = _until(call, new_timeline(0.0, t3), 20.0)
    assert res is not None, ("no recovery after the paused clock jump", seen[-8:])

    # 4. a scene reset (std_msgs/Header on /sim_bridge/scene_reset): nothing older is served
    ack = control.path + ".ack"
    if os.path.exists(ack):
        os.remove(ack)
    control.write(scene_reset=1)
    deadline = time.monotonic() + 10
    while not os.path.exists(ack) and time.monotonic() < deadline:
        time.sleep(0.05)
    since = json.load(open(ack))["scene_reset_stamp"]
    time.sleep(0.3)                                        # the reset message reaching capture
    res, seen = _until(call, ok, 20.0)
    assert res is not None, seen[-8:]
    assert _stamp(res) >= since - 1e-6, (since, seen)
    assert cap.alive() and cap.proc.pid == pid and feed.alive()


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "feeder":
        sys.exit(feeder(sys.argv[2]))
    sys.exit(f"usage: {sys.argv[0]} feeder CONTROL.json")
