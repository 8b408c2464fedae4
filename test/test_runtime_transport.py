"""Runtime over a real Zenoh router with real node processes.

This file is also the node program the tests start: ``python test/test_runtime_transport.py
<role> --ros-args ...`` (roles at the bottom).
"""
from __future__ import annotations

import hashlib
import os
import sys
import threading
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _polling import wait_until  # noqa: E402

HERE = os.path.abspath(__file__)
CLOUD_BYTES = 1 << 20  # 1 MiB of point data


def _cloud(seed: int):
    """A deterministic 1 MiB PointCloud2 (x, y, z, rgb float32; 65536 points)."""
    from disco_ros import runtime as rt

    PointCloud2 = rt.get_interface("sensor_msgs/msg/PointCloud2")
    PointField = rt.get_interface("sensor_msgs/msg/PointField")
    rng = np.random.default_rng(seed)
    pts = rng.standard_normal((CLOUD_BYTES // 16, 4)).astype(np.float32)
    fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, n in enumerate("xyzr")]
    data = pts.view(np.uint8).reshape(-1)
    msg = PointCloud2(height=1, width=len(pts), fields=fields, point_step=16, row_step=16 * len(pts),
                      data=data, is_dense=True)
    msg.header.frame_id = hashlib.sha256(data.tobytes()).hexdigest()
    return msg


# ------------------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="module")
def rt_node(zenoh_router):
    from disco_ros import runtime as rt

    if rt.ok():  # a context another test left open (bound to its router): start clean
        rt.shutdown()
    rt.init(args=["test"])
    node = rt.Node("rt_test")
    spinner = threading.Thread(target=rt.spin, args=(node,), daemon=True)
    spinner.start()
    yield node
    node.destroy_node()
    rt.shutdown()


def _child(start_node, role: str, *ros_args: str, env: dict | None = None):
    p = start_node(HERE, *ros_args, args=[role], env=env, name=role)
    assert p.wait_for_output("READY", 30), f"{role} did not start:\n{p.output()}"
    return p


# ------------------------------------------------------------------------------------------------
# tests


def test_string_type_hash_matches_ros2():
    from disco_ros.runtime import _types

    assert _types.type_hash("std_msgs/msg/String") == \
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    assert _types.dds_type_name("std_msgs/msg/String") == "std_msgs::msg::dds_::String_"


def test_node_that_dies_without_shutdown_exits():
    """A node whose start-up raises must exit (zenoh's callback threads must not keep it alive),
    so `disco up` can see it die and respawn it."""
    import subprocess

    code = ("from disco_ros import runtime as rt\nrt.init(args=[])\nn = rt.Node('boom')\n"
            "n.create_subscription(rt.get_interface('std_msgs/msg/String'), '/x', print, 10)\n"
            "n.create_service(rt.get_interface('std_srvs/srv/Trigger'), '~/t', lambda q, r: r)\n"
            "raise RuntimeError('start-up failed')\n")
    env = dict(os.environ, DISCO_ROUTER_WAIT_S="0", DISCO_WARN_NO_ROUTER="0", DISCO_RUNTIME="zenoh",
               ZENOH_CONFIG_OVERRIDE='connect/endpoints=[];listen/endpoints=["tcp/127.0.0.1:0"]')
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "start-up failed" in out.stderr


_SPIN_NODE = """
import sys
from disco_ros import runtime as rt
class N(rt.Node):
    def __init__(self):
        super().__init__("spun")
        if "boom" in sys.argv:
            raise RuntimeError("start-up failed")
        self.ticks = 0
        self.create_timer(0.05, self.tick)
    def tick(self):  # a timer fires only once rt.spin runs: SIGINT then stops spin
        self.ticks += 1
        if self.ticks == 3:
            print("READY", rt.ok(), flush=True)
    def destroy_node(self):
        print("DESTROYED", flush=True)
        super().destroy_node()
rt.spin_node(N, sys.argv)
print("AFTER", rt.ok(), flush=True)
"""


def test_spin_node_is_a_whole_main():
    """init, construct, spin until SIGINT, destroy_node, shutdown; shutdown also on a failing ctor."""
    import signal
    import subprocess

    env = dict(os.environ, DISCO_ROUTER_WAIT_S="0", DISCO_WARN_NO_ROUTER="0", DISCO_RUNTIME="zenoh",
               ZENOH_CONFIG_OVERRIDE='connect/endpoints=[];listen/endpoints=["tcp/127.0.0.1:0"]')
    p = subprocess.Popen([sys.executable, "-c", _SPIN_NODE], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "READY True"
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert out.split() == ["DESTROYED", "AFTER", "False"]
    boom = subprocess.run([sys.executable, "-c", _SPIN_NODE, "boom"], env=env, capture_output=True,
                          text=True, timeout=60)
    assert boom.returncode == 1 and "start-up failed" in boom.stderr and "READY" not in boom.stdout


def test_pointcloud_1mb_between_processes(rt_node, start_node):
    from disco_ros import runtime as rt

    PointCloud2 = rt.get_interface("sensor_msgs/msg/PointCloud2")
    got: list = []
    rt_node.create_subscription(PointCloud2, "/rt_test/cloud", got.append, 2)
    pub = _child(start_node, "cloud_talker", "-p", "seed:=7", "-r", "cloud:=/rt_test/cloud")
    assert wait_until(lambda: got, 20), pub.output()
    msg = got[0]
    want = _cloud(7)
    data = np.asarray(msg.data)
    assert data.nbytes == CLOUD_BYTES
    assert hashlib.sha256(data.tobytes()).hexdigest() == msg.header.frame_id == want.header.frame_id
    assert np.array_equal(data, want.data)
    assert [f.name for f in msg.fields] == ["x", "y", "z", "r"]
    assert (msg.width, msg.point_step, msg.is_dense) == (CLOUD_BYTES // 16, 16, True)


def test_service_round_trip_and_nested_call(rt_node, start_node):
    """Our client -> child's ~/relay service, whose callback calls our /rt_test/inner service."""
    from disco_ros import runtime as rt

    SetBool = rt.get_interface("std_srvs/srv/SetBool")
    seen = []

    def inner(req, res):
        seen.append(req.data)
        res.success = not req.data
        res.message = f"inner saw {req.data}"
        return res

    rt_node.create_service(SetBool, "/rt_test/inner", inner)
    _child(start_node, "relay", "-r", "__node:=relay_node", "-r", "__ns:=/rt_test")
    cli = rt_node.create_client(SetBool, "/rt_test/relay_node/relay")
    res = rt.call_service(cli, SetBool.Request(data=True), timeout_sec=15.0)
    assert res.success is False
    assert res.message == "relay: inner saw True"
    assert seen == [True]


def test_missing_service_fails_with_clear_timeout(rt_node):
    from disco_ros import runtime as rt

    Trigger = rt.get_interface("std_srvs/srv/Trigger")
    cli = rt_node.create_client(Trigger, "/rt_test/nobody_home")
    t0 = time.monotonic()
    with pytest.raises(rt.ServiceUnavailableError, match="/rt_test/nobody_home") as err:
        rt.call_service(cli, Trigger.Request(), timeout_sec=0.5)
    assert isinstance(err.value, rt.RuntimeCallError) and isinstance(err.value, TimeoutError)
    assert time.monotonic() - t0 < 10.0  # returned, did not hang
    fut = cli.call_async(Trigger.Request())  # without waiting: no queryable answers
    assert fut.wait(10.0)
    with pytest.raises(rt.ServiceUnavailableError):
        fut.result()


def test_malformed_payload_logged_dropped_node_survives(rt_node, start_node):
    from disco_ros import runtime as rt

    String = rt.get_interface("std_msgs/msg/String")
    Header = rt.get_interface("std_msgs/msg/Header")
    out: list = []
    rt_node.create_subscription(String, "/rt_test/echo_out", lambda m: out.append(m.data), 10)
    echo = _child(start_node, "echo")
    pub = rt_node.create_publisher(String, "/rt_test/echo_in", 10)
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10)
    time.sleep(0.3)
    session = rt_node.context.session
    session.put(pub.key, b"\x00\x01\x00\x00\xff\xff\xff\x7fgarbage")  # string length 2^31
    session.put(pub.key, b"not cdr at all")
    from disco_ros.runtime import _types

    wrong = bytes(_types.serialize(Header(frame_id="xyz"), "std_msgs/msg/Header"))  # not a String
    session.put(pub.key, wrong)
    assert echo.wait_for_output("dropped a malformed message on /rt_test/echo_in", 10), echo.output()
    pub.publish(String(data="still alive"))
    assert wait_until(lambda: "echo: still alive" in out, 10), echo.output()
    assert echo.alive()


def test_bad_requests_and_wrong_message_class_are_clear_errors(rt_node):
    from disco_ros import runtime as rt

    SetBool = rt.get_interface("std_srvs/srv/SetBool")
    String = rt.get_interface("std_msgs/msg/String")

    def boom(req, res):
        raise ValueError("no such gripper")

    srv = rt_node.create_service(SetBool, "/rt_test/boom", boom)
    cli = rt_node.create_client(SetBool, "/rt_test/boom")
    with pytest.raises(rt.ServiceCallFailedError, match="no such gripper"):
        rt.call_service(cli, SetBool.Request(data=True), timeout_sec=10.0)
    replies = list(rt_node.context.session.get(srv.key, payload=b"\x00\x01", timeout=5.0))
    assert replies and replies[0].err is not None
    assert b"malformed request" in replies[0].err.payload.to_bytes()
    pub = rt_node.create_publisher(String, "/rt_test/typed", 10)
    with pytest.raises(TypeError, match="/rt_test/typed"):
        pub.publish(SetBool.Request(data=True))
    with pytest.raises(TypeError, match="data"):
        pub.publish(String(data=5))


def test_type_mismatch_on_a_topic_is_reported(rt_node):
    import logging

    from disco_ros import runtime as rt

    records: list[str] = []
    handler = logging.Handler()
    handler.emit = lambda r: records.append(r.getMessage())
    logging.getLogger("ros").addHandler(handler)
    try:
        rt_node.create_publisher(rt.get_interface("std_msgs/msg/String"), "/rt_test/mixed", 10)
        other = rt.Node("mixed_types")
        other.create_subscription(rt.get_interface("std_msgs/msg/Header"), "/rt_test/mixed", print, 10)
        assert wait_until(lambda: any("/rt_test/mixed" in m and "will not communicate" in m for m in records), 5)
        other.destroy_node()
    finally:
        logging.getLogger("ros").removeHandler(handler)


def test_domains_do_not_see_each_other(rt_node, start_node):
    from disco_ros import runtime as rt

    String = rt.get_interface("std_msgs/msg/String")
    got: list = []
    rt_node.create_subscription(String, "/rt_test/iso", lambda m: got.append(m.data), 10)
    _child(start_node, "talker", "-r", "__node:=talker_d7", "-p", "text:=from7", env={"ROS_DOMAIN_ID": "7"})
    _child(start_node, "talker", "-r", "__node:=talker_d0", "-p", "text:=from0", env={"ROS_DOMAIN_ID": "0"})
    assert wait_until(lambda: "from0" in got, 10)
    time.sleep(0.5)
    assert "from7" not in got
    names = rt_node.get_node_names()
    assert "talker_d0" in names and "talker_d7" not in names


def test_action_feedback_result_cancel(rt_node, start_node):
    from disco_ros import runtime as rt

    FJT = rt.get_interface("control_msgs/action/FollowJointTrajectory")
    Point = rt.get_interface("trajectory_msgs/msg/JointTrajectoryPoint")
    _child(start_node, "arm")
    client = rt.ActionClient(rt_node, FJT, "/rt_test/arm/follow_joint_trajectory")
    goal = FJT.Goal()
    goal.trajectory.joint_names = [f"panda_joint{i}" for i in range(1, 8)]
    goal.trajectory.points = [Point(positions=np.full(7, 0.1 * k)) for k in range(4)]
    feedback = []
    status, result = rt.run_action(client, goal, feedback_callback=lambda m: feedback.append(m.feedback),
                                   timeout_sec=20.0)
    assert status == rt.GoalStatus.STATUS_SUCCEEDED
    assert result.error_code == FJT.Result.SUCCESSFUL and result.error_string == "done 4 points"
    assert len(feedback) == 4
    assert np.allclose(np.asarray(feedback[-1].desired.positions), 0.3)

    # a long goal, canceled
    goal.trajectory.points = [Point(positions=np.zeros(7)) for _ in range(200)]
    fut = client.send_goal_async(goal)
    assert fut.wait(10) and fut.result().accepted
    handle = fut.result()
    time.sleep(0.3)
    cfut = handle.cancel_goal_async()
    assert cfut.wait(10)
    assert cfut.result().return_code == 0 and len(cfut.result().goals_canceling) == 1
    rfut = handle.get_result_async()
    assert rfut.wait(10)
    assert rfut.result().status == rt.GoalStatus.STATUS_CANCELED
    assert rfut.result().result.error_string.startswith("canceled at point")

    # rejected goal -> GoalRejectedError
    goal.trajectory.joint_names = []
    with pytest.raises(rt.GoalRejectedError):
        rt.run_action(client, goal, timeout_sec=10.0)


def test_transient_local_late_joiner(rt_node):
    from disco_ros import runtime as rt

    String = rt.get_interface("std_msgs/msg/String")
    qos = rt.QoSProfile(depth=1, durability=rt.DurabilityPolicy.TRANSIENT_LOCAL)
    pub = rt_node.create_publisher(String, "/rt_test/latched", qos)
    pub.publish(String(data="first"))
    pub.publish(String(data="latest"))
    time.sleep(0.3)
    got: list = []
    late = rt.Node("late_joiner")
    late.create_subscription(String, "/rt_test/latched", lambda m: got.append(m.data), qos)
    assert wait_until(lambda: got, 10)
    assert got == ["latest"]
    late.destroy_node()


def test_use_sim_time_follows_clock(rt_node):
    from disco_ros import runtime as rt

    Clock = rt.get_interface("rosgraph_msgs/msg/Clock")
    sim = rt.Node("sim_clock_user", parameter_overrides=[rt.Parameter("use_sim_time", value=True)])
    assert sim.get_parameter("use_sim_time").value is True
    pub = rt_node.create_publisher(Clock, "/clock", 10)
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10)
    t0 = rt.Time(seconds=1234, nanoseconds=5678)
    assert wait_until(lambda: (pub.publish(Clock(clock=t0.to_msg())) or
                          sim.get_clock().now().nanoseconds == t0.nanoseconds), 10)
    assert sim.get_clock().now().to_msg().sec == 1234
    assert abs(rt_node.get_clock().now().nanoseconds - time.time_ns()) < 5e9  # wall clock node
    # timers follow the sim clock too: a 1 s timer fires once per simulated second
    fired: list[int] = []
    sim.create_timer(1.0, lambda: fired.append(sim.get_clock().now().nanoseconds))
    time.sleep(0.5)
    assert fired == []  # wall time passing does not fire it
    for k in range(1, 7):
        pub.publish(Clock(clock=(t0 + rt.Duration(seconds=0.5 * k)).to_msg()))
        time.sleep(0.05)
    assert wait_until(lambda: len(fired) >= 2, 5)
    time.sleep(0.2)
    assert 2 <= len(fired) <= 3, fired
    assert all(f >= t0.nanoseconds + 10**9 for f in fired)
    sim.destroy_node()


def test_graph_lists_topics_services_nodes(rt_node, start_node):
    _child(start_node, "relay", "-r", "__node:=graph_relay")
    assert wait_until(lambda: "graph_relay" in rt_node.get_node_names(), 10)
    services = dict(rt_node.get_service_names_and_types())
    assert services.get("/graph_relay/relay") == ["std_srvs/srv/SetBool"]
    ents = [e for e in rt_node.get_graph_entities("SC") if e.node == "graph_relay"]
    assert ents and ents[0].name == "/rt_test/inner"


# ------------------------------------------------------------------------------------------------
# node programs


def _main() -> int:
    from disco_ros import runtime as rt

    role = rt.remove_ros_args(sys.argv)[1]
    rt.init(args=sys.argv)
    String = rt.get_interface("std_msgs/msg/String")
    node = rt.Node(role)
    if role == "cloud_talker":
        node.declare_parameter("seed", 0)
        msg = _cloud(node.get_parameter("seed").value)
        pub = node.create_publisher(type(msg), "cloud", 2)

        def tick():
            if pub.get_subscription_count() > 0:
                pub.publish(msg)

        node.create_timer(0.2, tick)
    elif role == "relay":
        SetBool = rt.get_interface("std_srvs/srv/SetBool")
        cli = node.create_client(SetBool, "/rt_test/inner")

        def relay(req, res):
            inner = rt.call_service(cli, SetBool.Request(data=req.data), timeout_sec=10.0)
            res.success, res.message = inner.success, f"relay: {inner.message}"
            return res

        node.create_service(SetBool, "~/relay", relay)
    elif role == "echo":
        pub = node.create_publisher(String, "/rt_test/echo_out", 10)
        node.create_subscription(String, "/rt_test/echo_in",
                                 lambda m: pub.publish(String(data=f"echo: {m.data}")), 10)
    elif role == "talker":
        node.declare_parameter("text", "")
        pub = node.create_publisher(String, "/rt_test/iso", 10)
        node.create_timer(0.1, lambda: pub.publish(String(data=node.get_parameter("text").value)))
    elif role == "arm":
        FJT = rt.get_interface("control_msgs/action/FollowJointTrajectory")

        def execute(gh):
            pts = gh.request.trajectory.points
            for i, p in enumerate(pts):
                if gh.is_cancel_requested:
                    gh.canceled()
                    return FJT.Result(error_code=FJT.Result.SUCCESSFUL, error_string=f"canceled at point {i}")
                gh.publish_feedback(FJT.Feedback(joint_names=list(gh.request.trajectory.joint_names),
                                                 desired=p))
                time.sleep(0.02)
            gh.succeed()
            return FJT.Result(error_code=FJT.Result.SUCCESSFUL, error_string=f"done {len(pts)} points")

        def on_goal(goal):
            return rt.GoalResponse.ACCEPT if goal.trajectory.joint_names else rt.GoalResponse.REJECT

        rt.ActionServer(node, FJT, "/rt_test/arm/follow_joint_trajectory", execute,
                        goal_callback=on_goal, cancel_callback=lambda gh: rt.CancelResponse.ACCEPT)
    else:
        raise SystemExit(f"unknown role {role}")
    node.get_logger().info("READY")
    try:
        rt.spin(node)
    finally:
        node.destroy_node()
        rt.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(_main())
