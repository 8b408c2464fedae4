"""Message <-> YAML conversion of the inspection CLI (disco_ros/introspect.py) on rclpy's
generated messages, no graph: nested messages, sequences of messages, numeric sequences
(array.array), fixed arrays (numpy), octets, truncation, and errors naming the field."""
from __future__ import annotations

import array

import numpy as np
import pytest
import yaml

from disco_ros import runtime as rt
from disco_ros.introspect import FieldError, fill, is_hidden, message_from_yaml, to_plain, to_yaml


def test_fill_nested_messages_sequences_and_arrays():
    PoseArray = rt.get_interface("geometry_msgs/msg/PoseArray")
    msg = fill(PoseArray(), yaml.safe_load(
        "{header: {frame_id: panda_link0, stamp: {sec: 3}}, "
        "poses: [{position: {x: 0.5, y: -0.1}}, {orientation: {z: 1, w: 0}}]}"))
    assert msg.header.frame_id == "panda_link0" and msg.header.stamp.sec == 3
    assert len(msg.poses) == 2 and msg.poses[0].position.x == 0.5
    assert msg.poses[1].orientation.z == 1.0 and isinstance(msg.poses[1].orientation.z, float)
    JointState = rt.get_interface("sensor_msgs/msg/JointState")
    js = fill(JointState(), {"name": ["panda_joint1", "panda_joint2"], "position": [0, -0.2]})
    assert list(js.name) == ["panda_joint1", "panda_joint2"]
    assert isinstance(js.position, array.array) and list(js.position) == [0.0, -0.2]  # ints widened
    # round trip through the plain form
    assert to_plain(js)["position"] == pytest.approx([0.0, -0.2])
    assert to_plain(msg)["poses"][0]["position"] == {"x": 0.5, "y": -0.1, "z": 0.0}


def test_fixed_arrays_and_octets():
    CameraInfo = rt.get_interface("sensor_msgs/msg/CameraInfo")
    info = fill(CameraInfo(), {"k": [500, 0, 320, 0, 500, 240, 0, 0, 1], "d": [0.1]})
    assert isinstance(info.k, np.ndarray) and info.k[0] == 500.0 and info.k.dtype == np.float64
    plain = to_plain(info)
    assert plain["k"] == [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0]
    assert all(type(v) is float for v in plain["k"]) and plain["d"] == [0.1]
    assert yaml.safe_load(to_yaml(info))["roi"]["do_rectify"] is False
    with pytest.raises(FieldError, match=r"^k: expected 9 elements, got 2$"):
        fill(CameraInfo(), {"k": [1, 2]})
    ByteMultiArray = rt.get_interface("std_msgs/msg/ByteMultiArray")
    b = fill(ByteMultiArray(), {"data": [1, 255]})
    assert to_plain(b)["data"] == [1, 255]
    with pytest.raises(FieldError, match=r"data\[1\]: 256 is out of range for octet \[0, 255\]"):
        fill(ByteMultiArray(), {"data": [1, 256]})
    UInt8 = rt.get_interface("std_msgs/msg/UInt8")
    with pytest.raises(FieldError, match=r"^data: -1 is out of range for uint8 \[0, 255\]$"):
        fill(UInt8(), {"data": -1})


@pytest.mark.parametrize("data, message", [
    ({"poses": [{"position": {"x": "far"}}]}, r"poses\[0\]\.position\.x: expected a number, got 'far'"),
    ({"poses": [{"positon": {}}]}, r"poses\[0\]: no field 'positon'; fields: position, orientation"),
    ({"header": {"stamp": {"sec": 1.5}}}, r"header\.stamp\.sec: expected an integer, got 1\.5"),
    ({"header": {"frame_id": 3}}, r"header\.frame_id: expected a string, got 3"),
    ({"header": "base"}, r"header: expected a mapping of field values, got 'base'"),
    ({"poses": {"x": 1}}, r"poses: expected a list"),
])
def test_fill_errors_name_the_field(data, message):
    PoseArray = rt.get_interface("geometry_msgs/msg/PoseArray")
    with pytest.raises(FieldError, match=message):
        fill(PoseArray(), data)


def test_to_yaml_truncates_long_arrays_and_can_hide_them():
    PointCloud2 = rt.get_interface("sensor_msgs/msg/PointCloud2")
    cloud = PointCloud2(width=200, data=array.array("B", range(200)))
    plain = to_plain(cloud, truncate=10)
    assert plain["data"] == list(range(10)) + ["..."]
    assert to_plain(cloud, no_arr=True)["data"] == "<sequence: 200 elements>"
    assert yaml.safe_load(to_yaml(cloud, truncate=None))["data"] == list(range(200))
    String = rt.get_interface("std_msgs/msg/String")
    assert to_plain(String(data="x" * 20), truncate=4) == {"data": "xxxx..."}


def test_message_from_yaml_reports_what_is_wrong(capsys):
    iface, req = message_from_yaml("disco service call", "request", "std_srvs/srv/SetBool",
                                   "{data: true}", make=lambda i: i.Request())
    assert req.data is True and iface.__name__ == "SetBool"
    assert message_from_yaml("cmd", "message", "std_msgs/msg/Nope", "{}") is None
    assert "cmd: unknown interface 'std_msgs/msg/Nope'" in capsys.readouterr().err
    assert message_from_yaml("cmd", "message", "std_msgs/msg/String", "{data: [") is None
    assert "cmd: the values are not valid YAML" in capsys.readouterr().err
    assert message_from_yaml("cmd", "message", "std_msgs/msg/String", "{data: 1}") is None
    assert "cmd: bad message field: data: expected a string, got 1" in capsys.readouterr().err


def test_hidden_names():
    assert is_hidden("/_disco_cli_echo_12") and is_hidden("/disco/_action/status")
    assert not is_hidden("/disco/language_grasp")
