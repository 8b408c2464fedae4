"""`disco bench cell`: time per stage of a language goal on the simulated cell.

Starts the sim cell (`disco up` on a private ROS domain) unless --use-running, then runs N goals and prints
median / p90 seconds of capture, reason, sample, select (IK + collision checks of the ranked
candidates, in the executor) and the total to the first commanded motion (capture + reason +
sample + select: the executor sends the gripper and arm goals right after), plus execute when
--execute is given. --json prints the same figures as JSON.
"""
from __future__ import annotations

HELP = "time per stage of a language goal (capture, reason, sample, select/IK, to first motion)"


def add_arguments(p) -> None:
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--instruction", default="pick up the bottle")
    p.add_argument("--family", default="bottle", help="object family of the bench scene")
    p.add_argument("--execute", action="store_true", help="also execute (moves the sim robot; reset between runs)")
    p.add_argument("--use-running", action="store_true", help="use the cell already running on this ROS_DOMAIN_ID")
    p.add_argument("--out", default="out/bench_cell")
    p.add_argument("--json", action="store_true")


def main(args) -> int:
    import contextlib
    import json
    import time

    import numpy as np
    from tqdm import tqdm

    from disco_ros.cli._cell import CellClient, RunningCell, error_name

    ctx = contextlib.nullcontext() if args.use_running else RunningCell(args.out)
    rows, errors = [], []
    with ctx:
        client = CellClient("disco_bench_cell")
        try:
            if not client.wait_ready(300):
                print("error: the cell did not come up")
                return 1
            client.reset_scene(seed=0, families=[args.family])
            client.language_grasp(args.instruction, execute=False, seed=0)     # warm-up (model, embedder)
            for k in tqdm(range(args.runs), desc="bench cell", disable=args.json):
                if args.execute and k:
                    client.reset_scene(seed=0, families=[args.family])
                t0 = time.perf_counter()
                res = client.language_grasp(args.instruction, execute=args.execute, seed=k)
                wall = time.perf_counter() - t0
                st = {}
                for s in res.stage_times:      # sample/select repeat when the orchestrator resamples
                    st[s.stage] = st.get(s.stage, 0.0) + s.seconds
                st["rounds"] = float(sum(1 for s in res.stage_times if s.stage == "sample"))
                if not res.success:
                    errors.append(f"run {k}: [{error_name(res.error_code)}] {res.message}")
                st["to_first_motion"] = sum(st.get(s, 0.0) for s in ("capture", "reason", "sample", "select"))
                st["wall"] = wall
                rows.append(st)
        finally:
            client.close()
    keys = (["capture", "reason", "sample", "select", "to_first_motion"] + (["execute"] if args.execute else [])
            + ["wall", "rounds"])
    fig = {}
    for kk in keys:
        v = [r[kk] for r in rows if kk in r]
        if v:
            fig[kk] = {"median_s": float(np.median(v)), "p90_s": float(np.percentile(v, 90)), "n": len(v)}
    if args.json:
        print(json.dumps({"instruction": args.instruction, "runs": args.runs, "stages": fig, "errors": errors}, indent=2))
    else:
        print(f"language goal '{args.instruction}' x{args.runs} ({'execute' if args.execute else 'plan only'})")
        print(f"{'stage':<18}{'median s':>10}{'p90 s':>10}{'n':>4}")
        for kk, f in fig.items():
            print(f"{kk:<18}{f['median_s']:>10.3f}{f['p90_s']:>10.3f}{f['n']:>4}")
        for e in errors:
            print("  " + e)
    return 0
