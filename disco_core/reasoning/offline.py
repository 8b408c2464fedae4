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

from ..vocabulary import ALL_FAMILIES
from . import categories, guards, language, parts, references, resolve
from .approach import approach_from_instruction, approach_keyframe
from .embedder import TextEmbedder
from .types import (AMBIGUOUS_OBJECT, NO_OBJECTS, NO_SUCH_OBJECT, SUCCESS, TYPE_APPROACH, UNSUPPORTED_INSTRUCTION,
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
SIDE_END = "<side end>"  # lying tools: the end on the named side, decided from the geometry
WHY = {
    "hand_over": "to hand it over, hold the end the receiver does not want so the grip part is offered",
    "use": "to use it, hold its grip part",
    "pour": "to pour, hold it where the wrist can tilt it",
    "lift": "to lift it, hold the grip part or the body",
    "pick_up": "to pick it up, hold the grip part or the body",
    "grasp": "no part named: hold the grip part or the body",
}


def prohibition_message(P: language.ParsedInstruction) -> str:
    """What UNSUPPORTED_INSTRUCTION says to an instruction that only forbids ("do not touch the mug")."""
    what = next((f"{col} {fam or 'one'}" if col else fam for fam, col in P.negated_mentions), "")
    example = f", e.g. 'pick up anything except the {what}'" if what else ""
    return (f"the instruction only forbids ('{P.prohibition}') and names no object to grasp; say which object "
            f"to pick up{example}")


class OfflineReasoner:
    name = "offline"

    def __init__(self, use_embedder: bool = True, robot_xy=(0.0, 0.0), embedder: TextEmbedder | None = None,
                 workspace=None):
        """use_embedder: read unknown nouns and purposes with a text embedder of this reasoner's own
        (loaded on first need), or by the rules alone; embedder: one to share instead (the lab
        passes the one it embeds instructions with), which implies use_embedder; workspace:
        ((3,), (3,)) the TCP box objects and keyframes must lie in, default the executor's
        (``guards.executor_workspace``)."""
        if embedder is None and use_embedder:
            embedder = TextEmbedder()
        self.embedder = embedder
        self.robot_xy = robot_xy
        # resolved now: the executor's box costs an import of disco_core.kinematics (~0.8 s of CPU)
        # that a node should pay at start, not in its first goal
        self.workspace = workspace if workspace is not None else guards.executor_workspace()

    # ---------------------------------------------------------------- step 0: labels
    @staticmethod
    def label_objects(scene: SceneInput) -> None:
        """Name each unlabelled object's category from its cloud; ReasonError(INVALID_ARGUMENT)
        for a non-finite table height or points (``guards.check_finite``)."""
        guards.check_finite(scene)
        for o in scene.objects:
            if not o.label:
                fam, score, sc = categories.recognise(o.points, scene.table_height)
                o.label, o.label_scores = fam, sc

    def reason(self, instruction: str, scene: SceneInput, object_hint: str = "") -> ReasonResult:
        """The target and its keyframes, or an error result; never a SUCCESS with a non-finite
        number or a keyframe outside the workspace (``guards``)."""
        try:
            guards.check_scene(scene, self.workspace)
            result = self._reason(instruction, scene, object_hint)
        except ReasonError as e:
            return ReasonResult(e.code, e.message, backend=self.name, excluded=getattr(e, "excluded", {}))
        return guards.check_answer(result, self.workspace)

    # ---------------------------------------------------------------- step 1: target + part
    def resolve_target(self, P: language.ParsedInstruction, scene: SceneInput, hint: str = ""):
        """The one object the instruction means. Notes on why each candidate was kept or dropped go
        to ``P.notes`` (the reasoning text). Order: hint, plural check, family, colour, exclusions,
        relation, ranking / side word, "the other one"."""
        objs = list(scene.objects)
        P.notes = []
        if not objs:
            raise ReasonError(NO_OBJECTS, "snapshot.objects is empty: nothing segmented on the table")
        seen = ", ".join(o.describe() for o in objs)
        if P.prohibition:
            raise ReasonError(UNSUPPORTED_INSTRUCTION, prohibition_message(P))
        ref = P.reference
        if ref.plural:
            raise ReasonError(UNSUPPORTED_INSTRUCTION, f"the cell grasps one object at a time and {ref.plural}; "
                              f"ask for one of them (seen: {seen})")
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
        family = P.family
        if family is None and (ref.other or "one" in P.tokens):
            # "not the green cup - the other one": the other one is another mug
            family = next((f for f, c in P.negated_mentions if f and c), None)
        if family is None and P.unknown_object and not P.color:
            raise ReasonError(NO_SUCH_OBJECT, f"'{P.unknown_object}' names no object family the cell knows "
                              f"({', '.join(ALL_FAMILIES)}); seen: {seen}")
        cands = self._keep(P, cands, lambda o: family is None or o.label == family, f"not a {family}")
        if family and not cands:
            raise ReasonError(NO_SUCH_OBJECT, f"no {family} in the scene (seen: {seen})")
        if P.color:
            cands = self._keep(P, cands, lambda o: resolve.matches_mention(o, None, P.color, cands), f"not {P.color}")
            if not cands:
                raise ReasonError(NO_SUCH_OBJECT, f"no {P.color} {family or 'object'} in the scene (seen: {seen})")
        excluded = self.excluded_objects(P, objs)
        if excluded:
            before = cands
            cands = [o for o in cands if o.id not in excluded]
            P.notes += [f"dropped {o.describe()}: {excluded[o.id]}" for o in before if o.id in excluded]
            if not cands:
                raise ReasonError(NO_SUCH_OBJECT, "every object the instruction could mean is excluded by it: "
                                  + "; ".join(f"{o.describe()} ({excluded[o.id]})" for o in before))
        P.side_selected_object = False
        rank = ref.rank
        if ref.relation:
            cands, notes = resolve.apply_relation(cands, ref.relation, objs, scene.table_height, self.robot_xy, seen)
            P.notes += notes
        if rank is None and P.side and not P.side_is_part and len(cands) > 1:
            rank = references.Rank(P.side, 1, f"the {P.side} one")  # "the left mug"
            P.side_selected_object = True
        if rank is not None and len(cands) > 1:
            chosen, notes = resolve.apply_rank(cands, rank, scene.table_height, self.robot_xy)
            P.notes += notes
            cands = [chosen]
        if len(cands) > 1:
            what = " ".join(w for w in (P.color, family) if w) or "the instruction"
            raise ReasonError(AMBIGUOUS_OBJECT, f"{len(cands)} objects match '{what}'"
                              + (" after the exclusions" if excluded else "") + ": "
                              + resolve.tell_apart(cands, scene.table_height, self.robot_xy))
        P.notes.append(f"kept {cands[0].describe()}: the only candidate left")
        return cands[0]

    @staticmethod
    def _keep(P, cands, pred, why):
        kept = [o for o in cands if pred(o)]
        P.notes += [f"dropped {o.describe()}: {why}" for o in cands if not pred(o)]
        return kept

    @staticmethod
    def excluded_objects(P: language.ParsedInstruction, objs) -> dict:
        """{object id: why} for the objects the instruction rules out, one noun phrase at a time:
        "anything but the mug" every mug, "not the blue bottle" blue bottles only, "the mug that
        isn't red" red objects (not the colour asked for). The orchestrator refuses to grasp these."""
        out = {}
        for fam, col in P.negated_mentions:
            if col is not None and col == P.color and fam is None:
                continue
            what = " ".join(w for w in (col, fam) if w)
            for o in objs:
                if o.id not in out and resolve.matches_mention(o, fam, col, objs):
                    out[o.id] = (f"the instruction excludes the {what}" if fam else
                                 f"the instruction excludes {col} objects")
        return out

    def side_dir(self, side: str, scene: SceneInput) -> np.ndarray:
        """Base-frame (2,) direction of a side word: REP 103 seen from behind the robot (resolve.py)."""
        return resolve.side_dir(side)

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
        P = language.parse(instruction, self.embedder)
        self.label_objects(scene)
        excluded = self.excluded_objects(P, scene.objects)
        try:
            target = self.resolve_target(P, scene, hint)
        except ReasonError as e:  # an error still says what the instruction excludes and why
            e.excluded = excluded
            raise
        family = target.label
        part, why = self.choose_part(P, family)
        geo = parts.analyse(target.points, family, scene.table_height, self.robot_xy)
        if geo.kind == "lying" and scene.views:   # thin ends the cloud lost, seen in the images
            ext = parts.end_extension_from_views(geo, target.points, scene.views, target.color)
            if any(ext.values()):
                geo = parts.analyse(target.points, family, scene.table_height, self.robot_xy, end_extension=ext)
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
                geo.parts["body"] = parts.mug_body_point(geo, -hd)
        est = geo.parts.get(part)
        if est is None:
            est = geo.parts.get("body") or next(iter(geo.parts.values()))
            why += f" (no {part} located; using the {est.part})"
            part = est.part
        point = est.point
        side_txt = ""
        side_approach = None
        if side and geo.kind == "upright" and part in ("body", "rim", "bottom"):
            d = self.side_dir(side, scene)
            # a parallel gripper takes an upright object on its left/right/... side by coming from
            # that side: the approach is asked too (unless the instruction names another one)
            side_approach = np.array([-d[0], -d[1], 0.0])
            z = point[2]
            if part == "bottom":
                point = np.array([*(geo.center_xy + 0.7 * geo.radius * d), z])
            elif approach_from_instruction(instruction) is None:
                # Coming in from that side, the fingers close across the object and the TCP ends
                # on its axis: the free-space data's horizontal bottle grasps hold it a median
                # 0.2 cm past the axis (10-90 %: -0.5..+0.9 cm), none at the wall (+r, 3.4 cm).
                # A wall keyframe asked for a fingertip grasp and cost the side tasks 0.1-0.2
                # (docs/diffusion.md); the side itself is the approach keyframe below.
                point = np.array([*geo.center_xy, z])
            else:   # another approach is asked ("from the top"): the side is where on the wall
                point = parts.side_point(geo, d, z)
            side_txt = f", on its {side} side as seen in the front view"
        top_scores = sorted(target.label_scores.items(), key=lambda kv: -kv[1])[:2]
        recognised = (f"recognised from its cloud: {', '.join(f'{k} {v:.2f}' for k, v in top_scores)}"
                      if top_scores else f"labelled '{target.label}' with the snapshot")
        steps = [
            f"Parse: {P.summary()}.",
            f"Intent: {P.intent} ({P.intent_why}).",
            "Candidates: " + "; ".join(P.notes) + ".",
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
        keyframes = [kf]
        app = approach_keyframe(instruction, point, part, target.centroid)
        side_text = f"from its {side} side"
        if app is None and side_approach is None and parts.needs_side_approach(geo, est):
            # held across deep below the top: only a hand from the side fits, and the side a robot
            # reaches is its own (an approach from behind puts the arm around the object)
            towards = geo.center_xy - np.asarray(self.robot_xy, float)
            towards = towards / max(float(np.linalg.norm(towards)), 1e-9)
            side_approach = np.array([towards[0], towards[1], 0.0])
            side_text = (f"from the robot's side: held across, {geo.table_z + geo.height - point[2]:.2f} m "
                         f"below the top, it is out of reach from above")
        if app is None and side_approach is not None:
            app = KeyframeOut(np.asarray(point, float), (True, True, True), part,
                              f"approach the {part} {side_text}", TYPE_APPROACH,
                              tuple(float(v) for v in side_approach))
        if app is not None:      # "from the top / side / left": the approach itself is asked as well
            keyframes.append(app)
            steps.append(f"Approach: {app.description}, moving in along ({app.direction[0]:.2f}, "
                         f"{app.direction[1]:.2f}, {app.direction[2]:.2f}), base frame.")
        conf = float(np.clip(est.confidence * (0.5 + 0.5 * max(target.label_scores.values(), default=0.5)), 0, 1))
        if excluded:
            steps.insert(3, "Excluded: " + "; ".join(f"#{i} ({why})" for i, why in excluded.items()) + ".")
        return ReasonResult(SUCCESS, f"{part} of {target.describe()}", target, keyframes, "\n".join(
            f"{i + 1}. {s}" for i, s in enumerate(steps)), conf, self.name, "", part, excluded=excluded)
