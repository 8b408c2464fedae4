"""`disco demo` (what `make demo` runs): the simulated cell end to end.

Starts the sim cell as separate rclpy processes on Fast DDS (`disco up` of config/cells/sim.yaml,
on a private ROS_DOMAIN_ID with localhost discovery unless ROS_DOMAIN_ID is set: sim_bridge, capture, keyframe_reasoner (offline), grasp_sampler (committed
checkpoint), executor, orchestrator), then asks the language-goal service for

  1. "grasp the mug by the handle"      (a task of the paper)
  2. "hand over the hammer"             (unseen wording: hold the head so the handle is offered)

on a table with a mug and a hammer, prints what happened (target, keyframes, reasoning, chosen
grasp, stage times, whether the object was lifted, from the simulator's ground truth), and writes
a PNG of each executed grasp (front and left views, keyframes, candidates, chosen grasp) to --out.
"""
from __future__ import annotations


GOALS = ("grasp the mug by the handle", "hand over the hammer")


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text.lower()).strip("_")[:40]


def _capture(client, tries: int = 20):
    """A capture snapshot with images (None if the cameras never gave a fresh one)."""
    import time

    for _ in range(tries):
        cap = client.rt.call_service(client.capture, client.Capture.Request(include_images=True, max_age=10.0),
                                     timeout_sec=60)
        if cap.error_code == 0:
            return cap
        time.sleep(0.5)
    return None


def run(args) -> int:
    import time
    from pathlib import Path

    import numpy as np

    from disco_ros.client import CellClient, RunningCell, describe, draw_views

    out = Path(args.out)
    goals = args.instruction or list(GOALS)
    t_start = time.time()
    print(f"disco demo: starting the sim cell (log: {out / 'cell.log'}) ...", flush=True)
    failures = 0
    with RunningCell(out) as cell:
        client = CellClient("disco_demo")
        try:
            if not client.wait_ready(args.startup_timeout):
                print("error: the cell did not come up; last log lines:\n" + cell.log()[-2000:])
                return 1
            from disco_ros import convert

            for i, instruction in enumerate(goals):
                print(f"\n=== goal {i + 1}: \"{instruction}\"", flush=True)
                try:
                    client.reset_scene(seed=args.seed, families=["mug", "hammer"], num_objects=2)
                except (RuntimeError, client.rt.RuntimeCallError) as e:
                    print(f"  error: {e}")
                    failures += 1
                    continue
                gt0 = {o.id: o for o in client.ground_truth().objects}
                before = _capture(client)          # the scene the grasp is planned on, for the picture
                t0 = time.time()
                res = client.language_grasp(instruction, execute=not args.plan_only, seed=0)
                dt = time.time() - t0
                print(describe(res))
                print(f"  wall time {dt:.1f} s")
                if not res.success:
                    failures += 1
                    continue
                gt1 = {o.id: o for o in client.ground_truth().objects}
                for oid, o in gt1.items():
                    dz = o.pose.position.z - gt0[oid].pose.position.z
                    if abs(dz) > 0.01:
                        print(f"  simulator: the {o.color} {o.family} moved {dz * 100:+.1f} cm in z")
                cap = before if before is not None else _capture(client)
                if cap is None:
                    print("  (no picture: no camera snapshot)")
                    continue
                kf = [(np.array([k.position.x, k.position.y, k.position.z]), k.part) for k in res.keyframes]
                grasps = [(convert.pose_to_matrix(g.pose.pose), g.width) for g in res.candidates.grasps]
                chosen = (convert.pose_to_matrix(res.chosen.pose.pose), res.chosen.width)
                png = out / f"grasp_{i + 1}_{_slug(instruction)}.png"
                draw_views(png, cap.snapshot, kf, grasps, chosen, f'"{instruction}": {res.message[:90]}')
                after = _capture(client)
                if after is not None:
                    draw_views(out / f"grasp_{i + 1}_{_slug(instruction)}_after.png", after.snapshot, [], [], None,
                               f'after "{instruction}"')
                print(f"  picture: {png} (and _after.png)")
        finally:
            client.close()
    print(f"\ndisco demo: {len(goals) - failures}/{len(goals)} goals succeeded in {time.time() - t_start:.0f} s")
    return 0
