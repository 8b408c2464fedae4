"""The paper's grasp-pose tasks as data: an instruction, the object family and a predicate over the
outcome of one physics grasp trial that says whether the grasp did what the instruction asked.

    tasks = load_tasks("config/eval/paper_tasks.yaml")           # 16 tasks, 8 seen / 8 unseen
    out = GraspOutcome(success=True, touched_left=("handle",), touched_right=("handle",),
                       T_base_tcp=T, T_base_obj=T_obj, family="hammer")
    [t.name for t in tasks if t.satisfied(out)]                   # ["hammer_handle", "hammer_use"]
    label_outcomes(tasks, outcomes)                               # (N, T) bool

A predicate is a small tree of registered kinds (``PREDICATES``), each a pure function of a
:class:`GraspOutcome`: ``holds_part``, ``avoids_part``, ``approach_side``, combined by
``all_of`` / ``any_of``. Every task also requires ``outcome.success`` (lifted and held through the
shake): a grasp that drops the object did not do any task.

Frames: everything in the robot base frame ``panda_link0`` (REP 103: x forward, y left, z up). The
TCP's z axis is the approach direction (from the hand into the object), y the closing axis. Sides
are read exactly as the keyframe reasoner reads them (:mod:`disco_core.reasoning.approach`,
docs/reasoner.md "Spatial words"): as an operator standing behind the robot sees the scene, left =
+y, right = -y, front = the near side (-x, towards the robot), behind = the far side (+x), top =
+z, bottom = -z; "side" = horizontal, on the robot's side of the object. The direction table is
the reasoner's own, imported, so the two cannot drift apart.

Families (the paper's four, ``BENCHMARK_FAMILIES``) and their part names (``FAMILY_PARTS``, as the
simulated objects name their geoms and a trial reports the touched parts) are
:mod:`disco_core.vocabulary`'s.

Pure numpy + PyYAML: no ROS, no MuJoCo.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from disco_core.reasoning import approach as _approach
from disco_core.vocabulary import BENCHMARK_FAMILIES, FAMILY_PARTS

SPLITS = ("seen", "unseen")
#: the paper's keyframe-quality table: clear = the part or side is named; moderate = an intent whose
#: expected part is conventional ("lift", "pick up", "give me"); ambiguous = an indirect intent
#: ("hand over", "use")
CLARITIES = ("clear", "moderate", "ambiguous")
#: approach sides: the reasoner's labels, plus "bottom" for its "below"
SIDES = tuple(_approach.LABELS) + ("bottom",)
_SIDE_LABEL = {"bottom": "below"}
DEFAULT_MAX_DEG = 45.0


# ---------------------------------------------------------------------------------------------- outcome

@dataclass
class GraspOutcome:
    """What one physics grasp trial did.

    success: lifted and held through the shake (``sim_bridge.trial.TrialResult.success``);
    touched_left / touched_right: the target's part names each finger touched;
    T_base_tcp: (4, 4) the grasp pose (z = approach, from the hand into the object; y = closing);
    T_base_obj: (4, 4) the object's pose; family: the object's family, or None when unknown (a task
    of another family is then not checked against it)."""
    success: bool
    touched_left: tuple = ()
    touched_right: tuple = ()
    T_base_tcp: np.ndarray = field(default_factory=lambda: np.eye(4))
    T_base_obj: np.ndarray = field(default_factory=lambda: np.eye(4))
    family: str | None = None

    def __post_init__(self):
        self.success = bool(self.success)
        self.touched_left = tuple(str(p) for p in self.touched_left)
        self.touched_right = tuple(str(p) for p in self.touched_right)
        for name in ("T_base_tcp", "T_base_obj"):
            T = np.asarray(getattr(self, name), float)
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise ValueError(f"GraspOutcome.{name} must be a finite (4, 4) transform, got shape {T.shape}")
            setattr(self, name, T)

    @classmethod
    def from_trial(cls, trial, T_base_tcp, T_base_obj, family: str | None = None) -> "GraspOutcome":
        """From a trial result with ``.success`` and ``.parts_touched`` = {"left": [..], "right": [..]}
        (``sim_bridge.trial.TrialResult``; duck-typed so this module needs no simulator)."""
        touched = getattr(trial, "parts_touched", {}) or {}
        return cls(bool(trial.success), tuple(touched.get("left", ())), tuple(touched.get("right", ())),
                   T_base_tcp, T_base_obj, family)


# ---------------------------------------------------------------------------------------------- predicate kinds

def holds_part(outcome: GraspOutcome, parts: tuple) -> bool:
    """Both fingers touch the same one of ``parts``: the part is between the fingers, not merely
    brushed by one of them (a finger on the handle and the other on the body holds neither)."""
    return any(p in outcome.touched_left and p in outcome.touched_right for p in parts)


def avoids_part(outcome: GraspOutcome, parts: tuple) -> bool:
    """No finger touches any of ``parts`` (e.g. the handle a receiver wants to take)."""
    return not any(p in outcome.touched_left or p in outcome.touched_right for p in parts)


def side_direction(side: str, object_position=None) -> np.ndarray:
    """(3,) unit, base frame: the direction from the object to a hand that comes from ``side``.

    The reasoner's approach direction (the TCP z the phrase "from the <side>" asks) reversed.
    object_position: (3,) base frame, used only by the generic "side" (from the robot's side)."""
    label = _SIDE_LABEL.get(side, side)
    d = _approach.label_direction(label, object_position, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    return -np.asarray(d, float)


def approach_angle_deg(outcome: GraspOutcome, side: str) -> float:
    """Angle in degrees between the object-to-hand direction (-TCP z) and ``side``'s direction."""
    z = outcome.T_base_tcp[:3, 2]
    to_hand = -z / max(float(np.linalg.norm(z)), 1e-12)
    d = side_direction(side, outcome.T_base_obj[:3, 3])
    return math.degrees(math.acos(float(np.clip(to_hand @ d, -1.0, 1.0))))


def approach_side(outcome: GraspOutcome, side: str, max_deg: float = DEFAULT_MAX_DEG) -> bool:
    """The hand comes from ``side`` of the object: the direction from the object to the hand
    (-TCP z) is within ``max_deg`` degrees of that side's direction (base frame, the reasoner's
    convention: left = +y, right = -y, front = -x, behind = +x, top = +z, bottom = -z). Any part."""
    return approach_angle_deg(outcome, side) <= max_deg


class SpecError(ValueError):
    """A bad predicate spec; ``field`` is the dotted path of the offending field."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


def _parse_parts(args: dict, family: str, where: str) -> dict:
    parts = args.get("parts")
    if isinstance(parts, str):
        parts = [parts]
    if not isinstance(parts, (list, tuple)) or not parts:
        raise SpecError(f"{where}.parts", f"a non-empty list of {family} parts is required, got {parts!r}")
    known = FAMILY_PARTS[family]
    for k, p in enumerate(parts):
        if p not in known:
            raise SpecError(f"{where}.parts[{k}]",
                            f"unknown part {p!r} for family {family!r} (parts: {', '.join(known)})")
    return {"parts": tuple(parts)}


def _parse_side(args: dict, family: str, where: str) -> dict:
    side = args.get("side")
    if side not in SIDES:
        raise SpecError(f"{where}.side", f"unknown side {side!r} (sides: {', '.join(SIDES)})")
    max_deg = args.get("max_deg", DEFAULT_MAX_DEG)
    if isinstance(max_deg, bool) or not isinstance(max_deg, (int, float)) or not 0 < max_deg <= 180:
        raise SpecError(f"{where}.max_deg", f"must be a number of degrees in (0, 180], got {max_deg!r}")
    return {"side": side, "max_deg": float(max_deg)}


@dataclass(frozen=True)
class PredicateKind:
    """fn(outcome, **args) -> bool; parse(args, family, where) -> args checked and normalised."""
    fn: Callable
    parse: Callable
    params: tuple  # the argument names a spec may carry


PREDICATES = {
    "holds_part": PredicateKind(holds_part, _parse_parts, ("parts",)),
    "avoids_part": PredicateKind(avoids_part, _parse_parts, ("parts",)),
    "approach_side": PredicateKind(approach_side, _parse_side, ("side", "max_deg")),
}
#: combinations over a list ``of`` sub-predicates
COMBINATORS = {"all_of": all, "any_of": any}


@dataclass
class Predicate:
    """A parsed predicate: a registered kind with its arguments, or a combination of ``of``."""
    kind: str
    args: dict = field(default_factory=dict)
    of: tuple = ()

    def __call__(self, outcome: GraspOutcome) -> bool:
        if self.kind in COMBINATORS:
            return COMBINATORS[self.kind](p(outcome) for p in self.of)
        return bool(PREDICATES[self.kind].fn(outcome, **self.args))

    def describe(self) -> str:
        """Compact text, e.g. ``holds_part(handle) & avoids_part(head)``."""
        if self.kind in COMBINATORS:
            joint = " & " if self.kind == "all_of" else " | "
            inner = joint.join(p.describe() for p in self.of)
            return f"({inner})" if len(self.of) > 1 and self.kind == "any_of" else inner
        if self.kind == "approach_side":
            return f"approach_side({self.args['side']}, <= {self.args['max_deg']:g} deg)"
        return f"{self.kind}({', '.join(self.args['parts'])})"


def parse_predicate(spec, family: str, where: str = "predicate") -> Predicate:
    """A predicate spec -> :class:`Predicate`, checked against the family's parts.

    spec: {"kind": <registered kind>, <its args>} | {"kind": "all_of" | "any_of", "of": [spec, ...]}
    | [spec, ...] (shorthand for all_of). Raises :class:`SpecError` naming the field."""
    if isinstance(spec, list):
        spec = {"kind": "all_of", "of": spec}
    if not isinstance(spec, dict):
        raise SpecError(where, f"must be a mapping with 'kind' or a list of them, got {spec!r}")
    kind = spec.get("kind")
    if kind in COMBINATORS:
        extra = sorted(set(spec) - {"kind", "of"})
        if extra:
            raise SpecError(f"{where}.{extra[0]}", f"unknown field for {kind} (fields: of)")
        subs = spec.get("of")
        if not isinstance(subs, list) or not subs:
            raise SpecError(f"{where}.of", f"{kind} needs a non-empty list of predicates, got {subs!r}")
        return Predicate(kind, {}, tuple(parse_predicate(s, family, f"{where}.of[{k}]") for k, s in enumerate(subs)))
    if kind not in PREDICATES:
        known = ", ".join(list(PREDICATES) + list(COMBINATORS))
        raise SpecError(f"{where}.kind", f"unknown predicate kind {kind!r} (kinds: {known})")
    entry = PREDICATES[kind]
    extra = sorted(set(spec) - {"kind"} - set(entry.params))
    if extra:
        raise SpecError(f"{where}.{extra[0]}", f"unknown field for {kind} (fields: {', '.join(entry.params)})")
    return Predicate(kind, entry.parse(spec, family, where))


# ---------------------------------------------------------------------------------------------- tasks

@dataclass
class GraspTask:
    """One grasp-pose task: ``satisfied(outcome)`` = the trial succeeded, on an object of this
    family (when the outcome names one), and the predicate holds."""
    name: str                  # slug, e.g. "mug_rim"
    instruction: str           # the paper's wording
    family: str                # one of vocabulary.BENCHMARK_FAMILIES (parts: FAMILY_PARTS)
    split: str                 # "seen" | "unseen"
    clarity: str               # "clear" | "moderate" | "ambiguous"
    predicate: Predicate
    reason: str                # why this predicate is what a person would expect

    def satisfied(self, outcome: GraspOutcome) -> bool:
        if not outcome.success:
            return False
        if outcome.family is not None and outcome.family != self.family:
            return False
        return self.predicate(outcome)


class TaskFileError(ValueError):
    """A bad task file; the message names the file, the task and the field."""


_FIELDS = ("name", "instruction", "family", "split", "clarity", "predicate", "reason")
_SLUG = re.compile(r"^[a-z][a-z0-9_]*$")


def _task_from_dict(d: dict) -> GraspTask:
    """One task mapping -> GraspTask; SpecError names the bad field."""
    missing = [f for f in _FIELDS if f not in d]
    if missing:
        raise SpecError(missing[0], "missing field")
    extra = sorted(set(d) - set(_FIELDS))
    if extra:
        raise SpecError(extra[0], f"unknown field (fields: {', '.join(_FIELDS)})")
    for f in ("name", "instruction", "reason"):
        if not isinstance(d[f], str) or not d[f].strip():
            raise SpecError(f, f"must be a non-empty string, got {d[f]!r}")
    if not _SLUG.match(d["name"]):
        raise SpecError("name", f"must be a slug of [a-z0-9_], got {d['name']!r}")
    for f, allowed in (("family", BENCHMARK_FAMILIES), ("split", SPLITS), ("clarity", CLARITIES)):
        if d[f] not in allowed:
            raise SpecError(f, f"unknown {f} {d[f]!r} ({f}s: {', '.join(allowed)})")
    pred = parse_predicate(d["predicate"], d["family"])
    return GraspTask(d["name"], d["instruction"].strip(), d["family"], d["split"], d["clarity"], pred,
                     " ".join(d["reason"].split()))


def load_tasks(path) -> list:
    """The tasks of a YAML file ``{tasks: [{name, instruction, family, split, clarity, predicate,
    reason}, ...]}`` -> list[GraspTask], in file order. Raises TaskFileError naming the file, the
    task (name or index) and the field for a missing field, an unknown family, split, clarity,
    predicate kind, part (for that family) or side, and for duplicate names."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise TaskFileError(f"{path}: cannot read the task file: {e}") from e
    if not isinstance(doc, dict) or not isinstance(doc.get("tasks"), list):
        raise TaskFileError(f"{path}: tasks: the file must be a mapping with a list 'tasks'")
    tasks, seen = [], {}
    for k, d in enumerate(doc["tasks"]):
        label = f"task #{k}" + (f" {d['name']!r}" if isinstance(d, dict) and isinstance(d.get("name"), str) else "")
        if not isinstance(d, dict):
            raise TaskFileError(f"{path}: {label}: must be a mapping, got {d!r}")
        try:
            task = _task_from_dict(d)
        except SpecError as e:
            raise TaskFileError(f"{path}: {label}: {e.field}: {e.message}") from e
        if task.name in seen:
            raise TaskFileError(f"{path}: {label}: name: duplicate name {task.name!r} (also task #{seen[task.name]})")
        seen[task.name] = k
        tasks.append(task)
    return tasks


def label_outcomes(tasks, outcomes) -> np.ndarray:
    """(N, T) bool: [n, t] = tasks[t].satisfied(outcomes[n]) for N outcomes and T tasks."""
    out = np.zeros((len(outcomes), len(tasks)), bool)
    for n, o in enumerate(outcomes):
        for t, task in enumerate(tasks):
            out[n, t] = task.satisfied(o)
    return out
