"""The offline reasoner on simulated scenes: the committed instruction set, judged by ground truth.

Ground truth is used only here (and in `disco eval reasoner`) to score; the reasoner sees the
segmented clouds and the calibrated views only.
"""
import ast
import os

import numpy as np
import pytest

pytest.importorskip("mujoco")

from disco_lab.evals import reasoner_scoring as C  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def report():
    es = C.load_eval_set()
    # seeds no development run used; 2 scenes per family with 1-3 objects
    return C.evaluate(es, scenes_per_family=2, base_seed=88000, max_objects=3, progress=False, negative_seeds=1)


def test_keyframes_within_3cm_of_the_intended_part(report):
    text, fig = C.summarise(report)
    print("\n" + text)
    fails = [t for t in report["trials"] if not t["ok"] and t["task"] != "(scene)"]
    for t in fails:
        print("FAIL", t["seed"], t["instruction"], t["reason"])
    assert fig["ALL"]["n"] >= 120
    assert fig["ALL"]["rate"] >= 0.9
    for fam in ("mug", "bottle", "hammer", "fork"):
        assert fig[f"family {fam}"]["rate"] >= 0.85, (fam, fig[f"family {fam}"])


def test_missing_colour_or_object_is_a_clear_error_without_keyframe(report):
    negs = report["negatives"]
    assert len(negs) == 5
    for n in negs:
        assert n["ok"], n
    yellow = next(n for n in negs if n["instruction"] == "grasp the yellow mug")
    assert yellow["got"] == "NO_SUCH_OBJECT" and "no yellow mug" in yellow["message"]


def test_yellow_mug_direct():
    from disco_core.reasoning.offline import OfflineReasoner
    from sim_bridge import SceneSpec

    si, gt, _ = C.sim_scene_input(5, SceneSpec(families=["mug", "fork"], num_objects=2, colors=["red", "green"]))
    r = OfflineReasoner().reason("grasp the yellow mug", si)
    assert r.error_code == "NO_SUCH_OBJECT" and r.keyframes == [] and r.target is None
    r = OfflineReasoner().reason("grasp the red mug", si)
    assert r.ok and r.target.color == "red" and r.target.label == "mug"
    mug = next(g for g in gt if g.family == "mug")
    p = r.keyframes[0].position
    assert min(np.min(np.linalg.norm(v - p, axis=1)) for v in mug.part_points.values()) < 0.03


def test_a_fork_whose_tines_the_capture_thinned_still_gets_its_head_keyframe():
    # Scene 159 (held-out instance 159 of data/grasps_free): the capture's sparse-point filter
    # keeps 66 % of this fork's head and the cloud stops 2.8 cm short of the tip; from the cloud
    # alone the head keyframe sat 2.2 cm towards the neck and DISCO held the head in 3 of 10
    # trials. The tines are still in the images (parts.end_extension_from_views).
    from disco_core.reasoning.offline import OfflineReasoner
    from sim_bridge import SceneSpec

    si, gt, _ = C.sim_scene_input(159, SceneSpec(families=["fork"], num_objects=1))
    head = np.asarray(gt[0].part_points["head"]).mean(axis=0)
    r = OfflineReasoner().reason("grasp the fork head", si)
    assert r.ok and r.part == "head"
    assert np.linalg.norm(r.keyframes[0].position - head) < 0.012, r.keyframes[0].position - head


def test_reasoning_code_never_reads_simulator_ground_truth():
    for d in ("disco_core/reasoning", "disco_core/perception"):
        for f in os.listdir(os.path.join(ROOT, d)):
            if not f.endswith(".py"):
                continue
            tree = ast.parse(open(os.path.join(ROOT, d, f)).read())
            for node in ast.walk(tree):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    names = [a.name for a in node.names] + [getattr(node, "module", "") or ""]
                    assert not any(n.startswith(("sim_bridge", "mujoco")) for n in names), (f, names)
                if isinstance(node, ast.Attribute):
                    assert node.attr not in ("ground_truth", "part_points", "part_centroids"), f


def test_an_asked_approach_adds_an_approach_keyframe():
    """"from the top" / "from the left" add a TYPE_APPROACH keyframe with the asked direction
    (REP 103, the operator behind the robot); an instruction that asks none adds none."""
    from disco_core.reasoning.offline import OfflineReasoner
    from disco_core.reasoning.types import TYPE_APPROACH
    from sim_bridge import SceneSpec

    si, _, _ = C.sim_scene_input(5, SceneSpec(families=["mug", "fork"], num_objects=2, colors=["red", "green"]))
    rs = OfflineReasoner(use_embedder=False)
    r = rs.reason("grasp the red mug by the rim from above", si)
    assert r.ok and [k.type for k in r.keyframes] == [0, TYPE_APPROACH]
    assert np.allclose(r.keyframes[1].direction, (0.0, 0.0, -1.0))
    assert "Approach:" in r.reasoning
    r = rs.reason("pick up the fork, coming in from the left", si)
    assert r.ok and r.keyframes[-1].type == TYPE_APPROACH
    assert r.keyframes[-1].direction[1] < -0.9          # the hand on the operator's left (+y) moves along -y
    r = rs.reason("pick up the fork on the left", si)
    assert all(k.type != TYPE_APPROACH for k in r.keyframes)
