"""The hand screen: a grasp whose open hand meets an observed point on its way in is rejected, one
that straddles a thin wall with its fingers is kept; the pick keeps clear samples in rank order."""
import numpy as np
import pytest

from disco_core.geometry import make_transform
from disco_core.grasps.screen import HandSweepScreen, pick_clear

WALL_TOP = 0.06


def _box_points(lo, hi, step=0.002):
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


# a 5 mm wall, 6 cm long and 6 cm high, in the x-z plane: what a mug's rim is to a pinch
WALL = _box_points((-0.03, -0.0025, 0.0), (0.03, 0.0025, WALL_TOP))
# top down (TCP z = -z), closing along y: the fingers straddle the wall
R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def _grasp(y=0.0, z=0.04):
    return make_transform(R_DOWN, np.array([0.0, y, z]))


@pytest.fixture(scope="module")
def screen():
    return HandSweepScreen(approach=0.10)


def test_a_pinch_across_the_wall_is_clear_and_one_with_a_finger_in_it_is_not(screen):
    T = np.stack([_grasp(), _grasp(y=0.015), _grasp(y=-0.015), _grasp(z=-0.01)])
    clear = screen.clear(T, np.full(4, 0.03), WALL)
    # centred: the wall lies between the fingers; 1.5 cm off: a finger is inside the wall;
    # 1 cm below the wall's top, the palm (5.8 cm behind the TCP) would be inside it too
    assert clear.tolist() == [True, False, False, False]


def test_the_approach_is_swept_not_just_the_grasp_pose(screen):
    # a ledge above the hand at the grasp (its flange is 10.3 cm behind the TCP), where the hand
    # passes on its way down from the pre-grasp 10 cm up
    ledge = _box_points((-0.01, 0.012, 0.20), (0.01, 0.03, 0.21))
    cloud = np.concatenate([WALL, ledge])
    T = _grasp()[None]
    assert not screen.clear(T, [0.03], cloud)[0]
    assert HandSweepScreen(screen.cc, approach=0.0).clear(T, [0.03], cloud)[0]   # the grasp pose alone is free
    assert screen.clear(T, [0.03], WALL)[0]


def test_a_wider_opening_is_checked_as_wide(screen):
    # a post 5 cm to the side of the wall: beyond a 3 cm hand's finger (1.5-3.5 cm out), where an
    # 8 cm one's finger is (4-6 cm out)
    post = _box_points((-0.005, 0.05, 0.03), (0.005, 0.056, WALL_TOP))
    cloud = np.concatenate([WALL, post])
    T = np.stack([_grasp(), _grasp()])
    assert screen.clear(T, [0.03, 0.08], cloud).tolist() == [True, False]


def test_pick_clear_keeps_rank_order_and_fills_with_the_best_unclear():
    clear = np.array([False, True, False, True, True, False])
    keep, unclear = pick_clear(clear, 2)
    assert keep.tolist() == [1, 3] and unclear == 0
    keep, unclear = pick_clear(clear, 5)
    assert keep.tolist() == [1, 3, 4, 0, 2] and unclear == 2
    keep, unclear = pick_clear(np.zeros(3, bool), 2)
    assert keep.tolist() == [0, 1] and unclear == 2
    with pytest.raises(ValueError, match="n: 7"):
        pick_clear(clear, 7)


def test_sample_result_take_selects_every_per_sample_field():
    from disco_core.grasps.sampler import SampleResult

    n = 5
    r = SampleResult(np.stack([np.eye(4) * (k + 1) for k in range(n)]), np.arange(n) * 0.01, -np.arange(n, dtype=float),
                     np.arange(n) * 0.1, np.arange(n), 3, 1.5, 0.2, dict(seed=4), np.arange(n) + 10, np.arange(n) * 2.0)
    s = r.take([3, 1])
    assert s.T[:, 0, 0].tolist() == [4.0, 2.0] and s.widths.tolist() == [0.03, 0.01]
    assert s.scores.tolist() == [-3.0, -1.0] and s.dkey.tolist() == pytest.approx([0.3, 0.1])
    assert s.keyframe_index.tolist() == [3, 1] and s.approach_index.tolist() == [13, 11]
    assert s.approach_deg.tolist() == [6.0, 2.0]
    assert (s.fallback_steps, s.seconds, s.stats) == (3, 1.5, dict(seed=4))
