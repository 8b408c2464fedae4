"""Ground-truth part key points (disco_core.grasps.keypoints) on the simulator's own objects."""
import numpy as np
import pytest

from disco_core.grasps.keypoints import clear_regions, part_key_point
from sim_bridge.objects import make_object


def test_clear_regions_split_at_gaps_and_sort_largest_first():
    a = np.column_stack([np.linspace(0, 0.05, 20), np.zeros(20), np.zeros(20)])
    b = a[:8] + [0.2, 0, 0]
    regions = clear_regions(np.concatenate([b, a]))
    assert [len(r) for r in regions] == [20, 8]
    assert set(regions[1]) == set(range(8))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_hammer_head_key_point_is_on_its_long_lobe_clear_of_the_handle(seed):
    obj = make_object("hammer", np.random.default_rng(seed))
    pts = obj.surface_points(n_per_part=1024)
    key = part_key_point(pts, "head")
    hr, hl = obj.params["handle_radius"], obj.params["head_length"]
    # the head spans y in 0.015 +- hl/2; the handle runs along x at y = 0
    assert hr + 0.01 < key[1] < 0.015 + hl / 2, key
    assert np.linalg.norm(key - pts["head"].mean(0)) > 0.02


@pytest.mark.parametrize("family,part", [("fork", "head"), ("fork", "handle"), ("mug", "body"),
                                         ("bottle", "body"), ("mug", "handle")])
def test_parts_without_a_junction_in_the_middle_keep_about_their_centroid(family, part):
    obj = make_object(family, np.random.default_rng(5))
    pts = obj.surface_points(n_per_part=1024)
    assert np.linalg.norm(part_key_point(pts, part) - pts[part].mean(0)) < 0.012


def test_a_single_part_object_keeps_its_centroid():
    pts = {"body": np.random.default_rng(0).uniform(-0.02, 0.02, (200, 3))}
    np.testing.assert_allclose(part_key_point(pts, "body"), pts["body"].mean(0))
