"""Networks: a PointNet-style encoder of the object's partial cloud and a FiLM-MLP denoiser.

The denoiser predicts the noise eps_theta(x_i, i, cond) of a d-dimensional action (a 9-D grasp:
3 translation + 6D rotation, or a flattened toy trajectory). In DISCO language never enters it: the
model is unconditional over all successful grasps of an object, and keyframes steer it only at
sampling time (inpainting).

The paper's two fine-tuned baselines are the same network with one more input (``condition``):

- ``language`` (LangDiff): the instruction's sentence embedding (384-D, the offline text embedder);
- ``goal`` (GoalDiff): a 3D goal point, in the object's normalised frame like the grasp itself.

The condition vector c is embedded by a small MLP whose last layer starts at zero and is added to
the cloud feature, so a conditional model initialised from an unconditional one starts out as
exactly that model and training learns only what the condition adds.
"""
from __future__ import annotations

import math

import torch
from torch import nn


def time_embedding(t: torch.Tensor, dim: int = 64) -> torch.Tensor:
    """Sinusoidal embedding of t in [0, 1]: (B,) -> (B, dim)."""
    half = dim // 2
    freqs = torch.exp(-math.log(1000.0) * torch.arange(half, dtype=t.dtype, device=t.device) / half)
    ang = 1000.0 * t[:, None] * freqs[None] / 10.0
    return torch.cat([torch.sin(ang), torch.cos(ang)], -1)


class PointNetEncoder(nn.Module):
    """Shared per-point MLP + max and mean pooling: (B, P, 3) normalised points -> (B, feat)."""

    def __init__(self, feat: int = 128, hidden: int = 64):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(3, hidden), nn.ReLU(), nn.Linear(hidden, 2 * hidden), nn.ReLU(),
                                 nn.Linear(2 * hidden, feat))
        self.out = nn.Sequential(nn.Linear(2 * feat, feat), nn.ReLU(), nn.Linear(feat, feat))

    def forward(self, pts: torch.Tensor) -> torch.Tensor:
        h = self.mlp(pts)
        return self.out(torch.cat([h.max(1).values, h.mean(1)], -1))


class FiLMBlock(nn.Module):
    def __init__(self, width: int, cond: int):
        super().__init__()
        self.norm = nn.LayerNorm(width)
        self.lin1 = nn.Linear(width, width)
        self.lin2 = nn.Linear(width, width)
        self.film = nn.Linear(cond, 2 * width)

    def forward(self, h, c):
        s, b = self.film(c).chunk(2, -1)
        y = self.norm(h) * (1 + s) + b
        y = self.lin2(torch.nn.functional.silu(self.lin1(torch.nn.functional.silu(y))))
        return h + y


class Denoiser(nn.Module):
    """eps_theta(x, t, cond): x (B, d), t (B,) in [0, 1], cond (B, c) -> (B, d)."""

    def __init__(self, dim: int, cond_dim: int, width: int = 256, depth: int = 4, temb: int = 64):
        super().__init__()
        self.dim, self.cond_dim, self.temb = dim, cond_dim, temb
        self.inp = nn.Linear(dim, width)
        cdim = cond_dim + temb
        self.cond_mlp = nn.Sequential(nn.Linear(cdim, width), nn.SiLU(), nn.Linear(width, width))
        self.blocks = nn.ModuleList([FiLMBlock(width, width) for _ in range(depth)])
        self.out = nn.Sequential(nn.LayerNorm(width), nn.Linear(width, dim))

    def forward(self, x, t, cond):
        c = self.cond_mlp(torch.cat([cond, time_embedding(t, self.temb)], -1))
        h = self.inp(x)
        for blk in self.blocks:
            h = blk(h, c)
        return self.out(h)


#: conditioning input of each kind: its dimension
CONDITIONS = {"none": 0, "language": 384, "goal": 3}


class GraspDiffusionModel(nn.Module):
    """Cloud encoder + denoiser over 9-D grasps in the object-centric normalised frame, with an
    optional extra condition (``condition`` one of CONDITIONS; see the module docstring)."""

    def __init__(self, dim: int = 9, feat: int = 128, width: int = 256, depth: int = 4, condition: str = "none"):
        super().__init__()
        if condition not in CONDITIONS:
            raise ValueError(f"condition: {condition!r} is not one of {tuple(CONDITIONS)}")
        self.config = dict(dim=dim, feat=feat, width=width, depth=depth)
        if condition != "none":   # unconditional checkpoints keep their config unchanged
            self.config["condition"] = condition
        self.condition = condition
        self.cond_dim = CONDITIONS[condition]
        self.encoder = PointNetEncoder(feat)
        self.denoiser = Denoiser(dim, feat, width, depth)
        if self.cond_dim:
            self.cond_embed = nn.Sequential(nn.Linear(self.cond_dim, feat), nn.SiLU(), nn.Linear(feat, feat))
            nn.init.zeros_(self.cond_embed[-1].weight)
            nn.init.zeros_(self.cond_embed[-1].bias)

    def encode(self, pts: torch.Tensor, cond: torch.Tensor | None = None, repeats: int = 1) -> torch.Tensor:
        """pts (B, P, 3) normalised clouds, cond (B * repeats, cond_dim) or None -> (B * repeats, feat):
        each cloud's feature repeated for its ``repeats`` grasps, plus each grasp's condition."""
        f = self.encoder(pts)
        if repeats != 1:
            f = f.repeat_interleave(repeats, 0)
        if self.cond_dim:
            if cond is None or cond.shape[-1] != self.cond_dim:
                raise ValueError(f"condition: this {self.condition!r} model needs a ({self.cond_dim},) condition vector, "
                                 f"got {None if cond is None else tuple(cond.shape)}")
            f = f + self.cond_embed(cond)
        return f

    def forward(self, x, t, cond_feat):
        return self.denoiser(x, t, cond_feat)
