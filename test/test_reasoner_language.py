"""Instruction parsing: objects, synonyms, colours, parts, intents, spatial words, negation."""
import re

import pytest

from disco_core.reasoning import language
from disco_core.reasoning.embedder import TextEmbedder
from disco_core.reasoning.language import parse
from disco_core.reasoning.offline import OfflineReasoner

R = OfflineReasoner()
EMB = TextEmbedder()  # this module's own; loads on the first test that needs it


@pytest.mark.parametrize("text,family,part,intent", [
    ("grasp the mug rim", "mug", "rim", "grasp"),
    ("Grab the coffee cup by its handle!", "mug", "handle", "grasp"),
    ("lift the water bottle", "bottle", None, "lift"),
    ("hand over the mallet", "hammer", None, "hand_over"),
    ("please pass me the fork", "fork", None, "hand_over"),
    ("pour from the bottle", "bottle", None, "pour"),
    ("use the hammer", "hammer", None, "use"),
    ("pick up the tin", "can", None, "pick_up"),
    ("grip the hammer by its grip", "hammer", "handle", "grasp"),
])
def test_rules(text, family, part, intent):
    p = parse(text)
    assert p.family == family and p.intent == intent
    assert (p.part_concepts[0] if p.part_concepts else None) == part


def test_colours_sides_and_negation():
    p = parse("take the crimson bottle on its left side")
    assert p.color == "red" and p.side == "left" and p.side_is_part
    p = parse("grab the leftmost mug")  # a ranking among objects, not a part side
    assert p.reference.rank.by == "left" and p.side is None
    p = parse("pick up the hammer without touching the head")
    assert p.negated_parts == ["head"] and not p.part_concepts
    p = parse("hold the fork by the handle, not the tines")
    assert p.part_concepts == ["handle"] and p.negated_parts == ["head"]
    p = parse("give me the mug so that I can hold the handle")
    assert p.receiver_parts == ["handle"] and not p.part_concepts and p.intent == "hand_over"
    p = parse("can you grasp the can")  # modal 'can' vs the noun
    assert p.family == "can"
    p = parse("avoid the box and lift the cup")
    assert p.family == "mug" and p.negated_families == ["box"] and p.intent == "lift"


@pytest.mark.parametrize("text,family,part", [
    ("give me the mug", "mug", {"body", "rim"}),
    ("hand over the hammer", "hammer", {"head"}),
    ("hand over the fork", "fork", {"head"}),
    ("use the hammer", "hammer", {"handle"}),
    ("pick up the fork", "fork", {"handle"}),
    ("lift the bottle", "bottle", {"body"}),
    ("pick up the mallet without touching the head", "hammer", {"handle"}),
    ("give me the cup, don't grab the body", "mug", {"rim"}),
    ("clamp the heavy end of the hammer", "hammer", {"head"}),
    ("hold the fork by its slim end", "fork", {"handle"}),
])
def test_conventions(text, family, part):
    p = parse(text)
    assert R.choose_part(p, family)[0] in part


def test_embedder_resolves_unknown_synonyms_and_rejects_unrelated_nouns():
    if not EMB.available():
        pytest.skip(f"text embedder unavailable: {EMB.failure()}")
    p = parse("grasp the tumbler", EMB)
    assert p.family == "mug" and p.family_source == "embedding"
    p = parse("grasp the banana", EMB)
    assert p.family is None and p.unknown_object == "banana"
    p = parse("could you fetch the mug", EMB)
    assert p.intent == "hand_over"
    p = parse("elevate the bottle a little", EMB)  # no rule verb -> intent from the embedder or lift rule
    assert p.intent == "lift"


def test_no_eval_instruction_appears_verbatim_in_vocabulary_or_rules():
    from disco_lab.evals.reasoner_scoring import load_eval_set

    sets = [load_eval_set(f"config/eval/{n}.yaml") for n in
            ("reasoner_instructions", "reasoner_heldout", "reasoner_heldout2")]
    composed = load_eval_set("config/eval/reasoner_composed.yaml")["composed"]
    vocab = [v.lower() for v in language.vocabulary()]
    import importlib

    src = "".join(open(importlib.import_module(f"disco_core.reasoning.{m}").__file__).read().lower()
                  for m in ("language", "offline", "references", "resolve", "intents"))
    sentences = [s for es in sets for t in es["tasks"] for s in t["instructions"]] + \
        [n["instruction"] for es in sets for n in es["negatives"]] + [s for t in composed for s in t["instructions"]]
    assert len(sentences) >= 150
    for s in sentences:
        norm = re.sub(r"\s+", " ", s.lower().replace("{color}", "").strip(" ?!.,"))
        assert norm not in vocab, s
        # a whole instruction (3+ words) never sits in the rule sources either
        if len(norm.split()) >= 3:
            assert norm not in src, s
