"""Approach direction asked by an instruction ("from the top", "from the side", "come in from the left").

    ask = approach_from_instruction("grasp the mug from above", object_position=(0.5, 0.1, 0.05))
    ask.direction   # (0, 0, -1): the TCP's approach axis z, base frame (REP 103: x forward, y left, z up)
    ask.label       # "top"
    ask.phrase      # "from above"

The direction is the way the hand *moves* when it closes in, i.e. the TCP's z axis (pointing from
the hand to the object): "from the top" is (0, 0, -1). Sides are named as the operator standing
behind the robot sees the scene (looking along ``view_forward``, default base +x): "from the
left" puts the hand on the operator's left of the object, so it approaches along -left; "from
the front" is the near side (the hand moves away from the operator), "from behind" the far side.
"from the side" with no side named is horizontal, from the robot towards the object (the robot
can reach that side), or ``view_forward`` when the object's position is not given.

Only approach phrases count: "the mug on the left", "the leftmost fork", "the second bottle from
the right" or "by the top" (a part) ask no approach and give None; so does a negated one ("not
from above"): the last non-negated approach phrase wins ("not from the top, from the side" ->
side). A pure function of the text, no ROS, no model.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

#: labels -> how the direction is built (see label_direction)
LABELS = ("top", "below", "side", "left", "right", "front", "behind")

_DET = r"(?:the |its |their |his |her |your |my |our |one |a |an |either )?"
_SIDE_TAIL = r"(?: ?hand)?(?: side| end| flank| face)?"

#: (label, regex over the normalised text); a named side before the generic side so "from the left
#: side" is a left approach. Patterns need an approach word ("from", "approach", "grasp", ...) or are
#: approach words themselves ("top down", "sideways"), so object references never match.
_PATTERNS = [
    ("top", r"\bfrom (?:directly |straight |right |high |up )?(?:above|overhead|on top|up top|the top|top)\b"),
    ("top", r"\btop ?down\b|\bdown from (?:above|the top)\b|\boverhead\b|\bfrom the sky\b"),
    ("top", r"\b(?:straight|vertically|directly) (?:down|downwards?)\b"),
    ("top", r"\b(?:vertical|top|overhead|downward) (?:grasp|grip|approach|pick|pickup|angle)\b"),
    ("top", r"\b(?:gripper|hand|fingers|claw|tool|it) (?:pointing|pointed|facing|aimed|aiming|oriented) "
            r"(?:straight |directly )?down(?:wards?)?\b"),
    ("top", r"\b(?:approach|come|coming|reach|reaching|descend|descending|go|going|move|moving) "
            r"(?:in |it |down |straight )*(?:from )?(?:above|overhead)\b"),
    ("below", r"\bfrom (?:directly |straight |right )?(?:below|beneath|underneath|under)\b|\bbottom ?up\b"),
    ("left", r"\bfrom " + _DET + r"(?:operator'?s |viewer'?s |robot'?s )?left" + _SIDE_TAIL + r"\b"),
    ("right", r"\bfrom " + _DET + r"(?:operator'?s |viewer'?s |robot'?s )?right" + _SIDE_TAIL + r"\b"),
    ("front", r"\bfrom (?:the |its )?(?:front|near side|nearer side|near end|close side|closer side)\b"
              r"|\bfrom (?:in )?front\b|\bfrom (?:this|my|your|our) side\b|\bhead ?on\b"),
    ("behind", r"\bfrom (?:the |its )?(?:behind|back|rear|backside|far side|farther side|further side|far end|"
               r"other side|opposite side)\b|\bfrom behind\b"),
    ("side", r"\bfrom " + _DET + r"(?:side|sides|flank)\b|\bsideways\b|\bside ?(?:on|ways)\b"),
    ("side", r"\b(?:side|lateral|horizontal|sideways) (?:grasp|grip|approach|pick|pickup|angle)\b"),
    ("side", r"\bhorizontally\b|\blaterally\b|\bfrom the robot'?s? side\b"),
    ("side", r"\b(?:gripper|hand|fingers|claw|tool) (?:level|horizontal|pointing sideways|facing sideways)\b"),
]
_COMPILED = [(lab, re.compile(rx)) for lab, rx in _PATTERNS]

#: words that, a few tokens before a "from the left/right" in the same clause, make it an ordinal
#: reference ("the second bottle from the right", "third one from the left", "counting from the left")
_ORDINAL = re.compile(r"\b(?:first|second|third|fourth|fifth|sixth|last|next|1st|2nd|3rd|\d+th|counting|"
                      r"numbered|count)\b")
_NEGATION = re.compile(r"\b(?:not|no|never|dont|don't|do not|avoid|avoiding|without|rather than|instead of|"
                       r"except|but not)\b")
_CLAUSE = re.compile(r"[,;.!?]| but | then | and then | instead ")


@dataclass(frozen=True)
class ApproachAsk:
    direction: tuple            # (3,) unit, base frame: the TCP's approach axis z
    label: str                  # one of LABELS
    phrase: str                 # the words that asked it (normalised)


def _normalise(text: str) -> str:
    t = str(text).lower().replace("\u2019", "'")
    t = re.sub(r"[-_/]", " ", t)
    t = re.sub(r"[^a-z0-9', ;.!?]", " ", t)
    return re.sub(r"\s+", " ", t).strip()


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise ValueError(f"zero vector {v.tolist()}")
    return v / n


def label_direction(label: str, object_position, robot_position, view_forward) -> np.ndarray:
    """(3,) unit, base frame: the way the hand moves in when it comes "from the <label>" (one of
    LABELS) for an operator looking along view_forward; the generic "side" goes from the robot
    towards object_position."""
    fwd = np.asarray(view_forward, float).copy()
    fwd[2] = 0.0
    fwd = _unit(fwd)
    left = np.cross([0.0, 0.0, 1.0], fwd)            # REP 103: z up, left = z x forward
    if label == "top":
        return np.array([0.0, 0.0, -1.0])
    if label == "below":
        return np.array([0.0, 0.0, 1.0])
    if label == "left":                              # hand on the viewer's left, moving right
        return -left
    if label == "right":
        return left
    if label == "front":                             # hand on the near side, moving away from the viewer
        return fwd
    if label == "behind":
        return -fwd
    # generic side: horizontal, from the robot towards the object
    if object_position is not None:
        d = np.asarray(object_position, float)[:3] - np.asarray(robot_position, float)[:3]
        d[2] = 0.0
        if np.linalg.norm(d) > 1e-6:
            return _unit(d)
    return fwd


def _is_reference(text: str, start: int, label: str) -> bool:
    """True when the match at ``start`` is part of an ordinal object reference, not an approach."""
    if label not in ("left", "right", "front", "behind"):
        return False
    before = _clause_before(text, start).split()[-4:]
    return bool(_ORDINAL.search(" ".join(before)))


def _clause_before(text: str, start: int) -> str:
    head = text[:start]
    cuts = [m.end() for m in _CLAUSE.finditer(head)]
    return head[cuts[-1]:] if cuts else head


def _negated(text: str, start: int) -> bool:
    before = " ".join(_clause_before(text, start).split()[-4:])
    return bool(_NEGATION.search(before))


def approach_matches(text: str) -> list:
    """Every approach phrase of the text: [(start, end, label, negated)], in text order, overlapping
    matches resolved for the earliest pattern (named sides before the generic side)."""
    t = _normalise(text)
    found = []
    for lab, rx in _COMPILED:
        for m in rx.finditer(t):
            if any(m.start() < e and s < m.end() for s, e, _, _ in found):
                continue
            if _is_reference(t, m.start(), lab):
                continue
            found.append((m.start(), m.end(), lab, _negated(t, m.start())))
    return sorted(found)


def approach_from_instruction(text: str, object_position=None, robot_position=(0.0, 0.0, 0.0),
                              view_forward=(1.0, 0.0, 0.0)) -> ApproachAsk | None:
    """The approach direction an instruction asks, or None when it asks none.

    text: the instruction; object_position: (3,) base frame, the target's centroid (only "from the
    side" with no side named uses it); robot_position: (3,) base frame of the robot's base;
    view_forward: (3,) the horizontal direction the operator looks along (behind the robot: +x).
    Returns ApproachAsk(direction (3,) unit base frame, label, phrase)."""
    t = _normalise(text)
    kept = [m for m in approach_matches(text) if not m[3]]
    if not kept:
        return None
    s, e, lab, _ = kept[-1]
    d = label_direction(lab, object_position, robot_position, view_forward)
    return ApproachAsk(tuple(float(x) for x in d), lab, t[s:e])


def approach_keyframe(instruction: str, point, part: str, object_position=None):
    """The TYPE_APPROACH keyframe an instruction asks (types.KeyframeOut at the part's key point
    (3,), base frame, with the direction), or None: the same for every reasoner backend."""
    from .types import TYPE_APPROACH, KeyframeOut

    ask = approach_from_instruction(instruction, object_position=object_position)
    if ask is None:
        return None
    return KeyframeOut(np.asarray(point, float), (True, True, True), part,
                       f"approach the {part or 'object'} {ask.phrase}", TYPE_APPROACH, tuple(ask.direction))
