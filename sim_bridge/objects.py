"""Procedural object families for the DISCO cell, built from MuJoCo primitives.

Every object is a list of `Prim`s (one MuJoCo geom each) in the object frame: origin at the
centre of the object's footprint ON the table, z up, so an object resting on the table at yaw
`psi` has T_base_obj = Trans(x, y, table_z) Rz(psi). Each prim carries its part name; geoms are
named `obj<id>:<family>:<part>:<k>` in the MuJoCo model.

Families, parts and colours are disco_core.vocabulary's (FAMILY_PARTS, PALETTE); re-exported here
as FAMILIES, DISTRACTORS, ALL_FAMILIES, PARTS, PALETTE. How each family is built (sizes, masses,
frictions and colours drawn per seed, see `RANGES`):
    mug     hollow ceramic mug, handle along +x at yaw 0
    bottle  filled bottle, 6-7 cm body diameter
    hammer  lying on its side, head at +x
    fork    arched: tines tip and handle end touch the table
    box     distractor, one rectangular body
    can     distractor, a cylinder body under a thin top
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from disco_core.geometry import quat_to_matrix
from disco_core.vocabulary import (ALL_FAMILIES, BENCHMARK_FAMILIES, DISTRACTOR_FAMILIES, FAMILY_PARTS,
                                   PALETTE)

# The vocabulary (families, parts, palette) is disco_core.vocabulary's; these names are its objects,
# kept here because the scene generator, the node and the lab read them from the simulator.
FAMILIES = BENCHMARK_FAMILIES
DISTRACTORS = DISTRACTOR_FAMILIES
PARTS = FAMILY_PARTS

# Realistic ranges (metres, kg, Coulomb friction) the per-seed draws come from.
RANGES = {
    "mug": dict(radius=(0.036, 0.044), height=(0.085, 0.105), wall=(0.005, 0.007),
                handle_depth=(0.024, 0.030), handle_half_height=(0.026, 0.034),
                handle_radius=(0.0055, 0.007), mass=(0.25, 0.40), friction=(0.6, 0.9)),
    "bottle": dict(radius=(0.028, 0.035), height=(0.19, 0.25), neck_radius=(0.012, 0.015),
                   cap_height=(0.018, 0.024), mass=(0.30, 0.70), friction=(0.5, 0.8)),
    "hammer": dict(length=(0.26, 0.32), handle_radius=(0.012, 0.015), head_length=(0.09, 0.12),
                   head_width=(0.024, 0.032), mass=(0.35, 0.65), friction=(0.5, 0.8)),
    "fork": dict(handle_length=(0.11, 0.13), head_length=(0.055, 0.065), width=(0.011, 0.014),
                 head_width=(0.022, 0.027), thickness=(0.0035, 0.005), arch=(0.012, 0.016),
                 mass=(0.035, 0.070), friction=(0.4, 0.6)),
    "box": dict(sx=(0.04, 0.08), sy=(0.04, 0.08), sz=(0.04, 0.10), mass=(0.10, 0.40),
                friction=(0.5, 0.8)),
    "can": dict(radius=(0.031, 0.034), height=(0.10, 0.125), mass=(0.20, 0.40),
                friction=(0.4, 0.6)),
}


@dataclass
class Prim:
    """One geom in the object frame. `size` uses MuJoCo's convention (half sizes; cylinder and
    capsule (radius, half-length) along the prim's local z)."""
    part: str
    kind: str                 # "box" | "cylinder" | "capsule"
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    quat: tuple = (1.0, 0.0, 0.0, 0.0)   # w x y z
    shade: float = 1.0        # colour multiplier, so parts are told apart in images

    def volume(self) -> float:
        s = self.size
        if self.kind == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.kind == "cylinder":
            return math.pi * s[0] ** 2 * 2.0 * s[1]
        if self.kind == "capsule":
            return math.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * math.pi * s[0] ** 3
        raise ValueError(self.kind)


@dataclass
class ObjectInstance:
    """One object: identity, physical parameters, geometry and its resting pose on the table."""
    id: int
    family: str
    color: str
    mass: float               # kg
    friction: float
    prims: list
    params: dict = field(default_factory=dict)    # the drawn sizes (m)
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))  # (4,4) T_base_obj at rest
    radius: float = 0.05      # footprint radius in xy (m), for clutter placement

    @property
    def name(self) -> str:
        return f"obj{self.id}:{self.family}"

    @property
    def part_names(self) -> tuple:
        return PARTS[self.family]

    @property
    def rgb(self) -> tuple:
        return PALETTE[self.color]

    def prim_masses(self) -> list:
        vols = np.array([p.volume() for p in self.prims])
        w = vols * np.array([_DENSITY_W.get((self.family, p.part), 1.0) for p in self.prims])
        return list(self.mass * w / w.sum())

    def geom_name(self, k: int) -> str:
        return f"{self.name}:{self.prims[k].part}:{k}"

    def to_json(self) -> str:
        """The whole instance (geometry, physics, pose) as JSON, so a data set can rebuild the exact
        object its grasps were labelled on even after the scene generator changes."""
        d = {k: getattr(self, k) for k in ("id", "family", "color", "mass", "friction", "params", "radius")}
        d["pose"] = np.asarray(self.pose, float).tolist()
        d["prims"] = [dict(part=p.part, kind=p.kind, size=list(p.size), pos=list(p.pos), quat=list(p.quat),
                           shade=p.shade) for p in self.prims]
        return json.dumps(d)

    @classmethod
    def from_json(cls, text: str) -> "ObjectInstance":
        d = json.loads(text)
        prims = [Prim(p["part"], p["kind"], tuple(p["size"]), tuple(p["pos"]), tuple(p["quat"]), p["shade"])
                 for p in d.pop("prims")]
        pose = np.asarray(d.pop("pose"), float)
        return cls(prims=prims, pose=pose, **d)

    def surface_points(self, n_per_part: int = 256, seed: int = 0) -> dict:
        """Surface samples per part in the OBJECT frame: dict part -> (n_per_part, 3)."""
        rng = np.random.default_rng(seed)
        out = {}
        for part in self.part_names:
            prims = [p for p in self.prims if p.part == part]
            areas = np.array([_area(p) for p in prims])
            counts = rng.multinomial(n_per_part, areas / areas.sum())
            pts = [_sample_prim(p, c, rng) for p, c in zip(prims, counts) if c > 0]
            out[part] = np.concatenate(pts, 0)
        return out


# Relative density per part (a filled bottle's body is heavy, the cap light; steel hammer head).
_DENSITY_W = {("bottle", "cap"): 0.3, ("bottle", "neck"): 0.8, ("hammer", "head"): 8.0,
              ("hammer", "handle"): 0.8, ("can", "top"): 0.5}


def _u(rng, lo_hi):
    return float(rng.uniform(*lo_hi))


def _quat_axis_angle(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return (math.cos(ang / 2), *(math.sin(ang / 2) * axis))


def _ring(part, r_mid, thick, z0, z1, n, shade=1.0):
    """A hollow cylindrical wall as n boxes (inner radius r_mid - thick/2)."""
    half_len = r_mid * math.tan(math.pi / n) + thick / 2
    out = []
    for k in range(n):
        a = 2 * math.pi * (k + 0.5) / n
        out.append(Prim(part, "box", (thick / 2, half_len, (z1 - z0) / 2),
                        (r_mid * math.cos(a), r_mid * math.sin(a), (z0 + z1) / 2),
                        _quat_axis_angle((0, 0, 1), a), shade))
    return out


def make_mug(rng):
    R = RANGES["mug"]
    r, h, t = _u(rng, R["radius"]), _u(rng, R["height"]), _u(rng, R["wall"])
    hd, hh, hr = _u(rng, R["handle_depth"]), _u(rng, R["handle_half_height"]), _u(rng, R["handle_radius"])
    bottom_t, rim_h, n = 0.008, 0.012, 12
    body = _ring("body", r - t / 2, t, bottom_t, h - rim_h, n)
    # the base reaches the wall's outer corners (up to 2 mm beyond r): with a base of radius r the
    # corners stood proud of it, and a finger closing across the base touched the wall instead
    r_base = math.hypot(r, body[0].size[1])
    prims = [Prim("bottom", "cylinder", (r_base, bottom_t / 2), (0, 0, bottom_t / 2), shade=0.75)] + body
    prims += _ring("rim", r - t / 2, t, h - rim_h, h, n, shade=1.25)
    # handle: half-ellipse of capsules in the xz plane on the +x side
    zc, cx, m = bottom_t + 0.5 * (h - bottom_t), r - 0.004, 6
    th = np.linspace(-math.pi / 2, math.pi / 2, m + 1)
    pts = np.stack([cx + hd * np.cos(th), np.zeros_like(th), zc + hh * np.sin(th)], 1)
    for a, b in zip(pts[:-1], pts[1:]):
        c, d = (a + b) / 2, b - a
        L = float(np.linalg.norm(d))
        ang = math.atan2(d[0], d[2])  # rotate local z onto d about y
        prims.append(Prim("handle", "capsule", (hr, L / 2), tuple(c), _quat_axis_angle((0, 1, 0), ang), 0.9))
    params = dict(radius=r, height=h, wall=t, handle_depth=hd, handle_half_height=hh,
                  handle_radius=hr, handle_x=cx + hd, handle_z=zc)
    return prims, params, r + hd + hr


def make_bottle(rng):
    R = RANGES["bottle"]
    r, H, rn, hc = _u(rng, R["radius"]), _u(rng, R["height"]), _u(rng, R["neck_radius"]), _u(rng, R["cap_height"])
    zb = 0.02
    zbody = 0.62 * H
    zsh = zbody + 0.35 * (H - hc - zbody)
    prims = [Prim("bottom", "cylinder", (r, zb / 2), (0, 0, zb / 2), shade=0.8),
             Prim("body", "cylinder", (r, (zbody - zb) / 2), (0, 0, (zb + zbody) / 2)),
             Prim("neck", "cylinder", ((r + rn) / 2, (zsh - zbody) / 2), (0, 0, (zbody + zsh) / 2), shade=1.15),
             Prim("neck", "cylinder", (rn, (H - hc - zsh) / 2), (0, 0, (zsh + H - hc) / 2), shade=1.15),
             Prim("cap", "cylinder", (rn + 0.0015, hc / 2), (0, 0, H - hc / 2), shade=0.6)]
    params = dict(radius=r, height=H, neck_radius=rn, cap_height=hc, neck_z=(zsh + H - hc) / 2)
    return prims, params, r


def make_hammer(rng):
    R = RANGES["hammer"]
    L, hr, hl, hw = _u(rng, R["length"]), _u(rng, R["handle_radius"]), _u(rng, R["head_length"]), _u(rng, R["head_width"])
    rot_x = _quat_axis_angle((0, 1, 0), math.pi / 2)  # cylinder axis along x
    prims = [Prim("handle", "cylinder", (hr, L / 2), (0, 0, hr), rot_x),
             Prim("head", "box", (hw / 2, hl / 2, hr), (L / 2 - hw / 2, 0.015, hr), shade=1.0)]
    params = dict(length=L, handle_radius=hr, head_length=hl, head_width=hw)
    return prims, params, math.hypot(L / 2, hl / 2 + 0.015)


def make_fork(rng):
    R = RANGES["fork"]
    Lh, Lt, w, hw = _u(rng, R["handle_length"]), _u(rng, R["head_length"]), _u(rng, R["width"]), _u(rng, R["head_width"])
    tk, arch = _u(rng, R["thickness"]), _u(rng, R["arch"])
    # arched like a real fork: the neck (x = 0) is raised `arch`, handle end and tine tips touch.
    a_h, a_t = math.asin(arch / Lh), math.asin(arch / Lt)
    zc = arch / 2 + tk / 2
    prims = [Prim("handle", "box", (Lh / 2, w / 2, tk / 2), (-Lh / 2 * math.cos(a_h), 0, zc),
                  _quat_axis_angle((0, 1, 0), -a_h))]
    # head: a solid base then four tines, all on one tilted plane
    qt = _quat_axis_angle((0, 1, 0), a_t)
    base_l = 0.4 * Lt
    ct, st = math.cos(a_t), math.sin(a_t)

    def along(s):  # point at arclength s from the neck along the head's midline
        return (s * ct, 0.0, arch + tk / 2 - s * st)

    x, _, z = along(base_l / 2)
    prims.append(Prim("head", "box", (base_l / 2, hw / 2, tk / 2), (x, 0, z), qt, 1.1))
    tine_l, tw = Lt - base_l, hw / 7
    for k in range(4):
        y = -hw / 2 + tw / 2 + k * (hw - tw) / 3
        x, _, z = along(base_l + tine_l / 2)
        prims.append(Prim("head", "box", (tine_l / 2, tw / 2, tk / 2), (x, y, z), qt, 1.1))
    params = dict(handle_length=Lh, head_length=Lt, width=w, head_width=hw, thickness=tk, arch=arch,
                  handle_angle=a_h)
    return prims, params, max(Lh, Lt) + 0.01


def make_box(rng):
    R = RANGES["box"]
    sx, sy, sz = _u(rng, R["sx"]), _u(rng, R["sy"]), _u(rng, R["sz"])
    return [Prim("body", "box", (sx / 2, sy / 2, sz / 2), (0, 0, sz / 2))], dict(sx=sx, sy=sy, sz=sz), math.hypot(sx, sy) / 2


def make_can(rng):
    R = RANGES["can"]
    r, h = _u(rng, R["radius"]), _u(rng, R["height"])
    prims = [Prim("body", "cylinder", (r, (h - 0.004) / 2), (0, 0, (h - 0.004) / 2)),
             Prim("top", "cylinder", (r - 0.003, 0.002), (0, 0, h - 0.002), shade=1.3)]
    return prims, dict(radius=r, height=h), r


_MAKERS = dict(mug=make_mug, bottle=make_bottle, hammer=make_hammer, fork=make_fork, box=make_box, can=make_can)


def make_object(family: str, rng: np.random.Generator, obj_id: int = 1, color: str | None = None) -> ObjectInstance:
    """Draw one object of `family` (sizes, mass, friction, colour) from `rng`."""
    if family not in _MAKERS:
        raise ValueError(f"family: unknown {family!r}; expected one of {ALL_FAMILIES}")
    prims, params, radius = _MAKERS[family](rng)
    R = RANGES[family]
    if color is None:
        color = str(rng.choice(list(PALETTE)))
    elif color not in PALETTE:
        raise ValueError(f"color: unknown {color!r}; expected one of {tuple(PALETTE)}")
    return ObjectInstance(id=obj_id, family=family, color=color, mass=_u(rng, R["mass"]),
                          friction=_u(rng, R["friction"]), prims=prims, params=params, radius=radius)


def object_rgba(obj: ObjectInstance, prim: Prim) -> tuple:
    """Render colour of one prim: the object's palette colour, shaded per part; steel hammer head."""
    if obj.family == "hammer" and prim.part == "head":
        base = (0.45, 0.47, 0.50)
    elif obj.family == "fork":
        base = obj.rgb
    else:
        base = obj.rgb
    s = prim.shade
    if obj.color == "black":
        s = 1.0 + (s - 1.0) * 3.0  # make parts of a black object distinguishable too
    rgb = tuple(float(np.clip(c * s + (0.06 * (s - 1.0) if obj.color == "black" else 0.0), 0, 1)) for c in base)
    return rgb + (1.0,)


# --------------------------------------------------------------------------- surface sampling
def _area(p: Prim) -> float:
    s = p.size
    if p.kind == "box":
        return 8 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])
    if p.kind == "cylinder":
        return 2 * math.pi * s[0] * 2 * s[1] + 2 * math.pi * s[0] ** 2
    return 2 * math.pi * s[0] * 2 * s[1] + 4 * math.pi * s[0] ** 2


def _sample_prim(p: Prim, n: int, rng) -> np.ndarray:
    s = p.size
    if p.kind == "box":
        a = np.array(s)
        faces = np.array([a[1] * a[2], a[1] * a[2], a[0] * a[2], a[0] * a[2], a[0] * a[1], a[0] * a[1]])
        f = rng.choice(6, n, p=faces / faces.sum())
        pts = rng.uniform(-1, 1, (n, 3)) * a
        ax, sign = f // 2, np.where(f % 2 == 0, 1.0, -1.0)
        pts[np.arange(n), ax] = sign * a[ax]
    else:
        r, hl = s[0], s[1]
        side, cap = 2 * math.pi * r * 2 * hl, (2 * math.pi * r ** 2 if p.kind == "cylinder" else 4 * math.pi * r ** 2)
        on_side = rng.uniform(size=n) < side / (side + cap)
        phi = rng.uniform(0, 2 * math.pi, n)
        pts = np.zeros((n, 3))
        pts[:, 0], pts[:, 1] = r * np.cos(phi), r * np.sin(phi)
        pts[:, 2] = rng.uniform(-hl, hl, n)
        m = ~on_side
        sign = np.where(rng.uniform(size=m.sum()) < 0.5, 1.0, -1.0)
        if p.kind == "cylinder":
            rr = r * np.sqrt(rng.uniform(size=m.sum()))
            pts[m, 0], pts[m, 1] = rr * np.cos(phi[m]), rr * np.sin(phi[m])
            pts[m, 2] = sign * hl
        else:
            v = rng.normal(size=(m.sum(), 3))
            v /= np.linalg.norm(v, axis=1, keepdims=True)
            v[:, 2] = np.abs(v[:, 2]) * sign
            pts[m] = r * v + np.stack([np.zeros_like(sign), np.zeros_like(sign), sign * hl], 1)
    w, x, y, z = p.quat  # MuJoCo order
    return pts @ quat_to_matrix((x, y, z, w)).T + np.asarray(p.pos)
