"""Collision checks of the Panda arm and hand against the table plane and the scene point cloud.

Uses coal through Pinocchio's GeometryModel: the URDF's collision meshes (links 0-7, hand) and
finger boxes (meshes replaced by their convex hulls, solid for GJK) are placed by `pin.updateGeometryPlacements`; the table is a coal Halfspace
(z <= table_height is solid); the scene cloud becomes a coal OcTree of `resolution` cells.

    cc = CollisionChecker(kin)
    cc.set_scene(cloud_xyz, table_height=0.0)
    hits = cc.check(q_arm, finger_width=0.08)          # [] when free, else names of colliding links
"""
from __future__ import annotations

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
        self.arm_geoms = [i for i, n in enumerate(self.names) if not n.startswith(self.HAND_LINKS)
                          and not n.startswith("panda_link0")]
        self.table = None
        self.octree = None
        self.cloud = np.zeros((0, 3))
        self.set_scene(None, 0.0)

    def set_scene(self, cloud: np.ndarray | None, table_height: float = 0.0) -> None:
        """cloud: (N, 3) base-frame points or None; table_height: z of the table top."""
        self.table_height = float(table_height)
        self.table = coal.Halfspace(np.array([0.0, 0.0, 1.0]), self.table_height)
        self.set_cloud(cloud)

    def set_cloud(self, cloud: np.ndarray | None) -> None:
        pts = np.zeros((0, 3)) if cloud is None else np.asarray(cloud, dtype=float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        self.cloud = pts
        self.octree = coal.makeOctree(pts, self.resolution) if len(pts) else None

    def _collide(self, i: int, other, req) -> bool:
        res = coal.CollisionResult()
        return bool(coal.collide(self.gm.geometryObjects[i].geometry, self.gd.oMg[i], other,
                                 coal.Transform3s(), req, res))

    def check(self, q_arm: np.ndarray, finger_width: float = 0.08, *, cloud: bool = True,
              table: bool = True, hand_cloud: bool = True) -> list:
        """Names of geometries in collision at q_arm (7,) ([] when free).

        hand_cloud=False skips hand/finger geometries against the cloud (used while the hand
        carries the object during the lift, where its own points move with it).
        """
        q = self.kin.full_q(q_arm, finger_width)
        pin.updateGeometryPlacements(self.kin.model, self.kin.data, self.gm, self.gd, q)
        req = coal.CollisionRequest()
        req.security_margin = self.margin
        hits = []
        if table:
            for i in self.table_check:
                if self._collide(i, self.table, req):
                    hits.append(f"{self.names[i]}~table")
        if cloud and self.octree is not None:
            idx = self.arm_geoms + (self.hand_geoms if hand_cloud else [])
            for i in idx:
                if self._collide(i, self.octree, req):
                    hits.append(f"{self.names[i]}~cloud")
        return hits
