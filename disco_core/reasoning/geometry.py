"""Object geometry from a segmented cloud: category features, circle fits, principal axes.

All inputs are base-frame clouds (N, 3) of ONE object with the table plane at ``table_z``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def fit_circle(xy: np.ndarray, iters: int = 4, keep: float = 0.012) -> tuple[np.ndarray, float, float]:
    """Robust algebraic (Kasa) circle fit to (N, 2) points.

    Returns (centre (2,), radius, rms residual of the inliers). Points farther than ``keep`` from
    the circle are dropped between iterations (handles, noise).
    """
    pts = np.asarray(xy, float)
    mask = np.ones(len(pts), bool)
    c, r = pts.mean(axis=0), float(np.mean(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    for _ in range(iters):
        p = pts[mask]
        if len(p) < 5:
            break
        A = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
        b = (p ** 2).sum(axis=1)
        sol, *_ = np.linalg.lstsq(A, b, rcond=None)
        c = sol[:2]
        r = float(np.sqrt(max(sol[2] + c @ c, 1e-12)))
        res = np.abs(np.linalg.norm(pts - c, axis=1) - r)
        new = res < keep
        if new.sum() < 5 or np.array_equal(new, mask):
            break
        mask = new
    res = np.abs(np.linalg.norm(pts[mask] - c, axis=1) - r)
    return c, r, float(np.sqrt(np.mean(res ** 2))) if len(res) else float("inf")


def principal_axis_xy(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (2,) and unit main axis (2,) of the xy footprint (PCA)."""
    xy = np.asarray(points, float)[:, :2]
    c = xy.mean(axis=0)
    w, V = np.linalg.eigh(np.cov((xy - c).T))
    return c, V[:, np.argmax(w)]


@dataclass
class ShapeFeatures:
    height: float          # top of the object above the table (98th percentile)
    length: float          # xy footprint extent along the main axis
    width: float           # xy footprint extent across it
    radius: float          # circle fit of the upper band (upright objects)
    circle_rms: float      # residual of that fit (relative to the radius below)
    protrusion: float      # number of mid-height points in one angular cluster outside the circle
    hollow: float          # fraction of top-view points inside the circle and below the rim
    squareness: float      # top face: convex-hull area / min-area rectangle (box ~0.9+, disc/ring ~0.79)
    n: int

    def vector(self) -> np.ndarray:
        return np.array([self.height, self.length, self.width, self.radius, self.circle_rms / max(self.radius, 1e-3),
                         self.protrusion, self.hollow, self.squareness, self.length / max(self.width, 1e-3)])


def shape_features(points: np.ndarray, table_z: float = 0.0) -> ShapeFeatures:
    p = np.asarray(points, float)
    z = p[:, 2] - table_z
    h = float(np.percentile(z, 98))
    c, a = principal_axis_xy(p)
    perp = np.array([-a[1], a[0]])
    s = (p[:, :2] - c) @ a
    t = (p[:, :2] - c) @ perp
    L = float(np.percentile(s, 99) - np.percentile(s, 1))
    W = float(np.percentile(t, 99) - np.percentile(t, 1))
    band = p[z > h - 0.015]
    if len(band) < 10:
        band = p
    cc, r, rms = fit_circle(band[:, :2])
    mid = p[(z > 0.25 * h) & (z < 0.8 * h)]
    if len(mid) < 10:
        mid = p
    rad = np.linalg.norm(mid[:, :2] - cc, axis=1)
    out = rad > r + 0.010
    # a handle is a coherent cluster of protruding points: count those within 45 degrees of their mean
    protrusion = 0.0
    if out.sum() >= 3:
        v = mid[out, :2] - cc
        m = v.mean(axis=0)
        if np.linalg.norm(m) > 1e-6:
            cosang = (v @ m) / (np.linalg.norm(v, axis=1) * np.linalg.norm(m))
            protrusion = float(np.sum(cosang > 0.7))
    inside = (np.linalg.norm(p[:, :2] - cc, axis=1) < 0.7 * r) & (z < h - 0.02) & (z > 0.01)
    hollow = float(np.mean(inside))
    squareness = rectangularity(p, table_z)
    return ShapeFeatures(h, L, W, r, rms, protrusion, hollow, squareness, len(p))


def rectangularity(points: np.ndarray, table_z: float = 0.0, band: float = 0.008) -> float:
    """Area of the convex hull of the top band's footprint over its minimum-area bounding rectangle.

    A rectangle (box top) gives ~1, a disc or ring pi/4 ~ 0.785.
    """
    from scipy.spatial import ConvexHull, QhullError

    p = np.asarray(points, float)
    z = p[:, 2] - table_z
    top = np.percentile(z, 99)
    b = p[z > top - band][:, :2]
    if len(b) < 10:
        return float("nan")
    try:
        hull = ConvexHull(b)
    except QhullError:
        return float("nan")
    hp = b[hull.vertices]
    best = np.inf
    for i in range(len(hp)):
        e = hp[(i + 1) % len(hp)] - hp[i]
        ne = np.linalg.norm(e)
        if ne < 1e-9:
            continue
        e = e / ne
        n = np.array([-e[1], e[0]])
        u, v = hp @ e, hp @ n
        best = min(best, (u.max() - u.min()) * (v.max() - v.min()))
    return float(hull.volume / best) if np.isfinite(best) and best > 0 else float("nan")
