"""`disco eval cell` pieces: paired scene specs and the replay that says which parts were held."""
import copy
from types import SimpleNamespace

import numpy as np

from disco_ros import convert
from disco_lab.evals.cell import held_parts, scene_spec
from sim_bridge import SceneSpec, make_scene
from sim_bridge.trial import handle_grasp, top_grasp


def test_cluttered_scenes_put_the_target_first_among_other_task_families():
    rng = np.random.default_rng(0)
    assert scene_spec("single", "fork", rng) == dict(families=["fork"], num_objects=1)
    for _ in range(20):
        s = scene_spec("cluttered", "mug", rng)
        fams = s["families"]
        assert fams[0] == "mug" and fams.count("mug") == 1 and 2 <= s["num_objects"] == len(fams) <= 4
        assert set(fams) <= {"mug", "bottle", "hammer", "fork"}


def _gt(scene):
    objs = [SimpleNamespace(id=o.id, pose=convert.matrix_to_pose(scene.object_pose(o.id))) for o in scene.objects]
    return SimpleNamespace(objects=objs, table_height=scene.table_height)


def test_replayed_grasp_reports_the_parts_the_fingers_hold():
    spec = dict(families=["mug", "bottle"], num_objects=2)
    scene = make_scene(11, SceneSpec(**spec))
    try:
        gt = _gt(scene)
        mug = copy.deepcopy(scene.objects[0])
        mug.pose = scene.object_pose(mug.id)
    finally:
        scene.close()
    T, w = handle_grasp(mug, from_side=False)
    touched = held_parts(11, spec, gt, mug.id, T, w)
    assert "handle" in touched["left"] and "handle" in touched["right"]
    T, w = top_grasp(mug)
    touched = held_parts(11, spec, gt, mug.id, T, w)
    assert "rim" in touched["left"] and "handle" not in touched["left"] + touched["right"]
