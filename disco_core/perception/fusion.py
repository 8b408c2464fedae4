"""Multi-camera fusion and segmentation: clouds in the base frame -> table plane + objects.

Pipeline (open3d): fuse the back-projected views -> crop to the workspace box (kept a little below
the table so RANSAC sees it) -> voxel downsample -> statistical outlier removal -> RANSAC plane
(the table) -> keep points above it -> DBSCAN clusters -> per cluster: centroid, oriented box,
colour name.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .color import color_name


@dataclass
class SceneParams:
    voxel_size: float = 0.004
    box_min: tuple = (0.20, -0.45, -0.03)
    box_max: tuple = (0.85, 0.45, 0.50)
    outlier_neighbors: int = 16
    outlier_std: float = 2.5
    plane_distance: float = 0.006
    plane_iterations: int = 300
    table_clearance: float = 0.006   # points closer than this to the table plane belong to it
    min_object_height: float = 0.012  # clusters whose top is lower than this are depth noise on the table
    cluster_eps: float = 0.0095
    cluster_min_points: int = 8
    min_object_points: int = 40
    fragment_points: int = 200       # clusters smaller than this merge into a bigger neighbour ...
    fragment_merge_dist: float = 0.015  # ... whose nearest point is closer than this (depth dropouts split objects)
    seed: int = 0


@dataclass
class SegmentedObject:
    id: int
    points: np.ndarray            # (N, 3) base frame
    colors: np.ndarray            # (N, 3) 0..1
    centroid: np.ndarray          # (3,)
    box_center: np.ndarray        # (3,)
    box_rotation: np.ndarray      # (3, 3) columns = box axes in the base frame
    box_size: np.ndarray          # (3,)
    color: str = ""
    color_fraction: float = 0.0
    label: str = ""


@dataclass
class SceneResult:
    points: np.ndarray            # (M, 3) fused cloud, cropped, table and table noise removed
    colors: np.ndarray            # (M, 3)
    table_height: float
    table_normal: np.ndarray
    objects: list = field(default_factory=list)
    num_fused: int = 0


class PerceptionError(ValueError):
    """Raised with a ``code`` attribute naming the disco_msgs/ErrorCode constant."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code


def fuse(clouds: list) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate per-camera (points (N_i, 3), colors (N_i, 3) or None) in the base frame."""
    pts, cols = [], []
    for p, c in clouds:
        p = np.asarray(p, float).reshape(-1, 3)
        pts.append(p)
        cols.append(np.full((len(p), 3), 0.5) if c is None else np.asarray(c, float).reshape(-1, 3))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(pts), np.concatenate(cols)


def crop_box(points, colors, box_min, box_max):
    lo, hi = np.asarray(box_min), np.asarray(box_max)
    m = np.all((points >= lo) & (points <= hi), axis=1)
    return points[m], colors[m]


def segment_scene(points: np.ndarray, colors: np.ndarray, params: SceneParams | None = None) -> SceneResult:
    """Fused cloud (N, 3) + colours (N, 3) in the base frame -> SceneResult.

    Raises PerceptionError(NAN_IN_INPUT | EMPTY_CLOUD | NO_OBJECTS).
    """
    import open3d as o3d

    P = params or SceneParams()
    points = np.asarray(points, float).reshape(-1, 3)
    colors = np.asarray(colors, float).reshape(-1, 3)
    n_fused = len(points)
    finite = np.all(np.isfinite(points), axis=1)
    if n_fused and not finite.all():
        if finite.sum() < 0.5 * n_fused:
            raise PerceptionError("NAN_IN_INPUT", f"cloud: {int((~finite).sum())} of {n_fused} points are NaN/inf")
        points, colors = points[finite], colors[finite]
    points, colors = crop_box(points, colors, P.box_min, P.box_max)
    if len(points) < 50:
        raise PerceptionError("EMPTY_CLOUD", f"cloud: only {len(points)} points inside the workspace box "
                              f"{tuple(P.box_min)}..{tuple(P.box_max)}")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pc.colors = o3d.utility.Vector3dVector(np.clip(colors, 0, 1))
    pc = pc.voxel_down_sample(P.voxel_size)
    if P.outlier_neighbors > 0 and len(pc.points) > P.outlier_neighbors * 2:
        pc, _ = pc.remove_statistical_outlier(P.outlier_neighbors, P.outlier_std)
    o3d.utility.random.seed(P.seed)
    pts = np.asarray(pc.points)
    cols = np.asarray(pc.colors)
    # RANSAC on the low points only: the table is the dominant plane near z = 0 (paper cell).
    low = pts[:, 2] < np.percentile(pts[:, 2], 60)
    plane_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[low]))
    model, inl = plane_pc.segment_plane(P.plane_distance, 3, P.plane_iterations)
    n = np.asarray(model[:3], float)
    d = float(model[3])
    if n[2] < 0:
        n, d = -n, -d
    nn = np.linalg.norm(n)
    n, d = n / nn, d / nn
    if n[2] < 0.9 or len(inl) < 100:
        raise PerceptionError("EMPTY_CLOUD", f"no table plane found (normal {n.round(3).tolist()}, {len(inl)} inliers)")
    height = pts @ n + d
    table_height = float(-d / n[2])
    above = height > P.table_clearance
    obj_pts, obj_cols = pts[above], cols[above]
    res = SceneResult(obj_pts, obj_cols, table_height, n, [], n_fused)
    if len(obj_pts) < P.min_object_points:
        return res
    opc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(obj_pts))
    labels = np.asarray(opc.cluster_dbscan(P.cluster_eps, P.cluster_min_points, print_progress=False))
    labels = merge_fragments(obj_pts, labels, P.fragment_points, P.fragment_merge_dist)
    ids = [l for l in np.unique(labels) if l >= 0]
    ids.sort(key=lambda l: -np.sum(labels == l))
    obj_h = height[above]
    # The scene cloud (what the executor avoids) keeps only clusters that rise min_object_height
    # above the table. The rest, unclustered points and low clusters, is depth noise on the table
    # 6-13 mm up: kept, it put thousands of phantom obstacles at fingertip height around every
    # low object (a lying hammer's head could not be grasped without 'touching' them).
    solid = np.zeros(len(obj_pts), dtype=bool)
    for l in ids:
        m = labels == l
        if np.percentile(obj_h[m], 98) >= P.min_object_height:
            solid |= m
    res.points, res.colors = obj_pts[solid], obj_cols[solid]
    for k, l in enumerate(i for i in ids if np.sum(labels == i) >= P.min_object_points):
        m = labels == l
        if np.percentile(obj_h[m], 98) < P.min_object_height:
            continue
        res.objects.append(describe_object(k, obj_pts[m], obj_cols[m]))
    # stable ids: left-to-right along base y then x, so ids do not depend on DBSCAN order
    res.objects.sort(key=lambda o: (round(-o.centroid[1], 3), o.centroid[0]))
    for k, o in enumerate(res.objects):
        o.id = k
    return res


def merge_fragments(points: np.ndarray, labels: np.ndarray, max_points: int, dist: float) -> np.ndarray:
    """Relabel small clusters that touch (within ``dist``) a cluster at least twice their size.

    Depth dropouts on thin parts (a mug handle, a fork's neck) split one object into pieces; a
    piece that small next to a bigger cluster is part of it.
    """
    from scipy.spatial import cKDTree

    labels = labels.copy()
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    size = dict(zip(ids.tolist(), counts.tolist()))
    for l in sorted(size, key=size.get):
        if size[l] >= max_points:
            break
        m = labels == l
        others = (labels >= 0) & ~m
        if not others.any():
            continue
        tree = cKDTree(points[others])
        d, j = tree.query(points[m], k=1)
        k = int(np.argmin(d))
        if d[k] < dist:
            target = labels[others][j[k]]
            if size.get(int(target), 0) >= 2 * size[l]:
                labels[m] = target
                size[int(target)] += size.pop(l)
    return labels


def describe_object(oid: int, pts: np.ndarray, cols: np.ndarray) -> SegmentedObject:
    """Centroid, gravity-aligned oriented box (yaw from PCA of xy) and colour of one cluster."""
    c = pts.mean(axis=0)
    xy = pts[:, :2] - c[:2]
    if len(pts) >= 3:
        w, V = np.linalg.eigh(np.cov(xy.T))
        a = V[:, np.argmax(w)]
    else:
        a = np.array([1.0, 0.0])
    R = np.array([[a[0], -a[1], 0], [a[1], a[0], 0], [0, 0, 1.0]])
    local = (pts - c) @ R
    lo, hi = local.min(axis=0), local.max(axis=0)
    center = c + R @ ((lo + hi) / 2)
    name, frac = color_name(cols)
    return SegmentedObject(oid, pts, cols, c, center, R, hi - lo, name, frac)
