"""The orchestrator's MarkerArray: keyframes as spheres, approach keyframes as arrows."""
import numpy as np


def test_approach_keyframes_are_arrows_that_end_at_the_keyframe():
    from disco_msgs.msg import Keyframe
    from disco_ros import convert
    from disco_ros.nodes.orchestrator import build_markers, marker_keyframes

    pos = Keyframe(type=Keyframe.TYPE_POSITION, part="rim")
    pos.position = convert.array_to_point(np.array([0.5, 0.1, 0.08]))
    app = Keyframe(type=Keyframe.TYPE_APPROACH, part="rim")
    app.position = pos.position
    app.direction.z = -1.0
    kf = marker_keyframes([pos, app])
    assert kf[0][2] is None and np.allclose(kf[1][2], [0, 0, -1])
    ms = build_markers(kf, []).markers
    spheres = [m for m in ms if m.ns == "keyframes"]
    arrows = [m for m in ms if m.ns == "approach"]
    assert len(spheres) == 1 and len(arrows) == 1 and arrows[0].type == 0
    tail, head = (convert.point_to_array(p) for p in arrows[0].points)
    assert np.allclose(head, [0.5, 0.1, 0.08]) and tail[2] > head[2]      # from above, down onto the rim
