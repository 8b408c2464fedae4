"""How `disco eval reasoner` judges a key point against the ground-truth parts (no simulator)."""
from types import SimpleNamespace

import numpy as np

from disco_lab.evals.reasoner_scoring import score_trial


def ring(r, z0, z1, n=600, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(z0, z1, n)])


MUG = SimpleNamespace(id=7, family="mug", part_points={
    "body": np.concatenate([ring(0.036, 0.008, 0.083), ring(0.032, 0.008, 0.083, seed=1)]),
    "rim": ring(0.036, 0.083, 0.095, 200, seed=2),
    "bottom": np.column_stack([np.random.default_rng(3).uniform(-0.025, 0.025, (300, 2)), np.full(300, 0.004)])})


def judge(point, expect):
    res = SimpleNamespace(ok=True, target=SimpleNamespace(id=7, describe=lambda: "mug"),
                          keyframes=[SimpleNamespace(position=np.asarray(point, float), direction=None)])
    return score_trial(res, None, {7: MUG}, MUG, expect, None, None)


def test_a_key_point_deep_inside_a_hollow_body_is_on_the_body():
    out = judge([0.0, 0.0, 0.03], ["body"])    # on the axis, 3 cm from the wall: a grasp across
    assert out["ok"] and out["dist"] == 0.0 and out["nearest_part"] == "body"


def test_a_key_point_near_a_surface_keeps_its_distance_to_it():
    out = judge([0.037, 0.0, 0.09], ["rim"])
    assert out["ok"] and 0.0 < out["dist"] < 0.005 and out["nearest_part"] == "rim"


def test_a_key_point_outside_every_part_is_judged_by_distance():
    out = judge([0.0, 0.0, 0.14], ["body"])    # 4.5 cm above the rim
    assert not out["ok"] and out["dist"] > 0.03
