"""Kinematics for the executor: FK/IK, collisions, time parametrisation, safety filter, planner."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from disco_core.kinematics import (CollisionChecker, GraspPlanner, PandaKinematics, PlannerConfig,
                                   SafetyLimits, SafetyViolation, assert_safe, check_trajectory,
                                   grasp_region_mask, parametrize)


@pytest.fixture(scope="module")
def kin():
    return PandaKinematics()


@pytest.fixture(scope="module")
def planner(kin):
    return GraspPlanner(kin)


def top_grasp(x, y, z, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    # z down (approach), y closing axis turned by yaw
    T[:3, :3] = np.array([[c, s, 0], [s, -c, 0], [0, 0, -1.0]])
    T[:3, 3] = [x, y, z]
    return T


def test_home_tcp_points_down_in_front(kin):
    T = kin.fk(kin.home)
    assert 0.25 < T[0, 3] < 0.35 and abs(T[1, 3]) < 1e-6 and 0.4 < T[2, 3] < 0.6
    assert np.allclose(T[:3, 2], [0, 0, -1], atol=1e-5)      # approach axis down
    # TCP is 0.1034 m along the hand z from panda_hand
    H = kin.fk(kin.home, "panda_hand")
    assert np.allclose(np.linalg.inv(H) @ T[:, 3], [0, 0, 0.1034, 1], atol=1e-9)


def test_ik_round_trip_random_configurations(kin):
    rng = np.random.default_rng(3)
    ok = 0
    for _ in range(40):
        q = kin.random_q(rng)
        T = kin.fk(q)
        r = kin.ik(T, rng=rng)
        assert kin.within_limits(r.q)
        if r.success:
            ok += 1
            T2 = kin.fk(r.q)
            assert np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 6e-4
            dR = T2[:3, :3].T @ T[:3, :3]
            assert np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)) < 6e-3
    assert ok >= 38


def test_ik_out_of_reach_fails(kin):
    r = kin.ik(top_grasp(1.5, 0.0, 0.3), restarts=3)
    assert not r.success and r.pos_err > 0.1
    with pytest.raises(ValueError):
        kin.ik(np.full((4, 4), np.nan))


def test_collision_table_cloud_and_margin(kin):
    cc = CollisionChecker(kin)
    assert cc.check(kin.home) == []
    T = kin.fk(kin.home)
    # a point just above the TCP (towards the palm) is inside the hand/finger volume
    cc.set_cloud(T[:3, 3][None] + np.array([[0.0, 0.0, 0.06]]))
    assert any("cloud" in h for h in cc.check(kin.home))
    # the same point far away is free
    cc.set_cloud(np.array([[0.6, 0.4, 0.05]]))
    assert cc.check(kin.home) == []
    # TCP pushed 1 cm into the table -> fingers hit the table; 3 cm above -> free
    cc.set_scene(None, 0.0)
    r = kin.ik(top_grasp(0.5, 0.0, -0.01))
    assert r.success and any("table" in h for h in cc.check(r.q))
    r = kin.ik(top_grasp(0.5, 0.0, 0.03))
    assert r.success and cc.check(r.q) == []
    # the same pose against a higher table collides
    cc.set_scene(None, 0.05)
    assert any("table" in h for h in cc.check(r.q))


def test_grasp_region_mask_selects_points_between_fingers():
    T = top_grasp(0.5, 0.0, 0.1)
    pts = np.array([[0.5, 0.0, 0.1], [0.5, 0.03, 0.12], [0.5, 0.08, 0.1], [0.6, 0.0, 0.1], [0.5, 0.0, 0.3]])
    assert grasp_region_mask(pts, T, 0.08).tolist() == [True, True, False, False, False]


def _brute_force_ok(t, q, qd, qdd, lim, kin):
    if np.any(np.diff(t) <= 0) or t[0] < 0:
        return False
    for i in range(len(t)):
        for j in range(q.shape[1]):
            if not (lim.lower[j] - lim.tol <= q[i, j] <= lim.upper[j] + lim.tol):
                return False
            if abs(qd[i, j]) > lim.vmax[j] * (1 + lim.tol) or abs(qdd[i, j]) > lim.amax[j] * (1 + lim.tol):
                return False
            if i and abs(q[i, j] - q[i - 1, j]) / (t[i] - t[i - 1]) > lim.vmax[j] * (1 + lim.tol):
                return False
    for i in range(len(t)):
        mids = [q[i]] + ([(q[i] + q[i - 1]) / 2] if i else [])
        for m in mids:
            p = kin.fk(m)[:3, 3]
            if np.any(p < lim.workspace_lo) or np.any(p > lim.workspace_hi):
                return False
    return True


unit = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.lists(unit, min_size=7, max_size=7), min_size=2, max_size=4),
       st.floats(0.05, 1.0), st.floats(0.05, 1.0))
def test_parametrised_paths_always_pass_safety_filter(kin, pts, vs, acs):
    """Any path through in-limit waypoints, parametrised at any speed scale, is safe to send."""
    W = kin.lower + np.asarray(pts) * (kin.upper - kin.lower)
    segs = [W[i:i + 2] for i in range(len(W) - 1)]
    tr = parametrize(segs, kin.vmax, kin.amax, dt=0.05, vel_scale=vs, acc_scale=acs)
    lim = SafetyLimits.for_panda(kin, (-2.0, -2.0, -2.0), (2.0, 2.0, 2.0))
    assert check_trajectory(tr.t, tr.q, tr.qd, tr.qdd, lim, kin.fk) == []
    assert np.allclose(tr.q[0], W[0]) and np.allclose(tr.q[-1], W[-1])
    assert np.allclose(tr.qd[0], 0) and np.allclose(tr.qd[-1], 0)
    # within the scaled limits, not just the hard ones
    assert np.all(np.abs(tr.qd) <= vs * kin.vmax * (1 + 1e-6))
    assert np.all(np.abs(tr.qdd) <= acs * kin.amax * (1 + 1e-6))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 2**31 - 1), st.sampled_from(["pos", "vel", "fd", "acc", "time", "ws", "nan", "none"]))
def test_safety_filter_agrees_with_brute_force(kin, seed, corruption):
    """The filter accepts exactly the trajectories that an independent point-by-point check accepts."""
    rng = np.random.default_rng(seed)
    W = np.stack([kin.random_q(rng, 0.2), kin.random_q(rng, 0.2)])
    tr = parametrize([W], kin.vmax, kin.amax, dt=0.1, vel_scale=0.3, acc_scale=0.3)
    t, q, qd, qdd = tr.t.copy(), tr.q.copy(), tr.qd.copy(), tr.qdd.copy()
    tcp = np.array([kin.fk(x)[:3, 3] for x in q])
    lim = SafetyLimits.for_panda(kin, tcp.min(0) - 0.05, tcp.max(0) + 0.05)
    i, j = rng.integers(1, len(t) - 1), rng.integers(0, 7)
    if corruption == "pos":
        q[i, j] = kin.upper[j] + rng.uniform(1e-3, 0.5)
    elif corruption == "vel":
        qd[i, j] = -kin.vmax[j] * rng.uniform(1.01, 3.0)
    elif corruption == "fd":
        t = t * rng.uniform(0.05, 0.2)    # same path 5-20x faster than the velocity limit allows
    elif corruption == "acc":
        qdd[i, j] = kin.amax[j] * rng.uniform(1.01, 3.0)
    elif corruption == "time":
        t[i] = t[i - 1]
    elif corruption == "ws":
        lim.workspace_hi = tcp.max(0) - 0.01
    elif corruption == "nan":
        q[i, j] = np.nan
    v = check_trajectory(t, q, qd, qdd, lim, kin.fk)
    if corruption == "nan":
        assert v and "not finite" in v[0]
        with pytest.raises(SafetyViolation):
            assert_safe(t, q, qd, qdd, lim, kin.fk)
        return
    expected_ok = _brute_force_ok(t, q, qd, qdd, lim, kin)
    assert (v == []) == expected_ok, v
    if corruption != "none" and corruption != "fd":
        assert v, f"{corruption} not caught"
    if corruption == "none":
        assert v == []


def test_safety_filter_messages_name_point_and_joint(kin):
    tr = parametrize([np.stack([kin.home, kin.home + 0.3])], kin.vmax, kin.amax)
    q = tr.q.copy()
    q[3, 6] = 9.0
    lim = SafetyLimits.for_panda(kin)
    v = check_trajectory(tr.t, q, tr.qd, tr.qdd, lim, None)
    assert any("point 3 joint 6: position 9" in s for s in v)
    assert check_trajectory(tr.t, q[:, :6], None, None, lim)[0].startswith("shape")


def test_planner_top_grasp_reaches_pose_with_backed_off_pregrasp(kin, planner):
    T = top_grasp(0.5, 0.1, 0.08, yaw=0.4)
    p = planner.plan(T, 0.05, kin.home, None, 0.0)
    assert p.ok, p.message
    assert np.allclose(p.approach.q[0], kin.home)
    Tg = kin.fk(p.approach.q[-1])
    Tgoal = p.T_grasp
    assert np.linalg.norm(Tg[:3, 3] - T[:3, 3]) < 1e-3
    assert np.allclose(Tg[:3, 2], T[:3, 2], atol=1e-2)       # same approach axis (flip allowed about z)
    Tpre = kin.fk(p.q_pre)
    d = T[:3, 3] - Tpre[:3, 3]
    assert np.isclose(np.linalg.norm(d), planner.cfg.pregrasp_distance, atol=1e-3)
    assert np.allclose(d / np.linalg.norm(d), Tgoal[:3, 2], atol=1e-2)   # backed off along approach
    Tl = kin.fk(p.lift.q[-1])
    assert np.allclose(Tl[:3, 3] - Tg[:3, 3], [0, 0, planner.cfg.lift_height], atol=1e-3)
    full = p.full()
    assert check_trajectory(full.t, full.q, full.qd, full.qdd, planner.limits, kin.fk) == []
    # the approach stays on the straight line: all TCP points within 2 mm of it after the pre-grasp
    k0 = int(np.argmin(np.linalg.norm(p.approach.q - p.q_pre, axis=1)))
    for q in p.approach.q[k0:]:
        x = kin.fk(q)[:3, 3] - T[:3, 3]
        perp = x - np.dot(x, T[:3, 2]) * T[:3, 2]
        assert np.linalg.norm(perp) < 2e-3


def test_planner_rejects_collisions_and_unreachable(kin, planner):
    rng = np.random.default_rng(0)
    th, z = rng.uniform(0, 2 * np.pi, 2000), rng.uniform(0, 0.2, 2000)
    bottle = np.c_[0.5 + 0.03 * np.cos(th), 0.1 + 0.03 * np.sin(th), z]
    ok = planner.plan(top_grasp(0.5, 0.1, 0.22), 0.06, kin.home, bottle, 0.0)
    assert ok.ok, ok.message
    deep = planner.plan(top_grasp(0.5, 0.1, 0.12), 0.06, kin.home, bottle, 0.0)   # palm into the cap
    assert not deep.ok and deep.error == "collision"
    assert planner.plan(top_grasp(0.5, 0.1, 0.03), 0.05, kin.home, None, 0.05).error == "collision"
    far = planner.plan(top_grasp(0.88, 0.6, 0.05), 0.05, kin.home, None, 0.0)
    assert not far.ok and far.error == "unreachable"
    bad = planner.plan(np.full((4, 4), np.nan), 0.05, kin.home)
    assert bad.error == "invalid"


# ------------------------------------------------------------------ screening and speed-ups (#14)
def test_flange_reach_bound_holds_and_screens_out_of_reach(kin):
    """No configuration inside the limits puts the flange beyond PANDA_FLANGE_REACH (re-measured
    here); a pose beyond it is screened out, and IK agrees there is no solution."""
    from disco_core.kinematics.panda import PANDA_FLANGE_REACH

    rng = np.random.default_rng(3)
    reach = [np.linalg.norm(kin.fk(kin.random_q(rng, 0.0), "panda_link8")[:3, 3] - kin.shoulder) for _ in range(3000)]
    assert max(reach) <= PANDA_FLANGE_REACH
    assert max(reach) > PANDA_FLANGE_REACH - 0.05           # the bound is not loose either
    for q in (kin.home, kin.random_q(rng)):
        assert kin.may_reach(kin.fk(q))                     # every reachable pose passes
    far = top_grasp(1.05, 0.0, 0.10)
    assert not kin.may_reach(far)
    assert not kin.ik(far, rng=rng, restarts=4).success


def test_hand_check_agrees_with_the_full_arm_check(kin):
    """The hand placed from the TCP pose alone collides exactly where the arm model's hand does."""
    cc = CollisionChecker(kin, margin=0.003)
    rng = np.random.default_rng(5)
    box = rng.uniform([0.45, -0.05, 0.0], [0.55, 0.05, 0.08], size=(1500, 3))
    cc.set_scene(box, 0.0)
    seen = {True: 0, False: 0}
    for _ in range(40):
        T = top_grasp(*rng.uniform([0.42, -0.08, 0.01], [0.58, 0.08, 0.16]), yaw=rng.uniform(-1.5, 1.5))
        r = kin.ik(T, rng=rng)
        if not r.success:
            continue
        hand = [h for h in cc.check(r.q, 0.06) if h.startswith(CollisionChecker.HAND_LINKS)]
        assert set(cc.check_hand(kin.fk(r.q), 0.06, first_hit=False)) == set(hand)
        seen[bool(hand)] += 1
    assert seen[True] >= 3 and seen[False] >= 3              # both outcomes were exercised


def test_plane_clearance_agrees_with_the_table_collision_check():
    """The controller's clearance (signed distance to the table and the box, exact below `near`)
    is negative exactly where the planner's coal collision check hits the table; below `near` it
    is the exact distance (the broad phase off, near = inf, gives the same), above a lower bound."""
    from disco_core.kinematics.collision import link_name, workspace_planes

    cc = CollisionChecker(PandaKinematics(), margin=0.0)
    table_only = workspace_planes(cc, 0.0, (-9, -9, -9), (9, 9, 9))
    rng = np.random.default_rng(11)
    seen = {True: 0, False: 0}
    for _ in range(150):
        q = cc.kin.random_q(rng)
        d, geom, plane = cc.plane_clearance(q, 0.06, table_only)
        hits = cc.check(q, 0.06, cloud=False)
        assert (d < 0) == bool(hits), (d, geom, hits)
        if hits:
            assert plane == "the table" and f"{geom}~table" in hits, (geom, plane, hits)
        exact = cc.plane_clearance(q, 0.06, table_only, near=np.inf)
        if d < 0.05:                                  # exact below `near` ...
            assert (d, geom) == (pytest.approx(exact[0]), exact[1])
        else:                                         # ... and a lower bound >= near above it
            assert 0.05 <= d <= exact[0] + 1e-12
        seen[d < 0] += 1
    assert seen[True] >= 10 and seen[False] >= 10
    assert link_name("panda_leftfinger_3") == "panda_leftfinger" and link_name("panda_hand") == "panda_hand"


def test_broad_phase_changes_no_answer(kin, monkeypatch):
    """Skipping geometries by bounding spheres gives the same hits as testing every geometry."""
    cc = CollisionChecker(kin, margin=0.003)
    rng = np.random.default_rng(8)
    cc.set_scene(rng.uniform([0.3, -0.3, 0.0], [0.7, 0.3, 0.3], size=(800, 3)), 0.0)
    Q = [kin.random_q(rng) for _ in range(60)]
    fast = [cc.check(q, 0.04) for q in Q]
    everything = lambda placements, table, cloud_geoms: (set(placements), set(placements))  # noqa: E731
    monkeypatch.setattr(cc, "_candidates", everything)
    assert [cc.check(q, 0.04) for q in Q] == fast
    assert any(fast) and not all(fast)


def test_planner_screens_colliding_hands_before_any_ik(kin, monkeypatch):
    """A grasp whose hand would sit inside the cloud is refused without calling IK."""
    planner = GraspPlanner(kin)
    calls = []
    real_ik = kin.ik
    monkeypatch.setattr(kin, "ik", lambda *a, **k: calls.append(1) or real_ik(*a, **k))
    slab = np.random.default_rng(0).uniform([0.40, -0.10, 0.0], [0.60, 0.10, 0.10], size=(3000, 3))
    p = planner.plan(top_grasp(0.5, 0.0, 0.05), 0.04, kin.home, slab, 0.0)   # palm inside the slab
    assert not p.ok and p.error == "collision" and "hand" in p.message
    assert calls == []
    p = planner.plan(top_grasp(1.05, 0.0, 0.10), 0.04, kin.home, None, 0.0)   # out of reach
    assert not p.ok and p.error == "unreachable" and calls == []


def test_toppra_is_never_slower_and_stays_within_the_limits(kin):
    """On curved joint paths TOPP-RA is at most as long as the one-trapezoid profile and every
    sample sent is within the scaled limits; an unknown method is refused."""
    from disco_core.kinematics import parametrize_segment

    rng = np.random.default_rng(2)
    gains = []
    for _ in range(6):
        Q = np.linspace(kin.home, kin.home + rng.uniform(-0.4, 0.4, 7), 11) + 0.01 * rng.standard_normal((11, 7))
        a = parametrize_segment(Q, kin.vmax, kin.amax, 0.05, 0.3, 0.3, method="trapezoid")
        b = parametrize_segment(Q, kin.vmax, kin.amax, 0.05, 0.3, 0.3, method="toppra")
        assert b.duration <= a.duration + 0.05
        assert np.all(np.abs(b.qd) <= 0.3 * kin.vmax * (1 + 1e-9))
        assert np.all(np.abs(b.qdd) <= 0.3 * kin.amax * (1 + 1e-9))
        assert np.all(np.abs(np.diff(b.q, axis=0)) / np.diff(b.t)[:, None] <= 0.3 * kin.vmax * (1 + 1e-9))
        assert np.allclose(b.q[[0, -1]], Q[[0, -1]])
        gains.append(a.duration / b.duration)
    assert np.median(gains) > 1.1
    with pytest.raises(ValueError, match="method"):
        parametrize_segment(Q, kin.vmax, kin.amax, method="fastest")


def test_ik_keeps_a_margin_inside_the_joint_limits(kin):
    """A target whose nearest solution has joint 7 at its limit is solved inside the margin (the
    controller's interpolation refused a plan that touched the limit), or not at all."""
    from disco_core.kinematics.panda import IK_LIMIT_MARGIN

    rng = np.random.default_rng(3)
    for k in range(6):
        q = kin.random_q(rng, shrink=0.1)
        q[6] = kin.upper[6] if k % 2 == 0 else kin.lower[6]
        res = kin.ik(kin.fk(q), q_seed=q, rng=rng)
        if res.success:
            assert np.all(res.q >= kin.lower + IK_LIMIT_MARGIN - 1e-12)
            assert np.all(res.q <= kin.upper - IK_LIMIT_MARGIN + 1e-12)
