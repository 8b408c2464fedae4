"""A scripted Push-T expert: push primitives planned with the environment's own physics.

Each decision enumerates push primitives: a contact point on the T's outer boundary (edge points of
both bars in the block frame), a standoff just outside it along the edge's outward normal, and a
straight push of length L inward. Every primitive is simulated from the current block pose in a
second gym-pusht instance (the same pymunk physics), and the one that leaves the block pose nearest
the goal (position px + ANGLE_WEIGHT * angle rad) is executed: the pusher is routed around the
block to the standoff (waypoints on a circle around it when the straight way is blocked), then
pushes. The first approach of an episode goes through the task's side point (the detour), which
makes the LEFT / RIGHT demonstrations.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import pusht as pt

ANGLE_WEIGHT = 60.0          # px per rad in the pose error (the T's arms are ~60 px)
PUSH_LENGTHS = (3.0, 7.0, 14.0, 25.0, 45.0)
FINE_ERROR = 25.0            # below this pose error only the three short pushes are planned, above it the three long
PUSH_SPEED = 8.0             # px per control step while pushing
MOVE_SPEED = 18.0            # px per control step while routing
EDGE_FRACTIONS = (0.1, 0.3, 0.5, 0.7, 0.9)
RETREAT = 12.0             # px the pusher backs off after a push, so the block settles free
CLEAR = pt.AGENT_RADIUS + 3.0
SETTLE_STEPS = 2
COVERAGE_WEIGHT = 50.0


def pose_error(obs, goal=pt.GOAL_POSE) -> float:
    """Block pose error: |position - goal| + ANGLE_WEIGHT * |wrapped angle difference|."""
    dth = (obs[4] - goal[2] + np.pi) % (2 * np.pi) - np.pi
    return float(np.hypot(obs[2] - goal[0], obs[3] - goal[1]) + ANGLE_WEIGHT * abs(dth))


def plan_cost(r: pt.StepResult) -> float:
    """Cost of a simulated push's outcome: the pose error, less a coverage bonus that decides the
    last millimetres where the env's success (coverage) and the pose error disagree."""
    return pose_error(r.obs) - COVERAGE_WEIGHT * r.coverage


def contact_candidates(env: pt.PushT):
    """[(contact (2,), outward normal (2,))] on the block's outer boundary in the plane."""
    body = env.env.block
    poly = env.block_polygon()
    out = []
    for shape in body.shapes:
        verts = [np.asarray(body.local_to_world(v)) for v in shape.get_vertices()]
        for k in range(len(verts)):
            a, b = verts[k], verts[(k + 1) % len(verts)]
            edge = b - a
            n = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)
            mid = 0.5 * (a + b)
            from shapely.geometry import Point
            if poly.contains(Point(*(mid + 2 * n))):
                n = -n
            for f in EDGE_FRACTIONS:
                p = a + f * edge
                if not poly.buffer(0.5).contains(Point(*(p + 3 * n))):
                    out.append((p, n))
    return out


def clear_segment(poly, a, b, clearance: float = CLEAR) -> bool:
    from shapely.geometry import LineString

    return not LineString([tuple(a), tuple(b)]).intersects(poly.buffer(clearance))


def route(poly, start, goal, center, radius: float, via_side=None) -> list:
    """Waypoints from start to goal that keep the pusher off the block: straight when clear, else
    along a circle of ``radius`` around ``center`` in the shorter direction (or the direction that
    passes ``via_side``'s angle). Returns [(2,), ...] ending at goal."""
    if clear_segment(poly, start, goal):
        return [np.asarray(goal, float)]
    a0 = np.arctan2(*(np.asarray(start) - center)[::-1])
    a1 = np.arctan2(*(np.asarray(goal) - center)[::-1])
    d = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
    n = max(2, int(abs(d) / 0.35) + 1)
    pts = [center + radius * np.array([np.cos(a0 + d * k / n), np.sin(a0 + d * k / n)]) for k in range(n + 1)]
    return pts + [np.asarray(goal, float)]


def route_radius(poly, center) -> float:
    """Radius of the routing circle: the block's farthest vertex plus the pusher and a margin for its lag."""
    far = max(np.hypot(x - center[0], y - center[1]) for g in poly.geoms for x, y in g.exterior.coords)
    return float(far + pt.AGENT_RADIUS + 15.0)


def interpolate(start, waypoints, speed: float) -> list:
    """Pusher targets from start through waypoints, at most ``speed`` px apart."""
    out, cur = [], np.asarray(start, float)
    for w in waypoints:
        w = np.asarray(w, float)
        n = max(1, int(np.ceil(np.linalg.norm(w - cur) / speed)))
        out += [cur + (w - cur) * (k + 1) / n for k in range(n)]
        cur = w
    return out


@dataclass
class Primitive:
    standoff: np.ndarray
    pre: np.ndarray          # a point further out along the normal: the approach enters from here
    pushes: list             # pusher targets of the push
    predicted: float         # pose error after the push, simulated


def plan_push(env: pt.PushT, sim: pt.PushT) -> Primitive | None:
    """The best push primitive from the current block pose, simulated in ``sim``; None if none helps."""
    obs = env.obs()
    poly = env.block_polygon()
    best = None
    lengths = PUSH_LENGTHS[:3] if pose_error(obs) < FINE_ERROR else PUSH_LENGTHS[2:]
    for p, n in contact_candidates(env):
        standoff = p + n * (pt.AGENT_RADIUS + 4.0)
        pre = p + n * (pt.AGENT_RADIUS + 40.0)
        if not clear_segment(poly, pre, standoff, pt.AGENT_RADIUS + 1.0):
            continue
        for L in lengths:
            end = p + n * (pt.AGENT_RADIUS - L)          # the pusher's centre when its rim is L inside
            # short pushes go slowly: the block slides on after contact ends, ~ its contact speed x 0.2 s
            speed = float(np.clip(L / 3.0, 1.5, PUSH_SPEED))
            pushes = interpolate(standoff, [end], speed) + [end, end + n * RETREAT, end + n * RETREAT]
            sim.set_state(np.concatenate([standoff, obs[2:]]))
            for a in pushes:
                r = sim.step(a)
            err = plan_cost(r)
            if best is None or err < best.predicted:
                best = Primitive(standoff, pre, pushes, err)
    return best


def current_cost(env: pt.PushT) -> float:
    return pose_error(env.obs()) - COVERAGE_WEIGHT * env.coverage()


@dataclass
class Episode:
    obs: list = field(default_factory=list)        # (5,) before each action
    actions: list = field(default_factory=list)    # (2,)
    contacts: list = field(default_factory=list)   # per step
    coverage: float = 0.0
    success: bool = False


def run_episode(env: pt.PushT, sim: pt.PushT, seed: int, side: str, max_steps: int = pt.MAX_STEPS,
                max_decisions: int = 40) -> Episode:
    """One expert demonstration: detour through ``side``'s point, then planned pushes until success."""
    obs = env.reset(seed)
    ep = Episode()
    center = obs[2:4].copy()
    detour = pt.side_point(center, side)

    def execute(targets) -> bool:
        for a in targets:
            ep.obs.append(env.obs())
            ep.actions.append(np.asarray(a, float))
            r = env.step(a)
            ep.contacts.append(r.contacts)
            ep.coverage, ep.success = r.coverage, r.success
            if r.success or len(ep.actions) >= max_steps:
                return True
        return False

    for k in range(max_decisions):
        prim = plan_push(env, sim)
        if prim is None or (k > 0 and prim.predicted >= current_cost(env) - 0.3):
            break
        poly = env.block_polygon()
        c = env.obs()[2:4]
        here = env.obs()[:2]
        radius = route_radius(poly, c)
        way = []
        if k == 0:   # the detour: start -> side point -> standoff
            way = route(poly, here, detour, c, radius)
            here = detour
        way += route(poly, here, prim.pre, c, radius)
        # the last stretch slowly and a short hold: the PD controller lags a moving target and would
        # overshoot into the block; the planner simulated the push from rest at the standoff
        slow = interpolate(prim.pre, [prim.standoff], PUSH_SPEED) + [prim.standoff] * SETTLE_STEPS
        if execute(interpolate(env.obs()[:2], way, MOVE_SPEED) + slow) or execute(prim.pushes):
            break
    return ep
