"""Object category recognition from a segmented cloud's geometry (no images, no ground truth).

Rules on a handful of shape features (``geometry.shape_features``), with thresholds taken from the
sizes real objects of each family span (a coffee mug is 8-11 cm tall with a handle; a 0.5 l bottle
19-25 cm; hammers 25-35 cm long lying flat; table forks 16-20 cm, flat; cans 10-13 cm, round, no
handle; boxes rectangular). Returns a score per family so callers can see the runner-up.
"""
from __future__ import annotations

import numpy as np

from .geometry import ShapeFeatures, shape_features


def _ramp(x, lo, hi):
    """0 below lo, 1 above hi, linear between."""
    return float(np.clip((x - lo) / (hi - lo), 0.0, 1.0))


def family_scores(f: ShapeFeatures) -> dict:
    """{family: 0..1} for every family of ``vocabulary.ALL_FAMILIES`` (a test keeps the keys so)."""
    flat = 1.0 - _ramp(f.height, 0.035, 0.055)
    tall = _ramp(f.height, 0.14, 0.17)
    mid = (1.0 - flat) * (1.0 - tall)
    longish = _ramp(f.length, 0.21, 0.24)
    handle = _ramp(f.protrusion, 6, 16)           # points of a handle-like protrusion
    open_top = _ramp(f.hollow, 0.003, 0.01)       # the top camera sees inside: a cup, not a can
    square = _ramp(np.nan_to_num(f.squareness, nan=0.8), 0.84, 0.88)
    return {
        "hammer": flat * longish,
        "fork": flat * (1.0 - longish),
        "bottle": tall,
        "mug": mid * max(handle, open_top) * (1.0 - square),
        "can": mid * (1.0 - handle) * (1.0 - open_top) * (1.0 - square),
        "box": mid * square,
    }


def recognise(points: np.ndarray, table_z: float = 0.0) -> tuple[str, float, dict]:
    """Cloud (N, 3) -> (family, score 0..1, all scores)."""
    if len(points) < 20:
        return "", 0.0, {}
    f = shape_features(points, table_z)
    sc = family_scores(f)
    best = max(sc, key=sc.get)
    return best, sc[best], sc
