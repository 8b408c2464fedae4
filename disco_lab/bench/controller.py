"""`disco bench controller`: what the sim bridge controller's checks cost per FollowJointTrajectory goal.

Plans grasps as the executor does (config/executor.yaml: 0.3 of the velocity and acceleration
limits, TOPP-RA, 50 ms knots; top grasps low over the table) and times, for each approach and
lift trajectory as the controller receives it, `validate_trajectory` + `check_path_limits` with
the controller's limits (config/sim_bridge.yaml), without and with the whole-arm sweep. Reports
the median ms per goal, the sweep's clearance evaluations, and how close the interpolated
trajectories come to the controller's limits (the largest |qd| / vmax and |qdd| / amax), which
is the margin the executor's plans keep (issue #25).

    disco bench controller --repeats 20
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from disco_core.kinematics import CollisionChecker, GraspPlanner, PandaKinematics, PlannerConfig, SafetyLimits
from disco_core.kinematics.collision import workspace_planes
from sim_bridge.build import FINGER_SPEED
from sim_bridge.controller import ArmClearance, check_path_limits, segment_speed_bounds, validate_trajectory


def controller_boxes() -> tuple:
    """((TCP box min, max), (link box min, max)) of the sim bridge's controller, from its params
    file (config/sim_bridge.yaml), the one place they are set."""
    import yaml

    text = (Path(__file__).resolve().parents[2] / "config" / "sim_bridge.yaml").read_text()
    params = yaml.safe_load(text)["sim_bridge"]["ros__parameters"]
    return (params["workspace_min"], params["workspace_max"]), (params["link_box_min"], params["link_box_max"])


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


def measure(repeats: int = 20) -> dict:
    """The figures: executor trajectories' durations, planning CPU, and the check's CPU / wall ms
    per goal without and with the whole-arm sweep (medians, p90), with the limit ratios."""
    box, link_box = controller_boxes()
    kin = PandaKinematics()
    cc = CollisionChecker(PandaKinematics(), margin=0.0)
    planes = workspace_planes(cc, 0.0, *link_box, box_name="the link box")
    limits = SafetyLimits.for_panda(kin, *box, table_height=0.0)
    trajs, plan_cpu = executor_trajectories(kin)
    out = {"trajectories": len(trajs), "repeats": repeats, "duration_s": [min(t.duration for t, _ in trajs),
                                                                           max(t.duration for t, _ in trajs)],
           "plan_cpu_ms_median": 1e3 * float(np.median(plan_cpu))}
    for name, sweep in (("without_sweep", None), ("with_sweep", cc.joint_reach())):
        cpu, wall, calls = [], [], []
        for tr, w in trajs:
            for _ in range(repeats):
                c, t, n, err, _ = check_once(kin, cc, planes, limits, tr, w, sweep)
                if err:
                    raise RuntimeError(f"an executor plan was refused: {err}")
                cpu.append(c), wall.append(t), calls.append(n)
        out[name] = {"cpu_ms_median": 1e3 * float(np.median(cpu)), "cpu_ms_p90": 1e3 * float(np.percentile(cpu, 90)),
                     "wall_ms_median": 1e3 * float(np.median(wall)), "clearance_calls_median": float(np.median(calls))}
    out["vel_ratio_max"], out["acc_ratio_max"] = limit_ratios(kin, cc, planes, limits, trajs)
    return out


def limit_ratios(kin, cc, planes, limits, trajs) -> tuple:
    """(largest |qd| / vmax, largest |qdd| / amax) over the trajectories as the controller
    interpolates them (the executor plans at 0.3 of both)."""
    vr, ar = [], []
    for tr, w in trajs:
        traj = check_once(kin, cc, planes, limits, tr, w)[4]
        vr.append(np.max(segment_speed_bounds(traj) / limits.vmax))
        h, C = traj.coefficients
        acc = np.abs(np.stack([2 * C[2], 2 * C[2] + 6 * C[3]])) / (h[None, :, None] ** 2)
        ar.append(np.max(acc / limits.amax))
    return float(max(vr)), float(max(ar))


def format_report(fig: dict) -> str:
    lines = [f"{fig['trajectories']} executor trajectories ({fig['duration_s'][0]:.2f}-{fig['duration_s'][1]:.2f} s) "
             f"x {fig['repeats']}; planning one grasp took {fig['plan_cpu_ms_median']:.0f} ms CPU (median)"]
    for name, label in (("without_sweep", "without"), ("with_sweep", "with")):
        r = fig[name]
        lines.append(f"{label} the whole-arm sweep: {r['cpu_ms_median']:.1f} ms CPU per goal (median; p90 "
                     f"{r['cpu_ms_p90']:.1f}), wall {r['wall_ms_median']:.1f} ms"
                     + (f"; clearance evaluations per goal {r['clearance_calls_median']:.0f} (median)"
                        if name == "with_sweep" else ""))
    lines.append(f"executor plans as interpolated: largest |qd| / vmax {fig['vel_ratio_max']:.3f}, "
                 f"|qdd| / amax {fig['acc_ratio_max']:.3f} (planned at 0.3 of both)")
    return "\n".join(lines)


def run(args) -> int:
    import json

    fig = measure(args.repeats)
    print(json.dumps(fig, indent=1) if args.json else format_report(fig))
    return 0
