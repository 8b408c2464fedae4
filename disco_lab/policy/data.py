"""Push-T demonstrations from the scripted expert: LEFT / RIGHT detours (the paper's seen tasks).

Episode k uses the train seed k and the side SEEN[k % 2]. The file ``demos.npz`` (compressed) holds
the episodes concatenated: obs (S, 5), actions (S, 2), contacts (S,), episode_ends (E,) (exclusive
end index of each episode), and per episode seeds (E,), sides (E,) str, success (E,) bool,
coverage (E,). ``manifest.json`` records the command, seed, count and the expert's success rate.
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from disco_lab.envs import pusht as pt
from disco_lab.envs import pusht_expert as ex

from . import split_seeds


def generate_pusht(episodes: int, seed: int = 0, out_dir: str = "data/pusht", progress: bool = True,
                   max_seconds: float | None = None, command: str | None = None) -> dict:
    """Run the expert for ``episodes`` episodes from train seed ``seed`` on, write demos.npz and
    manifest.json into ``out_dir``; stop early (and say so in the manifest) after ``max_seconds``.
    Returns the manifest."""
    if episodes <= 0:
        raise ValueError(f"episodes: must be positive, got {episodes}")
    os.makedirs(out_dir, exist_ok=True)
    env, sim = pt.PushT(), pt.PushT()
    t0 = time.monotonic()
    eps, meta = [], []
    for k, s in enumerate(split_seeds("train", episodes, seed)):
        side = pt.SEEN[k % 2]
        ep = ex.run_episode(env, sim, s, side)
        eps.append(ep)
        meta.append((s, side, ep.success, ep.coverage))
        if progress:
            done = sum(m[2] for m in meta)
            print(f"pusht data {k + 1}/{episodes} seed {s} {side} steps {len(ep.actions)} coverage {ep.coverage:.3f} "
                  f"success {done}/{k + 1} {time.monotonic() - t0:.0f}s", file=sys.stderr, flush=True)
        if max_seconds is not None and time.monotonic() - t0 > max_seconds:
            break
        if k % 10 == 9:
            _write(out_dir, eps, meta)
    _write(out_dir, eps, meta)
    manifest = {"command": command or f"generate_pusht(episodes={episodes}, seed={seed})", "seed": seed,
                "requested": episodes, "count": len(eps), "successes": int(sum(m[2] for m in meta)),
                "sides": list(pt.SEEN), "seconds": round(time.monotonic() - t0, 1), "file": "demos.npz",
                "expert": "disco_lab.envs.pusht_expert (push primitives simulated with gym-pusht's physics)"}
    with open(os.path.join(out_dir, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    return manifest


def _write(out_dir: str, eps: list, meta: list) -> None:
    ends = np.cumsum([len(e.actions) for e in eps])
    np.savez_compressed(os.path.join(out_dir, "demos.npz"),
                        obs=np.concatenate([np.array(e.obs) for e in eps]).astype(np.float32),
                        actions=np.concatenate([np.array(e.actions) for e in eps]).astype(np.float32),
                        contacts=np.concatenate([np.array(e.contacts) for e in eps]).astype(np.int16),
                        episode_ends=ends, seeds=np.array([m[0] for m in meta]),
                        sides=np.array([m[1] for m in meta]), success=np.array([m[2] for m in meta]),
                        coverage=np.array([m[3] for m in meta]))


#: episodes kept for training: the env's success is coverage > 0.95; the expert's near misses (it
#: stops when no planned push improves the pose) are good pushing behaviour and are kept too
MIN_COVERAGE = 0.9


def load_pusht(path: str = "data/pusht/demos.npz", min_coverage: float = MIN_COVERAGE) -> list:
    """[(obs (T, 5), actions (T, 2), side)] per episode whose final coverage is >= min_coverage."""
    z = np.load(path)
    starts = np.concatenate([[0], z["episode_ends"][:-1]])
    out = []
    for k, (a, b) in enumerate(zip(starts, z["episode_ends"])):
        if z["coverage"][k] < min_coverage:
            continue
        out.append((z["obs"][a:b].astype(np.float64), z["actions"][a:b].astype(np.float64), str(z["sides"][k])))
    return out


def run(args) -> int:
    """`disco data generate --env pusht`: the expert's demonstrations into --out."""
    from disco_lab.report import command_line

    manifest = generate_pusht(args.episodes, args.seed, args.out, progress=not args.no_progress,
                              max_seconds=60.0 * args.max_minutes if args.max_minutes > 0 else None,
                              command=command_line("disco data generate", args))
    print(json.dumps(manifest, indent=1))
    return 0
