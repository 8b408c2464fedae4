"""Keyframe inpainting of predicted action sequences (paper Sec. IV-B/C, Eqs. 6-12) and keyframe switching.

A sample here is a sequence a (T, D): T predicted steps of D action dimensions. A keyframe is a
target for chosen dimensions at chosen steps: a dense target (T, D) and a mask (T, D) over
time x dimensions (paper: the first T_o + T_a - 1 steps are free, the later ones carry the
keyframe). Per reverse step:

- ``vanilla``  a_{i-1} = m * a_known + (1 - m) * a~                          (Eq. 8)
- ``disco``    the masked entries, all steps of one sample together, solve    (Eqs. 11-12)
                   min sum_{m=1} (a - a_known)^2  s.t.  1/2 sum_{m=1} (a - c)^2 / sigma_i^2 <= gamma'
               i.e. the point nearest the keyframe in the ball of radius sigma_i sqrt(2 gamma')
               around the model's step (c = a~ by default, see :class:`InpaintConfig`); unmasked
               entries follow the model.

The solve is the grasp sampler's: (B, T, D) is flattened to (B, T * D) and handed to
:func:`disco_core.inpainting.inpaint_step` (closed form for the isotropic DDPM step, batched).

Keyframe switching (paper Sec. IV-B and appendix): an ordered list of keyframe points; the active
one is released once the agent comes within ``radius`` of it, then the next is active; with none
left the policy runs unconditioned. :func:`advance_keyframe` is that rule as a pure function.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from . import InpaintConfig, InpaintHook, InpaintResult, inpaint_step


@dataclass(frozen=True)
class TrajectoryKeyframe:
    """``point`` (len(dims),) at action dimensions ``dims`` for the sequence steps ``steps``."""

    point: tuple
    dims: tuple = (0, 1)
    steps: tuple = ()

    def dense(self, horizon: int, action_dim: int) -> tuple[np.ndarray, np.ndarray]:
        """-> (target (T, D) float, mask (T, D) bool); unmasked target entries are 0 (never used)."""
        point = np.asarray(self.point, float).reshape(-1)
        if point.size != len(self.dims) or not np.all(np.isfinite(point)):
            raise ValueError(f"point: need {len(self.dims)} finite values for dims {self.dims}, got {self.point!r}")
        if any(not 0 <= d < action_dim for d in self.dims):
            raise ValueError(f"dims: {self.dims} outside 0..{action_dim - 1}")
        if any(not 0 <= s < horizon for s in self.steps):
            raise ValueError(f"steps: {self.steps} outside 0..{horizon - 1}")
        target = np.zeros((horizon, action_dim))
        mask = np.zeros((horizon, action_dim), bool)
        for s in self.steps:
            target[s, list(self.dims)] = point
            mask[s, list(self.dims)] = True
        return target, mask


def keyframe_steps(n_obs: int, n_action: int, horizon: int) -> tuple:
    """The paper's temporal mask over steps: free for the first T_o + T_a - 1, keyframe after."""
    first = n_obs + n_action - 1
    if first >= horizon:
        raise ValueError(f"horizon: {horizon} leaves no step after the first T_o + T_a - 1 = {first}")
    return tuple(range(first, horizon))


def trajectory_inpaint_step(cfg: InpaintConfig, a_tilde: torch.Tensor, mu: torch.Tensor, var: torch.Tensor,
                            a_known: torch.Tensor, mask: torch.Tensor, gamma: float) -> InpaintResult:
    """One reverse step on sequences: a_tilde, mu, a_known (B, T, D); var (B, 1, 1) (isotropic Sigma_i)
    or (B, T, D); mask (T, D) or (B, T, D) bool. Returns InpaintResult with a (B, T, D)."""
    B, T, D = a_tilde.shape
    flat = lambda x: x.reshape(B, T * D)
    m = mask.to(torch.bool).expand(B, T, D)
    v = var.reshape(B, 1) if var.numel() == B else var.expand(B, T, D).reshape(B, T * D)
    res = inpaint_step(cfg, flat(a_tilde), flat(mu), v, flat(a_known), flat(m), gamma)
    return InpaintResult(res.a.reshape(B, T, D), res.fallback, res.active, res.stats)


class TrajectoryInpaintHook(InpaintHook):
    """:class:`disco_core.inpainting.InpaintHook` for sequence samples: key, mask (T, D) or (B, T, D)
    in the model's (normalised) action space. Each step flattens (B, T, D) to (B, T * D), applies the
    grasp hook's Eq. 9 known part and Eqs. 8 / 11-12 step, and restores the shape."""

    def __init__(self, cfg: InpaintConfig, key: torch.Tensor, mask: torch.Tensor, generator=None):
        self.seq_shape = tuple(key.shape[-2:])
        super().__init__(cfg, key.reshape(*key.shape[:-2], -1), mask.reshape(*mask.shape[:-2], -1), generator)

    def set_key(self, key: torch.Tensor, mask: torch.Tensor | None = None):
        """New key / mask (T, D) or (B, T, D): keyframe switching between re-plans keeps one hook."""
        super().set_key(key.reshape(*key.shape[:-2], -1), None if mask is None else mask.reshape(*mask.shape[:-2], -1))

    def __call__(self, info) -> torch.Tensor:
        B = info.a_tilde.shape[0]
        flat = dataclasses.replace(info, mu=info.mu.reshape(B, -1), a_tilde=info.a_tilde.reshape(B, -1),
                                   x0_hat=info.x0_hat.reshape(B, -1), var=info.var.reshape(B, 1))
        return super().__call__(flat).reshape((B,) + self.seq_shape)


# --------------------------------------------------------------------------------------------
# keyframe switching
# --------------------------------------------------------------------------------------------
def advance_keyframe(points: Sequence, active: int, agent: Sequence[float], radius: float) -> int:
    """The index of the active keyframe after the agent is at ``agent`` (2,).

    points (K, 2); active in 0..K (K: none left -> unconditioned). The active keyframe is released
    (active + 1) when the agent is within ``radius`` of it; one release per call, so the next
    keyframe becomes active and is checked at the next step."""
    pts = np.asarray(points, float).reshape(-1, 2)
    if not 0 <= active <= len(pts):
        raise ValueError(f"active: {active} outside 0..{len(pts)}")
    if active == len(pts):
        return active
    if np.linalg.norm(np.asarray(agent, float) - pts[active]) <= radius:
        return active + 1
    return active


def active_keyframe(points: Sequence, active: int):
    """(2,) point of the active keyframe, or None when all are released."""
    pts = np.asarray(points, float).reshape(-1, 2)
    return None if active >= len(pts) else pts[active]
