"""`disco node|topic|service|param ...` against a real rclpy node process (test/fixtures/
cli_talker.py) over Fast DDS, on this module's private ROS_DOMAIN_ID (conftest's `ros_domain`).

One talker process for the whole module. Most commands run in this process (`disco` fixture) on
one rclpy context initialised once, so discovery is paid once; `disco_process` runs the CLI as its
own process, which joins the graph from scratch and must wait for DDS discovery itself."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TALKER = ROOT / "test" / "fixtures" / "cli_talker.py"


@pytest.fixture(scope="module")
def talker(ros_domain):
    from conftest import start_node_process

    p = start_node_process(str(TALKER), name="cli_talker")
    assert p.wait_for_output("READY", timeout=30), p.output()
    yield p
    p.stop()


@pytest.fixture(scope="module")
def context(ros_domain, talker):
    """rclpy initialised once for the in-process CLI calls (the CLI reuses a live context), with
    a node kept alive for the module: rmw_fastrtps destroys a context's DDS participant with its
    last node, and a new participant would have to discover the talker again."""
    import rclpy
    from rclpy.node import Node

    from disco_ros import runtime as rt

    rt.init(args=[])
    probe = Node("_cli_test_probe", start_parameter_services=False)
    deadline = time.monotonic() + 30
    while "cli_talker" not in probe.get_node_names() or not probe.count_publishers("/cli_test/chatter"):
        assert time.monotonic() < deadline, "cli_talker not discovered"
        time.sleep(0.05)
    yield
    probe.destroy_node()
    rclpy.try_shutdown()


def disco_process(*args, timeout=60) -> subprocess.CompletedProcess:
    """`disco ARGS` as its own process (a fresh DDS participant)."""
    return subprocess.run([sys.executable, "-m", "disco_ros", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def disco(context, capsys):
    """`disco ARGS` run in this process: (returncode, stdout, stderr) as a CompletedProcess."""
    from disco_cli import main

    def run(*args):
        capsys.readouterr()
        rc = main(list(args))
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(args, rc, out, err)

    return run


def response_yaml(stdout: str) -> dict:
    return yaml.safe_load(stdout.split("\nresponse", 1)[1].split(":", 1)[1])


def test_node_list_in_a_fresh_process_waits_for_discovery(context):
    # the command returns once the graph settles, not after the whole --spin-time: with a spin
    # time far beyond the process timeout, a command that waited it out would time out (no bound
    # on how fast it settles, which a loaded machine would break)
    r = disco_process("node", "list", "--spin-time", "600", timeout=240)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["/cli_talker"], r  # the CLI's own node (_disco_cli_...) is hidden


def test_node_list_hides_underscore_nodes_unless_all(disco):
    r = disco("node", "list")
    assert r.stdout.split() == ["/cli_talker"]  # not the test's _cli_test_probe, nor the CLI's own
    r = disco("node", "list", "--all")
    assert r.stdout.split() == ["/_cli_test_probe", "/cli_talker"], r.stdout  # never the CLI's own
    r = disco("node", "list", "-c")
    assert (r.returncode, r.stdout.strip()) == (0, "1")


def test_topic_and_service_lists(disco):
    r = disco("topic", "list", "-t")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "/cli_test/chatter [std_msgs/msg/String]" in lines, r.stdout
    assert "/cli_test/cmd [std_msgs/msg/String]" in lines
    assert not any("/_action/" in ln for ln in lines), lines  # action internals are hidden
    r = disco("topic", "list", "--include-hidden-topics")
    assert "/cli_test/gripper/_action/status" in r.stdout.split(), r.stdout
    r = disco("topic", "list", "-c")
    assert int(r.stdout) == len(lines)

    r = disco("service", "list", "-t")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "/cli_talker/set [std_srvs/srv/SetBool]" in lines, r.stdout
    assert "/cli_talker/get_parameters [rcl_interfaces/srv/GetParameters]" in lines
    assert not any("/_action/" in ln for ln in lines), lines
    r = disco("service", "list", "--include-hidden-services")
    assert "/cli_test/gripper/_action/send_goal" in r.stdout.split()


def test_node_info_sections_like_ros2(disco):
    r = disco("node", "info", "/cli_talker")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "/cli_talker"
    titles = ["Subscribers", "Publishers", "Service Servers", "Service Clients", "Action Servers",
              "Action Clients"]
    at = [lines.index(f"  {t}:") for t in titles]
    assert at == sorted(at), lines
    section = {t: lines[a + 1:b] for t, a, b in zip(titles, at, at[1:] + [len(lines)])}
    assert "    /cli_test/cmd: std_msgs/msg/String" in section["Subscribers"]
    assert "    /cli_test/chatter: std_msgs/msg/String" in section["Publishers"]
    assert "    /cli_talker/set: std_srvs/srv/SetBool" in section["Service Servers"]
    assert "    /cli_talker/set_parameters: rcl_interfaces/srv/SetParameters" in section["Service Servers"]
    assert "    /cli_test/trigger: std_srvs/srv/Trigger" in section["Service Clients"]
    assert [ln for ln in section["Action Servers"] if ln] == [
        "    /cli_test/gripper: control_msgs/action/GripperCommand"]
    assert [ln for ln in section["Action Clients"] if ln] == [
        "    /cli_test/arm: control_msgs/action/GripperCommand"]
    assert "/_action/" not in r.stdout  # action topics/services only under Action Servers/Clients
    r = disco("node", "info", "/cli_talker", "--include-hidden")
    assert "    /cli_test/gripper/_action/send_goal: control_msgs/action/GripperCommand_SendGoal" in r.stdout

    r = disco("node", "info", "/no_such_node", "--spin-time", "0.5")
    assert r.returncode == 1 and "no node /no_such_node in the graph (nodes: /cli_talker)" in r.stderr


def test_topic_info(disco):
    r = disco("topic", "info", "/cli_test/chatter")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["Type: std_msgs/msg/String", "Publisher count: 1",
                                     "Subscription count: 0"]  # the CLI's own node isn't counted
    r = disco("topic", "info", "cli_test/chatter", "-v")
    assert r.returncode == 0, r.stderr
    blocks = r.stdout.split("\n\n")
    assert blocks[:2] == ["Type: std_msgs/msg/String", "Publisher count: 1"]
    pub = blocks[2].splitlines()
    assert pub[:3] == ["Node name: cli_talker", "Node namespace: /", "Topic type: std_msgs/msg/String"]
    assert "Endpoint type: PUBLISHER" in pub and "  Reliability: RELIABLE" in pub
    assert pub[3].startswith("Topic type hash: RIHS01_")
    assert blocks[3] == "Subscription count: 0"
    r = disco("topic", "info", "/cli_test/nobody", "--spin-time", "0.3")
    assert r.returncode == 1 and "unknown topic '/cli_test/nobody'" in r.stderr


def test_topic_echo_prints_yaml_messages(disco):
    r = disco("topic", "echo", "/cli_test/chatter", "-n", "2", "--timeout", "20")
    assert r.returncode == 0, r.stderr
    docs = [d for d in r.stdout.split("---\n") if d.strip()]
    assert len(docs) == 2, r.stdout
    nums = [int(yaml.safe_load(d)["data"].removeprefix("hello ")) for d in docs]
    assert nums[1] > nums[0] > 0


def test_topic_echo_errors(disco):
    r = disco("topic", "echo", "/cli_test/nobody", "std_msgs/msg/String", "--timeout", "0.5")
    assert r.returncode == 1 and "no message on /cli_test/nobody within 0.5 s" in r.stderr
    r = disco("topic", "echo", "/cli_test/nobody", "--timeout", "0.5")     # unknown topic, no type
    assert r.returncode == 1 and "could not determine the type of /cli_test/nobody" in r.stderr
    r = disco("topic", "echo", "/cli_test/chatter", "std_msgs/msg/Nope", "--timeout", "1")
    assert r.returncode == 2 and "std_msgs/msg/Nope" in r.stderr, r.stderr


def test_topic_pub_reaches_an_echo_in_another_process(disco):
    echo = subprocess.Popen([sys.executable, "-m", "disco_ros", "topic", "echo", "/cli_test/pub",
                             "geometry_msgs/msg/Point", "--once", "--timeout", "60"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        r = disco("topic", "pub", "/cli_test/pub", "geometry_msgs/msg/Point",
                  "{x: 1.5, y: -2, z: 0.25}", "--once", "--timeout", "60")
        assert r.returncode == 0, r.stderr
        out, err = echo.communicate(timeout=60)
    finally:
        echo.kill()
    assert echo.returncode == 0, err
    assert yaml.safe_load(out.split("---")[0]) == {"x": 1.5, "y": -2.0, "z": 0.25}
    r = disco("topic", "pub", "/cli_test/pub", "geometry_msgs/msg/Point", "{w: 1}", "-1")
    assert r.returncode == 2 and "no field 'w'; fields: x, y, z" in r.stderr
    r = disco("topic", "pub", "/cli_test/pub", "geometry_msgs/msg/Pointy", "{}", "-1")
    assert r.returncode == 2 and "geometry_msgs/msg/Pointy" in r.stderr


def test_topic_hz_measures_the_rate(disco):
    import json

    r = disco("topic", "hz", "/cli_test/chatter", "--duration", "1.5", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["type"] == "std_msgs/msg/String" and out["messages"] >= 3
    assert 5 < out["rate_hz"] < 40 and out["min_s"] <= out["max_s"]  # the talker publishes at 20 Hz


def test_service_call_with_a_yaml_request(disco):
    r = disco("service", "call", "/cli_talker/set", "std_srvs/srv/SetBool", "{data: true}")
    assert r.returncode == 0, r.stderr
    assert response_yaml(r.stdout) == {"success": True, "message": "set to True"}, r.stdout
    r = disco("service", "call", "/cli_talker/set", "std_srvs/srv/SetBool", "{dta: true}")
    assert r.returncode == 2 and "bad request field: SetBool_Request: no field 'dta'; fields: data" in r.stderr, r.stderr
    r = disco("service", "call", "/cli_talker/set", "std_srvs/srv/SetBool", "{data: 3}")
    assert r.returncode == 2 and "data: expected true/false, got 3" in r.stderr, r.stderr
    r = disco("service", "call", "/cli_talker/set", "std_msgs/msg/String", "{}")  # not a service
    assert r.returncode == 2 and "std_msgs/msg/String" in r.stderr, r.stderr
    r = disco("service", "call", "/nobody/here", "std_srvs/srv/SetBool", "{data: true}",
              "--timeout", "0.5")
    assert r.returncode == 1 and "service /nobody/here not available within 0.5 s" in r.stderr


def test_param_list_get_set_dump(disco):
    """`disco param` over the node's rcl_interfaces parameter services (what `ros2 param` uses)."""
    r = disco("param", "list", "/cli_talker")
    assert r.returncode == 0, r.stderr
    assert [ln.strip() for ln in r.stdout.splitlines()] == [
        "filter.window", "limits", "prefix", "rate_hz", "start_type_description_service", "topic",
        "use_sim_time"], r.stdout
    r = disco("param", "list", "/cli_talker", "--prefix", "filter")
    assert r.stdout.split() == ["filter.window"]
    r = disco("param", "get", "/cli_talker", "rate_hz")
    assert (r.returncode, r.stdout.strip()) == (0, "Double value is: 20.0"), r.stderr
    r = disco("param", "get", "/cli_talker", "limits")
    assert r.stdout.strip() == "Double values are: [0.1, 0.2]"
    r = disco("param", "get", "/cli_talker", "prefix")
    assert r.stdout.strip() == "String value is: hello"
    r = disco("param", "set", "/cli_talker", "rate_hz", "5")       # an int widens to the double
    assert (r.returncode, r.stdout.strip()) == (0, "Set parameter successful"), r.stderr
    r = disco("param", "get", "/cli_talker", "rate_hz")
    assert r.stdout.strip() == "Double value is: 5.0"
    r = disco("param", "set", "/cli_talker", "limits", "[1, 0.5]")
    assert r.returncode == 0, r.stderr
    r = disco("param", "set", "/cli_talker", "rate_hz", "-1")      # the node's callback refuses
    assert r.returncode == 1 and "Setting parameter failed: rate_hz must be > 0" in r.stderr, r.stderr
    r = disco("param", "set", "/cli_talker", "prefix", "[1, 2]")   # wrong type
    assert r.returncode == 1 and "Setting parameter failed: Wrong parameter type" in r.stderr, r.stderr
    r = disco("param", "set", "/cli_talker", "nope", "1")
    assert r.returncode == 1 and "Setting parameter failed: Invalid access to undeclared" in r.stderr
    assert "'nope' is not declared on /cli_talker" in r.stderr, r.stderr
    r = disco("param", "set", "/cli_talker", "topic", "/elsewhere")   # read-only: read at start only
    assert r.returncode == 1, r
    assert "Setting parameter failed: Trying to set a read-only parameter: topic." in r.stderr, r.stderr
    r = disco("param", "get", "/cli_talker", "nope")
    assert r.returncode == 1 and "parameter 'nope' is not set on /cli_talker" in r.stderr, r.stderr
    r = disco("param", "dump", "/cli_talker")
    assert r.returncode == 0, r.stderr
    dumped = yaml.safe_load(r.stdout)["/cli_talker"]["ros__parameters"]
    assert dumped == {"filter": {"window": 5}, "limits": [1.0, 0.5], "prefix": "hello",
                      "rate_hz": 5.0, "start_type_description_service": True,
                      "topic": "/cli_test/chatter", "use_sim_time": False}
    r = disco("param", "list", "/no_such_node", "--timeout", "0.5")
    assert r.returncode == 1 and "node /no_such_node not found" in r.stderr


def test_param_services_atomic_set_and_types(disco):
    """The other rcl_interfaces services through a plain `disco service call`: an atomic set with
    one bad parameter changes none of them; types and descriptors per name."""
    r = disco("service", "call", "/cli_talker/set_parameters_atomically",
              "rcl_interfaces/srv/SetParametersAtomically",
              "{parameters: [{name: rate_hz, value: {type: 3, double_value: 7.0}},"
              " {name: prefix, value: {type: 2, integer_value: 1}}]}")
    assert r.returncode == 0, r.stderr
    result = response_yaml(r.stdout)["result"]
    assert result["successful"] is False and "Wrong parameter type" in result["reason"]
    r = disco("param", "get", "/cli_talker", "rate_hz")
    assert r.stdout.strip() != "Double value is: 7.0"                     # rolled back
    r = disco("service", "call", "/cli_talker/get_parameter_types",
              "rcl_interfaces/srv/GetParameterTypes", "{names: [rate_hz, prefix, limits]}")
    assert r.returncode == 0, r.stderr
    assert response_yaml(r.stdout)["types"] == [3, 4, 8]
    r = disco("service", "call", "/cli_talker/describe_parameters",
              "rcl_interfaces/srv/DescribeParameters", "{names: [filter.window, topic]}")
    window, topic = response_yaml(r.stdout)["descriptors"]
    assert (window["name"], window["type"], window["read_only"]) == ("filter.window", 2, False)
    assert (topic["name"], topic["type"], topic["read_only"]) == ("topic", 4, True)
