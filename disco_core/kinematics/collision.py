"""Collision checks of the Panda arm and hand against the table plane and the scene point cloud.

Uses coal through Pinocchio's GeometryModel: the URDF's collision meshes (links 0-7, hand) and
finger boxes (meshes replaced by their convex hulls, solid for GJK) are placed by `pin.updateGeometryPlacements`; the table is a coal Halfspace
(z <= table_height is solid); the scene cloud becomes a coal OcTree of `resolution` cells.

    cc = CollisionChecker(kin)
    cc.set_scene(cloud_xyz, table_height=0.0)
    hits = cc.check(q_arm, finger_width=0.08)          # [] when free, else names of colliding links
    hits = cc.check_hand(T_base_tcp, finger_width)     # the hand alone at a TCP pose, no IK needed
    planes = workspace_planes(cc, table_height=0.0, box_lo=(-0.3, -0.85, -0.05), box_hi=(1.0, 0.85, 1.2))
    d, link, plane = cc.plane_clearance(q_arm, 0.08, planes)   # signed m: < 0 = into the table / out of the box
    R = cc.joint_reach()                               # (7,) m: how far any geometry is from each joint

The last two serve the controller's whole-arm check (sim_bridge.controller.check_arm_clearance):
the same geometry the planner checks, swept along a trajectory by conservative advancement.

Broad phase: a geometry whose bounding sphere lies above the table plane (plus margin), or farther
from the cloud's bounding box than the margin, cannot touch it, so its narrow-phase coal call is
skipped; most arm links, most of the time. The answer is the same as without the broad phase.
"""
from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from disco_core.kinematics.panda import PandaKinematics


def grasp_region_mask(points: np.ndarray, T_base_tcp: np.ndarray, width: float,
                      depth: float = 0.055, pad: float = 0.01) -> np.ndarray:
    """Points inside the volume the fingers close on, which a grasp is meant to touch.

    Args:
        points: (N, 3) base frame.
        T_base_tcp: (4, 4) grasp pose (z approach, y closing axis).
        width: finger opening (m).
        depth: how far the region reaches back from the TCP towards the palm (m, fingers ~5.4 cm).
    Returns:
        (N,) bool mask.
    """
    p = (np.asarray(points, float) - T_base_tcp[:3, 3]) @ T_base_tcp[:3, :3]   # TCP frame
    return (
        (np.abs(p[:, 0]) <= 0.012 + pad)
        & (np.abs(p[:, 1]) <= width / 2.0 + pad)
        & (p[:, 2] >= -depth) & (p[:, 2] <= 0.02 + pad)
    )


class Planes(NamedTuple):
    """Solid halfspaces {x : normal . x <= offset} that given geometries may not enter."""
    names: list             # P strings, e.g. "the table", "the workspace box (x <= 1 m)"
    normals: np.ndarray     # (P, 3) unit, base frame
    offsets: np.ndarray     # (P,) m
    applies: np.ndarray     # (G, P) bool: geometry g is checked against plane p
    halfspaces: list        # P coal.Halfspace


def workspace_planes(cc: "CollisionChecker", table_height: float | None, box_lo, box_hi,
                     box_name: str = "the workspace box") -> Planes:
    """The table top (for the geometries the table check covers: link0 and link1 stand on it) and
    the six faces of a box (for every geometry): the outside of the box is x <= lo_x, x >= hi_x,
    ... . box_lo, box_hi: (3,) m in the base frame; box_name names it in the messages."""
    G = len(cc.names)
    names, normals, offsets, applies = [], [], [], []
    if table_height is not None:
        names.append("the table")
        normals.append(np.array([0.0, 0.0, 1.0]))
        offsets.append(float(table_height))
        applies.append(np.isin(np.arange(G), cc.table_check))
    for ax, axis in enumerate("xyz"):
        for sign, bound, op in ((1.0, box_lo, ">="), (-1.0, box_hi, "<=")):
            names.append(f"{box_name} ({axis} {op} {float(bound[ax]):g} m)")
            normals.append(sign * np.eye(3)[ax])
            offsets.append(sign * float(bound[ax]))
            applies.append(np.ones(G, bool))
    N = np.array(normals)
    return Planes(names, N, np.array(offsets), np.stack(applies, axis=1),
                  [coal.Halfspace(n, o) for n, o in zip(N, offsets)])


def link_name(geometry_name: str) -> str:
    """'panda_link6_0' -> 'panda_link6': the URDF link a collision geometry belongs to."""
    head, _, tail = geometry_name.rpartition("_")
    return head if tail.isdigit() else geometry_name


class CollisionChecker:
    """Arm + hand collision against table and cloud.

    Args:
        kin: PandaKinematics built with geometry.
        margin: security margin (m) added to every check.
        table_skip: link prefixes never checked against the table (link0 stands on it).
    """

    HAND_LINKS = ("panda_hand", "panda_leftfinger", "panda_rightfinger")

    def __init__(self, kin: PandaKinematics, margin: float = 0.005, resolution: float = 0.01,
                 table_skip: tuple = ("panda_link0", "panda_link1")):
        if kin.collision_model is None:
            raise ValueError("PandaKinematics was built without geometry")
        self.kin = kin
        self.gm = kin.collision_model
        # Triangle meshes only collide on their surface: a cloud point deep inside a link would go
        # unseen. Their convex hulls (conservative, solid for GJK) are used instead.
        for g in self.gm.geometryObjects:
            if isinstance(g.geometry, coal.BVHModelBase):
                g.geometry.buildConvexHull(True, "Qt")
                g.geometry = g.geometry.convex
        self.gd = pin.GeometryData(self.gm)
        self.margin = float(margin)
        self.resolution = float(resolution)
        self.names = [g.name for g in self.gm.geometryObjects]
        self.table_check = [i for i, n in enumerate(self.names) if not n.startswith(table_skip)]
        self.hand_geoms = [i for i, n in enumerate(self.names) if n.startswith(self.HAND_LINKS)]
        self._hand_set = set(self.hand_geoms)
        self.arm_geoms = [i for i, n in enumerate(self.names) if not n.startswith(self.HAND_LINKS)
                          and not n.startswith("panda_link0")]
        # bounding sphere of each geometry in its own frame (centre (3,), radius) for the broad phase
        for g in self.gm.geometryObjects:
            g.geometry.computeLocalAABB()
        self._sphere_c = np.array([g.geometry.aabb_center for g in self.gm.geometryObjects], float)   # (G, 3)
        self._sphere_r = np.array([g.geometry.aabb_radius for g in self.gm.geometryObjects], float)   # (G,)
        self._hand_offsets: dict = {}        # finger width (mm) -> [(geom index, T_tcp_geom (4, 4))]
        self.table = None
        self.octree = None
        self.cloud = np.zeros((0, 3))
        self.cloud_lo = self.cloud_hi = None
        self._hand = None                    # (points, octree, lo, hi) for the hand geometries, or None
        self.set_scene(None, 0.0)

    def set_scene(self, cloud: np.ndarray | None, table_height: float = 0.0) -> None:
        """cloud: (N, 3) base-frame points or None; table_height: z of the table top."""
        self.table_height = float(table_height)
        self.table = coal.Halfspace(np.array([0.0, 0.0, 1.0]), self.table_height)
        self.set_cloud(cloud)

    def _octree(self, cloud) -> tuple:
        """(points (M, 3) finite, coal OcTree or None, bounding box lo (3,), hi (3,)) of a cloud."""
        pts = np.zeros((0, 3)) if cloud is None else np.asarray(cloud, dtype=float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if not len(pts):
            return pts, None, None, None
        pad = self.resolution               # the octree's cells reach half a cell beyond the points
        return pts, coal.makeOctree(pts, self.resolution), pts.min(axis=0) - pad, pts.max(axis=0) + pad

    def set_cloud(self, cloud: np.ndarray | None) -> None:
        """The scene cloud (N, 3) every geometry is checked against (the hand too, unless
        `set_hand_cloud` gave it a cloud of its own)."""
        self.cloud, self.octree, self.cloud_lo, self.cloud_hi = self._octree(cloud)
        self._hand = None

    def set_hand_cloud(self, cloud: np.ndarray | None) -> None:
        """A separate cloud (K, 3) for the hand and finger geometries: the planner gives the hand
        the scene near one grasp minus the points its fingers are meant to close on, and keeps the
        whole scene (one octree per scene) for the arm. None: the hand uses the scene cloud."""
        self._hand = None if cloud is None else self._octree(cloud)

    def _collide(self, i: int, other, req, M: pin.SE3) -> bool:
        res = coal.CollisionResult()
        return bool(coal.collide(self.gm.geometryObjects[i].geometry, M, other,
                                 coal.Transform3s(), req, res))

    def _candidates(self, placements: dict, table: bool, cloud_geoms) -> tuple:
        """Broad phase: (geometries that may touch the table, geometries that may touch the cloud),
        from their bounding spheres, all at once."""
        idx = list(placements)
        H = np.array([placements[i].homogeneous for i in idx])                  # (G, 4, 4)
        centres = np.einsum("gij,gj->gi", H[:, :3, :3], self._sphere_c[idx]) + H[:, :3, 3]
        r = self._sphere_r[idx] + self.margin
        near_table = set()
        if table:
            near_table = {i for i, ok in zip(idx, centres[:, 2] - r <= self.table_height) if ok}
        near_cloud = set()
        if len(cloud_geoms):
            hand = np.array([i in self._hand_set for i in idx]) if self._hand is not None else np.zeros(len(idx), bool)
            for sel, (_, tree, lo, hi) in ((~hand, self._cloud_of(False)), (hand, self._cloud_of(True))):
                if tree is None or not sel.any():
                    continue
                gap = np.maximum(0.0, np.maximum(lo - centres[sel], centres[sel] - hi))
                near_cloud |= {i for i, ok in zip(np.asarray(idx)[sel], np.linalg.norm(gap, axis=1) <= r[sel]) if ok}
        return near_table, near_cloud

    def _cloud_of(self, hand: bool) -> tuple:
        """(points, octree, lo, hi) a hand (True) or arm (False) geometry is checked against."""
        if hand and self._hand is not None:
            return self._hand
        return self.cloud, self.octree, self.cloud_lo, self.cloud_hi

    def _hits(self, placements, req, table: bool, cloud_geoms, first_hit: bool) -> list:
        """placements: {geom index: SE3}; table: check self.table_check; cloud_geoms: indices vs the cloud."""
        near_table, near_cloud = self._candidates(placements, table, cloud_geoms)
        hits = []
        for i in self.table_check if table else []:
            if i in near_table and self._collide(i, self.table, req, placements[i]):
                hits.append(f"{self.names[i]}~table")
                if first_hit:
                    return hits
        for i in cloud_geoms:
            if i in near_cloud and self._collide(i, self._cloud_of(i in self._hand_set)[1], req, placements[i]):
                hits.append(f"{self.names[i]}~cloud")
                if first_hit:
                    return hits
        return hits

    def _request(self) -> "coal.CollisionRequest":
        req = coal.CollisionRequest()
        req.security_margin = self.margin
        return req

    def check(self, q_arm: np.ndarray, finger_width: float = 0.08, *, cloud: bool = True,
              table: bool = True, hand_cloud: bool = True, first_hit: bool = False) -> list:
        """Names of geometries in collision at q_arm (7,) ([] when free).

        hand_cloud=False skips hand/finger geometries against the cloud (used while the hand
        carries the object during the lift, where its own points move with it). first_hit: stop
        at the first collision (a feasibility check needs no more).
        """
        q = self.kin.full_q(q_arm, finger_width)
        pin.updateGeometryPlacements(self.kin.model, self.kin.data, self.gm, self.gd, q)
        placements = {i: self.gd.oMg[i] for i in range(len(self.names))}
        cloud_geoms = (self.arm_geoms + (self.hand_geoms if hand_cloud else [])) if cloud else []
        return self._hits(placements, self._request(), table, cloud_geoms, first_hit)

    def hand_offsets(self, finger_width: float) -> list:
        """[(geom index, T_tcp_geom (4, 4))] of the hand and finger geometries at this opening
        (fixed relative to the TCP for a given width), cached per millimetre of width."""
        key = int(round(finger_width * 1000))
        if key not in self._hand_offsets:
            q = self.kin.full_q(self.kin.home, key / 1000.0)
            pin.framesForwardKinematics(self.kin.model, self.kin.data, q)
            pin.updateGeometryPlacements(self.kin.model, self.kin.data, self.gm, self.gd, q)
            tcp = self.kin.data.oMf[self.kin.tcp_id]
            self._hand_offsets[key] = [(i, (tcp.actInv(self.gd.oMg[i])).homogeneous.copy()) for i in self.hand_geoms]
        return self._hand_offsets[key]

    def check_hand(self, T_base_tcp: np.ndarray, finger_width: float, *, table: bool = True,
                   first_hit: bool = True) -> list:
        """Collisions of the hand alone placed at the TCP pose T_base_tcp (4, 4), against the table
        and the cloud: the arm's joint configuration is not needed, so this screens grasps before IK."""
        T = np.asarray(T_base_tcp, float)
        placements = {i: pin.SE3(T @ off) for i, off in self.hand_offsets(finger_width)}
        return self._hits(placements, self._request(), table, list(placements), first_hit)

    def plane_clearance(self, q_arm: np.ndarray, finger_width: float, planes: list,
                        near: float = 0.05) -> tuple:
        """(d, geometry name, plane name): the smallest signed distance (m) from any geometry to
        the solid side of any plane at q_arm (7,); d < 0 is the depth inside it.

        Broad phase: a geometry's bounding sphere gives a lower bound on its distance; coal's exact
        (signed) distance is computed only where that bound is below `near`. So d is exact when
        below `near`, and otherwise a lower bound that is itself >= near (what a sweep needs)."""
        q = self.kin.full_q(q_arm, finger_width)
        pin.updateGeometryPlacements(self.kin.model, self.kin.data, self.gm, self.gd, q)
        centres = np.array([self.gd.oMg[i].act(c) for i, c in enumerate(self._sphere_c)])    # (G, 3)
        bound = centres @ planes.normals.T - planes.offsets - self._sphere_r[:, None]     # (G, P) sphere to plane
        bound[~planes.applies] = np.inf
        d = bound.copy()
        req = coal.DistanceRequest()
        for i, k in np.argwhere(bound < near).tolist():
            d[i, k] = coal.distance(self.gm.geometryObjects[i].geometry, self.gd.oMg[i], planes.halfspaces[k],
                                    coal.Transform3s(), req, coal.DistanceResult())
        i, k = np.unravel_index(int(np.argmin(d)), d.shape)
        return float(d[i, k]), self.names[i], planes.names[k]

    def joint_reach(self) -> np.ndarray:
        """(7,) m: for each arm joint j, a bound on the distance from its origin to any point of a
        geometry it moves, in every configuration. A point p moved by the arm then travels at
        |dp/dt| <= sum_j |qd_j| R_j (each joint turns p about an axis through its origin), and a
        geometry's distance to a fixed plane changes no faster. The bound follows the chain: the
        fixed distances between consecutive joint origins, plus a prismatic joint's (finger) travel,
        plus the geometry's bounding sphere (centre distance + radius) in its own joint's frame."""
        m = self.kin.model
        arm = [m.getJointId(n) for n in self.kin.joint_names]
        reach = np.zeros(len(arm))
        for g, obj in enumerate(self.gm.geometryObjects):
            far = np.linalg.norm(obj.placement.act(self._sphere_c[g])) + self._sphere_r[g]
            k = obj.parentJoint
            while k > 0:                       # walk up from the geometry's joint to the base
                if k in arm:
                    a = arm.index(k)
                    reach[a] = max(reach[a], far)
                far += np.linalg.norm(m.jointPlacements[k].translation)
                if not m.joints[k].shortname().startswith("JointModelR"):   # prismatic: its travel
                    far += max(abs(m.lowerPositionLimit[m.joints[k].idx_q]), abs(m.upperPositionLimit[m.joints[k].idx_q]))
                k = m.parents[k]
        return reach
