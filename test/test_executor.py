"""executor node as a real process over a private Zenoh router, against a fake arm/gripper
controller process (test/_cell_procs.py): request validation, plan-only, unreachable, collision,
execution with the gripper holding / not holding, and a failing arm controller."""
import json
import os
import sys
import time

import numpy as np
import pytest
import rclpy.node

sys.path.insert(0, os.path.dirname(__file__))
from _cell_procs import PY, Cell, wait_for  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("executor")
    c = Cell(tmp)
    os.environ["ROS_DOMAIN_ID"] = c.env["ROS_DOMAIN_ID"]
    c.fake_log = tmp / "fake.jsonl"
    c.start_fake = lambda *flags: c.start("fake", [PY, "test/_cell_procs.py", "fake_controller", str(c.fake_log), *flags])
    c.start_fake("--object-width", "0.03")
    c.node("executor", "disco_ros.nodes.executor", param_file="config/executor.yaml")
    from disco_ros import runtime as rt

    rt.init(args=[])
    c.rt = rt
    c.client_node = rclpy.node.Node("test_executor_client")
    import threading

    threading.Thread(target=rt.spin, args=(c.client_node,), daemon=True).start()
    c.srv = rt.get_interface("disco_msgs/srv/ExecuteGrasp")
    c.cli = c.client_node.create_client(c.srv, "/executor/execute_grasp")
    assert c.cli.wait_for_service(timeout_sec=90), c.log("executor")
    yield c
    rt.shutdown()
    c.stop()


def fake_goals(cell):
    if not cell.fake_log.exists():
        return []
    return [json.loads(x) for x in cell.fake_log.read_text().splitlines() if x.strip()]


def top_grasp(x, y, z, width=0.04, yaw=0.3):
    from disco_ros import convert
    from disco_ros import runtime as rt

    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, s, 0], [s, -c, 0], [0, 0, -1.0]]
    T[:3, 3] = [x, y, z]
    g = rt.get_interface("disco_msgs/msg/GraspCandidate")(width=width, score=1.0)
    g.pose.header.frame_id = "panda_link0"
    g.pose.pose = convert.matrix_to_pose(T)
    return g


def request(cell, grasps, plan_only=False, cloud=None, table_height=0.0, frame=None):
    from disco_ros import convert

    req = cell.srv.Request(plan_only=plan_only, table_height=table_height)
    req.candidates.grasps = grasps
    if frame is not None:
        for g in grasps:
            g.pose.header.frame_id = frame
    if cloud is not None:
        req.scene_cloud = convert.cloud_to_msg(np.asarray(cloud, np.float32))
    r = cell.rt.call_service(cell.cli, req, timeout_sec=120)
    assert not (r.error_code == 0 and cell.rt.non_finite_fields(r)), cell.rt.non_finite_fields(r)  # no NaN says SUCCESS
    return r


def codes(cell):
    return cell.rt.get_interface("disco_msgs/msg/ErrorCode")


def test_bad_requests_name_the_field(cell):
    E = codes(cell)
    r = request(cell, [])
    assert r.error_code == E.INVALID_ARGUMENT and "candidates" in r.message
    g = top_grasp(0.5, 0, 0.05)
    g.pose.pose.position.x = float("nan")
    r = request(cell, [g])
    assert r.error_code == E.INVALID_ARGUMENT and "grasps[0].pose" in r.message
    r = request(cell, [top_grasp(0.5, 0, 0.05)], frame="world")
    assert r.error_code == E.INVALID_ARGUMENT and "frame_id" in r.message
    r = request(cell, [top_grasp(0.5, 0, 0.05, width=0.2)])
    assert r.error_code == E.INVALID_ARGUMENT and "width" in r.message
    assert fake_goals(cell) == []


def test_plan_only_sends_nothing_and_returns_safe_trajectory(cell):
    from disco_core.kinematics import PandaKinematics, SafetyLimits, check_trajectory
    from disco_ros.nodes.executor import msg_to_arrays

    E = codes(cell)
    far = top_grasp(1.3, 0.0, 0.05)
    r = request(cell, [far, top_grasp(0.5, 0.1, 0.05)], plan_only=True)
    assert r.error_code == E.SUCCESS, r.message
    assert r.chosen_index == 1 and not r.lifted
    kin = PandaKinematics(with_geometry=False)
    t, q, qd, qdd = msg_to_arrays(r.trajectory)
    assert list(r.trajectory.joint_names) == kin.joint_names and len(t) > 10
    assert check_trajectory(t, q, qd, qdd, SafetyLimits.for_panda(kin), kin.fk) == []
    end = kin.fk(q[-1])[:3, 3]
    assert np.allclose(end, [0.5, 0.1, 0.05 + 0.10], atol=2e-3)     # ends at the lift
    assert fake_goals(cell) == []


def test_unreachable_and_collision_mean_no_motion(cell):
    E = codes(cell)
    r = request(cell, [top_grasp(1.3, 0.0, 0.05), top_grasp(0.0, 0.9, 0.05)])
    assert r.error_code == E.UNREACHABLE and r.chosen_index == -1, r.message
    assert "2 candidates" in r.message
    xs, ys = np.meshgrid(np.linspace(0.35, 0.65, 40), np.linspace(-0.15, 0.15, 40))
    shelf = np.c_[xs.ravel(), ys.ravel(), np.full(xs.size, 0.12)]       # a plate above the object
    r = request(cell, [top_grasp(0.5, 0.0, 0.05)], cloud=shelf)
    assert r.error_code == E.IN_COLLISION, r.message
    assert fake_goals(cell) == []


def _bottle_cloud(x=0.5, y=0.0, radius=0.035, height=0.2, n=4000, seed=0):
    """(N, 3) points on a bottle's side and top (a cylinder standing on the table at x, y)."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * np.pi, n)
    side = np.c_[x + radius * np.cos(a), y + radius * np.sin(a), rng.uniform(0, height, n)]
    r = radius * np.sqrt(rng.uniform(0, 1, n // 4))
    b = rng.uniform(0, 2 * np.pi, n // 4)
    top = np.c_[x + r * np.cos(b), y + r * np.sin(b), np.full(n // 4, height)]
    return np.r_[side, top]


def test_an_all_nan_scene_cloud_is_refused_naming_the_field(cell):
    """Before (issue #25): the NaN points were dropped, the scene was empty, and a grasp 5 cm
    inside the bottle was planned."""
    E = codes(cell)
    cloud = np.full((5000, 3), np.nan)
    for plan_only in (True, False):
        r = request(cell, [top_grasp(0.5, 0.0, 0.15)], plan_only=plan_only, cloud=cloud)
        assert r.error_code == E.INVALID_ARGUMENT and "scene_cloud" in r.message and "non-finite" in r.message, \
            r.message
        assert r.chosen_index == -1
    assert fake_goals(cell) == []


def test_a_candidate_inside_the_observed_cloud_is_refused(cell):
    """A top grasp whose TCP is 5 cm inside the observed bottle: the hand would close inside it."""
    E = codes(cell)
    cloud = _bottle_cloud()
    for plan_only in (True, False):
        r = request(cell, [top_grasp(0.5, 0.0, 0.15)], plan_only=plan_only, cloud=cloud)
        assert r.error_code == E.IN_COLLISION and r.chosen_index == -1, r.message
    assert fake_goals(cell) == []


def test_a_table_fit_a_millimetre_low_gives_no_clamp_note(cell):
    """Capture's table fit lands ~2 mm either side of the table: every normal goal's message used to
    carry "[clamped: table_height -0.0017 m is below the limit 0 m: using 0 m]" (issue #25). Within
    CLAMP_NOTE_TOLERANCE the executor's own table is used without a note; farther, the note stays."""
    from disco_ros.nodes.executor import CLAMP_NOTE_TOLERANCE

    E = codes(cell)
    for th in (-0.0017, -0.9 * CLAMP_NOTE_TOLERANCE):
        r = request(cell, [top_grasp(0.5, 0.1, 0.05)], plan_only=True, table_height=th)
        assert r.error_code == E.SUCCESS and "clamped" not in r.message, r.message
    r = request(cell, [top_grasp(0.5, 0.1, 0.05)], plan_only=True, table_height=-2 * CLAMP_NOTE_TOLERANCE)
    assert r.error_code == E.SUCCESS and "clamped" in r.message, r.message
    assert fake_goals(cell) == []


def side_grasp(x, y, z, width=0.04):
    """Approach along base +x, fingers closing along base z: the lower finger, the hand and the
    wrist hang below the TCP."""
    from disco_ros import convert
    from disco_ros import runtime as rt

    zt, yt = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    T = np.eye(4)
    T[:3, :3] = np.c_[np.cross(yt, zt), yt, zt]
    T[:3, 3] = [x, y, z]
    g = rt.get_interface("disco_msgs/msg/GraspCandidate")(width=width, score=1.0)
    g.pose.header.frame_id = "panda_link0"
    g.pose.pose = convert.matrix_to_pose(T)
    return g


def test_a_lower_request_table_cannot_loosen_the_executors_table(cell):
    """A request table_height 30 cm below the executor's own table (parameter 0.0), empty scene
    cloud: with the request's table this side grasp at z = 3 cm plans (the hand and wrist 1-4 cm
    into the real table, checked offline); the executor keeps its own table, says it clamped the
    request, and nothing below the table is planned or sent."""
    from disco_core.kinematics import CollisionChecker, PandaKinematics
    from disco_ros.nodes.executor import msg_to_arrays

    E = codes(cell)
    kin = PandaKinematics()
    cc = CollisionChecker(kin, margin=0.0)
    for plan_only in (True, False):
        r = request(cell, [side_grasp(0.5, 0.0, 0.03)], plan_only=plan_only, table_height=-0.3)
        assert "clamped" in r.message and "table_height -0.3" in r.message, r.message
        if r.error_code == E.SUCCESS:     # only if some plan keeps clear of the executor's table
            _, q, _, _ = msg_to_arrays(r.trajectory)
            assert not [h for qq in q for h in cc.check(qq, 0.06, cloud=False) if "table" in h]
        else:
            assert r.error_code == E.IN_COLLISION and "table" in r.message, r.message
    assert fake_goals(cell) == []
    # a higher request table is taken as it is (tighter): a top grasp 4 cm above z = 0 is refused
    # against a table at 5 cm
    r = request(cell, [top_grasp(0.5, 0.0, 0.04)], plan_only=True, table_height=0.05)
    assert r.error_code != E.SUCCESS and "clamped" not in r.message, r.message


def test_execute_holds_object_and_respects_limits(cell):
    from disco_core.kinematics import PandaKinematics, SafetyLimits, check_trajectory

    E = codes(cell)
    r = request(cell, [top_grasp(0.5, -0.1, 0.05)])
    assert r.error_code == E.SUCCESS, r.message
    assert r.lifted and abs(r.gripper_width - 0.03) < 2e-3
    goals = fake_goals(cell)
    kinds = [g["kind"] for g in goals]
    assert kinds == ["gripper", "fjt", "gripper", "fjt"], kinds
    assert goals[0]["position"] >= 0.02 and goals[2]["position"] == 0.0 and goals[2]["max_effort"] == 70.0
    kin = PandaKinematics(with_geometry=False)
    lim = SafetyLimits.for_panda(kin)
    for g in (goals[1], goals[3]):
        q = np.array(g["positions"])
        t = np.array(g["t"])
        assert check_trajectory(t, q, np.array(g["velocities"]), None, lim, kin.fk) == []
    # the lift goes straight up from the grasp
    a, b = kin.fk(np.array(goals[3]["positions"][0])), kin.fk(np.array(goals[3]["positions"][-1]))
    assert np.allclose(b[:3, 3] - a[:3, 3], [0, 0, 0.10], atol=2e-3)


def test_nothing_held_and_failing_arm_open_the_gripper(cell):
    E = codes(cell)
    cell.kill("fake")
    cell.fake_log.unlink(missing_ok=True)
    cell.start_fake("--object-width", "0.0")
    time.sleep(2.0)
    assert wait_for(lambda: request(cell, [top_grasp(0.55, 0.0, 0.05)]).error_code == E.GRASP_NOT_HELD, 60, 1.0)
    goals = fake_goals(cell)
    assert goals[-1]["kind"] == "gripper" and goals[-1]["position"] >= 0.0395      # opened again
    cell.kill("fake")
    cell.fake_log.unlink(missing_ok=True)
    cell.start_fake("--arm-fail")
    time.sleep(2.0)
    r = wait_for(lambda: (lambda x: x if x.error_code == E.EXECUTION_FAILED else None)(
        request(cell, [top_grasp(0.5, 0.05, 0.06)])), 60, 1.0)
    assert r and "path tolerance" in r.message and not r.lifted
    goals = fake_goals(cell)
    assert [g["kind"] for g in goals][-3:] == ["gripper", "fjt", "gripper"]
    assert goals[-1]["position"] >= 0.0395


def test_execute_right_after_plan_only_runs_that_plan(cell):
    """plan_only keeps its plan: executing the same first candidate from the same state sends
    that plan without planning again; another candidate is planned afresh."""
    E = codes(cell)
    cell.kill("fake")                            # a well-behaved arm again (the test before broke it)
    cell.fake_log.unlink(missing_ok=True)
    cell.start_fake("--object-width", "0.03")
    time.sleep(2.0)
    a, b = top_grasp(0.5, 0.1, 0.05), top_grasp(0.45, -0.1, 0.05)
    p = request(cell, [a], plan_only=True)
    assert p.error_code == E.SUCCESS, p.message
    r = request(cell, [top_grasp(0.5, 0.1, 0.05)])
    assert r.error_code == E.SUCCESS, r.message
    assert "preceding plan_only" in r.message
    sent = fake_goals(cell)[-3]                 # gripper open, approach, close, lift: the approach
    assert np.allclose(np.array(sent["positions"]), [list(pt.positions) for pt in p.trajectory.points[:len(sent["positions"])]])
    p = request(cell, [a], plan_only=True)
    assert p.error_code == E.SUCCESS, p.message
    r = request(cell, [b])
    assert r.error_code == E.SUCCESS, r.message
    assert "preceding plan_only" not in r.message
