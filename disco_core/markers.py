"""Pure geometry for the cell's RViz/Foxglove markers (the orchestrator turns them into
visualization_msgs/MarkerArray): Franka-hand outlines as line segments.

    segs = gripper_outline(T_base_tcp (4, 4), width)   # (S, 2, 3) line segments, base frame
"""
from __future__ import annotations

import numpy as np

FINGER_LENGTH = 0.054   # m, pad tip (TCP) back to the palm
PALM_BACK = 0.03        # m, stem drawn behind the palm along -z


def gripper_outline(T: np.ndarray, width: float) -> np.ndarray:
    """Line segments of a Franka hand at grasp pose T (TCP frame, z approach, y closing).

    Returns (6, 2, 3): two fingers, the palm bar, the stem, and a short approach tick.
    """
    w = float(np.clip(width, 0.0, 0.08)) / 2.0
    local = np.array([
        [[0, -w, 0], [0, -w, -FINGER_LENGTH]],                      # finger (left)
        [[0, w, 0], [0, w, -FINGER_LENGTH]],                        # finger (right)
        [[0, -w, -FINGER_LENGTH], [0, w, -FINGER_LENGTH]],          # palm bar
        [[0, 0, -FINGER_LENGTH], [0, 0, -FINGER_LENGTH - PALM_BACK]],  # stem
        [[0, -w, 0], [0, -w - 0.005, 0.0]],                         # pad marks
        [[0, w, 0], [0, w + 0.005, 0.0]],
    ], dtype=float)
    T = np.asarray(T, float)
    return local @ T[:3, :3].T + T[:3, 3]
