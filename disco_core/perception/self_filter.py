"""Robot self-filtering: the cloud's points that lie on the Panda, removed before segmentation.

With the arm over the table (after a failed grasp, say) the cameras see the hand and the links,
and segmentation would name them as objects ("a gray bottle" at the hand). Like robot_body_filter
on real cells, the robot's own collision geometry (the URDF's meshes and finger boxes, from
``disco_core.kinematics.PandaKinematics``) is placed at the current joint state and every point
inside it, padded by ``padding``, is dropped.

Each geometry becomes the convex hull of its vertices as halfspaces ``n . x <= b`` in its own
frame (what the collision checker's GJK sees too); a point is on the robot when, in the frame of
some geometry, ``max_k (n_k . x - b_k) <= padding``. Offsetting every facet by the padding grows
the hull a little more than a true Minkowski sum at sharp corners: conservative. A bounding-sphere
test first keeps the facet test to the few points near each geometry.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")


@dataclass(frozen=True)
class _Hull:
    name: str
    normals: np.ndarray      # (F, 3) unit facet normals, geometry frame
    offsets: np.ndarray      # (F,) n . x <= offset inside
    centre: np.ndarray       # (3,) bounding-sphere centre, geometry frame
    radius: float
    lo: np.ndarray           # (3,) bounding box, geometry frame
    hi: np.ndarray


def _vertices(geometry) -> np.ndarray:
    """(V, 3) vertices of a coal geometry in its own frame (a mesh's, or a box's corners)."""
    if hasattr(geometry, "halfSide"):
        h = np.asarray(geometry.halfSide, float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    if hasattr(geometry, "vertices"):
        return np.asarray(geometry.vertices(), float).reshape(-1, 3)
    raise TypeError(f"self-filter: no vertices for a {type(geometry).__name__}")


def _hull(name: str, vertices: np.ndarray) -> _Hull:
    from scipy.spatial import ConvexHull

    # scipy triangulates the hull: coplanar triangles repeat one plane, kept once
    eq = np.unique(np.round(ConvexHull(vertices).equations, 9), axis=0)
    normals, offsets = eq[:, :3], -eq[:, 3]                         # scipy: n . x + c <= 0 inside
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = (lo + hi) / 2.0
    return _Hull(name, normals, offsets, centre, float(np.max(np.linalg.norm(vertices - centre, axis=1))), lo, hi)


class RobotSelfFilter:
    """Drop points on the robot at a joint state.

        f = RobotSelfFilter(padding=0.01)
        keep = f.keep_mask(points, {"panda_joint1": 0.0, ...})     # (N,) bool, False on the robot

    Args:
        padding: m added around every geometry (joint-state latency, calibration error, depth noise).
        kinematics: a ``disco_core.kinematics.PandaKinematics`` built with geometry (one is built
            when None; ~1-5 s).
    """

    def __init__(self, padding: float = 0.01, kinematics=None):
        import pinocchio as pin

        from disco_core.kinematics import PandaKinematics

        if not (np.isfinite(padding) and padding >= 0):
            raise ValueError(f"self-filter padding: {padding!r} is not a finite number >= 0")
        self.padding = float(padding)
        self.kin = kinematics if kinematics is not None else PandaKinematics(with_geometry=True)
        self.gm = self.kin.collision_model
        if self.gm is None:
            raise ValueError("self-filter: PandaKinematics was built without geometry")
        self.gd = pin.GeometryData(self.gm)
        self.hulls = [_hull(g.name, _vertices(g.geometry)) for g in self.gm.geometryObjects]
        self.joint_names = list(self.kin.joint_names)

    def configuration(self, joints: dict) -> tuple[np.ndarray, float]:
        """{joint name: position} (as /joint_states gives) -> (q_arm (7,), finger width m).
        KeyError naming the missing arm joint; the fingers default to open (the larger hand)."""
        missing = [j for j in self.joint_names if j not in joints]
        if missing:
            raise KeyError(f"joint state lacks {missing}")
        q = np.array([float(joints[j]) for j in self.joint_names])
        fingers = [float(joints[j]) for j in FINGER_JOINTS if j in joints]
        width = 2.0 * max(fingers) if fingers else self.kin.desc.max_width
        if not (np.all(np.isfinite(q)) and np.isfinite(width)):
            raise ValueError("joint state is not finite")
        return q, width

    def placements(self, q_arm: np.ndarray, finger_width: float) -> np.ndarray:
        """(G, 4, 4) pose of every collision geometry in the base frame."""
        import pinocchio as pin

        q = self.kin.full_q(q_arm, finger_width)
        pin.updateGeometryPlacements(self.kin.model, self.kin.data, self.gm, self.gd, q)
        return np.array([self.gd.oMg[i].homogeneous for i in range(len(self.hulls))])

    def keep_mask(self, points: np.ndarray, joints: dict) -> np.ndarray:
        """(N,) bool: True for points of `points` (N, 3, base frame) not on the robot at `joints`."""
        pts = np.asarray(points, float).reshape(-1, 3)
        keep = np.ones(len(pts), bool)
        if not len(pts):
            return keep
        H = self.placements(*self.configuration(joints))
        pad = self.padding
        centres = np.einsum("gij,gj->gi", H[:, :3, :3], np.array([h.centre for h in self.hulls])) + H[:, :3, 3]
        radii = np.array([h.radius for h in self.hulls]) + pad
        # the whole robot's bounding box first: most of the table's points are nowhere near it
        lo, hi = (centres - radii[:, None]).min(axis=0), (centres + radii[:, None]).max(axis=0)
        cand = np.flatnonzero(np.all((pts >= lo) & (pts <= hi), axis=1))
        for hull, T, c, r in zip(self.hulls, H, centres, radii):
            sub = pts[cand]
            near = cand[np.einsum("ij,ij->i", sub - c, sub - c) <= r * r]
            if not len(near):
                continue
            local = (pts[near] - T[:3, 3]) @ T[:3, :3]                       # (M, 3) geometry frame
            boxed = np.all((local >= hull.lo - pad) & (local <= hull.hi + pad), axis=1)
            near, local = near[boxed], local[boxed]
            inside = np.max(local @ hull.normals.T - hull.offsets, axis=1) <= pad
            keep[near[inside]] = False
            cand = cand[keep[cand]]
        return keep
