"""Joint trajectory validation and interpolation, like ros2_control's joint_trajectory_controller.

ROS-free; the node converts FollowJointTrajectory goals into `validate_trajectory(...)` calls.
Interpolation follows JTC: positions only -> linear; positions + velocities -> cubic Hermite.
A goal is rejected (error message naming the field) when a joint is unknown or repeated, a
point has the wrong length or non-finite values, times do not increase, a position is outside
the joint limits, or a given or implied (segment) velocity exceeds the joint velocity limit.

`check_path_limits(...)` is the controller-side check of every accepted goal (a second check
behind the executor's, like a real robot's), on the trajectory exactly as it will be executed,
before the arm moves; the earliest violation refuses it:
- joint positions, velocities and accelerations, exactly: each segment is a cubic (or a line),
  whose extremes are found in closed form (check_joint_limits);
- the TCP every `step` s inside the workspace box and above the table + margin
  (disco_core.kinematics.safety.check_tcp_path);
- every link and the hand against the table and the box (check_arm_clearance): the executor's
  coal geometry swept by conservative advancement, so that no geometry can pass through either
  between two checked instants.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from disco_core.kinematics.collision import link_name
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

    @cached_property
    def coefficients(self) -> tuple:
        """(h (S,), C (4, S, J)): each segment as a cubic in s (_coefficients)."""
        return _coefficients(self)

    def positions(self, ts) -> np.ndarray:
        """(N, J) positions at the times ts (N,) inside [0, duration], vectorised (the same
        interpolation as sample)."""
        ts = np.clip(np.asarray(ts, float), 0.0, self.t[-1])
        i = np.clip(np.searchsorted(self.t, ts, side="right") - 1, 0, len(self.t) - 2)
        h, C = self.coefficients
        s = ((ts - self.t[i]) / h[i])[:, None]
        return C[0][i] + s * (C[1][i] + s * (C[2][i] + s * C[3][i]))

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


def _coefficients(traj: Trajectory) -> tuple:
    """Each segment as a cubic in s = (t - t_i) / h_i: q(s) = c0 + c1 s + c2 s^2 + c3 s^3.

    Returns (h (S,), C (4, S, J)); linear segments (no velocities) have c2 = c3 = 0."""
    T, Q = np.asarray(traj.t, float), np.asarray(traj.q, float)
    h = np.diff(T)
    q0, q1 = Q[:-1], Q[1:]
    if traj.qd is None:
        z = np.zeros_like(q0)
        return h, np.stack([q0, q1 - q0, z, z])
    v0, v1 = traj.qd[:-1] * h[:, None], traj.qd[1:] * h[:, None]
    return h, np.stack([q0, v0, -3 * q0 - 2 * v0 + 3 * q1 - v1, 2 * q0 + v0 - 2 * q1 + v1])


def _in_open_unit(s: np.ndarray) -> np.ndarray:
    """s where it lies strictly inside (0, 1), else NaN (not a candidate)."""
    s = np.where(np.isfinite(s), s, np.nan)
    return np.where((s > 1e-12) & (s < 1 - 1e-12), s, np.nan)


def _extreme_candidates(C: np.ndarray) -> tuple:
    """Where each segment's position, velocity and acceleration can be extreme, per joint.

    C: (4, S, J) from _coefficients. Returns (s_pos (K, S, J), s_vel (K, S, J)): candidate s
    values, NaN where none. Position extremes: s = 1 and the roots of q'(s) (the knot at s = 0 is
    the previous segment's end, or the current state); velocity: both ends and the root of
    q''(s). Acceleration, linear in s on a cubic, is extreme at the ends."""
    _, c1, c2, c3 = C
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.maximum(4 * c2**2 - 12 * c3 * c1, 0.0))
        r1, r2 = (-2 * c2 + disc) / (6 * c3), (-2 * c2 - disc) / (6 * c3)
        r_lin = np.where(np.abs(c3) < 1e-15, -c1 / (2 * c2), np.nan)    # a quadratic: one root
        s_v = -c2 / (3 * c3)
    ones, zeros = np.ones_like(c1), np.zeros_like(c1)
    s_pos = np.stack([ones, _in_open_unit(np.where(np.abs(c3) < 1e-15, r_lin, r1)), _in_open_unit(r2)])
    s_vel = np.stack([zeros, ones, _in_open_unit(s_v)])
    return s_pos, s_vel


def _eval(C, h, s, order: int) -> np.ndarray:
    """d^order q / dt^order at s (K, S, J) (NaN stays NaN)."""
    c0, c1, c2, c3 = C
    hh = h[None, :, None]
    if order == 0:
        return c0 + s * (c1 + s * (c2 + s * c3))
    if order == 1:
        return (c1 + s * (2 * c2 + 3 * s * c3)) / hh
    return (2 * c2 + 6 * s * c3) / hh**2


def _knot_accelerations(traj: Trajectory, h: np.ndarray, C: np.ndarray) -> np.ndarray:
    """(S + 1, J) rad/s^2 at the knots of a linear (positions-only) trajectory: the velocity step
    at knot k spread over the half segments beside it, (v_k - v_{k-1}) / ((h_{k-1} + h_k) / 2),
    from rest before the first point and to rest after the last. (The velocity really jumps
    there; this is the least acceleration any smooth motion through the same points needs.)"""
    v = C[1] / h[:, None]
    zero = np.zeros((1, v.shape[1]))
    dv = np.diff(np.vstack([zero, v, zero]), axis=0)
    span = (np.concatenate([[0.0], h]) + np.concatenate([h, [0.0]])) / 2
    return dv / span[:, None]


def _first_beyond(t, x, lo, hi) -> tuple | None:
    """(index tuple, value) of the earliest x (K, S, J) outside [lo, hi] (J,) by time t (K, S, 1 or J)."""
    bad = (x < lo) | (x > hi)
    if not bad.any():
        return None
    tt = np.where(bad, np.broadcast_to(t, x.shape), np.inf)
    idx = np.unravel_index(int(np.argmin(tt)), x.shape)
    return idx, float(x[idx])


def check_joint_limits(traj: Trajectory, limits, joint_names, label) -> tuple:
    """(t, message) of the earliest joint position, velocity or acceleration violation of the
    trajectory as interpolated, or None. Exact, not sampled: on each (cubic or linear) segment
    the extremes lie at the roots found by _extreme_candidates.

    limits: SafetyLimits (lower, upper, vmax, amax (J,) or None); label(t, i, s) names the place."""
    h, C = traj.coefficients
    T = np.asarray(traj.t, float)
    s_pos, s_vel = _extreme_candidates(C)
    lo, hi, vm = np.asarray(limits.lower), np.asarray(limits.upper), np.asarray(limits.vmax)
    t_of = lambda s: T[:-1][None, :, None] + s * h[None, :, None]   # noqa: E731
    found = []
    hit = _first_beyond(t_of(s_pos), _eval(C, h, s_pos, 0), lo - 1e-6, hi + 1e-6)
    if hit:
        (k, i, j), x = hit
        found.append((float(t_of(s_pos)[k, i, j]), i, float(s_pos[k, i, j]),
                      f"{joint_names[j]} = {x:.4f} outside joint limits [{lo[j]:.4f}, {hi[j]:.4f}] (interpolated)"))
    vb = vm * (1 + 1e-6) + 1e-9
    hit = _first_beyond(t_of(s_vel), _eval(C, h, s_vel, 1), -vb, vb)
    if hit:
        (k, i, j), x = hit
        found.append((float(t_of(s_vel)[k, i, j]), i, float(s_vel[k, i, j]),
                      f"{joint_names[j]} velocity {x:.3f} rad/s exceeds the limit {vm[j]:.3f} (interpolated)"))
    if limits.amax is not None:
        hit = _first_acceleration(traj, h, C, np.asarray(limits.amax))
        if hit:
            t, i, s, j, x, how = hit
            am = float(limits.amax[j])
            found.append((t, i, s, f"{joint_names[j]} acceleration {x:.2f} rad/s^2 exceeds the limit {am:.2f} ({how})"))
    if not found:
        return None
    t, i, s, msg = min(found, key=lambda f: f[0])
    return t, f"{label(t, i, s)}: {msg}"


def _first_acceleration(traj: Trajectory, h, C, amax: np.ndarray) -> tuple | None:
    """(t, segment, s, joint, value, how) of the earliest acceleration beyond amax (J,), or None.
    Cubic segments: q'' is linear in s, extreme at the ends; positions-only: at the knots."""
    T = np.asarray(traj.t, float)
    ab = amax * (1 + 1e-6) + 1e-9
    if traj.qd is None:
        hit = _first_beyond(T[None, :, None], _knot_accelerations(traj, h, C)[None], -ab, ab)
        if hit is None:
            return None
        (_, k, j), x = hit                      # knot k: the start of segment k, or the end of the last
        i, s = (k, 0.0) if k < len(h) else (len(h) - 1, 1.0)
        return float(T[k]), i, s, j, x, "at a positions-only knot, its velocity step over the half segments beside it"
    s_acc = np.stack([np.zeros_like(C[0]), np.ones_like(C[0])])
    t_acc = T[:-1][None, :, None] + s_acc * h[None, :, None]
    hit = _first_beyond(t_acc, _eval(C, h, s_acc, 2), -ab, ab)
    if hit is None:
        return None
    (k, i, j), x = hit
    return float(t_acc[k, i, j]), i, float(s_acc[k, i, j]), j, x, "interpolated"


def segment_speed_bounds(traj: Trajectory) -> np.ndarray:
    """(S, J) rad/s: the largest |qd| of each joint on each segment (exact, as in check_joint_limits)."""
    h, C = traj.coefficients
    _, s_vel = _extreme_candidates(C)
    return np.nanmax(np.abs(_eval(C, h, s_vel, 1)), axis=0)


@dataclass
class ArmClearance:
    """What the whole-arm sweep needs: clearance(q (J,)) -> (d m, geometry, obstacle), the signed
    distance of the nearest robot geometry to the table or the workspace box
    (CollisionChecker.plane_clearance); reach (J,) m, CollisionChecker.joint_reach(); the least
    clearance allowed (m); tol (m) how much closer than that a link may come between two samples;
    extra_speed (m/s) of anything else that moves the geometry (the fingers)."""
    clearance: object
    reach: np.ndarray
    min_clearance: float = 0.0
    tol: float = 0.0005
    extra_speed: float = 0.0


def check_arm_clearance(traj: Trajectory, arm: ArmClearance, label, t_stop: float = np.inf) -> tuple:
    """(t, message) of the first time any robot geometry comes closer than arm.min_clearance to
    the table or the workspace box along the interpolated trajectory (up to t_stop), or None.

    Conservative advancement: on segment i every point of the robot moves at most
    L_i = sum_j max|qd_j| R_j + extra_speed (m/s; R = arm.reach), so a clearance d measured at t
    cannot fall below the limit before t + (d - limit) / L_i. The next sample is taken there (at
    the latest at the segment's end, at the earliest tol / L_i later): between samples no geometry
    gets more than tol closer than the limit. A goal may start from where the arm is: when the
    current state is already closer, the limit is what it has now (minus 1 mm) for this goal."""
    T = np.asarray(traj.t, float)
    L = segment_speed_bounds(traj) @ np.asarray(arm.reach) + arm.extra_speed     # (S,) m/s
    d0 = arm.clearance(traj.q[0])[0]
    limit = min(arm.min_clearance, d0 - 0.001)
    t, i = 0.0, 0
    end = min(T[-1], t_stop)
    while True:
        d, geom, where = arm.clearance(traj.positions([t])[0])
        if d < limit:
            deepest = _deepest(traj, arm, t)
            return t, (f"{label(t, i, (t - T[i]) / (T[i + 1] - T[i]))}: {link_name(geom)} reaches {where} "
                       f"(clearance {d:.4f} m, the least allowed {limit:.4f} m; whole-arm check){deepest}")
        if t >= end:
            return None
        step = max(d - limit, arm.tol) / L[i] if L[i] > 0 else np.inf
        t = min(t + step, T[i + 1], end)
        if t >= T[i + 1] and i < len(T) - 2:
            i += 1


def _deepest(traj: Trajectory, arm: ArmClearance, t0: float, step: float = 0.02) -> str:
    """'; deepest: <link> d m into <obstacle> at t = ... s' over the rest of a refused trajectory
    from t0 (sampled every step s, at most 2000 samples), to tell a touch from a collision."""
    ts = np.append(np.arange(t0, traj.duration, step), traj.duration)[:2000]
    worst = min(((arm.clearance(q), t) for q, t in zip(traj.positions(ts), ts)), key=lambda x: x[0][0])
    (d, g, where), t = worst
    return f"; deepest: {link_name(g)} {-d:.4f} m into {where} at t = {t:.3f} s"


def check_path_limits(traj: Trajectory, fk, limits, joint_names, step: float = 0.01,
                      goal_offset: int = 0, arm: ArmClearance | None = None) -> str:
    """"" when the interpolated trajectory keeps every limit, else the earliest violation.

    traj: the Trajectory validate_trajectory built (its point 0 is the current state when
    `goal_offset` is 1, i.e. the goal's first point is not at t = 0); fk: q (J,) -> (4, 4) TCP
    pose; limits: disco_core.kinematics.SafetyLimits (lower, upper, vmax, amax (J,), workspace box,
    table_height, table_margin); step: s of trajectory time between the TCP samples; arm: the
    whole-arm sweep against the table and the box (check_arm_clearance), None to skip it.
    Joint positions, velocities and (when limits.amax is set) accelerations are checked exactly
    (check_joint_limits). The current state itself (t = 0) is not checked: a goal may always
    start from where the arm is. The message names the goal point (``trajectory.points[k]``, or
    the two points the place lies between and its time), the joint or link, the value and bound.
    """
    T = np.asarray(traj.t, float)
    if len(T) < 2:           # a single point at t = 0: the current state
        return ""

    def name(i):
        return f"trajectory.points[{i - goal_offset}]" if i - goal_offset >= 0 else "the current state"

    def label(t, i, s):
        if s >= 1 - 1e-9:
            return name(i + 1)
        if s <= 1e-9:
            return name(i)
        return f"t = {t:.3f} s between {name(i)} and {name(i + 1)}"

    found = [f for f in (check_joint_limits(traj, limits, joint_names, label), _check_tcp(traj, fk, limits, step, label))
             if f is not None]
    t_stop = min((f[0] for f in found), default=np.inf)
    if arm is not None:
        hit = check_arm_clearance(traj, arm, label, t_stop)
        if hit is not None:
            found.append(hit)
    return min(found, key=lambda f: f[0])[1] if found else ""


def _check_tcp(traj: Trajectory, fk, limits, step: float, label) -> tuple | None:
    """(t, message) of the first TCP sample (every `step` s and every point) outside the box or
    below the table + margin (disco_core.kinematics.safety.check_tcp_path), or None."""
    from disco_core.kinematics.safety import check_tcp_path

    T = np.asarray(traj.t, float)
    samples = []      # (t, segment, s)
    for i in range(len(T) - 1):
        n = max(1, int(np.ceil((T[i + 1] - T[i]) / max(step, 1e-4))))
        samples += [(T[i] + f * (T[i + 1] - T[i]), i, f) for f in np.arange(1, n + 1) / n]
    tcp = np.array([np.asarray(fk(q))[:3, 3] for q in traj.positions([t for t, _, _ in samples])])
    labels = [label(t, i, f) for t, i, f in samples]
    v = check_tcp_path(tcp, limits, labels, max_report=1)
    if not v:
        return None
    return samples[labels.index(v[0].split(": TCP")[0])][0], v[0]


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
