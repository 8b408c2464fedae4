"""GraspSampler: the trained grasp DDPM + DISCO keyframe inpainting, base frame in and out.

    s = GraspSampler.load("models/grasp_diffusion")           # once
    out = s.sample(cloud_base (K, 3), [KeyframeSpec(position, axis_mask, type, part)],
                   mode="disco", n=64, seed=0)
    out.T (n, 4, 4) T_base_tcp ranked best first, out.widths, out.scores, out.dkey (m),
    out.approach_deg (angle to the asked approach), out.fallback_steps (reverse steps where the
    nll bound was empty), out.seconds

Keyframes live in the base frame; the model in the object's normalised frame (centroid, PCA yaw,
scale). Because the step covariance is isotropic, the translation block is rotated back to base
axes (still scaled) before the inpainting step, so a keyframe's axis_mask selects base axes
exactly, and the workspace box / table half-space become per-dimension bounds there (OSQP path
of :func:`disco_core.inpainting.inpaint_step`, applied on the last few reverse steps).
With several keyframes, samples are dealt to them round-robin, each with its own gamma.

Approach keyframes (``type=TYPE_APPROACH``, ``direction`` a unit vector in the base frame; beyond
the paper) need a model in the "zy" representation, whose dims 3:6 are the approach axis: the
keyframe there is the direction expressed in the normalised frame, and the same masked step
(Eqs. 11-12) applies to those dims with the approach gamma. They are dealt to the samples
round-robin independently of the position keyframes, so a sample can carry one of each: the two
blocks are disjoint, so with the ``excess`` bound the step is exactly two independent balls, one
per keyframe (each with its own gamma), solved one after the other.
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
from .representation import (APPROACH, DIM, LEGACY_ROTATION, NormFrame, approach_to_norm, check_rotation, norm_frame,
                             vec_to_grasps)

MIN_POINTS = 32          # the default of GraspSampler(min_points=...): fewer points is BAD_OBJECT_CLOUD
MAX_WIDTH = 0.08
#: the cell's sampling modes: DISCO's three (none | vanilla | disco, the unconditional model) and
#: the paper's GoalDiff baseline (a goal-conditioned model fed the first position keyframe)
GOAL_MODE = "goaldiff"
SAMPLING_MODES = ip.MODES + (GOAL_MODE,)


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
    direction: np.ndarray | None = None     # (3,) unit approach direction, base frame (TYPE_APPROACH)


@dataclass
class SampleResult:
    T: np.ndarray               # (n, 4, 4)
    widths: np.ndarray          # (n,)
    scores: np.ndarray          # (n,) higher = more typical of the training grasps
    dkey: np.ndarray            # (n,) metres, masked-axes distance to the sample's keyframe (0 without)
    keyframe_index: np.ndarray  # (n,) which keyframe steered each sample (-1: none): its position keyframe, else its approach one
    fallback_steps: int
    seconds: float
    solve_seconds: float = 0.0
    stats: dict = field(default_factory=dict)
    approach_index: np.ndarray | None = None  # (n,) the sample's approach keyframe (-1: none)
    approach_deg: np.ndarray | None = None    # (n,) angle (deg) between the TCP z and its approach keyframe (nan: none)

    def take(self, idx) -> "SampleResult":
        """The samples at ``idx`` (k,) int, in that order; the run's timings and stats are kept."""
        idx = np.asarray(idx, int)
        pick = lambda a: None if a is None else a[idx]  # noqa: E731
        return SampleResult(self.T[idx], self.widths[idx], self.scores[idx], self.dkey[idx], self.keyframe_index[idx],
                            self.fallback_steps, self.seconds, self.solve_seconds, dict(self.stats),
                            pick(self.approach_index), pick(self.approach_deg))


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


def validate_cloud(cloud, min_points: int = MIN_POINTS) -> np.ndarray:
    """(K, 3) object cloud, finite, at least `min_points` points, one tabletop object's extent;
    SamplerInputError naming object_cloud otherwise."""
    c = np.asarray(cloud, dtype=np.float64)
    if c.ndim != 2 or c.shape[-1] != 3 or len(c) == 0:
        raise SamplerInputError("EMPTY_CLOUD", "object_cloud: no points")
    if not np.all(np.isfinite(c)):
        raise SamplerInputError("NAN_IN_INPUT", f"object_cloud: {int((~np.isfinite(c)).any(1).sum())} points are NaN/inf")
    if len(c) < min_points:
        raise SamplerInputError("BAD_OBJECT_CLOUD", f"object_cloud: {len(c)} points, need at least {min_points}")
    ext = c.max(0) - c.min(0)
    if ext.max() > 1.0:
        raise SamplerInputError("BAD_OBJECT_CLOUD", f"object_cloud: spans {ext.max():.2f} m, not one tabletop object")
    return c


def approach_angle_deg(T: np.ndarray, direction) -> np.ndarray:
    """(n, 4, 4) grasps, (3,) or (n, 3) unit direction -> (n,) angle in degrees between each TCP's
    approach axis z and the direction."""
    c = np.einsum("ni,ni->n", T[:, :3, 2], np.broadcast_to(np.asarray(direction, float), (len(T), 3)))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def validate_direction(direction, field_name: str, unit_tol: float = 1e-3) -> np.ndarray:
    """An approach direction: 3 finite values of unit norm (within unit_tol), else
    SamplerInputError(INVALID_ARGUMENT) naming the field."""
    d = np.asarray(direction if direction is not None else [np.nan] * 3, float).reshape(-1)
    if d.shape != (3,) or not np.all(np.isfinite(d)):
        raise SamplerInputError("INVALID_ARGUMENT", f"{field_name}: not 3 finite values ({d.tolist()})")
    nrm = float(np.linalg.norm(d))
    if nrm < 1e-9:
        raise SamplerInputError("INVALID_ARGUMENT", f"{field_name}: zero vector, an approach needs a direction")
    if abs(nrm - 1.0) > unit_tol:
        raise SamplerInputError("INVALID_ARGUMENT", f"{field_name}: norm {nrm:.4g}, must be a unit vector")
    return d / nrm


def validate_keyframes(kfs, cloud: np.ndarray, max_dist: float = 0.5):
    for k, kf in enumerate(kfs):
        if kf.type == ip.TYPE_APPROACH:    # a direction only: its position is not used
            validate_direction(kf.direction, f"keyframes[{k}].direction")
            continue
        p = np.asarray(kf.position, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].position: not a finite point")
        if kf.type not in ip.KEYFRAME_TYPES:
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].type: unknown type {kf.type}")
        if kf.type != 0:
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].type: the grasp sampler takes position "
                                    "(TYPE_POSITION) and approach (TYPE_APPROACH) keyframes")
        if not any(bool(m) for m in kf.axis_mask):
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].axis_mask: constrains no axis")
        d = float(np.linalg.norm(p - cloud.mean(0)))
        if d > max_dist:
            raise SamplerInputError("INVALID_KEYFRAME",
                                    f"keyframes[{k}].position: {d:.2f} m from the object (> {max_dist} m)")


def goal_from_keyframes(keyframes) -> np.ndarray:
    """GoalDiff's goal: the first position keyframe's position (3,), base frame (the paper feeds the
    goal-conditioned baseline the same 3D point DISCO inpaints). SamplerInputError without one."""
    for kf in keyframes:
        if kf.type != ip.TYPE_APPROACH:
            return np.asarray(kf.position, float)
    raise SamplerInputError("INVALID_KEYFRAME", f"keyframes: mode {GOAL_MODE} needs a position keyframe as its goal")


class GraspSampler:
    """min_points: object clouds with fewer points are refused (BAD_OBJECT_CLOUD) by sample()."""

    def __init__(self, model: GraspDiffusionModel, schedule: Schedule, config: dict | None = None,
                 device: str = "cpu", min_points: int = MIN_POINTS):
        self.min_points = int(min_points)
        self.model = model.to(device).eval()
        self.schedule = schedule
        self.config = dict(config or {})
        self.device = device
        self.n_points = int(self.config.get("n_points", 256))
        self.default_steps = self.config.get("sample_steps")
        self.clip_x0 = float(self.config.get("clip_x0", 3.0))
        # rotation columns of the sample; checkpoints from before the "zy" representation lack it
        self.rotation = check_rotation(self.config.get("rotation", LEGACY_ROTATION))

    # ------------------------------------------------------------------ checkpoint
    @classmethod
    def load(cls, path: str, device: str = "cpu", min_points: int = MIN_POINTS) -> "GraspSampler":
        ckpt = os.path.join(path, "model.pt") if os.path.isdir(path) else path
        blob = torch.load(ckpt, map_location=device, weights_only=False)
        model = GraspDiffusionModel(**blob["model_config"])   # "condition" in it: LangDiff / GoalDiff
        model.load_state_dict(blob["state_dict"])
        sch = Schedule.make(**blob["schedule"])
        return cls(model, sch, blob.get("config", {}), device, min_points)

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
    @property
    def condition(self) -> str:
        """The model's extra input: "none" (DISCO's unconditional model), "language" or "goal"."""
        return self.model.condition

    def condition_vector(self, condition, frame: NormFrame) -> torch.Tensor | None:
        """The model input for ``condition``: None for an unconditional model; a (384,) instruction
        embedding (language); a (3,) goal point in the base frame, mapped to the normalised frame
        like the grasp translation (goal). -> (1, cond_dim) or None."""
        if self.model.cond_dim == 0:
            if condition is not None:
                raise SamplerInputError("INVALID_ARGUMENT", "condition: this model is unconditional (steer it with keyframes)")
            return None
        c = None if condition is None else np.asarray(condition, float).reshape(-1)
        if c is None or c.shape != (self.model.cond_dim,) or not np.all(np.isfinite(c)):
            raise SamplerInputError("INVALID_ARGUMENT", f"condition: this {self.condition!r} model needs a finite "
                                    f"({self.model.cond_dim},) vector, got {None if c is None else c.shape}")
        if self.condition == "goal":
            c = frame.to_norm(c[None])[0]
        return torch.as_tensor(c, dtype=torch.float32, device=self.device)[None]

    def encode(self, cloud: np.ndarray, frame: NormFrame, seed: int = 0, cond: torch.Tensor | None = None) -> torch.Tensor:
        rng = np.random.default_rng(seed)
        idx = rng.choice(len(cloud), self.n_points, replace=len(cloud) < self.n_points)
        pts = torch.as_tensor(frame.to_norm(cloud[idx]), dtype=torch.float32, device=self.device)
        with torch.no_grad():
            return self.model.encode(pts[None], cond)

    def sample(self, cloud, keyframes=(), mode: str = "disco", n: int = 64, seed: int | None = None,
               gamma: float | None = None, gamma_by_type: dict | None = None, bound: str = "excess",
               center: str = "sample", steps: int | None = None, noise_known: bool = True,
               table_z: float | None = None, clearance: float = 0.005, workspace=None,
               linear_last_steps: int = 5, rank: bool = True, validate: bool = True,
               condition=None) -> SampleResult:
        """``condition``: the extra input of a LangDiff / GoalDiff model (see condition_vector);
        None for DISCO's unconditional model."""
        t0 = time.perf_counter()
        cloud = validate_cloud(cloud, self.min_points) if validate else np.asarray(cloud, float)
        keyframes = list(keyframes)
        if validate:
            validate_keyframes(keyframes, cloud)
        pos_j = [j for j, kf in enumerate(keyframes) if kf.type != ip.TYPE_APPROACH]
        app_j = [j for j, kf in enumerate(keyframes) if kf.type == ip.TYPE_APPROACH]
        if app_j and self.rotation != "zy":
            raise SamplerInputError("INVALID_KEYFRAME", f"keyframes[{app_j[0]}].type: TYPE_APPROACH needs a model in the "
                                    f"'zy' representation (approach axis in the sample); this one is '{self.rotation}'")
        if mode not in ip.MODES:
            raise SamplerInputError("INVALID_ARGUMENT", f"mode: {mode!r} is not one of {ip.MODES}")
        if n <= 0 or n > 4096:
            raise SamplerInputError("INVALID_ARGUMENT", f"num_samples: {n} out of 1..4096")
        if gamma is not None and not np.isfinite(float(gamma)):
            raise SamplerInputError("INVALID_ARGUMENT", f"gamma: not finite ({gamma})")
        seed = int(np.random.SeedSequence().entropy % (2**31)) if seed is None or seed < 0 else int(seed)
        g = torch.Generator(device="cpu").manual_seed(seed)
        frame = norm_frame(cloud)
        feat = self.encode(cloud, frame, seed, self.condition_vector(condition, frame)).expand(n, -1)
        eps_fn = lambda x, t: self.model(x, t, feat)  # noqa: E731
        # position keyframes and approach keyframes are dealt round-robin, each kind on its own
        deal = lambda js: np.asarray(js)[np.arange(n) % len(js)] if js else np.full(n, -1)  # noqa: E731
        kidx, aidx = deal(pos_j), deal(app_j)
        gamma_of = lambda kf: (float(gamma) if gamma is not None and gamma > 0  # noqa: E731
                               else ip.gamma_for_type(kf.type, gamma_by_type))
        hook = None
        if mode != "none" and keyframes:
            key = torch.zeros(n, DIM)
            mask = torch.zeros(n, DIM, dtype=torch.bool)
            gam = torch.zeros(n, dtype=torch.float64)
            gam_app = torch.zeros(n, dtype=torch.float64)
            for j in pos_j:
                kf = keyframes[j]
                sel = torch.as_tensor(kidx == j)
                # translation block in base-aligned, scaled coordinates: (p - c) / s
                key[sel, :3] = torch.as_tensor((np.asarray(kf.position, float) - frame.center) / frame.scale,
                                               dtype=torch.float32)
                mask[sel, :3] = torch.as_tensor([bool(m) for m in kf.axis_mask])
                gam[sel] = gamma_of(kf)
            for j in app_j:
                kf = keyframes[j]
                sel = torch.as_tensor(aidx == j)
                # approach block: the unit direction in the normalised frame (the data's z column)
                key[sel, APPROACH] = torch.as_tensor(approach_to_norm(kf.direction, frame), dtype=torch.float32)
                mask[sel, APPROACH] = True
                gam_app[sel] = gamma_of(kf)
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
            hook = _BaseAxesHook(cfg, key, mask, gam, torch.as_tensor(frame.R, dtype=torch.float32), g, gam_app)
        out = sample(eps_fn, self.schedule, n, DIM, steps=steps or self.default_steps, generator=g, hook=hook,
                     clip_x0=self.clip_x0)
        x0 = out.x0
        scores = denoising_score(eps_fn, self.schedule, x0).numpy() if rank else np.zeros(n)
        T = vec_to_grasps(x0.double().numpy(), frame, self.rotation)
        widths = estimate_widths(T, cloud)
        if mode == "none":   # D_key and the approach angle still reported against the first keyframes
            kidx, aidx = np.full(n, pos_j[0] if pos_j else -1), np.full(n, app_j[0] if app_j else -1)
        dkey = np.zeros(n)
        for j in pos_j:
            sel = kidx == j
            m = np.asarray([bool(v) for v in keyframes[j].axis_mask])
            dkey[sel] = np.linalg.norm((T[sel, :3, 3] - np.asarray(keyframes[j].position, float))[:, m], axis=1)
        ang = np.full(n, np.nan)
        for j in app_j:
            sel = aidx == j
            ang[sel] = approach_angle_deg(T[sel], validate_direction(keyframes[j].direction, f"keyframes[{j}].direction"))
        if mode == "none":
            kidx, aidx = np.full(n, -1), np.full(n, -1)
        order = np.argsort(-scores, kind="stable") if rank else np.arange(n)
        fb = int(hook.fallback_steps.sum()) if hook is not None and hook.fallback_steps is not None else 0
        steer = np.where(kidx >= 0, kidx, aidx)
        return SampleResult(T[order], widths[order], scores[order], dkey[order], steer[order], fb,
                            time.perf_counter() - t0, hook.solve_seconds if hook else 0.0,
                            dict(seed=seed, frame=frame.to_dict()), aidx[order], ang[order])


class _BaseAxesHook(ip.InpaintHook):
    """InpaintHook whose translation block is rotated from the normalised frame to base axes
    (t_b = R t_N; isotropic Sigma is unchanged by the rotation) before the step and back after.

    The step runs on the translation dims (gamma_vec, with the table/workspace rows) and then on
    the approach dims 3:6 (gamma_app; its keyframe already in the normalised frame): disjoint
    blocks, each its own bound."""

    def __init__(self, cfg, key, mask, gamma_vec, R, generator, gamma_app=None):
        super().__init__(cfg, key, mask, generator)
        self.gamma_vec, self.R = gamma_vec, R
        self.gamma_app = gamma_app if gamma_app is not None else torch.zeros_like(gamma_vec)
        blocks = torch.zeros(DIM, dtype=torch.bool)
        blocks[:3] = True
        self.mask_t = self.mask & blocks
        self.mask_a = self.mask & ~blocks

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
        res = ip.inpaint_step(self.cfg, a_t, mu, info.var, known, self.mask_t, self.gamma_vec, linear=lin)
        fallback, active = res.fallback, res.active
        a = res.a
        if bool(self.mask_a.any()):      # approach block: a is already the translation step's output
            ra = ip.inpaint_step(self.cfg, a, mu, info.var, known, self.mask_a, self.gamma_app)
            a, fallback, active = ra.a, fallback | ra.fallback, active | ra.active
        self.fallback_steps += fallback.long()
        self.active_steps += active.long()
        out = torch.cat([a[:, :3] @ R, a[:, 3:]], 1)
        self.solve_seconds += time.perf_counter() - t0
        self.n_steps += 1
        return out
