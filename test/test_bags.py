"""Bags: the MCAP reader/writer (round trip, truncation and corruption named by byte offset), the
RIHS01 type hashes rosidl generated in every connection (written, and recorded by `disco record`
from a live publisher process, equal to what the publisher announces), a bag recorded before the
move to rclpy still replaying, and record -> replay on a live sim cell: replay gives the same
keyframes as the live reasoner for the same camera snapshot, one record per snapshot, a PNG, and a
clear error for a truncated bag."""
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import PY, ROOT, Cell, wait_for  # noqa: E402

FIXTURE = ROOT / "test" / "fixtures" / "bags" / "pre_rclpy"
HASHED = ("std_msgs/msg/String", "sensor_msgs/msg/PointCloud2", "disco_msgs/msg/CellStatus")


def rosidl_hash(typename: str) -> str:
    """The hash rosidl_generator_type_description wrote into the installed type description."""
    pkg, kind, name = typename.split("/")
    d = json.loads((Path(sys.prefix) / "share" / pkg / kind / f"{name}.json").read_text())
    (h,) = [x["hash_string"] for x in d["type_hashes"] if x["type_name"] == typename]
    assert h.startswith("RIHS01_") and len(h) == 7 + 64
    return h


@pytest.fixture(scope="module")
def ros_node(ros_domain):
    from rclpy.node import Node

    from disco_ros import runtime as rt

    rt.init(args=[])
    node = Node("test_bags_observer")
    rt.background_spin(node)
    yield node
    node.destroy_node()
    rt.shutdown()


def _write_strings(path, n=50):
    from disco_ros import runtime as rt
    from disco_ros.bags import BagWriter

    S = rt.get_interface("std_msgs/msg/String")
    with BagWriter(path) as w:
        for i in range(n):
            w.write_msg("/chatter", S(data=f"message {i} " + "x" * 500), 1_000_000_000 + i * 10_000_000)
            if i % 10 == 0:
                w.write_msg("/tf_static", rt.get_interface("tf2_msgs/msg/TFMessage")(), 1_000_000_000 + i, latched=True)


def test_round_trip_keeps_order_types_times(tmp_path):
    from disco_ros.bags import bag_topics, deserialize, read_messages

    _write_strings(tmp_path / "b")
    msgs = list(read_messages(tmp_path / "b"))
    chat = [m for m in msgs if m.topic == "/chatter"]
    assert len(chat) == 50 and len(msgs) == 55
    assert [deserialize(m).data.split()[1] for m in chat] == [str(i) for i in range(50)]
    assert [m.log_time for m in chat] == [1_000_000_000 + i * 10_000_000 for i in range(50)]
    assert bag_topics(tmp_path / "b") == {"/chatter": "std_msgs/msg/String", "/tf_static": "tf2_msgs/msg/TFMessage"}
    assert "transient_local" in (tmp_path / "b" / "metadata.yaml").read_text().lower() or \
        "durability: 1" in (tmp_path / "b" / "metadata.yaml").read_text()


def test_written_connections_carry_the_rosidl_type_hashes(tmp_path):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from disco_ros import runtime as rt
    from disco_ros.bags import BagWriter, bag_connections, deserialize, read_messages

    S, PC, CS = (rt.get_interface(t) for t in HASHED)
    cloud = PC(height=1, width=3, point_step=4, row_step=12, data=bytes(range(12)), is_dense=True)
    with BagWriter(tmp_path / "b") as w:
        w.write_msg("/s", S(data="hi"), 1)
        w.write_msg("/pc", cloud, 2)
        w.write_msg("/st", CS(state="idle", error_code=3), 3)
    conns = bag_connections(tmp_path / "b")
    assert {t: c["type"] for t, c in conns.items()} == {"/s": HASHED[0], "/pc": HASHED[1], "/st": HASHED[2]}
    for c in conns.values():
        assert c["type_description_hash"] == rosidl_hash(c["type"])
    got = {m.topic: deserialize(m) for m in read_messages(tmp_path / "b")}
    assert got["/s"].data == "hi" and bytes(got["/pc"].data) == bytes(range(12)) and got["/st"].error_code == 3
    # the message definitions in the bag describe the same types: a reader that rebuilds the types
    # from them (rosbags) computes the same RIHS01 hash
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "b") as r:
        for c in r.connections:
            store = get_typestore(Stores.EMPTY)
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
            assert store.hash_rihs01(c.msgtype) == rosidl_hash(c.msgtype) == c.digest


TALKER = """
import sys
from rclpy.node import Node
from disco_ros import runtime as rt
from std_msgs.msg import String
from sensor_msgs.msg import PointCloud2, PointField
from disco_msgs.msg import CellStatus

rt.init(args=sys.argv)
node = Node("bag_talker")
pubs = [node.create_publisher(String, "/bag_test/chatter", 10),
        node.create_publisher(PointCloud2, "/bag_test/cloud", 10),
        node.create_publisher(CellStatus, "/bag_test/status", 10)]
k = [0]
def tick():
    k[0] += 1
    pubs[0].publish(String(data=f"hello {k[0]}"))
    pubs[1].publish(PointCloud2(height=1, width=k[0], point_step=4, row_step=4 * k[0], is_dense=True,
                                fields=[PointField(name="x", offset=0, datatype=7, count=1)],
                                data=bytes([k[0] % 256]) * (4 * k[0])))
    pubs[2].publish(CellStatus(state="execute", error_code=k[0]))
node.create_timer(0.1, tick)
print("READY", flush=True)
rt.spin(node)
node.destroy_node()
rt.shutdown()
"""


def test_record_from_a_live_publisher_writes_the_hashes_it_announces(ros_node, start_node, tmp_path):
    from disco_ros.bags import bag_connections, deserialize, read_messages

    script = tmp_path / "talker.py"
    script.write_text(TALKER)
    talker = start_node(str(script))
    assert talker.wait_for_output("READY", 30), talker.output()
    topics = {"/bag_test/chatter": HASHED[0], "/bag_test/cloud": HASHED[1], "/bag_test/status": HASHED[2]}
    announced = wait_for(lambda: {t: str(i[0].topic_type_hash) for t in topics
                                  if (i := ros_node.get_publishers_info_by_topic(t))} if all(
        ros_node.get_publishers_info_by_topic(t) for t in topics) else None, 20)
    assert announced, "the talker's publishers never appeared in the graph"
    bag = tmp_path / "rec"
    cmd = [PY, "-m", "disco_ros", "record", str(bag), "--cameras", "", "--duration", "60", "--max-messages", "60"]
    for t, typ in topics.items():
        cmd += ["--topic", f"{t}:{typ}"]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "warning" not in r.stdout, r.stdout
    conns = bag_connections(bag)
    for t, typ in topics.items():
        assert conns[t]["type"] == typ
        # rosidl's hash == the one in the bag == the one the live publisher announces over DDS
        assert conns[t]["type_description_hash"] == rosidl_hash(typ) == announced[t], (t, conns[t], announced[t])
        assert conns[t]["message_count"] >= 10, (t, conns[t], r.stdout, r.stderr[-3000:], talker.output()[-2000:])
    msgs = [m for m in read_messages(bag) if m.topic in topics]
    by = {t: [deserialize(m) for m in msgs if m.topic == t] for t in topics}
    ks = [int(s.data.split()[1]) for s in by["/bag_test/chatter"]]
    assert ks == sorted(ks) and len(ks) >= 10
    for c in by["/bag_test/cloud"]:           # the raw CDR went in unchanged
        assert len(c.data) == 4 * c.width and set(bytes(c.data)) == {c.width % 256}
        assert c.fields[0].name == "x"
    assert all(s.state == "execute" for s in by["/bag_test/status"])
    times = [m.log_time for m in msgs]
    assert times == sorted(times) and abs(times[-1] * 1e-9 - time.time()) < 60


def _stride1_config(tmp_path):
    cfg = tmp_path / "config"
    shutil.copytree(ROOT / "config", cfg)
    f = cfg / "capture.yaml"
    text = f.read_text()
    assert "    stride: 2" in text
    f.write_text(text.replace("    stride: 2", "    stride: 1"))     # the fixture's images are 160x120
    return cfg


def test_a_bag_recorded_before_rclpy_still_replays(tmp_path):
    """test/fixtures/bags/pre_rclpy was written in the old recorder's layout (rosbags typestore)."""
    from disco_ros.bags import bag_connections, deserialize, read_messages

    msgs = list(read_messages(FIXTURE))
    assert [deserialize(m).data for m in msgs if m.topic == "/chatter"] == [f"pre-rclpy message {i}" for i in range(5)]
    assert [deserialize(m).message for m in msgs if m.topic == "/disco/status"] == ["set 0", "set 1"]
    for c in bag_connections(FIXTURE).values():     # the old bag's hashes agree with rosidl's
        assert c["type_description_hash"] == rosidl_hash(c["type"])
    out = tmp_path / "out"
    r = subprocess.run([PY, "-m", "disco_ros", "replay", str(FIXTURE), "--instruction", "grasp the red bottle",
                        "--no-sample", "--out", str(out), "--config-dir", str(_stride1_config(tmp_path))],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    recs = [(m.log_time, deserialize(m)) for m in read_messages(out) if m.topic == "/disco/replay/result"]
    assert [t for t, _ in recs] == [1_000_000_000, 1_500_000_000]
    for _t, rec in recs:
        assert rec.error_code == 0, rec.message
        assert rec.target.label or rec.target.id
        kf, *rest = rec.keyframes       # a bottle held across also gets its approach from the robot's side
        assert kf.type == kf.TYPE_POSITION and all(k.type == k.TYPE_APPROACH for k in rest), rec.keyframes
        assert np.allclose([kf.position.x, kf.position.y], [0.55, -0.10], atol=0.05)   # the red bottle
    for t, c in bag_connections(out).items():
        assert c["type_description_hash"] == rosidl_hash(c["type"]), t
    assert (tmp_path / "out.png").stat().st_size > 10_000


def test_truncated_and_corrupt_bags_name_the_position(tmp_path):
    from disco_ros.bags import BagError, read_messages

    _write_strings(tmp_path / "b")
    f = next((tmp_path / "b").glob("*.mcap"))
    data = f.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    got = []
    with pytest.raises(BagError) as e:
        for m in read_messages(cut):
            got.append(m)
    assert "truncated at byte" in str(e.value) and f"after {len(got)} messages" in str(e.value)
    assert 10 < len(got) < 55          # the messages before the cut are kept
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a bag at all")
    with pytest.raises(BagError, match="bad magic at byte 0"):
        list(read_messages(bad))
    # a record length pointing past the end of the file
    corrupt = bytearray(data)
    i = 8 + 9 + int.from_bytes(data[9:17], "little")       # record after the header
    corrupt[i + 1:i + 9] = (2**40).to_bytes(8, "little")
    (tmp_path / "c.mcap").write_bytes(bytes(corrupt))
    with pytest.raises(BagError, match=f"at byte {i}"):
        list(read_messages(tmp_path / "c.mcap"))
    with pytest.raises(BagError, match="no such bag"):
        list(read_messages(tmp_path / "missing"))


@pytest.mark.slow
def test_record_then_replay_gives_live_keyframes(ros_node, tmp_path):
    from disco_ros.bags import deserialize, read_messages

    cell = Cell(tmp_path)
    cell.env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]     # the cell joins this module's domain
    env = cell.env
    try:
        cell.node("sim_bridge", "sim_bridge.node", param_file="config/sim_bridge.yaml", params=["seed:=4"])
        cell.node("capture", "disco_ros.nodes.capture", param_file="config/capture.yaml")
        cell.node("keyframe_reasoner", "disco_ros.nodes.keyframe_reasoner", param_file="config/keyframe_reasoner.yaml")
        from disco_ros import runtime as rt

        node = ros_node
        Capture = rt.get_interface("disco_msgs/srv/Capture")
        Reason = rt.get_interface("disco_msgs/srv/ReasonKeyframes")
        cap = node.create_client(Capture, "/capture/capture")
        rea = node.create_client(Reason, "/keyframe_reasoner/reason")
        assert cap.wait_for_service(timeout_sec=120) and rea.wait_for_service(timeout_sec=120)
        def capture_ok():
            c = rt.call_service(cap, Capture.Request(include_images=False), timeout_sec=60)
            return c if c.error_code == 0 else None

        Reset = rt.get_interface("disco_msgs/srv/ResetScene")
        reset = node.create_client(Reset, "/sim_bridge/reset_scene")
        assert reset.wait_for_service(timeout_sec=120), cell.log("sim_bridge")[-2000:]
        r = rt.call_service(reset, Reset.Request(seed=4, scene_spec='{"families": ["mug"]}'), timeout_sec=60)
        assert r.success, r.message
        assert wait_for(capture_ok, 180, 1.0), ("the capture node never produced a snapshot",
                                                cell.log("capture")[-2000:], cell.log("sim_bridge")[-2000:])
        bag = tmp_path / "run"
        rec = subprocess.Popen([PY, "-m", "disco_ros", "record", str(bag), "--duration", "30"], cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        first = rec.stdout.readline()          # printed once its subscriptions exist
        assert first.startswith("recording"), first + rec.stdout.read()
        time.sleep(3.0)                        # ... and have matched the cell's publishers
        instruction = "grasp the mug by the handle"
        stamp_ns_of = lambda c: c.snapshot.header.stamp.sec * 1_000_000_000 + c.snapshot.header.stamp.nanosec  # noqa: E731
        # the live snapshot must be of frames the recorder got: newer than the newest one now
        # (max_age is generous: on a loaded machine the sim renders a camera set every few seconds)
        c0 = rt.call_service(cap, Capture.Request(include_images=False, max_age=1e9), timeout_sec=60)
        assert c0.error_code == 0, c0.message
        live = None
        msgs = []
        t_end = time.time() + 20
        while time.time() < t_end:
            c = rt.call_service(cap, Capture.Request(include_images=False, max_age=30.0), timeout_sec=60)
            if c.error_code == 0 and stamp_ns_of(c) > stamp_ns_of(c0):
                r = rt.call_service(rea, Reason.Request(instruction=instruction, snapshot=c.snapshot), timeout_sec=90)
                live = (c.snapshot.header.stamp, r)
                break
            msgs.append(c.message)
            time.sleep(0.5)
        out, _ = rec.communicate(timeout=120)
        out = first + out
        assert rec.returncode == 0, out
        assert live is not None, msgs
        assert live[1].error_code == 0, live[1].message
    finally:
        cell.stop()
    stamp_ns = live[0].sec * 1_000_000_000 + live[0].nanosec
    # offline: no cell (replay's nodes discover nothing)
    env2 = dict(os.environ)
    r = subprocess.run([PY, "-m", "disco_ros", "replay", str(bag), "--instruction", instruction, "--no-sample",
                        "--out", str(tmp_path / "out")], cwd=ROOT, env=env2, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "out.png").stat().st_size > 10_000
    recs = [(m.log_time, deserialize(m)) for m in read_messages(tmp_path / "out") if m.topic == "/disco/replay/result"]
    markers = [m for m in read_messages(tmp_path / "out") if m.topic == "/disco/markers"]
    n_sets = sum(1 for x in recs if x[1].stage != "incomplete")
    assert n_sets >= 2 and len(markers) == n_sets
    assert all(t == x.header.stamp.sec * 1_000_000_000 + x.header.stamp.nanosec for t, x in recs if x.stage != "incomplete")
    same = [x for t, x in recs if t == stamp_ns]
    assert len(same) == 1, (stamp_ns, [t for t, _ in recs])
    rep = same[0]
    assert rep.error_code == 0, rep.message
    lk, rk = live[1].keyframes, rep.keyframes
    assert len(lk) == len(rk) >= 1
    for a, b in zip(lk, rk):
        assert a.part == b.part
        # the live capture node reuses the table plane it fitted on earlier frames (PlaneCache,
        # docs/perception.md), the replay fits its own on the bag's first frames: the keyframes agree
        # to that fit's noise (0.2 mm seen), not bit for bit
        assert np.allclose([a.position.x, a.position.y, a.position.z], [b.position.x, b.position.y, b.position.z], atol=1e-3)
    assert rep.target.id == live[1].target.id
    # a truncated copy: the snapshots before the cut still replay, then an error record naming the byte
    f = next(bag.glob("*.mcap"))
    (tmp_path / "cut").mkdir()
    data = f.read_bytes()
    (tmp_path / "cut" / "cut.mcap").write_bytes(data[: int(len(data) * 0.8)])
    r = subprocess.run([PY, "-m", "disco_ros", "replay", str(tmp_path / "cut"), "--instruction", instruction,
                        "--no-sample", "--out", str(tmp_path / "out_cut")], cwd=ROOT, env=env2,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 1
    assert "truncated at byte" in r.stdout
    recs_cut = [deserialize(m) for m in read_messages(tmp_path / "out_cut") if m.topic == "/disco/replay/result"]
    assert recs_cut[-1].stage == "read" and "truncated at byte" in recs_cut[-1].message
    assert any(x.error_code == 0 for x in recs_cut)
