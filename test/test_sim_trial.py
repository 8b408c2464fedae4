"""Grasp-trial physics: scripted grasps lift, heavy objects don't slip, failures are detected."""
import dataclasses

import mujoco
import numpy as np
import pytest

from sim_bridge.objects import make_object
from sim_bridge.trial import GraspTrialRunner, handle_grasp, top_grasp, warning_names


def _ok(r):
    assert not r.warnings, f"MuJoCo warnings: {r.warnings}"
    return r


def test_top_grasp_lifts_every_bottle_in_20_seeds():
    for seed in range(20):
        obj = make_object("bottle", np.random.default_rng(seed))
        T, w = top_grasp(obj)
        r = _ok(GraspTrialRunner(obj).run(T, w, seed))
        assert r.success, (seed, r)
        assert r.lift_height > 0.09 and r.final_height > 0.08
        assert set(r.parts_touched["left"]) <= {"cap", "neck"} and r.parts_touched["left"]
        assert r.parts_touched["right"] and not r.approach_collision
        assert r.approach_displacement < 2e-3   # a clean approach does not push the bottle


@pytest.mark.parametrize("from_side", [True, False])
def test_handle_grasp_lifts_mugs_touching_the_handle(from_side):
    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        obj = make_object("mug", rng)
        obj.pose[:3, :3] = _rz(rng.uniform(-np.pi, np.pi))  # handle at any yaw
        obj.pose[:3, 3] = (0.5, 0.1, 0.0)
        T, w = handle_grasp(obj, from_side)
        r = _ok(GraspTrialRunner(obj).run(T, w, seed))
        assert r.success, (seed, r)
        assert "handle" in r.parts_touched["left"] and "handle" in r.parts_touched["right"]


def test_half_kilo_object_does_not_slip_but_a_heavy_slippery_one_does():
    obj = make_object("can", np.random.default_rng(3))
    T, w = top_grasp(obj)
    held = _ok(GraspTrialRunner(dataclasses.replace(obj, mass=0.5)).run(T, w, 0))
    assert held.success and held.final_height > 0.095, held   # < 5 mm slip through lift + shake
    # 2 fingers x 70 N x mu 0.2 = 28 N < 6 kg x 9.81: must slip out
    heavy = dataclasses.replace(obj, mass=6.0, friction=0.2)
    r = _ok(GraspTrialRunner(heavy).run(T, w, 0))
    assert not r.held and r.final_height < 0.05, r


def test_failures_are_detected_missed_grasp_and_table_collision():
    obj = make_object("box", np.random.default_rng(1))
    runner = GraspTrialRunner(obj)
    T, w = top_grasp(obj)
    miss = T.copy()
    miss[:3, 3] += (0.0, 0.15, 0.0)           # 15 cm beside the object
    r = _ok(runner.run(miss, w, 0))
    assert not r.success and not r.held and abs(r.final_height) < 0.005
    assert not r.parts_touched["left"] and not r.parts_touched["right"]
    low = T.copy()
    low[:3, 3] = (obj.pose[0, 3] + 0.15, obj.pose[1, 3], -0.02)  # fingers into the table
    r = runner.run(low, w, 0)
    assert r.approach_collision and r.collided_with == ["table"] and not r.success


def test_approach_collision_with_another_object():
    a = make_object("bottle", np.random.default_rng(2), obj_id=1)
    b = make_object("box", np.random.default_rng(3), obj_id=2)
    b.pose[:3, 3] = (0.0, 0.20, 0.0)
    T, w = top_grasp(a)
    T[:3, 3] = (0.0, 0.20 - 0.04, b.params["sz"] / 2)   # a finger comes down onto the box
    r = GraspTrialRunner([a, b], target_id=1).run(T, w, 0)
    assert r.approach_collision and "obj2:box" in r.collided_with and not r.success


def test_deterministic_and_reusable_runner():
    objs = [make_object(f, np.random.default_rng(7)) for f in ("mug", "hammer")]
    runners = [GraspTrialRunner(o) for o in objs]
    grasps = [top_grasp(o) for o in objs]
    first = runners[0].run(*grasps[0], seed=4)
    runners[1].run(*grasps[1], seed=4)
    again = runners[0].run(*grasps[0], seed=4)
    assert first.final_height == again.final_height and first.parts_touched == again.parts_touched
    batch = runners[0].run_many(np.stack([grasps[0][0]] * 3), grasps[0][1], seeds=[4, 4, 5])
    assert batch[0].final_height == first.final_height == batch[1].final_height


def test_bad_inputs_raise_clear_errors():
    obj = make_object("can", np.random.default_rng(0))
    runner = GraspTrialRunner(obj)
    with pytest.raises(ValueError, match="T_base_tcp"):
        runner.run(np.full((4, 4), np.nan), 0.05)
    with pytest.raises(ValueError, match="T_base_tcp"):
        runner.run(np.diag([1.0, 1.0, -1.0, 1.0]), 0.05)
    with pytest.raises(ValueError, match="width"):
        runner.run(np.eye(4), -0.01)
    with pytest.raises(ValueError, match="target_id"):
        GraspTrialRunner(obj, target_id=9)
    with pytest.raises(ValueError, match=r"T_base_tcp: need \(N,4,4\)"):
        runner.run_many(np.zeros((2, 3, 3)), 0.05)
    with pytest.raises(ValueError, match="widths: need a scalar or 2 values"):
        runner.run_many(np.stack([np.eye(4)] * 2), [0.05, 0.05, 0.05])
    with pytest.raises(ValueError, match="seeds"):
        runner.run_many(np.stack([np.eye(4)] * 2), 0.05, seeds=[1, 2, 3])
    with pytest.raises(ValueError, match="family"):
        make_object("spoon", np.random.default_rng(0))


def test_warning_check_sees_bad_qvel(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)   # MuJoCo appends the warning to ./MUJOCO_LOG.TXT
    obj = make_object("can", np.random.default_rng(0))
    runner = GraspTrialRunner(obj)
    d = runner.data
    mujoco.mj_resetData(runner.model, d)
    assert warning_names(d) == []
    d.qvel[0] = np.nan
    mujoco.mj_step(runner.model, d)
    assert "mjWARN_BADQVEL" in warning_names(d)


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_early_exit_does_not_change_outcomes():
    obj = make_object("bottle", np.random.default_rng(5))
    runner = GraspTrialRunner(obj)
    T, w = top_grasp(obj)
    rng = np.random.default_rng(0)
    outcomes = set()
    for k in range(8):
        Tk = T.copy()
        Tk[:3, 3] += rng.normal(0, 0.02, 3)
        fast, full = runner.run(Tk, w, k), runner.run(Tk, w, k, early_exit=False)
        assert fast.success == full.success and fast.held == full.held
        assert fast.lift_height == full.lift_height
        outcomes.add(full.success)
    assert outcomes == {True, False}   # the perturbations produce both kinds


# ------------------------------------------------------------------ free space (the paper's protocol)
def _bottom_grasp(obj):
    """From below: TCP z up into the bottle's base, closing across it (y), 1.2 cm above its bottom."""
    from disco_core.geometry import make_transform

    R = np.stack([np.cross([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]), [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], 1)
    return obj.pose @ make_transform(R, np.array([0.0, 0.0, 0.012])), min(0.08, 2 * obj.params["radius"] + 0.01)


def test_free_space_grasp_from_below_holds_where_the_table_forbids_it():
    obj = make_object("bottle", np.random.default_rng(3))
    T, w = _bottom_grasp(obj)
    free = _ok(GraspTrialRunner(obj, free_space=True).run(T, w, seed=0))
    assert free.success and "bottom" in free.parts_touched["left"] and "bottom" in free.parts_touched["right"]
    table = GraspTrialRunner(obj).run(T, w, seed=0)
    assert not table.success and "table" in table.collided_with


def test_free_space_holds_the_object_until_the_fingers_close_then_releases_it():
    obj = make_object("mug", np.random.default_rng(4))
    T, w = top_grasp(obj)
    runner = GraspTrialRunner(obj, free_space=True)
    assert runner.model.ngeom and "table" not in [runner.model.geom(g).name for g in range(runner.model.ngeom)]
    r = _ok(runner.run(T, w, seed=1))
    assert r.success and r.approach_displacement < 2e-3       # held in place while the hand came in
    far = T.copy()
    far[:3, 3] += (0.3, 0.0, 0.0)                             # closes on nothing: the mug is released and falls
    miss = runner.run(far, w, seed=1)
    assert not miss.success and miss.final_height < -0.2
    # the runner is reusable after a release: the next trial starts held again
    assert runner.run(T, w, seed=1).success


def test_free_space_a_hand_that_shoves_the_held_object_fails_though_it_holds_it():
    # From the side, the TCP 3 cm past the bottle's axis: the palm runs into the body. The hold
    # is soft, so the hand shoves the bottle ~3 cm and still closes on it; an object held in
    # space would have stopped the hand, so the trial fails. On the axis it passes.
    from disco_core.geometry import make_transform

    obj = make_object("bottle", np.random.default_rng(3))
    R = np.stack([np.cross([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], 1)
    runner = GraspTrialRunner(obj, free_space=True)
    w = min(0.08, 2 * obj.params["radius"] + 0.01)
    on_axis = _ok(runner.run(obj.pose @ make_transform(R, np.array([0.0, 0.0, 0.08])), w, seed=0))
    assert on_axis.success and on_axis.approach_displacement < 2e-3 and not on_axis.pushed_held_object
    deep = _ok(runner.run(obj.pose @ make_transform(R, np.array([0.03, 0.0, 0.08])), w, seed=0))
    assert deep.held and deep.approach_displacement > 0.01
    assert deep.pushed_held_object and not deep.success
    # on a table the rule does not apply: pushing a resting object is physical there
    assert not GraspTrialRunner(obj).run(obj.pose @ make_transform(R, np.array([0.03, 0.0, 0.08])), w,
                                         seed=0).pushed_held_object


def test_pregrasp_penetration_measures_how_deep_the_open_hand_starts_inside_the_object():
    from disco_core.geometry import make_transform

    obj = make_object("bottle", np.random.default_rng(3))
    R = np.stack([np.cross([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], 1)
    w = min(0.08, 2 * obj.params["radius"] + 0.01)
    placed = GraspTrialRunner(obj, free_space=True, pregrasp_dist=0.0)   # the hand put at the grasp pose
    assert placed.run(obj.pose @ make_transform(R, np.array([0.0, 0.0, 0.08])), w, seed=0).pregrasp_penetration < 1e-3
    deep = obj.pose @ make_transform(R, np.array([0.03, 0.0, 0.08]))      # the palm inside the body
    assert placed.run(deep, w, seed=0).pregrasp_penetration > 0.005
    assert GraspTrialRunner(obj, free_space=True).run(deep, w, seed=0).pregrasp_penetration == 0.0  # 10 cm back


def test_free_space_candidates_come_from_the_whole_sphere():
    from disco_core.grasps.antipodal import antipodal_candidates

    obj = make_object("bottle", np.random.default_rng(5))
    rng = np.random.default_rng(0)
    T_table, _, _ = antipodal_candidates(obj.prims, obj.pose, 60, rng)
    T_free, _, _ = antipodal_candidates(obj.prims, obj.pose, 60, rng, table_z=None, top_bias=0.0)
    assert (T_table[:, 2, 2] < 0.2).all()                     # on a table: never from below
    assert (T_free[:, 2, 2] > 0.5).sum() >= 5                 # free space: some come from below


# ------------------------------------------------------------------ protocols: strict and se3dif
def _can_in_space(**physics):
    obj = make_object("can", np.random.default_rng(3))
    obj.pose[:3, 3] = (0.5, 0.0, 0.3)
    return dataclasses.replace(obj, **physics)


@pytest.mark.parametrize("protocol", ["strict", "se3dif"])
def test_a_good_grasp_passes_and_a_grasp_in_empty_air_fails_under_both_protocols(protocol):
    obj = _can_in_space(mass=0.5)
    T, w = top_grasp(obj)
    runner = GraspTrialRunner(obj, free_space=True, protocol=protocol)
    good = _ok(runner.run(T, w, 0))
    assert good.success and good.parts_touched["left"] == ["body"] and good.parts_touched["right"] == ["body"], good
    air = T.copy()
    air[:3, 3] += (0.0, 0.15, 0.0)           # 15 cm beside the object: the fingers close on nothing
    miss = _ok(runner.run(air, w, 0))
    assert not miss.success and not miss.parts_touched["left"] and not miss.parts_touched["right"], miss


def test_a_grip_that_holds_only_without_gravity_passes_se3dif_and_fails_strict():
    # 2 fingers x 70 N x mu 0.3 = 42 N: less than 6 kg x 9.81 = 59 N (strict: it slides out), more
    # than 6 kg x the se3dif pull's 4.4 m/s^2 peak acceleration = 26 N (its gravity is off)
    obj = _can_in_space(mass=6.0, friction=0.3)
    T, w = top_grasp(obj)
    strict = _ok(GraspTrialRunner(obj, free_space=True, protocol="strict").run(T, w, 0))
    se3dif = _ok(GraspTrialRunner(obj, free_space=True, protocol="se3dif").run(T, w, 0))
    assert not strict.success and not strict.held and strict.final_height < 0.0, strict
    assert se3dif.success and se3dif.final_height > 1.0, se3dif     # came up with the 1.1 m pull
    assert 1.4 < se3dif.sim_time < 1.8                               # ~800 steps of 2 ms


def test_protocol_is_checked_and_the_cli_offers_the_same_ones():
    from disco_cli.eval import PROTOCOLS as CLI_PROTOCOLS
    from sim_bridge.trial import PROTOCOLS

    assert CLI_PROTOCOLS == PROTOCOLS == ("strict", "se3dif")
    obj = _can_in_space()
    with pytest.raises(ValueError, match="protocol: unknown 'isaac'"):
        GraspTrialRunner(obj, free_space=True, protocol="isaac")
    with pytest.raises(ValueError, match="protocol: se3dif is a free-space protocol"):
        GraspTrialRunner(obj, protocol="se3dif")
