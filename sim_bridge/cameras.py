"""RealSense D435-like RGB-D cameras: intrinsics, extrinsics and a depth-noise model.

Intrinsics: the D435 colour stream at 640x480 has fx ~= fy ~= 615 px (vertical FOV 42.6 deg; the
datasheet's 69 x 42 deg is the 16:9 1920x1080 mode; at 4:3 the horizontal FOV is 55 deg).
Depth is rendered in the colour camera (so it is aligned to colour by construction) and
returned as uint16 millimetres, 0 = no data, like `aligned_depth_to_color/image_raw`.

Noise (`realsense_noise`, on by default in `SimScene.render_rgbd`): stereo disparity noise
(sigma 0.08 px subpixel at baseline 50 mm, f_depth 385 px -> ~2 mm at 0.5 m, ~8 mm at 1 m),
1 mm quantisation, dropouts at depth discontinuities (occlusion edges), dropouts on thin
structures (< ~5 px wide: mug handles, fork tines), the stereo occlusion shadow left of nearer
surfaces (f b (1/z_fg - 1/z_bg) px wide), sparse random holes and the D435 minimum range (0.17 m
at this resolution).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from disco_core.perception.camera import backproject as perception_backproject

WIDTH, HEIGHT = 640, 480
FX = FY = 615.0
BASELINE = 0.050       # m, D435 stereo baseline
F_DEPTH = 385.0        # px, depth imager focal length at 640x480
SUBPIXEL = 0.08        # px RMS disparity noise
MIN_RANGE, MAX_RANGE = 0.17, 6.0


@dataclass(frozen=True)
class CameraConfig:
    name: str
    pos: tuple                  # camera centre in panda_link0 (m)
    target: tuple               # point it looks at
    width: int = WIDTH
    height: int = HEIGHT
    fx: float = FX
    fy: float = FY

    @property
    def fovy_deg(self) -> float:
        return math.degrees(2 * math.atan(self.height / (2 * self.fy)))

    @property
    def fovx_deg(self) -> float:
        return math.degrees(2 * math.atan(self.width / (2 * self.fx)))

    @property
    def K(self) -> np.ndarray:
        """(3,3) pinhole intrinsics, pixel centres at integer coordinates (ROS convention)."""
        return np.array([[self.fx, 0, (self.width - 1) / 2], [0, self.fy, (self.height - 1) / 2], [0, 0, 1.0]])

    @property
    def frame_id(self) -> str:
        return f"{self.name}_color_optical_frame"


# front: across the table facing the robot; left: on the robot's left (+y); top: overhead.
DEFAULT_CAMERAS = (
    CameraConfig("front", (1.25, 0.0, 0.55), (0.50, 0.0, 0.05)),
    CameraConfig("left", (0.55, 0.80, 0.55), (0.52, 0.0, 0.05)),
    CameraConfig("top", (0.56, 0.0, 1.05), (0.52, 0.0, 0.0)),
)

# MuJoCo camera axes (x right, y up, -z forward) -> optical (x right, y down, z forward).
CAM_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class NoiseMasks:
    """The deterministic half of `realsense_noise` for one rendered frame: what depends on the
    scene only (the range test, the stereo shadow, the occlusion edges and the thin parts), not on
    the random draws. A caller that renders an unchanged scene again may keep it and pass it back
    (sim_bridge.node does while the physics is at rest): the output is the same, bit for bit."""
    zc: np.ndarray                # (H, W) float64 depth, 1.0 where out of range
    fixed_drop: np.ndarray        # (H, W) bool: out of range or in the stereo shadow
    edge: np.ndarray              # (H, W) bool: dilated occlusion edges
    thin: np.ndarray | None       # (H, W) bool: thin-part pixels; None when seg was None


def noise_masks(depth_m: np.ndarray, seg: np.ndarray | None, thin_px: int = 5) -> NoiseMasks:
    """The scene-dependent masks of `realsense_noise` (arguments as there)."""
    from scipy import ndimage  # noqa: PLC0415

    z = depth_m.astype(np.float64)
    valid = (z > MIN_RANGE) & (z < MAX_RANGE)
    zc = np.where(valid, z, 1.0)
    drop = ~valid
    # stereo occlusion shadow: background pixels just LEFT of a nearer surface are not seen by
    # both imagers (the D435's invalid band beside objects); width = f b (1/z_fg - 1/z_bg) px
    dcol = FX * BASELINE / zc
    shadow = np.zeros_like(drop)
    for k in range(1, 17):
        right = np.empty_like(dcol)
        right[:, :-k], right[:, -k:] = dcol[:, k:], 0.0
        shadow |= (right - dcol) > k
    drop |= shadow & valid
    # occlusion edges: large jumps between neighbours, dilated (dropped with high probability)
    gx = np.abs(np.diff(zc, axis=1, append=zc[:, -1:]))
    gy = np.abs(np.diff(zc, axis=0, append=zc[-1:, :]))
    edge = (gx > 0.015 * zc) | (gy > 0.015 * zc)
    edge = ndimage.binary_dilation(edge, iterations=1)
    # thin parts (narrower than thin_px): surfaces removed by a morphological opening
    thin = None
    if seg is not None:
        thin = np.zeros(z.shape, bool)
        st = np.ones((thin_px, thin_px), bool)
        objs = ndimage.find_objects(np.where(seg >= 0, seg + 1, 0).astype(np.int32))
        for v, sl in enumerate(objs):
            if sl is None:
                continue
            sl = tuple(slice(max(a.start - thin_px, 0), a.stop + thin_px) for a in sl)
            m = seg[sl] == v
            thin[sl] |= m & ~ndimage.binary_opening(m, structure=st)
    return NoiseMasks(zc, drop, edge, thin)


def realsense_noise(depth_m: np.ndarray, seg: np.ndarray | None, rng: np.random.Generator,
                    thin_px: int = 5, masks: NoiseMasks | None = None) -> np.ndarray:
    """Apply D435-like artefacts to a float depth image (H,W) in metres; returns uint16 mm.

    seg (H,W) int: per-pixel object id (any value per distinct surface) used to find thin
    structures; None skips the thin-part dropout. masks: `noise_masks(depth_m, seg, thin_px)`
    computed before (same frame); only the random draws are made here then.
    """
    from scipy import ndimage  # noqa: PLC0415

    mk = noise_masks(depth_m, seg, thin_px) if masks is None else masks
    shape = mk.zc.shape
    # disparity-domain noise, spatially correlated a little (stereo matching windows)
    disp = F_DEPTH * BASELINE / mk.zc
    n = rng.normal(0.0, SUBPIXEL, shape)
    n = 0.5 * n + 0.5 * ndimage.uniform_filter(n, 3) * 3.0
    disp = disp + n
    z = F_DEPTH * BASELINE / np.maximum(disp, 1e-3)
    drop = mk.fixed_drop.copy()
    drop |= mk.edge & (rng.uniform(size=shape) < 0.6)
    if mk.thin is not None:
        drop |= mk.thin & (rng.uniform(size=shape) < 0.7)
    drop |= rng.uniform(size=shape) < 0.002
    mm = np.round(z * 1000.0)
    mm[drop] = 0
    return np.clip(mm, 0, 65535).astype(np.uint16)


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """Exact (noise-free) depth in uint16 mm; out-of-range -> 0."""
    valid = (depth_m > MIN_RANGE) & (depth_m < MAX_RANGE)
    return np.where(valid, np.round(depth_m * 1000.0), 0).astype(np.uint16)


def backproject(depth_mm: np.ndarray, K: np.ndarray, T_base_optical: np.ndarray) -> np.ndarray:
    """(N,3) base-frame points of every pixel with depth (!= 0) of an (H,W) uint16 mm image.

    The perception pipeline's back-projection with no range cut: the simulator already zeroed
    what the camera cannot see."""
    return perception_backproject(depth_mm, K, T_base_optical, min_depth=0.0, max_depth=np.inf)[0]
