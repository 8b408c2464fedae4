"""disco_ros.convert: numpy <-> message round trips through real CDR bytes of the active backend."""
import numpy as np
import pytest
import rclpy.serialization

from disco_core.geometry import make_transform, quat_to_matrix
from disco_ros import convert
from disco_ros import runtime as rt


def _cdr_round_trip(msg, type_name):
    """Serialise and parse back, so the test sees what a subscriber in another process sees."""
    return rclpy.serialization.deserialize_message(rclpy.serialization.serialize_message(msg), rt.get_interface(type_name))


def test_cloud_round_trip_keeps_points_and_colours():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, size=(500, 3)).astype(np.float32)
    cols = rng.integers(0, 256, size=(500, 3), dtype=np.uint8)
    msg = _cdr_round_trip(convert.cloud_to_msg(pts, cols, frame_id="panda_link0", stamp_ns=1_500_000_000),
                          "sensor_msgs/msg/PointCloud2")
    p2, c2 = convert.msg_to_cloud(msg, with_colors=True)
    assert np.array_equal(p2.astype(np.float32), pts)
    assert np.array_equal(c2, cols)
    assert msg.header.frame_id == "panda_link0"
    assert convert.ns_from_stamp(msg.header.stamp) == 1_500_000_000


def test_cloud_with_foreign_layout_is_read_by_field_offsets():
    """A realsense-like cloud: padding after xyz, rgb at offset 16, point_step 32."""
    PointField = rt.get_interface("sensor_msgs/msg/PointField")
    n = 7
    rows = np.zeros((n, 32), np.uint8)
    xyz = np.arange(n * 3, dtype=np.float32).reshape(n, 3)
    rows[:, 0:12] = xyz.view(np.uint8).reshape(n, 12)
    msg = rt.get_interface("sensor_msgs/msg/PointCloud2")(
        height=1, width=n, point_step=32, row_step=32 * n, data=rows.reshape(-1),
        fields=[PointField(name=a, offset=4 * i, datatype=7, count=1) for i, a in enumerate("xyz")]
        + [PointField(name="rgb", offset=16, datatype=7, count=1)])
    assert np.array_equal(convert.msg_to_cloud(msg), xyz)


def test_truncated_cloud_names_the_field():
    msg = convert.cloud_to_msg(np.zeros((10, 3)))
    msg.data = np.asarray(msg.data)[:-5]
    with pytest.raises(convert.ConversionError, match="PointCloud2.data"):
        convert.msg_to_cloud(msg)


@pytest.mark.parametrize("encoding,shape,dtype", [("rgb8", (4, 5, 3), np.uint8), ("16UC1", (4, 5), np.uint16),
                                                  ("32FC1", (3, 2), np.float32), ("mono8", (2, 9), np.uint8)])
def test_image_round_trip(encoding, shape, dtype):
    rng = np.random.default_rng(1)
    img = (rng.uniform(0, 200, size=shape)).astype(dtype)
    back = convert.msg_to_image(_cdr_round_trip(convert.image_to_msg(img, encoding, "cam"), "sensor_msgs/msg/Image"))
    assert back.dtype == img.dtype and np.array_equal(back, img)


def test_image_with_wrong_shape_is_rejected():
    with pytest.raises(convert.ConversionError, match="encoding"):
        convert.image_to_msg(np.zeros((4, 4), np.uint8), "rgb8")


def test_pose_and_transform_round_trip():
    q = np.array([0.1, -0.4, 0.3, 0.85])
    T = make_transform(quat_to_matrix(q), [0.5, -0.2, 0.3])
    assert np.allclose(convert.pose_to_matrix(convert.matrix_to_pose(T)), T)
    assert np.allclose(convert.transform_to_matrix(convert.matrix_to_transform(T)), T)


def test_camera_info_intrinsics():
    K = np.array([[615.0, 0, 320], [0, 615.0, 240], [0, 0, 1]])
    msg = _cdr_round_trip(convert.camera_info_to_msg(K, 640, 480, "front_color_optical_frame"),
                          "sensor_msgs/msg/CameraInfo")
    assert np.allclose(convert.msg_to_intrinsics(msg), K)
    with pytest.raises(convert.ConversionError, match="CameraInfo.k"):
        convert.msg_to_intrinsics(rt.get_interface("sensor_msgs/msg/CameraInfo")())
