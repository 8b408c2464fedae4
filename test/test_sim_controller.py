"""Trajectory goals: JTC-like validation (limits, velocities, shapes) and interpolation (ROS-free)."""
import numpy as np

from sim_bridge.controller import PANDA_VMAX, validate_trajectory

J = [f"panda_joint{i}" for i in range(1, 8)]
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def test_linear_and_cubic_interpolation_pass_through_the_points():
    q1, q2 = HOME + 0.2, HOME - 0.1
    tr, err = validate_trajectory(J, [1.0, 2.0], [q1, q2], [[], []], HOME, J)
    assert err == "" and tr.qd is None
    np.testing.assert_allclose(tr.sample(0.0)[0], HOME)
    np.testing.assert_allclose(tr.sample(0.5)[0], 0.5 * (HOME + q1))
    np.testing.assert_allclose(tr.sample(2.0)[0], q2)
    np.testing.assert_allclose(tr.sample(5.0)[0], q2)          # holds the last point, at rest
    assert np.all(tr.sample(2.0)[1] == 0) and np.all(tr.sample(5.0)[1] == 0)
    v = np.zeros(7)
    tc, err = validate_trajectory(J, [1.0, 2.0], [q1, q2], [v + 0.1, v], HOME, J)
    assert err == "" and tc.qd is not None
    np.testing.assert_allclose(tc.sample(1.0)[0], q1, atol=1e-12)
    np.testing.assert_allclose(tc.sample(1.0)[1], v + 0.1, atol=1e-12)
    # numerical derivative matches the reported velocity
    q_a, q_b = tc.sample(1.5 - 1e-6)[0], tc.sample(1.5 + 1e-6)[0]
    np.testing.assert_allclose((q_b - q_a) / 2e-6, tc.sample(1.5)[1], atol=1e-5)


def test_partial_joint_goals_hold_the_other_joints():
    tr, err = validate_trajectory(["panda_joint2"], [1.0], [[-0.5]], [[]], HOME, J)
    assert err == ""
    q = tr.sample(1.0)[0]
    assert q[1] == -0.5 and np.all(np.delete(q, 1) == np.delete(HOME, 1))


def test_goals_outside_limits_or_too_fast_are_rejected_naming_the_field():
    cases = [
        (dict(joint_names=["panda_joint9"]), "unknown joint"),
        (dict(joint_names=J[:1] * 2), "repeated"),
        (dict(times=[]), "points: empty"),
        (dict(times=[2.0, 1.0], positions=[HOME, HOME]), "strictly increase"),
        (dict(positions=[HOME[:3]]), "positions"),
        (dict(positions=[HOME + np.array([0, 0, 0, 2.4, 0, 0, 0])]), "outside joint limits"),
        (dict(positions=[HOME + 1.0], times=[0.2]), "over its limit"),
        (dict(velocities=[PANDA_VMAX * 1.5]), "exceeds the limit"),
        (dict(positions=[HOME + 0.3], times=[0.0]), "time_from_start 0"),
        (dict(positions=[HOME * np.nan]), "not finite"),
    ]
    for kw, msg in cases:
        args = dict(joint_names=J, times=[2.0], positions=[HOME + 0.1], velocities=[[]])
        args.update(kw)
        if len(args["velocities"]) != len(args["times"]):
            args["velocities"] = [v for v in args["velocities"]] if kw.get("velocities") is not None else [[]] * len(args["times"])
        tr, err = validate_trajectory(args["joint_names"], args["times"], args["positions"], args["velocities"], HOME, J)
        assert tr is None and msg in err, (kw, err)
        assert "trajectory." in err
