"""One capture: per-camera RGB-D frames -> calibrated views + fused, segmented scene (ROS-free).

Used by the capture node and by the offline tools (``disco reason``, ``disco eval reasoner``) so the
same code runs on live topics and on simulated frames.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import backproject
from .fusion import PlaneCache, SceneParams, SceneResult, fuse, segment_scene
from .views import CalibratedView, workspace_roi


# region shown to the reasoner (object region of the cell + the height of the tallest objects)
VIEW_BOX = ((0.30, -0.32, 0.0), (0.78, 0.32, 0.28))


@dataclass
class Frame:
    """One camera's synchronised frame."""

    name: str
    rgb: np.ndarray            # (H, W, 3) uint8
    depth_mm: np.ndarray       # (H, W) uint16
    K: np.ndarray              # (3, 3)
    T_base_optical: np.ndarray  # (4, 4)
    stamp: float = 0.0


def make_views(frames: list, view_box=VIEW_BOX) -> dict:
    """Calibrated views; each ROI is the image of ``view_box`` (the region objects stand in)."""
    views = {}
    for f in frames:
        h, w = f.depth_mm.shape[:2]
        roi = workspace_roi(f.K, f.T_base_optical, w, h, view_box[0], view_box[1])
        views[f.name] = CalibratedView(f.name, f.K, f.T_base_optical, w, h, roi, f.rgb, f.depth_mm, f.stamp)
    return views


def capture(frames: list, params: SceneParams | None = None, stride: int = 2, view_box=VIEW_BOX,
            timings: dict | None = None, plane_cache: PlaneCache | None = None,
            body_filter=None) -> tuple[SceneResult, dict]:
    """Frames -> (SceneResult, views dict). Raises PerceptionError on empty/NaN clouds.

    timings: filled with seconds per step ("backproject" here, the rest in ``segment_scene``).
    plane_cache: the table plane of the previous capture, reused while no camera pose moved
    (the capture node keeps one across captures).
    body_filter: drops the robot's own points before segmentation (``segment_scene``).
    """
    import time

    params = params or SceneParams()
    t0 = time.perf_counter()
    clouds = []
    for f in frames:
        p, c, _ = backproject(f.depth_mm, f.K, f.T_base_optical, f.rgb, stride=stride)
        clouds.append((p, c))
    pts, cols = fuse(clouds)
    if timings is not None:
        timings["backproject"] = timings.get("backproject", 0.0) + time.perf_counter() - t0
    poses = np.stack([np.asarray(f.T_base_optical, float) for f in frames]) if frames else None
    res = segment_scene(pts, cols, params, timings, plane_cache, poses, body_filter)
    return res, make_views(frames, view_box)
