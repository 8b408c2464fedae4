"""`disco soak`: many language goals on random scenes, watching success, latency and memory.

Starts the sim cell (`disco up` on a private ROS domain) unless --use-running, then for each goal
resets the scene to a random one (1-3 objects of the four families, a random seed), asks for a
random task wording of the target's family (execute on) and records success (the simulator's
ground truth says the target rose by at least --lift-min), the goal's wall time and, every
--rss-every goals, the resident memory of every node process (/proc/<pid>/status VmRSS, the node
found by the ``__node:=NAME`` argument `disco up` gives it).

Prints success rate, latency of the first and last decile of goals and each node's RSS growth
after the warm-up goals; writes soak.json and soak.png (RSS per node over goals, latency per goal)
to --out. Exits 1 when a node's RSS grew by more than --max-rss-growth-mb after warm-up, 0
otherwise (a failed goal is a figure, not a failure of the soak).
"""
from __future__ import annotations

from disco_core.vocabulary import BENCHMARK_FAMILIES
from disco_ros.cell import sim_node_names

# task wordings per family ({f} = family); parts are the family's own (disco_core.vocabulary)
TASKS = {
    "mug": ("pick up the {f}", "grasp the {f} by the handle", "grasp the {f} rim", "hand me the {f}"),
    "bottle": ("pick up the {f}", "lift the {f}", "grasp the {f}", "hand over the {f}"),
    "hammer": ("pick up the {f}", "grasp the {f} by the handle", "grasp the {f} head", "hand over the {f}"),
    "fork": ("pick up the {f}", "grasp the {f} by the handle", "hand over the {f}", "grab the {f}"),
}


def node_pids(domain_id: str | None = None) -> dict[str, int]:
    """pid of every node of the cell on ROS domain `domain_id` (default: this process's
    ROS_DOMAIN_ID), from the ``__node:=NAME`` remap `disco up` passes. Other cells on this machine
    (a test run's, another soak's) run the same node names on other domains: their processes are
    told apart by the ROS_DOMAIN_ID in their environment."""
    import os

    domain_id = os.environ.get("ROS_DOMAIN_ID", "") if domain_id is None else str(domain_id)
    mine = f"ROS_DOMAIN_ID={domain_id}".encode()
    found: dict[str, int] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            args = open(f"/proc/{d}/cmdline", "rb").read().split(b"\0")
            if not any(a.startswith(b"__node:=") for a in args):
                continue
            env = open(f"/proc/{d}/environ", "rb").read().split(b"\0")
        except OSError:
            continue
        if domain_id and mine not in env:
            continue
        for a in args:
            if a.startswith(b"__node:="):
                name = a[len(b"__node:="):].decode(errors="replace")
                if name in sim_node_names():
                    found[name] = max(found.get(name, 0), int(d))
    return found


def rss_mb(pid: int, field: str = "VmRSS") -> float | None:
    """A process's resident memory in MB from /proc/PID/status: ``VmRSS`` (all of it) or
    ``RssAnon`` (its private heap and stacks: what a leak grows; without swap the kernel cannot
    page it out, unlike the library pages in ``RssFile`` that reclaim drops and faults back)."""
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _sample(goal: int) -> dict:
    pids = node_pids()
    return {"goal": goal, "pid": pids, "rss": {n: rss_mb(p) for n, p in pids.items()},
            "anon": {n: rss_mb(p, "RssAnon") for n, p in pids.items()}}


def growth_after_warmup(samples: list[dict], warmup: int, key: str = "rss") -> dict[str, float]:
    """RSS growth (MB) per node from the first sample at or after `warmup` goals to the last one.

    samples: [{"goal": k, "pid": {node: pid}, "rss": {node: MB}, "anon": {node: MB}}] in goal
    order; key: which figure ("rss" = VmRSS, "anon" = RssAnon). A node restarted in between (its
    pid changed) is measured from its first sample under the new pid."""
    out: dict[str, float] = {}
    for node in sim_node_names():
        series = [(s["goal"], s.get(key, {}).get(node), s["pid"].get(node)) for s in samples]
        series = [(g, r, p) for g, r, p in series if r is not None]
        if not series:
            continue
        last_pid = series[-1][2]
        series = [(g, r) for g, r, p in series if p == last_pid]
        base = next((r for g, r in series if g >= warmup), None)
        if base is not None:
            out[node] = series[-1][1] - base
    return out


def run(args) -> int:
    import contextlib
    import json
    import time
    from pathlib import Path

    import numpy as np
    from tqdm import tqdm

    from disco_ros.client import CellClient, RunningCell, error_name

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    ctx = contextlib.nullcontext() if args.use_running else RunningCell(out)
    goals, samples = [], []
    with ctx:
        client = CellClient("disco_soak")
        try:
            if not client.wait_ready(300):
                print("error: the cell did not come up")
                return 1
            for k in tqdm(range(args.goals), desc="soak", disable=args.json):
                if k % max(1, args.rss_every) == 0:
                    samples.append(_sample(k))
                n_obj = int(rng.integers(1, 4))
                fams = [str(f) for f in rng.choice(BENCHMARK_FAMILIES, size=n_obj, replace=False)]
                seed = int(rng.integers(0, 1_000_000))
                try:
                    client.reset_scene(seed=seed, families=fams, num_objects=n_obj)
                except RuntimeError as e:
                    goals.append({"goal": k, "ok": False, "error": f"reset: {e}", "wall_s": 0.0})
                    continue
                target = fams[0]
                instruction = str(rng.choice(TASKS[target])).format(f=target)
                if n_obj > 1:
                    colors = {o.family: o.color for o in client.ground_truth().objects}
                    instruction = instruction.replace(target, f"{colors.get(target, '')} {target}".strip())
                z0 = {o.id: o.pose.position.z for o in client.ground_truth().objects if o.family == target}
                t0 = time.perf_counter()
                try:
                    res = client.language_grasp(instruction, execute=True, seed=k, timeout=300)
                except Exception as e:  # noqa: BLE001 - a goal that breaks the client is a data point
                    goals.append({"goal": k, "ok": False, "instruction": instruction, "error": repr(e),
                                  "wall_s": time.perf_counter() - t0})
                    continue
                wall = time.perf_counter() - t0
                z1 = {o.id: o.pose.position.z for o in client.ground_truth().objects}
                lifted = max((z1.get(i, z) - z for i, z in z0.items()), default=0.0)
                goals.append({"goal": k, "instruction": instruction, "objects": fams, "seed": seed,
                              "ok": bool(res.success and lifted >= args.lift_min), "lift_m": lifted,
                              "code": error_name(res.error_code), "wall_s": wall})
                (out / "soak.json").write_text(json.dumps({**_report(args, goals, samples), "partial": True},
                                                          indent=2))
            samples.append(_sample(args.goals))
        finally:
            client.close()

    report = _report(args, goals, samples)
    (out / "soak.json").write_text(json.dumps(report, indent=2))
    _plot(out / "soak.png", samples, goals)
    walls = [g["wall_s"] for g in goals]
    growth = report["rss_growth_after_warmup_mb"]
    n = report["goals"]
    bad = {k: v for k, v in growth.items() if v > args.max_rss_growth_mb}
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k not in ("per_goal", "rss_samples")}, indent=2))
    else:
        print(f"soak: {n} goals, success {100 * report['success_rate']:.1f} %")
        if walls:
            print(f"goal wall time median: first decile {report['latency_first_decile_s']:.1f} s, "
                  f"last decile {report['latency_last_decile_s']:.1f} s")
        anon = report["rss_anon_growth_after_warmup_mb"]
        print(f"{'node':<20}{'RSS growth after warm-up (MB)':>32}{'of it RssAnon (MB)':>20}")
        for node, v in growth.items():
            print(f"{node:<20}{v:>32.1f}{anon.get(node, float('nan')):>20.1f}{'   > bound' if node in bad else ''}")
        print(f"report: {out / 'soak.json'}, plot: {out / 'soak.png'}")
    return 1 if bad else 0


def _report(args, goals: list, samples: list) -> dict:
    """The soak's figures from the goals and RSS samples so far (also written after every goal,
    so an interrupted soak leaves its data behind)."""
    import numpy as np

    n = len(goals)
    dec = max(1, n // 10)
    walls = [g["wall_s"] for g in goals]
    warmup = min(args.warmup, max(0, args.goals - 1))
    growth = growth_after_warmup(samples, warmup)
    report = {
        "goals": n, "success_rate": sum(g["ok"] for g in goals) / max(1, n),
        "latency_first_decile_s": float(np.median(walls[:dec])) if walls else None,
        "latency_last_decile_s": float(np.median(walls[-dec:])) if walls else None,
        "rss_growth_after_warmup_mb": growth, "max_rss_growth_mb": args.max_rss_growth_mb,
        "rss_anon_growth_after_warmup_mb": growth_after_warmup(samples, warmup, "anon"),
        "rss_samples": samples, "per_goal": goals,
        "command": f"disco soak --goals {args.goals} --seed {args.seed}",
    }
    return report


def _plot(path, samples, goals) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for node in sim_node_names():
        pts = [(s["goal"], s["rss"][node]) for s in samples if s["rss"].get(node) is not None]
        if pts:
            a.plot([p[0] for p in pts], [p[1] for p in pts], "-o", ms=3, label=node)
    a.set_xlabel("goal")
    a.set_ylabel("RSS (MB)")
    a.set_title("resident memory per node")
    a.legend(fontsize=7)
    b.plot([g["goal"] for g in goals], [g["wall_s"] for g in goals], ".", ms=4)
    b.plot([g["goal"] for g in goals if not g["ok"]], [g["wall_s"] for g in goals if not g["ok"]], "rx",
           label="failed")
    b.set_xlabel("goal")
    b.set_ylabel("goal wall time (s)")
    b.set_title("latency per goal")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
