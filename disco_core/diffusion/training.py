"""Epsilon-prediction training (Ho et al. 2020, L_simple) for the denoisers of :mod:`.model`."""
from __future__ import annotations

import torch

from .schedule import Schedule


def ddpm_loss(eps_fn, schedule: Schedule, x0: torch.Tensor, generator=None) -> torch.Tensor:
    """E_{i, eps} || eps - eps_theta(sqrt(abar_i) x0 + sqrt(1 - abar_i) eps, i / N) ||^2; x0: (B, *S)
    (a grasp vector (B, d) or an action sequence (B, T, D))."""
    B = x0.shape[0]
    i = torch.randint(1, schedule.n + 1, (B,), generator=generator)
    eps = torch.randn(x0.shape, generator=generator, dtype=x0.dtype)
    xi = schedule.q_sample(x0, i, eps)
    pred = eps_fn(xi, i.to(x0.dtype) / schedule.n)
    return ((pred - eps) ** 2).mean()


@torch.no_grad()
def denoising_score(eps_fn, schedule: Schedule, x0: torch.Tensor, levels=(0.1, 0.2, 0.35, 0.5), seed: int = 0) -> torch.Tensor:
    """A likelihood proxy per sample (higher = more typical of the training data): minus the mean
    denoising error at a few fixed noise levels (fractions of N) with fixed noise. (B, d) -> (B,)."""
    g = torch.Generator().manual_seed(seed)
    errs = []
    for f in levels:
        i = max(1, int(round(f * schedule.n)))
        eps = torch.randn(x0.shape, generator=g, dtype=x0.dtype)
        xi = schedule.q_sample(x0, torch.full((x0.shape[0],), i), eps)
        pred = eps_fn(xi, torch.full((x0.shape[0],), i / schedule.n, dtype=x0.dtype))
        errs.append(((pred - eps) ** 2).mean(-1))
    return -torch.stack(errs, 0).mean(0)
