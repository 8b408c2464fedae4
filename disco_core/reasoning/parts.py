"""Part localisation from an object's cloud geometry (never from simulator ground truth).

Upright objects (mug, bottle, can, box): a robust circle fit of the upper band gives the vertical
axis and radius; the mug handle is the cluster of mid-height points outside that circle (a
protrusion); the bottle's cap and neck come from the radius profile along the axis (top band,
narrow band). Lying tools (hammer, fork): the principal axis of the footprint and the width
profile along it; the head is the wide end (a hammer's T head; a fork's tines), confirmed for the
arched fork by the apex (the neck is the highest point and lies nearer the head end).

Every locator returns a ``PartEstimate`` with the 3D key point and the evidence it came from.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..robot_description import PandaDescription
from .geometry import fit_circle, principal_axis_xy


@dataclass
class PartEstimate:
    part: str
    point: np.ndarray          # (3,) base frame
    evidence: str
    confidence: float = 0.8
    held_across: bool = False  # the key point is where the TCP of a grasp across the part ends


@dataclass
class ObjectGeometry:
    family: str
    kind: str                  # "upright" | "lying"
    parts: dict = field(default_factory=dict)   # part -> PartEstimate (defaults, no side)
    center_xy: np.ndarray | None = None
    radius: float = 0.0
    height: float = 0.0
    table_z: float = 0.0
    axis: np.ndarray | None = None              # lying: unit xy axis pointing from handle to head
    handle_dir: np.ndarray | None = None        # mug: unit xy direction of the handle
    notes: list = field(default_factory=list)


LOBE_CLEARANCE = 0.01   # m outside the handle's surface: half a Panda finger pad
LOBE_MIN_SPAN = 0.02    # m: a lobe narrower than a finger pad is no place to hold the head
SPAN_MARGIN = 0.005     # m: clearance left between the open fingers and a body held across
MUG_ACROSS_HEIGHT = 0.3 # of the mug's height: TCP of a grasp across the body, below the handle's root
MUG_PINCH_HEIGHT = 0.7  # of the mug's height: TCP of a wall pinch whose pads reach below the rim
BOTTOM_HEIGHT = 0.01    # m above the table: TCP of a grasp across an upright object's base
FINGER_REACH = 0.04     # m: deepest a Panda TCP goes below an object's top with the palm above it


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else v


def analyse(points: np.ndarray, family: str, table_z: float = 0.0, robot_xy=(0.0, 0.0),
            end_extension: dict | None = None) -> ObjectGeometry:
    """Locate every part of ``family`` on the cloud. points (N, 3) base frame.

    end_extension (lying tools): {"head": m, "handle": m}, how far the object reaches past its
    cloud's ends (``end_extension_from_views``); the parts are placed on the whole length.
    """
    p = np.asarray(points, float)
    if len(p) < 20:
        raise ValueError(f"object cloud has only {len(p)} points")
    if family in ("hammer", "fork"):
        return _lying(p, family, table_z, end_extension or {})
    return _upright(p, family, table_z, np.asarray(robot_xy, float))


def side_point(geo: ObjectGeometry, direction_xy: np.ndarray, z: float | None = None) -> np.ndarray:
    """Surface point of an upright object's wall in a horizontal direction, at height z."""
    d = _unit(np.asarray(direction_xy, float)[:2])
    zz = geo.table_z + 0.5 * geo.height if z is None else z
    xy = geo.center_xy + geo.radius * d
    return np.array([xy[0], xy[1], zz])


def fits_across(geo: ObjectGeometry, opening: float = PandaDescription.max_width) -> bool:
    """Whether an upright object's body fits between the open fingers (with ``SPAN_MARGIN``)."""
    return 2.0 * geo.radius + SPAN_MARGIN <= opening


def axis_point(geo: ObjectGeometry, z: float) -> np.ndarray:
    """(3,) point on an upright object's axis at height z: where the TCP of a grasp across it ends."""
    return np.array([geo.center_xy[0], geo.center_xy[1], z])


def needs_side_approach(geo: ObjectGeometry, est: PartEstimate) -> bool:
    """Whether a grasp across an upright part at ``est`` can only come from the side: its TCP
    would sit deeper below the object's top than the fingers reach, so a hand from above would
    put its palm on the object (a bottle's body under its neck, a narrow mug's body)."""
    return (geo.kind == "upright" and est.held_across
            and geo.table_z + geo.height - float(est.point[2]) > FINGER_REACH)


def mug_body_point(geo: ObjectGeometry, away_xy: np.ndarray) -> PartEstimate:
    """Where a parallel gripper holds a mug's body, opposite the handle (``away_xy``, unit (2,)).

    A mug narrower than the open gripper is held across its body: the TCP ends on the axis, low
    on the body. A wider one can only be pinched through its wall from the top, deep enough that
    both finger pads reach below the rim. The free-space data's held body grasps say the same:
    across the axis on mugs of radius 3.6-3.7 cm (TCP at a median 0.18 of the height), pinching
    the wall on mugs of 3.8-4.3 cm (at a median 0.71 of the height).
    """
    top = geo.height
    if fits_across(geo):
        return PartEstimate("body", axis_point(geo, geo.table_z + MUG_ACROSS_HEIGHT * top),
                            f"across the body on its axis: diameter {2 * geo.radius:.3f} m fits the gripper", 0.85, True)
    return PartEstimate("body", side_point(geo, away_xy, geo.table_z + MUG_PINCH_HEIGHT * top),
                        f"wall opposite the handle, pinched below the rim: diameter {2 * geo.radius:.3f} m "
                        f"is too wide to hold across", 0.8)


def _upright(p, family, table_z, robot_xy) -> ObjectGeometry:
    z = p[:, 2] - table_z
    top = float(np.percentile(z, 99))
    band = p[z > top - 0.012]
    if len(band) < 8:
        band = p[z > top - 0.03]
    c, r, rms = fit_circle(band[:, :2])
    # the upper band of a bottle is the cap: fit the body radius on the body band instead
    body_band = p[(z > 0.2 * top) & (z < 0.55 * top)]
    cb, rb, _ = fit_circle(body_band[:, :2]) if len(body_band) > 10 else (c, r, rms)
    geo = ObjectGeometry(family, "upright", center_xy=c, radius=r, height=top, table_z=table_z)
    to_robot = _unit(robot_xy - c)
    if family == "bottle":
        geo.center_xy, geo.radius = cb, rb
        c, r = cb, rb
        rad = np.linalg.norm(p[:, :2] - c, axis=1)
        # radius profile along z: the neck is where the wall comes in (< 75 % of the body radius)
        zs = np.linspace(0.3 * top, top, 40)
        prof = np.array([np.percentile(rad[np.abs(z - zz) < 0.006], 90) if np.sum(np.abs(z - zz) < 0.006) > 3
                         else np.nan for zz in zs])
        narrow = zs[np.nan_to_num(prof, nan=r) < 0.75 * r]
        neck_lo = float(narrow.min()) if len(narrow) else 0.7 * top
        cap_h = min(0.022, 0.3 * (top - neck_lo))
        geo.parts["cap"] = PartEstimate("cap", np.array([c[0], c[1], table_z + top - 0.5 * cap_h]),
                                        "axis of the top band", 0.85)
        neck_z = 0.5 * (neck_lo + top - cap_h)
        geo.parts["neck"] = PartEstimate("neck", np.array([c[0], c[1], table_z + neck_z]),
                                         f"axis where the radius narrows (from z={neck_lo:.3f})", 0.8)
        body_z = 0.5 * (0.02 + neck_lo)
        # a bottle fits the open gripper and is held across: the TCP ends on its axis (the
        # free-space data's held body and bottom grasps: a median 0.12 r from it, none at the wall)
        if fits_across(geo):
            geo.parts["body"] = PartEstimate("body", axis_point(geo, table_z + body_z),
                                             f"axis at mid-body height, held across (radius {r:.3f})", 0.85, True)
            geo.parts["bottom"] = PartEstimate("bottom", axis_point(geo, table_z + BOTTOM_HEIGHT),
                                               "axis just above the table, held across", 0.8, True)
        else:
            geo.parts["body"] = PartEstimate("body", side_point(geo, to_robot, table_z + body_z),
                                             f"wall at mid-body height, radius {r:.3f}", 0.85)
            geo.parts["bottom"] = PartEstimate("bottom", side_point(geo, to_robot, table_z + BOTTOM_HEIGHT),
                                               "wall just above the table", 0.8)
        geo.notes.append(f"bottle: body radius {r:.3f} m, height {top:.3f} m, neck from {neck_lo:.3f} m")
        return geo
    if family == "mug":
        mid = (z > 0.15 * top) & (z < 0.9 * top)
        rad = np.linalg.norm(p[:, :2] - c, axis=1)
        out = mid & (rad > r + 0.008)
        if out.sum() >= 5:
            hp = p[out]
            hd = _unit(hp[:, :2].mean(axis=0) - c)
            # the handle cluster: outside points within 60 degrees of the mean direction
            ang = (hp[:, :2] - c) @ hd / np.maximum(np.linalg.norm(hp[:, :2] - c, axis=1), 1e-9)
            hp = hp[ang > 0.5]
            hc = hp.mean(axis=0)
            geo.handle_dir = hd
            geo.parts["handle"] = PartEstimate("handle", hc, f"{len(hp)} points protruding "
                                               f"{np.linalg.norm(hc[:2] - c) - r:.3f} m beyond the wall", 0.85)
        else:
            # handle lost in the depth (thin part): the footprint's long axis still points at it
            cc, a = principal_axis_xy(p)
            off = cc - c
            hd = _unit(off if np.linalg.norm(off) > 1e-3 else a)
            geo.handle_dir = hd
            geo.parts["handle"] = PartEstimate("handle", np.array([*(c + (r + 0.02) * hd), table_z + 0.5 * top]),
                                               "no protrusion seen; footprint asymmetry", 0.4)
        away = -geo.handle_dir
        geo.parts["rim"] = PartEstimate("rim", side_point(geo, away, table_z + top - 0.006),
                                        "rim ring opposite the handle", 0.85)
        geo.parts["body"] = mug_body_point(geo, away)
        geo.parts["bottom"] = PartEstimate("bottom", np.array([c[0], c[1], table_z + 0.005]),
                                           "centre of the base on the table", 0.75)
        geo.notes.append(f"mug: radius {r:.3f} m, height {top:.3f} m, handle toward "
                         f"({geo.handle_dir[0]:+.2f}, {geo.handle_dir[1]:+.2f})")
        return geo
    # can / box / unknown upright: body wall, top and bottom
    geo.parts["body"] = PartEstimate("body", side_point(geo, to_robot, table_z + 0.5 * top), "wall at mid height", 0.7)
    geo.parts["top"] = PartEstimate("top", np.array([c[0], c[1], table_z + top]), "top face", 0.7)
    geo.parts["rim"] = geo.parts["top"]
    geo.parts["bottom"] = PartEstimate("bottom", side_point(geo, to_robot, table_z + 0.008), "wall above the table", 0.6)
    return geo


def _lying(p, family, table_z, extend: dict) -> ObjectGeometry:
    c, a = principal_axis_xy(p)
    perp = np.array([-a[1], a[0]])
    s = (p[:, :2] - c) @ a
    t = (p[:, :2] - c) @ perp
    z = p[:, 2] - table_z
    s0, s1 = np.percentile(s, 1), np.percentile(s, 99)
    L = s1 - s0
    nb = 12
    edges = np.linspace(s0, s1, nb + 1)
    width = np.zeros(nb)
    zmax = np.zeros(nb)
    for i in range(nb):
        m = (s >= edges[i]) & (s <= edges[i + 1])
        if m.sum() >= 3:
            width[i] = np.percentile(t[m], 95) - np.percentile(t[m], 5)
            zmax[i] = np.percentile(z[m], 90)
    q = nb // 4 if family == "hammer" else nb // 3
    # median over the end bins: one bin widened by a stray edge point must not decide the end
    lo_b, hi_b = width[:q][width[:q] > 0], width[-q:][width[-q:] > 0]
    if family == "hammer":  # the T head is wide in one or two bins only: take the widest
        w_lo, w_hi = (lo_b.max() if len(lo_b) else 0.0), (hi_b.max() if len(hi_b) else 0.0)
    else:
        w_lo, w_hi = (np.median(lo_b) if len(lo_b) else 0.0), (np.median(hi_b) if len(hi_b) else 0.0)
    evidence = [f"width at the ends {w_lo:.3f} / {w_hi:.3f} m"]
    score = (w_hi - w_lo) / max(w_hi, w_lo, 1e-3)  # > 0: head at the +s end
    # point density of the end segments: the wide head carries more surface per unit length
    seg = (s1 - s0) / (4 if family == "hammer" else 3)
    n_lo, n_hi = float(np.sum(s < s0 + seg)), float(np.sum(s > s1 - seg))
    dens = (n_hi - n_lo) / max(n_hi + n_lo, 1.0)
    evidence.append(f"points in the end segments {int(n_lo)} / {int(n_hi)}")
    score = score + dens
    if family == "fork":
        # the arched fork's apex (its neck) sits ~1/3 of the length from the head end
        apex = 0.5 * (edges[int(np.argmax(zmax))] + edges[int(np.argmax(zmax)) + 1])
        apex_score = np.clip((apex - 0.5 * (s0 + s1)) / (0.25 * L), -1, 1)
        evidence.append(f"apex at {(apex - s0) / L:.2f} of the length")
        score = score + 1.0 * apex_score
    head_sign = 1.0 if score >= 0 else -1.0
    axis = np.array([*(head_sign * a)])
    geo = ObjectGeometry(family, "lying", center_xy=c, radius=0.5 * L, height=float(np.percentile(z, 98)),
                         table_z=table_z, axis=axis)
    ss = head_sign * s  # along the axis from the handle end (-) to the head end (+)
    s_lo, s_hi = np.percentile(ss, 1), np.percentile(ss, 99)
    ext_head, ext_handle = float(extend.get("head", 0.0)), float(extend.get("handle", 0.0))
    if ext_head or ext_handle:
        s_lo, s_hi = s_lo - ext_handle, s_hi + ext_head
        L = s_hi - s_lo
        geo.radius = 0.5 * L
        evidence.append(f"ends {100 * ext_head:.1f} / {100 * ext_handle:.1f} cm past the cloud in the views")
    head_len = 0.06 if family == "hammer" else 0.35 * L
    hm = ss > s_hi - head_len
    head = p[hm].mean(axis=0) if hm.sum() else p[np.argmax(ss)]
    if ext_head:
        # the head's far part has no points: its key point is the middle of the head's span
        head[:2] += (s_hi - 0.5 * head_len - (head[:2] - c) @ axis) * axis
    grip = ss < s_hi - head_len - 0.02
    lobe = head_lobe_offset(s[hm], t[hm], s[grip], t[grip])
    if lobe is not None:
        head[:2] += (lobe - (head[:2] - c) @ perp) * perp
        evidence.append(f"head key point on its lobe {100 * lobe:+.1f} cm across the axis, clear of the handle")
    conf = float(np.clip(0.5 + abs(score), 0.5, 0.95))
    geo.parts["head"] = PartEstimate("head", head, "; ".join(evidence) + "; head = wide end", conf)
    frac = 0.35 if family == "hammer" else 0.3   # handle key point: on the grip, toward its end
    s_h = s_lo + frac * (s_hi - s_lo)
    hm2 = np.abs(ss - s_h) < 0.02
    hpt = p[hm2].mean(axis=0) if hm2.sum() else np.array([*(c + (s_h * head_sign) * a), table_z + 0.01])
    geo.parts["handle"] = PartEstimate("handle", hpt, "on the principal axis, away from the wide end", conf)
    geo.notes.append(f"{family}: length {L:.3f} m, head toward ({axis[0]:+.2f}, {axis[1]:+.2f})")
    return geo


def head_lobe_offset(s_head: np.ndarray, t_head: np.ndarray, s_handle: np.ndarray, t_handle: np.ndarray,
                     clearance: float = LOBE_CLEARANCE, min_span: float = LOBE_MIN_SPAN) -> float | None:
    """Where across the axis a T-shaped head is best held: the offset (metres, along the axis's
    perpendicular) of the middle of its longer lobe beside the handle, or None when the head has
    no lobe a finger pad fits on.

    A hammer's head crosses the handle, and its centroid sits where the handle enters it: a hand
    closing along the handle there puts a finger on the handle and shoves the tool. The held head
    grasps of the free-space data lie on the lobes either side (docs/reasoner.md, "Key points").
    A fork's tines are only a little wider than its handle, have no lobe, and keep their centroid.

    s_* (N,), t_* (N,): the head's and the handle's points along and across the cloud's principal
    axis. The head tilts that axis off the handle's, so the handle's own line is fitted
    (t = a + b s) and carried into the head. clearance: how far outside the handle's surface a
    lobe starts; min_span: the least lobe width that holds a finger pad.
    """
    if len(t_head) < 10 or len(t_handle) < 10:
        return None
    b, a = np.polyfit(np.asarray(s_handle, float), np.asarray(t_handle, float), 1)
    resid = np.asarray(t_handle, float) - (a + b * np.asarray(s_handle, float))
    half_width = 0.5 * float(np.percentile(resid, 95) - np.percentile(resid, 5))
    rel = np.asarray(t_head, float) - (a + b * np.asarray(s_head, float))
    centre = a + b * float(np.median(s_head))
    best, best_span = None, 0.0
    for sign in (1.0, -1.0):
        lobe = sign * rel[sign * rel > half_width + clearance]
        if len(lobe) < 5:
            continue
        span = float(np.percentile(lobe, 95)) - (half_width + clearance)
        if span > best_span:
            best, best_span = centre + sign * float(np.mean(lobe)), span
    return best if best_span >= min_span else None


def end_extension_from_views(geo: ObjectGeometry, points: np.ndarray, views: dict, color: str,
                             step: float = 0.003, max_extension: float = 0.05, min_extension: float = 0.006) -> dict:
    """How far a lying tool reaches past its cloud's ends, read from the object's colour in the views.

    Thin ends lose points before the cloud is built: a fork's tines are 1-2 mm prongs, sparse
    after back-projection, and the capture's sparse-point filter drops them (on one held-out fork
    it kept 66 % of the head and stopped 2.8 cm short of the tip), so the head's key point slid
    towards the neck. The images still show them. From each end of the cloud, march outwards
    along the axis in ``step`` (m) increments; at every step, 5 points across the end's width,
    each at 3 heights from the table up to the end's height, are projected into every view. A
    step is supported when at least 40 % of the lateral positions not hidden behind a nearer
    surface land, at some height, on pixels of the object's colour name; the march stops after
    two unsupported steps. A view whose background beside the end has the object's colour
    name cannot tell the two apart and is skipped.

    geo: ``analyse`` of ``points`` (N, 3) for a lying family; views: name -> CalibratedView with
    rgb and depth. Returns {"head": m, "handle": m}, 0 where the extension is below
    ``min_extension`` (pixel blur at the edge) or no view could tell.
    """
    from ..perception.camera import project
    from ..perception.color import name_pixel_colors

    out = {"head": 0.0, "handle": 0.0}
    if geo.kind != "lying" or geo.axis is None or not views:
        return out
    p = np.asarray(points, float)
    c, a = geo.center_xy, geo.axis
    perp = np.array([-a[1], a[0]])
    ss, tt = (p[:, :2] - c) @ a, (p[:, :2] - c) @ perp
    usable = [v for v in views.values() if v.rgb is not None and v.depth is not None]

    def sample(view, pts):
        """Per point of pts (M, 3): (in the image, of the object's colour, hidden behind a nearer surface)."""
        px, zc = project(pts, view.K, view.T_base_optical)
        H, W = view.depth.shape
        col, row = np.round(np.nan_to_num(px[:, 0], nan=-1)).astype(int), np.round(np.nan_to_num(px[:, 1], nan=-1)).astype(int)
        inside = np.isfinite(px).all(axis=1) & (zc > 0) & (col >= 0) & (col < W) & (row >= 0) & (row < H)
        same, hidden = np.zeros(len(pts), bool), np.zeros(len(pts), bool)
        r_, c_ = row[inside], col[inside]
        same[inside] = name_pixel_colors(view.rgb[r_, c_].astype(float) / 255.0).astype(str) == color
        depth = view.depth[r_, c_].astype(float) * 1e-3
        hidden[inside] = (depth > 0) & (depth < zc[inside] - 0.01)
        return inside, same, hidden

    for part, sign in (("head", 1.0), ("handle", -1.0)):
        s_end = np.percentile(sign * ss, 99)
        end = sign * ss > s_end - 0.01
        t0, t1 = (np.percentile(tt[end], 10), np.percentile(tt[end], 90)) if end.sum() >= 3 else (-0.003, 0.003)
        t0, t1 = min(t0, -0.003 + 0.5 * (t0 + t1)), max(t1, 0.003 + 0.5 * (t0 + t1))
        z = float(np.median(p[end, 2])) if end.sum() else geo.table_z + 0.005
        lateral = np.linspace(t0, t1, 5)
        # an end may slope down to the table (a fork's tines): heights from the table to the
        # cloud's end, and a lateral position counts as the object's if any of them is
        heights = np.linspace(geo.table_z + 0.003, max(z, geo.table_z + 0.004), 3)

        def across(s_along, offset=0.0, height=None):
            """(5 lateral x 3 heights, 3) points across the end at s_along (one height if given)."""
            hs = heights if height is None else np.array([height])
            xy = c + (sign * s_along) * a + (lateral[:, None] + offset) * perp
            return np.column_stack([np.repeat(xy, len(hs), axis=0), np.tile(hs, len(lateral))])

        # background beside the end, on the table: views where it looks like the object cannot tell
        informative = []
        for v in usable:
            bg = [sample(v, across(s_end, off, geo.table_z + 0.001)) for off in (t1 - t0 + 0.03, -(t1 - t0) - 0.03)]
            inside = np.concatenate([b[0] for b in bg])
            if inside.any() and np.mean(np.concatenate([b[1] for b in bg])[inside]) < 0.5:
                informative.append(v)
        if not informative:
            continue
        reach, misses = 0.0, 0
        for k in range(1, int(round(max_extension / step)) + 1):
            hits = seen = 0
            for v in informative:
                inside, same, hidden = (x.reshape(len(lateral), len(heights)) for x in sample(v, across(s_end + k * step)))
                visible = (inside & ~hidden).any(axis=1)
                hits += int(np.sum((same & inside & ~hidden).any(axis=1)))
                seen += int(np.sum(visible))
            if seen and hits >= 0.4 * seen:
                reach, misses = k * step, 0
            else:
                misses += 1
                if misses >= 2:
                    break
        out[part] = reach if reach >= min_extension else 0.0
    return out


def handle_from_views(geo: ObjectGeometry, views: dict, color: str, n_dirs: int = 36):
    """Mug handle direction when the cloud shows no protrusion (depth dropped the thin handle).

    Render-and-compare in the calibrated views: for each candidate direction, points of a generic
    handle arc (2.5 cm out from the wall, over the middle 60 % of the height) are projected into
    every view with colour and depth. A projected point supports the direction when the pixel has
    the object's colour name and its depth is missing or matches; it counts against when the pixel
    shows something else farther away (the camera sees past where the handle would be); pixels
    with a nearer surface are occluded and say nothing. Returns (point (3,), direction (2,), score)
    or None when no direction is clearly supported.
    """
    from ..perception.camera import project
    from ..perception.color import name_pixel_colors

    ok_names = {color} | ({"gray"} if color in ("white", "black", "gray") else set())
    c, r, h, tz = geo.center_xy, geo.radius, geo.height, geo.table_z
    t = np.linspace(-np.pi / 2, np.pi / 2, 9)
    scores = np.zeros(n_dirs)
    dirs = [np.array([np.cos(a), np.sin(a)]) for a in np.linspace(0, 2 * np.pi, n_dirs, endpoint=False)]
    for v in views.values():
        if v.rgb is None or v.depth is None:
            continue
        H, W = v.depth.shape
        for k, d in enumerate(dirs):
            rad = r + 0.004 + 0.021 * np.cos(t)
            pts = np.column_stack([c[0] + rad * d[0], c[1] + rad * d[1], tz + 0.5 * h + 0.3 * h * np.sin(t)])
            px, z = project(pts, v.K, v.T_base_optical)
            col, row = np.round(px[:, 0]).astype(int), np.round(px[:, 1]).astype(int)
            inside = (z > 0) & (col >= 0) & (col < W) & (row >= 0) & (row < H)
            if not inside.any():
                continue
            D = v.depth[row[inside], col[inside]].astype(float) * 1e-3
            zi = z[inside]
            names = name_pixel_colors(v.rgb[row[inside], col[inside]].astype(float) / 255.0)
            same = np.isin(names.astype(str), list(ok_names))
            occluded = (D > 0) & (D < zi - 0.01)
            support = same & ((D == 0) | (np.abs(D - zi) < 0.015)) & ~occluded
            against = (D > zi + 0.02) & ~same
            scores[k] += support.sum() - against.sum()
    best = int(np.argmax(scores))
    if scores[best] <= 0 or scores[best] < np.median(scores) + 3:
        return None
    d = dirs[best]
    p = np.array([c[0] + (r + 0.017) * d[0], c[1] + (r + 0.017) * d[1], tz + 0.5 * h])
    return p, d, float(scores[best])
