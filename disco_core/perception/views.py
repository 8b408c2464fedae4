"""The paper's three calibrated views (front, left, top) and their mappings to the base frame.

Two mappings live here (paper, Sec. "Keyframe Generation", and its prompt: "in the front view, the
bottom left is 0, and the upper right is 1. The x-axis points to the right, the y-axis points up,
and the z-axis points outside"):

1. ``CalibratedView``: one camera plus the region of interest (``roi``) shown to the reasoner.
   A view's normalised coordinates (u, v) run from the ROI's bottom-left (0, 0) to its top-right
   (1, 1): ``col = x0 + u * w``, ``row = y0 + (1 - v) * h`` (the CameraView.msg contract). A
   normalised point plus a depth (from the aligned depth image, or given) is a base-frame point;
   marks in two or more views triangulate to one.
2. ``PaperFrame``: the prompt's 3D normalised frame, the workspace box expressed in the front view's
   axes: x_p to the right of the front image, y_p up, z_p out of the front image (toward the front
   camera), each 0..1 over the box. The left view shows (z_p, y_p) and the top view (x_p, z_p), as in
   the paper's worked example.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .camera import depth_at, pixel_ray, pixel_to_base, project

VIEW_NAMES = ("front", "left", "top")


@dataclass
class CalibratedView:
    """One camera view. K (3, 3); T_base_optical (4, 4); roi = (x0, y0, w, h) pixels."""

    name: str
    K: np.ndarray
    T_base_optical: np.ndarray
    width: int
    height: int
    roi: tuple[int, int, int, int] | None = None
    rgb: np.ndarray | None = None        # (H, W, 3) uint8
    depth: np.ndarray | None = None      # (H, W) uint16 mm
    stamp: float = 0.0

    def __post_init__(self):
        self.K = np.asarray(self.K, dtype=float).reshape(3, 3)
        self.T_base_optical = np.asarray(self.T_base_optical, dtype=float).reshape(4, 4)
        if self.roi is None:
            self.roi = (0, 0, int(self.width), int(self.height))
        x0, y0, w, h = (int(v) for v in self.roi)
        if w <= 0 or h <= 0:
            raise ValueError(f"view {self.name}: roi has no area: {self.roi}")
        self.roi = (x0, y0, w, h)

    # --- normalised <-> pixel -------------------------------------------------------------
    def norm_to_pixel(self, uv) -> np.ndarray:
        """(..., 2) normalised (u, v) -> (..., 2) pixel [col, row]."""
        uv = np.asarray(uv, dtype=float)
        x0, y0, w, h = self.roi
        return np.stack([x0 + uv[..., 0] * w, y0 + (1.0 - uv[..., 1]) * h], axis=-1)

    def pixel_to_norm(self, px) -> np.ndarray:
        px = np.asarray(px, dtype=float)
        x0, y0, w, h = self.roi
        return np.stack([(px[..., 0] - x0) / w, 1.0 - (px[..., 1] - y0) / h], axis=-1)

    # --- normalised <-> base ----------------------------------------------------------------
    def point_to_norm(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Base points (N, 3) -> (normalised (N, 2), depth along the optical axis (N,))."""
        px, z = project(points, self.K, self.T_base_optical)
        return self.pixel_to_norm(px), z

    def norm_to_point(self, uv, depth_m: float | None = None) -> np.ndarray:
        """Normalised (u, v) + depth (metres; None: read the aligned depth image) -> base (3,)."""
        col, row = self.norm_to_pixel(np.asarray(uv, dtype=float))
        if depth_m is None:
            if self.depth is None:
                raise ValueError(f"view {self.name}: no depth image and no depth given")
            depth_m = depth_at(self.depth, col, row)
        if not np.isfinite(depth_m) or depth_m <= 0:
            raise ValueError(f"view {self.name}: no valid depth at normalised point {tuple(uv)}")
        return pixel_to_base(col, row, depth_m, self.K, self.T_base_optical)

    def norm_to_ray(self, uv):
        col, row = self.norm_to_pixel(np.asarray(uv, dtype=float))
        return pixel_ray(col, row, self.K, self.T_base_optical)

    def in_view(self, uv, tol: float = 0.0) -> bool:
        uv = np.asarray(uv, dtype=float)
        return bool(np.all(np.isfinite(uv)) and np.all(uv >= -tol) and np.all(uv <= 1 + tol))

    def crop(self) -> np.ndarray | None:
        """The ROI of the colour image (what the reasoner is shown)."""
        if self.rgb is None:
            return None
        x0, y0, w, h = self.roi
        return self.rgb[y0:y0 + h, x0:x0 + w]

    # --- directions as seen in this view -------------------------------------------------------
    def image_axes_in_base(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit base-frame directions of image-right and image-up (optical +x and -y)."""
        R = self.T_base_optical[:3, :3]
        return R[:, 0].copy(), -R[:, 1].copy()


def workspace_roi(K, T_base_optical, width: int, height: int, box_min, box_max,
                  margin_px: int = 8) -> tuple[int, int, int, int]:
    """ROI (x0, y0, w, h): the image rectangle the workspace box projects to, clipped to the image."""
    lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    px, z = project(corners, K, T_base_optical)
    px = px[z > 1e-3]
    if len(px) == 0:
        return (0, 0, int(width), int(height))
    c0, r0 = np.floor(px.min(axis=0)) - margin_px
    c1, r1 = np.ceil(px.max(axis=0)) + margin_px
    c0, r0 = int(max(0, c0)), int(max(0, r0))
    c1, r1 = int(min(width, c1)), int(min(height, r1))
    if c1 - c0 < 2 or r1 - r0 < 2:
        return (0, 0, int(width), int(height))
    return (c0, r0, c1 - c0, r1 - r0)


def triangulate(views: list[CalibratedView], uvs: list) -> tuple[np.ndarray, float]:
    """Least-squares intersection of the rays through normalised marks in two or more views.

    Returns (point (3,), rms distance of the point to the rays, metres).
    """
    if len(views) < 2 or len(views) != len(uvs):
        raise ValueError("triangulate needs marks in at least two views")
    A = np.zeros((3, 3))
    b = np.zeros(3)
    rays = []
    for v, uv in zip(views, uvs):
        o, d = v.norm_to_ray(uv)
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ o
        rays.append((o, d))
    p = np.linalg.solve(A, b)
    res = [np.linalg.norm((np.eye(3) - np.outer(d, d)) @ (p - o)) for o, d in rays]
    return p, float(np.sqrt(np.mean(np.square(res))))


def _snap_axis(v: np.ndarray) -> np.ndarray:
    """Snap a horizontal direction to the nearest base axis (+-x or +-y)."""
    v = np.array([v[0], v[1], 0.0])
    i = int(np.argmax(np.abs(v[:2])))
    out = np.zeros(3)
    out[i] = np.sign(v[i]) or 1.0
    return out


@dataclass
class PaperFrame:
    """The prompt's normalised 3D frame over the workspace box, oriented by the front view.

    axes: (3, 3) rows = base-frame unit vectors of x_p (front-image right), y_p (up),
    z_p (out of the front image). box_min/box_max: the workspace box in the base frame.
    """

    box_min: np.ndarray
    box_max: np.ndarray
    axes: np.ndarray = field(default_factory=lambda: np.array([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]]))

    @classmethod
    def from_front_view(cls, front: CalibratedView, box_min, box_max) -> "PaperFrame":
        right, _ = front.image_axes_in_base()
        xr = _snap_axis(right)
        zp = np.cross(xr, np.array([0, 0, 1.0]))  # right-handed: x right, y up, z = x cross y
        return cls(np.asarray(box_min, float), np.asarray(box_max, float),
                   np.stack([xr, np.array([0, 0, 1.0]), zp]))

    def _lo_hi(self):
        lo = self.axes @ self.box_min
        hi = self.axes @ self.box_max
        return np.minimum(lo, hi), np.maximum(lo, hi)

    def to_norm(self, points) -> np.ndarray:
        """Base points (..., 3) -> normalised (x_p, y_p, z_p) (..., 3); 0..1 inside the box."""
        p = np.asarray(points, float)
        lo, hi = self._lo_hi()
        return (p @ self.axes.T - lo) / (hi - lo)

    def from_norm(self, xyz) -> np.ndarray:
        """Normalised (x_p, y_p, z_p) (..., 3) -> base points (..., 3)."""
        q = np.asarray(xyz, float)
        lo, hi = self._lo_hi()
        return (lo + q * (hi - lo)) @ self.axes

    # The 2D coordinates each view shows in the paper's example.
    VIEW_AXES = {"front": (0, 1), "left": (2, 1), "top": (0, 2)}

    def view_coords(self, points, view: str) -> np.ndarray:
        i, j = self.VIEW_AXES[view]
        q = self.to_norm(points)
        return np.stack([q[..., i], q[..., j]], axis=-1)
