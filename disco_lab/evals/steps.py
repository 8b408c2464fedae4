"""`disco eval steps`: what fewer reverse diffusion steps and fewer samples cost, in one run.

For each number of reverse steps (strided DDIM-style below the model's 50, eta 1) and each number
of samples per request, on the validation instances (physics trials, as `disco eval sampler`):

- latency of one request (median over the held-out clouds, disco mode, ranking included);
- unconditional lift success (the first --trials grasps of each instance's request);
- success by the requested part: a keyframe at each part's centroid, disco mode; "lifted" and
  "lifted by the keyframe's part" of --trials unranked grasps per keyframe;
- "top-1": per keyframe and number of samples, the grasp the orchestrator's selection ranks first
  (`disco_core.selection`, without the executor's IK), the one the cell tries first.

Per-grasp success does not depend on the number of samples (they are independent draws); top-1 and
latency do. Writes the table, JSON (--out-json) and a PNG (--png).

    disco eval steps --steps 10,20,30,50 --samples 16,32,64,128 --out-json models/grasp_diffusion/eval_steps.json
"""
from __future__ import annotations


def _plot(path: str, rows: list) -> None:
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    steps = sorted({r["steps"] for r in rows})
    samples = sorted({r["samples"] for r in rows})
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    for key, label, ls in (("uncond_success", "unconditional lift", "-"), ("part_success", "keyframed lift", "--"),
                           ("part_match", "lifted by the keyframe's part", ":")):
        a1.plot(steps, [100 * next(r[key] for r in rows if r["steps"] == s) for s in steps], ls, marker="o", label=label)
    a1.set_xlabel("reverse steps")
    a1.set_ylabel("% of trialled grasps")
    a1.legend(fontsize=8)
    for n in samples:
        a2.plot(steps, [1000 * next(r["latency_s"] for r in rows if r["steps"] == s and r["samples"] == n)
                        for s in steps], marker="o", label=f"{n} samples")
    a2.set_xlabel("reverse steps")
    a2.set_ylabel("ms per request (disco, 1 thread)")
    a2.legend(fontsize=8)
    fig.suptitle("disco eval steps")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    import json
    import time

    import numpy as np
    import torch
    from tqdm import tqdm

    from disco_core.grasps import sampler as gs
    from disco_core.selection import select_candidates
    from disco_lab.evals.sampler import split_cases, trial_outcomes

    torch.set_num_threads(args.threads)
    s = gs.GraspSampler.load(args.model)
    steps = [int(x) for x in args.steps.split(",")]
    samples = sorted(int(x) for x in args.samples.split(","))
    cases = split_cases(args.data, "validation", args.instances)
    if not cases:
        print(f"error: no validation instances in {args.data}")
        return 1
    rng = np.random.default_rng(args.seed)
    t_start = time.time()
    rows = []
    for st in steps:
        uncond, lifted, part_ok, top1 = [], [], [], {n: [] for n in samples}
        lat = {n: [] for n in samples}
        jobs = [(c, j) for c in cases for j in range(len(c[1]["part_names"]))]
        for (r, z, runner) in tqdm(cases, desc=f"{st} steps: unconditional", unit="inst"):
            out = s.sample(z["cloud"], [], mode="none", n=args.trials, seed=args.seed + r["idx"], steps=st)
            uncond += [t[0] for t in trial_outcomes(runner, out, rng)]
        for (r, z, runner), j in tqdm(jobs, desc=f"{st} steps: keyframes", unit="part"):
            part = str(z["part_names"][j])
            kf = gs.KeyframeSpec(z["part_centroids"][j], (True, True, True), 0, part)
            seed = args.seed + 7 * r["idx"] + j
            # per-grasp rates: independent draws, unranked, all trialled
            out = s.sample(z["cloud"], [kf], mode="disco", n=args.trials, seed=seed, steps=st, rank=False)
            tr = trial_outcomes(runner, out, rng)
            lifted += [t[0] for t in tr]
            part_ok += [t[0] and t[1] == part for t in tr]
            for n in samples:
                t0 = time.perf_counter()
                out = s.sample(z["cloud"], [kf], mode="disco", n=n, seed=seed, steps=st)
                lat[n].append(time.perf_counter() - t0)
                # the grasp the cell tries first: the orchestrator's selection rank (no IK here)
                sel = select_candidates(out.T, out.widths, out.scores, out.dkey, table_height=0.0)
                top1[n].append(trial_outcomes(runner, out, rng, sel.order[:1])[0] if sel.order else (False, ""))
        for n in samples:
            rows.append(dict(steps=st, samples=n, latency_s=float(np.median(lat[n])),
                             uncond_success=float(np.mean(uncond)), part_success=float(np.mean(lifted)),
                             part_match=float(np.mean(part_ok)),
                             top1_success=float(np.mean([t[0] for t in top1[n]])),
                             top1_part_match=float(np.mean([t[0] and t[1] == str(jz[0][1]["part_names"][jz[1]])
                                                            for t, jz in zip(top1[n], jobs)])),
                             trials_per_grasp_rate=len(lifted), trials_uncond=len(uncond), trials_top1=len(top1[n])))
    res = dict(model=args.model, heldout_instances=len(cases), seconds=round(time.time() - t_start, 1),
               command="disco eval steps " + " ".join(f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                                                     if k not in ("_module", "command", "subcommand") and v != ""),
               rows=rows)
    print(f"\nvalidation instances: {len(cases)}; model {args.model}; {res['seconds']} s")
    print(f"{'steps':>5} {'samples':>7} {'ms':>7} {'uncond':>7} {'kf lift':>8} {'part':>6} {'top1':>6} {'top1 part':>9}")
    for r in rows:
        print(f"{r['steps']:>5} {r['samples']:>7} {1000 * r['latency_s']:>7.0f} {r['uncond_success']:>7.1%} "
              f"{r['part_success']:>8.1%} {r['part_match']:>6.1%} {r['top1_success']:>6.1%} {r['top1_part_match']:>9.1%}")
    print(f"(per-grasp rates over {rows[0]['trials_per_grasp_rate']} keyframed and {rows[0]['trials_uncond']} "
          f"unconditional trials per step count; top-1 over {rows[0]['trials_top1']})")
    if args.out_json:
        with open(args.out_json, "w") as f:
            json.dump(res, f, indent=1)
    if args.png:
        _plot(args.png, rows)
    return 0
