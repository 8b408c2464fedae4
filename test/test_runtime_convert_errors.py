"""disco_ros.convert refuses inputs it would otherwise turn into garbage, naming the field."""
from __future__ import annotations

import numpy as np
import pytest

from disco_ros import convert
from disco_ros import runtime as rt


def test_cloud_shapes_are_checked_not_silently_reshaped():
    with pytest.raises(convert.ConversionError, match=r"points: need \(N, 3\)"):
        convert.cloud_to_msg(np.zeros((12, 4)))  # would have become 16 garbage points
    with pytest.raises(convert.ConversionError, match="colors: need"):
        convert.cloud_to_msg(np.zeros((4, 3)), np.zeros((3, 4), np.uint8))
    assert convert.cloud_to_msg([], []).width == 0
    organised = np.arange(2 * 3 * 3, dtype=float).reshape(2, 3, 3)
    assert np.array_equal(convert.msg_to_cloud(convert.cloud_to_msg(organised)), organised.reshape(-1, 3))


def test_unknown_pointfield_datatype_is_named():
    msg = convert.cloud_to_msg(np.zeros((2, 3)))
    msg.fields[1].datatype = 9
    with pytest.raises(convert.ConversionError, match=r"fields\['y'\].datatype 9"):
        convert.msg_to_cloud(msg)


def test_image_needs_two_or_three_dims():
    with pytest.raises(convert.ConversionError, match="does not match"):
        convert.image_to_msg(np.zeros(5, np.uint8), "mono8")


def test_zero_quaternion_in_a_transform_is_named():
    tf = convert.matrix_to_transform(np.eye(4))
    assert np.allclose(convert.transform_to_matrix(tf), np.eye(4))
    tf.rotation = rt.get_interface("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(convert.ConversionError, match="Transform.rotation"):
        convert.transform_to_matrix(tf)
