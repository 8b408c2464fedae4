"""Safety filter: the last check before a joint trajectory leaves the executor.

Every point must be finite, inside the joint limits, within the velocity limits (the commanded
velocities AND the finite-difference velocity between consecutive points, which is what an
interpolating controller actually drives), within the acceleration limits where accelerations are
given, with strictly increasing times, and with the TCP (and the midpoint of every interpolated
step) inside the workspace box and, when a table is given, at least `table_margin` above it.

Two layers use these checks (docs/cell.md, "Stop and safety limits"): the executor on every goal
it sends, with limits from its own parameters that a request may only tighten
(`tighten_limits`), and the controller (sim_bridge) on every goal it receives, on the densely
interpolated path (`check_tcp_path`).

    limits = SafetyLimits.for_panda(kin, workspace_lo=(0.1, -0.6, 0.0), workspace_hi=(0.9, 0.6, 0.8),
                                    table_height=0.0, table_margin=0.0)
    violations = check_trajectory(t, q, qd, qdd, limits, fk=kin.fk)   # [] when safe
    assert_safe(...)                                                  # raises SafetyViolation
    eff, notes = tighten_limits(limits, table_height=req_table)       # a request only tightens
"""
from __future__ import annotations

from dataclasses import dataclass, replace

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
    table_height: float | None = None  # m, z of the table top in the base frame (None: not checked)
    table_margin: float = 0.0          # m, the TCP must stay >= table_height + table_margin

    @classmethod
    def for_panda(cls, kin, workspace_lo=(0.0, -0.7, 0.0), workspace_hi=(0.9, 0.7, 0.9),
                  check_acc: bool = True, table_height: float | None = None,
                  table_margin: float = 0.0, vel_scale: float = 1.0, acc_scale: float = 1.0) -> "SafetyLimits":
        """The Panda's limits: URDF positions, URDF (= datasheet) velocities x vel_scale and
        datasheet accelerations (panda.PANDA_ACC_LIMITS) x acc_scale; the one source both the
        executor and the controller (sim_bridge) take them from."""
        for name, k in (("vel_scale", vel_scale), ("acc_scale", acc_scale)):
            if not (np.isfinite(k) and 0.0 < k <= 1.0):
                raise ValueError(f"{name} must be in (0, 1], got {k}")
        return cls(kin.lower.copy(), kin.upper.copy(), kin.vmax * float(vel_scale),
                   kin.amax * float(acc_scale) if check_acc else None,
                   np.asarray(workspace_lo, float), np.asarray(workspace_hi, float),
                   table_height=None if table_height is None else float(table_height),
                   table_margin=float(table_margin))

    @property
    def tcp_floor(self) -> float:
        """Lowest allowed TCP z (m): the box floor, raised to table + margin when a table is set."""
        z = float(self.workspace_lo[2])
        if self.table_height is not None:
            z = max(z, float(self.table_height) + float(self.table_margin))
        return z


def tighten_limits(base: SafetyLimits, table_height: float | None = None, workspace_lo=None,
                   workspace_hi=None, vmax=None, amax=None) -> tuple:
    """The limits a request may ask for, combined with the node's own so that they only tighten.

    base: the node's limits (its parameters). Each optional argument is the request's value:
    table_height (m) -> max(base, request) (a higher table is tighter); workspace_lo/hi (3,) ->
    the intersection of the boxes (an empty intersection is an error); vmax/amax (n,) -> the
    element-wise minimum. Returns (SafetyLimits, notes): notes (list[str]) names every requested
    value that would have loosened a limit and was clamped to the node's, e.g.
    "table_height -0.2 is below the executor's 0 m: using 0 m". Raises ValueError for a
    non-finite value or an empty box (the field named).
    """
    notes: list = []
    eff = replace(base)

    def finite(name, v):
        a = np.asarray(v, float)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} is not finite")
        return a

    if table_height is not None:
        th = float(finite("table_height", table_height))
        if base.table_height is None:
            eff.table_height = th
        elif th < base.table_height:
            notes.append(f"table_height {th:g} m is below the limit {base.table_height:g} m: using {base.table_height:g} m")
        else:
            eff.table_height = th
    lo, hi = np.asarray(base.workspace_lo, float), np.asarray(base.workspace_hi, float)
    if workspace_lo is not None:
        r = finite("workspace_lo", workspace_lo).reshape(3)
        if np.any(r < lo):
            notes.append(f"workspace_lo {r.tolist()} extends the box {lo.tolist()}: clamped")
        lo = np.maximum(lo, r)
    if workspace_hi is not None:
        r = finite("workspace_hi", workspace_hi).reshape(3)
        if np.any(r > hi):
            notes.append(f"workspace_hi {r.tolist()} extends the box {hi.tolist()}: clamped")
        hi = np.minimum(hi, r)
    if np.any(lo > hi):
        raise ValueError(f"workspace box {lo.tolist()}..{hi.tolist()} is empty")
    eff.workspace_lo, eff.workspace_hi = lo, hi
    for name in ("vmax", "amax"):
        r = {"vmax": vmax, "amax": amax}[name]
        b = getattr(base, name)
        if r is None:
            continue
        r = finite(name, r).reshape(-1)
        if b is None:
            setattr(eff, name, r.copy())
            continue
        if np.any(r > b):
            notes.append(f"{name} above the limits for joints {np.nonzero(r > b)[0].tolist()}: clamped")
        setattr(eff, name, np.minimum(b, r))
    return eff, notes


def check_tcp_path(points, limits: SafetyLimits, labels=None, max_report: int = 5) -> list:
    """TCP positions against the workspace box and the table floor; [] when all pass.

    points: (M, 3) TCP positions in the base frame (e.g. FK of a densely interpolated path);
    labels: M strings naming where each point is ("trajectory.points[3]", "t = 1.230 s between
    trajectory.points[2] and [3]"), default "point k". Each violation names the label, the TCP
    position and the bound crossed.
    """
    P = np.asarray(points, float).reshape(-1, 3)
    lo, hi = np.asarray(limits.workspace_lo, float), np.asarray(limits.workspace_hi, float)
    floor = limits.tcp_floor
    out: list = []
    below = (P[:, 2] < floor - 1e-9) if limits.table_height is not None else np.zeros(len(P), bool)
    outside = np.any(P < lo - 1e-9, axis=1) | np.any(P > hi + 1e-9, axis=1)
    for k in np.flatnonzero(below | outside):       # messages for the violations only
        p = P[k]
        where = labels[k] if labels is not None else f"point {k}"
        if below[k]:
            out.append(f"{where}: TCP z {p[2]:.4f} m below the table limit {floor:.4f} m "
                       f"(table {limits.table_height:g} + margin {limits.table_margin:g})")
        elif np.any(p < lo - 1e-9) or np.any(p > hi + 1e-9):
            ax = int(np.argmax(np.maximum(lo - p, p - hi)))
            out.append(f"{where}: TCP {np.round(p, 4).tolist()} outside workspace box "
                       f"{lo.tolist()}..{hi.tolist()} ({'xyz'[ax]} = {p[ax]:.4f})")
        else:
            continue
        if len(out) >= max_report:
            break
    return out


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
        labels = [f"point {k}" if k < len(q) else f"between points {k - len(q)} and {k - len(q) + 1}"
                  for k in range(len(pts))]
        tcp = np.array([np.asarray(fk(qq))[:3, 3] for qq in pts])
        out += check_tcp_path(tcp, limits, labels, max_report)
    return out


def assert_safe(t, q, qd=None, qdd=None, limits: SafetyLimits = None, fk=None) -> None:
    """Raise SafetyViolation naming the violations, else return None."""
    v = check_trajectory(t, q, qd, qdd, limits, fk)
    if v:
        raise SafetyViolation("unsafe trajectory: " + "; ".join(v[:8]))
