"""`disco bench cell`: time per stage of a language goal on the simulated cell, the cost curve.

Starts the sim cell (`disco up` on a private ROS domain) unless --use-running, then runs N goals
over the object families (round robin, a new seeded scene per goal, 1..--max-objects objects:
the target family plus distinct clutter families) and prints median / p90 seconds of capture,
reason, sample, select (IK + collision checks of the ranked candidates, in the executor) and the
total to the first commanded motion (capture + reason + sample + select: the executor sends the
gripper and arm goals right after), plus execute when --execute is given, overall and per family,
and the sampling rounds per goal. --json prints the same figures as JSON; --png draws them.
--cpu S (the cell it starts only) also reports each node's CPU, in cores, over S seconds of the
idle cell after the warm-up goal, over the whole goal loop (scene resets included) and inside the
goal calls alone (from /proc/<pid>/stat).

    disco bench cell --runs 20 --cpu 20 --json --png docs/figures/bench_cell.png

--compare-console runs the same goals on two cells in one run: without the console node, and with
it and one connected browser stand-in (the console's cost on the cell, issue #27).
"""
from __future__ import annotations

from disco_core.vocabulary import BENCHMARK_FAMILIES
from disco_ros.cell import sim_node_names

STAGES = ("capture", "reason", "sample", "select", "to_first_motion")


def cpu_seconds(pids: dict) -> dict:
    """{node: user + system CPU seconds so far} of each pid (children's threads included)."""
    import os

    out = {}
    for node, pid in pids.items():
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            out[node] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            pass
    return out


def cpu_cores(before: dict, after: dict, seconds: float) -> dict:
    """{node: mean cores} between two cpu_seconds() readings, and their total."""
    d = {n: round((after[n] - before[n]) / max(seconds, 1e-9), 3) for n in after if n in before}
    d["total"] = round(sum(d.values()), 3)
    return d


def goal_plan(runs: int, families, max_objects: int, seed: int) -> list:
    """[(seed, target family, scene families)] for each goal: round robin over the families, the
    clutter (0 .. max_objects - 1 other objects) drawn from the other families by the goal's seed,
    so that the instruction names one object."""
    import numpy as np

    out = []
    for k in range(runs):
        fam = families[k % len(families)]
        rng = np.random.default_rng(seed + k)
        others = [f for f in BENCHMARK_FAMILIES if f != fam]
        n_clutter = int(rng.integers(0, min(max_objects, len(others) + 1)))
        clutter = [str(f) for f in rng.choice(others, n_clutter, replace=False)] if n_clutter else []
        out.append((seed + k, fam, [fam] + clutter))
    return out


def stage_seconds(res) -> dict:
    """Per-stage seconds of one LanguageGrasp result (sample/select summed over rounds) + rounds."""
    st: dict = {}
    for s in res.stage_times:
        st[s.stage] = st.get(s.stage, 0.0) + s.seconds
    st["rounds"] = float(sum(1 for s in res.stage_times if s.stage == "sample"))
    st["to_first_motion"] = sum(st.get(s, 0.0) for s in ("capture", "reason", "sample", "select"))
    return st


def figures(rows: list, keys) -> dict:
    import numpy as np

    fig = {}
    for kk in keys:
        v = [r[kk] for r in rows if kk in r]
        if v:
            fig[kk] = {"median_s": float(np.median(v)), "p90_s": float(np.percentile(v, 90)), "n": len(v)}
    return fig


def plot(path: str, rows: list, families) -> None:
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [3, 1]})
    w = 0.8 / max(1, len(families))
    for j, fam in enumerate(families):
        fr = [r for r in rows if r["family"] == fam]
        med = [np.median([r.get(s, 0.0) for r in fr]) if fr else 0 for s in STAGES]
        p90 = [np.percentile([r.get(s, 0.0) for r in fr], 90) if fr else 0 for s in STAGES]
        x = np.arange(len(STAGES)) + j * w
        ax.bar(x, med, w, label=fam)
        ax.errorbar(x, med, yerr=[np.zeros(len(med)), np.subtract(p90, med)], fmt="none", ecolor="k", capsize=2)
    ax.axhline(1.0, color="r", ls="--", lw=0.8, label="1 s target")
    ax.set_xticks(np.arange(len(STAGES)) + w * (len(families) - 1) / 2)
    ax.set_xticklabels([s.replace("_", " ") for s in STAGES])
    ax.set_ylabel("seconds (bar: median, whisker: p90)")
    ax.legend(fontsize=8)
    rounds = [int(r["rounds"]) for r in rows]
    ax2.hist(rounds, bins=np.arange(0.5, max(rounds + [3]) + 1.5), rwidth=0.8)
    ax2.set_xlabel("sampling rounds per goal")
    ax2.set_ylabel("goals")
    fig.suptitle(f"disco bench cell: {len(rows)} goals (plan only)" if not any("execute" in r for r in rows)
                 else f"disco bench cell: {len(rows)} goals (executed)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bench_goals(client, plan, args, pids: dict) -> tuple:
    """(rows, errors, cpu) of the goals of ``plan`` on a ready cell: one row of stage seconds per
    goal; cpu {phase: {node: cores}} over the idle cell (--cpu S) and over the goals, for ``pids``."""
    import time

    from tqdm import tqdm

    from disco_ros.client import error_name

    rows, errors, cpu = [], [], {}
    if pids:
        c0, t0 = cpu_seconds(pids), time.perf_counter()
        time.sleep(args.cpu)   # the measured idle window itself
        cpu["idle"] = cpu_cores(c0, cpu_seconds(pids), time.perf_counter() - t0)
    in_goals, t_goals = dict.fromkeys(pids, 0.0), 0.0     # CPU s and wall s inside the goal calls
    c_all, t_all = cpu_seconds(pids), time.perf_counter()
    for k, (seed, fam, scene) in enumerate(tqdm(plan, desc="bench cell", disable=args.json)):
        client.reset_scene(seed=seed, families=scene, num_objects=len(scene))
        c0, t0 = cpu_seconds(pids), time.perf_counter()
        res = client.language_grasp(args.instruction.format(family=fam), execute=args.execute, seed=k)
        t1, c1 = time.perf_counter(), cpu_seconds(pids)
        st = stage_seconds(res)
        st["wall"] = t1 - t0
        t_goals += t1 - t0
        for n in in_goals:
            in_goals[n] += c1.get(n, 0.0) - c0.get(n, 0.0)
        st.update(family=fam, objects=len(scene), seed=seed, ok=bool(res.success))
        if not res.success:
            errors.append(f"goal {k} ({fam}, seed {seed}): [{error_name(res.error_code)}] {res.message}")
        rows.append(st)
    if pids:
        cpu["goals_and_resets"] = cpu_cores(c_all, cpu_seconds(pids), time.perf_counter() - t_all)
        cpu["in_goals"] = cpu_cores(dict.fromkeys(in_goals, 0.0), in_goals, t_goals)
    return rows, errors, cpu


def bench_cell_once(args, plan, out_dir: str, console: str = "on") -> tuple:
    """(rows, errors, cpu) of one cell: started here unless --use-running. console: "on" (the
    cell as described), "off" (the cell without its console node) or "browser" (with the console
    and one connected browser stand-in reading its event stream and every camera frame)."""
    import contextlib

    from disco_ros.client import CellClient, RunningCell

    if args.use_running:
        ctx = contextlib.nullcontext()
    else:
        port = free_port() if console == "browser" else 0
        ctx = RunningCell(out_dir, node_parameters={"console": {"http_port": port, "foxglove_port": 0}},
                          drop_nodes=("console",) if console == "off" else ())
    with ctx:
        client = CellClient("disco_bench_cell", joint_states=False)
        viewer = None
        try:
            if not client.wait_ready(300):
                raise RuntimeError("the cell did not come up")
            # warm-up (model, embedder, first IK) on a scene of its own, not counted
            client.reset_scene(seed=args.seed + 10_000, families=[args.families[0]])
            client.language_grasp(args.instruction.format(family=args.families[0]), execute=False, seed=0)
            if console == "browser":
                viewer = start_viewer(port)
            pids = {} if args.cpu <= 0 or args.use_running else \
                {n: p for n in sim_node_names() if (p := ctx.pid(n)) is not None}
            return bench_goals(client, plan, args, pids)
        finally:
            if viewer is not None:
                viewer.stop()
            client.close()


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_viewer(port: int):
    """A browser stand-in on the console (disco_ros.console.viewer), once its page answers."""
    import time
    import urllib.error
    import urllib.request

    from disco_ros.console.viewer import ViewerStandIn

    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60.0
    while True:
        try:
            urllib.request.urlopen(url + "/", timeout=5.0).close()
            break
        except (urllib.error.URLError, OSError):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the console did not answer on {url}") from None
            time.sleep(0.5)   # poll until the console node has bound its port
    return ViewerStandIn(url).start()


def make_report(args, rows, errors, cpu) -> dict:
    keys = list(STAGES) + (["execute"] if args.execute else []) + ["wall", "rounds"]
    return {"instruction": args.instruction, "runs": args.runs, "max_objects": args.max_objects,
            "execute": bool(args.execute), "stages": figures(rows, keys),
            "per_family": {f: figures([r for r in rows if r["family"] == f], keys) for f in args.families},
            "rounds_histogram": {str(n): sum(1 for r in rows if int(r["rounds"]) == n)
                                 for n in sorted({int(r["rounds"]) for r in rows})},
            "succeeded": sum(r["ok"] for r in rows), "errors": errors, "cpu_cores": cpu, "goals": rows}


def format_report(args, report: dict) -> str:
    lines = [f"language goals '{args.instruction}' x{args.runs} over {', '.join(args.families)} "
             f"(1..{args.max_objects} objects, {'execute' if args.execute else 'plan only'})",
             f"{'stage':<18}{'median s':>10}{'p90 s':>10}{'n':>4}   " + "  ".join(f"{f:>12}" for f in args.families)]
    for kk, f in report["stages"].items():
        fam = "  ".join(f"{report['per_family'][x].get(kk, {}).get('median_s', float('nan')):>12.3f}"
                        for x in args.families)
        lines.append(f"{kk:<18}{f['median_s']:>10.3f}{f['p90_s']:>10.3f}{f['n']:>4}   {fam}")
    lines.append(f"rounds per goal: {report['rounds_histogram']}; succeeded {report['succeeded']}/{report['runs']}")
    lines += [f"CPU ({phase}, cores): " + ", ".join(f"{n} {v:.2f}" for n, v in d.items())
              for phase, d in report["cpu_cores"].items()]
    return "\n".join(lines + ["  " + e for e in report["errors"]])


def run(args) -> int:
    import json

    unknown = [f for f in args.families if f not in BENCHMARK_FAMILIES]
    if unknown or not args.families:
        print(f"error: --families: unknown {unknown} (known: {', '.join(BENCHMARK_FAMILIES)})")
        return 2
    if args.compare_console and args.use_running:
        print("error: --compare-console starts its own cells; it cannot --use-running")
        return 2
    plan = goal_plan(args.runs, list(args.families), max(1, args.max_objects), args.seed)
    variants = ("off", "browser") if args.compare_console else ("on",)
    reports = {}
    for console in variants:
        try:
            rows, errors, cpu = bench_cell_once(args, plan, f"{args.out}/console_{console}", console)
        except RuntimeError as e:
            print(f"error: {e}")
            return 1
        reports[console] = make_report(args, rows, errors, cpu)
    report = reports["on"] if not args.compare_console else {"console_comparison": reports}
    if args.png and not args.compare_console and report["goals"]:
        plot(args.png, report["goals"], list(args.families))
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    for console, rep in reports.items():
        if args.compare_console:
            print({"off": "\n== without the console node", "browser": "\n== with the console and one browser"}[console])
        print(format_report(args, rep))
    return 0
