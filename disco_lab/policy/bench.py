"""`disco bench policy`: the time of one action chunk (one re-plan) on one core, none / vanilla /
DISCO in one process, on the same observations and seeds."""
from __future__ import annotations

import json
import sys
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


if __name__ == "__main__":   # pragma: no cover - the lead wires `disco bench policy`
    print(json.dumps(bench_policy(repeats=int(sys.argv[1]) if len(sys.argv) > 1 else 20), indent=1))
