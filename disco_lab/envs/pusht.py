"""Push-T for the paper's language-guided detour tasks, on the real gym-pusht environment.

Frame: gym-pusht's plane, pixels of its 512 x 512 top view, x to the right, y DOWN (the rendered
image's rows). The goal region is gym-pusht's fixed T at (256, 256, pi/4). State observation
(5,): [agent x, agent y, block x, block y, block angle]; action (2,): the target of the pusher's
PD controller.

Paper (appendix, Push-T): the pusher starts near the target's top-right, the T block near the
bottom-left, each with random position and rotation; tasks "push the block to the target region
and detour from the LEFT / RIGHT side" (seen) and "... TOP / DOWN side" (unseen).

Definitions used by the evaluation (docs/policy.md):
- **success** is the env's own: coverage of the goal region > 0.95 (gym-pusht's ``is_success``).
- the **side point** of a task is the block's start position plus ``SIDE_DISTANCE`` px along the
  side's direction (LEFT -x, RIGHT +x, TOP -y, DOWN +y in the image): the detour keyframe.
- **instruction followed**: before the pusher's first contact with the block, the pusher came
  within ``PASS_RADIUS`` px of the task's side point (it passed the named side before the push).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GOAL_POSE = (256.0, 256.0, np.pi / 4)
AGENT_RADIUS = 15.0
#: start distribution (paper: pusher near the target's top-right, block near its bottom-left)
AGENT_START, AGENT_JITTER = (380.0, 130.0), 20.0
BLOCK_START, BLOCK_JITTER = (160.0, 350.0), 20.0
SIDES = {"left": (-1.0, 0.0), "right": (1.0, 0.0), "top": (0.0, -1.0), "down": (0.0, 1.0)}
SEEN, UNSEEN = ("left", "right"), ("top", "down")
SIDE_DISTANCE = 100.0
PASS_RADIUS = 30.0
MAX_STEPS = 300                 # 30 s at the env's 10 Hz control rate (Chi et al.'s Push-T budget)


def instruction(side: str) -> str:
    """The paper's task description for a side (Table: language task descriptions)."""
    check_side(side)
    return f"Push the block to the target region and detour from {side.upper()} side."


def check_side(side: str) -> str:
    if side not in SIDES:
        raise ValueError(f"side: {side!r} is not one of {tuple(SIDES)}")
    return side


def side_point(block_xy, side: str) -> np.ndarray:
    """(2,) the detour keyframe of ``side`` for a block at block_xy (2,)."""
    return np.asarray(block_xy, float)[:2] + SIDE_DISTANCE * np.asarray(SIDES[check_side(side)])


def sample_start(rng: np.random.Generator) -> np.ndarray:
    """(5,) a start state of the paper's distribution: [agent xy, block xy, block angle]."""
    agent = np.asarray(AGENT_START) + rng.uniform(-AGENT_JITTER, AGENT_JITTER, 2)
    block = np.asarray(BLOCK_START) + rng.uniform(-BLOCK_JITTER, BLOCK_JITTER, 2)
    return np.concatenate([agent, block, [rng.uniform(-np.pi, np.pi)]])


def first_contact(contacts) -> int:
    """Index of the first step with a pusher-block contact (len(contacts) when none)."""
    hit = np.flatnonzero(np.asarray(contacts) > 0)
    return int(hit[0]) if hit.size else len(contacts)


def instruction_followed(agent_path, contacts, block_start, side: str, radius: float = PASS_RADIUS) -> bool:
    """Did the pusher pass the named side of the block before the push?

    agent_path (T, 2) pusher positions, contacts (T,) contact counts per step, block_start (2+,)
    the block's position at the start. True when some position before the first contact lies
    within ``radius`` of the side point."""
    path = np.asarray(agent_path, float).reshape(-1, 2)
    k = first_contact(contacts)
    if k == 0:
        return False
    d = np.linalg.norm(path[:k] - side_point(block_start, side), axis=1)
    return bool(d.min() <= radius)


@dataclass
class StepResult:
    obs: np.ndarray         # (5,)
    coverage: float
    success: bool
    contacts: int


class PushT:
    """gym-pusht's PushTEnv (state observations) reset to the paper's start distribution.

    ``reset(seed)`` draws the start from ``np.random.default_rng(seed)`` and sets it exactly (block
    angle before position, so the observed pose is the drawn one)."""

    def __init__(self):
        import gym_pusht.envs.pusht as gp   # pymunk, pygame (surfaces only), shapely, cv2 headless

        self.env = gp.PushTEnv(obs_type="state", render_mode="rgb_array")
        self.env.reset(seed=0)
        self.goal_pose = np.asarray(GOAL_POSE)

    def reset(self, seed: int) -> np.ndarray:
        self.env.reset(seed=int(seed))
        self.set_state(sample_start(np.random.default_rng(int(seed))))
        return self.obs()

    def set_state(self, state) -> None:
        """state (5,): agent xy, block xy, block angle; all velocities zero."""
        e = self.env
        s = np.asarray(state, float)
        e.agent.position, e.agent.velocity = (float(s[0]), float(s[1])), (0.0, 0.0)
        e.block.angle = float(s[4])
        e.block.position = (float(s[2]), float(s[3]))
        e.block.velocity, e.block.angular_velocity = (0.0, 0.0), 0.0
        e.space.reindex_shapes_for_body(e.block)
        e.space.reindex_shapes_for_body(e.agent)     # else a render before the next step draws the old pusher

    def obs(self) -> np.ndarray:
        return np.asarray(self.env.get_obs(), float)

    def step(self, action) -> StepResult:
        a = np.clip(np.asarray(action, float).reshape(2), 0.0, 512.0)
        obs, _r, _term, _trunc, info = self.env.step(a)
        return StepResult(np.asarray(obs, float), float(info["coverage"]), bool(info["is_success"]),
                          int(info["n_contacts"]))

    def coverage(self) -> float:
        return float(self.env._get_coverage())

    def block_polygon(self):
        """The block's T as a shapely geometry in the plane."""
        import gym_pusht.envs.pusht as gp

        return gp.pymunk_to_shapely(self.env.block, self.env.block.shapes)

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 top view (gym-pusht's renderer; 680 x 680 for a 512 plane)."""
        return self.env.render()
