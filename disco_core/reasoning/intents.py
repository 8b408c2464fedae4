"""What the instruction wants done with the object: explicit verb rules, then meaning.

Rules (regular expressions over the normalised words) decide first. A SPECIFIC rule (hand over,
use, pour) is final. A GENERIC one (lift, pick up, grasp) says only how to take the object, so the
rest of the sentence (what it is for: "to drive a nail", "stir the soup") is compared by the offline
text embedder with prototype DESCRIPTIONS of each intent (not with evaluation sentences); a clear
match (similarity >= SPECIFIC_MIN, margin >= MARGIN_MIN, and the purpose words without the object
noun >= WORDS_MIN toward the same intent) overrides the generic verb. With no rule
at all, the best prototype above LOW_MIN decides; below that the default intent answers and the
returned reason says the confidence was low.
"""
from __future__ import annotations

import re

INTENT_RULES = {
    "hand_over": r"\b(hand(s|ing|ed)?\b(?!-)|give|gives|giving|pass|passing|bring|fetch|deliver|offer|toss|"
                 r"let me have|(can|could|may|might) (i|we) (have|get|borrow)|get me|hand it|over to me|to me|"
                 r"so (that )?(the|my|a|our|your) \w+ (can|could|may) (have|take|get|hold)|"
                 # "<verb> me the X" (lend me, throw me, toss us): the speaker receives the object;
                 # "let <someone> have it": another person does
                 r"\b(?!show\b|tell\b|help\b|teach\b)[a-z]+ (me|us) (the|a|an|that|this|your|my|one)|"
                 r"let (the|my|a|an|your|our|his|her|him|them|that) ?\w* (have|hold|take|keep)|"
                 r"i (need|want|would like|'d like) (the|a|an|that|this|your|my))\b",
    "use": r"\b(use|using|utili[sz]e|operate|employ|wield|work with|nail|nails|eat|eating|stab|hammering)\b",
    "pour": r"\b(pour|pouring|decant|empty out|tip out|serve)\b",
    "lift": r"\b(lift|lifting|raise|raising|hoist|elevate|heft|hold up|lift up)\b",
    "pick_up": r"\b(pick|picking|pickup|take|taking|collect|retrieve|remove|get)\b",
    "grasp": r"\b(grasp|grasping|grab|grabbing|grip|gripping|hold|holding|seize|clutch|clasp|catch|pinch|"
             r"take hold|squeeze|clamp|clamping|hook|cradle|wrap|grasps|grabs|holds)\b",
}
INTENT_ORDER = ("hand_over", "use", "pour", "lift", "pick_up", "grasp")
SPECIFIC = ("hand_over", "use", "pour")
DEFAULT = "grasp"
# descriptions of each intent: what a person means by it, in general words
INTENT_PROTOTYPES = {
    "hand_over": ["give the object to a person", "let someone else have the object",
                  "put the object into a person's hand", "deliver the object to a guest or a colleague"],
    "use": ["use an object for the job it is made for", "enjoy a beverage such as coffee or tea from a cup",
            "eat food with a fork", "mix or beat food with a utensil", "hit a nail or a peg with a hammer",
            "break or crack something with a hammer", "do work with a tool", "prick food with the prongs of a fork"],
    "pour": ["pour liquid out of a bottle", "let water flow from a bottle into a glass or a pot",
             "give water to plants from a bottle", "empty the contents of a container", "serve a drink from a bottle"],
    "lift": ["lift the object up", "raise the object off the table"],
    "pick_up": ["pick the object up from the table", "take the object away"],
    "grasp": ["grasp the object and hold it", "hold the object firmly", "move the object"],
}
SPECIFIC_MIN = 0.45   # a purpose phrase that overrides a generic verb
MARGIN_MIN = 0.05
WORDS_MIN = 0.30      # ... whose words without the object noun are this near the same intent
LOW_MIN = 0.35        # below: default intent, "low confidence"
_GENERIC_VERBS = re.compile("|".join(INTENT_RULES[i] for i in ("lift", "pick_up", "grasp")))


def rule(joined: str):
    """First rule intent matching the normalised, space-padded text, or None."""
    return next((i for i in INTENT_ORDER if re.search(INTENT_RULES[i], joined)), None)


def similarities(text: str, embedder) -> dict:
    """{intent: max cosine similarity of text to its descriptions}; embedder: a TextEmbedder."""
    names = list(INTENT_PROTOTYPES)
    protos = [p for k in names for p in INTENT_PROTOTYPES[k]]
    E = embedder.embed([text] + protos)
    sims = E[1:] @ E[0]
    out, i = {}, 0
    for k in names:
        out[k] = float(sims[i:i + len(INTENT_PROTOTYPES[k])].max())
        i += len(INTENT_PROTOTYPES[k])
    return out


def decide(joined: str, rest: list, embedder=None, obj: str = "") -> tuple[str, str, float, str]:
    """(intent, source 'rule'|'embedding'|'default', confidence 0..1, why).

    joined: the instruction's non-negated words, space-padded; rest: its content words not read as
    object, colour, part or spatial words (verbs included); embedder: a TextEmbedder for the
    purpose words, or None for the rules alone; obj: the object phrase ("with the hammer"), added
    to the purpose words for context. An object noun alone is no purpose."""
    hit = rule(joined)
    if hit in SPECIFIC:
        return hit, "rule", 1.0, f"rule: the verb pattern of '{hit}'"
    words = [w for w in rest if not _GENERIC_VERBS.fullmatch(w) and w != "up" and len(w) > 2]
    purpose = " ".join(words + ([obj] if obj and words else []))
    if embedder is not None and purpose and embedder.available():
        sims = similarities(purpose, embedder)
        # the purpose words must carry the meaning by themselves: with the object noun alone, "the
        # mug" already resembles drinking and "the bottle" pouring
        alone = similarities(" ".join(words), embedder)
        best = max(sims, key=sims.get)
        ranked = sorted(SPECIFIC, key=lambda k: -sims[k])
        k, margin = ranked[0], sims[ranked[0]] - sims[ranked[1]]
        if sims[k] >= SPECIFIC_MIN and margin >= MARGIN_MIN and alone[k] >= WORDS_MIN and \
                k == max(SPECIFIC, key=alone.get) and (hit is None or best in SPECIFIC):
            return k, "embedding", sims[k], (f"similarity: '{purpose}' is nearest the '{k}' descriptions "
                                             f"({sims[k]:.2f}, margin {margin:.2f}; the words alone {alone[k]:.2f})")
        if hit is None:
            if sims[best] >= LOW_MIN and alone[best] >= WORDS_MIN:
                return best, "embedding", sims[best], f"similarity: '{purpose}' ~ '{best}' ({sims[best]:.2f})"
            return DEFAULT, "default", sims[best], (f"low confidence: '{purpose}' matches no intent well (best "
                                                    f"'{best}' {sims[best]:.2f}, the words alone "
                                                    f"{alone[best]:.2f}); default '{DEFAULT}'")
    if hit is not None:
        return hit, "rule", 1.0, f"rule: the verb pattern of '{hit}'"
    why = "no embedder" if purpose else "no verb or purpose words"
    return DEFAULT, "default", 0.0, f"low confidence: {why}; default '{DEFAULT}'"
