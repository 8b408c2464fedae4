"""Composed references in an instruction: relations, superlatives / ordinals, plurals, "the other one".

``find(tokens, object_at, color_at)`` reads the token list ``language.parse`` built and returns a
``Reference`` plus the token positions it consumed (so the parser does not read "left of the hammer"
as a side word, or the anchor "the bottle" of "the mug next to the bottle" as the target).

Spatial words (docs/reasoner.md): REP 103 base frame seen by an operator standing behind the robot,
looking where the robot looks: left = +y, right = -y, behind / at the back = +x (farther from the
robot), in front = -x; "you", "me", "the robot" = the robot base. Only word patterns live here; the
geometry that applies them is ``resolve.py``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

# relation phrases (token tuples) -> kind; an anchor noun phrase must follow within ANCHOR_SPAN tokens
RELATION_PHRASES = {
    "next_to": ["next to", "beside", "alongside", "adjacent to", "close to", "closest to", "nearest to", "nearest",
                "closest", "near to", "near", "by", "right next to", "right beside", "nearer to", "nearer",
                "closer to", "beside of", "at the side of"],
    "left_of": ["left of", "to the left of", "on the left of", "on the left side of", "on the left-hand side of",
                "left-hand side of", "to the left side of", "at the left of"],
    "right_of": ["right of", "to the right of", "on the right of", "on the right side of",
                 "on the right-hand side of", "right-hand side of", "to the right side of", "at the right of"],
    "behind": ["behind", "in back of", "further back than", "farther back than", "beyond", "back of",
               "farther away than", "further away than", "past"],
    "in_front_of": ["in front of", "before", "further forward than", "farther forward than", "ahead of",
                    "in front"],
}
ANCHOR_SPAN = 4
TARGET_WORDS = {"one", "object", "thing", "item", "anything", "something", "whatever", "whichever"}
ANCHOR_STARTS = {"the", "that", "this", "a", "an", "your", "my", "to"}  # "nearest the bottle", not "nearest mug"
# words that name the robot / the speaker as the reference point ("closest to you")
SELF_WORDS = {"you", "me", "robot", "yourself", "us", "base", "myself", "gripper", "arm"}

# superlative / comparative words -> ranking key (resolve.RANK_KEYS)
RANK_WORDS = {
    "left": ["leftmost", "left-most", "far left", "furthest left", "farthest left", "most left", "left end",
             "extreme left"],
    "right": ["rightmost", "right-most", "far right", "furthest right", "farthest right", "most right",
              "right end", "extreme right"],
    "front": ["frontmost", "front-most", "foremost", "front"],
    "back": ["rearmost", "backmost", "back-most", "rear-most", "hindmost", "back", "rear", "far end"],
    "near": ["nearest", "closest", "nearer", "closer"],
    "far": ["farthest", "furthest", "farther", "further", "most distant", "far away", "far"],
    "big": ["biggest", "bigger", "largest", "larger", "big", "large", "huge", "chunkiest", "bulkiest", "fattest",
            "fatter", "wider", "widest"],
    "small": ["smallest", "smaller", "littlest", "little", "small", "tiny", "tiniest", "tinier", "slimmer",
              "slimmest", "thinner", "thinnest"],
    "tall": ["tallest", "taller", "highest", "higher", "tall"],
    "short": ["shortest", "shorter", "lowest", "short", "stubbier", "stubbiest"],
    "middle": ["middle", "center", "centre", "central", "in-between", "between"],
}
ORDINALS = {"first": 1, "1st": 1, "second": 2, "2nd": 2, "third": 3, "3rd": 3, "fourth": 4, "4th": 4, "last": -1}
DIRECTION_AFTER_FROM = {"left": "left", "right": "right", "front": "front", "back": "back", "near": "near",
                        "nearest": "near", "closest": "near", "far": "far", "rear": "back"}

PLURAL_QUANTIFIERS = {"both", "all", "every", "each", "two", "three", "four", "pair", "couple", "several",
                      "multiple", "2", "3", "4"}
CONJUNCTIONS = [("and",), ("plus",), ("as", "well", "as"), ("together", "with"), ("along", "with"), ("&",),
                ("and", "also"), ("then", "the")]
OTHER_WORDS = {"other", "another", "remaining", "else"}


@dataclass
class Relation:
    kind: str                 # next_to | left_of | right_of | behind | in_front_of
    anchor_family: str | None
    anchor_color: str | None
    words: str


@dataclass
class Rank:
    by: str                   # left | right | front | back | near | far | big | small | tall | short | middle
    k: int = 1                # 1 = the most; -1 = the last
    words: str = ""


@dataclass
class Reference:
    relation: Relation | None = None
    rank: Rank | None = None
    plural: str = ""          # why the instruction asks for more than one object ("" if it does not)
    other: bool = False       # "the other one", "another bottle"
    consumed: set = field(default_factory=set)


def _at(tokens, i, phrase) -> bool:
    return tuple(tokens[i:i + len(phrase)]) == phrase


def _index(d):
    return sorted(((tuple(p.split()), k) for k, ps in d.items() for p in ps), key=lambda kv: -len(kv[0]))


_REL = _index(RELATION_PHRASES)
_RANK = _index(RANK_WORDS)
_SKIP = {"the", "a", "an", "that", "this", "those", "one", "is", "are", "which", "it", "its", "to", "of"}


def _anchor(tokens, j, object_at, color_at):
    """(family, colour, end) of the noun phrase starting at j, or None. The robot/speaker: ("self", None, end)."""
    col = None
    for k in range(j, min(len(tokens), j + ANCHOR_SPAN)):
        if tokens[k] in SELF_WORDS:
            return "self", None, k + 1
        if k in color_at:
            col = color_at[k]
            continue
        if k in object_at:
            return object_at[k][0], col, k + object_at[k][1]
        if tokens[k] not in _SKIP:
            return None
    return None


def find(tokens: list, object_at: dict, color_at: dict, negated: list) -> Reference:
    """tokens: normalised words; object_at: {position: (family, n tokens)}; color_at: {position: colour};
    negated: per position, inside a negation scope."""
    ref = Reference()
    n = len(tokens)
    i = 0
    while i < n:
        if negated[i]:
            i += 1
            continue
        hit = next(((ph, k) for ph, k in _REL if _at(tokens, i, ph)), None)
        # a relation relates a target named before it ("the fork left of the hammer"); with no noun
        # before, "the left-hand side of the bottle" names a part of the target
        if hit and ref.relation is None and (any(k < i for k in object_at) or
                                             any(t in TARGET_WORDS for t in tokens[:i])):
            ph, kind = hit
            j = i + len(ph)
            a = _anchor(tokens, j, object_at, color_at) if j < n and (tokens[j] in ANCHOR_STARTS or
                                                                     tokens[j] in SELF_WORDS) else None
            if a is not None and not (a[0] == "self" and kind != "next_to"):
                fam, col, end = a
                if fam == "self":   # "the mug closest to you" is a ranking by distance to the robot
                    ref.rank = Rank("near", 1, " ".join(tokens[i:end]))
                else:
                    ref.relation = Relation(kind, fam, col, " ".join(tokens[i:end]))
                ref.consumed.update(range(i, end))
                i = end
                continue
        # "farthest/furthest from you", "away from you"
        if tokens[i] in ("farthest", "furthest", "far", "away") and i + 1 < n and tokens[i + 1] == "from":
            a = _anchor(tokens, i + 2, object_at, color_at)
            if a is not None and a[0] == "self":
                ref.rank = Rank("far", 1, " ".join(tokens[i:a[2]]))
                ref.consumed.update(range(i, a[2]))
                i = a[2]
                continue
        if tokens[i] in ORDINALS and ref.rank is None:
            r = _ordinal(tokens, i, object_at)
            if r is not None:
                ref.rank, used = r
                ref.consumed.update(used)
            i += 1
            continue
        hit = next(((ph, k) for ph, k in _RANK if _at(tokens, i, ph)), None)
        if hit and ref.rank is None:
            ph, by = hit
            after = tokens[i + len(ph):i + len(ph) + 4]
            side = _side_after(after) if by in ("far", "near") else None
            if side:  # "furthest to the left", "farthest on the right"
                end = i + len(ph) + side[1]
                ref.rank = Rank(side[0], 1, " ".join(tokens[i:end]))
                ref.consumed.update(range(i, end))
                i = end
                continue
            # adjectives of size / position select an object only when they qualify a noun (or "one")
            # or follow "the ... at the": "the middle fork", "the mug at the back"; "in the middle
            # of the mug" stays a part word
            nxt = tokens[i + len(ph):i + len(ph) + 3]
            nxt = nxt[:nxt.index("of")] if "of" in nxt else nxt   # "the front of the mug" is a part
            qualifies = any(i + len(ph) + q in object_at or t in ("one", "object", "thing", "item")
                            for q, t in enumerate(nxt))
            at_the = i >= 2 and tokens[i - 1] == "the" and tokens[i - 2] in ("at", "on", "in") and \
                not any(k2 in object_at for k2 in range(i + len(ph), min(n, i + len(ph) + 2))) and \
                (i + len(ph) >= n or tokens[i + len(ph)] not in ("of",)) and by in ("left", "right", "back", "front",
                                                                                    "far")
            if (qualifies or at_the) and not (by in ("front", "back") and not at_the and _part_follows(tokens, i)):
                ref.rank = Rank(by, 1, " ".join(tokens[i:i + len(ph)]))
                ref.consumed.update(range(i, i + len(ph)))
                if at_the:
                    ref.consumed.update({i - 1, i - 2})
                i += len(ph)
                continue
        i += 1
    ref.other = any(t in OTHER_WORDS and not negated[k] and k not in ref.consumed for k, t in enumerate(tokens))
    ref.plural = plural_reason(tokens, object_at, negated, ref)
    return ref


def _ordinal(tokens, i, object_at):
    """(Rank, consumed positions) for "the second bottle from the right" (direction within 5 tokens)
    or a bare "the second mug" (counted from the left, as an operator reads the row); else None."""
    n, k = len(tokens), ORDINALS[tokens[i]]
    for j in range(i + 1, min(n, i + 6)):
        if tokens[j] == "from":
            for q in range(j + 1, min(n, j + 3)):
                if tokens[q] in DIRECTION_AFTER_FROM:
                    return Rank(DIRECTION_AFTER_FROM[tokens[q]], k, " ".join(tokens[i:q + 1])), {i, *range(j, q + 1)}
            return None
    if any(q in object_at or tokens[q] == "one" for q in range(i + 1, min(n, i + 4))):
        return Rank("left", k, tokens[i]), {i}
    return None


def _side_after(after):
    """('left' | 'right', tokens used) for "to the left", "on the right", "left" after far/near words."""
    for q, t in enumerate(after[:3]):
        if t in ("left", "right"):
            return (t, q + 1) if all(w in ("to", "the", "on") for w in after[:q]) else None
    return None


def _part_follows(tokens, i) -> bool:
    return i + 1 < len(tokens) and tokens[i + 1] in ("side", "end", "half", "face", "part", "edge")


def plural_reason(tokens, object_at, negated, ref: Reference) -> str:
    """Why the instruction asks for several objects at once ('' if it does not)."""
    n = len(tokens)
    for k, t in enumerate(tokens):
        if negated[k] or t not in PLURAL_QUANTIFIERS:
            continue
        if t == "all" and k + 1 < n and tokens[k + 1] in ("but", "except"):
            continue
        nearby = range(k + 1, min(n, k + 5))
        if t in ("both", "every", "each") or any(q in object_at or tokens[q] in ("objects", "things", "items", "of",
                                                                                 "them", "these", "those")
                                                 for q in nearby):
            return f"'{t}' asks for more than one object"
    for k, (fam, m) in object_at.items():
        last = tokens[k + m - 1]
        if negated[k] or k in ref.consumed or not _is_plural_noun(last):
            continue
        if k >= 2 and tokens[k - 1] == "the" and tokens[k - 2] in ("of", "from", "among", "between"):
            continue  # "one of the mugs", "the left one of the mugs"
        if k >= 1 and tokens[k - 1] in ("of", "among"):
            continue
        return f"'{' '.join(tokens[k:k + m])}' names several objects"
    # "between the mug and the bottle" names two references, not two targets
    pos = [k for k in sorted(object_at) if not negated[k] and k not in ref.consumed
           and "between" not in tokens[max(0, k - 7):k]]
    for a, b in zip(pos, pos[1:]):
        between = tokens[a + object_at[a][1]:b]
        if any(tuple(between[q:q + len(c)]) == c for c in CONJUNCTIONS for q in range(len(between))):
            return (f"'{' '.join(tokens[a:a + object_at[a][1]])}' and '{' '.join(tokens[b:b + object_at[b][1]])}' "
                    "are two objects")
    return ""


def _is_plural_noun(w: str) -> bool:
    return (w.endswith("s") and not w.endswith("ss") and len(w) > 3) or w in ("boxes",)
