"""The executor's joint state read on demand (issue #14): no executor callback runs for
/joint_states, a read returns the newest arm state, skips gripper-only messages, and a state
older than the timeout is stale however long it waited in the queue (the wall clock is the
test's, so no timing is asserted)."""
import threading
import time

import numpy as np
import pytest

ARM = [f"panda_joint{i}" for i in range(1, 8)]
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


@pytest.fixture()
def nodes(ros_domain):
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node

    from disco_ros import runtime as rt

    rt.init(args=[])
    reader_node, pub_node = Node("js_reader_test"), Node("js_pub_test")
    ex = MultiThreadedExecutor()
    ex.add_node(reader_node)            # spun like the executor node: it must not take the messages
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    try:
        yield reader_node, pub_node
    finally:
        ex.shutdown()
        reader_node.destroy_node()
        pub_node.destroy_node()
        rt.shutdown()


def _msg(q, fingers=(0.02, 0.02), names=None):
    from sensor_msgs.msg import JointState

    names = list(ARM + FINGERS) if names is None else names
    return JointState(name=names, position=list(q) + list(fingers)[:len(names) - len(q)])


def _read_until(reader, pub, msg, want, tries=200):
    """Publish `msg` until a read returns q == want (discovery takes a moment)."""
    for _ in range(tries):
        pub.publish(msg)
        time.sleep(0.02)
        q, w, age = reader.latest()
        if q is not None and np.allclose(q, want):
            return q, w, age
    raise AssertionError("the reader never saw the published state")


def test_reads_the_newest_arm_state_on_demand_and_refuses_a_stale_one(nodes):
    from sensor_msgs.msg import JointState

    from disco_ros.nodes.executor import JointStateReader

    reader_node, pub_node = nodes
    now = [time.time_ns()]
    reader = JointStateReader(reader_node, "/js_test", ARM, FINGERS, wall_ns=lambda: now[0])
    pub = pub_node.create_publisher(JointState, "/js_test", 10)
    q1 = np.arange(7) * 0.1
    now[0] = time.time_ns()
    q, w, age = _read_until(reader, pub, _msg(q1), q1)
    assert w == pytest.approx(0.04) and abs(age) < 1.0
    # several messages queued while nobody read: the spun executor left them; the newest wins,
    # a gripper-only message after it changes nothing
    for k in range(1, 5):
        pub.publish(_msg(q1 + k))
    pub.publish(_msg([], fingers=(0.01, 0.01), names=FINGERS))
    deadline = time.time() + 10
    while time.time() < deadline:
        time.sleep(0.05)
        q, w, age = reader.latest()
        if np.allclose(q, q1 + 4):
            break
    assert np.allclose(q, q1 + 4) and w == pytest.approx(0.04)
    # nothing new for longer than the executor's joint_state_timeout (2 s): the age says so
    now[0] = time.time_ns() + int(3e9)
    q, w, age = reader.latest()
    assert np.allclose(q, q1 + 4) and age > 2.0
    # a message that sat in the queue is as old as when it arrived, not as when it is read
    now[0] = time.time_ns()
    pub.publish(_msg(q1 - 1))
    time.sleep(0.5)
    now[0] = time.time_ns() + int(3e9)
    q, _, age = reader.latest()
    assert np.allclose(q, q1 - 1) and age > 2.0


def test_the_executor_refuses_to_start_without_a_recent_joint_state(nodes):
    """ExecutorNode.current_state on a reader with a state older than joint_state_timeout."""
    from sensor_msgs.msg import JointState

    from disco_ros.nodes.executor import ExecutorNode, JointStateReader

    reader_node, pub_node = nodes
    now = [time.time_ns()]
    stub = ExecutorNode.__new__(ExecutorNode)          # current_state needs only these two
    stub.p = {"joint_state_timeout": 2.0}
    stub.joint_states = JointStateReader(reader_node, "/js_test2", ARM, FINGERS, wall_ns=lambda: now[0])
    assert stub.current_state()[0] is None                         # nothing received yet
    pub = pub_node.create_publisher(JointState, "/js_test2", 10)
    q1 = np.full(7, 0.3)
    _read_until(stub.joint_states, pub, _msg(q1), q1)
    assert np.allclose(stub.current_state()[0], q1)
    now[0] = time.time_ns() + int(2.5e9)
    q, w = stub.current_state()
    assert q is None and w == pytest.approx(0.04)
