"""GraspSampler: the trained grasp DDPM + DISCO keyframe inpainting, base frame in and out.

    s = GraspSampler.load("models/grasp_diffusion")           # once
    out = s.sample(cloud_base (K, 3), [KeyframeSpec(position, axis_mask, type, part)],
                   mode="disco", n=64, seed=0)
    out.T (n, 4, 4) T_base_tcp ranked best first, out.widths, out.scores, out.dkey (m),
    out.fallback_steps (reverse steps where the nll bound was empty), out.seconds

Keyframes live in the base frame; the model in the object's normalised frame (centroid, PCA yaw,
scale). Because the step covariance is isotropic, the translation block is rotated back to base
axes (still scaled) before the inpainting step, so a keyframe's axis_mask selects base axes
exactly, and the workspace box / table half-space become per-dimension bounds there (OSQP path
of :func:`disco_core.inpainting.inpaint_step`, applied on the last few reverse steps).
With several keyframes, samples are dealt to them round-robin, each with its own gamma.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from .. import inpainting as ip
from ..diffusion.model import GraspDiffusionModel
from ..diffusion.sampling import sample
from ..diffusion.schedule import Schedule
from ..diffusion.training import denoising_score
from .representation import DIM, NormFrame, norm_frame, vec_to_grasps

MIN_POINTS = 32
MAX_WIDTH = 0.08


class SamplerInputError(ValueError):
    """Bad request input; ``code`` names the disco_msgs/ErrorCode constant, the text the field."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code


@dataclass
class KeyframeSpec:
    position: np.ndarray                    # (3,) base frame, metres
    axis_mask: tuple = (True, True, True)   # constrained base axes
    type: int = 0                           # disco_msgs/Keyframe TYPE_*
    part: str = ""


@dataclass
class SampleResult:
    T: np.ndarray               # (n, 4, 4)
    widths: np.ndarray          # (n,)
    scores: np.ndarray          # (n,) higher = more typical of the training grasps
    dkey: np.ndarray            # (n,) metres, masked-axes distance to the sample's keyframe (0 without)
    keyframe_index: np.ndarray  # (n,) which keyframe steered each sample (-1: none)
    fallback_steps: int
    seconds: float
    solve_seconds: float = 0.0
    stats: dict = field(default_factory=dict)


def estimate_widths(T: np.ndarray, cloud: np.ndarray, margin: float = 0.02) -> np.ndarray:
    """Opening per grasp from the cloud points between the fingers: extent along the closing axis
    of the points within the finger pads' slab, + margin, capped at the hand's 8 cm."""
    out = np.full(len(T), MAX_WIDTH)
    for k, G in enumerate(T):
        q = (cloud - G[:3, 3]) @ G[:3, :3]
        sel = (np.abs(q[:, 0]) < 0.012) & (np.abs(q[:, 2]) < 0.02) & (np.abs(q[:, 1]) < MAX_WIDTH / 2)
        if sel.sum() >= 3:
            out[k] = min(MAX_WIDTH, 2 * np.abs(q[sel, 1]).max() + margin)
    return out


def validate_cloud(cloud) -> np.ndarray:
    c = np.asarray(cloud, dtype=np.float64)
    if c.ndim != 2 or c.shape[-1] != 3 or len(c) == 0:
        raise SamplerInputError("EMPTY_CLOUD", "object_cloud: no points")
    if not np.all(np.isfinite(c)):
        raise SamplerInputError("NAN_IN_INPUT", f"object_cloud: {int((~np.isfinite(c)).any(1).sum())} points are NaN/inf")
    if len(c) < MIN_POINTS:
        raise SamplerInputError("BAD_OBJECT_CLOUD", f"object_cloud: {len(c)} points, need at least {MIN_POINTS}")
    ext = c.max(0) - c.min(0)
    if ext.max() > 1.0:
        raise SamplerInputError("BAD_OBJECT_CLOUD", f"object_cloud: spans {ext.max():.2f} m, not one tabletop object")
    return c


def validate_keyframes(kfs, cloud: np.ndarray, max_dist: float = 0.5):
    for k, kf in enumerate(kfs):
        p = np.asarray(kf.position, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].position: not a finite point")
        if kf.type not in ip.KEYFRAME_TYPES:
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].type: unknown type {kf.type}")
        if kf.type != 0:
            raise SamplerInputError("INVALID_KEYFRAME",
                                    f"keyframes[{k}].type: the grasp sampler takes position keyframes (TYPE_POSITION)")
        if not any(bool(m) for m in kf.axis_mask):
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].axis_mask: constrains no axis")
        d = float(np.linalg.norm(p - cloud.mean(0)))
        if d > max_dist:
            raise SamplerInputError("INVALID_KEYFRAME",
                                    f"keyframes[{k}].position: {d:.2f} m from the object (> {max_dist} m)")


class GraspSampler:
    def __init__(self, model: GraspDiffusionModel, schedule: Schedule, config: dict | None = None,
                 device: str = "cpu"):
        self.model = model.to(device).eval()
        self.schedule = schedule
        self.config = dict(config or {})
        self.device = device
        self.n_points = int(self.config.get("n_points", 256))
        self.default_steps = self.config.get("sample_steps")
        self.clip_x0 = float(self.config.get("clip_x0", 3.0))

    # ------------------------------------------------------------------ checkpoint
    @classmethod
    def load(cls, path: str, device: str = "cpu") -> "GraspSampler":
        ckpt = os.path.join(path, "model.pt") if os.path.isdir(path) else path
        blob = torch.load(ckpt, map_location=device, weights_only=False)
        model = GraspDiffusionModel(**blob["model_config"])
        model.load_state_dict(blob["state_dict"])
        sch = Schedule.make(**blob["schedule"])
        return cls(model, sch, blob.get("config", {}), device)

    def save(self, path: str, extra: dict | None = None) -> str:
        os.makedirs(path, exist_ok=True)
        blob = dict(state_dict={k: v.half() if v.is_floating_point() else v for k, v in self.model.state_dict().items()},
                    model_config=self.model.config, schedule=self.config["schedule"], config=self.config)
        if extra:
            blob.update(extra)
        out = os.path.join(path, "model.pt")
        torch.save(blob, out)
        with open(os.path.join(path, "config.json"), "w") as f:
            json.dump(dict(model=self.model.config, **self.config), f, indent=1)
        return out

    # ------------------------------------------------------------------ sampling
    def encode(self, cloud: np.ndarray, frame: NormFrame, seed: int = 0) -> torch.Tensor:
        rng = np.random.default_rng(seed)
        idx = rng.choice(len(cloud), self.n_points, replace=len(cloud) < self.n_points)
        pts = torch.as_tensor(frame.to_norm(cloud[idx]), dtype=torch.float32, device=self.device)
        with torch.no_grad():
            return self.model.encode(pts[None])

    def sample(self, cloud, keyframes=(), mode: str = "disco", n: int = 64, seed: int | None = None,
               gamma: float | None = None, gamma_by_type: dict | None = None, bound: str = "excess",
               center: str = "sample", steps: int | None = None, noise_known: bool = True,
               table_z: float | None = None, clearance: float = 0.005, workspace=None,
               linear_last_steps: int = 5, rank: bool = True, validate: bool = True) -> SampleResult:
        t0 = time.perf_counter()
        cloud = validate_cloud(cloud) if validate else np.asarray(cloud, float)
        keyframes = list(keyframes)
        if validate:
            validate_keyframes(keyframes, cloud)
        if mode not in ip.MODES:
            raise SamplerInputError("INVALID_ARGUMENT", f"mode: {mode!r} is not one of {ip.MODES}")
        if n <= 0 or n > 4096:
            raise SamplerInputError("INVALID_ARGUMENT", f"num_samples: {n} out of 1..4096")
        if gamma is not None and not np.isfinite(float(gamma)):
            raise SamplerInputError("INVALID_ARGUMENT", f"gamma: not finite ({gamma})")
        seed = int(np.random.SeedSequence().entropy % (2**31)) if seed is None or seed < 0 else int(seed)
        g = torch.Generator(device="cpu").manual_seed(seed)
        frame = norm_frame(cloud)
        feat = self.encode(cloud, frame, seed).expand(n, -1)
        eps_fn = lambda x, t: self.model(x, t, feat)  # noqa: E731
        kidx = np.full(n, -1)
        hook = None
        if mode != "none" and keyframes:
            kidx = np.arange(n) % len(keyframes)
            key = torch.zeros(n, DIM)
            mask = torch.zeros(n, DIM, dtype=torch.bool)
            gam = torch.zeros(n, dtype=torch.float64)
            for j, kf in enumerate(keyframes):
                sel = torch.as_tensor(kidx == j)
                # translation block in base-aligned, scaled coordinates: (p - c) / s
                key[sel, :3] = torch.as_tensor((np.asarray(kf.position, float) - frame.center) / frame.scale,
                                               dtype=torch.float32)
                mask[sel, :3] = torch.as_tensor([bool(m) for m in kf.axis_mask])
                gam[sel] = float(gamma) if gamma is not None and gamma > 0 else ip.gamma_for_type(kf.type, gamma_by_type)
            lin = None
            if table_z is not None or workspace is not None:
                lo = np.full(3, -np.inf)
                hi = np.full(3, np.inf)
                if workspace is not None:
                    w = np.asarray(workspace, float).reshape(3, 2)
                    lo, hi = (w[:, 0] - frame.center) / frame.scale, (w[:, 1] - frame.center) / frame.scale
                if table_z is not None:
                    lo[2] = max(lo[2], (table_z + clearance - frame.center[2]) / frame.scale)
                lin = ip.LinearConstraints.box(DIM, [0, 1, 2], lo, hi)
            cfg = ip.InpaintConfig(mode=mode, bound=bound, center=center, noise_known=noise_known,
                                   linear=lin, linear_last_steps=linear_last_steps)
            hook = _BaseAxesHook(cfg, key, mask, gam, torch.as_tensor(frame.R, dtype=torch.float32), g)
        out = sample(eps_fn, self.schedule, n, DIM, steps=steps or self.default_steps, generator=g, hook=hook,
                     clip_x0=self.clip_x0)
        x0 = out.x0
        scores = denoising_score(eps_fn, self.schedule, x0).numpy() if rank else np.zeros(n)
        T = vec_to_grasps(x0.double().numpy(), frame)
        widths = estimate_widths(T, cloud)
        dkey = np.zeros(n)
        for j, kf in enumerate(keyframes if mode != "none" else []):
            sel = kidx == j
            m = np.asarray([bool(v) for v in kf.axis_mask])
            dkey[sel] = np.linalg.norm((T[sel, :3, 3] - np.asarray(kf.position, float))[:, m], axis=1)
        if keyframes and mode == "none":   # D_key still reported against the first keyframe
            kf = keyframes[0]
            m = np.asarray([bool(v) for v in kf.axis_mask])
            dkey = np.linalg.norm((T[:, :3, 3] - np.asarray(kf.position, float))[:, m], axis=1)
        order = np.argsort(-scores, kind="stable") if rank else np.arange(n)
        fb = int(hook.fallback_steps.sum()) if hook is not None and hook.fallback_steps is not None else 0
        return SampleResult(T[order], widths[order], scores[order], dkey[order], kidx[order], fb,
                            time.perf_counter() - t0, hook.solve_seconds if hook else 0.0,
                            dict(seed=seed, frame=frame.to_dict()))


class _BaseAxesHook(ip.InpaintHook):
    """InpaintHook whose translation block is rotated from the normalised frame to base axes
    (t_b = R t_N; isotropic Sigma is unchanged by the rotation) before the step and back after."""

    def __init__(self, cfg, key, mask, gamma_vec, R, generator):
        super().__init__(cfg, key, mask, generator)
        self.gamma_vec, self.R = gamma_vec, R

    def __call__(self, info):
        t0 = time.perf_counter()
        B = info.a_tilde.shape[0]
        if self.fallback_steps is None:
            self.fallback_steps = torch.zeros(B, dtype=torch.long)
            self.active_steps = torch.zeros(B, dtype=torch.long)
        R = self.R.to(info.a_tilde.dtype)

        def to_base(x):
            return torch.cat([x[:, :3] @ R.T, x[:, 3:]], 1)

        a_t = to_base(info.a_tilde)
        # mu enters the step only for the nll bound or a mean-centred ball: skip its rotation else
        uses_mu = self.cfg.bound == "nll" or self.cfg.center == "mean"
        mu = to_base(info.mu) if uses_mu else a_t
        known = ip.known_part(self.key.to(a_t.dtype), info.abar_prev, self.cfg.noise_known, self.generator)
        lin = None
        if self.cfg.linear is not None and (self.cfg.linear_last_steps <= 0
                                            or info.n_steps - info.k <= self.cfg.linear_last_steps):
            lin = self.cfg.linear
        res = ip.inpaint_step(self.cfg, a_t, mu, info.var, known, self.mask, self.gamma_vec, linear=lin)
        self.fallback_steps += res.fallback.long()
        self.active_steps += res.active.long()
        a = res.a
        out = torch.cat([a[:, :3] @ R, a[:, 3:]], 1)
        self.solve_seconds += time.perf_counter() - t0
        self.n_steps += 1
        return out
