"""Simulated scenes as the reasoner sees them: render the three cameras of a sim scene, run the
capture pipeline, and match its segmented objects to the simulator's ground truth (evaluation only).
Shared by `disco reason`, `disco eval reasoner` and `disco eval paper`.
"""
from __future__ import annotations

import numpy as np

CAMERAS = ("front", "left", "top")


def sim_scene_input(seed: int, spec=None, noise: bool = True, stride: int = 2):
    """Render the three cameras of a sim scene and run the capture pipeline.

    Returns (SceneInput, ground truth list, SceneResult). Heavy imports happen here.
    """
    from disco_core.perception.pipeline import Frame, capture
    from disco_core.reasoning.types import SceneInput, SceneObject
    from sim_bridge import SceneSpec, make_scene

    sc = make_scene(seed, spec or SceneSpec())
    try:
        frames = []
        for c in CAMERAS:
            f = sc.render_rgbd(c, noise=noise)
            frames.append(Frame(c, f.rgb, f.depth_mm, f.K, f.T_base_optical))
        res, views = capture(frames, stride=stride)
        gt = sc.ground_truth()
    finally:
        sc.close()
    objs = [SceneObject(o.id, o.points, o.colors, "", o.color) for o in res.objects]
    return SceneInput(objs, views, res.table_height), gt, res


def match_gt(scene_input, gt) -> dict:
    """segmented object id -> GroundTruth whose surface points are nearest its centroid (eval only)."""
    out = {}
    for o in scene_input.objects:
        c = o.centroid
        d = [min(float(np.min(np.linalg.norm(p - c, axis=1))) for p in g.part_points.values()) for g in gt]
        if d and min(d) < 0.05:
            out[o.id] = gt[int(np.argmin(d))]
    return out
