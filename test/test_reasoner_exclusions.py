"""Exclusions in the offline reasoner: what the instruction rules out is never the target, and the
result lists it (the orchestrator refuses a grasp on it as a second check)."""
import numpy as np
import pytest

from disco_core.reasoning import language
from disco_core.reasoning.offline import OfflineReasoner
from disco_core.reasoning.types import ReasonError, SceneInput, SceneObject


def _scene(*objs):
    rng = np.random.default_rng(0)
    return SceneInput([SceneObject(i, rng.normal([0.5, 0.1 * i, 0.05], 0.01, (50, 3)), label=lab, color=col)
                       for i, (lab, col) in enumerate(objs)])


def _target(text, scene):
    return OfflineReasoner(use_embedder=False).resolve_target(language.parse(text), scene)


@pytest.mark.parametrize("text", ["anything but the mug", "grasp anything except the mug",
                                  "not the mug, the other one", "everything but the mug will do"])
def test_an_excluded_family_is_never_the_target(text):
    scene = _scene(("mug", "red"), ("bottle", "green"))
    assert _target(text, scene).label == "bottle"
    ex = OfflineReasoner.excluded_objects(language.parse(text), scene.objects)
    assert list(ex) == [0] and "mug" in ex[0]


@pytest.mark.parametrize("text", ["grasp the mug that isn't red", "pick up the non-red mug", "the non red mug"])
def test_a_negated_colour_picks_the_other_one_of_the_family(text):
    scene = _scene(("mug", "red"), ("mug", "blue"))
    t = _target(text, scene)
    assert (t.label, t.color) == ("mug", "blue")


def test_excluding_everything_there_is_says_so():
    with pytest.raises(ReasonError) as e:
        _target("anything but the mug", _scene(("mug", "red"), ("mug", "blue")))
    assert e.value.code == "NO_SUCH_OBJECT" and "excluded" in e.value.message


def test_a_named_colour_is_not_excluded_by_its_own_negation_elsewhere():
    scene = _scene(("mug", "red"), ("bottle", "green"))
    P = language.parse("the red mug, not the bottle")
    assert OfflineReasoner.excluded_objects(P, scene.objects) == {1: "the instruction excludes the bottle"}
    assert _target("the red mug, not the bottle", scene).id == 0
