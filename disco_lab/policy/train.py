"""Training of the Push-T diffusion policy (one unconditioned policy serves none, vanilla and DISCO).

Samples follow Chi et al.'s sequence sampler: for every step t of an episode, the observation window
t - n_obs + 1 .. t and the action window t - n_obs + 1 .. t - n_obs + horizon, padded with the
episode's first / last entries. Observations enter as features [agent xy, block xy, cos, sin of the
block angle] (6,) so the angle has no wrap-around.
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
import torch

from disco_core.policy import DiffusionPolicy, Normalizer, PolicyConfig

from .data import load_pusht

CONDITIONS = ("none",)        # language / goal: not built yet (docs/policy.md)


def pusht_features(obs: np.ndarray) -> np.ndarray:
    """(..., 5) gym-pusht state -> (..., 6) [agent x, y, block x, y, cos angle, sin angle]."""
    obs = np.asarray(obs, float)
    return np.concatenate([obs[..., :4], np.cos(obs[..., 4:5]), np.sin(obs[..., 4:5])], -1)


def windows(obs: np.ndarray, actions: np.ndarray, n_obs: int, horizon: int):
    """One episode obs (T, F), actions (T, 2) -> (obs windows (T, n_obs, F), action windows (T, horizon, 2))."""
    T = len(obs)
    o = np.concatenate([np.repeat(obs[:1], n_obs - 1, 0), obs])
    a = np.concatenate([np.repeat(actions[:1], n_obs - 1, 0), actions, np.repeat(actions[-1:], horizon, 0)])
    ow = np.stack([o[t: t + n_obs] for t in range(T)])
    aw = np.stack([a[t: t + horizon] for t in range(T)])
    return ow, aw


def dataset(episodes: list, cfg: PolicyConfig):
    """[(obs (T, 5), actions (T, 2), side)] -> (obs windows (M, n_obs, 6), action windows (M, horizon, 2))."""
    if not episodes:
        raise ValueError("episodes: no demonstrations to train on")
    parts = [windows(pusht_features(o), a, cfg.n_obs, cfg.horizon) for o, a, _ in episodes]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def train_pusht(data: str = "data/pusht/demos.npz", out_dir: str = "models/pusht_policy", condition: str = "none",
                max_seconds: float = 1500.0, max_iters: int = 200_000, batch: int = 64, lr: float = 1e-3,
                seed: int = 0, progress: bool = True, cfg: PolicyConfig | None = None) -> dict:
    """Train for at most ``max_seconds`` (one thread) / ``max_iters``; write policy.pt (EMA, float16),
    config.json and metrics.json into ``out_dir``. Returns the metrics."""
    if condition not in CONDITIONS:
        raise ValueError(f"condition: {condition!r} is not built yet (have {CONDITIONS})")
    torch.manual_seed(seed)
    cfg = cfg or PolicyConfig(obs_dim=6, action_dim=2, extra={"env": "pusht", "features": "agent xy, block xy, cos, sin"})
    eps = load_pusht(data)
    ow, aw = dataset(eps, cfg)
    pol = DiffusionPolicy(cfg, Normalizer.fit(ow), Normalizer.fit(aw))
    on = torch.as_tensor(pol.obs_norm.normalize(ow), dtype=torch.float32)
    an = torch.as_tensor(pol.act_norm.normalize(aw), dtype=torch.float32)
    opt = torch.optim.AdamW(pol.net.parameters(), lr=lr, weight_decay=1e-6)
    g = torch.Generator().manual_seed(seed)
    t0, curve, smooth, it = time.monotonic(), [], None, 0
    while it < max_iters and time.monotonic() - t0 < max_seconds:
        for group in opt.param_groups:   # cosine decay over the time budget (iterations are not known ahead)
            group["lr"] = lr * 0.5 * (1 + np.cos(np.pi * min(1.0, (time.monotonic() - t0) / max_seconds)))
        idx = torch.randint(0, len(on), (batch,), generator=g)
        loss = pol.loss(on[idx], an[idx], generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
        pol.ema.update(pol.net)
        smooth = loss.item() if smooth is None else 0.99 * smooth + 0.01 * loss.item()
        it += 1
        if it % 500 == 0:
            curve.append([it, round(time.monotonic() - t0, 1), round(smooth, 5)])
            if progress:
                print(f"pusht train it {it} loss {smooth:.4f} {time.monotonic() - t0:.0f}s", file=sys.stderr, flush=True)
    os.makedirs(out_dir, exist_ok=True)
    pol.save(os.path.join(out_dir, "policy.pt"))
    manifest = _data_manifest(data)
    metrics = {"condition": condition, "iters": it, "seconds": round(time.monotonic() - t0, 1), "batch": batch,
               "lr": lr, "seed": seed, "episodes": len(eps), "samples": int(len(on)), "final_loss": smooth,
               "curve": curve, "data": data, "data_seed": manifest.get("seed"), "data_count": manifest.get("count"),
               "parameters": int(sum(p.numel() for p in pol.net.parameters()))}
    with open(os.path.join(out_dir, "config.json"), "w") as f:
        json.dump(pol.state()["config"], f, indent=1)
    with open(os.path.join(out_dir, "metrics.json"), "w") as f:
        json.dump(metrics, f, indent=1)
    return metrics


def _data_manifest(data: str) -> dict:
    path = os.path.join(os.path.dirname(data), "manifest.json")
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def run(args) -> int:
    """`disco train --env pusht`: one policy per --condition into --out."""
    torch.set_num_threads(args.threads)
    try:
        metrics = train_pusht(args.data, args.out, args.condition, max_seconds=60.0 * args.minutes,
                              max_iters=args.iters, batch=args.batch, lr=args.lr, seed=args.seed)
    except ValueError as e:
        print(f"error: {e}")
        return 2
    print(json.dumps({k: v for k, v in metrics.items() if k != "curve"}, indent=1))
    return 0
