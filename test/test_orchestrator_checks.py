"""The orchestrator's own checks, against stand-in stage services (no simulator, no model).

The real orchestrator runs as its own process; this test process serves /capture/capture,
/keyframe_reasoner/reason, /grasp_sampler/sample_grasps and /executor/execute_grasp with canned
answers, so each check is driven exactly:

- a reasoner that names an excluded object as the target is refused (a second check behind the
  reasoner), and nothing reaches the executor;
- grasps that would close on an excluded object are never handed to the executor;
- an over-long instruction is INVALID_ARGUMENT naming the field;
- a seed near 2^63 reaches the sampler as a valid int64 on every round;
- the stronger-pull round is skipped when the candidates near the keyframe were all planned and
  infeasible (far_round_min_near_infeasible of them within far_round_near_radius), and still run
  when they were few or farther out.
"""
import threading

import numpy as np
import pytest
import rclpy.node

from conftest import start_node_process

MUG, BOTTLE = 0, 1


def _objects():
    from disco_msgs.msg import Object

    from disco_ros import convert

    out = []
    rng = np.random.default_rng(0)
    for i, (label, xy) in enumerate([("mug", (0.5, 0.0)), ("bottle", (0.5, 0.2))]):
        pts = rng.normal([*xy, 0.05], 0.01, (80, 3))
        o = Object(id=i, label=label, color="red", num_points=80, cloud=convert.cloud_to_msg(pts))
        o.centroid = convert.array_to_point(pts.mean(0))
        out.append(o)
    return out


class Stages(rclpy.node.Node):
    """Canned stage services; `self.reason_target` and `self.grasp_on` steer the answers."""

    def __init__(self):
        from disco_msgs.msg import ErrorCode, GraspArray, GraspCandidate, Keyframe
        from disco_msgs.srv import Capture, ExecuteGrasp, ReasonKeyframes, SampleGrasps
        from rclpy.callback_groups import ReentrantCallbackGroup

        from disco_ros import convert

        super().__init__("stand_in_stages")
        g = ReentrantCallbackGroup()
        self.reason_target, self.grasp_on = MUG, MUG
        self.executed, self.seeds = [], []
        # None: one grasp on `grasp_on`. (n_near, far_first, dev): n_near distinct grasps `dev` m from
        # the keyframe that the executor finds infeasible, and one 8 cm away that it finds feasible,
        # ranked first when far_first (then the near ones are planned in a request of their own)
        self.near_case = None
        self.nan_keyframe = False      # the reasoner answers SUCCESS with a NaN keyframe height
        objs = _objects()

        def capture(req, res):
            res.error_code = ErrorCode.SUCCESS
            res.snapshot.objects.objects = objs
            res.snapshot.header.frame_id = "panda_link0"
            return res

        def reason(req, res):
            res.error_code = ErrorCode.SUCCESS
            res.target = objs[self.reason_target]
            kf = Keyframe(part="body", axis_mask=[True, True, True])
            kf.header.frame_id = "panda_link0"
            kf.position = objs[self.reason_target].centroid
            res.keyframes = [kf]
            res.excluded_ids, res.excluded_reasons = [MUG], ["the instruction excludes the mug"]
            if self.nan_keyframe:
                kf.position = type(kf.position)(x=kf.position.x, y=kf.position.y, z=float("nan"))   # a copy
            return res

        def grasp(xyz, dev=0.0, score=1.0):
            T = np.eye(4)
            T[:3, :3] = np.diag([1.0, -1.0, -1.0])       # straight down
            T[:3, 3] = xyz
            gc = GraspCandidate(width=0.04, score=score, keyframe_deviation=dev, part="body")
            gc.pose.header.frame_id = "panda_link0"
            gc.pose.pose = convert.matrix_to_pose(T)
            return gc

        def sample(req, res):
            self.seeds.append(int(req.seed))
            c = objs[self.grasp_on].centroid
            if self.near_case is None:
                gs = [grasp([c.x, c.y, c.z])]
            else:
                n_near, far_first, dev = self.near_case
                gs = [grasp([c.x - 0.03 + 0.015 * i, c.y, c.z], dev, 0.0 if far_first else 1.0) for i in range(n_near)]
                gs.append(grasp([c.x, c.y + 0.03, c.z], 0.08, 1.0))
            res.grasps = GraspArray(grasps=gs)
            res.grasps.header.frame_id = "panda_link0"
            res.error_code = ErrorCode.SUCCESS
            return res

        def execute(req, res):
            self.executed.append(len(req.candidates.grasps))
            ok = [i for i, c in enumerate(req.candidates.grasps)   # near_case: those within 5 cm are infeasible
                  if self.near_case is None or c.keyframe_deviation > 0.05]
            if not ok:
                res.error_code, res.chosen_index = ErrorCode.IN_COLLISION, -1
                res.message = f"none of {len(req.candidates.grasps)} candidates is feasible"
                return res
            res.error_code, res.chosen_index = ErrorCode.SUCCESS, ok[0]
            res.chosen = req.candidates.grasps[ok[0]]
            return res

        for typ, name, cb in ((Capture, "/capture/capture", capture), (ReasonKeyframes, "/keyframe_reasoner/reason", reason),
                              (SampleGrasps, "/grasp_sampler/sample_grasps", sample),
                              (ExecuteGrasp, "/executor/execute_grasp", execute)):
            self.create_service(typ, name, cb, callback_group=g)


@pytest.fixture(scope="module")
def cell(ros_domain):
    from disco_msgs.srv import LanguageGrasp

    from disco_ros import runtime as rt

    orch = start_node_process("disco_ros.nodes.orchestrator", "-p", "max_sample_rounds:=2",
                              "-p", "gamma_escalation:=[1.0]", "-p", "gamma_relaxation:=[0.001]",
                              "-p", "far_round_min_near_infeasible:=4", "-p", "far_round_near_radius:=0.02",
                              name="orchestrator")
    rt.init(args=[])
    stages = Stages()
    threading.Thread(target=rt.spin, args=(stages,), daemon=True).start()
    client = stages.create_client(LanguageGrasp, "/disco/language_grasp")
    assert client.wait_for_service(timeout_sec=60), orch.output()

    def goal(instruction="anything but the mug", seed=0):
        r = rt.call_service(client, LanguageGrasp.Request(instruction=instruction, execute=True, seed=seed),
                            timeout_sec=60)
        assert not (r.success and rt.non_finite_fields(r)), rt.non_finite_fields(r)   # no NaN says SUCCESS
        return r

    yield stages, goal, orch
    stages.destroy_node()
    rt.shutdown()
    orch.stop()


def test_a_target_the_instruction_excludes_is_refused(cell):
    from disco_msgs.msg import ErrorCode

    stages, goal, _ = cell
    stages.reason_target, stages.grasp_on = MUG, BOTTLE
    stages.executed.clear()
    r = goal()
    assert r.error_code == ErrorCode.NO_SUCH_OBJECT and "excludes" in r.message, r.message
    assert stages.executed == []


def test_grasps_on_an_excluded_object_never_reach_the_executor(cell):
    from disco_msgs.msg import ErrorCode

    stages, goal, _ = cell
    stages.reason_target, stages.grasp_on = BOTTLE, MUG   # target allowed, but the grasp closes on the mug
    stages.executed.clear()
    r = goal()
    assert r.error_code == ErrorCode.NO_VALID_GRASP and "excluded object" in r.message, r.message
    assert stages.executed == []
    stages.grasp_on = BOTTLE                              # the same goal, grasping the bottle: executed
    r = goal()
    assert r.success and stages.executed, r.message


def test_a_stage_success_with_a_nan_in_it_ends_the_goal_naming_the_field(cell):
    """A reasoner that says SUCCESS with a NaN keyframe (issue #25: table height NaN) never
    reaches sampling: INVALID_KEYFRAME naming keyframes[0].position.z."""
    from disco_msgs.msg import ErrorCode

    stages, goal, _ = cell
    stages.reason_target, stages.grasp_on = BOTTLE, BOTTLE
    stages.nan_keyframe = True
    stages.executed.clear()
    try:
        r = goal("pick up the bottle")
    finally:
        stages.nan_keyframe = False
    assert r.error_code == ErrorCode.INVALID_KEYFRAME and "keyframes[0].position.z" in r.message, r.message
    assert stages.executed == []


def test_an_over_long_instruction_is_invalid_argument_naming_the_field(cell):
    from disco_msgs.msg import ErrorCode

    _, goal, orch = cell
    r = goal("pick up the bottle " * 200)
    assert r.error_code == ErrorCode.INVALID_ARGUMENT and r.message.startswith("instruction:"), r.message
    r = goal("pick up the bottle\n[ERROR] [orchestrator]: forged line\x1b[2J")
    assert "\x1b" not in orch.output() and "\n[ERROR] [orchestrator]: forged" not in orch.output()


def test_a_seed_near_int64_max_is_valid_on_every_round(cell):
    stages, goal, _ = cell
    stages.reason_target, stages.grasp_on = BOTTLE, MUG   # infeasible: forces a second round
    stages.seeds.clear()
    goal(seed=2**63 - 1)
    assert len(stages.seeds) == 2 and all(0 <= s < 2**63 for s in stages.seeds), stages.seeds




def _near_case_goal(cell, near_case):
    """One goal on the bottle whose sampler answers `Stages.near_case`: (result, stages, orch)."""
    stages, goal, orch = cell
    stages.reason_target, stages.grasp_on = BOTTLE, BOTTLE
    stages.near_case = near_case
    stages.seeds.clear()
    stages.executed.clear()
    try:
        r = goal()
    finally:
        stages.near_case = None
    assert r.success, r.message
    return r, stages, orch


@pytest.mark.parametrize("far_first", [False, True], ids=["near-ranked-first", "near-planned-after"])
def test_the_far_round_is_skipped_when_the_candidates_near_the_keyframe_were_all_infeasible(cell, far_first):
    """8 distinct candidates 1 cm from the keyframe (within far_round_near_radius 2 cm), all
    infeasible, and a feasible one 8 cm away: one round, the far grasp kept (planned either before
    them or after them, in their own request)."""
    r, stages, orch = _near_case_goal(cell, (8, far_first, 0.01))
    assert len(stages.seeds) == 1, (stages.seeds, orch.output()[-2000:])
    assert abs(r.chosen.keyframe_deviation - 0.08) < 1e-9
    # planned: all 9 (near first), or the far one first and then the 8 near ones alone; then executed
    assert stages.executed == ([9, 8, 9] if far_first else [9, 9]), stages.executed
    assert "near keyframe infeasible: 8 candidates within 2.0 cm" in orch.output()


@pytest.mark.parametrize("n_near, dev", [(2, 0.01), (8, 0.03)], ids=["few-near", "many-beyond-the-radius"])
def test_the_far_round_still_runs_when_few_candidates_were_near_the_keyframe(cell, n_near, dev):
    """2 infeasible candidates 1 cm away (fewer than far_round_min_near_infeasible 4), or 8 of them
    3 cm away (within the 5 cm tolerance, beyond the 2 cm radius: the bottle's case, where the
    stronger pull's samples land closer than any tried): a second round is sampled."""
    r, stages, orch = _near_case_goal(cell, (n_near, False, dev))
    assert len(stages.seeds) == 2, (stages.seeds, orch.output()[-2000:])


def test_the_stage_times_name_every_stage_call_of_the_rounds(cell):
    """One select per round (selection and its plan), one more for the candidates within the
    tolerance planned alone, a sample per round; execute last."""
    r, _, _ = _near_case_goal(cell, (8, True, 0.01))          # one round, the near ones planned after
    assert [t.stage for t in r.stage_times] == ["capture", "reason", "sample", "select", "select", "execute"]
    r, _, _ = _near_case_goal(cell, (2, False, 0.01))         # two rounds (max_sample_rounds 2)
    assert [t.stage for t in r.stage_times] == ["capture", "reason", "sample", "select", "sample", "select",
                                                "execute"]
    assert all(t.seconds >= 0.0 for t in r.stage_times)
