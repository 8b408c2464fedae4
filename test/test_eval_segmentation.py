"""`disco eval segmentation`'s scoring: splits, fragments, merges and misses against ground truth."""
import numpy as np

from disco_core.perception.fusion import SceneResult, describe_object
from disco_lab.evals.segmentation import score_scene, summarise


def _cyl(cx, cy, r, h, n=600, seed=0):
    rng = np.random.default_rng(seed)
    a, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, h, n)
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a), z], axis=1)


def _result(clouds):
    objs = [describe_object(k, p, np.full((len(p), 3), 0.5)) for k, p in enumerate(clouds)]
    return SceneResult(np.concatenate(clouds), np.zeros((0, 3)), 0.0, np.array([0, 0, 1.0]), objs)


def test_a_split_object_and_a_merge_are_counted():
    can, bottle, box = _cyl(0.5, 0.0, 0.033, 0.11), _cyl(0.5, 0.2, 0.03, 0.21, seed=1), _cyl(0.6, -0.2, 0.03, 0.06, seed=2)
    gt_pts = np.concatenate([can, bottle, box])
    gt_lab = np.repeat([1, 2, 3], 600)
    truth = {1: ("can", "red"), 2: ("bottle", "blue"), 3: ("box", "green")}
    low, high = can[can[:, 2] < 0.05], can[can[:, 2] >= 0.05]
    row = score_scene(_result([low, high, bottle]), truth, gt_pts, gt_lab)   # the can as two pieces, box missed
    assert row["split"] and row["fragments"] == 1 and row["missed"] == 1 and row["merged"] == 0
    row2 = score_scene(_result([np.concatenate([can, bottle])]), truth, gt_pts, gt_lab)
    assert not row2["split"] and row2["merged"] == 1 and row2["missed"] == 2
    s = summarise([dict(seed=1, capture_s=0.1, **row), dict(seed=2, capture_s=0.2, **row2), dict(seed=3, error="x")])
    assert s["scenes"] == 2 and s["placement_failures"] == 1 and s["split_scenes"] == 1 and s["split_seeds"] == [1]
    assert s["category_accuracy"]["box"]["n"] == 2 and s["category_accuracy"]["box"]["correct"] == 0
