"""Colour names from pixels: hue sectors and saturation/value thresholds that name the palette.

The names are ``disco_core.vocabulary.COLOR_NAMES``: the simulator's palette (``vocabulary.PALETTE``)
plus gray; a test checks each palette colour is named its own name here. Hue sectors in degrees;
achromatic colours by saturation/value. Works on the per-point colours of an object's cloud.
"""
from __future__ import annotations

import numpy as np

# (name, hue_lo, hue_hi) degrees; red wraps around 0
_HUES = (("red", 345, 360), ("red", 0, 14), ("orange", 14, 40), ("yellow", 40, 70),
         ("green", 70, 170), ("blue", 170, 255), ("purple", 255, 345))


def rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) rgb in 0..1 -> (N, 3) hsv with h in degrees 0..360, s and v in 0..1."""
    rgb = np.atleast_2d(np.asarray(rgb, float))
    mx = rgb.max(axis=1)
    mn = rgb.min(axis=1)
    d = mx - mn
    h = np.zeros(len(rgb))
    nz = d > 1e-9
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    i = nz & (mx == r)
    h[i] = ((g[i] - b[i]) / d[i]) % 6
    i = nz & (mx == g) & ~(mx == r)
    h[i] = (b[i] - r[i]) / d[i] + 2
    i = nz & (mx == b) & ~(mx == r) & ~(mx == g)
    h[i] = (r[i] - g[i]) / d[i] + 4
    s = np.where(mx > 1e-9, d / np.maximum(mx, 1e-9), 0.0)
    return np.stack([h * 60.0, s, mx], axis=1)


def name_pixel_colors(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) rgb 0..1 -> (N,) array of palette names."""
    hsv = rgb_to_hsv(rgb)
    h, s, v = hsv[:, 0], hsv[:, 1], hsv[:, 2]
    out = np.full(len(hsv), "gray", dtype=object)
    chrom = (s >= 0.35) & (v >= 0.2)
    for name, lo, hi in _HUES:
        out[chrom & (h >= lo) & (h < hi)] = name
    out[~chrom & (v < 0.25)] = "black"
    out[~chrom & (v >= 0.7) & (s < 0.25)] = "white"
    return out


def color_name(rgb: np.ndarray) -> tuple[str, float]:
    """Dominant palette name of (N, 3) rgb 0..1 colours and the fraction of points that carry it.

    Shading makes the lit and shadowed sides differ in value, so the vote is over per-point names,
    with chromatic names preferred when at least 20 % of the points carry one (specular highlights
    read as white, shadows as black).
    """
    rgb = np.atleast_2d(np.asarray(rgb, float))
    if rgb.size == 0:
        return "", 0.0
    names = name_pixel_colors(rgb)
    chromatic = ~np.isin(names.astype(str), ("white", "black", "gray"))
    if chromatic.mean() >= 0.2:
        uniq, counts = np.unique(names[chromatic].astype(str), return_counts=True)
        best = int(np.argmax(counts))
        return str(uniq[best]), float(counts[best] / len(names))
    # achromatic: shading spreads a white object's value over 0.3..0.9, so judge the lit side
    v = rgb.max(axis=1)
    if np.median(v) < 0.2:
        return "black", float(np.mean(v < 0.25))
    if np.percentile(v, 90) >= 0.7:
        return "white", float(np.mean(v >= 0.3))
    return "gray", float(np.mean(~chromatic))
