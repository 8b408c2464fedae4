"""The orchestrator's own checks, against stand-in stage services (no simulator, no model).

The real orchestrator runs as its own process; this test process serves /capture/capture,
/keyframe_reasoner/reason, /grasp_sampler/sample_grasps and /executor/execute_grasp with canned
answers, so each check is driven exactly:

- a reasoner that names an excluded object as the target is refused (a second check behind the
  reasoner), and nothing reaches the executor;
- grasps that would close on an excluded object are never handed to the executor;
- an over-long instruction is INVALID_ARGUMENT naming the field;
- a seed near 2^63 reaches the sampler as a valid int64 on every round.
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
            return res

        def sample(req, res):
            self.seeds.append(int(req.seed))
            c = objs[self.grasp_on].centroid
            T = np.eye(4)
            T[:3, :3] = np.diag([1.0, -1.0, -1.0])       # straight down
            T[:3, 3] = [c.x, c.y, c.z]
            gc = GraspCandidate(width=0.04, score=1.0, keyframe_deviation=0.0, part="body")
            gc.pose.header.frame_id = "panda_link0"
            gc.pose.pose = convert.matrix_to_pose(T)
            res.grasps = GraspArray(grasps=[gc])
            res.grasps.header.frame_id = "panda_link0"
            res.error_code = ErrorCode.SUCCESS
            return res

        def execute(req, res):
            self.executed.append(len(req.candidates.grasps))
            res.error_code, res.chosen_index = ErrorCode.SUCCESS, 0
            res.chosen = req.candidates.grasps[0]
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
                              name="orchestrator")
    rt.init(args=[])
    stages = Stages()
    threading.Thread(target=rt.spin, args=(stages,), daemon=True).start()
    client = stages.create_client(LanguageGrasp, "/disco/language_grasp")
    assert client.wait_for_service(timeout_sec=60), orch.output()

    def goal(instruction="anything but the mug", seed=0):
        return rt.call_service(client, LanguageGrasp.Request(instruction=instruction, execute=True, seed=seed),
                               timeout_sec=60)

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
