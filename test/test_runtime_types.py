"""Interface types of the Zenoh backend: defaults, kwargs, numpy fields, srv/action splitting,
RIHS01 hashes, CDR round trips and clear errors (no router needed)."""
from __future__ import annotations

import numpy as np
import pytest

from disco_ros.runtime import _types as T


def test_defaults_and_kwargs():
    P = T.get_interface("sensor_msgs/msg/CameraInfo")
    m = P()
    assert m.height == 0 and m.distortion_model == "" and m.header.frame_id == ""
    assert isinstance(m.k, np.ndarray) and m.k.shape == (9,) and m.k.dtype == np.float64 and not m.k.any()
    assert isinstance(m.d, np.ndarray) and m.d.size == 0
    assert P(height=480, k=list(range(9))).k.dtype == np.float64
    with pytest.raises(TypeError, match="no field 'heigth'"):
        P(heigth=1)
    with pytest.raises(ValueError, match="expected 9 values"):
        P(k=[1.0, 2.0])
    with pytest.raises(TypeError, match="frame_id"):
        T.get_interface("std_msgs/msg/Header")(frame_id=3)
    # nested defaults are distinct objects
    a, b = P(), P()
    a.header.frame_id = "x"
    assert b.header.frame_id == ""


def test_services_and_actions_split_like_rosidl():
    S = T.get_interface("disco_msgs/srv/SampleGrasps")
    assert S.Request().num_samples == 0 and S.Response().message == ""
    A = T.get_interface("control_msgs/action/FollowJointTrajectory")
    assert A.Result.GOAL_TOLERANCE_VIOLATED == -5
    req = A.Impl.SendGoalService.Request()
    assert req.goal_id.uuid.shape == (16,) and req.goal.trajectory.joint_names == []
    assert A.Impl.GetResultService.Response().status == 0
    assert A.Impl.FeedbackMessage().feedback.joint_names == []
    G = T.get_interface("control_msgs/action/GripperCommand")
    assert G.Goal().command.max_effort == 0.0
    assert T.get_interface("std_srvs/srv/Empty").Request().structure_needs_at_least_one_member == 0
    with pytest.raises(LookupError, match="unknown interface"):
        T.get_interface("disco_msgs/srv/NoSuchThing")
    with pytest.raises(LookupError, match="pkg/msg"):
        T.get_interface("just_a_name")


def test_rihs01_hashes_match_ros2():
    # published by ROS 2 (std_msgs/msg/String) and by ros2_pyterfaces for the others
    assert T.type_hash("std_msgs/msg/String") == \
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    pytest.importorskip("ros2_pyterfaces")
    from ros2_pyterfaces.cyclone.sensor_msgs.msg import PointCloud2
    from ros2_pyterfaces.cyclone.std_srvs.srv import SetBool, Trigger

    assert T.type_hash("std_srvs/srv/Trigger") == Trigger.hash_rihs01()
    assert T.type_hash("std_srvs/srv/SetBool") == SetBool.hash_rihs01()
    assert T.type_hash("sensor_msgs/msg/PointCloud2") == PointCloud2.hash_rihs01()
    assert T.dds_type_name("control_msgs/action/FollowJointTrajectory_SendGoal") == \
        "control_msgs::action::dds_::FollowJointTrajectory_SendGoal_"
    assert T.ros_type_name("std_srvs::srv::dds_::Trigger_") == "std_srvs/srv/Trigger"


def test_cdr_round_trip_and_late_assignments():
    JT = T.get_interface("trajectory_msgs/msg/JointTrajectory")
    Pt = T.get_interface("trajectory_msgs/msg/JointTrajectoryPoint")
    m = JT(joint_names=["a", "b"])
    m.points = [Pt(positions=[1, 2])]
    m.points[0].velocities = [0.5, 0.25]  # a list assigned after construction
    m.points[0].time_from_start.sec = 3
    raw = T.serialize(m, "trajectory_msgs/msg/JointTrajectory")
    back = T.deserialize(bytearray(raw), "trajectory_msgs/msg/JointTrajectory")
    assert type(back) is JT
    assert back.joint_names == ["a", "b"]
    assert np.array_equal(back.points[0].positions, [1.0, 2.0])
    assert np.array_equal(back.points[0].velocities, [0.5, 0.25])
    assert back.points[0].time_from_start.sec == 3
    back.points[0].positions[0] = 9.0  # writable arrays
    with pytest.raises(TypeError, match="expected a trajectory_msgs/msg/JointTrajectory"):
        T.serialize(Pt(), "trajectory_msgs/msg/JointTrajectory")
    m.points = ["not a point"]
    with pytest.raises(TypeError, match="points"):
        T.serialize(m, "trajectory_msgs/msg/JointTrajectory")


def test_malformed_cdr_raises():
    with pytest.raises(Exception):
        T.deserialize(b"\x00\x01\x00\x00\xff\xff\xff\x7f", "std_msgs/msg/String")
    with pytest.raises(Exception):
        T.deserialize(b"junk", "sensor_msgs/msg/PointCloud2")



def test_sequence_fields_refuse_a_str():
    """A str for a sequence field would go out as one string per character: refuse it as rclpy does."""
    JT = T.get_interface("trajectory_msgs/msg/JointTrajectory")
    with pytest.raises(TypeError, match="joint_names: expected a sequence, got str"):
        JT(joint_names="panda_joint1")
    with pytest.raises(TypeError, match="joint_names: expected str items, got int"):
        JT(joint_names=["a", 1])
    assert JT(joint_names=("a", "b")).joint_names == ["a", "b"]
    m = JT()
    m.joint_names = "panda_joint1"  # assigned after construction: caught when serialized
    with pytest.raises(TypeError, match="joint_names"):
        T.serialize(m, "trajectory_msgs/msg/JointTrajectory")


def test_serialize_message_like_rclpy():
    """rt.serialize_message / rt.deserialize_message: rclpy.serialization's names and semantics."""
    from disco_ros import runtime as rt

    String = rt.get_interface("std_msgs/msg/String")
    raw = rt.serialize_message(String(data="hi"))
    # CDR little-endian encapsulation header, uint32 length incl. NUL, the characters
    assert type(raw) is bytes and raw == b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"
    back = rt.deserialize_message(raw, String)
    assert type(back) is String and back.data == "hi"
    Req = rt.get_interface("disco_msgs/srv/SampleGrasps").Request  # service parts are messages too
    req = Req(num_samples=7)
    assert rt.deserialize_message(bytearray(rt.serialize_message(req)), Req).num_samples == 7
    JT = rt.get_interface("trajectory_msgs/msg/JointTrajectory")
    m = JT(joint_names=["a"], points=[rt.get_interface("trajectory_msgs/msg/JointTrajectoryPoint")(
        positions=[0.5])])
    assert rt.serialize_message(m) == bytes(T.serialize(m, "trajectory_msgs/msg/JointTrajectory"))
    assert np.array_equal(rt.deserialize_message(memoryview(rt.serialize_message(m)), JT).points[0].positions,
                          [0.5])
    with pytest.raises(TypeError, match="message instance"):
        rt.serialize_message(String)
    with pytest.raises(TypeError, match="message instance"):
        rt.serialize_message("hi")
    m.joint_names = "not a list of names"
    with pytest.raises(TypeError, match="joint_names"):
        rt.serialize_message(m)
    with pytest.raises(TypeError, match="message class"):
        rt.deserialize_message(raw, String(data="x"))
    with pytest.raises(TypeError, match="message class"):
        rt.deserialize_message(raw, rt.get_interface("std_srvs/srv/Trigger"))
    with pytest.raises(ValueError, match="not a valid std_msgs/msg/String"):
        rt.deserialize_message(raw[:6], String)
