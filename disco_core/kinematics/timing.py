"""Time parametrisation of joint paths within velocity and acceleration limits.

A segment is a joint path through waypoints Q (K, 7), rest to rest. The path is q(s), s in [0, 1]:
linear for K = 2, a natural cubic spline over chord-length s for K > 2 (the dense IK points of a
Cartesian line). s(t) follows a trapezoidal velocity profile whose peak speed and acceleration are
chosen so that, with the chain rule

    qd  = q'(s) sd,            qdd = q''(s) sd^2 + q'(s) sdd,

every joint stays within `vel_scale * vmax` and `acc_scale * amax`; the sampled result is checked
numerically and slowed down (time scaled by 1/0.9, velocity by 0.9, acceleration by 0.81) until it
passes, so the bound holds on the samples actually sent.

    traj = parametrize([Q_approach, Q_lift], vmax, amax, dt=0.05)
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


def parametrize_segment(Q: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float = 0.05,
                        vel_scale: float = 0.5, acc_scale: float = 0.5,
                        min_duration: float = 0.2) -> Trajectory:
    """Rest-to-rest time parametrisation of the joint path through Q (K, n), K >= 2."""
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or len(Q) < 2:
        raise ValueError("Q must be (K >= 2, n)")
    vlim = vel_scale * np.asarray(vmax, float)
    alim = acc_scale * np.asarray(amax, float)
    if np.max(np.abs(Q - Q[0])) < 1e-9:    # no motion: hold for min_duration
        t = np.array([0.0, min_duration])
        z = np.zeros((2, Q.shape[1]))
        return Trajectory(t, np.stack([Q[0], Q[0]]), z, z.copy())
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
        fd_v = np.abs(np.diff(qs, axis=0)) / np.diff(t)[:, None]
        if (np.all(np.abs(qd) <= vlim * (1 + 1e-9)) and np.all(fd_v <= vlim * (1 + 1e-9))
                and np.all(np.abs(qdd) <= alim * (1 + 1e-9))):
            qs[0], qs[-1] = Q[0], Q[-1]
            qd[0] = qd[-1] = 0.0
            return Trajectory(t, qs, qd, qdd)
        V *= 0.9
        A *= 0.81
    raise RuntimeError("time parametrisation did not converge")


def parametrize(segments: list, vmax: np.ndarray, amax: np.ndarray, dt: float = 0.05,
                vel_scale: float = 0.5, acc_scale: float = 0.5) -> Trajectory:
    """Concatenate rest-to-rest segments (each (K, n) waypoints; each starts where the last ended)."""
    out = None
    for Q in segments:
        seg = parametrize_segment(Q, vmax, amax, dt, vel_scale, acc_scale)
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
