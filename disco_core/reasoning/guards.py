"""What enters the reasoner and what it answers, checked (issue #25): nonsense in is an error out.

A snapshot reaches the reasoner from any process on the ROS domain. Before these checks the
offline reasoner answered SUCCESS with a keyframe 1.85 m up for an object 5 m above the table, a
NaN keyframe for a NaN table height and a keyframe 2.05 m up for a table 3 m up. Two checks:

* ``check_scene`` (and its finite-only part ``check_finite``, for the labelling the node runs
  first): every object's points (N, 3) finite, its centroid inside the executor's TCP box and not
  under the table; the table height finite and no more than ``TABLE_BELOW_FLOOR`` below the box's
  floor or above its top; the scene's crop box finite and not empty. INVALID_ARGUMENT naming the
  field, e.g. "snapshot.table_height: nan is not finite".
* ``check_answer``: a SUCCESS whose keyframes, directions or confidence are not finite, or whose
  keyframe lies outside the TCP box, becomes INVALID_KEYFRAME naming the keyframe, whichever
  backend produced it. An object inside the box can still put a key point outside it (a mug
  at the box's edge, held on the wall away from its handle).

The box is the executor's: the TCP box ``SafetyLimits.for_panda`` gives the executor and its
planner (config/executor.yaml sets the same), read from there rather than copied.
"""
from __future__ import annotations

import inspect
from functools import lru_cache

import numpy as np

from .types import INVALID_ARGUMENT, INVALID_KEYFRAME, ReasonError, ReasonResult, SceneInput

# The executor's box floor is the table it is set up for (config/executor.yaml: table_height 0,
# workspace_min z 0). A table more than 10 cm below that floor leaves the lower 10 cm of every
# object out of the TCP's reach and is no table of this cell; one above the box's top leaves
# nothing on it to reach at all.
TABLE_BELOW_FLOOR = 0.10    # m
# An object rests on the table: its centroid is above the table top. Capture keeps clusters that
# rise 12 mm or more, so a flat fork's centroid is ~6-8 mm up; 1 cm under the table is depth noise
# no real object gives.
UNDER_TABLE_TOL = 0.01      # m


@lru_cache(maxsize=1)
def executor_workspace() -> tuple:
    """((3,), (3,)) the executor's TCP box in the base frame (m): ``SafetyLimits.for_panda``'s.

    Imported on first use: disco_core.kinematics loads Pinocchio, coal and scipy (~0.8 s of CPU),
    which a reasoner given its box never needs."""
    from ..kinematics.safety import SafetyLimits

    params = inspect.signature(SafetyLimits.for_panda).parameters
    return (np.asarray(params["workspace_lo"].default, float).copy(),
            np.asarray(params["workspace_hi"].default, float).copy())


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(x):.3f}" for x in np.ravel(v)) + ")"


def _invalid(message: str) -> ReasonError:
    return ReasonError(INVALID_ARGUMENT, message)


def _object_field(k: int, obj) -> str:
    return f"snapshot.objects[{k}] (#{obj.id})"


def check_finite(scene: SceneInput) -> None:
    """The table height and every object's points: numbers, finite, points (N >= 1, 3).
    Raises ReasonError(INVALID_ARGUMENT) naming the field."""
    try:
        table = float(scene.table_height)
    except (TypeError, ValueError):
        raise _invalid(f"snapshot.table_height: {scene.table_height!r} is not a number") from None
    if not np.isfinite(table):
        raise _invalid(f"snapshot.table_height: {table} is not finite")
    for k, obj in enumerate(scene.objects):
        try:
            pts = np.asarray(obj.points, float)
        except (TypeError, ValueError):
            raise _invalid(f"{_object_field(k, obj)}.points: not an array of numbers") from None
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            raise _invalid(f"{_object_field(k, obj)}.points: need (N >= 1, 3) coordinates, got shape {pts.shape}")
        bad = ~np.isfinite(pts).all(axis=1)
        if bad.any():
            raise _invalid(f"{_object_field(k, obj)}.points: {int(bad.sum())} of {len(pts)} points are not finite "
                           f"(the first is row {int(np.argmax(bad))})")


def _check_box(scene: SceneInput) -> None:
    lo, hi = np.asarray(scene.box_min, float), np.asarray(scene.box_max, float)
    for name, v in (("box_min", lo), ("box_max", hi)):
        if v.shape != (3,) or not np.isfinite(v).all():
            raise _invalid(f"scene.{name}: {v.tolist()} is not 3 finite numbers")
    if np.any(lo >= hi):
        raise _invalid(f"scene.box_min {lo.tolist()} is not below scene.box_max {hi.tolist()} on every axis")


def check_scene(scene: SceneInput, workspace=None) -> None:
    """Everything ``check_finite`` checks, and that the scene could be this cell's: the table
    within [box floor - TABLE_BELOW_FLOOR, box top], every object's centroid inside the TCP box
    and not under the table. workspace: ((3,), (3,)) TCP box, default the executor's.
    Raises ReasonError(INVALID_ARGUMENT) naming the field."""
    check_finite(scene)
    _check_box(scene)
    lo, hi = workspace if workspace is not None else executor_workspace()
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    table = float(scene.table_height)
    if not lo[2] - TABLE_BELOW_FLOOR <= table <= hi[2]:
        raise _invalid(f"snapshot.table_height: {table:.3f} m is not a table of this cell: the TCP box "
                       f"{_fmt(lo)}..{_fmt(hi)} m allows a table from {lo[2] - TABLE_BELOW_FLOOR:.3f} to "
                       f"{hi[2]:.3f} m")
    for k, obj in enumerate(scene.objects):
        c = np.asarray(obj.points, float).mean(axis=0)
        if np.any(c < lo) or np.any(c > hi):
            raise _invalid(f"{_object_field(k, obj)}: centroid {_fmt(c)} m is outside the workspace box "
                           f"{_fmt(lo)}..{_fmt(hi)} m")
        if c[2] < table - UNDER_TABLE_TOL:
            raise _invalid(f"{_object_field(k, obj)}: centroid z {c[2]:.3f} m is under the table "
                           f"(snapshot.table_height {table:.3f} m)")


def answer_problem(result: ReasonResult, workspace=None) -> str:
    """Why a SUCCESS answer must not leave the reasoner ("" when it may): a non-finite confidence,
    keyframe position or direction, a direction that is not a unit vector, no keyframe, or a
    keyframe outside the TCP box. workspace: ((3,), (3,)), default the executor's."""
    if not np.isfinite(float(result.confidence)):
        return f"confidence {result.confidence} is not finite"
    if not result.keyframes:
        return "a SUCCESS answer has no keyframe"
    lo, hi = workspace if workspace is not None else executor_workspace()
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    for k, kf in enumerate(result.keyframes):
        p = np.asarray(kf.position, float)
        if p.shape != (3,) or not np.isfinite(p).all():
            return f"keyframes[{k}].position {np.ravel(p).tolist()} is not 3 finite numbers"
        if np.any(p < lo) or np.any(p > hi):
            return f"keyframes[{k}].position {_fmt(p)} m is outside the workspace box {_fmt(lo)}..{_fmt(hi)} m"
        if kf.direction is not None:
            d = np.asarray(kf.direction, float)
            if d.shape != (3,) or not np.isfinite(d).all() or abs(float(np.linalg.norm(d)) - 1.0) > 1e-3:
                return f"keyframes[{k}].direction {np.ravel(d).tolist()} is not a finite unit vector"
    return ""


def check_answer(result: ReasonResult, workspace=None) -> ReasonResult:
    """``result`` itself, or for a SUCCESS that ``answer_problem`` finds fault with an
    INVALID_KEYFRAME result saying why (the exclusions kept, no target, no keyframes)."""
    if not result.ok:
        return result
    why = answer_problem(result, workspace)
    if not why:
        return result
    return ReasonResult(INVALID_KEYFRAME, f"the reasoner's answer is unusable: {why}", backend=result.backend,
                        raw_reply=result.raw_reply, excluded=result.excluded)
