"""A 1-D temporal convolution U-Net denoiser for action sequences (the design of Chi et al. 2023,
"Diffusion Policy", written here on torch).

eps_theta(a_i, i, O): a noisy action sequence a_i (B, T, D), the diffusion level t = i / N (B,)
and a global condition (B, C) (the flattened, normalised observation history) -> eps (B, T, D).
Convolutions run over time (channels = action dimensions); every residual block is modulated by
FiLM (a per-channel scale and bias) computed from [time embedding, condition], so the observation
steers every resolution. The sampling loop of :mod:`.sampling` drives it exactly as it drives the
grasp FiLM-MLP of :mod:`.model`: one diffusion module, two denoisers.
"""
from __future__ import annotations

import torch
from torch import nn

from .model import time_embedding


def _groups(channels: int) -> int:
    """GroupNorm groups: 8 where the channel count allows it (as Chi et al.), else fewer."""
    for g in (8, 4, 2):
        if channels % g == 0:
            return g
    return 1


class ConvBlock(nn.Sequential):
    """Conv1d -> GroupNorm -> Mish over (B, C_in, T) -> (B, C_out, T); 'same' padding."""

    def __init__(self, c_in: int, c_out: int, kernel: int):
        super().__init__(nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2), nn.GroupNorm(_groups(c_out), c_out),
                         nn.Mish())


class FiLMResBlock(nn.Module):
    """Two conv blocks, the first modulated by FiLM from the condition: (B, C_in, T), (B, cond) -> (B, C_out, T)."""

    def __init__(self, c_in: int, c_out: int, cond: int, kernel: int = 5):
        super().__init__()
        self.conv1 = ConvBlock(c_in, c_out, kernel)
        self.conv2 = ConvBlock(c_out, c_out, kernel)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        scale, bias = self.film(c).unsqueeze(-1).chunk(2, 1)         # (B, C_out, 1) each
        h = self.conv1(x) * (1 + scale) + bias
        return self.conv2(h) + self.skip(x)


class TemporalUnet(nn.Module):
    """eps_theta(x (B, T, D), t (B,) in [0, 1], cond (B, C)) -> (B, T, D).

    ``down_dims`` are the channel widths per resolution; T halves at each level after the first,
    so T must be divisible by 2 ** (len(down_dims) - 1)."""

    def __init__(self, action_dim: int, cond_dim: int, down_dims=(64, 128, 256), kernel: int = 5, temb: int = 64):
        super().__init__()
        self.action_dim, self.cond_dim, self.temb = action_dim, cond_dim, temb
        self.down_dims = tuple(int(c) for c in down_dims)
        cdim = temb + cond_dim
        self.t_mlp = nn.Sequential(nn.Linear(temb, 4 * temb), nn.Mish(), nn.Linear(4 * temb, temb))
        widths = (action_dim,) + self.down_dims
        self.down = nn.ModuleList()
        for k, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
            last = k == len(self.down_dims) - 1
            self.down.append(nn.ModuleList([FiLMResBlock(a, b, cdim, kernel), FiLMResBlock(b, b, cdim, kernel),
                                            nn.Identity() if last else nn.Conv1d(b, b, 3, stride=2, padding=1)]))
        mid = self.down_dims[-1]
        self.mid = nn.ModuleList([FiLMResBlock(mid, mid, cdim, kernel), FiLMResBlock(mid, mid, cdim, kernel)])
        self.up = nn.ModuleList()
        rev = self.down_dims[::-1]
        for k, (a, b) in enumerate(zip(rev[:-1], rev[1:])):
            self.up.append(nn.ModuleList([FiLMResBlock(2 * a, b, cdim, kernel), FiLMResBlock(b, b, cdim, kernel),
                                          nn.ConvTranspose1d(b, b, 4, stride=2, padding=1)]))
        self.final = nn.Sequential(ConvBlock(self.down_dims[0], self.down_dims[0], kernel),
                                   nn.Conv1d(self.down_dims[0], action_dim, 1))

    def check_horizon(self, horizon: int) -> None:
        """ValueError naming ``horizon`` when the U-Net's down/up sampling cannot round-trip it."""
        f = 2 ** (len(self.down_dims) - 1)
        if horizon % f:
            raise ValueError(f"horizon: {horizon} is not divisible by {f} (2 ** (len(down_dims) - 1))")

    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        c = torch.cat([self.t_mlp(time_embedding(t, self.temb)), cond], -1)
        h = x.transpose(1, 2)                                            # (B, D, T): convolve over time
        skips = []
        for res1, res2, downsample in self.down:
            h = res2(res1(h, c), c)
            skips.append(h)
            h = downsample(h)
        for res in self.mid:
            h = res(h, c)
        for res1, res2, upsample in self.up:
            h = res2(res1(torch.cat([h, skips.pop()], 1), c), c)
            h = upsample(h)
        return self.final(h).transpose(1, 2)
