"""The `offline` reasoner backend: language + segmented clouds -> target object and 3D keyframes.

No network, no weights download. Steps, mirroring the paper's three prompts:
1. key steps: parse the instruction (``language.parse``) into object, colour, part, intent, side and
   negation; resolve the target among the segmented objects (category from geometry, colour name
   from the pixels); decide the part to hold by the conventions the paper's tasks imply
   (hand over -> hold the end the receiver does not want; use -> the grip part; lift / pick up ->
   the grip part or the body), honouring named parts, spatial words and negation;
2. key points: locate that part on the object's cloud (``parts.analyse``) and express it in the
   front view's normalised coordinates (for the picture and the reasoning text);
3. the 3D position: the part's key point in the base frame becomes a TYPE_POSITION keyframe.
"""
from __future__ import annotations

import numpy as np

from . import categories, language, parts
from .types import (AMBIGUOUS_OBJECT, NO_OBJECTS, NO_SUCH_OBJECT, SUCCESS, UNSUPPORTED_INSTRUCTION,
                    KeyframeOut, ReasonError, ReasonResult, SceneInput)

# intent -> family -> preferred parts (first available, not negated, wins)
CONVENTIONS = {
    "hand_over": {"mug": ["body", "rim", "bottom"], "bottle": ["neck", "body", "cap"],
                  "hammer": ["head", "handle"], "fork": ["head", "handle"]},
    "use": {"mug": ["handle", "body"], "bottle": ["body", "neck"], "hammer": ["handle", "head"],
            "fork": ["handle", "head"]},
    "pour": {"mug": ["handle", "body"], "bottle": ["body", "neck"], "hammer": ["handle"], "fork": ["handle"]},
    "lift": {"mug": ["body", "handle", "rim"], "bottle": ["body", "neck"], "hammer": ["handle", "head"],
             "fork": ["handle", "head"]},
    "pick_up": {"mug": ["body", "handle", "rim"], "bottle": ["body", "neck"], "hammer": ["handle", "head"],
                "fork": ["handle", "head"]},
    "grasp": {"mug": ["body", "handle", "rim"], "bottle": ["body", "neck"], "hammer": ["handle", "head"],
              "fork": ["handle", "head"]},
}
GENERIC_PARTS = ["body", "top", "bottom"]
NEAR_COLORS = {"white": ("gray",), "black": ("gray",), "gray": ("white", "black")}
SIDE_END = "<side end>"  # lying tools: the end on the named side, decided from the geometry
WHY = {
    "hand_over": "to hand it over, hold the end the receiver does not want so the grip part is offered",
    "use": "to use it, hold its grip part",
    "pour": "to pour, hold it where the wrist can tilt it",
    "lift": "to lift it, hold the grip part or the body",
    "pick_up": "to pick it up, hold the grip part or the body",
    "grasp": "no part named: hold the grip part or the body",
}


class OfflineReasoner:
    name = "offline"

    def __init__(self, use_embedder: bool = True, robot_xy=(0.0, 0.0)):
        self.use_embedder = use_embedder
        self.robot_xy = robot_xy

    # ---------------------------------------------------------------- step 0: labels
    @staticmethod
    def label_objects(scene: SceneInput) -> None:
        for o in scene.objects:
            if not o.label:
                fam, score, sc = categories.recognise(o.points, scene.table_height)
                o.label, o.label_scores = fam, sc

    def reason(self, instruction: str, scene: SceneInput, object_hint: str = "") -> ReasonResult:
        try:
            return self._reason(instruction, scene, object_hint)
        except ReasonError as e:
            return ReasonResult(e.code, e.message, backend=self.name)

    # ---------------------------------------------------------------- step 1: target + part
    def resolve_target(self, P: language.ParsedInstruction, scene: SceneInput, hint: str = ""):
        objs = list(scene.objects)
        if not objs:
            raise ReasonError(NO_OBJECTS, "snapshot.objects is empty: nothing segmented on the table")
        seen = ", ".join(o.describe() for o in objs)
        cands = objs
        h = hint.strip().lower()
        if h:
            if h.isdigit():
                cands = [o for o in cands if o.id == int(h)]
            else:
                words = language.normalise(h)
                cands = [o for o in cands if o.label in words or o.color in words] or []
            if not cands:
                raise ReasonError(NO_SUCH_OBJECT, f"object_hint {hint!r} matches no object (seen: {seen})")
        if P.family is None and P.unknown_object and not P.color:
            raise ReasonError(NO_SUCH_OBJECT, f"'{P.unknown_object}' names no object family the cell knows "
                              f"({', '.join(language.FAMILIES)}); seen: {seen}")
        if P.family:
            fam = [o for o in cands if o.label == P.family]
            if not fam:
                raise ReasonError(NO_SUCH_OBJECT, f"no {P.family} in the scene (seen: {seen})")
            cands = fam
        if P.color:
            col = [o for o in cands if o.color == P.color]
            if not col and P.color in NEAR_COLORS:
                # shading moves white and black objects toward gray; accept gray as the nearest reading
                col = [o for o in cands if o.color in NEAR_COLORS[P.color]]
            if not col:
                what = P.family or "object"
                raise ReasonError(NO_SUCH_OBJECT, f"no {P.color} {what} in the scene (seen: {seen})")
            cands = col
        excluded = self.excluded_objects(P, objs)
        if excluded:
            kept = [o for o in cands if o.id not in excluded]
            if not kept:
                raise ReasonError(NO_SUCH_OBJECT, "every object the instruction could mean is excluded by it: "
                                  + "; ".join(f"{o.describe()} ({excluded[o.id]})" for o in cands))
            cands = kept
        P.side_selected_object = False
        if len(cands) > 1 and P.side and not P.side_is_part:
            cands = [self._pick_side(cands, P.side, scene)]
            P.side_selected_object = True
        if len(cands) > 1:
            raise ReasonError(AMBIGUOUS_OBJECT, f"{len(cands)} objects match "
                              f"'{' '.join(w for w in (P.color, P.family) if w) or 'the instruction'}': "
                              f"{', '.join(o.describe() for o in cands)}; name a colour or a side")
        return cands[0]

    @staticmethod
    def excluded_objects(P: language.ParsedInstruction, objs) -> dict:
        """{object id: why} for the objects the instruction rules out: a negated family ("anything
        but the mug", "not the bottle") or a negated colour ("the mug that isn't red") that is not
        also the colour asked for. The orchestrator refuses to grasp these (a second check)."""
        out = {}
        for o in objs:
            if o.label and o.label in P.negated_families:
                out[o.id] = f"the instruction excludes the {o.label}"
            elif o.color and o.color in P.negated_colors and o.color != P.color:
                out[o.id] = f"the instruction excludes {o.color} objects"
        return out

    def _front_axes(self, scene: SceneInput):
        """Base-frame horizontal unit vectors of the front image's right and of 'toward the viewer'."""
        v = scene.views.get("front")
        if v is not None:
            right, _ = v.image_axes_in_base()
            fwd = v.T_base_optical[:3, 2]
        else:  # the paper cell: front camera across the table, looking at the robot
            right, fwd = np.array([0, 1.0, 0]), np.array([-1.0, 0, 0])
        right = np.array([right[0], right[1]])
        right /= max(np.linalg.norm(right), 1e-9)
        toward = -np.array([fwd[0], fwd[1]])
        toward /= max(np.linalg.norm(toward), 1e-9)
        return right, toward

    def side_dir(self, side: str, scene: SceneInput) -> np.ndarray:
        right, toward = self._front_axes(scene)
        return {"left": -right, "right": right, "front": toward, "back": -toward}[side]

    def _pick_side(self, cands, side, scene):
        d = self.side_dir(side, scene)
        return max(cands, key=lambda o: float(o.centroid[:2] @ d))

    def choose_part(self, P: language.ParsedInstruction, family: str) -> tuple[str, str]:
        """(part, why) for the family, from named parts, negation and the intent's convention."""
        negated = {language.family_part(family, c) for c in P.negated_parts} - {None}
        named = []
        for c in P.part_concepts:
            part = language.family_part(family, c)
            if part is None:
                continue
            if c == "side" and P.side:
                part = "body"
            named.append((c, part))
        named = [(c, p) for c, p in named if p not in negated]
        if named:
            c, part = named[0]
            word = f"'{c}'" if c == part else f"'{c}' (the {part})"
            return part, f"the instruction names the {word}"
        lying = family in ("hammer", "fork")
        if lying and P.side and P.side_is_part and not named:
            return SIDE_END, f"the instruction asks for the {P.side} end as seen in the front view"
        if P.part_concepts and not named and not P.negated_parts:
            raise ReasonError(UNSUPPORTED_INSTRUCTION, f"a {family} has no part called "
                              f"{', '.join(repr(c) for c in P.part_concepts)}")
        if P.side and P.side_is_part and family in ("mug", "bottle", "can", "box"):
            return "body", f"the instruction asks for the {P.side} side of the body"
        prefs = CONVENTIONS.get(P.intent, CONVENTIONS["grasp"]).get(family, GENERIC_PARTS)
        for part in prefs:
            if part not in negated:
                why = WHY[P.intent]
                if negated:
                    why += f", and not the {', '.join(sorted(negated))} as asked"
                return part, why
        raise ReasonError(UNSUPPORTED_INSTRUCTION, f"every part of the {family} is excluded by the instruction")

    # ---------------------------------------------------------------- steps 2-3: locate
    def _reason(self, instruction, scene: SceneInput, hint) -> ReasonResult:
        if not isinstance(instruction, str) or not instruction.strip():
            raise ReasonError("INVALID_ARGUMENT", "instruction is empty")
        P = language.parse(instruction, self.use_embedder)
        self.label_objects(scene)
        target = self.resolve_target(P, scene, hint)
        excluded = self.excluded_objects(P, scene.objects)
        family = target.label
        part, why = self.choose_part(P, family)
        geo = parts.analyse(target.points, family, scene.table_height, self.robot_xy)
        side = P.side if not P.side_selected_object else None
        if part == SIDE_END:
            d = self.side_dir(side, scene)
            part = max(("head", "handle"), key=lambda q: float(geo.parts[q].point[:2] @ d))
            why += f": the {part}"
        if family == "mug" and geo.parts["handle"].confidence < 0.5 and scene.views:
            found = parts.handle_from_views(geo, scene.views, target.color)
            if found is not None:  # re-aim the handle and the parts placed opposite it
                hp, hd, score = found
                geo.handle_dir = hd
                geo.parts["handle"] = parts.PartEstimate("handle", hp, f"handle not in the cloud; found in the "
                                                         f"views by render-and-compare (score {score:.0f})", 0.6)
                top = geo.height
                geo.parts["rim"].point = parts.side_point(geo, -hd, geo.table_z + top - 0.006)
                geo.parts["body"].point = parts.side_point(geo, -hd, geo.table_z + 0.5 * top)
        est = geo.parts.get(part)
        if est is None:
            est = geo.parts.get("body") or next(iter(geo.parts.values()))
            why += f" (no {part} located; using the {est.part})"
            part = est.part
        point = est.point
        side_txt = ""
        if side and geo.kind == "upright" and part in ("body", "rim", "bottom"):
            d = self.side_dir(side, scene)
            z = point[2]
            point = parts.side_point(geo, d, z) if part != "bottom" else \
                np.array([*(geo.center_xy + 0.7 * geo.radius * d), z])
            side_txt = f", on its {side} side as seen in the front view"
        top_scores = sorted(target.label_scores.items(), key=lambda kv: -kv[1])[:2]
        recognised = (f"recognised from its cloud: {', '.join(f'{k} {v:.2f}' for k, v in top_scores)}"
                      if top_scores else f"labelled '{target.label}' with the snapshot")
        steps = [
            f"Parse: {P.summary()}.",
            f"Target: {target.describe()} ({recognised}).",
            f"Part: the {part}{side_txt}; {why}.",
            f"Locate: {est.evidence}; {'; '.join(geo.notes)}.",
        ]
        front = scene.views.get("front")
        if front is not None:
            uv, _ = front.point_to_norm(point[None])
            steps.append(f"Key point in the front view: (x={uv[0, 0]:.2f}, y={uv[0, 1]:.2f}); base frame "
                         f"({point[0]:.3f}, {point[1]:.3f}, {point[2]:.3f}) m.")
        kf = KeyframeOut(np.asarray(point, float), (True, True, True), part,
                         f"move the gripper to the {target.color} {family}'s {part}{side_txt} and grasp")
        conf = float(np.clip(est.confidence * (0.5 + 0.5 * max(target.label_scores.values(), default=0.5)), 0, 1))
        if excluded:
            steps.insert(2, "Excluded: " + "; ".join(f"#{i} ({why})" for i, why in excluded.items()) + ".")
        return ReasonResult(SUCCESS, f"{part} of {target.describe()}", target, [kf], "\n".join(
            f"{i + 1}. {s}" for i, s in enumerate(steps)), conf, self.name, "", part, excluded=excluded)
