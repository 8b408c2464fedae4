"""Pinhole camera geometry: back-projection of aligned RGB-D images and projection of base points.

Conventions (REP 103/105): the optical frame has x right, y down, z forward; ``T_base_optical`` is
the 4x4 pose of the optical frame in the robot base frame (``panda_link0``), so a point ``p_o`` in
the optical frame is ``p_b = R @ p_o + t``. Depth images are 16UC1 millimetres aligned to colour;
0 means "no depth".
"""
from __future__ import annotations

import numpy as np


def _check_K(K: np.ndarray) -> np.ndarray:
    K = np.asarray(K, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"camera matrix K is invalid: {K.tolist()}")
    return K


def _check_T(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=float).reshape(4, 4)
    if not np.all(np.isfinite(T)):
        raise ValueError("camera pose T_base_optical contains NaN/inf")
    return T


def backproject(depth: np.ndarray, K: np.ndarray, T_base_optical: np.ndarray,
                rgb: np.ndarray | None = None, depth_scale: float = 1e-3,
                min_depth: float = 0.05, max_depth: float = 5.0, stride: int = 1):
    """Back-project an aligned depth image to base-frame points.

    depth: (H, W) uint16 millimetres (or float metres with depth_scale=1); K: (3, 3);
    T_base_optical: (4, 4); rgb: optional (H, W, 3) uint8.
    Returns (points (N, 3) float64 base frame, colors (N, 3) float64 in 0..1 or None,
    pixels (N, 2) int [col, row]).
    """
    K = _check_K(K)
    T = _check_T(T_base_optical)
    d = np.asarray(depth)
    if d.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {d.shape}")
    d = d[::stride, ::stride].astype(np.float64) * depth_scale
    rows, cols = np.mgrid[0:depth.shape[0]:stride, 0:depth.shape[1]:stride]
    valid = np.isfinite(d) & (d > min_depth) & (d < max_depth)
    z = d[valid]
    c = cols[valid].astype(np.float64)
    r = rows[valid].astype(np.float64)
    x = (c - K[0, 2]) * z / K[0, 0]
    y = (r - K[1, 2]) * z / K[1, 1]
    p_o = np.stack([x, y, z], axis=1)
    p_b = p_o @ T[:3, :3].T + T[:3, 3]
    colors = None
    if rgb is not None:
        rgb = np.asarray(rgb)
        if rgb.shape[:2] != depth.shape[:2]:
            raise ValueError(f"rgb shape {rgb.shape} does not match depth shape {depth.shape}")
        colors = rgb[::stride, ::stride][valid][:, :3].astype(np.float64) / 255.0
    pix = np.stack([cols[valid], rows[valid]], axis=1)
    return p_b, colors, pix


def project(points: np.ndarray, K: np.ndarray, T_base_optical: np.ndarray):
    """Project base-frame points (N, 3) to pixels.

    Returns (pixels (N, 2) float [col, row], depth (N,) metres along the optical axis). Points
    behind the camera get depth <= 0 (their pixels are meaningless).
    """
    K = _check_K(K)
    T = _check_T(T_base_optical)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    p_o = (p - T[:3, 3]) @ T[:3, :3]
    z = p_o[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        col = K[0, 0] * p_o[:, 0] / z + K[0, 2]
        row = K[1, 1] * p_o[:, 1] / z + K[1, 2]
    return np.stack([col, row], axis=1), z


def pixel_to_base(col: float, row: float, depth_m: float, K: np.ndarray,
                  T_base_optical: np.ndarray) -> np.ndarray:
    """One pixel (col, row) plus its depth (metres along the optical axis) -> base point (3,)."""
    K = _check_K(K)
    T = _check_T(T_base_optical)
    x = (col - K[0, 2]) * depth_m / K[0, 0]
    y = (row - K[1, 2]) * depth_m / K[1, 1]
    return T[:3, :3] @ np.array([x, y, depth_m]) + T[:3, 3]


def pixel_ray(col: float, row: float, K: np.ndarray, T_base_optical: np.ndarray):
    """Ray through a pixel: (origin (3,), unit direction (3,)) in the base frame."""
    K = _check_K(K)
    T = _check_T(T_base_optical)
    d_o = np.array([(col - K[0, 2]) / K[0, 0], (row - K[1, 2]) / K[1, 1], 1.0])
    d_b = T[:3, :3] @ d_o
    return T[:3, 3].copy(), d_b / np.linalg.norm(d_b)


def depth_at(depth: np.ndarray, col: float, row: float, depth_scale: float = 1e-3,
             window: int = 2) -> float:
    """Robust depth (metres) at a pixel: median of valid values in a (2w+1)^2 window, NaN if none."""
    h, w = depth.shape[:2]
    c, r = int(round(col)), int(round(row))
    if not (0 <= c < w and 0 <= r < h):
        return float("nan")
    patch = np.asarray(depth[max(0, r - window):r + window + 1, max(0, c - window):c + window + 1],
                       dtype=np.float64) * depth_scale
    patch = patch[np.isfinite(patch) & (patch > 0)]
    if patch.size == 0:
        return float("nan")
    # prefer the nearest surface when the window straddles an edge
    near = patch[patch <= np.min(patch) + 0.02]
    return float(np.median(near))
