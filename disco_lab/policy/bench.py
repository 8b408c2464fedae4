"""`disco bench policy`: the time of one action chunk (one re-plan) on one core, none / vanilla /
DISCO in one process, on the same observations and seeds."""
from __future__ import annotations

import json
import time

import numpy as np
import torch

from disco_core.policy import DiffusionPolicy
from disco_lab.envs import pusht as pt

from . import split_seeds
from .evaluate import GAMMA, METHODS, _hook
from .train import pusht_features


def bench_policy(policy: str = "models/pusht_policy/policy.pt", repeats: int = 20, gamma: float = GAMMA) -> dict:
    """Median / p90 seconds per chunk per method over ``repeats`` validation starts (interleaved
    method order, so load drifts hit all alike), and each method's ratio to ``none``."""
    torch.set_num_threads(1)
    pol = DiffusionPolicy.load(policy)
    env = pt.PushT()
    times = {m: [] for m in METHODS}
    for k, seed in enumerate(split_seeds("validation", repeats)):
        obs = env.reset(seed)
        hist = np.repeat(pusht_features(obs)[None], pol.cfg.n_obs, 0)[None]
        key = pt.side_point(obs[2:4], pt.UNSEEN[k % 2])
        for m in (METHODS[k % 3:] + METHODS[:k % 3]):
            g = torch.Generator().manual_seed(seed)
            t0 = time.perf_counter()
            pol.predict(hist, hook=_hook(pol, m, key, gamma, g), generator=g)
            times[m].append(time.perf_counter() - t0)
    out = {m: {"median_s": float(np.median(v)), "p90_s": float(np.percentile(v, 90))} for m, v in times.items()}
    for m in METHODS:
        out[m]["ratio_to_none"] = out[m]["median_s"] / out["none"]["median_s"]
    out["chunk_covers_s"] = pol.cfg.n_action / 10.0          # gym-pusht steps at 10 Hz
    out["sample_steps"] = pol.cfg.sample_steps
    return out


def run(args) -> int:
    """`disco bench policy`: prints the figures (JSON with --json)."""
    fig = bench_policy(args.policy, args.repeats, args.gamma)
    if args.json:
        print(json.dumps(fig, indent=1))
        return 0
    print(f"one action chunk ({fig['chunk_covers_s']:.1f} s of the env at 10 Hz, {fig['sample_steps']} reverse steps), "
          f"one core, {args.repeats} validation starts:")
    for m in METHODS:
        print(f"  {m:8s} median {fig[m]['median_s'] * 1e3:6.1f} ms  p90 {fig[m]['p90_s'] * 1e3:6.1f} ms  "
              f"x{fig[m]['ratio_to_none']:.2f} of none")
    return 0
