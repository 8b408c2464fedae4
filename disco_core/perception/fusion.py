"""Multi-camera fusion and segmentation: clouds in the base frame -> table plane + objects.

Pipeline (open3d): fuse the back-projected views -> crop to the workspace box (kept a little below
the table so RANSAC sees it) -> RANSAC plane (the table; fitted on a sample of
the low points, or reused from the previous capture while the cameras have not moved, see
``PlaneCache``) -> keep points above it -> voxel downsample and statistical outlier removal of
those only (the table is most of the cloud, and RANSAC does not need it cleaned; ``table_first``
False runs the older order: voxels and outliers over the whole cloud first) -> DBSCAN clusters -> fuse the
parts of one object (``fuse_parts``) -> per cluster: centroid, oriented box, colour name.

``segment_scene(..., timings={})`` fills the seconds each step took (``disco bench capture``).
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
    table_first: bool = True         # table plane on the cropped cloud, then voxels + outlier removal only above it
                                     # (False: voxelise and clean the whole cloud first, 5-10x slower)
    plane_distance: float = 0.006
    plane_iterations: int = 300
    plane_sample: int = 6000         # RANSAC on at most this many of the low points (0: all)
    table_clearance: float = 0.006   # points closer than this to the table plane belong to it
    min_object_height: float = 0.012  # clusters whose top is lower than this are depth noise on the table
    cluster_eps: float = 0.0095
    cluster_min_points: int = 8
    min_object_points: int = 40
    fragment_points: int = 200       # clusters smaller than this merge into a bigger neighbour ...
    fragment_merge_dist: float = 0.015  # ... whose nearest point is closer than this (depth dropouts split objects)
    fuse_parts: bool = True          # fuse over-segmented parts of one object (fuse_parts) before naming
    fuse_gap: float = 0.035          # parts farther apart than this are separate objects (a mug handle's outer bar
                                     # is 2-3 cm from the body once its thin attachments drop out)
    support_gap: float = 0.015       # a cluster whose bottom is this far above the table rests on nothing:
                                     # a part of a neighbour, never an object of its own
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
    num_robot: int = 0            # points above the table dropped as the robot's own (body_filter)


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
    lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
    m = (points[:, 0] >= lo[0]) & (points[:, 0] <= hi[0])   # per column: 3x less temporary memory
    for k in (1, 2):
        m &= (points[:, k] >= lo[k]) & (points[:, k] <= hi[k])
    return points[m], colors[m]


class PlaneCache:
    """The table plane of the last capture, reused while the cameras have not moved.

    RANSAC is the one step whose cost does not shrink with the objects; the table does not move
    relative to fixed cameras, so ``pipeline.capture`` keys the plane on every camera's pose
    (T_base_optical (4, 4) each). A pose that moved by more than ``max_shift`` metres or
    ``max_turn`` radians, or a different set of cameras, invalidates it; so does a reused plane
    that no longer explains the low points (``min_inlier_share`` of them within
    ``plane_distance``), e.g. when the table itself was moved.
    """

    def __init__(self, max_shift: float = 0.002, max_turn: float = 0.002, min_inlier_share: float = 0.5):
        self.max_shift, self.max_turn, self.min_inlier_share = max_shift, max_turn, min_inlier_share
        self.poses: np.ndarray | None = None   # (C, 4, 4)
        self.plane: tuple[np.ndarray, float] | None = None
        self.inlier_share = 0.0
        self.outlier_distance: float | None = None   # the whole cloud's outlier bound (density_bound)
        self.hits = self.misses = 0

    def valid_for(self, poses) -> bool:
        """True when ``poses`` (C, 4, 4) match the poses the plane was fitted with."""
        poses = np.asarray(poses, float)
        if self.plane is None or self.poses is None or poses.shape != self.poses.shape:
            return False
        shift = np.linalg.norm(poses[:, :3, 3] - self.poses[:, :3, 3], axis=1)
        # rotation angle of R_old^T R_new from its trace
        tr = np.einsum("cji,cji->c", self.poses[:, :3, :3], poses[:, :3, :3])
        turn = np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
        return bool(np.all(shift <= self.max_shift) and np.all(turn <= self.max_turn))

    def store(self, poses, n: np.ndarray, d: float, inlier_share: float) -> None:
        self.poses = np.array(poses, float)
        self.plane = (np.asarray(n, float).copy(), float(d))
        self.inlier_share = float(inlier_share)
        self.outlier_distance = None     # belongs to the old placement: recomputed on the next use

    def invalidate(self) -> None:
        self.poses, self.plane, self.outlier_distance = None, None, None


def _fit_table(pts: np.ndarray, P: SceneParams, cache: PlaneCache | None, poses) -> tuple[np.ndarray, float]:
    """Table plane (unit normal n (3,) with n_z > 0, offset d: n . p + d = 0) from the low points
    of the cropped cloud pts (N, 3) (voxelised first when ``table_first`` is off): reused from
    ``cache`` when valid for ``poses`` (C, 4, 4), else RANSAC.

    Raises PerceptionError(EMPTY_CLOUD) when no table-like plane is found."""
    import open3d as o3d

    # RANSAC on the low points only: the table is the dominant plane near z = 0 (paper cell).
    low = pts[pts[:, 2] < np.percentile(pts[:, 2], 60)]
    rng = np.random.default_rng(P.seed)
    if P.plane_sample and len(low) > P.plane_sample:
        low = low[rng.choice(len(low), P.plane_sample, replace=False)]
    if cache is not None and poses is not None and cache.valid_for(poses):
        n, d = cache.plane
        share = float(np.mean(np.abs(low @ n + d) < P.plane_distance))
        if share >= cache.min_inlier_share * cache.inlier_share:
            cache.hits += 1
            return n, d
        cache.invalidate()
    if cache is not None:
        cache.misses += 1
    o3d.utility.random.seed(P.seed)
    plane_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(low))
    model, inl = plane_pc.segment_plane(P.plane_distance, 3, P.plane_iterations)
    n = np.asarray(model[:3], float)
    d = float(model[3])
    if n[2] < 0:
        n, d = -n, -d
    nn = np.linalg.norm(n)
    n, d = n / nn, d / nn
    if n[2] < 0.9 or len(inl) < 100:
        raise PerceptionError("EMPTY_CLOUD", f"no table plane found (normal {n.round(3).tolist()}, {len(inl)} inliers)")
    if cache is not None and poses is not None:
        cache.store(poses, n, d, len(inl) / max(len(low), 1))
    return n, d


def segment_scene(points: np.ndarray, colors: np.ndarray, params: SceneParams | None = None,
                  timings: dict | None = None, plane_cache: PlaneCache | None = None,
                  camera_poses=None, body_filter=None) -> SceneResult:
    """Fused cloud (N, 3) + colours (N, 3) in the base frame -> SceneResult.

    body_filter: None or a callable (M, 3) points -> (M,) bool, False for the robot's own points
    (``self_filter.RobotSelfFilter.keep_mask`` at the current joint state); applied to the points
    above the table, before clustering, so the arm and hand are never objects nor obstacles.

    timings: filled with seconds per step (crop, voxel, plane, outliers, cluster, fuse_parts,
    describe). plane_cache + camera_poses (C, 4, 4): reuse the table plane while the cameras
    have not moved.

    Raises PerceptionError(NAN_IN_INPUT | EMPTY_CLOUD | NO_OBJECTS).
    """
    import time

    import open3d as o3d

    P = params or SceneParams()
    T = timings if timings is not None else {}
    t0 = time.perf_counter()

    def lap(step):
        nonlocal t0
        t = time.perf_counter()
        T[step] = T.get(step, 0.0) + t - t0
        t0 = t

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
    lap("crop")
    if P.table_first:
        # The table is most of the cloud and only its plane is needed: fit (or reuse) it on the
        # cropped points, then voxelise and clean only what stands above it. At 2-4 mm pixel
        # spacing a 4 mm voxel averages 1-3 points, so heights judged before or after the voxel
        # grid agree to the depth noise.
        n, d = _fit_table(points, P, plane_cache, camera_poses)
        keep = points @ n + d > P.table_clearance
        lap("plane")
        # open3d anchors the voxel grid at the cloud's minimum corner: one point there keeps the
        # grid the whole cloud's (as when all of it was voxelised); it lies below the table and
        # is dropped with the table points below
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.vstack([points.min(axis=0), points[keep]])))
        pc.colors = o3d.utility.Vector3dVector(np.vstack([np.zeros(3), np.clip(colors[keep], 0, 1)]))
        pc = pc.voxel_down_sample(P.voxel_size)
        lap("voxel")
        if P.outlier_neighbors > 0:
            bound = plane_cache.outlier_distance if plane_cache is not None and plane_cache.plane is not None else None
            if bound is None:
                bound = density_bound(points, P)
                if plane_cache is not None and plane_cache.plane is not None:
                    plane_cache.outlier_distance = bound
            pc = _remove_sparse(pc, P.outlier_neighbors, bound)
        lap("outliers")
    else:
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        pc.colors = o3d.utility.Vector3dVector(np.clip(colors, 0, 1))
        pc = pc.voxel_down_sample(P.voxel_size)
        lap("voxel")
        pc = _remove_outliers(pc, P)
        lap("outliers")
        n, d = _fit_table(np.asarray(pc.points), P, plane_cache, camera_poses)
    pts = np.asarray(pc.points)
    cols = np.asarray(pc.colors)
    height = pts @ n + d
    table_height = float(-d / n[2])
    above = height > P.table_clearance
    obj_pts, obj_cols, obj_h = pts[above], cols[above], height[above]
    num_robot = 0
    if body_filter is not None:
        off_robot = np.asarray(body_filter(obj_pts), bool)
        num_robot = int(len(obj_pts) - off_robot.sum())
        obj_pts, obj_cols, obj_h = obj_pts[off_robot], obj_cols[off_robot], obj_h[off_robot]
        lap("self_filter")
    if not P.table_first:
        lap("plane")
    res = SceneResult(obj_pts, obj_cols, table_height, n, [], n_fused, num_robot)
    if len(obj_pts) < P.min_object_points:
        return res
    opc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(obj_pts))
    labels = np.asarray(opc.cluster_dbscan(P.cluster_eps, P.cluster_min_points, print_progress=False))
    labels = merge_fragments(obj_pts, labels, P.fragment_points, P.fragment_merge_dist)
    lap("cluster")
    parts_of = set()
    if P.fuse_parts:
        labels, parts_of = fuse_parts(obj_pts, obj_cols, obj_h, labels, P, table_height)
        lap("fuse_parts")
    groups = _groups(labels)
    ids = sorted(groups, key=lambda l: -len(groups[l]))
    # The scene cloud (what the executor avoids) keeps only clusters that rise min_object_height
    # above the table. The rest, unclustered points and low clusters, is depth noise on the table
    # 6-13 mm up: kept, it put thousands of phantom obstacles at fingertip height around every
    # low object (a lying hammer's head could not be grasped without 'touching' them).
    tall = {l for l in ids if np.percentile(obj_h[groups[l]], 98) >= P.min_object_height}
    solid = np.zeros(len(obj_pts), dtype=bool)
    for l in tall:
        solid[groups[l]] = True
    res.points, res.colors = obj_pts[solid], obj_cols[solid]
    # fragments that belong to no neighbour stay in the scene cloud (obstacles), never objects
    for k, l in enumerate(i for i in ids if len(groups[i]) >= P.min_object_points and i not in parts_of):
        if l in tall:
            idx = np.sort(groups[l])
            res.objects.append(describe_object(k, obj_pts[idx], obj_cols[idx]))
    # stable ids: left-to-right along base y then x, so ids do not depend on DBSCAN order
    res.objects.sort(key=lambda o: (round(-o.centroid[1], 3), o.centroid[0]))
    for k, o in enumerate(res.objects):
        o.id = k
    lap("describe")
    return res


def density_bound(points: np.ndarray, P: SceneParams, sample: int = 4000) -> float:
    """The statistical outlier bound of the whole voxelised cloud: mean + ``outlier_std`` sigmas of
    the mean distance to ``outlier_neighbors`` neighbours, estimated on a sample of the voxels.

    The table is most of the cloud, so this is the table's sampling density, set by the cameras
    and the voxel grid: judged against it, a stray pixel beside an object is an outlier, as it
    was when the whole cloud was cleaned. Judged against the objects' points alone (sparser,
    grazing views) the bound is ~40 % looser and the strays a can's rim leaves read as a handle.
    The capture node computes it once per camera placement (``PlaneCache``)."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).voxel_down_sample(P.voxel_size)
    v = np.asarray(pc.points)
    k = P.outlier_neighbors
    q = v if len(v) <= sample else v[np.random.default_rng(P.seed).choice(len(v), sample, replace=False)]
    d, _ = cKDTree(v).query(q, k=k + 1)
    m = d[:, 1:].mean(axis=1)
    return float(m.mean() + P.outlier_std * m.std())


def _remove_sparse(pc, k: int, bound: float):
    """Points of an open3d cloud whose mean distance to their k neighbours is within ``bound``."""
    from scipy.spatial import cKDTree

    v = np.asarray(pc.points)
    if len(v) <= k * 2:
        return pc
    d, _ = cKDTree(v).query(v, k=k + 1)
    keep = np.flatnonzero(d[:, 1:].mean(axis=1) <= bound)
    return pc.select_by_index(keep.tolist())


def _remove_outliers(pc, P: SceneParams):
    """Statistical outlier removal (mean distance to ``outlier_neighbors`` neighbours beyond
    ``outlier_std`` sigmas) of an open3d cloud."""
    if P.outlier_neighbors > 0 and len(pc.points) > P.outlier_neighbors * 2:
        pc, _ = pc.remove_statistical_outlier(P.outlier_neighbors, P.outlier_std)
    return pc


def _groups(labels: np.ndarray) -> dict:
    """Cluster id -> point indices (ids >= 0), by one sort instead of one scan per cluster."""
    order = np.argsort(labels, kind="stable")
    ids, start = np.unique(labels[order], return_index=True)
    parts = np.split(order, start[1:])
    return {int(l): p for l, p in zip(ids, parts) if l >= 0}


def merge_fragments(points: np.ndarray, labels: np.ndarray, max_points: int, dist: float) -> np.ndarray:
    """Relabel small clusters that touch (within ``dist``) a cluster at least twice their size.

    Depth dropouts on thin parts (a mug handle, a fork's neck) split one object into pieces; a
    piece that small next to a bigger cluster is part of it. Only clusters whose bounding boxes
    come within ``dist`` are searched (the nearest point is the same, found sooner).
    """
    from scipy.spatial import cKDTree

    labels = labels.copy()
    groups = _groups(labels)
    size = {l: len(i) for l, i in groups.items()}
    order = sorted(groups)
    row = {l: k for k, l in enumerate(order)}
    lo = np.array([points[groups[l]].min(axis=0) for l in order]).reshape(-1, 3)
    hi = np.array([points[groups[l]].max(axis=0) for l in order]).reshape(-1, 3)
    alive = np.ones(len(order), bool)
    for l in sorted(size, key=size.get):
        if size[l] >= max_points:
            break
        r = row[l]
        near = alive & np.all(lo <= hi[r] + dist, axis=1) & np.all(hi >= lo[r] - dist, axis=1)
        near[r] = False
        if not near.any():
            continue
        others = np.concatenate([groups[order[k]] for k in np.flatnonzero(near)])
        tree = cKDTree(points[others])
        d, j = tree.query(points[groups[l]], k=1)
        k = int(np.argmin(d))
        if d[k] < dist:
            target = int(labels[others[j[k]]])
            if size.get(target, 0) >= 2 * size[l]:
                labels[groups[l]] = target
                groups[target] = np.concatenate([groups[target], groups.pop(l)])
                size[target] += size.pop(l)
                t = row[target]
                lo[t], hi[t] = np.minimum(lo[t], lo[r]), np.maximum(hi[t], hi[r])
                alive[r] = False
    return labels


# Largest footprint (m, 1st-99th percentile along the main axis) one object of each family spans,
# from the sizes real objects have (docs/sim_bridge.md, Objects) plus a margin for depth noise:
# a fused cluster longer than its family allows is two objects, not one.
MAX_LENGTH = {"mug": 0.14, "bottle": 0.10, "can": 0.10, "box": 0.13, "fork": 0.24, "hammer": 0.36}
# ... and the smallest (footprint length, height above the table) one spans, with margins for a
# partial view: a 3 cm "fork" or a 2 cm high "can" is a piece of something, not an object.
MIN_SIZE = {"mug": (0.06, 0.065), "bottle": (0.04, 0.15), "can": (0.05, 0.08), "box": (0.035, 0.03),
            "fork": (0.12, 0.0), "hammer": (0.20, 0.0)}
ACHROMATIC = ("white", "black", "gray")


def colours_compatible(a: np.ndarray, b: np.ndarray) -> bool:
    """Two clusters' colours (N, 3) / (M, 3) 0..1 could be one object's: the same palette name,
    or, for chromatic ones, hues within 25 degrees (shading changes value, not hue)."""
    from .color import rgb_to_hsv

    na, nb = color_name(a)[0], color_name(b)[0]
    if na == nb:
        return True
    if na in ACHROMATIC or nb in ACHROMATIC:
        return False

    def hue(c):
        h = rgb_to_hsv(c)
        h = h[h[:, 1] >= 0.35, 0]
        if len(h) == 0:
            return None
        ang = np.deg2rad(h)
        return np.rad2deg(np.arctan2(np.sin(ang).mean(), np.cos(ang).mean())) % 360

    ha, hb = hue(a), hue(b)
    return ha is not None and hb is not None and min(abs(ha - hb), 360 - abs(ha - hb)) < 25


def fuse_parts(points: np.ndarray, colors: np.ndarray, heights: np.ndarray, labels: np.ndarray,
               P: SceneParams, table_z: float = 0.0) -> tuple[np.ndarray, set]:
    """One object, one segment: fuse clusters that are parts of one object, before naming.

    points (N, 3), colors (N, 3), heights (N,) above the table plane, labels (N,) cluster ids
    (-1 noise). A smaller cluster A is fused into a neighbour B when

    1. adjacency: A's nearest point is within ``fuse_gap`` of B's;
    2. shape: the merged cloud is one object of one family: the category scorer
       (``reasoning.categories.family_scores``) gives it a family with score >= 0.5 and its
       footprint fits that family (``MAX_LENGTH``); and
    3. either A rests on nothing (its bottom is ``support_gap`` above the table: a handle whose
       attachments dropped out floats beside its body) and is small or shares B's colour, or
       both rest on the table, share a colour, and either A alone is too small for the family it
       would be named (``MIN_SIZE``: a handle's low end read as a 3 cm "fork") or the merged cloud
       is the larger part's family, scored as high as the parts are (a fork split at its neck).

    Returns (labels, parts_of): ``parts_of`` holds the ids of clusters that rest on nothing,
    found no object to belong to and are small (< ``fragment_points``) or too small for the
    family they would be named (``MIN_SIZE``); the caller never names them as objects (their points stay
    in the scene cloud as obstacles).
    """
    from scipy.spatial import cKDTree

    from disco_core.reasoning.categories import family_scores
    from disco_core.reasoning.geometry import shape_features

    labels = labels.copy()
    members = _groups(labels)
    feats: dict = {}

    def family(idx):
        """(family, score, footprint length, plausible as an object of that family on its own)"""
        if len(idx) < 20:
            return "", 0.0, float("inf"), False
        f = shape_features(points[idx], table_z)
        sc = family_scores(f)
        best = max(sc, key=sc.get)
        lo_len, lo_h = MIN_SIZE.get(best, (0.0, 0.0))
        return best, sc[best], f.length, f.length >= lo_len and f.height >= lo_h

    def fam_of(l):
        if l not in feats:
            feats[l] = family(members[l])
        return feats[l]

    def bottom(idx):
        return float(np.percentile(heights[idx], 2))

    def box(idx):
        p = points[idx]
        return p.min(axis=0), p.max(axis=0)

    boxes = {l: box(i) for l, i in members.items()}
    changed = True
    while changed:
        changed = False
        for a in sorted(members, key=lambda l: len(members[l])):
            ia = members[a]
            if len(ia) < P.min_object_points:   # depth noise, never an object: merge_fragments' business
                continue
            lo, hi = boxes[a][0] - P.fuse_gap, boxes[a][1] + P.fuse_gap
            cands = [b for b in members if b != a and len(members[b]) >= len(ia)
                     and np.all(boxes[b][0] <= hi) and np.all(boxes[b][1] >= lo)]
            if not cands:
                continue
            gaps = {b: float(cKDTree(points[members[b]]).query(points[ia], k=1)[0].min()) for b in cands}
            floating = bottom(ia) > P.support_gap
            for b in sorted(cands, key=gaps.get):
                if gaps[b] >= P.fuse_gap:
                    break
                merged = np.concatenate([members[b], ia])
                fam, score, length, _ = family(merged)
                if score < 0.5 or length > MAX_LENGTH.get(fam, 0.0):
                    continue
                same_colour = colours_compatible(colors[ia], colors[members[b]])
                if floating:
                    ok = same_colour or len(ia) < P.fragment_points
                else:
                    # a piece too small for the family it alone would be named (a mug's handle
                    # read as a 3 cm fork), or a split that leaves the bigger part's family
                    ok = same_colour and bottom(members[b]) <= P.support_gap and (
                        not fam_of(a)[3] or (fam == fam_of(b)[0] and score >= min(fam_of(a)[1], fam_of(b)[1])))
                if ok:
                    labels[ia] = b
                    members[b] = merged
                    boxes[b] = (np.minimum(boxes[a][0], boxes[b][0]), np.maximum(boxes[a][1], boxes[b][1]))
                    feats.pop(b, None)
                    del members[a], boxes[a]
                    feats.pop(a, None)
                    changed = True
                    break
            if changed:
                break
    # a big floating cluster may be an object seen from above only (its sides occluded): it stays
    # an object unless it is too small for the family it would be named
    parts_of = {l for l, i in members.items() if len(i) >= P.min_object_points and bottom(i) > P.support_gap
                and (len(i) < P.fragment_points or not fam_of(l)[3])}
    return labels, parts_of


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
