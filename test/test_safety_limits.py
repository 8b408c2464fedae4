"""The two layers of safety limits as pure functions (no ROS): the executor's limits that a
request can only tighten (disco_core.kinematics.safety.tighten_limits), the TCP table/box check
(check_tcp_path), and the controller-side check of the densely interpolated trajectory
(sim_bridge.controller.check_path_limits). The node-level tests: test/test_executor.py (a request
with a lower table), test/test_sim_node.py (the bridge refuses a goal below the table)."""
import numpy as np
import pytest

from disco_core.kinematics import (PandaKinematics, SafetyLimits, check_tcp_path, check_trajectory,
                                   tighten_limits)
from sim_bridge.controller import check_path_limits, validate_trajectory


@pytest.fixture(scope="module")
def kin():
    return PandaKinematics(with_geometry=False)


def test_a_request_only_tightens(kin):
    base = SafetyLimits.for_panda(kin, (0.0, -0.7, 0.0), (0.9, 0.7, 0.9), table_height=0.02, table_margin=0.01)
    eff, notes = tighten_limits(base, table_height=-0.3)          # lower table: clamped
    assert eff.table_height == 0.02 and len(notes) == 1 and "table_height -0.3" in notes[0]
    eff, notes = tighten_limits(base, table_height=0.05)          # higher table: tighter, taken
    assert eff.table_height == 0.05 and notes == [] and eff.tcp_floor == pytest.approx(0.06)
    assert base.table_height == 0.02                              # the node's own limits unchanged
    eff, notes = tighten_limits(base, workspace_lo=(-1, -1, 0.1), workspace_hi=(0.5, 2, 2))
    assert eff.workspace_lo.tolist() == [0.0, -0.7, 0.1] and eff.workspace_hi.tolist() == [0.5, 0.7, 0.9]
    assert len(notes) == 2
    eff, notes = tighten_limits(base, vmax=kin.vmax * 2)
    assert np.array_equal(eff.vmax, kin.vmax) and notes
    eff, _ = tighten_limits(base, vmax=kin.vmax * 0.5)
    assert np.allclose(eff.vmax, kin.vmax * 0.5)
    with pytest.raises(ValueError, match="table_height"):
        tighten_limits(base, table_height=float("nan"))
    with pytest.raises(ValueError, match="empty"):
        tighten_limits(base, workspace_lo=(0.95, -0.7, 0.0))


def test_tcp_path_names_the_point_and_the_bound(kin):
    lim = SafetyLimits.for_panda(kin, (0.0, -0.7, -0.1), (0.9, 0.7, 0.9), table_height=0.0, table_margin=0.005)
    pts = np.array([[0.5, 0.0, 0.2], [0.5, 0.0, 0.003], [1.2, 0.0, 0.3]])
    v = check_tcp_path(pts, lim, ["a", "b", "c"])
    assert len(v) == 2
    assert v[0].startswith("b: TCP z 0.0030 m below the table limit 0.0050 m")
    assert v[1].startswith("c: TCP") and "outside workspace box" in v[1] and "x = 1.2" in v[1]
    # the safety filter uses the same floor
    q = np.stack([kin.home, kin.home])
    lim.table_height = 0.6     # home's TCP is at z 0.487
    assert any("below the table" in x for x in check_trajectory([0.0, 1.0], q, None, None, lim, kin.fk))


def _goal(kin, q_now, Q, T):
    names = list(kin.joint_names)
    return validate_trajectory(names, list(T), [np.asarray(q) for q in Q], [np.zeros(0)] * len(T), q_now, names,
                               lower=kin.lower, upper=kin.upper, vmax=kin.vmax)


def _down_to(kin, z, q0):
    """IK for a top-down TCP at (0.5, 0, z)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.5, 0.0, z]
    r = kin.ik(T, q0, rng=np.random.default_rng(0))
    assert r.success
    return r.q


def test_controller_check_interpolates_between_points(kin):
    lim = SafetyLimits.for_panda(kin, (-0.3, -0.85, -0.05), (1.0, 0.85, 1.2), check_acc=False,
                                 table_height=0.0, table_margin=0.0)
    names = list(kin.joint_names)
    q0 = kin.home
    q_hi = _down_to(kin, 0.10, q0)
    q_low = _down_to(kin, -0.02, q_hi)          # 2 cm into the table
    ok, err = _goal(kin, q0, [q_hi], [4.0])
    assert err == "" and check_path_limits(ok, kin.fk, lim, names, goal_offset=1) == ""
    tr, _ = _goal(kin, q0, [q_hi, q_low], [4.0, 6.0])
    msg = check_path_limits(tr, kin.fk, lim, names, goal_offset=1)
    assert "below the table" in msg and ("trajectory.points[1]" in msg), msg
    # every point above the table, but the cubic (velocities given) between two of them dips below:
    # found only by the interpolated samples
    qa = _down_to(kin, 0.03, q_hi)
    d = 4.0 * (_down_to(kin, -0.05, qa) - qa)      # Hermite q0 = q1, v0 = d, v1 = -d: q0 + d (s - s^2)
    assert np.all(np.abs(d) < kin.vmax)
    tr, err = validate_trajectory(names, [4.0, 5.0, 6.0], [qa, qa, qa], [np.zeros(7), d, -d], q0, names,
                                  lower=kin.lower, upper=kin.upper, vmax=kin.vmax)
    assert err == "" and min(kin.fk(q)[2, 3] for q in tr.q) > 0.0
    msg = check_path_limits(tr, kin.fk, lim, names, goal_offset=1)
    assert "between trajectory.points[1] and trajectory.points[2]" in msg and "below the table" in msg, msg
    # an overshooting cubic (velocities given) beyond a joint limit between two points inside it
    qa, qb = q0.copy(), q0.copy()
    qa[3], qb[3] = -0.2, -0.2          # joint 4 upper limit -0.0698
    tr, err = validate_trajectory(names, [2.0, 2.5], [qa, qb], [np.zeros(7), np.r_[0, 0, 0, -2.0, 0, 0, 0]], q0,
                                  names, lower=kin.lower, upper=kin.upper, vmax=kin.vmax)
    assert err == ""
    wide = SafetyLimits.for_panda(kin, (-2, -2, -2), (2, 2, 2), check_acc=False)
    msg = check_path_limits(tr, kin.fk, wide, names, goal_offset=1)
    assert "trajectory.points[0] and trajectory.points[1]" in msg and "panda_joint4" in msg and "outside joint limits" in msg, msg


def test_the_panda_limits_come_from_one_place_with_a_scale(kin):
    """SafetyLimits.for_panda: URDF positions and velocities, the datasheet's accelerations
    (PANDA_ACC_LIMITS), each scaled for the executor (0.3) or the controller (1.0)."""
    from disco_core.kinematics import PANDA_ACC_LIMITS

    full = SafetyLimits.for_panda(kin)
    assert np.array_equal(full.amax, PANDA_ACC_LIMITS) and np.array_equal(full.vmax, kin.vmax)
    slow = SafetyLimits.for_panda(kin, vel_scale=0.3, acc_scale=0.3)
    assert np.allclose(slow.vmax, 0.3 * kin.vmax) and np.allclose(slow.amax, 0.3 * PANDA_ACC_LIMITS)
    assert np.array_equal(slow.lower, kin.lower)
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="acc_scale"):
            SafetyLimits.for_panda(kin, acc_scale=bad)
