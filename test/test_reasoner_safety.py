"""The reasoner against strangers (issue #25): instructions that only forbid name nothing to grasp,
nonsense snapshots are refused where they enter, and no SUCCESS carries a non-finite number or a
keyframe outside the executor's workspace box. Hand-built scenes, and the keyframe_reasoner node's
service fed hand-built snapshots."""
from __future__ import annotations

import math
import os
import threading
from pathlib import Path

import numpy as np
import pytest

from disco_core.reasoning import guards, language
from disco_core.reasoning.offline import OfflineReasoner
from disco_core.reasoning.types import KeyframeOut, ReasonResult, SceneInput, SceneObject

ROOT = Path(__file__).resolve().parents[1]
R = OfflineReasoner(use_embedder=False)


# ---------------------------------------------------------------- synthetic clouds, (N, 3) base frame
def upright(rng, c, r, h, table=0.0, n=600):
    """Points on the wall and top rim band of an upright cylinder of radius r, height h at c=(x, y)."""
    a = rng.uniform(0, 2 * np.pi, n)
    z = table + rng.uniform(0.004, h, n)
    return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), z], 1)


def box(rng, c, size, table=0.0, n=500):
    """Points on the faces of an axis-aligned box standing on the table at c=(x, y)."""
    p = rng.uniform(-0.5, 0.5, (n, 3)) * size
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = np.sign(p[np.arange(n), face]) * np.asarray(size)[face] / 2
    return p + [c[0], c[1], table + size[2] / 2]


def lying(rng, c, yaw, length, width, height, table=0.0, n=800):
    """A tool lying flat: a bar along yaw, wider over its last quarter (the head)."""
    s = rng.uniform(-length / 2, length / 2, n)
    w = np.where(s > length / 4, width, width / 3)
    t = rng.uniform(-1, 1, n) * w / 2
    a, p = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    xy = np.asarray(c) + s[:, None] * a + t[:, None] * p
    return np.column_stack([xy, table + rng.uniform(0.0, height, n)])


def make_object(rng, family, c, table=0.0):
    if family == "mug":
        return upright(rng, c, rng.uniform(0.035, 0.05), rng.uniform(0.08, 0.11), table)
    if family == "bottle":
        return upright(rng, c, rng.uniform(0.03, 0.04), rng.uniform(0.20, 0.26), table)
    if family == "can":
        return upright(rng, c, rng.uniform(0.03, 0.035), rng.uniform(0.10, 0.12), table)
    if family == "box":
        return box(rng, c, rng.uniform([0.06, 0.06, 0.06], [0.10, 0.10, 0.12]), table)
    length = 0.29 if family == "hammer" else 0.18
    return lying(rng, c, rng.uniform(-np.pi, np.pi), length, 0.1 if family == "hammer" else 0.025, 0.025, table)


def mug_and_bottle(table=0.0, mug_dz=0.0):
    """A red mug (#0) and a blue bottle (#1) on the table (on z = 0 when the table is not finite)."""
    rng = np.random.default_rng(0)
    z = table if np.isfinite(table) else 0.0
    return SceneInput([SceneObject(0, make_object(rng, "mug", (0.5, 0.12), z) + [0, 0, mug_dz], None, "mug", "red"),
                       SceneObject(1, make_object(rng, "bottle", (0.5, -0.12), z), None, "bottle", "blue")],
                      table_height=table)


# ---------------------------------------------------------------- prohibitions
# Verbs the reasoner has no list of (wobble, squeeze, nudge, tip, wiggle, bump): the rule is the
# shape of the sentence (a negation over an action, nothing asked for outside it), not its words.
PROHIBITIONS = [
    ("do not touch the mug", 0), ("never pick up the bottle", 1), ("don't grab the red one", 0),
    ("please never squeeze the bottle", 1), ("you must not nudge the red one", 0), ("don't wobble the cup", 0),
    ("never, ever tip over the bottle", 1), ("no wiggling the mug", 0), ("avoid the bottle", 1),
    ("the mug must not be moved", 0), ("the blue flask is not to be bumped", 1),
    ("do not under any circumstances whatsoever pick up the mug", 0),   # longer than a 7-word scope
    ("I don't want the bottle", 1), ("Do NOT lift the mug!", 0),
]


@pytest.mark.parametrize("text,forbidden", PROHIBITIONS)
def test_an_instruction_that_only_forbids_names_nothing_to_grasp(text, forbidden):
    r = R.reason(text, mug_and_bottle())
    assert r.error_code == "UNSUPPORTED_INSTRUCTION", (r.error_code, r.message)
    assert "only forbids" in r.message and "names no object to grasp" in r.message
    assert not r.keyframes and r.target is None
    assert list(r.excluded) == [forbidden], r.excluded


@pytest.mark.parametrize("text,target,excluded", [
    ("pick up anything except the mug", 1, [0]), ("grab something other than the bottle", 0, [1]),
    ("do not touch the mug, grab the bottle", 1, [0]), ("never mind the mug, lift the bottle", 1, [0]),
    ("pick up whatever is not red", 1, [0]), ("not the mug, the other one", 1, [0]),
    ("hold the red mug without touching its rim", 0, []),
])
def test_an_instruction_that_also_asks_for_an_object_still_grasps_it(text, target, excluded):
    r = R.reason(text, mug_and_bottle())
    assert r.ok, (text, r.error_code, r.message)
    assert r.target.id == target and sorted(r.excluded) == excluded


def test_the_prohibition_is_read_in_the_parse_and_an_exclusion_is_not_one():
    assert language.parse("don't even try to squeeze the mug").prohibition == "do not even try to squeeze the mug"
    assert language.parse("the mug must not be moved").prohibition == "the mug must not be moved"
    for text in ("pick up anything except the mug", "the mug that isn't red", "not the mug", "grab it, not the mug",
                 "pick up the hammer without touching the head", "do not touch the mug, grab the bottle"):
        assert language.parse(text).prohibition is None, text


def test_the_openai_backend_refuses_a_prohibition_before_any_call():
    from disco_core.reasoning.openai_backend import OpenAIConfig, OpenAIReasoner

    vlm = OpenAIReasoner(OpenAIConfig(base_url="http://127.0.0.1:9/v1", max_retries=0))
    r = vlm.reason("never pick up the bottle", mug_and_bottle())
    assert r.error_code == "UNSUPPORTED_INSTRUCTION" and "only forbids" in r.message
    assert list(r.excluded) == [1] and vlm.last_request is None


# ---------------------------------------------------------------- nonsense inputs
def _with_points(scene, k, fn):
    scene.objects[k].points = fn(np.array(scene.objects[k].points))
    return scene


NONSENSE = {
    "object 5 m above the table": (mug_and_bottle(mug_dz=5.0), "snapshot.objects[0] (#0): centroid"),
    "NaN table height": (mug_and_bottle(table=math.nan), "snapshot.table_height: nan is not finite"),
    "inf table height": (mug_and_bottle(table=math.inf), "snapshot.table_height: inf is not finite"),
    "table 3 m up": (mug_and_bottle(table=3.0), "snapshot.table_height: 3.000 m is not a table"),
    "table 1 m below the base": (mug_and_bottle(table=-1.0), "snapshot.table_height: -1.000 m is not a table"),
    "NaN points": (_with_points(mug_and_bottle(), 1, lambda p: np.where(np.arange(len(p))[:, None] % 7 == 0,
                                                                        np.nan, p)),
                   "snapshot.objects[1] (#1).points: 86 of 600 points are not finite"),
    "an inf point": (_with_points(mug_and_bottle(), 0, lambda p: np.vstack([p, [[0.5, np.inf, 0.1]]])),
                     "snapshot.objects[0] (#0).points: 1 of 601 points are not finite"),
    "object 2 m to the left": (_with_points(mug_and_bottle(), 0, lambda p: p + [0, 2.0, 0]),
                               "snapshot.objects[0] (#0): centroid (0.500, 2.1"),
    "object under the table": (_with_points(mug_and_bottle(table=0.3), 1, lambda p: p - [0, 0, 0.3]),
                               "snapshot.objects[1] (#1): centroid z 0.1"),
    "flat points array": (_with_points(mug_and_bottle(), 0, lambda p: p.reshape(-1)),
                          "snapshot.objects[0] (#0).points: need (N >= 1, 3)"),
}


@pytest.mark.parametrize("case", list(NONSENSE))
def test_nonsense_in_is_invalid_argument_naming_the_field(case):
    scene, message = NONSENSE[case]
    r = R.reason("pick up the mug", scene)
    assert r.error_code == "INVALID_ARGUMENT", (case, r.error_code, r.message, [k.position for k in r.keyframes])
    assert message in r.message, r.message
    assert not r.keyframes


def test_labelling_refuses_non_finite_input_too():
    """The node labels objects before it reasons; a NaN table must be a coded error there too."""
    from disco_core.reasoning.types import ReasonError

    scene = mug_and_bottle(table=math.nan)
    for o in scene.objects:
        o.label = ""
    with pytest.raises(ReasonError) as e:
        OfflineReasoner.label_objects(scene)
    assert e.value.code == "INVALID_ARGUMENT" and "snapshot.table_height" in e.value.message


def test_the_openai_backend_refuses_nonsense_before_any_call():
    from disco_core.reasoning.openai_backend import OpenAIConfig, OpenAIReasoner

    vlm = OpenAIReasoner(OpenAIConfig(base_url="http://127.0.0.1:9/v1", max_retries=0))
    r = vlm.reason("pick up the mug", mug_and_bottle(mug_dz=5.0))
    assert r.error_code == "INVALID_ARGUMENT" and "centroid" in r.message and vlm.last_request is None


# ---------------------------------------------------------------- the answer
def test_the_workspace_is_the_executors():
    import yaml

    from disco_core.kinematics import PlannerConfig

    lo, hi = guards.executor_workspace()
    ex = yaml.safe_load((ROOT / "config" / "executor.yaml").read_text())["executor"]["ros__parameters"]
    assert lo.tolist() == ex["workspace_min"] and hi.tolist() == ex["workspace_max"]
    assert lo.tolist() == list(PlannerConfig().workspace_lo) and hi.tolist() == list(PlannerConfig().workspace_hi)


@pytest.mark.parametrize("position,direction,confidence,why", [
    ((0.5, 0.0, np.nan), None, 0.5, "keyframes[0].position"),
    ((0.5, 0.0, 1.85), None, 0.5, "outside the workspace box"),
    ((0.5, 0.0, 0.1), (np.inf, 0.0, 0.0), 0.5, "keyframes[1].direction"),
    ((0.5, 0.0, 0.1), (0.0, 0.0, 2.0), 0.5, "keyframes[1].direction"),
    ((0.5, 0.0, 0.1), None, np.nan, "confidence"),
])
def test_a_success_with_a_bad_number_becomes_invalid_keyframe(position, direction, confidence, why):
    kfs = [KeyframeOut(np.array(position, float))]
    if direction is not None:
        kfs.append(KeyframeOut(np.array([0.5, 0.0, 0.1]), type=3, direction=direction))
    ok = ReasonResult("SUCCESS", "x", None, kfs, "", confidence, excluded={3: "why"})
    r = guards.check_answer(ok)
    assert r.error_code == "INVALID_KEYFRAME" and why in r.message and not r.keyframes and r.excluded == {3: "why"}
    fine = ReasonResult("SUCCESS", "x", None, [KeyframeOut(np.array([0.5, 0.0, 0.1]))], "", 0.5)
    assert guards.check_answer(fine) is fine


FAMILIES = ("mug", "bottle", "can", "box", "hammer", "fork")
COLOURS = ("red", "green", "blue", "yellow", "white", "black")
INSTRUCTIONS = ("pick up the mug", "hand me the bottle", "grasp the hammer by its handle", "lift the fork by the head",
                "pick up the red object", "grab the leftmost object", "pick up anything except the mug",
                "grasp the bottle from the side", "hold the mug by its handle", "take the can", "lift the box",
                "hand me the hammer so I can take the handle", "grab the bottle by its cap")


def random_scene(rng, lo, hi):
    """1-4 objects of random families, colours and poses, centroids anywhere in the TCP box (edges
    included), on a table at a random height from just below the box floor (a flat tool on a lower
    table has its centroid under the floor, out of the TCP's reach: not a valid scene) to 25 cm up."""
    table = float(rng.uniform(lo[2] - 0.01, lo[2] + 0.25))
    objs, n = [], int(rng.integers(1, 5))
    while len(objs) < n:
        c = rng.uniform(lo[:2] + 0.01, hi[:2] - 0.01)
        fam = FAMILIES[int(rng.integers(len(FAMILIES)))]
        pts = make_object(rng, fam, c, table)
        if np.all(pts.mean(axis=0) >= lo):
            objs.append(SceneObject(len(objs), pts, None, fam, COLOURS[int(rng.integers(6))]))
    return SceneInput(objs, table_height=table)


def test_every_success_over_random_valid_scenes_is_finite_and_inside_the_workspace():
    lo, hi = guards.executor_workspace()
    rng = np.random.default_rng(2512)
    calls = successes = 0
    for _ in range(80):
        scene = random_scene(rng, lo, hi)
        guards.check_scene(scene)          # valid by construction
        for text in rng.choice(INSTRUCTIONS, 3, replace=False):
            r = R.reason(str(text), scene)
            calls += 1
            if not r.ok:
                assert r.error_code != "INVALID_ARGUMENT", r.message
                continue
            successes += 1
            assert np.isfinite(r.confidence) and r.keyframes
            for kf in r.keyframes:
                p = np.asarray(kf.position, float)
                assert np.isfinite(p).all() and np.all(p >= lo) and np.all(p <= hi), (text, p, r.message)
                assert kf.direction is None or np.isfinite(kf.direction).all()
    assert successes >= calls // 4, (successes, calls)   # the property is not met by refusing everything


# ---------------------------------------------------------------- through the node's service
@pytest.fixture(scope="module")
def reasoner_node(ros_domain):
    import rclpy.node

    from conftest import start_node_process
    from disco_ros import runtime as rt

    proc = start_node_process("disco_ros.nodes.keyframe_reasoner", "--params-file",
                              os.path.join(ROOT, "config/keyframe_reasoner.yaml"), "-p", "use_embedder:=false",
                              env={"OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"})
    if rclpy.ok():
        rt.shutdown()
    rt.init(args=[])
    client = rclpy.node.Node("reasoner_safety_test")
    threading.Thread(target=rt.spin, args=(client,), daemon=True).start()
    Reason = rt.get_interface("disco_msgs/srv/ReasonKeyframes")
    cli = client.create_client(Reason, "/keyframe_reasoner/reason")
    try:
        assert cli.wait_for_service(timeout_sec=90.0), proc.output()[-2000:]
        yield rt, cli, Reason
    finally:
        client.destroy_node()
        rt.shutdown()
        proc.stop()


def snapshot_msg(scene: SceneInput):
    """disco_msgs/Snapshot of a hand-built scene: objects with id, label, colour and cloud; no views."""
    from disco_msgs.msg import Object, Snapshot

    from disco_ros import convert

    snap = Snapshot(table_height=float(scene.table_height))
    for o in scene.objects:
        pts = np.asarray(o.points, float)
        snap.objects.objects.append(Object(id=o.id, label=o.label, color=o.color, num_points=len(pts),
                                           cloud=convert.cloud_to_msg(pts, np.full((len(pts), 3), 128, np.uint8))))
    return snap


@pytest.mark.parametrize("text,scene,code,words", [
    ("do not touch the mug", mug_and_bottle(), "UNSUPPORTED_INSTRUCTION", "only forbids"),
    ("never pick up the bottle", mug_and_bottle(), "UNSUPPORTED_INSTRUCTION", "names no object to grasp"),
    ("pick up the mug", mug_and_bottle(mug_dz=5.0), "INVALID_ARGUMENT", "snapshot.objects[0] (#0): centroid"),
    ("pick up the mug", mug_and_bottle(table=math.nan), "INVALID_ARGUMENT", "snapshot.table_height: nan"),
    ("pick up the mug", mug_and_bottle(table=3.0), "INVALID_ARGUMENT", "snapshot.table_height: 3.000 m"),
])
def test_the_node_refuses_prohibitions_and_nonsense_with_a_code(reasoner_node, text, scene, code, words):
    rt, cli, Reason = reasoner_node
    EC = rt.get_interface("disco_msgs/msg/ErrorCode")
    res = rt.call_service(cli, Reason.Request(instruction=text, snapshot=snapshot_msg(scene)), timeout_sec=60.0)
    assert res.error_code == getattr(EC, code), (res.error_code, res.message)
    assert words in res.message and len(res.keyframes) == 0


def test_the_node_still_grasps_anything_except_the_mug(reasoner_node):
    rt, cli, Reason = reasoner_node
    res = rt.call_service(cli, Reason.Request(instruction="pick up anything except the mug",
                                              snapshot=snapshot_msg(mug_and_bottle())), timeout_sec=60.0)
    assert res.error_code == 0, res.message
    assert res.target.id == 1 and list(res.excluded_ids) == [0] and len(res.keyframes) >= 1
    lo, hi = guards.executor_workspace()
    for kf in res.keyframes:
        p = np.array([kf.position.x, kf.position.y, kf.position.z])
        assert np.isfinite(p).all() and np.all(p >= lo) and np.all(p <= hi)
