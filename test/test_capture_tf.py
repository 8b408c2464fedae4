"""capture's transform buffer: a spoofed /tf cannot move a camera whose frame came on /tf_static,
and a malformed transform is dropped instead of raising in the subscription callback."""
import numpy as np
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

from disco_ros.nodes.capture import TransformBuffer


def _tf(parent, child, xyz, quat=(0.0, 0.0, 0.0, 1.0)):
    t = TransformStamped(child_frame_id=child)
    t.header.frame_id = parent
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w) = quat
    return TFMessage(transforms=[t])


def test_a_dynamic_transform_of_a_static_camera_frame_is_refused():
    buf = TransformBuffer()
    assert buf.add(_tf("panda_link0", "front_color_optical_frame", (1.0, 0.0, 0.5)), static=True) == ([], [], [])
    refused, _, _ = buf.add(_tf("panda_link0", "front_color_optical_frame", (1.0, 0.3, 0.5)))
    assert refused == ["front_color_optical_frame"]
    assert np.allclose(buf.lookup("panda_link0", "front_color_optical_frame")[:3, 3], [1.0, 0.0, 0.5])
    # a dynamic frame keeps following /tf
    buf.add(_tf("panda_link0", "panda_hand", (0.3, 0.0, 0.4)))
    buf.add(_tf("panda_link0", "panda_hand", (0.3, 0.1, 0.4)))
    assert np.allclose(buf.lookup("panda_link0", "panda_hand")[:3, 3], [0.3, 0.1, 0.4])


def test_a_malformed_transform_is_dropped_not_raised():
    buf = TransformBuffer()
    _, bad, _ = buf.add(_tf("panda_link0", "left_color_optical_frame", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)))
    assert bad == ["left_color_optical_frame"] and buf.lookup("panda_link0", "left_color_optical_frame") is None
    _, bad, _ = buf.add(_tf("panda_link0", "x", (float("nan"), 0.0, 0.0)))
    assert bad == ["x"]
