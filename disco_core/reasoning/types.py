"""Data types shared by the reasoner backends (ROS-free; the node converts them to messages)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# disco_msgs/msg/ErrorCode names used by the reasoner
SUCCESS = "SUCCESS"
INVALID_ARGUMENT = "INVALID_ARGUMENT"
TIMEOUT = "TIMEOUT"
NO_OBJECTS = "NO_OBJECTS"
NO_SUCH_OBJECT = "NO_SUCH_OBJECT"
AMBIGUOUS_OBJECT = "AMBIGUOUS_OBJECT"
REASONER_BACKEND_FAILURE = "REASONER_BACKEND_FAILURE"
INVALID_KEYFRAME = "INVALID_KEYFRAME"
UNSUPPORTED_INSTRUCTION = "UNSUPPORTED_INSTRUCTION"

TYPE_POSITION = 0
TYPE_APPROACH = 3      # disco_msgs/Keyframe: the asked approach direction (KeyframeOut.direction)


class ReasonError(Exception):
    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


@dataclass
class SceneObject:
    """One segmented object: what the reasoner may know about it (never simulator ground truth)."""

    id: int
    points: np.ndarray                  # (N, 3) base frame
    colors: np.ndarray | None = None    # (N, 3) 0..1
    label: str = ""                     # category (from capture, or recognised here)
    color: str = ""
    label_scores: dict = field(default_factory=dict)

    @property
    def centroid(self) -> np.ndarray:
        return np.asarray(self.points).mean(axis=0)

    def describe(self) -> str:
        return f"#{self.id} {self.color or '?'} {self.label or 'object'}"


@dataclass
class KeyframeOut:
    position: np.ndarray                # (3,) base frame, metres
    axis_mask: tuple = (True, True, True)
    part: str = ""
    description: str = ""
    type: int = TYPE_POSITION
    direction: tuple | None = None      # TYPE_APPROACH: (3,) unit, base frame, the way the hand moves in


@dataclass
class ReasonResult:
    error_code: str = SUCCESS
    message: str = ""
    target: SceneObject | None = None
    keyframes: list = field(default_factory=list)
    reasoning: str = ""
    confidence: float = 0.0
    backend: str = "offline"
    raw_reply: str = ""
    part: str = ""
    excluded: dict = field(default_factory=dict)   # object id -> why the instruction excludes it

    @property
    def ok(self) -> bool:
        return self.error_code == SUCCESS


@dataclass
class SceneInput:
    """What a backend reasons over: objects, the calibrated views (name -> CalibratedView), table."""

    objects: list
    views: dict = field(default_factory=dict)
    table_height: float = 0.0
    box_min: tuple = (0.20, -0.45, -0.03)
    box_max: tuple = (0.85, 0.45, 0.50)
