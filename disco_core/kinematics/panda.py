"""Pinocchio model of the Panda (the one URDF shared with MuJoCo), forward kinematics and
damped least-squares inverse kinematics for ``panda_hand_tcp`` with restarts and joint limits.

    kin = PandaKinematics()
    T = kin.fk(q)                                  # (4, 4) T_base_tcp for q (7,)
    sol = kin.ik(T_target, q_seed, rng=np.random.default_rng(0))
    sol.success, sol.q, sol.pos_err, sol.rot_err

The model has 9 configuration variables (7 arm joints + 2 finger joints); IK moves the arm only,
the fingers are held at the opening passed in (``finger_width``, metres between the pads).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from disco_core.robot_description import panda_description

# Franka Emika Panda datasheet ("Robot and interface specifications"): joint space limits.
# Velocity limits agree with the URDF; acceleration and jerk are not in the URDF.
PANDA_ACC_LIMITS = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])      # rad/s^2
PANDA_JERK_LIMITS = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])  # rad/s^3
# Farthest the flange (panda_link8) gets from the shoulder (joint 2's axis, on the base z axis):
# 0.858 m, the maximum over 20 000 uniform configurations inside the joint limits (the test
# test_kinematics.py::test_flange_reach_bound re-measures it). A pose beyond it has no IK solution.
PANDA_FLANGE_REACH = 0.87   # m, with 1 cm to spare
#: rad the IK keeps inside each joint limit. A plan with a joint exactly at its limit passes the
#: planner's own checks, but the controller interpolates between the knots and can then read it a
#: hair beyond (the sim bridge refused such a goal, panda_joint7 = 2.8973 of 2.8973); a real Panda
#: also stops with a joint_position_limits error at the limit itself.
IK_LIMIT_MARGIN = 0.01


@dataclass
class IKResult:
    success: bool
    q: np.ndarray          # (7,) best arm configuration found (inside joint limits)
    pos_err: float         # m
    rot_err: float         # rad
    iterations: int
    restarts: int


class PandaKinematics:
    """Kinematic + collision model of the Panda built from `panda_description()`.

    Attributes:
        model, data: pinocchio Model / Data (nq = 9).
        lower, upper, vmax: (7,) arm joint limits from the URDF (rad, rad/s).
        amax: (7,) datasheet acceleration limits (rad/s^2).
        home: (7,) ready pose.
    """

    def __init__(self, with_geometry: bool = True):
        d = panda_description()
        self.desc = d
        if with_geometry:
            self.model, self.collision_model, _ = pin.buildModelsFromUrdf(
                d.urdf, d.package_dir, geometry_types=[pin.GeometryType.COLLISION, pin.GeometryType.VISUAL]
            )
        else:
            self.model = pin.buildModelFromUrdf(d.urdf)
            self.collision_model = None
        self.data = self.model.createData()
        self.arm_idx = np.array([self.model.joints[self.model.getJointId(j)].idx_q for j in d.arm_joints])
        self.finger_idx = np.array([self.model.joints[self.model.getJointId(j)].idx_q for j in d.finger_joints])
        self.tcp_id = self.model.getFrameId(d.tcp_frame)
        self.lower = self.model.lowerPositionLimit[self.arm_idx].copy()
        self.upper = self.model.upperPositionLimit[self.arm_idx].copy()
        self.ik_lower, self.ik_upper = self.lower + IK_LIMIT_MARGIN, self.upper - IK_LIMIT_MARGIN
        self.vmax = self.model.velocityLimit[self.arm_idx].copy()
        self.amax = PANDA_ACC_LIMITS.copy()
        self.home = np.array(d.home, dtype=float)
        self.joint_names = list(d.arm_joints)
        # fixed transforms for the reach screen: the shoulder point and the TCP in the flange frame
        self.shoulder = self.fk(self.home, "panda_link2")[:3, 3].copy()
        self.T_tcp_flange = np.linalg.inv(self.fk(self.home)) @ self.fk(self.home, "panda_link8")

    # ------------------------------------------------------------------ configuration helpers
    def full_q(self, q_arm: np.ndarray, finger_width: float = 0.08) -> np.ndarray:
        """(9,) pinocchio configuration from (7,) arm joints and a finger opening (m)."""
        q = pin.neutral(self.model)
        q[self.arm_idx] = np.asarray(q_arm, dtype=float)
        q[self.finger_idx] = np.clip(finger_width / 2.0, 0.0, self.desc.max_width / 2.0)
        return q

    def within_limits(self, q_arm: np.ndarray, tol: float = 1e-9) -> bool:
        q_arm = np.asarray(q_arm, dtype=float)
        return bool(np.all(q_arm >= self.lower - tol) and np.all(q_arm <= self.upper + tol))

    def random_q(self, rng: np.random.Generator, shrink: float = 0.05) -> np.ndarray:
        """Uniform arm configuration inside the limits shrunk by `shrink` of each range on each side."""
        span = self.upper - self.lower
        return rng.uniform(self.lower + shrink * span, self.upper - shrink * span)

    # ------------------------------------------------------------------ forward kinematics
    def fk(self, q_arm: np.ndarray, frame: str | None = None) -> np.ndarray:
        """(4, 4) pose of `frame` (default the TCP) in panda_link0 for arm joints q_arm (7,)."""
        fid = self.tcp_id if frame is None else self.model.getFrameId(frame)
        pin.framesForwardKinematics(self.model, self.data, self.full_q(q_arm))
        return self.data.oMf[fid].homogeneous.copy()

    def fk_batch(self, Q: np.ndarray) -> np.ndarray:
        """(N, 4, 4) TCP poses for (N, 7) configurations."""
        return np.stack([self.fk(q) for q in np.atleast_2d(Q)])

    def may_reach(self, T_tcp: np.ndarray) -> bool:
        """False when the TCP pose (4, 4) puts the flange beyond PANDA_FLANGE_REACH from the
        shoulder: no IK solution exists (a necessary condition only; True promises nothing)."""
        flange = (np.asarray(T_tcp, float) @ self.T_tcp_flange)[:3, 3]
        return bool(np.linalg.norm(flange - self.shoulder) <= PANDA_FLANGE_REACH)

    # ------------------------------------------------------------------ inverse kinematics
    def _solve(self, oMdes: pin.SE3, q0: np.ndarray, finger_width: float, max_iter: int,
               damping: float, pos_tol: float, rot_tol: float):
        model, data = self.model, self.data
        q = self.full_q(np.clip(q0, self.ik_lower, self.ik_upper), finger_width)
        err_p = err_r = np.inf
        for it in range(max_iter):
            pin.framesForwardKinematics(model, data, q)
            iMd = data.oMf[self.tcp_id].actInv(oMdes)
            err = pin.log6(iMd).vector                     # desired relative to current, local frame
            err_p = float(np.linalg.norm(iMd.translation))
            err_r = float(np.linalg.norm(err[3:]))
            if err_p < pos_tol and err_r < rot_tol:
                return q[self.arm_idx].copy(), err_p, err_r, it, True
            J = pin.computeFrameJacobian(model, data, q, self.tcp_id, pin.LOCAL)[:, self.arm_idx]
            J = pin.Jlog6(iMd.inverse()) @ J
            # damped least squares: dq = J^T (J J^T + lambda^2 I)^-1 err, step capped for stability
            dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), err)
            n = np.linalg.norm(dq)
            if n > 0.5:
                dq *= 0.5 / n
            qa = np.clip(q[self.arm_idx] + dq, self.ik_lower, self.ik_upper)   # joint limits, minus the margin
            q[self.arm_idx] = qa
        return q[self.arm_idx].copy(), err_p, err_r, max_iter, False

    def ik(self, T_target: np.ndarray, q_seed: np.ndarray | None = None, *,
           rng: np.random.Generator | None = None, restarts: int = 12, max_iter: int = 150,
           damping: float = 1e-2, pos_tol: float = 5e-4, rot_tol: float = 5e-3,
           finger_width: float = 0.08, max_seed_distance: float | None = None,
           extra_seeds: list | None = None) -> IKResult:
        """Damped least-squares IK of panda_hand_tcp to T_target (4, 4), base frame.

        Tries the seed (default home), then `extra_seeds` (e.g. a neighbouring target's solution),
        then home, then `restarts` random configurations; returns the
        first converged solution, preferring the one closest to the seed among the first two that
        converge from random starts. With `max_seed_distance` (rad, inf-norm) only solutions that
        close to the seed count (used to follow a Cartesian line continuously).
        """
        T_target = np.asarray(T_target, dtype=float)
        if T_target.shape != (4, 4) or not np.all(np.isfinite(T_target)):
            raise ValueError("T_target must be a finite (4, 4) matrix")
        rng = rng if rng is not None else np.random.default_rng(0)
        oMdes = pin.SE3(T_target[:3, :3], T_target[:3, 3])
        if not np.allclose(oMdes.rotation.T @ oMdes.rotation, np.eye(3), atol=1e-6):
            raise ValueError("T_target rotation is not orthonormal")
        seed = self.home if q_seed is None else np.asarray(q_seed, dtype=float)
        extra = [np.asarray(q, dtype=float) for q in (extra_seeds or [])]
        starts = [seed] if max_seed_distance is not None else [seed, *extra, self.home]
        n_random = 0 if max_seed_distance is not None else restarts
        best = None
        total_it = 0
        for k in range(len(starts) + n_random):
            q0 = starts[k] if k < len(starts) else self.random_q(rng)
            q, ep, er, it, ok = self._solve(oMdes, q0, finger_width, max_iter, damping, pos_tol, rot_tol)
            total_it += it
            if ok and max_seed_distance is not None and np.max(np.abs(q - seed)) > max_seed_distance:
                ok = False
            if ok:
                return IKResult(True, q, ep, er, total_it, k)
            if best is None or ep + 0.1 * er < best[1] + 0.1 * best[2]:
                best = (q, ep, er)
        return IKResult(False, best[0], best[1], best[2], total_it, len(starts) + n_random - 1)
