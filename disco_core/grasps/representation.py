"""Object-centric normalised frame and the 9-D grasp vector.

Normalised frame N of an object's partial cloud P (base frame, (K, 3)):
    origin  c = centroid of P
    axes    z = base z (gravity kept); x = the principal axis of P's xy spread, signed so that
            the third moment along it is positive (a mug's handle, a hammer's head side); y = z x x
    scale   s = 95th percentile of |p - c| (robust object radius)
    p_N = R^T (p - c) / s
A grasp T_base_tcp (z approach, y closing) becomes g = [t_N (3), r1 (3), r2 (3)] with
t_N = R^T (t - c) / s and r1, r2 two columns of R_N = R^T R_tcp (the 6D representation of Zhou et
al. 2019); back through Gram-Schmidt starting from r1. Which two columns (``rotation``):

    "zy" (default for new models)  r1 = approach axis z, r2 = closing axis y.  The approach
         direction is then dims 3:6 of the sample itself, linear in g (unit at the data level;
         Gram-Schmidt only normalises it), so an approach keyframe is a keyframe on those dims
         and reuses the masked constrained step of the position keyframes.
    "xy" (models trained before)    r1 = x, r2 = y (the approach z = x cross y is not linear in g).

A model's config records its representation (``config["rotation"]``; missing = "xy").
The 180-degree symmetry of the parallel gripper about its approach axis ((x, y, z) -> (-x, -y, z))
is either left to the model or collapsed (``canonical``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DIM = 9
TRANSLATION = slice(0, 3)
#: the first rotation column of the sample (dims 3:6): the approach axis z under ROTATION "zy"
APPROACH = slice(3, 6)
#: rotation column pairs (r1, r2) -> indices into the columns (x, y, z) of R_N
ROTATIONS = {"xy": (0, 1), "zy": (2, 1)}
LEGACY_ROTATION = "xy"


@dataclass
class NormFrame:
    center: np.ndarray      # (3,)
    R: np.ndarray           # (3, 3) columns: the frame's axes in the base frame
    scale: float

    def to_norm(self, p: np.ndarray) -> np.ndarray:
        """(K, 3) base -> normalised."""
        return (np.asarray(p, float) - self.center) @ self.R / self.scale

    def from_norm(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, float) * self.scale @ self.R.T + self.center

    def to_dict(self) -> dict:
        return dict(center=self.center.tolist(), R=self.R.tolist(), scale=float(self.scale))


def norm_frame(points: np.ndarray, yaw_align: bool = True) -> NormFrame:
    """The normalised frame of a partial cloud (K, 3), K >= 3."""
    P = np.asarray(points, float)
    c = P.mean(0)
    d = P - c
    R = np.eye(3)
    if yaw_align:
        xy = d[:, :2]
        cov = xy.T @ xy / max(len(xy), 1)
        w, V = np.linalg.eigh(cov)
        ax = V[:, -1]
        proj = xy @ ax
        if np.mean(proj**3) < 0:
            ax = -ax
        R = np.array([[ax[0], -ax[1], 0.0], [ax[1], ax[0], 0.0], [0.0, 0.0, 1.0]])
    s = float(np.percentile(np.linalg.norm(d, axis=1), 95)) if len(P) else 1.0
    return NormFrame(c, R, max(s, 1e-3))


#: generic reference direction that picks one of the two symmetric versions of a grasp
SYMMETRY_REF = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)


def check_rotation(rotation: str) -> str:
    if rotation not in ROTATIONS:
        raise ValueError(f"rotation must be one of {sorted(ROTATIONS)}, got {rotation!r}")
    return rotation


def grasps_to_vec(T: np.ndarray, frame: NormFrame, canonical: bool = False, rotation: str = "zy") -> np.ndarray:
    """(N, 4, 4) T_base_tcp -> (N, 9) normalised grasp vectors [t_N, r1, r2].

    canonical: the parallel gripper is symmetric under a half turn about its approach axis
    ((x, y, z) -> (-x, -y, z)); pick the version whose closing axis y has y . SYMMETRY_REF >= 0
    (in the normalised frame), so the model sees one mode per physical grasp."""
    i1, i2 = ROTATIONS[check_rotation(rotation)]
    T = np.asarray(T, float).reshape(-1, 4, 4)
    t = frame.to_norm(T[:, :3, 3])
    Rn = np.einsum("ji,njk->nik", frame.R, T[:, :3, :3])
    if canonical:
        flip = np.where(Rn[:, :, 1] @ SYMMETRY_REF < 0, -1.0, 1.0)[:, None]
        Rn = Rn.copy()
        Rn[:, :, 0] *= flip
        Rn[:, :, 1] *= flip
    return np.concatenate([t, Rn[:, :, i1], Rn[:, :, i2]], 1)


def gram_schmidt(a: np.ndarray, b: np.ndarray):
    """(N, 3), (N, 3) -> unit u = a/|a| and unit v, the part of b orthogonal to u."""
    u = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-9)
    b = b - (u * b).sum(1, keepdims=True) * u
    return u, b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-9)


def sixd_to_matrix(r6: np.ndarray, rotation: str = "zy") -> np.ndarray:
    """(N, 6) [r1, r2] -> (N, 3, 3) rotation (columns x, y, z) by Gram-Schmidt from r1.

    "xy": x = r1, y = r2 orthogonalised, z = x cross y.
    "zy": z = r1, y = r2 orthogonalised, x = y cross z (right-handed)."""
    u, v = gram_schmidt(r6[:, :3], r6[:, 3:6])
    if check_rotation(rotation) == "xy":
        return np.stack([u, v, np.cross(u, v)], 2)
    return np.stack([np.cross(v, u), v, u], 2)


def vec_to_grasps(g: np.ndarray, frame: NormFrame, rotation: str = "zy") -> np.ndarray:
    """(N, 9) normalised vectors -> (N, 4, 4) T_base_tcp."""
    g = np.asarray(g, float).reshape(-1, DIM)
    Rn = sixd_to_matrix(g[:, 3:9], rotation)
    T = np.tile(np.eye(4), (len(g), 1, 1))
    T[:, :3, :3] = np.einsum("ij,njk->nik", frame.R, Rn)
    T[:, :3, 3] = frame.from_norm(g[:, :3])
    return T


def approach_to_norm(direction: np.ndarray, frame: NormFrame) -> np.ndarray:
    """(3,) or (N, 3) approach direction in the base frame -> unit vector in the normalised frame,
    the target of an approach keyframe on dims APPROACH of a "zy" sample."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return d @ frame.R
