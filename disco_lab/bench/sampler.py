"""disco bench sampler: grasp sampling latency per mode and inpainting solve time vs CVXPY.

With --grid: the cost curve instead, disco latency over samples x reverse steps x torch threads
(medians of --repeats, interleaved so that a change of load hits every cell alike), as a table,
JSON and a PNG:

    disco bench sampler --grid --json --png docs/figures/bench_sampler_grid.png
"""
from __future__ import annotations


def grid(s, cloud, kf, args) -> dict:
    """{(samples, steps, threads): median seconds} of disco requests (ranking included)."""
    import itertools
    import statistics
    import time

    import torch

    cells = list(itertools.product([int(x) for x in args.grid_samples.split(",")],
                                   [int(x) for x in args.grid_steps.split(",")],
                                   [int(x) for x in args.grid_threads.split(",")]))
    ts = {c: [] for c in cells}
    for r in range(args.repeats):
        for n, st, th in cells:
            torch.set_num_threads(th)
            t0 = time.perf_counter()
            s.sample(cloud, [kf], mode="disco", n=n, seed=r, steps=st)
            ts[(n, st, th)].append(time.perf_counter() - t0)
    torch.set_num_threads(args.threads)
    return {c: statistics.median(v) for c, v in ts.items()}


def _grid_plot(path: str, lat: dict) -> None:
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    threads = sorted({c[2] for c in lat})
    fig, axes = plt.subplots(1, len(threads), figsize=(5 * len(threads), 3.6), sharey=True, squeeze=False)
    for ax, th in zip(axes[0], threads):
        for n in sorted({c[0] for c in lat}):
            steps = sorted({c[1] for c in lat})
            ax.plot(steps, [1000 * lat[(n, st, th)] for st in steps], marker="o", label=f"{n} samples")
        ax.set_title(f"{th} torch thread{'s' if th > 1 else ''}")
        ax.set_xlabel("reverse steps")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("ms per disco request (ranking included)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _cloud(args):
    import glob
    import os

    import numpy as np

    from disco_core.grasps import dataset as ds

    man = ds.load_manifest(args.data)
    for r in man.get("instances", []):
        if ds.split_name(r) == "validation":
            return ds.read_shard(os.path.join(args.data, r["file"]))["cloud"].astype(float), r["family"]
    files = sorted(glob.glob(os.path.join(args.data, "shards", "*.npz")))
    if files:
        return ds.read_shard(files[0])["cloud"].astype(float), "train-instance"
    rng = np.random.default_rng(0)
    phi = rng.uniform(0, 2 * np.pi, 600)
    return np.stack([0.5 + 0.04 * np.cos(phi), 0.04 * np.sin(phi), rng.uniform(0, 0.1, 600)], 1), "synthetic cylinder"


def run(args) -> int:
    import json
    import statistics
    import time

    import numpy as np
    import torch

    from disco_core import inpainting as ip
    from disco_core.grasps import sampler as gs

    torch.set_num_threads(args.threads)
    try:
        s = gs.GraspSampler.load(args.model)
    except Exception as e:
        print(f"error: --model {args.model}: {e}")
        return 1
    cloud, what = _cloud(args)
    kf = gs.KeyframeSpec(cloud.mean(0) + np.array([0.0, 0.03, 0.02]), (True, True, True), 0, "")
    steps = args.steps or None
    n = args.num_samples
    s.sample(cloud, [kf], mode="disco", n=n, seed=0)          # warm-up
    if args.grid:
        lat = grid(s, cloud, kf, args)
        if args.png:
            _grid_plot(args.png, lat)
        rows = [dict(samples=c[0], steps=c[1], threads=c[2], latency_median_s=round(v, 4)) for c, v in lat.items()]
        if args.json:
            print(json.dumps(dict(device="cpu", cloud=what, repeats=args.repeats, grid=rows), indent=1))
            return 0
        print(f"disco request latency (ms, median of {args.repeats}), cloud: {what}")
        threads = sorted({c[2] for c in lat})
        print(f"{'samples':>7} {'steps':>5} " + " ".join(f"{f'{th} thr':>8}" for th in threads))
        for n, st in sorted({(c[0], c[1]) for c in lat}):
            print(f"{n:>7} {st:>5} " + " ".join(f"{1000 * lat[(n, st, th)]:>8.1f}" for th in threads))
        return 0
    # modes interleaved round by round, so a change of load on shared cores hits all of them alike
    modes = ("none", "vanilla", "disco")
    ts = {m: [] for m in modes}
    ratio = []
    for r in range(args.repeats):
        for mode in modes:
            t0 = time.perf_counter()
            s.sample(cloud, [kf], mode=mode, n=n, seed=r, steps=steps, rank=False)
            ts[mode].append(time.perf_counter() - t0)
        ratio.append(ts["disco"][-1] / ts["none"][-1])
    lat = {m: statistics.median(v) for m, v in ts.items()}
    # with ranking (the node's path) for disco
    t_rank = statistics.median([(lambda t0: (s.sample(cloud, [kf], mode="disco", n=n, seed=r, steps=steps),
                                             time.perf_counter() - t0)[1])(time.perf_counter()) for r in range(3)])

    # inpainting solve per reverse step: ours (batched, exact) vs CVXPY per sample (published code's way)
    recorded = []
    orig = ip.inpaint_step

    def rec(cfg, a_t, mu, var, known, mask, gamma, linear=None):
        recorded.append((a_t.clone(), mu.clone(), var.clone(), known.clone(), mask.clone(),
                         torch.as_tensor(gamma).clone()))
        return orig(cfg, a_t, mu, var, known, mask, gamma, linear=linear)

    ip.inpaint_step = rec
    try:
        out = s.sample(cloud, [kf], mode="disco", n=n, seed=0, steps=steps, rank=False)
    finally:
        ip.inpaint_step = orig
    n_steps = len(recorded)
    ours_per_step = out.solve_seconds / max(n_steps, 1)
    pick = np.linspace(0, n_steps - 1, min(args.cvxpy_steps, n_steps)).round().astype(int)
    cfg = ip.InpaintConfig(mode="disco")
    t_cvx, solves, max_err = 0.0, 0, 0.0
    for k in pick:
        a_t, mu, var, known, mask, gam = recorded[k]
        B, d = a_t.shape
        a64 = a_t.double().numpy()
        budget = torch.as_tensor(gam, dtype=torch.float64).expand(B).numpy()
        t0 = time.perf_counter()
        ref, ok = ip.cvxpy_reference(known.double().numpy(), a64, var.double().expand(B, d).numpy(),
                                     mask.expand(B, d).numpy(), budget, a64.copy())
        t_cvx += time.perf_counter() - t0
        solves += B
        ours = orig(cfg, a_t.double(), mu.double(), var.double(), known.double(), mask, gam).a.numpy()
        max_err = max(max_err, float(np.abs(ours[ok] - ref[ok]).max()) if ok.any() else 0.0)
    cvx_per_step = t_cvx / max(len(pick), 1)

    # the hand screen (disco eval paper's --screen hand) on the same n grasps: its cost per request
    from disco_core.grasps.screen import HandSweepScreen
    from sim_bridge.trial import PREGRASP_DIST, approach_opening

    screen = HandSweepScreen(approach=PREGRASP_DIST)
    opening = [approach_opening(w) for w in out.widths]
    t_screen = []
    for _ in range(3):
        t0 = time.perf_counter()
        clear = screen.clear(out.T, opening, cloud)
        t_screen.append(time.perf_counter() - t0)
    t_screen = statistics.median(t_screen)
    res = dict(
        device="cpu", torch_threads=args.threads, num_samples=n, reverse_steps=n_steps, cloud=what,
        latency_median_s={k: round(v, 4) for k, v in lat.items()},
        latency_disco_with_ranking_s=round(t_rank, 4),
        disco_over_none=round(lat["disco"] / lat["none"], 3),
        disco_over_none_median_of_round_ratios=round(statistics.median(ratio), 3),
        vanilla_over_none=round(lat["vanilla"] / lat["none"], 3),
        inpaint_solve_per_step_s=dict(ours=ours_per_step, cvxpy_reference=cvx_per_step,
                                      cvxpy_per_sample=cvx_per_step / n),
        solver_speedup_vs_cvxpy=round(cvx_per_step / max(ours_per_step, 1e-12), 1),
        cvxpy_reference_solves=solves, max_abs_diff_vs_cvxpy=max_err,
        hand_screen_s=round(t_screen, 4), hand_screen_clear=int(clear.sum()))
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    print(f"grasp sampler bench: {n} grasps, {n_steps} reverse steps, cpu x{args.threads}, cloud: {what}")
    for m in ("none", "vanilla", "disco"):
        print(f"  {m:8s} median {1e3 * lat[m]:8.1f} ms  ({lat[m] / lat['none']:.3f}x none)")
    print(f"  disco / none, median of per-round ratios: {statistics.median(ratio):.3f}")
    print(f"  disco + ranking (node path) {1e3 * t_rank:.1f} ms")
    print(f"  inpainting solve per reverse step (batch of {n}): ours {1e6 * ours_per_step:.1f} us, "
          f"CVXPY per sample {1e3 * cvx_per_step:.1f} ms ({1e3 * cvx_per_step / n:.2f} ms/sample) "
          f"-> ratio {cvx_per_step / max(ours_per_step, 1e-12):.0f}x; max |diff| {max_err:.1e} over {solves} solves")
    print(f"  hand screen of the {n} disco grasps (swept approach vs the cloud): {1e3 * t_screen:.1f} ms "
          f"({1e3 * t_screen / n:.2f} ms/grasp), {int(clear.sum())} clear")
    return 0
