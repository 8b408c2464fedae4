"""Joint trajectory validation and interpolation, like ros2_control's joint_trajectory_controller.

ROS-free; the node converts FollowJointTrajectory goals into `validate_trajectory(...)` calls.
Interpolation follows JTC: positions only -> linear; positions + velocities -> cubic Hermite.
A goal is rejected (error message naming the field) when a joint is unknown or repeated, a
point has the wrong length or non-finite values, times do not increase, a position is outside
the joint limits, or a given or implied (segment) velocity exceeds the joint velocity limit.

`check_path_limits(...)` is the Cartesian half of the controller-side limits (a second check
behind the executor's, like a real robot's): the trajectory is interpolated exactly as it will be
executed, at every point and every `step` seconds between points, and each sample must keep the
joints inside their position and velocity limits and the TCP (forward kinematics of the one Panda
URDF) inside the workspace box and above the table + margin
(disco_core.kinematics.safety.check_tcp_path).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from disco_core.robot_description import panda_description

# (7,) limits of panda_joint1..7, read from the URDF MuJoCo and Pinocchio load
PANDA_LOWER, PANDA_UPPER, PANDA_VMAX, _ = panda_description().joint_limits()


@dataclass
class Trajectory:
    t: np.ndarray                 # (P,) s from start, t[0] = 0 (the current state)
    q: np.ndarray                 # (P, J) positions of all controlled joints
    qd: np.ndarray | None         # (P, J) velocities (cubic) or None (linear)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def sample(self, t: float) -> tuple:
        """(q (J,), qd (J,)) at time t; after the end: the last point at rest."""
        if t >= self.t[-1]:
            return self.q[-1].copy(), np.zeros(self.q.shape[1])
        t = float(np.clip(t, 0.0, self.t[-1]))
        i = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        t0, t1 = self.t[i], self.t[i + 1]
        h = t1 - t0
        s = (t - t0) / h
        q0, q1 = self.q[i], self.q[i + 1]
        if self.qd is None:
            return q0 + s * (q1 - q0), (q1 - q0) / h
        v0, v1 = self.qd[i] * h, self.qd[i + 1] * h
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
        q = h00 * q0 + h10 * v0 + h01 * q1 + h11 * v1
        qd = (d00 * q0 + d10 * v0 + d01 * q1 + d11 * v1) / h
        return q, qd


def validate_trajectory(joint_names, times, positions, velocities, q_now, all_joints,
                        lower=PANDA_LOWER, upper=PANDA_UPPER, vmax=PANDA_VMAX,
                        start_tol: float = 0.01):
    """Check a goal and build its Trajectory over all_joints (joints not named hold q_now).

    joint_names: list[str]; times: (P,) s; positions: list of (J,) ; velocities: list of (J,)
    or empty entries. Returns (Trajectory, "") or (None, error message naming the field).
    """
    all_joints = list(all_joints)
    names = list(joint_names)
    if not names:
        return None, "trajectory.joint_names: empty"
    for n in names:
        if n not in all_joints:
            return None, f"trajectory.joint_names: unknown joint {n!r} (this controller has {all_joints})"
    if len(set(names)) != len(names):
        return None, "trajectory.joint_names: repeated joint name"
    P = len(times)
    if P == 0:
        return None, "trajectory.points: empty"
    idx = np.array([all_joints.index(n) for n in names])
    t = np.asarray(times, float)
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        return None, "trajectory.points[].time_from_start: must be finite and >= 0"
    if np.any(np.diff(t) <= 0):
        return None, "trajectory.points[].time_from_start: must strictly increase"
    q_now = np.asarray(q_now, float)
    Q = np.tile(q_now, (P, 1))
    use_vel = all(v is not None and len(v) > 0 for v in velocities) and len(velocities) == P
    V = np.zeros((P, len(all_joints))) if use_vel else None
    for k in range(P):
        p = np.asarray(positions[k], float)
        if p.shape != (len(names),):
            return None, f"trajectory.points[{k}].positions: {p.size} values for {len(names)} joints"
        if not np.all(np.isfinite(p)):
            return None, f"trajectory.points[{k}].positions: not finite"
        Q[k, idx] = p
        if use_vel:
            v = np.asarray(velocities[k], float)
            if v.shape != (len(names),) or not np.all(np.isfinite(v)):
                return None, f"trajectory.points[{k}].velocities: need {len(names)} finite values"
            V[k, idx] = v
    lo, hi, vm = np.asarray(lower), np.asarray(upper), np.asarray(vmax)
    for k in range(P):
        bad = np.nonzero((Q[k] < lo - 1e-6) | (Q[k] > hi + 1e-6))[0]
        if bad.size:
            j = bad[0]
            return None, (f"trajectory.points[{k}].positions: {all_joints[j]} = {Q[k, j]:.4f} outside "
                          f"joint limits [{lo[j]:.4f}, {hi[j]:.4f}]")
        if use_vel:
            bad = np.nonzero(np.abs(V[k]) > vm + 1e-9)[0]
            if bad.size:
                j = bad[0]
                return None, (f"trajectory.points[{k}].velocities: {all_joints[j]} = {V[k, j]:.3f} rad/s "
                              f"exceeds the limit {vm[j]:.3f}")
    # prepend the current state at t = 0 (a first point at t = 0 must match it)
    if t[0] <= 0:
        if np.abs(Q[0] - q_now).max() > start_tol:
            return None, "trajectory.points[0]: time_from_start 0 but positions differ from the current state"
        T_all, Q_all = t, Q.copy()
        Q_all[0] = q_now
        V_all = V
    else:
        T_all = np.concatenate([[0.0], t])
        Q_all = np.vstack([q_now, Q])
        V_all = None if V is None else np.vstack([np.zeros(len(all_joints)), V])
    seg_v = np.abs(np.diff(Q_all, axis=0)) / np.diff(T_all)[:, None]
    bad = np.argwhere(seg_v > vm[None, :] * 1.0 + 1e-9)
    if bad.size:
        k, j = bad[0]
        return None, (f"trajectory.points[{max(0, k - (0 if t[0] <= 0 else 1))}].time_from_start: "
                      f"{all_joints[j]} would move at {seg_v[k, j]:.3f} rad/s, over its limit {vm[j]:.3f}")
    return Trajectory(T_all, Q_all, V_all), ""


def check_path_limits(traj: Trajectory, fk, limits, joint_names, step: float = 0.01,
                      goal_offset: int = 0) -> str:
    """"" when the interpolated trajectory keeps every limit, else the first violation.

    traj: the Trajectory validate_trajectory built (its point 0 is the current state when
    `goal_offset` is 1, i.e. the goal's first point is not at t = 0); fk: q (J,) -> (4, 4) TCP
    pose; limits: disco_core.kinematics.SafetyLimits (lower, upper, vmax (J,), workspace box,
    table_height, table_margin); step: s of trajectory time between interpolated samples. The
    current state itself (t = 0) is not checked: a goal may always start from where the arm is.
    The message names the goal point (``trajectory.points[k]``, or the two points the sample
    lies between and its time), the joint and value, or the TCP position and the bound.
    """
    from disco_core.kinematics.safety import check_tcp_path

    T = np.asarray(traj.t, float)
    samples = []      # (t, label)

    def name(i):
        return f"trajectory.points[{i - goal_offset}]" if i - goal_offset >= 0 else "the current state"

    for i in range(len(T) - 1):
        t0, t1 = T[i], T[i + 1]
        n = max(1, int(np.ceil((t1 - t0) / max(step, 1e-4))))
        for s_ in np.arange(1, n) / n:
            t = t0 + s_ * (t1 - t0)
            samples.append((t, f"t = {t:.3f} s between {name(i)} and {name(i + 1)}"))
        samples.append((t1, name(i + 1)))
    if not samples:          # a single point at t = 0: the current state
        return ""
    Q = np.empty((len(samples), traj.q.shape[1]))
    V = np.empty_like(Q)
    for k, (t, _) in enumerate(samples):
        # sample() returns the end at rest for t >= duration: take the last knot's own velocity
        Q[k], V[k] = traj.sample(min(t, T[-1] - 1e-9))
    lo, hi, vm = np.asarray(limits.lower), np.asarray(limits.upper), np.asarray(limits.vmax)
    for k, (t, label) in enumerate(samples):
        bad = np.nonzero((Q[k] < lo - 1e-6) | (Q[k] > hi + 1e-6))[0]
        if bad.size:
            j = bad[0]
            return (f"{label}: {joint_names[j]} = {Q[k, j]:.4f} outside joint limits "
                    f"[{lo[j]:.4f}, {hi[j]:.4f}] (interpolated)")
        bad = np.nonzero(np.abs(V[k]) > vm * (1 + 1e-6) + 1e-9)[0]
        if bad.size:
            j = bad[0]
            return (f"{label}: {joint_names[j]} velocity {V[k, j]:.3f} rad/s exceeds the limit "
                    f"{vm[j]:.3f} (interpolated)")
    tcp = np.array([np.asarray(fk(q))[:3, 3] for q in Q])
    v = check_tcp_path(tcp, limits, [lab for _, lab in samples], max_report=1)
    return v[0] if v else ""


class RestDetector:
    """When the simulator may stop calling mj_step: the physics inputs are unchanged and the
    state has come to rest, so further steps would only reproduce it.

    `update(inputs, qpos, dt)` is called after every loop of full-rate steps with everything the
    loop feeds the physics (actuator controls and force ranges) and the state they produced. A
    quiet period starts at that state; it ends (and a new one starts) when the inputs change or
    any qpos coordinate leaves the start value by more than `peak_tol`. After `hold` seconds of
    sim time in one quiet period, the state counts as at rest when the mean qpos of its second
    half lies within `drift_tol` of that of its first half: a body creeping at more than about
    drift_tol / (hold / 2) (8 um/s with the defaults) or swinging by more than peak_tol keeps the
    full physics. Mugs and bottles on the table rock in place by ~1e-5 (quaternion components,
    MuJoCo's soft contacts) with means steady to ~2e-6: that counts as rest, and freezing them
    at one instant of that rocking is within what they already do. `resting` is then true until
    `reset()` or an `update` with other inputs; `same_inputs(inputs)` tells a loop that skips
    the steps whether it may go on skipping.
    """

    def __init__(self, hold: float = 1.0, peak_tol: float = 5e-5, drift_tol: float = 4e-6):
        self.hold, self.peak_tol, self.drift_tol = float(hold), float(peak_tol), float(drift_tol)
        self.reset()

    def reset(self) -> None:
        self.resting = False
        self._inputs = None

    def same_inputs(self, inputs: np.ndarray) -> bool:
        return self._inputs is not None and np.array_equal(inputs, self._inputs)

    def _start(self, inputs, qpos) -> None:
        self.resting = False
        self._inputs, self._ref = np.array(inputs, float), np.array(qpos, float)
        self._t = 0.0
        self._sums = [np.zeros_like(self._ref), np.zeros_like(self._ref)]
        self._n = [0, 0]

    def advance(self, model, data, inputs: np.ndarray, substeps: int, allow_rest: bool = True) -> bool:
        """`substeps` mj_steps of (model, data) under `inputs` (already written into data.ctrl /
        model), then `update`; or, at rest under the same inputs and with allow_rest, only the
        time those steps would reach (data.time advanced as mj_step advances it), the state left
        as it is. Returns whether mj_step ran."""
        import mujoco  # noqa: PLC0415

        if allow_rest and self.resting and self.same_inputs(inputs):
            for _ in range(substeps):
                data.time += model.opt.timestep
            return False
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        self.update(inputs, data.qpos, substeps * model.opt.timestep)
        return True

    def update(self, inputs: np.ndarray, qpos: np.ndarray, dt: float) -> bool:
        if (not self.same_inputs(inputs) or self._ref.shape != np.shape(qpos)
                or np.max(np.abs(qpos - self._ref)) > self.peak_tol):
            self._start(inputs, qpos)
            return False
        if self.resting:
            return True
        half = 0 if self._t < self.hold / 2 else 1
        self._sums[half] += qpos
        self._n[half] += 1
        self._t += dt
        if self._t >= self.hold - 1e-9:
            drift = np.max(np.abs(self._sums[1] / max(self._n[1], 1) - self._sums[0] / max(self._n[0], 1)))
            if self._n[0] and self._n[1] and drift <= self.drift_tol:
                self.resting = True
            else:
                self._start(inputs, qpos)
        return self.resting
