"""disco eval cell: the paper's real-robot table, in our simulated cell (every node, execute on).

For each scene kind (``single``: the target alone; ``cluttered``: the target among 1-3 objects of
other families), split (the seen / unseen tasks of ``--tasks``) and method (``goaldiff`` |
``vanilla`` | ``disco``: the sampler's modes), ``--trials`` language goals run through the whole
cell: capture, the offline reasoner, the sampler, the planner and the executor driving the MuJoCo
Panda. Trial k of a (scene, split) uses the same scene seed and task for every method (paired).
``--split`` picks the range the scene seeds come from (:func:`scene_seed_base`): validation (the
default, where choices are made) or test (new scenes, reported only).

Success, from the simulator's ground truth: the target object rose >= ``--lift-min`` and no
other object did (the right object lifted), and the instruction is satisfied: the task's
predicate (config/eval/paper_tasks.yaml) on the executed grasp. Which parts the fingers held is
read from a replay of the chosen grasp on the same objects at their pre-goal poses in the grasp
trial simulator (sim_bridge.trial: the same hand, table and contacts), because the cell does not
publish finger contacts. The paper's real-robot figures are printed beside ours.
"""
from __future__ import annotations

from disco_core.vocabulary import BENCHMARK_FAMILIES
from disco_lab import report as _report


SCENES = ("single", "cluttered")
METHODS = ("goaldiff", "vanilla", "disco")
LABELS = {"goaldiff": "GoalDiff", "vanilla": "Vanilla inpt.", "disco": "DISCO"}
# The paper's Table (real-robot experiments): method -> (single seen, single unseen, multi seen, multi unseen)
PAPER = {"goaldiff": (0.10, 0.0, 0.05, 0.0), "vanilla": (0.55, 0.15, 0.30, 0.05), "disco": (0.85, 0.65, 0.65, 0.25)}
# clutter as in the paper's multi-object scenes: other objects of the task families
OTHER_FAMILIES = BENCHMARK_FAMILIES


def scene_spec(kind: str, family: str, rng) -> dict:
    """The ResetScene spec: the target's family alone, or first among 1-3 objects of the other task
    families (so the instruction's noun names exactly one object)."""
    if kind == "single":
        return dict(families=[family], num_objects=1)
    others = [f for f in OTHER_FAMILIES if f != family]
    n = int(rng.integers(2, 5))
    return dict(families=[family] + [str(f) for f in rng.choice(others, n - 1, replace=False)], num_objects=n)


# Scene seeds per split of the cell's scenes: validation draws them below 1_000_000 (every cell run
# before the test split did); test from a range above TEST_SEED_BASE + 1_000_000 that no command
# had drawn a scene from (nor do the data sets' test instances, which sit just above TEST_SEED_BASE).
SEED_SPAN = 1_000_000


def scene_seed_base(split: str) -> int:
    """The first scene seed of ``split`` (validation | test) for the cell table."""
    from disco_core.grasps.dataset import TEST_SEED_BASE

    if split not in ("validation", "test"):
        raise ValueError(f"split: {split!r} is not validation or test")
    return 0 if split == "validation" else TEST_SEED_BASE + SEED_SPAN


def cell_plan(tasks, scenes, task_splits, trials: int, seed: int, split: str = "validation") -> list:
    """[(scene, task split, k, task, scene seed, ResetScene spec)]: the goals every method runs,
    trial by trial over all cells (a run stopped early stays balanced). Scene seeds lie in
    ``split``'s range (:func:`scene_seed_base`): the only place the cell table draws scenes."""
    import numpy as np

    base = scene_seed_base(split)
    rng = np.random.default_rng(seed)
    plan = []
    for sc in scenes:
        for sp in task_splits:
            pool = [t for t in tasks if t.split == sp]
            for k in range(trials):
                task = pool[k % len(pool)]
                plan.append((sc, sp, k, task, base + int(rng.integers(0, SEED_SPAN)), scene_spec(sc, task.family, rng)))
    plan.sort(key=lambda p: p[2])
    return plan


def held_parts(seed: int, spec: dict, gt, target_id: int, T_tcp, width: float) -> dict:
    """{"left": [...], "right": [...]}: the parts each finger touches when the chosen grasp is
    replayed on the scene's objects at their ground-truth poses (sim_bridge.trial)."""
    import numpy as np

    from disco_ros import convert
    from sim_bridge.scene import SceneSpec, draw_objects
    from sim_bridge.trial import GraspTrialRunner

    objs = draw_objects(seed, SceneSpec(**spec))
    pose = {o.id: convert.pose_to_matrix(o.pose) for o in gt.objects}
    for o in objs:
        o.pose = np.asarray(pose[o.id], float)
    runner = GraspTrialRunner(objs, target_id=target_id, table_height=float(gt.table_height))
    return runner.run(np.asarray(T_tcp, float), float(width), seed=0).parts_touched


def summarise(rows, scenes, splits, methods) -> dict:
    """Per method x scene kind x task split: success and its standard error clustered by object
    instance (disco_lab.stats). Every goal is its own scene seed, so its own objects: a cluster
    holds one goal, and the error is the binomial one with the small-sample factor."""
    from disco_lab.stats import clustered_rate

    out = {}
    for sc in scenes:
        for sp in splits:
            for m in methods:
                rs = [r for r in rows if r["scene"] == sc and r["split"] == sp and r["method"] == m]
                if rs:
                    counts = {}
                    for r in rs:   # the same seed twice (a merged run) is one scene: one cluster
                        ok, n = counts.get(r["seed"], (0, 0))
                        counts[r["seed"]] = (ok + int(r["ok"]), n + 1)
                    out[f"{m}/{sc}/{sp}"] = dict(clustered_rate(counts), se_kind="clustered",
                                                 lifted=sum(r["lifted_right"] for r in rs) / len(rs))
    return out


def markdown(summary, methods, header: str) -> str:
    cols = [("single", "seen"), ("single", "unseen"), ("cluttered", "seen"), ("cluttered", "unseen")]
    lines = [header, "", "| method | single, seen | single, unseen | cluttered, seen | cluttered, unseen |",
             "|---|---|---|---|---|"]
    for m in methods:
        cells = []
        for i, (sc, sp) in enumerate(cols):
            d = summary.get(f"{m}/{sc}/{sp}")
            cells.append(("–" if d is None else f"{d['success']:.2f} ± {d['se']:.2f}") + f" ({PAPER[m][i]:.2f})")
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
    lines += ["", "Ours ± standard error clustered by object instance (one scene per goal; disco_lab.stats) (right "
              "object lifted and instruction satisfied); the paper's real-robot figure in brackets."]
    return "\n".join(lines) + "\n"


def plot(summary, methods, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cols = [("single", "seen"), ("single", "unseen"), ("cluttered", "seen"), ("cluttered", "unseen")]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    w = 0.8 / len(methods)
    x = np.arange(len(cols))
    for j, m in enumerate(methods):
        d = [summary.get(f"{m}/{sc}/{sp}") for sc, sp in cols]
        ax.bar(x + j * w, [np.nan if e is None else e["success"] for e in d], w,
               yerr=[0 if e is None else e["se"] for e in d], capsize=2, label=LABELS[m])
        ax.plot(x + j * w, PAPER[m], "k_", markersize=12, mew=2)
    ax.set_xticks(x + w * (len(methods) - 1) / 2)
    ax.set_xticklabels([f"{sc}\n{sp}" for sc, sp in cols])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success")
    ax.set_title("whole cell in MuJoCo (black bars: the paper's real robot)", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return _report.save(fig, path)


def run(args) -> int:
    import json
    import os
    import time

    import numpy as np
    from tqdm import tqdm

    from disco_core.grasps.tasks import GraspOutcome, TaskFileError, load_tasks
    from disco_ros import convert
    from disco_ros.client import CellClient, RunningCell, error_name

    try:
        tasks = load_tasks(args.tasks)
    except TaskFileError as e:
        print(f"error: {e}")
        return 1
    if args.from_json:   # tables of an earlier (possibly stopped) run's rows
        with open(args.from_json) as f:
            rows = json.load(f)["rows"]
        return report(args, rows, [m for m in METHODS if any(r["method"] == m for r in rows)],
                      [s for s in SCENES if any(r["scene"] == s for r in rows)],
                      [s for s in ("seen", "unseen") if any(r["split"] == s for r in rows)], 0.0)
    methods = [m for m in args.methods.split(",") if m]
    scenes = [s for s in args.scenes.split(",") if s]
    splits = [s for s in args.splits.split(",") if s]
    for name, got, allowed in (("methods", methods, METHODS), ("scenes", scenes, SCENES), ("splits", splits, ("seen", "unseen"))):
        bad = [v for v in got if v not in allowed]
        if bad or not got:
            print(f"error: --{name}: unknown {bad or 'empty list'}; choose from {allowed}")
            return 1
    if "goaldiff" in methods and not os.path.exists(os.path.join(args.goal_model, "model.pt")):
        print(f"error: --goal-model: no checkpoint at {args.goal_model} (disco train --condition goal)")
        return 1
    t0 = time.time()
    os.makedirs(args.out, exist_ok=True)
    plan = cell_plan(tasks, scenes, splits, args.trials, args.seed, args.split)
    rows = []
    sampler_params = {"grasp_sampler": {"goal_model_path": os.path.abspath(args.goal_model)}} if "goaldiff" in methods else None
    with RunningCell(args.out, node_parameters=sampler_params):
        client = CellClient("disco_eval_cell", joint_states=False)
        try:
            if not client.wait_ready(300):
                print("error: the cell did not come up")
                return 1
            bar = tqdm(total=len(plan) * len(methods), desc="cell goals", unit="goal")
            for sc, sp, k, task, seed, spec in plan:
                for m in methods:
                    row = dict(scene=sc, split=sp, k=k, task=task.name, instruction=task.instruction, method=m,
                               seed=seed, objects=spec["families"], ok=False, lifted_right=False)
                    try:
                        client.reset_scene(seed=seed, spec=spec)
                        gt0 = client.ground_truth()
                        target = next(o for o in gt0.objects if o.family == task.family)
                        res = client.language_grasp(task.instruction, execute=True, seed=seed, mode=m, timeout=300)
                        gt1 = client.ground_truth()
                        rise = {o.id: o.pose.position.z - next(p.pose.position.z for p in gt0.objects if p.id == o.id)
                                for o in gt1.objects}
                        right = rise.get(target.id, 0.0) >= args.lift_min and all(
                            v < args.lift_min for i, v in rise.items() if i != target.id)
                        row.update(code=error_name(res.error_code), message=res.message[:200], lift_m=rise.get(target.id, 0.0),
                                   lifted_right=bool(res.success and right))
                        if res.success:
                            T = convert.pose_to_matrix(res.chosen.pose.pose)
                            touched = held_parts(seed, spec, gt0, target.id, T, res.chosen.width)
                            o = GraspOutcome(row["lifted_right"], touched["left"], touched["right"], T,
                                             convert.pose_to_matrix(target.pose), task.family)
                            row.update(touched=touched, ok=bool(task.satisfied(o)))
                    except Exception as e:  # noqa: BLE001 - a goal that breaks the client is a data point
                        row.update(code="CLIENT_ERROR", message=repr(e)[:200])
                    rows.append(row)
                    bar.update(1)
                    bar.set_postfix(ok=sum(r["ok"] for r in rows), of=len(rows))
                    if args.out_json:
                        os.makedirs(os.path.dirname(args.out_json) or ".", exist_ok=True)
                        with open(args.out_json, "w") as f:
                            json.dump(dict(partial=True, rows=rows), f, indent=1)
            bar.close()
        finally:
            client.close()
    return report(args, rows, methods, scenes, splits, time.time() - t0)


def report(args, rows, methods, scenes, splits, seconds: float) -> int:
    """Print and write the tables of ``rows``."""
    import json

    summary = summarise(rows, scenes, splits, methods)
    cmd = _report.command_line("disco eval cell", args, skip=("from_json",))
    n = max((v["n"] for v in summary.values()), default=0)
    md = markdown(summary, methods, f"## The cell table (up to {n} goals per cell, execute on)\n\n`{cmd}`")
    print("\n" + md)
    res = dict(command=cmd, split=getattr(args, "split", "validation"), summary=summary, rows=rows, paper=PAPER,
               seconds=round(seconds, 1))
    _report.write_texts([(args.out_json, json.dumps(res, indent=1)), (args.out_md, md)])
    if args.png:
        print("wrote", plot(summary, methods, args.png))
    return 0
