"""`disco bench select`: the executor's selection (IK + collision checks of ranked candidates)
and the motion it plans, measured in one process on goals recorded from the sim cell.

1. Starts the sim cell (unless --use-running) and records --goals goals over the four families:
   capture -> reason -> sample (64 disco candidates), the scene cloud and the table.
2. Plans each goal the way the executor does (selection rank, then the first feasible candidate),
   with the planner's no-IK screening on and off (the speed-up's ratio, same process, same goals),
   and reports seconds per goal (median / p90), candidates tried, and the rejection reasons.
3. Times the chosen grasp's motion with TOPP-RA and with one trapezoid per segment, and reports the
   durations and how close each comes to the Panda's velocity and acceleration limits (peak |qd| /
   vmax and |qdd| / amax over all joints and samples; the executor's own scale is 0.3).

    disco bench select --goals 12 --json
"""
from __future__ import annotations


FAMILIES = (("mug", "grasp the mug by the handle"), ("bottle", "pick up the bottle"),
            ("hammer", "grasp the hammer by the head"), ("fork", "pick up the fork"))


def record(goals: int, seed: int, use_running: bool, out: str) -> list:
    """Goals from the sim cell: [{family, T (64, 4, 4), W, S, D, scene (M, 3), table}]."""
    import contextlib

    import numpy as np
    from tqdm import tqdm

    from disco_ros import convert
    from disco_ros import runtime as rt
    from disco_ros.client import CellClient, RunningCell

    cases = []
    with contextlib.nullcontext() if use_running else RunningCell(out):
        c = CellClient("disco_bench_select")
        try:
            if not c.wait_ready(300):
                raise RuntimeError("the cell did not come up")
            R, S = rt.get_interface("disco_msgs/srv/ReasonKeyframes"), rt.get_interface("disco_msgs/srv/SampleGrasps")
            reason = c.node.create_client(R, "/keyframe_reasoner/reason")
            sample = c.node.create_client(S, "/grasp_sampler/sample_grasps")
            for k in tqdm(range(goals), desc="recording goals"):
                fam, instruction = FAMILIES[k % len(FAMILIES)]
                c.reset_scene(seed=seed + k, families=[fam])
                cap = rt.call_service(c.capture, c.Capture.Request(max_age=5.0), timeout_sec=30)
                rea = rt.call_service(reason, R.Request(instruction=instruction, snapshot=cap.snapshot), timeout_sec=60)
                if rea.error_code:
                    continue
                objs = {o.id: o for o in cap.snapshot.objects.objects}
                cloud = rea.target.cloud if rea.target.cloud.width else objs[rea.target.id].cloud
                smp = rt.call_service(sample, S.Request(object_cloud=cloud, keyframes=list(rea.keyframes),
                                                        mode="disco", num_samples=64, seed=k), timeout_sec=60)
                g = list(smp.grasps.grasps)
                if not g:
                    continue
                cases.append(dict(family=fam, T=np.stack([convert.pose_to_matrix(x.pose.pose) for x in g]),
                                  W=np.array([x.width for x in g]), S=np.array([x.score for x in g]),
                                  D=np.array([x.keyframe_deviation for x in g]),
                                  scene=convert.msg_to_cloud(cap.snapshot.scene_cloud),
                                  table=float(cap.snapshot.table_height)))
        finally:
            c.close()
    return cases


def plan_goal(planner, kin, case) -> tuple:
    """(seconds, candidates tried, rejection counts, GraspPlan or None): selection + first feasible."""
    import time

    import numpy as np

    from disco_core.selection import SelectionConfig, select_candidates

    t0 = time.perf_counter()
    sel = select_candidates(case["T"], case["W"], case["S"], case["D"], case["table"], SelectionConfig(max_candidates=64))
    rng = np.random.default_rng(0)
    counts: dict = {}
    for k, i in enumerate(sel.order):
        p = planner.plan(case["T"][i], case["W"][i], kin.home, case["scene"], case["table"], rng=rng)
        if p.ok:
            return time.perf_counter() - t0, k + 1, counts, p
        counts[p.error] = counts.get(p.error, 0) + 1
    return time.perf_counter() - t0, len(sel.order), counts, None


def run(args) -> int:
    import json

    import numpy as np
    import toppra.algorithm  # noqa: F401  (imported before timing: its first import takes seconds)

    from disco_core.kinematics import CollisionChecker, GraspPlanner, PandaKinematics, PlannerConfig, parametrize

    cases = record(args.goals, args.seed, args.use_running, args.out)
    kin = PandaKinematics()
    cc = CollisionChecker(kin, margin=0.003, resolution=0.005)       # config/executor.yaml's values
    planners = {name: GraspPlanner(kin, cc, PlannerConfig(collision_margin=0.003, screen=screen))
                for name, screen in (("screened", True), ("unscreened", False))}
    rows = {name: [] for name in planners}
    motion = []
    for case in cases:
        for name in ("unscreened", "screened"):      # both on the same goal, one after the other
            planners[name].warm_q = None
            sec, tried, counts, plan = plan_goal(planners[name], kin, case)
            rows[name].append(dict(family=case["family"], seconds=sec, tried=tried, feasible=plan is not None,
                                   rejected=counts))
        if plan is None:
            continue
        cfg = planners["screened"].cfg
        wp = plan.details["waypoints"]
        segs = {"approach": [np.stack([kin.home, plan.q_pre]), wp["approach"]], "lift": [wp["lift"]]}
        m = {"family": case["family"]}
        for method in ("trapezoid", "toppra"):
            trs = {k: parametrize(v, kin.vmax, kin.amax, cfg.dt, cfg.vel_scale, cfg.acc_scale, method)
                   for k, v in segs.items()}
            m[method] = dict(seconds=sum(t.duration for t in trs.values()),
                             peak_velocity=max(float(np.max(np.abs(t.qd) / kin.vmax)) for t in trs.values()),
                             peak_acceleration=max(float(np.max(np.abs(t.qdd) / kin.amax)) for t in trs.values()))
        motion.append(m)

    def stats(v):
        return dict(median=float(np.median(v)), p90=float(np.percentile(v, 90))) if len(v) else {}

    rep = dict(goals=len(cases), command="disco bench select " + f"--goals {args.goals} --seed {args.seed}")
    for name, rs in rows.items():
        rej: dict = {}
        for r in rs:
            for k, n in r["rejected"].items():
                rej[k] = rej.get(k, 0) + n
        rep[name] = dict(seconds=stats([r["seconds"] for r in rs]), tried=stats([r["tried"] for r in rs]),
                         feasible=sum(r["feasible"] for r in rs), rejected=rej)
    ratio = [u["seconds"] / max(s["seconds"], 1e-9) for u, s in zip(rows["unscreened"], rows["screened"])]
    rep["speedup_median_of_goal_ratios"] = float(np.median(ratio)) if ratio else float("nan")
    rep["motion"] = {meth: {k: stats([m[meth][k] for m in motion]) for k in ("seconds", "peak_velocity",
                                                                          "peak_acceleration")}
                     for meth in ("trapezoid", "toppra")}
    rep["motion_ratio_toppra_over_trapezoid"] = stats([m["toppra"]["seconds"] / m["trapezoid"]["seconds"] for m in motion])
    if args.json:
        print(json.dumps(rep, indent=1))
        return 0
    print(f"{len(cases)} goals recorded from the sim cell; selection + first feasible plan per goal")
    for name in ("unscreened", "screened"):
        r = rep[name]
        print(f"  {name:10s} {r['seconds'].get('median', float('nan')):6.3f} s median, {r['seconds'].get('p90', float('nan')):6.3f} s p90; "
              f"tried {r['tried'].get('median', 0):.0f} median; feasible {r['feasible']}/{len(cases)}; rejected {r['rejected']}")
    print(f"  speed-up (median of per-goal ratios): {rep['speedup_median_of_goal_ratios']:.1f}x")
    print("motion of the chosen grasp (approach + lift; vel/acc as a fraction of the Panda's limits)")
    for meth in ("trapezoid", "toppra"):
        mm = rep["motion"][meth]
        print(f"  {meth:10s} {mm['seconds'].get('median', float('nan')):5.2f} s median; peak velocity "
              f"{mm['peak_velocity'].get('median', float('nan')):.2f}, peak acceleration {mm['peak_acceleration'].get('median', float('nan')):.2f} (medians)")
    return 0
