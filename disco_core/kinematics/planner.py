"""Grasp motion planning: candidate grasp -> checked, time-parametrised joint trajectories.

For one grasp T_base_tcp (4, 4) and opening width:
1. pre-grasp = grasp backed off `pregrasp_distance` along the approach axis (TCP -z):
   T_pre = T_grasp @ Trans(0, 0, -d). The Franka hand is symmetric under a 180-degree turn about
   the approach axis, so the turned grasp is tried too.
2. screening before any IK, cheapest first (most rejected candidates end here, in about a
   millisecond instead of the ~0.1 s of IK + collision checks): the TCP path inside the workspace,
   the flange within the arm's reach from the shoulder, and the hand alone (no arm needed: its
   placement follows from the TCP pose) free of the table and of the cloud at the grasp and along
   the approach line.
3. IK (damped least squares, restarts, joint limits) for the pre-grasp from the current state,
   seeded also by the last pre-grasp solution (neighbouring candidates have neighbouring
   solutions), then along the straight approach line to the grasp and up the lift line (base
   +z), each point seeded by the previous one and kept close to it (no flips).
4. collisions (coal): the whole motion against the table; the transfer and approach against the
   scene cloud, minus the points inside the finger closing region of this grasp; the lift checks
   the arm (not the hand carrying the object) against the cloud.
5. time parametrisation within vel_scale * vmax and acc_scale * amax (TOPP-RA by default, see
   timing.py), and the safety filter on every point.

    planner = GraspPlanner(kin, CollisionChecker(kin), config)
    plan = planner.plan(T_grasp, width, q_start, cloud, table_height)   # GraspPlan
    plan.ok, plan.error ("unreachable" | "collision" | "rejected"), plan.message,
    plan.approach (Trajectory: start -> pre-grasp -> grasp), plan.lift (grasp -> lift)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from disco_core.kinematics.collision import CollisionChecker, grasp_region_mask
from disco_core.kinematics.panda import PandaKinematics
from disco_core.kinematics.safety import SafetyLimits, check_tcp_path, check_trajectory
from disco_core.kinematics.timing import Trajectory, parametrize

ROT_Z_PI = np.diag([-1.0, -1.0, 1.0, 1.0])


@dataclass
class PlannerConfig:
    pregrasp_distance: float = 0.10     # m along -approach
    lift_height: float = 0.10           # m along base +z
    line_step: float = 0.01             # m between IK points on the approach and lift lines
    max_joint_step: float = 0.25        # rad, inf-norm between consecutive line points
    vel_scale: float = 0.3
    acc_scale: float = 0.3
    dt: float = 0.05
    open_margin: float = 0.02           # m added to the grasp width when opening
    ik_restarts: int = 12
    collision_margin: float = 0.005
    workspace_lo: tuple = (0.0, -0.7, 0.0)
    workspace_hi: tuple = (0.9, 0.7, 0.9)
    try_flipped: bool = True
    timing: str = "toppra"              # "toppra" | "trapezoid" (timing.py)
    hand_screen_step: float = 0.02      # m between hand poses screened on the approach line
    screen: bool = True                 # the no-IK screening of step 2 (off: every candidate gets IK)


@dataclass
class GraspPlan:
    ok: bool
    error: str = ""                     # "" | "unreachable" | "collision" | "rejected" | "invalid"
    message: str = ""
    T_grasp: np.ndarray | None = None
    width: float = 0.0
    open_width: float = 0.08
    q_pre: np.ndarray | None = None
    q_grasp: np.ndarray | None = None
    q_lift: np.ndarray | None = None
    approach: Trajectory | None = None
    lift: Trajectory | None = None
    flipped: bool = False
    details: dict = field(default_factory=dict)

    def full(self) -> Trajectory:
        """approach followed by lift on one time axis (the gripper closes between them)."""
        a, b = self.approach, self.lift.shifted(self.approach.t[-1])
        return Trajectory(np.concatenate([a.t, b.t[1:]]), np.concatenate([a.q, b.q[1:]]),
                          np.concatenate([a.qd, b.qd[1:]]), np.concatenate([a.qdd, b.qdd[1:]]))


def translate(T: np.ndarray, d: np.ndarray, local: bool) -> np.ndarray:
    out = T.copy()
    out[:3, 3] = T[:3, 3] + (T[:3, :3] @ d if local else d)
    return out


class GraspPlanner:
    def __init__(self, kin: PandaKinematics, checker: CollisionChecker | None = None,
                 config: PlannerConfig | None = None):
        self.kin = kin
        self.cfg = config or PlannerConfig()
        self.cc = checker or CollisionChecker(kin, margin=self.cfg.collision_margin)
        self.limits = SafetyLimits.for_panda(kin, self.cfg.workspace_lo, self.cfg.workspace_hi)
        self.warm_q: np.ndarray | None = None   # last pre-grasp IK solution: a seed for the next candidate
        self._scene = None                      # (cloud, table height, octree) the checker holds

    # the hand and fingers lie within this distance (m) of the TCP on each axis (hand ~21 x 6 cm,
    # 6.5 cm from the TCP to the palm's back): the cloud beyond cannot touch them
    HAND_REACH = 0.15

    # -------------------------------------------------------------------------------- helpers
    def _set_scene(self, cloud, table_height: float) -> None:
        """Table + the scene cloud's octree, rebuilt only when the cloud or the table changed."""
        cached = self._scene
        if (cached is None or cached[0] is not cloud or cached[1] != float(table_height)
                or cached[2] is not self.cc.octree):          # (someone else may have set the checker's scene)
            self.cc.set_scene(cloud, table_height)
            self._scene = (cloud, float(table_height), self.cc.octree)

    def _line(self, q0: np.ndarray, T0: np.ndarray, T1: np.ndarray, width: float):
        """IK along the straight line T0 -> T1 (same rotation), seeded point to point."""
        dist = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
        n = max(2, int(np.ceil(dist / self.cfg.line_step)) + 1)
        qs = [q0]
        for a in np.linspace(0.0, 1.0, n)[1:]:
            T = T0.copy()
            T[:3, 3] = (1 - a) * T0[:3, 3] + a * T1[:3, 3]
            r = self.kin.ik(T, qs[-1], max_seed_distance=self.cfg.max_joint_step, finger_width=width)
            if not r.success:
                return None
            qs.append(r.q)
        return np.stack(qs)

    def _collides(self, Q: np.ndarray, width: float, **kw) -> list:
        for q in Q:
            hits = self.cc.check(q, width, first_hit=True, **kw)
            if hits:
                return hits
        return []

    def _screen(self, T_pre: np.ndarray, T_grasp: np.ndarray, open_w: float) -> str:
        """Checks that need no IK ("" when passed): reach, then the hand along the approach line
        (pre-grasp -> grasp) against table and cloud (the cloud already set for this grasp)."""
        if not self.kin.may_reach(T_pre) or not self.kin.may_reach(T_grasp):
            return "unreachable: the flange is beyond the arm's reach from the shoulder"
        n = max(2, int(np.ceil(self.cfg.pregrasp_distance / self.cfg.hand_screen_step)) + 1)
        for a in np.linspace(1.0, 0.0, n):          # the grasp first: where collisions are likeliest
            T = T_grasp.copy()
            T[:3, 3] = a * T_grasp[:3, 3] + (1 - a) * T_pre[:3, 3]
            hits = self.cc.check_hand(T, open_w)
            if hits:
                return "in collision: " + ", ".join(hits) + (" at the grasp" if a == 1.0 else " on the approach")
        return ""

    # -------------------------------------------------------------------------------- main
    def plan(self, T_grasp: np.ndarray, width: float, q_start: np.ndarray,
             cloud: np.ndarray | None = None, table_height: float = 0.0,
             rng: np.random.Generator | None = None, lift_height: float | None = None,
             limits: SafetyLimits | None = None) -> GraspPlan:
        """limits: the safety limits for this plan (default self.limits); the executor passes its
        own limits tightened by the request (safety.tighten_limits), table included."""
        limits = self.limits if limits is None else limits
        T_grasp = np.asarray(T_grasp, dtype=float)
        q_start = np.asarray(q_start, dtype=float)
        if T_grasp.shape != (4, 4) or not np.all(np.isfinite(T_grasp)):
            return GraspPlan(False, "invalid", "grasp pose is not a finite 4x4 transform")
        if not np.isfinite(width) or width < 0:
            return GraspPlan(False, "invalid", f"grasp width {width} must be finite and >= 0")
        if q_start.shape != (7,) or not self.kin.within_limits(q_start, 1e-3):
            return GraspPlan(False, "invalid", f"start state {np.round(q_start, 4).tolist()} outside joint limits")
        q_start = np.clip(q_start, self.kin.lower, self.kin.upper)
        rng = rng if rng is not None else np.random.default_rng(0)
        first = None
        variants = [(T_grasp, False)] + ([(T_grasp @ ROT_Z_PI, True)] if self.cfg.try_flipped else [])
        # prefer the variant whose wrist (joint 7) needs less turning from the start
        for T, flipped in variants:
            p = self._plan_one(T, width, q_start, cloud, table_height, rng, lift_height, limits)
            p.flipped = flipped
            if p.ok:
                return p
            first = first or p
        return first

    def _plan_one(self, T_grasp, width, q_start, cloud, table_height, rng, lift_height, limits) -> GraspPlan:
        cfg = self.cfg
        lift_h = cfg.lift_height if lift_height is None or lift_height <= 0 else lift_height
        open_w = float(min(self.kin.desc.max_width, width + cfg.open_margin))
        T_pre = translate(T_grasp, np.array([0.0, 0.0, -cfg.pregrasp_distance]), local=True)
        T_lift = translate(T_grasp, np.array([0.0, 0.0, lift_h]), local=False)
        plan = GraspPlan(False, T_grasp=T_grasp, width=width, open_width=open_w)
        v = check_tcp_path(np.stack([T_pre[:3, 3], T_grasp[:3, 3], T_lift[:3, 3]]), limits,
                           ["pre-grasp", "grasp", "lift"])
        if v:
            plan.error, plan.message = "unreachable", v[0]
            return plan
        # the collision scene of this grasp: the table and the whole cloud for the arm (one octree
        # per scene), and for the hand the cloud near its path minus what the fingers close on
        self._set_scene(cloud, table_height)
        pts = self.cc.cloud
        near = np.all((pts >= np.minimum(T_pre[:3, 3], T_grasp[:3, 3]) - self.HAND_REACH) &
                      (pts <= np.maximum(T_pre[:3, 3], T_grasp[:3, 3]) + self.HAND_REACH), axis=1)
        local = pts[near]
        self.cc.set_hand_cloud(local[~grasp_region_mask(local, T_grasp, open_w)])
        why = self._screen(T_pre, T_grasp, open_w) if cfg.screen else ""
        if why:
            plan.error, plan.message = ("unreachable" if why.startswith("unreachable") else "collision"), why
            return plan
        seeds = [] if self.warm_q is None else [self.warm_q]
        r = self.kin.ik(T_pre, q_start, rng=rng, restarts=cfg.ik_restarts, finger_width=open_w, extra_seeds=seeds)
        if r.success:
            self.warm_q = r.q
        if not r.success:
            plan.error = "unreachable"
            plan.message = f"no IK solution for the pre-grasp (best error {r.pos_err * 1000:.1f} mm, {r.rot_err:.3f} rad)"
            return plan
        approach = self._line(r.q, T_pre, T_grasp, open_w)
        if approach is None:
            plan.error, plan.message = "unreachable", "approach line from pre-grasp to grasp has no continuous IK"
            return plan
        lift = self._line(approach[-1], T_grasp, T_lift, width)
        if lift is None:
            plan.error, plan.message = "unreachable", "lift line has no continuous IK"
            return plan
        plan.q_pre, plan.q_grasp, plan.q_lift = approach[0], approach[-1], lift[-1]
        plan.details["waypoints"] = {"approach": approach, "lift": lift}     # IK points, before timing

        # collisions: transfer (joint-space interpolation start -> pre-grasp, densely) + approach
        n_tr = max(2, int(np.ceil(np.max(np.abs(plan.q_pre - q_start)) / 0.05)) + 1)
        transfer = np.linspace(q_start, plan.q_pre, n_tr)
        hits = self._collides(transfer[1:], open_w) or self._collides(approach, open_w)
        if not hits:
            hits = self._collides(lift[1:], width, hand_cloud=False)
        if hits:
            plan.error, plan.message = "collision", "in collision: " + ", ".join(sorted(set(hits))[:4])
            return plan

        try:
            plan.approach = parametrize([np.stack([q_start, plan.q_pre]), approach], self.kin.vmax,
                                        self.kin.amax, cfg.dt, cfg.vel_scale, cfg.acc_scale, cfg.timing)
            plan.lift = parametrize([lift], self.kin.vmax, self.kin.amax, cfg.dt, cfg.vel_scale, cfg.acc_scale,
                                    cfg.timing)
        except (RuntimeError, ValueError) as e:
            plan.error, plan.message = "rejected", f"time parametrisation failed: {e}"
            return plan
        for name, tr in (("approach", plan.approach), ("lift", plan.lift)):
            v = check_trajectory(tr.t, tr.q, tr.qd, tr.qdd, limits, self.kin.fk)
            if v:
                plan.error, plan.message = "rejected", f"{name} fails the safety filter: " + "; ".join(v[:3])
                return plan
        plan.ok = True
        plan.message = (f"approach {plan.approach.duration:.2f} s, lift {plan.lift.duration:.2f} s")
        return plan
