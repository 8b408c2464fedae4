"""--ros-args parsing, params files, remaps and name resolution (no router needed)."""
from __future__ import annotations

import textwrap

import pytest

from disco_ros.runtime._args import (
    NameResolver,
    RosArgs,
    RosArgsError,
    expand_name,
    load_params_file,
    parse_ros_args,
    remove_ros_args,
)


def test_parse_ros_args_all_forms(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("x: {ros__parameters: {}}\n")
    a = parse_ros_args(["prog", "--mine", "--ros-args", "-r", "cloud:=/cam/points", "--remap",
                        "capture:__ns:=/cell", "-p", "voxel:=0.01", "--param", "names:=[a, b]",
                        "-p", "capture:flag:=true", "--params-file", str(f), "--log-level", "debug",
                        "--", "tail"])
    assert a.unparsed == ["prog", "--mine", "tail"]
    assert a.remaps == [(None, "cloud", "/cam/points"), ("capture", "__ns", "/cell")]
    assert a.params == [(None, "voxel", 0.01), (None, "names", ["a", "b"]), ("capture", "flag", True)]
    assert a.params_files == [str(f)] and a.log_level == "debug"
    assert remove_ros_args(["prog", "--ros-args", "-p", "a:=1"]) == ["prog"]
    with pytest.raises(RosArgsError, match="-p expects"):
        parse_ros_args(["--ros-args", "-p", "novalue"])
    with pytest.raises(RosArgsError, match="unknown ROS argument"):
        parse_ros_args(["--ros-args", "--bogus"])
    with pytest.raises(RosArgsError, match="needs a value"):
        parse_ros_args(["--ros-args", "-r"])


def test_params_file_node_keys_wildcards_nesting(tmp_path):
    f = tmp_path / "params.yaml"
    f.write_text(textwrap.dedent("""
        /**:
          ros__parameters:
            use_sim_time: true
            shared: 1
        capture:
          ros__parameters:
            voxel_size: 0.004
            cameras: [front, left]
            filter: {min_z: 0.01, max_z: 0.5}
            shared: 2
        /cell/grasp_sampler:
          ros__parameters:
            num_samples: 64
        other:
          ros__parameters:
            voxel_size: 9.0
    """))
    p = load_params_file(str(f), "/capture")
    assert p == {"use_sim_time": True, "shared": 2, "voxel_size": 0.004, "cameras": ["front", "left"],
                 "filter.min_z": 0.01, "filter.max_z": 0.5}
    assert load_params_file(str(f), "/cell/grasp_sampler")["num_samples"] == 64
    assert "num_samples" not in load_params_file(str(f), "/grasp_sampler")
    bad = tmp_path / "bad.yaml"
    bad.write_text("capture: [1, 2\n")
    with pytest.raises(RosArgsError, match="not valid YAML"):
        load_params_file(str(bad), "/capture")
    with pytest.raises(RosArgsError, match="cannot read"):
        load_params_file(str(tmp_path / "missing.yaml"), "/capture")


def test_name_expansion_and_remaps():
    assert expand_name("~/capture", "capture", "/") == "/capture/capture"
    assert expand_name("~/capture", "capture", "/cell") == "/cell/capture/capture"
    assert expand_name("points", "n", "/cell") == "/cell/points"
    assert expand_name("/abs/x", "n", "/cell") == "/abs/x"
    with pytest.raises(ValueError):
        expand_name("bad name", "n", "/")
    args = parse_ros_args(["--ros-args", "-r", "__node:=cam0", "-r", "__ns:=/rig", "-r",
                           "image:=/front/color/image_raw", "-r", "~/out:=/shared/out",
                           "-r", "other_node:x:=/never"])
    r = NameResolver(args, "camera", "/")
    assert (r.node_name, r.namespace) == ("cam0", "/rig")
    assert r.resolve("image") == "/front/color/image_raw"
    assert r.resolve("~/out") == "/shared/out"
    assert r.resolve("x") == "/rig/x"  # rule for another node ignored
    assert r.resolve("~/capture") == "/rig/cam0/capture"


def test_node_parameters_from_file_and_overrides(tmp_path, monkeypatch):
    """declare/get_parameter on a zenoh-backend node (one in-process session, no router)."""
    monkeypatch.setenv("DISCO_RUNTIME", "zenoh")
    monkeypatch.setenv("DISCO_ROUTER_WAIT_S", "0")
    monkeypatch.setenv("DISCO_WARN_NO_ROUTER", "0")
    monkeypatch.setenv("ZENOH_CONFIG_OVERRIDE", 'connect/endpoints=[];listen/endpoints=["tcp/127.0.0.1:0"]')
    from disco_ros import runtime as rt

    f = tmp_path / "capture.yaml"
    f.write_text("capture:\n  ros__parameters:\n    voxel_size: 1\n    mode: fast\n    gains: [1, 2]\n")
    if rt.ok():  # a context another test left open (bound to its router): start clean
        rt.shutdown()
    rt.init(args=["prog", "--ros-args", "--params-file", str(f), "-p", "mode:=slow", "-r", "__ns:=/cell"])
    try:
        node = rt.Node("capture")
        assert node.get_namespace() == "/cell" and node.get_fully_qualified_name() == "/cell/capture"
        assert node.declare_parameter("voxel_size", 0.005).value == 1.0  # int in YAML, float declared
        assert isinstance(node.get_parameter("voxel_size").value, float)
        assert node.declare_parameter("mode", "auto").value == "slow"  # -p beats the file
        assert node.declare_parameter("gains", [0.0]).value == [1.0, 2.0]
        assert node.declare_parameter("untouched", 3).value == 3
        assert node.get_parameter("use_sim_time").value is False
        with pytest.raises(rt.ParameterNotDeclaredException):
            node.get_parameter("nope")
        with pytest.raises(rt.InvalidParameterValueException, match="mode"):
            node.set_parameters([rt.Parameter("mode", value=5)])
        node.set_parameters([rt.Parameter("untouched", value=4)])
        assert node.get_parameter("untouched").value == 4
        node.add_on_set_parameters_callback(
            lambda ps: rt.SetParametersResult(all(p.value < 10 for p in ps), "must be < 10"))
        res = node.set_parameters([rt.Parameter("untouched", value=11), rt.Parameter("untouched", value=5)])
        assert [r.successful for r in res] == [False, True] and res[0].reason == "must be < 10"
        assert node.get_parameter("untouched").value == 5
        pub = node.create_publisher(rt.get_interface("std_msgs/msg/String"), "~/scene_cloud", 1)
        assert pub.topic_name == "/cell/capture/scene_cloud"
        node.destroy_node()
    finally:
        rt.shutdown()


@pytest.mark.parametrize("var, value", [("ROS_DOMAIN_ID", "one"), ("ROS_DOMAIN_ID", "-1"),
                                        ("DISCO_ROUTER_WAIT_S", "3s"), ("DISCO_EXECUTOR_THREADS", "2.5")])
def test_bad_environment_numbers_name_the_variable(monkeypatch, var, value):
    """Checked before the Zenoh session opens: nothing is left running behind the error."""
    from disco_ros.runtime._zenoh import Context

    monkeypatch.setenv(var, value)
    with pytest.raises(ValueError, match=f"{var}='{value}'"):
        Context(RosArgs())
