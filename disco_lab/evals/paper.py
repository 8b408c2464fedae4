"""disco eval paper: the paper's grasp-pose table (its 16 tasks x its five methods), measured here.

For every task of ``--tasks`` (config/eval/paper_tasks.yaml: instruction, family, split, predicate)
and every instance of that family in ``--data``'s ``--split`` of object instances (validation, the
default: every choice is made there; test: new objects, reported only; see
``disco_core.grasps.dataset.SPLITS``):

1. keyframes from language, as in the paper: the instruction and the object's three camera views
   (the scene the instance's cloud was taken in, rendered again from its seed) go through the
   offline keyframe reasoner, the same code the reasoner node runs;
2. each method samples grasps from the instance's partial cloud:
   ``none``      the unconditional model, no keyframe;
   ``langdiff``  LangDiff: the conditional model fed the instruction's sentence embedding;
   ``goaldiff``  GoalDiff: the conditional model fed the reasoner's position keyframe as its goal;
   ``vanilla``   the unconditional model, keyframe inpainted by replacement;
   ``disco``     the unconditional model, constrained inpainting (Eqs. 11-12);
   ``disco_gt``  DISCO with ground-truth keyframes (the part's centroid, or the side's approach
                 direction): the upper bound of the reasoner;
3. ``--screen hand`` (the default): each method draws ``--oversample`` times the samples it
   needs and keeps, in rank order, those whose open hand clears the instance's observed cloud
   from the pre-grasp to the grasp (``disco_core.grasps.screen``, the hand-only part of what the
   cell's executor checks before it moves); where too few are clear, the best unclear ones fill
   up. ``--screen none``: the raw samples, the paper's protocol;
4. every kept sample is one physics trial (``--env free``: in free space, as the paper; ``table``:
   on the table) under ``--protocol`` (``strict``: approach, gravity, lift and shake; ``se3dif``:
   SE(3)-DiffusionFields' evaluator, which the paper used: gravity off, the hand placed at the
   grasp, close, pull; see sim_bridge.trial), judged by the task's predicate (held, and the grasp
   satisfies the instruction).

Success rate per task and method over ``--trials`` trials (spread over the instances,
fixed seeds), with its standard error; printed beside the paper's numbers in the paper's layout
(methods x {seen, unseen} x {mug, bottle, hammer, fork}); also the paper's keyframe-quality table
(by instruction clarity: share of tasks, DISCO's gain over vanilla, normalised keyframe deviation
D_key / object scale). Writes JSON, a markdown table and a PNG.
"""
from __future__ import annotations

from disco_core.vocabulary import BENCHMARK_FAMILIES
from disco_lab import report as _report


METHODS = ("none", "langdiff", "goaldiff", "vanilla", "disco", "disco_gt")
LABELS = {"none": "No condition", "langdiff": "LangDiff", "goaldiff": "GoalDiff", "vanilla": "Vanilla inpt.",
          "disco": "DISCO", "disco_gt": "DISCO (GT keyframes)"}
FAMILIES = BENCHMARK_FAMILIES   # the table's columns: the vocabulary's benchmark families
# The paper's Table (Fig. "main exp results" (b)), grasp pose generation columns.
PAPER = {
    "seen": {"none": (0.47, 0.31, 0.40, 0.48), "langdiff": (0.91, 0.84, 0.78, 0.96),
             "goaldiff": (0.88, 0.95, 0.70, 0.93), "vanilla": (0.90, 0.88, 0.85, 0.96),
             "disco": (0.92, 0.92, 0.97, 0.97)},
    "unseen": {"langdiff": (0.02, 0.04, 0.02, 0.24), "goaldiff": (0.00, 0.08, 0.00, 0.23),
               "vanilla": (0.02, 0.30, 0.58, 0.55), "disco": (0.65, 0.51, 0.80, 0.87)},
}
# The paper's keyframe-quality table: clarity -> (task portion, success-rate improvement, keyframe deviation)
PAPER_CLARITY = {"clear": (0.44, 0.04, 0.07), "moderate": (0.40, 0.12, 0.25), "ambiguous": (0.16, 0.22, 0.41)}


# ------------------------------------------------------------------------------------ keyframes
def reasoner_keyframes(reasoner, instruction: str, seed: int, family: str):
    """KeyframeSpecs the offline reasoner gives for ``instruction`` on the instance's scene (the
    same scene, by seed, its cloud was captured in), and its message. Empty on a reasoner error."""
    from disco_core.grasps.sampler import KeyframeSpec
    from disco_lab.scenes import sim_scene_input
    from sim_bridge import SceneSpec

    scene_input, _, _ = sim_scene_input(seed, SceneSpec(families=[family], num_objects=1))
    res = reasoner.reason(instruction, scene_input)
    if not res.ok:
        return [], f"{res.error_code}: {res.message}"
    return [KeyframeSpec(k.position, tuple(k.axis_mask), k.type, k.part,
                         None if k.direction is None else tuple(k.direction)) for k in res.keyframes], res.part


def _leaves(pred):
    """The registered-kind predicates inside a (possibly combined) predicate, in order."""
    return [q for p in pred.of for q in _leaves(p)] if pred.of else [pred]


def ground_truth_keyframes(task, z, key_points: dict | None = None):
    """Keyframes from the task's own predicate and the instance's ground truth: a position
    keyframe at the key point of the first part the task wants held (its centroid, or the centre
    of its largest region clear of the other parts, ``disco_core.grasps.keypoints``), and an
    approach keyframe along the side the task names (the TCP z points from that side into the
    object). key_points: the instance's part -> base-frame key point found so far, filled here, so
    the tasks of one instance compute each key point once."""
    import numpy as np

    from disco_core import inpainting as ip
    from disco_core.geometry import transform_points
    from disco_core.grasps.keypoints import part_key_point
    from disco_core.grasps.sampler import KeyframeSpec
    from disco_core.grasps.tasks import side_direction
    from disco_lab.data import shard_object

    names = [str(n) for n in z["part_names"]]
    kfs = []
    for leaf in _leaves(task.predicate):
        if leaf.kind == "holds_part" and not any(k.type != ip.TYPE_APPROACH for k in kfs):
            part = next((p for p in leaf.args["parts"] if p in names), None)
            if part is not None:
                key_points = {} if key_points is None else key_points
                if part not in key_points:
                    key_obj = part_key_point(shard_object(z).surface_points(n_per_part=1024), part)
                    key_points[part] = transform_points(np.asarray(z["T_base_obj"], float), key_obj[None])[0]
                kfs.append(KeyframeSpec(key_points[part], (True, True, True), 0, part))
        elif leaf.kind == "approach_side":
            d = -side_direction(leaf.args["side"], np.asarray(z["T_base_obj"])[:3, 3])
            kfs.append(KeyframeSpec(np.asarray(z["cloud"], float).mean(0), (True, True, True), ip.TYPE_APPROACH,
                                    "", tuple(d)))
    return kfs


# ------------------------------------------------------------------------------------ one cell
KEYFRAME_METHODS = ("goaldiff", "vanilla", "disco", "disco_gt")   # the methods a keyframe steers


def noisy_case(case, sigma: float, seed: int, trial: int) -> dict:
    """The case with its reasoner and ground-truth keyframes moved by noise (``with_position_noise``)."""
    import numpy as np

    rng = np.random.default_rng([seed, trial])
    return dict(case, keyframes=with_position_noise(case["keyframes"], sigma, rng),
                gt_keyframes=with_position_noise(case["gt_keyframes"], sigma, rng))


def with_position_noise(keyframes, sigma: float, rng):
    """Copies of ``keyframes`` whose position keyframes moved by isotropic Gaussian noise of
    ``sigma`` metres per axis (approach keyframes keep their direction and point)."""
    import dataclasses

    from disco_core import inpainting as ip

    return [dataclasses.replace(k, position=k.position + rng.normal(scale=sigma, size=3))
            if k.type != ip.TYPE_APPROACH else k for k in keyframes]


FAILURES = ("pushed", "dropped", "wrong_part", "other")
# what run_method counts, summed over trials and instances; "unclear": trials of a grasp the hand
# screen rejected (too few of the drawn samples were clear)
COUNTS = ("n", "ok", "lifted", *FAILURES, "unclear")


def failure_kind(trial, satisfied: bool) -> str | None:
    """Why a trial failed (None: it did not): the approach shoved the held object (free space),
    the object was not held through lift and shake, it was held but not as the task asks, or
    another failure of the judge (an approach collision, a MuJoCo warning)."""
    if satisfied:
        return None
    if trial.success:
        return "wrong_part"
    if trial.pushed_held_object:
        return "pushed"
    return "dropped" if not trial.held else "other"


def run_method(method, samplers, task, case, n, seed, gamma, rng, embed, noise: float = 0.0,
               screen=None, oversample: int = 1):
    """Sample ``n`` grasps for one (method, task, instance) and trial each: dict of counts.

    noise > 0: every trial gets its own keyframes moved by that much Gaussian noise (metres per
    axis), drawn from ``seed`` and the trial's index, so every method of a (task, instance)
    sees the same noisy keyframes.
    screen: a HandSweepScreen, or None: draw ``n * oversample`` samples and keep ``n`` by
    ``pick_clear`` (the clear ones in rank order) against the instance's cloud."""
    import numpy as np

    if noise > 0 and method in KEYFRAME_METHODS:
        parts = [run_method(method, samplers, task, noisy_case(case, noise, seed, j), 1, seed * 1000 + j,
                            gamma, rng, embed, screen=screen, oversample=oversample) for j in range(n)]
        dev = [p["dkey_norm"] for p in parts if np.isfinite(p["dkey_norm"])]
        return dict(**{c: sum(p[c] for p in parts) for c in COUNTS},
                    dkey_norm=float(np.mean(dev)) if dev else float("nan"))

    from disco_core import inpainting as ip
    from disco_core.grasps.screen import pick_clear
    from disco_core.grasps.tasks import GraspOutcome
    from sim_bridge.trial import approach_opening

    rec, z, runner, kfs = case["rec"], case["z"], case["runner"], case["keyframes"]
    cloud = np.asarray(z["cloud"], float)
    kw = dict(n=n * (oversample if screen is not None else 1), seed=seed)
    if gamma > 0:
        kw["gamma"] = gamma
    pos = [k for k in kfs if k.type != ip.TYPE_APPROACH]
    if method == "none":
        out = samplers["model"].sample(cloud, [], mode="none", **kw)
    elif method == "langdiff":
        out = samplers["langdiff"].sample(cloud, [], mode="none", condition=embed(task.instruction), **kw)
    elif method == "goaldiff":
        goal = pos[0].position if pos else cloud.mean(0)   # no position keyframe: the object itself
        out = samplers["goaldiff"].sample(cloud, [], mode="none", condition=np.asarray(goal, float), **kw)
    elif method in ("vanilla", "disco"):
        out = samplers["model"].sample(cloud, kfs, mode=method, **kw)
    elif method == "disco_gt":
        out = samplers["model"].sample(cloud, case["gt_keyframes"], mode="disco", **kw)
    else:
        raise ValueError(f"method: unknown {method!r}")
    unclear = 0
    if screen is not None:
        keep, unclear = pick_clear(screen.clear(out.T, [approach_opening(w) for w in out.widths], cloud), n)
        out = out.take(keep)
    ok = 0
    lifted = 0
    failed = dict.fromkeys(FAILURES, 0)
    for k in range(len(out.T)):
        tr = runner.run(out.T[k], float(out.widths[k]), seed=int(rng.integers(1 << 30)))
        o = GraspOutcome.from_trial(tr, out.T[k], np.asarray(z["T_base_obj"], float), task.family)
        sat = bool(task.satisfied(o))
        ok += int(sat)
        lifted += int(tr.success)
        why = failure_kind(tr, sat)
        if why:
            failed[why] += 1
    scale = float(out.stats["frame"]["scale"])
    dev = float(np.mean(out.dkey)) / scale if method in ("vanilla", "disco", "disco_gt") and pos else float("nan")
    return dict(n=len(out.T), ok=ok, lifted=lifted, dkey_norm=dev, unclear=unclear, **failed)


# ------------------------------------------------------------------------------------ tables
def summarise(rows, tasks, methods):
    """Per method x split x family: success (pooled trials of the family's tasks of that split)
    and its standard error clustered by instance (disco_lab.stats; rows of runs before the
    per-instance counts were kept get the binomial error, ``se_kind`` says which)."""
    out = {}
    for m in methods:
        for split in ("seen", "unseen"):
            for fam in FAMILIES:
                rs = [r for r in rows if r["method"] == m and r["split"] == split and r["family"] == fam]
                if sum(r["n"] for r in rs):
                    out[f"{m}/{split}/{fam}"] = rate_of(rs)
    return out


def rate_of(rows) -> dict:
    """dict(success, se, n, ...) of ``rows`` pooled, the error clustered by instance where the rows
    carry per-instance counts (``instances``), else binomial."""
    from disco_lab.stats import cluster_counts, clustered_rate

    if all("instances" in r for r in rows):
        return dict(clustered_rate(cluster_counts([i for r in rows for i in r["instances"]])), se_kind="clustered")
    # a run from before the counts per instance: only the binomial error can be given
    r = clustered_rate({"all": (sum(r["ok"] for r in rows), sum(r["n"] for r in rows))})
    return dict(r, se=r["se_binomial"], clusters=None, se_kind="binomial")


def clarity_table(rows, tasks):
    """The paper's keyframe-quality table: per clarity tag, the share of tasks, DISCO's success
    minus vanilla's, and DISCO's mean keyframe deviation D_key / object scale."""
    import numpy as np

    out = {}
    for c in ("clear", "moderate", "ambiguous"):
        names = [t.name for t in tasks if t.clarity == c]
        if not names:
            continue
        rate = lambda m: (sum(r["ok"] for r in rows if r["method"] == m and r["task"] in names)  # noqa: E731
                          / max(1, sum(r["n"] for r in rows if r["method"] == m and r["task"] in names)))
        dev = [r["dkey_norm"] for r in rows if r["method"] == "disco" and r["task"] in names and r["dkey_norm"] is not None]
        out[c] = dict(portion=len(names) / len(tasks), gain=rate("disco") - rate("vanilla"),
                      deviation=float(np.mean(dev)) if dev else None, tasks=names)
    return out


def markdown(summary, per_task, clarity, methods, header: str, rows=()) -> str:
    fmt = lambda d: "–" if d is None else f"{d['success']:.2f} ± {d['se']:.2f}"  # noqa: E731
    lines = [header, "", "| split | method | " + " | ".join(FAMILIES) + " |", "|---|---|" + "---|" * len(FAMILIES)]
    for split in ("seen", "unseen"):
        for m in methods:
            ours = [summary.get(f"{m}/{split}/{f}") for f in FAMILIES]
            paper = PAPER[split].get(m)
            cells = [fmt(o) + (f" ({paper[i]:.2f})" if paper else "") for i, o in enumerate(ours)]
            lines.append(f"| {split} | {LABELS[m]} | " + " | ".join(cells) + " |")
    lines += ["", "Ours ± standard error clustered by object instance (disco_lab.stats), the paper's number in "
              "brackets.", "",
              "| task | split | clarity | " + " | ".join(LABELS[m] for m in methods) + " |",
              "|---|---|---|" + "---|" * len(methods)]
    for t in per_task:
        lines.append(f"| {t['instruction']} | {t['split']} | {t['clarity']} | "
                     + " | ".join(f"{t['rates'].get(m, float('nan')):.2f}" for m in methods) + " |")
    kinds = FAILURES + (("unclear",) if any(r.get("unclear") for r in rows) else ())
    lines += ["", "Why trials failed, as shares of each method's trials on the family (both splits): "
              "pushed (the approach shoved the held object) / dropped (not held through lift and shake) / "
              "wrong part (held, not as asked) / other"
              + (" ; then the share of trials that took a grasp the hand screen rejected (unclear)"
                 if len(kinds) > len(FAILURES) else "") + ".", "",
              "| method | " + " | ".join(FAMILIES) + " |", "|---|" + "---|" * len(FAMILIES)]
    for m in methods:
        cells = []
        for fam in FAMILIES:
            rs = [r for r in rows if r["method"] == m and r["family"] == fam]
            n = sum(r["n"] for r in rs)
            shares = [f"{sum(r.get(f, 0) for r in rs) / n:.2f}" for f in kinds] if n else []
            cells.append("–" if not n else " / ".join(shares[:len(FAILURES)])
                         + "".join(f" ; {s}" for s in shares[len(FAILURES):]))
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
    lines += ["", "| clarity | task portion | DISCO − vanilla | keyframe deviation (D_key / scale) |", "|---|---|---|---|"]
    for c, v in clarity.items():
        pp = PAPER_CLARITY[c]
        dev = "–" if v["deviation"] is None else f"{v['deviation']:.2f}"
        lines.append(f"| {c} | {v['portion']:.2f} ({pp[0]:.2f}) | {v['gain']:+.2f} ({pp[1]:.2f}) | {dev} ({pp[2]:.2f}) |")
    return "\n".join(lines) + "\n"


def plot(summary, methods, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    for ax, split in zip(axes, ("seen", "unseen")):
        w = 0.8 / len(methods)
        x = np.arange(len(FAMILIES))
        for j, m in enumerate(methods):
            d = [summary.get(f"{m}/{split}/{f}") for f in FAMILIES]
            v = [np.nan if e is None else e["success"] for e in d]
            se = [0 if e is None else e["se"] for e in d]
            ax.bar(x + j * w, v, w, yerr=se, capsize=2, label=LABELS[m])
            if m in PAPER[split]:
                ax.plot(x + j * w, PAPER[split][m], "k_", markersize=12, mew=2)
        ax.set_xticks(x + w * (len(methods) - 1) / 2)
        ax.set_xticklabels(FAMILIES)
        ax.set_title(f"{split} tasks (black bars: the paper)", fontsize=10)
        ax.set_ylim(0, 1.05)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("success (lifted and instruction satisfied)")
    axes[1].legend(fontsize=7, loc="upper right")
    return _report.save(fig, path)


# ------------------------------------------------------------------------------------ main
def paper_cases(data: str, split: str, per_family: int = 0, free_space: bool = True,
                protocol: str = "strict") -> dict:
    """family -> [case]: the ``split`` instances of ``data`` (validation or test; at most
    ``per_family`` of each family, 0 = all), each a dict(rec, z, runner) with a trial runner of
    ``protocol`` (sim_bridge.trial.PROTOCOLS) on the instance's object. The only place the paper table reads instances."""
    import os

    from disco_core.grasps import dataset as ds
    from disco_lab.data import shard_object
    from sim_bridge.trial import GraspTrialRunner

    by_family = {}
    for r in ds.split_records(ds.load_manifest(data), split):
        if per_family and len(by_family.get(r["family"], [])) >= per_family:
            continue
        z = ds.read_shard(os.path.join(data, r["file"]))
        runner = GraspTrialRunner(shard_object(z), free_space=free_space, protocol=protocol)
        by_family.setdefault(r["family"], []).append(dict(rec=r, z=z, runner=runner))
    return by_family


def run(args) -> int:
    import json
    import os
    import time

    import numpy as np
    import torch
    from tqdm import tqdm

    from disco_core.grasps import dataset as ds
    from disco_core.grasps.sampler import GraspSampler
    from disco_core.grasps.tasks import TaskFileError, load_tasks
    from disco_core.reasoning.embedder import TextEmbedder
    from disco_core.reasoning.offline import OfflineReasoner
    if args.from_json:
        return report_from_json(args)
    torch.set_num_threads(args.threads)
    t0 = time.time()
    try:
        tasks = load_tasks(args.tasks)
    except TaskFileError as e:
        print(f"error: {e}")
        return 1
    tasks, err = _report.pick_by_name(tasks, args.only, lambda t: t.name, "task(s)", args.tasks)
    if err:
        print(err)
        return 1
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        print(f"error: --methods: unknown {bad}; choose from {METHODS}")
        return 1
    if not (0.0 <= args.keyframe_noise_cm <= 50.0):   # NaN fails too
        print(f"error: --keyframe-noise-cm: {args.keyframe_noise_cm} is not in [0, 50] cm")
        return 1
    if args.protocol == "se3dif" and args.env != "free":
        print("error: --protocol se3dif: the se3dif evaluator is a free-space protocol; use --env free")
        return 1
    if not 1 <= args.oversample <= 64:
        print(f"error: --oversample: {args.oversample} is not in 1..64")
        return 1
    samplers = {}
    for key, path, needed in (("model", args.model, {"none", "vanilla", "disco", "disco_gt"}),
                              ("langdiff", args.langdiff, {"langdiff"}), ("goaldiff", args.goaldiff, {"goaldiff"})):
        if needed & set(methods):
            if not os.path.exists(path):
                print(f"error: --{key if key != 'model' else 'model'}: no checkpoint at {path} "
                      f"(train it: disco train --condition {'none' if key == 'model' else key[:-4]})")
                return 1
            samplers[key] = GraspSampler.load(path)
    want_cond = {"langdiff": "language", "goaldiff": "goal", "model": "none"}
    for key, s in samplers.items():
        if s.condition != want_cond[key]:
            print(f"error: {key}: the checkpoint's condition is {s.condition!r}, expected {want_cond[key]!r}")
            return 1
    by_family = paper_cases(args.data, args.split, args.instances, args.env == "free", args.protocol)
    if not by_family:
        print(f"error: --data: no {args.split} instances in {args.data}")
        return 1
    reasoner = OfflineReasoner()
    text_embedder = TextEmbedder()
    embed = lambda text: text_embedder.embed([text])[0]  # noqa: E731
    screen = None
    if args.screen == "hand":
        from disco_core.grasps.screen import HandSweepScreen
        from sim_bridge.trial import PREGRASP_DIST

        screen = HandSweepScreen(approach=PREGRASP_DIST)

    rows, per_task = [], []
    jobs = [t for t in tasks if t.family in by_family]
    for t in [t for t in tasks if t.family not in by_family]:
        print(f"warning: task {t.name}: no {args.split} {t.family} instance in {args.data}; skipped")
    bar = tqdm(total=len(jobs) * len(methods), desc="tasks x methods", unit="cell")
    rng = np.random.default_rng(args.seed)
    for ti, task in enumerate(jobs):
        cases = by_family[task.family]
        reasons = []
        for c in cases:
            c["keyframes"], why = reasoner_keyframes(reasoner, task.instruction, int(c["rec"]["seed"]), task.family)
            c["gt_keyframes"] = ground_truth_keyframes(task, c["z"], c.setdefault("gt_key_points", {}))
            reasons.append(why)
        # the trials are spread over the instances: the first (trials mod instances) get one more
        per = [args.trials // len(cases) + (1 if k < args.trials % len(cases) else 0) for k in range(len(cases))]
        rates = {}
        for m in methods:
            acc = dict(dev=[], **dict.fromkeys(COUNTS, 0))
            by_instance = []   # per instance: its trials and successes (the clusters of the errors)
            for k, c in enumerate(cases):
                if per[k] == 0:
                    continue
                r = run_method(m, samplers, task, c, per[k], args.seed + 1000 * ti + k, args.gamma, rng, embed,
                               noise=args.keyframe_noise_cm / 100.0, screen=screen, oversample=args.oversample)
                for key in COUNTS:
                    acc[key] += r[key]
                acc["dev"].append(r["dkey_norm"])
                by_instance.append(dict(idx=int(c["rec"]["idx"]), n=r["n"], ok=r["ok"]))
            dev = [d for d in acc["dev"] if np.isfinite(d)]
            rows.append(dict(task=task.name, family=task.family, split=task.split, clarity=task.clarity, method=m,
                             **{c: acc[c] for c in COUNTS}, dkey_norm=float(np.mean(dev)) if dev else None,
                             instances=by_instance))
            rates[m] = acc["ok"] / max(acc["n"], 1)
            bar.update(1)
            bar.set_postfix(task=task.name, **{m: f"{rates[m]:.2f}"})
        per_task.append(dict(name=task.name, instruction=task.instruction, split=task.split, clarity=task.clarity,
                             rates=rates, reasoner_parts=reasons))
    bar.close()
    summary = summarise(rows, jobs, methods)
    clarity = clarity_table(rows, jobs)
    cmd = _report.command_line("disco eval paper", args)
    res = dict(command=cmd, data=args.data, env=args.env, split=args.split, protocol=args.protocol,
               instances=sorted(c["rec"]["idx"] for v in by_family.values() for c in v), trials=args.trials, keyframe_noise_cm=args.keyframe_noise_cm,
               screen=args.screen, oversample=args.oversample if screen is not None else 1,
               methods=methods, rows=rows, per_task=per_task,
               summary=summary, clarity=clarity, paper=PAPER, paper_clarity=PAPER_CLARITY,
               seconds=round(time.time() - t0, 1))
    write_report(res, args.out_json, args.out_md, args.png)
    print(f"{time.time() - t0:.0f} s")
    return 0


def table_header(res: dict) -> str:
    """The markdown table's heading line and command, from a run's JSON."""
    rows = res["rows"]
    data = res.get("data") or _flag(res["command"], "--data")
    noise = f", keyframe noise {res['keyframe_noise_cm']:g} cm" if res.get("keyframe_noise_cm", 0) > 0 else ""
    screened = (f", hand screen ({res['oversample']}x samples, the clear ones kept; "
                f"{sum(r['unclear'] for r in rows)} of {sum(r['n'] for r in rows)} trials had to take an unclear one)"
                if res.get("screen") == "hand" else ", raw samples (no screen)")
    return (f"## Grasp-pose table ({res['env']} space, {res.get('protocol', 'strict')} protocol, {res['trials']} trials "
            f"per task and method, {len(res['instances']) if 'instances' in res else 'the'} "
            f"{res.get('split', 'validation')} instances of "
            f"{data}{noise}{screened})\n\n`{res['command']}`")


def _flag(command: str, flag: str) -> str:
    """The value of ``flag`` in a recorded command line ('' if absent)."""
    words = command.split()
    return words[words.index(flag) + 1] if flag in words[:-1] else ""


def write_report(res: dict, out_json: str, out_md: str, png: str) -> None:
    """Print and write a run's tables: JSON, markdown and (png non-empty) the plot."""
    import json

    md = markdown(res["summary"], res["per_task"], res["clarity"], res["methods"], table_header(res), res["rows"])
    print("\n" + md)
    _report.write_texts([(out_json, json.dumps(res, indent=1)), (out_md, md)])
    if png:
        print("wrote", plot(res["summary"], res["methods"], png))


def report_from_json(args) -> int:
    """--from-json: the tables of an earlier run, re-summarised from its rows (its command kept)."""
    import json

    from disco_core.grasps.tasks import TaskFileError, load_tasks

    with open(args.from_json) as f:
        res = json.load(f)
    # runs before report.command_line skipped the CLI's own "_command" attribute recorded it last
    res["command"] = res["command"].split(" ---command ")[0]
    try:
        tasks = [t for t in load_tasks(args.tasks) if t.name in {r["task"] for r in res["rows"]}]
    except TaskFileError as e:
        print(f"error: {e}")
        return 1
    res.update(summary=summarise(res["rows"], tasks, res["methods"]), clarity=clarity_table(res["rows"], tasks))
    write_report(res, args.out_json, args.out_md, args.png)
    return 0
