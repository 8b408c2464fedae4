"""Reverse diffusion that exposes, at every step i -> i_prev, the step Gaussian
q_{i_prev} = N(mu_theta, Sigma_theta) and the model's ancestral sample a~ = mu + sigma z.

Eq. 4 (DDPM reverse chain) with the DDIM generalisation for strided / fewer-step sampling:
    x0^ = (x_i - sqrt(1 - abar_i) eps) / sqrt(abar_i)
    sigma^2 = eta^2 (1 - abar_prev) / (1 - abar_i) (1 - abar_i / abar_prev)
    mu = sqrt(abar_prev) x0^ + sqrt(1 - abar_prev - sigma^2) eps
eta = 1 with every step is DDPM with the posterior variance beta~_i; eta = 1 with a stride is
ancestral sampling on the strided chain. Sigma_theta = sigma^2 I. On the last step (to i = 0) no
noise is drawn (a~ = mu) and Sigma is reported as beta_1 I (Ho et al.'s sigma_1^2), so a bound that
scales with Sigma stays meaningful there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import torch

from .schedule import Schedule


@dataclass
class StepInfo:
    """One reverse step. ``S`` is the shape of one sample: (d,) for a grasp vector, (T, D) for an
    action sequence of a diffusion policy."""

    i: int                  # current level
    i_prev: int             # level produced by this step
    k: int                  # 0-based index of the step in the chain
    n_steps: int            # number of reverse steps in the chain
    mu: torch.Tensor        # (B, *S) mu_theta
    var: torch.Tensor       # (B, 1) for S = (d,), (B, 1, 1) for S = (T, D): Sigma_theta is isotropic
    a_tilde: torch.Tensor   # (B, *S) mu + sqrt(var) z (= mu on the last step)
    abar_prev: float        # alpha_bar_{i_prev}
    x0_hat: torch.Tensor    # (B, *S)


@dataclass
class SampleOutput:
    x0: torch.Tensor                                  # (B, *S)
    mus: list = field(default_factory=list)           # per step (B, *S), when record=True
    vars: list = field(default_factory=list)          # per step (B, 1, ...) as StepInfo.var
    steps: list = field(default_factory=list)         # (i, i_prev) pairs


def sample_shape(dim: int | Sequence[int]) -> tuple[int, ...]:
    """The shape S of one sample: an int d is (d,); a sequence (T, D) is kept. Bad input -> ValueError."""
    shape = (int(dim),) if isinstance(dim, (int, np.integer)) else tuple(int(k) for k in dim)
    if not shape or any(k <= 0 for k in shape):
        raise ValueError(f"dim: a sample shape needs positive sizes, got {dim!r}")
    return shape


@torch.no_grad()
def sample(eps_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], schedule: Schedule, n: int,
           dim: int | Sequence[int],
           steps: int | None = None, eta: float = 1.0, generator: torch.Generator | None = None,
           hook: Callable[[StepInfo], torch.Tensor] | None = None, x_T: torch.Tensor | None = None,
           clip_x0: float | None = None, record: bool = False, dtype=torch.float32, device="cpu") -> SampleOutput:
    """Run the reverse chain for n samples of shape S (``dim``: an int d or a shape such as (T, D)).

    Any denoiser serves: eps_fn(x (B, *S), t (B,) in (0, 1]) -> eps (B, *S) (the grasp FiLM-MLP, the
    policy's temporal U-Net). hook(StepInfo) -> a_{i_prev} (B, *S): the inpainting; None follows
    the model (a~). Returns the final x_0 and, with record, mu/Sigma per step."""
    pairs = schedule.steps(steps)
    N = schedule.n
    shape = sample_shape(dim)
    x = x_T if x_T is not None else torch.randn((n,) + shape, generator=generator, dtype=dtype, device=device)
    out = SampleOutput(x0=x, steps=pairs)
    beta1 = float(schedule.betas[0])
    for k, (i, ip) in enumerate(pairs):
        ab, abp = schedule.abar_at(i), schedule.abar_at(ip)
        t = torch.full((n,), i / N, dtype=dtype, device=device)
        eps = eps_fn(x, t)
        x0 = (x - math.sqrt(1 - ab) * eps) / math.sqrt(ab)
        if clip_x0 is not None:
            x0 = x0.clamp(-clip_x0, clip_x0)
            eps = (x - math.sqrt(ab) * x0) / math.sqrt(1 - ab)
        sigma2 = eta**2 * (1 - abp) / (1 - ab) * (1 - ab / abp) if ip > 0 else 0.0
        mu = math.sqrt(abp) * x0 + math.sqrt(max(1 - abp - sigma2, 0.0)) * eps
        if ip > 0:
            z = torch.randn(x.shape, generator=generator, dtype=dtype, device=device)
            a_t = mu + math.sqrt(sigma2) * z
            var_rep = max(sigma2, 1e-12)
        else:
            a_t = mu
            var_rep = beta1
        var = torch.full((n,) + (1,) * len(shape), var_rep, dtype=dtype, device=device)
        if record:
            out.mus.append(mu)
            out.vars.append(var)
        if hook is None:
            x = a_t
        else:
            x = hook(StepInfo(i, ip, k, len(pairs), mu, var, a_t, abp, x0))
    out.x0 = x
    return out
