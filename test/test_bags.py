"""Bags: the MCAP reader/writer (round trip, truncation and corruption named by byte offset), and
record -> replay on a live sim cell: replay gives the same keyframes as the live reasoner for the
same camera snapshot, one record per snapshot, a PNG, and a clear error for a truncated bag."""
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import PY, ROOT, Cell, wait_for  # noqa: E402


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
def test_record_then_replay_gives_live_keyframes(tmp_path):
    from disco_ros.bags import deserialize, read_messages

    cell = Cell(tmp_path)
    env = cell.env
    os.environ["ZENOH_CONFIG_OVERRIDE"] = env["ZENOH_CONFIG_OVERRIDE"]
    try:
        cell.node("sim_bridge", "sim_bridge.node", param_file="config/sim_bridge.yaml", params=["seed:=4"])
        cell.node("capture", "disco_ros.nodes.capture", param_file="config/capture.yaml")
        cell.node("keyframe_reasoner", "disco_ros.nodes.keyframe_reasoner", param_file="config/keyframe_reasoner.yaml")
        from disco_ros import runtime as rt

        rt.init(args=[])
        node = rt.Node("test_bags_client")
        import threading

        threading.Thread(target=rt.spin, args=(node,), daemon=True).start()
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
        rec = subprocess.Popen([PY, "-m", "disco_ros", "record", str(bag), "--duration", "14"], cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(4.0)
        instruction = "grasp the mug by the handle"
        live = None
        msgs = []
        for _ in range(10):
            c = rt.call_service(cap, Capture.Request(include_images=False), timeout_sec=60)
            if c.error_code == 0:
                r = rt.call_service(rea, Reason.Request(instruction=instruction, snapshot=c.snapshot), timeout_sec=90)
                live = (c.snapshot.header.stamp, r)
                break
            msgs.append(c.message)
            time.sleep(1.0)
        out, _ = rec.communicate(timeout=120)
        assert rec.returncode == 0, out
        assert live is not None, msgs
        assert live[1].error_code == 0, live[1].message
        rt.shutdown()
    finally:
        cell.stop()
    stamp_ns = live[0].sec * 1_000_000_000 + live[0].nanosec
    # offline: no router, no cell
    env2 = {k: v for k, v in os.environ.items() if k != "ZENOH_CONFIG_OVERRIDE"}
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
        assert np.allclose([a.position.x, a.position.y, a.position.z], [b.position.x, b.position.y, b.position.z], atol=1e-9)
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
