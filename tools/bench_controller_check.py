#!/usr/bin/env python3
"""What the sim bridge controller's checks cost per FollowJointTrajectory goal (issue #25).

    OMP_NUM_THREADS=1 .venv/bin/python tools/bench_controller_check.py [--repeats 20]

Plans grasps as the executor does (config/executor.yaml: 0.3 of the velocity and acceleration
limits, TOPP-RA, 50 ms knots; top grasps low over the table) and times, for each approach and
lift trajectory as the controller receives it, `validate_trajectory` + `check_path_limits` with
the controller's limits (config/sim_bridge.yaml), without and with the whole-arm sweep. Prints
the median ms per goal, the sweep's clearance evaluations, and how close the interpolated
trajectories come to the controller's limits (the largest |qd| / vmax and |qdd| / amax), which
is the margin the executor's plans keep.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from disco_core.process_setup import configure_process  # noqa: E402

configure_process(threads=1)

import numpy as np  # noqa: E402

from disco_core.kinematics import (CollisionChecker, GraspPlanner, PandaKinematics, PlannerConfig,  # noqa: E402
                                   SafetyLimits)
from disco_core.kinematics.collision import workspace_planes  # noqa: E402
from sim_bridge.build import FINGER_SPEED  # noqa: E402
from sim_bridge.controller import (ArmClearance, check_path_limits, segment_speed_bounds,  # noqa: E402
                                   validate_trajectory)

def _params() -> dict:
    import yaml

    text = (Path(__file__).resolve().parents[1] / "config" / "sim_bridge.yaml").read_text()
    return yaml.safe_load(text)["sim_bridge"]["ros__parameters"]


PARAMS = _params()
BOX = (PARAMS["workspace_min"], PARAMS["workspace_max"])          # the TCP's box
LINK_BOX = (PARAMS["link_box_min"], PARAMS["link_box_max"])       # every link's and the hand's
GRASPS = [(0.5, 0.0, 0.02, 0.3), (0.6, -0.25, 0.03, -0.5), (0.4, 0.3, 0.1, 2.0), (0.45, 0.2, 0.05, 1.0),
          (0.55, 0.1, 0.015, 0.0)]                  # x, y, z (m), yaw (rad) of a top grasp


def top_grasp(x, y, z, yaw) -> np.ndarray:
    """(4, 4) TCP pose: approach axis down, closing axis turned by yaw."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, s, 0], [s, -c, 0], [0, 0, -1.0]])
    T[:3, 3] = [x, y, z]
    return T


def executor_trajectories(kin) -> tuple:
    """([(Trajectory of disco_core.kinematics.timing, finger width)] of the approach and lift of
    GRASPS, [CPU s each plan took])."""
    planner = GraspPlanner(kin, CollisionChecker(kin, margin=0.003), PlannerConfig(vel_scale=0.3, acc_scale=0.3))
    out, cpu = [], []
    for g in GRASPS:
        t0 = time.process_time()
        plan = planner.plan(top_grasp(*g), 0.04, kin.home, None, 0.0)
        cpu.append(time.process_time() - t0)
        if not plan.ok:
            raise RuntimeError(f"grasp {g}: {plan.message}")
        out += [(plan.approach, plan.open_width), (plan.lift, 0.04)]
    return out, cpu


def check_once(kin, cc, planes, limits, tr, width, reach=None) -> tuple:
    """(CPU s, wall s, clearance evaluations, message, Trajectory) of one goal's validation as
    the node runs it; reach (7,) (CollisionChecker.joint_reach) turns the whole-arm sweep on."""
    names = list(kin.joint_names)
    calls = [0]

    def clearance(q):
        calls[0] += 1
        return cc.plane_clearance(q, width, planes)

    t0, c0 = time.perf_counter(), time.process_time()
    traj, err = validate_trajectory(names, list(tr.t), list(tr.q), list(tr.qd), tr.q[0], names,
                                    lower=limits.lower, upper=limits.upper, vmax=limits.vmax)
    if not err:
        sweep = None if reach is None else ArmClearance(clearance, reach, extra_speed=FINGER_SPEED)
        err = check_path_limits(traj, kin.fk, limits, names, 0.01, goal_offset=0, arm=sweep)
    return time.process_time() - c0, time.perf_counter() - t0, calls[0], err, traj


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args(argv)
    kin = PandaKinematics()
    cc = CollisionChecker(PandaKinematics(), margin=0.0)
    planes = workspace_planes(cc, 0.0, *LINK_BOX, box_name="the link box")
    limits = SafetyLimits.for_panda(kin, *BOX, table_height=0.0)
    trajs, plan_cpu = executor_trajectories(kin)
    durs = [tr.duration for tr, _ in trajs]
    print(f"{len(trajs)} executor trajectories ({min(durs):.2f}-{max(durs):.2f} s, "
          f"{min(len(t.t) for t, _ in trajs)}-{max(len(t.t) for t, _ in trajs)} points) x {args.repeats}; "
          f"planning one grasp took {1e3 * np.median(plan_cpu):.0f} ms CPU (median)")
    reach = cc.joint_reach()
    for sweep in (None, reach):
        cpu, wall, calls = [], [], []
        for tr, w in trajs:
            for _ in range(args.repeats):
                c, t, n, err, _ = check_once(kin, cc, planes, limits, tr, w, sweep)
                if err:
                    raise RuntimeError(f"an executor plan was refused: {err}")
                cpu.append(c)
                wall.append(t)
                calls.append(n)
        print(f"{'with' if sweep is not None else 'without'} the whole-arm sweep: {1e3 * np.median(cpu):.1f} ms CPU "
              f"per goal (median; p90 {1e3 * np.percentile(cpu, 90):.1f}), wall {1e3 * np.median(wall):.1f} ms"
              + (f"; clearance evaluations per goal {np.median(calls):.0f} (median)" if sweep is not None else ""))
    vr, ar = [], []
    for tr, w in trajs:
        traj = check_once(kin, cc, planes, limits, tr, w)[4]
        vr.append(np.max(segment_speed_bounds(traj) / limits.vmax))
        h, C = traj.coefficients
        acc = np.abs(np.stack([2 * C[2], 2 * C[2] + 6 * C[3]])) / (h[None, :, None] ** 2)
        ar.append(np.max(acc / limits.amax))
    print(f"executor plans as interpolated: largest |qd| / vmax {max(vr):.3f}, |qdd| / amax {max(ar):.3f} "
          f"(planned at 0.3 of both)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
