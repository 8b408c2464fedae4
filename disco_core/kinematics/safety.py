"""Safety filter: the last check before a joint trajectory leaves the executor.

Every point must be finite, inside the joint limits, within the velocity limits (the commanded
velocities AND the finite-difference velocity between consecutive points, which is what an
interpolating controller actually drives), within the acceleration limits where accelerations are
given, with strictly increasing times, and with the TCP (and the midpoint of every interpolated
step) inside the workspace box.

    limits = SafetyLimits.for_panda(kin, workspace_lo=(0.1, -0.6, 0.0), workspace_hi=(0.9, 0.6, 0.8))
    violations = check_trajectory(t, q, qd, qdd, limits, fk=kin.fk)   # [] when safe
    assert_safe(...)                                                  # raises SafetyViolation
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class SafetyViolation(ValueError):
    """A trajectory that must not be sent; the message names the first offending point/joint."""


@dataclass
class SafetyLimits:
    lower: np.ndarray        # (n,) rad
    upper: np.ndarray        # (n,) rad
    vmax: np.ndarray         # (n,) rad/s
    amax: np.ndarray | None  # (n,) rad/s^2 or None (not checked)
    workspace_lo: np.ndarray  # (3,) m, TCP box in the base frame
    workspace_hi: np.ndarray  # (3,)
    tol: float = 1e-6        # relative tolerance on velocity/acceleration, absolute rad on position

    @classmethod
    def for_panda(cls, kin, workspace_lo=(0.0, -0.7, 0.0), workspace_hi=(0.9, 0.7, 0.9),
                  check_acc: bool = True) -> "SafetyLimits":
        return cls(kin.lower.copy(), kin.upper.copy(), kin.vmax.copy(),
                   kin.amax.copy() if check_acc else None,
                   np.asarray(workspace_lo, float), np.asarray(workspace_hi, float))


def check_trajectory(t, q, qd=None, qdd=None, limits: SafetyLimits = None, fk=None,
                     max_report: int = 5) -> list:
    """All violations (strings, at most `max_report` per kind); [] when the trajectory is safe.

    Args:
        t: (N,) seconds from start; q: (N, n); qd, qdd: (N, n) or None/empty.
        fk: callable q (n,) -> (4, 4) TCP pose, for the workspace check (skipped when None).
    """
    out: list = []
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float)
    n = len(limits.lower)
    if q.ndim != 2 or q.shape[1] != n or len(q) != len(t) or len(t) == 0:
        return [f"shape: positions {q.shape} and times {t.shape} must be (N, {n}) and (N,), N >= 1"]
    arrays = {"positions": q}
    for name, a in (("velocities", qd), ("accelerations", qdd)):
        if a is not None and np.size(a):
            a = np.asarray(a, dtype=float)
            if a.shape != q.shape:
                return [f"shape: {name} {a.shape} != positions {q.shape}"]
            arrays[name] = a
    for name, a in list(arrays.items()) + [("time_from_start", t[:, None])]:
        bad = np.argwhere(~np.isfinite(a))
        if len(bad):
            out.append(f"{name}[{bad[0][0]}] is not finite")
    if out:
        return out
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 1 if len(t) > 1 and np.any(np.diff(t) <= 0) else 0
        out.append(f"time_from_start must start >= 0 and strictly increase (point {i})")
        return out

    def report(mask, what, values, bound):
        idx = np.argwhere(mask)
        for i, j in idx[:max_report]:
            out.append(f"point {i} joint {j}: {what} {values[i, j]:.6g} beyond {bound[j]:.6g}")

    tol = limits.tol
    report(q < limits.lower - tol, "position", q, limits.lower)
    report(q > limits.upper + tol, "position", q, limits.upper)
    vb = limits.vmax * (1 + tol)
    if "velocities" in arrays:
        v = arrays["velocities"]
        report(np.abs(v) > vb, "|velocity|", np.abs(v), vb)
    if len(t) > 1:
        fd = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
        report(fd > vb, "|finite-difference velocity|", fd, vb)
        # Leaving from rest: the first step's finite-difference velocity implies the accelerations.
    if limits.amax is not None and "accelerations" in arrays:
        ab = limits.amax * (1 + tol)
        a = arrays["accelerations"]
        report(np.abs(a) > ab, "|acceleration|", np.abs(a), ab)
    if fk is not None:
        pts = [q[i] for i in range(len(q))] + [(q[i] + q[i + 1]) / 2 for i in range(len(q) - 1)]
        lo, hi = limits.workspace_lo, limits.workspace_hi
        n_bad = 0
        for k, qq in enumerate(pts):
            p = np.asarray(fk(qq))[:3, 3]
            if np.any(p < lo - 1e-9) or np.any(p > hi + 1e-9):
                where = f"point {k}" if k < len(q) else f"between points {k - len(q)} and {k - len(q) + 1}"
                out.append(f"{where}: TCP {np.round(p, 4).tolist()} outside workspace box "
                           f"{lo.tolist()}..{hi.tolist()}")
                n_bad += 1
                if n_bad >= max_report:
                    break
    return out


def assert_safe(t, q, qd=None, qdd=None, limits: SafetyLimits = None, fk=None) -> None:
    """Raise SafetyViolation naming the violations, else return None."""
    v = check_trajectory(t, q, qd, qdd, limits, fk)
    if v:
        raise SafetyViolation("unsafe trajectory: " + "; ".join(v[:8]))
