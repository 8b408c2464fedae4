"""Headless pictures of the cell (MUJOCO_GL=egl): grasps drawn as gripper outlines, part views.

    from sim_bridge.render import render_grasps, save_png
    rgb = render_grasps(scene, "front", [(T_base_tcp, width), ...], colors=None | [(r,g,b,a), ...])
    save_png("out/grasps.png", rgb)

`disco sim render` (disco_lab/gallery.py) writes the docs/img gallery with these.
"""
from __future__ import annotations

import mujoco
import numpy as np

from disco_core.geometry import invert_transform, transform_points

# Gripper outline in the TCP frame (z = approach, y = closing): two fingers, palm bar, stem.
FINGER_LEN = 0.045
STEM_LEN = 0.06


def gripper_segments(T_base_tcp, width: float) -> list:
    """Line segments (p0, p1) in the base frame of a gripper outline."""
    T = np.asarray(T_base_tcp, float)
    h = width / 2
    pts = {
        "lt": (0, h, 0.0), "lb": (0, h, -FINGER_LEN), "rt": (0, -h, 0.0), "rb": (0, -h, -FINGER_LEN),
        "c": (0, 0, -FINGER_LEN), "s": (0, 0, -FINGER_LEN - STEM_LEN),
    }
    P = {k: transform_points(T, v) for k, v in pts.items()}
    return [(P["lt"], P["lb"]), (P["rt"], P["rb"]), (P["lb"], P["rb"]), (P["c"], P["s"])]


def _add_segments(scn, segs, rgba, radius=0.003):
    for p0, p1 in segs:
        if scn.ngeom >= scn.maxgeom:
            return
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.zeros(9),
                            np.asarray(rgba, np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(p0, float), np.asarray(p1, float))
        scn.ngeom += 1


def render_grasps(scene, camera: str, grasps, colors=None, hide_robot: bool = False) -> np.ndarray:
    """(H,W,3) uint8 view from `camera` with each (T_base_tcp (4,4), width) drawn as an outline.
    colors: one RGBA per grasp (default green)."""
    r = scene._renderer(camera)
    opt = mujoco.MjvOption()
    if hide_robot:
        opt.geomgroup[:] = 1
    r.update_scene(scene.data, camera=camera, scene_option=opt)
    for k, (T, w) in enumerate(grasps):
        c = colors[k] if colors is not None else (0.1, 0.9, 0.2, 1.0)
        _add_segments(r.scene, gripper_segments(T, w), c)
    return r.render().copy()


def part_label_image(scene, camera: str) -> np.ndarray:
    """(H,W,3) uint8: each object's parts in distinct flat colours, the rest dark grey."""
    gid = scene.render_segmentation(camera, geoms=True)
    lut = {"rim": (230, 60, 60), "handle": (60, 200, 60), "body": (70, 110, 230), "bottom": (230, 200, 40),
           "cap": (230, 60, 60), "neck": (60, 200, 60), "head": (230, 120, 30), "top": (200, 60, 200)}
    out = np.full(gid.shape + (3,), 40, np.uint8)
    out[gid == scene.model.geom("table").id] = (90, 80, 70)
    for g, (_, part) in scene.geom_part.items():
        out[gid == g] = lut.get(part, (200, 200, 200))
    return out


def crop_around(img: np.ndarray, K: np.ndarray, T_base_optical: np.ndarray, p_base, size=(240, 320)) -> np.ndarray:
    """Crop (h,w) of img centred on the projection of base-frame point p_base (no resampling)."""
    q = transform_points(invert_transform(T_base_optical), p_base)
    u, v = K[0, 0] * q[0] / q[2] + K[0, 2], K[1, 1] * q[1] / q[2] + K[1, 2]
    h, w = size
    H, W = img.shape[:2]
    y0 = int(np.clip(round(v - h / 2), 0, H - h))
    x0 = int(np.clip(round(u - w / 2), 0, W - w))
    return img[y0:y0 + h, x0:x0 + w]


def save_png(path: str, rgb: np.ndarray) -> None:
    import os  # noqa: PLC0415

    from PIL import Image  # noqa: PLC0415

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    Image.fromarray(np.ascontiguousarray(rgb)).save(path, optimize=True)
