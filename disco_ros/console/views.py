"""The orchestrator's markers (/disco/markers) drawn on the live camera images: the target's box,
the keyframes, the candidate grasps and the chosen one, as pixel line segments and points the
browser draws on a canvas over each image.

    scene = marker_scene(marker_array.markers)              # base-frame geometry by kind
    overlay = project_scene(scene, K (3, 3), T_base_optical (4, 4), width, height)
"""
from __future__ import annotations

import itertools

import numpy as np

from disco_core.perception.camera import project
from disco_ros import convert

MARKER_ADD, MARKER_DELETEALL = 0, 3
LINE_LIST, CUBE, SPHERE, ARROW, TEXT = 5, 1, 2, 0, 9


def box_edges(T: np.ndarray, size) -> np.ndarray:
    """The 12 edges (12, 2, 3) of a box of `size` (3,) centred at pose T (4, 4)."""
    h = np.asarray(size, float) / 2.0
    corners = np.array(list(itertools.product(*[(-1, 1)] * 3)), float) * h       # (8, 3)
    edges = [(i, j) for i, j in itertools.combinations(range(8), 2) if np.sum(corners[i] != corners[j]) == 1]
    world = corners @ T[:3, :3].T + T[:3, 3]
    return np.array([[world[i], world[j]] for i, j in edges])


def _segments(points) -> np.ndarray:
    p = np.array([convert.point_to_array(q) for q in points], float).reshape(-1, 3)
    return p[: len(p) // 2 * 2].reshape(-1, 2, 3)


def marker_scene(markers, max_candidates: int = 12) -> dict:
    """visualization_msgs/Marker list -> {"keyframes": [(xyz (3,), label)], "approach": (S, 2, 3),
    "candidates": [(S, 2, 3)], "chosen": (S, 2, 3) | None, "target": (12, 2, 3) | None}.
    A DELETEALL marker clears what came before it, as in RViz."""
    scene = {"keyframes": [], "approach": [], "candidates": [], "chosen": None, "target": None}
    labels = {}
    for m in markers:
        if m.action == MARKER_DELETEALL:
            scene = {"keyframes": [], "approach": [], "candidates": [], "chosen": None, "target": None}
            labels = {}
            continue
        if m.action != MARKER_ADD:
            continue
        if m.ns == "keyframes" and m.type == SPHERE:
            scene["keyframes"].append((int(m.id), convert.point_to_array(m.pose.position)))
        elif m.ns == "keyframe_labels" and m.type == TEXT:
            labels[int(m.id)] = m.text
        elif m.ns == "approach" and m.type == ARROW and len(m.points) >= 2:
            scene["approach"].append(_segments(m.points[:2])[0])
        elif m.ns == "candidates" and m.type == LINE_LIST and len(scene["candidates"]) < max_candidates:
            scene["candidates"].append(_segments(m.points))
        elif m.ns == "chosen" and m.type == LINE_LIST:
            scene["chosen"] = _segments(m.points)
        elif m.ns == "target" and m.type == CUBE:
            scene["target"] = box_edges(convert.pose_to_matrix(m.pose), (m.scale.x, m.scale.y, m.scale.z))
    scene["keyframes"] = [(p, labels.get(i, str(i))) for i, p in scene["keyframes"]]
    return scene


def _pixel_segments(segs, K, T) -> list:
    """(S, 2, 3) base-frame segments -> [[c0, r0, c1, r1], ...] for those in front of the camera."""
    if segs is None or len(segs) == 0:
        return []
    segs = np.asarray(segs, float).reshape(-1, 2, 3)
    px, z = project(segs.reshape(-1, 3), K, T)
    px, z = px.reshape(-1, 2, 2), z.reshape(-1, 2)
    keep = np.all(z > 0.01, axis=1)
    return np.round(px[keep].reshape(-1, 4), 1).tolist()


def project_scene(scene: dict, K: np.ndarray, T_base_optical: np.ndarray, width: int, height: int) -> dict:
    """marker_scene output -> the overlay of one camera (pixel coordinates of its width x height image)."""
    kfs = []
    for p, label in scene["keyframes"]:
        px, z = project(np.asarray(p, float)[None], K, T_base_optical)
        if z[0] > 0.01:
            kfs.append({"x": round(float(px[0, 0]), 1), "y": round(float(px[0, 1]), 1), "label": label})
    return {"width": int(width), "height": int(height), "keyframes": kfs,
            "approach": _pixel_segments(scene["approach"], K, T_base_optical),
            "candidates": [_pixel_segments(s, K, T_base_optical) for s in scene["candidates"]],
            "chosen": _pixel_segments(scene["chosen"], K, T_base_optical),
            "target": _pixel_segments(scene["target"], K, T_base_optical)}


class StaticFrames:
    """The fixed camera mounts from /tf_static: lookup(base, frame) chains child -> parent
    transforms to T_base_frame (4, 4), or None while the chain does not reach `base`."""

    def __init__(self):
        self._parent: dict = {}

    def add(self, transforms) -> None:
        for t in transforms:
            try:
                self._parent[t.child_frame_id.lstrip("/")] = (t.header.frame_id.lstrip("/"),
                                                              convert.transform_to_matrix(t.transform))
            except convert.ConversionError:
                continue

    def lookup(self, base: str, frame: str):
        T, f = np.eye(4), frame.lstrip("/")
        for _ in range(32):
            if f == base:
                return T
            if f not in self._parent:
                return None
            f, Tpf = self._parent[f][0], self._parent[f][1]
            T = Tpf @ T
        return None
