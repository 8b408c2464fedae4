"""Composed references in the offline reasoner (synthetic scene descriptions, no sim): negated
attributes, exclusions, relations, rankings, plurals, what tells candidates apart, and intents from
meaning. Sentences here are the rules' DEVELOPMENT set; config/eval/reasoner_composed.yaml is the
held-out one (test_no_dev_sentence_is_in_the_held_out_set keeps them apart).

Frame: REP 103 base frame seen by an operator behind the robot: left = +y, behind = +x, the robot
base at the origin."""
import re

import numpy as np
import pytest

from disco_core.reasoning import language
from disco_core.reasoning.embedder import TextEmbedder
from disco_core.reasoning.offline import OfflineReasoner
from disco_core.reasoning.types import ReasonError, SceneInput, SceneObject

R = OfflineReasoner(use_embedder=False)
EMB = TextEmbedder()  # this module's own; loads on the first test that needs it


def box_cloud(c, size=(0.07, 0.07, 0.09), n=400, seed=0):
    """(n, 3) points on the surface of an axis-aligned box standing on the table at c=(x, y)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.5, 0.5, (n, 3)) * size
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = np.sign(p[np.arange(n), face]) * np.array(size)[face] / 2
    return p + [c[0], c[1], size[2] / 2]


def scene(*objs):
    """objs: (label, colour, (x, y)[, size]) -> SceneInput with ids 0..n-1."""
    out = []
    for i, o in enumerate(objs):
        lab, col, c = o[:3]
        size = o[3] if len(o) > 3 else (0.07, 0.07, 0.09)
        out.append(SceneObject(i, box_cloud(c, size, seed=i), None, lab, col))
    return SceneInput(out)


def target(text, sc, embed=False):
    r = OfflineReasoner(use_embedder=embed)
    return r.resolve_target(language.parse(text, r.embedder), sc)


# ---------------------------------------------------------------- negated attributes / exclusions
@pytest.mark.parametrize("read_as", ["black", "gray"])  # shading makes a black object read gray
@pytest.mark.parametrize("text", ["grasp the fork that is not black", "hold up the non-black fork",
                                  "the fork which isn't the black one", "hold the fork, not the black one"])
def test_the_fork_that_is_not_black_is_the_orange_one(text, read_as):
    sc = scene(("fork", read_as, (0.5, 0.1)), ("fork", "orange", (0.5, -0.1)))
    t = target(text, sc)
    assert (t.label, t.color) == ("fork", "orange")
    assert list(OfflineReasoner.excluded_objects(language.parse(text), sc.objects)) == [0]


@pytest.mark.parametrize("text", ["grab anything but the {x}", "pick up anything except the {x}",
                                  "not the {x}, the other one", "something other than the {x}",
                                  "take whatever you like apart from the {x}"])
@pytest.mark.parametrize("x", ["mug", "bottle", "fork", "hammer"])
def test_anything_but_x_never_picks_x(text, x):
    others = [f for f in ("mug", "bottle", "fork", "hammer", "can") if f != x]
    rng = np.random.default_rng(len(text) + len(x))
    for k in range(4):  # 2 and 3 objects, random layouts: X is never chosen, X is reported excluded
        fams = [x] + list(rng.choice(others, 1 + k % 2, replace=False))
        sc = scene(*[(f, "red", tuple(rng.uniform([0.35, -0.3], [0.7, 0.3]))) for f in fams])
        res = R.reason(text.format(x=x), sc)
        assert 0 in res.excluded and x in res.excluded[0]
        if res.ok:
            assert res.target.label != x and len(fams) == 2
        else:
            assert res.error_code == "AMBIGUOUS_OBJECT" and len(fams) == 3
            assert f"#0 red {x}" not in res.message.split(":", 1)[1]


def test_not_the_blue_bottle_the_other_one_is_the_other_bottle():
    sc = scene(("bottle", "blue", (0.5, 0.1)), ("bottle", "yellow", (0.5, -0.1)), ("mug", "red", (0.6, 0.25)))
    for text in ("not the blue bottle but the other one", "the other bottle, not the blue one"):
        t = target(text, sc)
        assert (t.label, t.color) == ("bottle", "yellow"), text
    # without a colour in the exclusion, "the other one" is any other object
    t = target("not the mug, the other one", scene(("mug", "red", (0.5, 0.1)), ("bottle", "green", (0.5, -0.1))))
    assert t.label == "bottle"


def test_neither_nor_excludes_both_colours():
    sc = scene(("mug", "red", (0.5, 0.1)), ("mug", "green", (0.5, -0.1)), ("mug", "blue", (0.6, 0.0)))
    assert target("the cup that is neither red nor green, please", sc).color == "blue"


# ---------------------------------------------------------------- relations
def test_relations_pick_the_object_in_that_relation():
    # mugs at y = +0.2 (left), 0.0, -0.2 (right); a bottle beside the right mug, a hammer in the middle row
    sc = scene(("mug", "red", (0.45, 0.2)), ("mug", "blue", (0.45, 0.0)), ("mug", "green", (0.45, -0.2)),
               ("bottle", "white", (0.50, -0.12)))
    assert target("the mug beside the bottle", sc).color == "green"
    assert target("fetch the cup nearest to the bottle", sc).color == "green"
    assert target("grab the mug left of the bottle", sc).color == "blue"   # left = +y, nearest of those
    assert target("grab the cup to the left of the white bottle", sc).color == "blue"
    sc2 = scene(("bottle", "red", (0.40, 0.0)), ("bottle", "blue", (0.70, 0.02)), ("mug", "green", (0.55, 0.0)))
    assert target("take the bottle behind the mug", sc2).color == "blue"      # behind = farther from the robot
    assert target("take the bottle in front of the cup", sc2).color == "red"
    with pytest.raises(ReasonError) as e:
        target("take the bottle right of the mug", sc2)
    assert e.value.code == "NO_SUCH_OBJECT"


def test_closest_and_farthest_from_you_are_measured_from_the_robot_base():
    sc = scene(("mug", "red", (0.40, 0.25)), ("mug", "blue", (0.62, 0.0)), ("mug", "green", (0.40, -0.05)))
    assert target("the mug closest to you", sc).color == "green"
    assert target("pick the cup farthest from the robot", sc).color == "blue"
    assert target("grab the nearest mug", sc).color == "green"


def test_the_hammer_anchor_is_not_a_candidate_and_must_exist():
    sc = scene(("fork", "red", (0.5, 0.15)), ("fork", "blue", (0.5, -0.15)), ("hammer", "black", (0.55, 0.0)))
    assert target("the fork right of the hammer", sc).color == "blue"
    with pytest.raises(ReasonError) as e:
        target("the fork next to the bottle", sc)
    assert e.value.code == "NO_SUCH_OBJECT" and "bottle" in e.value.message


# ---------------------------------------------------------------- superlatives and ordinals
def test_superlatives_and_ordinals():
    sc = scene(("fork", "red", (0.5, 0.22)), ("fork", "blue", (0.5, 0.02)), ("fork", "yellow", (0.5, -0.2)),
               ("mug", "white", (0.65, 0.0)))
    assert target("hand over the leftmost fork", sc).color == "red"
    assert target("the right-most fork", sc).color == "yellow"
    assert target("the second fork from the right", sc).color == "blue"
    assert target("the third fork from the right", sc).color == "red"
    assert target("the middle fork", sc).color == "blue"
    assert target("the fork on the far right", sc).color == "yellow"
    with pytest.raises(ReasonError) as e:
        target("the fourth fork from the left", sc)
    assert e.value.code == "NO_SUCH_OBJECT"
    sizes = scene(("mug", "red", (0.5, 0.1), (0.06, 0.06, 0.08)), ("mug", "blue", (0.5, -0.1), (0.08, 0.08, 0.10)))
    assert target("the bigger mug", sizes).color == "blue"
    assert target("the smallest cup", sizes).color == "red"
    assert target("the taller mug", sizes).color == "blue"


def test_a_plain_side_word_still_selects_among_objects():
    sc = scene(("mug", "red", (0.5, 0.15)), ("mug", "blue", (0.5, -0.15)))
    assert target("the left mug", sc).color == "red"
    assert target("the right cup", sc).color == "blue"


def test_a_ranking_that_does_not_separate_them_is_ambiguous_and_says_what_would():
    sc = scene(("mug", "red", (0.5, 0.100)), ("mug", "blue", (0.6, 0.105)))
    with pytest.raises(ReasonError) as e:
        target("the leftmost mug", sc)
    assert e.value.code == "AMBIGUOUS_OBJECT"
    assert "#0 red mug" in e.value.message and "#1 blue mug" in e.value.message and "colour" in e.value.message


def test_ambiguous_lists_candidates_with_what_tells_them_apart():
    sc = scene(("mug", "red", (0.45, 0.2), (0.06, 0.06, 0.08)), ("mug", "blue", (0.65, -0.2), (0.08, 0.08, 0.1)))
    res = R.reason("pick up the mug", sc)
    assert res.error_code == "AMBIGUOUS_OBJECT" and not res.keyframes
    m = res.message
    assert re.search(r"#0 red mug \(red, leftmost, nearest you, smallest\)", m), m
    assert re.search(r"#1 blue mug \(blue, rightmost, farthest from you, biggest\)", m), m
    for what in ("colour", "position", "size"):
        assert what in m


# ---------------------------------------------------------------- plurals
@pytest.mark.parametrize("text", ["grab both cups", "pick up the mug and the fork", "clear away all the mugs",
                                  "hand me the three forks", "lift every bottle", "pick up the forks",
                                  "grab the red mug plus the blue one and the fork",
                                  "bring me the fork along with the mug"])
def test_plurals_and_conjunctions_are_a_clear_error(text):
    sc = scene(("mug", "red", (0.5, 0.1)), ("mug", "blue", (0.5, -0.1)), ("fork", "white", (0.65, 0.0)),
               ("fork", "black", (0.4, 0.0)), ("bottle", "green", (0.6, 0.2)))
    res = R.reason(text, sc)
    assert res.error_code == "UNSUPPORTED_INSTRUCTION" and not res.keyframes, (text, res.message)
    assert "one object at a time" in res.message


@pytest.mark.parametrize("text", ["grab one of the mugs on the left", "pick up the mug, not the forks",
                                  "hold the mug by its handle and lift it", "give me the mug that's next to the fork"])
def test_single_object_wording_with_plural_looking_words_is_not_an_error(text):
    p = language.parse(text)
    assert not p.reference.plural, text


# ---------------------------------------------------------------- the reasoning text
def test_reasoning_says_why_each_candidate_was_kept_or_dropped():
    sc = scene(("fork", "black", (0.5, 0.1)), ("fork", "orange", (0.5, -0.1)), ("mug", "red", (0.65, 0.0)))
    res = OfflineReasoner(use_embedder=False).reason("pick up whichever fork is not black", sc)
    assert res.ok and res.target.color == "orange"
    assert "dropped #2 red mug: not a fork" in res.reasoning
    assert "dropped #0 black fork: the instruction excludes black objects" in res.reasoning
    assert "kept #1 orange fork" in res.reasoning
    assert res.excluded == {0: "the instruction excludes black objects"}


# ---------------------------------------------------------------- intents from meaning
@pytest.mark.parametrize("text,intent", [
    ("crack the walnut open with the hammer", "use"),
    ("mash the potatoes with the fork", "use"),
    ("enjoy a hot tea from the mug", "use"),
    ("refill the kettle from the bottle", "pour"),
    ("hold the hammer to hang a picture", "use"),        # a generic verb with a purpose clause
    ("pick up the bottle and fill the vase", "pour"),
])
def test_intents_from_meaning(text, intent):
    if not EMB.available():
        pytest.skip(f"text embedder unavailable: {EMB.failure()}")
    p = language.parse(text, EMB)
    assert p.intent == intent and p.intent_source == "embedding", (text, p.intent, p.intent_why)
    assert "similarity" in p.intent_why and 0 < p.intent_score <= 1


def test_a_purpose_clause_with_another_person_is_a_hand_over():
    p = language.parse("grab the bottle so the guest can have it")
    assert p.intent == "hand_over" and p.intent_why.startswith("rule")


@pytest.mark.parametrize("text", ["loan me the hammer", "let my sister have the fork", "could we borrow the mug"])
def test_giving_constructions_are_a_hand_over(text):
    assert language.parse(text).intent == "hand_over", text


def test_a_side_phrase_with_no_target_before_it_is_a_part_not_a_relation():
    p = language.parse("hold the right-hand side of the tall bottle")
    assert p.family == "bottle" and p.side == "right" and p.side_is_part and p.reference.relation is None
    sc = scene(("mug", "red", (0.5, 0.1)), ("bottle", "green", (0.5, -0.1)))
    assert target("choose any item except the bottle", sc).label == "mug"


def test_an_object_noun_alone_is_no_purpose():
    if not EMB.available():
        pytest.skip(f"text embedder unavailable: {EMB.failure()}")
    for text, intent in (("approach the bottle's right side and grasp it", "grasp"),
                         ("elevate the bottle off the surface", "lift"), ("grab the fork's handle", "grasp")):
        assert language.parse(text, EMB).intent == intent, text


def test_low_confidence_answers_the_default_intent_and_says_so():
    p = language.parse("the mug")
    assert p.intent == "grasp" and p.intent_source == "default" and "low confidence" in p.intent_why
    if EMB.available():
        p = language.parse("the mug quantum zebra", EMB)
        assert p.intent == "grasp" and p.intent_source == "default" and "low confidence" in p.intent_why


def test_a_verb_of_use_chooses_the_part_a_person_expects():
    if not EMB.available():
        pytest.skip(f"text embedder unavailable: {EMB.failure()}")
    for text, fam, part in (("crack the walnut open with the hammer", "hammer", "handle"),
                            ("mash the potatoes with the fork", "fork", "handle"),
                            ("enjoy a hot tea from the mug", "mug", "handle")):
        assert R.choose_part(language.parse(text, EMB), fam)[0] == part, text


def test_no_dev_sentence_is_in_the_held_out_set():
    import yaml

    held = yaml.safe_load(open("config/eval/reasoner_composed.yaml"))["composed"]
    held = {s.lower() for t in held for s in t["instructions"]}
    src = open(__file__).read().lower()
    dev = set(re.findall(r'"([a-z][a-z ,\'-]+)"', src))
    assert len(held) >= 150 and not (held & dev), held & dev


def test_the_composed_evaluator_judges_ground_truth_with_the_same_frame():
    from types import SimpleNamespace

    from disco_lab.evals.reasoner_scoring import gt_target, load_eval_set

    def g(fam, col, x, y, s=0.04):
        return SimpleNamespace(family=fam, color=col, part_points={"body": box_cloud((x, y), (s, s, s))})

    gt = [g("fork", "red", 0.5, 0.2), g("fork", "blue", 0.5, 0.0), g("hammer", "black", 0.5, -0.1, 0.06)]
    assert gt_target(gt, {"family": "fork", "rank": {"by": "left", "k": 1}})[0].color == "red"
    assert gt_target(gt, {"family": "fork", "relation": {"kind": "left_of", "anchor": {"family": "hammer"}}})[0] \
        is None  # both forks are left of the hammer: not a clear scene
    assert gt_target(gt, {"family": "fork", "relation": {"kind": "next_to", "anchor": {"family": "hammer"}}})[0] \
        .color == "blue"
    assert gt_target(gt, {"family": "fork", "not_color": ["red"]})[0].color == "blue"
    es = load_eval_set("config/eval/reasoner_composed.yaml")
    cats = {t["category"] for t in es["composed"]}
    assert {"single-clause", "negated attribute", "exclusion", "relation", "superlative/ordinal", "plural-error",
            "unlisted verbs of use"} == cats
