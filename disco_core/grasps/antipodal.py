"""Antipodal grasp candidates on primitive-shape objects (box, cylinder, capsule prims).

Surface samples carry outward normals; a candidate is a pair (p1, p2) closer than the gripper's
stroke whose connecting line lies inside both friction cones (angle to -n1 and to -n2 below
``cone_deg``). The grasp centre is their midpoint, the closing axis y = (p2 - p1)/|p2 - p1|, the
approach z is drawn around y (not from below the table plane), and the TCP is pushed along z by a
random depth. Works in any frame; the prims are given in the object frame with T_base_obj.
"""
from __future__ import annotations

import math

import numpy as np

from disco_core.geometry import quat_to_matrix


def _quat_to_mat(q_wxyz) -> np.ndarray:
    """(3, 3) rotation of a prim's MuJoCo-ordered (w, x, y, z) quaternion."""
    w, x, y, z = q_wxyz
    return quat_to_matrix([x, y, z, w])


def _area(kind, s):
    if kind == "box":
        return 8 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])
    if kind == "cylinder":
        return 2 * math.pi * s[0] * 2 * s[1] + 2 * math.pi * s[0] ** 2
    return 2 * math.pi * s[0] * 2 * s[1] + 4 * math.pi * s[0] ** 2


def prim_surface(kind: str, size, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """n surface points and outward normals of a prim in its local frame: (n, 3), (n, 3)."""
    s = np.asarray(size, float)
    if kind == "box":
        faces = np.array([s[1] * s[2]] * 2 + [s[0] * s[2]] * 2 + [s[0] * s[1]] * 2)
        f = rng.choice(6, n, p=faces / faces.sum())
        pts = rng.uniform(-1, 1, (n, 3)) * s[:3]
        ax, sign = f // 2, np.where(f % 2 == 0, 1.0, -1.0)
        pts[np.arange(n), ax] = sign * s[ax]
        nrm = np.zeros((n, 3))
        nrm[np.arange(n), ax] = sign
        return pts, nrm
    r, hl = s[0], s[1]
    side = 2 * math.pi * r * 2 * hl
    cap = 2 * math.pi * r**2 if kind == "cylinder" else 4 * math.pi * r**2
    on_side = rng.uniform(size=n) < side / (side + cap)
    phi = rng.uniform(0, 2 * math.pi, n)
    pts = np.stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-hl, hl, n)], 1)
    nrm = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], 1)
    m = ~on_side
    k = int(m.sum())
    sign = np.where(rng.uniform(size=k) < 0.5, 1.0, -1.0)
    if kind == "cylinder":
        rr = r * np.sqrt(rng.uniform(size=k))
        pts[m] = np.stack([rr * np.cos(phi[m]), rr * np.sin(phi[m]), sign * hl], 1)
        nrm[m] = np.stack([np.zeros(k), np.zeros(k), sign], 1)
    else:
        v = rng.normal(size=(k, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:, 2] = np.abs(v[:, 2]) * sign
        pts[m] = r * v + np.stack([np.zeros(k), np.zeros(k), sign * hl], 1)
        nrm[m] = v
    return pts, nrm


def object_surface(prims, n: int, rng, T_base_obj=None):
    """Area-weighted samples over all prims: points (n, 3), normals (n, 3), part names (n,)."""
    areas = np.array([_area(p.kind, p.size) for p in prims])
    counts = rng.multinomial(n, areas / areas.sum())
    P, N, L = [], [], []
    for p, c in zip(prims, counts):
        if c == 0:
            continue
        pts, nrm = prim_surface(p.kind, p.size, int(c), rng)
        R = _quat_to_mat(p.quat)
        P.append(pts @ R.T + np.asarray(p.pos))
        N.append(nrm @ R.T)
        L += [p.part] * int(c)
    P, N = np.concatenate(P), np.concatenate(N)
    if T_base_obj is not None:
        T = np.asarray(T_base_obj, float)
        P = P @ T[:3, :3].T + T[:3, 3]
        N = N @ T[:3, :3].T
    return P, N, np.array(L)


def inside_any(points: np.ndarray, prims, T_base_obj) -> np.ndarray:
    """(K,) bool: point strictly inside some prim (to drop surface samples hidden inside others)."""
    T = np.asarray(T_base_obj, float)
    q = (points - T[:3, 3]) @ T[:3, :3]
    inside = np.zeros(len(points), bool)
    for p in prims:
        R = _quat_to_mat(p.quat)
        l = (q - np.asarray(p.pos)) @ R
        s = np.asarray(p.size, float)
        e = 1e-4
        if p.kind == "box":
            inside |= np.all(np.abs(l) < s[:3] - e, axis=1)
        elif p.kind == "cylinder":
            inside |= (np.hypot(l[:, 0], l[:, 1]) < s[0] - e) & (np.abs(l[:, 2]) < s[1] - e)
        else:
            zc = np.clip(l[:, 2], -s[1], s[1])
            inside |= np.linalg.norm(l - np.stack([0 * zc, 0 * zc, zc], 1), axis=1) < s[0] - e
    return inside


# A coarse outline of the Franka Hand in the TCP frame (z approach, y closing): fingertips, finger
# roots and palm corners, for a cheap table-clearance pre-check of candidates.
_HAND_POINTS = np.array([[sx * 0.01, sy * 0.045, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.008, -0.045)]
                        + [[sx * 0.03, sy * 0.105, -0.066] for sx in (-1, 1) for sy in (-1, 1)]
                        + [[sx * 0.03, sy * 0.105, -0.12] for sx in (-1, 1) for sy in (-1, 1)])


def hand_clear_of_table(T_base_tcp: np.ndarray, table_z: float = 0.0, margin: float = 0.003) -> bool:
    """True when the coarse hand outline at T_base_tcp stays above the table plane."""
    z = _HAND_POINTS @ T_base_tcp[2, :3] + T_base_tcp[2, 3]
    return bool(z.min() > table_z + margin)


def antipodal_candidates(prims, T_base_obj, n: int, rng, n_surface: int = 3000, max_width: float = 0.075,
                         min_width: float = 0.002, cone_deg: float = 15.0, depth=(-0.004, 0.012),
                         table_z: float | None = 0.0, max_tries: int = 60, top_bias: float = 0.6,
                         max_approach_up: float = 0.2):
    """n candidates: T_base_tcp (n, 4, 4), widths (n,), contact parts (n, 2) of (p1, p2).

    table_z: the table plane (contacts and the hand outline stay above it); None = free space (no
    table: approaches over the whole sphere, the protocol of the paper's grasp-pose evaluator).
    top_bias: share of approaches drawn around straight down. max_approach_up: upper bound on the
    approach axis' z component (0.2: not from below the object's equator); ignored without a table.
    """
    if table_z is None:
        table_z, max_approach_up = -np.inf, np.inf
    P, N, L = object_surface(prims, n_surface, rng, T_base_obj)
    keep = ~inside_any(P, prims, T_base_obj)
    P, N, L = P[keep], N[keep], L[keep]
    cos_c = math.cos(math.radians(cone_deg))
    Ts, ws, parts = [], [], []
    for _ in range(max_tries):
        i = rng.integers(0, len(P), 4 * n)
        j = rng.integers(0, len(P), 4 * n)
        # direct random pairs rarely align: pair each i with the point best aligned along -n_i
        D = P[None, :, :] - P[i][:, None, :]                       # (4n, K, 3)
        dist = np.linalg.norm(D, axis=2)
        u = D / np.maximum(dist[..., None], 1e-9)
        a1 = -(u * N[i][:, None, :]).sum(2)                       # cos to -n1
        a2 = (u * N[None, :, :]).sum(2)                            # cos between u and n2
        ok = (dist > min_width) & (dist < max_width) & (a1 > cos_c) & (a2 > cos_c)
        ok &= P[None, :, 2] > table_z + 0.002
        ok[:, :] &= P[i][:, None, 2] > table_z + 0.002
        rows = np.flatnonzero(ok.any(1))
        for r in rows:
            cand = np.flatnonzero(ok[r])
            jj = int(rng.choice(cand))
            p1, p2 = P[i[r]], P[jj]
            y = (p2 - p1) / np.linalg.norm(p2 - p1)
            # approach: random unit vector orthogonal to y, not pointing up (from below the table)
            down = np.array([0.0, 0.0, -1.0]) - (-y[2]) * y        # most downward direction with z . y = 0
            good = False
            for _k in range(10):
                if rng.uniform() < top_bias and np.linalg.norm(down) > 0.3:
                    v = down / np.linalg.norm(down) + rng.normal(scale=0.35, size=3)
                else:
                    v = rng.normal(size=3)
                v -= v.dot(y) * y
                z = v / np.linalg.norm(v)
                x = np.cross(y, z)
                c = 0.5 * (p1 + p2) + rng.uniform(*depth) * z
                T = np.eye(4)
                T[:3, :3] = np.stack([x, y, z], 1)
                T[:3, 3] = c
                if z[2] < max_approach_up and (np.isinf(table_z) or hand_clear_of_table(T, table_z)):
                    good = True
                    break
            if not good:
                continue
            Ts.append(T)
            ws.append(min(0.08, float(np.linalg.norm(p2 - p1)) + 0.02))
            parts.append((L[i[r]], L[jj]))
            if len(Ts) >= n:
                return np.array(Ts), np.array(ws), np.array(parts)
        del j
    return np.array(Ts).reshape(-1, 4, 4), np.array(ws), np.array(parts).reshape(-1, 2)
