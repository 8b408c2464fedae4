"""The simulator at rest (issue #14): when nothing moves and no input changes, sim_bridge stops
calling mj_step and only advances the time; everything it publishes keeps its rate and stamps, a
command, a new force or a scene reset brings the full physics back at once, and a body that
moves is never frozen. Also: the cameras' reused renders give the same frames, bit for bit.

A new scene (start-up, reset) goes live already at rest. The detector is tested on its own (synthetic and MuJoCo states), the loop in-process on a real
SimBridge node whose physics thread is stopped so that each loop (`SimBridge.tick`) is driven by
the test: no timing is asserted anywhere."""
import json

import mujoco
import numpy as np
import pytest

from sim_bridge.controller import RestDetector, validate_trajectory
from sim_bridge.scene import SceneSpec, make_scene

SUB = 5          # mj_steps per loop, as in sim_bridge.node
DT = SUB * 0.002


def _inputs(scene):
    return np.concatenate([scene.data.ctrl, scene.model.actuator_forcerange.ravel()])


# ------------------------------------------------------------------ the detector on its own
def test_rocking_in_place_counts_as_rest_but_creep_and_swing_do_not():
    rng = np.random.default_rng(0)
    inputs = np.zeros(3)

    def run(motion, seconds=8.0):
        det, rested = RestDetector(), []
        for k in range(int(seconds / DT)):
            rested.append(det.update(inputs, motion(k * DT), DT))
        return rested

    base = np.array([0.5, 0.1, 0.02, 1.0, 0.0, 0.0, 0.0])
    rocking = lambda t: base + rng.normal(0, 5e-6, 7)                              # noqa: E731
    creep = lambda t: base + np.r_[2e-5 * t, np.zeros(6)] + rng.normal(0, 5e-6, 7)  # 20 um/s
    swing = lambda t: base + np.r_[1e-4 * np.sin(2 * np.pi * 0.3 * t), np.zeros(6)]  # noqa: E731
    assert any(run(rocking)[:int(2.5 / DT)])
    assert not any(run(creep))
    assert not any(run(swing))


def test_new_inputs_end_the_rest_at_once():
    det, q = RestDetector(), np.zeros(4)
    for _ in range(int(1.5 / DT)):
        det.update(np.ones(2), q, DT)
    assert det.resting and det.same_inputs(np.ones(2))
    assert not det.same_inputs(np.array([1.0, 1.0 + 1e-12]))
    assert not det.update(np.array([1.0, 2.0]), q, DT) and not det.resting


def test_a_falling_object_is_stepped_until_it_rests_and_the_frozen_state_stays_true():
    """Twin scenes: A always steps, B goes through RestDetector.advance. A mug dropped from 3 cm
    must be stepped (bit-identical to A) while it falls and bounces; once B rests, B's frozen
    state stays within A's rocking; an arm command wakes B in the same loop, and the arm moves
    the same in both."""
    spec = SceneSpec.from_json(json.dumps({"families": ["mug"], "num_objects": 1}))
    A, B = make_scene(3, spec), make_scene(3, spec)
    for s in (A, B):
        adr = s.model.jnt_qposadr[s.model.body_jntadr[s.obj_body[s.objects[0].id]]]
        s.data.qpos[adr + 2] += 0.03
        mujoco.mj_forward(s.model, s.data)
    det = RestDetector()
    first_skip, max_diff = None, 0.0
    for k in range(int(4.0 / DT)):
        z_before = A.data.qpos[adr + 2]
        for _ in range(SUB):
            mujoco.mj_step(A.model, A.data)
        stepped = det.advance(B.model, B.data, _inputs(B), SUB)
        assert B.data.time == pytest.approx(A.data.time, abs=1e-12)
        if abs(A.data.qpos[adr + 2] - z_before) > 1e-5:   # the mug moved in this loop
            assert stepped, f"loop {k}: the mug moved {A.data.qpos[adr + 2] - z_before:.2e} m, B froze it"
        if not stepped and first_skip is None:
            first_skip = k
        if first_skip is None:
            assert np.array_equal(A.data.qpos, B.data.qpos)
        max_diff = max(max_diff, float(np.max(np.abs(A.data.qpos - B.data.qpos))))
    assert first_skip is not None and first_skip * DT > 0.2, "never at rest, or at rest while falling"
    assert max_diff < 1e-4
    assert abs(B.data.qpos[adr + 2] - A.data.qpos[adr + 2]) < 2e-5   # on the table, like A
    # an arm command: B steps again in the very first loop, and tracks like A
    for s in (A, B):
        s.data.ctrl[s.arm_act[0]] += 0.2
    woke = det.advance(B.model, B.data, _inputs(B), SUB)
    for _ in range(SUB):
        mujoco.mj_step(A.model, A.data)
    assert woke
    for _ in range(int(1.0 / DT)):
        for _ in range(SUB):
            mujoco.mj_step(A.model, A.data)
        assert det.advance(B.model, B.data, _inputs(B), SUB) or det.resting
    assert np.max(np.abs(A.arm_q() - B.arm_q())) < 1e-6
    assert abs(B.arm_q()[0] - A.arm_q()[0]) < 1e-6 and abs(A.arm_q()[0] - B.data.ctrl[B.arm_act[0]]) < 0.01


def test_reused_renders_give_the_same_frame_bit_for_bit():
    s = make_scene(5, SceneSpec.from_json(json.dumps({"families": ["mug", "fork"], "num_objects": 2})))
    renders = {}
    s.render_rgbd("front", noise=True, renders=renders)
    state = s.rng.bit_generator.state
    reused = s.render_rgbd("front", noise=True, renders=renders)
    s.rng.bit_generator.state = state
    fresh = s.render_rgbd("front", noise=True)
    assert np.array_equal(reused.rgb, fresh.rgb) and np.array_equal(reused.depth_mm, fresh.depth_mm)
    again = s.render_rgbd("front", noise=True, renders=renders)
    assert not np.array_equal(again.depth_mm, reused.depth_mm)     # fresh noise for every frame
    assert np.array_equal(s.render_rgbd("front", noise=False, renders=renders).depth_mm,
                          s.render_rgbd("front", noise=False).depth_mm)


# ------------------------------------------------------------------ the node's loop, in-process
@pytest.fixture()
def sim(ros_domain):
    from disco_ros import runtime as rt

    rt.init(args=["--ros-args", "-p", "camera_rate:=0.0", "-p", "seed:=7",
                  "-p", 'scene_spec:="{families: [mug, bottle], num_objects: 2}"'])
    from sim_bridge.node import SimBridge

    node = SimBridge()
    node.running = False          # the test drives the loop: one node.tick() per loop
    node.physics.join()
    try:
        yield node
    finally:
        node.destroy_node()
        rt.shutdown()


def _until_rest(node, max_loops=600):
    ticks = []
    for _ in range(max_loops):
        ticks.append(node.tick())
        if not ticks[-1].stepped:
            return ticks
    raise AssertionError(f"no loop at rest in {max_loops} loops")


def _check_cadence(node, ticks):
    js = [k for k in ticks if k.joint_states is not None]
    clock = [k for k in ticks if k.clock is not None]
    for k in js:
        st = k.joint_states.header.stamp
        assert st.sec * 10**9 + st.nanosec == k.stamp_ns
    for k in clock:
        assert k.clock.clock.sec * 10**9 + k.clock.clock.nanosec == k.stamp_ns
    assert set(np.diff([k.stamp_ns for k in ticks])) == {int(DT * 1e9)}        # sim time as stepping
    assert set(np.diff([k.stamp_ns for k in js])) == {node.js_period_ns}
    assert set(np.diff([k.stamp_ns for k in clock])) == {node.clock_period_ns}
    assert set(np.diff([k.stamp_ns for k in ticks if k.tf is not None])) == {node.tf_period_ns}
    return js


def test_at_rest_the_loop_keeps_every_rate_and_stamp_without_stepping(sim):
    """The scene went live at rest (settled in _build): no loop steps, yet every message keeps
    its rate and stamps; a command steps again, and so does the clock's cadence."""
    version = sim.state_version
    rest = [sim.tick() for _ in range(300)]
    assert not any(k.stepped for k in rest) and sim.state_version == version
    js = _check_cadence(sim, rest)
    assert len(js) == 150
    q = [np.asarray(k.joint_states.position) for k in js]
    assert all(np.array_equal(q[0], x) for x in q)        # the rest state, reported as it is
    with sim.lock:
        sim.grip_target = 0.05
    busy = _until_rest(sim)
    assert len(busy) > 50 and all(k.stepped for k in busy[:-1])
    again = [sim.tick() for _ in range(50)]
    _check_cadence(sim, rest + busy + again)
    assert not any(k.stepped for k in again)


def test_a_trajectory_a_gripper_goal_a_new_force_wake_the_physics_and_a_reset_starts_at_rest(sim):
    assert not sim.tick().stepped
    # a trajectory (cubic, to rest at its end like the executor's), set the way execute_trajectory sets it
    q0 = sim.scene.arm_q()
    target = q0 + np.array([0.2, -0.1, 0.1, 0.1, 0.0, 0.1, 0.2])
    traj, err = validate_trajectory(list(sim.scene.desc.arm_joints), [2.0], [target], [np.zeros(7)], q0,
                                    sim.scene.desc.arm_joints)
    assert traj is not None, err
    with sim.lock:
        sim.traj, sim.traj_t0 = traj, sim.data.time
    ticks = [sim.tick() for _ in range(int(2.5 / DT))]
    assert all(k.stepped for k in ticks[:int(2.0 / DT)])
    assert np.max(np.abs(sim.scene.arm_q() - target)) < 1e-3   # moved 0.1-0.2 rad per joint
    after = _until_rest(sim)
    assert np.max(np.abs(sim.scene.arm_q() - target)) < 1e-3   # moved 0.1-0.2 rad per joint
    _check_cadence(sim, ticks + after)
    # a gripper goal
    with sim.lock:
        sim.grip_target = 0.02
    assert sim.tick().stepped
    _until_rest(sim)
    assert sim.scene.gripper_width() == pytest.approx(0.02, abs=2e-3)
    # a new force only (same opening)
    with sim.lock:
        sim.model.actuator_forcerange[sim.scene.grip_act] = (-30.0, 30.0)
    assert sim.tick().stepped
    _until_rest(sim)
    # a scene reset: the new scene steps from its first loop, /clock runs on forward
    last = sim.tick().stamp_ns
    from disco_msgs.srv import ResetScene

    res = sim.on_reset(ResetScene.Request(seed=9, scene_spec=""), ResetScene.Response())
    assert res.success, res.message
    assert sim.rest.resting            # the reset answered with the new scene settled to rest
    ticks = [sim.tick() for _ in range(20)]
    k = ticks[0]
    assert k.joint_states is not None and k.clock is not None and k.stamp_ns == last + 1_000_000 + int(DT * 1e9)
    assert not any(t.stepped for t in ticks)
    _check_cadence(sim, ticks)
