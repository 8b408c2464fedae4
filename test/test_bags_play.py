"""`disco play BAG` publishes a bag's messages onto live topics through rclpy, in order, at the bag's
pace; a bag recorded before the move to rclpy plays too, and what it plays `disco record` records
again (raw rclpy subscriptions) into a bag that replays to the same keyframes."""
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from conftest import REPO_ROOT

FIXTURE = REPO_ROOT / "test" / "fixtures" / "bags" / "pre_rclpy"


@pytest.fixture(scope="module")
def listener(ros_domain):
    from rclpy.node import Node

    from disco_ros import runtime as rt

    rt.init(args=[])
    node = Node("play_listener")
    rt.background_spin(node)
    yield rt, node
    node.destroy_node()
    rt.shutdown()


def test_play_publishes_every_message_in_order_at_the_bag_pace(listener, tmp_path):
    from disco_ros.bags import BagWriter

    rt, node = listener
    String = rt.get_interface("std_msgs/msg/String")
    spacing_s, count, rate = 0.2, 6, 2.0
    bag = tmp_path / "strings"
    with BagWriter(bag) as w:
        for k in range(count):
            w.write_msg("/play_test/chatter", String(data=f"msg {k}"), t_ns=10**9 + int(k * spacing_s * 1e9))

    got, arrivals, done = [], [], threading.Event()

    def on_msg(m):
        got.append(m.data)
        arrivals.append(time.monotonic())
        if len(got) == count:
            done.set()

    node.create_subscription(String, "/play_test/chatter", on_msg, 10)
    # the listener is known to exist: wait for it to be matched, however long discovery takes
    out = subprocess.run([sys.executable, "-m", "disco_ros", "play", str(bag), "--rate", str(rate),
                          "--start-delay", "0.5", "--wait-for-subscribers", "1"], cwd=REPO_ROOT,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"played {count} messages on 1 topics" in out.stdout
    assert done.wait(10), f"received {got}"
    assert got == [f"msg {k}" for k in range(count)]
    # playback sleeps until each message's scheduled time, so it can never run ahead of the bag
    assert arrivals[-1] - arrivals[0] >= 0.9 * (count - 1) * spacing_s / rate


def test_play_of_a_pre_rclpy_bag_reaches_live_subscribers(listener):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    rt, node = listener
    String, Status, Image, TF = (rt.get_interface(t) for t in (
        "std_msgs/msg/String", "disco_msgs/msg/CellStatus", "sensor_msgs/msg/Image", "tf2_msgs/msg/TFMessage"))
    got = {"chatter": [], "status": [], "image": [], "tf": []}
    node.create_subscription(String, "/chatter", lambda m: got["chatter"].append(m.data), 10)
    node.create_subscription(Status, "/disco/status", lambda m: got["status"].append(m.message), 10)
    node.create_subscription(Image, "/front/color/image_raw", lambda m: got["image"].append(m), 10)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(TF, "/tf_static", lambda m: got["tf"].append(m), latched)
    out = subprocess.run([sys.executable, "-m", "disco_ros", "play", str(FIXTURE), "--rate", "4",
                          "--start-delay", "4"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "played 26 messages on 12 topics" in out.stdout, out.stdout
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and len(got["chatter"]) < 5:
        time.sleep(0.05)
    assert got["chatter"] == [f"pre-rclpy message {i}" for i in range(5)]
    assert got["status"] == ["set 0", "set 1"]
    assert [(m.width, m.height, m.encoding, m.header.stamp.sec, m.header.stamp.nanosec) for m in got["image"]] == \
        [(160, 120, "rgb8", 1, 0), (160, 120, "rgb8", 1, 500_000_000)]
    assert len(np.asarray(got["image"][0].data)) == 160 * 120 * 3
    assert [t.child_frame_id for t in got["tf"][0].transforms] == [f"{c}_color_optical_frame" for c in ("front", "left", "top")]


def test_play_a_pre_rclpy_bag_into_record_then_replay_gives_the_same_keyframes(listener, tmp_path):
    """disco play (old bag) -> disco record (raw rclpy subscriptions) -> disco replay: the new bag
    holds the same camera frames, so its snapshots reason to the same keyframes as the old bag's."""
    from disco_ros.bags import bag_connections, deserialize, read_messages, type_hash

    cfg = tmp_path / "config"
    shutil.copytree(REPO_ROOT / "config", cfg)
    (cfg / "capture.yaml").write_text((cfg / "capture.yaml").read_text().replace("    stride: 2", "    stride: 1"))
    bag = tmp_path / "rec"
    rec = subprocess.Popen([sys.executable, "-m", "disco_ros", "record", str(bag), "--duration", "30",
                            "--max-messages", "19"], cwd=REPO_ROOT, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    try:
        # the recorder's subscriptions exist once it says "recording"; play then waits until each
        # played topic has matched one (a recorder still importing when play starts lost the
        # first frames on a loaded machine)
        import select

        ready, _, _ = select.select([rec.stdout], [], [], 90)
        first = rec.stdout.readline() if ready else ""
        assert first.startswith("recording"), first
        out = subprocess.run([sys.executable, "-m", "disco_ros", "play", str(FIXTURE), "--rate", "0.5",
                              "--start-delay", "1", "--wait-for-subscribers", "1", "--topics", ",".join(
                                  f"/{c}/{s}" for c in ("front", "left", "top") for s in (
                                      "color/image_raw", "aligned_depth_to_color/image_raw", "color/camera_info")) +
                              ",/tf_static"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stdout + out.stderr
        text, _ = rec.communicate(timeout=60)
        text = first + text
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, text
    assert "wrote 19 messages" in text, text            # 2 x 9 camera messages + /tf_static, then it stops
    conns = bag_connections(bag)
    assert conns["/front/color/image_raw"]["type_description_hash"] == type_hash("sensor_msgs/msg/Image")
    assert "transient_local" in str(conns["/tf_static"]["qos"]).lower() or "durability: 1" in str(conns["/tf_static"]["qos"])

    def replay(src, name):
        o = tmp_path / name
        r = subprocess.run([sys.executable, "-m", "disco_ros", "replay", str(src), "--instruction",
                            "grasp the red bottle", "--no-sample", "--out", str(o), "--config-dir", str(cfg)],
                           cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        return [deserialize(m) for m in read_messages(o) if m.topic == "/disco/replay/result"]

    old, new = replay(FIXTURE, "old_out"), replay(bag, "new_out")
    assert len(old) == len(new) == 2
    for a, b in zip(old, new):
        assert a.error_code == b.error_code == 0, (a.message, b.message)
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == (b.header.stamp.sec, b.header.stamp.nanosec)
        assert [(k.part, k.position.x, k.position.y, k.position.z) for k in a.keyframes] == \
            [(k.part, k.position.x, k.position.y, k.position.z) for k in b.keyframes]


def test_play_of_a_damaged_bag_names_the_position(tmp_path):
    bag = tmp_path / "broken.mcap"
    bag.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 40)
    out = subprocess.run([sys.executable, "-m", "disco_ros", "play", str(bag), "--start-delay", "0"],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "truncated at byte" in out.stdout and "played 0 messages" in out.stdout
