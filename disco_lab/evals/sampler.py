"""disco eval sampler: physics evaluation of the grasp diffusion model on the instances of one split
(``--split validation``, the default, or ``test``).

1. unconditional samples: lift success rate (target >= 80 %);
2. keyframes at every part of every instance of the split (part centroid + Gaussian noise of 0 / 2 /
   5 cm) for none / vanilla / disco: lift success, the part actually grasped (part match =
   lifted AND held by the keyframe's part), D_key;
3. the gamma sweep of the paper's ablation (1e-5 .. 1e1) for both bound readings (excess, nll):
   condition satisfaction (part match) and lift success against gamma.
Writes a table to stdout, JSON to --out-json and PNGs to --fig-dir.
"""
from __future__ import annotations

from disco_lab import report as _report


def _plots(res, fig_dir):
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    os.makedirs(fig_dir, exist_ok=True)
    paths = []
    cond = res["conditioned"]
    if not cond:
        return _sweep_plot(res, fig_dir, paths)
    modes = sorted({r["mode"] for r in cond}, key=["none", "vanilla", "disco"].index)
    noises = sorted({r["noise_cm"] for r in cond})
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for ax, key, title in zip(axes, ("success", "part_match", "dkey_cm"),
                              ("lift success", "lifted by the keyframe's part", "D_key (cm)")):
        w = 0.8 / len(modes)
        for j, m in enumerate(modes):
            vals = [np.mean([r[key] for r in cond if r["mode"] == m and r["noise_cm"] == nz]) for nz in noises]
            ax.bar(np.arange(len(noises)) + j * w, vals, w, label=m)
        ax.set_xticks(np.arange(len(noises)) + w * (len(modes) - 1) / 2)
        ax.set_xticklabels([f"{nz:g} cm" for nz in noises])
        ax.set_xlabel("keyframe noise")
        ax.set_title(title, fontsize=10)
    axes[2].legend(fontsize=8, loc="upper left")
    fig.suptitle(f"{res.get('split', 'validation')} instances: {res['heldout_instances']}, unconditional success "
                 f"{res['unconditional']['success']:.0%}", fontsize=10)
    fig.tight_layout()
    p = os.path.join(fig_dir, "sampler_eval.png")
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return _sweep_plot(res, fig_dir, paths)


def _sweep_plot(res, fig_dir, paths):
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(fig_dir, exist_ok=True)
    if res.get("gamma_sweep"):
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True)
        for ax, bound in zip(axes, ("excess", "nll")):
            rows = [r for r in res["gamma_sweep"] if r["bound"] == bound]
            g = [r["gamma"] for r in rows]
            ax.semilogx(g, [r["part_match"] for r in rows], "o-", label="condition satisfied (lifted by keyframe part)")
            ax.semilogx(g, [r["success"] for r in rows], "s-", label="lift success")
            ax.semilogx(g, [r["frac_fallback_steps"] for r in rows], ":", color="0.5", label="fallback steps (frac)")
            ax.set_title(f"bound = {bound}", fontsize=10)
            ax.set_xlabel("gamma")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        p = os.path.join(fig_dir, "sampler_gamma_sweep.png")
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def split_cases(data: str, split: str = "validation", instances: int = 0, free_space: bool = False,
                protocol: str = "strict") -> list:
    """[(manifest record, shard arrays, GraspTrialRunner)] of the ``split`` instances of ``data``
    (validation or test; the first ``instances``, 0 = all), each object exactly as its grasps were
    labelled (pose included: its cloud was taken there); trials on the table or in free space,
    under ``protocol`` (sim_bridge.trial.PROTOCOLS).
    Shared with ``disco eval approach`` and ``disco eval steps``."""
    import os

    from disco_core.grasps import dataset as ds
    from disco_lab.data import shard_object
    from sim_bridge.trial import GraspTrialRunner

    held = ds.split_records(ds.load_manifest(data), split)
    held = held[:instances] if instances else held
    return [(r, z, GraspTrialRunner(shard_object(z), free_space=free_space, protocol=protocol))
            for r, z in ((r, ds.read_shard(os.path.join(data, r["file"]))) for r in held)]


def clustered_se(entries, key: str, n_trials: int) -> float:
    """Standard error, clustered by instance (disco_lab.stats), of the mean of ``key`` over
    ``entries`` (dicts with ``idx`` and ``key`` = a share of ``n_trials`` trials)."""
    from disco_lab.stats import cluster_counts, clustered_rate

    if not entries:
        return float("nan")
    recs = [dict(idx=e["idx"], ok=round(e[key] * n_trials), n=n_trials) for e in entries]
    return clustered_rate(cluster_counts(recs))["se"]


def trial_outcomes(runner, out, rng, idx=None) -> list:
    """Physics trials of the grasps ``out.T[idx]`` (a SampleResult): [(lifted, part held)]."""
    from disco_lab.data import part_label

    res = []
    for k in range(len(out.T)) if idx is None else idx:
        tr = runner.run(out.T[k], float(out.widths[k]), seed=int(rng.integers(1 << 30)))
        res.append((bool(tr.success), part_label(tr.parts_touched)))
    return res


def run(args) -> int:
    import json
    import time

    import numpy as np
    import torch
    from tqdm import tqdm

    from disco_core.grasps import sampler as gs

    torch.set_num_threads(args.threads)
    s = gs.GraspSampler.load(args.model)
    rng = np.random.default_rng(args.seed)
    noises = [float(x) for x in args.noise_cm.split(",")]
    modes = args.modes.split(",")
    gammas = [float(x) for x in args.gammas.split(",")]
    t0 = time.time()
    if args.protocol == "se3dif" and args.env != "free":
        print("error: --protocol se3dif: the se3dif evaluator is a free-space protocol; use --env free")
        return 1
    cases = split_cases(args.data, args.split, args.instances, free_space=args.env == "free", protocol=args.protocol)
    table = {} if args.table_z is None else dict(table_z=args.table_z)
    if not cases:
        print(f"error: no {args.split} instances in {args.data}")
        return 1

    def trials(runner, out, part=None):
        idx = range(len(out.T)) if not args.top_k else range(min(args.top_k, len(out.T)))
        tr = trial_outcomes(runner, out, rng, idx)
        ok = [t[0] for t in tr]
        pm = [t[0] and part is not None and t[1] == part for t in tr]
        return float(np.mean(ok)), float(np.mean(pm)), float(np.mean(out.dkey[list(idx)]))

    res = dict(model=args.model, env=args.env, split=args.split, protocol=args.protocol, instances=[r["idx"] for r, _, _ in cases],
               heldout_instances=len(cases), command=_report.command_line("disco eval sampler", args))
    # 1. unconditional
    unc = []
    for r, z, runner in tqdm([] if args.skip_cond else cases, desc="unconditional", unit="inst"):
        out = s.sample(z["cloud"], [], mode="none", n=args.uncond_samples, seed=args.seed + r["idx"], **table)
        unc.append(dict(idx=r["idx"], family=r["family"], success=trials(runner, out)[0]))
    res["unconditional"] = dict(success=float(np.mean([u["success"] for u in unc])) if unc else float("nan"),
                                per_instance=unc)
    fams = sorted({r["family"] for r, _, _ in cases})
    res["unconditional"]["per_family"] = {f: float(np.mean([u["success"] for u in unc if u["family"] == f]))
                                          for f in fams if unc}
    n_unc = min(args.top_k, args.uncond_samples) if args.top_k else args.uncond_samples
    n_cond = min(args.top_k, args.samples) if args.top_k else args.samples
    res["unconditional"]["se"] = clustered_se(unc, "success", n_unc)
    res["unconditional"]["per_family_se"] = {f: clustered_se([u for u in unc if u["family"] == f], "success", n_unc)
                                             for f in fams if unc}

    # 2. per-part keyframes, modes x noise
    cond = []
    jobs = [(c, j) for c in cases for j in range(len(c[1]["part_names"]))]
    for (r, z, runner), j in tqdm([] if args.skip_cond else jobs, desc="keyframes", unit="part"):
        part = str(z["part_names"][j])
        for nz in noises:
            kp = z["part_centroids"][j] + rng.normal(scale=nz / 100.0, size=3)
            kf = gs.KeyframeSpec(kp, (True, True, True), 0, part)
            for m in modes:
                out = s.sample(z["cloud"], [kf], mode=m, n=args.samples, seed=args.seed + 7 * r["idx"] + j, **table)
                suc, pm, dk = trials(runner, out, part)
                cond.append(dict(idx=r["idx"], family=r["family"], part=part, noise_cm=nz, mode=m,
                                 success=suc, part_match=pm, dkey_cm=100 * dk))
    res["conditioned"] = cond

    # 3. gamma sweep (disco), both bound readings
    sweep = []
    if not args.skip_sweep:
        for bound in ("excess", "nll"):
            for gm in tqdm(gammas, desc=f"gamma sweep ({bound})", unit="gamma"):
                acc = []
                fb = []
                for (r, z, runner), j in jobs:
                    part = str(z["part_names"][j])
                    kp = z["part_centroids"][j] + rng.normal(scale=args.sweep_noise_cm / 100.0, size=3)
                    kf = gs.KeyframeSpec(kp, (True, True, True), 0, part)
                    out = s.sample(z["cloud"], [kf], mode="disco", n=args.samples, gamma=gm, bound=bound, **table,
                                   seed=args.seed + 11 * r["idx"] + j)
                    acc.append(trials(runner, out, part))
                    fb.append(out.fallback_steps / (args.samples * len(s.schedule.steps(s.default_steps))))
                a = np.array(acc)
                ents = [dict(idx=r["idx"], success=t[0], part_match=t[1]) for ((r, _, _), _), t in zip(jobs, acc)]
                sweep.append(dict(bound=bound, gamma=gm, success=float(a[:, 0].mean()), part_match=float(a[:, 1].mean()),
                                  success_se=clustered_se(ents, "success", n_cond),
                                  part_match_se=clustered_se(ents, "part_match", n_cond),
                                  dkey_cm=float(100 * a[:, 2].mean()), frac_fallback_steps=float(np.mean(fb))))
    res["gamma_sweep"] = sweep
    res["seconds"] = round(time.time() - t0, 1)

    # table
    print(f"\n{args.split} instances: {len(cases)} ({', '.join(f'{f}' for f in fams)}); model {args.model}")
    print(f"unconditional lift success: {res['unconditional']['success']:.1%} "
          f"(± {res['unconditional']['se']:.1%} clustered by instance)  per family: "
          + ", ".join(f"{f} {v:.0%}" for f, v in res["unconditional"]["per_family"].items()))
    print(f"\n{'mode':8s} {'noise':>6s} {'success':>8s} {'part match':>11s} {'D_key cm':>9s}")
    summary = []
    for m in modes if cond else []:
        for nz in noises:
            rows = [c for c in cond if c["mode"] == m and c["noise_cm"] == nz]
            line = dict(mode=m, noise_cm=nz, success=float(np.mean([c["success"] for c in rows])),
                        part_match=float(np.mean([c["part_match"] for c in rows])),
                        dkey_cm=float(np.mean([c["dkey_cm"] for c in rows])),
                        success_se=clustered_se(rows, "success", n_cond), part_match_se=clustered_se(rows, "part_match", n_cond))
            summary.append(line)
            print(f"{m:8s} {nz:5.0f}  {line['success']:8.1%} {line['part_match']:11.1%} {line['dkey_cm']:9.2f}"
                  f"   (± {line['success_se']:.1%} / {line['part_match_se']:.1%} clustered by instance)")
    res["summary"] = summary
    if sweep:
        print(f"\ngamma sweep (disco, keyframe noise {args.sweep_noise_cm:g} cm)")
        print(f"{'bound':7s} {'gamma':>8s} {'success':>8s} {'part match':>11s} {'D_key cm':>9s} {'fallback':>9s}")
        for w in sweep:
            print(f"{w['bound']:7s} {w['gamma']:8.0e} {w['success']:8.1%} {w['part_match']:11.1%} {w['dkey_cm']:9.2f} "
                  f"{w['frac_fallback_steps']:9.1%}")
        best = max(sweep, key=lambda w: (w["part_match"], w["success"]))
        res["best_gamma"] = dict(bound=best["bound"], gamma=best["gamma"], part_match=best["part_match"])
        print(f"best conditional success (part match): bound={best['bound']} gamma={best['gamma']:g} "
              f"({best['part_match']:.1%})")
    if args.out_json:
        import os

        os.makedirs(os.path.dirname(args.out_json) or ".", exist_ok=True)
        with open(args.out_json, "w") as f:
            json.dump(res, f, indent=1)
        print(f"wrote {args.out_json}")
    for p in _plots(res, args.fig_dir):
        print(f"wrote {p}")
    print(f"{res['seconds']:.0f} s")
    return 0
