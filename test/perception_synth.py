"""Synthetic RGB-D views for perception/reasoner tests: a table plane and vertical cylinders,
ray-cast analytically in three pinhole cameras placed like the cell's front/left/top cameras."""
from __future__ import annotations

import numpy as np

W, H, F = 320, 240, 307.5
K = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1.0]])
CAMS = {"front": ((1.25, 0.0, 0.55), (0.50, 0.0, 0.05), (0, 0, 1.0)),
        "left": ((0.55, 0.80, 0.55), (0.52, 0.0, 0.05), (0, 0, 1.0)),
        "top": ((0.56, 0.0, 1.05), (0.52, 0.0, 0.0), (-1.0, 0, 0))}


def look_at(pos, target, up) -> np.ndarray:
    """T_base_optical (x right, y down, z forward)."""
    pos, target, up = (np.asarray(v, float) for v in (pos, target, up))
    z = target - pos
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = pos
    return T


def render(cylinders, cam: str, table_rgb=(160, 128, 96)):
    """cylinders: list of (cx, cy, radius, height, rgb[, bottom z]) (a bottom above 0 floats, like
    a mug handle's outer bar once depth dropouts removed its attachments). Returns (rgb, depth_mm, K, T)."""
    pos, target, up = CAMS[cam]
    T = look_at(pos, target, up)
    rows, cols = np.mgrid[0:H, 0:W]
    d_o = np.stack([(cols - K[0, 2]) / F, (rows - K[1, 2]) / F, np.ones_like(cols, float)], -1)
    d = d_o @ T[:3, :3].T
    o = T[:3, 3]
    t_best = np.full((H, W), np.inf)
    rgb = np.zeros((H, W, 3), np.uint8)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / d[..., 2]
    hit = t > 0
    t_best[hit] = t[hit]
    rgb[hit] = table_rgb
    for cx, cy, r, h, col, *rest in cylinders:
        z0 = rest[0] if rest else 0.0
        ox, oy = o[0] - cx, o[1] - cy
        a = d[..., 0] ** 2 + d[..., 1] ** 2
        b = 2 * (ox * d[..., 0] + oy * d[..., 1])
        c = ox ** 2 + oy ** 2 - r ** 2
        disc = b * b - 4 * a * c
        ok = disc >= 0
        ts = np.where(ok, (-b - np.sqrt(np.where(ok, disc, 0))) / (2 * a), np.inf)
        z = o[2] + ts * d[..., 2]
        side = ok & (ts > 0) & (z >= z0) & (z <= h)
        # top cap
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (h - o[2]) / d[..., 2]
        px, py = o[0] + tc * d[..., 0] - cx, o[1] + tc * d[..., 1] - cy
        cap = (tc > 0) & (px ** 2 + py ** 2 <= r * r)
        tt = np.where(side, ts, np.inf)
        tt = np.where(cap & (tc < tt), tc, tt)
        closer = tt < t_best
        t_best[closer] = tt[closer]
        shade = np.where(cap[closer], 1.0, 0.85)
        rgb[closer] = (np.asarray(col)[None] * shade[:, None]).astype(np.uint8)
    depth = np.where(np.isfinite(t_best), t_best * d_o[..., 2] * 1000.0, 0)
    depth = np.clip(np.round(depth), 0, 65535).astype(np.uint16)
    return rgb, depth, K.copy(), T


def frames(cylinders):
    from disco_core.perception.pipeline import Frame

    return [Frame(c, *render(cylinders, c)) for c in CAMS]


SCENE = [(0.55, -0.10, 0.035, 0.20, (200, 30, 30)),     # a red "bottle"
         (0.50, 0.12, 0.033, 0.11, (30, 60, 210))]      # a blue "can"
