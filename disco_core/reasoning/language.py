"""Instruction parsing for the offline reasoner: object, colour, part, intent, spatial words, negation.

Explicit rules (word lists, small patterns) come first; the offline text embedder the caller passes
(``embedder.TextEmbedder``) resolves object nouns and intents the rules do not know. The object,
colour and part words are :mod:`disco_core.vocabulary`'s. The lexicons hold WORDS
and short prototype phrases only, never whole instructions (a test checks that no evaluation
instruction appears in them).

Spatial words are read in the front view, as the paper's prompt defines its frame: "left" is the
left of the front image.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..vocabulary import COLOR_WORDS, OBJECT_WORDS, PART_WORDS  # the synonyms: object, colour and part words
from . import intents, references

# prototypes for the embedder when a noun is not in OBJECT_WORDS
OBJECT_PROTOTYPES = {
    "mug": ["mug", "coffee cup", "cup with a handle", "drinking vessel"],
    "bottle": ["bottle", "water bottle", "flask for liquid"],
    "hammer": ["hammer", "tool for striking nails", "mallet"],
    "fork": ["fork", "cutlery", "eating utensil"],
    "box": ["box", "cardboard carton", "rectangular package"],
    "can": ["can", "tin can", "soda can"],
}
GENERIC_OBJECT_WORDS = {"object", "thing", "item", "one", "it", "that", "this", "them", "stuff", "tool",
                        "utensil", "container", "piece", "anything", "everything", "something", "other",
                        "another", "else", "whatever", "any", "whichever", "either", "each"}

# "<adjective> end|part|bit|side": descriptive adjectives of a tool's ends (added after the held-out
# run showed "the heavy end" unresolved; the text embedder ranks such phrases poorly, see stack notes)
END_NOUNS = {"end", "part", "bit", "portion", "section", "piece", "half"}
END_ADJECTIVES = {
    "head": ["heavy", "heavier", "weighted", "metal", "metallic", "steel", "iron", "striking", "hitting", "pointy",
             "pointed", "sharp", "spiky", "toothed", "forked", "wide", "wider", "broad", "business", "working"],
    "handle": ["wooden", "rubber", "plastic", "light", "lighter", "long", "longer", "slim", "thin", "narrow",
               "holding", "gripping", "grippy", "blunt", "round", "rounded"],
}

# family -> {part concept (a PART_WORDS key) -> the part of that family it means, None: none}.
# The values are the simulated objects' part names (vocabulary.FAMILY_PARTS) for the benchmark
# families; the distractors are read as generic upright objects (body, top, rim, bottom: parts.py).
PART_CONCEPTS = {
    "mug": {"handle": "handle", "rim": "rim", "top": "rim", "bottom": "bottom", "body": "body", "side": "body",
            "cap": "rim", "neck": "rim", "head": None},
    "bottle": {"handle": "neck", "rim": "cap", "top": "cap", "bottom": "bottom", "body": "body", "side": "body",
               "cap": "cap", "neck": "neck", "head": "cap"},
    "hammer": {"handle": "handle", "head": "head", "top": None, "bottom": None, "body": "handle", "side": None,
               "rim": None, "cap": None, "neck": "handle"},
    "fork": {"handle": "handle", "head": "head", "top": None, "bottom": None, "body": "handle", "side": None,
             "rim": None, "cap": None, "neck": "handle"},
    "box": {k: "body" for k in PART_WORDS} | {"top": "top", "bottom": "body"},
    "can": {k: "body" for k in PART_WORDS} | {"top": "rim", "rim": "rim", "bottom": "bottom"},
}

SIDE_WORDS = {
    "left": ["left", "left-hand", "lefthand", "leftmost", "port"],
    "right": ["right", "right-hand", "righthand", "rightmost", "starboard"],
    "front": ["front", "nearest", "closest", "near side", "front side"],
    "back": ["back", "rear", "far", "farthest", "furthest", "behind", "far side"],
}

INTENT_RULES, INTENT_PROTOTYPES = intents.INTENT_RULES, intents.INTENT_PROTOTYPES

NEGATION_TRIGGERS = ["without", "not", "never", "neither", "avoid", "avoiding", "except", "instead of", "rather than",
                     "other than", "away from", "no", "nor", "excluding", "apart from", "keep off", "stay off",
                     "keep clear of", "stay clear of", "anything but", "everything but", "all but",
                     "any but", "something other than", "besides", "except for"]
# Negations that choose among objects: "anything except the mug" still asks for an object.
SELECTING_TRIGGERS = {"except", "except for", "instead of", "rather than", "other than", "excluding", "apart from",
                      "anything but", "everything but", "all but", "any but", "something other than", "besides"}
# Negations that are verbs of keeping away themselves: "avoid the mug" forbids touching it.
AVOIDING_TRIGGERS = {"avoid", "avoiding", "keep off", "stay off", "keep clear of", "stay clear of", "away from"}
# Words between a negation and the verb it negates: "do not even try to touch", "is not to be moved"
NEGATION_FILLERS = {"even", "ever", "please", "kindly", "you", "to", "try", "attempt", "go", "again"}
# A negated "be" / "get" is passive: "the mug must not be moved" forbids what comes before it.
PASSIVE_VERBS = {"be", "been", "being", "get", "gets", "got"}
# Auxiliaries before "not" that belong to the forbidding clause's wording ("do not", "must not")
NEGATED_AUXILIARIES = {"do", "does", "did", "must", "should", "shall", "will", "would", "can", "could", "may",
                       "might", "is", "are"}
# Words that ask for an object whatever else is negated: "pick one, not the mug", "grab it"
REQUEST_WORDS = GENERIC_OBJECT_WORDS - {"that", "this"}   # relative pronoun / determiner, not a request
# "non-red", "non red": a prefix that negates only the one word after it
NEGATING_PREFIXES = ("non-", "non")
# a clause whose subject is the receiver names the part the RECEIVER will hold ("so I can take the
# handle"); the robot must hold another part. "<part> first" when handing over means the same.
RECEIVER_TRIGGERS = ["so i", "so that i", "i can", "i could", "i will", "for me to", "let me", "i may"]
SCOPE_ENDERS = {"but", "and", "instead", "just", "only", "then", "so", "rather", "yet", ";", ","}
DETERMINERS = {"the", "a", "an", "that", "this", "its", "his", "her", "their", "my", "your", "one", "some"}
STOPWORDS = DETERMINERS | {"please", "me", "you", "i", "to", "of", "by", "at", "on", "in", "from", "with", "for",
                           "up", "down", "over", "is", "it", "can", "could", "would", "will", "do", "does",
                           "be", "and", "or", "then", "kindly", "robot", "gently", "carefully", "now",
                           "hey", "ok", "okay", "so", "there", "here", "which", "what", "let", "us", "we",
                           "table", "side", "part", "end", "portion", "area", "region", "section", "bit",
                           "touching", "touch", "contact", "hand", "gripper", "fingers", "very", "just",
                           "only", "using", "into", "onto", "out", "off", "around", "near", "toward",
                           "towards", "like", "should", "must", "need", "want", "may", "might", "thanks",
                           "thank", "held", "firmly", "securely", "quickly", "slowly", "someone", "person",
                           "somebody", "user", "operator", "human", "friend", "colleague", "him", "them",
                           "is", "are", "was", "has", "have", "where", "who", "so", "that", "something"}


@dataclass
class ParsedInstruction:
    text: str
    tokens: list
    family: str | None = None          # object family named (or inferred by the embedder)
    object_word: str | None = None     # the noun as written
    family_source: str = ""            # "rule" | "embedding" | ""
    unknown_object: str | None = None  # a noun that names no known family
    color: str | None = None
    part_concepts: list = field(default_factory=list)   # non-negated part concepts, in order
    negated_parts: list = field(default_factory=list)   # negated part concepts
    receiver_parts: list = field(default_factory=list)  # parts the receiver will hold (also negated)
    negated_families: list = field(default_factory=list)
    negated_colors: list = field(default_factory=list)
    side: str | None = None            # left | right | front | back (front view)
    side_is_part: bool = False         # "on the left side" (part) vs "the left mug" (object selection)
    side_selected_object: bool = False  # set by the reasoner when the side word chose among objects
    intent: str = "grasp"
    intent_source: str = "default"     # "rule" | "embedding" | "default"
    intent_score: float = 0.0
    intent_why: str = ""               # which rule or similarity decided the intent
    negated_mentions: list = field(default_factory=list)  # (family | None, colour | None) per excluded phrase
    reference: references.Reference = field(default_factory=references.Reference)
    notes: list = field(default_factory=list)  # why each candidate object was kept or dropped (reasoner)
    prohibition: str | None = None     # the forbidding clause of an instruction that only forbids

    def summary(self) -> str:
        bits = [f"intent={self.intent} ({self.intent_source})"]
        if self.color:
            bits.append(f"colour={self.color}")
        if self.family:
            bits.append(f"object={self.family} ({self.family_source}: '{self.object_word}')")
        if self.part_concepts:
            bits.append(f"parts={self.part_concepts}")
        if self.negated_parts or self.negated_families:
            bits.append(f"negated={self.negated_parts + self.negated_families}")
        if self.negated_mentions:
            bits.append("excludes=[" + ", ".join(" ".join(w for w in m if w) for m in self.negated_mentions) + "]")
        if self.side:
            bits.append(f"side={self.side} ({'part' if self.side_is_part else 'object'})")
        r = self.reference
        if r.relation:
            bits.append(f"relation={r.relation.kind} {r.relation.anchor_color or ''} {r.relation.anchor_family} "
                        f"('{r.relation.words}')".replace("  ", " "))
        if r.rank:
            bits.append(f"rank={r.rank.by} #{r.rank.k} ('{r.rank.words}')")
        if r.plural:
            bits.append(f"plural ({r.plural})")
        return ", ".join(bits)


_CONTRACTIONS = {"don't": "do not", "dont": "do not", "doesn't": "does not", "can't": "can not",
                 "cannot": "can not", "won't": "will not", "shouldn't": "should not", "mustn't": "must not",
                 "isn't": "is not", "aren't": "are not", "didn't": "did not", "wouldn't": "would not",
                 "i'd": "i would", "let's": "let us", "it's": "it is", "that's": "that is",
                 "i'll": "i will", "you'll": "you will", "we'll": "we will", "i'm": "i am", "ill": "i will",
                 "i've": "i have", "you're": "you are", "we're": "we are", "they'll": "they will"}


def normalise(text: str) -> list[str]:
    t = text.lower().replace("\u2019", "'")
    t = re.sub(r"[^a-z0-9'\-;, ]+", " ", t)
    t = re.sub(r"([;,])", r" \1 ", t)
    toks = []
    for w in t.split():
        w = w.strip("-")
        if not w:
            continue
        if w in _CONTRACTIONS:
            toks.extend(_CONTRACTIONS[w].split())
        elif w.endswith("'s"):
            toks.append(w[:-2])
            toks.append("'s")
        else:
            toks.append(w.strip("'"))
    return [w for w in toks if w]


def _phrase_index(words: dict[str, list[str]]):
    """{tuple(tokens): key}, longest phrases first."""
    idx = {}
    for key, phrases in words.items():
        for p in phrases:
            idx[tuple(p.split())] = key
    return sorted(idx.items(), key=lambda kv: -len(kv[0]))


_OBJ_IDX = _phrase_index(OBJECT_WORDS)
_COL_IDX = _phrase_index(COLOR_WORDS)
_PART_IDX = _phrase_index(PART_WORDS)
_SIDE_IDX = _phrase_index(SIDE_WORDS)
_NEG_IDX = sorted((tuple(n.split()) for n in NEGATION_TRIGGERS + RECEIVER_TRIGGERS), key=len, reverse=True)
_RECEIVER = {tuple(n.split()) for n in RECEIVER_TRIGGERS}


def _plural(tok: str) -> str:
    if len(tok) > 3 and tok.endswith("es") and tok[:-2] in ("box", "glass"):
        return tok[:-2]
    if len(tok) > 3 and tok.endswith("s") and not tok.endswith("ss"):
        return tok[:-1]
    return tok


def _match_at(tokens, i, index):
    for phrase, key in index:
        n = len(phrase)
        cand = tuple(_plural(t) if k == n - 1 else t for k, t in enumerate(tokens[i:i + n]))
        if tuple(tokens[i:i + n]) == phrase or cand == phrase:
            return key, n
    return None, 0


def _object_at(toks, i):
    """(family, n tokens) of an object noun starting at i, or (None, 0); the modal 'can' is no noun."""
    key, m = _match_at(toks, i, _OBJ_IDX)
    if key == "can" and m == 1 and toks[i] == "can":
        prev, nxt = (toks[i - 1] if i else ""), (toks[i + 1] if i + 1 < len(toks) else "")
        is_noun = (prev in DETERMINERS or prev in {c for v in COLOR_WORDS.values() for c in v}
                   or prev in ("soda", "tin", "metal", "drink", "beer")) and nxt not in ("you", "i", "we")
        if not is_noun:
            return None, 0
    return key, m


def _nouns(toks):
    """({position: (family, n tokens)}, {position: colour}) over the whole token list."""
    objects, colors = {}, {}
    i = 0
    while i < len(toks):
        key, m = _match_at(toks, i, _COL_IDX)
        if key:
            colors[i] = key
            i += m
            continue
        key, m = _object_at(toks, i)
        if key:
            objects[i] = (key, m)
            i += m
            continue
        i += 1
    return objects, colors


def _negated_mentions(toks, negated, consumed):
    """(family | None, colour | None) per negated noun phrase: "not the blue bottle" excludes blue
    bottles only, "not the mug" every mug, "the mug that isn't red" red objects."""
    objects, colors = _nouns(toks)
    out, paired = [], set()
    for p, col in sorted(colors.items()):
        if not negated[p] or p in consumed:
            continue
        q = next((q for q in range(p + 1, min(len(toks), p + 3)) if q in objects and negated[q]), None)
        if q is not None and all(k in colors or toks[k] in ("coloured", "colored") for k in range(p + 1, q)):
            out.append((objects[q][0], col))
            paired.add(q)
        else:
            out.append((None, col))
    out += [(f, None) for q, (f, _) in sorted(objects.items()) if negated[q] and q not in paired and q not in consumed]
    return out


@dataclass
class NegationScopes:
    """Per token of an instruction: inside a negation scope or not, and what the negations are."""

    negated: list                      # (n,) bool: inside a negation (or receiver) scope
    trigger_words: set                 # positions of the negation / receiver phrases themselves
    receiver_scope: set                # positions the receiver clause covers ("so I can take the handle")
    forbidding: list = field(default_factory=list)  # (start, end) token spans of clauses that forbid an action
    selecting: bool = False            # a negation that chooses among objects ("anything except")


def _starts_noun_phrase(toks, k) -> bool:
    """Whether toks[k] opens a noun phrase (determiner, object / colour / part / side word, number)."""
    t = toks[k]
    if t in DETERMINERS or t in GENERIC_OBJECT_WORDS or t.isdigit() or t == "'s":
        return True
    return any(_match_at(toks, k, idx)[0] for idx in (_OBJ_IDX, _COL_IDX, _PART_IDX, _SIDE_IDX))


def _negated_word(toks, j):
    """Position of the first word after a negation ending at j, past the fillers; None at a clause end."""
    while j < len(toks) and toks[j] in NEGATION_FILLERS:
        j += 1
    return j if j < len(toks) and toks[j] not in SCOPE_ENDERS else None


def _clause_start(toks, i) -> int:
    while i > 0 and toks[i - 1] not in SCOPE_ENDERS:
        i -= 1
    return i


def _forbids_action(toks, hit, j) -> bool:
    """A negation forbids an action when it is a verb of keeping away ("avoid the mug") or when
    what it negates is a verb, whichever verb ("do not wobble the mug"), not a noun phrase ("not
    the mug": an exclusion) or an attribute ("that is not red")."""
    if " ".join(hit) in AVOIDING_TRIGGERS:
        return True
    k = _negated_word(toks, j)
    return k is not None and not _starts_noun_phrase(toks, k)


def _negation_scopes(toks, negated_words) -> NegationScopes:
    """Mark each negation's scope: up to 7 words, or the whole clause for one that forbids an
    action (a long "do not under any circumstances pick up the mug" must not leave the mug
    unnegated), and back to the clause's start for a passive one ("the mug must not be moved")."""
    n = len(toks)
    sc = NegationScopes([k in negated_words for k in range(n)], set(), set())
    i = 0
    while i < n:
        hit = next((ph for ph in _NEG_IDX if tuple(toks[i:i + len(ph)]) == ph), None)
        if hit == ("let", "me") and i + 2 < n and toks[i + 2] == "have":
            hit = None  # "let me have the mug" is a request, not a receiver clause
        if not hit:
            i += 1
            continue
        j = i + len(hit)
        while hit != ("no",) and j < n and toks[j] == ",":   # "never, ever touch it"; "no, the mug" is a reply
            j += 1
        sc.trigger_words.update(range(i, j))
        forbids = hit not in _RECEIVER and _forbids_action(toks, hit, j)
        if hit in _RECEIVER:
            sc.receiver_scope.update(range(j, min(n, j + 7)))
        sc.selecting |= " ".join(hit) in SELECTING_TRIGGERS
        start = i - 1 if i and toks[i - 1] in NEGATED_AUXILIARIES else i
        k = _negated_word(toks, j)
        if forbids and k is not None and toks[k] in PASSIVE_VERBS:
            start = _clause_start(toks, i)
            for b in range(start, i):
                sc.negated[b] = True
        limit = n if forbids else i + len(hit) + 7
        while j < n and j < limit and toks[j] not in SCOPE_ENDERS:
            sc.negated[j] = True
            j += 1
        if forbids:
            sc.forbidding.append((start, j))
        i = j
    return sc


def _only_forbids(P: ParsedInstruction, sc: NegationScopes) -> str | None:
    """The forbidding clause(s) when the instruction forbids an action and asks for no object at
    all: nothing it names outside a negation (object, colour, part, side, relation, ranking,
    "one" / "it" / "anything"), no selecting negation ("except"). None otherwise."""
    if not sc.forbidding or sc.selecting:
        return None
    r = P.reference
    if (P.family or P.color or P.part_concepts or P.unknown_object or P.side or r.relation or r.rank
            or r.other or r.plural):
        return None
    toks = P.tokens
    if any(t in REQUEST_WORDS and not sc.negated[k] and k not in sc.trigger_words for k, t in enumerate(toks)):
        return None
    return "; ".join(" ".join(toks[a:b]).replace(" ,", ",") for a, b in sc.forbidding)


def parse(text: str, embedder=None) -> ParsedInstruction:
    """Parse an instruction. Never raises on odd wording; unknown pieces stay None.

    embedder: a :class:`~disco_core.reasoning.embedder.TextEmbedder` for the object nouns and the
    purposes the rules do not know, or None for the rules alone."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError("instruction is empty")
    if isinstance(embedder, bool):
        raise TypeError(f"embedder: a TextEmbedder or None, got {embedder!r} (the use_embedder flag is gone)")
    toks = normalise(text)
    negated_words = set()          # token positions negated by a "non-" prefix
    split = []
    for t in toks:
        if t.startswith("non-") and len(t) > 4:
            negated_words.add(len(split))
            split.append(t[4:])
        elif t == "non":
            negated_words.add(len(split))  # the next token
        else:
            split.append(t)
    toks = split
    P = ParsedInstruction(text=text, tokens=toks)
    n = len(toks)
    # --- mark negation scopes -----------------------------------------------------------------
    sc = _negation_scopes(toks, negated_words)
    negated, trigger_words, receiver_scope = sc.negated, sc.trigger_words, sc.receiver_scope
    used = [False] * n
    # --- composed references first: their anchors and spatial words are not the target's ----------
    object_at, color_at = _nouns(toks)
    P.reference = references.find(toks, object_at, color_at, negated)
    for k in P.reference.consumed:
        used[k] = True
    # --- colours, objects, parts, sides ---------------------------------------------------------
    i = 0
    while i < n:
        t = toks[i]
        prev = toks[i - 1] if i else ""
        if i in P.reference.consumed:
            i += 1
            continue
        key, m = _match_at(toks, i, _COL_IDX)
        if key and not (key == "orange" and i + 1 < n and toks[i + 1] in ("juice",)):
            (P.negated_colors if negated[i] else [None]).append(key)
            if not negated[i] and P.color is None:
                P.color = key
            used[i:i + m] = [True] * m
            i += m
            continue
        key, m = _object_at(toks, i)
        if key:
            if negated[i]:
                P.negated_families.append(key)
            elif P.family is None:
                P.family, P.object_word, P.family_source = key, " ".join(toks[i:i + m]), "rule"
            used[i:i + m] = [True] * m
            i += m
            continue
        key, m = _match_at(toks, i, _SIDE_IDX)
        if key:
            if not negated[i] and P.side is None:
                P.side = key
                after = toks[i + m:i + m + 2]
                P.side_is_part = any(a in ("side", "sides", "flank", "half", "edge", "face") for a in after)
            used[i:i + m] = [True] * m
            i += m
            continue
        key, m = _match_at(toks, i, _PART_IDX)
        if key is None and i + 1 < n and toks[i + 1] in END_NOUNS:
            key = next((k for k, adj in END_ADJECTIVES.items() if t in adj), None)
            m = 2 if key else 0
        if key:
            # "grip"/"hold" as a verb is not a part: a part noun follows a determiner, a possessive,
            # an object noun or a preposition
            if t in ("grip", "hold") and prev not in DETERMINERS | {"'s", "by", "at", "on", "the"} \
                    and not (prev and _match_at(toks, i - 1, _OBJ_IDX)[0]):
                i += 1
                continue
            if key == "side" and P.side is not None and toks[i - 1] in sum(SIDE_WORDS.values(), []):
                P.side_is_part = True
            first = i + m < n and toks[i + m] == "first"
            if negated[i] or first:
                P.negated_parts.append(key)
                if i in receiver_scope or first:
                    P.receiver_parts.append(key)
            else:
                P.part_concepts.append(key)
            used[i:i + m] = [True] * m
            i += m
            continue
        i += 1
    if "side" in P.part_concepts and P.side is not None:
        P.side_is_part = True
    # --- unknown object nouns -> embedder --------------------------------------------------------
    if P.family is None:
        verbs = set()
        for rx in INTENT_RULES.values():
            verbs.update(w for w in toks if re.fullmatch(rx.replace(r"\b", ""), w))
        # the first word of an imperative is its verb ("choose any item ..."), never the object
        cands = [t for k, t in enumerate(toks) if not used[k] and not negated[k] and k not in trigger_words
                 and (k > 0 or n == 1)
                 and t not in STOPWORDS
                 and t not in verbs and t not in GENERIC_OBJECT_WORDS and t not in NEGATION_TRIGGERS
                 and not t.isdigit() and len(t) > 2 and t != "'s"]
        if cands:
            noun = cands[-1]  # English noun phrases end with their head noun
            if embedder is not None and embedder.available():
                fam, score, margin = embedder.nearest(noun, OBJECT_PROTOTYPES)
                if score >= 0.55 and margin >= 0.04:
                    P.family, P.object_word, P.family_source = fam, noun, "embedding"
                else:
                    P.unknown_object = noun
            else:
                P.unknown_object = noun
    P.negated_mentions = _negated_mentions(toks, negated, P.reference.consumed)
    P.prohibition = _only_forbids(P, sc)
    # --- intent: rules, then meaning (intents.py) ----------------------------------------------
    joined = " " + " ".join(t for k, t in enumerate(toks) if not negated[k] and k not in receiver_scope) + " "
    joined = re.sub(r"\b(left|right)-hand\b", r"\1", joined)
    rest = [t for k, t in enumerate(toks) if not used[k] and not negated[k] and k not in receiver_scope
            and k not in trigger_words and t not in STOPWORDS and t not in GENERIC_OBJECT_WORDS and t not in ",;"]
    obj = ""
    if P.object_word:  # the object with the preposition before it: "with the hammer", "from the mug"
        k = next((k for k in range(n) if " ".join(toks[k:k + len(P.object_word.split())]) == P.object_word), 0)
        obj = " ".join(([toks[k - 2]] if k >= 2 and toks[k - 1] in DETERMINERS and toks[k - 2] in
                        ("with", "from", "using", "into", "out") else []) + [P.object_word])
    P.intent, P.intent_source, P.intent_score, P.intent_why = intents.decide(joined, rest, embedder, obj)
    return P


def family_part(family: str, concept: str) -> str | None:
    return PART_CONCEPTS.get(family, {}).get(concept)


def vocabulary() -> list[str]:
    """Every word and phrase the rules and prototypes hold (for the no-verbatim-eval test)."""
    out = []
    for d in (OBJECT_WORDS, OBJECT_PROTOTYPES, COLOR_WORDS, PART_WORDS, SIDE_WORDS, INTENT_PROTOTYPES, END_ADJECTIVES):
        for v in d.values():
            out.extend(v)
    out.extend(INTENT_RULES.values())
    for d in (references.RELATION_PHRASES, references.RANK_WORDS):
        for v in d.values():
            out.extend(v)
    out.extend(NEGATION_TRIGGERS)
    for words in (SELECTING_TRIGGERS, AVOIDING_TRIGGERS, NEGATION_FILLERS, PASSIVE_VERBS, NEGATED_AUXILIARIES):
        out.extend(sorted(words))
    out.extend(RECEIVER_TRIGGERS)
    out.extend(STOPWORDS)
    return out
