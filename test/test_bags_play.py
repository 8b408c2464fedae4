"""`disco play BAG` publishes a bag's messages onto live topics, in order, at the bag's pace."""
import subprocess
import sys
import threading
import time

import pytest

from conftest import REPO_ROOT


@pytest.fixture(scope="module")
def listener(zenoh_router):
    from disco_ros import runtime as rt

    if rt.ok():  # a context another module left open: start clean on the session router
        rt.shutdown()
    rt.init(args=[])
    node = rt.Node("play_listener")
    threading.Thread(target=rt.spin, args=(node,), daemon=True).start()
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
    out = subprocess.run([sys.executable, "-m", "disco_ros", "play", str(bag), "--rate", str(rate),
                          "--start-delay", "1.5"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"played {count} messages on 1 topics" in out.stdout
    assert done.wait(10), f"received {got}"
    assert got == [f"msg {k}" for k in range(count)]
    # playback sleeps until each message's scheduled time, so it can never run ahead of the bag
    assert arrivals[-1] - arrivals[0] >= 0.9 * (count - 1) * spacing_s / rate


def test_play_of_a_damaged_bag_names_the_position(tmp_path):
    bag = tmp_path / "broken.mcap"
    bag.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 40)
    out = subprocess.run([sys.executable, "-m", "disco_ros", "play", str(bag), "--start-delay", "0"],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "truncated at byte" in out.stdout and "played 0 messages" in out.stdout
