"""The console's pure parts: per-stage progress from the action's feedback, the result in words,
the bounded history, the banners, and the markers projected onto a camera image."""
import numpy as np
import pytest

from disco_ros.console.bounds import RateGate
from disco_ros.console.state import ConsoleState, stage_marks
from disco_ros.console.views import StaticFrames, box_edges, marker_scene, project_scene

NAMES = {0: "SUCCESS", 5: "CANCELLED", 20: "NO_SUCH_OBJECT"}


def test_stage_marks_follow_the_feedback_and_the_outcome():
    assert stage_marks("sample", True) == {"capture": "done", "reason": "done", "sample": "running",
                                           "select": "pending", "execute": "pending"}
    assert stage_marks("select", False, "failed")["select"] == "failed"
    assert stage_marks("select", False, "done") == {"capture": "done", "reason": "done", "sample": "done",
                                                    "select": "done", "execute": "skipped"}


def test_goal_progress_result_in_words_and_history():
    s = ConsoleState(error_name=lambda c: NAMES.get(c, str(c)), history_size=2)
    gid = s.goal_started("hand me the <b>mug</b>", execute=True)
    assert s.goal_running()
    s.goal_feedback(gid, "reason", "1 object", 0.2)
    s.goal_feedback(gid, "capture", "", 0.1)          # late, older stage: the bar never moves back
    g = s.snapshot()["goal"]
    assert g["stage"] == "reason" and g["stages"]["reason"] == "running" and g["reached"] == {"reason": 0.2,
                                                                                              "capture": 0.1}
    v = s.version
    s.goal_finished(gid, False, 20, "no mug")
    s.goal_feedback(gid, "sample", "", 0.5)           # after the result: recorded, the marks stay
    snap = s.snapshot()
    assert s.version > v and not snap["goal"]["running"]
    assert snap["goal"]["result"] == {"success": False, "code": 20, "error": "NO_SUCH_OBJECT", "message": "no mug"}
    assert snap["goal"]["stages"]["reason"] == "failed" and "sample" in snap["goal"]["reached"]
    assert snap["history"][0]["instruction"] == "hand me the <b>mug</b>"   # kept as text; the page escapes
    for i in range(3):
        s.goal_finished(s.goal_started(f"g{i}", False), True, 0, "ok")
    assert [h["instruction"] for h in s.snapshot()["history"]] == ["g2", "g1"]


def test_banners_for_missing_nodes_and_a_busy_cell():
    s = ConsoleState()
    assert s.snapshot()["banners"] == []
    s.set_missing(["grasp_sampler"])
    s.set_status("sample", "pick up the bottle", 0, "")
    texts = [b["text"] for b in s.snapshot()["banners"]]
    assert "grasp_sampler" in texts[0] and texts[1].startswith("cell busy") and "pick up the bottle" in texts[1]
    s.set_missing([])
    s.set_status("done", "", 0, "")
    assert s.snapshot()["banners"] == []


def test_wait_change_returns_at_a_change_or_the_timeout():
    s = ConsoleState()
    assert not s.wait_change(s.version, 0.05)
    s.set_notice("x")
    assert s.wait_change(0, 0.0)


def test_rate_gate_drops_what_comes_too_soon():
    t = [0.0]
    g = RateGate(2.0, clock=lambda: t[0])
    assert g.pass_("a") and not g.pass_("a") and g.pass_("b")
    t[0] = 0.51
    assert g.pass_("a")
    assert all(RateGate(0).pass_() for _ in range(5))


class _P:
    def __init__(self, x, y, z):
        self.x, self.y, self.z = x, y, z


class _M:
    def __init__(self, ns, typ, points=(), action=0, mid=0, text="", pos=(0, 0, 0), scale=(0, 0, 0)):
        from geometry_msgs.msg import Pose, Vector3

        self.ns, self.type, self.action, self.id, self.text = ns, typ, action, mid, text
        self.points = [_P(*p) for p in points]
        self.pose = Pose()
        self.pose.position.x, self.pose.position.y, self.pose.position.z = pos
        self.pose.orientation.w = 1.0
        self.scale = Vector3(x=float(scale[0]), y=float(scale[1]), z=float(scale[2]))


def test_markers_projected_onto_a_camera_image():
    # a camera 1 m above the origin looking straight down (optical z = -base z)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[2, 3] = 1.0
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    markers = [_M("old", 2), _M("", 0, action=3),          # DELETEALL clears what came before
               _M("keyframes", 2, pos=(0.1, 0, 0)), _M("keyframe_labels", 9, text="0: handle", pos=(0.1, 0, 0.03)),
               _M("chosen", 5, points=[(0, 0, 0), (0.1, 0, 0), (0, 0, 2.0), (0, 0.1, 2.0)]),   # 2nd: behind it
               _M("target", 1, pos=(0, 0, 0.05), scale=(0.1, 0.1, 0.1))]
    scene = marker_scene(markers)
    ov = project_scene(scene, K, T, 640, 480)
    assert ov["keyframes"] == [{"x": 370.0, "y": 240.0, "label": "0: handle"}]
    assert ov["chosen"] == [[320.0, 240.0, 370.0, 240.0]]
    assert len(ov["target"]) == 12 and box_edges(np.eye(4), (1, 2, 3)).shape == (12, 2, 3)


def test_static_frames_chain_to_the_base():
    from geometry_msgs.msg import TransformStamped

    def tf(parent, child, x):
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.transform.translation.x, t.transform.rotation.w = x, 1.0
        return t

    f = StaticFrames()
    f.add([tf("panda_link0", "cam_link", 1.0), tf("cam_link", "cam_optical", 0.5)])
    assert f.lookup("panda_link0", "cam_optical")[0, 3] == pytest.approx(1.5)
    assert f.lookup("panda_link0", "unknown") is None
