"""Push-T evaluation of one unconditioned diffusion policy under three methods: none, vanilla, DISCO.

Per trial: the env is reset from a seed of the chosen split; the task's keyframe is its side point
(block start + 100 px toward the named side: a geometric stand-in for the paper's VLM reasoner,
which is not built for Push-T yet) optionally perturbed by Gaussian noise; it constrains the pusher
target (action dims 0, 1) at the steps after the first T_o + T_a - 1 of every predicted sequence
(the paper's temporal mask) until the pusher comes within ``radius`` px of it (keyframe switching),
then the policy runs unconditioned. Scored: the env's own success (coverage > 0.95 at any step) and
*instruction followed* (:func:`disco_lab.envs.pusht.instruction_followed`).
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
import torch

from disco_core import inpainting as ip
from disco_core.inpainting import trajectory as tr
from disco_core.policy import DiffusionPolicy, ObsHistory
from disco_lab.envs import pusht as pt

from . import split_seeds
from .train import pusht_features

METHODS = ("none", "vanilla", "disco")
#: the published Push-T fork's switching radius (stack notes); gamma chosen on validation seeds
SWITCH_RADIUS = 10.0
GAMMA = 1.0
PAPER = {"disco": (0.87, 0.94), "vanilla": (0.82, 0.89), "none": (0.54, None)}   # seen / unseen success


@dataclass
class Trial:
    seed: int
    side: str
    method: str
    success: bool
    followed: bool
    coverage: float
    steps: int
    path: np.ndarray          # (T, 2) pusher positions
    keyframe: np.ndarray      # (2,)
    released_at: int          # step the keyframe was released (-1: never)
    plan_seconds: float       # summed over the trial's re-plans
    chunks: int               # re-plans


def _hook(pol: DiffusionPolicy, method: str, key_xy, gamma: float, generator):
    """The inpainting hook for one re-plan toward key_xy (2,) px, or None (unconditioned)."""
    if method == "none" or key_xy is None:
        return None
    c = pol.cfg
    steps = tr.keyframe_steps(c.n_obs, c.n_action, c.horizon)
    target, mask = tr.TrajectoryKeyframe(point=tuple(key_xy), dims=(0, 1), steps=steps).dense(c.horizon, c.action_dim)
    key = pol.model_actions(target)
    cfg = ip.InpaintConfig(mode=method, gamma=gamma)
    return tr.TrajectoryInpaintHook(cfg, key, torch.as_tensor(mask), generator=generator)


def run_trial(pol: DiffusionPolicy, env: pt.PushT, seed: int, side: str, method: str, gamma: float = GAMMA,
              radius: float = SWITCH_RADIUS, key_noise: float = 0.0, max_steps: int = pt.MAX_STEPS) -> Trial:
    """One closed-loop receding-horizon rollout (Algorithm 1 with keyframe switching)."""
    if method not in METHODS:
        raise ValueError(f"method: {method!r} is not one of {METHODS}")
    obs = env.reset(seed)
    rng = np.random.default_rng(seed + 7)
    key = pt.side_point(obs[2:4], side) + rng.normal(0.0, key_noise, 2)
    g = torch.Generator().manual_seed(seed)
    hist = ObsHistory(pol.cfg.n_obs)
    hist.push(pusht_features(obs))
    path, contacts, active, released = [obs[:2].copy()], [], 0, -1
    success, coverage, t_plan, steps, chunks = False, 0.0, 0.0, 0, 0
    while steps < max_steps and not success:
        chunks += 1
        t0 = time.perf_counter()
        hook = _hook(pol, method, tr.active_keyframe([key], active), gamma, g)
        chunk = pol.executed(pol.predict(hist.get()[None], hook=hook, generator=g))[0]
        t_plan += time.perf_counter() - t0
        for a in chunk:
            r = env.step(a)
            steps += 1
            hist.push(pusht_features(r.obs))
            path.append(r.obs[:2].copy())
            contacts.append(r.contacts)
            coverage, success = max(coverage, r.coverage), success or r.success
            new = tr.advance_keyframe([key], active, r.obs[:2], radius)
            if new != active:
                active, released = new, steps
            if success or steps >= max_steps:
                break
    P = np.array(path)
    followed = pt.instruction_followed(P[1:], contacts, obs[2:4], side)
    return Trial(seed, side, method, bool(success), followed, float(coverage), steps, P, key, released, t_plan, chunks)


def evaluate_pusht(policy: str = "models/pusht_policy/policy.pt", tasks=tuple(pt.SIDES), methods=METHODS,
                   trials: int = 10, split: str = "validation", gamma: float = GAMMA, radius: float = SWITCH_RADIUS,
                   key_noise: float = 0.0, out_dir: str = "results/pusht", progress: bool = True,
                   max_steps: int = pt.MAX_STEPS) -> dict:
    """trials per task x method on the split's first seeds (the same seeds for every method);
    writes pusht_eval.json and pusht_rollouts.png into out_dir and returns the result dict."""
    torch.set_num_threads(1)
    for t in tasks:
        pt.check_side(t)
    pol = DiffusionPolicy.load(policy)
    env = pt.PushT()
    seeds = split_seeds(split, trials)
    rows, examples, t0 = {}, {}, time.monotonic()
    for side in tasks:
        for m in methods:
            res = [run_trial(pol, env, s, side, m, gamma, radius, key_noise, max_steps) for s in seeds]
            examples[(side, m)] = res[:3]
            rows[f"{side}/{m}"] = _summary(res)
            if progress:
                r = rows[f"{side}/{m}"]
                print(f"pusht eval {side:5s} {m:7s} success {r['success']:.2f} followed {r['followed']:.2f} "
                      f"both {r['success_and_followed']:.2f} {time.monotonic() - t0:.0f}s", file=sys.stderr, flush=True)
    result = {"policy": policy, "split": split, "max_steps": max_steps, "seeds": [seeds[0], seeds[-1]], "trials": trials, "gamma": gamma,
              "radius": radius, "key_noise": key_noise, "rows": rows, "by_group": _groups(rows, tasks, methods),
              "paper_success_seen_unseen": PAPER, "seconds": round(time.monotonic() - t0, 1)}
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "pusht_eval.json"), "w") as f:
        json.dump(result, f, indent=1)
    plot_rollouts(env, examples, os.path.join(out_dir, "pusht_rollouts.png"))
    return result


def _summary(res: list) -> dict:
    n = len(res)
    return {"n": n, "success": sum(r.success for r in res) / n, "followed": sum(r.followed for r in res) / n,
            "success_and_followed": sum(r.success and r.followed for r in res) / n,
            "coverage_mean": float(np.mean([r.coverage for r in res])),
            "plan_seconds_per_chunk": float(sum(r.plan_seconds for r in res) / max(1, sum(r.chunks for r in res)))}


def _groups(rows: dict, tasks, methods) -> dict:
    """Seen (left, right) and unseen (top, down) means per method."""
    out = {}
    for m in methods:
        for name, group in (("seen", pt.SEEN), ("unseen", pt.UNSEEN)):
            keys = [f"{s}/{m}" for s in group if s in tasks]
            if keys:
                out[f"{name}/{m}"] = {k: float(np.mean([rows[x][k] for x in keys]))
                                      for k in ("success", "followed", "success_and_followed")}
    return out


def plot_rollouts(env: pt.PushT, examples: dict, path_png: str) -> None:
    """A grid task x method: the start scene, each example's pusher path, its keyframe (star)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({k[0] for k in examples}, key=list(pt.SIDES).index)
    methods = [m for m in METHODS if any(k[1] == m for k in examples)]
    fig, axes = plt.subplots(len(tasks), len(methods), figsize=(3 * len(methods), 3 * len(tasks)), squeeze=False)
    for i, side in enumerate(tasks):
        for j, m in enumerate(methods):
            ax, res = axes[i][j], examples[(side, m)]
            env.reset(res[0].seed)
            ax.imshow(env.render(), extent=(0, 512, 512, 0))
            for r, col in zip(res, ("tab:red", "tab:orange", "tab:purple")):
                ax.plot(r.path[:, 0], r.path[:, 1], color=col, lw=1.2)
                ax.plot(*r.keyframe, marker="*", ms=11, color=col, mec="k")
            ok = sum(r.success for r in res)
            fo = sum(r.followed for r in res)
            ax.set_title(f"{side} / {m}: success {ok}/{len(res)}, followed {fo}/{len(res)}", fontsize=7)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path_png, dpi=80)
    plt.close(fig)


def run(args) -> int:
    """`disco eval pusht`: the table on --split's seeds, JSON + PNG into --out."""
    try:
        out = evaluate_pusht(args.policy, tuple(args.tasks.split(",")), tuple(args.methods.split(",")), args.trials,
                             args.split, args.gamma, args.radius, args.key_noise, args.out, not args.no_progress)
    except ValueError as e:
        print(f"error: {e}")
        return 2
    print(json.dumps(out["by_group"], indent=1))
    return 0
