"""A diffusion policy over action sequences (Chi et al. 2023 design; paper Eq. 5 and Sec. IV-B).

At time t the policy sees the last ``n_obs`` observations O_t (n_obs, obs_dim) and samples a
sequence of ``horizon`` actions a (horizon, action_dim) with the reverse chain of
:mod:`disco_core.diffusion.sampling`. The sequence covers times t - n_obs + 1 .. t - n_obs + horizon
(Chi et al.'s convention), so the actions to execute now are a[n_obs - 1 : n_obs - 1 + n_action]
(receding horizon: execute n_action, observe, re-plan). Observations and actions are normalised
to [-1, 1] per dimension; the denoiser is the temporal U-Net with FiLM on the flattened
observation history; inference uses the EMA weights.

Keyframes enter only at sampling time through a step hook (:mod:`disco_core.inpainting.trajectory`),
which works in the normalised action space: :meth:`DiffusionPolicy.model_actions` maps a
keyframe from env units into it.
"""
from __future__ import annotations

import collections
import copy
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from ..diffusion.sampling import sample
from ..diffusion.schedule import Schedule
from ..diffusion.temporal_unet import TemporalUnet
from ..diffusion.training import ddpm_loss
from .normalize import Normalizer


@dataclass
class PolicyConfig:
    obs_dim: int
    action_dim: int
    n_obs: int = 2              # T_o
    horizon: int = 16           # T_p
    n_action: int = 8           # T_a
    n_diffusion: int = 100      # N of the DDPM schedule
    sample_steps: int = 16      # strided ancestral steps at inference (DDIM generalisation, eta = 1)
    schedule: str = "cosine"
    down_dims: tuple = (32, 64, 128)
    kernel: int = 5
    ema_decay: float = 0.995
    clip_x0: float = 1.0        # x0^ clipped to the normalised range while sampling
    extra: dict = field(default_factory=dict)   # free-form metadata (env, observation layout)

    def __post_init__(self):
        self.down_dims = tuple(int(c) for c in self.down_dims)
        for name in ("obs_dim", "action_dim", "n_obs", "horizon", "n_action", "n_diffusion", "sample_steps"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name}: must be a positive integer, got {getattr(self, name)!r}")
        if self.n_obs - 1 + self.n_action > self.horizon:
            raise ValueError(f"n_action: n_obs - 1 + n_action = {self.n_obs - 1 + self.n_action} exceeds "
                             f"horizon {self.horizon}")

    @property
    def first_executed(self) -> int:
        """Index in the predicted sequence of the action for the current time step (n_obs - 1)."""
        return self.n_obs - 1


class EMA:
    """Exponential moving average of a module's weights, decay warmed up as min(decay, (1 + k) / (10 + k))."""

    def __init__(self, model: torch.nn.Module, decay: float):
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.decay, self.updates = float(decay), 0

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for e, p in zip(self.model.parameters(), model.parameters()):
            e.mul_(d).add_(p.detach(), alpha=1 - d)
        for e, b in zip(self.model.buffers(), model.buffers()):
            e.copy_(b)


class DiffusionPolicy:
    """Training and receding-horizon inference of one diffusion policy (shapes in env units unless named _n)."""

    def __init__(self, cfg: PolicyConfig, obs_norm: Normalizer, act_norm: Normalizer):
        self.cfg, self.obs_norm, self.act_norm = cfg, obs_norm, act_norm
        self.net = TemporalUnet(cfg.action_dim, cfg.n_obs * cfg.obs_dim, cfg.down_dims, cfg.kernel)
        self.net.check_horizon(cfg.horizon)
        self.ema = EMA(self.net, cfg.ema_decay)
        self.schedule = Schedule.make(cfg.n_diffusion, cfg.schedule)

    # ---- training ------------------------------------------------------------------------
    def loss(self, obs_n: torch.Tensor, act_n: torch.Tensor, generator=None) -> torch.Tensor:
        """L_simple on a batch: obs_n (B, n_obs, obs_dim), act_n (B, horizon, action_dim), normalised."""
        cond = obs_n.reshape(obs_n.shape[0], -1)
        return ddpm_loss(lambda x, t: self.net(x, t, cond), self.schedule, act_n, generator=generator)

    # ---- inference -----------------------------------------------------------------------
    def model_actions(self, actions) -> torch.Tensor:
        """(..., action_dim) env units -> normalised float32 tensor (for keyframes)."""
        return torch.as_tensor(self.act_norm.normalize(np.asarray(actions, float)), dtype=torch.float32)

    @torch.no_grad()
    def predict(self, obs: np.ndarray, hook=None, generator: torch.Generator | None = None,
                steps: int | None = None) -> np.ndarray:
        """obs (B, n_obs, obs_dim) env units -> predicted sequences (B, horizon, action_dim) env units.

        hook: a step hook of :func:`disco_core.diffusion.sampling.sample` in normalised action space
        (the inpainting); None samples unconditioned."""
        obs = np.asarray(obs, float)
        c = self.cfg
        if obs.ndim != 3 or obs.shape[1:] != (c.n_obs, c.obs_dim) or not np.all(np.isfinite(obs)):
            raise ValueError(f"obs: need finite (B, {c.n_obs}, {c.obs_dim}), got shape {obs.shape}")
        cond = torch.as_tensor(self.obs_norm.normalize(obs), dtype=torch.float32).reshape(obs.shape[0], -1)
        net = self.ema.model
        out = sample(lambda x, t: net(x, t, cond), self.schedule, obs.shape[0], (c.horizon, c.action_dim),
                     steps=steps or c.sample_steps, generator=generator, hook=hook, clip_x0=c.clip_x0)
        return self.act_norm.unnormalize(out.x0.double().numpy())

    def executed(self, plan: np.ndarray) -> np.ndarray:
        """(B, horizon, D) -> (B, n_action, D): the actions executed before re-planning."""
        s = self.cfg.first_executed
        return plan[:, s: s + self.cfg.n_action]

    # ---- persistence ---------------------------------------------------------------------
    def state(self, half: bool = True) -> dict:
        """Config, normalisers and the EMA weights (float16 with ``half``: the committed checkpoint)."""
        w = {k: (v.half() if half and v.is_floating_point() else v) for k, v in self.ema.model.state_dict().items()}
        return {"config": asdict(self.cfg), "obs_norm": self.obs_norm.state(), "act_norm": self.act_norm.state(),
                "ema": w}

    def save(self, path: str, half: bool = True) -> None:
        torch.save(self.state(half), path)

    @staticmethod
    def load(path: str) -> "DiffusionPolicy":
        st = torch.load(path, map_location="cpu", weights_only=True)
        pol = DiffusionPolicy(PolicyConfig(**st["config"]), Normalizer.from_state(st["obs_norm"]),
                              Normalizer.from_state(st["act_norm"]))
        w = {k: v.float() if v.is_floating_point() else v for k, v in st["ema"].items()}
        pol.ema.model.load_state_dict(w)
        pol.net.load_state_dict(w)
        return pol


class ObsHistory:
    """The last n_obs observations; before n_obs arrived, the first is repeated (Chi et al.'s padding)."""

    def __init__(self, n_obs: int):
        self.buf = collections.deque(maxlen=int(n_obs))

    def push(self, obs: np.ndarray) -> None:
        obs = np.asarray(obs, float)
        if not self.buf:
            self.buf.extend([obs] * self.buf.maxlen)
        else:
            self.buf.append(obs)

    def get(self) -> np.ndarray:
        """(n_obs, obs_dim); ValueError before the first push."""
        if not self.buf:
            raise ValueError("obs: no observation pushed yet")
        return np.stack(list(self.buf), 0)
