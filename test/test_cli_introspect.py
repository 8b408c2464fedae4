"""Message <-> YAML conversion of the inspection CLI (disco_ros/cli/_introspect.py), no router:
nested messages, sequences of messages, numeric arrays, truncation, and errors naming the field."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from disco_ros import runtime as rt
from disco_ros.cli._introspect import FieldError, fill, is_hidden, to_plain, to_yaml


def test_fill_nested_messages_sequences_and_arrays():
    PoseArray = rt.get_interface("geometry_msgs/msg/PoseArray")
    msg = fill(PoseArray(), yaml.safe_load(
        "{header: {frame_id: panda_link0, stamp: {sec: 3}}, "
        "poses: [{position: {x: 0.5, y: -0.1}}, {orientation: {z: 1, w: 0}}]}"))
    assert msg.header.frame_id == "panda_link0" and msg.header.stamp.sec == 3
    assert len(msg.poses) == 2 and msg.poses[0].position.x == 0.5
    assert msg.poses[1].orientation.z == 1.0 and isinstance(msg.poses[1].orientation.z, float)
    JointState = rt.get_interface("sensor_msgs/msg/JointState")
    js = fill(JointState(), {"name": ["panda_joint1", "panda_joint2"], "position": [0.1, -0.2]})
    assert list(js.name) == ["panda_joint1", "panda_joint2"]
    assert np.allclose(np.asarray(js.position), [0.1, -0.2])
    # round trip through the plain form
    assert to_plain(js)["position"] == pytest.approx([0.1, -0.2])
    assert to_plain(msg)["poses"][0]["position"] == {"x": 0.5, "y": -0.1, "z": 0.0}


@pytest.mark.parametrize("data, message", [
    ({"poses": [{"position": {"x": "far"}}]}, r"poses\[0\]\.position\.x: expected a number, got 'far'"),
    ({"poses": [{"positon": {}}]}, r"poses\[0\]: no field 'positon'; fields: position, orientation"),
    ({"header": {"stamp": {"sec": 1.5}}}, r"header\.stamp\.sec: expected an integer, got 1\.5"),
    ({"header": "base"}, r"header: expected a mapping of field values, got 'base'"),
    ({"poses": {"x": 1}}, r"poses: expected a list"),
])
def test_fill_errors_name_the_field(data, message):
    PoseArray = rt.get_interface("geometry_msgs/msg/PoseArray")
    with pytest.raises(FieldError, match=message):
        fill(PoseArray(), data)


def test_to_yaml_truncates_long_arrays_and_can_hide_them():
    PointCloud2 = rt.get_interface("sensor_msgs/msg/PointCloud2")
    cloud = PointCloud2(width=200, data=np.arange(200, dtype=np.uint8))
    plain = to_plain(cloud, truncate=10)
    assert plain["data"] == list(range(10)) + ["..."]
    assert to_plain(cloud, no_arr=True)["data"] == "<sequence: 200 elements>"
    assert yaml.safe_load(to_yaml(cloud, truncate=None))["data"] == list(range(200))


def test_hidden_names():
    assert is_hidden("/_disco_echo_12") and is_hidden("/disco/_action/status")
    assert not is_hidden("/disco/language_grasp")
