"""Object-centric normalised frame and the 9-D grasp vector.

Normalised frame N of an object's partial cloud P (base frame, (K, 3)):
    origin  c = centroid of P
    axes    z = base z (gravity kept); x = the principal axis of P's xy spread, signed so that
            the third moment along it is positive (a mug's handle, a hammer's head side); y = z x x
    scale   s = 95th percentile of |p - c| (robust object radius)
    p_N = R^T (p - c) / s
A grasp T_base_tcp (z approach, y closing) becomes g = [t_N (3), r1 (3), r2 (3)] with
t_N = R^T (t - c) / s and r1, r2 the first two columns of R^T R_tcp (the 6D representation);
back through Gram-Schmidt. The 180-degree symmetry of the parallel gripper about its approach axis
is left to the model (both versions appear in the data).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DIM = 9
TRANSLATION = slice(0, 3)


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


def grasps_to_vec(T: np.ndarray, frame: NormFrame, canonical: bool = False) -> np.ndarray:
    """(N, 4, 4) T_base_tcp -> (N, 9) normalised grasp vectors.

    canonical: the parallel gripper is symmetric under a half turn about its approach axis
    ((x, y, z) -> (-x, -y, z)); pick the version whose closing axis y has y . SYMMETRY_REF >= 0
    (in the normalised frame), so the model sees one mode per physical grasp."""
    T = np.asarray(T, float).reshape(-1, 4, 4)
    t = frame.to_norm(T[:, :3, 3])
    Rn = np.einsum("ji,njk->nik", frame.R, T[:, :3, :3])
    if canonical:
        flip = np.where(Rn[:, :, 1] @ SYMMETRY_REF < 0, -1.0, 1.0)[:, None]
        Rn = Rn.copy()
        Rn[:, :, 0] *= flip
        Rn[:, :, 1] *= flip
    return np.concatenate([t, Rn[:, :, 0], Rn[:, :, 1]], 1)


def sixd_to_matrix(r6: np.ndarray) -> np.ndarray:
    """(N, 6) -> (N, 3, 3) rotation by Gram-Schmidt (columns x, y, z = x cross y)."""
    a, b = r6[:, :3], r6[:, 3:6]
    x = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-9)
    b = b - (x * b).sum(1, keepdims=True) * x
    y = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-9)
    z = np.cross(x, y)
    return np.stack([x, y, z], 2)


def vec_to_grasps(g: np.ndarray, frame: NormFrame) -> np.ndarray:
    """(N, 9) normalised vectors -> (N, 4, 4) T_base_tcp."""
    g = np.asarray(g, float).reshape(-1, DIM)
    Rn = sixd_to_matrix(g[:, 3:9])
    T = np.tile(np.eye(4), (len(g), 1, 1))
    T[:, :3, :3] = np.einsum("ij,njk->nik", frame.R, Rn)
    T[:, :3, 3] = frame.from_norm(g[:, :3])
    return T
