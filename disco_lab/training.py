"""disco train: train the grasp diffusion model on CPU and write models/grasp_diffusion/.

``--condition`` picks the model: ``none`` (DISCO's unconditional model, steered by keyframes at
sampling time), or the paper's fine-tuned baselines ``language`` (LangDiff: the instruction's
embedding) and ``goal`` (GoalDiff: a 3D goal point). The baselines learn from the grasps that
satisfy the ``--task-split`` tasks of ``--tasks`` only (the paper trains them on the seen tasks):
each (grasp, task) pair is one example, its condition the task instruction's embedding, or the
grasp's own position plus ``--goal-noise`` (the paper's "terminal state as the goal").
"""
from __future__ import annotations

from disco_lab import report as _report


# the split val_loss is computed on (early stopping and model choice read it); never the test split
VALIDATION = "validation"


def data_seed_record(root: str, config: dict, instances: list | None = None) -> dict:
    """data_seed.json: the data set's generator config and the commands that regenerate it.

    ``instances`` are the manifest's entries; those that record their own limits (``max_trials``,
    ``success_per_instance``) are grouped by them, one command per group with ``--only-families``
    (a family regenerated with other limits than the rest of the set)."""
    def command(limits: dict, only: list | None) -> str:
        cfg = {**config, **limits}
        flags = [f"--out {root}"] + [f"--{k.replace('_', '-')} {cfg[k]}" for k in
                                     ("instances", "success_per_instance", "max_trials", "seed") if k in cfg]
        if only:
            flags.append("--only-families " + ",".join(only))
        if cfg.get("free_space"):
            flags.append("--free-space")
        return "disco data generate " + " ".join(flags)

    groups: dict = {}
    for r in instances or []:
        if "max_trials" in r:
            key = (r["max_trials"], r.get("success_per_instance", config.get("success_per_instance")))
            groups.setdefault(key, set()).add(r["family"])
    if len(groups) <= 1:
        limits = dict(zip(("max_trials", "success_per_instance"), next(iter(groups)))) if groups else {}
        return dict(seed=config.get("seed"), generator={**config, **limits}, command=command(limits, None))
    order = list(config.get("families", []))
    cmds = [command(dict(max_trials=mt, success_per_instance=spi), sorted(fams, key=order.index))
            for (mt, spi), fams in sorted(groups.items())]
    generator = {k: v for k, v in config.items() if k not in ("max_trials", "success_per_instance")}
    generator["limits_by_family"] = {f: dict(max_trials=mt, success_per_instance=spi)
                                     for (mt, spi), fams in groups.items() for f in fams}
    out = dict(seed=config.get("seed"), generator=generator, command=" && ".join(cmds), commands=cmds)
    mixed = sorted(f for f in order if sum(f in fams for fams in groups.values()) > 1)
    if mixed:   # --only-families cannot tell these instances apart: the first command makes them all
        out["note"] = f"{', '.join(mixed)}: instances with different limits; the commands do not reproduce them"
    return out


def conditional_examples(ds, tasks, condition: str):
    """(grasp index (P,), task index (P,)) of every grasp x task pair in ``ds.labels``, and the
    per-task condition table: (T, 384) instruction embeddings (language) or None (goal)."""
    import numpy as np

    g, t = np.nonzero(ds.labels)
    table = None
    if condition == "language":
        from disco_core.reasoning.embedder import TextEmbedder

        table = TextEmbedder().embed([tk.instruction for tk in tasks])
    return g, t, table


def plot_losses(log: list, path: str, title: str = "") -> str:
    """Train (EMA) and validation loss against iteration, from train_metrics.json's "log"."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = [r["it"] for r in log]
    fig, ax = plt.subplots(figsize=(6, 3.4))
    ax.semilogy(its, [r["loss"] for r in log], label="train (EMA)")
    if any(r.get("val_loss") is not None for r in log):
        ax.semilogy(its, [r["val_loss"] for r in log], label="validation instances")
    ax.set_xlabel("iteration")
    ax.set_ylabel("L_simple (epsilon MSE)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _report.save(fig, path)


def run(args) -> int:
    import json
    import math
    import os
    import time

    import numpy as np
    import torch
    from tqdm import tqdm

    from disco_core.diffusion.model import GraspDiffusionModel
    from disco_core.diffusion.schedule import Schedule
    from disco_core.grasps.tasks import load_tasks
    from disco_core.diffusion.training import ddpm_loss
    from disco_core.grasps.dataset import load_manifest, load_training_set
    from disco_core.grasps.sampler import GraspSampler

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    cond = args.condition
    tasks = None
    try:
        if cond != "none":
            tasks = [t for t in load_tasks(args.tasks) if t.split == args.task_split]
            if not tasks:
                raise ValueError(f"{args.tasks}: no tasks with split {args.task_split!r}")
        tr = load_training_set(args.data, "train", n_points=1024, seed=args.seed, canonical=args.canonical,
                               rotation=args.rotation, tasks=tasks)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}")
        return 1
    try:
        va = load_training_set(args.data, VALIDATION, n_points=1024, seed=args.seed, canonical=args.canonical,
                               rotation=args.rotation, tasks=tasks)
    except ValueError:
        va = None
    print(f"train: {len(tr.clouds)} instances, {len(tr.grasps)} grasps; "
          f"validation: {0 if va is None else len(va.clouds)} instances, {0 if va is None else len(va.grasps)} grasps")
    sched_cfg = dict(n_steps=args.diffusion_steps, kind="cosine")
    sched = Schedule.make(**sched_cfg)
    model = GraspDiffusionModel(feat=args.feat, width=args.width, depth=args.depth, condition=cond)
    if args.init:
        init = GraspSampler.load(args.init).model
        # a conditional model starts from an unconditional one: its condition MLP stays at zero
        missing, unexpected = model.load_state_dict({k: v.float() for k, v in init.state_dict().items()}, strict=False)
        if unexpected or any(not k.startswith("cond_embed.") for k in missing):
            print(f"error: --init {args.init}: weights do not match (missing {missing}, unexpected {unexpected})")
            return 1
        print(f"initialised from {args.init}")
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-5)
    # cosine decay over whichever ends first: the iterations or the wall-clock budget
    lr_at = lambda it: args.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(  # noqa: E731
        max(it / args.iters, (time.time() - t0) / (60 * args.minutes)), 1.0))))
    g = torch.Generator().manual_seed(args.seed)

    def examples(ds):
        """The training examples of a set: per instance, indices into (grasps, conditions)."""
        if cond == "none":
            return [np.flatnonzero(ds.owner == k) for k in range(len(ds.clouds))], torch.as_tensor(ds.grasps), None
        gi, ti, table = conditional_examples(ds, tasks, cond)
        x = torch.as_tensor(ds.grasps[gi])
        c = torch.as_tensor(table[ti]) if cond == "language" else x[:, :3].clone()
        groups = [np.flatnonzero(ds.owner[gi] == k) for k in range(len(ds.clouds))]
        return groups, x, c

    def batch(ds_clouds, ex, n_inst, n_g):
        groups, ds_grasps, ds_cond = ex
        have = [k for k in range(len(groups)) if len(groups[k])]
        inst = np.asarray(have)[rng.choice(len(have), n_inst, replace=len(have) < n_inst)]
        pidx = torch.as_tensor(rng.integers(0, ds_clouds.shape[1], (n_inst, args.points)))
        pts = ds_clouds[torch.as_tensor(inst)[:, None], pidx]
        pts = pts + 0.01 * torch.randn(pts.shape, generator=g)          # small jitter (normalised units)
        gi = torch.as_tensor(np.concatenate([rng.choice(groups[k], n_g) for k in inst]))
        c = None
        if ds_cond is not None:
            c = ds_cond[gi]
            if cond == "goal":
                c = c + args.goal_noise * torch.randn(c.shape, generator=g)
        return pts, ds_grasps[gi], c

    train_ex = examples(tr)
    if cond != "none":
        n_pairs = len(train_ex[1])
        print(f"{cond}: {n_pairs} (grasp, task) examples of {len(tasks)} {args.task_split} tasks: "
              + ", ".join(f"{t.name} {int(tr.labels[:, j].sum())}" for j, t in enumerate(tasks)))
        if n_pairs == 0:
            print("error: no training grasp satisfies any of the tasks")
            return 1
    clouds = torch.as_tensor(tr.clouds)
    val = None
    if va is not None:
        val = (torch.as_tensor(va.clouds), examples(va))
        if not len(val[1][1]):
            val = None

    def val_loss():
        if val is None:
            return None
        model.eval()
        gv = torch.Generator().manual_seed(123)
        tot = []
        with torch.no_grad():
            for rep in range(4):
                pts, x0, c = batch(val[0], val[1], min(32, len(val[1][0])), 8)
                feat = model.encode(pts, c, repeats=8)
                tot.append(float(ddpm_loss(lambda x, t: model(x, t, feat), sched, x0, generator=gv)))
        model.train()
        return float(np.mean(tot))

    log = []
    t0 = time.time()
    ema = None
    bar = tqdm(range(args.iters), desc="train", unit="it")
    it = 0
    for it in bar:
        for pg in opt.param_groups:
            pg["lr"] = lr_at(it)
        pts, x0, c = batch(clouds, train_ex, args.batch_instances, args.grasps_per_instance)
        feat = model.encode(pts, c, repeats=args.grasps_per_instance)
        loss = ddpm_loss(lambda x, t: model(x, t, feat), sched, x0, generator=g)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        lv = float(loss.detach())
        ema = lv if ema is None else 0.98 * ema + 0.02 * lv
        if it % args.log_every == 0 or it == args.iters - 1:
            vl = val_loss()
            log.append(dict(it=it, loss=ema, val_loss=vl, seconds=round(time.time() - t0, 1)))
            bar.set_postfix(loss=f"{ema:.4f}", val=f"{vl:.4f}" if vl is not None else "-")
        if time.time() - t0 > args.minutes * 60:
            print(f"time budget of {args.minutes} min reached at iteration {it}")
            break
    model.eval()
    man = load_manifest(args.data)
    cfg = dict(schedule=sched_cfg, n_points=args.points, clip_x0=3.0, sample_steps=None, canonical=args.canonical,
               rotation=args.rotation, init=args.init or None, condition=cond,
               **({} if cond == "none" else dict(tasks=args.tasks, task_split=args.task_split,
                                                 task_names=[t.name for t in tasks],
                                                 goal_noise=args.goal_noise if cond == "goal" else None)),
               train=dict(iters_done=it + 1, iters_planned=args.iters, batch_instances=args.batch_instances,
                          grasps_per_instance=args.grasps_per_instance, lr=args.lr, seed=args.seed,
                          threads=args.threads, seconds=round(time.time() - t0, 1)),
               data=dict(root=args.data, generator_config=man.get("config", {}),
                         train_instances=len(tr.clouds), train_grasps=int(len(tr.grasps)),
                         val_split=VALIDATION, heldout_instances=0 if va is None else len(va.clouds),
                         heldout_idx=[r["idx"] for r in (va.instances if va is not None else [])]))
    s = GraspSampler(model, sched, cfg)
    path = s.save(args.out)
    metrics = dict(final_train_loss=log[-1]["loss"], final_val_loss=log[-1]["val_loss"], log=log,
                   params=int(sum(p.numel() for p in model.parameters())),
                   checkpoint_bytes=os.path.getsize(path))
    with open(os.path.join(args.out, "train_metrics.json"), "w") as f:
        json.dump(metrics, f, indent=1)
    with open(os.path.join(args.out, "data_seed.json"), "w") as f:
        json.dump(data_seed_record(args.data, man.get("config", {}), man.get("instances")), f, indent=1)
    if args.loss_plot:
        print("wrote", plot_losses(log, args.loss_plot, f"{args.out}: {it + 1} iterations, "
                                   f"{len(tr.clouds)} train instances, {len(tr.grasps)} grasps"))
    print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB); train loss {log[-1]['loss']:.4f}, "
          f"validation loss {log[-1]['val_loss']}")
    return 0
