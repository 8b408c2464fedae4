"""Noise schedules (DDPM, Ho et al. 2020) and the strided step lists of DDIM-style sampling."""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass
class Schedule:
    """beta_1..beta_N and alpha_bar_i = prod_{s<=i} (1 - beta_s) (paper, Sec. Preliminaries).

    Index convention: tensors are 0-based over i = 1..N (``abar[i-1]`` is alpha_bar_i);
    :meth:`abar_at` takes i in 0..N with alpha_bar_0 = 1."""

    betas: torch.Tensor  # (N,) float64

    @staticmethod
    def make(n_steps: int = 50, kind: str = "cosine", beta_min: float = 1e-4, beta_max: float = 0.02) -> "Schedule":
        if kind == "linear":
            betas = torch.linspace(beta_min, beta_max * 1000.0 / n_steps, n_steps, dtype=torch.float64)
        elif kind == "cosine":  # Nichol & Dhariwal 2021
            s = 0.008
            t = torch.linspace(0, n_steps, n_steps + 1, dtype=torch.float64) / n_steps
            f = torch.cos((t + s) / (1 + s) * math.pi / 2) ** 2
            ab = f / f[0]
            betas = (1 - ab[1:] / ab[:-1]).clamp(1e-5, 0.999)
        else:
            raise ValueError(f"unknown schedule kind {kind!r}")
        return Schedule(betas)

    @property
    def n(self) -> int:
        return int(self.betas.numel())

    @property
    def abar(self) -> torch.Tensor:
        return torch.cumprod(1.0 - self.betas, 0)

    def abar_at(self, i: int) -> float:
        return 1.0 if i <= 0 else float(self.abar[i - 1])

    def q_sample(self, x0: torch.Tensor, i: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Forward process x_i = sqrt(abar_i) x0 + sqrt(1 - abar_i) eps; x0, eps: (B, *S); i: (B,) in 1..N."""
        ab = self.abar.to(x0.dtype)[i - 1].reshape((-1,) + (1,) * (x0.dim() - 1))
        return ab.sqrt() * x0 + (1 - ab).sqrt() * eps

    def steps(self, n_sample: int | None = None) -> list[tuple[int, int]]:
        """Reverse step pairs (i, i_prev), i from N down; n_sample < N strides them (DDIM)."""
        N = self.n
        k = N if not n_sample or n_sample >= N else int(n_sample)
        ts = sorted({int(round(x)) for x in torch.linspace(1, N, k).tolist()}, reverse=True)
        return [(t, ts[j + 1] if j + 1 < len(ts) else 0) for j, t in enumerate(ts)]
