"""The controller's whole-arm check as pure functions (no ROS): every link and the hand against
the table and the workspace box, swept by conservative advancement (sim_bridge.controller
.check_arm_clearance over disco_core.kinematics.CollisionChecker.plane_clearance), and joint
accelerations (the Panda datasheet's, SafetyLimits.for_panda). The attacks of issue #25: a goal
that keeps the TCP 10 cm above the table with the wrist 11 cm below it, and a 29 rad/s^2 goal; the
executor's own plans must keep passing. Through the node: test_sim_node.py."""
import numpy as np
import pytest

from disco_core.kinematics import (PANDA_ACC_LIMITS, CollisionChecker, GraspPlanner, PandaKinematics,
                                   PlannerConfig, SafetyLimits)
from disco_core.kinematics.collision import workspace_planes
from sim_bridge.controller import ArmClearance, check_path_limits, validate_trajectory

def _sim_params() -> dict:
    from pathlib import Path

    import yaml

    path = Path(__file__).resolve().parents[1] / "config" / "sim_bridge.yaml"
    return yaml.safe_load(path.read_text())["sim_bridge"]["ros__parameters"]


PARAMS = _sim_params()
BOX = (PARAMS["workspace_min"], PARAMS["workspace_max"])          # the TCP's
LINK_BOX = (PARAMS["link_box_min"], PARAMS["link_box_max"])       # every link's and the hand's


@pytest.fixture(scope="module")
def kin():
    return PandaKinematics()


@pytest.fixture(scope="module")
def cc():
    return CollisionChecker(PandaKinematics(), margin=0.0)


@pytest.fixture(scope="module")
def planes(cc):
    return workspace_planes(cc, 0.0, *LINK_BOX, box_name="the link box")


@pytest.fixture(scope="module")
def limits(kin):
    return SafetyLimits.for_panda(kin, *BOX, table_height=0.0, table_margin=0.0)


def _arm(cc, planes, width=0.08):
    return ArmClearance(lambda q: cc.plane_clearance(q, width, planes), cc.joint_reach(), extra_speed=0.05)


def _check(kin, cc, planes, limits, times, Q, V=None, q_now=None, arm=True, width=0.08):
    names = list(kin.joint_names)
    q_now = kin.home if q_now is None else q_now
    vel = [np.zeros(0)] * len(times) if V is None else list(V)
    tr, err = validate_trajectory(names, list(times), list(Q), vel, q_now, names,
                                  lower=limits.lower, upper=limits.upper, vmax=limits.vmax)
    assert err == "", err
    return tr, check_path_limits(tr, kin.fk, limits, names, 0.01, goal_offset=1 if times[0] > 0 else 0,
                                 arm=_arm(cc, planes, width) if arm else None)


def _wrist_into_table(kin):
    """IK: the TCP 10 cm above the table pointing up, so the hand and wrist lie below it."""
    T = np.eye(4)
    T[:3, 3] = [0.45, 0.0, 0.10]
    r = kin.ik(T, kin.home, rng=np.random.default_rng(0), restarts=40)
    assert r.success
    return r.q


def test_the_wrist_into_table_goal_is_refused_naming_link_time_and_depth(kin, cc, planes, limits):
    q = _wrist_into_table(kin)
    assert kin.fk(q)[2, 3] == pytest.approx(0.10, abs=1e-3)
    assert kin.fk(q, "panda_link7")[2, 3] < -0.10                # the wrist 11 cm below the table top
    tr, msg = _check(kin, cc, planes, limits, [8.0], [q], arm=False)
    assert msg == ""                                             # what the TCP-only check let through
    tr, msg = _check(kin, cc, planes, limits, [8.0], [q])
    assert "reaches the table" in msg and "whole-arm check" in msg, msg
    assert msg.startswith("t = ") and "between the current state and trajectory.points[0]" in msg, msg
    link = msg.split(": ")[1].split(" ")[0]
    assert link in ("panda_link5", "panda_link6", "panda_link7", "panda_hand"), msg
    t_hit = float(msg.split("t = ")[1].split(" s")[0])
    assert 0.0 < t_hit < 8.0
    depth = float(msg.split("deepest: ")[1].split(" ")[1])
    assert depth > 0.10, msg                                     # the wrist's depth, not a touch
    # the reported time is the first contact: just before it every geometry clears the table
    d_before = cc.plane_clearance(tr.positions([t_hit - 0.01])[0], 0.08, planes)[0]
    assert 0.0 <= d_before < 0.02


def test_a_29_rad_s2_goal_is_refused_naming_joint_value_and_limit(kin, cc, planes, limits):
    q1 = kin.home.copy()
    q1[0] += 0.302                                # a cubic from rest to rest in 0.25 s: 29 rad/s^2
    tr, msg = _check(kin, cc, planes, limits, [0.25], [q1], [np.zeros(7)])
    assert "panda_joint1 acceleration 28.99 rad/s^2 exceeds the limit 15.00" in msg, msg
    assert PANDA_ACC_LIMITS[0] == 15.0
    # positions only (linear): the velocity step at a knot over the half segments beside it
    tr, msg = _check(kin, cc, planes, limits, [0.1, 0.2], [kin.home + 0.01, kin.home + 0.2])
    assert "trajectory.points[0]: panda_joint" in msg and "rad/s^2 exceeds the limit" in msg, msg
    # the same move over 2 s passes
    tr, msg = _check(kin, cc, planes, limits, [2.0], [q1], [np.zeros(7)])
    assert msg == "", msg


def top_grasp(x, y, z, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, s, 0], [s, -c, 0], [0, 0, -1.0]])
    T[:3, 3] = [x, y, z]
    return T


@pytest.mark.parametrize("grasp", [(0.5, 0.0, 0.02, 0.3), (0.6, -0.25, 0.03, -0.5), (0.4, 0.3, 0.1, 2.0)])
def test_the_executors_plans_pass(kin, cc, planes, limits, grasp):
    """Plans as the executor makes them (config/executor.yaml: 0.3 of the velocity and
    acceleration limits, TOPP-RA at 50 ms, table at 0 with a 3 mm link margin), fingers low over
    the table at the grasp, sent as the executor sends them (t = 0 the current state, with
    velocities): the approach and the lift pass every check, the whole arm's included."""
    planner = GraspPlanner(kin, CollisionChecker(kin, margin=0.003), PlannerConfig(vel_scale=0.3, acc_scale=0.3))
    plan = planner.plan(top_grasp(*grasp), 0.04, kin.home, None, 0.0)
    assert plan.ok, plan.message
    for tr_plan, width in ((plan.approach, plan.open_width), (plan.lift, 0.04)):
        tr, msg = _check(kin, cc, planes, limits, tr_plan.t, tr_plan.q, tr_plan.qd, q_now=tr_plan.q[0], width=width)
        assert msg == "", msg


def test_joint_reach_bounds_every_geometry_in_any_configuration(kin, cc):
    """R_j of the speed bound: no geometry's bounding sphere reaches farther from joint j's origin."""
    import pinocchio as pin

    R = cc.joint_reach()
    m, d = cc.kin.model, cc.kin.data
    rng = np.random.default_rng(1)
    arm = [m.getJointId(n) for n in cc.kin.joint_names]
    for _ in range(200):
        q = cc.kin.full_q(cc.kin.random_q(rng, shrink=0.0), rng.uniform(0.0, 0.08))
        pin.forwardKinematics(m, d, q)
        pin.updateGeometryPlacements(m, d, cc.gm, cc.gd, q)
        for a, j in enumerate(arm):
            o = d.oMi[j].translation
            for g, obj in enumerate(cc.gm.geometryObjects):
                moved = j <= obj.parentJoint        # a serial chain: joint j moves every later body
                if moved:
                    far = np.linalg.norm(cc.gd.oMg[g].act(cc._sphere_c[g]) - o) + cc._sphere_r[g]
                    assert far <= R[a] + 1e-9, (cc.names[g], a)


def test_the_sweep_finds_every_dip_dense_sampling_finds(kin, cc, planes, limits):
    """Random fast cubic goals near the table: where 1 ms sampling finds a geometry in the table
    or out of the box, the sweep refuses the goal; where the sweep accepts, 1 ms sampling finds
    nothing closer than -tol."""
    rng = np.random.default_rng(3)
    names = list(kin.joint_names)
    base = _down(kin, 0.12)
    agree = {True: 0, False: 0}
    for _ in range(8):
        qa, qb = base + rng.normal(0, 0.15, 7), base + rng.normal(0, 0.15, 7)
        qa, qb = np.clip(qa, kin.ik_lower, kin.ik_upper), np.clip(qb, kin.ik_lower, kin.ik_upper)
        v = rng.normal(0, 0.6, 7)
        tr, err = validate_trajectory(names, [2.0, 2.6], [qa, qb], [v, np.zeros(7)], base, names,
                                      lower=limits.lower, upper=limits.upper, vmax=limits.vmax)
        if err:
            continue
        arm = _arm(cc, planes)
        from sim_bridge.controller import check_arm_clearance

        hit = check_arm_clearance(tr, arm, lambda t, i, s: f"t = {t:.3f}")
        ts = np.arange(0.0, tr.duration, 0.001)
        dense = min(cc.plane_clearance(q, 0.08, planes)[0] for q in tr.positions(ts))
        if hit is None:
            assert dense >= -arm.tol - 1e-9, dense
        else:
            assert dense < 0.0 and "reaches" in hit[1], hit
        agree[hit is None] += 1
    assert agree[True] and agree[False], agree            # both cases were exercised


def _down(kin, z):
    T = top_grasp(0.5, 0.0, z, 0.0)
    r = kin.ik(T, kin.home, rng=np.random.default_rng(0))
    assert r.success
    return r.q


def test_the_box_applies_to_every_link_not_only_the_tcp(kin, cc):
    """An upright arm under a box 0.9 m high: the TCP stays inside (z 0.83 m), links 5-7 do not."""
    box = (BOX[0], (1.0, 0.85, 0.9))
    low_box = workspace_planes(cc, 0.0, *box, box_name="the workspace box")
    lim = SafetyLimits.for_panda(kin, *box, table_height=0.0)
    q_up = np.array([0.0, 0.0, 0.0, -0.07, 0.0, 0.07, 0.785])
    assert kin.fk(q_up)[2, 3] < 0.85
    tr, msg = _check(kin, cc, low_box, lim, [6.0], [q_up], arm=False)
    assert msg == ""
    tr, msg = _check(kin, cc, low_box, lim, [6.0], [q_up])
    assert "reaches the workspace box (z <= 0.9 m)" in msg and "panda_link" in msg, msg


def test_the_link_box_holds_every_arm_whose_tcp_is_in_the_executors_box(kin, cc):
    """The executor bounds only its TCP (config/executor.yaml's box); the controller's link box
    must hold every configuration such a plan may pass through. Random configurations with the
    TCP in the executor's box and the arm clear of the table: every geometry inside the link box
    (config/sim_bridge.yaml, sized from another 10 106 such configurations with ~0.1 m to spare)."""
    import yaml
    from pathlib import Path

    ex = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "executor.yaml").read_text())
    ex = ex["executor"]["ros__parameters"]
    lo, hi = np.array(ex["workspace_min"]), np.array(ex["workspace_max"])
    table = workspace_planes(cc, 0.0, (-9, -9, -9), (9, 9, 9))
    box = workspace_planes(cc, None, *LINK_BOX, box_name="the link box")
    rng = np.random.default_rng(2026)
    n, closest = 0, np.inf
    while n < 1500:
        q = kin.random_q(rng, shrink=0.0)
        p = kin.fk(q)[:3, 3]
        if np.any(p < lo) or np.any(p > hi) or cc.plane_clearance(q, 0.08, table)[0] < 0:
            continue
        n += 1
        d, geom, face = cc.plane_clearance(q, 0.08, box)
        assert d > 0.0, (q.round(3).tolist(), geom, face, d)
        closest = min(closest, d)
    assert closest > 0.03, closest
