"""Robot self-filtering (issue #25): with the arm left over the table, the hand among the objects,
capture without the filter names the hand as an object; with the filter (URDF collision geometry
at the rendered joint state, padded) no object is at the hand and the real object is still found.
Also measures the filter's cost per capture (printed with -s)."""
import time

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from disco_core.perception.pipeline import Frame, capture  # noqa: E402
from sim_bridge import SceneSpec, make_scene  # noqa: E402

SEED = 7
CAMERAS = ("front", "left", "top")


@pytest.fixture(scope="module")
def self_filter():
    from disco_core.perception.self_filter import RobotSelfFilter

    return RobotSelfFilter(padding=0.01)


@pytest.fixture(scope="module")
def arm_over_table(self_filter):
    """(frames, joint state dict, TCP position (3,), ground truth) with the hand 10 cm above the
    table, 15 cm beside the bottle, fingers down and open."""
    sc = make_scene(SEED, SceneSpec(families=["bottle"]))
    try:
        gt = sc.ground_truth()
        obj = gt[0].T_base_obj[:3, 3]
        side = -1.0 if obj[1] > 0 else 1.0
        target = np.array([obj[0], obj[1] + side * 0.15, 0.10])
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])                       # approach straight down
        T[:3, 3] = target
        ik = self_filter.kin.ik(T)
        assert ik.success, ik
        sc.reset_robot(ik.q, width=0.08)
        frames = []
        for c in CAMERAS:
            f = sc.render_rgbd(c, noise=True)
            frames.append(Frame(c, f.rgb, f.depth_mm, f.K, f.T_base_optical))
        joints = dict(zip(self_filter.joint_names, ik.q))
        joints.update({"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04})
        yield frames, joints, sc.tcp_pose()[:3, 3].copy(), gt
    finally:
        sc.close()


def _near(objects, xy, r):
    return [o for o in objects if np.linalg.norm(o.centroid[:2] - xy[:2]) < r]


def test_without_the_filter_the_hand_is_an_object(arm_over_table):
    frames, _, tcp, _ = arm_over_table
    res, _ = capture(frames)
    assert _near(res.objects, tcp, 0.06), [o.centroid for o in res.objects]


def test_with_the_filter_no_object_is_at_the_hand_and_the_bottle_stays(arm_over_table, self_filter):
    frames, joints, tcp, gt = arm_over_table
    res, _ = capture(frames, body_filter=lambda pts: self_filter.keep_mask(pts, joints))
    assert not _near(res.objects, tcp, 0.08), [(o.centroid, o.num_points if hasattr(o, "num_points") else len(o.points))
                                               for o in _near(res.objects, tcp, 0.08)]
    assert res.num_robot > 100
    bottle = gt[0].T_base_obj[:3, 3]
    assert len(res.objects) == 1 and np.linalg.norm(res.objects[0].centroid[:2] - bottle[:2]) < 0.05
    # nor is the hand in the scene cloud the executor avoids
    assert not np.any(np.linalg.norm(res.points[:, :2] - tcp[:2], axis=1) < 0.03)


def test_the_filter_costs_a_few_milliseconds_per_capture(arm_over_table, self_filter):
    frames, joints, _, _ = arm_over_table
    timings = {}
    capture(frames, timings=timings, body_filter=lambda pts: self_filter.keep_mask(pts, joints))
    t0 = time.perf_counter()
    for _ in range(5):
        capture(frames, timings=timings, body_filter=lambda pts: self_filter.keep_mask(pts, joints))
    per_capture = (time.perf_counter() - t0) / 5
    ms = timings["self_filter"] / 6 * 1000
    print(f"self_filter {ms:.1f} ms per capture (whole capture {per_capture * 1000:.0f} ms, "
          f"back-projection {timings['backproject'] / 6 * 1000:.0f} ms)")
    # relative, as the test machine's load varies: a small part of the capture
    assert ms < 0.2 * per_capture * 1000, timings


def test_a_joint_state_without_the_arm_is_refused_naming_the_joints(self_filter):
    with pytest.raises(KeyError, match="panda_joint1"):
        self_filter.keep_mask(np.zeros((3, 3)), {"panda_finger_joint1": 0.04})
    keep = self_filter.keep_mask(np.array([[0.6, 0.0, 0.02], [0.0, 0.0, 0.3]]),
                                 dict(zip(self_filter.joint_names, self_filter.kin.home)))
    assert keep.tolist() == [True, False]        # the table in front stays; a point in link 1-3 goes
