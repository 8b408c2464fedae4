"""Geometry of composed references over segmented objects: exclusions, relations, rankings, and what
tells candidates apart.

Frame (docs/reasoner.md): REP 103 base frame (``panda_link0``: x forward away from the robot, y left,
z up) as seen by an operator standing behind the robot. left = +y, right = -y, front = -x (toward
the robot and the operator), back / behind = +x; "closest to you" = nearest the robot base
(``robot_xy``). Positions are cloud centroids; sizes are height above the table times the area of
the footprint's convex hull (``object_size``). Every function returns the objects kept and a note per
object dropped, so the reasoning text can say why each candidate was kept or dropped.
"""
from __future__ import annotations

import numpy as np

from .types import AMBIGUOUS_OBJECT, NO_SUCH_OBJECT, ReasonError

DIRS = {"left": (0.0, 1.0), "right": (0.0, -1.0), "front": (-1.0, 0.0), "back": (1.0, 0.0)}
REL_DIRS = {"left_of": "left", "right_of": "right", "behind": "back", "in_front_of": "front"}
REL_WORDS = {"left_of": "left of", "right_of": "right of", "behind": "behind", "in_front_of": "in front of",
             "next_to": "next to"}
CLEAR_M = 0.015      # a ranking / relation must separate the chosen object by this much (centroids)
CLEAR_SIZE = 0.08    # sizes: by this fraction
NEAR_COLORS = {"white": ("gray",), "black": ("gray",), "gray": ("white", "black")}


def side_dir(side: str) -> np.ndarray:
    """(2,) base-frame unit vector of a side word (REP 103, operator behind the robot)."""
    return np.array(DIRS[side])


def object_size(o, table_z: float, by: str = "big") -> float:
    """'tall'/'short': height above the table (m); otherwise height x footprint hull area (m^3)."""
    from scipy.spatial import ConvexHull

    p = np.asarray(o.points)
    h = float(p[:, 2].max() - table_z)
    if by in ("tall", "short"):
        return h
    try:
        area = float(ConvexHull(p[:, :2]).volume)
    except Exception:  # degenerate footprint (a few collinear points)
        area = float(np.prod(np.ptp(p[:, :2], axis=0)))
    return h * area


def rank_values(cands, by: str, table_z: float, robot_xy) -> np.ndarray:
    """(n,) values, larger = more '<by>' (leftmost, nearest, biggest, ...)."""
    c = np.array([o.centroid[:2] for o in cands])
    if by in DIRS:
        return c @ side_dir(by)
    d = np.linalg.norm(c - np.asarray(robot_xy, float), axis=1)
    if by in ("near", "far"):
        return -d if by == "near" else d
    s = np.array([object_size(o, table_z, by) for o in cands])
    return -s if by in ("small", "short") else s


def apply_rank(cands, rank, table_z, robot_xy):
    """(chosen object, notes) for "the leftmost / second from the right / bigger / middle" one.
    Raises AMBIGUOUS_OBJECT when the ranking does not separate it, NO_SUCH_OBJECT when too few."""
    n = len(cands)
    by, k = rank.by, rank.k
    if by == "middle":
        if n % 2 == 0:
            raise ReasonError(AMBIGUOUS_OBJECT, f"'{rank.words}': {n} candidates have no middle one; "
                              + tell_apart(cands, table_z, robot_xy))
        by, k = "left", (n + 1) // 2
    k = n if k == -1 else k
    if k > n:
        raise ReasonError(NO_SUCH_OBJECT, f"'{rank.words}' needs {k} candidates, there are {n}: "
                          + ", ".join(o.describe() for o in cands))
    v = rank_values(cands, by, table_z, robot_xy)
    order = np.argsort(-v)
    size = by in ("big", "small", "tall", "short")
    scale = max(abs(float(v[order[k - 1]])), 1e-9) if size else 1.0
    gaps = [abs(float(v[order[k - 1]] - v[order[j]])) / scale for j in (k - 2, k) if 0 <= j < n]
    if gaps and min(gaps) < (CLEAR_SIZE if size else CLEAR_M):
        raise ReasonError(AMBIGUOUS_OBJECT, f"'{rank.words}' does not single one out (the candidates are about "
                          f"level): " + tell_apart(cands, table_z, robot_xy))
    chosen = cands[int(order[k - 1])]
    notes = [f"dropped {o.describe()}: not the one '{rank.words}' picks (#{int(np.where(order == i)[0][0]) + 1} "
             f"by {by})" for i, o in enumerate(cands) if o is not chosen]
    return chosen, notes


def find_anchor(rel, objs, cands, describe_all: str):
    """The one object the relation is anchored to ("the bottle" of "next to the bottle")."""
    anchors = [o for o in objs if o not in cands and (rel.anchor_family is None or o.label == rel.anchor_family)
               and (rel.anchor_color is None or o.color == rel.anchor_color
                    or o.color in NEAR_COLORS.get(rel.anchor_color, ()))]
    if not anchors:
        what = " ".join(w for w in (rel.anchor_color, rel.anchor_family) if w)
        raise ReasonError(NO_SUCH_OBJECT, f"'{rel.words}': no {what} to be {REL_WORDS[rel.kind]} "
                          f"(seen: {describe_all})")
    if len(anchors) > 1:
        raise ReasonError(AMBIGUOUS_OBJECT, f"'{rel.words}': {len(anchors)} objects could be the reference: "
                          f"{', '.join(o.describe() for o in anchors)}; name its colour")
    return anchors[0]


def apply_relation(cands, rel, objs, table_z, robot_xy, describe_all: str):
    """(kept candidates, notes). next_to keeps the nearest (clearly); a direction keeps those on that
    side of the anchor, and of several the nearest the anchor."""
    a = find_anchor(rel, objs, cands, describe_all)
    ac = a.centroid[:2]
    off = np.array([o.centroid[:2] - ac for o in cands])
    dist = np.linalg.norm(off, axis=1)
    if rel.kind == "next_to":
        order = np.argsort(dist)
        if len(cands) > 1 and dist[order[1]] - dist[order[0]] < CLEAR_M:
            raise ReasonError(AMBIGUOUS_OBJECT, f"'{rel.words}': {cands[order[0]].describe()} and "
                              f"{cands[order[1]].describe()} are about as near {a.describe()}; "
                              + tell_apart(cands, table_z, robot_xy))
        keep = [cands[int(order[0])]]
        why = {id(o): f"{d * 100:.0f} cm from {a.describe()}, farther than {keep[0].describe()}"
               for o, d in zip(cands, dist)}
    else:
        along = off @ side_dir(REL_DIRS[rel.kind])
        on_side = [o for o, s in zip(cands, along) if s > CLEAR_M]
        if not on_side:
            raise ReasonError(NO_SUCH_OBJECT, f"no candidate is {REL_WORDS[rel.kind]} {a.describe()}: "
                              + ", ".join(o.describe() for o in cands))
        keep = [min(on_side, key=lambda o: float(np.linalg.norm(o.centroid[:2] - ac)))]
        why = {id(o): (f"not {REL_WORDS[rel.kind]} {a.describe()} ({s * 100:+.0f} cm)" if o not in on_side else
                       f"also {REL_WORDS[rel.kind]} {a.describe()} but farther from it") for o, s in zip(cands, along)}
    notes = [f"dropped {o.describe()}: {why[id(o)]}" for o in cands if o not in keep]
    notes.append(f"kept {keep[0].describe()}: {REL_WORDS[rel.kind]} {a.describe()} (the reference)")
    return keep, notes


def matches_mention(o, family, color, objs) -> bool:
    """Does object o match the noun phrase (family, colour)? Shading moves white/black toward gray: a
    colour no object has exactly matches its near colours."""
    if family is not None and o.label != family:
        return False
    if color is None:
        return True
    if o.color == color:
        return True
    pool = [q for q in objs if family is None or q.label == family]
    return not any(q.color == color for q in pool) and o.color in NEAR_COLORS.get(color, ())


def tell_apart(cands, table_z, robot_xy) -> str:
    """'#1 red mug (leftmost, nearest you, bigger), #2 ...; say which by ...': what separates them."""
    n = len(cands)
    cols = [o.color for o in cands]
    tags = {id(o): [] for o in cands}
    used = set()
    for o in cands:
        if o.color and cols.count(o.color) == 1:
            tags[id(o)].append(o.color)
            used.add("colour")
    for by, (hi, lo) in (("left", ("leftmost", "rightmost")), ("near", ("nearest you", "farthest from you")),
                         ("big", ("biggest", "smallest"))):
        if n < 2:
            break
        v = rank_values(cands, by, table_z, robot_xy)
        order = np.argsort(-v)
        gap = abs(float(v[order[0]] - v[order[-1]])) / (max(abs(float(v[order[0]])), 1e-9) if by == "big" else 1)
        if gap >= (CLEAR_SIZE if by == "big" else CLEAR_M):
            tags[id(cands[order[0]])].append(hi)
            tags[id(cands[order[-1]])].append(lo)
            used.add({"left": "position (left/right)", "near": "distance from you", "big": "size"}[by])
    parts = ", ".join(f"{o.describe()}" + (f" ({', '.join(tags[id(o)])})" if tags[id(o)] else "") for o in cands)
    hint = " or ".join(sorted(used)) if used else "id (object_hint)"
    return f"{parts}; say which by {hint}"
