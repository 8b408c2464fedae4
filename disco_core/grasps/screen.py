"""Screen sampled grasps by the hand's swept volume against the observed cloud.

The grasp DDPM places a grasp to about a centimetre. Where the part is a thin wall (a mug's rim
and body, 5-7 mm) or a small block (a hammer's head), a centimetre puts a finger or the palm
inside the object: the hand runs into it on its way in and the grasp fails before it closes
(docs/diffusion.md, "the sampled grasp pose itself is in the mug"). The observed cloud already
shows this: draw more samples than needed and keep those whose open hand, moved along its
approach from the pre-grasp to the grasp, is clear of every observed point.

The cell's executor does the same and more when it plans (IK, the whole arm, coal; see
:mod:`disco_core.kinematics.planner`); this screen is the hand alone, before any IK, so it also
serves a caller without an arm (the free-space evaluation of the paper's table). Points between
the fingers are no collision: the finger geometries do not cover the gap they close on.

    screen = HandSweepScreen()                          # builds the Panda's collision model once
    clear = screen.clear(T, openings, cloud)            # T (m, 4, 4), openings (m,), cloud (K, 3) -> (m,) bool
    keep, n_unclear = pick_clear(clear, n)              # n indices: the first n clear ones in rank order
"""
from __future__ import annotations

import numpy as np

from ..kinematics.collision import CollisionChecker
from ..kinematics.panda import PandaKinematics


class HandSweepScreen:
    """Is the open hand clear of the cloud from the pre-grasp to the grasp?

    Args:
        checker: a CollisionChecker (its margin and octree resolution set how strict the screen
            is); None builds one on the Panda model with ``margin`` and ``resolution``.
        approach: distance (m) from the pre-grasp to the grasp along the TCP z axis.
        step: spacing (m) of the poses checked along the approach. The fingers are 5.4 cm long,
            so at 2 cm their boxes at successive poses overlap and the sweep has no gaps.
        margin: security margin (m). 0: a grasp the model placed off by a few millimetres is
            what the screen is for; a margin would also reject the tight pinches that hold.
        resolution: octree cell (m). Each observed point becomes a cell of this size, so it is
            the screen's tolerance: 3 mm against walls of 5 mm and more.
    """

    def __init__(self, checker: CollisionChecker | None = None, approach: float = 0.10, step: float = 0.02,
                 margin: float = 0.0, resolution: float = 0.003):
        if not (approach >= 0 and step > 0):
            raise ValueError(f"approach {approach} must be >= 0 and step {step} > 0")
        self.cc = checker or CollisionChecker(PandaKinematics(), margin=margin, resolution=resolution)
        self.approach = float(approach)
        # backing-off distances, the grasp itself first (where a collision is likeliest)
        self.offsets = np.append(np.arange(0.0, self.approach, float(step)), self.approach)

    def clear(self, T: np.ndarray, openings: np.ndarray, cloud: np.ndarray) -> np.ndarray:
        """T (m, 4, 4) grasp poses (TCP z = approach), openings (m,) finger opening during the
        approach (m), cloud (K, 3) observed points, same frame -> (m,) bool, True where no hand
        geometry meets a point at any pose along the approach."""
        T = np.asarray(T, float).reshape(-1, 4, 4)
        openings = np.broadcast_to(np.asarray(openings, float), (len(T),))
        self.cc.set_scene(cloud, table_height=-np.inf)     # the hand against the cloud only
        out = np.ones(len(T), bool)
        for k, (G, w) in enumerate(zip(T, openings)):
            for d in self.offsets:
                P = G.copy()
                P[:3, 3] -= d * G[:3, 2]
                if self.cc.check_hand(P, float(w), table=False, first_hit=True):
                    out[k] = False
                    break
        return out


def pick_clear(clear: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """The n samples to use out of m >= n ranked ones: the first n clear ones, in rank order; if
    fewer than n are clear, the best-ranked unclear ones fill up (so every caller still gets n,
    and a trial of an unclear grasp counts as what it is).

    Args:
        clear: (m,) bool, samples in rank order (best first).
        n: how many to keep.
    Returns:
        (n,) int indices into the m samples (ascending within each group), and how many of them
        are unclear.
    """
    clear = np.asarray(clear, bool)
    if not 0 <= n <= len(clear):
        raise ValueError(f"n: {n} out of 0..{len(clear)}")
    ok, bad = np.flatnonzero(clear), np.flatnonzero(~clear)
    keep = np.concatenate([ok[:n], bad[:max(0, n - len(ok))]])
    return keep, int(max(0, n - len(ok)))
