"""One object, one segment (issue #13) and the reused table plane (issue #14), on synthetic views.

A mug whose handle attachments dropped out (thin parts, RealSense-like) is a body plus a floating
bar 1.5-2.5 cm away: DBSCAN makes two clusters of it, and without fusion the body is read as a can
and the bar becomes an object of its own.
"""
import numpy as np
import pytest

from disco_core.perception.fusion import PlaneCache, SceneParams, fuse_parts, segment_scene
from disco_core.perception.pipeline import capture
from disco_core.reasoning.categories import recognise
from perception_synth import frames

RED, BLUE = (200, 30, 30), (30, 60, 210)
NO_FUSION = SceneParams(table_first=False, plane_sample=0, fuse_parts=False)   # the pipeline before #13/#14


def split_mug(cx=0.55, cy=0.05, r=0.04, gap=0.02, angle=0.0, colour=RED, bar_colour=None):
    """Body (cylinder) + the handle's outer bar floating 2.5-7.5 cm up, ``gap`` from the body."""
    d = r + gap + 0.007
    return [(cx, cy, r, 0.095, colour),
            (cx + d * np.cos(angle), cy + d * np.sin(angle), 0.007, 0.075, bar_colour or colour, 0.025)]


def labels(res):
    return sorted(recognise(o.points, res.table_height)[0] for o in res.objects)


@pytest.mark.parametrize("gap,angle", [(0.015, 0.0), (0.02, 1.2), (0.025, 2.5), (0.02, 0.6)])
def test_split_mug_is_fused_and_named_mug(gap, angle):
    fr = frames(split_mug(gap=gap, angle=angle))
    before, _ = capture(fr, NO_FUSION, stride=1)
    assert len(before.objects) == 2 and "mug" not in labels(before)   # the split, as issue #13 saw it
    res, _ = capture(fr, SceneParams(), stride=1)
    assert labels(res) == ["mug"] and res.objects[0].color == "red"
    # the bar is part of it: its points are in the one object
    bar = split_mug(gap=gap, angle=angle)[1]
    o = res.objects[0]
    assert np.min(np.hypot(o.points[:, 0] - bar[0], o.points[:, 1] - bar[1])) < 0.01


def test_a_floating_fragment_is_never_an_object_of_its_own():
    # a handle bar whose body is out of view (nothing to belong to) beside a bottle 20 cm away
    bar = split_mug()[1]
    scene = [bar, (0.45, -0.20, 0.032, 0.21, BLUE)]
    res, _ = capture(frames(scene), SceneParams(), stride=1)
    assert labels(res) == ["bottle"]
    before, _ = capture(frames(scene), NO_FUSION, stride=1)
    assert len(before.objects) == 2                                     # it was one before
    # its points still count as an obstacle in the scene cloud
    assert np.any(np.hypot(res.points[:, 0] - bar[0], res.points[:, 1] - bar[1]) < 0.01)


def test_a_differently_coloured_bar_small_enough_is_still_the_handle():
    res, _ = capture(frames(split_mug(bar_colour=(120, 20, 20))), SceneParams(), stride=1)
    assert labels(res) == ["mug"]


@pytest.mark.parametrize("second", [(0.55, 0.05 + 0.066 + 0.02, 0.033, 0.11, RED),    # same colour, 2 cm apart
                                    (0.55, 0.05 + 0.072 + 0.015, 0.032, 0.21, BLUE)])  # bottle beside it
def test_neighbouring_objects_are_not_fused(second):
    scene = [(0.55, 0.05, 0.033, 0.11, RED), second]
    res, _ = capture(frames(scene), SceneParams(), stride=1)
    assert len(res.objects) == 2


def test_fuse_parts_leaves_labels_alone_without_neighbours():
    rng = np.random.default_rng(0)
    pts = np.concatenate([rng.uniform((0.4, 0, 0), (0.45, 0.05, 0.1), (300, 3)),
                          rng.uniform((0.6, 0.2, 0), (0.65, 0.25, 0.1), (300, 3))])
    lab = np.repeat([0, 1], 300)
    out, orphans = fuse_parts(pts, np.full((600, 3), 0.5), pts[:, 2], lab, SceneParams())
    assert np.array_equal(out, lab) and orphans == set()


def _table_scene():
    fr = frames([(0.55, 0.05, 0.033, 0.11, RED)])
    from disco_core.perception.camera import backproject
    from disco_core.perception.fusion import fuse

    pts, cols = fuse([backproject(f.depth_mm, f.K, f.T_base_optical, f.rgb)[:2] for f in fr])
    return fr, pts, cols, np.stack([f.T_base_optical for f in fr])


def test_table_plane_is_reused_while_the_cameras_stand_still():
    fr, pts, cols, poses = _table_scene()
    cache = PlaneCache()
    first = segment_scene(pts, cols, SceneParams(), plane_cache=cache, camera_poses=poses)
    assert (cache.hits, cache.misses) == (0, 1)
    again = segment_scene(pts, cols, SceneParams(), plane_cache=cache, camera_poses=poses)
    assert (cache.hits, cache.misses) == (1, 1)
    assert again.table_height == pytest.approx(first.table_height, abs=1e-9)
    assert len(again.objects) == len(first.objects) == 1
    # through the pipeline: the node's path
    c2 = PlaneCache()
    capture(fr, SceneParams(), plane_cache=c2)
    capture(fr, SceneParams(), plane_cache=c2)
    assert (c2.hits, c2.misses) == (1, 1)


@pytest.mark.parametrize("move", ["shift", "turn", "fewer cameras"])
def test_table_plane_reuse_is_invalidated_when_a_camera_pose_changes(move):
    _, pts, cols, poses = _table_scene()
    cache = PlaneCache()
    segment_scene(pts, cols, SceneParams(), plane_cache=cache, camera_poses=poses)
    moved = poses.copy()
    if move == "shift":
        moved[1, :3, 3] += (0.0, 0.01, 0.0)
    elif move == "turn":
        a = 0.01
        moved[2, :3, :3] = moved[2, :3, :3] @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    else:
        moved = moved[:2]
    assert not cache.valid_for(moved)
    segment_scene(pts, cols, SceneParams(), plane_cache=cache, camera_poses=moved)
    assert (cache.hits, cache.misses) == (0, 2)


def test_a_reused_plane_that_no_longer_fits_is_refitted():
    _, pts, cols, poses = _table_scene()
    cache = PlaneCache()
    first = segment_scene(pts, cols, SceneParams(), plane_cache=cache, camera_poses=poses)
    lifted = pts + (0.0, 0.0, 0.03)              # the table (and all on it) 3 cm higher, cameras unchanged
    res = segment_scene(lifted, cols, SceneParams(), plane_cache=cache, camera_poses=poses)
    assert cache.misses == 2 and res.table_height == pytest.approx(first.table_height + 0.03, abs=0.002)


@pytest.mark.parametrize("seed,num_objects", [(50305, 2), (50266, 4)])
def test_a_sim_mug_split_at_its_handle_is_fused_and_named_mug(seed, num_objects):
    """Seeded sim scenes (RealSense noise) in which `disco eval segmentation` found the split: the
    handle's low end is a 3 cm cluster 2 cm from the body, named "fork", the body "can". (Seed
    50263 had it until the mug's base grew to the wall's corners; 50266 is the next 4-object
    scene that splits without fusion.)"""
    pytest.importorskip("mujoco")
    from disco_lab.evals.segmentation import render, score_scene, truth_cloud

    fr, seg, truth = render(seed, num_objects)
    gp, gl = truth_cloud(fr, seg, 2)

    def segments(params):
        res, _ = capture(fr, params)
        return score_scene(res, truth, gp, gl)

    before = segments(NO_FUSION)
    split = [o for o in before["objects"] if o["segments"] >= 2]
    assert [o["family"] for o in split] == ["mug"] and split[0]["label"] == "can"   # the split issue #13 describes
    assert split[0]["fragment_labels"] == ["fork"]
    sc = segments(SceneParams())
    assert [o["label"] for o in sc["objects"] if o["gt"] == split[0]["gt"]] == ["mug"]
    assert not sc["split"] and sc["merged"] == 0 and sc["missed"] == 0


def test_the_cached_outlier_bound_follows_the_camera_placement():
    _, pts, cols, poses = _table_scene()
    cache = PlaneCache()
    segment_scene(pts, cols, SceneParams(), plane_cache=cache, camera_poses=poses)
    assert cache.outlier_distance is not None
    cache.outlier_distance = -1.0                        # a stale value: every point would be an outlier
    moved = poses.copy()
    moved[0, :3, 3] += (0.01, 0.0, 0.0)
    res = segment_scene(pts, cols, SceneParams(), plane_cache=cache, camera_poses=moved)
    assert cache.outlier_distance > 0 and len(res.objects) == 1
