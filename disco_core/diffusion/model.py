"""Networks: a PointNet-style encoder of the object's partial cloud and a FiLM-MLP denoiser.

The denoiser predicts the noise eps_theta(x_i, i, cond) of a d-dimensional action (a 9-D grasp:
3 translation + 6D rotation, or a flattened toy trajectory). Language never enters it: the model
is unconditional over all successful grasps of an object, as DISCO's diffusion model is.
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


class GraspDiffusionModel(nn.Module):
    """Cloud encoder + denoiser over 9-D grasps in the object-centric normalised frame."""

    def __init__(self, dim: int = 9, feat: int = 128, width: int = 256, depth: int = 4):
        super().__init__()
        self.config = dict(dim=dim, feat=feat, width=width, depth=depth)
        self.encoder = PointNetEncoder(feat)
        self.denoiser = Denoiser(dim, feat, width, depth)

    def encode(self, pts: torch.Tensor) -> torch.Tensor:
        return self.encoder(pts)

    def forward(self, x, t, cond_feat):
        return self.denoiser(x, t, cond_feat)
