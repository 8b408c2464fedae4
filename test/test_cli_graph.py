"""`disco node|topic|service ...` and `disco bench transport` against a real node process over a
real Zenoh router (private port, private domain id)."""
from __future__ import annotations

import importlib.util
import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TALKER = ROOT / "test" / "fixtures" / "cli_talker.py"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def graph_env(request):
    """Environment for the CLI processes: the session router of conftest (`zenoh_router`) when the
    runtime provides `disco router`, else a zenoh router of our own; a private domain id."""
    if importlib.util.find_spec("disco_ros.cli.router") is not None:
        router = request.getfixturevalue("zenoh_router")
        env = {**os.environ, **router.env}
        proc = None
    else:
        port = _free_port()
        src = ("import sys, time, zenoh\nc = zenoh.Config()\nc.insert_json5('mode', '\"router\"')\n"
               "c.insert_json5('listen/endpoints', '[\"tcp/127.0.0.1:%s\"]' % sys.argv[1])\n"
               "c.insert_json5('scouting/multicast/enabled', 'false')\nzenoh.open(c)\n"
               "while True: time.sleep(1)\n")
        proc = subprocess.Popen([sys.executable, "-c", src, str(port)])
        deadline = time.monotonic() + 20
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), 0.2).close()
                break
            except OSError:
                assert time.monotonic() < deadline and proc.poll() is None, "router did not start"
                time.sleep(0.05)
        env = {**os.environ, "ZENOH_CONFIG_OVERRIDE":
               f'connect/endpoints=["tcp/127.0.0.1:{port}"];listen/endpoints=["tcp/127.0.0.1:0"]'}
    env.update(ROS_DOMAIN_ID=str(random.randint(100, 200)), DISCO_RUNTIME="zenoh",
               PYTHONUNBUFFERED="1", DISCO_WARN_NO_ROUTER="0")
    yield env
    if proc is not None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.fixture(scope="module")
def talker(graph_env):
    p = subprocess.Popen([sys.executable, str(TALKER)], env=graph_env, cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = p.stdout.readline()
    assert "READY" in line, line + (p.stdout.read() if p.poll() is not None else "")
    yield p
    p.send_signal(signal.SIGINT)
    try:
        p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()


def disco_process(env, *args, timeout=60) -> subprocess.CompletedProcess:
    """`disco ARGS` as its own process."""
    return subprocess.run([sys.executable, "-m", "disco_ros", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def disco(graph_env, monkeypatch, capsys):
    """`disco ARGS` run in this process (saves an interpreter start per call on a busy machine);
    the environment is the graph's, restored afterwards."""
    from disco_ros.cli import main

    def run(env, *args, timeout=None):
        for k in ("ZENOH_CONFIG_OVERRIDE", "ROS_DOMAIN_ID", "DISCO_RUNTIME", "DISCO_WARN_NO_ROUTER"):
            monkeypatch.setenv(k, env[k])
        capsys.readouterr()
        rc = main(list(args))
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(args, rc, out, err)

    return run


def test_node_topic_and_service_lists_show_the_talker(graph_env, talker, disco):
    r = disco_process(graph_env, "node", "list")
    assert r.returncode == 0, r.stderr
    nodes = r.stdout.split()
    assert "/cli_talker" in nodes
    assert not any(n.startswith("/_disco") for n in nodes), nodes  # the CLI's own node is hidden

    r = disco(graph_env, "topic", "list", "-t")
    assert r.returncode == 0, r.stderr
    assert "/cli_test/chatter [std_msgs/msg/String]" in r.stdout.splitlines(), r.stdout

    r = disco(graph_env, "service", "list", "-t")
    assert r.returncode == 0, r.stderr
    assert "/cli_talker/set [std_srvs/srv/SetBool]" in r.stdout.splitlines(), r.stdout


def test_node_info_and_topic_info(graph_env, talker, disco):
    r = disco(graph_env, "node", "info", "/cli_talker")
    assert r.returncode == 0, r.stderr
    lines = [ln.strip() for ln in r.stdout.splitlines()]
    pubs, servers = lines.index("Publishers:"), lines.index("Service Servers:")
    assert "/cli_test/chatter: std_msgs/msg/String" in lines[pubs:servers]
    assert "/cli_talker/set: std_srvs/srv/SetBool" in lines[servers:]
    r = disco(graph_env, "node", "info", "/no_such_node")
    assert r.returncode == 1 and "no node /no_such_node in the graph" in r.stderr

    r = disco(graph_env, "topic", "info", "/cli_test/chatter", "-v")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[:3] == ["Type: std_msgs/msg/String", "Publisher count: 1",
                                         "  /cli_talker [std_msgs/msg/String]"], r.stdout
    assert "Subscription count: 0" in r.stdout  # the CLI's own node isn't counted


def test_topic_echo_prints_yaml_messages(graph_env, talker, disco):
    r = disco(graph_env, "topic", "echo", "/cli_test/chatter", "-n", "2", "--timeout", "20")
    assert r.returncode == 0, r.stderr
    docs = [d for d in r.stdout.split("---\n") if d.strip()]
    assert len(docs) == 2, r.stdout
    nums = [int(d.strip().removeprefix("data: hello ")) for d in docs]
    assert nums[1] > nums[0] > 0


def test_topic_echo_of_a_silent_topic_times_out_clearly(graph_env, talker, disco):
    r = disco(graph_env, "topic", "echo", "/cli_test/nobody", "std_msgs/msg/String", "--timeout", "1")
    assert r.returncode == 1
    assert "no message on /cli_test/nobody within 1 s" in r.stderr
    r = disco(graph_env, "topic", "echo", "/cli_test/chatter", "std_msgs/msg/Nope", "--timeout", "1")
    assert r.returncode == 2 and "std_msgs/msg/Nope" in r.stderr


def test_topic_pub_reaches_an_echo_in_another_process(graph_env, talker, disco):
    echo = subprocess.Popen([sys.executable, "-m", "disco_ros", "topic", "echo", "/cli_test/pub",
                             "geometry_msgs/msg/Point", "--once", "--timeout", "60"],
                            env=graph_env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        r = disco(graph_env, "topic", "pub", "/cli_test/pub", "geometry_msgs/msg/Point",
                  "{x: 1.5, y: -2, z: 0.25}", "--once", "--timeout", "60")
        assert r.returncode == 0, r.stderr
        out, err = echo.communicate(timeout=60)
    finally:
        echo.kill()
    assert echo.returncode == 0, err
    assert yaml.safe_load(out.split("---")[0]) == {"x": 1.5, "y": -2.0, "z": 0.25}
    r = disco(graph_env, "topic", "pub", "/cli_test/pub", "geometry_msgs/msg/Point", "{w: 1}", "-1")
    assert r.returncode == 2 and "no field 'w'; fields: x, y, z" in r.stderr


def test_topic_hz_measures_the_rate(graph_env, talker, disco):
    r = disco(graph_env, "topic", "hz", "/cli_test/chatter", "--duration", "2", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["type"] == "std_msgs/msg/String" and out["messages"] >= 3
    assert out["rate_hz"] > 0 and out["min_s"] <= out["max_s"]


def test_service_call_with_a_yaml_request(graph_env, talker, disco):
    r = disco(graph_env, "service", "call", "/cli_talker/set", "std_srvs/srv/SetBool", "{data: true}")
    assert r.returncode == 0, r.stderr
    assert "success: true" in r.stdout and "message: set to True" in r.stdout, r.stdout
    r = disco(graph_env, "service", "call", "/cli_talker/set", "std_srvs/srv/SetBool", "{dta: true}")
    assert r.returncode == 2 and "no field 'dta'; fields: data" in r.stderr, r.stderr
    r = disco(graph_env, "service", "call", "/cli_talker/set", "std_srvs/srv/SetBool", "{data: 3}")
    assert r.returncode == 2 and "data: expected true/false, got 3" in r.stderr, r.stderr
    r = disco(graph_env, "service", "call", "/nobody/here", "std_srvs/srv/SetBool", "{data: true}",
              "--timeout", "1")
    assert r.returncode == 1 and "service /nobody/here not available within 1 s" in r.stderr


def test_bench_transport_json(graph_env, disco, tmp_path):
    png = tmp_path / "bench.png"
    r = disco(graph_env, "bench", "transport", "--json", "--count", "5", "--calls", "10",
              "--warmup", "2", "--points", "4096", "--png", str(png), timeout=120)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = json.loads(r.stdout)
    assert "_samples_ms" not in out
    c, s = out["pointcloud2"], out["service_call"]
    assert c["bytes"] == 4096 * 16 and c["samples"] == 5 and c["lost"] == 0
    assert s["samples"] == 10 and s["failed"] == 0
    for d in (c, s):
        assert 0 < d["min_ms"] <= d["median_ms"] <= d["p90_ms"] <= d["max_ms"]
        assert isinstance(d["meets_target"], bool)


def test_param_list_get_set_dump(graph_env, talker, disco):
    """`disco param` over the node's rcl_interfaces parameter services (what `ros2 param` uses)."""
    r = disco(graph_env, "param", "list", "/cli_talker")
    assert r.returncode == 0, r.stderr
    assert [ln.strip() for ln in r.stdout.splitlines()] == ["filter.window", "limits", "prefix", "rate_hz",
                                                            "topic", "use_sim_time"]
    r = disco(graph_env, "param", "get", "/cli_talker", "rate_hz")
    assert (r.returncode, r.stdout.strip()) == (0, "Double value is: 20.0"), r.stderr
    r = disco(graph_env, "param", "set", "/cli_talker", "rate_hz", "5")       # int widens to the double
    assert (r.returncode, r.stdout.strip()) == (0, "Set parameter successful"), r.stderr
    r = disco(graph_env, "param", "get", "/cli_talker", "rate_hz")
    assert r.stdout.strip() == "Double value is: 5.0"
    r = disco(graph_env, "param", "set", "/cli_talker", "rate_hz", "-1")      # the node's callback refuses
    assert r.returncode == 1 and "rate_hz must be > 0" in r.stderr, r.stderr
    r = disco(graph_env, "param", "set", "/cli_talker", "prefix", "[1, 2]")   # wrong type
    assert r.returncode == 1 and "does not match the declared type str" in r.stderr, r.stderr
    r = disco(graph_env, "param", "set", "/cli_talker", "nope", "1")
    assert r.returncode == 1 and "'nope' is not declared" in r.stderr, r.stderr
    r = disco(graph_env, "param", "set", "/cli_talker", "topic", "/elsewhere")   # read at start only
    assert r.returncode == 1 and "'topic' is read-only" in r.stderr, r.stderr
    r = disco(graph_env, "param", "get", "/cli_talker", "nope")
    assert r.returncode == 1 and "not set" in r.stderr
    r = disco(graph_env, "param", "dump", "/cli_talker")
    assert r.returncode == 0, r.stderr
    dumped = yaml.safe_load(r.stdout)["/cli_talker"]["ros__parameters"]
    assert dumped == {"filter.window": 5, "limits": [0.1, 0.2], "prefix": "hello", "rate_hz": 5.0,
                      "topic": "/cli_test/chatter", "use_sim_time": False}
    r = disco(graph_env, "param", "list", "/no_such_node", "--timeout", "0.5")
    assert r.returncode == 1 and "node /no_such_node not found" in r.stderr


def test_param_services_atomic_set_and_types(graph_env, talker, disco):
    """The other rcl_interfaces services through a plain `disco service call`: an atomic set with
    one bad parameter changes none of them; types and descriptors per name."""
    r = disco(graph_env, "service", "call", "/cli_talker/set_parameters_atomically",
              "rcl_interfaces/srv/SetParametersAtomically",
              "{parameters: [{name: rate_hz, value: {type: 3, double_value: 7.0}},"
              " {name: prefix, value: {type: 2, integer_value: 1}}]}")
    assert r.returncode == 0, r.stderr
    result = yaml.safe_load(r.stdout.split("response", 1)[1].split(":", 1)[1])["result"]
    assert result["successful"] is False and result["reason"].startswith("prefix:")
    r = disco(graph_env, "param", "get", "/cli_talker", "rate_hz")
    assert r.stdout.strip() != "Double value is: 7.0"                     # rolled back
    r = disco(graph_env, "service", "call", "/cli_talker/get_parameter_types",
              "rcl_interfaces/srv/GetParameterTypes", "{names: [rate_hz, prefix, limits, nope]}")
    assert r.returncode == 0, r.stderr
    assert yaml.safe_load(r.stdout.split("response", 1)[1].split(":", 1)[1])["types"] == [3, 4, 8, 0]
    r = disco(graph_env, "service", "call", "/cli_talker/describe_parameters",
              "rcl_interfaces/srv/DescribeParameters", "{names: [filter.window, topic]}")
    window, topic = yaml.safe_load(r.stdout.split("response", 1)[1].split(":", 1)[1])["descriptors"]
    assert (window["name"], window["type"], window["read_only"]) == ("filter.window", 2, False)
    assert (topic["name"], topic["type"], topic["read_only"]) == ("topic", 4, True)
