"""Time parametrisation of joint paths within velocity and acceleration limits.

A segment is a joint path through waypoints Q (K, 7), rest to rest. The path is q(s), s in [0, 1]:
linear for K = 2, a natural cubic spline over chord-length s for K > 2 (the dense IK points of a
Cartesian line). With the chain rule

    qd  = q'(s) sd,            qdd = q''(s) sd^2 + q'(s) sdd,

every joint must stay within `vel_scale * vmax` and `acc_scale * amax`. Two ways to choose s(t):

- "trapezoid": one trapezoidal velocity profile for the whole segment, its peak speed and
  acceleration set by the worst point of the path. Time-optimal for a straight joint-space line
  (K = 2, q' constant); conservative on a curved path.
- "toppra" (default for K > 2): TOPP-RA (Pham & Pham 2018, the `toppra` library), the
  time-optimal s(t) under the same joint velocity and acceleration bounds, point by point along
  the path. K = 2 stays a trapezoid, which is already time-optimal there.

Either result is sampled every `dt` and checked numerically (velocity, finite-difference velocity,
acceleration); one that exceeds a bound is slowed down (time scaled by 1/0.9, velocity by 0.9,
acceleration by 0.81) until it passes, so the bound holds on the samples actually sent.

    traj = parametrize([Q_approach, Q_lift], vmax, amax, dt=0.05, method="toppra")
    traj.t (N,), traj.q (N, 7), traj.qd (N, 7), traj.qdd (N, 7)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline


@dataclass
class Trajectory:
    t: np.ndarray      # (N,) seconds from start, strictly increasing, t[0] = 0
    q: np.ndarray      # (N, 7)
    qd: np.ndarray     # (N, 7)
    qdd: np.ndarray    # (N, 7)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def shifted(self, dt: float) -> "Trajectory":
        return Trajectory(self.t + dt, self.q, self.qd, self.qdd)


def _path(Q: np.ndarray):
    """q(s), q'(s), q''(s) callables for waypoints Q (K, n)."""
    Q = np.asarray(Q, dtype=float)
    if len(Q) == 2:
        d = Q[1] - Q[0]
        return (lambda s: Q[0] + np.outer(s, d), lambda s: np.tile(d, (len(s), 1)),
                lambda s: np.zeros((len(s), Q.shape[1])))
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    seg = np.maximum(seg, 1e-9)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / np.sum(seg)
    cs = CubicSpline(s, Q, bc_type="natural", axis=0)
    return cs, cs.derivative(1), cs.derivative(2)


def _trapezoid(V: float, A: float, t: np.ndarray):
    """s, sd, sdd at times t for a rest-to-rest 0 -> 1 profile with peak speed V, acceleration A."""
    if V * V / A > 1.0:           # triangle: never reaches V
        V = np.sqrt(A)
    ta = V / A
    T = ta + 1.0 / V              # = 2 ta + (1 - V ta) / V
    t = np.clip(t, 0.0, T)
    s = np.where(t < ta, 0.5 * A * t**2,
                 np.where(t < T - ta, 0.5 * A * ta**2 + V * (t - ta), 1.0 - 0.5 * A * (T - t) ** 2))
    sd = np.where(t < ta, A * t, np.where(t < T - ta, V, A * (T - t)))
    sdd = np.where(t < ta, A, np.where(t < T - ta, 0.0, -A))
    return s, sd, sdd, T


METHODS = ("toppra", "trapezoid")


def _within(t, q, qd, qdd, vlim, alim) -> bool:
    """The sampled trajectory keeps every joint within vlim (also by finite differences) and alim."""
    fd_v = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    return bool(np.all(np.abs(qd) <= vlim * (1 + 1e-9)) and np.all(fd_v <= vlim * (1 + 1e-9))
                and np.all(np.abs(qdd) <= alim * (1 + 1e-9)))


def _toppra_segment(Q: np.ndarray, vlim: np.ndarray, alim: np.ndarray, dt: float,
                    min_duration: float) -> Trajectory | None:
    """TOPP-RA on the chord-length spline through Q (K > 2, n); None if it finds no profile.

    TOPP-RA meets its bounds at its grid points only: the bounds handed to it start 2 % inside the
    limits and shrink (x 0.9) until the samples sent are within the limits themselves."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    toppra.setup_logging("WARNING")
    seg = np.maximum(np.linalg.norm(np.diff(Q, axis=0), axis=1), 1e-9)
    ss = np.concatenate([[0.0], np.cumsum(seg)]) / np.sum(seg)
    ss[-1] = 1.0
    path = toppra.SplineInterpolator(ss, Q, bc_type="natural")
    grid = np.linspace(0.0, 1.0, max(21, 4 * len(Q)))   # a few points per waypoint: the samples are checked anyway
    inner = 0.98
    for _ in range(20):
        cons = [toppra.constraint.JointVelocityConstraint(np.stack([-inner * vlim, inner * vlim], axis=1)),
                toppra.constraint.JointAccelerationConstraint(np.stack([-inner * alim, inner * alim], axis=1))]
        algo = toppra.algorithm.TOPPRA(cons, path, gridpoints=grid,
                                       parametrizer="ParametrizeConstAccel")
        traj = algo.compute_trajectory(0.0, 0.0)
        if traj is None:
            return None
        T = max(float(traj.duration), min_duration)
        k = float(traj.duration) / T                  # time stretch when min_duration binds
        t = np.linspace(0.0, T, max(2, int(np.ceil(T / dt)) + 1))
        q = traj(t * k)
        qd, qdd = traj(t * k, 1) * k, traj(t * k, 2) * k * k
        q[0], q[-1] = Q[0], Q[-1]
        qd[0] = qd[-1] = 0.0
        if _within(t, q, qd, qdd, vlim, alim):
            return Trajectory(t, q, qd, qdd)
        inner *= 0.9
    return None


def parametrize_segment(Q: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float = 0.05,
                        vel_scale: float = 0.5, acc_scale: float = 0.5,
                        min_duration: float = 0.2, method: str = "toppra") -> Trajectory:
    """Rest-to-rest time parametrisation of the joint path through Q (K, n), K >= 2.

    method: "toppra" (time-optimal along the path; a K = 2 line is a trapezoid either way) or
    "trapezoid" (one trapezoidal profile in s)."""
    if method not in METHODS:
        raise ValueError(f"method {method!r} is not one of {', '.join(METHODS)}")
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or len(Q) < 2:
        raise ValueError("Q must be (K >= 2, n)")
    vlim = vel_scale * np.asarray(vmax, float)
    alim = acc_scale * np.asarray(amax, float)
    if np.max(np.abs(Q - Q[0])) < 1e-9:    # no motion: hold for min_duration
        t = np.array([0.0, min_duration])
        z = np.zeros((2, Q.shape[1]))
        return Trajectory(t, np.stack([Q[0], Q[0]]), z, z.copy())
    if method == "toppra" and len(Q) > 2:
        tr = _toppra_segment(Q, vlim, alim, dt, min_duration)
        if tr is not None:
            return tr
    q, dq, ddq = _path(Q)
    sg = np.linspace(0.0, 1.0, 401)
    d1 = np.max(np.abs(dq(sg)), axis=0) + 1e-12    # max |q'(s)| per joint
    d2 = np.max(np.abs(ddq(sg)), axis=0)           # max |q''(s)|
    # sd <= vlim / |q'|; |q'| sdd + |q''| sd^2 <= alim split half and half
    V = float(np.min(vlim / d1))
    V = min(V, float(np.min(np.sqrt(0.5 * alim / np.maximum(d2, 1e-12)))))
    A = float(np.min(0.5 * alim / d1))
    for _ in range(60):
        T_prof = _trapezoid(V, A, np.zeros(1))[3]
        T = max(T_prof, min_duration)
        k = T_prof / T                                     # time stretch when min_duration binds
        n = max(2, int(np.ceil(T / dt)) + 1)
        t = np.linspace(0.0, T, n)
        s, sd, sdd, _ = _trapezoid(V, A, t * k)
        sd, sdd = sd * k, sdd * k * k
        qs, d1s, d2s = q(s), dq(s), ddq(s)
        qd = d1s * sd[:, None]
        qdd = d2s * (sd**2)[:, None] + d1s * sdd[:, None]
        if _within(t, qs, qd, qdd, vlim, alim):
            qs[0], qs[-1] = Q[0], Q[-1]
            qd[0] = qd[-1] = 0.0
            return Trajectory(t, qs, qd, qdd)
        V *= 0.9
        A *= 0.81
    raise RuntimeError("time parametrisation did not converge")


def parametrize(segments: list, vmax: np.ndarray, amax: np.ndarray, dt: float = 0.05,
                vel_scale: float = 0.5, acc_scale: float = 0.5, method: str = "toppra") -> Trajectory:
    """Concatenate rest-to-rest segments (each (K, n) waypoints; each starts where the last ended)."""
    out = None
    for Q in segments:
        seg = parametrize_segment(Q, vmax, amax, dt, vel_scale, acc_scale, method=method)
        if out is None:
            out = seg
            continue
        if np.max(np.abs(seg.q[0] - out.q[-1])) > 1e-6:
            raise ValueError("segments are not continuous")
        s = seg.shifted(out.t[-1])
        out = Trajectory(np.concatenate([out.t, s.t[1:]]), np.concatenate([out.q, s.q[1:]]),
                         np.concatenate([out.qd, s.qd[1:]]), np.concatenate([out.qdd, s.qdd[1:]]))
    if out is None:
        raise ValueError("no segments")
    return out
