"""The cell's object vocabulary: which families exist, their parts, the colours, and the words for them.

One module, each fact once. The simulator builds and paints its objects from it
(``sim_bridge.objects``), the offline reasoner reads instructions with its words
(``disco_core.reasoning.language``) and the grasp-task predicates check part names against it
(``disco_core.grasps.tasks``). Pure data: no numpy, no ROS, no simulator.

Families
    ``BENCHMARK_FAMILIES``: the four graspable object families of the paper's evaluation (its 16
    tasks are four per family); ``DISTRACTOR_FAMILIES``: clutter the cell also knows, recognises and
    may be asked about, but no task is set on. ``ALL_FAMILIES`` = both, in that order (the order
    seeds draw from, so it is part of every simulated scene: do not reorder).

Parts
    ``FAMILY_PARTS[family]``: the family's parts as the simulated objects name their geoms
    (``obj<id>:<family>:<part>:<k>``) and as a grasp trial reports the parts each finger touched.
    The reasoner's part WORDS (``PART_WORDS``) name part *concepts* ("handle", "top", "side", ...);
    which part of a family a concept means is the reasoner's reading
    (``disco_core.reasoning.language.PART_CONCEPTS``).

Colours
    ``PALETTE``: name -> (r, g, b) in 0..1, the colours the simulator paints objects (the order
    seeds draw from: do not reorder). ``COLOR_NAMES``: every name perception may give an object's
    pixels (``disco_core.perception.color``): the palette's, and "gray" for a dim achromatic object
    (a black object in shade reads gray). ``COLOR_WORDS``: colour name -> the words that mean it.

Synonyms
    ``OBJECT_WORDS``: family -> the nouns that name it (multi-word allowed, singular; the parser
    also reads plurals); ``PART_WORDS``: part concept -> its words; ``COLOR_WORDS`` above.
"""
from __future__ import annotations

#: the paper's four graspable benchmark families
BENCHMARK_FAMILIES = ("mug", "bottle", "hammer", "fork")
#: clutter: recognised and nameable, no grasp task is set on them
DISTRACTOR_FAMILIES = ("box", "can")
ALL_FAMILIES = BENCHMARK_FAMILIES + DISTRACTOR_FAMILIES

#: family -> its parts, as the simulated objects name their geoms and trials report touches
FAMILY_PARTS = {
    "mug": ("rim", "handle", "body", "bottom"),
    "bottle": ("cap", "neck", "body", "bottom"),
    "hammer": ("handle", "head"),
    "fork": ("handle", "head"),
    "box": ("body",),
    "can": ("body", "top"),
}

#: colour name -> (r, g, b) 0..1 the simulator paints (linear-ish sRGB); instructions use the names
PALETTE = {
    "red": (0.80, 0.10, 0.10),
    "green": (0.10, 0.60, 0.15),
    "blue": (0.10, 0.25, 0.85),
    "yellow": (0.95, 0.85, 0.10),
    "white": (0.92, 0.92, 0.90),
    "black": (0.07, 0.07, 0.07),
    "orange": (0.95, 0.45, 0.05),
    "purple": (0.50, 0.15, 0.65),
}
#: every colour name perception may give: the palette's, plus gray (a dim achromatic object)
COLOR_NAMES = tuple(PALETTE) + ("gray",)

#: family -> nouns (multi-word allowed)
OBJECT_WORDS = {
    "mug": ["mug", "cup", "teacup", "coffee cup", "tea cup", "coffee mug", "tea mug", "beaker"],
    "bottle": ["bottle", "flask", "water bottle", "soda bottle", "wine bottle", "drink bottle"],
    "hammer": ["hammer", "mallet", "claw hammer", "sledgehammer"],
    "fork": ["fork", "dinner fork", "table fork", "salad fork"],
    "box": ["box", "carton", "package", "parcel", "crate", "cube", "block", "brick"],
    "can": ["can", "tin", "soda can", "tin can", "canister"],
}

#: colour name (one of COLOR_NAMES) -> words
COLOR_WORDS = {
    "red": ["red", "crimson", "scarlet", "maroon", "ruby", "cherry"],
    "orange": ["orange", "amber", "tangerine"],
    "yellow": ["yellow", "golden", "gold", "lemon", "mustard"],
    "green": ["green", "lime", "olive", "emerald"],
    "blue": ["blue", "navy", "azure", "cobalt", "turquoise", "cyan", "teal"],
    "purple": ["purple", "violet", "magenta", "lilac", "lavender", "mauve"],
    "white": ["white", "ivory", "cream"],
    "black": ["black", "ebony", "jet"],
    "gray": ["gray", "grey", "silver"],
}

#: part concept -> words; what a concept means on each family: reasoning.language.PART_CONCEPTS
PART_WORDS = {
    "handle": ["handle", "grip", "shaft", "haft", "stem", "grip part", "grip end", "hilt", "helve", "loop", "ear"],
    "rim": ["rim", "lip", "brim", "mouth", "opening", "edge", "rims"],
    "top": ["top", "upper part", "upper end", "top end", "above", "upper"],
    "bottom": ["bottom", "base", "underside", "foot", "underneath", "lower part", "lower end", "below", "bottoms"],
    "body": ["body", "middle", "belly", "barrel", "centre", "center", "main part", "cylinder", "waist", "midsection",
             "outside", "exterior", "wall"],
    "side": ["side", "sides", "flank", "flanks"],
    "head": ["head", "tines", "prongs", "prong", "tine", "striking end", "business end", "working end", "face",
             "claw", "metal end", "pointy end", "spikes", "teeth"],
    "cap": ["cap", "lid", "stopper", "cork", "screw top"],
    "neck": ["neck", "throat", "narrow part"],
}
