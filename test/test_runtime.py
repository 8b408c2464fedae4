"""disco_ros.runtime over rclpy + Fast DDS, with real node processes.

The runtime only adds what rclpy lacks (blocking calls with one timeout and specific errors, a
node's main(), read-only parameters, type lookup by name); these tests check those additions and
that our nodes' patterns (nested calls from a callback, 1 MB clouds, domain isolation) hold on DDS.

This file is also the node program the tests start: ``python test/test_runtime.py <role>
--ros-args ...`` (roles at the bottom).
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from _polling import wait_until

HERE = os.path.abspath(__file__)


@pytest.fixture(scope="module")
def node(ros_domain):
    from conftest import spun_client_node

    with spun_client_node("rt_test") as n:
        yield n


def _child(start_node, role: str, *ros_args: str, env: dict | None = None):
    p = start_node(HERE, *ros_args, args=[role], env=env, name=role)
    assert p.wait_for_output("READY", 90), f"{role} did not start:\n{p.output()}"
    return p


def _cloud_msg(seed: int, n_bytes: int = 1 << 20):
    from disco_ros import convert

    pts = np.random.default_rng(seed).standard_normal((n_bytes // 12, 3)).astype(np.float32)
    msg = convert.cloud_to_msg(pts, frame_id="panda_link0")
    msg.header.frame_id = hashlib.sha256(bytes(msg.data)).hexdigest()
    return msg


# ------------------------------------------------------------------------------------------------
# type lookup


def test_get_interface_finds_generated_classes_and_names_what_is_missing():
    from disco_ros import runtime as rt

    from disco_msgs.srv import SampleGrasps
    from control_msgs.action import FollowJointTrajectory

    assert rt.get_interface("disco_msgs/srv/SampleGrasps") is SampleGrasps
    assert rt.get_interface("control_msgs/action/FollowJointTrajectory") is FollowJointTrajectory
    assert rt.get_interface("std_msgs/String").__name__ == "String"
    assert rt.interface_name(SampleGrasps) == "disco_msgs/srv/SampleGrasps"
    assert rt.interface_name(FollowJointTrajectory.Goal()) == "control_msgs/action/FollowJointTrajectory_Goal"
    with pytest.raises(LookupError, match="has no NoSuchThing"):
        rt.get_interface("disco_msgs/srv/NoSuchThing")
    with pytest.raises(LookupError, match="no Python package nopkg.msg"):
        rt.get_interface("nopkg/msg/X")
    with pytest.raises(LookupError, match="expected 'pkg/msg/Name'"):
        rt.get_interface("just_a_name")


# ------------------------------------------------------------------------------------------------
# process life


def test_release_freed_memory_gives_freed_heap_pages_back():
    """Blocks freed below a block still in use stay in the heap (RSS) until malloc_trim."""
    from disco_ros import runtime as rt
    from disco_lab.soak import rss_mb

    def anon_mb():
        return rss_mb(os.getpid(), "RssAnon")

    blocks = [bytes(8192) + bytes([i % 256]) for i in range(20000)]   # ~160 MB of malloc'd blocks
    pin = bytes(8192) + b"pin"                                          # above them: no sbrk shrink
    del blocks
    before = anon_mb()
    rt.release_freed_memory()
    assert before - anon_mb() > 80, (before, anon_mb())
    assert pin


def test_spin_node_is_a_whole_main_and_shuts_down_when_the_constructor_raises():
    code = ("import sys\nfrom rclpy.node import Node\nimport rclpy\nfrom disco_ros import runtime as rt\n"
            "class Boom(Node):\n    def __init__(self):\n        super().__init__('boom')\n"
            "        raise ValueError('bad parameter x')\n"
            "try:\n    rt.spin_node(Boom, [])\nexcept ValueError as e:\n"
            "    print('RAISED', e, 'ok' if not rclpy.ok() else 'still-initialised')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "RAISED bad parameter x ok" in r.stdout, r.stdout + r.stderr


def _racing_executor(ctx):
    """An executor whose context another thread shuts down between its `ok()` check and its next
    wait set: rclpy then raises RCLError "the given context is not valid" from the spin (seen in
    a spin thread of test_faults_kill's client when its test shut rclpy down)."""
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    class Racing(MultiThreadedExecutor):
        def spin_once(self, timeout_sec=None):
            self.context.try_shutdown()
            with self.context.handle:
                _rclpy.WaitSet(0, 0, 0, 0, 0, 0, self.context.handle)   # what rclpy's next wait does

        def spin(self):
            self.spin_once()

    return Racing(num_threads=2, context=ctx)


@pytest.mark.parametrize("where", ["main thread", "spin thread"])
def test_spin_ends_quietly_when_the_context_goes_down_under_its_wait(where):
    import rclpy
    from rclpy.context import Context

    from disco_ros import runtime as rt

    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("rt_racing", context=ctx)
    errors = []

    def run():
        try:
            rt.spin(node, _racing_executor(ctx))
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    if where == "main thread":
        run()
    else:
        t = threading.Thread(target=run)
        t.start()
        t.join(10)
    node.destroy_node()
    assert not errors, errors
    assert not ctx.ok()


def test_sigint_ends_a_spinning_node_with_exit_code_0(start_node):
    p = _child(start_node, "server")
    p.stop()
    assert p.proc.returncode == 0, p.output()
    assert "Traceback" not in p.output()


def test_a_sigint_while_the_node_is_being_built_is_a_clean_stop(ros_domain):
    # disco up restarts a node whose transport failed at start-up with a SIGINT, which may land in
    # the constructor: the process must end like any other stop (exit 0, no traceback)
    code = ("import os, signal, time\n"
            "from disco_ros import runtime as rt\n"
            "def build():\n"
            "    os.kill(os.getpid(), signal.SIGINT)\n"
            "    time.sleep(10)\n"
            "    raise SystemExit('the SIGINT did not interrupt the constructor')\n"
            "rt.spin_node(build, [])\n"
            "import rclpy; print('stopped, context ok:', rclpy.ok())\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "stopped, context ok: False" in r.stdout, r.stdout + r.stderr
    assert "Traceback" not in r.stderr, r.stderr


def _ignore_sigint():   # what a shell does to a job it starts in the background
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_node_process_from_its_main_thread_alone(ros_domain, signame):
    """rclpy's own signal handlers shut the context down from rclpy's signal thread while the
    main thread destroys the node (a node killed by SIGSEGV at stop, once in CI). In a node
    process (rt.spin_node) the node is destroyed before the context goes down, from the main
    thread; SIGINT is honoured even when the process inherited it ignored, SIGTERM is the same
    clean stop."""
    import signal

    code = ("import rclpy\n"
            "from rclpy.node import Node\n"
            "from disco_ros import runtime as rt\n"
            "class Probe(Node):\n"
            "    def __init__(self):\n"
            "        super().__init__('rt_signal_probe')\n"
            "        print('READY', flush=True)\n"
            "    def destroy_node(self):\n"
            "        print('context ok at destroy:', rclpy.ok(), flush=True)\n"
            "        super().destroy_node()\n"
            "rt.spin_node(Probe, [])\n"
            "print('BYE, context ok:', rclpy.ok(), flush=True)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=_ignore_sigint)
    try:
        assert p.stdout.readline().strip() == "READY", p.stderr.read()
        time.sleep(0.3)                 # in spin, not in the constructor
        p.send_signal(getattr(signal, signame))
        out, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 0, out + err
    assert "context ok at destroy: True" in out and "BYE, context ok: False" in out, out + err
    assert "Traceback" not in err, err


# ------------------------------------------------------------------------------------------------
# services


def test_service_round_trip_and_nested_call_from_a_callback(node, start_node):
    """The orchestrator's pattern: a service callback that blocks on another service while a
    second request arrives; needs the reentrant group + enough executor threads."""
    from std_srvs.srv import SetBool, Trigger

    from disco_ros import runtime as rt

    _child(start_node, "server")
    _child(start_node, "relay")
    direct = node.create_client(Trigger, "/rt_server/ping")
    assert rt.call_service(direct, Trigger.Request(), timeout_sec=20).message == "pong"
    relay = node.create_client(SetBool, "/rt_relay/relay")
    results = []
    threads = [threading.Thread(target=lambda: results.append(
        rt.call_service(relay, SetBool.Request(data=True), timeout_sec=20))) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert [r.message for r in results] == ["relayed: pong"] * 3


def test_missing_service_and_slow_server_give_specific_errors(node, start_node):
    from std_srvs.srv import Trigger

    from disco_ros import runtime as rt

    missing = node.create_client(Trigger, "/nobody/here")
    t0 = time.monotonic()
    with pytest.raises(rt.ServiceUnavailableError, match="/nobody/here is not available"):
        rt.call_service(missing, Trigger.Request(), timeout_sec=0.5)
    assert time.monotonic() - t0 < 5
    _child(start_node, "server")
    slow = node.create_client(Trigger, "/rt_server/slow")
    assert slow.wait_for_service(timeout_sec=20)  # discovered, so the 1 s below is all answer time
    with pytest.raises(rt.ServiceTimeoutError, match="did not answer within 1.0 s"):
        rt.call_service(slow, Trigger.Request(), timeout_sec=1.0)
    # the client still works after a timed-out call (its pending request was removed)
    ping = node.create_client(Trigger, "/rt_server/ping")
    assert rt.call_service(ping, Trigger.Request(), timeout_sec=10).success


def test_a_server_that_goes_away_mid_call_is_unavailable_at_once_not_after_the_timeout(node, start_node):
    from std_srvs.srv import Trigger

    from disco_ros import runtime as rt

    server = _child(start_node, "server", "-r", "__node:=rt_server_doomed")
    slow = node.create_client(Trigger, "/rt_server_doomed/slow")
    assert slow.wait_for_service(timeout_sec=20)
    threading.Timer(0.5, server.stop).start()     # SIGINT while the call is in flight
    t0 = time.monotonic()
    with pytest.raises(rt.ServiceUnavailableError, match="went away during the call"):
        rt.call_service(slow, Trigger.Request(), timeout_sec=60)
    assert time.monotonic() - t0 < 15


def test_a_call_sent_to_a_killed_server_ends_when_it_leaves_even_after_a_respawn(node, start_node):
    """kill -9 leaves the dead server's reader in the graph until its DDS lease expires (20 s); a
    request sent meanwhile reaches only it, and a respawned server (which keeps service_is_ready()
    true) never sees it. The call must end when the server it went to is gone, not at its timeout:
    on this host at once, from the process table (its gid names its pid), before the lease drops
    it from the graph (issue #25); the next call reaches the new server."""
    import signal

    from std_srvs.srv import Trigger

    from disco_ros import runtime as rt

    first = _child(start_node, "server", "-r", "__node:=rt_server_respawned")
    ping = node.create_client(Trigger, "/rt_server_respawned/ping")
    assert rt.call_service(ping, Trigger.Request(), timeout_sec=20, node=node).success
    dead = rt.service_servers(node, ping)
    assert len(dead) == 1
    first.proc.send_signal(signal.SIGKILL)
    first.proc.wait(10)
    out = {}

    def call():
        t0 = time.monotonic()
        try:
            out["res"] = rt.call_service(ping, Trigger.Request(), timeout_sec=150, node=node)
        except rt.RuntimeCallError as e:
            out["err"] = e
        out["dt"] = time.monotonic() - t0

    th = threading.Thread(target=call)
    th.start()                      # sent to the dead server only: the new one is not up yet
    _child(start_node, "server", "-r", "__node:=rt_server_respawned")
    th.join(150)
    assert not th.is_alive()
    assert isinstance(out.get("err"), rt.ServiceUnavailableError), out
    assert "went away during the call" in str(out["err"])
    assert out["dt"] < 15, out     # GONE_GRACE_S after the kill, before the 20 s lease (before: ~40 s)
    assert rt.endpoint_process_gone(next(iter(dead)), rt.own_host_id(node))
    # the next call reaches the new server once this node has discovered it (until then the dead
    # reader is the only one in its graph, and a call sent to it ends as the one above did)
    host = rt.own_host_id(node)
    assert wait_until(lambda: bool(rt.live_endpoints(rt.service_servers(node, ping), host)), 30)
    assert rt.call_service(ping, Trigger.Request(), timeout_sec=30, node=node).message == "pong"


# ------------------------------------------------------------------------------------------------
# actions


def test_run_action_feedback_result_reject_and_timeout_with_cancel(node, start_node):
    from action_msgs.msg import GoalStatus
    from control_msgs.action import GripperCommand
    from control_msgs.msg import GripperCommand as Command
    from rclpy.action import ActionClient

    from disco_ros import runtime as rt

    def goal(position, max_effort=5.0):
        return GripperCommand.Goal(command=Command(position=position, max_effort=max_effort))

    server = _child(start_node, "action_server")
    client = ActionClient(node, GripperCommand, "/rt_gripper")
    feedback = []
    status, result = rt.run_action(client, goal(0.02),
                                   feedback_callback=lambda m: feedback.append(m.feedback.position),
                                   timeout_sec=20)
    assert status == GoalStatus.STATUS_SUCCEEDED and result.reached_goal
    assert result.position == pytest.approx(0.02) and feedback, feedback
    with pytest.raises(rt.GoalRejectedError, match="rejected"):
        rt.run_action(client, goal(-1.0), timeout_sec=10)
    with pytest.raises(rt.ServiceTimeoutError, match="cancel sent"):
        rt.run_action(client, goal(0.5), timeout_sec=1.0)
    assert server.wait_for_output("CANCELED", 10), server.output()


# ------------------------------------------------------------------------------------------------
# topics


def test_pointcloud_1mb_arrives_intact_between_processes(node, start_node):
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    got = []
    node.create_subscription(String, "/rt_cloud_echo/digest", lambda m: got.append(m.data), 10)
    _child(start_node, "cloud_echo")
    pub = node.create_publisher(PointCloud2, "/rt_cloud_echo/cloud", 10)
    msg = _cloud_msg(3)
    deadline = time.monotonic() + 20
    while not got and time.monotonic() < deadline:
        pub.publish(msg)
        time.sleep(0.2)
    assert got and got[-1] == msg.header.frame_id  # the sha256 of the payload, recomputed there


def test_domains_do_not_see_each_other(node, start_node):
    from std_msgs.msg import String

    from _cell_procs import allocate_domain_id

    other = str(allocate_domain_id())
    seen = []
    node.create_subscription(String, "/rt_talk", lambda m: seen.append(m.data), 10)
    _child(start_node, "talker", env={"ROS_DOMAIN_ID": other})
    time.sleep(3.0)
    assert seen == [] and "/rt_talker" not in node.get_node_names()
    _child(start_node, "talker")
    deadline = time.monotonic() + 20
    while not seen and time.monotonic() < deadline:
        time.sleep(0.1)
    assert seen and seen[0] == "hello"


# ------------------------------------------------------------------------------------------------
# parameters


def test_read_only_parameters_refuse_a_set_with_a_reason(node):
    import rclpy.node
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from disco_ros import runtime as rt

    target = rclpy.node.Node("rt_params")
    rt.declare_read_only(target, "model_path", "a")
    target.declare_parameter("gamma", 0.1)
    rt.background_spin(target)
    try:
        cli = node.create_client(SetParameters, "/rt_params/set_parameters")
        req = SetParameters.Request(parameters=[
            ParameterMsg(name="model_path", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="b")),
            ParameterMsg(name="gamma", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5))])
        res = rt.call_service(cli, req, timeout_sec=20)
        assert [r.successful for r in res.results] == [False, True]
        assert "read-only" in res.results[0].reason
        assert target.get_parameter("model_path").value == "a"
        assert target.get_parameter("gamma").value == 0.5
    finally:
        target.destroy_node()


def test_declare_parameters_from_one_dict_keeps_types_overrides_and_read_only(node):
    import rclpy.node
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter

    from disco_ros import runtime as rt

    target = rclpy.node.Node("rt_declare", parameter_overrides=[Parameter("timeout", value=2.5)])
    try:
        start = rt.declare_parameters(target, {"service": "/a/b", "stride": 2, "box": [0.1, 0.2]}, read_only=True)
        goal = rt.declare_parameters(target, {"timeout": 15.0, "names": ["x", "y"], "images": True})
        assert start == {"service": "/a/b", "stride": 2, "box": [0.1, 0.2]}
        assert goal == {"timeout": 2.5, "names": ["x", "y"], "images": True}      # the override applied
        names = ["service", "stride", "box", "timeout", "names", "images"]
        described = target.describe_parameters(names)
        assert [d.name for d in described] == names                  # one descriptor each, not shared
        assert [d.read_only for d in described] == [True] * 3 + [False] * 3
        assert [d.type for d in described] == [ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_INTEGER,
                                                ParameterType.PARAMETER_DOUBLE_ARRAY, ParameterType.PARAMETER_DOUBLE,
                                                ParameterType.PARAMETER_STRING_ARRAY, ParameterType.PARAMETER_BOOL]
        assert not target.set_parameters([Parameter("stride", value=3)])[0].successful
        assert target.set_parameters([Parameter("timeout", value=4.0)])[0].successful
        assert rt.parameter_values(target, ["timeout", "stride"]) == {"timeout": 4.0, "stride": 2}
    finally:
        target.destroy_node()


def test_non_finite_fields_are_named_and_a_nan_success_becomes_an_error():
    from disco_msgs.msg import ErrorCode, GraspCandidate, Keyframe
    from disco_msgs.srv import ExecuteGrasp, ReasonKeyframes
    from trajectory_msgs.msg import JointTrajectoryPoint

    from disco_ros import runtime as rt

    res = ExecuteGrasp.Response(error_code=ErrorCode.SUCCESS, chosen=GraspCandidate(width=0.04))
    res.trajectory.points = [JointTrajectoryPoint(positions=[0.0] * 7), JointTrajectoryPoint(positions=[0.0] * 7)]
    assert rt.non_finite_fields(res) == []
    res.chosen.pose.pose.position.x = float("nan")
    res.trajectory.points[1].velocities = [0.0, float("inf")]
    assert rt.non_finite_fields(res) == ["chosen.pose.pose.position.x", "trajectory.points[1].velocities[1]"]
    rt.guard_success(res, ErrorCode.INTERNAL_ERROR, "execute_grasp")
    assert res.error_code == ErrorCode.INTERNAL_ERROR and "chosen.pose.pose.position.x" in res.message
    kf = Keyframe()
    kf.position.z = float("-inf")
    answer = ReasonKeyframes.Response(error_code=ErrorCode.NO_SUCH_OBJECT, keyframes=[kf], message="none")
    assert rt.guard_success(answer, ErrorCode.INVALID_KEYFRAME).error_code == ErrorCode.NO_SUCH_OBJECT   # errors pass


def test_parameter_ranges_are_enforced_by_rclpy_for_any_setter(node):
    """A range given to rt.declare_parameters is rclpy's own: a stranger's set_parameters outside
    it (or NaN) is refused with a reason, one inside applies; an override outside it at start-up
    stops the node; a range on a non-number or around a default outside it is a ValueError."""
    import rclpy.node
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.exceptions import InvalidParameterValueException
    from rclpy.parameter import Parameter

    from disco_ros import runtime as rt

    ranges = {"timeout": (0.5, 60.0), "samples": (1, 1024), "not_here": (0, 1)}
    target = rclpy.node.Node("rt_ranges")
    rt.declare_parameters(target, {"timeout": 15.0, "samples": 32}, ranges=ranges)
    rt.background_spin(target)

    def dbl(name, v):
        return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v))

    def integer(name, v):
        return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v))

    try:
        d = target.describe_parameters(["timeout", "samples"])
        assert (d[0].floating_point_range[0].from_value, d[0].floating_point_range[0].to_value) == (0.5, 60.0)
        assert (d[1].integer_range[0].from_value, d[1].integer_range[0].to_value) == (1, 1024)
        cli = node.create_client(SetParameters, "/rt_ranges/set_parameters")
        req = SetParameters.Request(parameters=[dbl("timeout", 0.001), integer("samples", 100000),
                                                dbl("timeout", float("nan")), integer("samples", 64)])
        res = rt.call_service(cli, req, timeout_sec=20)
        assert [r.successful for r in res.results] == [False, False, False, True]
        assert "out of range" in res.results[0].reason and "out of range" in res.results[1].reason
        assert rt.parameter_values(target, ["timeout", "samples"]) == {"timeout": 15.0, "samples": 64}
    finally:
        target.destroy_node()
    bad = rclpy.node.Node("rt_ranges_bad", parameter_overrides=[Parameter("timeout", value=0.001)])
    try:
        with pytest.raises(InvalidParameterValueException):
            rt.declare_parameters(bad, {"timeout": 15.0}, ranges=ranges)
        with pytest.raises(ValueError, match="samples: default 0 is outside"):
            rt.declare_parameters(bad, {"samples": 0}, ranges=ranges)
        with pytest.raises(ValueError, match="flag: a range needs an int or float"):
            rt.declare_parameters(bad, {"flag": True}, ranges={"flag": (0, 1)})
    finally:
        bad.destroy_node()


@pytest.mark.parametrize("preset", [None, "osmesa"], ids=["unset", "user-set"])
def test_a_node_process_is_set_up_by_configure_process(ros_domain, preset):
    """init_node_process sets the rendering back-end and the offline flags before the node is
    built; a value the user set wins."""
    code = ("import os\nfrom disco_ros import runtime as rt\nrt.init_node_process([])\n"
            "print('ENV', os.environ.get('MUJOCO_GL'), os.environ.get('PYOPENGL_PLATFORM'), "
            "os.environ.get('HF_HUB_OFFLINE'))\nrt.shutdown()\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "HF_HUB_OFFLINE")}
    if preset:
        env["MUJOCO_GL"] = preset
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert f"ENV {preset or 'egl'} egl 1" in r.stdout, r.stdout + r.stderr


# ------------------------------------------------------------------------------------------------
# node programs started by the tests


def _role(role: str) -> None:
    import rclpy
    from rclpy.action import ActionServer, CancelResponse, GoalResponse
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String
    from std_srvs.srv import SetBool, Trigger

    from disco_ros import runtime as rt

    class Role(Node):
        def __init__(self):
            super().__init__(f"rt_{role}")
            g = ReentrantCallbackGroup()
            if role == "server":
                self.create_service(Trigger, "~/ping", lambda q, r: Trigger.Response(success=True, message="pong"),
                                    callback_group=g)
                self.create_service(Trigger, "~/slow", lambda q, r: (time.sleep(6.0), r)[1], callback_group=g)
            elif role == "relay":
                ping = self.create_client(Trigger, "/rt_server/ping", callback_group=g)

                def relay(req, res):
                    time.sleep(0.2)  # overlap the three concurrent requests
                    res.message = "relayed: " + rt.call_service(ping, Trigger.Request(), timeout_sec=10).message
                    return res

                self.create_service(SetBool, "~/relay", relay, callback_group=g)
            elif role == "cloud_echo":
                pub = self.create_publisher(String, "~/digest", 10)
                self.create_subscription(PointCloud2, "~/cloud", lambda m: pub.publish(
                    String(data=hashlib.sha256(bytes(m.data)).hexdigest())), 10, callback_group=g)
            elif role == "talker":
                pub = self.create_publisher(String, "/rt_talk", 10)
                self.create_timer(0.1, lambda: pub.publish(String(data="hello")), callback_group=g)
            elif role == "action_server":
                from control_msgs.action import GripperCommand

                def execute(gh):
                    target = gh.request.command.position
                    for k in range(1, 40):
                        if gh.is_cancel_requested:
                            gh.canceled()
                            print("CANCELED", flush=True)
                            return GripperCommand.Result()
                        gh.publish_feedback(GripperCommand.Feedback(position=target * k / 39))
                        time.sleep(0.005 if target < 0.1 else 0.1)
                    gh.succeed()
                    return GripperCommand.Result(position=target, reached_goal=True)

                ActionServer(self, GripperCommand, "/rt_gripper", execute, callback_group=g,
                             goal_callback=lambda goal: GoalResponse.REJECT if goal.command.position < 0
                             else GoalResponse.ACCEPT,
                             cancel_callback=lambda gh: CancelResponse.ACCEPT)
            print("READY", flush=True)

    rt.spin_node(Role, sys.argv)
    assert not rclpy.ok()


if __name__ == "__main__":
    _role(sys.argv[1])
