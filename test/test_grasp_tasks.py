"""The paper's grasp tasks (disco_core.grasps.tasks, config/eval/paper_tasks.yaml): predicates on
hand-built outcomes, the side convention against the reasoner's, the loader on the shipped file
and on bad files, label_outcomes. No physics."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from disco_core.grasps import tasks as T
from disco_core.reasoning.approach import approach_from_instruction
from disco_core.vocabulary import BENCHMARK_FAMILIES

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "config" / "eval" / "paper_tasks.yaml"


def tcp_from(to_hand, pos=(0.5, 0.0, 0.1)) -> np.ndarray:
    """(4, 4) TCP pose whose hand lies along ``to_hand`` from the object: z = -to_hand."""
    z = -np.asarray(to_hand, float) / np.linalg.norm(to_hand)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(z, helper)
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    M = np.eye(4)
    M[:3, :3] = np.stack([x, y, z], 1)
    M[:3, 3] = pos
    return M


def outcome(left=(), right=None, success=True, to_hand=(0, 0, 1), family=None) -> T.GraspOutcome:
    T_obj = np.eye(4)
    T_obj[:3, 3] = (0.5, 0.0, 0.0)
    return T.GraspOutcome(success, tuple(left), tuple(left if right is None else right), tcp_from(to_hand),
                          T_obj, family)


@pytest.fixture(scope="module")
def paper():
    return {t.name: t for t in T.load_tasks(SHIPPED)}


# ---------------------------------------------------------------------------------------------- predicates

def test_holds_part_needs_both_fingers_on_the_same_part():
    assert T.holds_part(outcome(["handle"]), ("handle",))
    assert not T.holds_part(outcome(["handle"]), ("head",))
    assert not T.holds_part(outcome(["handle"], ["body"]), ("handle", "body"))   # one finger each
    assert T.holds_part(outcome(["handle", "body"], ["body"]), ("handle", "body"))
    assert not T.holds_part(outcome([], []), ("handle",))


def test_avoids_part_any_finger():
    assert T.avoids_part(outcome(["body"]), ("handle",))
    assert not T.avoids_part(outcome(["body"], ["body", "handle"]), ("handle",))
    assert not T.avoids_part(outcome(["handle"], ["body"]), ("handle",))


def test_approach_side_left_right_top():
    from_left = outcome(["body"], to_hand=(0, 1, 0))                   # hand at +y, moving -y
    assert T.approach_side(from_left, "left")
    assert not T.approach_side(from_left, "right")
    assert not T.approach_side(from_left, "top")
    assert T.approach_angle_deg(from_left, "left") == pytest.approx(0.0, abs=1e-6)
    assert T.approach_angle_deg(from_left, "right") == pytest.approx(180.0, abs=1e-6)
    tilted = outcome(["body"], to_hand=(0, np.cos(np.radians(40)), np.sin(np.radians(40))))
    assert T.approach_side(tilted, "left") and not T.approach_side(tilted, "top")      # 40 / 50 deg
    assert not T.approach_side(tilted, "left", max_deg=30) and T.approach_side(tilted, "top", max_deg=55)
    assert T.approach_side(outcome(["body"], to_hand=(0, 0, 1)), "top")
    assert T.approach_side(outcome(["bottom"], to_hand=(0, 0, -1)), "bottom")
    assert T.approach_side(outcome(["body"], to_hand=(-1, 0, 0)), "front")   # near side: towards the robot
    assert T.approach_side(outcome(["body"], to_hand=(1, 0, 0)), "behind")
    assert T.approach_side(outcome(["body"], to_hand=(-1, 0, 0)), "side")    # object at +x: robot's side is -x


@pytest.mark.parametrize("side", ["left", "right", "front", "behind", "top", "bottom"])
def test_side_directions_are_the_reasoners(side):
    """The predicate's side is where the hand is when the reasoner's "from the <side>" is obeyed."""
    ask = approach_from_instruction("grasp the bottle " + ("from below" if side == "bottom" else f"from the {side}"))
    assert ask is not None
    np.testing.assert_allclose(T.side_direction(side), -np.asarray(ask.direction), atol=1e-12)
    expected = {"left": (0, 1, 0), "right": (0, -1, 0), "front": (-1, 0, 0), "behind": (1, 0, 0),
                "top": (0, 0, 1), "bottom": (0, 0, -1)}[side]
    np.testing.assert_allclose(T.side_direction(side), expected, atol=1e-12)


def test_combinators():
    p = T.parse_predicate({"kind": "any_of", "of": [{"kind": "holds_part", "parts": ["rim"]},
                                                     [{"kind": "holds_part", "parts": ["body"]},
                                                      {"kind": "avoids_part", "parts": ["handle"]}]]}, "mug")
    assert p(outcome(["rim", "handle"]))
    assert p(outcome(["body"]))
    assert not p(outcome(["body"], ["body", "handle"]))
    assert p.describe() == "(holds_part(rim) | holds_part(body) & avoids_part(handle))"


def test_outcome_from_trial_and_bad_pose():
    class Trial:
        success, parts_touched = True, {"left": ["head"], "right": ["head", "handle"]}
    o = T.GraspOutcome.from_trial(Trial(), np.eye(4), np.eye(4), "hammer")
    assert o.touched_left == ("head",) and o.touched_right == ("head", "handle") and o.family == "hammer"
    with pytest.raises(ValueError, match="T_base_tcp"):
        T.GraspOutcome(True, (), (), np.eye(3), np.eye(4))


# ---------------------------------------------------------------------------------------------- the paper's tasks

def test_shipped_file_has_the_papers_16_tasks(paper):
    tasks = list(paper.values())
    assert len(tasks) == 16
    assert sum(t.split == "seen" for t in tasks) == 8 and sum(t.split == "unseen" for t in tasks) == 8
    for fam in BENCHMARK_FAMILIES:
        mine = [t for t in tasks if t.family == fam]
        assert len(mine) == 4 and sorted(t.split for t in mine) == ["seen", "seen", "unseen", "unseen"]
    assert {t.clarity for t in tasks} == set(T.CLARITIES)
    assert all(t.reason and t.instruction.endswith(".") for t in tasks)
    words = {"mug_give": "give me", "bottle_lift": "lift", "hammer_use": "use", "fork_pick_up": "pick up",
             "hammer_hand_over": "hand over", "fork_hand_over": "hand over", "bottle_left": "left side"}
    for name, w in words.items():
        assert w in paper[name].instruction.lower()


def test_a_handle_grasp(paper):
    o = outcome(["handle"], family="hammer")
    assert paper["hammer_handle"].satisfied(o) and paper["hammer_use"].satisfied(o)
    assert not paper["hammer_head"].satisfied(o) and not paper["hammer_hand_over"].satisfied(o)
    # a head grasp that also touches the handle running through it is a head grasp, not a handle one
    head = outcome(["head", "handle"], ["head", "handle"], family="hammer")
    assert paper["hammer_head"].satisfied(head) and paper["hammer_hand_over"].satisfied(head)
    assert not paper["hammer_handle"].satisfied(head) and not paper["hammer_use"].satisfied(head)


def test_fork_neck_grasp_counts_for_neither_end(paper):
    neck = outcome(["handle", "head"], family="fork")
    assert not any(paper[n].satisfied(neck) for n in ("fork_handle", "fork_head", "fork_pick_up", "fork_hand_over"))
    assert paper["fork_pick_up"].satisfied(outcome(["handle"]))
    assert paper["fork_hand_over"].satisfied(outcome(["head"]))


def test_give_me_the_mug(paper):
    give = paper["mug_give"]
    assert give.satisfied(outcome(["body"])) and give.satisfied(outcome(["rim"], ["rim", "body"]))
    assert not give.satisfied(outcome(["handle"]))
    assert not give.satisfied(outcome(["body"], ["body", "handle"]))   # a finger on the handle
    assert paper["mug_handle"].satisfied(outcome(["handle"], ["handle", "body"]))


def test_bottle_tasks(paper):
    from_left = outcome(["body"], to_hand=(0, 1, 0))
    assert paper["bottle_left"].satisfied(from_left) and not paper["bottle_right"].satisfied(from_left)
    assert paper["bottle_right"].satisfied(outcome(["cap"], to_hand=(0, -1, 0.3)))   # any part
    assert paper["bottle_lift"].satisfied(from_left) and not paper["bottle_lift"].satisfied(outcome(["neck"]))
    assert paper["bottle_bottom"].satisfied(outcome(["bottom"]))


def test_a_failed_lift_fails_every_task(paper):
    for left, to_hand in ((["handle"], (0, 0, 1)), (["head"], (0, 1, 0)), (["body"], (0, 1, 0)),
                          (["rim"], (0, -1, 0)), (["bottom"], (0, 0, 1))):
        o = outcome(left, success=False, to_hand=to_hand)
        assert not any(t.satisfied(o) for t in paper.values())
        assert any(t.satisfied(outcome(left, to_hand=to_hand)) for t in paper.values())


def test_outcome_of_another_family_fails(paper):
    assert paper["fork_handle"].satisfied(outcome(["handle"], family=None))
    assert not paper["fork_handle"].satisfied(outcome(["handle"], family="hammer"))


def test_label_outcomes(paper):
    tasks = list(paper.values())
    outs = [outcome(["handle"], family="hammer"), outcome(["body"], to_hand=(0, 1, 0), family="bottle"),
            outcome(["body"], success=False)]
    L = T.label_outcomes(tasks, outs)
    assert L.shape == (3, 16) and L.dtype == bool
    names = [t.name for t in tasks]
    assert sorted(np.array(names)[L[0]]) == ["hammer_handle", "hammer_use"]
    assert sorted(np.array(names)[L[1]]) == ["bottle_left", "bottle_lift"]
    assert not L[2].any()
    assert T.label_outcomes(tasks, []).shape == (0, 16)
    assert T.label_outcomes([], outs).shape == (3, 0)


# ---------------------------------------------------------------------------------------------- bad files

GOOD = dict(name="mug_x", instruction="Grasp the mug.", family="mug", split="seen", clarity="clear",
            predicate={"kind": "holds_part", "parts": ["rim"]}, reason="named")


def write(tmp_path, tasks, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump({"tasks": tasks}))
    return p


@pytest.mark.parametrize("change, field, words", [
    ({"family": "spoon"}, "family", "unknown family 'spoon'"),
    ({"family": "box"}, "family", "unknown family 'box' (familys: mug, bottle, hammer, fork)"),  # a distractor
    ({"split": "new"}, "split", "unknown split"),
    ({"clarity": "vague"}, "clarity", "unknown clarity"),
    ({"name": "Mug Rim"}, "name", "slug"),
    ({"predicate": {"kind": "holds_part", "parts": ["head"]}}, "predicate.parts[0]",
     "unknown part 'head' for family 'mug'"),
    ({"predicate": {"kind": "holds_part", "parts": []}}, "predicate.parts", "non-empty"),
    ({"predicate": {"kind": "grips", "parts": ["rim"]}}, "predicate.kind", "unknown predicate kind 'grips'"),
    ({"predicate": {"kind": "approach_side", "side": "up"}}, "predicate.side", "unknown side 'up'"),
    ({"predicate": {"kind": "approach_side", "side": "left", "max_deg": 0}}, "predicate.max_deg", "(0, 180]"),
    ({"predicate": {"kind": "holds_part", "part": ["rim"]}}, "predicate.part", "unknown field"),
    ({"predicate": [{"kind": "holds_part", "parts": ["rim"]}, {"kind": "avoids_part", "parts": ["lid"]}]},
     "predicate.of[1].parts[0]", "unknown part 'lid'"),
    ({"predicate": {"kind": "all_of", "of": []}}, "predicate.of", "non-empty"),
    ({"colour": "red"}, "colour", "unknown field"),
])
def test_bad_task_names_file_task_and_field(tmp_path, change, field, words):
    p = write(tmp_path, [GOOD | {"name": "ok_one"}, GOOD | change])
    with pytest.raises(T.TaskFileError) as e:
        T.load_tasks(p)
    msg = str(e.value)
    assert str(p) in msg and "task #1" in msg and f": {field}: " in msg and words in msg


@pytest.mark.parametrize("missing", ["name", "instruction", "family", "split", "clarity", "predicate", "reason"])
def test_missing_field(tmp_path, missing):
    d = dict(GOOD)
    del d[missing]
    with pytest.raises(T.TaskFileError, match=rf"bad.yaml: task #0.*: {missing}: missing field"):
        T.load_tasks(write(tmp_path, [d]))


def test_duplicate_names_and_bad_documents(tmp_path):
    with pytest.raises(T.TaskFileError, match=r"task #1 'mug_x': name: duplicate name 'mug_x' \(also task #0\)"):
        T.load_tasks(write(tmp_path, [GOOD, GOOD]))
    p = tmp_path / "list.yaml"
    p.write_text("- a\n- b\n")
    with pytest.raises(T.TaskFileError, match="list.yaml: tasks:"):
        T.load_tasks(p)
    p.write_text("tasks: [\n")
    with pytest.raises(T.TaskFileError, match="cannot read"):
        T.load_tasks(p)
    with pytest.raises(T.TaskFileError, match="cannot read"):
        T.load_tasks(tmp_path / "absent.yaml")
    assert [t.name for t in T.load_tasks(write(tmp_path, [GOOD], "good.yaml"))] == ["mug_x"]
