"""Ground-truth key points of an object's parts: where a keyframe asking for a part should sit.

A part's centroid is a poor place to ask for a grasp where another part runs into it: a hammer's
head is crossed by the handle, and its centroid sits at the junction, so a hand closing there
touches the handle too and shoves the tool. The key point used here is the centre of the part's
largest region that stays ``clearance`` away from every other part. A part with no such region
(a mug's rim band, glued to the body) keeps its centroid.

The offline reasoner places its key points by the same rule from the cloud alone
(``disco_core.reasoning.parts.head_lobe_offset``); this module is its ground-truth counterpart,
used for the evaluations' "ground-truth keyframes" rows.
"""
from __future__ import annotations

import numpy as np

CLEARANCE = 0.01        # m: half a Panda finger pad
LINK_RADIUS = 0.015     # m: surface samples closer than this belong to one region
MIN_SHARE = 0.1         # a clear region smaller than this share of the part's samples is ignored


def clear_regions(points: np.ndarray, link_radius: float = LINK_RADIUS) -> list[np.ndarray]:
    """Connected regions of a point set (single linkage at ``link_radius``), largest first.

    points (N, 3). Returns a list of index arrays into ``points``.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    p = np.asarray(points, float)
    pairs = cKDTree(p).query_pairs(link_radius, output_type="ndarray")          # (E, 2)
    links = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p), len(p)))
    _, label = connected_components(links, directed=False)
    regions = [np.flatnonzero(label == k) for k in np.unique(label)]
    return sorted(regions, key=len, reverse=True)


def part_key_point(part_points: dict, part: str, clearance: float = CLEARANCE) -> np.ndarray:
    """Key point (3,) of ``part``: the mean of its largest region clear of the other parts.

    part_points: {part name: (K, 3) surface samples}, one frame for all, dense enough that a
    sample lies within a few millimetres of every surface point (about 5 per cm^2: 1024 per part
    for our objects); sparser samples leave false gaps beside the other parts. Falls back to the
    part's centroid when no region of at least ``MIN_SHARE`` of its samples is clear.
    """
    from scipy.spatial import cKDTree

    own = np.asarray(part_points[part], float)
    others = [np.asarray(v, float) for k, v in part_points.items() if k != part and len(v)]
    if not others:
        return own.mean(axis=0)
    gap, _ = cKDTree(np.concatenate(others)).query(own)                          # (K,)
    clear = own[gap > clearance]
    if len(clear) < MIN_SHARE * len(own):
        return own.mean(axis=0)
    region = clear[clear_regions(clear)[0]]
    if len(region) < MIN_SHARE * len(own):
        return own.mean(axis=0)
    return region.mean(axis=0)
