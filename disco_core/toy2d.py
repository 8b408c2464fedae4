"""A 2-D toy diffusion policy steered by keyframe inpainting (the paper's trajectory case).

World: a point agent starts near (-1, 0) and must reach the goal (1, 0) around a disk obstacle at
the origin. Demonstrations detour on the LEFT of the obstacle (y > 0 while travelling +x) or on
its RIGHT (y < 0), peaking at |y| ~ 0.5-0.65. The policy is a diffusion model of the next T_p
positions given the last T_o positions, run receding-horizon (execute T_a, re-plan).

Keyframes steer it through inpainting with the temporal mask of the paper: the first
T_o + T_a - 1 predicted steps are free (mask 0), the rest are set to the keyframe (mask 1). A
keyframe outside the demonstrations (e.g. "top" (0, 0.95), above every left detour) pulls
`vanilla` inpainting off the data, while `disco` bounds each step's NLL excess (Eqs. 11-12) and
so keeps the plan near the data: it picks the matching detour and still reaches the goal. With
several keyframes the current one is switched to the next once it is reached (closer than
``reach_tol``) or the plan stalls (two consecutive executed actions almost unchanged).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from . import inpainting as ip
from .diffusion.model import Denoiser
from .diffusion.sampling import sample
from .diffusion.schedule import Schedule
from .diffusion.training import ddpm_loss

START = np.array([-1.0, 0.0])
GOAL = np.array([1.0, 0.0])
OBSTACLE = (np.array([0.0, 0.0]), 0.3)
SCALE = 1.2                      # positions are divided by this inside the model
KEYFRAMES = {"top": (0.0, 0.95), "bottom": (0.0, -0.95)}   # unseen: above/below every demo


@dataclass
class ToyConfig:
    T_o: int = 2
    T_p: int = 16
    T_a: int = 8
    step: float = 0.06           # path length per time step of the demonstrations
    n_diffusion: int = 30
    width: int = 128
    depth: int = 3


def demo_path(side: int, rng: np.random.Generator, cfg: ToyConfig) -> np.ndarray:
    """One demonstration (T, 2): start -> detour waypoint (0, side * h) -> goal, constant speed."""
    h = rng.uniform(0.5, 0.65)
    s0 = START + rng.normal(0, 0.03, 2)
    # a smooth quadratic Bezier through the waypoint
    P1 = np.array([0.0, side * 2 * h])          # control point: the curve passes y = h at x = 0
    u = np.linspace(0, 1, 400)[:, None]
    curve = (1 - u) ** 2 * s0 + 2 * (1 - u) * u * P1 + u**2 * GOAL
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    arc = np.concatenate([[0], np.cumsum(seg)])
    n = int(arc[-1] / cfg.step) + 1
    at = np.linspace(0, arc[-1], n)
    return np.stack([np.interp(at, arc, curve[:, k]) for k in range(2)], 1)


def make_dataset(n_demos: int, cfg: ToyConfig, seed: int = 0):
    """(obs (M, 2 T_o), act (M, 2 T_p)) pairs from left/right demos, normalised by SCALE."""
    rng = np.random.default_rng(seed)
    obs, act = [], []
    for k in range(n_demos):
        p = demo_path(1 if k % 2 == 0 else -1, rng, cfg)
        pad = np.concatenate([np.repeat(p[:1], cfg.T_o - 1, 0), p, np.repeat(p[-1:], cfg.T_p, 0)])
        for t in range(len(p)):
            o = pad[t: t + cfg.T_o]                                   # last T_o positions
            a = pad[t + cfg.T_o: t + cfg.T_o + cfg.T_p]               # next T_p positions
            obs.append(o.reshape(-1))
            act.append(a.reshape(-1))
    return (torch.tensor(np.array(obs) / SCALE, dtype=torch.float32),
            torch.tensor(np.array(act) / SCALE, dtype=torch.float32))


@dataclass
class ToyPolicy:
    cfg: ToyConfig
    net: Denoiser
    schedule: Schedule

    def eps_fn(self, obs: torch.Tensor):
        return lambda x, t: self.net(x, t, obs.expand(x.shape[0], -1))


def train_policy(cfg: ToyConfig = ToyConfig(), n_demos: int = 40, iters: int = 3000, batch: int = 256,
                 seed: int = 0, lr: float = 2e-3, log=None) -> ToyPolicy:
    torch.manual_seed(seed)
    obs, act = make_dataset(n_demos, cfg, seed)
    net = Denoiser(2 * cfg.T_p, 2 * cfg.T_o, cfg.width, cfg.depth)
    sched = Schedule.make(cfg.n_diffusion)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-5)
    lr_sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, iters)
    g = torch.Generator().manual_seed(seed)
    for it in range(iters):
        idx = torch.randint(0, obs.shape[0], (batch,), generator=g)
        o = obs[idx]
        loss = ddpm_loss(lambda x, t: net(x, t, o), sched, act[idx], generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
        lr_sched.step()
        if log is not None and (it % 500 == 0 or it == iters - 1):
            log(f"toy it {it} loss {loss.item():.4f}")
    net.eval()
    return ToyPolicy(cfg, net, sched)


def temporal_mask(cfg: ToyConfig) -> torch.Tensor:
    """(2 T_p,) bool: 0 for the first T_o + T_a - 1 predicted steps, 1 after (paper, Sec. IV-B)."""
    m = torch.zeros(cfg.T_p, 2, dtype=torch.bool)
    m[cfg.T_o + cfg.T_a - 1:] = True
    return m.reshape(-1)


@dataclass
class Rollout:
    path: np.ndarray                     # (T, 2)
    reached_goal: bool
    collided: bool
    keyframe_dist: list                  # min distance of the path to each keyframe
    switches: list = field(default_factory=list)   # time index where each keyframe was switched
    fallback_steps: int = 0


def rollout(policy: ToyPolicy, keyframes: list, mode: str = "disco", gamma: float = 1.0, bound: str = "excess",
            n_samples: int = 1, seed: int = 0, max_cycles: int = 10, reach_tol: float = 0.12,
            stall_tol: float = 0.01) -> Rollout:
    """Closed-loop receding-horizon rollout with keyframe switching (Algorithm 1)."""
    cfg = policy.cfg
    g = torch.Generator().manual_seed(seed)
    path = [START.copy(), START.copy()][: cfg.T_o]
    mask = temporal_mask(cfg)
    kf = [np.asarray(k, float) for k in keyframes]
    cur = 0
    switches = []
    fallback = 0
    done = False
    for _cycle in range(max_cycles):
        obs = torch.tensor(np.array(path[-cfg.T_o:]).reshape(1, -1) / SCALE, dtype=torch.float32)
        hook = None
        if mode != "none" and cur < len(kf):
            key = torch.tensor(np.tile(kf[cur] / SCALE, cfg.T_p), dtype=torch.float32)
            hook = ip.InpaintHook(ip.InpaintConfig(mode=mode, gamma=gamma, bound=bound), key, mask, generator=g)
        out = sample(policy.eps_fn(obs), policy.schedule, n_samples, 2 * cfg.T_p, generator=g, hook=hook,
                     clip_x0=1.5)
        if hook is not None:
            fallback += int(hook.fallback_steps.sum())
        plan = out.x0[0].numpy().reshape(cfg.T_p, 2) * SCALE
        executed = plan[: cfg.T_a]
        for p in executed:
            path.append(p)
            if cur < len(kf) and np.linalg.norm(p - kf[cur]) < reach_tol:
                switches.append(len(path) - 1)
                cur += 1
        if cur < len(kf):
            d_now = np.linalg.norm(executed - kf[cur], axis=1)
            stalled = np.linalg.norm(executed[-1] - executed[-2]) < stall_tol
            passed = d_now[-1] > d_now.min() + 1e-3 and len(path) > cfg.T_o + cfg.T_a
            if stalled or passed:
                # achieved as far as the bound allows: the plan stalls or has passed its closest
                # approach, so this cycle's plan no longer moves toward it -> next keyframe
                switches.append(len(path) - 1)
                cur += 1
        if np.linalg.norm(path[-1] - GOAL) < 0.1:
            done = True
            break
    P = np.array(path)
    collided = bool((np.linalg.norm(P - OBSTACLE[0], axis=1) < OBSTACLE[1]).any())
    kd = [float(np.linalg.norm(P - k, axis=1).min()) for k in kf]
    return Rollout(P, done, collided, kd, switches, fallback)


def plot_rollouts(policy: ToyPolicy, results: dict, path_png: str, n_demos: int = 20):
    """results: {title: (keyframes, [Rollout, ...])} -> one panel per title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(1)
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.6), squeeze=False)
    for ax, (title, (kfs, rolls)) in zip(axes[0], results.items()):
        for k in range(n_demos):
            d = demo_path(1 if k % 2 == 0 else -1, rng, policy.cfg)
            ax.plot(d[:, 0], d[:, 1], color="0.8", lw=0.8, zorder=1)
        ax.add_patch(plt.Circle(OBSTACLE[0], OBSTACLE[1], color="0.4", zorder=2))
        for r in rolls:
            ax.plot(r.path[:, 0], r.path[:, 1], lw=1.4, color="tab:red" if r.collided else "tab:blue", zorder=3)
        for k in kfs:
            ax.plot(*k, marker="*", ms=14, color="tab:orange", zorder=4)
        ax.plot(*GOAL, marker="s", color="tab:green", zorder=4)
        ok = sum(r.reached_goal and not r.collided for r in rolls)
        ax.set_title(f"{title}\nsuccess {ok}/{len(rolls)}", fontsize=9)
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.2, 1.2)
        ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def main(out_png: str = "docs/figures/toy2d.png", iters: int = 3000, seeds: int = 6) -> dict:
    """Train the toy policy, roll it out for none / vanilla / disco toward the unseen keyframes,
    print a table and save the PNG. ``python -m disco_core.toy2d [out.png]``."""
    import os

    torch.set_num_threads(1)
    pol = train_policy(iters=iters, log=print)
    rows, panels = {}, {}
    for mode, gamma in (("none", 0.0), ("vanilla", 0.0), ("disco", 0.1), ("disco", 1.0)):
        for name, kf in KEYFRAMES.items():
            rolls = [rollout(pol, [kf, tuple(GOAL)], mode=mode, gamma=gamma, seed=s) for s in range(seeds)]
            ok = sum(r.reached_goal and not r.collided for r in rolls)
            side = np.mean([np.sign(r.path[np.argmin(abs(r.path[:, 0])), 1]) == np.sign(kf[1]) for r in rolls])
            kd = float(np.mean([r.keyframe_dist[0] for r in rolls]))
            rows[(mode, gamma, name)] = (ok / seeds, side, kd)
            print(f"{mode:8s} gamma={gamma:<5} keyframe={name:6s} success={ok}/{seeds} "
                  f"side-matches-keyframe={side:.2f} min-dist-to-keyframe={kd:.3f}")
            if name == "top":
                panels[f"{mode}" + (f" gamma={gamma}" if mode == "disco" else "")] = ([kf, tuple(GOAL)], rolls)
    os.makedirs(os.path.dirname(out_png) or ".", exist_ok=True)
    plot_rollouts(pol, panels, out_png)
    print(f"wrote {out_png}")
    return rows


if __name__ == "__main__":  # pragma: no cover
    import sys

    main(*(sys.argv[1:2]))
